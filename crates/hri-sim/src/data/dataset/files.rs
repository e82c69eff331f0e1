//! The files of a data set: sequence CSVs (read with exact error locations, written with
//! full precision) and the manifest, written atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{Dataset, DatasetError, JointSpec, Manifest, Sequence, MANIFEST_FILE};
use crate::io::atomic::write_atomic;

/// Parses one sequence CSV against the manifest's joints; returns row-major values in the
/// manifest's joint order (the file's columns may be in any order).
pub(super) fn read_sequence_csv(
    path: &Path,
    joints: &[JointSpec],
) -> Result<Vec<f64>, DatasetError> {
    let len = std::fs::metadata(path)
        .map_err(|source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    crate::io::memory::check(
        || format!("reading a CSV of {len} bytes"),
        crate::io::memory::csv_bytes(len),
    )
    .map_err(|source| DatasetError::TooLarge {
        path: path.to_path_buf(),
        source,
    })?;
    let bytes = std::fs::read(path).map_err(|source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(DatasetError::EmptyFile {
            path: path.to_path_buf(),
        });
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let mut records = Vec::new();
    for r in reader.records() {
        let rec = r.map_err(|e| DatasetError::Csv {
            path: path.to_path_buf(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        })?;
        // A field holding a line break is a quote that was never closed: the reader ran on to
        // the end of the file. Report where it opened, not the rest of the file.
        if rec.iter().any(|f| f.contains(['\n', '\r'])) {
            return Err(DatasetError::Csv {
                path: path.to_path_buf(),
                line: rec.position().map_or(0, |p| p.line()),
                message: "unclosed quote: a '\"' opens a field that is never closed (joint \
                          angles are plain numbers, without quotes)"
                    .into(),
            });
        }
        records.push(rec);
    }
    let Some((header, rows)) = records.split_first() else {
        return Err(DatasetError::EmptyFile {
            path: path.to_path_buf(),
        });
    };
    // column_of[c] = manifest index of file column c
    let mut column_of = Vec::with_capacity(header.len());
    let mut seen = vec![false; joints.len()];
    for (c, name) in header.iter().enumerate() {
        let Some(j) = joints.iter().position(|s| s.name == name) else {
            return Err(DatasetError::UnknownColumn {
                path: path.to_path_buf(),
                column: c + 1,
                name: name.to_owned(),
            });
        };
        if seen[j] {
            return Err(DatasetError::DuplicateColumn {
                path: path.to_path_buf(),
                column: c + 1,
                name: name.to_owned(),
            });
        }
        seen[j] = true;
        column_of.push(j);
    }
    let missing: Vec<String> = joints
        .iter()
        .zip(&seen)
        .filter(|(_, &s)| !s)
        .map(|(j, _)| j.name.clone())
        .collect();
    if !missing.is_empty() {
        return Err(DatasetError::MissingColumns {
            path: path.to_path_buf(),
            missing,
        });
    }
    if rows.is_empty() {
        return Err(DatasetError::NoRows {
            path: path.to_path_buf(),
        });
    }
    let nj = joints.len();
    let mut values = Vec::new();
    values
        .try_reserve_exact(rows.len() * nj)
        .map_err(|_| DatasetError::TooLarge {
            path: path.to_path_buf(),
            source: match crate::io::memory::memory_limit() {
                Ok(limit) => crate::io::memory::MemoryError::TooLarge {
                    what: format!("{} rows of {nj} joints", rows.len()),
                    bytes: (rows.len() * nj * 8) as f64,
                    limit,
                },
                Err(e) => e.into(),
            },
        })?;
    values.resize(rows.len() * nj, 0.0);
    for (k, rec) in rows.iter().enumerate() {
        let line = rec.position().map_or(k as u64 + 2, |p| p.line());
        let is_last = k + 1 == rows.len();
        let garbage = |reason: String| DatasetError::TrailingGarbage {
            path: path.to_path_buf(),
            line,
            text: rec.iter().collect::<Vec<_>>().join(","),
            reason,
        };
        if rec.len() != nj {
            if is_last {
                return Err(garbage(format!("{} field(s), expected {nj}", rec.len())));
            }
            return Err(DatasetError::ColumnCount {
                path: path.to_path_buf(),
                line,
                expected: nj,
                found: rec.len(),
            });
        }
        if is_last && rec.iter().all(|f| f.parse::<f64>().is_err()) {
            return Err(garbage("no field is a number".into()));
        }
        for (c, text) in rec.iter().enumerate() {
            let j = column_of[c];
            let spec = &joints[j];
            let v: f64 = text.parse().map_err(|_| DatasetError::NotANumber {
                path: path.to_path_buf(),
                line,
                column: c + 1,
                joint: spec.name.clone(),
                text: text.to_owned(),
            })?;
            if !v.is_finite() {
                return Err(DatasetError::NonFinite {
                    path: path.to_path_buf(),
                    line,
                    column: c + 1,
                    joint: spec.name.clone(),
                    text: text.to_owned(),
                });
            }
            if v < spec.min || v > spec.max {
                return Err(DatasetError::OutOfLimits {
                    path: path.to_path_buf(),
                    line,
                    column: c + 1,
                    joint: spec.name.clone(),
                    value: v,
                    min: spec.min,
                    max: spec.max,
                });
            }
            values[k * nj + j] = v;
        }
    }
    Ok(values)
}

/// The CSV text of one sequence: header of joint names, one row per step. Values use Rust's
/// shortest round-trip formatting, so reading the file back gives the same `f64`s.
pub fn sequence_csv(joints: &[JointSpec], seq: &Sequence) -> String {
    let mut out = String::with_capacity(seq.values().len() * 12);
    let header: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
    out.push_str(&header.join(","));
    out.push('\n');
    for row in seq.rows() {
        for (j, v) in row.iter().enumerate() {
            if j > 0 {
                out.push(',');
            }
            let _ = write!(out, "{v}");
        }
        out.push('\n');
    }
    out
}

/// The text of `manifest.toml` (a comment line, then the TOML).
pub fn manifest_toml(manifest: &Manifest) -> Result<String, DatasetError> {
    let body = toml::to_string(manifest).map_err(|e| DatasetError::Invalid {
        path: PathBuf::from(MANIFEST_FILE),
        reason: format!("cannot serialise the manifest: {e}"),
    })?;
    Ok(format!(
        "# Data-set manifest (docs/datasets.md). Angles and limits in radians; one CSV row per \
         step at rate_hz.\n{body}"
    ))
}

/// Validates `ds` and writes it to `dir` (created if needed): every CSV, then `manifest.toml`,
/// each atomically (temporary file in `dir`, then rename).
pub fn write_dataset(dir: impl AsRef<Path>, ds: &Dataset) -> Result<(), DatasetError> {
    let dir = dir.as_ref();
    ds.validate()?;
    let manifest_text = manifest_toml(&ds.manifest)?;
    std::fs::create_dir_all(dir).map_err(|source| DatasetError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    for seq in &ds.sequences {
        let path = dir.join(&seq.file);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|source| DatasetError::Io {
                path: parent.to_path_buf(),
                source,
            })?;
        }
        write_atomic(&path, sequence_csv(&ds.manifest.joints, seq).as_bytes())
            .map_err(|source| DatasetError::Io { path, source })?;
    }
    let mpath = dir.join(MANIFEST_FILE);
    write_atomic(&mpath, manifest_text.as_bytes()).map_err(|source| DatasetError::Io {
        path: mpath,
        source,
    })
}
