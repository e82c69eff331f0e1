//! The grid file of a sweep (`sweep.toml`, `docs/sweeps.md`): base configs, axes, includes and
//! excludes, resolved into cells with stable ids.
//!
//! ```toml
//! [base]
//! dataset = "datasets/primitives"
//! [base.train.train]          # a TrainFile table: [base.train] holds TrainFile's keys
//! epochs = 50000
//! [base.simulate]             # SimulateConfig
//! preroll = 20
//! seeds = 5
//!
//! [axes]
//! profile = ["rigid", "mod", "flex"]
//! "train.seed" = [1, 2, 3]
//! "simulate.preroll" = [0, 20, 40]
//!
//! [[exclude]]
//! profile = "rigid"
//! "simulate.preroll" = 40
//!
//! [[include]]
//! "network.w" = 3e-3
//! "train.seed" = 1
//! ```
//!
//! Keys: `profile` (sets both layers' `w` to the profile's), `network.w` (both layers' `w`),
//! `dataset`, `simulate.<key>` (a path into [`SimulateConfig`]) and any path into
//! [`TrainFile`] (`train.seed`, `train.epochs`, `dsoft_deg`, ...): the paths are checked against
//! the serialised defaults, so keys added to the training config work without code changes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mtrnn_cells::regressor::RegressorConfig;
use serde::{Deserialize, Serialize};
use serde_json::Value as Json;
use toml::Value;

use super::SweepError;
use crate::jobs::train::TrainFile;
use crate::paper::profile_w;
use crate::sim::human::HumanConfig;
use crate::studies::simulate::{validate_preroll, Intentions, DEFAULT_PREROLL};

/// The axis of the training seed: summaries group over every other axis.
pub const SEED_AXIS: &str = "train.seed";

/// The default data set of a sweep.
pub const DEFAULT_DATASET: &str = crate::io::DEFAULT_DATASET;

/// The simulate stage of a job: the simulation study of one trained model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulateConfig {
    /// Network steps (regressor calls) per run (paper: 300).
    pub steps: usize,
    /// Calls during which the intention's own recording is played back.
    pub preroll: usize,
    /// Error-regression seeds per pair: `seed_base .. seed_base + seeds`.
    pub seeds: u64,
    /// First error-regression seed.
    pub seed_base: u64,
    /// The pairs run (default: all 6 pairs i != h).
    pub intentions: Intentions,
    /// Error regression (the intention and seed are set per run).
    pub regressor: RegressorConfig,
    /// Playback trials per pairing of the protocol's Simulation row (the plant, the hybrid
    /// controller and the observer in the loop, `experiment::studies::protocol` defaults otherwise, the
    /// same steps, preroll and regression); 0 (default) runs none. Trial seeds derive from
    /// `seed_base + k`.
    pub protocol_seeds: u64,
    /// Trials with the simulated human per pairing (the protocol's trials 1..=`protocol_trials`,
    /// Tables II and III: p(I), p(B) and the effort `E_t`); 0 (default) runs none. Trial seeds
    /// derive from `seed_base`, the pairing and the trial. Left out of the job's config (and
    /// its id) while 0, so grids that do not use it keep their ids.
    #[serde(skip_serializing_if = "is_zero")]
    pub protocol_trials: usize,
    /// The simulated human of those trials (`docs/human.md`); left out of the job's config
    /// while it is the default.
    #[serde(skip_serializing_if = "is_default_human")]
    pub human: HumanConfig,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

fn is_default_human(h: &HumanConfig) -> bool {
    *h == HumanConfig::default()
}

impl Default for SimulateConfig {
    fn default() -> Self {
        Self {
            steps: 300,
            preroll: DEFAULT_PREROLL,
            seeds: 5,
            seed_base: 0,
            intentions: Intentions::All,
            regressor: RegressorConfig::default(),
            protocol_seeds: 0,
            protocol_trials: 0,
            human: HumanConfig::default(),
        }
    }
}

