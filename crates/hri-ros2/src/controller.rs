//! `hri_controller`: the hybrid controller of motor compliance as a ROS node.
//!
//! Subscribes `/joint_states` (positions, velocities, efforts of the 16 joints) and
//! `/theta_net` (the network's 12 arm targets), runs [`hybrid_ctrl::Controller`] at its
//! `tick_rate_hz` (100 Hz) and publishes the targets as `std_msgs/msg/Float64MultiArray` on
//! `/position_controller/commands` (16 values in the order of [`ControllerCore::joints`], the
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
use hybrid_ctrl::laws::safe_target;
use hybrid_ctrl::{Controller, ControllerConfig, CtrlError, JointMode, TickInput, TorqueAverager};
use serde::{Deserialize, Serialize};
use torobo_model::joints::{N_JOINTS, N_LEARNED};
use torobo_model::{rnea, Data, Model, Plant, PlantConfig, PlantError};

use crate::joints::{arm_joint_names, torobo_joint_names, JointMap, MessageError, Needs, Sample};
use crate::msg::{Float64MultiArray, Header, JointState, StringMsg, Time};
use crate::transport::{
    deadline, idle, reliable_qos, stopped, Keep, Pub, RosClock, RosNode, Sub, FLOAT64_MULTI_ARRAY,
    JOINT_STATE, STRING,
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
    /// The hybrid controller (`M_inter`, the study's defaults).
    pub controller: ControllerConfig,
    /// The robot model whose inverse dynamics give `tau_act`: `None` the nominal Torobo;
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
            controller: hri_sim::sim::control_loop::torobo_controller(),
            plant_model: None,
            stale_timeout_s: 0.05,
            theta_net_timeout_s: 1.0,
            network_period_s: 0.25,
            network_start_s: 0.5,
            lockstep: false,
            theta_net_wait_s: 10.0,
            topics: ControllerTopics::default(),
            node_name: "hri_controller".into(),
        }
    }
}

