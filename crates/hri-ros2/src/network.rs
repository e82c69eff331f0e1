//! `hri_network`: the PV-RNN's error regression as a ROS node.
//!
//! Subscribes `/joint_states`; every `period_s` (0.25 s: 4 Hz) of the ROS clock, starting
//! `start_s` after the first sample, feeds the sensed posture of the learned joints (the
//! configuration's [`Robot`]'s, in the network's order) to
//! [`mtrnn_cells::regress::Regressor::step`] and publishes the next intended posture
//! `theta_net` on `/theta_net` (`sensor_msgs/msg/JointState`, positions of the learned joints,
//! stamped with the step's time) and the latent state as JSON ([`LatentState`]) on
//! `/hri_network/latent` (`std_msgs/msg/String`).
//!
//! A step uses the first sample stamped at or after the step time: under simulated time with
//! `/joint_states` at 1 kHz that is the sample at exactly the step time, which the in-process
//! trial reads too.

use hri_sim::paper::NETWORK_HZ;
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::{Regressor, RegressorConfig, StepOutput};
use serde::{Deserialize, Serialize};

use crate::config::Robot;
use crate::joints::{learned_joint_names, JointMap, Needs};
use crate::msg::{Header, JointState, StringMsg, Time};
use crate::transport::{idle, stopped, Pub, Qos, RosClock, RosNode, Sub, JOINT_STATE, STRING};
use crate::Ros2Error;

/// Topics of the network node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkTopics {
    /// Measured joint states (subscribed).
    pub joint_states: String,
    /// The network's targets (published).
    pub theta_net: String,
    /// The latent state, JSON (published).
    pub latent: String,
    /// JSON status (published; also the lock-step readiness signal).
    pub status: String,
}

impl Default for NetworkTopics {
    fn default() -> Self {
        Self {
            joint_states: "/joint_states".into(),
            theta_net: "/theta_net".into(),
            latent: "/hri_network/latent".into(),
            status: "/hri_network/status".into(),
        }
    }
}

/// Parameters of `hri_network`; every field has a documented default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkNodeConfig {
    /// DDS domain id, 0.
    pub domain_id: u16,
    /// Follow `/clock`; false.
    pub use_sim_time: bool,
    /// The robot (not a TOML key: [`Robot`]); the bundled Torobo.
    #[serde(skip)]
    pub robot: Robot,
    /// Error regression: window, iterations, `w`, the intention (a sequence index of the
    /// model), the seed.
    pub regressor: RegressorConfig,
    /// Network period, s (0.25).
    pub period_s: f64,
    /// First step after the first sample, s (0.5: the controller's start-up calibration).
    pub start_s: f64,
    /// Topic names.
    pub topics: NetworkTopics,
    /// Node name.
    pub node_name: String,
}

impl Default for NetworkNodeConfig {
    fn default() -> Self {
        Self {
            domain_id: 0,
            use_sim_time: false,
            robot: Robot::default(),
            regressor: RegressorConfig::default(),
            period_s: 1.0 / NETWORK_HZ,
            start_s: 0.5,
            topics: NetworkTopics::default(),
            node_name: "hri_network".into(),
        }
    }
}

/// The latent state published with every step (JSON on `/hri_network/latent`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatentState {
    /// Network step (1 for the first).
    pub step: u64,
    /// ROS time of the step, s.
    pub stamp: f64,
    /// Stamp of the step, ns (exact).
    pub stamp_ns: i64,
    /// The sensed posture of the learned joints the step regressed on, rad.
    pub theta_hat: Vec<f64>,
    /// The next intended posture of the learned joints, rad.
    pub theta_net: Vec<f64>,
    /// Whether the window was regressed (the FIFO was full).
    pub regressed: bool,
    /// Loss of the best iteration (null when not regressed).
    pub loss: Option<f64>,
    /// Its reconstruction term.
    pub recon: Option<f64>,
    /// Unweighted KL per layer (null when not regressed).
    pub kl: Vec<Option<f64>>,
    /// `d` per layer at the window end (the state theta_net was generated from).
    pub d_window_end: Vec<Vec<f64>>,
    /// `d` per layer after the generation step.
    pub d_generated: Vec<Vec<f64>>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// One step's result.
#[derive(Clone, Debug, PartialEq)]
pub struct NetworkStep {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// theta_net of the learned joints, rad.
    pub theta_net: Vec<f64>,
    /// The latent state.
    pub latent: LatentState,
}

/// The network without the middleware: samples in, one step per network period.
pub struct NetworkCore {
    cfg: NetworkNodeConfig,
    reg: Regressor,
    map: JointMap,
    /// The sensed posture of the learned joints (a buffer).
    q: Vec<f64>,
    next_ns: Option<i64>,
    rejected: u64,
    samples: u64,
}

