//! Running a sweep: the jobs of one shard, K at a time, each training once per training
//! config and then its simulation-study jobs. Idempotent: a job whose manifest says `done` is
//! skipped, an interrupted training resumes from its checkpoint
//! ([`crate::jobs::train::run_training`]), a failed job is recorded with its error and does not stop
//! the others.
//!
//! Layout of the output directory:
//!
//! ```text
//! OUT/sweep.json              the grid's jobs: ids, training ids, key values
//! OUT/grid.toml               a copy of the grid file
//! OUT/train/<train_id>/       manifest.json, run/ (the training run: model.bin, log.csv, ...)
//! OUT/sim/<job_id>/           manifest.json, results.json, pairs.csv, runs.csv
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::grid::{Cell, Grid};
use super::SweepError;
use crate::io::run::{git_state, hostname, rfc3339_utc, write_csv_table, write_json_atomic};
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::jobs::pool::par_map;
use crate::jobs::train::{progress_bar, read_log, run_training, LogRow, TrainJob, CONFIGURED_W};
use crate::studies::simulate::{
    measure, nearest_primitive, pair_results, recordings, run_specs, sim_row, PairResult, RunSpec,
    SimRun, EVIDENCE,
};

/// File name of a job's manifest.
pub const MANIFEST: &str = "manifest.json";
/// File name of the sweep's job index.
pub const SWEEP_FILE: &str = "sweep.json";
/// File name of a simulate job's results.
pub const RESULTS: &str = "results.json";

/// How to run a shard.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The output directory.
    pub out: PathBuf,
    /// Jobs at a time (worker threads).
    pub jobs: usize,
    /// This shard `(index, count)`, `0 <= index < count`.
    pub shard: (usize, usize),
    /// Draw progress bars on stderr.
    pub progress: bool,
    /// Stop every training after this many epochs of this call (simulates an interruption).
    pub stop_after_epochs: Option<u64>,
}

impl RunOptions {
    /// Defaults: [`default_jobs`] workers, the whole grid (shard 0 of 1), progress shown.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            jobs: default_jobs(),
            shard: (0, 1),
            progress: true,
            stop_after_epochs: None,
        }
    }
}

/// `SLURM_CPUS_PER_TASK` when set, else the machine's available parallelism.
pub fn default_jobs() -> usize {
    std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n: &usize| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// Parses `I/N` (shard I of N, `0 <= I < N`).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("shard '{s}': expected I/N with 0 <= I < N, e.g. 0/4");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The training ids of shard `(i, n)`: the grid's distinct training ids sorted, every n-th
/// from the i-th. A training and all its simulate jobs go to the same shard, so no two shards
/// train the same model; the partition depends on the set of ids only (not on axis order).
pub fn shard_train_ids(grid: &Grid, (i, n): (usize, usize)) -> Vec<String> {
    let mut ids: Vec<String> = grid.cells.iter().map(Cell::train_id).collect();
    ids.sort();
    ids.dedup();
    ids.into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i)
        .map(|(_, id)| id)
        .collect()
}

/// A job's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    /// Started and not finished (running, or interrupted).
    Running,
    /// Finished; its outputs are complete.
    Done,
    /// Failed; the manifest holds the error.
    Failed,
}

/// The stage of a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// Training one model.
    Train,
    /// The simulation study of one trained model.
    Simulate,
}

/// `manifest.json` of a job directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobManifest {
    /// The job's id (the hash of `config`).
    pub job_id: String,
    /// The stage.
    pub stage: Stage,
    /// Running, done or failed.
    pub status: JobStatus,
    /// The error of a failed job.
    pub error: Option<String>,
    /// The training id (= `job_id` for a training).
    pub train_id: String,
    /// The grid keys' values of a simulate job (empty for a training, which many cells share).
    pub values: BTreeMap<String, String>,
    /// The resolved config.
    pub config: serde_json::Value,
    /// `git rev-parse HEAD`, if available.
    pub git_commit: Option<String>,
    /// Whether tracked files differed from that commit, if known.
    pub git_dirty: Option<bool>,
    /// Host name.
    pub host: String,
    /// Slurm's environment (`SLURM_JOB_ID`, `SLURM_ARRAY_TASK_ID`, ...) when present.
    pub slurm: BTreeMap<String, String>,
    /// Start of the latest attempt, RFC 3339 UTC.
    pub started: String,
    /// End of the latest attempt, once done or failed.
    pub finished: Option<String>,
    /// Wall seconds of the latest attempt, once done or failed.
    pub wall_s: Option<f64>,
    /// Attempts so far (a resumed training counts again).
    pub attempts: u32,
}

