//! Resolving one cell: the base configs, the grid keys checked against the serialised
//! defaults, and the values set into the configs.

use serde_json::Value as Json;
use toml::Value;

use super::cell::Cell;
use super::config::{SimulateConfig, DEFAULT_DATASET};
use crate::jobs::train::TrainFile;
use crate::paper::profile_w;
use crate::sweep::SweepError;

#[derive(Clone, Debug, Default)]
pub(super) struct Base {
    train: toml::Table,
    simulate: toml::Table,
    dataset: Option<String>,
    profile: Option<String>,
}

pub(super) fn parse_base(
    v: &Value,
    schema: &Schema,
    err: &dyn Fn(&str, String) -> SweepError,
) -> Result<Base, SweepError> {
    let t = v
        .as_table()
        .ok_or_else(|| err("base", "must be a table".into()))?;
    let mut b = Base::default();
    for (k, v) in t {
        match k.as_str() {
            "train" => {
                let tt = v
                    .as_table()
                    .ok_or_else(|| err("base.train", "must be a table".into()))?;
                check_tree(tt, &schema.train, "base.train").map_err(|(k, m)| err(&k, m))?;
                b.train = tt.clone();
            }
            "simulate" => {
                let tt = v
                    .as_table()
                    .ok_or_else(|| err("base.simulate", "must be a table".into()))?;
                check_tree(tt, &schema.simulate, "base.simulate").map_err(|(k, m)| err(&k, m))?;
                b.simulate = tt.clone();
            }
            "dataset" => {
                b.dataset = Some(
                    v.as_str()
                        .ok_or_else(|| err("base.dataset", "must be a string".into()))?
                        .to_string(),
                )
            }
            "profile" => {
                let p = v
                    .as_str()
                    .ok_or_else(|| err("base.profile", "must be a string".into()))?;
                profile_w(p).ok_or_else(|| {
                    err(
                        "base.profile",
                        format!("unknown profile '{p}' (rigid, mod, flex)"),
                    )
                })?;
                b.profile = Some(p.to_string());
            }
            _ => {
                return Err(err(
                    &format!("base.{k}"),
                    "unknown key (expected train, simulate, dataset, profile)".into(),
                ))
            }
        }
    }
    Ok(b)
}

/// Every key of `t` must exist in `schema` (the serialised defaults); tables recurse.
fn check_tree(t: &toml::Table, schema: &Json, prefix: &str) -> Result<(), (String, String)> {
    for (k, v) in t {
        let key = format!("{prefix}.{k}");
        match schema.get(k) {
            None => return Err((key, "unknown key".into())),
            Some(s) => {
                if let (Value::Table(sub), Json::Object(_)) = (v, s) {
                    check_tree(sub, s, &key)?;
                }
            }
        }
    }
    Ok(())
}

/// What a grid key addresses.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Key {
    Profile,
    NetworkW,
    Dataset,
    Train(Vec<String>),
    Simulate(Vec<String>),
}

/// The serialised defaults the keys are checked against.
pub(super) struct Schema {
    train: Json,
    simulate: Json,
}

impl Schema {
    pub(super) fn new() -> Self {
        Self {
            train: serde_json::to_value(TrainFile::default()).unwrap_or(Json::Null),
            simulate: SimulateConfig::default().full_json(),
        }
    }

    pub(super) fn classify(&self, key: &str) -> Result<Key, String> {
        match key {
            "profile" => return Ok(Key::Profile),
            "network.w" => return Ok(Key::NetworkW),
            "dataset" => return Ok(Key::Dataset),
            _ => {}
        }
        let (tree, path, sim) = match key.strip_prefix("simulate.") {
            Some(rest) => (&self.simulate, rest, true),
            None => (&self.train, key, false),
        };
        let segs: Vec<String> = path.split('.').map(str::to_string).collect();
        let mut node = tree;
        for (i, s) in segs.iter().enumerate() {
            match node.get(s) {
                Some(n) => node = n,
                None => {
                    let known: Vec<String> = node
                        .as_object()
                        .map(|o| o.keys().cloned().collect())
                        .unwrap_or_default();
                    return Err(format!(
                        "unknown key{} (known here: {})",
                        if i == 0 && !sim {
                            " (expected profile, network.w, dataset, simulate.<key> or a \
                             training-config key)"
                        } else {
                            ""
                        },
                        known.join(", ")
                    ));
                }
            }
        }
        Ok(if sim {
            Key::Simulate(segs)
        } else {
            Key::Train(segs)
        })
    }
}

fn set_path(t: &mut toml::Table, path: &[String], v: Value) {
    if path.len() == 1 {
        t.insert(path[0].clone(), v);
        return;
    }
    let entry = t
        .entry(path[0].clone())
        .or_insert_with(|| Value::Table(toml::Table::new()));
    if !entry.is_table() {
        *entry = Value::Table(toml::Table::new());
    }
    if let Value::Table(sub) = entry {
        set_path(sub, &path[1..], v);
    }
}

