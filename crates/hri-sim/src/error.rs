//! The crate's one error type: a variant per room and lower-crate error, each naming the file,
//! key or trial it concerns. It sits below the rooms that return it (`models`, `train`,
//! `trial`) and above the rooms whose errors it wraps (`io`, `data`, `sim`, `observer`), so no
//! folder imports it back (`tests/layering.rs`).

use std::path::PathBuf;

use mtrnn_cells::model_file::ModelFileError;
use mtrnn_cells::TrainError;

use crate::data::dataset::DatasetError;
use crate::io::run::RunError;
use crate::observer::ObserverError;
use crate::sim::control_loop::LoopError;
use crate::sim::human::HumanError;

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The error of every job and trial of the crate; each names the file, key or trial. The
/// errors of the rooms and lower crates are boxed, so a `Result` stays small on the hot path.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The data set failed to load.
    #[error(transparent)]
    Dataset(Box<DatasetError>),
    /// A trial recording could not be written (`docs/recordings.md`).
    #[error(transparent)]
    Record(Box<hri_record::RecordError>),
    /// Training could not be set up.
    #[error(transparent)]
    Train(Box<TrainError>),
    /// The run directory could not be written.
    #[error(transparent)]
    Run(Box<RunError>),
    /// A checkpoint or model file failed.
    #[error(transparent)]
    File(Box<ModelFileError>),
    /// A config file is malformed or a value out of range.
    #[error("{path}: {message}")]
    Config {
        /// The config file.
        path: PathBuf,
        /// What went wrong: the read or parse error, or the value out of range.
        message: String,
    },
    /// A model does not fit a data set (other joints, order or limits).
    #[error("{}: does not fit the data set {}: {reason}", .model.display(), .dataset.display())]
    Mismatch {
        /// The model file.
        model: PathBuf,
        /// The data-set directory.
        dataset: PathBuf,
        /// The first difference.
        reason: String,
    },
    /// The loss became NaN or infinite: training stopped at once.
    #[error("{}: training diverged at epoch {epoch}: {term} is {value} (loss {loss}); {}; \
             lower train.adam.alpha or check the data",
        .dir.display(),
        match .last_checkpoint {
            Some(e) => format!("the last finite checkpoint (epoch {e}) is kept in checkpoint.bin"),
            None => "no checkpoint was written".to_owned(),
        })]
    Diverged {
        /// The run directory.
        dir: PathBuf,
        /// The epoch whose loss is not finite (1-based).
        epoch: u64,
        /// The first non-finite term (`recon`, `kl_<layer>`, `parameters`, or `loss`).
        term: String,
        /// Its value.
        value: f64,
        /// The total loss.
        loss: f64,
        /// The epoch of the checkpoint on disk, if any.
        last_checkpoint: Option<u64>,
    },
    /// SIGINT or SIGTERM stopped the training ([`crate::io::signals`]); its lock is released.
    #[error("{}: interrupted by {signal} at epoch {epoch}; {}",
        .dir.display(),
        match .last_checkpoint {
            Some(e) => format!("checkpoint.bin holds epoch {e}: resume continues from it"),
            None => "no checkpoint was written: the run starts again".to_owned(),
        })]
    Interrupted {
        /// The run directory.
        dir: PathBuf,
        /// The signal's name.
        signal: String,
        /// The epochs done.
        epoch: u64,
        /// The epoch of the checkpoint on disk, if any.
        last_checkpoint: Option<u64>,
    },
    /// `--resume` with a configuration that differs from the run's.
    #[error("{}: cannot resume: the configuration differs from the run's ({}): {}; start a new \
             run in another directory (`train --runs DIR`), or resume with the run's configuration",
        .dir.display(), crate::io::run::MANIFEST_FILE, .differences.join("; "))]
    ResumeMismatch {
        /// The run directory.
        dir: PathBuf,
        /// Each difference as `key: run's value -> this call's value`.
        differences: Vec<String>,
    },
    /// The job would need more memory than the limit ([`crate::io::memory`]).
    #[error(transparent)]
    Memory(Box<crate::io::memory::MemoryError>),
    /// The observer failed to train, load or classify.
    #[error(transparent)]
    Observer(Box<ObserverError>),
    /// The simulated human's configuration or motion failed.
    #[error(transparent)]
    Human(Box<HumanError>),
    /// The closed control loop failed.
    #[error(transparent)]
    Loop(Box<LoopError>),
    /// Error regression failed.
    #[error(transparent)]
    Regress(Box<mtrnn_cells::RegressError>),
    /// A configuration value is out of range (the workspace's one shape of a config error,
    /// naming the key and the value; e.g. a network config rejected by mtrnn-cells).
    #[error(transparent)]
    ConfigValue(Box<hri_common::ConfigError>),
    /// A configuration value is out of range, in the config `origin` names: its file, or the
    /// options it belongs to (e.g. `protocol config`, `simulation`).
    #[error("{origin}: {source}")]
    ConfigValueIn {
        /// The config file, or the options.
        origin: String,
        /// The key, its value and the rule it breaks.
        source: Box<hri_common::ConfigError>,
    },
    /// The robot model failed.
    #[error(transparent)]
    Model(Box<torobo_model::ModelError>),
    /// A robot description did not load.
    #[error(transparent)]
    Robot(Box<torobo_model::DescriptionError>),
    /// The plant failed.
    #[error(transparent)]
    Plant(Box<torobo_model::PlantError>),
    /// The controller rejected its configuration.
    #[error(transparent)]
    Ctrl(Box<hybrid_ctrl::CtrlError>),
    /// A file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is malformed (a log, a run manifest).
    #[error("{}: {why}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line where known.
        why: String,
    },
    /// A value of a configuration or an input is out of range or inconsistent.
    #[error("{what}: {why}")]
    Value {
        /// The configuration or input, e.g. `protocol config` or a file path, and the key.
        what: String,
        /// What is wrong and what is required.
        why: String,
    },
    /// A command-line argument is out of range (e.g. zero seeds).
    #[error("{0}")]
    Argument(String),
    /// A run directory is in a state the job cannot continue from.
    #[error("{}: {why}", .dir.display())]
    RunState {
        /// The run directory.
        dir: PathBuf,
        /// What is wrong and what to do.
        why: String,
    },
    /// A profile name that is not rigid, mod or flex.
    #[error("unknown profile '{0}': expected rigid, mod or flex")]
    Profile(String),
    /// The softmax code could not be built or a value not encoded.
    #[error("softmax code: {0}")]
    Code(Box<pvrnn_core::softmax::CodeError>),
    /// Something a job needs is missing from its inputs (a primitive, a sequence, a trial).
    #[error("{what}: no {item}")]
    Missing {
        /// Where it was looked for (a file, the model, the observer).
        what: String,
        /// What is missing.
        item: String,
    },
    /// A worker thread panicked (a bug): the only error without a typed cause.
    #[error("{0}")]
    Panicked(String),
}