/// One job of `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexEntry {
    /// The job id.
    pub job_id: String,
    /// Its training's id.
    pub train_id: String,
    /// The values of the grid keys ([`Grid::keys`]), resolved.
    pub values: BTreeMap<String, String>,
    /// The training `w`.
    pub w: f64,
    /// The profile name, if any.
    pub profile: Option<String>,
    /// The training seed.
    pub train_seed: u64,
    /// The simulate stage's preroll.
    pub preroll: usize,
}

/// `sweep.json`: the jobs of the grid last run in this directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepIndex {
    /// The grid file as given.
    pub grid: String,
    /// The grid keys in order (axes, then include-only keys).
    pub keys: Vec<String>,
    /// Every job of the grid (all shards).
    pub jobs: Vec<IndexEntry>,
}

impl SweepIndex {
    /// The index of a grid.
    pub fn of(grid: &Grid) -> Self {
        let keys = grid.keys();
        Self {
            grid: grid.path.display().to_string(),
            jobs: grid
                .cells
                .iter()
                .map(|c| IndexEntry {
                    job_id: c.job_id(),
                    train_id: c.train_id(),
                    values: keys.iter().map(|k| (k.clone(), c.value_of(k))).collect(),
                    w: c.w(),
                    profile: c.profile.clone(),
                    train_seed: c.train.train.seed,
                    preroll: c.simulate.preroll,
                })
                .collect(),
            keys,
        }
    }

    /// Reads `DIR/sweep.json`.
    pub fn load(out: &Path) -> Result<Self, SweepError> {
        let p = out.join(SWEEP_FILE);
        let text = std::fs::read_to_string(&p).map_err(|e| SweepError::Io {
            path: p.clone(),
            message: format!("{e} (run `sweep run` first)"),
        })?;
        serde_json::from_str(&text).map_err(|e| SweepError::Io {
            path: p,
            message: format!("malformed: {e}"),
        })
    }
}

/// One run (pair, seed) of a simulate job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Intention label.
    pub intention: String,
    /// Evidence label.
    pub evidence: String,
    /// Error-regression seed.
    pub seed: u64,
    /// Fraction of all steps classed as the evidence.
    pub p_i: f64,
    /// Fraction of the steps after the preroll classed as the evidence.
    pub p_i_after: f64,
    /// Majority of the last steps classed as the evidence.
    pub matched: bool,
    /// Absolute switch step.
    pub switch_step: Option<usize>,
    /// Switch step minus the preroll.
    pub latency: Option<usize>,
}

/// `results.json` of a simulate job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimResults {
    /// The job id.
    pub job_id: String,
    /// Its training's id.
    pub train_id: String,
    /// The training `w`.
    pub w: f64,
    /// The profile name, if any.
    pub profile: Option<String>,
    /// The training seed.
    pub train_seed: u64,
    /// The preroll.
    pub preroll: usize,
    /// Steps per run.
    pub steps: usize,
    /// Error-regression seeds per pair.
    pub er_seeds: u64,
    /// Sim row: p(I) over all steps, mean over the pairs i != h and the seeds.
    pub p_i: f64,
    /// Sim row after the preroll.
    pub p_i_after: f64,
    /// Per pair, over the seeds.
    pub pairs: Vec<PairResult>,
    /// Every run.
    pub runs: Vec<RunRecord>,
    /// The training's last log row.
    pub train_final: Option<LogRow>,
    /// The protocol's Simulation row, when `simulate.protocol_seeds > 0`.
    #[serde(default)]
    pub protocol: Option<ProtocolRow>,
    /// The protocol's trials with the simulated human, when `simulate.protocol_trials > 0`.
    #[serde(default)]
    pub human_trials: Vec<HumanTrial>,
}

