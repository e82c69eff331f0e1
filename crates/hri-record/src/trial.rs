//! One trial's recording: the channels of `docs/recordings.md`, each with a preallocated
//! message that a call refills, so recording a tick allocates nothing but what the MCAP
//! writer's chunk and index buffers grow by.
//!
//! | topic | type | written by |
//! | --- | --- | --- |
//! | `/robot_description` | `std_msgs/msg/String` (latched) | [`TrialRecorder::create`] |
//! | `/joint_states` | `sensor_msgs/msg/JointState` | [`TrialRecorder::sensors`] |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | [`TrialRecorder::sensors`], every `tf_every` calls |
//! | `/target` | `sensor_msgs/msg/JointState` | [`TrialRecorder::controller`] |
//! | `/tau_ext` | `sensor_msgs/msg/JointState` (efforts) | [`TrialRecorder::controller`] |
//! | `/compliant_joints` | `std_msgs/msg/String` (JSON text) | [`TrialRecorder::controller`] |
//! | `/human/left_wrench`, `/human/right_wrench` | `geometry_msgs/msg/WrenchStamped` | [`TrialRecorder::wrenches`] |
//! | `/theta_net` | `sensor_msgs/msg/JointState` | [`TrialRecorder::network`] |
//! | `/observer` | `std_msgs/msg/String` (JSON text) | [`TrialRecorder::network`] |
//! | `/latent` | `std_msgs/msg/String` (JSON text) | [`TrialRecorder::network`] |
//!
//! Every channel has a `ros2msg` schema, so any ROS 2 tool reads every topic; the JSON texts'
//! layouts are JSON schemas in the metadata record `json_schemas` (topic: schema).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::json;

use crate::msg::{
    Header, JointState, JointStateCdr, StringMsg, TFMessage, Time, Vector3, WrenchStamped,
};
use crate::tf::TfTree;
use crate::writer::{Channel, McapFile};
use crate::RecordError;

/// The topics of a trial recording, in the order of the module table.
pub const TOPICS: [&str; 11] = [
    "/robot_description",
    "/joint_states",
    "/tf",
    "/target",
    "/tau_ext",
    "/compliant_joints",
    "/human/left_wrench",
    "/human/right_wrench",
    "/theta_net",
    "/observer",
    "/latent",
];

/// Settings of a trial recording.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordConfig {
    /// Write `/tf` at every `tf_every`-th [`TrialRecorder::sensors`] call (1: every call).
    pub tf_every: u32,
    /// Decimation of the servo-rate streams: the simulation's recorder
    /// (`hri_sim::trial::record::Probe::tick`) writes `/joint_states` and the human's wrenches
    /// at every `servo_every`-th servo tick (1: every tick, 1 kHz; 10: 100 Hz), so `/tf`
    /// comes every `servo_every * tf_every` ticks. The network- and controller-rate channels
    /// are not decimated.
    pub servo_every: u32,
    /// Frame of the human's wrenches (the axes of force and torque).
    pub wrench_frame: String,
    /// The trial's start as ns since the Unix epoch: every log time and stamp is the trial's
    /// time plus this (0: times from the trial's start, a recording that is the same bytes
    /// on every run).
    pub start_ns: u64,
    /// Write a rosbag2 directory (`<stem>/<stem>_0.mcap` and `<stem>/metadata.yaml`, which
    /// `ros2 bag info/play` and `rosbags` open) instead of the bare `<stem>.mcap`.
    pub rosbag2: bool,
    /// Stream every channel to this live server as well (`--live`, [`crate::live`]).
    pub live: Option<crate::live::Live>,
}

impl Default for RecordConfig {
    fn default() -> Self {
        RecordConfig {
            tf_every: 10,
            servo_every: 1,
            wrench_frame: "base_link".into(),
            start_ns: 0,
            rosbag2: false,
            live: None,
        }
    }
}

