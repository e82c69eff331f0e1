//! `hri_controller`: the hybrid controller of motor compliance as a ROS node.
//!
//! The robot is the configuration's [`Robot`] (default the Torobo): its joint names and count,
//! learned joints, limits and controller model come from its description. Subscribes
//! `/joint_states` (positions, velocities, efforts of every joint) and `/theta_net` (the
//! network's targets of the learned joints), runs [`hybrid_ctrl::Controller`] at its
//! `tick_rate_hz` (100 Hz) and publishes the targets as `std_msgs/msg/Float64MultiArray` on
//! `/position_controller/commands` (one value per joint, in the order of [`ControllerCore::joints`], the
//! form ros2_control's `forward_command_controller` takes), `tau_ext_hat` as a `JointState`
//! (effort) on `/hri_controller/tau_ext` and a JSON status (modes, faults, staleness, rejected
//! messages) on `/hri_controller/status`.
//!
//! `tau_act`, the inverse-dynamics prediction the external-torque estimate subtracts, is
//! computed per `/joint_states` sample from the previous sample's position and velocity and the
//! acceleration between the two samples (RNEA of the controller's robot model), and averaged
//! with the sensed efforts over the period ([`hybrid_ctrl::TorqueAverager`]), as the in-process
//! loop does per servo tick (`docs/hybrid-ctrl.md`, "Estimating tau_ext").
//!
//! A controller period ends at `t0 + k / tick_rate_hz` of the ROS clock (`t0`: the stamp of the
//! first sample). It is ticked when a sample stamped at or after its end arrives (data-driven:
//! exact under simulated time, whatever the order in which topics arrive), or, if the clock
//! passes the end by one more period without such a sample, the node holds.
//!
//! Safety: a sample with a missing, unknown or repeated joint name, a length mismatch or a NaN
//! is rejected with a logged error and contributes nothing (no command comes of it). When the
//! newest accepted sample is older than `stale_timeout_s` the node stops commanding new targets
//! and republishes the last safe target (reported as `"hold": "stale"`). Every published target
//! passes [`hybrid_ctrl::laws::safe_target`] again: inside the joint limits and within the
//! saturation bound `delta` of the sensed angle. When `/theta_net` is older than
//! `theta_net_timeout_s` (the network node died or restarts) the arm's reference becomes the
//! posture sensed at that moment, so the robot stays where it is until the network is back.

use std::time::Instant;

use hri_common::ConfigError;
use hri_sim::paper::NETWORK_HZ;
use hybrid_ctrl::laws::safe_target;
use hybrid_ctrl::{Controller, ControllerConfig, CtrlError, JointMode, TickInput, TorqueAverager};
use serde::{Deserialize, Serialize};
use torobo_model::{rnea, Data, Model, Plant, PlantConfig, PlantError};

use crate::config::Robot;
use crate::joints::{joint_names, learned_joint_names, JointMap, MessageError, Needs, Sample};
use crate::msg::{Float64MultiArray, Header, JointState, StringMsg, Time};
use crate::transport::{
    deadline, idle, stopped, Pub, Qos, RosClock, RosNode, Sub, FLOAT64_MULTI_ARRAY, JOINT_STATE,
    STRING,
};
use crate::Ros2Error;

/// Topics of the controller node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerTopics {
    /// Measured joint states (subscribed).
    pub joint_states: String,
    /// The network's targets (subscribed).
    pub theta_net: String,
    /// Joint targets (published): ros2_control's forward command controller input.
    pub commands: String,
    /// `tau_ext_hat` as the effort of a JointState (published).
    pub tau_ext: String,
    /// JSON status (published).
    pub status: String,
}

impl Default for ControllerTopics {
    fn default() -> Self {
        Self {
            joint_states: "/joint_states".into(),
            theta_net: "/theta_net".into(),
            commands: "/position_controller/commands".into(),
            tau_ext: "/hri_controller/tau_ext".into(),
            status: "/hri_controller/status".into(),
        }
    }
}

/// Parameters of `hri_controller`; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerNodeConfig {
    /// DDS domain id (`ROS_DOMAIN_ID`), 0.
    pub domain_id: u16,
    /// Follow `/clock` (simulated time) instead of the system clock; false.
    pub use_sim_time: bool,
    /// The robot (not a TOML key: [`Robot`]); the bundled Torobo.
    #[serde(skip)]
    pub robot: Robot,
    /// The hybrid controller (`M_inter`, the robot's values: [`ControllerNodeConfig::for_robot`]).
    pub controller: ControllerConfig,
    /// The robot model whose inverse dynamics give `tau_act`: `None` the robot's nominal model;
    /// `Some(plant)` the controller-side model of a simulated plant of that configuration (its
    /// perturbed inertial estimate, as the in-process loop uses).
    pub plant_model: Option<PlantConfig>,
    /// A newer sample than this (s of the ROS clock) must exist, or the node holds; 0.05.
    pub stale_timeout_s: f64,
    /// `/theta_net` older than this (s) is ignored and the arm holds its posture; 1.0.
    pub theta_net_timeout_s: f64,
    /// Network period, s (0.25: the 4 Hz network), for the lock-step wait.
    pub network_period_s: f64,
    /// The network's first step after the first sample, s (0.5: the controller's calibration).
    pub network_start_s: f64,
    /// Lock-step: before the first period after a network step, wait (wall clock, up to
    /// `theta_net_wait_s`) for the `/theta_net` stamped at that step. For tests under
    /// simulated time; false.
    pub lockstep: bool,
    /// Longest lock-step wait for `/theta_net`, s of wall time; 10.
    pub theta_net_wait_s: f64,
    /// Topic names.
    pub topics: ControllerTopics,
    /// Node name.
    pub node_name: String,
}

