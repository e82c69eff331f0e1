//! Behaviour of the controller against an ideal plant (theta_hat = last theta*).

mod common;

use common::{controller, N_JOINTS, N_LEARNED, RIGHT_ELBOW};
use hybrid_ctrl::{
    Controller, ControllerConfig, CtrlError, Fault, JointMode, RobotMode, TickInput,
};

fn no_calibration() -> ControllerConfig {
    ControllerConfig {
        calibration_ticks: 0,
        ..common::torobo_cfg()
    }
}

/// Run `n` ticks feeding the targets back as the next measured angles.
fn run_ideal(ctrl: &mut Controller, input: &mut TickInput, n: usize) {
    for _ in 0..n {
        let out = ctrl.tick(input);
        input.theta_hat.copy_from_slice(&out.theta_star);
    }
}

#[test]
fn calibration_removes_the_offset_and_keeps_the_pose() {
    let cfg = common::torobo_cfg();
    let n = cfg.calibration_ticks as usize;
    let mut ctrl = controller(cfg);
    let mut input = common::input();
    input.theta_hat[3] = 0.4;
    input.theta_net[3] = 1.0;
    for j in 0..N_JOINTS {
        input.tau_hat[j] = 0.3 + 0.01 * j as f64;
    }
    for _ in 0..n {
        let out = ctrl.tick(&input);
        assert_eq!(out.mode[3], JointMode::Calibrating);
        assert_eq!(out.theta_star[3], 0.4, "the pose is held while calibrating");
        assert_eq!(out.tau_ext_hat[3], 0.0);
    }
    assert!(!ctrl.calibrating());
    assert!((ctrl.torque_offset()[5] - 0.35).abs() < 1e-12);
    for _ in 0..200 {
        let out = ctrl.tick(&input);
        assert!(out.tau_ext_hat.iter().all(|t| t.abs() < 1e-12));
        assert_eq!(out.mode[3], JointMode::Active);
    }
}

#[test]
fn estimate_of_a_constant_push_converges_with_the_filter_time_constant() {
    let cfg = no_calibration();
    let tc_ticks = (cfg.tick_rate_hz / (2.0 * std::f64::consts::PI * cfg.filter_cutoff_hz)).round();
    let mut ctrl = controller(cfg);
    let mut input = common::input();
    input.tau_hat[RIGHT_ELBOW] = 2.0;
    input.tau_act[RIGHT_ELBOW] = 1.5;
    let mut after_tc = 0.0;
    for k in 0..100 {
        let out = ctrl.tick(&input);
        if k + 1 == tc_ticks as usize {
            after_tc = out.tau_ext_hat[RIGHT_ELBOW];
        }
    }
    // Positive tau_hat - tau_act is a positive estimate (spec 5.1 sign).
    assert!((ctrl.output().tau_ext_hat[RIGHT_ELBOW] - 0.5).abs() < 1e-6);
    let frac = after_tc / 0.5;
    assert!(
        (0.55..0.72).contains(&frac),
        "one time constant reached {frac}"
    );
}

#[test]
fn push_above_threshold_yields_the_joint_and_others_track() {
    let mut ctrl = controller(no_calibration());
    let mut input = common::input();
    for j in 0..N_LEARNED {
        input.theta_net[j] = 0.2;
    }
    run_ideal(&mut ctrl, &mut input, 100);
    let before = input.theta_hat[RIGHT_ELBOW];
    input.tau_hat[RIGHT_ELBOW] = 1.5;
    run_ideal(&mut ctrl, &mut input, 50);
    let out = ctrl.output();
    assert_eq!(out.mode[RIGHT_ELBOW], JointMode::Compliant);
    assert!(
        input.theta_hat[RIGHT_ELBOW] > before + 0.1,
        "the pushed elbow yields"
    );
    for j in (0..N_LEARNED).filter(|&j| j != RIGHT_ELBOW) {
        assert_eq!(out.mode[j], JointMode::Active, "joint {j}");
        assert!(
            (input.theta_hat[j] - 0.2).abs() < 1e-6,
            "joint {j} keeps its target"
        );
    }
    assert!(
        out.u_int[RIGHT_ELBOW] > 0.0,
        "the integral builds up in the push direction"
    );
    input.tau_hat[RIGHT_ELBOW] = 0.0;
    for _ in 0..300 {
        let out = ctrl.tick(&input);
        if out.mode[RIGHT_ELBOW] == JointMode::Active {
            assert_eq!(out.u_int[RIGHT_ELBOW], 0.0);
        }
        input.theta_hat.copy_from_slice(&out.theta_star);
    }
    assert_eq!(ctrl.output().mode[RIGHT_ELBOW], JointMode::Active);
    assert!(
        (input.theta_hat[RIGHT_ELBOW] - 0.2).abs() < 1e-3,
        "back on the reference"
    );
}