impl SimulateConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        if self.steps == 0 || self.steps > 100_000 {
            return Err(format!(
                "simulate.steps = {}: must be in 1..=100000",
                self.steps
            ));
        }
        if self.seeds == 0 || self.seeds > 10_000 {
            return Err(format!(
                "simulate.seeds = {}: must be in 1..=10000",
                self.seeds
            ));
        }
        if self.protocol_seeds > 1000 {
            return Err(format!(
                "simulate.protocol_seeds = {}: must be in 0..=1000",
                self.protocol_seeds
            ));
        }
        if self.protocol_trials > 3 {
            return Err(format!(
                "simulate.protocol_trials = {}: must be in 0..=3 (the human's trials 1, 2, 3)",
                self.protocol_trials
            ));
        }
        self.human
            .validate()
            .map_err(|e| format!("simulate.human: {e}"))?;
        validate_preroll("simulate.preroll", self.preroll, self.steps)
    }

    /// The config as JSON with every key, also those left out of the job's config while they
    /// have their defaults (`protocol_trials`, `human`): what grid keys are checked against
    /// and read from.
    pub fn full_json(&self) -> Json {
        let mut v = serde_json::to_value(self).unwrap_or(Json::Null);
        if let Json::Object(o) = &mut v {
            o.entry("protocol_trials")
                .or_insert_with(|| Json::from(self.protocol_trials));
            o.entry("human")
                .or_insert_with(|| serde_json::to_value(&self.human).unwrap_or(Json::Null));
        }
        v
    }
}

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

/// A parsed grid.
#[derive(Clone, Debug)]
pub struct Grid {
    /// The grid file.
    pub path: PathBuf,
    /// The axes in key order (TOML tables are sorted): key and values.
    pub axes: Vec<(String, Vec<Value>)>,
    /// Keys set by `[[include]]` cells that are not axes.
    pub include_keys: Vec<String>,
    /// The cells (product minus excludes, then includes), duplicates (same job id) removed.
    pub cells: Vec<Cell>,
}

impl Grid {
    /// Reads and resolves a grid file.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|e| SweepError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::parse(&text, path)
    }

    /// Parses grid text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SweepError> {
        let err = |key: &str, message: String| SweepError::Grid {
            path: path.to_path_buf(),
            key: key.to_string(),
            message,
        };
        let doc: toml::Table = toml::from_str(text).map_err(|e| err("(file)", e.to_string()))?;
        let schema = Schema::new();
        let mut base = Base::default();
        let mut axes: Vec<(String, Vec<Value>)> = Vec::new();
        let mut includes: Vec<Vec<(String, Value)>> = Vec::new();
        let mut excludes: Vec<Vec<(String, Value)>> = Vec::new();
        for (k, v) in &doc {
            match k.as_str() {
                "base" => base = parse_base(v, &schema, &err)?,
                "axes" => {
                    let t = v
                        .as_table()
                        .ok_or_else(|| err("axes", "must be a table".into()))?;
                    for (key, vals) in flatten(t, "") {
                        schema.classify(&key).map_err(|m| err(&key, m))?;
                        let arr = vals.as_array().ok_or_else(|| {
                            err(
                                &key,
                                format!("an axis must be an array of values, got {vals}"),
                            )
                        })?;
                        if arr.is_empty() {
                            return Err(err(&key, "an axis needs at least one value".into()));
                        }
                        axes.push((key, arr.clone()));
                    }
                }
                "include" | "exclude" => {
                    let arr = v.as_array().ok_or_else(|| {
                        err(k, format!("use [[{k}]] tables (an array of tables)"))
                    })?;
                    for (n, cell) in arr.iter().enumerate() {
                        let t = cell
                            .as_table()
                            .ok_or_else(|| err(&format!("{k}[{n}]"), "must be a table".into()))?;
                        let kv = flatten(t, "");
                        for (key, _) in &kv {
                            schema
                                .classify(key)
                                .map_err(|m| err(&format!("{k}[{n}].{key}"), m))?;
                        }
                        if k == "include" {
                            includes.push(kv);
                        } else {
                            excludes.push(kv);
                        }
                    }
                }
                _ => {
                    return Err(err(
                        k,
                        "unknown key (expected base, axes, include, exclude)".into(),
                    ))
                }
            }
        }
        let axis_keys: Vec<&str> = axes.iter().map(|(k, _)| k.as_str()).collect();
        for (n, ex) in excludes.iter().enumerate() {
            for (key, _) in ex {
                if !axis_keys.contains(&key.as_str()) {
                    return Err(err(
                        &format!("exclude[{n}].{key}"),
                        "an exclude can only match axis keys".into(),
                    ));
                }
            }
        }
        if let Some(dup) = axis_keys
            .iter()
            .enumerate()
            .find(|(i, k)| axis_keys[..*i].contains(k))
        {
            return Err(err(dup.1, "axis given twice".into()));
        }

        // cartesian product
        let mut product: Vec<Vec<(String, Value)>> = vec![Vec::new()];
        for (key, vals) in &axes {
            product = product
                .into_iter()
                .flat_map(|c| {
                    vals.iter().map(move |v| {
                        let mut c = c.clone();
                        c.push((key.clone(), v.clone()));
                        c
                    })
                })
                .collect();
        }
        product.retain(|cell| {
            !excludes.iter().any(|ex| {
                ex.iter().all(|(k, v)| {
                    cell.iter()
                        .find(|(ck, _)| ck == k)
                        .is_some_and(|(_, cv)| same_value(cv, v))
                })
            })
        });
        let mut include_keys = Vec::new();
        for inc in &includes {
            for (k, _) in inc {
                if !axis_keys.contains(&k.as_str()) && !include_keys.contains(k) {
                    include_keys.push(k.clone());
                }
            }
        }
        let mut cells = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for (n, assign) in product.iter().chain(&includes).enumerate() {
            let what = if n < product.len() {
                format!("cell {}", describe(assign))
            } else {
                format!("include[{}]", n - product.len())
            };
            let cell = resolve(&base, assign, &schema)
                .map_err(|(key, m)| err(&key, format!("{what}: {m}")))?;
            if seen.insert(cell.job_id()) {
                cells.push(cell);
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            axes,
            include_keys,
            cells,
        })
    }

    /// The keys that vary over cells: the axes, then the include-only keys.
    pub fn keys(&self) -> Vec<String> {
        self.axes
            .iter()
            .map(|(k, _)| k.clone())
            .chain(self.include_keys.iter().cloned())
            .collect()
    }
}

