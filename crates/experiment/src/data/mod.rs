//! Data sets and the reference primitives.
//!
//! - [`dataset`]: the CSV + `manifest.toml` data-set format, loading with exact error locations,
//!   atomic writing;
//! - [`primitives`]: the three designed reference primitives A, B, C (spec section 7);
//! - [`panda`]: the Franka Panda's designed primitives, and single-arm designs on any robot.

pub mod dataset;
pub mod panda;
pub mod primitives;