#[test]
fn return_is_gentle_far_from_the_target() {
    let cfg = no_calibration();
    let (emin, delta) = (cfg.eta_min[RIGHT_ELBOW], cfg.delta[RIGHT_ELBOW]);
    let mut ctrl = controller(cfg);
    let mut input = common::input();
    input.theta_hat[RIGHT_ELBOW] = 1.0;
    let out = ctrl.tick(&input);
    let step = 1.0 - out.theta_star[RIGHT_ELBOW];
    assert!(
        (step - (emin * 1.0).min(delta)).abs() < 1e-12,
        "far away the gain is eta_min"
    );
}

#[test]
fn hysteresis_and_dwell_delay_the_entry() {
    let mut cfg = no_calibration();
    cfg.filter_cutoff_hz = 49.0;
    cfg.hysteresis[0] = 0.5;
    cfg.dwell_ticks = 3;
    let th = cfg.tau_th[0];
    let mut ctrl = controller(cfg);
    let mut input = common::input();
    input.tau_hat[0] = th + 0.3;
    run_ideal(&mut ctrl, &mut input, 50);
    assert_eq!(
        ctrl.output().mode[0],
        JointMode::Active,
        "inside the hysteresis band"
    );
    input.tau_hat[0] = th + 2.0;
    let mut entered = None;
    for k in 0..20 {
        let out = ctrl.tick(&input);
        if out.mode[0] == JointMode::Compliant && entered.is_none() {
            entered = Some(k);
        }
    }
    let k = entered.expect("enters compliance");
    assert!(k >= 3, "dwell of 3 ticks respected, entered at {k}");
    input.tau_hat[0] = th + 0.3;
    run_ideal(&mut ctrl, &mut input, 30);
    assert_eq!(
        ctrl.output().mode[0],
        JointMode::Compliant,
        "stays inside the band"
    );
}

#[test]
fn teach_mode_follows_pushes_and_holds_the_pose() {
    let mut ctrl = controller(no_calibration());
    ctrl.set_robot_mode(RobotMode::Teach);
    let mut input = TickInput {
        theta_net: vec![f64::NAN; N_LEARNED],
        ..common::input()
    };
    input.theta_hat[1] = 0.3;
    run_ideal(&mut ctrl, &mut input, 20);
    assert!(!ctrl.output().any_fault, "theta_net is not read in M_teach");
    assert_eq!(ctrl.output().mode[1], JointMode::Hold);
    assert_eq!(input.theta_hat[1], 0.3);
    input.tau_hat[1] = -1.5;
    run_ideal(&mut ctrl, &mut input, 40);
    assert_eq!(ctrl.output().mode[1], JointMode::Compliant);
    let pushed = input.theta_hat[1];
    assert!(pushed < 0.2, "the pushed joint moved down to {pushed}");
    input.tau_hat[1] = 0.0;
    run_ideal(&mut ctrl, &mut input, 20);
    let released = input.theta_hat[1];
    run_ideal(&mut ctrl, &mut input, 100);
    assert_eq!(ctrl.output().mode[1], JointMode::Hold);
    assert_eq!(input.theta_hat[1], released, "the released pose is kept");
    assert!((released - pushed).abs() < 0.05);
}

#[test]
fn torso_and_head_go_to_their_references() {
    let mut cfg = no_calibration();
    cfg.held_reference = vec![0.1, -0.05, 0.0, 0.2];
    let hd = cfg.held_delta;
    let mut ctrl = controller(cfg);
    let mut input = common::input();
    input.tau_hat[12] = 50.0;
    let out = ctrl.tick(&input);
    assert_eq!(out.mode[12], JointMode::Held);
    assert!(
        (out.theta_star[12] - hd).abs() < 1e-15,
        "held correction saturated"
    );
    run_ideal(&mut ctrl, &mut input, 100);
    assert_eq!(&input.theta_hat[12..], &[0.1, -0.05, 0.0, 0.2]);
}

#[test]
fn a_nan_sensor_holds_the_last_safe_target() {
    let mut ctrl = controller(no_calibration());
    let mut input = common::input();
    input.theta_net[4] = 0.5;
    run_ideal(&mut ctrl, &mut input, 10);
    let safe = ctrl.output().theta_star[4];
    input.theta_hat[4] = f64::NAN;
    input.tau_hat[5] = f64::INFINITY;
    let out = ctrl.tick(&input).clone();
    assert_eq!(out.theta_star[4], safe);
    assert_eq!(out.mode[4], JointMode::Fault);
    assert!(out.faults[4].contains(Fault::THETA_HAT));
    assert!(out.faults[5].contains(Fault::TAU_HAT));
    assert!(out.any_fault);
    assert!(out.faults[6].is_empty());
    assert_eq!(out.mode[6], JointMode::Active);
    assert_eq!(ctrl.fault_ticks()[4], 1);
    input.theta_hat[4] = safe;
    input.tau_hat[5] = 0.0;
    run_ideal(&mut ctrl, &mut input, 200);
    assert!(!ctrl.output().any_fault, "the joint recovers");
    assert!((input.theta_hat[4] - 0.5).abs() < 1e-3);
}

