//! The interaction protocol of the paper (spec sections 8 and 9, Tables II and III, Fig. 8): for
//! each cognitive profile, each of the 6 pairings of the robot's intention `i` with the human's
//! target `h != i`, and trials 1 to 3, one trial of 300 network steps in closed loop:
//!
//! ```text
//! every 250 ms   Regressor.step(theta_hat)                   -> theta_net (12 arm joints)
//!                Human.observe(theta_hat)                    (phase lock)
//! every 10 ms    ControlLoop.period(theta_net)               hybrid controller, M_inter
//! every 1 ms     Human.act -> wrist wrenches; planner, servo, physics, sensors
//! ```
//!
//! plus a "Simulation" trial per pairing with no human, the target primitive played back as the
//! regressor's evidence. The regression observer classifies `theta_net` and the measured
//! posture `theta_hat` at every network step: `p(I)` and `p(B)` are the fractions of steps
//! classified as the human's target; `E_t` is the summed `|tau_ext_hat|` over the 12 arm joints.
//!
//! Documentation: `docs/protocol.md`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use hri_record::ObserverSample;
use hybrid_ctrl::{ControllerConfig, JointMode, N_HELD, N_JOINTS, N_LEARNED};
use indicatif::{ProgressBar, ProgressStyle};
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regressor::{Regressor, RegressorConfig};
use serde::{Deserialize, Serialize};
use torobo_model::PlantConfig;

use crate::analysis::pca::Pca;
use crate::data::dataset::Dataset;
use crate::error::Error;
use crate::io::run::RunDir;
use crate::jobs::models::{check_model_fits, load_run_model};
use crate::jobs::pool::par_map;
use crate::observer::{Observer, ObserverConfig};
use crate::paper::PROFILES;
use crate::plot::{Figure, Legend, Panel, ScatterChart, Trajectory, PRIMITIVE_COLORS};
use crate::sim::control_loop::ControlLoop;
use crate::sim::human::{Human, HumanConfig};
use crate::sim::record::{Probe, RecordPlan};

use crate::paper::PROFILE_NAMES;
pub use crate::paper::{PAIRINGS, PAPER_EFFORT, PAPER_TABLE2};

/// Settings of the protocol; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// Network steps per trial (paper: 300).
    pub steps: usize,
    /// Trials per pairing and profile (paper: 3).
    pub trials: usize,
    /// Base seed; trial seeds derive from it, the profile, the pairing and the trial.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// Error regression (the intention and seed are set per trial).
    pub regressor: RegressorConfig,
    /// The hybrid controller (M_inter).
    pub controller: ControllerConfig,
    /// The plant (the seed is set per trial).
    pub plant: PlantConfig,
    /// The simulated human.
    pub human: HumanConfig,
    /// The regression observer.
    pub observer: ObserverConfig,
    /// Playback (Simulation row) trials: regressor calls during which the evidence is the
    /// intention's own recording before the target's takes over (\[D\], `docs/decisions.md`;
    /// [`crate::studies::simulate::playback_posture`]). Must be smaller than `steps`.
    pub playback_preroll: usize,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        Self {
            steps: 300,
            trials: 3,
            seed: 1,
            threads: 2,
            regressor: RegressorConfig::default(),
            controller: ControllerConfig::default(),
            plant: PlantConfig::default(),
            human: HumanConfig::default(),
            observer: ObserverConfig::default(),
            playback_preroll: crate::studies::simulate::DEFAULT_PREROLL,
        }
    }
}

