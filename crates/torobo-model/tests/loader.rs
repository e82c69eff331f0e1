//! Loader: the bundled model's structure, and one test per kind of broken URDF.

#![allow(clippy::needless_range_loop)]

use torobo_model::{Model, ModelError};

const LINK: &str = r#"<inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{LINK}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
        <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
    )
}

fn robot(body: &str) -> String {
    format!(r#"<?xml version="1.0"?><robot name="t"><link name="base"/>{body}</robot>"#)
}

fn good() -> String {
    robot(
        &[
            link("a"),
            link("b"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "a", "b"),
        ]
        .concat(),
    )
}

fn load(urdf: &str) -> Result<Model, ModelError> {
    Model::from_urdf_str(urdf, None, "test.urdf")
}

#[test]
fn bundled_model_structure() {
    let m = Model::torobo();
    assert_eq!(m.nq(), 16);
    let mut expected: Vec<String> = Vec::new();
    for side in ["left_arm", "right_arm"] {
        for j in 1..=6 {
            expected.push(format!("{side}/joint_{j}"));
        }
    }
    for j in 1..=4 {
        expected.push(format!("torso_head/joint_{j}"));
    }
    assert_eq!(m.joint_names(), expected.as_slice());
    let deg = std::f64::consts::PI / 180.0;
    let lo = [-65.0, -40.0, -155.0, -45.0, -155.0, -100.0];
    let hi = [245.0, 100.0, 155.0, 110.0, 155.0, 100.0];
    for i in 0..6 {
        for arm in [0, 6] {
            assert!((m.q_min()[arm + i] - lo[i] * deg).abs() < 1e-5);
            assert!((m.q_max()[arm + i] - hi[i] * deg).abs() < 1e-5);
        }
    }
    let tlo = [-75.0, -20.0, -85.0, -40.0];
    for (i, lo) in tlo.iter().enumerate() {
        assert!((m.q_min()[12 + i] - lo * deg).abs() < 1e-5);
    }
    assert_eq!(&m.tau_max()[0..6], &[60.0, 60.0, 25.0, 11.0, 11.0, 5.0]);
    assert!((m.armature()[1] - 0.011).abs() < 1e-12 && (m.armature()[9] - 0.010).abs() < 1e-12);
    let arm_mass: f64 = (0..6).map(|j| m.body_mass(j)).sum();
    assert!((arm_mass - 7.7).abs() < 1e-9, "arm mass {arm_mass}");
    assert!(m.frame_index("left_arm/flange").is_some());
    assert!(m.frame_index("right_arm/flange").is_some());
    // parents come before children
    for b in 0..16 {
        if let Some(p) = m.body_parent(b) {
            assert!(p < b);
        }
    }
}

#[test]
fn loads_from_file_with_sidecar_from_any_cwd() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/torobo/torobo.urdf");
    let m = Model::from_urdf_file(path).unwrap();
    assert_eq!(m.armature(), Model::torobo().armature());
}

#[test]
fn good_minimal_urdf_loads() {
    let m = load(&good()).unwrap();
    assert_eq!(m.nq(), 2);
}