/// The wall clock as ns since the Unix epoch (a [`RecordConfig::start_ns`]).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// `/observer`: the regression observer's classes at a network step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObserverSample<'a> {
    /// Network step, 1-based (the `step` column of the protocol's `trials.csv`).
    pub step: usize,
    /// Class of `theta_net`.
    pub class_net: &'a str,
    /// Class of the measured posture `theta_hat`.
    pub class_hat: &'a str,
    /// Class index of `theta_net` (the observer's label order).
    pub class_net_index: usize,
    /// Class index of `theta_hat`.
    pub class_hat_index: usize,
    /// `E_t`: summed `|tau_ext_hat|` over the learned joints, N m.
    pub effort: f64,
    /// Mean summed force magnitude of the human's hands over the step, N.
    pub human_force: f64,
    /// Whether the window was regressed at the step.
    pub regressed: bool,
}

/// `/latent`: the network's state at a network step; per layer, bottom (Low) first.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LatentSample<'a> {
    /// Network step, 1-based.
    pub step: usize,
    /// Whether the window was regressed at the step.
    pub regressed: bool,
    /// Regression loss of the best iteration (null when not regressed).
    pub loss: Option<f64>,
    /// `d^k` of the state `theta_net` was generated from (window end).
    pub d: &'a [Vec<f64>],
    /// `d^k` after the generation step.
    pub d_generated: &'a [Vec<f64>],
    /// Mean of the prior of `z^k` at the window-end state `d` (the distribution the
    /// generation step draws `z` from once the window is regressed).
    pub mu: &'a [Vec<f64>],
    /// Its standard deviation.
    pub sigma: &'a [Vec<f64>],
}

/// `/compliant_joints`: which joints are in the compliant scheme.
#[derive(Serialize)]
struct CompliantSample<'a> {
    compliant: &'a [bool],
    count: usize,
}

fn joint_state(names: &[String], frame: &str) -> JointState {
    JointState {
        header: Header {
            stamp: Time::default(),
            frame_id: frame.to_string(),
        },
        name: names.to_vec(),
        position: Vec::with_capacity(names.len()),
        velocity: Vec::with_capacity(names.len()),
        effort: Vec::with_capacity(names.len()),
    }
}

fn set(v: &mut Vec<f64>, x: &[f64]) {
    v.clear();
    v.extend_from_slice(x);
}

/// A trial being recorded; see the module docs. Times are ns of simulated time since the start
/// of the trial (MCAP log time and ROS stamps alike).
pub struct TrialRecorder {
    file: McapFile,
    tf: TfTree,
    cfg: RecordConfig,
    n_joints: usize,
    n_net: usize,
    joint_names: Vec<String>,
    ch_js: Channel<JointState>,
    ch_tf: Channel<TFMessage>,
    ch_target: Channel<JointState>,
    ch_tau: Channel<JointState>,
    ch_left: Channel<WrenchStamped>,
    ch_right: Channel<WrenchStamped>,
    ch_net: Channel<JointState>,
    ch_compliant: Channel<StringMsg>,
    ch_observer: Channel<StringMsg>,
    ch_latent: Channel<StringMsg>,
    /// The encoder of every full-robot JointState (`/joint_states`, `/target`, `/tau_ext`).
    js: JointStateCdr,
    net: JointState,
    wrench: WrenchStamped,
    sensor_calls: u32,
    compliant: Vec<bool>,
    /// The bag directory, when [`RecordConfig::rosbag2`].
    bag: Option<PathBuf>,
    /// Last log time written (ns, epoch-based).
    last_ns: u64,
}

impl std::fmt::Debug for TrialRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrialRecorder")
            .field("file", &self.file)
            .finish()
    }
}

fn schema_observer() -> serde_json::Value {
    json!({
        "type": "object",
        "title": "observer",
        "properties": {
            "step": {"type": "integer"},
            "class_net": {"type": "string"},
            "class_hat": {"type": "string"},
            "class_net_index": {"type": "integer"},
            "class_hat_index": {"type": "integer"},
            "effort": {"type": "number", "description": "E_t, N m"},
            "human_force": {"type": "number", "description": "N"},
            "regressed": {"type": "boolean"}
        },
        "required": ["step", "class_net", "class_hat", "effort", "regressed"]
    })
}

