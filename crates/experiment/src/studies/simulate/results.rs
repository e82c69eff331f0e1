//! The results of the runs: per (intention, evidence) pair, the Sim row, the recordings.

use super::config::EVIDENCE;
use super::runs::SimRun;
use crate::analysis::transitions::median;
use crate::analysis::transitions::{
    measure, nearest_primitive, tracking_mse, RunMeasures, TAIL_STEPS,
};
use crate::data::dataset::Dataset;
use crate::error::Error;
use mtrnn_cells::model_file::Model;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The result of one (profile, pair) over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairResult {
    /// Profile (model) index.
    pub profile: usize,
    /// Intention label.
    pub intention: String,
    /// Evidence label.
    pub evidence: String,
    /// Seeds run.
    pub seeds: usize,
    /// Seeds matched (majority of the last [`TAIL_STEPS`] steps classed as the evidence).
    pub matched: usize,
    /// Seeds that switched (a run of [`SWITCH_RUN`](super::SWITCH_RUN) steps of the evidence after
    /// the preroll).
    pub switched: usize,
    /// Median absolute switch step over the seeds that switched.
    pub median_switch_step: Option<f64>,
    /// Median switch latency (steps after the preroll) over the seeds that switched.
    pub median_latency: Option<f64>,
    /// Mean over seeds of the fraction of all steps classed as the evidence.
    pub p_i: f64,
    /// Mean over seeds of the fraction of the steps after the preroll classed as the evidence.
    pub p_i_after: f64,
    /// Mean over seeds of [`tracking_mse`] over the last [`TAIL_STEPS`] steps (rad^2).
    pub tail_mse: f64,
}

/// Summarises the runs of one profile by pair (in `pairs` order), classifying `theta_net` with
/// [`nearest_primitive`] against `recorded` (in [`EVIDENCE`] order).
pub fn pair_results(
    sims: &[SimRun],
    profile: usize,
    pairs: &[(usize, usize)],
    recorded: &[Vec<f64>],
    preroll: usize,
) -> Vec<PairResult> {
    let prims: Vec<&[f64]> = recorded.iter().map(Vec::as_slice).collect();
    pairs
        .iter()
        .map(|&(i, h)| {
            let runs: Vec<&SimRun> = sims
                .iter()
                .filter(|r| r.profile == profile && r.intention == i && r.evidence == h)
                .collect();
            let ms: Vec<(RunMeasures, f64)> = runs
                .iter()
                .map(|r| {
                    // joints per step, from the trace itself
                    let jj = r.trace.theta.len() / r.trace.loss.len().max(1);
                    let classes: Vec<usize> = r
                        .trace
                        .theta
                        .chunks_exact(jj.max(1))
                        .map(|th| nearest_primitive(th, &prims))
                        .collect();
                    (
                        measure(&classes, h, preroll),
                        tracking_mse(&r.trace.theta, &recorded[h], jj.max(1), TAIL_STEPS),
                    )
                })
                .collect();
            let n = ms.len().max(1) as f64;
            let mut sw: Vec<usize> = ms.iter().filter_map(|(m, _)| m.switch_step).collect();
            let mut lat: Vec<usize> = ms.iter().filter_map(|(m, _)| m.latency).collect();
            PairResult {
                profile,
                intention: EVIDENCE[i].to_string(),
                evidence: EVIDENCE[h].to_string(),
                seeds: ms.len(),
                matched: ms.iter().filter(|(m, _)| m.matched).count(),
                switched: sw.len(),
                median_switch_step: median(&mut sw),
                median_latency: median(&mut lat),
                p_i: ms.iter().map(|(m, _)| m.p_i).sum::<f64>() / n,
                p_i_after: ms.iter().map(|(m, _)| m.p_i_after).sum::<f64>() / n,
                tail_mse: ms.iter().map(|(_, t)| t).sum::<f64>() / n,
            }
        })
        .collect()
}

/// The Sim row of a profile: the mean over its pairs with intention != evidence of p(I) over all
/// steps and after the preroll (`None` if there is no such pair).
pub fn sim_row(results: &[PairResult]) -> Option<(f64, f64)> {
    let sel: Vec<&PairResult> = results
        .iter()
        .filter(|r| r.intention != r.evidence)
        .collect();
    if sel.is_empty() {
        return None;
    }
    let n = sel.len() as f64;
    Some((
        sel.iter().map(|r| r.p_i).sum::<f64>() / n,
        sel.iter().map(|r| r.p_i_after).sum::<f64>() / n,
    ))
}

pub(super) fn recorded(
    model: &Model,
    ds: &Dataset,
    dir: &Path,
    label: &str,
) -> Result<Vec<f64>, Error> {
    if !model.labels.iter().any(|l| l == label) {
        return Err(Error::from(hri_sim::Error::Missing {
            what: "the model".into(),
            item: format!("primitive '{label}' (trained: {:?})", model.labels),
        }));
    }
    ds.sequence(label)
        .map(|s| s.values().to_vec())
        .ok_or_else(|| {
            Error::from(hri_sim::Error::Missing {
                what: dir.display().to_string(),
                item: format!("sequence '{label}'"),
            })
        })
}

/// The recordings of [`EVIDENCE`] in `dataset` (checked against `model`'s labels).
pub fn recordings(model: &Model, dataset: &Path) -> Result<Vec<Vec<f64>>, Error> {
    let ds = Dataset::load(dataset)?;
    EVIDENCE
        .iter()
        .map(|l| recorded(model, &ds, dataset, l))
        .collect()
}
