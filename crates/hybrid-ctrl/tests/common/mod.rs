//! The Torobo as these tests drive it: its description's controller values and limits.

#![allow(dead_code, unused_imports)]

use hybrid_ctrl::{Controller, ControllerConfig, TickInput};
pub use torobo_model::joints::{N_JOINTS, N_LEARNED, RIGHT_ELBOW};
use torobo_model::RobotDescription;

/// The Torobo's controller configuration (its description's), resolved for its 16 joints.
pub fn torobo_cfg() -> ControllerConfig {
    let d = RobotDescription::torobo();
    ControllerConfig::default()
        .with_table(d.controller_table().clone(), d.file())
        .unwrap()
        .resolved(d.n_learned(), d.held().len())
        .unwrap()
}

/// The Torobo's learned joints (q indices).
pub fn learned() -> Vec<usize> {
    RobotDescription::torobo().learned_indices()
}

/// A controller on NRL's limit table.
pub fn controller(cfg: ControllerConfig) -> Controller {
    let (lo, hi) = torobo_model::joints::limits_rad();
    Controller::new(cfg, &lo, &hi, &learned()).unwrap()
}

/// A zero input of the Torobo.
pub fn input() -> TickInput {
    TickInput::new(N_LEARNED, N_JOINTS)
}
