//! Recorded joint-angle data sets: one CSV per sequence plus a `manifest.toml` (spec section 7,
//! `docs/datasets.md`).
//!
//! A CSV has a header row of joint names and one row per network step (4 Hz), angles in radians.
//! The manifest names the data set, gives each file's primitive label, the sampling rate, the joint
//! names and limits (the limits of the softmax code, spec section 2) and how the files were made.
//! Loading checks everything and reports the file, line and column of the first problem.

use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

use hri_common::ConfigError;
use serde::{Deserialize, Serialize};

mod error;
mod files;

pub use error::DatasetError;
use files::read_sequence_csv;
pub use files::{manifest_toml, sequence_csv, write_dataset};

/// File name of the manifest inside a data-set directory.
pub const MANIFEST_FILE: &str = "manifest.toml";

/// The fewest steps a sequence may have: generation with an intention and error regression
/// start with 3 posterior steps (spec section 3), so shorter sequences could train but not be
/// used by the study.
pub const MIN_STEPS: usize = 3;

/// The Torobo's learned joints with their limits in radians (spec section 1), from its model
/// ([`torobo_model::learned_joints`]).
pub fn torobo_arm_joints() -> Vec<JointSpec> {
    torobo_model::learned_joints()
}

/// How the files of a data set were made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The program that wrote them, e.g. `experiment::data::primitives::generate_primitives`.
    pub generator: String,
    /// The seed of its random number generator.
    pub seed: u64,
    /// The generator's version (the crate version).
    pub version: String,
}

pub use hri_common::JointSpec;

/// A `[[joints]]` table of `manifest.toml`: a [`JointSpec`] with the unit in its keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestJoint {
    name: String,
    min_rad: f64,
    max_rad: f64,
}

/// `Manifest::joints` as `[[joints]]` tables of [`ManifestJoint`].
mod manifest_joints {
    use super::{JointSpec, ManifestJoint};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub(super) fn serialize<S: Serializer>(joints: &[JointSpec], s: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<ManifestJoint> = joints
            .iter()
            .map(|j| ManifestJoint {
                name: j.name.clone(),
                min_rad: j.min,
                max_rad: j.max,
            })
            .collect();
        rows.serialize(s)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<JointSpec>, D::Error> {
        let rows = Vec::<ManifestJoint>::deserialize(d)?;
        Ok(rows
            .into_iter()
            .map(|j| JointSpec {
                name: j.name,
                min: j.min_rad,
                max: j.max_rad,
            })
            .collect())
    }
}

/// One sequence file and its primitive label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceEntry {
    /// File name relative to the data-set directory.
    pub file: String,
    /// Primitive label, e.g. `A`.
    pub label: String,
}

/// The content of `manifest.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Data-set name (normally the directory name).
    pub name: String,
    /// One-line description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Sampling rate of the rows, Hz (4.0 for the network rate).
    pub rate_hz: f64,
    /// How the files were made.
    pub provenance: Provenance,
    /// The learned joints in the network's order, with the limits of the softmax code
    /// (`[[joints]]` tables with `name`, `min_rad`, `max_rad`).
    #[serde(with = "manifest_joints")]
    pub joints: Vec<JointSpec>,
    /// The sequence files in order.
    pub sequences: Vec<SequenceEntry>,
}