impl Default for ControllerNodeConfig {
    fn default() -> Self {
        Self {
            domain_id: 0,
            use_sim_time: false,
            robot: Robot::default(),
            controller: hri_sim::sim::control_loop::torobo_controller(),
            plant_model: None,
            stale_timeout_s: 0.05,
            theta_net_timeout_s: 1.0,
            network_period_s: 1.0 / NETWORK_HZ,
            network_start_s: 0.5,
            lockstep: false,
            theta_net_wait_s: 10.0,
            topics: ControllerTopics::default(),
            node_name: "hri_controller".into(),
        }
    }
}

impl ControllerNodeConfig {
    /// The defaults on `robot`: its controller values (the description's `[controller]`).
    pub fn for_robot(robot: Robot) -> Result<Self, Ros2Error> {
        let controller = hri_sim::sim::control_loop::controller_config(&robot)
            .map_err(|e| Ros2Error::component("controller", e))?;
        Ok(Self {
            robot,
            controller,
            ..Self::default()
        })
    }

    /// Checks every value; the error ([`Ros2Error::ConfigValue`]) names the key, nested keys
    /// with their table (`controller.tau_th[9]`, `plant_model.viscous`).
    pub fn validate(&self) -> Result<(), Ros2Error> {
        self.controller.validate().map_err(|e| match e {
            CtrlError::Config { source, .. } => source.within("controller"),
            other => ConfigError::new("controller", other, "must be a valid controller config"),
        })?;
        let pos = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(key, v, "must be finite and > 0"))
            }
        };
        pos("stale_timeout_s", self.stale_timeout_s)?;
        pos("theta_net_timeout_s", self.theta_net_timeout_s)?;
        pos("network_period_s", self.network_period_s)?;
        pos("theta_net_wait_s", self.theta_net_wait_s)?;
        if !(self.network_start_s.is_finite() && self.network_start_s >= 0.0) {
            return Err(ConfigError::new(
                "network_start_s",
                self.network_start_s,
                "must be finite and >= 0",
            )
            .into());
        }
        if let Some(p) = &self.plant_model {
            p.validate(self.robot.n_joints()).map_err(|e| match e {
                PlantError::Config(source) => source.within("plant_model"),
                other => ConfigError::new("plant_model", other, "must be a valid plant config"),
            })?;
        }
        Ok(())
    }
}

/// Why a period's target was held instead of computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoldReason {
    /// The newest sample is older than `stale_timeout_s`.
    Stale,
    /// No sample in the period, but the newest is not yet stale.
    Missing,
}

/// State of the network's reference as the controller sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NetworkState {
    /// No `/theta_net` yet: the arm's reference is the first sensed posture.
    Waiting,
    /// A current `/theta_net`.
    Ok,
    /// `/theta_net` older than `theta_net_timeout_s`: the arm holds the posture sensed then.
    Stale,
}

/// The JSON published on the status topic every period (and every 0.2 s before the first).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerStatus {
    /// Node name.
    pub node: String,
    /// ROS time of the period end, s (null in the status published between periods).
    pub stamp: Option<f64>,
    /// Controller ticks so far.
    pub ticks: u64,
    /// Periods held so far.
    pub held: u64,
    /// `None` when this period's target was computed; else why it was held.
    pub hold: Option<HoldReason>,
    /// Samples accepted so far.
    pub samples: u64,
    /// Messages rejected so far (`/joint_states` and `/theta_net`).
    pub rejected: u64,
    /// The last rejection, with the topic.
    pub last_error: Option<String>,
    /// The network's reference.
    pub network: NetworkState,
    /// Per-joint mode of the last tick (`calibrating`, `active`, `compliant`, `hold`, `held`,
    /// `fault`).
    pub modes: Vec<String>,
    /// Arm joints in the compliant scheme at the last tick.
    pub compliant: usize,
    /// Targets the final safety check had to change (0 unless the controller misbehaves).
    pub guarded: u64,
}

/// One period's result.
#[derive(Clone, Debug, PartialEq)]
pub struct PeriodOutput {
    /// End of the period, ns of the ROS clock.
    pub stamp_ns: i64,
    /// The published targets (one per joint, model order).
    pub command: Option<Vec<f64>>,
    /// `tau_ext_hat` of the tick (zero when held).
    pub tau_ext_hat: Vec<f64>,
    /// `None` computed; else why held.
    pub hold: Option<HoldReason>,
}

/// At most this many `/theta_net` values are kept.
const THETA_NETS: usize = 8;

