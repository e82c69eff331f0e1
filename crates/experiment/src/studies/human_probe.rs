//! The simulated human in closed loop with the robot, without the network (the table of
//! `docs/human.md`): how far the human moves the arm along the primitive they want, at what
//! effort, and how close the arm stays to it, with theta_net held (the robot resists), in
//! `M_teach`, or playing the primitive (the robot cooperates).

use std::fmt::Write as _;

use hybrid_ctrl::{ControllerConfig, RobotMode};
use torobo_model::{PlantConfig, RobotDescription};

use crate::error::Error;
use crate::sim::control_loop::ControlLoop;
use crate::sim::human::{Human, HumanConfig};

/// One closed-loop run of the probe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeSpec {
    /// Whether the human acts (otherwise the robot runs alone).
    pub push: bool,
    /// The robot in `M_teach` after the offset calibration (otherwise `M_inter`).
    pub teach: bool,
    /// theta_net plays the primitive from step 0 at 4 Hz; otherwise it is held at step 0.
    pub cooperate: bool,
    /// Simulated seconds after the calibration.
    pub seconds: f64,
    /// The human's trial (1-3: later trials lead and push more).
    pub trial: usize,
    /// The plant's sensor-noise seed.
    pub plant_seed: u64,
    /// The human's tremor seed.
    pub human_seed: u64,
}

impl Default for ProbeSpec {
    /// The human pushing a robot that holds step 0 in `M_inter` for 4 s, trial 1, seeds 21 / 4.
    fn default() -> Self {
        Self {
            push: true,
            teach: false,
            cooperate: false,
            seconds: 4.0,
            trial: 1,
            plant_seed: 21,
            human_seed: 4,
        }
    }
}

/// What the probe measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeResult {
    /// The human's lock progress along the primitive, steps (the full tempo is 4 per second).
    pub progress: f64,
    /// Mean over network steps of the summed |tau_ext_hat| of the learned joints (Table III's
    /// E_t), N m.
    pub effort: f64,
    /// Mean RMS joint distance of the arm to the primitive at the human's lock, rad.
    pub dist: f64,
}

fn circ_delta(a: f64, b: f64, t: f64) -> f64 {
    (a - b + t / 2.0).rem_euclid(t) - t / 2.0
}

/// Runs the probe on the Torobo: the human `cfg` wants `target` (row-major `T x 12`, rad).
pub fn probe(cfg: &HumanConfig, target: &[f64], spec: &ProbeSpec) -> Result<ProbeResult, Error> {
    probe_on(
        &RobotDescription::torobo(),
        &crate::sim::control_loop::torobo_controller(),
        cfg,
        target,
        spec,
    )
}

