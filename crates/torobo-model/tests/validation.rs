//! The vendor's validation targets of spec section 1: gravity vectors within 0.003 N m and the
//! mass-matrix diagonal within 2 % (g = 9.81).

#![allow(clippy::needless_range_loop)]

use torobo_model::{crba, gravity_torque, Data, Model, V3};

const DEG: f64 = std::f64::consts::PI / 180.0;
const ARM_G0: [f64; 6] = [0.0, -15.903, 0.0, -3.999, 0.0, -0.062];
const ARM_G_PAYLOAD: [f64; 6] = [0.0, -20.360, 0.0, -6.556, 0.0, -0.829];
const ARM_M_DIAG: [f64; 6] = [0.0130, 0.5787, 0.00511, 0.0897, 0.00186, 0.00456];
const TORSO_M_DIAG: [f64; 4] = [3.2511, 1.9316, 0.00360, 0.00453];
const TOL_G: f64 = 0.003;

fn check_g(got: &[f64], want: &[f64], what: &str) {
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        println!("{what}[{i}]: {g:+.5} want {w:+.5} err {:+.5}", g - w);
        assert!(
            (g - w).abs() <= TOL_G,
            "{what}[{i}]: got {g:.5}, want {w:.5} (err {:.5})",
            g - w
        );
    }
}

#[test]
fn gravity_at_zero_pose() {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    let g = gravity_torque(&model, &mut data, &[0.0; 16]).clone();
    check_g(&g.as_slice()[0..6], &ARM_G0, "left arm g(0)");
    check_g(&g.as_slice()[6..12], &ARM_G0, "right arm g(0)");
    check_g(
        &g.as_slice()[12..16],
        &[0.0, 0.384, 0.0, -0.230],
        "torso/head g(0)",
    );
}

#[test]
fn gravity_arms_forward() {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    let mut q = [0.0; 16];
    for arm in [0, 6] {
        q[arm] = 90.0 * DEG;
        q[arm + 1] = 90.0 * DEG;
    }
    let g = gravity_torque(&model, &mut data, &q).clone();
    let want = [17.374, 0.0, 0.0, 0.0, 0.0, 0.0];
    check_g(&g.as_slice()[0..6], &want, "left arm g(90, 90)");
    check_g(&g.as_slice()[6..12], &want, "right arm g(90, 90)");
    check_g(&[g[13]], &[-34.365], "torso pitch g, both arms forward");
    check_g(&[g[12], g[14]], &[0.0, 0.0], "torso yaw / head pan");
}

#[test]
fn a_payload_at_a_non_finite_point_is_refused() {
    // Issue 24 (leftover): a NaN point used to give a model of NaN inertia.
    let model = Model::torobo();
    let flange = model.frame("left_arm/flange").unwrap();
    for p in [
        V3::new(f64::NAN, 0.0, 0.0),
        V3::new(0.0, f64::INFINITY, 0.0),
    ] {
        let e = model.with_payload(flange, 0.76, p).unwrap_err().to_string();
        assert!(e.contains("must be finite") && e.contains("flange"), "{e}");
    }
}

#[test]
fn gravity_with_payload() {
    let model = Model::torobo();
    let mut with = model.clone();
    for side in ["left_arm", "right_arm"] {
        let flange = model.frame(&format!("{side}/flange")).unwrap();
        let sign = if side == "left_arm" { 1.0 } else { -1.0 };
        with = with
            .with_payload(flange, 0.76, V3::new(0.0, sign * 0.046, 0.0))
            .unwrap();
    }
    let mut data = Data::new(&with);
    let g = gravity_torque(&with, &mut data, &[0.0; 16]).clone();
    check_g(
        &g.as_slice()[0..6],
        &ARM_G_PAYLOAD,
        "left arm g(0) + payload",
    );
    check_g(
        &g.as_slice()[6..12],
        &ARM_G_PAYLOAD,
        "right arm g(0) + payload",
    );
}

#[test]
fn mass_matrix_diagonal_at_zero_pose() {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    let m = crba(&model, &mut data, &[0.0; 16]).clone();
    let mut want = Vec::new();
    want.extend_from_slice(&ARM_M_DIAG);
    want.extend_from_slice(&ARM_M_DIAG);
    want.extend_from_slice(&TORSO_M_DIAG);
    for (i, w) in want.iter().enumerate() {
        let rel = (m[(i, i)] - w) / w;
        println!(
            "M[{i},{i}] = {:.6} want {w:.6} ({:+.3} %)",
            m[(i, i)],
            100.0 * rel
        );
        assert!(
            rel.abs() <= 0.02,
            "M[{i},{i}] = {:.6}, want {w} ({:+.2} %)",
            m[(i, i)],
            100.0 * rel
        );
    }
}
