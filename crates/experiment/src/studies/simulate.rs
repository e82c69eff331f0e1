//! The simulation study of cognitive compliance (spec sections 4 and 9, Fig. 6): error
//! regression with intention B (or every intention, [`Intentions::All`]) while a recorded
//! primitive A, B or C is played back in a loop as the measured posture, for the three profiles
//! and several seeds; the transition table, the Sim row and the PCA of the High layer's `d`.
//! For the first `preroll` calls the evidence is the intention's own recording
//! ([`playback_posture`], [`DEFAULT_PREROLL`]).
//!
//! Documentation: `docs/simulation.md`.

use crate::analysis::pca::Pca;
use crate::analysis::transitions::median;
pub use crate::analysis::transitions::{
    measure, nearest_primitive, tracking_mse, transition, RunMeasures, Transition, SWITCH_RUN,
    TAIL_STEPS,
};
use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::write_csv_table;
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::jobs::pool::par_map;
use crate::paper::PROFILES;
use crate::plot::{
    Figure, Legend, Panel, ScatterChart, Trajectory, PRIMITIVE_COLORS, PROFILE_COLORS,
};
use crate::sim::record::{Probe, RecordPlan};
use mtrnn_cells::generate_with_intention;
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regressor::{Regressor, RegressorConfig};
use pvrnn_core::rng::substream;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// The intention of every simulated run (spec section 9, Fig. 6).
pub const INTENTION: &str = "B";
/// The evidence primitives played back, in order.
pub const EVIDENCE: [&str; 3] = ["A", "B", "C"];
/// Generation steps of the left column of Fig. 6.
pub const GENERATION_STEPS: usize = 90;

/// One simulated run: profile, evidence, seed and per-step outputs of the regressor.
#[derive(Clone, Debug, PartialEq)]
pub struct SimRun {
    /// Index into [`PROFILES`].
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

/// The meta-prior `w` of both layers during error regression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RegressW {
    /// The spec's 1e-5 for every profile (section 4).
    Spec,
    /// Each profile's training `w` ([`PROFILES`]), a sensitivity check.
    Training,
    /// One value for every profile.
    Fixed(f64),
}

impl RegressW {
    /// The `w` of profile `p` (index into [`PROFILES`]).
    pub fn of_profile(self, p: usize) -> f64 {
        match self {
            RegressW::Spec => RegressorConfig::default().w,
            RegressW::Training => PROFILES[p].1,
            RegressW::Fixed(w) => w,
        }
    }
}

/// The default preroll of the simulation study and of the protocol's Simulation row \[D\]
/// (`docs/decisions.md`): the evidence is the intention's own recording for the first 20
/// regressor calls, so the first regression window holds the intention's postures and the
/// evidence changes as regression starts.
pub const DEFAULT_PREROLL: usize = 20;

/// Largest accepted preroll (a typo guard; runs are 300 steps in the paper).
pub const MAX_PREROLL: usize = 100_000;

/// Which (intention, evidence) pairs the simulation study runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Intentions {
    /// Intention B against evidence A, B and C (the paper's Fig. 6 and the study so far).
    #[serde(alias = "B")]
    B,
    /// All 6 ordered pairs (i, h), i != h, of A, B, C (the "Sim row" of Table II).
    All,
}

impl Intentions {
    /// The pairs `(intention, evidence)`, indices into [`EVIDENCE`]; for `All` in the
    /// protocol's order (AB, AC, BA, BC, CA, CB).
    pub fn pairs(self) -> Vec<(usize, usize)> {
        match self {
            Intentions::B => (0..EVIDENCE.len()).map(|h| (1, h)).collect(),
            Intentions::All => (0..EVIDENCE.len())
                .flat_map(|i| {
                    (0..EVIDENCE.len())
                        .filter(move |&h| h != i)
                        .map(move |h| (i, h))
                })
                .collect(),
        }
    }
}

impl std::str::FromStr for Intentions {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "B" | "b" => Ok(Intentions::B),
            "all" => Ok(Intentions::All),
            _ => Err(format!("intentions '{s}': expected B or all")),
        }
    }
}

/// Options of the simulation study ([`run_simulation_opts`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Regressor seeds `0..seeds` per (profile, pair).
    pub seeds: u64,
    /// Network steps (regressor calls) per run.
    pub steps: usize,
    /// The regression meta-prior.
    pub regress_w: RegressW,
    /// Calls during which the intention's own recording is played back (see [`playback_posture`]).
    pub preroll: usize,
    /// The pairs run.
    pub intentions: Intentions,
    /// Worker threads.
    pub threads: usize,
}