impl Manifest {
    /// Checks the manifest's own consistency; `path` names it in the error
    /// ([`DatasetError::ManifestValue`]).
    pub fn validate(&self, path: &Path) -> Result<(), DatasetError> {
        self.check().map_err(|source| DatasetError::ManifestValue {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The checks of [`Manifest::validate`], as the workspace's [`ConfigError`]; string values
    /// are shown quoted.
    pub fn check(&self) -> Result<(), ConfigError> {
        let err = |key: String, value: String, why| Err(ConfigError::new(key, value, why));
        if self.name.trim().is_empty() {
            return err(
                "name".into(),
                format!("{:?}", self.name),
                "must not be empty",
            );
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return err(
                "rate_hz".into(),
                self.rate_hz.to_string(),
                "must be finite and > 0",
            );
        }
        for (key, v) in [
            ("provenance.generator", &self.provenance.generator),
            ("provenance.version", &self.provenance.version),
        ] {
            if v.trim().is_empty() {
                return err(key.into(), format!("{v:?}"), "must not be empty");
            }
        }
        if self.joints.is_empty() {
            return err(
                "joints".into(),
                "none".into(),
                "must list at least one joint (`[[joints]]`)",
            );
        }
        let mut names = HashSet::new();
        for (i, j) in self.joints.iter().enumerate() {
            if j.name.trim().is_empty() || j.name.contains([',', '"', '\n', '\r']) {
                return err(
                    format!("joints[{i}].name"),
                    format!("{:?}", j.name),
                    "must not be empty nor contain ',', '\"' or a line break",
                );
            }
            if !names.insert(j.name.as_str()) {
                return err(
                    format!("joints[{i}].name"),
                    format!("{:?}", j.name),
                    "must not be listed twice",
                );
            }
            if !(j.min.is_finite() && j.max.is_finite() && j.min < j.max) {
                return err(
                    format!("joints[{i}]"),
                    format!("[{}, {}] ({})", j.min, j.max, j.name),
                    "limits must be finite with min < max",
                );
            }
        }
        if self.sequences.is_empty() {
            return err(
                "sequences".into(),
                "none".into(),
                "must list at least one sequence (`[[sequences]]`)",
            );
        }
        let mut files = HashSet::new();
        let mut labels: std::collections::HashMap<&str, &str> = std::collections::HashMap::new();
        for (i, s) in self.sequences.iter().enumerate() {
            let p = Path::new(&s.file);
            let plain = !s.file.trim().is_empty()
                && p.components().all(|c| matches!(c, Component::Normal(_)));
            if !plain {
                return err(
                    format!("sequences[{i}].file"),
                    format!("{:?}", s.file),
                    "must be a relative path inside the data-set directory",
                );
            }
            if !files.insert(s.file.as_str()) {
                return err(
                    format!("sequences[{i}].file"),
                    format!("{:?}", s.file),
                    "must not be listed twice",
                );
            }
            if s.label.trim().is_empty() {
                return err(
                    format!("sequences[{i}].label"),
                    format!("{:?} (file {:?})", s.label, s.file),
                    "must not be empty",
                );
            }
            if let Some(first) = labels.insert(s.label.as_str(), s.file.as_str()) {
                return err(
                    format!("sequences[{i}].label"),
                    format!("{:?} (file {:?}; {first:?} has it too)", s.label, s.file),
                    "must be unique (one sequence per primitive label; docs/datasets.md)",
                );
            }
        }
        Ok(())
    }

    /// Joint limits as (min, max) pairs, rad.
    pub fn joint_limits(&self) -> Vec<(f64, f64)> {
        self.joints.iter().map(|j| (j.min, j.max)).collect()
    }
}

/// One recorded sequence: `steps` rows of `n_joints` angles (rad), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Primitive label, e.g. `A`.
    pub label: String,
    /// File name relative to the data-set directory.
    pub file: String,
    n_joints: usize,
    values: Vec<f64>,
}

impl Sequence {
    /// A sequence from row-major values; `values.len()` must be a multiple of `n_joints`.
    pub fn new(
        label: impl Into<String>,
        file: impl Into<String>,
        n_joints: usize,
        values: Vec<f64>,
    ) -> Result<Self, DatasetError> {
        let file = file.into();
        if n_joints == 0 || !values.len().is_multiple_of(n_joints) {
            return Err(DatasetError::Invalid {
                path: PathBuf::from(&file),
                reason: format!(
                    "{} values do not form rows of {n_joints} joints",
                    values.len()
                ),
            });
        }
        Ok(Self {
            label: label.into(),
            file,
            n_joints,
            values,
        })
    }

    /// Number of steps (rows).
    pub fn steps(&self) -> usize {
        self.values.len() / self.n_joints
    }

    /// Number of joints (columns).
    pub fn n_joints(&self) -> usize {
        self.n_joints
    }

    /// All angles, row-major (`steps x n_joints`), rad.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The posture at step `t` (0-based), rad. Panics if `t >= steps()`.
    pub fn row(&self, t: usize) -> &[f64] {
        &self.values[t * self.n_joints..(t + 1) * self.n_joints]
    }

    /// The postures in step order.
    pub fn rows(&self) -> std::slice::ChunksExact<'_, f64> {
        self.values.chunks_exact(self.n_joints)
    }

    /// The trajectory of joint `j` over all steps, rad.
    pub fn joint(&self, j: usize) -> Vec<f64> {
        self.rows().map(|r| r[j]).collect()
    }
}

/// A data set: its manifest and its sequences in manifest order.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The manifest.
    pub manifest: Manifest,
    /// The sequences, in the order of `manifest.sequences`.
    pub sequences: Vec<Sequence>,
    dir: Option<PathBuf>,
}

impl Dataset {
    /// An in-memory data set; checked like a loaded one.
    pub fn new(manifest: Manifest, sequences: Vec<Sequence>) -> Result<Self, DatasetError> {
        let ds = Self {
            manifest,
            sequences,
            dir: None,
        };
        ds.validate()?;
        Ok(ds)
    }

