//! The robot description: the Torobo's values (unchanged from before it existed) and the
//! loader's errors, each naming the file, the key and the joint.

use torobo_model::{DescriptionError, Model, Plant, PlantConfig, RobotDescription};

/// A minimal description of the Torobo's model, with `extra` appended.
fn small(extra: &str) -> String {
    format!(
        "name = \"t\"\nurdf = \"torobo.urdf\"\nlearned = [\"left_arm/joint_1\", \"right_arm/joint_4\"]\n\
         hands = [\"right_arm/flange\"]\n[plant]\nviscous = 0.1\ncoulomb = 0.2\ntorque_noise_std = 0.3\n{extra}"
    )
}

fn load(text: &str) -> Result<RobotDescription, DescriptionError> {
    RobotDescription::with_model(text, Model::torobo(), "t.toml")
}

#[test]
fn torobo_plant_is_the_old_default() {
    let d = RobotDescription::torobo();
    assert_eq!(d.name(), "torobo");
    let arm = |a: [f64; 6], t: [f64; 4]| [&a[..], &a[..], &t[..]].concat();
    let want = PlantConfig {
        viscous: arm([0.5, 0.5, 0.2, 0.2, 0.05, 0.05], [1.0, 1.0, 0.05, 0.05]),
        coulomb: arm([0.3, 0.3, 0.1, 0.1, 0.03, 0.03], [0.5, 0.5, 0.03, 0.03]),
        torque_noise_std: vec![0.05; 16],
        ..PlantConfig::default()
    };
    assert_eq!(d.plant(), &want);
    let hands: Vec<&str> = d.hands().iter().map(|h| h.name.as_str()).collect();
    assert_eq!(hands, ["left_arm/flange", "right_arm/flange"]);
    assert_eq!(
        d.hands()[1].frame,
        d.model().frame("right_arm/flange").unwrap()
    );
}

#[test]
fn torobo_controller_values_are_the_old_defaults() {
    let d = RobotDescription::torobo();
    let t = d.controller_table();
    let list = |k: &str| -> Vec<f64> {
        t[k].as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    };
    let both = |a: [f64; 6]| [a, a].concat();
    assert_eq!(list("tau_th"), both([1.2, 1.2, 0.5, 0.5, 0.15, 0.15]));
    assert_eq!(
        list("tau_th_teach"),
        both([0.6, 0.6, 0.25, 0.25, 0.08, 0.08])
    );
    assert_eq!(
        list("eta_p"),
        both([0.0025, 0.0025, 0.006, 0.006, 0.02, 0.02])
    );
    assert_eq!(
        list("eta_i"),
        both([0.000125, 0.000125, 0.0003, 0.0003, 0.001, 0.001])
    );
    assert_eq!(t["held_reference"].as_float(), Some(0.0));
    assert_eq!(t.len(), 5, "no other controller key: {t:?}");
}

#[test]
fn the_file_loader_reads_the_urdf_beside_it() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/torobo/torobo.toml");
    let d = RobotDescription::from_file(path).unwrap();
    let b = RobotDescription::torobo();
    assert_eq!(d.plant(), b.plant());
    assert_eq!(d.controller_table(), b.controller_table());
    assert_eq!(d.learned(), b.learned());
    assert_eq!(
        d.model().armature(),
        b.model().armature(),
        "the armature sidecar is read"
    );
    let e = RobotDescription::from_file("/nonexistent/r.toml").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/r.toml"), "{e}");
}

