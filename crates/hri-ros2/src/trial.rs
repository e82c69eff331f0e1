//! One protocol trial over DDS: the three nodes on loopback in one process (one thread and one
//! DDS participant each), simulated time, lock-step; and the same trial in process
//! ([`hri_sim::trial::Trial`]) for comparison. The robot is the protocol configuration's
//! ([`ProtocolConfig::robot`]), shared by the three nodes, as in the in-process trial.
//!
//! A recorder node (a fourth participant) collects `/hri_network/latent` (theta_hat and
//! theta_net of every network step) and `/hri_controller/tau_ext` (tau_ext_hat at every period
//! end), so a step's record is built from what crossed the wire.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use hri_sim::observer::Observer;
use hri_sim::sim::control_loop::start_posture;
use hri_sim::trial::{ProtocolConfig, Trial, TrialKind, TrialSpec, NETWORK_HZ};
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::RegressorConfig;
use torobo_model::PlantConfig;

use crate::config::Robot;
use crate::controller::{ControllerNode, ControllerNodeConfig, ControllerStatus};
use crate::msg::{JointState, StringMsg};
use crate::network::{LatentState, NetworkNode, NetworkNodeConfig};
use crate::sim_robot::{SimHumanConfig, SimReport, SimRobotConfig, SimRobotNode};
use crate::transport::{idle, Qos, RosNode, JOINT_STATE, STRING};
use crate::Ros2Error;

/// One network step of a trial, as recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRow {
    /// Network output, rad (the learned joints, the network's order).
    pub theta_net: Vec<f64>,
    /// Sensed posture of the learned joints the step started from, rad.
    pub theta_hat: Vec<f64>,
    /// `E_t`: sum of `|tau_ext_hat|` over the learned joints at the step's last controller
    /// tick.
    pub effort: f64,
}

/// The result of a trial over DDS.
#[derive(Clone, Debug)]
pub struct DdsTrial {
    /// The steps.
    pub steps: Vec<StepRow>,
    /// What the simulated robot did.
    pub sim: SimReport,
    /// The controller's last status.
    pub status: Option<ControllerStatus>,
    /// Wall time of the run, s.
    pub wall_s: f64,
}

/// The node configurations of one trial of the protocol, as the in-process trial sets it up.
pub struct TrialNodes {
    /// The simulated robot.
    pub sim: SimRobotConfig,
    /// The controller.
    pub controller: ControllerNodeConfig,
    /// The network.
    pub network: NetworkNodeConfig,
}

/// Node configurations for `spec` (a human trial) under `cfg`, in DDS domain `domain_id`, with
/// simulated time and lock-step, on the robot of `cfg` ([`ProtocolConfig::robot`]).
/// `primitives[k]`: primitive k, `T x` (learned joints), in the observer's order; `own`: the
/// index of the intention's primitive there.
pub fn trial_nodes(
    model: &Model,
    primitives: &[Vec<f64>],
    own: usize,
    spec: TrialSpec,
    cfg: &ProtocolConfig,
    domain_id: u16,
) -> Result<TrialNodes, Ros2Error> {
    if spec.kind != TrialKind::Human {
        return Err(Ros2Error::config(
            "kind",
            "only human trials run over DDS (playback feeds the network a recording)",
        ));
    }
    let target = primitives
        .get(spec.target)
        .ok_or_else(|| Ros2Error::config("target", format!("no primitive #{}", spec.target)))?;
    let robot: Robot = cfg
        .robot()
        .map_err(|e| Ros2Error::component("robot", e))?
        .into();
    let nl = robot.n_learned();
    let first = primitives
        .get(own)
        .filter(|p| p.len() >= nl)
        .ok_or_else(|| Ros2Error::config("intention", format!("no primitive #{own}")))?;
    if spec.intention >= model.labels.len() {
        return Err(Ros2Error::config(
            "intention",
            format!("the model has no sequence #{}", spec.intention),
        ));
    }
    let held = cfg
        .controller
        .resolved(nl, robot.held().len())
        .map_err(|e| Ros2Error::component("controller", e))?
        .held_reference;
    let q0 = start_posture(&robot, &first[..nl], &held);
    let plant = PlantConfig {
        seed: spec.seed,
        ..cfg.plant.clone()
    };
    let start_s = f64::from(cfg.controller.calibration_ticks) / cfg.controller.tick_rate_hz;
    let period_s = 1.0 / NETWORK_HZ;
    let duration_s = start_s + cfg.steps as f64 * period_s;
    let network = NetworkNodeConfig {
        domain_id,
        use_sim_time: true,
        robot: robot.clone(),
        regressor: RegressorConfig {
            intention: spec.intention,
            seed: spec.seed,
            ..cfg.regressor.clone()
        },
        period_s,
        start_s,
        ..NetworkNodeConfig::default()
    };
    let controller = ControllerNodeConfig {
        domain_id,
        use_sim_time: true,
        robot: robot.clone(),
        controller: cfg.controller.clone(),
        plant_model: Some(plant.clone()),
        network_period_s: period_s,
        network_start_s: start_s,
        lockstep: true,
        ..ControllerNodeConfig::default()
    };
    let sim = SimRobotConfig {
        domain_id,
        robot,
        plant,
        q0,
        publish_every: 1,
        lockstep: true,
        wait_ready: vec![
            controller.topics.status.clone(),
            network.topics.status.clone(),
        ],
        duration_s,
        human: Some(SimHumanConfig {
            human: cfg.human.clone(),
            target: target.clone(),
            trial: spec.trial.max(1),
            seed: spec.seed,
            start_s,
            observe_period_s: period_s,
        }),
        ..SimRobotConfig::default()
    };
    Ok(TrialNodes {
        sim,
        controller,
        network,
    })
}