/// The controller without the middleware: samples and theta_net in, one output per period.
/// Deterministic: the same sequence of calls gives the same outputs. Every buffer is sized for
/// the robot at construction; samples and ticks do not allocate.
pub struct ControllerCore {
    cfg: ControllerNodeConfig,
    ctrl: Controller,
    model: Model,
    data: Data,
    map: JointMap,
    arm_map: JointMap,
    input: TickInput,
    avg: TorqueAverager,
    /// The last sample [`ControllerCore::parse_joint_state`] accepted (added by `add`).
    parsed: Sample,
    /// The newest added sample (valid when `has_prev`).
    prev: Sample,
    has_prev: bool,
    t0_ns: Option<i64>,
    next_tick_ns: i64,
    period_ns: i64,
    first_q: Vec<f64>,
    /// The newest `/theta_net` values by stamp (at most [`THETA_NETS`]): a period ending at `T`
    /// uses the newest stamped before `T`, so one that arrives early (computed from the sample
    /// at `T`) waits for the next period, as in the in-process loop.
    theta_nets: std::collections::VecDeque<(Vec<f64>, i64)>,
    /// Buffers of dropped `/theta_net` values, reused.
    spare: Vec<Vec<f64>>,
    /// Scratch of `/theta_net` reads.
    net_q: Vec<f64>,
    network: NetworkState,
    hold_posture: Vec<f64>,
    last_command: Option<Vec<f64>>,
    out: PeriodOutput,
    /// Joint limits (q order) and the saturation bound `delta` of each joint.
    lo: Vec<f64>,
    hi: Vec<f64>,
    delta: Vec<f64>,
    acc: Vec<f64>,
    tau_act: Vec<f64>,
    samples: u64,
    rejected: u64,
    held: u64,
    guarded: u64,
    last_error: Option<String>,
    last_hold: Option<HoldReason>,
}

fn secs_to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// Copies `src` into the buffer `dst` (allocating only when `dst` is `None`).
fn set_vec(dst: &mut Option<Vec<f64>>, src: &[f64]) {
    match dst {
        Some(d) => d.copy_from_slice(src),
        None => *dst = Some(src.to_vec()),
    }
}

impl ControllerCore {
    /// A controller for the configuration's robot; validates `cfg`.
    pub fn new(cfg: ControllerNodeConfig) -> Result<Self, Ros2Error> {
        cfg.validate()?;
        let robot = cfg.robot.clone();
        let nominal = robot.model().clone();
        let lo = nominal.q_min().to_vec();
        let hi = nominal.q_max().to_vec();
        let model = match &cfg.plant_model {
            None => nominal,
            Some(p) => Plant::new(nominal, p.clone())
                .map_err(|e| Ros2Error::component("plant model", e))?
                .controller_model()
                .clone(),
        };
        let ctrl = Controller::new(cfg.controller.clone(), &lo, &hi, &robot.learned_indices())
            .map_err(|e| Ros2Error::component("controller", e))?;
        let period_ns = secs_to_ns(1.0 / cfg.controller.tick_rate_hz);
        let data = Data::new(&model);
        let (n, nl) = (robot.n_joints(), robot.n_learned());
        let mut delta = vec![ctrl.config().held_delta; n];
        for (k, &j) in ctrl.learned().iter().enumerate() {
            delta[j] = ctrl.config().delta[k];
        }
        let (lo, hi) = (ctrl.limits().0.to_vec(), ctrl.limits().1.to_vec());
        Ok(Self {
            input: ctrl.new_input(),
            ctrl,
            data,
            model,
            map: JointMap::new(joint_names(&robot)),
            arm_map: JointMap::new(learned_joint_names(&robot)),
            avg: TorqueAverager::new(n),
            parsed: Sample::zeros(n),
            prev: Sample::zeros(n),
            has_prev: false,
            t0_ns: None,
            next_tick_ns: 0,
            period_ns,
            first_q: vec![0.0; n],
            theta_nets: std::collections::VecDeque::with_capacity(THETA_NETS + 1),
            spare: (0..=THETA_NETS).map(|_| vec![0.0; nl]).collect(),
            net_q: vec![0.0; nl],
            network: NetworkState::Waiting,
            hold_posture: vec![0.0; nl],
            last_command: None,
            out: PeriodOutput {
                stamp_ns: 0,
                command: None,
                tau_ext_hat: vec![0.0; n],
                hold: None,
            },
            lo,
            hi,
            delta,
            acc: vec![0.0; n],
            tau_act: vec![0.0; n],
            samples: 0,
            rejected: 0,
            held: 0,
            guarded: 0,
            last_error: None,
            last_hold: None,
            cfg,
        })
    }

    /// The joints of the commands, in order (the model's).
    pub fn joints(&self) -> &[String] {
        self.map.expected()
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.cfg.robot
    }

