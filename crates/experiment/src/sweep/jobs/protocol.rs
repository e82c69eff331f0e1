//! The protocol stage of a simulate job: playback trials and trials with the simulated
//! human, classified by the regression observer.

use super::results::{HumanTrial, PlaybackTrial, ProtocolPair, ProtocolRow};
use crate::error::Error;
use crate::jobs::pool::par_map;
use crate::sweep::grid::Cell;

/// The protocol stage of one model with the cell's steps, preroll and regression: the
/// Simulation row ([`ProtocolRow`], `simulate.protocol_seeds` playback trials per pairing) and
/// the trials with the simulated human ([`HumanTrial`], `simulate.protocol_trials` per
/// pairing), classified by the regression observer trained on the cell's data set.
pub(super) fn protocol_stage(
    cell: &Cell,
    model: &mtrnn_cells::model_file::Model,
    threads: usize,
) -> Result<(Option<ProtocolRow>, Vec<HumanTrial>), Error> {
    use crate::observer::{Observer, ObserverConfig};
    use crate::studies::protocol::{
        run_trial, trial_seed, ProtocolConfig, TrialKind, TrialSpec, TrialSummary, TrialTrace,
        PAIRINGS,
    };
    let s = &cell.simulate;
    if s.protocol_seeds == 0 && s.protocol_trials == 0 {
        return Ok((None, Vec::new()));
    }
    let cfg = ProtocolConfig {
        steps: s.steps,
        playback_preroll: s.preroll,
        regressor: s.regressor.clone(),
        human: s.human.clone(),
        threads: threads.max(1),
        ..ProtocolConfig::default()
    };
    cfg.validate().map_err(Error::from)?;
    let ds = crate::data::dataset::Dataset::load(&cell.dataset).map_err(Error::from)?;
    let (observer, _) = Observer::train(&ds, &ObserverConfig::default()).map_err(Error::from)?;
    let labels = observer.labels().to_vec();
    let prims: Vec<Vec<f64>> = labels
        .iter()
        .map(|l| {
            ds.sequence(l)
                .map(|q| q.values().to_vec())
                .ok_or_else(|| Error::value(&cell.dataset, format!("no sequence '{l}'")))
        })
        .collect::<Result<_, _>>()?;
    let pos = |names: &[String], l: &str, what: &str| {
        names
            .iter()
            .position(|n| n == l)
            .ok_or_else(|| format!("{what} has no primitive '{l}'"))
    };
    // (pairing, trial, seed): trial 0 is a playback trial of the Simulation row
    let mut trials: Vec<(usize, usize, u64)> = Vec::new();
    for k in 0..PAIRINGS.len() {
        for j in 0..s.protocol_seeds {
            trials.push((k, 0, trial_seed(s.seed_base + j, 0, k, 0)));
        }
        for t in 1..=s.protocol_trials {
            trials.push((k, t, trial_seed(s.seed_base, 0, k, t)));
        }
    }
    let sums: Vec<(usize, usize, u64, TrialSummary)> = par_map(
        &trials,
        threads.max(1),
        |&(k, trial, seed)| {
            let (il, hl) = PAIRINGS[k];
            let intention = pos(&model.labels, il, "model").map_err(|why| {
                crate::error::Error::from(hri_sim::Error::Value {
                    what: "sweep protocol".into(),
                    why,
                })
            })?;
            let target = pos(&labels, hl, "observer").map_err(|why| {
                crate::error::Error::from(hri_sim::Error::Value {
                    what: "sweep protocol".into(),
                    why,
                })
            })?;
            let spec = TrialSpec {
                intention,
                target,
                kind: if trial == 0 {
                    TrialKind::Playback
                } else {
                    TrialKind::Human
                },
                trial,
                seed,
            };
            let steps = run_trial(model, &observer, &prims, spec, &cfg)?;
            let t = TrialTrace {
                profile: 0,
                pairing: k,
                trial,
                seed,
                steps,
            };
            let from = if trial == 0 { s.preroll } else { 0 };
            Ok((k, trial, seed, t.summary_from(target, from)))
        },
        || {},
    )?;
    let human: Vec<HumanTrial> = sums
        .iter()
        .filter(|(_, t, _, _)| *t > 0)
        .map(|&(k, trial, seed, x)| HumanTrial {
            intention: PAIRINGS[k].0.to_string(),
            target: PAIRINGS[k].1.to_string(),
            trial,
            seed,
            p_i: x.p_i,
            p_b: x.p_b,
            effort_mean: x.effort_mean,
            effort_sd: x.effort_sd,
            compliant_share: x.compliant_share,
        })
        .collect();
    if s.protocol_seeds == 0 {
        return Ok((None, human));
    }
    let mean = |v: &[f64]| crate::analysis::stats::mean(v);
    let pairs: Vec<ProtocolPair> = (0..PAIRINGS.len())
        .map(|k| {
            let sel: Vec<&TrialSummary> = sums
                .iter()
                .filter(|(x, t, _, _)| *x == k && *t == 0)
                .map(|(_, _, _, s)| s)
                .collect();
            let m = |f: &dyn Fn(&TrialSummary) -> f64| {
                mean(&sel.iter().map(|s| f(s)).collect::<Vec<_>>())
            };
            ProtocolPair {
                intention: PAIRINGS[k].0.to_string(),
                target: PAIRINGS[k].1.to_string(),
                p_i: m(&|s| s.p_i),
                p_b: m(&|s| s.p_b),
                p_i_after: m(&|s| s.p_i_after),
                p_b_after: m(&|s| s.p_b_after),
            }
        })
        .collect();
    let trials: Vec<PlaybackTrial> = sums
        .iter()
        .filter(|(_, t, _, _)| *t == 0)
        .map(|&(k, _, seed, x)| PlaybackTrial {
            intention: PAIRINGS[k].0.to_string(),
            target: PAIRINGS[k].1.to_string(),
            seed,
            p_i: x.p_i,
            p_b: x.p_b,
            p_i_after: x.p_i_after,
            p_b_after: x.p_b_after,
        })
        .collect();
    let m = |f: &dyn Fn(&ProtocolPair) -> f64| mean(&pairs.iter().map(f).collect::<Vec<_>>());
    Ok((
        Some(ProtocolRow {
            seeds: s.protocol_seeds,
            p_i: m(&|p| p.p_i),
            p_b: m(&|p| p.p_b),
            p_i_after: m(&|p| p.p_i_after),
            p_b_after: m(&|p| p.p_b_after),
            pairs,
            trials,
        }),
        human,
    ))
}