/// Runs a trial over DDS: the three nodes and a recorder, each in its own thread; returns when
/// the simulated robot has run the trial and the recorder has every step (or `timeout_s` of
/// wall time passed: an error).
pub fn run_dds_trial(
    model: &Model,
    nodes: TrialNodes,
    steps: usize,
    timeout_s: f64,
) -> Result<DdsTrial, Ros2Error> {
    let wall = Instant::now();
    let stop = Arc::new(AtomicBool::new(false));
    let domain = nodes.sim.domain_id;
    let start_ns = (nodes.network.start_s * 1e9).round() as i64;
    let period_ns = (nodes.network.period_s * 1e9).round() as i64;
    let tau_topic = nodes.controller.topics.tau_ext.clone();
    let status_topic = nodes.controller.topics.status.clone();
    let latent_topic = nodes.network.topics.latent.clone();
    let learned = nodes.controller.robot.learned_indices();

    // The recorder first, so it hears everything.
    let mut rec = RosNode::new("hri_trial_recorder", domain)?;
    let latent = rec.subscription::<StringMsg>(&latent_topic, STRING, Qos::Default(1000))?;
    let tau = rec.subscription::<JointState>(&tau_topic, JOINT_STATE, Qos::Default(1000))?;
    let status = rec.subscription::<StringMsg>(&status_topic, STRING, Qos::Default(1000))?;

    let mut ctrl = ControllerNode::new(nodes.controller)?;
    let mut net = NetworkNode::new(model, nodes.network)?;
    let mut sim = SimRobotNode::new(nodes.sim)?;
    let result = std::thread::scope(|s| -> Result<DdsTrial, Ros2Error> {
        let st = &stop;
        let hc = s.spawn(move || ctrl.run(st));
        let hn = s.spawn(move || net.run(st));
        let hs = s.spawn(move || {
            let r = sim.run(st);
            if r.is_err() {
                st.store(true, Ordering::Relaxed);
            }
            r
        });
        let mut latents: BTreeMap<i64, LatentState> = BTreeMap::new();
        let mut efforts: BTreeMap<i64, f64> = BTreeMap::new();
        let mut last_status = None;
        let until = Instant::now() + Duration::from_secs_f64(timeout_s);
        let want: Vec<i64> = (0..steps as i64)
            .map(|n| start_ns + n * period_ns)
            .collect();
        let complete = |l: &BTreeMap<i64, LatentState>, e: &BTreeMap<i64, f64>| {
            want.iter()
                .all(|t| l.contains_key(t) && e.contains_key(&(t + period_ns)))
        };
        let mut error = None;
        let mut sim_done: Option<Instant> = None;
        loop {
            let mut got = false;
            while let Some(m) = latent.take()? {
                got = true;
                match serde_json::from_str::<LatentState>(&m.data) {
                    Ok(l) => {
                        latents.insert(l.stamp_ns, l);
                    }
                    Err(e) => error = Some(format!("latent JSON: {e}")),
                }
            }
            while let Some(m) = tau.take()? {
                got = true;
                let e: f64 = learned
                    .iter()
                    .map(|&j| m.effort.get(j).map_or(f64::NAN, |v| v.abs()))
                    .sum();
                efforts.insert(m.header.stamp.to_nanos(), e);
            }
            while let Some(m) = status.take()? {
                got = true;
                if let Ok(s) = serde_json::from_str::<ControllerStatus>(&m.data) {
                    if s.stamp.is_some() {
                        last_status = Some(s);
                    }
                }
            }
            if complete(&latents, &efforts) || error.is_some() {
                break;
            }
            if hs.is_finished() && !got {
                // The robot is done: the last messages get a second of wall time.
                let done = *sim_done.get_or_insert_with(Instant::now);
                if done.elapsed() > Duration::from_secs(1) {
                    break;
                }
            }
            if Instant::now() > until {
                error = Some(format!(
                    "no complete trial within {timeout_s} s of wall time"
                ));
                break;
            }
            if !got {
                idle();
            }
        }
        stop.store(true, Ordering::Relaxed);
        let sim_report = hs.join().expect("sim thread")?;
        hc.join().expect("controller thread")?;
        hn.join().expect("network thread")?;
        if let Some(e) = error {
            return Err(Ros2Error::Timeout(e));
        }
        let mut rows = Vec::with_capacity(steps);
        for t in &want {
            let (Some(l), Some(&e)) = (latents.get(t), efforts.get(&(t + period_ns))) else {
                return Err(Ros2Error::Timeout(format!(
                    "step at {:.3} s missing ({} steps, {} periods recorded)",
                    *t as f64 * 1e-9,
                    latents.len(),
                    efforts.len()
                )));
            };
            rows.push(StepRow {
                theta_net: l.theta_net.clone(),
                theta_hat: l.theta_hat.clone(),
                effort: e,
            });
        }
        Ok(DdsTrial {
            steps: rows,
            sim: sim_report,
            status: last_status,
            wall_s: 0.0,
        })
    });
    let mut r = result?;
    r.wall_s = wall.elapsed().as_secs_f64();
    Ok(r)
}

