//! The grid file of a sweep (`sweep.toml`, `docs/sweeps.md`): base configs, axes, includes and
//! excludes, resolved into cells with stable ids.
//!
//! ```toml
//! [base]
//! dataset = "datasets/primitives"
//! [base.train.train]          # a TrainFile table: [base.train] holds TrainFile's keys
//! epochs = 50000
//! [base.simulate]             # SimulateConfig
//! preroll = 20
//! seeds = 5
//!
//! [axes]
//! profile = ["rigid", "mod", "flex"]
//! "train.seed" = [1, 2, 3]
//! "simulate.preroll" = [0, 20, 40]
//!
//! [[exclude]]
//! profile = "rigid"
//! "simulate.preroll" = 40
//!
//! [[include]]
//! "network.w" = 3e-3
//! "train.seed" = 1
//! ```
//!
//! Keys: `profile` (sets both layers' `w` to the profile's), `network.w` (both layers' `w`),
//! `dataset`, `simulate.<key>` (a path into [`SimulateConfig`]) and any path into
//! [`TrainFile`](crate::jobs::train::TrainFile) (`train.seed`, `train.epochs`, `dsoft_deg`,
//! ...): the paths are checked against the serialised defaults, so keys added to the training
//! config work without code changes.

mod cell;
mod config;
mod parse;
mod resolve;
#[cfg(test)]
mod tests;

pub use cell::{canonical_json, fnv1a64, format_number, stable_id, Cell};
pub use config::{SimulateConfig, DEFAULT_DATASET, SEED_AXIS};
pub use parse::Grid;
