//! The error of kinesthetic teaching (room `jobs`, `teach`), which re-exports it.

use hri_common::ConfigError;
use hri_sim::data::dataset::DatasetError;
use hri_sim::sim::control_loop::LoopError;
use hri_sim::sim::human::HumanError;
use hybrid_ctrl::CtrlError;
use torobo_model::{DescriptionError, PlantError};

/// Errors of the recording.
#[derive(Debug, thiserror::Error)]
pub enum TeachError {
    /// A recording could not be written (`docs/recordings.md`).
    #[error("teach: {0}")]
    Record(#[from] hri_record::RecordError),
    /// A configuration value is out of range; the key is dotted for nested tables
    /// (`demonstrator.max_force`).
    #[error("teach config{}: {source}", hri_common::origin_suffix(origin))]
    Config {
        /// The file the value came from (empty when validating a config built in memory).
        origin: String,
        /// The key, the rejected value and the accepted range.
        source: ConfigError,
    },
    /// A configuration file could not be read or parsed.
    #[error("teach config {origin}: {message}")]
    Parse {
        /// File name or other origin.
        origin: String,
        /// The parser's or the file system's message.
        message: String,
    },
    /// The controller configuration is invalid.
    #[error("teach config: controller: {0}")]
    Controller(#[from] CtrlError),
    /// The plant configuration is invalid.
    #[error("teach config: plant: {0}")]
    Plant(#[from] PlantError),
    /// The designed data set cannot be taught.
    #[error("teach: designed data set `{name}`: {reason}")]
    Designed {
        /// Data-set name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The demonstrator could not be built.
    #[error("teach: primitive {label}: demonstrator: {source}")]
    Human {
        /// Primitive label.
        label: String,
        /// The cause.
        source: HumanError,
    },
    /// The closed loop failed (plant divergence, bad posture).
    #[error("teach: primitive {label}: {source}")]
    Loop {
        /// Primitive label.
        label: String,
        /// The cause (boxed: it is large).
        source: Box<LoopError>,
    },
    /// The robot's description file is missing or invalid (it names the file).
    #[error("teach: {0}")]
    Robot(#[from] DescriptionError),
    /// The recording is not a valid data set, or could not be written.
    #[error("teach: {0}")]
    Dataset(#[from] DatasetError),
    /// The report could not be written.
    #[error("teach: {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

impl From<ConfigError> for TeachError {
    /// A value out of range of a config built in memory (no origin).
    fn from(source: ConfigError) -> Self {
        TeachError::Config {
            origin: String::new(),
            source,
        }
    }
}

impl TeachError {
    /// The same error, a [`TeachError::Config`] naming the file `origin`.
    pub(crate) fn in_file(self, origin: &str) -> Self {
        match self {
            TeachError::Config { source, .. } => TeachError::Config {
                origin: origin.to_string(),
                source,
            },
            other => other,
        }
    }
}