impl Error {
    /// [`Error::Value`]: `what` (the input and key) is wrong, `why`.
    pub fn value(what: &str, why: String) -> Self {
        Error::Value {
            what: what.into(),
            why,
        }
    }

    /// [`Error::ConfigValueIn`]: the value of `source` in `origin` (a file or the options) is
    /// out of range.
    pub fn config_in(origin: impl std::fmt::Display, source: hri_common::ConfigError) -> Self {
        Error::ConfigValueIn {
            origin: origin.to_string(),
            source: Box::new(source),
        }
    }

    /// [`Error::Missing`]: `what` has no `item`.
    pub fn missing(what: &str, item: String) -> Self {
        Error::Missing {
            what: what.into(),
            item,
        }
    }

    /// A `map_err` adapter giving [`Error::Io`] for `path`.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

impl From<DatasetError> for Error {
    fn from(e: DatasetError) -> Self {
        Error::Dataset(Box::new(e))
    }
}

impl From<hri_record::RecordError> for Error {
    fn from(e: hri_record::RecordError) -> Self {
        Error::Record(Box::new(e))
    }
}

impl From<TrainError> for Error {
    fn from(e: TrainError) -> Self {
        Error::Train(Box::new(e))
    }
}

impl From<RunError> for Error {
    fn from(e: RunError) -> Self {
        Error::Run(Box::new(e))
    }
}

impl From<ModelFileError> for Error {
    fn from(e: ModelFileError) -> Self {
        Error::File(Box::new(e))
    }
}

impl From<ObserverError> for Error {
    fn from(e: ObserverError) -> Self {
        Error::Observer(Box::new(e))
    }
}

impl From<HumanError> for Error {
    fn from(e: HumanError) -> Self {
        Error::Human(Box::new(e))
    }
}

impl From<LoopError> for Error {
    fn from(e: LoopError) -> Self {
        Error::Loop(Box::new(e))
    }
}

impl From<mtrnn_cells::RegressError> for Error {
    fn from(e: mtrnn_cells::RegressError) -> Self {
        Error::Regress(Box::new(e))
    }
}

impl From<crate::io::memory::MemoryError> for Error {
    fn from(e: crate::io::memory::MemoryError) -> Self {
        Error::Memory(Box::new(e))
    }
}

impl From<torobo_model::PlantError> for Error {
    fn from(e: torobo_model::PlantError) -> Self {
        Error::Plant(Box::new(e))
    }
}

impl From<torobo_model::DescriptionError> for Error {
    fn from(e: torobo_model::DescriptionError) -> Self {
        Error::Robot(Box::new(e))
    }
}

impl From<torobo_model::ModelError> for Error {
    fn from(e: torobo_model::ModelError) -> Self {
        Error::Model(Box::new(e))
    }
}

impl From<hybrid_ctrl::CtrlError> for Error {
    fn from(e: hybrid_ctrl::CtrlError) -> Self {
        Error::Ctrl(Box::new(e))
    }
}

impl From<hri_common::ConfigError> for Error {
    fn from(e: hri_common::ConfigError) -> Self {
        Error::ConfigValue(Box::new(e))
    }
}

impl From<pvrnn_core::softmax::CodeError> for Error {
    fn from(e: pvrnn_core::softmax::CodeError) -> Self {
        Error::Code(Box::new(e))
    }
}