#[test]
fn learned_order_and_limits_follow_the_file() {
    let d = load(&small(
        "[joints.\"right_arm/joint_4\"]\nlimits_deg = [-10, 20]\ntau_th = 2.0\n\
         [joints.\"left_arm/joint_1\"]\ntau_th = 1.0\n[joints.\"torso_head/joint_2\"]\nheld_reference = 0.1\n\
         [controller]\nheld_reference = 0.0\n",
    ))
    .unwrap();
    assert_eq!(d.learned_indices(), [0, 9]);
    assert_eq!(d.held().len(), 14);
    let j = &d.learned()[1].spec;
    assert_eq!((j.min, j.max), (-10f64.to_radians(), 20f64.to_radians()));
    assert_eq!(
        d.learned()[0].spec.min,
        d.model().q_min()[0],
        "the URDF's limits by default"
    );
    let t = d.controller_table();
    assert_eq!(
        t["tau_th"],
        toml::Value::Array(vec![1.0.into(), 2.0.into()])
    );
    let held: Vec<f64> = t["held_reference"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert_eq!(held.len(), 14);
    let k = d.held().iter().position(|&j| j == 13).unwrap();
    assert_eq!(held[k], 0.1, "torso_head/joint_2's own value");
    assert_eq!(
        held.iter().filter(|&&x| x == 0.0).count(),
        13,
        "the others: controller.held_reference"
    );
    assert_eq!(d.plant().viscous, vec![0.1; 16]);
    let mut q = vec![0.0; 16];
    d.scatter_learned(&[0.5, 0.7], &mut q);
    assert_eq!((q[0], q[9]), (0.5, 0.7));
    let mut back = [0.0; 2];
    d.gather_learned(&q, &mut back);
    assert_eq!(back, [0.5, 0.7]);
}

/// The error's text names the file, the key and (when there is one) the joint.
fn err(text: &str, key: &str, joint: Option<&str>) {
    let e = load(text).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("t.toml") && s.contains(key), "{key}: {s}");
    if let Some(j) = joint {
        assert!(s.contains(&format!("(joint {j})")), "{j}: {s}");
    }
}

#[test]
fn errors_name_the_file_the_key_and_the_joint() {
    let s = small("");
    err(
        &s.replace("right_arm/joint_4\"]", "right_arm/joint_9\"]"),
        "`learned[1]`",
        Some("right_arm/joint_9"),
    );
    err(
        &s.replace("right_arm/joint_4\"]", "left_arm/joint_1\"]"),
        "`learned[1]`",
        Some("left_arm/joint_1"),
    );
    err(
        &s.replace("[\"right_arm/flange\"]", "[\"right_arm/hand\"]"),
        "`hands[0]`",
        None,
    );
    let unmoved = s
        .replace("\"left_arm/joint_1\", ", "")
        .replace("[\"right_arm/flange\"]", "[\"left_arm/flange\"]");
    err(&unmoved, "not moved by any learned joint", None);
    err(
        &s.replace("viscous = 0.1\n", ""),
        "`joints.\"left_arm/joint_1\".viscous`",
        Some("left_arm/joint_1"),
    );
    err(
        &small("[joints.\"left_arm/joint_9\"]\nviscous = 1\n"),
        "joints.\"left_arm/joint_9\"",
        Some("left_arm/joint_9"),
    );
    err(
        &small("[joints.\"left_arm/joint_2\"]\nviscous = \"x\"\n"),
        "joints.\"left_arm/joint_2\".viscous",
        Some("left_arm/joint_2"),
    );
    err(
        &small("[joints.\"left_arm/joint_2\"]\nviscous = -1\n"),
        "viscous[1]",
        None,
    );
    err(
        &small("[joints.\"left_arm/joint_1\"]\nlimits_deg = [10, -10]\n"),
        "limits_deg",
        Some("left_arm/joint_1"),
    );
    err(
        &small("[joints.\"left_arm/joint_1\"]\nlimits_deg = [10]\n"),
        "limits_deg",
        Some("left_arm/joint_1"),
    );
    err(
        &small("[joints.\"left_arm/joint_1\"]\nheld_reference = 0.1\n"),
        "held_reference",
        Some("left_arm/joint_1"),
    );
    err(
        &small("[joints.\"torso_head/joint_1\"]\ntau_th = 0.1\n"),
        "tau_th",
        Some("torso_head/joint_1"),
    );
    err(
        &small("[joints.\"left_arm/joint_1\"]\ntau_th = 0.1\n"),
        "joints.\"right_arm/joint_4\".tau_th",
        Some("right_arm/joint_4"),
    );
    err(
        &small("[home]\n\"left_arm/joint_9\" = 0.1\n"),
        "home.\"left_arm/joint_9\"",
        Some("left_arm/joint_9"),
    );
    err(
        &small("[home]\n\"left_arm/joint_4\" = 9.0\n"),
        "outside the URDF's limits",
        Some("left_arm/joint_4"),
    );
    err(
        &small("[home]\n\"left_arm/joint_4\" = \"up\"\n"),
        "home.\"left_arm/joint_4\"",
        Some("left_arm/joint_4"),
    );
    err(&small("colour = 1\n"), "colour", None);
    err(&small("[plant]\nservo_damping = 1\n"), "plant", None);
}