    /// The output of the last period (a zero, commandless output before the first).
    pub fn output(&self) -> &PeriodOutput {
        &self.out
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerNodeConfig {
        &self.cfg
    }

    /// Whether a first sample was accepted (the period grid exists).
    pub fn started(&self) -> bool {
        self.t0_ns.is_some()
    }

    /// End of the current period, ns.
    pub fn next_tick_ns(&self) -> i64 {
        self.next_tick_ns
    }

    /// Period, ns.
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// Stamp of the newest accepted sample, ns.
    pub fn last_sample_ns(&self) -> Option<i64> {
        self.has_prev.then_some(self.prev.stamp_ns)
    }

    /// Samples added to the current period.
    pub fn pending(&self) -> u32 {
        self.avg.len()
    }

    fn reject(&mut self, topic: &str, e: &MessageError) {
        self.rejected += 1;
        let text = format!("{}: rejected a message on {topic}: {e}", self.cfg.node_name);
        eprintln!("[ERROR] {text}");
        self.last_error = Some(text);
    }

    /// Validates a `/joint_states` message and keeps it for [`ControllerCore::add`]; returns
    /// its stamp (ns). A rejected one is logged and counted.
    pub fn parse_joint_state(&mut self, msg: &JointState) -> Option<i64> {
        let r = self.map.sample_into(msg, &mut self.parsed).and_then(|()| {
            let stamp = self.parsed.stamp_ns;
            if self.has_prev && stamp <= self.prev.stamp_ns {
                Err(MessageError::Stamp {
                    stamp: stamp as f64 * 1e-9,
                    previous: self.prev.stamp_ns as f64 * 1e-9,
                })
            } else {
                Ok(stamp)
            }
        });
        match r {
            Ok(stamp) => Some(stamp),
            Err(MessageError::Stamp { .. }) => None, // a repeat (start-up handshake): ignored
            Err(e) => {
                let topic = self.cfg.topics.joint_states.clone();
                self.reject(&topic, &e);
                None
            }
        }
    }

    /// Whether the current period ends before `stamp_ns` and has samples: tick before adding.
    pub fn due_before(&self, stamp_ns: i64) -> bool {
        self.started() && stamp_ns > self.next_tick_ns && !self.avg.is_empty()
    }

    /// Whether the newest sample closes the current period.
    pub fn due(&self) -> bool {
        self.has_prev
            && self.started()
            && self.prev.stamp_ns >= self.next_tick_ns
            && !self.avg.is_empty()
    }

    /// Adds the sample [`ControllerCore::parse_joint_state`] accepted last (the caller ticks
    /// first when [`ControllerCore::due_before`]).
    pub fn add(&mut self) {
        self.samples += 1;
        let (s, p) = (&self.parsed, &self.prev);
        match self.t0_ns.filter(|_| self.has_prev) {
            None => {
                self.t0_ns = Some(s.stamp_ns);
                self.next_tick_ns = s.stamp_ns + self.period_ns;
                self.first_q.copy_from_slice(&s.q);
                // A fresh start: the posture is the fallback safe target.
                let _ = self.ctrl.reset(Some(&s.q));
            }
            Some(t0) => {
                let gap = s.stamp_ns - p.stamp_ns;
                if gap as f64 * 1e-9 > self.cfg.stale_timeout_s {
                    // Samples resume after a gap: restart the motion estimate and realign the
                    // period grid; nothing is averaged across the gap.
                    self.avg = TorqueAverager::new(self.acc.len());
                    let k = (s.stamp_ns - t0 + self.period_ns - 1) / self.period_ns;
                    self.next_tick_ns = t0 + k.max(1) * self.period_ns;
                    if self.next_tick_ns <= s.stamp_ns {
                        self.next_tick_ns += self.period_ns;
                    }
                } else {
                    let dt = gap as f64 / 1e9;
                    for j in 0..self.acc.len() {
                        self.acc[j] = (s.v[j] - p.v[j]) / dt;
                    }
                    let r = rnea(&self.model, &mut self.data, &p.q, &p.v, &self.acc, &[]);
                    for j in 0..self.tau_act.len() {
                        self.tau_act[j] = -r[j];
                    }
                    self.avg.add(&s.tau, &self.tau_act);
                }
            }
        }
        std::mem::swap(&mut self.parsed, &mut self.prev);
        self.has_prev = true;
    }

    /// Validates a `/theta_net` message (the learned joints, positions) and keeps it.
    pub fn on_theta_net(&mut self, msg: &JointState) -> bool {
        let needs = Needs {
            velocity: false,
            effort: false,
        };
        match self
            .arm_map
            .read(msg, needs, &mut self.net_q, &mut [], &mut [])
        {
            Ok(()) => {
                let stamp = msg.header.stamp.to_nanos();
                if self.theta_nets.back().is_none_or(|&(_, s)| stamp > s) {
                    let mut buf = self
                        .spare
                        .pop()
                        .unwrap_or_else(|| vec![0.0; self.net_q.len()]);
                    buf.copy_from_slice(&self.net_q);
                    self.theta_nets.push_back((buf, stamp));
                    while self.theta_nets.len() > THETA_NETS {
                        if let Some((b, _)) = self.theta_nets.pop_front() {
                            self.spare.push(b);
                        }
                    }
                }
                true
            }
            Err(e) => {
                let topic = self.cfg.topics.theta_net.clone();
                self.reject(&topic, &e);
                false
            }
        }
    }

    /// The stamp of the newest `/theta_net`, ns.
    pub fn theta_net_stamp(&self) -> Option<i64> {
        self.theta_nets.back().map(|&(_, s)| s)
    }

    /// The stamp of the newest `/theta_net` stamped before `end_ns` (then the front of
    /// `theta_nets`); older ones are dropped.
    fn theta_net_before(&mut self, end_ns: i64) -> Option<i64> {
        let k = self.theta_nets.iter().rposition(|&(_, s)| s < end_ns)?;
        for _ in 0..k {
            if let Some((b, _)) = self.theta_nets.pop_front() {
                self.spare.push(b);
            }
        }
        self.theta_nets.front().map(|&(_, s)| s)
    }

    /// The network step whose `/theta_net` the current period needs in lock-step (the latest
    /// step time before the period's end), ns; None before the network's first step.
    pub fn needed_theta_net_ns(&self) -> Option<i64> {
        let t0 = self.t0_ns?;
        let start = t0 + secs_to_ns(self.cfg.network_start_s);
        let period = secs_to_ns(self.cfg.network_period_s);
        let end = self.next_tick_ns;
        if end <= start {
            return None;
        }
        let k = (end - 1 - start) / period;
        Some(start + k * period)
    }

    /// Writes the learned joints' reference of the period ending at `now_ns` into the
    /// controller's input (`theta_hat`: the newest sample's angles, q order).
    fn arm_reference(&mut self, now_ns: i64) {
        let timeout = secs_to_ns(self.cfg.theta_net_timeout_s);
        let before = self.theta_net_before(now_ns);
        let robot = &self.cfg.robot;
        match before {
            None => {
                self.network = NetworkState::Waiting;
                robot.gather_learned(&self.first_q, &mut self.input.theta_net);
            }
            Some(s) if now_ns - s <= timeout => {
                self.network = NetworkState::Ok;
                if let Some((q, _)) = self.theta_nets.front() {
                    self.input.theta_net.copy_from_slice(q);
                }
            }
            Some(_) => {
                if self.network != NetworkState::Stale {
                    self.network = NetworkState::Stale;
                    robot.gather_learned(&self.prev.q, &mut self.hold_posture);
                    eprintln!(
                        "[WARN] {}: /theta_net older than {} s: holding the arm's posture",
                        self.cfg.node_name, self.cfg.theta_net_timeout_s
                    );
                }
                self.input.theta_net.copy_from_slice(&self.hold_posture);
            }
        }
    }

    /// Ticks the controller on the current period's samples; the period's end is its stamp.
    /// Call when [`ControllerCore::due`] or [`ControllerCore::due_before`].
    pub fn tick(&mut self) -> &PeriodOutput {
        let stamp = self.next_tick_ns;
        assert!(self.has_prev, "tick after a sample");
        self.input.theta_hat.copy_from_slice(&self.prev.q);
        self.avg
            .take_into(&mut self.input.tau_hat, &mut self.input.tau_act);
        self.arm_reference(stamp);
        let out = self.ctrl.tick(&self.input);
        let (lo, hi, q) = (&self.lo, &self.hi, &self.prev.q);
        set_vec(&mut self.out.command, &out.theta_star);
        self.out.tau_ext_hat.copy_from_slice(&out.tau_ext_hat);
        let cmd = self.out.command.as_mut().expect("set above");
        for (j, &delta) in self.delta.iter().enumerate() {
            // A check, not a second rounding: a target within the limits and within delta
            // (plus rounding) of the sensed angle passes unchanged.
            let ok = cmd[j].is_finite()
                && cmd[j] >= lo[j]
                && cmd[j] <= hi[j]
                && (cmd[j] - q[j]).abs() <= delta * (1.0 + 1e-12) + 1e-15;
            if !ok {
                let safe = safe_target(q[j], cmd[j], delta, lo[j], hi[j]);
                let safe = if safe.is_finite() {
                    safe
                } else {
                    self.last_command
                        .as_ref()
                        .map_or(q[j].clamp(lo[j], hi[j]), |c| c[j])
                };
                if safe.to_bits() != cmd[j].to_bits() {
                    self.guarded += 1;
                    cmd[j] = safe;
                }
            }
        }
        set_vec(&mut self.last_command, cmd);
        self.next_tick_ns += self.period_ns;
        self.last_hold = None;
        self.out.stamp_ns = stamp;
        self.out.hold = None;
        &self.out
    }

    /// Whether the clock has passed the current period's end by one more period with no sample
    /// closing it: the node must hold (or tick on a partial period).
    pub fn overdue(&self, now_ns: i64) -> bool {
        self.started() && now_ns >= self.next_tick_ns + self.period_ns
    }

    /// The output of an overdue period: a tick on the samples it has, else the last safe
    /// target (stale when the newest sample is older than `stale_timeout_s`).
    pub fn overdue_period(&mut self, now_ns: i64) -> &PeriodOutput {
        if !self.avg.is_empty() {
            return self.tick();
        }
        let stamp = self.next_tick_ns;
        self.next_tick_ns += self.period_ns;
        let age = if self.has_prev {
            now_ns - self.prev.stamp_ns
        } else {
            i64::MAX
        };
        let reason = if age as f64 * 1e-9 > self.cfg.stale_timeout_s {
            HoldReason::Stale
        } else {
            HoldReason::Missing
        };
        if reason == HoldReason::Stale && self.last_hold != Some(HoldReason::Stale) {
            eprintln!(
                "[ERROR] {}: {} stale ({:.3} s old): holding the last safe target",
                self.cfg.node_name,
                self.cfg.topics.joint_states,
                age as f64 * 1e-9
            );
        }
        self.held += 1;
        self.last_hold = Some(reason);
        match &self.last_command {
            Some(c) => set_vec(&mut self.out.command, c),
            None => self.out.command = None,
        }
        self.out.tau_ext_hat.fill(0.0);
        self.out.stamp_ns = stamp;
        self.out.hold = Some(reason);
        &self.out
    }

    /// The status after `out` (or before the first period).
    pub fn status(&self, out: Option<&PeriodOutput>) -> ControllerStatus {
        let o = self.ctrl.output();
        ControllerStatus {
            node: self.cfg.node_name.clone(),
            stamp: out.map(|p| p.stamp_ns as f64 * 1e-9),
            ticks: self.ctrl.output().tick + u64::from(self.samples > 1),
            held: self.held,
            hold: out.and_then(|p| p.hold),
            samples: self.samples,
            rejected: self.rejected,
            last_error: self.last_error.clone(),
            network: self.network,
            modes: o.mode.iter().map(|&m| m.name().to_string()).collect(),
            compliant: self
                .ctrl
                .learned()
                .iter()
                .filter(|&&j| o.mode[j] == JointMode::Compliant)
                .count(),
            guarded: self.guarded,
        }
    }
}

/// The controller node: [`ControllerCore`] behind its topics.
pub struct ControllerNode {
    core: ControllerCore,
    clock: RosClock,
    js: Sub<JointState>,
    net: Sub<JointState>,
    cmd: Pub<Float64MultiArray>,
    tau_ext: Pub<JointState>,
    status: Pub<StringMsg>,
    last_idle_status: Instant,
    node: RosNode,
}

impl ControllerNode {
    /// Creates the node and its topics.
    pub fn new(cfg: ControllerNodeConfig) -> Result<Self, Ros2Error> {
        let core = ControllerCore::new(cfg)?;
        let cfg = core.config().clone();
        let mut node = RosNode::new(&cfg.node_name, cfg.domain_id)?;
        let clock = RosClock::new(&mut node, cfg.use_sim_time)?;
        let t = &cfg.topics;
        let js = node.subscription(&t.joint_states, JOINT_STATE, Qos::Default(200))?;
        let net = node.subscription(&t.theta_net, JOINT_STATE, Qos::Default(10))?;
        // Deep writer histories: a reliable reader that acknowledges late (a loaded machine)
        // still gets every period's command and status.
        let cmd = node.publisher(&t.commands, FLOAT64_MULTI_ARRAY, Qos::Latched(200))?;
        let tau_ext = node.publisher(&t.tau_ext, JOINT_STATE, Qos::Default(200))?;
        let status = node.publisher(&t.status, STRING, Qos::Latched(200))?;
        Ok(Self {
            core,
            clock,
            js,
            net,
            cmd,
            tau_ext,
            status,
            last_idle_status: Instant::now() - std::time::Duration::from_secs(1),
            node,
        })
    }