/// The same trial in process, as the protocol runs it: one row per network step.
pub fn run_in_process(
    model: &Model,
    observer: &Observer,
    primitives: &[Vec<f64>],
    spec: TrialSpec,
    cfg: &ProtocolConfig,
) -> Result<Vec<StepRow>, Ros2Error> {
    run_in_process_recorded(model, observer, primitives, spec, cfg, None)
}

/// [`run_in_process`], recorded (and streamed live, `--live`) through `probe` when given.
pub fn run_in_process_recorded(
    model: &Model,
    observer: &Observer,
    primitives: &[Vec<f64>],
    spec: TrialSpec,
    cfg: &ProtocolConfig,
    probe: Option<hri_sim::trial::record::Probe>,
) -> Result<Vec<StepRow>, Ros2Error> {
    let mut t = Trial::new(
        model,
        std::sync::Arc::new(observer.clone()),
        primitives,
        spec,
        cfg,
    )
    .map_err(|e| Ros2Error::component("trial", e))?;
    if let Some(p) = probe {
        t.record(p);
    }
    let mut rows = Vec::with_capacity(cfg.steps);
    for _ in 0..cfg.steps {
        let s = t.step().map_err(|e| Ros2Error::component("trial", e))?;
        rows.push(StepRow {
            theta_net: s.theta_net.to_vec(),
            theta_hat: s.theta_hat.to_vec(),
            effort: s.effort,
        });
    }
    t.finish_recording()
        .map_err(|e| Ros2Error::component("trial", e))?;
    Ok(rows)
}
