//! Data sets and the reference primitives.
//!
//! - [`dataset`]: the CSV + `manifest.toml` data-set format, loading with exact error locations,
//!   atomic writing;
//! - [`primitives`]: the three designed reference primitives A, B, C (spec section 7).

pub mod dataset;
pub mod primitives;
