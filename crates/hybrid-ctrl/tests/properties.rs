//! Property tests of the safety invariants over random gains, states and inputs (spec 5.6).

use hybrid_ctrl::{Controller, ControllerConfig, JointMode, RobotMode, TickInput, THETA_SANE};
use proptest::prelude::*;

/// A robot the properties run on: limits and learned joints (q indices, network order).
#[derive(Clone, Debug)]
struct Robot {
    lo: Vec<f64>,
    hi: Vec<f64>,
    learned: Vec<usize>,
}

impl Robot {
    /// The Torobo: 16 joints, 12 learned (NRL's limits).
    fn torobo() -> Robot {
        let (lo, hi) = torobo_model::joints::limits_rad();
        let learned = torobo_model::RobotDescription::torobo().learned_indices();
        Robot {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            learned,
        }
    }

    /// A 7-joint arm (the Panda's limits, rounded), every joint learned.
    fn arm7() -> Robot {
        Robot {
            lo: vec![-2.9, -1.76, -2.9, -3.07, -2.9, -0.02, -2.9],
            hi: vec![2.9, 1.76, 2.9, -0.07, 2.9, 3.75, 2.9],
            learned: (0..7).collect(),
        }
    }

    /// 7 joints of which 5 are learned, in an order that is not q's: joints 0 and 4 are held.
    fn mixed7() -> Robot {
        Robot {
            learned: vec![6, 1, 2, 3, 5],
            ..Robot::arm7()
        }
    }

    fn n(&self) -> usize {
        self.lo.len()
    }

    fn nl(&self) -> usize {
        self.learned.len()
    }

    /// Learned index of q index `j`.
    fn k(&self, j: usize) -> Option<usize> {
        self.learned.iter().position(|&l| l == j)
    }
}

fn per_joint(n: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(lo..=hi, n)
}

fn config(nl: usize) -> impl Strategy<Value = ControllerConfig> {
    (
        (
            0.5..20.0f64,
            0u32..6,
            per_joint(nl, 0.05, 3.0),
            per_joint(nl, 0.05, 3.0),
        ),
        (
            prop_oneof![Just(vec![0.0; nl]), per_joint(nl, 0.0, 1.0)],
            prop_oneof![Just(0u32), 0u32..4],
            per_joint(nl, 0.0, 1.0),
            per_joint(nl, 0.0, 1.0),
            per_joint(nl, 0.01, 1.0),
        ),
        (
            per_joint(nl, 0.0, 0.1),
            prop_oneof![Just(vec![0.0; nl]), per_joint(nl, 0.0, 0.05)],
            per_joint(nl, 0.0, 0.05),
            per_joint(nl, 0.0, 1.0),
            per_joint(nl, 0.0, 0.5),
            per_joint(nl, 1e-4, 0.1),
            1e-4..0.1f64,
        ),
    )
        .prop_map(
            |(
                (cutoff, calibration_ticks, tau_th, tau_th_teach),
                (hysteresis, dwell_ticks, eta_min, frac, e_c),
                (eta_p, eta_i, u_max, eta_n, s_max, delta, held_delta),
            )| {
                let eta_max = eta_min
                    .iter()
                    .zip(&frac)
                    .map(|(m, f)| m + (1.0 - m) * f)
                    .collect();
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
                    held_reference: vec![0.0],
                    held_delta,
                }
            },
        )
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

fn tick_input(nl: usize, n: usize) -> impl Strategy<Value = TickInput> {
    (
        prop::collection::vec(sensed(-3.0, 4.5), nl),
        prop::collection::vec(sensed(-3.5, 5.0), n),
        prop::collection::vec(sensed(-30.0, 30.0), n),
        prop::collection::vec(sensed(-30.0, 30.0), n),
    )
        .prop_map(|(theta_net, theta_hat, tau_hat, tau_act)| TickInput {
            theta_net,
            theta_hat,
            tau_hat,
            tau_act,
        })
}

/// A robot, a configuration for it and a sequence of inputs of `len` ticks.
fn case(
    len: std::ops::Range<usize>,
) -> impl Strategy<Value = (Robot, ControllerConfig, Vec<TickInput>)> {
    prop_oneof![
        Just(Robot::torobo()),
        Just(Robot::arm7()),
        Just(Robot::mixed7())
    ]
    .prop_flat_map(move |r| {
        let (nl, n) = (r.nl(), r.n());
        (
            Just(r),
            config(nl),
            prop::collection::vec(tick_input(nl, n), len.clone()),
        )
    })
}