impl ProtocolConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |key: &str, why: String| {
            Err(Error::Value {
                what: format!("protocol config: {key}"),
                why,
            })
        };
        if self.steps == 0 || self.steps > 100_000 {
            return bad("steps", format!("{} must be in 1..=100000", self.steps));
        }
        if self.trials == 0 || self.trials > 3 {
            return bad("trials", format!("{} must be in 1..=3", self.trials));
        }
        if self.threads == 0 || self.threads > 64 {
            return bad("threads", format!("{} must be in 1..=64", self.threads));
        }
        crate::studies::simulate::validate_preroll(
            "playback_preroll",
            self.playback_preroll,
            self.steps,
        )
        .map_err(|e| Error::Value {
            what: "protocol config".into(),
            why: e,
        })?;
        self.controller.validate().map_err(|e| Error::Value {
            what: "protocol config: controller".into(),
            why: e.to_string(),
        })?;
        self.human.validate().map_err(|e| Error::Value {
            what: "protocol config: human".into(),
            why: e.to_string(),
        })?;
        self.observer.validate().map_err(|e| Error::Value {
            what: "protocol config: observer".into(),
            why: e.to_string(),
        })?;
        self.plant
            .validate(torobo_model::Model::torobo().nq())
            .map_err(|e| Error::Value {
                what: "protocol config: plant".into(),
                why: e.to_string(),
            })?;
        let rate = self.controller.tick_rate_hz / NETWORK_HZ;
        if (rate - rate.round()).abs() > 1e-9 || rate < 1.0 {
            return bad(
                "controller.tick_rate_hz",
                format!(
                    "{} must be a whole multiple of the network rate {NETWORK_HZ} Hz",
                    self.controller.tick_rate_hz
                ),
            );
        }
        let period = self.plant.dt * self.plant.controller_ticks as f64;
        if (period * self.controller.tick_rate_hz - 1.0).abs() > 1e-6 {
            return bad(
                "plant.controller_ticks",
                format!(
                    "{} ticks of {} s do not make one period of the controller's {} Hz",
                    self.plant.controller_ticks, self.plant.dt, self.controller.tick_rate_hz
                ),
            );
        }
        Ok(())
    }

    /// Reads a TOML file of these keys (missing keys keep the defaults).
    pub fn from_toml_file(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let cfg: Self = toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        // The protocol sets these per trial: a value in the file would be silently replaced.
        let raw: toml::Value = toml::from_str(&text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        for (key, why) in [
            (
                "intention",
                "each trial's intention is its pairing's (Table II)",
            ),
            ("seed", "trial seeds derive from the top-level `seed`"),
        ] {
            if raw.get("regressor").and_then(|r| r.get(key)).is_some() {
                return Err(Error::Config {
                    path: path.to_path_buf(),
                    message: format!(
                        "regressor.{key} is set per trial by the protocol ({why}); remove it"
                    ),
                });
            }
        }
        cfg.validate().map_err(|e| Error::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(cfg)
    }
}

pub use crate::paper::NETWORK_HZ;

/// Who drives the regressor's evidence in a trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrialKind {
    /// The simulated human leads toward the target; the evidence is the measured posture.
    Human,
    /// No human; the target primitive is played back as the evidence (Table II "Simulation").
    Playback,
}

/// One network step of a trial.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRecord {
    /// Network output for the next step, rad (12).
    pub theta_net: [f64; N_LEARNED],
    /// Measured arm posture the step started from, rad (12).
    pub theta_hat: [f64; N_LEARNED],
    /// Observer class of `theta_net`.
    pub class_net: usize,
    /// Observer class of `theta_hat`.
    pub class_hat: usize,
    /// `E_t`: sum over the 12 arm joints of `|tau_ext_hat|` at the step, N m.
    pub effort: f64,
    /// Arm joints in the compliant scheme at the step.
    pub compliant: usize,
    /// Mean summed force magnitude of the human's two hands over the step, N.
    pub human_force: f64,
    /// Whether the window was regressed at this step.
    pub regressed: bool,
}

/// One trial: its identity and its steps.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialTrace {
    /// Profile index into [`PROFILES`].
    pub profile: usize,
    /// Pairing index into [`PAIRINGS`].
    pub pairing: usize,
    /// Trial index 1..=3, or 0 for the playback simulation.
    pub trial: usize,
    /// The trial's seed.
    pub seed: u64,
    /// The steps.
    pub steps: Vec<StepRecord>,
}

/// Summary numbers of one trial.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrialSummary {
    /// p(I): fraction of steps whose `theta_net` is classified as the target.
    pub p_i: f64,
    /// p(B): fraction of steps whose `theta_hat` is classified as the target.
    pub p_b: f64,
    /// Mean of `E_t` over the steps, N m.
    pub effort_mean: f64,
    /// Standard deviation of `E_t` over the steps, N m.
    pub effort_sd: f64,
    /// Mean share of arm joints in the compliant scheme.
    pub compliant_share: f64,
    /// p(I) over the steps after the first `from` ([`TrialTrace::summary_from`]; a playback
    /// trial's preroll), NaN if there are none.
    pub p_i_after: f64,
    /// p(B) over the steps after the first `from`, NaN if there are none.
    pub p_b_after: f64,
}

impl TrialTrace {
    /// The trial's p(I), p(B) and effort statistics for the target class `target`.
    pub fn summary(&self, target: usize) -> TrialSummary {
        self.summary_from(target, 0)
    }

