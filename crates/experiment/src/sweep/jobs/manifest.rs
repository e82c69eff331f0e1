//! Job manifests and the sweep's job index: file names, job states, the directory of a
//! job, reading and writing its manifest.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use serde::{Deserialize, Serialize};

use crate::io::run::{git_state, hostname, rfc3339_utc, write_json_atomic};
use crate::sweep::grid::Grid;
use crate::sweep::{JobError, SweepError};

/// File name of a job's manifest.
pub const MANIFEST: &str = "manifest.json";

/// File name of the sweep's job index.
pub const SWEEP_FILE: &str = "sweep.json";

/// File name of a simulate job's results.
pub const RESULTS: &str = "results.json";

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

    /// Whether this grid's index may replace the one recorded in `out` (`sweep.json`): yes
    /// when there is none, or when every job recorded there is one of this grid's (the same
    /// grid, or an extension of it: more seeds, more values); otherwise the error names both
    /// grid files and a job of the recorded grid that this one lacks. A directory holds one
    /// grid, so its summary is that grid's.
    pub fn check_replaces(&self, out: &Path) -> Result<(), SweepError> {
        let p = out.join(SWEEP_FILE);
        if !p.exists() {
            return Ok(());
        }
        let old = Self::load(out)?;
        let ids: std::collections::BTreeSet<&str> =
            self.jobs.iter().map(|j| j.job_id.as_str()).collect();
        let lacking: Vec<&IndexEntry> = old
            .jobs
            .iter()
            .filter(|j| !ids.contains(j.job_id.as_str()))
            .collect();
        let Some(first) = lacking.first() else {
            return Ok(());
        };
        let v: Vec<String> = first
            .values
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        Err(SweepError::Io {
            path: p,
            message: format!(
                "records the grid {} ({} jobs); the grid {} lacks {} of them (e.g. job {}: {}), \
                 so it is another grid, not an extension of it: run it into another --out (a \
                 grid that keeps every recorded job and adds more may reuse the directory)",
                old.grid,
                old.jobs.len(),
                self.grid,
                lacking.len(),
                first.job_id,
                v.join(" ")
            ),
        })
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
pub(super) fn start_manifest(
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

pub(super) fn write_manifest(dir: &Path, m: &JobManifest) -> Result<(), JobError> {
    std::fs::create_dir_all(dir).map_err(|source| JobError::Dir {
        path: dir.to_path_buf(),
        source,
    })?;
    write_json_atomic(&dir.join(MANIFEST), m).map_err(|e| JobError::Study(e.into()))
}

/// Ends a job's manifest: done, or failed with the error as its text (where a job's error
/// becomes text).
pub(super) fn end_manifest(
    dir: &Path,
    m: &mut JobManifest,
    t0: Instant,
    result: &Result<(), JobError>,
) -> Result<(), JobError> {
    m.finished = Some(rfc3339_utc(SystemTime::now()));
    m.wall_s = Some(t0.elapsed().as_secs_f64());
    match result {
        Ok(()) => m.status = JobStatus::Done,
        Err(e) => {
            m.status = JobStatus::Failed;
            m.error = Some(e.to_string());
        }
    }
    write_manifest(dir, m)
}
