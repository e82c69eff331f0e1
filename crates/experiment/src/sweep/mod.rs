//! Sweeps: a grid of configs (`sweep.toml`) run as jobs with stable ids, trained once per
//! training config and run through the simulation study, then summarised over training seeds
//! (`cargo xtask sweep`, `docs/sweeps.md`).
//!
//! - [`grid`]: the grid file, its keys, the cells and their ids;
//! - [`jobs`]: running a shard of the jobs (idempotent, resumable, one manifest per job);
//! - [`summary`]: `per_seed.csv`, `summary.csv`, `summary.md` and the figure against `w`;
//! - [`mod@merge`]: the tidy table of every job and metric, the summary per grid cell with
//!   confidence intervals, the missing jobs and the figures (`sweep merge`, `DIR/merged/`).

pub mod grid;
pub mod jobs;
pub mod merge;
pub mod summary;

use std::path::PathBuf;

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
    /// Anything else, with its context.
    #[error("{0}")]
    Other(String),
}