    /// [`TrialTrace::summary`], with `p_i_after` and `p_b_after` counted over the steps after
    /// the first `from` (the preroll of a playback trial).
    pub fn summary_from(&self, target: usize, from: usize) -> TrialSummary {
        let after = &self.steps[from.min(self.steps.len())..];
        let frac_after = |f: &dyn Fn(&StepRecord) -> bool| {
            if after.is_empty() {
                f64::NAN
            } else {
                after.iter().filter(|s| f(s)).count() as f64 / after.len() as f64
            }
        };
        let n = self.steps.len().max(1) as f64;
        let frac =
            |f: &dyn Fn(&StepRecord) -> bool| self.steps.iter().filter(|s| f(s)).count() as f64 / n;
        let mean = self.steps.iter().map(|s| s.effort).sum::<f64>() / n;
        let var = self
            .steps
            .iter()
            .map(|s| (s.effort - mean).powi(2))
            .sum::<f64>()
            / n;
        TrialSummary {
            p_i: frac(&|s| s.class_net == target),
            p_b: frac(&|s| s.class_hat == target),
            effort_mean: mean,
            effort_sd: var.sqrt(),
            compliant_share: self.steps.iter().map(|s| s.compliant as f64).sum::<f64>()
                / (n * N_LEARNED as f64),
            p_i_after: frac_after(&|s| s.class_net == target),
            p_b_after: frac_after(&|s| s.class_hat == target),
        }
    }
}

/// The seed of a trial: distinct for every (base seed, profile, pairing, trial).
pub fn trial_seed(base: u64, profile: usize, pairing: usize, trial: usize) -> u64 {
    base.wrapping_mul(1_000_003)
        .wrapping_add((profile * 100 + pairing * 10 + trial) as u64)
}

/// The robot's start posture: the intention's first posture on the arms, the controller's held
/// reference on the torso and head.
fn start_posture(first: &[f64], held: &[f64; N_HELD]) -> [f64; N_JOINTS] {
    let mut q = [0.0; N_JOINTS];
    q[..N_LEARNED].copy_from_slice(&first[..N_LEARNED]);
    q[N_LEARNED..].copy_from_slice(held);
    q
}

/// What a trial is: who intends what, who wants what, which trial, which seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrialSpec {
    /// The robot's intention, an index into the model's sequences.
    pub intention: usize,
    /// The human's (or the playback's) target, an index into the primitives (the observer's
    /// label order).
    pub target: usize,
    /// Human or playback.
    pub kind: TrialKind,
    /// Trial index 1..=3 (the human's learning schedule); 0 for the playback simulation.
    pub trial: usize,
    /// Seed of the plant's noise, the regressor's noise and the human's tremor.
    pub seed: u64,
}

/// One trial in progress: the closed loop of the module docs, one network step per
/// [`Trial::step`]. Built once; stepping allocates nothing but the returned record.
pub struct Trial<'a> {
    lp: ControlLoop,
    reg: Regressor,
    human: Option<Human>,
    observer: &'a Observer,
    /// The target primitive, `T x 12`.
    target: &'a [f64],
    /// The intention's own primitive, `T x 12` (played back during the preroll).
    own: &'a [f64],
    /// Playback calls of the intention's own primitive.
    preroll: usize,
    kind: TrialKind,
    /// Controller periods per network step.
    periods: usize,
    /// Network steps taken.
    n: usize,
    theta_net: [f64; N_LEARNED],
    theta_hat: [f64; N_LEARNED],
    /// The recording, if any (`docs/recordings.md`).
    rec: Option<Probe>,
}

impl<'a> Trial<'a> {
    /// A trial at its start: the robot at rest in its intention's first posture, the
    /// controller calibrated. `primitives[k]` is primitive `k` (`T x 12`, rad, in the
    /// observer's label order).
    pub fn new(
        model: &Model,
        observer: &'a Observer,
        primitives: &'a [Vec<f64>],
        spec: TrialSpec,
        cfg: &ProtocolConfig,
    ) -> Result<Self, Error> {
        let TrialSpec {
            intention,
            target,
            kind,
            trial,
            seed,
        } = spec;
        let j = N_LEARNED;
        let prim_t = primitives
            .get(target)
            .ok_or_else(|| Error::missing("the data set", format!("target primitive #{target}")))?;
        let t_len = prim_t.len() / j;
        if t_len == 0 || prim_t.len() != t_len * j {
            return Err(Error::Value {
                what: "target primitive".into(),
                why: format!(
                    "{} values is not a whole number of {j}-joint postures",
                    prim_t.len()
                ),
            });
        }
        let label = model
            .labels
            .get(intention)
            .ok_or_else(|| Error::missing("the model", format!("sequence #{intention}")))?;
        let own = observer
            .labels()
            .iter()
            .position(|l| l == label)
            .ok_or_else(|| Error::missing("the observer", format!("class '{label}'")))?;
        if !primitives[own].len().is_multiple_of(j) || primitives[own].len() < j {
            return Err(Error::Value {
                what: format!("primitive '{label}'"),
                why: format!(
                    "{} values is not a whole number of {j}-joint postures",
                    primitives[own].len()
                ),
            });
        }
        let q0 = start_posture(&primitives[own][..j], &cfg.controller.held_reference);
        let plant_cfg = PlantConfig {
            seed,
            ..cfg.plant.clone()
        };
        let mut lp = ControlLoop::new(plant_cfg, cfg.controller.clone(), &q0)?;
        let mut theta_net = [0.0; N_LEARNED];
        theta_net.copy_from_slice(&q0[..N_LEARNED]);
        for _ in 0..cfg.controller.calibration_ticks {
            lp.period(&theta_net, |_, _| {})?;
        }
        let reg = Regressor::new(
            &model.net,
            &model.a,
            RegressorConfig {
                intention,
                seed,
                ..cfg.regressor.clone()
            },
        )?;
        let human = match kind {
            TrialKind::Human => Some(Human::new(
                &cfg.human,
                lp.plant.model(),
                prim_t,
                trial.max(1),
                seed,
            )?),
            TrialKind::Playback => None,
        };
        Ok(Self {
            lp,
            reg,
            human,
            observer,
            target: prim_t,
            own: &primitives[own],
            preroll: cfg.playback_preroll,
            kind,
            periods: (cfg.controller.tick_rate_hz / NETWORK_HZ).round() as usize,
            n: 0,
            theta_net,
            theta_hat: [0.0; N_LEARNED],
            rec: None,
        })
    }

