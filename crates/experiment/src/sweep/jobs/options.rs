//! How to run a shard: the options, the default worker count, the shard syntax and
//! the partition of training ids over shards.

use std::path::PathBuf;

use crate::sweep::grid::{Cell, Grid};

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