    /// Loads and validates the data set in `dir` (its `manifest.toml` and the CSVs it lists).
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, DatasetError> {
        let dir = dir.as_ref();
        let mpath = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&mpath).map_err(|source| DatasetError::Io {
            path: mpath.clone(),
            source,
        })?;
        let manifest: Manifest =
            toml::from_str(&text).map_err(|e| DatasetError::ManifestParse {
                path: mpath.clone(),
                message: e.to_string().trim_end().to_owned(),
            })?;
        manifest.validate(&mpath)?;
        let mut sequences = Vec::with_capacity(manifest.sequences.len());
        let mut first: Option<(PathBuf, usize)> = None;
        for entry in &manifest.sequences {
            let path = dir.join(&entry.file);
            if !path.is_file() {
                return Err(DatasetError::MissingFile {
                    manifest: mpath.clone(),
                    file: entry.file.clone(),
                    missing: path,
                });
            }
            let values = read_sequence_csv(&path, &manifest.joints)?;
            let seq = Sequence::new(&entry.label, &entry.file, manifest.joints.len(), values)?;
            match &first {
                None => first = Some((path, seq.steps())),
                Some((reference, expected)) if *expected != seq.steps() => {
                    return Err(DatasetError::UnequalLength {
                        path,
                        steps: seq.steps(),
                        reference: reference.clone(),
                        expected: *expected,
                    })
                }
                Some(_) => {}
            }
            sequences.push(seq);
        }
        if let Some((path, steps)) = first.filter(|(_, steps)| *steps < MIN_STEPS) {
            return Err(DatasetError::TooShort {
                path,
                steps,
                min: MIN_STEPS,
            });
        }
        Ok(Self {
            manifest,
            sequences,
            dir: Some(dir.to_path_buf()),
        })
    }

    /// Checks that the sequences match the manifest, have the same length, and hold finite angles
    /// inside the joint limits. Errors name the sequence's file and the CSV line it would be on.
    pub fn validate(&self) -> Result<(), DatasetError> {
        let m = &self.manifest;
        m.validate(Path::new(MANIFEST_FILE))?;
        if m.sequences.len() != self.sequences.len() {
            return Err(DatasetError::Invalid {
                path: PathBuf::from(&m.name),
                reason: format!(
                    "manifest lists {} sequences but the data set holds {}",
                    m.sequences.len(),
                    self.sequences.len()
                ),
            });
        }
        let nj = m.joints.len();
        let first = &self.sequences[0];
        for (entry, seq) in m.sequences.iter().zip(&self.sequences) {
            let path = PathBuf::from(&seq.file);
            if entry.file != seq.file || entry.label != seq.label {
                return Err(DatasetError::Invalid {
                    path,
                    reason: format!(
                        "sequence ({}, {}) does not match the manifest entry ({}, {})",
                        seq.file, seq.label, entry.file, entry.label
                    ),
                });
            }
            if seq.n_joints != nj {
                return Err(DatasetError::Invalid {
                    path,
                    reason: format!("{} joints per row, manifest has {nj}", seq.n_joints),
                });
            }
            if seq.steps() == 0 {
                return Err(DatasetError::NoRows { path });
            }
            if seq.steps() != first.steps() {
                return Err(DatasetError::UnequalLength {
                    path,
                    steps: seq.steps(),
                    reference: PathBuf::from(&first.file),
                    expected: first.steps(),
                });
            }
            for (t, row) in seq.rows().enumerate() {
                for (j, (&v, spec)) in row.iter().zip(&m.joints).enumerate() {
                    let line = t as u64 + 2;
                    if !v.is_finite() {
                        return Err(DatasetError::NonFinite {
                            path,
                            line,
                            column: j + 1,
                            joint: spec.name.clone(),
                            text: v.to_string(),
                        });
                    }
                    if v < spec.min || v > spec.max {
                        return Err(DatasetError::OutOfLimits {
                            path,
                            line,
                            column: j + 1,
                            joint: spec.name.clone(),
                            value: v,
                            min: spec.min,
                            max: spec.max,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The directory the data set was loaded from, if any.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// Joint names in column order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.manifest
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .collect()
    }

    /// Joint limits (min, max) in column order, rad.
    pub fn joint_limits(&self) -> Vec<(f64, f64)> {
        self.manifest.joint_limits()
    }

    /// Number of joints per row.
    pub fn n_joints(&self) -> usize {
        self.manifest.joints.len()
    }

    /// Number of steps of every sequence.
    pub fn steps(&self) -> usize {
        self.sequences.first().map_or(0, Sequence::steps)
    }

    /// Sampling rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.manifest.rate_hz
    }

    /// The label of each sequence, in order.
    pub fn labels(&self) -> Vec<&str> {
        self.sequences.iter().map(|s| s.label.as_str()).collect()
    }

    /// The first sequence with this label.
    pub fn sequence(&self, label: &str) -> Option<&Sequence> {
        self.sequences.iter().find(|s| s.label == label)
    }
}
