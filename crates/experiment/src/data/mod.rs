//! Data sets and the reference primitives, from [`hri_sim::data`], and the figure of a data set.
//!
//! - [`dataset`]: the CSV + `manifest.toml` data-set format ([`hri_sim::data::dataset`]);
//! - [`primitives`]: the three designed reference primitives A, B, C (spec section 7) and
//!   [`primitives::dataset_figure`];
//! - [`panda`]: the Franka Panda's designed primitives, and single-arm designs on any robot.

mod figure;
pub mod panda;

pub use hri_sim::data::dataset;

/// The designed reference primitives ([`hri_sim::data::primitives`]) and the figure of a data
/// set.
pub mod primitives {
    pub use super::figure::dataset_figure;
    pub use hri_sim::data::primitives::*;
}
