//! Running a training: checkpoints, resume, the progress bar, and the three profiles.

use super::config::{config_differences, TrainJob, CONFIGURED_W};
use super::log::{code_for, run_identity, write_log, Checkpoint, LogRow, TrainSummary};
use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::{RunDir, RunError};
use crate::paper::profile_w;
use indicatif::{ProgressBar, ProgressStyle};
use mtrnn_cells::model_file::save_checkpoint;
use mtrnn_cells::Trainer;
use std::time::Instant;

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

/// Whether every parameter and a-variable is finite (checked before a checkpoint).
/// Saves the checkpoint of `trainer` now (`checkpoint.bin`) and the log beside it: the one
/// save of the periodic checkpoints and of an interrupt.
#[allow(clippy::too_many_arguments)]
fn checkpoint(
    job: &TrainJob,
    trainer: &Trainer,
    log: &[LogRow],
    elapsed_s: f64,
    run_id: &str,
    ck_path: &std::path::Path,
    run: &RunDir,
    layers: usize,
) -> Result<(), Error> {
    let ck = Checkpoint {
        profile: job.profile.clone(),
        state: trainer.state(),
        log: log.to_vec(),
        elapsed_s,
        run_id: run_id.to_string(),
    };
    save_checkpoint(ck_path, &ck)?;
    write_log(run, layers, log)
}

fn params_finite(trainer: &Trainer) -> bool {
    trainer
        .net
        .params()
        .iter()
        .chain(&trainer.a.data)
        .all(|v| v.is_finite())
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
/// ([`Error::Diverged`]) and keeps the last finite checkpoint; a SIGINT or SIGTERM
/// ([`crate::io::signals`]) writes a checkpoint and stops it ([`Error::Interrupted`]).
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
    cfg.train.check()?;
    cfg.network.validate().map_err(|e| e.within("network"))?;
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
    let run_id = run_identity(&config_json);
    if let Some(sig) = crate::io::signals::received() {
        return Err(Error::Interrupted {
            dir: job.out.clone(),
            signal: crate::io::signals::name(sig),
            epoch: 0,
            last_checkpoint: None,
        });
    }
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
                      another run directory, `train --runs DIR`, to train again)"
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
        let ck = Checkpoint::load(&ck_path)?;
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
        // The checkpoint must be this run's (not one copied from a run of another seed, data
        // set or config); one without an identity (older files) has only the checks above and
        // the tensor sizes (`restore`).
        if !ck.run_id.is_empty() && ck.run_id != run_id {
            return Err(Error::Value {
                what: ck_path.display().to_string(),
                why: format!(
                    "this checkpoint is of another run (run identity {}; this run's is \
                     {run_id}: another seed, data set or configuration); resume with the \
                     checkpoint of this run, or start again without --resume in a new directory",
                    ck.run_id
                ),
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
                why: "a run is already there; pass --resume to continue it, or train into another \
                      directory (`train --runs DIR`)"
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
        if let Some(sig) = crate::io::signals::received() {
            // SIGINT/SIGTERM: checkpoint what was done, then let the lock go (on return)
            let e = trainer.epoch;
            if e > 0 && last_checkpoint != Some(e) && params_finite(&trainer) {
                let elapsed_s = elapsed0 + start.elapsed().as_secs_f64();
                checkpoint(
                    &job, &trainer, &log, elapsed_s, &run_id, &ck_path, &run, layers,
                )?;
                last_checkpoint = Some(e);
            }
            return Err(Error::Interrupted {
                dir: job.out.clone(),
                signal: crate::io::signals::name(sig),
                epoch: e,
                last_checkpoint,
            });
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
            let elapsed_s = elapsed0 + start.elapsed().as_secs_f64();
            checkpoint(
                &job, &trainer, &log, elapsed_s, &run_id, &ck_path, &run, layers,
            )?;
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
