//! The study: data sets, the simulated world, the regression observer, training jobs and the
//! paper's studies, in rooms that depend one way (`docs/crates.md`):
//!
//! - [`error`], [`paper`]: the crate's one error type; every constant the paper fixes;
//! - [`io`]: the atomic write, run directories (manifest, lock), memory estimates;
//! - [`analysis`]: PCA, statistics over seeds, the transition measures;
//! - [`plot`]: declarative figures (line charts with bands, grids, scatter/trajectory plots,
//!   stacked time series) rendered to PNG and SVG with an embedded font;
//! - [`data`]: the data-set format and the designed reference primitives A, B, C;
//! - [`sim`]: the closed control loop (hybrid controller on the 1 kHz plant) and the simulated
//!   human;
//! - [`observer`]: the regression observer (posture -> primitive class);
//! - [`jobs`]: training the profiles, loading trained models, the evaluation dump, kinesthetic
//!   teaching, the worker pool;
//! - [`studies`]: Figs. 4-8 and Tables II-III: training figures, the simulation study, the
//!   control demo, the 54-trial protocol, and `reproduce`;
//! - [`sweep`]: grids of configs run as jobs with stable ids, summarised over seeds.
//!
//! Documentation: `docs/datasets.md` and `docs/figures.md`. "spec section N" in these docs is
//! section N of the repository's `docs/spec.md`.

#![warn(missing_docs)]

pub mod analysis;
pub mod data;
pub mod error;
pub mod io;
pub mod jobs;
pub mod observer;
pub mod paper;
pub mod plot;
pub mod sim;
pub mod studies;
pub mod sweep;

pub use error::{Error, Result};
