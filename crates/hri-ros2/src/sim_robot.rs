//! `hri_sim_robot`: the simulated robot (the `torobo-model` plant of the configuration's
//! [`Robot`], default the Torobo, at 1 kHz: planner, servo, physics, sensors) and optionally
//! the simulated human holding the robot's hands, behind the topics of a real robot.
//!
//! Publishes `/joint_states` (sensed angles, the joint velocities, sensed torques of every
//! joint) every `publish_every` physics ticks and `/clock` once per controller period, and
//! takes joint targets from `/position_controller/commands` (`Float64MultiArray`, one value per
//! joint in model order), applied at the start of the next controller period like a
//! `forward_command_controller` does.
//!
//! # Lock-step handshake (`lockstep = true`, for deterministic tests)
//!
//! 1. Start-up: the node publishes the sample at t = 0 and `/clock` 0 every 50 ms (wall) until
//!    every status topic in `wait_ready` has reported `"samples" >= 1` (the controller and the
//!    network have heard the robot). Repeated samples carry the same stamp; the other nodes
//!    ignore repeats.
//! 2. Each controller period `p` (10 ticks): the human acts and the plant steps 10 times,
//!    publishing each tick's sample; then `/clock` = the period's end.
//! 3. The node then waits (wall clock, up to `command_timeout_s`) for the next command on the
//!    command topic: the controller publishes exactly one per period, after the sample stamped
//!    at the period's end. The command becomes the plant's target for period `p + 1`.
//! 4. At every network step time (every 0.25 s from `human.start_s`) the human observes the
//!    sensed posture of the learned joints, as in the in-process trial.
//!
//! So simulated time advances only when the controller has answered, and the controller ticks
//! only when it has the period's samples (and, in lock-step, the network's `/theta_net` of the
//! step): the loop is the in-process loop's sequence of computations, whatever the message
//! delays. Without lock-step the node runs at `real_time_factor` (0: as fast as it can) and
//! applies the newest command at each period start, as a real robot would.

use std::time::Instant;

use hri_sim::sim::human::{Human, HumanConfig};
use serde::{Deserialize, Serialize};
use torobo_model::{ExtForce, Plant, PlantConfig};

use crate::config::Robot;
use crate::joints::joint_names;
use crate::msg::{Clock, Float64MultiArray, Header, JointState, StringMsg, Time};
use crate::transport::{
    deadline, idle, stopped, Pub, Qos, RosNode, Sub, CLOCK, FLOAT64_MULTI_ARRAY, JOINT_STATE,
    STRING,
};
use crate::Ros2Error;

/// The simulated human of a trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimHumanConfig {
    /// The human's behaviour.
    pub human: HumanConfig,
    /// The target primitive, `T x` (learned joints) row-major, the network's order, rad.
    pub target: Vec<f64>,
    /// Trial 1..=3 (the human's learning schedule).
    pub trial: usize,
    /// Seed of the tremor.
    pub seed: u64,
    /// The human takes hold at this simulated time, s (0.5: after the calibration).
    pub start_s: f64,
    /// The human observes the robot every this many s (0.25: at the network steps).
    pub observe_period_s: f64,
}

/// Topics of the simulated robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimRobotTopics {
    /// Joint states (published).
    pub joint_states: String,
    /// Joint targets (subscribed).
    pub commands: String,
    /// Simulated time (published).
    pub clock: String,
}

impl Default for SimRobotTopics {
    fn default() -> Self {
        Self {
            joint_states: "/joint_states".into(),
            commands: "/position_controller/commands".into(),
            clock: "/clock".into(),
        }
    }
}