impl NetworkCore {
    /// A regressor on `model`; validates the configuration.
    pub fn new(model: &Model, cfg: NetworkNodeConfig) -> Result<Self, Ros2Error> {
        for (key, v, min) in [
            ("period_s", cfg.period_s, 1e-3),
            ("start_s", cfg.start_s, 0.0),
        ] {
            if !(v.is_finite() && v >= min) {
                return Err(Ros2Error::config(
                    key,
                    format!("{v} must be finite and >= {min}"),
                ));
            }
        }
        let nl = cfg.robot.n_learned();
        if model.net.layout().n_out == 0 || model.net.code().n_joints() != nl {
            return Err(Ros2Error::config(
                "model",
                format!(
                    "the model codes {} joints; the robot '{}' learns {nl}",
                    model.net.code().n_joints(),
                    cfg.robot.name()
                ),
            ));
        }
        let reg = Regressor::new(&model.net, &model.a, cfg.regressor.clone())
            .map_err(|e| Ros2Error::component("regressor", e))?;
        Ok(Self {
            map: JointMap::subset(learned_joint_names(&cfg.robot)),
            q: vec![0.0; nl],
            cfg,
            reg,
            next_ns: None,
            rejected: 0,
            samples: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NetworkNodeConfig {
        &self.cfg
    }

    /// Messages rejected so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Samples accepted so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Takes one `/joint_states` message; returns a step when it is the first at or after the
    /// next step time.
    pub fn on_joint_state(&mut self, msg: &JointState) -> Result<Option<NetworkStep>, Ros2Error> {
        let needs = Needs {
            velocity: false,
            effort: false,
        };
        if let Err(e) = self.map.read(msg, needs, &mut self.q, &mut [], &mut []) {
            self.rejected += 1;
            eprintln!(
                "[ERROR] {}: rejected a message on {}: {e}",
                self.cfg.node_name, self.cfg.topics.joint_states
            );
            return Ok(None);
        }
        self.samples += 1;
        let stamp = msg.header.stamp.to_nanos();
        let next = *self
            .next_ns
            .get_or_insert(stamp + (self.cfg.start_s * 1e9).round() as i64);
        if stamp < next {
            return Ok(None);
        }
        self.next_ns = Some(next + (self.cfg.period_s * 1e9).round() as i64);
        let out: &StepOutput = self
            .reg
            .step(&self.q)
            .map_err(|e| Ros2Error::component("regressor", e))?;
        let theta_net = out.theta_net.clone();
        let latent = LatentState {
            step: out.step,
            stamp: stamp as f64 * 1e-9,
            stamp_ns: stamp,
            theta_hat: self.q.clone(),
            theta_net: out.theta_net.clone(),
            regressed: out.regressed,
            loss: finite(out.loss),
            recon: finite(out.recon),
            kl: out.kl.iter().map(|&k| finite(k)).collect(),
            d_window_end: out.d_window_end.clone(),
            d_generated: out.d_generated.clone(),
        };
        Ok(Some(NetworkStep {
            stamp_ns: stamp,
            theta_net,
            latent,
        }))
    }
}

/// The network node: [`NetworkCore`] behind its topics.
pub struct NetworkNode {
    core: NetworkCore,
    clock: RosClock,
    js: Sub<JointState>,
    theta: Pub<JointState>,
    latent: Pub<StringMsg>,
    status: Pub<StringMsg>,
    names: Vec<String>,
    last_status: std::time::Instant,
    node: RosNode,
}

impl NetworkNode {
    /// Creates the node and its topics.
    pub fn new(model: &Model, cfg: NetworkNodeConfig) -> Result<Self, Ros2Error> {
        let core = NetworkCore::new(model, cfg)?;
        let cfg = core.config().clone();
        let mut node = RosNode::new(&cfg.node_name, cfg.domain_id)?;
        let clock = RosClock::new(&mut node, cfg.use_sim_time)?;
        let t = &cfg.topics;
        let js = node.subscription(&t.joint_states, JOINT_STATE, Qos::Default(200))?;
        let theta = node.publisher(&t.theta_net, JOINT_STATE, Qos::Latched(10))?;
        let latent = node.publisher(&t.latent, STRING, Qos::Latched(10))?;
        let status = node.publisher(&t.status, STRING, Qos::Latched(10))?;
        Ok(Self {
            core,
            clock,
            js,
            theta,
            latent,
            status,
            names: learned_joint_names(&cfg.robot),
            last_status: std::time::Instant::now() - std::time::Duration::from_secs(1),
            node,
        })
    }

    /// One pass over `/joint_states`; publishes the steps that fall due.
    pub fn spin_once(&mut self) -> Result<usize, Ros2Error> {
        self.node.check_qos();
        self.clock.update()?;
        let mut n = 0;
        while let Some(m) = self.js.take()? {
            n += 1;
            if let Some(step) = self.core.on_joint_state(&m)? {
                self.theta.publish(JointState {
                    header: Header {
                        stamp: Time::from_signed_nanos(step.stamp_ns),
                        frame_id: String::new(),
                    },
                    name: self.names.clone(),
                    position: step.theta_net,
                    velocity: Vec::new(),
                    effort: Vec::new(),
                })?;
                let data = serde_json::to_string(&step.latent)
                    .map_err(|e| Ros2Error::component("latent", e))?;
                self.latent.publish(StringMsg { data })?;
            }
        }
        if self.last_status.elapsed().as_secs_f64() > 0.2 {
            self.last_status = std::time::Instant::now();
            let data = serde_json::json!({
                "node": self.core.config().node_name,
                "samples": self.core.samples(),
                "rejected": self.core.rejected(),
                "steps": self.core.reg.steps_taken(),
                "now": self.clock.now().map(|t| t.to_secs()),
            })
            .to_string();
            self.status.publish(StringMsg { data })?;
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