#[test]
fn missing_parent_link() {
    let u = robot(
        &[
            link("a"),
            link("b"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "nope", "b"),
        ]
        .concat(),
    );
    match load(&u) {
        Err(ModelError::MissingLink {
            joint, role, link, ..
        }) => {
            assert_eq!(
                (joint.as_str(), role, link.as_str()),
                ("j2", "parent", "nope")
            )
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_child_link() {
    let u = robot(
        &[
            link("a"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "a", "ghost"),
        ]
        .concat(),
    );
    let e = load(&u).unwrap_err();
    assert!(
        matches!(&e, ModelError::MissingLink { role: "child", link, .. } if link == "ghost"),
        "{e}"
    );
    assert!(e.to_string().contains("test.urdf") && e.to_string().contains("ghost"));
}

#[test]
fn kinematic_loop() {
    let u = robot(
        &[
            link("a"),
            link("b"),
            link("c"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "c", "b"),
            joint("j3", "revolute", "b", "c"),
        ]
        .concat(),
    );
    match load(&u) {
        Err(ModelError::Loop { link, .. }) => assert!(link == "b" || link == "c"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn floating_planar_and_spherical_joints_are_refused_naming_the_joint() {
    for kind in ["floating", "planar", "spherical"] {
        let u = robot(&[link("a"), joint("free", kind, "base", "a")].concat());
        let e = load(&u).unwrap_err();
        match &e {
            ModelError::UnsupportedJoint {
                joint,
                kind: k,
                reason,
                ..
            } => {
                assert_eq!((joint.as_str(), k.as_str()), ("free", kind));
                assert!(reason.contains(kind) && reason.contains("dof"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().contains("test.urdf"), "{e}");
    }
}

#[test]
fn prismatic_joints_load() {
    let u = robot(&[link("a"), joint("slide", "prismatic", "base", "a")].concat());
    let m = load(&u).unwrap();
    assert_eq!(m.nq(), 1);
    assert_eq!(m.joint_kind(0), torobo_model::JointKind::Prismatic);
    assert_eq!((m.q_min()[0], m.q_max()[0]), (-1.0, 1.0));
}

#[test]
fn negative_mass_is_refused_naming_the_link() {
    for mass in ["-1.5", "NaN", "inf"] {
        let l = format!(
            r#"<link name="a"><inertial><mass value="{mass}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#
        );
        let u = robot(&[l, joint("j1", "revolute", "base", "a")].concat());
        match load(&u) {
            Err(ModelError::BadMass { link, .. }) => assert_eq!(link, "a"),
            other => panic!("mass {mass}: {other:?}"),
        }
    }
}

/// A link with mass, inertia `[ixx, iyy, izz, ixy]` and centre of mass `com`.
fn inertial_link(name: &str, mass: f64, [xx, yy, zz, xy]: [f64; 4], com: &str) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/><inertia ixx="{xx}" ixy="{xy}" ixz="0" iyy="{yy}" iyz="0" izz="{zz}"/></inertial></link>"#
    )
}

/// Point masses, rank-deficient tensors, a massless link with a massive child, a zero-mass
/// link with rotational inertia, links welded to the world: physical, and the mass matrix is
/// regular, so they load.
#[test]
fn semi_definite_inertias_and_massless_links_load() {
    let cases = [
        // a point mass off the axis
        inertial_link("a", 0.5, [0.0; 4], "0.1 0 0"),
        // a thin rod along z, off the axis: diag(a, a, 0)
        inertial_link("a", 0.5, [0.01, 0.01, 0.0, 0.0], "0.1 0 0"),
        // rank 2 with off-diagonal terms: eigenvalues (0, 0.01, 0.01)
        inertial_link("a", 0.5, [0.005, 0.005, 0.01, 0.005], "0 0 0"),
        // no mass, rotational inertia only (a flywheel's limit)
        inertial_link("a", 0.0, [0.001, 0.001, 0.001, 0.0], "0 0 0"),
    ];
    for (k, a) in cases.iter().enumerate() {
        let u = robot(&[a.clone(), joint("j1", "revolute", "base", "a")].concat());
        let m = load(&u).unwrap_or_else(|e| panic!("case {k}: {e}"));
        assert_eq!(m.nq(), 1, "case {k}");
    }
    let u = robot(
        &[
            r#"<link name="a"/>"#.to_string(),
            link("b"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "a", "b").replace("0 0 0.1", "0.2 0 0"),
        ]
        .concat(),
    );
    let m = load(&u).unwrap();
    assert_eq!((m.body_mass(0), m.body_mass(1)), (0.0, 1.0));
    let u = robot(
        &[
            r#"<link name="w"/>"#.to_string(),
            link("a"),
            joint("j", "revolute", "base", "a"),
            r#"<joint name="weld" type="fixed"><parent link="base"/><child link="w"/></joint>"#
                .to_string(),
        ]
        .concat(),
    );
    assert_eq!(load(&u).unwrap().nq(), 1);
}

/// A joint whose subtree has no mass or inertia along its motion: the joint-space inertia is
/// singular, refused naming the joint.
#[test]
fn singular_joint_space_inertia_is_refused_naming_the_joint() {
    let cases = [
        // nothing at all past j2
        vec![link("a"), r#"<link name="b"/>"#.to_string()],
        // a point mass on j2's axis (z, through the joint's origin)
        vec![link("a"), inertial_link("b", 1.0, [0.0; 4], "0 0 0.3")],
    ];
    for (k, mut body) in cases.into_iter().enumerate() {
        body.push(joint("j1", "revolute", "base", "a").replace(r#"xyz="0 0 1""#, r#"xyz="1 0 0""#));
        body.push(joint("j2", "revolute", "a", "b"));
        let e = load(&robot(&body.concat())).unwrap_err();
        match &e {
            ModelError::SingularInertia { joint, file } => {
                assert_eq!(
                    (joint.as_str(), file.as_str()),
                    ("j2", "test.urdf"),
                    "case {k}"
                )
            }
            other => panic!("case {k}: {other:?}"),
        }
        assert!(e.to_string().contains("j2"), "{e}");
    }
    // an armature makes it regular
    let body = [
        link("a"),
        r#"<link name="b"/>"#.to_string(),
        joint("j1", "revolute", "base", "a"),
        joint("j2", "revolute", "a", "b"),
    ]
    .concat();
    let m = Model::from_urdf_str(&robot(&body), Some("[armature]\nj2 = 0.01\n"), "t").unwrap();
    assert_eq!(m.nq(), 2);
}

/// `InertiaCheck::Lenient` loads a singular joint-space inertia, as Pinocchio does: RNEA and
/// CRBA are defined there; the plant, which must invert it, refuses it naming the joint.
#[test]
fn lenient_loads_a_singular_inertia_and_the_plant_refuses_it() {
    use torobo_model::loader::{InertiaCheck, UrdfOptions};
    let body = [
        link("a"),
        r#"<link name="b"/>"#.to_string(),
        joint("j1", "revolute", "base", "a").replace(r#"xyz="0 0 1""#, r#"xyz="1 0 0""#),
        joint("j2", "revolute", "a", "b"),
    ]
    .concat();
    let opts = UrdfOptions::default().inertia(InertiaCheck::Lenient);
    let m = Model::from_urdf_str_with(&robot(&body), None, "test.urdf", &opts).unwrap();
    assert_eq!(m.nq(), 2);
    let mut data = torobo_model::Data::new(&m);
    let tau: Vec<f64> = torobo_model::rnea(&m, &mut data, &[0.3, 0.2], &[0.1, 0.0], &[0.0; 2], &[])
        .iter()
        .copied()
        .collect();
    assert!(tau.iter().all(|t| t.is_finite()), "{tau:?}");
    let mass = torobo_model::crba(&m, &mut data, &[0.3, 0.2]).clone();
    assert_eq!(mass[(1, 1)], 0.0, "j2 moves nothing");
    let cfg = torobo_model::PlantConfig {
        viscous: vec![0.1; 2],
        coulomb: vec![0.0; 2],
        torque_noise_std: vec![0.0; 2],
        ..Default::default()
    };
    let e = torobo_model::Plant::new(m, cfg).unwrap_err();
    assert!(e.to_string().contains("'j2'"), "{e}");
}

#[test]
fn inertia_not_positive_semi_definite() {
    let l = r#"<link name="a"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0.02" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#;
    let u = robot(&[l.to_string(), joint("j1", "revolute", "base", "a")].concat());
    match load(&u) {
        Err(ModelError::BadInertia {
            link,
            eigenvalues,
            reason,
            ..
        }) => {
            assert_eq!(link, "a");
            assert!(reason.contains("semi-definite"));
            assert!(eigenvalues[0] < 0.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn inertia_violating_the_triangle_inequality() {
    let l = inertial_link("a", 1.0, [0.01, 0.01, 0.03, 0.0], "0 0 0");
    let u = robot(&[l, joint("j1", "revolute", "base", "a")].concat());
    let e = load(&u).unwrap_err();
    match &e {
        ModelError::BadInertia { link, reason, .. } => {
            assert_eq!(link, "a");
            assert!(reason.contains("triangle"));
        }
        other => panic!("{other:?}"),
    }
    // within round-off (5e-8 relative) it loads
    let l = inertial_link("a", 1.0, [0.01, 0.01, 0.020000001, 0.0], "0 0 0");
    assert!(load(&robot(&[l, joint("j1", "revolute", "base", "a")].concat())).is_ok());
}

#[test]
fn zero_effort_and_velocity_mean_no_limit() {
    let j = r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0" velocity="0"/></joint>"#;
    let m = load(&robot(&[link("a"), j.to_string()].concat())).unwrap();
    assert_eq!(
        (m.tau_max()[0], m.v_max()[0]),
        (f64::INFINITY, f64::INFINITY)
    );
    let bad = j.replace(r#"effort="0""#, r#"effort="-3""#);
    match load(&robot(&[link("a"), bad].concat())) {
        Err(ModelError::BadLimits { joint, msg, .. }) => {
            assert_eq!(joint, "j");
            assert!(msg.contains("effort"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn visuals_with_textures_do_not_matter() {
    let visual = r#"<visual><geometry><mesh filename="package://x/y.dae"/></geometry><material name="skin"><texture/><color rgba="1 1 1 1"/></material></visual><collision><geometry><box size="1 1 1"/></geometry></collision>"#;
    let a = link("a").replace("<inertial>", &format!("{visual}<inertial>"));
    let u = robot(
        &[
            a,
            r#"<material name="m"><texture/></material>"#.to_string(),
            joint("j1", "revolute", "base", "a"),
        ]
        .concat(),
    );
    assert!(
        urdf_rs::read_from_string(&u).is_err(),
        "urdf-rs alone refuses it"
    );
    let m = load(&u).unwrap();
    assert_eq!(m.nq(), 1);
    assert!((m.body_mass(0) - 1.0).abs() < 1e-15);
}

#[test]
fn lower_limit_above_upper() {
    let j = r#"<joint name="bad" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="1" upper="-1" effort="10" velocity="1"/></joint>"#;
    let u = robot(&[link("a"), j.to_string()].concat());
    match load(&u) {
        Err(ModelError::BadLimits { joint, msg, .. }) => {
            assert_eq!(joint, "bad");
            assert!(msg.contains("lower"));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn zero_axis() {
    let j = r#"<joint name="z" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#;
    let u = robot(&[link("a"), j.to_string()].concat());
    assert!(matches!(load(&u), Err(ModelError::BadAxis { joint, .. }) if joint == "z"));
}

#[test]
fn unknown_joint_in_armature_config() {
    let e = Model::from_urdf_str(
        &good(),
        Some("[armature]\nj1 = 0.01\nnot_a_joint = 0.02\n"),
        "test.urdf",
    )
    .unwrap_err();
    match &e {
        ModelError::UnknownJoint { joint, file } => {
            assert_eq!(joint, "not_a_joint");
            assert!(file.contains("armature"));
        }
        other => panic!("{other:?}"),
    }
    let ok = Model::from_urdf_str(&good(), Some("[armature]\nj1 = 0.01\n"), "test.urdf").unwrap();
    assert_eq!(ok.armature(), &[0.01, 0.0]);
}

#[test]
fn negative_armature_and_bad_toml() {
    let e = Model::from_urdf_str(&good(), Some("[armature]\nj1 = -0.01\n"), "t").unwrap_err();
    assert!(matches!(e, ModelError::BadValue { key, .. } if key == "j1"));
    let e = Model::from_urdf_str(&good(), Some("armature = 3"), "t").unwrap_err();
    assert!(matches!(e, ModelError::ArmatureParse { .. }));
}

#[test]
fn duplicate_and_multiple_parents() {
    let u = robot(&[link("a"), link("a")].concat());
    assert!(matches!(
        load(&u),
        Err(ModelError::Duplicate { kind: "link", .. })
    ));
    let u = robot(
        &[
            link("a"),
            link("b"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "revolute", "b", "a"),
        ]
        .concat(),
    );
    assert!(matches!(load(&u), Err(ModelError::MultipleParents { link, .. }) if link == "a"));
}

#[test]
fn not_xml() {
    assert!(matches!(load("<robot"), Err(ModelError::Parse { .. })));
}

#[test]
fn fixed_joints_are_merged() {
    let u = robot(&[
        link("a"),
        link("tool"),
        joint("j1", "revolute", "base", "a"),
        r#"<joint name="fix" type="fixed"><parent link="a"/><child link="tool"/><origin xyz="0.2 0 0"/></joint>"#.to_string(),
    ]
    .concat());
    let m = load(&u).unwrap();
    assert_eq!(m.nq(), 1);
    assert!((m.body_mass(0) - 2.0).abs() < 1e-12);
    let tool = m.frame_index("tool").unwrap();
    assert!((m.frame_placement(tool).translation.vector.x - 0.2).abs() < 1e-12);
}