fn schema_latent() -> serde_json::Value {
    let layers = json!({"type": "array", "items": {"type": "array", "items": {"type": "number"}}});
    json!({
        "type": "object",
        "title": "latent",
        "properties": {
            "step": {"type": "integer"},
            "regressed": {"type": "boolean"},
            "loss": {"type": ["number", "null"]},
            "d": layers, "d_generated": layers, "mu": layers, "sigma": layers
        },
        "required": ["step", "d", "mu", "sigma"]
    })
}

fn schema_compliant() -> serde_json::Value {
    json!({
        "type": "object",
        "title": "compliant_joints",
        "properties": {
            "compliant": {"type": "array", "items": {"type": "boolean"}},
            "count": {"type": "integer"}
        },
        "required": ["compliant", "count"]
    })
}

impl TrialRecorder {
    /// Starts the recording `path` of a robot described by `tf` whose network drives the
    /// first `n_net` joints; writes the latched `/robot_description` and the metadata record
    /// `manifest` (`entries`, e.g. the run manifest as JSON and the trial's identity).
    pub fn create(
        path: &Path,
        tf: TfTree,
        n_net: usize,
        cfg: RecordConfig,
        manifest: BTreeMap<String, String>,
    ) -> Result<TrialRecorder, RecordError> {
        if cfg.tf_every == 0 {
            return Err(RecordError::Config {
                msg: "tf_every must be at least 1".into(),
            });
        }
        if cfg.servo_every == 0 {
            return Err(RecordError::Config {
                msg: "servo_every must be at least 1 (1: every servo tick)".into(),
            });
        }
        let names: Vec<String> = tf.model().joint_names().to_vec();
        if n_net > names.len() {
            return Err(RecordError::Config {
                msg: format!(
                    "the network drives {n_net} joints, the robot has {}",
                    names.len()
                ),
            });
        }
        let (bag, path) = match cfg.rosbag2 {
            false => (None, path.to_path_buf()),
            true => {
                let dir = path.with_extension("");
                let stem = dir.file_name().map(|s| s.to_string_lossy().to_string());
                let Some(stem) = stem else {
                    return Err(RecordError::Config {
                        msg: format!("{}: no file name for a bag directory", path.display()),
                    });
                };
                std::fs::create_dir_all(&dir).map_err(|e| RecordError::Io {
                    path: dir.clone(),
                    msg: e.to_string(),
                })?;
                let file = dir.join(format!("{stem}_0.mcap"));
                (Some(dir), file)
            }
        };
        let mut file = McapFile::create_live(&path, cfg.live.as_ref().map(|l| l.0.clone()))?;
        file.metadata("manifest", manifest)?;
        let schemas = [
            ("/compliant_joints", schema_compliant()),
            ("/observer", schema_observer()),
            ("/latent", schema_latent()),
        ];
        file.metadata(
            "json_schemas",
            schemas
                .into_iter()
                .map(|(t, v)| (t.to_string(), v.to_string()))
                .collect(),
        )?;
        let mut ch_desc = file.ros2_channel::<StringMsg>("/robot_description", true)?;
        file.write(
            &mut ch_desc,
            cfg.start_ns,
            &StringMsg {
                data: tf.urdf().to_string(),
            },
        )?;
        let ch_js = file.ros2_channel("/joint_states", false)?;
        let ch_tf = file.ros2_channel("/tf", false)?;
        let ch_target = file.ros2_channel("/target", false)?;
        let ch_tau = file.ros2_channel("/tau_ext", false)?;
        let ch_compliant = file.ros2_channel("/compliant_joints", false)?;
        let ch_left = file.ros2_channel("/human/left_wrench", false)?;
        let ch_right = file.ros2_channel("/human/right_wrench", false)?;
        let ch_net = file.ros2_channel("/theta_net", false)?;
        let ch_observer = file.ros2_channel("/observer", false)?;
        let ch_latent = file.ros2_channel("/latent", false)?;
        let root = tf.root().to_string();
        Ok(TrialRecorder {
            js: JointStateCdr::new(&root, &names),
            net: joint_state(&names[..n_net], &root),
            wrench: WrenchStamped {
                header: Header {
                    stamp: Time::default(),
                    frame_id: cfg.wrench_frame.clone(),
                },
                ..WrenchStamped::default()
            },
            compliant: Vec::with_capacity(names.len()),
            n_joints: names.len(),
            joint_names: names,
            n_net,
            file,
            tf,
            ch_js,
            ch_tf,
            ch_target,
            ch_tau,
            ch_left,
            ch_right,
            ch_net,
            ch_compliant,
            ch_observer,
            ch_latent,
            sensor_calls: 0,
            bag,
            last_ns: cfg.start_ns,
            cfg,
        })
    }

