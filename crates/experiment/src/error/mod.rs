//! The crate's one error type: the simulated world's ([`hri_sim::Error`], which also holds the
//! generic failures: a file, a value, a missing item, an argument) wrapped, and a variant per
//! room error of the study, each naming the file, key or trial it concerns.
//!
//! The room sits below the rooms that return it (`jobs`, `studies`, `sweep`): the errors of
//! teaching, of the control demo and of an import live here ([`TeachError`],
//! [`ControlDemoError`], [`ImportError`]) and
//! their rooms re-export them, so no folder imports `error` back (`tests/layering.rs`).
mod control_demo;
mod import;
mod teach;

pub use control_demo::ControlDemoError;
pub use import::ImportError;
pub use teach::TeachError;

use crate::analysis::pca::PcaError;
use crate::plot::PlotError;

/// `Result` with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The error of every job and study of the crate; each names the file, key or trial. The
/// errors of the rooms and lower crates are boxed, so a `Result` stays small on the hot path.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The simulated world failed: a data set, the observer, the human, the control loop, a
    /// training job, a trial or a lower crate ([`hri_sim::Error`], its message unchanged).
    #[error(transparent)]
    Sim(Box<hri_sim::Error>),
    /// The control demo failed.
    #[error(transparent)]
    ControlDemo(Box<ControlDemoError>),
    /// Kinesthetic teaching failed.
    #[error(transparent)]
    Teach(Box<TeachError>),
    /// A recording could not be imported as a data set (`jobs::import`).
    #[error(transparent)]
    Import(Box<ImportError>),
    /// A figure failed.
    #[error(transparent)]
    Plot(Box<PlotError>),
    /// A PCA failed.
    #[error(transparent)]
    Pca(Box<PcaError>),
    /// An NRL file could not be read or written, or NRL cannot represent the model
    /// (`jobs::nrl`).
    #[error(transparent)]
    Nrl(Box<mtrnn_cells::nrl_io::NrlError>),
}

impl Error {
    /// [`hri_sim::Error::Value`]: `what` (the input and key) is wrong, `why`.
    pub fn value(what: &str, why: String) -> Self {
        hri_sim::Error::value(what, why).into()
    }

    /// [`hri_sim::Error::ConfigValueIn`]: the value of `source` in `origin` (a file or the
    /// options) is out of range.
    pub fn config_in(origin: impl std::fmt::Display, source: hri_common::ConfigError) -> Self {
        hri_sim::Error::config_in(origin, source).into()
    }

    /// [`hri_sim::Error::Missing`]: `what` has no `item`.
    pub fn missing(what: &str, item: String) -> Self {
        hri_sim::Error::missing(what, item).into()
    }

    /// A `map_err` adapter giving [`hri_sim::Error::Io`] for `path`.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| hri_sim::Error::io(path)(source).into()
    }

    /// The simulated world's error, if this is one ([`Error::Sim`]).
    pub fn sim(&self) -> Option<&hri_sim::Error> {
        match self {
            Error::Sim(e) => Some(e),
            _ => None,
        }
    }
}

impl From<hri_sim::Error> for Error {
    fn from(e: hri_sim::Error) -> Self {
        Error::Sim(Box::new(e))
    }
}

/// `From` for the errors [`hri_sim::Error`] wraps: through it, into [`Error::Sim`].
macro_rules! from_sim {
    ($($t:ty),* $(,)?) => {$(
        impl From<$t> for Error {
            fn from(e: $t) -> Self {
                Error::Sim(Box::new(hri_sim::Error::from(e)))
            }
        }
    )*};
}

from_sim!(
    hri_sim::data::dataset::DatasetError,
    hri_sim::io::run::RunError,
    hri_sim::io::memory::MemoryError,
    hri_sim::observer::ObserverError,
    hri_sim::sim::control_loop::LoopError,
    hri_sim::sim::human::HumanError,
    hri_record::RecordError,
    mtrnn_cells::TrainError,
    mtrnn_cells::model_file::ModelFileError,
    mtrnn_cells::RegressError,
    torobo_model::PlantError,
    torobo_model::DescriptionError,
    torobo_model::ModelError,
    hybrid_ctrl::CtrlError,
    hri_common::ConfigError,
    pvrnn_core::softmax::CodeError,
);

impl From<ControlDemoError> for Error {
    fn from(e: ControlDemoError) -> Self {
        Error::ControlDemo(Box::new(e))
    }
}

impl From<mtrnn_cells::nrl_io::NrlError> for Error {
    fn from(e: mtrnn_cells::nrl_io::NrlError) -> Self {
        Error::Nrl(Box::new(e))
    }
}

impl From<ImportError> for Error {
    fn from(e: ImportError) -> Self {
        Error::Import(Box::new(e))
    }
}

impl From<TeachError> for Error {
    fn from(e: TeachError) -> Self {
        Error::Teach(Box::new(e))
    }
}

impl From<PlotError> for Error {
    fn from(e: PlotError) -> Self {
        Error::Plot(Box::new(e))
    }
}

impl From<PcaError> for Error {
    fn from(e: PcaError) -> Self {
        Error::Pca(Box::new(e))
    }
}