/// One trial of the protocol with the simulated human (Tables II and III) for one model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HumanTrial {
    /// The robot's intention.
    pub intention: String,
    /// The human's target.
    pub target: String,
    /// Trial 1, 2 or 3 (the human's schedule: lead and stiffness grow).
    pub trial: usize,
    /// The trial's seed.
    pub seed: u64,
    /// p(I): fraction of steps whose `theta_net` the observer classes as the target.
    pub p_i: f64,
    /// p(B): the same for the measured posture `theta_hat`.
    pub p_b: f64,
    /// Mean effort `E_t` (summed `|tau_ext_hat|` over the 12 arm joints) over the steps, N m.
    pub effort_mean: f64,
    /// Standard deviation of `E_t` over the steps, N m.
    pub effort_sd: f64,
    /// Mean share of arm joints in the compliant scheme.
    pub compliant_share: f64,
}

/// One pairing of the protocol's Simulation row (means over the trial seeds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolPair {
    /// The robot's intention.
    pub intention: String,
    /// The played-back target.
    pub target: String,
    /// p(I): fraction of steps whose `theta_net` the observer classes as the target.
    pub p_i: f64,
    /// p(B): the same for the measured posture `theta_hat`.
    pub p_b: f64,
    /// p(I) over the steps after the preroll.
    pub p_i_after: f64,
    /// p(B) over the steps after the preroll.
    pub p_b_after: f64,
}

/// The protocol's Simulation row of one model: playback trials through the plant and the
/// hybrid controller, classified by the regression observer (`docs/protocol.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolRow {
    /// Trial seeds per pairing.
    pub seeds: u64,
    /// Mean over the 6 pairings and the seeds of p(I).
    pub p_i: f64,
    /// Mean of p(B).
    pub p_b: f64,
    /// Mean of p(I) after the preroll.
    pub p_i_after: f64,
    /// Mean of p(B) after the preroll.
    pub p_b_after: f64,
    /// Per pairing, in the protocol's order.
    pub pairs: Vec<ProtocolPair>,
}

