//! The training log (`log.csv`), the checkpoint and the summary of a run.

use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::RunDir;
use mtrnn_cells::TrainerState;
use pvrnn_core::{JointSpec, SoftmaxCode};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One row of `log.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// Epochs done.
    pub epoch: u64,
    /// Reconstruction term.
    pub recon: f64,
    /// Unweighted KL per layer.
    pub kl: Vec<f64>,
    /// Weighted KL per layer.
    pub kl_weighted: Vec<f64>,
    /// Loss.
    pub loss: f64,
    /// Closed-loop generation error (rad^2).
    pub gen_mse: f64,
    /// Wall seconds since the run started (summed over resumed sessions).
    pub elapsed_s: f64,
}

/// Checkpoint contents: the trainer state, the log so far and the identity of the run that
/// wrote it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(super) struct Checkpoint {
    pub(super) profile: String,
    pub(super) state: TrainerState,
    pub(super) log: Vec<LogRow>,
    pub(super) elapsed_s: f64,
    /// [`run_identity`] of the run; empty in a checkpoint written before it was recorded.
    pub(super) run_id: String,
}

/// A checkpoint as written before the run's identity was recorded (still loadable).
#[derive(Deserialize)]
struct LegacyCheckpoint {
    profile: String,
    state: TrainerState,
    log: Vec<LogRow>,
    elapsed_s: f64,
}

impl Checkpoint {
    /// Reads `checkpoint.bin`: the current layout, or the one without the run's identity
    /// (`run_id` then empty); the error is the current layout's.
    pub(super) fn load(path: &Path) -> Result<Self, Error> {
        match mtrnn_cells::model_file::load_checkpoint::<Self>(path) {
            Ok(c) => Ok(c),
            Err(e) => match mtrnn_cells::model_file::load_checkpoint::<LegacyCheckpoint>(path) {
                Ok(l) => Ok(Self {
                    profile: l.profile,
                    state: l.state,
                    log: l.log,
                    elapsed_s: l.elapsed_s,
                    run_id: String::new(),
                }),
                Err(_) => Err(e.into()),
            },
        }
    }
}

/// The identity of a training run: 16 hex digits of the 64-bit FNV-1a hash of its resolved
/// configuration (the `config_json` of the manifest: data set, labels, every training,
/// network and code setting) without what a resume may change (`train.epochs`) or rename (the
/// profile, whose `w` is in the network config).
pub(super) fn run_identity(config_json: &serde_json::Value) -> String {
    let mut v = config_json.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("profile");
    }
    if let Some(t) = v
        .get_mut("config")
        .and_then(|c| c.get_mut("train"))
        .and_then(|t| t.as_object_mut())
    {
        t.remove("epochs");
    }
    // serde_json's maps are sorted, so the text is canonical
    let text = v.to_string();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in text.as_bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// What a finished (or stopped) job reports.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// The run directory.
    pub dir: PathBuf,
    /// Epochs done.
    pub epoch: u64,
    /// The log rows.
    pub log: Vec<LogRow>,
    /// Whether all epochs are done.
    pub finished: bool,
    /// Final parameters (for tests comparing runs).
    pub params: Vec<f32>,
}

/// The softmax code of a data set's joints.
pub fn code_for(ds: &Dataset, dsoft_deg: f64, sigma: f64) -> Result<SoftmaxCode, Error> {
    let joints = ds
        .joint_names()
        .iter()
        .zip(ds.joint_limits())
        .map(|(n, (lo, hi))| JointSpec {
            name: n.to_string(),
            min: lo,
            max: hi,
        })
        .collect();
    Ok(SoftmaxCode::new(joints, dsoft_deg.to_radians(), sigma)?)
}

fn log_headers(layers: usize) -> Vec<String> {
    let mut h = vec!["epoch".to_string(), "recon".to_string()];
    for k in 0..layers {
        h.push(format!("kl_{k}"));
    }
    for k in 0..layers {
        h.push(format!("kl_weighted_{k}"));
    }
    h.extend(["loss", "gen_mse", "elapsed_s"].map(String::from));
    h
}

fn log_cells(r: &LogRow) -> Vec<String> {
    let mut c = vec![r.epoch.to_string(), format!("{:e}", r.recon)];
    c.extend(r.kl.iter().map(|v| format!("{v:e}")));
    c.extend(r.kl_weighted.iter().map(|v| format!("{v:e}")));
    c.push(format!("{:e}", r.loss));
    c.push(format!("{:e}", r.gen_mse));
    c.push(format!("{:.3}", r.elapsed_s));
    c
}

pub(super) fn write_log(run: &RunDir, layers: usize, log: &[LogRow]) -> Result<(), Error> {
    let h = log_headers(layers);
    let hr: Vec<&str> = h.iter().map(String::as_str).collect();
    run.write_csv("log.csv", &hr, log.iter().map(log_cells))?;
    Ok(())
}

/// Reads a `log.csv` written by a training job.
pub fn read_log(path: &Path) -> Result<Vec<LogRow>, Error> {
    let err = |why: String| Error::Parse {
        path: path.to_path_buf(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| err("empty log".into()))?
        .split(',')
        .collect();
    let layers = header
        .iter()
        .filter(|h| h.starts_with("kl_") && !h.starts_with("kl_w"))
        .count();
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let v: Vec<f64> = line
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| err(format!("line {}: {e}", i + 2)))?;
        if v.len() != header.len() {
            return Err(err(format!(
                "line {}: {} columns, header has {}",
                i + 2,
                v.len(),
                header.len()
            )));
        }
        rows.push(LogRow {
            epoch: v[0] as u64,
            recon: v[1],
            kl: v[2..2 + layers].to_vec(),
            kl_weighted: v[2 + layers..2 + 2 * layers].to_vec(),
            loss: v[2 + 2 * layers],
            gen_mse: v[3 + 2 * layers],
            elapsed_s: v[4 + 2 * layers],
        });
    }
    Ok(rows)
}
