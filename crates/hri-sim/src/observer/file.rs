//! The saved-observer format: the serialised form, checked before it becomes an [`Observer`].

use serde::{Deserialize, Serialize};

use std::path::Path;

use super::{
    Observer, ObserverConfig, ObserverError, MAX_CLASSES, MAX_HIDDEN, MAX_INPUTS, OBSERVER_FORMAT,
    OBSERVER_VERSION,
};
use crate::io::atomic::write_atomic;

/// The serialised form, checked before it becomes an [`Observer`] (non-finite numbers are
/// written by JSON serialisers as `null`, hence the options).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ObserverRaw {
    labels: Vec<String>,
    input_mean: Vec<Option<f64>>,
    input_scale: Vec<Option<f64>>,
    hidden1: usize,
    hidden2: usize,
    w1: Vec<Option<f64>>,
    b1: Vec<Option<f64>>,
    w2: Vec<Option<f64>>,
    b2: Vec<Option<f64>>,
    w3: Vec<Option<f64>>,
    b3: Vec<Option<f64>>,
    config: ObserverConfig,
}

/// Why a deserialised observer is unusable.
pub(super) enum Invalid {
    Shape(String),
    NonFinite(String),
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Invalid::Shape(s) => write!(f, "wrong shape: {s}"),
            Invalid::NonFinite(s) => write!(f, "non-finite value: {s}"),
        }
    }
}

impl ObserverRaw {
    fn check(self) -> Result<Observer, Invalid> {
        let n_in = self.input_mean.len();
        let n_out = self.labels.len();
        let (h1, h2) = (self.hidden1, self.hidden2);
        if !(1..=MAX_INPUTS).contains(&n_in) {
            return Err(Invalid::Shape(format!(
                "input_mean has {n_in} entries, expected 1..={MAX_INPUTS} (one per joint)"
            )));
        }
        if !(2..=MAX_CLASSES).contains(&n_out) {
            return Err(Invalid::Shape(format!(
                "labels has {n_out} entries, expected 2..={MAX_CLASSES}"
            )));
        }
        if !(1..=MAX_HIDDEN).contains(&h1) || !(1..=MAX_HIDDEN).contains(&h2) {
            return Err(Invalid::Shape(format!(
                "hidden1 = {h1}, hidden2 = {h2}, each must be in 1..={MAX_HIDDEN}"
            )));
        }
        let expect = [
            ("input_scale", self.input_scale.len(), n_in),
            ("w1", self.w1.len(), h1 * n_in),
            ("b1", self.b1.len(), h1),
            ("w2", self.w2.len(), h2 * h1),
            ("b2", self.b2.len(), h2),
            ("w3", self.w3.len(), n_out * h2),
            ("b3", self.b3.len(), n_out),
        ];
        for (name, found, want) in expect {
            if found != want {
                return Err(Invalid::Shape(format!(
                    "{name} has {found} entries, expected {want} \
                     ({n_in} inputs, hidden1 {h1}, hidden2 {h2}, {n_out} classes)"
                )));
            }
        }
        fn finite(name: &str, v: Vec<Option<f64>>) -> Result<Vec<f64>, Invalid> {
            v.into_iter()
                .enumerate()
                .map(|(i, x)| match x {
                    Some(x) if x.is_finite() => Ok(x),
                    _ => Err(Invalid::NonFinite(format!(
                        "{name}[{i}] is {} (NaN or infinite)",
                        x.map_or("null".to_owned(), |x| x.to_string())
                    ))),
                })
                .collect()
        }
        let input_scale = finite("input_scale", self.input_scale)?;
        if let Some(i) = input_scale.iter().position(|&s| s <= 0.0) {
            return Err(Invalid::Shape(format!(
                "input_scale[{i}] = {} must be positive",
                input_scale[i]
            )));
        }
        self.config
            .validate()
            .map_err(|e| Invalid::Shape(format!("config: {e}")))?;
        Ok(Observer {
            labels: self.labels,
            input_mean: finite("input_mean", self.input_mean)?,
            input_scale,
            hidden1: h1,
            hidden2: h2,
            w1: finite("w1", self.w1)?,
            b1: finite("b1", self.b1)?,
            w2: finite("w2", self.w2)?,
            b2: finite("b2", self.b2)?,
            w3: finite("w3", self.w3)?,
            b3: finite("b3", self.b3)?,
            config: self.config,
        })
    }
}

