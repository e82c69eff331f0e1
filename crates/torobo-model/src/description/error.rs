//! Errors of loading a robot description; each names the file, and the key and the joint where
//! there is one.

use thiserror::Error;

use crate::error::{ModelError, PlantError};

/// What can go wrong loading a [`crate::RobotDescription`].
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DescriptionError {
    /// The description file could not be read.
    #[error("robot description {file}: cannot read: {msg}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        msg: String,
    },
    /// The file is not TOML of the description's keys (unknown keys are errors).
    #[error("robot description {file}: {msg}")]
    Toml {
        /// The file.
        file: String,
        /// The parser's message (names the key and line).
        msg: String,
    },
    /// The robot's URDF (with its armature sidecar) did not load.
    #[error("robot description {file}: URDF: {source}")]
    Model {
        /// The description file.
        file: String,
        /// The loader's error (names the URDF and the element), boxed: it is large.
        source: Box<ModelError>,
    },
    /// A value is missing, out of range or names something the robot does not have.
    #[error("robot description {file}: `{key}`{}: {why}", joint.as_ref().map(|j| format!(" (joint {j})")).unwrap_or_default())]
    Invalid {
        /// The file.
        file: String,
        /// The key (`learned[3]`, `joints."left_arm/joint_1".viscous`, `hands[0]`).
        key: String,
        /// The joint concerned, when there is one.
        joint: Option<String>,
        /// What is wrong.
        why: String,
    },
    /// The plant's configuration does not fit the robot.
    #[error("robot description {file}: plant: {source}")]
    Plant {
        /// The file.
        file: String,
        /// The plant's check (names the key).
        source: PlantError,
    },
}