/// Parameters of `hri_sim_robot`; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimRobotConfig {
    /// DDS domain id, 0.
    pub domain_id: u16,
    /// The robot (not a TOML key: [`Robot`]); the bundled Torobo.
    #[serde(skip)]
    pub robot: Robot,
    /// The plant (1 kHz physics, 10 ticks per controller period, sensor noise seed): the
    /// robot's ([`SimRobotConfig::for_robot`]).
    pub plant: PlantConfig,
    /// Start posture (one value per joint, model order, rad); empty: all zero.
    pub q0: Vec<f64>,
    /// Publish `/joint_states` every this many physics ticks (1: 1 kHz).
    pub publish_every: usize,
    /// Lock-step with the controller (module docs); false.
    pub lockstep: bool,
    /// Status topics that must report `"samples" >= 1` before the loop starts.
    pub wait_ready: Vec<String>,
    /// Longest wait for readiness, s of wall time (60).
    pub ready_timeout_s: f64,
    /// Longest lock-step wait for a command, s of wall time (30).
    pub command_timeout_s: f64,
    /// Simulated s per wall s without lock-step (1.0; 0: as fast as possible).
    pub real_time_factor: f64,
    /// Simulated duration, s (then the node returns).
    pub duration_s: f64,
    /// Fault injection: stop publishing `/joint_states` from this simulated time on (the
    /// physics and `/clock` go on).
    pub stop_joint_states_at_s: Option<f64>,
    /// The simulated human (none: nobody touches the robot).
    pub human: Option<SimHumanConfig>,
    /// Topic names.
    pub topics: SimRobotTopics,
    /// Node name.
    pub node_name: String,
}

impl Default for SimRobotConfig {
    fn default() -> Self {
        let robot = Robot::default();
        Self {
            domain_id: 0,
            plant: robot.plant().clone(),
            robot,
            q0: Vec::new(),
            publish_every: 1,
            lockstep: false,
            wait_ready: Vec::new(),
            ready_timeout_s: 60.0,
            command_timeout_s: 30.0,
            real_time_factor: 1.0,
            duration_s: 10.0,
            stop_joint_states_at_s: None,
            human: None,
            topics: SimRobotTopics::default(),
            node_name: "hri_sim_robot".into(),
        }
    }
}

impl SimRobotConfig {
    /// The defaults on `robot`: its plant.
    pub fn for_robot(robot: Robot) -> Self {
        Self {
            plant: robot.plant().clone(),
            robot,
            ..Self::default()
        }
    }
}

/// What a run of the simulated robot did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SimReport {
    /// Controller periods simulated.
    pub periods: u64,
    /// Commands applied.
    pub commands: u64,
    /// Commands rejected (wrong length, NaN, outside the joint limits).
    pub rejected: u64,
    /// Commands outside the joint limits (counted in `rejected` too).
    pub outside_limits: u64,
    /// Largest |command - sensed angle| of an applied command, rad.
    pub max_correction: f64,
    /// Samples published.
    pub samples: u64,
}

/// The simulated robot node.
pub struct SimRobotNode {
    cfg: SimRobotConfig,
    plant: Plant,
    human: Option<Human>,
    wrenches: Vec<ExtForce>,
    names: Vec<String>,
    /// The sensed posture of the learned joints, for the human (a buffer).
    learned_q: Vec<f64>,
    js: Pub<JointState>,
    clock: Pub<Clock>,
    cmd: Sub<Float64MultiArray>,
    ready: Vec<Sub<StringMsg>>,
    report: SimReport,
    lo: Vec<f64>,
    hi: Vec<f64>,
    node: RosNode,
}

impl SimRobotNode {
    /// Builds the plant at rest in `q0` and the node's topics.
    pub fn new(cfg: SimRobotConfig) -> Result<Self, Ros2Error> {
        if cfg.publish_every == 0 || cfg.publish_every > cfg.plant.controller_ticks {
            return Err(Ros2Error::config(
                "publish_every",
                format!(
                    "{} must be in 1..={} (the ticks of a controller period)",
                    cfg.publish_every, cfg.plant.controller_ticks
                ),
            ));
        }
        if !(cfg.duration_s.is_finite() && cfg.duration_s > 0.0) {
            return Err(Ros2Error::config(
                "duration_s",
                format!("{} must be finite and > 0", cfg.duration_s),
            ));
        }
        if !(cfg.real_time_factor.is_finite() && cfg.real_time_factor >= 0.0) {
            return Err(Ros2Error::config(
                "real_time_factor",
                format!("{} must be finite and >= 0", cfg.real_time_factor),
            ));
        }
        let model = cfg.robot.model().clone();
        let n = model.nq();
        let q0 = if cfg.q0.is_empty() {
            vec![0.0; n]
        } else {
            cfg.q0.clone()
        };
        if q0.len() != n {
            return Err(Ros2Error::config(
                "q0",
                format!(
                    "{} values for the {n} joints of '{}'",
                    q0.len(),
                    cfg.robot.name()
                ),
            ));
        }
        let lo = model.q_min().to_vec();
        let hi = model.q_max().to_vec();
        let mut plant =
            Plant::new(model, cfg.plant.clone()).map_err(|e| Ros2Error::component("plant", e))?;
        plant
            .reset(&q0)
            .map_err(|e| Ros2Error::component("plant", e))?;
        if let Some(h) = &cfg.human {
            // Built here to check the configuration; rebuilt when the human takes hold.
            Human::new(&h.human, &cfg.robot, &h.target, h.trial, h.seed)
                .map_err(|e| Ros2Error::component("human", e))?;
        }
        let mut node = RosNode::new(&cfg.node_name, cfg.domain_id)?;
        let t = &cfg.topics;
        let js = node.publisher(&t.joint_states, JOINT_STATE, Qos::Default(200))?;
        let clock = node.publisher(&t.clock, CLOCK, Qos::Default(10))?;
        let cmd = node.subscription(&t.commands, FLOAT64_MULTI_ARRAY, Qos::Default(100))?;
        let mut ready = Vec::new();
        for topic in &cfg.wait_ready {
            ready.push(node.subscription(topic, STRING, Qos::Default(10))?);
        }
        Ok(Self {
            plant,
            human: None,
            wrenches: Vec::with_capacity(4 + cfg.robot.hands().len()),
            names: joint_names(&cfg.robot),
            learned_q: vec![0.0; cfg.robot.n_learned()],
            js,
            clock,
            cmd,
            ready,
            report: SimReport::default(),
            lo,
            hi,
            node,
            cfg,
        })
    }

