//! The general path: prismatic joints, tilted axes, `<mimic>` couplings and locked joints.
//! Each reduced model is checked against the full one it reduces (`G^T tau(G q + o)`,
//! `G^T M G`, `J G`), and the algorithms against each other and finite differences.

#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use torobo_model::{
    aba, crba, forward_kinematics, gravity_torque, point_jacobian, rnea, Data, ExtForce, JointKind,
    Model, ModelError, UrdfOptions, V3,
};

fn link(name: &str, m: f64, com: &str, i: [f64; 6]) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="{com}" rpy="0.1 -0.2 0.3"/><mass value="{m}"/><inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial></link>"#,
        i[0], i[1], i[2], i[3], i[4], i[5]
    )
}

#[allow(clippy::too_many_arguments)]
fn joint(
    name: &str,
    kind: &str,
    p: &str,
    c: &str,
    xyz: &str,
    rpy: &str,
    axis: &str,
    extra: &str,
) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{p}"/><child link="{c}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/><limit lower="-2" upper="2" effort="50" velocity="2"/>{extra}</joint>"#
    )
}

const I: [f64; 6] = [0.02, 0.001, -0.002, 0.03, 0.0015, 0.025];

/// A branched tree of revolute and prismatic joints with tilted axes; `j5` mimics `j3` and
/// `j6` mimics `j2` when `mimic` is set (otherwise they are independent joints).
fn robot(mimic: bool) -> String {
    let (m5, m6) = if mimic {
        (
            r#"<mimic joint="j3" multiplier="-0.7" offset="0.2"/>"#,
            r#"<mimic joint="j2" multiplier="1.5" offset="0.01"/>"#,
        )
    } else {
        ("", "")
    };
    let body = [
        link("base", 3.0, "0 0 0", I),
        link("l1", 2.0, "0.05 0 0.1", I),
        link("l2", 1.5, "0 0.05 0.1", I),
        link("l3", 1.0, "0.1 0 0", I),
        link("l4", 0.8, "0 0 0.05", I),
        link("l5", 0.5, "0.02 0.03 0", I),
        link("l6", 0.3, "0 0.01 0.02", I),
        joint(
            "j1", "revolute", "base", "l1", "0 0 0.2", "0 0 0", "0 0 1", "",
        ),
        joint(
            "j2",
            "prismatic",
            "l1",
            "l2",
            "0.1 0 0.3",
            "0.3 0.2 -0.1",
            "0.3 0.5 0.8",
            "",
        ),
        joint(
            "j3",
            "revolute",
            "l2",
            "l3",
            "0 0.1 0.2",
            "0 0.5 0",
            "1 0 0",
            "",
        ),
        joint(
            "j4",
            "prismatic",
            "l3",
            "l4",
            "0.2 0 0",
            "0 0 0.4",
            "0 1 0",
            "",
        ),
        joint(
            "j5",
            "continuous",
            "l2",
            "l5",
            "0 -0.1 0.1",
            "0.2 0 0",
            "0 1 1",
            m5,
        ),
        joint(
            "j6",
            "prismatic",
            "l4",
            "l6",
            "0 0 0.1",
            "0 0 0",
            "1 0 0",
            m6,
        ),
    ]
    .concat();
    format!(r#"<?xml version="1.0"?><robot name="mixed">{body}</robot>"#)
}

fn load(urdf: &str) -> Model {
    Model::from_urdf_str(urdf, None, "mixed.urdf").expect("loads")
}

fn state(n: usize, k: f64, amp: f64) -> Vec<f64> {
    (0..n).map(|i| ((i as f64 + 1.0) * k).sin() * amp).collect()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let s = b.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / s
}

/// `G` (full q from reduced q: `q_full = G q + o`) of the mimic model.
fn coupling(full: &Model, red: &Model) -> (DMatrix<f64>, DVector<f64>) {
    let mut g = DMatrix::zeros(full.nq(), red.nq());
    let mut o = DVector::zeros(full.nq());
    for (jf, name) in full.joint_names().iter().enumerate() {
        if let Some(jr) = red.joint_index(name) {
            g[(jf, jr)] = 1.0;
        } else {
            let m = red
                .mimics()
                .iter()
                .find(|m| &m.joint == name)
                .expect("a follower");
            g[(jf, red.joint_index(&m.leader).unwrap())] = m.multiplier;
            o[jf] = m.offset;
        }
    }
    (g, o)
}

#[test]
fn the_mixed_robot_loads_with_its_kinds_and_mimics() {
    let full = load(&robot(false));
    assert_eq!(full.nq(), 6);
    let kinds: Vec<JointKind> = (0..6).map(|j| full.joint_kind(j)).collect();
    use JointKind::{Prismatic as P, Revolute as R};
    assert_eq!(kinds, [R, P, R, P, R, P]);
    let red = load(&robot(true));
    assert_eq!(red.joint_names(), ["j1", "j2", "j3", "j4"]);
    assert_eq!(red.mimics().len(), 2);
    assert_eq!(red.mimics()[0].leader, "j3");
    assert_eq!(red.n_bodies(), 6);
}

#[test]
fn prismatic_algorithms_are_consistent() {
    let model = load(&robot(false));
    let mut data = Data::new(&model);
    let n = model.nq();
    let tip = model.frame("l6").unwrap();
    for k in 0..8 {
        let kf = k as f64;
        let (q, v, a) = (
            state(n, 0.7 + kf, 1.5),
            state(n, 1.3 + kf, 2.0),
            state(n, 2.1 + kf, 3.0),
        );
        let fext = [ExtForce {
            frame: tip,
            point: V3::new(0.01, 0.02, 0.0),
            force: V3::new(3.0, -2.0, 5.0),
            torque: V3::new(0.1, 0.2, -0.3),
        }];
        let tau = rnea(&model, &mut data, &q, &v, &a, &fext).clone();
        let qdd = aba(&model, &mut data, &q, &v, tau.as_slice(), &fext).clone();
        assert!(
            rel(qdd.as_slice(), &a) < 1e-10,
            "k {k}: aba(rnea) {qdd} vs {a:?}"
        );
        let m = crba(&model, &mut data, &q).clone();
        assert!((&m - m.transpose()).amax() == 0.0);
        let h = rnea(&model, &mut data, &q, &v, &vec![0.0; n], &[]).clone();
        let tau0 = rnea(&model, &mut data, &q, &v, &a, &[]).clone();
        let lhs = &m * DVector::from_column_slice(&a) + &h;
        assert!(rel(lhs.as_slice(), tau0.as_slice()) < 1e-12, "k {k}: crba");
        let g = gravity_torque(&model, &mut data, &q).clone();
        let r0 = rnea(&model, &mut data, &q, &vec![0.0; n], &vec![0.0; n], &[]).clone();
        assert!(rel(g.as_slice(), r0.as_slice()) < 1e-14, "k {k}: gravity");
        // external force enters as J^T F (J at the point, rows linear then angular)
        let p = V3::new(0.01, 0.02, 0.0);
        let jac = point_jacobian(&model, &mut data, &q, tip, &p).clone();
        let wrench = nalgebra::Vector6::new(3.0, -2.0, 5.0, 0.1, 0.2, -0.3);
        let jtf = jac.transpose() * wrench;
        let with = rnea(&model, &mut data, &q, &v, &a, &fext).clone();
        assert!(
            rel((&tau0 - &with).as_slice(), jtf.as_slice()) < 1e-12,
            "k {k}: J^T F"
        );
    }
}

#[test]
fn prismatic_jacobian_matches_finite_differences() {
    let model = load(&robot(false));
    let mut data = Data::new(&model);
    let n = model.nq();
    let q = state(n, 0.9, 1.2);
    for name in ["l3", "l4", "l6"] {
        let f = model.frame(name).unwrap();
        let p = V3::new(0.03, -0.02, 0.05);
        let jac = point_jacobian(&model, &mut data, &q, f, &p).clone();
        let h = 1e-6;
        for j in 0..n {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[j] += h;
            qm[j] -= h;
            forward_kinematics(&model, &mut data, &qp);
            let (xp, rp) = (
                data.frame_point(&model, f, &p),
                data.frame_se3(&model, f).rot,
            );
            forward_kinematics(&model, &mut data, &qm);
            let (xm, rm) = (
                data.frame_point(&model, f, &p),
                data.frame_se3(&model, f).rot,
            );
            let lin = (xp - xm) / (2.0 * h);
            // angular velocity from dR R^T (skew)
            let dr = (rp - rm) / (2.0 * h);
            let w = dr * ((rp + rm) * 0.5).transpose();
            let ang = V3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            for r in 0..3 {
                assert!(
                    (jac[(r, j)] - lin[r]).abs() < 1e-7,
                    "{name} col {j} lin {r}"
                );
                assert!(
                    (jac[(r + 3, j)] - ang[r]).abs() < 1e-7,
                    "{name} col {j} ang {r}"
                );
            }
        }
    }
}

/// The mimic model is the full model restricted to `q_full = G q + o`: torques `G^T tau`,
/// mass matrix `G^T M G`, Jacobians `J G`, the same link poses.
#[test]
fn mimic_reduction_equals_the_coupled_full_model() {
    let full = load(&robot(false));
    let red = load(&robot(true));
    let (g, o) = coupling(&full, &red);
    let (mut df, mut dr) = (Data::new(&full), Data::new(&red));
    let n = red.nq();
    for k in 0..6 {
        let kf = k as f64;
        let (q, v, a) = (
            state(n, 0.4 + kf, 1.5),
            state(n, 1.1 + kf, 2.0),
            state(n, 1.9 + kf, 3.0),
        );
        let (qv, vv, av) = (
            DVector::from_vec(q.clone()),
            DVector::from_vec(v.clone()),
            DVector::from_vec(a.clone()),
        );
        let qf = &g * &qv + &o;
        let vf = &g * &vv;
        let af = &g * &av;
        let tf = rnea(
            &full,
            &mut df,
            qf.as_slice(),
            vf.as_slice(),
            af.as_slice(),
            &[],
        )
        .clone();
        let tr = rnea(&red, &mut dr, &q, &v, &a, &[]).clone();
        assert!(
            rel(tr.as_slice(), (g.transpose() * &tf).as_slice()) < 1e-13,
            "k {k}: rnea"
        );
        let gf = gravity_torque(&full, &mut df, qf.as_slice()).clone();
        let gr = gravity_torque(&red, &mut dr, &q).clone();
        assert!(
            rel(gr.as_slice(), (g.transpose() * &gf).as_slice()) < 1e-13,
            "k {k}: gravity"
        );
        let mf = crba(&full, &mut df, qf.as_slice()).clone();
        let mr = crba(&red, &mut dr, &q).clone();
        let want = g.transpose() * &mf * &g;
        assert!((&mr - &want).amax() < 1e-13 * want.amax(), "k {k}: crba");
        let qdd = aba(&red, &mut dr, &q, &v, tr.as_slice(), &[]).clone();
        assert!(rel(qdd.as_slice(), &a) < 1e-10, "k {k}: aba(rnea)");
        for name in ["l5", "l6"] {
            let f = full.frame(name).unwrap();
            let jf = point_jacobian(&full, &mut df, qf.as_slice(), f, &V3::zeros()).clone();
            let jr =
                point_jacobian(&red, &mut dr, &q, red.frame(name).unwrap(), &V3::zeros()).clone();
            assert!((&jr - &jf * &g).amax() < 1e-13, "k {k}: jacobian {name}");
            forward_kinematics(&full, &mut df, qf.as_slice());
            forward_kinematics(&red, &mut dr, &q);
            let (xf, xr) = (
                df.frame_se3(&full, f),
                dr.frame_se3(&red, red.frame(name).unwrap()),
            );
            assert!((xf.trans - xr.trans).norm() < 1e-14 && (xf.rot - xr.rot).amax() < 1e-14);
        }
    }
}

/// Locking joints gives the full model frozen at those positions.
#[test]
fn locked_joints_equal_the_frozen_full_model() {
    let full = load(&robot(false));
    let (x3, x2) = (0.4, -0.3);
    let opts = UrdfOptions::default().lock("j3", x3).lock("j2", x2);
    let red = Model::from_urdf_str_with(&robot(false), None, "mixed.urdf", &opts).unwrap();
    assert_eq!(red.joint_names(), ["j1", "j4", "j5", "j6"]);
    let (mut df, mut dr) = (Data::new(&full), Data::new(&red));
    let keep: Vec<usize> = red
        .joint_names()
        .iter()
        .map(|n| full.joint_index(n).unwrap())
        .collect();
    for k in 0..4 {
        let kf = k as f64;
        let (q, v, a) = (
            state(4, 0.4 + kf, 1.5),
            state(4, 1.1 + kf, 2.0),
            state(4, 1.9 + kf, 3.0),
        );
        let expand = |x: &[f64], l3: f64, l2: f64| {
            let mut y = vec![0.0; 6];
            for (i, &j) in keep.iter().enumerate() {
                y[j] = x[i];
            }
            y[2] = l3;
            y[1] = l2;
            y
        };
        let (qf, vf, af) = (
            expand(&q, x3, x2),
            expand(&v, 0.0, 0.0),
            expand(&a, 0.0, 0.0),
        );
        let tf = rnea(&full, &mut df, &qf, &vf, &af, &[]).clone();
        let tr = rnea(&red, &mut dr, &q, &v, &a, &[]).clone();
        let tf_keep: Vec<f64> = keep.iter().map(|&j| tf[j]).collect();
        assert!(rel(tr.as_slice(), &tf_keep) < 1e-13, "k {k}: rnea");
        let mf = crba(&full, &mut df, &qf).clone();
        let mr = crba(&red, &mut dr, &q).clone();
        for (r, &jr) in keep.iter().enumerate() {
            for (c, &jc) in keep.iter().enumerate() {
                assert!((mr[(r, c)] - mf[(jr, jc)]).abs() < 1e-13 * mf.amax());
            }
        }
    }
    // a locked leader locks its followers: j3 locks j5 (mimic), j2 locks j6
    let m = Model::from_urdf_str_with(&robot(true), None, "mixed.urdf", &opts).unwrap();
    assert_eq!(m.joint_names(), ["j1", "j4"]);
    assert!(m.mimics().is_empty());
}

fn panda() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/panda/panda.urdf"
    ))
    .unwrap()
}

