//! Trained models meet data sets: loading a run's model and checking that it fits a data set
//! (the same joints, order and limits) before any study uses them.

use std::path::Path;

use mtrnn_cells::model_file::{load_model, Model};

use crate::data::dataset::Dataset;
use crate::error::Error;

/// Loads the model of a run directory.
pub fn load_run_model(dir: &Path) -> Result<Model, Error> {
    Ok(load_model(dir.join("model.bin"))?)
}

/// Limits closer than this (rad) count as equal (they are copied from the manifest, so in
/// practice they are equal to the bit).
const LIMIT_TOLERANCE: f64 = 1e-9;

/// Checks that `model` (read from `model_path`) fits the data set `ds` (loaded from
/// `ds_path`): the same joints in the same order with the same limits, hence the same softmax
/// units per joint. The model's joint table is its softmax code, stored in the model file.
/// Every place where a model meets a data set (eval, simulate, figures, protocol, sweeps)
/// calls this first; the error names both files and the first joint that differs.
pub fn check_model_fits(
    model: &Model,
    model_path: &Path,
    ds: &Dataset,
    ds_path: &Path,
) -> Result<(), Error> {
    let mismatch = |reason: String| Error::Mismatch {
        model: model_path.to_path_buf(),
        dataset: ds_path.to_path_buf(),
        reason,
    };
    let mj = model.net.code().joints();
    let dj = &ds.manifest.joints;
    for i in 0..mj.len().max(dj.len()) {
        match (mj.get(i), dj.get(i)) {
            (Some(m), Some(d)) if m.name != d.name => {
                return Err(mismatch(format!(
                    "joint {} is '{}' in the model, '{}' in the data set",
                    i + 1,
                    m.name,
                    d.name
                )))
            }
            (Some(m), Some(d)) => {
                if (m.min - d.min).abs() > LIMIT_TOLERANCE
                    || (m.max - d.max).abs() > LIMIT_TOLERANCE
                {
                    return Err(mismatch(format!(
                        "joint {} ({}) has limits [{}, {}] rad in the model, [{}, {}] rad in the \
                         data set",
                        i + 1,
                        m.name,
                        m.min,
                        m.max,
                        d.min,
                        d.max
                    )));
                }
            }
            (Some(m), None) => {
                return Err(mismatch(format!(
                    "the model has {} joints, the data set {}; the first missing from the data \
                     set is joint {} ({})",
                    mj.len(),
                    dj.len(),
                    i + 1,
                    m.name
                )))
            }
            (None, Some(d)) => {
                return Err(mismatch(format!(
                    "the model has {} joints, the data set {}; the first missing from the model \
                     is joint {} ({})",
                    mj.len(),
                    dj.len(),
                    i + 1,
                    d.name
                )))
            }
            (None, None) => unreachable!("i < max(len)"),
        }
    }
    if let Some(l) = model.labels.iter().find(|l| ds.sequence(l).is_none()) {
        return Err(mismatch(format!(
            "the model was trained on a primitive '{l}' the data set does not have (model: \
             {:?}, data set: {:?})",
            model.labels,
            ds.labels()
        )));
    }
    Ok(())
}
