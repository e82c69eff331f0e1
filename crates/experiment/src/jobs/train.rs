//! Training jobs: the three cognitive profiles of the paper trained on a data set, with a run
//! directory, a CSV log, checkpoints, exact resume and a progress bar (spec section 3).

use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::{RunDir, RunError};
use crate::paper::profile_w;
use indicatif::{ProgressBar, ProgressStyle};
use mtrnn_cells::model_file::{load_checkpoint, save_checkpoint};
use mtrnn_cells::{NetworkConfig, TrainConfig, TrainError, Trainer, TrainerState};
use pvrnn_core::{JointSpec, SoftmaxCode};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The profile name of a job that keeps the `w` of its config's layers (sweeps over `w`).
pub const CONFIGURED_W: &str = "custom";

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
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// The layer meta-priors of a config file that a profile of meta-prior `w` replaces: one note
/// per `network.layers[k].w` that the file sets to another value (the profile sets `w` for
/// every layer, [`crate::paper::PROFILES`]). The command line prints them, and the run's manifest records the
/// `w` used; a job of profile [`CONFIGURED_W`] (sweeps) keeps the layers' `w` instead.
pub fn profile_w_overrides(path: &Path, w: f64) -> Result<Vec<String>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let value: toml::Value = toml::from_str(&text).map_err(|e| Error::Config {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let notes = value
        .get("network")
        .and_then(|n| n.get("layers"))
        .and_then(|l| l.as_array())
        .map(|layers| {
            layers
                .iter()
                .enumerate()
                .filter_map(|(k, l)| {
                    let set = l
                        .get("w")
                        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))?;
                    (set != w).then(|| {
                        format!(
                            "{}: network.layers[{k}].w = {set} is replaced by the profile's w = \
                             {w} (train other values of w with a sweep, docs/sweeps.md)",
                            path.display()
                        )
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(notes)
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

fn write_log(run: &RunDir, layers: usize, log: &[LogRow]) -> Result<(), Error> {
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

/// The keys (dotted paths) where two JSON configurations differ, each as
/// `key: old -> new`; numbers are equal within 1e-12 relative (JSON round trips).
fn config_differences(old: &serde_json::Value, new: &serde_json::Value, key: &str) -> Vec<String> {
    use serde_json::Value;
    let sub = |k: &str| {
        if key.is_empty() {
            k.to_owned()
        } else {
            format!("{key}.{k}")
        }
    };
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter()
                .flat_map(|k| {
                    let none = Value::Null;
                    match (a.get(k), b.get(k)) {
                        (Some(x), Some(y)) => config_differences(x, y, &sub(k)),
                        (x, y) => vec![format!(
                            "{}: {} -> {}",
                            sub(k),
                            x.unwrap_or(&none),
                            y.unwrap_or(&none)
                        )],
                    }
                })
                .collect()
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => a
            .iter()
            .zip(b)
            .enumerate()
            .flat_map(|(i, (x, y))| config_differences(x, y, &format!("{key}[{i}]")))
            .collect(),
        (Value::Number(a), Value::Number(b)) => {
            let (x, y) = (
                a.as_f64().unwrap_or(f64::NAN),
                b.as_f64().unwrap_or(f64::NAN),
            );
            if a == b || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()) {
                Vec::new()
            } else {
                vec![format!("{key}: {a} -> {b}")]
            }
        }
        (a, b) if a == b => Vec::new(),
        (a, b) => vec![format!("{key}: {a} -> {b}")],
    }
}

/// Environment variable: the longest wall time between two checkpoints, seconds (default
/// [`CHECKPOINT_SECONDS`]); an interrupted run loses at most this much work.
pub const CHECKPOINT_SECONDS_ENV: &str = "PVRNN_CHECKPOINT_SECONDS";

/// The default longest wall time between two checkpoints, seconds.
pub const CHECKPOINT_SECONDS: f64 = 30.0;

fn checkpoint_interval() -> std::time::Duration {
    let secs = std::env::var(CHECKPOINT_SECONDS_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| v.is_finite() && *v >= 0.0)
        .unwrap_or(CHECKPOINT_SECONDS);
    std::time::Duration::from_secs_f64(secs.min(1e9))
}

/// The first non-finite loss term of an epoch, with its value.
fn non_finite_term(t: &pvrnn_core::LossTerms) -> (String, f64) {
    if !t.recon.is_finite() {
        return ("recon".into(), t.recon);
    }
    for (k, v) in t.kl.iter().enumerate() {
        if !v.is_finite() {
            return (format!("kl_{k}"), *v);
        }
    }
    ("loss".into(), t.total)
}

/// Runs (or resumes) one training job to the end, or to `stop_after` epochs.
///
/// Robustness (docs/reliability.md): the run directory is locked for the job's life
/// ([`crate::io::run::RunLock`]) and temporary files of an interrupted write are removed; a resume
/// whose configuration differs from the run's is refused, except for `train.epochs`, whose
/// change is recorded in the manifest; `--resume` on a run interrupted before its first
/// checkpoint starts it again; a checkpoint is written at least every
/// [`CHECKPOINT_SECONDS`] of wall time; the first non-finite loss stops the job
/// ([`Error::Diverged`]) and keeps the last finite checkpoint.
/// The profile [`CONFIGURED_W`] keeps the `w` of the config's layers; any other profile name
/// sets both layers' `w` to the profile's ([`profile_w`]).
pub fn run_training(job: TrainJob) -> Result<TrainSummary, Error> {
    let mut cfg = job.config.clone();
    if job.profile != CONFIGURED_W {
        let w = profile_w(&job.profile).ok_or_else(|| Error::Profile(job.profile.clone()))?;
        for l in &mut cfg.network.layers {
            l.w = w;
        }
    }
    let ds = Dataset::load(&job.dataset)?;
    cfg.train.validate().map_err(TrainError::Config)?;
    cfg.network
        .validate()
        .map_err(|e| TrainError::Config(e.to_string()))?;
    if cfg.dsoft_deg.is_finite() && cfg.dsoft_deg > 0.0 {
        let units =
            crate::io::memory::softmax_units(&ds.joint_limits(), cfg.dsoft_deg.to_radians());
        let widths: Vec<usize> = cfg.network.layers.iter().map(|l| l.d).collect();
        crate::io::memory::check(
            || {
                format!(
                    "training {}: {} sequences x {} steps, {units} softmax units (dsoft_deg {} \
                     over the joint limits of {}), layer widths d = {widths:?}",
                    job.out.display(),
                    ds.sequences.len(),
                    ds.steps(),
                    cfg.dsoft_deg,
                    job.dataset.display()
                )
            },
            crate::io::memory::training_bytes(
                &cfg.network,
                units,
                ds.sequences.len(),
                ds.steps(),
                ds.n_joints(),
            ),
        )?;
    }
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
    std::fs::create_dir_all(&job.out).map_err(|source| RunError::Io {
        path: job.out.clone(),
        source,
    })?;
    let _lock = crate::io::run::RunLock::acquire(&job.out)?;
    crate::io::run::clean_temporaries(&job.out)?;
    let manifest_path = job.out.join(crate::io::run::MANIFEST_FILE);
    if job.resume && !ck_path.exists() && manifest_path.exists() {
        // Interrupted before its first checkpoint: nothing to continue, start again.
        if RunDir::is_finished(&job.out) {
            return Err(Error::RunState {
                dir: job.out.clone(),
                why: "the run is finished but has no checkpoint.bin; cannot resume it (choose \
                      another --out to train again)"
                    .into(),
            });
        }
        for f in [crate::io::run::MANIFEST_FILE, "log.csv"] {
            let p = job.out.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|source| RunError::Io { path: p, source })?;
            }
        }
    }
    let mut last_checkpoint: Option<u64> = None;
    let (run, mut log, mut elapsed0) = if job.resume && ck_path.exists() {
        let mut run = RunDir::open(&job.out)?;
        let ck: Checkpoint = load_checkpoint(&ck_path)?;
        // A profile's checkpoint continues under `custom` with the same w (a sweep adopting
        // a profile run), and vice versa is refused: the custom w is not recorded.
        let same_w =
            profile_w(&ck.profile).is_some_and(|w| cfg.network.layers.iter().all(|l| l.w == w));
        if ck.profile != job.profile && !(job.profile == CONFIGURED_W && same_w) {
            return Err(Error::Value {
                what: ck_path.display().to_string(),
                why: format!(
                    "checkpoint is of profile '{}', not '{}'",
                    ck.profile, job.profile
                ),
            });
        }
        // The whole resolved configuration must be the run's (the profile is checked above);
        // only more or fewer epochs are accepted, and recorded.
        let mut recorded = run.manifest().config.clone();
        let mut now = config_json.clone();
        for v in [&mut recorded, &mut now] {
            if let Some(o) = v.as_object_mut() {
                o.remove("profile");
            }
        }
        let diffs = config_differences(&recorded, &now, "");
        let (epochs_changes, others): (Vec<String>, Vec<String>) = diffs
            .into_iter()
            .partition(|d| d.starts_with("config.train.epochs:"));
        if !others.is_empty() {
            return Err(Error::ResumeMismatch {
                dir: job.out.clone(),
                differences: others,
            });
        }
        last_checkpoint = Some(ck.state.epoch);
        let ck_epoch = ck.state.epoch;
        trainer.restore(ck.state)?;
        if let Some(d) = epochs_changes.first() {
            let mut new_config = config_json.clone();
            if let (Some(n), Some(o)) = (
                new_config.as_object_mut(),
                run.manifest().config.get("profile"),
            ) {
                n.insert("profile".into(), o.clone());
            }
            run.record_change(new_config, &format!("resumed at epoch {ck_epoch} with {d}"))?;
        }
        (run, ck.log, ck.elapsed_s)
    } else {
        if job.out.join("manifest.json").exists() {
            return Err(Error::RunState {
                dir: job.out.clone(),
                why: "a run is already there; pass --resume to continue it or choose another --out"
                    .into(),
            });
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
    let interval = checkpoint_interval();
    let mut last_save = Instant::now();
    let mut done_here = 0u64;
    let eval_seed = cfg.train.seed ^ 0x005E_ED0F_E7A1_u64;
    while trainer.epoch < cfg.train.epochs {
        if job.stop_after.is_some_and(|n| done_here >= n) {
            break;
        }
        let loss = trainer.epoch();
        done_here += 1;
        let e = trainer.epoch;
        if !loss.is_finite() {
            let (term, value) = non_finite_term(&trainer.terms());
            return Err(Error::Diverged {
                dir: job.out.clone(),
                epoch: e,
                term,
                value,
                loss,
                last_checkpoint,
            });
        }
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
        if e % cfg.train.checkpoint_every == 0
            || e == cfg.train.epochs
            || last_save.elapsed() >= interval
        {
            if let Some(bad) = trainer
                .net
                .params()
                .iter()
                .chain(&trainer.a.data)
                .find(|v| !v.is_finite())
            {
                return Err(Error::Diverged {
                    dir: job.out.clone(),
                    epoch: e,
                    term: "parameters".into(),
                    value: f64::from(*bad),
                    loss,
                    last_checkpoint,
                });
            }
            let ck = Checkpoint {
                profile: job.profile.clone(),
                state: trainer.state(),
                log: log.clone(),
                elapsed_s: elapsed0 + start.elapsed().as_secs_f64(),
            };
            save_checkpoint(&ck_path, &ck)?;
            write_log(&run, layers, &log)?;
            last_checkpoint = Some(e);
            last_save = Instant::now();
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
        params: trainer.net.into_parts().2,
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

/// Trains each of `profiles` into `runs/train-<profile>` on the worker pool, one worker per
/// profile (`cargo xtask train --all`, `reproduce`). A failing profile does not stop the
/// others: the result of every profile is returned, in order. With `progress`, each job adds
/// its bar to it.
pub fn train_profiles(
    profiles: &[String],
    dataset: &Path,
    runs: &Path,
    config: &TrainFile,
    resume: bool,
    progress: Option<&indicatif::MultiProgress>,
) -> Result<Vec<Result<TrainSummary, Error>>, Error> {
    crate::jobs::pool::par_map(
        profiles,
        profiles.len(),
        |p| {
            Ok(run_training(TrainJob {
                profile: p.clone(),
                dataset: dataset.to_path_buf(),
                out: runs.join(format!("train-{p}")),
                config: config.clone(),
                resume,
                stop_after: None,
                progress: progress.map(|mp| mp.add(progress_bar(p, config.train.epochs))),
            }))
        },
        || {},
    )
}