#[test]
fn the_first_tick_faulty_uses_the_reset_posture() {
    let mut ctrl = controller(common::torobo_cfg());
    let mut posture = [0.0; N_JOINTS];
    posture[2] = 0.7;
    ctrl.reset(Some(&posture)).unwrap();
    assert!(matches!(
        ctrl.reset(Some(&posture[..3])),
        Err(CtrlError::Length { .. })
    ));
    let mut input = common::input();
    input.theta_hat[2] = f64::NAN;
    assert_eq!(ctrl.tick(&input).theta_star[2], 0.7);
    posture[2] = f64::NAN;
    assert!(matches!(
        ctrl.reset(Some(&posture)),
        Err(CtrlError::NonFinitePosture { joint: 2, .. })
    ));
}

#[test]
fn bad_limits_and_references_are_rejected() {
    let (mut lo, hi) = torobo_model::joints::limits_rad();
    lo[7] = hi[7];
    let learned = common::learned();
    let e = Controller::new(common::torobo_cfg(), &lo, &hi, &learned).unwrap_err();
    assert!(e.to_string().contains("joint 7"), "{e}");
    let (lo, hi) = torobo_model::joints::limits_rad();
    let mut cfg = common::torobo_cfg();
    cfg.held_reference[1] = -1.0;
    let e = Controller::new(cfg, &lo, &hi, &learned)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("held_reference[1]") && e.contains("joint 13"),
        "{e}"
    );
    let e = Controller::new(common::torobo_cfg(), &lo, &hi[..15], &learned).unwrap_err();
    assert!(
        e.to_string()
            .contains("`limits_hi` has 15 values, expected 16"),
        "{e}"
    );
    for (bad, why) in [(vec![0, 16], "out of range"), (vec![3, 3], "listed twice")] {
        let e = Controller::new(common::torobo_cfg(), &lo, &hi, &bad).unwrap_err();
        assert!(matches!(e, CtrlError::LearnedJoint { index: 1, .. }), "{e}");
        assert!(e.to_string().contains(why), "{e}");
    }
    let e = Controller::new(common::torobo_cfg(), &lo, &hi, &learned[..7]).unwrap_err();
    assert!(
        e.to_string().contains("`tau_th` = 12 values for 7 joints"),
        "{e}"
    );
}

/// The held joints are those not learned, wherever they are in q: here joint 0 is held and
/// the network's first joint is q index 5.
#[test]
fn learned_joints_map_from_the_network_order() {
    let (lo, hi) = ([-2.0; 6], [2.0; 6]);
    let cfg = ControllerConfig {
        calibration_ticks: 0,
        held_reference: vec![0.5],
        ..ControllerConfig::default()
    };
    let mut ctrl = Controller::new(cfg, &lo, &hi, &[5, 1, 2, 3, 4]).unwrap();
    let mut input = ctrl.new_input();
    assert_eq!((input.theta_net.len(), input.theta_hat.len()), (5, 6));
    input.theta_net[0] = -0.4;
    input.theta_net[1] = 0.3;
    for _ in 0..400 {
        let out = ctrl.tick(&input);
        input.theta_hat.copy_from_slice(&out.theta_star);
    }
    let out = ctrl.output();
    assert_eq!(out.mode[0], JointMode::Held);
    assert!(
        (input.theta_hat[0] - 0.5).abs() < 1e-9,
        "held at its reference"
    );
    assert!(
        (input.theta_hat[5] + 0.4).abs() < 1e-3,
        "q 5 follows theta_net[0]"
    );
    assert!(
        (input.theta_hat[1] - 0.3).abs() < 1e-3,
        "q 1 follows theta_net[1]"
    );
    assert_eq!(ctrl.learned(), [5, 1, 2, 3, 4]);
}

#[test]
fn fill_checks_lengths() {
    let mut input = common::input();
    let e = input
        .fill(&[0.0; 12], &[0.0; 15], &[0.0; 16], &[0.0; 16])
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("`theta_hat` has 15 values, expected 16"),
        "{e}"
    );
    assert!(matches!(e, CtrlError::Length { .. }));
    input
        .fill(&[0.5; 12], &[0.1; 16], &[0.2; 16], &[0.3; 16])
        .unwrap();
    assert_eq!(input.theta_net[11], 0.5);
    assert_eq!(input.tau_act[15], 0.3);
}
