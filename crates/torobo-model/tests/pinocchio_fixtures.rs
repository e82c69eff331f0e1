//! Issue 22 acceptance: g, M, rnea, aba, link poses and Jacobians of three public robots
//! (Franka Panda with its mimic-coupled prismatic fingers, and with them locked; UR5; Kinova
//! Jaco 2 with continuous joints and massless links) equal Pinocchio 4.1's to round-off. The
//! reference values are `robots/<robot>/<name>.pinocchio.json`, written by
//! `tools/pinocchio_fixtures.py`; joints are matched by name.

#![allow(clippy::needless_range_loop)]

use serde_json::Value;
use torobo_model::{
    aba, crba, forward_kinematics, gravity_torque, point_jacobian, rnea, Data, Model, UrdfOptions,
    V3,
};

/// Relative to the largest reference entry of each quantity.
const TOL: f64 = 1e-10;

fn robots(path: &str) -> String {
    format!("{}/robots/{path}", env!("CARGO_MANIFEST_DIR"))
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().expect("a number")],
        other => panic!("not a number: {other}"),
    }
}

fn worst(ours: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(ours.len(), reference.len());
    let s = reference
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-300);
    ours.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / s
}

/// Check every case of a fixture; returns the largest relative difference per quantity.
fn check(fixture: &str) -> Vec<(&'static str, f64)> {
    let text = std::fs::read_to_string(robots(fixture)).expect("fixture");
    let fx: Value = serde_json::from_str(&text).expect("fixture JSON");
    let mut opts = UrdfOptions::default();
    for (j, x) in fx["locked_leaders"].as_object().expect("locked_leaders") {
        opts = opts.lock(j, x.as_f64().unwrap());
    }
    let urdf = fx["urdf"].as_str().unwrap();
    let model = Model::from_urdf_file_with(robots(urdf), &opts).expect("loads");
    let names: Vec<&str> = fx["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(model.nq(), names.len(), "{fixture}: joint count");
    // ours[perm[k]] is Pinocchio's k-th joint
    let perm: Vec<usize> = names
        .iter()
        .map(|n| model.joint_index(n).expect("joint"))
        .collect();
    let n = model.nq();
    let ours_of = |x: &[f64]| {
        let mut y = vec![0.0; n];
        for k in 0..n {
            y[perm[k]] = x[k];
        }
        y
    };
    let theirs = |x: &[f64]| -> Vec<f64> { (0..n).map(|k| x[perm[k]]).collect() };
    let mut data = Data::new(&model);
    let mut out = vec![
        ("g", 0.0),
        ("M", 0.0),
        ("rnea", 0.0),
        ("aba", 0.0),
        ("fk", 0.0),
        ("jac", 0.0),
    ];
    for c in fx["cases"].as_array().unwrap() {
        let [q, v, a, tau] = ["q", "v", "a", "tau"].map(|k| ours_of(&floats(&c[k])));
        let g = theirs(gravity_torque(&model, &mut data, &q).as_slice());
        out[0].1 = f64::max(out[0].1, worst(&g, &floats(&c["g"])));
        let m = crba(&model, &mut data, &q).clone();
        let mp: Vec<f64> = (0..n)
            .flat_map(|r| (0..n).map(move |s| (r, s)))
            .map(|(r, s)| m[(perm[r], perm[s])])
            .collect();
        out[1].1 = f64::max(out[1].1, worst(&mp, &floats(&c["M"])));
        let t = theirs(rnea(&model, &mut data, &q, &v, &a, &[]).as_slice());
        out[2].1 = f64::max(out[2].1, worst(&t, &floats(&c["rnea"])));
        let qdd = theirs(aba(&model, &mut data, &q, &v, &tau, &[]).as_slice());
        out[3].1 = f64::max(out[3].1, worst(&qdd, &floats(&c["aba"])));
        for fr in c["frames"].as_array().unwrap() {
            let id = model.frame(fr["name"].as_str().unwrap()).unwrap();
            forward_kinematics(&model, &mut data, &q);
            let x = data.frame_se3(&model, id);
            let mut pose: Vec<f64> = x.trans.iter().copied().collect();
            pose.extend(
                (0..3)
                    .flat_map(|r| (0..3).map(move |s| (r, s)))
                    .map(|(r, s)| x.rot[(r, s)]),
            );
            let mut want = floats(&fr["pos"]);
            want.extend(floats(&fr["rot"]));
            out[4].1 = f64::max(out[4].1, worst(&pose, &want));
            let jac = point_jacobian(&model, &mut data, &q, id, &V3::zeros());
            let jp: Vec<f64> = (0..6)
                .flat_map(|r| (0..n).map(move |k| (r, k)))
                .map(|(r, k)| jac[(r, perm[k])])
                .collect();
            out[5].1 = f64::max(out[5].1, worst(&jp, &floats(&fr["jac"])));
        }
    }
    for (what, err) in &out {
        assert!(
            *err < TOL,
            "{fixture}: {what} differs from Pinocchio by {err:e} (relative)"
        );
    }
    out
}

#[test]
fn panda_with_mimic_fingers_matches_pinocchio() {
    println!("{:?}", check("panda/panda.pinocchio.json"));
}

#[test]
fn panda_with_locked_fingers_matches_pinocchios_reduced_model() {
    println!("{:?}", check("panda/panda_locked.pinocchio.json"));
}

#[test]
fn ur5_matches_pinocchio() {
    println!("{:?}", check("ur5/ur5.pinocchio.json"));
}

#[test]
fn kinova_with_continuous_joints_matches_pinocchio() {
    println!("{:?}", check("kinova/kinova.pinocchio.json"));
}