/// The protocol stage of one model with the cell's steps, preroll and regression: the
/// Simulation row ([`ProtocolRow`], `simulate.protocol_seeds` playback trials per pairing) and
/// the trials with the simulated human ([`HumanTrial`], `simulate.protocol_trials` per
/// pairing), classified by the regression observer trained on the cell's data set.
fn protocol_stage(
    cell: &Cell,
    model: &mtrnn_cells::model_file::Model,
    threads: usize,
) -> Result<(Option<ProtocolRow>, Vec<HumanTrial>), String> {
    use crate::observer::{Observer, ObserverConfig};
    use crate::studies::protocol::{
        run_trial, trial_seed, ProtocolConfig, TrialKind, TrialSpec, TrialSummary, TrialTrace,
        PAIRINGS,
    };
    let s = &cell.simulate;
    if s.protocol_seeds == 0 && s.protocol_trials == 0 {
        return Ok((None, Vec::new()));
    }
    let cfg = ProtocolConfig {
        steps: s.steps,
        playback_preroll: s.preroll,
        regressor: s.regressor.clone(),
        human: s.human.clone(),
        threads: threads.max(1),
        ..ProtocolConfig::default()
    };
    cfg.validate().map_err(|e| e.to_string())?;
    let ds = crate::data::dataset::Dataset::load(&cell.dataset).map_err(|e| e.to_string())?;
    let (observer, _) =
        Observer::train(&ds, &ObserverConfig::default()).map_err(|e| e.to_string())?;
    let labels = observer.labels().to_vec();
    let prims: Vec<Vec<f64>> = labels
        .iter()
        .map(|l| {
            ds.sequence(l)
                .map(|q| q.values().to_vec())
                .ok_or_else(|| format!("{}: no sequence '{l}'", cell.dataset))
        })
        .collect::<Result<_, _>>()?;
    let pos = |names: &[String], l: &str, what: &str| {
        names
            .iter()
            .position(|n| n == l)
            .ok_or_else(|| format!("{what} has no primitive '{l}'"))
    };
    // (pairing, trial, seed): trial 0 is a playback trial of the Simulation row
    let mut trials: Vec<(usize, usize, u64)> = Vec::new();
    for k in 0..PAIRINGS.len() {
        for j in 0..s.protocol_seeds {
            trials.push((k, 0, trial_seed(s.seed_base + j, 0, k, 0)));
        }
        for t in 1..=s.protocol_trials {
            trials.push((k, t, trial_seed(s.seed_base, 0, k, t)));
        }
    }
    let sums: Vec<(usize, usize, u64, TrialSummary)> = par_map(
        &trials,
        threads.max(1),
        |&(k, trial, seed)| {
            let (il, hl) = PAIRINGS[k];
            let intention =
                pos(&model.labels, il, "model").map_err(|why| crate::error::Error::Value {
                    what: "sweep protocol".into(),
                    why,
                })?;
            let target =
                pos(&labels, hl, "observer").map_err(|why| crate::error::Error::Value {
                    what: "sweep protocol".into(),
                    why,
                })?;
            let spec = TrialSpec {
                intention,
                target,
                kind: if trial == 0 {
                    TrialKind::Playback
                } else {
                    TrialKind::Human
                },
                trial,
                seed,
            };
            let steps = run_trial(model, &observer, &prims, spec, &cfg)?;
            let t = TrialTrace {
                profile: 0,
                pairing: k,
                trial,
                seed,
                steps,
            };
            let from = if trial == 0 { s.preroll } else { 0 };
            Ok((k, trial, seed, t.summary_from(target, from)))
        },
        || {},
    )
    .map_err(|e| e.to_string())?;
    let human: Vec<HumanTrial> = sums
        .iter()
        .filter(|(_, t, _, _)| *t > 0)
        .map(|&(k, trial, seed, x)| HumanTrial {
            intention: PAIRINGS[k].0.to_string(),
            target: PAIRINGS[k].1.to_string(),
            trial,
            seed,
            p_i: x.p_i,
            p_b: x.p_b,
            effort_mean: x.effort_mean,
            effort_sd: x.effort_sd,
            compliant_share: x.compliant_share,
        })
        .collect();
    if s.protocol_seeds == 0 {
        return Ok((None, human));
    }
    let mean = |v: &[f64]| crate::analysis::stats::mean(v);
    let pairs: Vec<ProtocolPair> = (0..PAIRINGS.len())
        .map(|k| {
            let sel: Vec<&TrialSummary> = sums
                .iter()
                .filter(|(x, t, _, _)| *x == k && *t == 0)
                .map(|(_, _, _, s)| s)
                .collect();
            let m = |f: &dyn Fn(&TrialSummary) -> f64| {
                mean(&sel.iter().map(|s| f(s)).collect::<Vec<_>>())
            };
            ProtocolPair {
                intention: PAIRINGS[k].0.to_string(),
                target: PAIRINGS[k].1.to_string(),
                p_i: m(&|s| s.p_i),
                p_b: m(&|s| s.p_b),
                p_i_after: m(&|s| s.p_i_after),
                p_b_after: m(&|s| s.p_b_after),
            }
        })
        .collect();
    let m = |f: &dyn Fn(&ProtocolPair) -> f64| mean(&pairs.iter().map(f).collect::<Vec<_>>());
    Ok((
        Some(ProtocolRow {
            seeds: s.protocol_seeds,
            p_i: m(&|p| p.p_i),
            p_b: m(&|p| p.p_b),
            p_i_after: m(&|p| p.p_i_after),
            p_b_after: m(&|p| p.p_b_after),
            pairs,
        }),
        human,
    ))
}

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

