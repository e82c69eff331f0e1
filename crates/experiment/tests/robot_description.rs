//! The simulated world on a robot description that is not the Torobo's: the Torobo's URDF with
//! only the right arm learned (6 of 16 joints, in reverse order) and one hand. The control loop,
//! the controller and the human take everything from the description.

use experiment::data::dataset::Dataset;
use experiment::sim::control_loop::{controller_config, start_posture, ControlLoop};
use experiment::sim::human::{Human, HumanConfig, HumanError};
use hybrid_ctrl::JointMode;
use torobo_model::{Model, PlantConfig, RobotDescription};

/// The right arm's joints 6..1 (q indices 11..6), the right wrist held by the human.
const ONE_ARM: &str = r#"
name = "one-arm"
urdf = "torobo.urdf"
learned = ["right_arm/joint_6", "right_arm/joint_5", "right_arm/joint_4",
           "right_arm/joint_3", "right_arm/joint_2", "right_arm/joint_1"]
hands = ["right_arm/flange"]
[plant]
viscous = 0.3
coulomb = 0.1
torque_noise_std = 0.05
[controller]
tau_th = 0.8
tau_th_teach = 0.4
eta_p = 0.004
[joints."right_arm/joint_4"]
tau_th = 0.5
"#;

fn one_arm() -> RobotDescription {
    RobotDescription::with_model(ONE_ARM, Model::torobo(), "one-arm.toml").unwrap()
}

/// Primitive B's right-arm columns in the description's order (joint 6 first), T x 6.
fn target(robot: &RobotDescription) -> Vec<f64> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets/primitives");
    let ds = Dataset::load(dir).unwrap();
    let b = ds.sequence("B").unwrap().values();
    let torobo = RobotDescription::torobo();
    let mut out = Vec::new();
    for row in b.chunks(torobo.n_learned()) {
        for l in robot.learned() {
            out.push(row[l.index]);
        }
    }
    out
}

#[test]
fn the_loop_and_the_human_run_on_the_description() {
    let robot = one_arm();
    assert_eq!((robot.n_joints(), robot.n_learned()), (16, 6));
    let ctrl = controller_config(&robot).unwrap();
    assert_eq!(ctrl.tau_th, [0.8, 0.8, 0.5, 0.8, 0.8, 0.8]);
    assert_eq!(ctrl.held_reference.len(), 10);
    let target = target(&robot);
    let q0 = start_posture(&robot, &target[..6], &ctrl.held_reference);
    let plant = PlantConfig {
        seed: 4,
        ..robot.plant().clone()
    };
    let mut lp = ControlLoop::new(&robot, plant, ctrl.clone(), &q0).unwrap();
    let net = target[..6].to_vec();
    for _ in 0..ctrl.calibration_ticks {
        lp.period(&net, |_, _| {}).unwrap();
    }
    let cfg = HumanConfig {
        joint_stiffness: vec![18.0, 18.0, 7.5, 7.5, 2.25, 2.25],
        joint_damping: vec![1.0],
        ..HumanConfig::default()
    };
    let mut human = Human::new(&cfg, &robot, &target, 2, 5).unwrap();
    let mut theta = vec![0.0; 6];
    let (mut pushes, mut force) = (0usize, 0.0f64);
    let mut compliant_right = 0usize;
    for _ in 0..12 {
        robot.gather_learned(&lp.input().theta_hat, &mut theta);
        human.observe(&theta);
        for _ in 0..25 {
            let out = lp
                .period(&net, |plant, w| {
                    human.act(plant, w);
                    pushes = pushes.max(w.len());
                })
                .unwrap();
            for j in 0..16 {
                let learned = (6..12).contains(&j);
                match out.mode[j] {
                    JointMode::Held => assert!(!learned, "joint {j} is learned"),
                    JointMode::Compliant => {
                        assert!(learned, "joint {j} is held");
                        compliant_right += 1;
                    }
                    JointMode::Active => assert!(learned, "joint {j} is held"),
                    m => panic!("joint {j}: {m:?}"),
                }
            }
            force = force.max(human.last_force()[0]);
        }
    }
    assert_eq!(pushes, 1, "one hand, one wrench");
    assert_eq!(human.last_force().len(), 1);
    assert!(force > 0.5, "the human pushes the right wrist: {force} N");
    assert!(compliant_right > 0, "the push makes right-arm joints yield");
    // The held left arm stays where it started.
    for (j, (q, start)) in lp.plant.q().iter().zip(&q0).take(6).enumerate() {
        assert!((q - start).abs() < 0.05, "left arm joint {j} moved");
    }
}

#[test]
fn the_human_checks_its_values_against_the_hand_arm() {
    let robot = one_arm();
    let target = target(&robot);
    let cfg = HumanConfig {
        joint_stiffness: vec![1.0; 7],
        ..HumanConfig::default()
    };
    let e = Human::new(&cfg, &robot, &target, 1, 0).unwrap_err();
    assert!(
        matches!(
            e,
            HumanError::ArmLength {
                got: 7,
                joints: 6,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("right_arm/flange"), "{e}");
    let e = Human::new(&HumanConfig::default(), &robot, &target[..6 * 2 - 1], 1, 0).unwrap_err();
    assert!(e.to_string().contains("6-joint rows"), "{e}");
    let no_hand = ONE_ARM.replace("hands = [\"right_arm/flange\"]", "");
    let robot = RobotDescription::with_model(&no_hand, Model::torobo(), "nh.toml").unwrap();
    let e = Human::new(&HumanConfig::default(), &robot, &target, 1, 0).unwrap_err();
    assert!(matches!(e, HumanError::NoHands(_)), "{e}");
}

#[test]
fn a_plant_of_another_robot_is_refused() {
    let robot = one_arm();
    let wrong = PlantConfig {
        viscous: vec![0.1; 7],
        ..robot.plant().clone()
    };
    let ctrl = controller_config(&robot).unwrap();
    let e = ControlLoop::new(&robot, wrong, ctrl, &[0.0; 16])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("`viscous` = 7 values") && e.contains("`torobo`"),
        "{e}"
    );
}
