//! The 1 kHz plant: holding, tracking, external-torque recovery, limits, errors.

#![allow(clippy::needless_range_loop)]

use torobo_model::plant::{Plant, PlantConfig};
use torobo_model::RobotDescription;

/// The Torobo's plant configuration (its description's).
fn torobo_plant() -> PlantConfig {
    RobotDescription::torobo().plant().clone()
}
use torobo_model::{ExtForce, Model, PlantError, V3};

fn held_posture() -> Vec<f64> {
    let mut q = vec![0.0; 16];
    // arms in front, elbows bent
    for arm in [0, 6] {
        q[arm] = 0.6;
        q[arm + 1] = 0.9;
        q[arm + 3] = 0.8;
        q[arm + 5] = 0.2;
    }
    q
}

/// Run `ticks` ticks, re-sending the same target each controller period.
fn run(plant: &mut Plant, target: &[f64], ticks: usize, w: &[ExtForce]) {
    for k in 0..ticks {
        if k % 10 == 0 {
            plant.set_target(target).unwrap();
        }
        plant.step(w).unwrap();
    }
}

/// Mean of tau_hat - tau_act(theta_hat, 0, 0) over `ticks` ticks.
fn mean_ext(plant: &mut Plant, target: &[f64], ticks: usize, w: &[ExtForce]) -> Vec<f64> {
    let mut acc = vec![0.0; 16];
    for k in 0..ticks {
        if k % 10 == 0 {
            plant.set_target(target).unwrap();
        }
        plant.step(w).unwrap();
        let (th, tau) = plant.sensed();
        let (th, tau) = (th.to_vec(), tau.to_vec());
        let act = plant.tau_act(&th, &[0.0; 16], &[0.0; 16]).to_vec();
        for j in 0..16 {
            acc[j] += (tau[j] - act[j]) / ticks as f64;
        }
    }
    acc
}

#[test]
fn holds_a_posture_and_tracks_a_target() {
    let mut plant = Plant::torobo();
    let q0 = held_posture();
    plant.reset(&q0).unwrap();
    run(&mut plant, &q0, 1000, &[]);
    for j in 0..16 {
        assert!(
            (plant.q()[j] - q0[j]).abs() < 0.01,
            "hold joint {j}: {}",
            plant.q()[j]
        );
        assert!(
            plant.v()[j].abs() < 5e-3,
            "joint {j} velocity {}",
            plant.v()[j]
        );
    }
    // a 0.2 rad move of every arm joint, sent as a stream of small targets (controller style)
    let goal: Vec<f64> = q0
        .iter()
        .enumerate()
        .map(|(j, q)| if j < 12 { q + 0.2 } else { *q })
        .collect();
    for k in 0..100 {
        let s = (k + 1) as f64 / 100.0;
        let t: Vec<f64> = q0.iter().zip(&goal).map(|(a, b)| a + s * (b - a)).collect();
        plant.set_target(&t).unwrap();
        for _ in 0..10 {
            plant.step(&[]).unwrap();
        }
    }
    run(&mut plant, &goal, 500, &[]);
    for j in 0..16 {
        assert!(
            (plant.q()[j] - goal[j]).abs() < 0.01,
            "track joint {j}: {} vs {}",
            plant.q()[j],
            goal[j]
        );
    }
    assert!((plant.time() - 2.5).abs() < 1e-9);
}

#[test]
fn external_force_at_left_wrist_is_recovered() {
    let mut plant = Plant::torobo();
    let q0 = held_posture();
    plant.reset(&q0).unwrap();
    run(&mut plant, &q0, 1500, &[]);
    // the floor: the estimate without a force (model error + noise)
    let floor = mean_ext(&mut plant, &q0, 500, &[]);
    let flange = plant.model().frame("left_arm/flange").unwrap();
    let f = ExtForce::at_point(flange, V3::zeros(), V3::new(12.0, -6.0, -25.0));
    run(&mut plant, &q0, 1500, &[f]);
    let est = mean_ext(&mut plant, &q0, 500, &[f]);
    let jac = plant.frame_jacobian(flange, &V3::zeros()).clone();
    let fw = nalgebra::Vector6::new(12.0, -6.0, -25.0, 0.0, 0.0, 0.0);
    let jtf = jac.transpose() * fw;
    let mut worst: f64 = 0.0;
    for j in 0..6 {
        let err = (est[j] - jtf[j]).abs();
        let bound = 0.05 * jtf[j].abs() + floor[j].abs() + 0.02;
        println!(
            "joint {j}: J^T F {:+.3}, estimate {:+.3}, floor {:+.3}, error {:.3} (bound {:.3})",
            jtf[j], est[j], floor[j], err, bound
        );
        assert!(
            err <= bound,
            "joint {j}: J^T F {} vs estimate {}",
            jtf[j],
            est[j]
        );
        worst = worst.max(jtf[j].abs());
    }
    assert!(
        worst > 5.0,
        "the test force should load the arm ({worst} N m)"
    );
    // the right arm does not feel the push
    for j in 6..12 {
        assert!((est[j] - floor[j]).abs() < 0.1, "right joint {j}");
    }
}