impl Default for SimOptions {
    /// 10 seeds, 300 steps, the spec's regression `w`, [`DEFAULT_PREROLL`], intention B, 2 threads.
    fn default() -> Self {
        Self {
            seeds: 10,
            steps: 300,
            regress_w: RegressW::Spec,
            preroll: DEFAULT_PREROLL,
            intentions: Intentions::B,
            threads: 2,
        }
    }
}

/// Checks a preroll against the run length; the error names `key`.
pub fn validate_preroll(key: &str, preroll: usize, steps: usize) -> Result<(), String> {
    if preroll > MAX_PREROLL {
        return Err(format!("{key} = {preroll}: must be <= {MAX_PREROLL}"));
    }
    if preroll >= steps {
        return Err(format!(
            "{key} = {preroll}: must be smaller than the {steps} steps of a run (steps after the preroll are measured)"
        ));
    }
    Ok(())
}

impl SimOptions {
    /// Checks every value; the error names the option.
    pub fn validate(&self) -> Result<(), Error> {
        if self.seeds == 0 || self.steps == 0 {
            return Err(Error::value(
                "simulation",
                format!(
                    "seeds = {}, steps = {}: both must be >= 1",
                    self.seeds, self.steps
                ),
            ));
        }
        if self.threads == 0 || self.threads > 64 {
            return Err(Error::value(
                "simulation",
                format!("threads = {}: must be in 1..=64", self.threads),
            ));
        }
        validate_preroll("preroll", self.preroll, self.steps)
            .map_err(|e| Error::value("simulation", e))
    }
}

