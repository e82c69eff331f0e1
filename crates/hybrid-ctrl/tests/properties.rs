//! Property tests of the safety invariants over random gains, states and inputs (spec 5.6).

use hybrid_ctrl::{
    Controller, ControllerConfig, JointMode, RobotMode, TickInput, N_JOINTS, N_LEARNED, THETA_SANE,
};
use proptest::prelude::*;

fn per_joint(lo: f64, hi: f64) -> impl Strategy<Value = [f64; N_LEARNED]> {
    prop::array::uniform12(lo..=hi)
}

prop_compose! {
    fn config()(
        cutoff in 0.5..20.0f64,
        calibration_ticks in 0u32..6,
        tau_th in per_joint(0.05, 3.0),
        tau_th_teach in per_joint(0.05, 3.0),
        hysteresis in prop_oneof![Just([0.0; N_LEARNED]), per_joint(0.0, 1.0)],
        dwell_ticks in prop_oneof![Just(0u32), 0u32..4],
        eta_min in per_joint(0.0, 1.0),
        frac in per_joint(0.0, 1.0),
        e_c in per_joint(0.01, 1.0),
        eta_p in per_joint(0.0, 0.1),
        eta_i in prop_oneof![Just([0.0; N_LEARNED]), per_joint(0.0, 0.05)],
        u_max in per_joint(0.0, 0.05),
        eta_n in per_joint(0.0, 1.0),
        s_max in per_joint(0.0, 0.5),
        delta in per_joint(1e-4, 0.1),
        held_delta in 1e-4..0.1f64,
    ) -> ControllerConfig {
        let mut eta_max = [0.0; N_LEARNED];
        for j in 0..N_LEARNED {
            eta_max[j] = eta_min[j] + (1.0 - eta_min[j]) * frac[j];
        }
        ControllerConfig {
            tick_rate_hz: 100.0,
            filter_cutoff_hz: cutoff,
            calibration_ticks,
            tau_th,
            tau_th_teach,
            hysteresis,
            dwell_ticks,
            eta_min,
            eta_max,
            e_c,
            eta_p,
            eta_i,
            u_max,
            eta_n,
            s_max,
            delta,
            held_reference: [0.0; 4],
            held_delta,
        }
    }
}

/// A value that is usually in range but sometimes NaN, infinite or absurdly large.
fn sensed(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        40 => lo..=hi,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1.0e300),
    ]
}

prop_compose! {
    fn tick_input()(
        theta_net in prop::array::uniform12(sensed(-3.0, 4.5)),
        theta_hat in prop::array::uniform16(sensed(-3.5, 5.0)),
        tau_hat in prop::array::uniform16(sensed(-30.0, 30.0)),
        tau_act in prop::array::uniform16(sensed(-30.0, 30.0)),
    ) -> TickInput {
        TickInput { theta_net, theta_hat, tau_hat, tau_act }
    }
}

fn delta_of(cfg: &ControllerConfig, j: usize) -> f64 {
    if j < N_LEARNED {
        cfg.delta[j]
    } else {
        cfg.held_delta
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn safety_invariants_hold(
        cfg in config(),
        teach in any::<bool>(),
        inputs in prop::collection::vec(tick_input(), 1..40),
    ) {
        let (lo, hi) = torobo_model::joints::limits_rad();
        let mut ctrl = Controller::new(cfg.clone(), lo, hi).unwrap();
        if teach {
            ctrl.set_robot_mode(RobotMode::Teach);
        }
        let mut prev_mode = [JointMode::Calibrating; N_JOINTS];
        for input in &inputs {
            let out = ctrl.tick(input).clone();
            for j in 0..N_JOINTS {
                let t = out.theta_star[j];
                let th = input.theta_hat[j];
                // Targets are finite and inside the limits, whatever the input.
                prop_assert!(t.is_finite(), "joint {j}: target {t}");
                prop_assert!(t >= lo[j] && t <= hi[j], "joint {j}: {t} outside [{}, {}]", lo[j], hi[j]);
                prop_assert!(out.tau_ext_hat[j].is_finite());
                // Every correction is at most delta (when theta_hat is usable and near the limits).
                let d = delta_of(&cfg, j);
                if th.is_finite() && th.abs() <= THETA_SANE && th >= lo[j] - d && th <= hi[j] + d {
                    prop_assert!((t - th).abs() <= d * (1.0 + 1e-12) + 1e-15,
                        "joint {j}: correction {} > delta {d}", t - th);
                }
                if j < N_LEARNED {
                    // The anti-windup term never exceeds u_max.
                    prop_assert!(out.u_int[j].abs() <= cfg.u_max[j] * (1.0 + 1e-12));
                    // A joint below threshold is never compliant.
                    let th_sw = if teach { cfg.tau_th_teach[j] } else { cfg.tau_th[j] };
                    if out.tau_ext_hat[j].abs() <= th_sw {
                        prop_assert!(out.mode[j] != JointMode::Compliant, "joint {j} below threshold");
                    }
                    // The integral is zero outside compliance, and restarts from zero on re-entry.
                    if out.mode[j] != JointMode::Compliant {
                        prop_assert_eq!(out.u_int[j], 0.0);
                    } else if prev_mode[j] != JointMode::Compliant {
                        let first = (cfg.eta_i[j] * out.tau_ext_hat[j]).clamp(-cfg.u_max[j], cfg.u_max[j]);
                        prop_assert!((out.u_int[j] - first).abs() <= 1e-15 + 1e-12 * first.abs(),
                            "joint {j}: u_int {} after re-entry, expected {first}", out.u_int[j]);
                    }
                }
            }
            prev_mode = out.mode;
        }
    }

    #[test]
    fn controller_is_deterministic(
        cfg in config(),
        inputs in prop::collection::vec(tick_input(), 1..30),
    ) {
        let (lo, hi) = torobo_model::joints::limits_rad();
        let mut a = Controller::new(cfg.clone(), lo, hi).unwrap();
        let mut b = Controller::new(cfg, lo, hi).unwrap();
        for input in &inputs {
            let oa = a.tick(input).clone();
            let ob = b.tick(input);
            for j in 0..N_JOINTS {
                prop_assert_eq!(oa.theta_star[j].to_bits(), ob.theta_star[j].to_bits());
                prop_assert_eq!(oa.tau_ext_hat[j].to_bits(), ob.tau_ext_hat[j].to_bits());
            }
            prop_assert_eq!(&oa.mode, &ob.mode);
            prop_assert_eq!(&oa.faults, &ob.faults);
        }
        // A reset controller replays the same sequence bit for bit.
        a.reset(None).unwrap();
        let mut c = Controller::new(a.config().clone(), lo, hi).unwrap();
        for input in &inputs {
            let oa = a.tick(input).clone();
            prop_assert_eq!(&oa, c.tick(input));
        }
    }
}
