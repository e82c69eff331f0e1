//! The crate's one error type: a variant per module and lower-crate error, each naming the file,
//! key or trial it concerns.

use std::path::PathBuf;

use mtrnn_cells::model_file::ModelFileError;
use mtrnn_cells::TrainError;

use crate::data::dataset::DatasetError;
use crate::io::run::RunError;

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The error of every job and study of the crate; each names the file, key or trial.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The data set failed to load.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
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
    /// Anything else, with its context.
    #[error("{0}")]
    Other(String),
}