    /// Records the trial from now on into `probe` ([`Trial::finish_recording`] closes it).
    pub fn record(&mut self, mut probe: Probe) {
        probe.set_start(self.lp.plant.time());
        self.rec = Some(probe);
    }

    /// Waits until the recording, if any, has taken in every step so far
    /// ([`Probe::drain`]).
    pub fn drain_recording(&mut self) -> Result<(), Error> {
        match self.rec.as_mut() {
            Some(r) => Ok(r.drain()?),
            None => Ok(()),
        }
    }

    /// Closes the recording, if any, and returns its path.
    pub fn finish_recording(&mut self) -> Result<Option<PathBuf>, Error> {
        Ok(self.rec.take().map(Probe::finish).transpose()?)
    }

    /// One network step: measure, regress and generate, then run the controller and the
    /// plant (with the human) until the next network step.
    pub fn step(&mut self) -> Result<StepRecord, Error> {
        let j = N_LEARNED;
        self.n += 1;
        self.theta_hat
            .copy_from_slice(&self.lp.input().theta_hat[..N_LEARNED]);
        let evidence: &[f64] = match self.kind {
            TrialKind::Human => &self.theta_hat,
            TrialKind::Playback => crate::studies::simulate::playback_posture(
                self.n,
                self.own,
                self.target,
                self.preroll,
                j,
            ),
        };
        let t_step = self.lp.plant.time();
        let out = self.reg.step(evidence)?;
        self.theta_net.copy_from_slice(&out.theta_net);
        let regressed = out.regressed;
        if let Some(h) = self.human.as_mut() {
            h.observe(&self.theta_hat);
        }
        let mut force = 0.0;
        for _ in 0..self.periods {
            let (human, rec) = (&mut self.human, &mut self.rec);
            self.lp.period(&self.theta_net, |plant, w| {
                if let Some(h) = human.as_mut() {
                    h.act(plant, w);
                }
                if let Some(r) = rec.as_mut() {
                    r.tick(plant, human.as_ref());
                }
            })?;
            if let Some(r) = self.rec.as_mut() {
                r.period(self.lp.plant.time(), self.lp.ctrl.output())?;
            }
            if let Some(h) = self.human.as_ref() {
                force += h.last_force().iter().sum::<f64>();
            }
        }
        // E_t and the modes at the last controller tick of the step.
        let o = self.lp.ctrl.output();
        let effort = o.tau_ext_hat[..N_LEARNED].iter().map(|v| v.abs()).sum();
        let compliant = o.mode[..N_LEARNED]
            .iter()
            .filter(|&&m| m == JointMode::Compliant)
            .count();
        let record = StepRecord {
            theta_net: self.theta_net,
            theta_hat: self.theta_hat,
            class_net: self.observer.classify(&self.theta_net)?,
            class_hat: self.observer.classify(&self.theta_hat)?,
            effort,
            compliant,
            human_force: force / self.periods.max(1) as f64,
            regressed,
        };
        if let Some(r) = self.rec.as_mut() {
            let labels = self.observer.labels();
            let obs = ObserverSample {
                step: self.n,
                class_net: &labels[record.class_net],
                class_hat: &labels[record.class_hat],
                class_net_index: record.class_net,
                class_hat_index: record.class_hat,
                effort: record.effort,
                human_force: record.human_force,
                regressed,
            };
            r.network(t_step, &obs, self.reg.last(), self.reg.network())?;
        }
        Ok(record)
    }

    /// Network steps taken.
    pub fn steps_taken(&self) -> usize {
        self.n
    }
}

/// Runs one trial of `cfg.steps` network steps ([`Trial::new`], then [`Trial::step`]).
pub fn run_trial(
    model: &Model,
    observer: &Observer,
    primitives: &[Vec<f64>],
    spec: TrialSpec,
    cfg: &ProtocolConfig,
) -> Result<Vec<StepRecord>, Error> {
    run_trial_recorded(model, observer, primitives, spec, cfg, None)
}

