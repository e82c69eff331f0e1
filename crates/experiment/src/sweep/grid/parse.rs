//! The parsed grid ([`Grid`]): reading the file, the product of the axes minus excludes,
//! then includes.

use std::path::{Path, PathBuf};

use toml::Value;

use super::cell::Cell;
use super::resolve::{parse_base, resolve, Base, Schema};
use crate::sweep::SweepError;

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
            for (key, v) in ex {
                let Some((_, vals)) = axes.iter().find(|(k, _)| k == key) else {
                    return Err(err(
                        &format!("exclude[{n}].{key}"),
                        "an exclude can only match axis keys".into(),
                    ));
                };
                if !vals.iter().any(|a| same_value(a, v)) {
                    let on: Vec<String> = vals.iter().map(|a| a.to_string()).collect();
                    return Err(err(
                        &format!("exclude[{n}].{key}"),
                        format!(
                            "{v} is not a value of the axis ([{}]), so it would exclude nothing",
                            on.join(", ")
                        ),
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

    /// Checks what the grid reads from the file system: every cell's data set must be a
    /// directory with a `manifest.toml` (relative paths are relative to the working
    /// directory). `sweep run` (also `--dry-run`) calls it after [`Grid::load`], so a missing
    /// data set is reported before anything runs or is queued.
    pub fn check_inputs(&self) -> Result<(), SweepError> {
        let mut seen = std::collections::BTreeSet::new();
        for c in &self.cells {
            if !seen.insert(c.dataset.as_str()) {
                continue;
            }
            let dir = Path::new(&c.dataset);
            if dir.join(crate::data::dataset::MANIFEST_FILE).is_file() {
                continue;
            }
            let key = if c.assigned.contains_key("dataset") {
                format!("dataset (cell {})", c.job_id())
            } else {
                "base.dataset".to_string()
            };
            let cwd = std::env::current_dir()
                .map(|d| d.display().to_string())
                .unwrap_or_else(|_| "?".into());
            return Err(SweepError::Grid {
                path: self.path.clone(),
                key,
                message: format!(
                    "'{}': {} (relative paths are relative to the working directory {cwd})",
                    c.dataset,
                    if dir.is_dir() {
                        "is not a data set: it has no manifest.toml"
                    } else {
                        "no such data-set directory"
                    }
                ),
            });
        }
        Ok(())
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