/// The posture played back at regressor call `n` (1-based): the intention's own recording
/// `own` for `n <= preroll`, then the evidence `evidence` (both `T x j`, row-major, looped),
/// phase-aligned as `P[(n + T - 2) % T]` (the FIFO alignment of `docs/error-regression.md`), so
/// the switch continues from the same phase index.
pub fn playback_posture<'a>(
    n: usize,
    own: &'a [f64],
    evidence: &'a [f64],
    preroll: usize,
    j: usize,
) -> &'a [f64] {
    let src = if n <= preroll { own } else { evidence };
    let t_len = src.len() / j;
    let k = (n + t_len - 2) % t_len;
    &src[k * j..(k + 1) * j]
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
    for n in 1..=steps {
        let out = reg.step(playback_posture(n, own, evidence, preroll, j))?;
        loss.push(out.loss);
        theta.extend_from_slice(&out.theta_net);
        d_high.extend_from_slice(out.d_high());
        if let Some(p) = probe.as_deref_mut() {
            let t = (n - 1) as f64 / crate::paper::NETWORK_HZ;
            let mut q = [0.0; hybrid_ctrl::N_JOINTS];
            let k = out.theta_net.len().min(q.len());
            q[..k].copy_from_slice(&out.theta_net[..k]);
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
            let model = models.get(s.profile).ok_or_else(|| Error::Missing {
                what: "the simulation".into(),
                item: format!("model #{}", s.profile),
            })?;
            let intention = intentions[s.profile][s.intention];
            if intention == usize::MAX {
                return Err(Error::Missing {
                    what: "the model".into(),
                    item: format!(
                        "intention '{}' (trained: {:?})",
                        EVIDENCE[s.intention], model.labels
                    ),
                });
            }
            let cfg = RegressorConfig {
                intention,
                seed: s.seed,
                ..regressors[s.profile].clone()
            };
            let (pname, il, el) = (
                PROFILES.get(s.profile).map_or("model", |p| p.0),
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
    /// Seeds that switched (a run of [`SWITCH_RUN`] steps of the evidence after the preroll).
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

fn recorded(model: &Model, ds: &Dataset, dir: &Path, label: &str) -> Result<Vec<f64>, Error> {
    if !model.labels.iter().any(|l| l == label) {
        return Err(Error::Missing {
            what: "the model".into(),
            item: format!("primitive '{label}' (trained: {:?})", model.labels),
        });
    }
    ds.sequence(label)
        .map(|s| s.values().to_vec())
        .ok_or_else(|| Error::Missing {
            what: dir.display().to_string(),
            item: format!("sequence '{label}'"),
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

/// The simulation study with the defaults of [`SimOptions`] except `seeds` and `steps`: for each
/// profile (`runs/train-{rigid,mod,flex}/model.bin`), evidence A, B, C from `dataset` and seeds
/// `0..seeds`, `steps` regressor steps with intention B and the default preroll. Writes
/// `out/simulation.csv`, `out/transitions.csv`, `out/sim_row.csv` and Fig. 6
/// (`out/fig6_pca.{png,svg}`); returns a report with the transition table in markdown.
/// Regression uses the spec's `w` = 1e-5.
pub fn run_simulation(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    seeds: u64,
    steps: usize,
) -> Result<String, Error> {
    run_simulation_with(runs, dataset, out, seeds, steps, RegressW::Spec)
}

/// [`run_simulation`] with the regression meta-prior chosen by `regress_w`.
pub fn run_simulation_with(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    seeds: u64,
    steps: usize,
    regress_w: RegressW,
) -> Result<String, Error> {
    run_simulation_opts(
        runs,
        dataset,
        out,
        &SimOptions {
            seeds,
            steps,
            regress_w,
            ..SimOptions::default()
        },
    )
}

/// The simulation study with every option ([`SimOptions`]); outputs as [`run_simulation`]
/// (`simulation.csv` and `transitions.csv` gain the intention, the preroll and the p(I)
/// columns; `sim_row.csv` holds the Sim row per profile).
pub fn run_simulation_opts(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    opts: &SimOptions,
) -> Result<String, Error> {
    run_simulation_recorded(runs, dataset, out, opts, None)
}

/// [`run_simulation_opts`], recording the runs `plan` selects ([`run_specs_recorded`]).
pub fn run_simulation_recorded(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    opts: &SimOptions,
    plan: Option<&RecordPlan>,
) -> Result<String, Error> {
    opts.validate()?;
    let SimOptions {
        seeds,
        steps,
        regress_w,
        preroll,
        intentions,
        threads,
    } = *opts;
    let ds = Dataset::load(dataset)?;
    let models: Vec<Model> = PROFILES
        .iter()
        .map(|(p, _)| load_run_model(&runs.join(format!("train-{p}"))))
        .collect::<Result<_, _>>()?;
    for (m, (p, _)) in models.iter().zip(PROFILES) {
        check_model_fits(m, &runs.join(format!("train-{p}/model.bin")), &ds, dataset)?;
    }
    let j = models[0].net.code().n_joints();
    let dh = models[0].net.config().layers.last().map_or(0, |l| l.d);
    for (m, (p, _)) in models.iter().zip(PROFILES) {
        if m.net.code().n_joints() != j || m.net.config().layers.last().map_or(0, |l| l.d) != dh {
            return Err(Error::value(
                &runs
                    .join(format!("train-{p}/model.bin"))
                    .display()
                    .to_string(),
                "model dimensions differ from the rigid model's".into(),
            ));
        }
    }
    let evidence: Vec<Vec<f64>> = EVIDENCE
        .iter()
        .map(|l| recorded(&models[0], &ds, dataset, l))
        .collect::<Result<_, _>>()?;
    let pairs = intentions.pairs();
    crate::io::memory::check(
        || {
            format!(
                "simulation: {} profiles x {} pairs x {seeds} seeds x {steps} steps",
                PROFILES.len(),
                pairs.len()
            )
        },
        (PROFILES.len() * pairs.len()) as f64
            * seeds as f64
            * steps as f64
            * (j + dh + 2) as f64
            * 16.0,
    )?;
    let specs: Vec<RunSpec> = (0..PROFILES.len())
        .flat_map(|p| {
            pairs.iter().flat_map(move |&(i, h)| {
                (0..seeds).map(move |s| RunSpec {
                    profile: p,
                    intention: i,
                    evidence: h,
                    seed: s,
                })
            })
        })
        .collect();
    let regressors: Vec<RegressorConfig> = (0..PROFILES.len())
        .map(|p| RegressorConfig {
            w: regress_w.of_profile(p),
            ..Default::default()
        })
        .collect();
    let model_refs: Vec<&Model> = models.iter().collect();
    let sims = run_specs_recorded(
        &model_refs,
        &regressors,
        &evidence,
        &specs,
        steps,
        preroll,
        threads,
        || {},
        plan,
    )?;

    std::fs::create_dir_all(out).map_err(|source| Error::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut headers: Vec<String> = ["profile", "evidence", "seed", "step", "loss"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    headers.extend((0..j).map(|i| format!("theta_net_{i}")));
    headers.extend((0..dh).map(|i| format!("d_high_{i}")));
    headers.push("intention".into());
    let header_refs: Vec<&str> = headers.iter().map(String::as_str).collect();
    write_csv_table(
        &out.join("simulation.csv"),
        &header_refs,
        sims.iter().flat_map(|r| {
            (0..steps).map(move |t| {
                let mut row = vec![
                    PROFILES[r.profile].0.to_string(),
                    EVIDENCE[r.evidence].to_string(),
                    r.seed.to_string(),
                    (t + 1).to_string(),
                    r.trace.loss[t].to_string(),
                ];
                row.extend(
                    r.trace.theta[t * j..(t + 1) * j]
                        .iter()
                        .map(|v| v.to_string()),
                );
                row.extend(
                    r.trace.d_high[t * dh..(t + 1) * dh]
                        .iter()
                        .map(|v| v.to_string()),
                );
                row.push(EVIDENCE[r.intention].to_string());
                row
            })
        }),
    )?;

    // transitions
    let mut report = String::new();
    let _ = writeln!(
        report,
        "Transitions ({} pairs, {seeds} seeds x {steps} steps, preroll {preroll}, regression w {:?}): \
         for the first {preroll} calls the evidence is the intention's own recording, then the \
         target's (same phase index). matched: seeds whose theta_net is classified as the evidence \
         in the majority of the last {TAIL_STEPS} steps; switch: the first step n after the \
         preroll from which the class is the evidence for {SWITCH_RUN} consecutive steps (median \
         over the seeds that switched; latency = step - preroll); p(I): fraction of steps \
         classified as the evidence (all steps / after the preroll), mean over seeds; tail MSE: \
         mean over seeds and the last {TAIL_STEPS} steps of the squared error (mean over joints) \
         of theta_net(n) against the evidence's next posture P[(n-1) % T].\n",
        match intentions {
            Intentions::B => "intention B",
            Intentions::All => "all 6 i != h",
        },
        (0..PROFILES.len()).map(|p| regress_w.of_profile(p)).collect::<Vec<_>>()
    );
    let _ = writeln!(
        report,
        "| profile | pair | matched | fraction | switched | median switch step | median latency | p(I) | p(I) after | tail MSE (rad^2) |"
    );
    let _ = writeln!(report, "|---|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    let mut row_rows = Vec::new();
    let mut row_md = String::new();
    for p in 0..PROFILES.len() {
        let res = pair_results(&sims, p, &pairs, &evidence, preroll);
        for r in &res {
            let frac = r.matched as f64 / r.seeds.max(1) as f64;
            let fmt = |m: Option<f64>| m.map_or("-".to_string(), |m| format!("{m}"));
            let _ = writeln!(
                report,
                "| {} | {} to {} | {}/{} | {frac:.2} | {}/{} | {} | {} | {:.3} | {:.3} | {:.2e} |",
                PROFILE_COLORS[p].0,
                r.intention,
                r.evidence,
                r.matched,
                r.seeds,
                r.switched,
                r.seeds,
                fmt(r.median_switch_step),
                fmt(r.median_latency),
                r.p_i,
                r.p_i_after,
                r.tail_mse
            );
            let opt = |m: Option<f64>| m.map_or(String::new(), |m| m.to_string());
            rows.push(vec![
                PROFILES[p].0.to_string(),
                r.evidence.clone(),
                r.seeds.to_string(),
                r.matched.to_string(),
                frac.to_string(),
                r.switched.to_string(),
                opt(r.median_switch_step),
                r.tail_mse.to_string(),
                r.intention.clone(),
                preroll.to_string(),
                r.p_i.to_string(),
                r.p_i_after.to_string(),
                opt(r.median_latency),
            ]);
        }
        if let Some((pi, pia)) = sim_row(&res) {
            let n_pairs = res.iter().filter(|r| r.intention != r.evidence).count();
            let _ = writeln!(
                row_md,
                "| {} | {n_pairs} | {pi:.3} | {pia:.3} |",
                PROFILE_COLORS[p].0
            );
            row_rows.push(vec![
                PROFILES[p].0.to_string(),
                n_pairs.to_string(),
                seeds.to_string(),
                preroll.to_string(),
                pi.to_string(),
                pia.to_string(),
            ]);
        }
    }
    let _ = writeln!(
        report,
        "\nSim row: p(I) (fraction of steps classified as the evidence), mean over the pairs \
         i != h and the seeds (paper: rigid 0.466, moderate 0.761, flexible 0.843, over all 6 \
         pairs).\n\n| profile | pairs | p(I) | p(I) after the preroll |\n|---|---|---|---|\n{row_md}"
    );
    write_csv_table(
        &out.join("transitions.csv"),
        &[
            "profile",
            "evidence",
            "seeds",
            "matched",
            "fraction",
            "switched",
            "median_switch_step",
            "tail_mse",
            "intention",
            "preroll",
            "p_i",
            "p_i_after",
            "median_switch_latency",
        ],
        rows,
    )?;
    write_csv_table(
        &out.join("sim_row.csv"),
        &["profile", "pairs", "seeds", "preroll", "p_i", "p_i_after"],
        row_rows,
    )?;

    // Fig. 6: generation of A, B, C and the seed-0 inference runs of intention B.
    let mut panels = Vec::new();
    for (p, model) in models.iter().enumerate() {
        let mut data = Vec::new();
        let mut gen_rows = Vec::new();
        for ev in EVIDENCE {
            let b = model
                .labels
                .iter()
                .position(|l| l == ev)
                .ok_or_else(|| Error::Missing {
                    what: "the model".into(),
                    item: format!("intention '{ev}'"),
                })?;
            let mut rng = substream(0, b as u64);
            let g = generate_with_intention(&model.net, &model.a, b, GENERATION_STEPS, 3, &mut rng);
            let high = g.d.last().map_or(&[][..], |v| v.as_slice());
            for d in high {
                data.extend(d.iter().map(|&x| x as f64));
            }
            gen_rows.push((ev, high.len()));
        }
        let mut inf_rows = Vec::new();
        for (e, ev) in EVIDENCE.iter().enumerate() {
            if let Some(r) = sims
                .iter()
                .find(|r| r.profile == p && r.intention == 1 && r.evidence == e && r.seed == 0)
            {
                data.extend_from_slice(&r.trace.d_high);
                inf_rows.push((*ev, steps));
            }
        }
        let n_rows = data.len() / dh.max(1);
        let pca = Pca::fit(&data, n_rows, dh, 2)?;
        let proj = pca.transform(&data)?;
        let mut offset = 0;
        let mut take = |n: usize| {
            let pts: Vec<(f64, f64)> = (offset..offset + n)
                .map(|i| (proj[2 * i], proj[2 * i + 1]))
                .collect();
            offset += n;
            pts
        };
        let mut chart = |title: String, counts: &[(&str, usize)], prefix: &str| {
            let series = counts
                .iter()
                .map(|&(ev, n)| {
                    let e = EVIDENCE.iter().position(|x| *x == ev).unwrap_or(0);
                    let mut t = Trajectory::new(format!("{prefix}{ev}"), take(n))
                        .with_color(PRIMITIVE_COLORS[e].1);
                    t.point_size = 2;
                    t
                })
                .collect();
            Panel::Scatter(ScatterChart {
                title,
                x_label: format!("PC1 ({:.0} %)", 100.0 * pca.explained_variance_ratio[0]),
                y_label: format!("PC2 ({:.0} %)", 100.0 * pca.explained_variance_ratio[1]),
                series,
                legend: Legend::OutsideRight,
                ..ScatterChart::default()
            })
        };
        let name = PROFILE_COLORS[p].0;
        panels.push(chart(format!("{name}: generation"), &gen_rows, ""));
        panels.push(chart(
            format!("{name}: inference, intention {INTENTION}, preroll {preroll}"),
            &inf_rows,
            "evidence ",
        ));
    }
    Figure::grid(
        "Fig. 6: PCA of the High layer's d (white: start, squares: end)",
        PROFILES.len(),
        2,
        panels,
    )
    .save(out.join("fig6_pca"))?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transition_needs_a_majority_and_a_run() {
        let mut c = vec![0; 30];
        c.extend(vec![2; 25]);
        let t = transition(&c, 2);
        assert!(t.matched);
        assert_eq!(t.switch_step, Some(31));
        let t = transition(&c, 0);
        assert!(!t.matched);
        assert_eq!(t.switch_step, Some(1));
        let alt: Vec<usize> = (0..40).map(|i| i % 2).collect();
        let t = transition(&alt, 1);
        assert!(!t.matched);
        assert_eq!(t.switch_step, None);
    }

    #[test]
    fn tracking_mse_is_zero_on_the_looped_evidence_only() {
        let p: Vec<f64> = (0..10).map(|v| v as f64).collect(); // T = 5, J = 2
        let looped: Vec<f64> = (0..12)
            .flat_map(|i| p[(i % 5) * 2..(i % 5) * 2 + 2].to_vec())
            .collect();
        assert_eq!(tracking_mse(&looped, &p, 2, 7), 0.0);
        let shifted: Vec<f64> = looped.iter().map(|v| v + 0.5).collect();
        assert!((tracking_mse(&shifted, &p, 2, 7) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn preroll_plays_the_intention_then_the_evidence_at_the_same_phase() {
        // T = 4 postures of J = 2 joints; own = 0.., evidence = 100..
        let own: Vec<f64> = (0..8).map(|v| v as f64).collect();
        let ev: Vec<f64> = (100..108).map(|v| v as f64).collect();
        let p = 6;
        for n in 1..=20 {
            let k = (n + 4 - 2) % 4;
            let got = playback_posture(n, &own, &ev, p, 2);
            let want = if n <= p { &own } else { &ev };
            assert_eq!(got, &want[2 * k..2 * k + 2], "call {n}");
        }
        // the first P evidences equal the intention's recording, as played with no preroll
        for n in 1..=p {
            assert_eq!(
                playback_posture(n, &own, &ev, p, 2),
                playback_posture(n, &own, &own, 0, 2)
            );
        }
        // preroll 0 is the former playback P[(n + T - 2) % T]
        assert_eq!(playback_posture(1, &own, &ev, 0, 2), &ev[6..8]);
    }

    #[test]
    fn measures_count_after_the_preroll() {
        // 5 preroll steps of class 1, then 3 of class 0 and 12 of the target 2
        let mut c = vec![1; 5];
        c.extend([0, 0, 0]);
        c.extend(vec![2; 12]);
        let m = measure(&c, 2, 5);
        assert_eq!(m.p_i, 12.0 / 20.0);
        assert_eq!(m.p_i_after, 12.0 / 15.0);
        assert_eq!(m.switch_step, Some(9));
        assert_eq!(m.latency, Some(4));
        assert!(m.matched);
        // a run of the target inside the preroll is not a switch
        let mut c = vec![2; 12];
        c.extend(vec![0; 20]);
        let m = measure(&c, 2, 12);
        assert_eq!((m.switch_step, m.latency, m.matched), (None, None, false));
        assert_eq!(m.p_i_after, 0.0);
        assert_eq!(measure(&c, 2, 0).switch_step, Some(1));
    }

    #[test]
    fn all_intentions_are_the_six_ordered_pairs() {
        let p = Intentions::All.pairs();
        assert_eq!(p, vec![(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]);
        assert_eq!(Intentions::B.pairs(), vec![(1, 0), (1, 1), (1, 2)]);
        assert_eq!("all".parse::<Intentions>(), Ok(Intentions::All));
        assert!("D".parse::<Intentions>().is_err());
    }

    #[test]
    fn a_bad_preroll_is_an_error_naming_the_option() {
        let o = SimOptions {
            preroll: 300,
            ..SimOptions::default()
        };
        let e = o.validate().unwrap_err().to_string();
        assert!(e.contains("preroll = 300"), "{e}");
        assert!(SimOptions::default().validate().is_ok());
        assert_eq!(SimOptions::default().preroll, DEFAULT_PREROLL);
    }

    #[test]
    fn sim_row_skips_the_intention_itself() {
        let r = |i: &str, h: &str, p: f64| PairResult {
            profile: 0,
            intention: i.into(),
            evidence: h.into(),
            seeds: 1,
            matched: 0,
            switched: 0,
            median_switch_step: None,
            median_latency: None,
            p_i: p,
            p_i_after: p / 2.0,
            tail_mse: 0.0,
        };
        let rows = [r("B", "A", 0.2), r("B", "B", 1.0), r("B", "C", 0.4)];
        let (a, b) = sim_row(&rows).unwrap();
        assert!((a - 0.3).abs() < 1e-12 && (b - 0.15).abs() < 1e-12);
        assert_eq!(sim_row(&rows[1..2]), None);
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(&mut [5, 1, 3]), Some(3.0));
        assert_eq!(median(&mut [4, 1, 3, 2]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }
}
