//! The study: data sets, the reference primitives, figures, PCA and run directories.
//!
//! - [`dataset`]: the CSV + `manifest.toml` data-set format, loading with exact error locations,
//!   atomic writing;
//! - [`primitives`]: the three designed reference primitives A, B, C (spec section 7);
//! - [`plot`]: declarative figures (line charts with bands, grids, scatter/trajectory plots,
//!   stacked time series) rendered to PNG and SVG with an embedded font;
//! - [`pca`]: standardised two-component PCA;
//! - [`run`]: run directories with `manifest.json` and atomic CSV/JSON writes;
//! - [`train`]: training jobs of the three profiles (run directory, log, checkpoints, resume);
//! - [`observer`]: the regression observer (posture -> primitive class);
//! - [`human`]: the simulated human who leads the robot toward a target primitive;
//! - [`protocol`]: the 54-trial interaction protocol, Tables II and III, Fig. 8;
//! - [`parallel`]: a scoped worker pool over independent jobs, results in job order;
//! - [`atomic`]: the atomic file write (temporary file in the same directory, then rename);
//! - [`memory`]: memory estimates checked against a limit before allocating;
//! - [`stats`]: mean, sd, Student-t 95 % confidence intervals, medians;
//! - [`sweep`]: grids of configs run as jobs with stable ids, summarised over seeds.
//!
//! Documentation: `docs/datasets.md` and `docs/figures.md`. "spec section N" in these docs is
//! section N of the repository's `docs/spec.md`.

#![warn(missing_docs)]

pub mod atomic;
pub mod control_demo;
pub mod dataset;
pub mod eval;
pub mod figures;
pub mod human;
pub mod memory;
pub mod observer;
pub mod parallel;
pub mod pca;
pub mod plot;
pub mod primitives;
pub mod protocol;
pub mod run;
pub mod simulate;
pub mod stats;
pub mod sweep;
pub mod teach;
pub mod train;
