//! One resolved job of the grid ([`Cell`]) and its stable ids (canonical JSON, FNV-1a).

use std::collections::BTreeMap;

use serde_json::Value as Json;
use toml::Value;

use super::config::SimulateConfig;
use crate::jobs::train::TrainFile;

/// One resolved job of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The values the cell assigns (axes and include keys), as given in the grid.
    pub assigned: BTreeMap<String, Value>,
    /// The profile name if the cell (or the base) chose one and no `network.w` overrode it.
    pub profile: Option<String>,
    /// The data set directory.
    pub dataset: String,
    /// The training config, both layers' `w` resolved.
    pub train: TrainFile,
    /// The simulate stage.
    pub simulate: SimulateConfig,
}

impl Cell {
    /// The training stage's resolved config (data set and [`TrainFile`]): what its id hashes.
    pub fn train_config(&self) -> Json {
        serde_json::json!({
            "dataset": self.dataset,
            "train": self.train,
        })
    }

    /// The job's resolved config: the training config and the simulate stage.
    pub fn config(&self) -> Json {
        serde_json::json!({
            "dataset": self.dataset,
            "train": self.train,
            "simulate": self.simulate,
        })
    }

    /// Id of the training stage: [`stable_id`] of [`Cell::train_config`].
    pub fn train_id(&self) -> String {
        stable_id(&self.train_config())
    }

    /// Id of the job: [`stable_id`] of [`Cell::config`].
    pub fn job_id(&self) -> String {
        stable_id(&self.config())
    }

    /// The training meta-prior `w` (of the Low layer; the grid sets both layers alike).
    pub fn w(&self) -> f64 {
        self.train.network.layers.first().map_or(f64::NAN, |l| l.w)
    }

    /// The resolved value of a grid key, as text (read back from the resolved config, so a
    /// key the cell does not assign shows its base value).
    pub fn value_of(&self, key: &str) -> String {
        match key {
            "profile" => self.profile.clone().unwrap_or_default(),
            "network.w" => format_number(self.w()),
            "dataset" => self.dataset.clone(),
            _ => {
                let (root, path) = match key.strip_prefix("simulate.") {
                    Some(rest) => (Ok(self.simulate.full_json()), rest),
                    None => (serde_json::to_value(&self.train), key),
                };
                let Ok(mut v) = root else {
                    return String::new();
                };
                for seg in path.split('.') {
                    match v.get(seg) {
                        Some(x) => v = x.clone(),
                        None => return String::new(),
                    }
                }
                match v {
                    Json::String(s) => s,
                    Json::Number(n) => n.as_f64().map_or(n.to_string(), |f| {
                        if n.is_f64() {
                            format_number(f)
                        } else {
                            n.to_string()
                        }
                    }),
                    other => canonical_json(&other),
                }
            }
        }
    }
}

/// A number as short text: integers plainly, others in Rust's shortest round-trip form
/// (`0.001`, `1e-5`).
pub fn format_number(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// JSON text with object keys sorted at every level: the same value gives the same text
/// whatever the order of its keys (numbers in serde_json's shortest round-trip form).
pub fn canonical_json(v: &Json) -> String {
    match v {
        Json::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            let parts: Vec<String> = keys
                .iter()
                .map(|k| {
                    format!(
                        "{}:{}",
                        Json::String((*k).clone()),
                        canonical_json(&m[k.as_str()])
                    )
                })
                .collect();
            format!("{{{}}}", parts.join(","))
        }
        Json::Array(a) => format!(
            "[{}]",
            a.iter().map(canonical_json).collect::<Vec<_>>().join(",")
        ),
        other => other.to_string(),
    }
}

/// 64-bit FNV-1a of `bytes` (stable across platforms and versions).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The id of a resolved config: 16 hex digits of [`fnv1a64`] of its [`canonical_json`].
pub fn stable_id(v: &Json) -> String {
    format!("{:016x}", fnv1a64(canonical_json(v).as_bytes()))
}
