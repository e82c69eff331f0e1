//! Trajectories to draw: a recording's `/joint_states`, or a data-set CSV (a header of joint
//! names, one posture per row at a known rate; joints the file lacks stay at 0 rad, the
//! controller's default held reference for the torso and head).

use std::path::Path;

use crate::msg::JointState;
use crate::read::Recording;
use crate::RecordError;

/// Postures over time, every joint of the model.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Time of each posture, s.
    pub times: Vec<f64>,
    /// The postures, the model's joint order, rad.
    pub q: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Reads `path`: a `.mcap` recording (its `/joint_states`; the file and its decompressed
    /// chunks may take at most `read_limit` bytes) or a CSV whose rows are `rate_hz` apart.
    /// `joint_names` is the model's joint order.
    pub fn load(
        path: &Path,
        joint_names: &[String],
        rate_hz: f64,
        read_limit: u64,
    ) -> Result<Trajectory, RecordError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") => Trajectory::from_recording(path, joint_names, read_limit),
            Some("csv") => Trajectory::from_csv(path, joint_names, rate_hz),
            _ => Err(RecordError::Content {
                path: path.to_path_buf(),
                msg: "not a .mcap recording or a .csv trajectory".into(),
            }),
        }
    }

    /// `/joint_states` of a recording, mapped by name onto `joint_names`. As in a CSV, every
    /// name must be a joint of the model (once per message), every position finite, and joints
    /// a message lacks stay at 0 rad.
    pub fn from_recording(
        path: &Path,
        joint_names: &[String],
        read_limit: u64,
    ) -> Result<Trajectory, RecordError> {
        let r = Recording::open_with_limit(path, read_limit)?;
        let msgs: Vec<(u64, JointState)> = r.messages("/joint_states")?;
        let err = |msg: String| RecordError::Content {
            path: path.to_path_buf(),
            msg,
        };
        if msgs.is_empty() {
            return Err(err("/joint_states has no messages".into()));
        }
        let mut times = Vec::with_capacity(msgs.len());
        let mut q = Vec::with_capacity(msgs.len());
        // The model's index of each name of the last message's name list.
        let mut map: Option<(&[String], Vec<usize>)> = None;
        for (t, m) in &msgs {
            if m.position.len() != m.name.len() {
                return Err(err(format!(
                    "/joint_states at {t} ns: {} names, {} positions",
                    m.name.len(),
                    m.position.len()
                )));
            }
            if map
                .as_ref()
                .is_none_or(|(names, _)| *names != m.name.as_slice())
            {
                let mut idx = Vec::with_capacity(m.name.len());
                for (k, n) in m.name.iter().enumerate() {
                    let i = joint_names.iter().position(|j| j == n).ok_or_else(|| {
                        err(format!(
                            "/joint_states at {t} ns: '{n}' is not a joint of the model"
                        ))
                    })?;
                    if m.name[..k].contains(n) {
                        return Err(err(format!(
                            "/joint_states at {t} ns: joint '{n}' appears twice"
                        )));
                    }
                    idx.push(i);
                }
                map = Some((m.name.as_slice(), idx));
            }
            let idx = &map.as_ref().expect("set above").1;
            let mut row = vec![0.0; joint_names.len()];
            for (k, &i) in idx.iter().enumerate() {
                let v = m.position[k];
                if !v.is_finite() {
                    return Err(err(format!(
                        "/joint_states at {t} ns: {} = {v} is not finite",
                        m.name[k]
                    )));
                }
                row[i] = v;
            }
            q.push(row);
            times.push(*t as f64 * 1e-9);
        }
        Ok(Trajectory { times, q })
    }

    /// A CSV with a header of joint names (every name must be one of `joint_names`).
    pub fn from_csv(
        path: &Path,
        joint_names: &[String],
        rate_hz: f64,
    ) -> Result<Trajectory, RecordError> {
        let err = |msg: String| RecordError::Content {
            path: path.to_path_buf(),
            msg,
        };
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(err(format!("rate {rate_hz} Hz must be positive")));
        }
        let mut rd = csv::Reader::from_path(path).map_err(|e| err(e.to_string()))?;
        let header = rd.headers().map_err(|e| err(e.to_string()))?.clone();
        let cols: Vec<usize> = header
            .iter()
            .map(|h| {
                joint_names
                    .iter()
                    .position(|j| j == h)
                    .ok_or_else(|| err(format!("column '{h}' is not a joint of the model")))
            })
            .collect::<Result<_, _>>()?;
        let mut q = Vec::new();
        for (i, rec) in rd.records().enumerate() {
            let rec = rec.map_err(|e| err(e.to_string()))?;
            let mut row = vec![0.0; joint_names.len()];
            for (c, field) in rec.iter().enumerate() {
                let v: f64 = field
                    .trim()
                    .parse()
                    .map_err(|_| err(format!("row {}: '{field}' is not a number", i + 2)))?;
                if !v.is_finite() {
                    return Err(err(format!("row {}: {v} is not finite", i + 2)));
                }
                row[cols[c]] = v;
            }
            q.push(row);
        }
        if q.is_empty() {
            return Err(err("no rows".into()));
        }
        let times = (0..q.len()).map(|i| i as f64 / rate_hz).collect();
        Ok(Trajectory { times, q })
    }
}
