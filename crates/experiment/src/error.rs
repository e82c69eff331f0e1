//! The crate's one error type: a variant per module and lower-crate error, each naming the file,
//! key or trial it concerns.

use std::path::PathBuf;

use mtrnn_cells::model_file::ModelFileError;
use mtrnn_cells::TrainError;

use crate::analysis::pca::PcaError;
use crate::data::dataset::DatasetError;
use crate::io::run::RunError;
use crate::jobs::teach::TeachError;
use crate::observer::ObserverError;
use crate::plot::PlotError;
use crate::sim::control_loop::LoopError;
use crate::sim::human::HumanError;
use crate::studies::control_demo::ControlDemoError;

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The error of every job and study of the crate; each names the file, key or trial.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The data set failed to load.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A trial recording could not be written (`docs/recordings.md`).
    #[error(transparent)]
    Record(#[from] hri_record::RecordError),
    /// Training could not be set up.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The run directory could not be written.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A checkpoint or model file failed.
    #[error(transparent)]
    File(#[from] ModelFileError),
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
    /// `--resume` with a configuration that differs from the run's.
    #[error("{}: cannot resume: the configuration differs from the run's ({}): {}; start a new \
             run with another --out, or resume with the run's configuration",
        .dir.display(), crate::io::run::MANIFEST_FILE, .differences.join("; "))]
    ResumeMismatch {
        /// The run directory.
        dir: PathBuf,
        /// Each difference as `key: run's value -> this call's value`.
        differences: Vec<String>,
    },
    /// The job would need more memory than the limit ([`crate::io::memory`]).
    #[error(transparent)]
    Memory(#[from] crate::io::memory::MemoryError),
    /// The observer failed to train, load or classify.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The simulated human's configuration or motion failed.
    #[error(transparent)]
    Human(#[from] HumanError),
    /// The closed control loop failed.
    #[error(transparent)]
    Loop(#[from] LoopError),
    /// The control demo failed.
    #[error(transparent)]
    ControlDemo(#[from] ControlDemoError),
    /// Kinesthetic teaching failed.
    #[error(transparent)]
    Teach(#[from] TeachError),
    /// A figure failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A PCA failed.
    #[error(transparent)]
    Pca(#[from] PcaError),
    /// Error regression failed.
    #[error(transparent)]
    Regress(#[from] mtrnn_cells::RegressError),
    /// A network configuration is out of range.
    #[error(transparent)]
    NetworkConfig(#[from] mtrnn_cells::ConfigError),
    /// The robot model failed.
    #[error(transparent)]
    Model(#[from] torobo_model::ModelError),
    /// The plant failed.
    #[error(transparent)]
    Plant(#[from] torobo_model::PlantError),
    /// The controller rejected its configuration.
    #[error(transparent)]
    Ctrl(#[from] hybrid_ctrl::CtrlError),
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
    Code(#[from] pvrnn_core::softmax::CodeError),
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
