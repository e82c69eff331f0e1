//! Running a shard: one unit (a training and its simulate jobs) at a time per worker, the
//! report, and the status of an output directory.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::manifest::{
    end_manifest, read_manifest, sim_dir, start_manifest, train_dir, write_manifest, JobStatus,
    Stage, SweepIndex, RESULTS, SWEEP_FILE,
};
use super::options::{shard_train_ids, RunOptions};
use super::stages::{simulate_cell, train_stage, Trained};
use crate::io::run::write_json_atomic;
use crate::jobs::pool::par_map;
use crate::sweep::grid::{Cell, Grid};
use crate::sweep::{JobError, SweepError};

/// What a shard did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunReport {
    /// Jobs (simulate) in the shard.
    pub jobs: usize,
    /// Trainings in the shard.
    pub trainings: usize,
    /// Trainings run to the end in this call.
    pub trained: usize,
    /// Trainings already done.
    pub train_skipped: usize,
    /// Simulate jobs run in this call.
    pub simulated: usize,
    /// Simulate jobs already done.
    pub sim_skipped: usize,
    /// Simulate jobs waiting for an interrupted training.
    pub pending: usize,
    /// Failed jobs: id and error.
    pub failed: Vec<(String, String)>,
    /// Wall seconds.
    pub wall_s: f64,
}

#[derive(Default)]
struct UnitOutcome {
    trained: usize,
    train_skipped: usize,
    simulated: usize,
    sim_skipped: usize,
    pending: usize,
    failed: Vec<(String, String)>,
}

/// One training and its simulate jobs.
fn run_unit(
    cells: &[&Cell],
    opts: &RunOptions,
    keys: &[String],
    mp: &MultiProgress,
    bar: &ProgressBar,
    threads: usize,
) -> UnitOutcome {
    let mut o = UnitOutcome::default();
    let Some(first) = cells.first() else {
        return o;
    };
    if crate::io::signals::received().is_some() {
        // SIGINT/SIGTERM: start nothing new; the next run does it
        o.pending += cells.len();
        return o;
    }
    let tid = first.train_id();
    let tdir = train_dir(&opts.out, &tid);
    let values = |c: &Cell| -> BTreeMap<String, String> {
        keys.iter().map(|k| (k.clone(), c.value_of(k))).collect()
    };
    let trained = train_stage(first, &tdir, opts, mp);
    bar.inc(1);
    let fail_all = |o: &mut UnitOutcome, why: Arc<JobError>| {
        for c in cells {
            let dir = sim_dir(&opts.out, &c.job_id());
            let prev = read_manifest(&dir);
            if prev.as_ref().is_some_and(|m| m.status == JobStatus::Done) {
                o.sim_skipped += 1;
                continue;
            }
            let mut m = start_manifest(
                Stage::Simulate,
                &c.job_id(),
                &tid,
                values(c),
                c.config(),
                prev.as_ref(),
            );
            let r = Err(JobError::TrainingFailed(Arc::clone(&why)));
            let _ = end_manifest(&dir, &mut m, Instant::now(), &r);
            if let Err(e) = r {
                o.failed.push((c.job_id(), e.to_string()));
            }
            bar.inc(1);
        }
    };
    match trained {
        Err(_) if crate::io::signals::received().is_some() => {
            // interrupted: the training checkpointed; its jobs wait for the next run
            o.pending += cells.len();
            bar.inc(cells.len() as u64);
            return o;
        }
        Err(e) => {
            o.failed.push((tid.clone(), e.to_string()));
            fail_all(&mut o, Arc::new(e));
            return o;
        }
        Ok(Trained::Stopped) => {
            o.pending += cells.len();
            bar.inc(cells.len() as u64);
            return o;
        }
        Ok(Trained::Skipped) => o.train_skipped += 1,
        Ok(Trained::Done) => o.trained += 1,
    }
    for c in cells {
        if crate::io::signals::received().is_some() {
            o.pending += 1;
            continue;
        }
        let id = c.job_id();
        let dir = sim_dir(&opts.out, &id);
        let prev = read_manifest(&dir);
        if prev.as_ref().is_some_and(|m| m.status == JobStatus::Done) && dir.join(RESULTS).exists()
        {
            o.sim_skipped += 1;
            bar.inc(1);
            continue;
        }
        let mut m = start_manifest(
            Stage::Simulate,
            &id,
            &tid,
            values(c),
            c.config(),
            prev.as_ref(),
        );
        if let Err(e) = write_manifest(&dir, &m) {
            o.failed.push((id, e.to_string()));
            bar.inc(1);
            continue;
        }
        let t0 = Instant::now();
        let r = simulate_cell(c, &tdir, &dir, threads);
        if let Err(e) = end_manifest(&dir, &mut m, t0, &r) {
            o.failed.push((id.clone(), e.to_string()));
        }
        match r {
            Ok(()) => o.simulated += 1,
            Err(e) => o.failed.push((id, e.to_string())),
        }
        bar.set_message(format!(
            "sim {} preroll {}",
            c.profile
                .clone()
                .unwrap_or_else(|| format!("w={}", c.value_of("network.w"))),
            c.simulate.preroll
        ));
        bar.inc(1);
    }
    o
}

