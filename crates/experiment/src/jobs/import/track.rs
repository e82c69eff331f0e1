//! One joint's samples as read from a recording, and the builder that collects them by name
//! from messages or rows that may carry the joints in any order and a subset each.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use super::ImportError;

/// One joint's samples in file order: times in seconds from the recording's start (its first
/// sample), angles in radians; times strictly increase.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// The joint's name.
    pub name: String,
    /// Sample times, s.
    pub times: Vec<f64>,
    /// Angles, rad.
    pub values: Vec<f64>,
}

/// Collects the selected joints' samples by name; unselected names are only remembered (for
/// the error of a missing joint).
pub(super) struct Tracks {
    path: PathBuf,
    hint: String,
    tracks: Vec<Track>,
    index: HashMap<String, usize>,
    seen: BTreeSet<String>,
}

impl Tracks {
    /// A builder for the joints `names` of the file `path`; `hint` ends a non-monotonic
    /// time's error (what to try).
    pub(super) fn new(path: &Path, names: &[String], hint: &str) -> Tracks {
        Tracks {
            path: path.to_path_buf(),
            hint: hint.to_owned(),
            tracks: names
                .iter()
                .map(|n| Track {
                    name: n.clone(),
                    times: Vec::new(),
                    values: Vec::new(),
                })
                .collect(),
            index: names
                .iter()
                .enumerate()
                .map(|(i, n)| (n.clone(), i))
                .collect(),
            seen: BTreeSet::new(),
        }
    }

    /// Adds the sample `value` of joint `name` at `time` (s); `at` names the message or line.
    pub(super) fn push(
        &mut self,
        name: &str,
        time: f64,
        value: f64,
        at: &dyn Fn() -> String,
    ) -> Result<(), ImportError> {
        if !self.seen.contains(name) {
            self.seen.insert(name.to_owned());
        }
        let Some(&i) = self.index.get(name) else {
            return Ok(());
        };
        if !value.is_finite() {
            return Err(ImportError::NonFinite {
                path: self.path.clone(),
                at: at(),
                what: format!("joint '{name}'"),
                text: value.to_string(),
            });
        }
        let t = &mut self.tracks[i];
        if let Some(&previous) = t.times.last() {
            if time <= previous {
                return Err(ImportError::NonMonotonic {
                    path: self.path.clone(),
                    what: format!("joint '{name}'"),
                    at: at(),
                    time,
                    previous,
                    hint: self.hint.clone(),
                });
            }
        }
        t.times.push(time);
        t.values.push(value);
        Ok(())
    }

    /// The tracks in the selection's order; a joint without samples is
    /// [`ImportError::MissingJoint`].
    pub(super) fn finish(self) -> Result<Vec<Track>, ImportError> {
        if let Some(t) = self.tracks.iter().find(|t| t.times.is_empty()) {
            return Err(ImportError::MissingJoint {
                path: self.path,
                joint: t.name.clone(),
                seen: self.seen.into_iter().collect(),
            });
        }
        Ok(self.tracks)
    }
}