/// [`probe`] on `robot` under the controller configuration `ccfg` (resolved for it): `target`
/// is row-major `T x n_learned`, the learned joints in the network's order; the held joints
/// start at the controller's held references.
pub fn probe_on(
    robot: &RobotDescription,
    ccfg: &ControllerConfig,
    cfg: &HumanConfig,
    target: &[f64],
    spec: &ProbeSpec,
) -> Result<ProbeResult, Error> {
    let n_arm = robot.n_learned();
    let t_len = target.len() / n_arm;
    if t_len == 0 || target.len() != t_len * n_arm {
        return Err(Error::from(hri_sim::Error::Value {
            what: "human probe: target".into(),
            why: format!(
                "{} values is not a whole number of {n_arm}-joint postures of {}",
                target.len(),
                robot.name()
            ),
        }));
    }
    let row = |k: usize| &target[k * n_arm..(k + 1) * n_arm];
    let ccfg = ccfg
        .resolved(n_arm, robot.held().len())
        .map_err(hri_sim::Error::from)?;
    let q0 = crate::sim::control_loop::start_posture(robot, row(0), &ccfg.held_reference);
    let pcfg = PlantConfig {
        seed: spec.plant_seed,
        ..robot.plant().clone()
    };
    let calib = ccfg.calibration_ticks as usize;
    let periods = (ccfg.tick_rate_hz / crate::paper::NETWORK_HZ).round() as usize;
    let learned = robot.learned_indices();
    let mut lp = ControlLoop::new(robot, pcfg, ccfg, &q0)?;
    let mut net = row(0).to_vec();
    let mut theta = vec![0.0; n_arm];
    for _ in 0..calib {
        lp.period(&net, |_, _| {})?;
    }
    if spec.teach {
        lp.ctrl.set_robot_mode(RobotMode::Teach);
    }
    let mut h = Human::new(cfg, robot, target, spec.trial, spec.human_seed)?;
    let net_steps = (spec.seconds * crate::paper::NETWORK_HZ).round() as usize;
    let (mut progress, mut effort, mut dist) = (0.0, 0.0, 0.0);
    let mut prev = 0.0;
    let t_f = t_len as f64;
    for n in 0..net_steps {
        if spec.cooperate {
            net.copy_from_slice(row(n % t_len));
        }
        robot.gather_learned(&lp.input().theta_hat, &mut theta);
        h.observe(&theta);
        let lock = h.robot_phase();
        if n > 0 {
            progress += circ_delta(lock, prev, t_f);
        }
        prev = lock;
        let hw = (h.phase() - h.lead()).rem_euclid(t_f);
        let i = (hw.floor() as usize).min(t_len - 1);
        let f = hw - i as f64;
        let d2: f64 = (0..n_arm)
            .map(|j| {
                let (a, b) = (row(i)[j], row((i + 1) % t_len)[j]);
                (theta[j] - (a + f * (b - a))).powi(2)
            })
            .sum();
        dist += (d2 / n_arm as f64).sqrt();
        let mut e_t = 0.0;
        for _ in 0..periods {
            let o = if spec.push {
                lp.period(&net, |plant, w| h.act(plant, w))?
            } else {
                lp.period(&net, |_, _| {})?
            };
            e_t = learned.iter().map(|&j| o.tau_ext_hat[j].abs()).sum::<f64>();
        }
        effort += e_t;
    }
    let n = net_steps.max(1) as f64;
    Ok(ProbeResult {
        progress,
        effort: effort / n,
        dist: dist / n,
    })
}

/// The table of `docs/human.md` for the primitives `(label, target)`: each primitive with theta_net
/// held (`M_inter`) and in `M_teach`, trials 1-3, 4 s; then the cooperative robot, 8 s, trial 2,
/// with and without the human.
pub fn probe_table(cfg: &HumanConfig, primitives: &[(&str, &[f64])]) -> Result<String, Error> {
    probe_table_on(
        &RobotDescription::torobo(),
        &crate::sim::control_loop::torobo_controller(),
        cfg,
        primitives,
    )
}

/// [`probe_table`] on `robot` under `ccfg` ([`probe_on`]).
pub fn probe_table_on(
    robot: &RobotDescription,
    ccfg: &ControllerConfig,
    cfg: &HumanConfig,
    primitives: &[(&str, &[f64])],
) -> Result<String, Error> {
    let mut s = String::from(
        "| mode | h | trial | progress (steps) | effort E_t (N m) | dist (rad) |\n\
         |---|---|---|---|---|---|\n",
    );
    for teach in [false, true] {
        for (label, target) in primitives {
            for trial in 1..=3 {
                let spec = ProbeSpec {
                    teach,
                    trial,
                    ..ProbeSpec::default()
                };
                let r = probe_on(robot, ccfg, cfg, target, &spec)?;
                let mode = if teach { "M_teach" } else { "M_inter" };
                let _ = writeln!(
                    s,
                    "| {mode} | {label} | {trial} | {:.2} | {:.2} | {:.3} |",
                    r.progress, r.effort, r.dist
                );
            }
        }
    }
    for (label, target) in primitives {
        for push in [false, true] {
            let spec = ProbeSpec {
                push,
                cooperate: true,
                seconds: 8.0,
                trial: 2,
                ..ProbeSpec::default()
            };
            let r = probe_on(robot, ccfg, cfg, target, &spec)?;
            let _ = writeln!(
                s,
                "| cooperative | {label} | push {push} | {:.2} | {:.2} | {:.3} |",
                r.progress, r.effort, r.dist
            );
        }
    }
    Ok(s)
}
