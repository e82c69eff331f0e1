//! Files and resources: the atomic write, run directories with their manifest and lock, and
//! memory estimates checked before allocating.

pub mod atomic;
pub mod layered;
pub mod lock;
pub mod memory;
pub mod run;
pub mod signals;

/// The data set every command reads by default.
pub const DEFAULT_DATASET: &str = "datasets/primitives";
/// Where run directories go by default.
pub const DEFAULT_RUNS: &str = "runs";
/// Where figures and tables go by default.
pub const DEFAULT_FIGURES: &str = "docs/figures";