#[test]
fn sensed_torque_is_reaction_of_transmitted_torque_plus_noise() {
    let cfg = PlantConfig {
        seed: 7,
        ..torobo_plant()
    };
    let mut plant = Plant::new(Model::torobo(), cfg).unwrap();
    let q0 = held_posture();
    plant.reset(&q0).unwrap();
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let n = 2000;
    for _ in 0..n {
        plant.step(&[]).unwrap();
        let e = plant.sensed().1[1] + plant.transmitted_torque()[1];
        sum += e;
        sum2 += e * e;
    }
    let mean = sum / n as f64;
    let std = (sum2 / n as f64 - mean * mean).sqrt();
    assert!(mean.abs() < 0.01, "noise mean {mean}");
    assert!((std - 0.05).abs() < 0.005, "noise std {std}");
    // same seed, same readings
    let mut a = Plant::new(
        Model::torobo(),
        PlantConfig {
            seed: 3,
            ..torobo_plant()
        },
    )
    .unwrap();
    let mut b = Plant::new(
        Model::torobo(),
        PlantConfig {
            seed: 3,
            ..torobo_plant()
        },
    )
    .unwrap();
    for _ in 0..50 {
        a.step(&[]).unwrap();
        b.step(&[]).unwrap();
    }
    assert_eq!(a.sensed().1, b.sensed().1);
}

#[test]
fn encoders_coarser_than_a_degree_or_fractional_are_refused() {
    // Issue 24 (leftover): encoder_counts_per_rev = 1 (a quantum of 2 pi) was accepted.
    for counts in [1.0, 359.0, 1000.5, 2e12] {
        let cfg = PlantConfig {
            encoder_counts_per_rev: counts,
            ..torobo_plant()
        };
        let e = cfg.validate(16).unwrap_err().to_string();
        assert!(e.contains("`encoder_counts_per_rev`"), "{counts}: {e}");
    }
    let cfg = PlantConfig {
        encoder_counts_per_rev: 360.0,
        ..torobo_plant()
    };
    cfg.validate(16).unwrap();
}

#[test]
fn encoders_are_quantised() {
    let mut plant = Plant::torobo();
    let q0 = held_posture();
    plant.reset(&q0).unwrap();
    run(&mut plant, &q0, 100, &[]);
    let quantum = plant.encoder_quantum();
    assert!((quantum - 2.0 * std::f64::consts::PI / 524288.0).abs() < 1e-15);
    let (th, _) = plant.sensed();
    for j in 0..16 {
        let counts = th[j] / quantum;
        assert!((counts - counts.round()).abs() < 1e-6);
        assert!((th[j] - plant.q()[j]).abs() <= 0.5 * quantum + 1e-15);
    }
}

#[test]
fn joint_limits_and_torque_limits_hold() {
    let mut plant = Plant::torobo();
    let q0 = held_posture();
    plant.reset(&q0).unwrap();
    // a hard push on the left elbow toward its lower limit, beyond the motor's torque
    let link4 = plant.model().frame("left_arm/link_4").unwrap();
    let w = ExtForce {
        frame: link4,
        point: V3::zeros(),
        force: V3::zeros(),
        torque: V3::new(40.0, 0.0, 0.0),
    };
    let mut target = q0.clone();
    target[3] = -5.0; // clamped to the limit
    for k in 0..2000 {
        if k % 10 == 0 {
            plant.set_target(&target).unwrap();
        }
        plant.step(&[w]).unwrap();
        for j in 0..16 {
            let m = plant.model();
            assert!(
                plant.q()[j] >= m.q_min()[j] && plant.q()[j] <= m.q_max()[j],
                "joint {j} out of limits"
            );
            assert!(plant.motor_torque()[j].abs() <= m.tau_max()[j] + 1e-12);
        }
    }
    assert!((plant.target()[3] - plant.model().q_min()[3]).abs() < 1e-12);
    assert!(
        (plant.q()[3] - plant.model().q_min()[3]).abs() < 1e-6,
        "elbow at its limit: {}",
        plant.q()[3]
    );
}

