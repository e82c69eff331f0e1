//! Fault tests of the controller node over DDS: the joint-state publisher stops (the
//! controller holds the last safe target and reports it), a message with a NaN or a missing
//! joint (a logged error, no command), a restart of the network node (the controller keeps the
//! robot where it is meanwhile). Each test has its own DDS domain.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use hri_ros2::controller::{ControllerStatus, HoldReason, NetworkState};
use hri_ros2::joints::joint_names;
use hri_ros2::msg::{Clock, Float64MultiArray, Header, JointState, StringMsg, Time};
use hri_ros2::sim_robot::SimHumanConfig;
use hri_ros2::transport::{Qos, RosNode, Sub, CLOCK, FLOAT64_MULTI_ARRAY, JOINT_STATE, STRING};
use hri_ros2::{
    ControllerNode, ControllerNodeConfig, NetworkNode, NetworkNodeConfig, SimRobotConfig,
    SimRobotNode,
};
use mtrnn_cells::regress::RegressorConfig;

/// The tests of this file run one at a time: each starts several DDS participants and real-time
/// loops, and a 2-core CI machine runs them reliably only one after the other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Sets the stop flag when dropped, so a failed assertion ends the node threads of a scope
/// instead of leaving the test waiting for them.
struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Subscriptions of a test probe to the controller's outputs.
struct Probe {
    cmd: Sub<Float64MultiArray>,
    status: Sub<StringMsg>,
    commands: Vec<Vec<f64>>,
    statuses: Vec<ControllerStatus>,
    _node: RosNode,
}

impl Probe {
    fn new(domain: u16) -> (Probe, RosNode) {
        let mut node = RosNode::new("probe", domain).unwrap();
        let cmd = node
            .subscription(
                "/position_controller/commands",
                FLOAT64_MULTI_ARRAY,
                Qos::Default(1000),
            )
            .unwrap();
        let status = node
            .subscription("/hri_controller/status", STRING, Qos::Default(1000))
            .unwrap();
        let pub_node = RosNode::new("probe_pub", domain).unwrap();
        (
            Probe {
                cmd,
                status,
                commands: Vec::new(),
                statuses: Vec::new(),
                _node: node,
            },
            pub_node,
        )
    }

    fn drain(&mut self) {
        while let Some(c) = self.cmd.take().unwrap() {
            self.commands.push(c.data);
        }
        while let Some(m) = self.status.take().unwrap() {
            self.statuses.push(serde_json::from_str(&m.data).unwrap());
        }
    }