/// Runs the jobs of shard `opts.shard` of `grid` into `opts.out` (see the module docs) and
/// writes `sweep.json` and `grid.toml`. Failed jobs are in the report, not an error; errors are
/// for the sweep itself (unwritable output directory).
pub fn run_grid(grid: &Grid, opts: &RunOptions) -> Result<RunReport, SweepError> {
    let t0 = Instant::now();
    let io = |p: &Path, e: &dyn std::fmt::Display| SweepError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    if opts.jobs == 0 || opts.jobs > 1024 {
        return Err(SweepError::Option {
            option: "--jobs",
            value: opts.jobs.to_string(),
            why: "must be in 1..=1024",
        });
    }
    let (si, sn) = opts.shard;
    if sn == 0 || si >= sn {
        return Err(SweepError::Option {
            option: "shard",
            value: format!("{si}/{sn}"),
            why: "expected 0 <= I < N",
        });
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| io(&opts.out, &e))?;
    let index = SweepIndex::of(grid);
    index.check_replaces(&opts.out)?;
    let p = opts.out.join(SWEEP_FILE);
    write_json_atomic(&p, &index).map_err(|e| io(&p, &e))?;
    if let Ok(text) = std::fs::read(&grid.path) {
        let p = opts.out.join("grid.toml");
        crate::io::atomic::write_atomic(&p, &text).map_err(|e| io(&p, &e))?;
    }
    let keys = grid.keys();
    let shard_ids = shard_train_ids(grid, opts.shard);
    let mut by_train: BTreeMap<String, Vec<&Cell>> = BTreeMap::new();
    for c in &grid.cells {
        let tid = c.train_id();
        if shard_ids.binary_search(&tid).is_ok() {
            by_train.entry(tid).or_default().push(c);
        }
    }
    let units: Vec<Vec<&Cell>> = by_train.into_values().collect();
    let n_jobs: usize = units.iter().map(Vec::len).sum();
    let mp = if opts.progress {
        MultiProgress::new()
    } else {
        MultiProgress::with_draw_target(ProgressDrawTarget::hidden())
    };
    let bar = mp.add(ProgressBar::new((units.len() + n_jobs) as u64));
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "sweep {si}/{sn} [{{bar:30}}] {{pos}}/{{len}} stages ({} trainings, {n_jobs} jobs) {{elapsed}} eta {{eta}} {{msg}}",
            units.len()
        ))
?
        .progress_chars("=> "),
    );
    let threads = (opts.jobs / units.len().max(1)).max(1);
    let outcomes = par_map(
        &units,
        opts.jobs,
        |cells| {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                run_unit(cells, opts, &keys, &mp, &bar, threads)
            }));
            Ok(r.unwrap_or_else(|p| {
                let why = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "panic".into());
                UnitOutcome {
                    failed: cells
                        .iter()
                        .map(|c| (c.job_id(), format!("panicked: {why}")))
                        .collect(),
                    ..UnitOutcome::default()
                }
            }))
        },
        || {},
    )?;
    bar.finish_and_clear();
    let mut rep = RunReport {
        jobs: n_jobs,
        trainings: units.len(),
        ..RunReport::default()
    };
    for o in outcomes {
        rep.trained += o.trained;
        rep.train_skipped += o.train_skipped;
        rep.simulated += o.simulated;
        rep.sim_skipped += o.sim_skipped;
        rep.pending += o.pending;
        rep.failed.extend(o.failed);
    }
    rep.wall_s = t0.elapsed().as_secs_f64();
    Ok(rep)
}

/// Counts of a directory's jobs by stage and status (`sweep status`): done, running, failed,
/// missing, against `sweep.json`.
pub fn status(out: &Path) -> Result<String, SweepError> {
    let index = SweepIndex::load(out)?;
    let mut trains: Vec<&str> = index.jobs.iter().map(|j| j.train_id.as_str()).collect();
    trains.sort_unstable();
    trains.dedup();
    let count = |dirs: Vec<PathBuf>| {
        let mut c = [0usize; 4];
        for d in dirs {
            match read_manifest(&d).map(|m| m.status) {
                Some(JobStatus::Done) => c[0] += 1,
                Some(JobStatus::Running) => c[1] += 1,
                Some(JobStatus::Failed) => c[2] += 1,
                None => c[3] += 1,
            }
        }
        c
    };
    let t = count(trains.iter().map(|id| train_dir(out, id)).collect());
    let s = count(index.jobs.iter().map(|j| sim_dir(out, &j.job_id)).collect());
    Ok(format!(
        "{}: grid {}\n| stage | done | running | failed | missing |\n|---|---|---|---|---|\n\
         | train | {} | {} | {} | {} |\n| simulate | {} | {} | {} | {} |",
        out.display(),
        index.grid,
        t[0],
        t[1],
        t[2],
        t[3],
        s[0],
        s[1],
        s[2],
        s[3]
    ))
}
