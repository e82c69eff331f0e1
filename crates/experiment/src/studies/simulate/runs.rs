//! One error-regression run against a played-back recording, and the runs of a model (one
//! per intention, evidence and seed).

pub use hri_sim::trial::playback::playback_posture;

use super::config::EVIDENCE;
use crate::error::Error;
use crate::jobs::pool::par_map;
use crate::paper::Profile;
use crate::sim::record::{Probe, RecordPlan};
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::{Regressor, RegressorConfig};

/// One simulated run: profile, evidence, seed and per-step outputs of the regressor.
#[derive(Clone, Debug, PartialEq)]
pub struct SimRun {
    /// Index into [`Profile::ALL`].
    pub profile: usize,
    /// Intention, index into [`EVIDENCE`].
    pub intention: usize,
    /// Evidence, index into [`EVIDENCE`].
    pub evidence: usize,
    /// Regressor seed.
    pub seed: u64,
    /// What the regressor produced.
    pub trace: Trace,
}

/// Per-step outputs of one regressor run.
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// Loss of the best iteration per step (NaN before the window is full).
    pub loss: Vec<f64>,
    /// `theta_net(n)`, row-major `steps x J` (rad).
    pub theta: Vec<f64>,
    /// Window-end posterior `d` of the High layer, row-major `steps x d_high`.
    pub d_high: Vec<f64>,
}

fn check_recording(what: &str, p: &[f64], j: usize) -> Result<(), Error> {
    let t_len = p.len() / j.max(1);
    if j == 0 || t_len == 0 || p.len() != t_len * j {
        return Err(Error::value(
            what,
            format!(
                "{} values is not a whole number of {j}-joint postures",
                p.len()
            ),
        ));
    }
    Ok(())
}

/// Runs the regressor of `model` with intention `intention` and meta-prior `w` for `steps`
/// network steps, the recorded primitive `evidence` (`T x J`) looped as the measured posture.
pub fn simulate_run(
    model: &Model,
    intention: usize,
    evidence: &[f64],
    seed: u64,
    steps: usize,
    w: f64,
) -> Result<Trace, Error> {
    let cfg = RegressorConfig {
        intention,
        seed,
        w,
        ..Default::default()
    };
    simulate_run_cfg(model, evidence, evidence, 0, steps, &cfg)
}

/// The general run: the regressor configured by `cfg` (its intention and seed included) for
/// `steps` calls, given [`playback_posture`]`(n, own, evidence, preroll)` at call `n`.
pub fn simulate_run_cfg(
    model: &Model,
    own: &[f64],
    evidence: &[f64],
    preroll: usize,
    steps: usize,
    cfg: &RegressorConfig,
) -> Result<Trace, Error> {
    simulate_run_recorded(model, own, evidence, preroll, steps, cfg, None)
}

/// [`simulate_run_cfg`], recorded into `probe` when given: per step `/theta_net`, `/latent`,
/// and the output posture as `/joint_states` and `/tf` (torso and head at 0 rad), so a viewer
/// draws the network's motion (`docs/recordings.md`).
///
/// With a burn-in ([`RegressorConfig::burn_in`] = B > 0) the regressor first makes B calls
/// that only generate (given the playback's first posture, which it discards); then come the
/// `steps` calls of the run, call `B + n` given [`playback_posture`]`(n, ..)`. The trace (and
/// the recording) holds those `steps` calls only, numbered from 1.
pub fn simulate_run_recorded(
    model: &Model,
    own: &[f64],
    evidence: &[f64],
    preroll: usize,
    steps: usize,
    cfg: &RegressorConfig,
    mut probe: Option<&mut Probe>,
) -> Result<Trace, Error> {
    let j = model.net.code().n_joints();
    check_recording("evidence", evidence, j)?;
    check_recording("the intention's recording", own, j)?;
    let mut reg = Regressor::new(&model.net, &model.a, cfg.clone())?;
    let dh = model.net.config().layers.last().map_or(0, |l| l.d);
    let mut loss = Vec::with_capacity(steps);
    let mut theta = Vec::with_capacity(steps * j);
    let mut d_high = Vec::with_capacity(steps * dh);
    // The recording draws its robot, the learned joints from theta_net, the others at 0.
    let robot = probe.as_deref().map(|p| p.robot().clone());
    let mut q = vec![0.0; robot.as_ref().map_or(0, |r| r.n_joints())];
    let burn_in = cfg.burn_in;
    for _ in 0..burn_in {
        reg.step(playback_posture(1, own, evidence, preroll, j))?;
    }
    for n in 1..=steps {
        let out = reg.step(playback_posture(n, own, evidence, preroll, j))?;
        loss.push(out.loss);
        theta.extend_from_slice(&out.theta_net);
        d_high.extend_from_slice(out.d_high());
        if let (Some(p), Some(robot)) = (probe.as_deref_mut(), &robot) {
            let t = (n - 1) as f64 / crate::paper::NETWORK_HZ;
            robot.scatter_learned(&out.theta_net, &mut q);
            p.posture(t, &q)?;
            p.network_with(t, None, n, out, &model.net)?;
        }
    }
    Ok(Trace {
        loss,
        theta,
        d_high,
    })
}