impl ControllerNodeConfig {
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
            p.validate(N_JOINTS).map_err(|e| match e {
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

fn mode_name(m: JointMode) -> &'static str {
    match m {
        JointMode::Calibrating => "calibrating",
        JointMode::Active => "active",
        JointMode::Compliant => "compliant",
        JointMode::Hold => "hold",
        JointMode::Held => "held",
        JointMode::Fault => "fault",
    }
}

/// One period's result.
#[derive(Clone, Debug, PartialEq)]
pub struct PeriodOutput {
    /// End of the period, ns of the ROS clock.
    pub stamp_ns: i64,
    /// The published targets (16, model order).
    pub command: Option<[f64; N_JOINTS]>,
    /// `tau_ext_hat` of the tick (zero when held).
    pub tau_ext_hat: [f64; N_JOINTS],
    /// `None` computed; else why held.
    pub hold: Option<HoldReason>,
}

/// The controller without the middleware: samples and theta_net in, one output per period.
/// Deterministic: the same sequence of calls gives the same outputs.
pub struct ControllerCore {
    cfg: ControllerNodeConfig,
    ctrl: Controller,
    model: Model,
    data: Data,
    map: JointMap,
    arm_map: JointMap,
    input: TickInput,
    avg: TorqueAverager,
    prev: Option<Sample>,
    t0_ns: Option<i64>,
    next_tick_ns: i64,
    period_ns: i64,
    first_q: [f64; N_JOINTS],
    /// The newest `/theta_net` values by stamp (at most a few): a period ending at `T` uses the
    /// newest stamped before `T`, so one that arrives early (computed from the sample at `T`)
    /// waits for the next period, as in the in-process loop.
    theta_nets: std::collections::VecDeque<([f64; N_LEARNED], i64)>,
    network: NetworkState,
    hold_posture: [f64; N_LEARNED],
    last_command: Option<[f64; N_JOINTS]>,
    acc: [f64; N_JOINTS],
    tau_act: [f64; N_JOINTS],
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

impl ControllerCore {
    /// A controller for the bundled Torobo; validates `cfg`.
    pub fn new(cfg: ControllerNodeConfig) -> Result<Self, Ros2Error> {
        cfg.validate()?;
        let nominal = Model::torobo();
        let lo: [f64; N_JOINTS] = std::array::from_fn(|j| nominal.q_min()[j]);
        let hi: [f64; N_JOINTS] = std::array::from_fn(|j| nominal.q_max()[j]);
        let model = match &cfg.plant_model {
            None => nominal,
            Some(p) => Plant::new(nominal, p.clone())
                .map_err(|e| Ros2Error::component("plant model", e))?
                .controller_model()
                .clone(),
        };
        let learned: Vec<usize> = (0..N_LEARNED).collect();
        let ctrl = Controller::new(cfg.controller.clone(), &lo, &hi, &learned)
            .map_err(|e| Ros2Error::component("controller", e))?;
        let period_ns = secs_to_ns(1.0 / cfg.controller.tick_rate_hz);
        let data = Data::new(&model);
        Ok(Self {
            ctrl,
            data,
            model,
            map: JointMap::new(torobo_joint_names()),
            arm_map: JointMap::new(arm_joint_names()),
            input: TickInput::new(N_LEARNED, N_JOINTS),
            avg: TorqueAverager::new(N_JOINTS),
            prev: None,
            t0_ns: None,
            next_tick_ns: 0,
            period_ns,
            first_q: [0.0; N_JOINTS],
            theta_nets: std::collections::VecDeque::new(),
            network: NetworkState::Waiting,
            hold_posture: [0.0; N_LEARNED],
            last_command: None,
            acc: [0.0; N_JOINTS],
            tau_act: [0.0; N_JOINTS],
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
        self.prev.map(|p| p.stamp_ns)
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

    /// Validates a `/joint_states` message; a rejected one is logged and counted.
    pub fn parse_joint_state(&mut self, msg: &JointState) -> Option<Sample> {
        let r = self.map.sample(msg).and_then(|s| match self.prev {
            Some(p) if s.stamp_ns <= p.stamp_ns => Err(MessageError::Stamp {
                stamp: s.stamp_ns as f64 * 1e-9,
                previous: p.stamp_ns as f64 * 1e-9,
            }),
            _ => Ok(s),
        });
        match r {
            Ok(s) => Some(s),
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
        matches!(self.prev, Some(p) if self.started() && p.stamp_ns >= self.next_tick_ns)
            && !self.avg.is_empty()
    }

    /// Adds an accepted sample (the caller ticks first when [`ControllerCore::due_before`]).
    pub fn add(&mut self, s: Sample) {
        self.samples += 1;
        match (self.t0_ns, self.prev) {
            (None, _) | (_, None) => {
                self.t0_ns = Some(s.stamp_ns);
                self.next_tick_ns = s.stamp_ns + self.period_ns;
                self.first_q = s.q;
                // A fresh start: the posture is the fallback safe target.
                let _ = self.ctrl.reset(Some(&s.q));
                self.prev = Some(s);
                return;
            }
            (Some(t0), Some(p)) => {
                let gap = s.stamp_ns - p.stamp_ns;
                if gap as f64 * 1e-9 > self.cfg.stale_timeout_s {
                    // Samples resume after a gap: restart the motion estimate and realign the
                    // period grid; nothing is averaged across the gap.
                    self.avg = TorqueAverager::new(N_JOINTS);
                    let k = (s.stamp_ns - t0 + self.period_ns - 1) / self.period_ns;
                    self.next_tick_ns = t0 + k.max(1) * self.period_ns;
                    if self.next_tick_ns <= s.stamp_ns {
                        self.next_tick_ns += self.period_ns;
                    }
                    self.prev = Some(s);
                    return;
                }
                let dt = gap as f64 / 1e9;
                for j in 0..N_JOINTS {
                    self.acc[j] = (s.v[j] - p.v[j]) / dt;
                }
                let r = rnea(&self.model, &mut self.data, &p.q, &p.v, &self.acc, &[]);
                for j in 0..N_JOINTS {
                    self.tau_act[j] = -r[j];
                }
                self.avg.add(&s.tau, &self.tau_act);
            }
        }
        self.prev = Some(s);
    }

    /// Validates a `/theta_net` message (the 12 arm joints, positions) and keeps it.
    pub fn on_theta_net(&mut self, msg: &JointState) -> bool {
        let mut q = [0.0; N_LEARNED];
        let (mut v, mut t) = ([0.0; N_LEARNED], [0.0; N_LEARNED]);
        let needs = Needs {
            velocity: false,
            effort: false,
        };
        match self.arm_map.read(msg, needs, &mut q, &mut v, &mut t) {
            Ok(()) => {
                let stamp = msg.header.stamp.to_nanos();
                if self.theta_nets.back().is_none_or(|&(_, s)| stamp > s) {
                    self.theta_nets.push_back((q, stamp));
                    while self.theta_nets.len() > 8 {
                        self.theta_nets.pop_front();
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

    /// The newest `/theta_net` stamped before `end_ns`; older ones are dropped.
    fn theta_net_before(&mut self, end_ns: i64) -> Option<([f64; N_LEARNED], i64)> {
        let k = self.theta_nets.iter().rposition(|&(_, s)| s < end_ns)?;
        self.theta_nets.drain(..k);
        self.theta_nets.front().copied()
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

    fn arm_reference(&mut self, now_ns: i64, theta_hat: &[f64; N_JOINTS]) -> [f64; N_LEARNED] {
        let timeout = secs_to_ns(self.cfg.theta_net_timeout_s);
        match self.theta_net_before(now_ns) {
            None => {
                self.network = NetworkState::Waiting;
                std::array::from_fn(|j| self.first_q[j])
            }
            Some((q, s)) if now_ns - s <= timeout => {
                self.network = NetworkState::Ok;
                q
            }
            Some(_) => {
                if self.network != NetworkState::Stale {
                    self.network = NetworkState::Stale;
                    self.hold_posture = std::array::from_fn(|j| theta_hat[j]);
                    eprintln!(
                        "[WARN] {}: /theta_net older than {} s: holding the arm's posture",
                        self.cfg.node_name, self.cfg.theta_net_timeout_s
                    );
                }
                self.hold_posture
            }
        }
    }

    /// Ticks the controller on the current period's samples; the period's end is its stamp.
    /// Call when [`ControllerCore::due`] or [`ControllerCore::due_before`].
    pub fn tick(&mut self) -> PeriodOutput {
        let stamp = self.next_tick_ns;
        let p = self.prev.expect("tick after a sample");
        self.input.theta_hat.copy_from_slice(&p.q);
        self.avg
            .take_into(&mut self.input.tau_hat, &mut self.input.tau_act);
        let reference = self.arm_reference(stamp, &p.q);
        self.input.theta_net.copy_from_slice(&reference);
        let lo: [f64; N_JOINTS] = std::array::from_fn(|j| self.ctrl.limits().0[j]);
        let hi: [f64; N_JOINTS] = std::array::from_fn(|j| self.ctrl.limits().1[j]);
        let out = self.ctrl.tick(&self.input);
        let mut cmd: [f64; N_JOINTS] = std::array::from_fn(|j| out.theta_star[j]);
        let tau_ext_hat: [f64; N_JOINTS] = std::array::from_fn(|j| out.tau_ext_hat[j]);
        for j in 0..N_JOINTS {
            let delta = if j < N_LEARNED {
                self.ctrl.config().delta[j]
            } else {
                self.cfg.controller.held_delta
            };
            // A check, not a second rounding: a target within the limits and within delta
            // (plus rounding) of the sensed angle passes unchanged.
            let ok = cmd[j].is_finite()
                && cmd[j] >= lo[j]
                && cmd[j] <= hi[j]
                && (cmd[j] - p.q[j]).abs() <= delta * (1.0 + 1e-12) + 1e-15;
            if !ok {
                let safe = safe_target(p.q[j], cmd[j], delta, lo[j], hi[j]);
                let safe = if safe.is_finite() {
                    safe
                } else {
                    self.last_command
                        .map_or(p.q[j].clamp(lo[j], hi[j]), |c| c[j])
                };
                if safe.to_bits() != cmd[j].to_bits() {
                    self.guarded += 1;
                    cmd[j] = safe;
                }
            }
        }
        self.last_command = Some(cmd);
        self.next_tick_ns += self.period_ns;
        self.last_hold = None;
        PeriodOutput {
            stamp_ns: stamp,
            command: Some(cmd),
            tau_ext_hat,
            hold: None,
        }
    }

    /// Whether the clock has passed the current period's end by one more period with no sample
    /// closing it: the node must hold (or tick on a partial period).
    pub fn overdue(&self, now_ns: i64) -> bool {
        self.started() && now_ns >= self.next_tick_ns + self.period_ns
    }

    /// The output of an overdue period: a tick on the samples it has, else the last safe
    /// target (stale when the newest sample is older than `stale_timeout_s`).
    pub fn overdue_period(&mut self, now_ns: i64) -> PeriodOutput {
        if !self.avg.is_empty() {
            return self.tick();
        }
        let stamp = self.next_tick_ns;
        self.next_tick_ns += self.period_ns;
        let age = self.prev.map_or(i64::MAX, |p| now_ns - p.stamp_ns);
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
        PeriodOutput {
            stamp_ns: stamp,
            command: self.last_command,
            tau_ext_hat: [0.0; N_JOINTS],
            hold: Some(reason),
        }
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
            modes: o.mode.iter().map(|&m| mode_name(m).to_string()).collect(),
            compliant: o.mode[..N_LEARNED]
                .iter()
                .filter(|&&m| m == JointMode::Compliant)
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
    _node: RosNode,
}

impl ControllerNode {
    /// Creates the node and its topics.
    pub fn new(cfg: ControllerNodeConfig) -> Result<Self, Ros2Error> {
        let core = ControllerCore::new(cfg)?;
        let cfg = core.config().clone();
        let mut node = RosNode::new(&cfg.node_name, cfg.domain_id)?;
        let clock = RosClock::new(&mut node, cfg.use_sim_time)?;
        let t = &cfg.topics;
        let js = node.subscription(
            &t.joint_states,
            JOINT_STATE,
            reliable_qos(200, Keep::Volatile),
        )?;
        let net = node.subscription(
            &t.theta_net,
            JOINT_STATE,
            reliable_qos(10, Keep::TransientLocal),
        )?;
        // Deep writer histories: a reliable reader that acknowledges late (a loaded machine)
        // still gets every period's command and status.
        let cmd = node.publisher(
            &t.commands,
            FLOAT64_MULTI_ARRAY,
            reliable_qos(200, Keep::TransientLocal),
        )?;
        let tau_ext = node.publisher(&t.tau_ext, JOINT_STATE, reliable_qos(200, Keep::Volatile))?;
        let status = node.publisher(&t.status, STRING, reliable_qos(200, Keep::TransientLocal))?;
        Ok(Self {
            core,
            clock,
            js,
            net,
            cmd,
            tau_ext,
            status,
            last_idle_status: Instant::now() - std::time::Duration::from_secs(1),
            _node: node,
        })
    }

    /// The core (for inspection).
    pub fn core(&self) -> &ControllerCore {
        &self.core
    }

    fn publish(&mut self, out: &PeriodOutput) -> Result<(), Ros2Error> {
        if let Some(c) = out.command {
            self.cmd
                .publish(Float64MultiArray::flat("joints", c.to_vec()))?;
        }
        self.tau_ext.publish(JointState {
            header: Header {
                stamp: Time::from_nanos(out.stamp_ns),
                frame_id: String::new(),
            },
            name: self.core.joints().to_vec(),
            position: out.command.map_or(Vec::new(), |c| c.to_vec()),
            velocity: Vec::new(),
            effort: out.tau_ext_hat.to_vec(),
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
        let out = self.core.tick();
        self.publish(&out)
    }

    /// One pass over the subscriptions: theta_net, then samples (ticking as periods close),
    /// then the clock (holding overdue periods). Does not block except for the lock-step wait.
    pub fn spin_once(&mut self) -> Result<usize, Ros2Error> {
        self.clock.update()?;
        self.drain_theta_net()?;
        let mut n = 0;
        while let Some(m) = self.js.take()? {
            n += 1;
            if let Some(s) = self.core.parse_joint_state(&m) {
                if self.core.due_before(s.stamp_ns) {
                    self.tick_and_publish()?;
                }
                self.core.add(s);
                if self.core.due() {
                    self.tick_and_publish()?;
                }
            }
        }
        if let Some(now) = self.clock.now() {
            let now = now.to_nanos();
            if self.core.overdue(now) {
                let out = self.core.overdue_period(now);
                self.publish(&out)?;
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

    fn msg(stamp_ns: i64, q: &[f64]) -> JointState {
        JointState {
            header: Header {
                stamp: Time::from_nanos(stamp_ns),
                frame_id: String::new(),
            },
            name: torobo_joint_names(),
            position: q.to_vec(),
            velocity: vec![0.0; N_JOINTS],
            effort: vec![0.0; N_JOINTS],
        }
    }

    fn posture() -> Vec<f64> {
        let mut q = vec![0.0; N_JOINTS];
        q[1] = 1.2;
        q[3] = 0.8;
        q[7] = 1.2;
        q[9] = 0.8;
        q
    }

    /// Feeds samples 1 ms apart from `from` to `to` (inclusive), ticking as periods close.
    fn feed(c: &mut ControllerCore, from: i64, to: i64, q: &[f64]) -> Vec<PeriodOutput> {
        let mut outs = Vec::new();
        for k in from..=to {
            if let Some(s) = c.parse_joint_state(&msg(k * 1_000_000, q)) {
                if c.due_before(s.stamp_ns) {
                    outs.push(c.tick());
                }
                c.add(s);
                if c.due() {
                    outs.push(c.tick());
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
        let last = outs[2].command.unwrap();
        assert!(!c.overdue(45_000_000));
        assert!(c.overdue(50_000_000));
        // 20 ms after the newest sample (timeout 50 ms): missing, not yet stale.
        let o = c.overdue_period(50_000_000);
        assert_eq!(o.hold, Some(HoldReason::Missing));
        assert_eq!(o.command, Some(last));
        let o = c.overdue_period(100_000_000);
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
        let mut far = msg(600_000_000, &[5.0; N_LEARNED]);
        far.name.truncate(N_LEARNED);
        assert!(c.on_theta_net(&far));
        let outs = feed(&mut c, 601, 900, &q);
        let (lo, hi) = (c.ctrl.limits().0.to_vec(), c.ctrl.limits().1.to_vec());
        for o in &outs {
            let cmd = o.command.unwrap();
            for j in 0..N_JOINTS {
                assert!(cmd[j] >= lo[j] && cmd[j] <= hi[j]);
                let delta = if j < N_LEARNED {
                    c.ctrl.config().delta[j]
                } else {
                    c.cfg.controller.held_delta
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
}