    /// The plant (for inspection after a run).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    fn tick_ns(&self) -> i64 {
        (self.plant.config().dt * 1e9).round() as i64
    }

    fn now(&self) -> Time {
        Time::from_signed_nanos(self.plant.ticks() as i64 * self.tick_ns())
    }

    fn publish_sample(&mut self) -> Result<(), Ros2Error> {
        let stamp = self.now();
        if let Some(stop) = self.cfg.stop_joint_states_at_s {
            if stamp.to_secs() >= stop {
                return Ok(());
            }
        }
        let (q, tau) = self.plant.sensed();
        let msg = JointState {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            name: self.names.clone(),
            position: q.to_vec(),
            velocity: self.plant.v().to_vec(),
            effort: tau.to_vec(),
        };
        self.js.publish(msg)?;
        self.report.samples += 1;
        Ok(())
    }

    fn publish_clock(&self) -> Result<(), Ros2Error> {
        self.clock.publish(Clock { clock: self.now() })
    }

    /// Applies a command if it is valid; returns whether it was.
    fn apply(&mut self, c: &Float64MultiArray) -> Result<bool, Ros2Error> {
        let off = c.layout.data_offset as usize;
        let data = c.data.get(off..).unwrap_or(&[]);
        let n = self.names.len();
        let bad = if data.len() != n {
            Some(format!("{} values for {n} joints", data.len()))
        } else if let Some(j) = data.iter().position(|x| !x.is_finite()) {
            Some(format!("joint '{}' is {}", self.names[j], data[j]))
        } else if let Some(j) = (0..n).find(|&j| data[j] < self.lo[j] || data[j] > self.hi[j]) {
            self.report.outside_limits += 1;
            Some(format!(
                "joint '{}' target {} outside [{}, {}]",
                self.names[j], data[j], self.lo[j], self.hi[j]
            ))
        } else {
            None
        };
        if let Some(why) = bad {
            self.report.rejected += 1;
            eprintln!(
                "[ERROR] {}: rejected a command on {}: {why}",
                self.cfg.node_name, self.cfg.topics.commands
            );
            return Ok(false);
        }
        let sensed = self.plant.sensed().0;
        for j in 0..n {
            self.report.max_correction =
                self.report.max_correction.max((data[j] - sensed[j]).abs());
        }
        self.plant
            .set_target(data)
            .map_err(|e| Ros2Error::component("plant", e))?;
        self.report.commands += 1;
        Ok(true)
    }

    fn wait_ready(&mut self, stop: &std::sync::atomic::AtomicBool) -> Result<(), Ros2Error> {
        let mut ok = vec![false; self.ready.len()];
        let until = deadline(self.cfg.ready_timeout_s);
        let mut last = Instant::now() - std::time::Duration::from_secs(1);
        while !ok.iter().all(|&b| b) {
            if stopped(stop) {
                return Ok(());
            }
            if last.elapsed().as_secs_f64() > 0.05 {
                last = Instant::now();
                self.publish_sample()?;
                self.report.samples -= 1; // a repeat of the t = 0 sample
                self.publish_clock()?;
            }
            for (i, sub) in self.ready.iter().enumerate() {
                while let Some(m) = sub.take()? {
                    let v: serde_json::Value = serde_json::from_str(&m.data).unwrap_or_default();
                    if v.get("samples").and_then(|s| s.as_u64()).unwrap_or(0) >= 1 {
                        ok[i] = true;
                    }
                }
            }
            self.node.check_qos();
            if Instant::now() > until {
                let missing: Vec<&str> = self
                    .cfg
                    .wait_ready
                    .iter()
                    .zip(&ok)
                    .filter(|(_, &b)| !b)
                    .map(|(t, _)| t.as_str())
                    .collect();
                return Err(Ros2Error::Timeout(format!(
                    "{}: no readiness on {missing:?} within {} s",
                    self.cfg.node_name, self.cfg.ready_timeout_s
                )));
            }
            idle();
        }
        Ok(())
    }

    /// Runs `duration_s` of simulated time (or until `stop`); returns what happened.
    pub fn run(&mut self, stop: &std::sync::atomic::AtomicBool) -> Result<SimReport, Ros2Error> {
        self.publish_sample()?;
        self.publish_clock()?;
        self.wait_ready(stop)?;
        let ticks = self.plant.config().controller_ticks;
        let end_ns = (self.cfg.duration_s * 1e9).round() as i64;
        let human_cfg = self.cfg.human.clone();
        let (start_ns, obs_ns) = human_cfg.as_ref().map_or((i64::MAX, 1), |h| {
            (
                (h.start_s * 1e9).round() as i64,
                ((h.observe_period_s * 1e9).round() as i64).max(1),
            )
        });
        let wall0 = Instant::now();
        while self.now().to_nanos() < end_ns && !stopped(stop) {
            for _ in 0..ticks {
                self.wrenches.clear();
                if let Some(h) = self.human.as_mut() {
                    h.act(&mut self.plant, &mut self.wrenches);
                }
                self.plant
                    .step(&self.wrenches)
                    .map_err(|e| Ros2Error::component("plant", e))?;
                if self
                    .plant
                    .ticks()
                    .is_multiple_of(self.cfg.publish_every as u64)
                {
                    self.publish_sample()?;
                }
            }
            self.publish_clock()?;
            self.node.check_qos();
            self.report.periods += 1;
            let t = self.now().to_nanos();
            if self.cfg.lockstep {
                let until = deadline(self.cfg.command_timeout_s);
                loop {
                    if let Some(c) = self.cmd.take()? {
                        if self.apply(&c)? {
                            break;
                        }
                    } else if Instant::now() > until {
                        return Err(Ros2Error::Timeout(format!(
                            "{}: lock-step: no command for the period ending at {:.3} s within {} s",
                            self.cfg.node_name,
                            t as f64 * 1e-9,
                            self.cfg.command_timeout_s
                        )));
                    } else if stopped(stop) {
                        return Ok(self.report.clone());
                    } else {
                        self.node.check_qos();
                        idle();
                    }
                }
            } else {
                if self.cfg.real_time_factor > 0.0 {
                    let due = t as f64 * 1e-9 / self.cfg.real_time_factor;
                    while wall0.elapsed().as_secs_f64() < due && !stopped(stop) {
                        self.node.check_qos();
                        idle();
                    }
                }
                let mut newest = None;
                while let Some(c) = self.cmd.take()? {
                    newest = Some(c);
                }
                if let Some(c) = newest {
                    self.apply(&c)?;
                }
            }
            if let Some(h) = &human_cfg {
                if t >= start_ns && (t - start_ns) % obs_ns == 0 {
                    if self.human.is_none() {
                        self.human = Some(
                            Human::new(&h.human, &self.cfg.robot, &h.target, h.trial, h.seed)
                                .map_err(|e| Ros2Error::component("human", e))?,
                        );
                    }
                    self.cfg
                        .robot
                        .gather_learned(self.plant.sensed().0, &mut self.learned_q);
                    if let Some(hu) = self.human.as_mut() {
                        hu.observe(&self.learned_q);
                    }
                }
            }
        }
        Ok(self.report.clone())
    }
}
