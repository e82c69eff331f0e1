//! The two stages of a job: training one model (resumable) and the simulation study of one
//! cell.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::MultiProgress;

use super::manifest::{
    end_manifest, read_manifest, start_manifest, write_manifest, JobStatus, Stage, RESULTS,
};
use super::options::RunOptions;
use super::protocol::protocol_stage;
use super::results::{run_records, SimResults};
use crate::error::Error;
use crate::io::run::{write_csv_table, write_json_atomic};
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::jobs::train::{progress_bar, read_log, run_training, TrainJob, CONFIGURED_W};
use crate::studies::simulate::{pair_results, recordings, run_specs, sim_row, RunSpec};
use crate::sweep::grid::Cell;
use crate::sweep::JobError;

/// Outcome of a training stage.
pub(super) enum Trained {
    Skipped,
    Done,
    Stopped,
}

pub(super) fn train_stage(
    cell: &Cell,
    dir: &Path,
    opts: &RunOptions,
    mp: &MultiProgress,
) -> Result<Trained, JobError> {
    let prev = read_manifest(dir);
    let run = dir.join("run");
    if prev.as_ref().is_some_and(|m| m.status == JobStatus::Done) && run.join("model.bin").exists()
    {
        return Ok(Trained::Skipped);
    }
    let id = cell.train_id();
    let mut m = start_manifest(
        Stage::Train,
        &id,
        &id,
        BTreeMap::new(),
        cell.train_config(),
        prev.as_ref(),
    );
    write_manifest(dir, &m)?;
    let t0 = Instant::now();
    let mut outcome = Trained::Done;
    let result = (|| {
        let resume = run.join("checkpoint.bin").exists();
        if !resume && run.exists() {
            // started but interrupted before its first checkpoint: start again
            std::fs::remove_dir_all(&run).map_err(|source| JobError::Dir {
                path: run.clone(),
                source,
            })?;
        }
        let label = match &cell.profile {
            Some(p) => format!("{p} s{}", cell.train.train.seed),
            None => format!(
                "w={} s{}",
                cell.value_of("network.w"),
                cell.train.train.seed
            ),
        };
        let pb = mp.add(progress_bar(&label, cell.train.train.epochs));
        let r = run_training(TrainJob {
            profile: CONFIGURED_W.into(),
            dataset: PathBuf::from(&cell.dataset),
            out: run.clone(),
            config: cell.train.clone(),
            resume,
            stop_after: opts.stop_after_epochs,
            progress: Some(pb.clone()),
        });
        pb.finish_and_clear();
        mp.remove(&pb);
        let s = r.map_err(|e| JobError::Training {
            id: id.clone(),
            source: e.into(),
        })?;
        if !s.finished {
            outcome = Trained::Stopped;
        }
        Ok(())
    })();
    if matches!(outcome, Trained::Stopped) && result.is_ok() {
        // interrupted on purpose: stays running, resumes next time
        return Ok(Trained::Stopped);
    }
    end_manifest(dir, &mut m, t0, &result)?;
    result.map(|()| outcome)
}

/// Runs the simulation study of one trained model for one cell and writes its results.
pub(super) fn simulate_cell(
    cell: &Cell,
    tdir: &Path,
    dir: &Path,
    threads: usize,
) -> Result<(), JobError> {
    let run = tdir.join("run");
    let model = load_run_model(&run).map_err(Error::from)?;
    let ds = crate::data::dataset::Dataset::load(&cell.dataset).map_err(Error::from)?;
    check_model_fits(
        &model,
        &run.join("model.bin"),
        &ds,
        Path::new(&cell.dataset),
    )
    .map_err(Error::from)?;
    let recorded = recordings(&model, Path::new(&cell.dataset))?;
    let s = &cell.simulate;
    let pairs = s.intentions.pairs();
    let specs: Vec<RunSpec> = pairs
        .iter()
        .flat_map(|&(i, h)| {
            (0..s.seeds).map(move |k| RunSpec {
                profile: 0,
                intention: i,
                evidence: h,
                seed: s.seed_base + k,
            })
        })
        .collect();
    let sims = run_specs(
        &[&model],
        &[s.study_regressor()],
        &recorded,
        &specs,
        s.steps,
        s.preroll,
        threads,
        || {},
    )?;
    let res = pair_results(&sims, 0, &pairs, &recorded, s.preroll);
    let runs = run_records(&sims, &recorded, s.preroll);
    let (p_i, p_i_after) = sim_row(&res).unwrap_or((f64::NAN, f64::NAN));
    let train_final = read_log(&run.join("log.csv"))
        .ok()
        .and_then(|l| l.last().cloned());
    let (protocol, human_trials) = protocol_stage(cell, &model, threads)?;
    let results = SimResults {
        job_id: cell.job_id(),
        train_id: cell.train_id(),
        w: cell.w(),
        profile: cell.profile.clone(),
        train_seed: cell.train.train.seed,
        preroll: s.preroll,
        steps: s.steps,
        er_seeds: s.seeds,
        p_i,
        p_i_after,
        pairs: res,
        runs,
        train_final,
        protocol,
        human_trials,
    };
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    write_csv_table(
        &dir.join("pairs.csv"),
        &[
            "intention",
            "evidence",
            "seeds",
            "matched",
            "switched",
            "median_switch_step",
            "median_latency",
            "p_i",
            "p_i_after",
            "tail_mse",
        ],
        results.pairs.iter().map(|r| {
            vec![
                r.intention.clone(),
                r.evidence.clone(),
                r.seeds.to_string(),
                r.matched.to_string(),
                r.switched.to_string(),
                opt(r.median_switch_step),
                opt(r.median_latency),
                r.p_i.to_string(),
                r.p_i_after.to_string(),
                r.tail_mse.to_string(),
            ]
        }),
    )
    .map_err(Error::from)?;
    let opt_u = |v: Option<usize>| v.map_or(String::new(), |v| v.to_string());
    write_csv_table(
        &dir.join("runs.csv"),
        &[
            "intention",
            "evidence",
            "seed",
            "p_i",
            "p_i_after",
            "matched",
            "switch_step",
            "latency",
        ],
        results.runs.iter().map(|r| {
            vec![
                r.intention.clone(),
                r.evidence.clone(),
                r.seed.to_string(),
                r.p_i.to_string(),
                r.p_i_after.to_string(),
                r.matched.to_string(),
                opt_u(r.switch_step),
                opt_u(r.latency),
            ]
        }),
    )
    .map_err(Error::from)?;
    write_json_atomic(&dir.join(RESULTS), &results).map_err(|e| JobError::Study(e.into()))
}