    /// The log time of trial time `t_ns` (ns since the trial's start).
    fn at(&mut self, t_ns: u64) -> u64 {
        let t = self.cfg.start_ns.saturating_add(t_ns);
        self.last_ns = self.last_ns.max(t);
        t
    }

    /// The joint names (the robot's order).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    fn len_check(&self, what: &str, got: usize, want: usize) -> Result<(), RecordError> {
        if got != want {
            return Err(RecordError::Config {
                msg: format!("{what}: {got} values, expected {want}"),
            });
        }
        Ok(())
    }

    /// `/joint_states` (measured angles rad, velocities rad/s, measured torques N m, all
    /// joints) and, every `tf_every` calls, `/tf` at the measured angles.
    pub fn sensors(
        &mut self,
        t_ns: u64,
        q: &[f64],
        v: &[f64],
        tau: &[f64],
    ) -> Result<(), RecordError> {
        let t_ns = self.at(t_ns);
        let n = self.n_joints;
        self.len_check("joint_states position", q.len(), n)?;
        self.len_check("joint_states velocity", v.len(), n)?;
        self.len_check("joint_states effort", tau.len(), n)?;
        let stamp = Time::from_nanos(t_ns);
        self.file
            .write_joint_state(&mut self.ch_js, t_ns, &self.js, [q, v, tau])?;
        if self.sensor_calls.is_multiple_of(self.cfg.tf_every) {
            let msg = self.tf.update(q, stamp)?;
            self.file.write(&mut self.ch_tf, t_ns, msg)?;
        }
        self.sensor_calls = self.sensor_calls.wrapping_add(1);
        Ok(())
    }

    /// The recording's configuration.
    pub fn config(&self) -> &RecordConfig {
        &self.cfg
    }

    /// `/target` (the controller's target posture theta*, rad), `/tau_ext` (its
    /// external-torque estimate, N m, as efforts) and `/compliant_joints`.
    pub fn controller(
        &mut self,
        t_ns: u64,
        theta_star: &[f64],
        tau_ext: &[f64],
        compliant: impl IntoIterator<Item = bool>,
    ) -> Result<(), RecordError> {
        let t_ns = self.at(t_ns);
        let n = self.n_joints;
        self.len_check("target", theta_star.len(), n)?;
        self.len_check("tau_ext", tau_ext.len(), n)?;
        self.file
            .write_joint_state(&mut self.ch_target, t_ns, &self.js, [theta_star, &[], &[]])?;
        self.file
            .write_joint_state(&mut self.ch_tau, t_ns, &self.js, [&[], &[], tau_ext])?;
        self.compliant.clear();
        self.compliant.extend(compliant);
        self.len_check("compliant_joints", self.compliant.len(), n)?;
        let count = self.compliant.iter().filter(|&&c| c).count();
        let sample = CompliantSample {
            compliant: &self.compliant,
            count,
        };
        self.file
            .write_json_string(&mut self.ch_compliant, t_ns, &sample)
    }

    /// `/human/left_wrench` and `/human/right_wrench`: force (N) and torque (N m) of each
    /// hand, in the axes of `wrench_frame`.
    pub fn wrenches(
        &mut self,
        t_ns: u64,
        left: ([f64; 3], [f64; 3]),
        right: ([f64; 3], [f64; 3]),
    ) -> Result<(), RecordError> {
        let t_ns = self.at(t_ns);
        self.wrench.header.stamp = Time::from_nanos(t_ns);
        for (hand, (f, m)) in [(0, left), (1, right)] {
            self.wrench.wrench.force = Vector3::from_array(f);
            self.wrench.wrench.torque = Vector3::from_array(m);
            let ch = if hand == 0 {
                &mut self.ch_left
            } else {
                &mut self.ch_right
            };
            self.file.write(ch, t_ns, &self.wrench)?;
        }
        Ok(())
    }

    /// `/theta_net` (the network's output posture, rad, its joints), and `/observer` and
    /// `/latent` when given, at a network step.
    pub fn network(
        &mut self,
        t_ns: u64,
        theta_net: &[f64],
        observer: Option<&ObserverSample<'_>>,
        latent: Option<&LatentSample<'_>>,
    ) -> Result<(), RecordError> {
        let t_ns = self.at(t_ns);
        self.len_check("theta_net", theta_net.len(), self.n_net)?;
        self.net.header.stamp = Time::from_nanos(t_ns);
        set(&mut self.net.position, theta_net);
        self.file.write(&mut self.ch_net, t_ns, &self.net)?;
        if let Some(o) = observer {
            self.file
                .write_json_string(&mut self.ch_observer, t_ns, o)?;
        }
        if let Some(l) = latent {
            self.file.write_json_string(&mut self.ch_latent, t_ns, l)?;
        }
        Ok(())
    }

    /// Waits until the file's writer thread has taken in everything recorded so far
    /// ([`McapFile::drain`]).
    pub fn drain(&mut self) -> Result<(), RecordError> {
        self.file.drain()
    }

    /// Writes the summary and moves the file into place; returns its path (the bag
    /// directory with [`RecordConfig::rosbag2`], whose `metadata.yaml` is written last).
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        let counts = self.topic_counts();
        let (start, end) = (self.cfg.start_ns, self.last_ns);
        let file = self.file.finish()?;
        let Some(dir) = self.bag else {
            return Ok(file);
        };
        let yaml = crate::bag::metadata_yaml(&file, start, end, &counts);
        let meta = dir.join("metadata.yaml");
        hri_common::write_atomic(&meta, yaml.as_bytes()).map_err(|e| RecordError::Io {
            path: meta.clone(),
            msg: e.to_string(),
        })?;
        Ok(dir)
    }

    /// Every topic with its type, whether it is latched, and its message count.
    fn topic_counts(&self) -> Vec<crate::bag::TopicCount> {
        let js = "sensor_msgs/msg/JointState";
        let ws = "geometry_msgs/msg/WrenchStamped";
        let st = "std_msgs/msg/String";
        let c = |topic: &'static str, ty: &'static str, n: u32| crate::bag::TopicCount {
            topic,
            ty,
            latched: topic == "/robot_description",
            count: u64::from(n),
        };
        vec![
            c("/robot_description", st, 1),
            c("/joint_states", js, self.ch_js.count()),
            c("/tf", "tf2_msgs/msg/TFMessage", self.ch_tf.count()),
            c("/target", js, self.ch_target.count()),
            c("/tau_ext", js, self.ch_tau.count()),
            c("/compliant_joints", st, self.ch_compliant.count()),
            c("/human/left_wrench", ws, self.ch_left.count()),
            c("/human/right_wrench", ws, self.ch_right.count()),
            c("/theta_net", js, self.ch_net.count()),
            c("/observer", st, self.ch_observer.count()),
            c("/latent", st, self.ch_latent.count()),
        ]
    }
}