impl TryFrom<ObserverRaw> for Observer {
    type Error = String;
    fn try_from(raw: ObserverRaw) -> Result<Self, String> {
        raw.check().map_err(|e| e.to_string())
    }
}

/// The header of a saved observer file.
#[derive(Serialize)]
pub(super) struct ObserverFileOut<'a> {
    format: &'static str,
    version: u64,
    observer: &'a Observer,
}

impl Observer {
    /// Writes the observer as JSON (`"format": "pvrnn-hri observer"`, `"version": 1`)
    /// atomically.
    pub fn save(&self, path: &Path) -> Result<(), ObserverError> {
        if let Err(e) = self.clone().into_raw().check() {
            return Err(match e {
                Invalid::Shape(reason) => ObserverError::Shape {
                    path: path.to_path_buf(),
                    reason,
                },
                Invalid::NonFinite(what) => ObserverError::NonFiniteWeight {
                    path: path.to_path_buf(),
                    what,
                },
            });
        }
        let file = ObserverFileOut {
            format: OBSERVER_FORMAT,
            version: OBSERVER_VERSION,
            observer: self,
        };
        let mut text = serde_json::to_string_pretty(&file).map_err(|e| ObserverError::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).map_err(|source| ObserverError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    fn into_raw(self) -> ObserverRaw {
        let opt = |v: Vec<f64>| v.into_iter().map(Some).collect();
        ObserverRaw {
            labels: self.labels,
            input_mean: opt(self.input_mean),
            input_scale: opt(self.input_scale),
            hidden1: self.hidden1,
            hidden2: self.hidden2,
            w1: opt(self.w1),
            b1: opt(self.b1),
            w2: opt(self.w2),
            b2: opt(self.b2),
            w3: opt(self.w3),
            b3: opt(self.b3),
            config: self.config,
        }
    }

    /// Reads an observer written by [`Observer::save`]; errors name the file and the problem
    /// (missing, not JSON, foreign format, wrong version, wrong shapes, non-finite values).
    pub fn load(path: &Path) -> Result<Observer, ObserverError> {
        let p = || path.to_path_buf();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ObserverError::Io { path: p(), source })?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ObserverError::Json {
                path: p(),
                message: e.to_string(),
            })?;
        let serde_json::Value::Object(mut top) = value else {
            return Err(ObserverError::Format {
                path: p(),
                found: "missing (the file is not a JSON object)".to_owned(),
            });
        };
        match top.get("format") {
            Some(serde_json::Value::String(s)) if s == OBSERVER_FORMAT => {}
            other => {
                return Err(ObserverError::Format {
                    path: p(),
                    found: other.map_or("missing".to_owned(), |v| v.to_string()),
                })
            }
        }
        match top.get("version") {
            Some(v) if v.as_u64() == Some(OBSERVER_VERSION) => {}
            other => {
                return Err(ObserverError::Version {
                    path: p(),
                    found: other.map_or("missing".to_owned(), |v| v.to_string()),
                })
            }
        }
        if let Some(key) = top
            .keys()
            .find(|k| !matches!(k.as_str(), "format" | "version" | "observer"))
        {
            return Err(ObserverError::Json {
                path: p(),
                message: format!("unknown key '{key}' (expected format, version, observer)"),
            });
        }
        let body = top.remove("observer").ok_or_else(|| ObserverError::Json {
            path: p(),
            message: "missing key 'observer'".to_owned(),
        })?;
        let raw = ObserverRaw::deserialize(body).map_err(|e| ObserverError::Json {
            path: p(),
            message: format!("in 'observer': {e}"),
        })?;
        raw.check().map_err(|e| match e {
            Invalid::Shape(reason) => ObserverError::Shape { path: p(), reason },
            Invalid::NonFinite(what) => ObserverError::NonFiniteWeight { path: p(), what },
        })
    }
}
