//! One trial in closed loop: the regressor, the control loop, the simulated human and the
//! observer, stepped at their rates.

use std::path::PathBuf;
use std::sync::Arc;

use hri_common::ConfigError;

use hri_record::ObserverSample;
use hybrid_ctrl::JointMode;
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::{Regressor, RegressorConfig};
use torobo_model::PlantConfig;

use crate::error::Error;
use crate::observer::Observer;
use crate::paper::NETWORK_HZ;
use crate::sim::control_loop::{start_posture, ControlLoop};
use crate::sim::human::Human;
use crate::trial::record::Probe;

use super::config::ProtocolConfig;
use super::trace::{StepRecord, TrialKind, TrialSpec};

/// One trial in progress: the closed loop of the module docs, one network step per
/// [`Trial::step`]. Built once; stepping allocates nothing but the returned record. It owns
/// what it steps (the observer shared, its two primitives copied), so it borrows nothing.
pub struct Trial {
    lp: ControlLoop,
    reg: Regressor,
    human: Option<Human>,
    observer: Arc<Observer>,
    /// The target primitive, `T x n` (n: the robot's learned joints).
    target: Vec<f64>,
    /// The intention's own primitive, `T x n` (played back during the preroll).
    own: Vec<f64>,
    /// Playback calls of the intention's own primitive.
    preroll: usize,
    kind: TrialKind,
    /// Controller periods per network step.
    periods: usize,
    /// Network steps taken.
    n: usize,
    theta_net: Vec<f64>,
    theta_hat: Vec<f64>,
    /// The robot's learned joints (n).
    n_learned: usize,
    /// The recording, if any (`docs/recordings.md`).
    rec: Option<Probe>,
    /// The human's applied joint torque at the last tick (q order, scratch).
    tau_applied: Vec<f64>,
}

impl Trial {
    /// A trial at its start: the robot at rest in its intention's first posture, the
    /// controller calibrated, on the robot of `cfg.robot` (the Torobo by default).
    /// `primitives[k]` is primitive `k` (`T x n`, rad, n learned joints, in the observer's label
    /// order); the trial copies the two it plays (the target and the intention's own).
    pub fn new(
        model: &Model,
        observer: Arc<Observer>,
        primitives: &[Vec<f64>],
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
        let robot = cfg.robot()?;
        let j = robot.n_learned();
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
        let held = cfg
            .controller
            .resolved(j, robot.held().len())
            .map_err(|e| {
                Error::config_in(
                    "protocol config",
                    ConfigError::new("controller", e, "must fit the robot"),
                )
            })?
            .held_reference;
        let q0 = start_posture(&robot, &primitives[own][..j], &held);
        let plant_cfg = PlantConfig {
            seed,
            ..cfg.plant.clone()
        };
        let mut lp = ControlLoop::new(&robot, plant_cfg, cfg.controller.clone(), &q0)?;
        let theta_net = primitives[own][..j].to_vec();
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
            TrialKind::Human => Some(Human::new(&cfg.human, &robot, prim_t, trial.max(1), seed)?),
            TrialKind::Playback => None,
        };
        Ok(Self {
            lp,
            reg,
            human,
            observer,
            target: prim_t.to_vec(),
            own: primitives[own].clone(),
            preroll: cfg.playback_preroll,
            kind,
            periods: (cfg.controller.tick_rate_hz / NETWORK_HZ).round() as usize,
            n: 0,
            theta_net,
            theta_hat: vec![0.0; j],
            n_learned: j,
            rec: None,
            tau_applied: vec![0.0; robot.model().nq()],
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
        let j = self.n_learned;
        self.n += 1;
        let learned = self.lp.ctrl.learned();
        for (x, &q) in self.theta_hat.iter_mut().zip(learned) {
            *x = self.lp.input().theta_hat[q];
        }
        let evidence: &[f64] = match self.kind {
            TrialKind::Human => &self.theta_hat,
            TrialKind::Playback => crate::trial::playback::playback_posture(
                self.n,
                &self.own,
                &self.target,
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
        if let Some(h) = self.human.as_mut() {
            h.applied_torque(&self.lp.plant, &mut self.tau_applied);
        }
        let o = self.lp.ctrl.output();
        let effort = learned_sum(o.tau_ext_hat.as_slice(), self.lp.ctrl.learned());
        let learned = self.lp.ctrl.learned();
        let pick = |x: &[f64]| learned.iter().map(|&q| x[q]).collect::<Vec<f64>>();
        let compliant = self
            .lp
            .ctrl
            .learned()
            .iter()
            .filter(|&&q| o.mode[q] == JointMode::Compliant)
            .count();
        let record = StepRecord {
            theta_net: self.theta_net.clone(),
            theta_hat: self.theta_hat.clone(),
            class_net: self.observer.classify(&self.theta_net)?,
            class_hat: self.observer.classify(&self.theta_hat)?,
            effort,
            compliant,
            human_force: force / self.periods.max(1) as f64,
            regressed,
            tau_ext_hat: pick(o.tau_ext_hat.as_slice()),
            tau_applied: pick(&self.tau_applied),
            velocity: pick(self.lp.plant.v()),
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

/// `sum |x[q]|` over the learned joints `learned` (q indices), in their order.
fn learned_sum(x: &[f64], learned: &[usize]) -> f64 {
    learned.iter().map(|&q| x[q].abs()).sum()
}

/// Runs one trial of `cfg.steps` network steps ([`Trial::new`] on a copy of `observer`, then
/// [`Trial::step`]).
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
    let mut t = Trial::new(model, Arc::new(observer.clone()), primitives, spec, cfg)?;
    if let Some(p) = probe {
        t.record(p);
    }
    let steps = (0..cfg.steps)
        .map(|_| t.step())
        .collect::<Result<Vec<_>, _>>()?;
    t.finish_recording()?;
    Ok(steps)
}
