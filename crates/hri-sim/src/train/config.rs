//! The training config ([`TrainFile`]): defaults, the profiles' `w`, the job and the
//! differences that forbid a resume.

use crate::error::Error;
use indicatif::ProgressBar;
use mtrnn_cells::{NetworkConfig, TrainConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The profile name of a job that keeps the `w` of its config's layers (sweeps over `w`).
pub const CONFIGURED_W: &str = "custom";

/// Everything a training job reads from its TOML config; every key has the paper's default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainFile {
    /// Training settings.
    pub train: TrainConfig,
    /// Network layers (their `w` is replaced by the profile's) and the model variant; the
    /// default is the paper's network as NRL computes it ([`NetworkConfig::nrl`],
    /// docs/decisions.md).
    pub network: NetworkConfig,
    /// Spacing of the softmax code's reference points, degrees (spec: 10).
    pub dsoft_deg: f64,
    /// Width of the softmax code (spec: 0.2).
    pub sigma: f64,
}

impl Default for TrainFile {
    fn default() -> Self {
        Self {
            train: TrainConfig::default(),
            network: NetworkConfig::default(),
            dsoft_deg: 10.0,
            sigma: 0.2,
        }
    }
}

impl TrainFile {
    /// Reads a TOML config; missing keys keep their defaults, unknown keys are errors, and
    /// values out of range ([`TrainFile::check`]) are errors naming the file and the key.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let cfg: Self = toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.check()
            .map_err(|e| Error::config_in(path.display(), e))?;
        Ok(cfg)
    }

    /// Checks every value that does not depend on the data set: the training schedule and
    /// Adam (`train.*`), the network (`network.*`), `dsoft_deg` and `sigma` (> 0).
    pub fn check(&self) -> Result<(), hri_common::ConfigError> {
        self.train.check()?;
        self.network.validate().map_err(|e| e.within("network"))?;
        for (key, v) in [("dsoft_deg", self.dsoft_deg), ("sigma", self.sigma)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(hri_common::ConfigError::new(
                    key,
                    v,
                    "must be finite and > 0",
                ));
            }
        }
        Ok(())
    }
}

/// The layer meta-priors of a config file that a profile of meta-prior `w` replaces: one note
/// per `network.layers[k].w` that the file sets to another value (the profile sets `w` for
/// every layer, [`crate::paper::Profile::w`]). The command line prints them, and the run's manifest records the
/// `w` used; a job of profile [`CONFIGURED_W`] (sweeps) keeps the layers' `w` instead.
pub fn profile_w_overrides(path: &Path, w: f64) -> Result<Vec<String>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let value: toml::Value = toml::from_str(&text).map_err(|e| Error::Config {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let notes = value
        .get("network")
        .and_then(|n| n.get("layers"))
        .and_then(|l| l.as_array())
        .map(|layers| {
            layers
                .iter()
                .enumerate()
                .filter_map(|(k, l)| {
                    let set = l
                        .get("w")
                        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))?;
                    (set != w).then(|| {
                        format!(
                            "{}: network.layers[{k}].w = {set} is replaced by the profile's w = \
                             {w} (train other values of w with a sweep, docs/sweeps.md)",
                            path.display()
                        )
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(notes)
}

/// One training job.
#[derive(Clone, Debug)]
pub struct TrainJob {
    /// Profile name (`rigid`, `mod`, `flex`).
    pub profile: String,
    /// Data set directory.
    pub dataset: PathBuf,
    /// Run directory.
    pub out: PathBuf,
    /// Settings.
    pub config: TrainFile,
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Stop after this many epochs of this call (simulates an interruption in tests).
    pub stop_after: Option<u64>,
    /// Progress bar to drive (hidden when `None`).
    pub progress: Option<ProgressBar>,
}

/// The keys (dotted paths) where two JSON configurations differ, each as
/// `key: old -> new`; numbers are equal within 1e-12 relative (JSON round trips).
pub(super) fn config_differences(
    old: &serde_json::Value,
    new: &serde_json::Value,
    key: &str,
) -> Vec<String> {
    use serde_json::Value;
    let sub = |k: &str| {
        if key.is_empty() {
            k.to_owned()
        } else {
            format!("{key}.{k}")
        }
    };
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter()
                .flat_map(|k| {
                    let none = Value::Null;
                    match (a.get(k), b.get(k)) {
                        (Some(x), Some(y)) => config_differences(x, y, &sub(k)),
                        (x, y) => vec![format!(
                            "{}: {} -> {}",
                            sub(k),
                            x.unwrap_or(&none),
                            y.unwrap_or(&none)
                        )],
                    }
                })
                .collect()
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => a
            .iter()
            .zip(b)
            .enumerate()
            .flat_map(|(i, (x, y))| config_differences(x, y, &format!("{key}[{i}]")))
            .collect(),
        (Value::Number(a), Value::Number(b)) => {
            let (x, y) = (
                a.as_f64().unwrap_or(f64::NAN),
                b.as_f64().unwrap_or(f64::NAN),
            );
            if a == b || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()) {
                Vec::new()
            } else {
                vec![format!("{key}: {a} -> {b}")]
            }
        }
        (a, b) if a == b => Vec::new(),
        (a, b) => vec![format!("{key}: {a} -> {b}")],
    }
}