#[test]
fn a_plant_config_of_another_robot_is_an_error_naming_the_robot() {
    let model = Model::torobo();
    let e = Plant::new(model.clone(), PlantConfig::default()).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("`viscous`") && s.contains(&format!("`{}`", model.name())),
        "{s}"
    );
    let short = PlantConfig {
        viscous: vec![0.1; 7],
        coulomb: vec![0.1; 7],
        torque_noise_std: vec![0.1; 7],
        ..PlantConfig::default()
    };
    let s = Plant::new(model, short).unwrap_err().to_string();
    assert!(s.contains("7 values") && s.contains("has 16 joints"), "{s}");
}

/// The Panda's description file (the second robot, docs/robots.md).
fn panda() -> RobotDescription {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda/panda.toml");
    RobotDescription::from_file(path).unwrap()
}

/// The Panda's home ("ready") posture of franka_ros, rad.
const PANDA_HOME: [f64; 7] = {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    [
        0.0,
        -FRAC_PI_4,
        0.0,
        -3.0 * FRAC_PI_4,
        0.0,
        FRAC_PI_2,
        FRAC_PI_4,
    ]
};

/// The home postures: the Torobo's arms lowered with the elbows bent (the control demo's start),
/// the Panda's franka_ros "ready" posture; a joint without a value sits at 0 clamped into its
/// limits.
#[test]
fn home_postures_follow_the_files() {
    let t = RobotDescription::torobo();
    let arm = [0.0, 1.2, 0.0, 0.8, 0.0, 0.0];
    let want: Vec<f64> = [&arm[..], &arm[..], &[0.0; 4][..]].concat();
    assert_eq!(t.home(), &want[..]);
    assert_eq!(panda().home(), PANDA_HOME);
    // Without `[home]` the Panda's joint 4 (limits [-3.07, -0.07] rad) sits at its upper limit.
    let p = panda();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/robots/panda/panda.toml"
    ))
    .unwrap();
    let start = text.find("[home]").unwrap();
    let end = start + text[start..].find("\n\n").unwrap();
    let bare = format!("{}{}", &text[..start], &text[end..]);
    let d = RobotDescription::with_model(&bare, p.model().clone(), "bare.toml").unwrap();
    assert_eq!(d.home()[3], p.model().q_max()[3]);
    assert!(d.home()[3] < 0.0);
    assert_eq!(d.home()[0], 0.0);
}