#[test]
fn bad_inputs_are_errors() {
    let mut plant = Plant::torobo();
    assert!(matches!(
        plant.set_target(&[0.0; 3]),
        Err(PlantError::Length {
            expected: 16,
            got: 3,
            ..
        })
    ));
    let mut t = vec![0.0; 16];
    t[4] = f64::NAN;
    assert!(matches!(
        plant.set_target(&t),
        Err(PlantError::NonFinite { index: 4, .. })
    ));
    assert!(plant.reset(&[0.0; 15]).is_err());
    let nowhere = ExtForce::at_point(torobo_model::FrameId(9999), V3::zeros(), V3::zeros());
    let e = plant.step(&[nowhere]).unwrap_err();
    assert_eq!(
        e,
        PlantError::UnknownFrame {
            what: "step wrench",
            index: 9999
        }
    );
    assert_eq!(e.to_string(), "step wrench: unknown frame #9999");
    let cfg = PlantConfig {
        viscous: vec![0.1; 3],
        ..torobo_plant()
    };
    match Plant::new(Model::torobo(), cfg) {
        Err(PlantError::Config(e)) => {
            assert_eq!(e.key, "viscous");
            assert_eq!(
                e.to_string(),
                "`viscous` = 3 values, the robot `torobo` has 16 joints: must have one value per joint \
                 (the robot's description gives them)"
            );
        }
        other => panic!("{:?}", other.err()),
    }
    let cfg = PlantConfig {
        dt: 0.0,
        ..torobo_plant()
    };
    assert_eq!(
        Plant::new(Model::torobo(), cfg).err().unwrap().to_string(),
        "plant config: `dt` = 0: must be finite and > 0"
    );
    let mut cfg = torobo_plant();
    cfg.coulomb[5] = -0.1;
    assert_eq!(
        cfg.validate(16).unwrap_err(),
        PlantError::Config(hri_common::ConfigError::new(
            "coulomb[5]",
            -0.1,
            "must be finite and >= 0"
        ))
    );
}

#[test]
fn config_round_trips_through_toml() {
    let cfg = torobo_plant();
    let text = toml::to_string(&cfg).unwrap();
    let back: PlantConfig = toml::from_str(&text).unwrap();
    assert_eq!(cfg, back);
    let partial: PlantConfig = toml::from_str("seed = 5\nservo_bandwidth_hz = 8.0\n").unwrap();
    assert_eq!(partial.seed, 5);
    assert!(
        partial.viscous.is_empty(),
        "the defaults carry no robot's per-joint values"
    );
    assert!(Plant::new(Model::torobo(), partial).is_err());
}