    /// Drains for `secs` of wall time or until `done`.
    fn wait(&mut self, secs: f64, mut done: impl FnMut(&Probe) -> bool) -> bool {
        let until = Instant::now() + Duration::from_secs_f64(secs);
        while Instant::now() < until {
            self.drain();
            if done(self) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        false
    }
}

/// The robot of these tests: the default, the bundled Torobo.
fn robot() -> torobo_model::RobotDescription {
    torobo_model::RobotDescription::torobo()
}

fn limits() -> (Vec<f64>, Vec<f64>) {
    let m = robot().model().clone();
    (m.q_min().to_vec(), m.q_max().to_vec())
}

fn inside_limits(c: &[f64]) -> bool {
    let (lo, hi) = limits();
    c.len() == lo.len() && (0..lo.len()).all(|j| c[j].is_finite() && c[j] >= lo[j] && c[j] <= hi[j])
}

/// Both arms at shoulder 1.2, elbow 0.8 rad (each arm's six learned joints), the rest 0.
fn start_posture() -> Vec<f64> {
    let r = robot();
    let mut q = vec![0.0; r.n_joints()];
    let arm = [0.0, 1.2, 0.0, 0.8, 0.0, 0.0];
    let learned: Vec<f64> = arm.iter().cycle().take(r.n_learned()).copied().collect();
    r.scatter_learned(&learned, &mut q);
    q
}

#[test]
fn stale_joint_states_hold_the_last_safe_target() {
    let domain = 62;
    let _serial = serial();
    let stop = Arc::new(AtomicBool::new(false));
    let (mut probe, _p) = Probe::new(domain);
    let ccfg = ControllerNodeConfig {
        domain_id: domain,
        use_sim_time: true,
        stale_timeout_s: 0.05,
        ..ControllerNodeConfig::default()
    };
    let mut ctrl = ControllerNode::new(ccfg).unwrap();
    let mut sim = SimRobotNode::new(SimRobotConfig {
        domain_id: domain,
        q0: start_posture(),
        real_time_factor: 1.0,
        duration_s: 1.6,
        stop_joint_states_at_s: Some(0.8),
        wait_ready: vec!["/hri_controller/status".into()],
        ..SimRobotConfig::default()
    })
    .unwrap();
    let report = std::thread::scope(|s| {
        let _guard = StopOnDrop(stop.clone());
        let st = &stop;
        let hc = s.spawn(move || ctrl.run(st));
        let report = sim.run(&stop).unwrap();
        probe.wait(2.0, |p| {
            p.statuses
                .iter()
                .any(|s| s.hold == Some(HoldReason::Stale) && s.stamp.is_some_and(|t| t > 1.5))
        });
        stop.store(true, Ordering::Relaxed);
        hc.join().unwrap().unwrap();
        report
    });
    // Periods before the stop were computed; after it, held and reported stale.
    let computed: Vec<&ControllerStatus> = probe
        .statuses
        .iter()
        .filter(|s| s.stamp.is_some() && s.hold.is_none())
        .collect();
    let stale: Vec<&ControllerStatus> = probe
        .statuses
        .iter()
        .filter(|s| s.hold == Some(HoldReason::Stale))
        .collect();
    assert!(computed.len() >= 50, "{} computed periods", computed.len());
    assert!(
        computed.iter().all(|s| s.stamp.unwrap() <= 0.8 + 1e-9),
        "a period after the stop was computed"
    );
    assert!(!stale.is_empty(), "no stale report");
    let first_stale = stale
        .iter()
        .filter_map(|s| s.stamp)
        .fold(f64::INFINITY, f64::min);
    assert!(
        (0.8..=0.8 + 0.05 + 0.05).contains(&first_stale),
        "stale reported at {first_stale} s"
    );
    // Every command inside the limits; those after the stop equal the last computed one.
    assert!(probe.commands.iter().all(|c| inside_limits(c)));
    let n_computed = computed.len();
    let last_safe = probe.commands[n_computed - 1].clone();
    assert!(probe.commands.len() > n_computed, "no held commands");
    for c in &probe.commands[n_computed..] {
        assert_eq!(
            c, &last_safe,
            "a held command differs from the last safe target"
        );
    }
    assert_eq!(report.rejected, 0);
}

fn sample(stamp_ns: i64, names: &[String], q: &[f64]) -> JointState {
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

#[test]
fn nan_or_missing_joint_is_an_error_and_no_command() {
    let domain = 63;
    let _serial = serial();
    let stop = Arc::new(AtomicBool::new(false));
    let (mut probe, mut pubn) = Probe::new(domain);
    let js = pubn
        .publisher::<JointState>("/joint_states", JOINT_STATE, Qos::Default(200))
        .unwrap();
    let clock = pubn
        .publisher::<Clock>("/clock", CLOCK, Qos::Default(10))
        .unwrap();
    let net = pubn
        .publisher::<JointState>("/theta_net", JOINT_STATE, Qos::Latched(10))
        .unwrap();
    let mut ctrl = ControllerNode::new(ControllerNodeConfig {
        domain_id: domain,
        use_sim_time: true,
        // No staleness holds in this test: only the rejections are under test.
        stale_timeout_s: 100.0,
        ..ControllerNodeConfig::default()
    })
    .unwrap();
    let names = joint_names(&robot());
    let q = start_posture();
    std::thread::scope(|s| {
        let _guard = StopOnDrop(stop.clone());
        let st = &stop;
        let hc = s.spawn(move || ctrl.run(st));
        // Start-up: repeat the t = 0 sample until the controller has heard it.
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            js.publish(sample(0, &names, &q)).unwrap();
            if probe.wait(0.05, |p| p.statuses.iter().any(|s| s.samples >= 1)) {
                break;
            }
            assert!(
                Instant::now() < until,
                "the controller never heard /joint_states"
            );
        }
        // Two good periods: two commands.
        clock
            .publish(Clock {
                clock: Time::from_signed_nanos(0),
            })
            .unwrap();
        for k in 1..=20 {
            js.publish(sample(k * 1_000_000, &names, &q)).unwrap();
        }
        assert!(
            probe.wait(20.0, |p| p.commands.len() == 2),
            "{} commands",
            probe.commands.len()
        );
        let rejected_before = probe.statuses.last().unwrap().rejected;
        // A period of samples with a NaN: each is rejected, no command.
        let mut bad = q.clone();
        bad[3] = f64::NAN;
        for k in 21..=30 {
            js.publish(sample(k * 1_000_000, &names, &bad)).unwrap();
        }
        assert!(probe.wait(20.0, |p| p
            .statuses
            .last()
            .is_some_and(|s| s.rejected >= rejected_before + 10)));
        let st_nan = probe.statuses.last().unwrap().clone();
        let err = st_nan.last_error.clone().unwrap();
        assert!(err.contains("NaN") && err.contains(&names[3]), "{err}");
        // A sample without joint 5: rejected, no command.
        let mut short_names = names.clone();
        short_names.remove(5);
        let mut short_q = q.clone();
        short_q.remove(5);
        js.publish(sample(31_000_000, &short_names, &short_q))
            .unwrap();
        // A theta_net with a NaN: rejected.
        let r = robot();
        let mut arm = vec![0.0; r.n_learned()];
        r.gather_learned(&q, &mut arm);
        arm[0] = f64::NAN;
        let arm_names = hri_ros2::joints::learned_joint_names(&r);
        net.publish(sample(31_000_000, &arm_names, &arm)).unwrap();
        assert!(probe.wait(20.0, |p| p
            .statuses
            .last()
            .is_some_and(|s| s.rejected >= st_nan.rejected + 2)));
        probe.wait(0.5, |_| false);
        let last = probe.statuses.last().unwrap();
        assert!(last.rejected >= st_nan.rejected + 2);
        assert_eq!(
            probe.commands.len(),
            2,
            "a rejected message produced a command"
        );
        // Good samples again: the controller goes on from the last good one (the periods
        // whose samples were rejected are ticked late, one sample each, then the grid).
        for k in 32..=40 {
            js.publish(sample(k * 1_000_000, &names, &q)).unwrap();
        }
        assert!(
            probe.wait(20.0, |p| p.commands.len() >= 3),
            "{} commands",
            probe.commands.len()
        );
        assert!(probe.commands.iter().all(|c| inside_limits(c)));
        stop.store(true, Ordering::Relaxed);
        hc.join().unwrap().unwrap();
    });
}

#[test]
fn network_restart_keeps_the_robot_safe() {
    let domain = 64;
    let s = common::setup();
    let _serial = serial();
    let stop = Arc::new(AtomicBool::new(false));
    let (mut probe, _p) = Probe::new(domain);
    let regressor = RegressorConfig {
        window: 8,
        iterations: 4,
        intention: s.sequence("B"),
        ..RegressorConfig::default()
    };
    let ncfg = NetworkNodeConfig {
        domain_id: domain,
        use_sim_time: true,
        regressor,
        ..NetworkNodeConfig::default()
    };
    let r = robot();
    let mut q0 = vec![0.0; r.n_joints()];
    r.scatter_learned(&s.prims[s.class("B")][..r.n_learned()], &mut q0);
    let mut ctrl = ControllerNode::new(ControllerNodeConfig {
        domain_id: domain,
        use_sim_time: true,
        theta_net_timeout_s: 0.5,
        stale_timeout_s: 0.2,
        ..ControllerNodeConfig::default()
    })
    .unwrap();
    let mut sim = SimRobotNode::new(SimRobotConfig {
        domain_id: domain,
        q0,
        real_time_factor: 1.0,
        duration_s: 5.0,
        wait_ready: vec![
            "/hri_controller/status".into(),
            "/hri_network/status".into(),
        ],
        human: Some(SimHumanConfig {
            human: hri_sim::sim::human::HumanConfig::default(),
            target: s.prims[s.class("C")].clone(),
            trial: 1,
            seed: 7,
            start_s: 0.5,
            observe_period_s: 0.25,
        }),
        ..SimRobotConfig::default()
    })
    .unwrap();
    let model = &s.model;
    let report = std::thread::scope(|sc| {
        let _guard = StopOnDrop(stop.clone());
        let st = &stop;
        let hc = sc.spawn(move || ctrl.run(st));
        // The network runs, dies, and a new one starts.
        let net_stop = Arc::new(AtomicBool::new(false));
        let ns = net_stop.clone();
        let _g1 = StopOnDrop(net_stop.clone());
        let cfg1 = ncfg.clone();
        let hn = sc.spawn(move || {
            let mut n = NetworkNode::new(model, cfg1).unwrap();
            n.run(&ns).unwrap();
        });
        let hs = sc.spawn(move || sim.run(st));
        assert!(
            probe.wait(60.0, |p| p.statuses.iter().any(|s| s.network
                == NetworkState::Ok
                && s.stamp.is_some_and(|t| t > 1.0))),
            "the network never came up"
        );
        net_stop.store(true, Ordering::Relaxed);
        hn.join().unwrap();
        assert!(
            probe.wait(30.0, |p| p
                .statuses
                .iter()
                .any(|s| s.network == NetworkState::Stale)),
            "the controller did not notice the network's absence"
        );
        let restart = Arc::new(AtomicBool::new(false));
        let rs = restart.clone();
        let _g2 = StopOnDrop(restart.clone());
        let hn2 = sc.spawn(move || {
            let mut n = NetworkNode::new(model, ncfg).unwrap();
            n.run(&rs).unwrap();
        });
        let stale_at = probe
            .statuses
            .iter()
            .find(|s| s.network == NetworkState::Stale)
            .unwrap()
            .stamp
            .unwrap_or(0.0);
        assert!(
            probe.wait(60.0, |p| p.statuses.iter().any(|s| s.network
                == NetworkState::Ok
                && s.stamp.is_some_and(|t| t > stale_at))),
            "the controller did not take the restarted network's theta_net"
        );
        let report = hs.join().unwrap().unwrap();
        restart.store(true, Ordering::Relaxed);
        stop.store(true, Ordering::Relaxed);
        hn2.join().unwrap();
        hc.join().unwrap().unwrap();
        probe.drain();
        report
    });
    // The robot was commanded every period throughout, inside the limits.
    assert_eq!(report.rejected, 0, "{report:?}");
    assert_eq!(report.outside_limits, 0);
    assert!(probe.commands.iter().all(|c| inside_limits(c)));
    let mut stamps: Vec<f64> = probe.statuses.iter().filter_map(|s| s.stamp).collect();
    stamps.dedup();
    let gap = stamps.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(
        gap < 0.2 + 1e-9,
        "a gap of {gap} s without a controller period"
    );
    let held = probe.statuses.iter().filter(|s| s.hold.is_some()).count();
    eprintln!(
        "restart: {} periods, {} held, largest gap {gap:.3} s, {} commands applied",
        stamps.len(),
        held,
        report.commands
    );
}