#[test]
fn the_panda_loads_with_coupled_or_locked_fingers() {
    let m = Model::from_urdf_str(&panda(), None, "panda.urdf").unwrap();
    assert_eq!(m.nq(), 8);
    assert_eq!(m.joint_kind(7), JointKind::Prismatic);
    assert_eq!(m.mimics()[0].joint, "panda_finger_joint2");
    assert_eq!(m.mimics()[0].leader, "panda_finger_joint1");
    let opts = UrdfOptions::default().lock("panda_finger_joint1", 0.02);
    let locked = Model::from_urdf_str_with(&panda(), None, "panda.urdf", &opts).unwrap();
    let names: Vec<String> = (1..=7).map(|i| format!("panda_joint{i}")).collect();
    assert_eq!(locked.joint_names(), names.as_slice());
    // the locked fingers' mass rides on joint 7's body
    let arm7 = locked.body_mass(6);
    assert!(
        (arm7 - m.body_mass(6) - 0.015 * 2.0).abs() < 1e-12,
        "{arm7}"
    );
}

#[test]
fn lock_errors_name_the_joints() {
    let f = "panda.urdf";
    let try_lock = |j: &str, x: f64| {
        Model::from_urdf_str_with(&panda(), None, f, &UrdfOptions::default().lock(j, x))
            .unwrap_err()
    };
    let e = try_lock("panda_finger_joint2", 0.0);
    assert!(
        matches!(&e, ModelError::Lock { joint, msg, .. } if joint == "panda_finger_joint2" && msg.contains("panda_finger_joint1")),
        "{e}"
    );
    let e = try_lock("panda_finger_joint1", 0.05);
    assert!(
        matches!(&e, ModelError::Lock { msg, .. } if msg.contains("limits")),
        "{e}"
    );
    let e = try_lock("panda_finger_joint1", f64::NAN);
    assert!(matches!(&e, ModelError::Lock { .. }), "{e}");
    let e = try_lock("panda_hand_joint", 0.0);
    assert!(
        matches!(&e, ModelError::Lock { msg, .. } if msg.contains("movable")),
        "{e}"
    );
    let e = try_lock("no_such_joint", 0.0);
    assert!(
        matches!(&e, ModelError::UnknownJoint { joint, .. } if joint == "no_such_joint"),
        "{e}"
    );
    assert!(e.to_string().contains(f));
}

#[test]
fn a_mimic_of_a_missing_or_fixed_joint_is_refused_naming_both() {
    let bad = panda().replace(
        r#"<mimic joint="panda_finger_joint1"/>"#,
        r#"<mimic joint="ghost"/>"#,
    );
    let e = Model::from_urdf_str(&bad, None, "panda.urdf").unwrap_err();
    match &e {
        ModelError::Mimic { joint, leader, .. } => {
            assert_eq!(
                (joint.as_str(), leader.as_str()),
                ("panda_finger_joint2", "ghost")
            )
        }
        other => panic!("{other:?}"),
    }
    let bad = panda().replace(
        r#"<mimic joint="panda_finger_joint1"/>"#,
        r#"<mimic joint="panda_hand_joint"/>"#,
    );
    let e = Model::from_urdf_str(&bad, None, "panda.urdf").unwrap_err();
    assert!(
        matches!(&e, ModelError::Mimic { msg, .. } if msg.contains("movable")),
        "{e}"
    );
}
