//! A training job: one cognitive profile of the paper trained on a data set, with a run
//! directory, a CSV log, checkpoints, exact resume and a progress bar (spec section 3).

mod config;
mod log;
mod run;

pub use config::{profile_w_overrides, TrainFile, TrainJob, CONFIGURED_W};
pub use log::{code_for, read_log, LogRow, TrainSummary};
pub use run::{progress_bar, run_training, CHECKPOINT_SECONDS, CHECKPOINT_SECONDS_ENV};
