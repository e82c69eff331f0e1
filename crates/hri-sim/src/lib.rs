//! The simulated world of the study, below `experiment` (`docs/crates.md`): what a protocol
//! trial needs, in process (`experiment`, the Python binding) or over DDS (`hri-ros2`), without
//! the study's sweeps, plots and figures. Rooms that depend one way:
//!
//! - [`paper`], [`error`]: the constants of the paper the world needs; the crate's one error
//!   type;
//! - [`io`]: the atomic write, run directories (manifest, lock), memory estimates, signals;
//! - [`data`]: the data-set format and the designed reference primitives A, B, C;
//! - [`sim`]: the closed control loop (hybrid controller on the 1 kHz plant) and the simulated
//!   human;
//! - [`observer`]: the regression observer (posture -> primitive class);
//! - [`models`]: loading a run's model and checking that it fits a data set;
//! - [`train`]: a training job of one profile (run directory, log, checkpoints, resume);
//! - [`trial`]: one protocol trial in closed loop, its config, trace and recording.
//!
//! "spec section N" is section N of the repository's `docs/spec.md`.

#![warn(missing_docs)]

pub mod data;
pub mod error;
pub mod io;
pub mod models;
pub mod observer;
pub mod paper;
pub mod sim;
pub mod train;
pub mod trial;

pub use error::{Error, Result};
