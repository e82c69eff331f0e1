//! One protocol trial (intention B, a simulated human inducing C) run by the three nodes over
//! DDS on loopback with simulated time in lock-step, against the same trial in process.
//!
//! Tolerance: none is needed. The lock-step handshake (docs/ros2.md) makes the DDS loop the
//! in-process loop's sequence of computations: the controller ticks on exactly the ten samples
//! of each period, the network steps on the sample at exactly each step time, the human
//! observes at the same instants, and CDR carries f64 unchanged. So the classes must be equal
//! at every step and theta_net, theta_hat and the effort equal to the last bit; the test
//! asserts classes equal, and |delta| <= 1e-12 (rad, N m) for the numbers, which any real
//! message-timing difference (a step shifted by one sample, 1 ms) would exceed by orders of
//! magnitude.

mod common;

use hri_ros2::trial::{run_dds_trial, run_in_process, trial_nodes};
use hri_sim::trial::{trial_seed, ProtocolConfig, TrialKind, TrialSpec};

/// Network steps of the trial: the paper's 300 (75 s of simulated time; about 15 s of wall
/// time here, measured with the test's own output).
const STEPS: usize = 300;

#[test]
fn dds_trial_matches_in_process_trial() {
    let s = common::setup();
    let cfg = ProtocolConfig {
        steps: STEPS,
        ..ProtocolConfig::default()
    };
    let spec = TrialSpec {
        intention: s.sequence("B"),
        target: s.class("C"),
        kind: TrialKind::Human,
        trial: 1,
        seed: trial_seed(cfg.seed, 1, 3, 1),
    };
    let own = s.class("B");
    let local = run_in_process(&s.model, &s.observer, &s.prims, spec, &cfg).unwrap();
    let nodes = trial_nodes(&s.model, &s.prims, own, spec, &cfg, 61).unwrap();
    let dds = run_dds_trial(&s.model, nodes, STEPS, 600.0).unwrap();
    assert_eq!(dds.steps.len(), STEPS);
    assert_eq!(dds.sim.rejected, 0, "{:?}", dds.sim);
    let mut max_net = 0.0f64;
    let mut max_hat = 0.0f64;
    let mut max_eff = 0.0f64;
    let mut to_target = 0;
    if let Some(n) = (0..STEPS).find(|&n| local[n] != dds.steps[n]) {
        eprintln!(
            "first difference at step {}: local {:?}\n dds {:?}",
            n + 1,
            local[n],
            dds.steps[n]
        );
    }
    for (n, (a, b)) in local.iter().zip(&dds.steps).enumerate() {
        let ca = s.observer.classify(&a.theta_net).unwrap();
        let cb = s.observer.classify(&b.theta_net).unwrap();
        assert_eq!(ca, cb, "class of theta_net at step {}", n + 1);
        let ha = s.observer.classify(&a.theta_hat).unwrap();
        let hb = s.observer.classify(&b.theta_hat).unwrap();
        assert_eq!(ha, hb, "class of theta_hat at step {}", n + 1);
        to_target += usize::from(ca == spec.target);
        assert_eq!(a.theta_net.len(), b.theta_net.len());
        for j in 0..a.theta_net.len() {
            max_net = max_net.max((a.theta_net[j] - b.theta_net[j]).abs());
            max_hat = max_hat.max((a.theta_hat[j] - b.theta_hat[j]).abs());
        }
        max_eff = max_eff.max((a.effort - b.effort).abs());
    }
    let mean_eff = local.iter().map(|r| r.effort).sum::<f64>() / STEPS as f64;
    eprintln!(
        "dds trial: {STEPS} steps in {:.1} s wall; max |d theta_net| {max_net:e} rad, \
         |d theta_hat| {max_hat:e} rad, |d E_t| {max_eff:e} N m (mean E_t {mean_eff:.3} N m); \
         p(I) {:.3}; {} commands",
        dds.wall_s,
        to_target as f64 / STEPS as f64,
        dds.sim.commands
    );
    assert!(max_net <= 1e-12, "theta_net differs by {max_net}");
    assert!(max_hat <= 1e-12, "theta_hat differs by {max_hat}");
    assert!(max_eff <= 1e-12, "effort differs by {max_eff}");
    // The loop did something: the human moved the robot (effort above the sensor noise).
    assert!(mean_eff > 0.1, "mean effort {mean_eff}");
}