#[test]
fn panda_description_loads_with_sane_values() {
    use torobo_model::{gravity_torque, Data};
    let d = panda();
    assert_eq!(d.name(), "panda");
    assert_eq!((d.n_joints(), d.n_learned()), (7, 7), "fingers locked");
    assert!(d.held().is_empty());
    assert_eq!(d.learned_indices(), (0..7).collect::<Vec<_>>());
    assert!(d.urdf_text().unwrap().contains("<robot name=\"panda\""));
    let hands: Vec<(&str, &[usize])> = d
        .hands()
        .iter()
        .map(|h| (h.name.as_str(), h.arm.as_slice()))
        .collect();
    assert_eq!(hands, [("panda_hand", &[0, 1, 2, 3, 4, 5, 6][..])]);
    let m = d.model();
    for (l, j) in d.learned().iter().zip(0..) {
        assert_eq!((l.spec.min, l.spec.max), (m.q_min()[j], m.q_max()[j]));
        assert!(l.spec.min <= PANDA_HOME[j] && PANDA_HOME[j] <= l.spec.max);
    }
    let t = d.controller_table();
    let list = |k: &str| -> Vec<f64> {
        t[k].as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    };
    let (tau_th, eta_p) = (list("tau_th"), list("eta_p"));
    let mut data = Data::new(m);
    let g = gravity_torque(m, &mut data, &PANDA_HOME).clone();
    let cfg = d.plant();
    for j in 0..7 {
        let effort = m.tau_max()[j];
        // The scaling of panda.toml: the Torobo's shoulder values times effort / 60 N m.
        assert!((tau_th[j] - effort / 50.0).abs() < 1e-12, "tau_th[{j}]");
        assert!((eta_p[j] * tau_th[j] - 0.003).abs() < 1e-5, "eta_p[{j}]");
        assert!((cfg.viscous[j] - effort / 120.0).abs() < 1e-12);
        // Holding the home posture takes less than half the effort limit...
        assert!(
            g[j].abs() < 0.5 * effort,
            "joint {j}: g {} of {effort}",
            g[j]
        );
        // ... and the controller model's gravity error (model_perturbation of it) stays below
        // the threshold: model error alone does not turn a joint compliant.
        assert!(
            cfg.model_perturbation * g[j].abs() < tau_th[j],
            "joint {j}: g {} against tau_th {}",
            g[j],
            tau_th[j]
        );
    }
    // The gravity torque is not negligible where the thresholds are large (the thresholds
    // were not scaled by a wrong factor of 10).
    assert!(g.iter().any(|x| x.abs() > 10.0 * tau_th[1]), "{g:?}");
}

#[test]
fn panda_plant_holds_home_and_its_torque_estimate_stays_below_the_thresholds() {
    let d = panda();
    let tau_th: Vec<f64> = d.controller_table()["tau_th"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    let mut plant = Plant::new(d.model().clone(), d.plant().clone()).unwrap();
    plant.reset(&PANDA_HOME).unwrap();
    let ticks = 2000;
    let mut ext = [0.0; 7];
    for k in 0..ticks {
        if k % 10 == 0 {
            plant.set_target(&PANDA_HOME).unwrap();
        }
        plant.step(&[]).unwrap();
        for (j, &tau) in plant.motor_torque().iter().enumerate() {
            assert!(
                tau.abs() < d.model().tau_max()[j],
                "tick {k} joint {j}: {tau}"
            );
        }
        if k >= ticks / 2 {
            let (th, tau) = plant.sensed();
            let (th, tau) = (th.to_vec(), tau.to_vec());
            let act = plant.tau_act(&th, &[0.0; 7], &[0.0; 7]).to_vec();
            for j in 0..7 {
                ext[j] += (tau[j] - act[j]) / (ticks / 2) as f64;
            }
        }
    }
    for j in 0..7 {
        assert!(
            (plant.q()[j] - PANDA_HOME[j]).abs() < 1e-3,
            "joint {j} drifted to {}",
            plant.q()[j]
        );
        assert!(
            ext[j].abs() < tau_th[j],
            "joint {j}: estimate {} against {}",
            ext[j],
            tau_th[j]
        );
    }
}

#[test]
fn a_lock_on_a_joint_the_model_still_moves_is_an_error() {
    err(
        &small("[lock]\n\"left_arm/joint_3\" = 0.0\n"),
        "lock.\"left_arm/joint_3\"",
        Some("left_arm/joint_3"),
    );
}