    /// The core (for inspection).
    pub fn core(&self) -> &ControllerCore {
        &self.core
    }

    /// Publishes the core's last period output.
    fn publish(&mut self) -> Result<(), Ros2Error> {
        let out = self.core.output();
        if let Some(c) = &out.command {
            self.cmd
                .publish(Float64MultiArray::flat("joints", c.clone()))?;
        }
        self.tau_ext.publish(JointState {
            header: Header {
                stamp: Time::from_signed_nanos(out.stamp_ns),
                frame_id: String::new(),
            },
            name: self.core.joints().to_vec(),
            position: out.command.clone().unwrap_or_default(),
            velocity: Vec::new(),
            effort: out.tau_ext_hat.clone(),
        })?;
        let s = self.core.status(Some(out));
        self.publish_status(&s)
    }

    fn publish_status(&mut self, s: &ControllerStatus) -> Result<(), Ros2Error> {
        let data = serde_json::to_string(s).map_err(|e| Ros2Error::component("status", e))?;
        self.status.publish(StringMsg { data })
    }

    fn drain_theta_net(&mut self) -> Result<(), Ros2Error> {
        while let Some(m) = self.net.take()? {
            self.core.on_theta_net(&m);
        }
        Ok(())
    }

    fn tick_and_publish(&mut self) -> Result<(), Ros2Error> {
        if self.core.config().lockstep {
            if let Some(need) = self.core.needed_theta_net_ns() {
                let until = deadline(self.core.config().theta_net_wait_s);
                while self.core.theta_net_stamp().is_none_or(|s| s < need) {
                    self.drain_theta_net()?;
                    if self.core.theta_net_stamp().is_some_and(|s| s >= need) {
                        break;
                    }
                    if std::time::Instant::now() > until {
                        eprintln!(
                            "[WARN] {}: lock-step: no /theta_net for {:.3} s within {} s",
                            self.core.config().node_name,
                            need as f64 * 1e-9,
                            self.core.config().theta_net_wait_s
                        );
                        break;
                    }
                    idle();
                }
            }
        }
        self.core.tick();
        self.publish()
    }

