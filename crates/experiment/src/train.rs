//! Training jobs: the three cognitive profiles of the paper trained on a data set, with a run
//! directory, a CSV log, checkpoints, exact resume and a progress bar (spec section 3).

use crate::dataset::{Dataset, DatasetError};
use crate::run::{RunDir, RunError};
use indicatif::{ProgressBar, ProgressStyle};
use mtrnn_cells::model_file::{load_checkpoint, save_checkpoint, ModelFileError};
use mtrnn_cells::{NetworkConfig, TrainConfig, TrainError, Trainer, TrainerState};
use pvrnn_core::{JointSpec, SoftmaxCode};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's three profiles (spec section 3): the meta-prior `w` of both layers.
pub const PROFILES: [(&str, f64); 3] = [("rigid", 0.01), ("mod", 0.001), ("flex", 0.0001)];

/// The profile name of a job that keeps the `w` of its config's layers (sweeps over `w`).
pub const CONFIGURED_W: &str = "custom";

/// The meta-prior of a profile name (`rigid`, `mod`/`moderate`, `flex`/`flexible`).
pub fn profile_w(name: &str) -> Option<f64> {
    match name {
        "rigid" => Some(0.01),
        "mod" | "moderate" => Some(0.001),
        "flex" | "flexible" => Some(0.0001),
        _ => None,
    }
}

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
    /// Reads a TOML config; missing keys keep their defaults, unknown keys are errors.
    pub fn load(path: &Path) -> Result<Self, JobError> {
        let text = std::fs::read_to_string(path).map_err(|e| JobError::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        toml::from_str(&text).map_err(|e| JobError::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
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

/// Errors of a training job; each names the file or key.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The data set failed to load.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Training could not be set up.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The run directory could not be written.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A checkpoint or model file failed.
    #[error(transparent)]
    File(#[from] ModelFileError),
    /// A config file is malformed or a value out of range.
    #[error("{path}: {message}")]
    Config {
        /// The config file.
        path: PathBuf,
        /// What went wrong: the read or parse error, or the value out of range.
        message: String,
    },
    /// A model does not fit a data set (other joints, order or limits).
    #[error("{}: does not fit the data set {}: {reason}", .model.display(), .dataset.display())]
    Mismatch {
        /// The model file.
        model: PathBuf,
        /// The data-set directory.
        dataset: PathBuf,
        /// The first difference.
        reason: String,
    },
    /// Anything else, with its context.
    #[error("{0}")]
    Other(String),
}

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

/// Checkpoint contents: the trainer state and the log so far.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Checkpoint {
    profile: String,
    state: TrainerState,
    log: Vec<LogRow>,
    elapsed_s: f64,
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
pub fn code_for(ds: &Dataset, dsoft_deg: f64, sigma: f64) -> Result<SoftmaxCode, JobError> {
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
    SoftmaxCode::new(joints, dsoft_deg.to_radians(), sigma)
        .map_err(|e| JobError::Other(format!("softmax code: {e}")))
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

fn write_log(run: &RunDir, layers: usize, log: &[LogRow]) -> Result<(), JobError> {
    let h = log_headers(layers);
    let hr: Vec<&str> = h.iter().map(String::as_str).collect();
    run.write_csv("log.csv", &hr, log.iter().map(log_cells))?;
    Ok(())
}

/// Reads a `log.csv` written by a training job.
pub fn read_log(path: &Path) -> Result<Vec<LogRow>, JobError> {
    let err = |m: String| JobError::Other(format!("{}: {m}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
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

/// Runs (or resumes) one training job to the end, or to `stop_after` epochs.
/// The profile [`CONFIGURED_W`] keeps the `w` of the config's layers; any other profile name
/// sets both layers' `w` to the profile's ([`profile_w`]).
pub fn run_training(job: TrainJob) -> Result<TrainSummary, JobError> {
    let mut cfg = job.config.clone();
    if job.profile != CONFIGURED_W {
        let w = profile_w(&job.profile).ok_or_else(|| {
            JobError::Other(format!(
                "unknown profile '{}': expected rigid, mod or flex",
                job.profile
            ))
        })?;
        for l in &mut cfg.network.layers {
            l.w = w;
        }
    }
    let ds = Dataset::load(&job.dataset)?;
    let code = code_for(&ds, cfg.dsoft_deg, cfg.sigma)?;
    let labels: Vec<String> = ds.labels().iter().map(|s| s.to_string()).collect();
    let postures: Vec<Vec<f64>> = labels
        .iter()
        .map(|l| {
            ds.sequence(l)
                .expect("label from the data set")
                .values()
                .to_vec()
        })
        .collect();
    let mut trainer = Trainer::new(cfg.network.clone(), code, postures, cfg.train.clone())?;
    let ck_path = job.out.join("checkpoint.bin");
    let layers = cfg.network.layers.len();
    let config_json = serde_json::json!({
        "profile": job.profile,
        "dataset": job.dataset,
        "config": cfg,
        "labels": labels,
    });
    let (run, mut log, mut elapsed0) = if job.resume && ck_path.exists() {
        let run = RunDir::open(&job.out)?;
        let ck: Checkpoint = load_checkpoint(&ck_path)?;
        // A profile's checkpoint continues under `custom` with the same w (a sweep adopting
        // a profile run), and vice versa is refused: the custom w is not recorded.
        let same_w =
            profile_w(&ck.profile).is_some_and(|w| cfg.network.layers.iter().all(|l| l.w == w));
        if ck.profile != job.profile && !(job.profile == CONFIGURED_W && same_w) {
            return Err(JobError::Other(format!(
                "{}: checkpoint is of profile '{}', not '{}'",
                ck_path.display(),
                ck.profile,
                job.profile
            )));
        }
        trainer.restore(ck.state)?;
        (run, ck.log, ck.elapsed_s)
    } else {
        if job.out.join("manifest.json").exists() {
            return Err(JobError::Other(format!(
                "{}: a run is already there; pass --resume to continue it or choose another --out",
                job.out.display()
            )));
        }
        (
            RunDir::create(&job.out, config_json, cfg.train.seed)?,
            Vec::new(),
            0.0,
        )
    };
    let pb = job.progress.clone().unwrap_or_else(ProgressBar::hidden);
    pb.set_length(cfg.train.epochs);
    pb.set_position(trainer.epoch);
    let start = Instant::now();
    let mut done_here = 0u64;
    let eval_seed = cfg.train.seed ^ 0x005E_ED0F_E7A1_u64;
    while trainer.epoch < cfg.train.epochs {
        if job.stop_after.is_some_and(|n| done_here >= n) {
            break;
        }
        trainer.epoch();
        done_here += 1;
        let e = trainer.epoch;
        if e % cfg.train.log_every == 0 || e == cfg.train.epochs {
            let t = trainer.terms();
            let row = LogRow {
                epoch: e,
                recon: t.recon,
                kl: t.kl.clone(),
                kl_weighted: t.kl_weighted.clone(),
                loss: t.total,
                gen_mse: trainer.generation_error(eval_seed),
                elapsed_s: elapsed0 + start.elapsed().as_secs_f64(),
            };
            pb.set_message(format!("loss {:.4} gen {:.2e}", row.loss, row.gen_mse));
            log.push(row);
        }
        if e % cfg.train.checkpoint_every == 0 || e == cfg.train.epochs {
            let ck = Checkpoint {
                profile: job.profile.clone(),
                state: trainer.state(),
                log: log.clone(),
                elapsed_s: elapsed0 + start.elapsed().as_secs_f64(),
            };
            save_checkpoint(&ck_path, &ck)?;
            write_log(&run, layers, &log)?;
        }
        pb.set_position(e);
    }
    elapsed0 += start.elapsed().as_secs_f64();
    let finished = trainer.epoch >= cfg.train.epochs;
    write_log(&run, layers, &log)?;
    if finished {
        mtrnn_cells::model_file::save_model(
            job.out.join("model.bin"),
            &trainer.net,
            &trainer.a,
            &labels,
        )?;
        let mut run = run;
        run.write_json(
            "summary.json",
            &serde_json::json!({
                "epochs": trainer.epoch,
                "wall_seconds": elapsed0,
                "final": log.last(),
                "clamped_angles": trainer.encode_stats.clamped,
            }),
        )?;
        run.finish()?;
        pb.finish_with_message("done");
    }
    Ok(TrainSummary {
        dir: job.out,
        epoch: trainer.epoch,
        log,
        finished,
        params: trainer.net.params.clone(),
    })
}

/// A progress bar in the project's style for a training job.
pub fn progress_bar(profile: &str, epochs: u64) -> ProgressBar {
    let pb = ProgressBar::new(epochs);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>6} [{bar:40}] {pos}/{len} epochs {elapsed_precise} eta {eta} {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_prefix(profile.to_string());
    pb
}
