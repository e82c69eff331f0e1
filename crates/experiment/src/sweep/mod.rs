//! Sweeps: a grid of configs (`sweep.toml`) run as jobs with stable ids, trained once per
//! training config and run through the simulation study, then summarised over training seeds
//! (`cargo xtask sweep`, `docs/sweeps.md`).
//!
//! - [`grid`]: the grid file, its keys, the cells and their ids;
//! - [`jobs`]: running a shard of the jobs (idempotent, resumable, one manifest per job);
//! - [`subjects`]: the protocol's human trials over a population of simulated subjects and the
//!   sweep's trained models (`cargo xtask subjects`);
//! - [`summary`]: `per_seed.csv`, `summary.csv`, `summary.md` and the figure against `w`;
//! - [`mod@merge`]: the tidy table of every job and metric, the summary per grid cell with
//!   confidence intervals, the missing jobs and the figures (`sweep merge`, `DIR/merged/`).

pub mod grid;
pub mod jobs;
pub mod merge;
pub mod predictors;
pub mod subjects;
pub mod summary;

use std::path::PathBuf;
use std::sync::Arc;

use crate::error::Error;

pub use grid::{Cell, Grid, SimulateConfig};
pub use jobs::{run_grid, RunOptions, RunReport};
pub use merge::{merge, MergeReport};
pub use summary::summarize;

/// Errors of a sweep; each names the file and, for the grid, the key.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A grid key is unknown or its value is bad.
    #[error("{}: {key}: {message}", .path.display())]
    Grid {
        /// The grid file.
        path: PathBuf,
        /// The key, as a dotted path (`axes` keys as written).
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written, or is malformed.
    #[error("{}: {message}", .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// A job failed.
    #[error(transparent)]
    Job(#[from] Error),
    /// A run option is out of range: `--jobs 0: must be in 1..=1024`.
    #[error("{option} {value}: {why}")]
    Option {
        /// The option (`--jobs`, `shard`).
        option: &'static str,
        /// Its value as given.
        value: String,
        /// What is required.
        why: &'static str,
    },
    /// The progress bar's template is bad.
    #[error(transparent)]
    Progress(#[from] indicatif::style::TemplateError),
}

/// Why one job of a sweep (a training or a simulate job) failed: typed until the run records
/// it as text, in the job's manifest (`error`) and the report's failed list.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// A step of the study failed: loading, simulating, writing a file.
    #[error(transparent)]
    Study(#[from] Error),
    /// The job's training failed.
    #[error("training {id}: {source}")]
    Training {
        /// The training's id.
        id: String,
        /// Why.
        source: Error,
    },
    /// A directory of the job could not be created or removed.
    #[error("{}: {source}", .path.display())]
    Dir {
        /// The directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A simulate job whose training failed (the training's error).
    #[error("its training failed: {0}")]
    TrainingFailed(Arc<JobError>),
}