fn describe(assign: &[(String, Value)]) -> String {
    let parts: Vec<String> = assign.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    format!("{{{}}}", parts.join(", "))
}

/// Whether two grid values are equal (numbers compare by value, 1 == 1.0).
fn same_value(a: &Value, b: &Value) -> bool {
    let num = |v: &Value| match v {
        Value::Integer(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        _ => None,
    };
    match (num(a), num(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Flattens nested tables into dotted keys (`train = {seed = 1}` -> `train.seed`); arrays
/// and scalars are leaves.
fn flatten(t: &toml::Table, prefix: &str) -> Vec<(String, Value)> {
    let mut out = Vec::new();
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Table(sub) => out.extend(flatten(sub, &key)),
            _ => out.push((key, v.clone())),
        }
    }
    out
}

#[derive(Clone, Debug, Default)]
struct Base {
    train: toml::Table,
    simulate: toml::Table,
    dataset: Option<String>,
    profile: Option<String>,
}

fn parse_base(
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
enum Key {
    Profile,
    NetworkW,
    Dataset,
    Train(Vec<String>),
    Simulate(Vec<String>),
}

/// The serialised defaults the keys are checked against.
struct Schema {
    train: Json,
    simulate: Json,
}

impl Schema {
    fn new() -> Self {
        Self {
            train: serde_json::to_value(TrainFile::default()).unwrap_or(Json::Null),
            simulate: SimulateConfig::default().full_json(),
        }
    }

    fn classify(&self, key: &str) -> Result<Key, String> {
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
fn resolve(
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
        .validate()
        .map_err(|m| ("train".to_string(), m))?;
    train
        .network
        .validate()
        .map_err(|e| ("network".to_string(), e.to_string()))?;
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
        .map_err(|m| (m.split(' ').next().unwrap_or("simulate").to_string(), m))?;
    Ok(Cell {
        assigned: assign.iter().cloned().collect(),
        profile,
        dataset,
        train,
        simulate,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Grid, SweepError> {
        Grid::parse(text, Path::new("sweep.toml"))
    }

    #[test]
    fn cartesian_product_with_exclude_and_include() {
        let g = parse(
            r#"
[base.train.train]
epochs = 30
[base.simulate]
steps = 40
preroll = 10
seeds = 1

[axes]
profile = ["rigid", "mod", "flex"]
"train.seed" = [1, 2]
"simulate.preroll" = [0, 20]

[[exclude]]
profile = "rigid"
"simulate.preroll" = 20

[[include]]
"network.w" = 3e-3
"train.seed" = 7
"#,
        )
        .unwrap();
        assert_eq!(g.cells.len(), 3 * 2 * 2 - 2 + 1);
        assert!(g
            .cells
            .iter()
            .all(|c| c.train.train.epochs == 30 && c.simulate.steps == 40));
        assert!(!g
            .cells
            .iter()
            .any(|c| c.profile.as_deref() == Some("rigid") && c.simulate.preroll == 20));
        let inc = g.cells.last().unwrap();
        assert_eq!((inc.w(), inc.train.train.seed), (3e-3, 7));
        assert_eq!(inc.profile, None);
        assert_eq!(
            inc.simulate.preroll, 10,
            "base value where the include is silent"
        );
        assert_eq!(inc.value_of("simulate.preroll"), "10");
        assert_eq!(inc.value_of("network.w"), "0.003");
        let rigid = &g.cells[0];
        assert_eq!(rigid.w(), 0.01);
        assert!(rigid.train.network.layers.iter().all(|l| l.w == 0.01));
        assert_eq!(
            g.keys(),
            vec!["profile", "simulate.preroll", "train.seed", "network.w"]
        );
        // cells that share the training config share the training id
        let ids: std::collections::HashSet<String> = g.cells.iter().map(Cell::train_id).collect();
        assert_eq!(ids.len(), 3 * 2 + 1);
        let jobs: std::collections::HashSet<String> = g.cells.iter().map(Cell::job_id).collect();
        assert_eq!(jobs.len(), g.cells.len());
    }

    #[test]
    fn ids_do_not_depend_on_the_order_of_axes_or_keys() {
        let a = parse(
            r#"
[base.train.train]
epochs = 30
log_every = 10
[axes]
"train.seed" = [1, 2]
profile = ["rigid", "flex"]
"#,
        )
        .unwrap();
        let b = parse(
            r#"
[axes]
profile = ["flex", "rigid"]
train = { seed = [2, 1] }
[base.train.train]
log_every = 10
epochs = 30
"#,
        )
        .unwrap();
        let ids = |g: &Grid| {
            let mut v: Vec<(String, String)> =
                g.cells.iter().map(|c| (c.job_id(), c.train_id())).collect();
            v.sort();
            v
        };
        assert_eq!(ids(&a), ids(&b));
        // and a different config has a different id
        let c = parse("[axes]\n\"train.seed\" = [1, 2]\nprofile = [\"rigid\", \"mod\"]\n[base.train.train]\nepochs = 30\nlog_every = 10\n").unwrap();
        assert_ne!(ids(&a), ids(&c));
        // canonical JSON sorts keys at every level
        let x: Json =
            serde_json::from_str(r#"{"b": {"y": 1, "x": [2, {"d": 1, "c": 2}]}, "a": 0.5}"#)
                .unwrap();
        assert_eq!(
            canonical_json(&x),
            r#"{"a":0.5,"b":{"x":[2,{"c":2,"d":1}],"y":1}}"#
        );
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_file_and_the_key() {
        let e = |text: &str| parse(text).unwrap_err().to_string();
        let m = e("[axes]\n\"train.sed\" = [1, 2]\n");
        assert!(m.contains("sweep.toml") && m.contains("train.sed"), "{m}");
        let m = e("[axes]\n\"simulate.prerol\" = [1]\n");
        assert!(m.contains("simulate.prerol"), "{m}");
        let m = e("[base.train.train]\nepochs = 10\nbogus = 1\n");
        assert!(m.contains("base.train.train.bogus"), "{m}");
        let m = e("[base.simulate]\nwindow = 3\n");
        assert!(m.contains("base.simulate.window"), "{m}");
        let m = e("[bases]\n");
        assert!(m.contains("bases"), "{m}");
        let m = e("[axes]\nprofile = [\"stiff\"]\n");
        assert!(m.contains("profile") && m.contains("stiff"), "{m}");
        let m = e("[axes]\n\"train.seed\" = [\"one\"]\n");
        assert!(m.contains("train.seed"), "{m}");
        let m = e("[axes]\n\"simulate.preroll\" = [400]\n");
        assert!(m.contains("simulate.preroll = 400"), "{m}");
        let m = e("[axes]\n\"train.epochs\" = 3\n");
        assert!(m.contains("train.epochs") && m.contains("array"), "{m}");
        let m = e("[axes]\nprofile = [\"rigid\"]\n\"network.w\" = [0.1]\n");
        assert!(m.contains("network.w") && m.contains("both"), "{m}");
        let m = e("[axes]\nprofile = [\"rigid\"]\n[[exclude]]\n\"train.seed\" = 1\n");
        assert!(m.contains("exclude[0].train.seed"), "{m}");
        let m = e("[[include]]\n\"train.sed\" = 1\n");
        assert!(m.contains("include[0].train.sed"), "{m}");
    }

    #[test]
    fn an_empty_grid_is_one_cell_of_the_base() {
        let g = parse("").unwrap();
        assert_eq!(g.cells.len(), 1);
        assert_eq!(g.cells[0].train, TrainFile::default());
        assert_eq!(g.cells[0].dataset, DEFAULT_DATASET);
    }
}