/// Resolves one cell; the error names the offending key.
pub(super) fn resolve(
    base: &Base,
    assign: &[(String, Value)],
    schema: &Schema,
) -> Result<Cell, (String, String)> {
    let mut train_t = base.train.clone();
    let mut sim_t = base.simulate.clone();
    let mut dataset = base
        .dataset
        .clone()
        .unwrap_or_else(|| DEFAULT_DATASET.to_string());
    let mut cell_profile: Option<String> = None;
    let mut cell_w: Option<f64> = None;
    for (key, v) in assign {
        let bad = |m: String| (key.clone(), m);
        match schema.classify(key).map_err(bad)? {
            Key::Profile => {
                let p = v
                    .as_str()
                    .ok_or_else(|| bad(format!("{v}: a profile is a string")))?;
                profile_w(p)
                    .ok_or_else(|| bad(format!("unknown profile '{p}' (rigid, mod, flex)")))?;
                cell_profile = Some(p.to_string());
            }
            Key::NetworkW => {
                let w = match v {
                    Value::Float(f) => *f,
                    Value::Integer(i) => *i as f64,
                    _ => return Err(bad(format!("{v}: w is a number"))),
                };
                if !(w.is_finite() && w >= 0.0) {
                    return Err(bad(format!("{w}: w must be finite and >= 0")));
                }
                cell_w = Some(w);
            }
            Key::Dataset => {
                dataset = v
                    .as_str()
                    .ok_or_else(|| bad(format!("{v}: a data set is a directory name")))?
                    .to_string()
            }
            Key::Train(p) => set_path(&mut train_t, &p, v.clone()),
            Key::Simulate(p) => set_path(&mut sim_t, &p, v.clone()),
        }
    }
    if cell_profile.is_some() && cell_w.is_some() {
        return Err((
            "network.w".into(),
            "a cell sets both profile and network.w; choose one".into(),
        ));
    }
    let decode_train = |t: &toml::Table| Value::Table(t.clone()).try_into::<TrainFile>();
    let decode_sim = |t: &toml::Table| Value::Table(t.clone()).try_into::<SimulateConfig>();
    let mut train = match decode_train(&train_t) {
        Ok(t) => t,
        Err(e) => {
            // name the culprit: the first assignment after which decoding fails
            let mut t = base.train.clone();
            if decode_train(&t).is_err() {
                return Err(("base.train".into(), e.to_string().trim().to_string()));
            }
            for (key, v) in assign {
                if let Ok(Key::Train(p)) = schema.classify(key) {
                    set_path(&mut t, &p, v.clone());
                    if let Err(e) = decode_train(&t) {
                        return Err((key.clone(), e.to_string().trim().to_string()));
                    }
                }
            }
            return Err(("base.train".into(), e.to_string().trim().to_string()));
        }
    };
    let simulate = match decode_sim(&sim_t) {
        Ok(s) => s,
        Err(e) => {
            let mut t = base.simulate.clone();
            if decode_sim(&t).is_err() {
                return Err(("base.simulate".into(), e.to_string().trim().to_string()));
            }
            for (key, v) in assign {
                if let Ok(Key::Simulate(p)) = schema.classify(key) {
                    set_path(&mut t, &p, v.clone());
                    if let Err(e) = decode_sim(&t) {
                        return Err((key.clone(), e.to_string().trim().to_string()));
                    }
                }
            }
            return Err(("base.simulate".into(), e.to_string().trim().to_string()));
        }
    };
    let profile = if cell_w.is_some() {
        None
    } else {
        cell_profile.or_else(|| base.profile.clone())
    };
    let w = cell_w.or_else(|| profile.as_deref().and_then(profile_w));
    if let Some(w) = w {
        for l in &mut train.network.layers {
            l.w = w;
        }
    }
    train
        .train
        .check()
        .map_err(|e| (e.key.clone(), e.to_string()))?;
    train.network.validate().map_err(|e| {
        let e = e.within("network");
        (e.key.clone(), e.to_string())
    })?;
    if !(train.dsoft_deg > 0.0 && train.sigma > 0.0) {
        return Err((
            "dsoft_deg".into(),
            format!(
                "dsoft_deg = {} and sigma = {} must be > 0",
                train.dsoft_deg, train.sigma
            ),
        ));
    }
    simulate
        .validate()
        .map_err(|e| (e.key.clone(), e.to_string()))?;
    Ok(Cell {
        assigned: assign.iter().cloned().collect(),
        profile,
        dataset,
        train,
        simulate,
    })
}