/// Random targets across the joint ranges (sent as a controller would: small steps every 10 ms)
/// and random wrist forces: the plant stays finite, inside its limits, and follows.
#[test]
fn random_targets_and_pushes_stay_stable() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut plant = Plant::torobo();
    let (lo, hi) = (
        plant.model().q_min().to_vec(),
        plant.model().q_max().to_vec(),
    );
    let frames = [
        plant.model().frame("left_arm/flange").unwrap(),
        plant.model().frame("right_arm/flange").unwrap(),
    ];
    let mut cmd = vec![0.0; 16];
    let mut worst_lag: f64 = 0.0;
    for _segment in 0..8 {
        let goal: Vec<f64> = (0..16)
            .map(|j| {
                let (a, b) = (lo[j].max(-2.5), hi[j].min(2.5));
                a + 0.1 * (b - a) + rng.random::<f64>() * 0.8 * (b - a)
            })
            .collect();
        let f: Vec<V3> = (0..2)
            .map(|_| {
                V3::new(
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-20.0..20.0),
                )
            })
            .collect();
        let w = [
            ExtForce::at_point(frames[0], V3::zeros(), f[0]),
            ExtForce::at_point(frames[1], V3::zeros(), f[1]),
        ];
        for k in 0..150 {
            // at most 0.02 rad per controller period (2 rad/s)
            for j in 0..16 {
                cmd[j] += (goal[j] - cmd[j]).clamp(-0.02, 0.02);
            }
            plant.set_target(&cmd).unwrap();
            for _ in 0..10 {
                plant.step(if k < 75 { &w } else { &[] }).unwrap();
            }
        }
        for j in 0..16 {
            assert!(plant.q()[j] >= lo[j] && plant.q()[j] <= hi[j]);
            let lag = (plant.q()[j] - cmd[j]).abs();
            if lag > 0.01 {
                println!(
                    "joint {j}: q {:.4} cmd {:.4} goal {:.4}",
                    plant.q()[j],
                    cmd[j],
                    goal[j]
                );
            }
            worst_lag = worst_lag.max(lag);
        }
    }
    println!("worst final tracking error {worst_lag:.4} rad");
    assert!(worst_lag < 0.02, "worst final tracking error {worst_lag}");
}

#[test]
fn servo_gains_follow_the_effective_inertia() {
    let mut plant = Plant::torobo();
    plant.reset(&[0.0; 16]).unwrap();
    let m = torobo_model::crba(
        plant.controller_model(),
        &mut torobo_model::Data::new(plant.controller_model()),
        &[0.0; 16],
    )
    .clone();
    let minv = m.clone().try_inverse().unwrap();
    let w = 2.0 * std::f64::consts::PI * plant.config().servo_bandwidth_hz;
    let (kp, kd) = plant.servo_gains();
    for j in 0..16 {
        let meff = 1.0 / minv[(j, j)];
        assert!((kp[j] - meff * w * w).abs() < 1e-9 * kp[j], "kp {j}");
        assert!((kd[j] - 2.0 * meff * w).abs() < 1e-9 * kd[j], "kd {j}");
        assert!(meff <= m[(j, j)] + 1e-15);
    }
}

#[test]
fn perturbed_models_are_physical_for_any_relative_size() {
    // Issue 13, item 11: perturbed(inf, _) panicked, perturbed(2.0, _) gave negative masses.
    let m = Model::torobo();
    for rel in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 2.0, -7.0, 1e300] {
        let p = m.perturbed(rel, 3);
        for j in 0..p.nq() {
            let (a, b) = (p.body_mass(j), m.body_mass(j));
            assert!(a > 0.0 && a.is_finite(), "rel {rel}: body {j} mass {a}");
            assert!(
                a >= 0.5 * b && a <= 1.5 * b,
                "rel {rel}: body {j} mass {a} vs {b}"
            );
        }
        let mut d = torobo_model::Data::new(&p);
        let mass = torobo_model::crba(&p, &mut d, &held_posture()).clone();
        assert!(
            mass.cholesky().is_some(),
            "rel {rel}: mass matrix not positive definite"
        );
    }
    assert_eq!(m.perturbed(f64::NAN, 3).total_mass(), m.total_mass());
    // the valid range is unchanged
    assert_eq!(
        m.perturbed(0.03, 3).total_mass(),
        m.perturbed(-0.03, 3).total_mass()
    );
}

#[test]
fn a_huge_push_is_reported_as_velocity_limit_excess() {
    // Issue 13, item 11: a 1e6 N wrench reached 890x the velocity limit without a word.
    let mut plant = Plant::torobo();
    let q0 = held_posture();
    plant.reset(&q0).unwrap();
    run(&mut plant, &q0, 100, &[]);
    assert_eq!(
        plant.velocity_excess().ticks,
        0,
        "normal holding is within the limits"
    );
    let flange = plant.model().frame("left_arm/flange").unwrap();
    let f = ExtForce::at_point(flange, V3::zeros(), V3::new(1e6, 0.0, 0.0));
    let _ = (0..50).try_for_each(|_| plant.step(&[f]));
    let x = plant.velocity_excess();
    assert!(x.ticks > 0 && x.worst_ratio > 1.0, "{x:?}");
    assert!(x.worst_joint < 6, "a left-arm joint: {x:?}");
    plant.reset(&q0).unwrap();
    assert_eq!(plant.velocity_excess(), Default::default());
}