/// Property one: the safety invariants of spec 5.6 on `robot`.
fn check_safety(
    robot: &Robot,
    cfg: &ControllerConfig,
    teach: bool,
    inputs: &[TickInput],
) -> Result<(), TestCaseError> {
    let (lo, hi) = (&robot.lo, &robot.hi);
    let mut ctrl = Controller::new(cfg.clone(), lo, hi, &robot.learned).unwrap();
    let cfg = ctrl.config().clone();
    if teach {
        ctrl.set_robot_mode(RobotMode::Teach);
    }
    let mut prev_mode = vec![JointMode::Calibrating; robot.n()];
    for input in inputs {
        let out = ctrl.tick(input).clone();
        for j in 0..robot.n() {
            let t = out.theta_star[j];
            let th = input.theta_hat[j];
            // Targets are finite and inside the limits, whatever the input.
            prop_assert!(t.is_finite(), "joint {j}: target {t}");
            prop_assert!(
                t >= lo[j] && t <= hi[j],
                "joint {j}: {t} outside [{}, {}]",
                lo[j],
                hi[j]
            );
            prop_assert!(out.tau_ext_hat[j].is_finite());
            // Every correction is at most delta (when theta_hat is usable and near the limits).
            let d = robot.k(j).map_or(cfg.held_delta, |k| cfg.delta[k]);
            if th.is_finite() && th.abs() <= THETA_SANE && th >= lo[j] - d && th <= hi[j] + d {
                prop_assert!(
                    (t - th).abs() <= d * (1.0 + 1e-12) + 1e-15,
                    "joint {j}: correction {} > delta {d}",
                    t - th
                );
            }
            let Some(k) = robot.k(j) else {
                prop_assert!(matches!(
                    out.mode[j],
                    JointMode::Held | JointMode::Calibrating | JointMode::Fault
                ));
                continue;
            };
            // The anti-windup term never exceeds u_max.
            prop_assert!(out.u_int[j].abs() <= cfg.u_max[k] * (1.0 + 1e-12));
            // A joint below threshold is never compliant.
            let th_sw = if teach {
                cfg.tau_th_teach[k]
            } else {
                cfg.tau_th[k]
            };
            if out.tau_ext_hat[j].abs() <= th_sw {
                prop_assert!(
                    out.mode[j] != JointMode::Compliant,
                    "joint {j} below threshold"
                );
            }
            // The integral is zero outside compliance, and restarts from zero on re-entry.
            if out.mode[j] != JointMode::Compliant {
                prop_assert_eq!(out.u_int[j], 0.0);
            } else if prev_mode[j] != JointMode::Compliant {
                let first = (cfg.eta_i[k] * out.tau_ext_hat[j]).clamp(-cfg.u_max[k], cfg.u_max[k]);
                prop_assert!(
                    (out.u_int[j] - first).abs() <= 1e-15 + 1e-12 * first.abs(),
                    "joint {j}: u_int {} after re-entry, expected {first}",
                    out.u_int[j]
                );
            }
        }
        prev_mode = out.mode;
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Over the Torobo (16 joints, 12 learned) and two 7-joint arms (all learned; 5 learned
    /// out of q order).
    #[test]
    fn safety_invariants_hold(
        (robot, cfg, inputs) in case(1..40),
        teach in any::<bool>(),
    ) {
        check_safety(&robot, &cfg, teach, &inputs)?;
    }

    #[test]
    fn controller_is_deterministic((robot, cfg, inputs) in case(1..30)) {
        let (lo, hi, learned) = (&robot.lo, &robot.hi, &robot.learned);
        let mut a = Controller::new(cfg.clone(), lo, hi, learned).unwrap();
        let mut b = Controller::new(cfg, lo, hi, learned).unwrap();
        for input in &inputs {
            let oa = a.tick(input).clone();
            let ob = b.tick(input);
            for j in 0..robot.n() {
                prop_assert_eq!(oa.theta_star[j].to_bits(), ob.theta_star[j].to_bits());
                prop_assert_eq!(oa.tau_ext_hat[j].to_bits(), ob.tau_ext_hat[j].to_bits());
            }
            prop_assert_eq!(&oa.mode, &ob.mode);
            prop_assert_eq!(&oa.faults, &ob.faults);
        }
        // A reset controller replays the same sequence bit for bit.
        a.reset(None).unwrap();
        let mut c = Controller::new(a.config().clone(), lo, hi, learned).unwrap();
        for input in &inputs {
            let oa = a.tick(input).clone();
            prop_assert_eq!(&oa, c.tick(input));
        }
    }
}

/// Both robot sizes are drawn (the property above is not only run on one of them).
#[test]
fn cases_cover_both_joint_counts() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let mut sizes = std::collections::BTreeSet::new();
    for _ in 0..50 {
        let (robot, _, inputs) = case(1..3).new_tree(&mut runner).unwrap().current();
        assert_eq!(inputs[0].theta_hat.len(), robot.n());
        sizes.insert((robot.n(), robot.nl()));
    }
    assert_eq!(
        sizes.into_iter().collect::<Vec<_>>(),
        [(7, 5), (7, 7), (16, 12)]
    );
}