/// [`run_trial`], recorded into `probe` when given (the recording is closed at the end).
pub fn run_trial_recorded(
    model: &Model,
    observer: &Observer,
    primitives: &[Vec<f64>],
    spec: TrialSpec,
    cfg: &ProtocolConfig,
    probe: Option<Probe>,
) -> Result<Vec<StepRecord>, Error> {
    let mut t = Trial::new(model, observer, primitives, spec, cfg)?;
    if let Some(p) = probe {
        t.record(p);
    }
    let steps = (0..cfg.steps)
        .map(|_| t.step())
        .collect::<Result<Vec<_>, _>>()?;
    t.finish_recording()?;
    Ok(steps)
}

/// Outcome of [`run_protocol`].
#[derive(Debug, Clone)]
pub struct ProtocolReport {
    /// The tables in markdown, side by side with the paper's numbers.
    pub markdown: String,
    /// The run directory.
    pub out: PathBuf,
}

/// Mean over pairings of the summaries of (profile, trial); trial 0 is the simulation row.
fn cell(traces: &[(TrialTrace, TrialSummary)], profile: usize, trial: usize) -> [f64; 4] {
    let sel: Vec<&TrialSummary> = traces
        .iter()
        .filter(|(t, _)| t.profile == profile && t.trial == trial)
        .map(|(_, s)| s)
        .collect();
    let n = sel.len().max(1) as f64;
    [
        sel.iter().map(|s| s.p_i).sum::<f64>() / n,
        sel.iter().map(|s| s.p_b).sum::<f64>() / n,
        sel.iter().map(|s| s.effort_mean).sum::<f64>() / n,
        sel.iter().map(|s| s.effort_sd).sum::<f64>() / n,
    ]
}

/// The protocol: trains the observer on `dataset`, loads `runs/train-{rigid,mod,flex}`, runs
/// every (profile, pairing, trial) and the playback simulations, and writes into the run
/// directory `out` (manifest, `observer.json`, `trials.csv`, `summary.csv`, `table2.csv`,
/// `table3.csv`, `tables.md`) and Fig. 8 (`fig8_pca.{png,svg}`) with copies of the tables
/// (`protocol_table2.csv`, `protocol_table3.csv`, `protocol_tables.md`) into `figures`.
pub fn run_protocol(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    figures: &Path,
    cfg: &ProtocolConfig,
) -> Result<ProtocolReport, Error> {
    run_protocol_recorded(runs, dataset, out, figures, cfg, None)
}

