//! Consistency of the algorithms on random states (proptest), mirror symmetry, Jacobian against
//! finite differences, and energy conservation of free motion.

#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use torobo_model::{
    aba, crba, forward_kinematics, gravity_torque, kinetic_energy, point_jacobian,
    potential_energy, rnea, Data, ExtForce, Model, V3,
};

fn vec16(range: f64) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-range..range, 16)
}

fn scale(x: &[f64]) -> f64 {
    x.iter().fold(1.0f64, |m, v| m.max(v.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn aba_inverts_rnea(q in vec16(3.0), v in vec16(3.0), a in vec16(10.0)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let tau = rnea(&model, &mut data, &q, &v, &a, &[]).clone();
        let qdd = aba(&model, &mut data, &q, &v, tau.as_slice(), &[]).clone();
        for i in 0..16 {
            prop_assert!((qdd[i] - a[i]).abs() <= 1e-9 * scale(&a), "joint {i}: {} vs {}", qdd[i], a[i]);
        }
    }

    #[test]
    fn aba_inverts_rnea_with_external_forces(q in vec16(3.0), v in vec16(2.0), a in vec16(5.0),
                                            f in prop::collection::vec(-30.0..30.0f64, 9)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let fext = [
            ExtForce::at_point(model.frame("left_arm/flange").unwrap(), V3::new(0.01, 0.02, -0.03), V3::new(f[0], f[1], f[2])),
            ExtForce { frame: model.frame("right_arm/link_4").unwrap(), point: V3::new(0.0, -0.05, 0.0),
                       force: V3::new(f[3], f[4], f[5]), torque: V3::new(f[6], f[7], f[8]) * 0.1 },
        ];
        let tau = rnea(&model, &mut data, &q, &v, &a, &fext).clone();
        let qdd = aba(&model, &mut data, &q, &v, tau.as_slice(), &fext).clone();
        for i in 0..16 {
            prop_assert!((qdd[i] - a[i]).abs() <= 1e-9 * scale(&a), "joint {i}: {} vs {}", qdd[i], a[i]);
        }
    }

    #[test]
    fn crba_and_rnea_agree(q in vec16(3.0), v in vec16(3.0), a in vec16(10.0)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let m = crba(&model, &mut data, &q).clone();
        let h = rnea(&model, &mut data, &q, &v, &[0.0; 16], &[]).clone();
        let tau = rnea(&model, &mut data, &q, &v, &a, &[]).clone();
        let lhs = &m * DVector::from_column_slice(&a) + h;
        for i in 0..16 {
            prop_assert!((lhs[i] - tau[i]).abs() <= 1e-9 * scale(tau.as_slice()), "joint {i}");
        }
    }

    #[test]
    fn mass_matrix_symmetric_positive_definite(q in vec16(3.0)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let m: DMatrix<f64> = crba(&model, &mut data, &q).clone();
        prop_assert!((&m - m.transpose()).amax() == 0.0);
        let eig = m.symmetric_eigen().eigenvalues;
        prop_assert!(eig.min() > 1e-5, "min eigenvalue {}", eig.min());
    }

    #[test]
    fn gravity_is_rnea_at_rest(q in vec16(3.0)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let g = gravity_torque(&model, &mut data, &q).clone();
        let r = rnea(&model, &mut data, &q, &[0.0; 16], &[0.0; 16], &[]).clone();
        prop_assert!((g - r).amax() < 1e-12);
    }

    #[test]
    fn external_force_enters_as_jacobian_transpose(q in vec16(3.0), f in prop::collection::vec(-20.0..20.0f64, 6)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let frame = model.frame("left_arm/flange").unwrap();
        let p = V3::new(0.0, 0.03, 0.01);
        let e = ExtForce { frame, point: p, force: V3::new(f[0], f[1], f[2]), torque: V3::new(f[3], f[4], f[5]) };
        let without = rnea(&model, &mut data, &q, &[0.0; 16], &[0.0; 16], &[]).clone();
        let with = rnea(&model, &mut data, &q, &[0.0; 16], &[0.0; 16], &[e]).clone();
        let j = point_jacobian(&model, &mut data, &q, frame, &p).clone();
        let w = nalgebra::Vector6::new(f[0], f[1], f[2], f[3], f[4], f[5]);
        let jtf = j.transpose() * w;
        for i in 0..16 {
            prop_assert!((without[i] - with[i] - jtf[i]).abs() < 1e-9, "joint {i}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences(q in vec16(3.0), dir in vec16(1.0)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        for name in ["left_arm/flange", "right_arm/link_3", "torso_head/link_4"] {
            let frame = model.frame(name).unwrap();
            let p = V3::new(0.02, -0.01, 0.03);
            let j = point_jacobian(&model, &mut data, &q, frame, &p).clone();
            let h = 1e-6;
            let qp: Vec<f64> = q.iter().zip(&dir).map(|(a, d)| a + h * d).collect();
            let qm: Vec<f64> = q.iter().zip(&dir).map(|(a, d)| a - h * d).collect();
            forward_kinematics(&model, &mut data, &qp);
            let (xp, rp) = { let s = data.frame_se3(&model, frame); (s.transform_point(&p), s.rot) };
            forward_kinematics(&model, &mut data, &qm);
            let (xm, rm) = { let s = data.frame_se3(&model, frame); (s.transform_point(&p), s.rot) };
            let vel = (xp - xm) / (2.0 * h);
            // angular velocity from dR R^T (skew part)
            let dr = (rp - rm) / (2.0 * h);
            let wx = dr * rp.transpose();
            let omega = V3::new(wx[(2, 1)] - wx[(1, 2)], wx[(0, 2)] - wx[(2, 0)], wx[(1, 0)] - wx[(0, 1)]) * 0.5;
            let jd = &j * DVector::from_column_slice(&dir);
            for r in 0..3 {
                prop_assert!((jd[r] - vel[r]).abs() < 1e-6, "{name} linear {r}: {} vs {}", jd[r], vel[r]);
                prop_assert!((jd[r + 3] - omega[r]).abs() < 1e-6, "{name} angular {r}: {} vs {}", jd[r + 3], omega[r]);
            }
        }
    }

    #[test]
    fn arms_mirror_each_other(qa in prop::collection::vec(-2.0..2.0f64, 6), va in prop::collection::vec(-2.0..2.0f64, 6),
                              aa in prop::collection::vec(-5.0..5.0f64, 6)) {
        let model = Model::torobo();
        let mut data = Data::new(&model);
        let mut q = [0.0; 16];
        let mut v = [0.0; 16];
        let mut a = [0.0; 16];
        for arm in [0, 6] {
            q[arm..arm + 6].copy_from_slice(&qa);
            v[arm..arm + 6].copy_from_slice(&va);
            a[arm..arm + 6].copy_from_slice(&aa);
        }
        let tau = rnea(&model, &mut data, &q, &v, &a, &[]).clone();
        let m = crba(&model, &mut data, &q).clone();
        for i in 0..6 {
            prop_assert!((tau[i] - tau[6 + i]).abs() < 1e-9, "tau {i}: {} vs {}", tau[i], tau[6 + i]);
            for k in 0..6 {
                prop_assert!((m[(i, k)] - m[(6 + i, 6 + k)]).abs() < 1e-12);
            }
        }
        // symmetric about the sagittal plane: torso yaw and head pan feel nothing
        prop_assert!(tau[12].abs() < 1e-9 && tau[14].abs() < 1e-9);
        forward_kinematics(&model, &mut data, &q);
        for k in 1..=6 {
            for link in [format!("arm/link_{k}"), "arm/flange".to_string()] {
                let l = data.frame_se3(&model, model.frame(&format!("left_{link}")).unwrap()).trans;
                let r = data.frame_se3(&model, model.frame(&format!("right_{link}")).unwrap()).trans;
                prop_assert!((l.x - r.x).abs() < 1e-12 && (l.y + r.y).abs() < 1e-12 && (l.z - r.z).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn flange_at_t_pose() {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &[0.0; 16]);
    let p = data
        .frame_se3(&model, model.frame("left_arm/flange").unwrap())
        .trans;
    // 1.03 + 0.285 - 0.021 high, 0.1775 + 0.02 + 0.255 + 0.240 + 0.057 lateral
    assert!((p - V3::new(0.0, 0.7495, 1.294)).norm() < 1e-12, "{p}");
}

/// Free, undamped, gravity-only motion integrated with RK4 (dt = 0.5 ms) for 10 s conserves
/// T + V to 1e-6 of the largest kinetic energy reached.
#[test]
fn energy_conserved_in_free_motion() {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    let n = 16;
    let mut q: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
    let mut v: Vec<f64> = (0..n).map(|i| 0.2 * ((i as f64) * 0.9).cos()).collect();
    let tau = vec![0.0; n];
    let energy = |data: &mut Data, q: &[f64], v: &[f64]| {
        kinetic_energy(&model, data, q, v) + potential_energy(&model, data, q)
    };
    let e0 = energy(&mut data, &q, &v);
    let dt = 5e-4;
    let steps = (10.0 / dt) as usize;
    let mut t_max: f64 = kinetic_energy(&model, &mut data, &q, &v);
    let mut drift: f64 = 0.0;
    let acc = |data: &mut Data, q: &[f64], v: &[f64]| {
        aba(&model, data, q, v, &tau, &[]).as_slice().to_vec()
    };
    for s in 0..steps {
        let k1v = acc(&mut data, &q, &v);
        let k1q = v.clone();
        let q2: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * dt * k1q[i]).collect();
        let v2: Vec<f64> = (0..n).map(|i| v[i] + 0.5 * dt * k1v[i]).collect();
        let k2v = acc(&mut data, &q2, &v2);
        let q3: Vec<f64> = (0..n).map(|i| q[i] + 0.5 * dt * v2[i]).collect();
        let v3: Vec<f64> = (0..n).map(|i| v[i] + 0.5 * dt * k2v[i]).collect();
        let k3v = acc(&mut data, &q3, &v3);
        let q4: Vec<f64> = (0..n).map(|i| q[i] + dt * v3[i]).collect();
        let v4: Vec<f64> = (0..n).map(|i| v[i] + dt * k3v[i]).collect();
        let k4v = acc(&mut data, &q4, &v4);
        for i in 0..n {
            q[i] += dt / 6.0 * (k1q[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        if s % 100 == 99 {
            let t = kinetic_energy(&model, &mut data, &q, &v);
            t_max = t_max.max(t);
            drift = drift.max((energy(&mut data, &q, &v) - e0).abs());
        }
    }
    println!(
        "free motion: max kinetic {t_max:.3} J, max |E - E0| {drift:.3e} J, relative {:.3e}",
        drift / t_max
    );
    assert!(t_max > 1.0, "the robot should have moved (T max {t_max})");
    assert!(
        drift / t_max < 1e-6,
        "relative energy drift {:.3e}",
        drift / t_max
    );
}
