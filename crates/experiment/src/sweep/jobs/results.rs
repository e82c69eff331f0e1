//! What a simulate job writes: `results.json` (per-run records, the protocol's Simulation row
//! and the trials with the simulated human).

use serde::{Deserialize, Serialize};

use crate::jobs::train::LogRow;
use crate::studies::simulate::{measure, nearest_primitive, PairResult, SimRun, EVIDENCE};

/// One run (pair, seed) of a simulate job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Intention label.
    pub intention: String,
    /// Evidence label.
    pub evidence: String,
    /// Error-regression seed.
    pub seed: u64,
    /// Fraction of all steps classed as the evidence.
    pub p_i: f64,
    /// Fraction of the steps after the preroll classed as the evidence.
    pub p_i_after: f64,
    /// Majority of the last steps classed as the evidence.
    pub matched: bool,
    /// Absolute switch step.
    pub switch_step: Option<usize>,
    /// Switch step minus the preroll.
    pub latency: Option<usize>,
}

/// `results.json` of a simulate job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimResults {
    /// The job id.
    pub job_id: String,
    /// Its training's id.
    pub train_id: String,
    /// The training `w`.
    pub w: f64,
    /// The profile name, if any.
    pub profile: Option<String>,
    /// The training seed.
    pub train_seed: u64,
    /// The preroll.
    pub preroll: usize,
    /// Steps per run.
    pub steps: usize,
    /// Error-regression seeds per pair.
    pub er_seeds: u64,
    /// Sim row: p(I) over all steps, mean over the pairs i != h and the seeds.
    pub p_i: f64,
    /// Sim row after the preroll.
    pub p_i_after: f64,
    /// Per pair, over the seeds.
    pub pairs: Vec<PairResult>,
    /// Every run.
    pub runs: Vec<RunRecord>,
    /// The training's last log row.
    pub train_final: Option<LogRow>,
    /// The protocol's Simulation row, when `simulate.protocol_seeds > 0`.
    #[serde(default)]
    pub protocol: Option<ProtocolRow>,
    /// The protocol's trials with the simulated human, when `simulate.protocol_trials > 0`.
    #[serde(default)]
    pub human_trials: Vec<HumanTrial>,
}

/// One trial of the protocol with the simulated human (Tables II and III) for one model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HumanTrial {
    /// The robot's intention.
    pub intention: String,
    /// The human's target.
    pub target: String,
    /// Trial 1, 2 or 3 (the human's schedule: lead and stiffness grow).
    pub trial: usize,
    /// The trial's seed.
    pub seed: u64,
    /// p(I): fraction of steps whose `theta_net` the observer classes as the target.
    pub p_i: f64,
    /// p(B): the same for the measured posture `theta_hat`.
    pub p_b: f64,
    /// Mean effort `E_t` (summed `|tau_ext_hat|` over the learned joints) over the steps, N m.
    pub effort_mean: f64,
    /// Standard deviation of `E_t` over the steps, N m.
    pub effort_sd: f64,
    /// Mean share of arm joints in the compliant scheme.
    pub compliant_share: f64,
}

/// One pairing of the protocol's Simulation row (means over the trial seeds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolPair {
    /// The robot's intention.
    pub intention: String,
    /// The played-back target.
    pub target: String,
    /// p(I): fraction of steps whose `theta_net` the observer classes as the target.
    pub p_i: f64,
    /// p(B): the same for the measured posture `theta_hat`.
    pub p_b: f64,
    /// p(I) over the steps after the preroll.
    pub p_i_after: f64,
    /// p(B) over the steps after the preroll.
    pub p_b_after: f64,
}

/// The protocol's Simulation row of one model: playback trials through the plant and the
/// hybrid controller, classified by the regression observer (`docs/protocol.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolRow {
    /// Trial seeds per pairing.
    pub seeds: u64,
    /// Mean over the 6 pairings and the seeds of p(I).
    pub p_i: f64,
    /// Mean of p(B).
    pub p_b: f64,
    /// Mean of p(I) after the preroll.
    pub p_i_after: f64,
    /// Mean of p(B) after the preroll.
    pub p_b_after: f64,
    /// Per pairing, in the protocol's order.
    pub pairs: Vec<ProtocolPair>,
    /// Every playback trial (pairing x trial seed), in the order run: the trial-to-trial spread
    /// within one model (empty in results written before this field existed).
    #[serde(default)]
    pub trials: Vec<PlaybackTrial>,
}

/// One playback trial of the protocol's Simulation row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlaybackTrial {
    /// The robot's intention.
    pub intention: String,
    /// The played-back target.
    pub target: String,
    /// The trial's seed.
    pub seed: u64,
    /// p(I) over all steps.
    pub p_i: f64,
    /// p(B) over all steps.
    pub p_b: f64,
    /// p(I) after the preroll.
    pub p_i_after: f64,
    /// p(B) after the preroll.
    pub p_b_after: f64,
}

/// The per-run records of a simulate job.
pub(super) fn run_records(
    sims: &[SimRun],
    recorded: &[Vec<f64>],
    preroll: usize,
) -> Vec<RunRecord> {
    let prims: Vec<&[f64]> = recorded.iter().map(Vec::as_slice).collect();
    sims.iter()
        .map(|r| {
            let j = r.trace.theta.len() / r.trace.loss.len().max(1);
            let classes: Vec<usize> = r
                .trace
                .theta
                .chunks_exact(j.max(1))
                .map(|th| nearest_primitive(th, &prims))
                .collect();
            let m = measure(&classes, r.evidence, preroll);
            RunRecord {
                intention: EVIDENCE[r.intention].to_string(),
                evidence: EVIDENCE[r.evidence].to_string(),
                seed: r.seed,
                p_i: m.p_i,
                p_i_after: m.p_i_after,
                matched: m.matched,
                switch_step: m.switch_step,
                latency: m.latency,
            }
        })
        .collect()
}