/// The directory of a training job.
pub fn train_dir(out: &Path, train_id: &str) -> PathBuf {
    out.join("train").join(train_id)
}

/// The directory of a simulate job.
pub fn sim_dir(out: &Path, job_id: &str) -> PathBuf {
    out.join("sim").join(job_id)
}

/// Reads a job's manifest, if there is a readable one.
pub fn read_manifest(dir: &Path) -> Option<JobManifest> {
    let text = std::fs::read_to_string(dir.join(MANIFEST)).ok()?;
    serde_json::from_str(&text).ok()
}

fn slurm_env() -> BTreeMap<String, String> {
    [
        "SLURM_JOB_ID",
        "SLURM_ARRAY_JOB_ID",
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_CPUS_PER_TASK",
        "SLURMD_NODENAME",
    ]
    .iter()
    .filter_map(|k| std::env::var(k).ok().map(|v| (k.to_string(), v)))
    .collect()
}

/// Starts a manifest for an attempt (status running), counting attempts from `prev`.
fn start_manifest(
    stage: Stage,
    job_id: &str,
    train_id: &str,
    values: BTreeMap<String, String>,
    config: serde_json::Value,
    prev: Option<&JobManifest>,
) -> JobManifest {
    let (git_commit, git_dirty) = git_state();
    JobManifest {
        job_id: job_id.to_string(),
        stage,
        status: JobStatus::Running,
        error: None,
        train_id: train_id.to_string(),
        values,
        config,
        git_commit,
        git_dirty,
        host: hostname(),
        slurm: slurm_env(),
        started: rfc3339_utc(SystemTime::now()),
        finished: None,
        wall_s: None,
        attempts: prev.map_or(1, |m| m.attempts + 1),
    }
}

fn write_manifest(dir: &Path, m: &JobManifest) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    write_json_atomic(&dir.join(MANIFEST), m).map_err(|e| e.to_string())
}

fn end_manifest(
    dir: &Path,
    m: &mut JobManifest,
    t0: Instant,
    result: &Result<(), String>,
) -> Result<(), String> {
    m.finished = Some(rfc3339_utc(SystemTime::now()));
    m.wall_s = Some(t0.elapsed().as_secs_f64());
    match result {
        Ok(()) => m.status = JobStatus::Done,
        Err(e) => {
            m.status = JobStatus::Failed;
            m.error = Some(e.clone());
        }
    }
    write_manifest(dir, m)
}

/// Outcome of a training stage.
enum Trained {
    Skipped,
    Done,
    Stopped,
}

