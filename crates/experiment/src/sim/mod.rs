//! The simulated world of a trial, from [`hri_sim`]: the closed control loop, the simulated
//! human and the recording of a trial.

pub use hri_sim::sim::{control_loop, human};
pub use hri_sim::trial::record;