    /// One pass over the subscriptions: theta_net, then samples (ticking as periods close),
    /// then the clock (holding overdue periods). Does not block except for the lock-step wait.
    pub fn spin_once(&mut self) -> Result<usize, Ros2Error> {
        self.node.check_qos();
        self.clock.update()?;
        self.drain_theta_net()?;
        let mut n = 0;
        while let Some(m) = self.js.take()? {
            n += 1;
            if let Some(stamp) = self.core.parse_joint_state(&m) {
                if self.core.due_before(stamp) {
                    self.tick_and_publish()?;
                }
                self.core.add();
                if self.core.due() {
                    self.tick_and_publish()?;
                }
            }
        }
        if let Some(now) = self.clock.now() {
            let now = now.to_nanos();
            if self.core.overdue(now) {
                self.core.overdue_period(now);
                self.publish()?;
            }
        }
        if self.last_idle_status.elapsed().as_secs_f64() > 0.2 {
            self.last_idle_status = Instant::now();
            let s = self.core.status(None);
            self.publish_status(&s)?;
        }
        Ok(n)
    }

    /// Runs until `stop` is set.
    pub fn run(&mut self, stop: &std::sync::atomic::AtomicBool) -> Result<(), Ros2Error> {
        while !stopped(stop) {
            if self.spin_once()? == 0 {
                idle();
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sample of the joints `names` at rest in `q`.
    fn msg_of(names: &[String], stamp_ns: i64, q: &[f64]) -> JointState {
        JointState {
            header: Header {
                stamp: Time::from_signed_nanos(stamp_ns),
                frame_id: String::new(),
            },
            name: names.to_vec(),
            position: q.to_vec(),
            velocity: vec![0.0; q.len()],
            effort: vec![0.0; q.len()],
        }
    }

    fn msg(stamp_ns: i64, q: &[f64]) -> JointState {
        msg_of(&joint_names(&Robot::default()), stamp_ns, q)
    }

    fn posture() -> Vec<f64> {
        let mut q = vec![0.0; Robot::default().n_joints()];
        q[1] = 1.2;
        q[3] = 0.8;
        q[7] = 1.2;
        q[9] = 0.8;
        q
    }

    /// Feeds samples 1 ms apart from `from` to `to` (inclusive), ticking as periods close.
    fn feed(c: &mut ControllerCore, from: i64, to: i64, q: &[f64]) -> Vec<PeriodOutput> {
        let mut outs = Vec::new();
        let names = c.joints().to_vec();
        for k in from..=to {
            if let Some(stamp) = c.parse_joint_state(&msg_of(&names, k * 1_000_000, q)) {
                if c.due_before(stamp) {
                    outs.push(c.tick().clone());
                }
                c.add();
                if c.due() {
                    outs.push(c.tick().clone());
                }
            }
        }
        outs
    }

    #[test]
    fn config_errors_name_the_nested_key() {
        let err = |f: &dyn Fn(&mut ControllerNodeConfig)| {
            let mut c = ControllerNodeConfig::default();
            f(&mut c);
            match c.validate() {
                Err(Ros2Error::ConfigValue(e)) => e,
                other => panic!("{other:?}"),
            }
        };
        let e = err(&|c| c.controller.delta[3] = 2.0);
        assert_eq!(
            e,
            ConfigError::new("controller.delta[3]", 2, "must be a finite value in (0, 1]")
        );
        let e = err(&|c| c.stale_timeout_s = 0.0);
        assert_eq!(
            Ros2Error::from(e).to_string(),
            "ros2 config: `stale_timeout_s` = 0: must be finite and > 0"
        );
        let e = err(&|c| c.network_start_s = -1.0);
        assert_eq!(
            e.to_string(),
            "`network_start_s` = -1: must be finite and >= 0"
        );
        let e = err(&|c| {
            c.plant_model = Some(PlantConfig {
                servo_damping: f64::NAN,
                ..torobo_model::RobotDescription::torobo().plant().clone()
            })
        });
        assert_eq!(
            e,
            ConfigError::new("plant_model.servo_damping", "NaN", "must be finite and > 0")
        );
        assert!(ControllerNodeConfig::default().validate().is_ok());
    }

    #[test]
    fn ticks_once_per_ten_samples_and_holds_when_stale() {
        let mut c = ControllerCore::new(ControllerNodeConfig::default()).unwrap();
        let q = posture();
        let outs = feed(&mut c, 0, 30, &q);
        assert_eq!(outs.len(), 3);
        assert_eq!(
            outs.iter().map(|o| o.stamp_ns).collect::<Vec<_>>(),
            [10_000_000, 20_000_000, 30_000_000]
        );
        let last = outs[2].command.clone().unwrap();
        assert!(!c.overdue(45_000_000));
        assert!(c.overdue(50_000_000));
        // 20 ms after the newest sample (timeout 50 ms): missing, not yet stale.
        let o = c.overdue_period(50_000_000).clone();
        assert_eq!(o.hold, Some(HoldReason::Missing));
        assert_eq!(o.command, Some(last.clone()));
        let o = c.overdue_period(100_000_000).clone();
        assert_eq!(o.hold, Some(HoldReason::Stale));
        assert_eq!(o.command, Some(last));
        assert_eq!(c.status(Some(&o)).held, 2);
    }

    #[test]
    fn a_nan_sample_is_rejected_and_ticks_nothing() {
        let mut c = ControllerCore::new(ControllerNodeConfig::default()).unwrap();
        let q = posture();
        assert_eq!(feed(&mut c, 0, 10, &q).len(), 1);
        let mut bad = q.clone();
        bad[4] = f64::NAN;
        assert!(feed(&mut c, 11, 20, &bad).is_empty());
        let s = c.status(None);
        assert_eq!(s.rejected, 10);
        assert!(s.last_error.unwrap().contains("NaN"));
        // The grid goes on with good samples: the period ending at 20 ms (whose samples were
        // all rejected) is ticked on the first good one, then the one ending at 30 ms.
        let outs = feed(&mut c, 21, 30, &q);
        assert_eq!(
            outs.iter().map(|o| o.stamp_ns).collect::<Vec<_>>(),
            [20_000_000, 30_000_000]
        );
    }

    #[test]
    fn targets_stay_inside_limits_and_the_saturation_bound() {
        let mut c = ControllerCore::new(ControllerNodeConfig::default()).unwrap();
        let q = posture();
        feed(&mut c, 0, 600, &q);
        // A theta_net far outside the limits: the targets stay inside and within delta.
        let arm = learned_joint_names(c.robot());
        let far = msg_of(&arm, 600_000_000, &vec![5.0; arm.len()]);
        assert!(c.on_theta_net(&far));
        let outs = feed(&mut c, 601, 900, &q);
        let (lo, hi) = (c.ctrl.limits().0.to_vec(), c.ctrl.limits().1.to_vec());
        let learned = c.robot().learned_indices();
        for o in &outs {
            let cmd = o.command.as_ref().unwrap();
            for j in 0..q.len() {
                assert!(cmd[j] >= lo[j] && cmd[j] <= hi[j]);
                let delta = match learned.iter().position(|&l| l == j) {
                    Some(k) => c.ctrl.config().delta[k],
                    None => c.cfg.controller.held_delta,
                };
                assert!((cmd[j] - q[j]).abs() <= delta + 1e-12, "joint {j}");
            }
        }
        assert_eq!(c.status(None).guarded, 0);
    }

    #[test]
    fn lockstep_needs_the_theta_net_of_the_last_step() {
        let mut c = ControllerCore::new(ControllerNodeConfig::default()).unwrap();
        let q = posture();
        feed(&mut c, 0, 499, &q);
        // The period ending at 0.5 s needs nothing; the one ending at 0.51 s the step at 0.5 s.
        assert_eq!(c.next_tick_ns(), 500_000_000);
        assert_eq!(c.needed_theta_net_ns(), None);
        feed(&mut c, 500, 500, &q);
        assert_eq!(c.needed_theta_net_ns(), Some(500_000_000));
        feed(&mut c, 501, 750, &q);
        assert_eq!(c.next_tick_ns(), 760_000_000);
        assert_eq!(c.needed_theta_net_ns(), Some(750_000_000));
    }

    /// A 7-joint robot: the Franka Panda with its fingers locked, learning joints 2..7 (not a
    /// prefix of q) and holding joint 1.
    fn panda() -> Robot {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../torobo-model/robots/panda/panda.urdf"
        );
        let urdf = std::fs::read_to_string(path).unwrap();
        let opts = torobo_model::UrdfOptions::default().lock("panda_finger_joint1", 0.0);
        let model = Model::from_urdf_str_with(&urdf, None, "panda.urdf", &opts).unwrap();
        let learned: Vec<String> = (2..=7).map(|i| format!("\"panda_joint{i}\"")).collect();
        let text = format!(
            "name = \"panda\"\nurdf = \"panda.urdf\"\nlearned = [{}]\n\
             hands = [\"panda_hand\"]\n[plant]\nviscous = 0.1\ncoulomb = 0.05\n\
             torque_noise_std = 0.01\n[controller]\nheld_reference = 0.0\n",
            learned.join(", ")
        );
        torobo_model::RobotDescription::with_model(&text, model, "panda.toml")
            .unwrap()
            .into()
    }

    #[test]
    fn the_core_runs_a_seven_joint_robot_with_held_joint_first() {
        let robot = panda();
        assert_eq!((robot.n_joints(), robot.n_learned()), (7, 6));
        assert_eq!(robot.held(), [0]);
        let cfg = ControllerNodeConfig {
            plant_model: Some(robot.plant().clone()),
            ..ControllerNodeConfig::for_robot(robot.clone()).unwrap()
        };
        let mut c = ControllerCore::new(cfg).unwrap();
        assert_eq!(c.joints(), joint_names(&robot));
        let q = vec![0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8];
        let outs = feed(&mut c, 0, 600, &q);
        assert_eq!(outs.len(), 60);
        assert!(outs
            .iter()
            .all(|o| o.command.as_ref().unwrap().len() == 7 && o.tau_ext_hat.len() == 7));
        // A Torobo sample is not this robot's: rejected, nothing ticks.
        let before = c.status(None).rejected;
        assert_eq!(c.parse_joint_state(&msg(601_000_000, &posture())), None);
        assert_eq!(c.status(None).rejected, before + 1);
        // The network asks joint 4 (learned #2) for +0.1 rad: its target follows within the
        // saturation bound, the held joint 1 stays at its reference.
        let arm = learned_joint_names(&robot);
        assert_eq!(arm[2], "panda_joint4");
        let mut net = vec![0.0; 6];
        robot.gather_learned(&q, &mut net);
        net[2] += 0.1;
        assert!(c.on_theta_net(&msg_of(&arm, 600_000_000, &net)));
        let outs = feed(&mut c, 601, 700, &q);
        let (lo, hi) = (c.ctrl.limits().0.to_vec(), c.ctrl.limits().1.to_vec());
        for o in &outs {
            let cmd = o.command.as_ref().unwrap();
            for j in 0..7 {
                assert!(cmd[j] >= lo[j] && cmd[j] <= hi[j], "joint {j}");
            }
            assert!(cmd[3] > q[3], "joint 4 moves toward theta_net: {}", cmd[3]);
            assert!(cmd[3] - q[3] <= c.ctrl.config().delta[2] + 1e-12);
            assert!(cmd[0].abs() <= c.ctrl.config().held_delta + 1e-12);
            assert!((cmd[2] - q[2]).abs() < 1e-9, "joint 3 keeps its posture");
        }
        let s = c.status(Some(&outs[outs.len() - 1]));
        assert_eq!(s.modes.len(), 7);
        assert_eq!(s.network, NetworkState::Ok);
        assert_eq!(s.guarded, 0);
    }
}