fn train_stage(
    cell: &Cell,
    dir: &Path,
    opts: &RunOptions,
    mp: &MultiProgress,
) -> Result<Trained, String> {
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
            std::fs::remove_dir_all(&run).map_err(|e| format!("{}: {e}", run.display()))?;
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
        let s = r.map_err(|e| format!("training {id}: {e}"))?;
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

/// The per-run records of a simulate job.
fn run_records(sims: &[SimRun], recorded: &[Vec<f64>], preroll: usize) -> Vec<RunRecord> {
    let prims: Vec<&[f64]> = recorded.iter().map(Vec::as_slice).collect();
    sims.iter()
        .map(|r| {
            let j = r.trace.theta.len() / r.trace.loss.len().max(1);
            let classes: Vec<usize> = r
                .trace
                .theta
                .chunks_exact(j.max(1))
                .map(|th| nearest_primitive(th, &prims))
                .collect();
            let m = measure(&classes, r.evidence, preroll);
            RunRecord {
                intention: EVIDENCE[r.intention].to_string(),
                evidence: EVIDENCE[r.evidence].to_string(),
                seed: r.seed,
                p_i: m.p_i,
                p_i_after: m.p_i_after,
                matched: m.matched,
                switch_step: m.switch_step,
                latency: m.latency,
            }
        })
        .collect()
}

/// Runs the simulation study of one trained model for one cell and writes its results.
fn simulate_cell(cell: &Cell, tdir: &Path, dir: &Path, threads: usize) -> Result<(), String> {
    let run = tdir.join("run");
    let model = load_run_model(&run).map_err(|e| e.to_string())?;
    let ds = crate::data::dataset::Dataset::load(&cell.dataset).map_err(|e| e.to_string())?;
    check_model_fits(
        &model,
        &run.join("model.bin"),
        &ds,
        Path::new(&cell.dataset),
    )
    .map_err(|e| e.to_string())?;
    let recorded = recordings(&model, Path::new(&cell.dataset)).map_err(|e| e.to_string())?;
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
        std::slice::from_ref(&s.regressor),
        &recorded,
        &specs,
        s.steps,
        s.preroll,
        threads,
        || {},
    )
    .map_err(|e| e.to_string())?;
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
    .map_err(|e| e.to_string())?;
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
    .map_err(|e| e.to_string())?;
    write_json_atomic(&dir.join(RESULTS), &results).map_err(|e| e.to_string())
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
    let tid = first.train_id();
    let tdir = train_dir(&opts.out, &tid);
    let values = |c: &Cell| -> BTreeMap<String, String> {
        keys.iter().map(|k| (k.clone(), c.value_of(k))).collect()
    };
    let trained = train_stage(first, &tdir, opts, mp);
    bar.inc(1);
    let fail_all = |o: &mut UnitOutcome, why: &str| {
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
            let r = Err(why.to_string());
            let _ = end_manifest(&dir, &mut m, Instant::now(), &r);
            o.failed.push((c.job_id(), why.to_string()));
            bar.inc(1);
        }
    };
    match trained {
        Err(e) => {
            o.failed.push((tid.clone(), e.clone()));
            fail_all(&mut o, &format!("its training failed: {e}"));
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
            o.failed.push((id, e));
            bar.inc(1);
            continue;
        }
        let t0 = Instant::now();
        let r = simulate_cell(c, &tdir, &dir, threads);
        if let Err(e) = end_manifest(&dir, &mut m, t0, &r) {
            o.failed.push((id.clone(), e));
        }
        match r {
            Ok(()) => o.simulated += 1,
            Err(e) => o.failed.push((id, e)),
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
        return Err(SweepError::Other(format!(
            "--jobs {}: must be in 1..=1024",
            opts.jobs
        )));
    }
    let (si, sn) = opts.shard;
    if sn == 0 || si >= sn {
        return Err(SweepError::Other(format!(
            "shard {si}/{sn}: expected 0 <= I < N"
        )));
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| io(&opts.out, &e))?;
    let index = SweepIndex::of(grid);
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
        .map_err(|e| SweepError::Other(e.to_string()))?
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

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(text: &str) -> Grid {
        Grid::parse(text, Path::new("g.toml")).unwrap()
    }

    #[test]
    fn shards_cover_every_training_once_whatever_the_axis_order() {
        let a = grid(
            "[axes]\nprofile = [\"rigid\", \"mod\", \"flex\"]\n\"train.seed\" = [1, 2, 3, 4]\n\"simulate.preroll\" = [0, 20]\n",
        );
        let b = grid(
            "[axes]\n\"simulate.preroll\" = [20, 0]\n\"train.seed\" = [4, 3, 2, 1]\nprofile = [\"flex\", \"rigid\", \"mod\"]\n",
        );
        let all: Vec<String> = shard_train_ids(&a, (0, 1));
        assert_eq!(all.len(), 12);
        for n in [1, 2, 3, 5, 12, 20] {
            let mut seen: Vec<String> = (0..n).flat_map(|i| shard_train_ids(&a, (i, n))).collect();
            seen.sort();
            assert_eq!(seen, all, "{n} shards");
            for i in 0..n {
                assert_eq!(shard_train_ids(&a, (i, n)), shard_train_ids(&b, (i, n)));
            }
        }
    }

    #[test]
    fn shard_syntax() {
        assert_eq!(parse_shard("0/4"), Ok((0, 4)));
        assert_eq!(parse_shard(" 3 / 4 "), Ok((3, 4)));
        for bad in ["4/4", "1", "a/b", "0/0", "-1/2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }
}