/// [`run_protocol`], recording the trials `plan` selects as `<dir>/<profile>_<IH>_<trial>.mcap`
/// (`sim` for the playback simulation; `docs/recordings.md`).
pub fn run_protocol_recorded(
    runs: &Path,
    dataset: &Path,
    out: &Path,
    figures: &Path,
    cfg: &ProtocolConfig,
    plan: Option<&RecordPlan>,
) -> Result<ProtocolReport, Error> {
    cfg.validate()?;
    if let Some(p) = plan {
        p.create_dir()?;
    }
    let ds = Dataset::load(dataset)?;
    let (observer, obs_report) = Observer::train(&ds, &cfg.observer)?;
    let labels: Vec<String> = observer.labels().to_vec();
    let primitives: Vec<Vec<f64>> = labels
        .iter()
        .map(|l| {
            ds.sequence(l).map(|s| s.values().to_vec()).ok_or_else(|| {
                Error::missing(&dataset.display().to_string(), format!("sequence '{l}'"))
            })
        })
        .collect::<Result<_, _>>()?;
    let models: Vec<Model> = PROFILES
        .iter()
        .map(|(p, _)| load_run_model(&runs.join(format!("train-{p}"))))
        .collect::<Result<_, _>>()?;
    for (m, (p, _)) in models.iter().zip(PROFILES) {
        check_model_fits(m, &runs.join(format!("train-{p}/model.bin")), &ds, dataset)?;
    }
    let index = |names: &[String], l: &str, what: &str| {
        names
            .iter()
            .position(|n| n == l)
            .ok_or_else(|| Error::missing(what, format!("primitive '{l}'")))
    };
    // A protocol run is deterministic from its config: a new run replaces an old one.
    if out.join(crate::io::run::MANIFEST_FILE).exists() {
        std::fs::remove_file(out.join(crate::io::run::MANIFEST_FILE)).map_err(Error::io(out))?;
    }
    let config = serde_json::to_value(cfg).expect("a config serialises");
    let config_json = config.to_string();
    let mut run = RunDir::create(out, config, cfg.seed)?;
    observer.save(&run.file("observer.json")?)?;
    run.write_json("observer_report.json", &obs_report)?;

    // (profile, pairing, trial); trial 0 = playback simulation.
    let jobs: Vec<(usize, usize, usize)> = (0..PROFILES.len())
        .flat_map(|p| {
            (0..PAIRINGS.len()).flat_map(move |k| (0..=cfg.trials).map(move |t| (p, k, t)))
        })
        .collect();
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "protocol [{bar:40}] {pos}/{len} trials, {elapsed} (eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let traces = par_map(
        &jobs,
        cfg.threads,
        |&(p, k, t)| {
            let (il, hl) = PAIRINGS[k];
            let intention = index(&models[p].labels, il, "model")?;
            let target = index(&labels, hl, "observer")?;
            let kind = if t == 0 {
                TrialKind::Playback
            } else {
                TrialKind::Human
            };
            let seed = trial_seed(cfg.seed, p, k, t);
            let spec = TrialSpec {
                intention,
                target,
                kind,
                trial: t,
                seed,
            };
            let probe = match plan {
                Some(r) if r.select.contains(PROFILES[p].0, il, hl, t) => {
                    let tname = if t == 0 {
                        "sim".to_string()
                    } else {
                        t.to_string()
                    };
                    let mut meta = BTreeMap::new();
                    meta.insert("manifest".into(), config_json.clone());
                    meta.insert("study".into(), "protocol".into());
                    meta.insert("profile".into(), PROFILES[p].0.into());
                    meta.insert("intention".into(), il.into());
                    meta.insert("target".into(), hl.into());
                    meta.insert("trial".into(), t.to_string());
                    meta.insert("seed".into(), seed.to_string());
                    meta.insert(
                        "trials_csv".into(),
                        out.join("trials.csv").display().to_string(),
                    );
                    let name = format!("{}_{il}{hl}_{tname}", PROFILES[p].0);
                    Some(r.start(&name, N_LEARNED, meta)?)
                }
                _ => None,
            };
            let steps = run_trial_recorded(&models[p], &observer, &primitives, spec, cfg, probe)?;
            Ok(TrialTrace {
                profile: p,
                pairing: k,
                trial: t,
                seed,
                steps,
            })
        },
        || bar.inc(1),
    )?;
    bar.finish();
    let summarised: Vec<(TrialTrace, TrialSummary)> = traces
        .into_iter()
        .map(|t| {
            let target = index(&labels, PAIRINGS[t.pairing].1, "observer")?;
            let from = if t.trial == 0 {
                cfg.playback_preroll
            } else {
                0
            };
            let s = t.summary_from(target, from);
            Ok((t, s))
        })
        .collect::<Result<_, Error>>()?;

    write_trials_csv(&run, &summarised, &labels)?;
    let md = tables(&run, &summarised, cfg, obs_report.test_accuracy)?;
    fig8(&summarised, &labels, cfg, figures)?;
    run.write_bytes("tables.md", md.as_bytes())?;
    for name in ["table2.csv", "table3.csv"] {
        let bytes = std::fs::read(out.join(name)).map_err(Error::io(&out.join(name)))?;
        let dst = figures.join(format!("protocol_{name}"));
        crate::io::atomic::write_atomic(&dst, &bytes).map_err(Error::io(&dst))?;
    }
    let dst = figures.join("protocol_tables.md");
    crate::io::atomic::write_atomic(&dst, md.as_bytes()).map_err(Error::io(&dst))?;
    run.finish()?;
    Ok(ProtocolReport {
        markdown: md,
        out: out.to_path_buf(),
    })
}

fn kind_name(trial: usize) -> String {
    if trial == 0 {
        "simulation".into()
    } else {
        format!("trial {trial}")
    }
}

