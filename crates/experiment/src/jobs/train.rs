//! Training jobs ([`hri_sim::train`]): one profile per job, and the three cognitive profiles of
//! the paper trained on the worker pool.

use std::path::Path;

pub use hri_sim::train::*;

use crate::error::Error;
use crate::jobs::pool::par_map;

/// Trains each of `profiles` into `runs/train-<profile>` on the worker pool, one worker per
/// profile (`cargo xtask train --all`, `reproduce`). A failing profile does not stop the
/// others: the result of every profile is returned, in order. With `progress`, each job adds
/// its bar to it.
pub fn train_profiles(
    profiles: &[String],
    dataset: &Path,
    runs: &Path,
    config: &TrainFile,
    resume: bool,
    progress: Option<&indicatif::MultiProgress>,
) -> Result<Vec<Result<TrainSummary, Error>>, Error> {
    par_map(
        profiles,
        profiles.len(),
        |p| {
            Ok(run_training(TrainJob {
                profile: p.clone(),
                dataset: dataset.to_path_buf(),
                out: runs.join(format!("train-{p}")),
                config: config.clone(),
                resume,
                stop_after: None,
                progress: progress.map(|mp| mp.add(progress_bar(p, config.train.epochs))),
            })
            .map_err(Error::from))
        },
        || {},
    )
}