/// One simulated run to do: model (profile), pair and seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSpec {
    /// Index into the models given to [`run_specs`].
    pub profile: usize,
    /// Intention, index into [`EVIDENCE`].
    pub intention: usize,
    /// Evidence, index into [`EVIDENCE`].
    pub evidence: usize,
    /// Regressor seed.
    pub seed: u64,
}

/// The runs of `specs` with `threads` workers (results in spec order): model `models[p]` with
/// regression settings `regressors[p]` (intention and seed set per run), the recordings
/// `recorded` (in [`EVIDENCE`] order), `steps` calls with `preroll`. `done` is called per run.
#[allow(clippy::too_many_arguments)]
pub fn run_specs(
    models: &[&Model],
    regressors: &[RegressorConfig],
    recorded: &[Vec<f64>],
    specs: &[RunSpec],
    steps: usize,
    preroll: usize,
    threads: usize,
    done: impl Fn() + Sync,
) -> Result<Vec<SimRun>, Error> {
    run_specs_recorded(
        models, regressors, recorded, specs, steps, preroll, threads, done, None,
    )
}

/// [`run_specs`], recording the runs `plan` selects (TRIAL of the selection = the seed) as
/// `<dir>/sim_<profile>_<IE>_seed<seed>.mcap`.
#[allow(clippy::too_many_arguments)]
pub fn run_specs_recorded(
    models: &[&Model],
    regressors: &[RegressorConfig],
    recorded: &[Vec<f64>],
    specs: &[RunSpec],
    steps: usize,
    preroll: usize,
    threads: usize,
    done: impl Fn() + Sync,
    plan: Option<&RecordPlan>,
) -> Result<Vec<SimRun>, Error> {
    // One posture per network step: /tf at every one.
    let plan = plan.map(|p| RecordPlan {
        config: hri_record::RecordConfig {
            tf_every: 1,
            ..p.config.clone()
        },
        ..p.clone()
    });
    let plan = plan.as_ref();
    if let Some(p) = plan {
        p.create_dir()?;
    }
    let intentions: Vec<Vec<usize>> = models
        .iter()
        .map(|m| {
            EVIDENCE
                .iter()
                .map(|l| m.labels.iter().position(|x| x == l).unwrap_or(usize::MAX))
                .collect()
        })
        .collect();
    par_map(
        specs,
        threads,
        |s| {
            let model = models.get(s.profile).ok_or_else(|| {
                Error::from(hri_sim::Error::Missing {
                    what: "the simulation".into(),
                    item: format!("model #{}", s.profile),
                })
            })?;
            let intention = intentions[s.profile][s.intention];
            if intention == usize::MAX {
                return Err(Error::from(hri_sim::Error::Missing {
                    what: "the model".into(),
                    item: format!(
                        "intention '{}' (trained: {:?})",
                        EVIDENCE[s.intention], model.labels
                    ),
                }));
            }
            let cfg = RegressorConfig {
                intention,
                seed: s.seed,
                ..regressors[s.profile].clone()
            };
            let (pname, il, el) = (
                Profile::ALL.get(s.profile).map_or("model", |p| p.name()),
                EVIDENCE[s.intention],
                EVIDENCE[s.evidence],
            );
            let mut probe = match plan {
                Some(r) if r.select.contains(pname, il, el, s.seed as usize) => {
                    let mut meta = std::collections::BTreeMap::new();
                    meta.insert("study".to_string(), "simulate".to_string());
                    meta.insert("profile".to_string(), pname.to_string());
                    meta.insert("intention".to_string(), il.to_string());
                    meta.insert("evidence".to_string(), el.to_string());
                    meta.insert("seed".to_string(), s.seed.to_string());
                    meta.insert("preroll".to_string(), preroll.to_string());
                    meta.insert(
                        "manifest".to_string(),
                        serde_json::to_string(&cfg).expect("a config serialises"),
                    );
                    let name = format!("sim_{pname}_{il}{el}_seed{}", s.seed);
                    Some(r.start(&name, model.net.code().n_joints(), meta)?)
                }
                _ => None,
            };
            let trace = simulate_run_recorded(
                model,
                &recorded[s.intention],
                &recorded[s.evidence],
                preroll,
                steps,
                &cfg,
                probe.as_mut(),
            )?;
            if let Some(p) = probe {
                p.finish()?;
            }
            Ok(SimRun {
                profile: s.profile,
                intention: s.intention,
                evidence: s.evidence,
                seed: s.seed,
                trace,
            })
        },
        done,
    )
}