fn write_trials_csv(
    run: &RunDir,
    traces: &[(TrialTrace, TrialSummary)],
    labels: &[String],
) -> Result<(), Error> {
    let mut headers: Vec<String> = [
        "profile",
        "intention",
        "target",
        "trial",
        "seed",
        "step",
        "class_net",
        "class_hat",
        "effort",
        "compliant",
        "human_force",
        "regressed",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    headers.extend((0..N_LEARNED).map(|i| format!("theta_net_{i}")));
    headers.extend((0..N_LEARNED).map(|i| format!("theta_hat_{i}")));
    let h: Vec<&str> = headers.iter().map(String::as_str).collect();
    run.write_csv(
        "trials.csv",
        &h,
        traces.iter().flat_map(|(t, _)| {
            t.steps.iter().enumerate().map(move |(n, s)| {
                let mut row = vec![
                    PROFILES[t.profile].0.to_string(),
                    PAIRINGS[t.pairing].0.to_string(),
                    PAIRINGS[t.pairing].1.to_string(),
                    t.trial.to_string(),
                    t.seed.to_string(),
                    (n + 1).to_string(),
                    labels[s.class_net].clone(),
                    labels[s.class_hat].clone(),
                    format!("{:.6}", s.effort),
                    s.compliant.to_string(),
                    format!("{:.6}", s.human_force),
                    s.regressed.to_string(),
                ];
                row.extend(s.theta_net.iter().map(|v| format!("{v:.6}")));
                row.extend(s.theta_hat.iter().map(|v| format!("{v:.6}")));
                row
            })
        }),
    )?;
    run.write_csv(
        "summary.csv",
        &[
            "profile",
            "intention",
            "target",
            "trial",
            "seed",
            "p_i",
            "p_b",
            "effort_mean",
            "effort_sd",
            "compliant_share",
            "p_i_after",
            "p_b_after",
        ],
        traces.iter().map(|(t, s)| {
            vec![
                PROFILES[t.profile].0.to_string(),
                PAIRINGS[t.pairing].0.to_string(),
                PAIRINGS[t.pairing].1.to_string(),
                t.trial.to_string(),
                t.seed.to_string(),
                s.p_i.to_string(),
                s.p_b.to_string(),
                s.effort_mean.to_string(),
                s.effort_sd.to_string(),
                s.compliant_share.to_string(),
                s.p_i_after.to_string(),
                s.p_b_after.to_string(),
            ]
        }),
    )?;
    Ok(())
}

/// Tables II and III (CSV and markdown, with the paper's numbers).
fn tables(
    run: &RunDir,
    traces: &[(TrialTrace, TrialSummary)],
    cfg: &ProtocolConfig,
    observer_accuracy: f64,
) -> Result<String, Error> {
    let np = PROFILES.len();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Protocol: {} pairings x {np} profiles x {} trials x {} steps (seed {}), plus one \
         playback simulation per pairing and profile. Observer test accuracy {:.1} %.\n",
        PAIRINGS.len(),
        cfg.trials,
        cfg.steps,
        cfg.seed,
        100.0 * observer_accuracy
    );
    let _ = writeln!(
        md,
        "Table II: p(I) / p(B), mean over the {} pairings (paper in brackets).\n",
        PAIRINGS.len()
    );
    let _ = writeln!(md, "| data | rigid | moderate | flexible |");
    let _ = writeln!(md, "|---|---|---|---|");
    let mut rows2 = Vec::new();
    for (t, paper) in PAPER_TABLE2.iter().enumerate().take(cfg.trials + 1) {
        let name = if t == 0 {
            "Simulation".into()
        } else {
            format!("Trial {t}")
        };
        let mut line = format!("| {name} |");
        for (p, &(pi, pb)) in paper.iter().enumerate() {
            let c = cell(traces, p, t);
            let _ = write!(line, " {:.3} / {:.3} ({pi:.3} / {pb:.3}) |", c[0], c[1]);
            rows2.push(vec![
                kind_name(t),
                PROFILES[p].0.to_string(),
                c[0].to_string(),
                c[1].to_string(),
                pi.to_string(),
                pb.to_string(),
            ]);
        }
        let _ = writeln!(md, "{line}");
    }
    let after: Vec<String> = (0..np)
        .map(|p| {
            let sel: Vec<&TrialSummary> = traces
                .iter()
                .filter(|(t, _)| t.profile == p && t.trial == 0)
                .map(|(_, s)| s)
                .collect();
            let n = sel.len().max(1) as f64;
            format!(
                "{} {:.3} / {:.3}",
                PROFILE_NAMES[p],
                sel.iter().map(|s| s.p_i_after).sum::<f64>() / n,
                sel.iter().map(|s| s.p_b_after).sum::<f64>() / n
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "\nSimulation row: the evidence is the intention's own recording for the first {} \
         calls (playback_preroll), then the target's. p(I) / p(B) over the steps after the \
         preroll: {}.",
        cfg.playback_preroll,
        after.join(", ")
    );
    run.write_csv(
        "table2.csv",
        &["data", "profile", "p_i", "p_b", "paper_p_i", "paper_p_b"],
        rows2,
    )?;

    let _ = writeln!(
        md,
        "\nTable III: effort E_t (sum of |tau_ext_hat| over the 12 arm joints, N m), mean +- sd \
         over the {} steps of each trial.\n",
        cfg.steps
    );
    let _ = writeln!(md, "| pairing | trial | rigid | moderate | flexible |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    let mut rows3 = Vec::new();
    let mut grand = [0.0; 3];
    let mut n_cells = 0usize;
    for (k, (i, h)) in PAIRINGS.iter().enumerate() {
        for t in 1..=cfg.trials {
            let mut line = format!("| {i}{h} | {t} |");
            for (p, g) in grand.iter_mut().enumerate() {
                let (_, s) = traces
                    .iter()
                    .find(|(x, _)| x.profile == p && x.pairing == k && x.trial == t)
                    .ok_or_else(|| Error::missing("the protocol", "trial".into()))?;
                let _ = write!(line, " {:.2} +- {:.2} |", s.effort_mean, s.effort_sd);
                *g += s.effort_mean;
                rows3.push(vec![
                    format!("{i}{h}"),
                    t.to_string(),
                    PROFILES[p].0.to_string(),
                    s.effort_mean.to_string(),
                    s.effort_sd.to_string(),
                ]);
            }
            n_cells += 1;
            let _ = writeln!(md, "{line}");
        }
    }
    let n = n_cells.max(1) as f64;
    let _ = writeln!(
        md,
        "| grand mean | | {:.2} (paper {:.2}) | {:.2} (paper {:.2}) | {:.2} (paper {:.2}) |",
        grand[0] / n,
        PAPER_EFFORT[0],
        grand[1] / n,
        PAPER_EFFORT[1],
        grand[2] / n,
        PAPER_EFFORT[2]
    );
    let sim: Vec<f64> = (0..np).map(|p| cell(traces, p, 0)[2]).collect();
    let _ = writeln!(
        md,
        "\nEffort floor without a human (playback simulation, mean E_t): rigid {:.3}, moderate \
         {:.3}, flexible {:.3} N m.",
        sim[0], sim[1], sim[2]
    );
    run.write_csv(
        "table3.csv",
        &["pairing", "trial", "profile", "effort_mean", "effort_sd"],
        rows3,
    )?;
    Ok(md)
}

/// Fig. 8: PCA of theta_hat and theta_net over pairing B -> C, the last trial, per profile, the
/// trajectories coloured by the observer's class.
fn fig8(
    traces: &[(TrialTrace, TrialSummary)],
    labels: &[String],
    cfg: &ProtocolConfig,
    figures: &Path,
) -> Result<(), Error> {
    let k = PAIRINGS
        .iter()
        .position(|&(i, h)| i == "B" && h == "C")
        .unwrap_or(0);
    let mut panels = Vec::new();
    for (p, name) in PROFILE_NAMES.iter().enumerate() {
        let (t, _) = traces
            .iter()
            .find(|(x, _)| x.profile == p && x.pairing == k && x.trial == cfg.trials)
            .ok_or_else(|| Error::missing("fig8", "trial".into()))?;
        let mut data = Vec::with_capacity(2 * t.steps.len() * N_LEARNED);
        for s in &t.steps {
            data.extend_from_slice(&s.theta_hat);
        }
        for s in &t.steps {
            data.extend_from_slice(&s.theta_net);
        }
        let rows = 2 * t.steps.len();
        let pca = Pca::fit(&data, rows, N_LEARNED, 2)?;
        let proj = pca.transform(&data)?;
        for (half, what) in [(0usize, "theta_hat"), (1, "theta_net")] {
            let n = t.steps.len();
            let classes: Vec<usize> = t
                .steps
                .iter()
                .map(|s| if half == 0 { s.class_hat } else { s.class_net })
                .collect();
            let pts: Vec<(f64, f64)> = (0..n)
                .map(|i| (proj[2 * (half * n + i)], proj[2 * (half * n + i) + 1]))
                .collect();
            let mut series = Vec::new();
            let mut shown = [false; 3];
            let mut start = 0;
            while start < n {
                let c = classes[start];
                let mut end = start + 1;
                while end < n && classes[end] == c {
                    end += 1;
                }
                // Segments overlap by one point so the trajectory stays connected.
                let seg = pts[start..(end + 1).min(n)].to_vec();
                let label = if c < 3 && !shown[c] {
                    shown[c] = true;
                    format!("class {}", labels[c])
                } else {
                    String::new()
                };
                let mut tr = Trajectory::new(label, seg).with_color(PRIMITIVE_COLORS[c % 3].1);
                tr.point_size = 2;
                tr.start_marker = start == 0;
                tr.end_marker = end == n;
                series.push(tr);
                start = end;
            }
            panels.push(Panel::Scatter(ScatterChart {
                title: format!("{name}: {what}"),
                x_label: format!("PC1 ({:.0} %)", 100.0 * pca.explained_variance_ratio[0]),
                y_label: format!("PC2 ({:.0} %)", 100.0 * pca.explained_variance_ratio[1]),
                series,
                legend: Legend::OutsideRight,
                ..ScatterChart::default()
            }));
        }
    }
    std::fs::create_dir_all(figures).map_err(Error::io(figures))?;
    Figure::grid(
        format!(
            "Fig. 8: PCA of theta_hat and theta_net, intention B, human target C, trial {}",
            cfg.trials
        ),
        PROFILE_NAMES.len(),
        2,
        panels,
    )
    .save(figures.join("fig8_pca"))?;
    Ok(())
}
