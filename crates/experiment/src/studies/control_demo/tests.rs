//! Unit tests of the control demo.

use super::*;

use super::simulate::grip;
use super::simulate::theta_net;

#[test]
fn reference_and_grip_shapes() {
    assert_eq!(theta_net(0.1), REF_CENTRE);
    assert_eq!(theta_net(0.26), theta_net(0.49));
    assert_ne!(theta_net(0.24), theta_net(0.26));
    assert_eq!(grip(PUSH_ON_S - 0.1), 0.0);
    assert_eq!(grip(0.5 * (PUSH_ON_S + PUSH_OFF_S)), 1.0);
    assert!((grip(PUSH_OFF_S - 0.5 * GRIP_RAMP_S) - 0.5).abs() < 1e-12);
    let w = Interaction::Incongruent.wanted(1.0) - REF_CENTRE;
    assert!((w + (theta_net(1.0) - REF_CENTRE)).abs() < 1e-12);
}

#[test]
fn demo_writes_figures_and_the_push_makes_the_elbow_compliant() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_control_demo(dir.path(), 7).unwrap();
    assert_eq!(s.len(), 2);
    for c in &s {
        assert!(c.png.exists() && c.svg.exists() && c.csv.exists());
        let rows = std::fs::read_to_string(&c.csv).unwrap().lines().count();
        assert_eq!(rows, 1 + (DURATION_S * 100.0) as usize);
        // No person: tracks and stays below the threshold.
        assert!(c.rms_free < 0.05, "{:?}: rms {}", c.interaction, c.rms_free);
        assert!(c.max_tau_ext_free < 0.5, "{:?}", c.interaction);
        assert!(
            c.compliant_share > 0.1,
            "{:?}: {}",
            c.interaction,
            c.compliant_share
        );
    }
    for c in &s {
        // The estimate sees the person's torque (filter lag aside).
        assert!(
            c.estimate_rms_error_held < 0.1,
            "{:?}: {}",
            c.interaction,
            c.estimate_rms_error_held
        );
        assert!(c.mean_human_torque > 0.3, "{:?}", c.interaction);
    }
    // Opposing the motion moves the elbow much further off its reference.
    let (con, inc) = (&s[0], &s[1]);
    assert!(inc.max_deviation_held > 2.0 * con.max_deviation_held);
}
