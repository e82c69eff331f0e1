//! `sweep merge DIR`: one tidy results table of a sweep directory (one row per job and metric),
//! a summary per grid cell over training seeds (mean, sd, Student-t 95 % CI), the jobs that are
//! missing, and figures (each headline metric against a swept axis with CI bands, one line per
//! profile; heat maps where two axes are swept). Written into `DIR/merged/`:
//!
//! ```text
//! results.csv    job_id, train_id, the grid keys, w, metric, value   (one row per job x metric)
//! summary.csv    the grid keys but train.seed, metric, n, missing, mean, sd, ci95_lo, ci95_hi
//! summary.md     the headline metrics per cell, the missing jobs
//! missing.csv    job_id, train_id, stage, status, error, the grid keys
//! vs_<axis>.{png,svg}, heatmap_<a>_x_<b>[_<k>].{png,svg}
//! ```
//!
//! The tables hold no host names, times or paths, so a sharded run merges to the same bytes as
//! the same grid run in one process. Values are Rust's shortest round-trip form; an undefined
//! value (no switch, no training log) is an empty field and is left out of the statistics.

mod figures;
mod metrics;
mod tables;

pub use metrics::{job_metrics, HEADLINE};
pub use tables::{merge, MergeReport, MissingJob, MERGED_DIR};
