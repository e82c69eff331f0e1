//! The error of the control demo (room `studies`, `control_demo`), which re-exports it.

use hri_sim::io::run::RunError;
use hri_sim::sim::control_loop::LoopError;
use hybrid_ctrl::CtrlError;
use torobo_model::{ModelError, PlantError};

use crate::plot::PlotError;

/// Errors of the demo.
#[derive(Debug, thiserror::Error)]
pub enum ControlDemoError {
    /// The robot model could not be built.
    #[error("control demo: robot model: {0}")]
    Model(#[from] ModelError),
    /// The plant rejected a configuration or diverged.
    #[error("control demo: plant: {0}")]
    Plant(#[from] PlantError),
    /// The controller rejected its configuration.
    #[error("control demo: controller: {0}")]
    Ctrl(#[from] CtrlError),
    /// A figure could not be drawn or written.
    #[error("control demo: {0}")]
    Plot(#[from] PlotError),
    /// A CSV could not be written.
    #[error("control demo: {0}")]
    Csv(#[from] RunError),
    /// The closed loop failed.
    #[error("control demo: {0}")]
    Loop(#[from] LoopError),
    /// A recording could not be written (`docs/recordings.md`).
    #[error("control demo: {0}")]
    Record(#[from] hri_record::RecordError),
    /// The robot description could not be loaded.
    #[error("control demo: {0}")]
    Description(#[from] torobo_model::DescriptionError),
    /// The demo cannot run on this robot and joint (names the robot and the joint).
    #[error("control demo on {robot}: {why}")]
    Setup {
        /// The robot's description file.
        robot: String,
        /// What is wrong.
        why: String,
    },
}
