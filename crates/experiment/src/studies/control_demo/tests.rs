//! Unit tests of the control demo.

use super::*;

use super::simulate::grip;
use super::simulate::theta_net;

#[test]
fn reference_and_grip_shapes() {
    const C: f64 = 0.8;
    assert_eq!(DemoSetup::torobo().centre(), C);
    assert_eq!(theta_net(C, 0.1), C);
    assert_eq!(theta_net(C, 0.26), theta_net(C, 0.49));
    assert_ne!(theta_net(C, 0.24), theta_net(C, 0.26));
    assert_eq!(grip(PUSH_ON_S - 0.1), 0.0);
    assert_eq!(grip(0.5 * (PUSH_ON_S + PUSH_OFF_S)), 1.0);
    assert!((grip(PUSH_OFF_S - 0.5 * GRIP_RAMP_S) - 0.5).abs() < 1e-12);
    let w = Interaction::Incongruent.wanted(C, 1.0) - C;
    assert!((w + (theta_net(C, 1.0) - C)).abs() < 1e-12);
}

/// The Torobo's person: the paper demo's gains (6 N m/rad, 0.2 N m s/rad, 1.5 N m) exactly,
/// from the elbow's threshold 0.5 N m.
#[test]
fn torobo_setup_is_the_papers_elbow() {
    let s = DemoSetup::torobo();
    assert_eq!((s.joint(), s.learned(), s.label()), (9, 9, "right elbow"));
    assert_eq!(s.tau_th(), 0.5);
    assert_eq!(s.human_gains(), (6.0, 0.2, 1.5));
    let wrist = s.robot.model().frame("right_arm/flange").unwrap();
    assert_eq!(s.hand(), wrist);
}

#[test]
fn setup_errors_name_the_robot_and_the_joint() {
    let msg = |r: Result<DemoSetup, ControlDemoError>| r.unwrap_err().to_string();
    let e = msg(setup_for(None, Some("right_arm/joint_9")));
    assert!(
        e.contains("torobo.toml") && e.contains("`right_arm/joint_9` is not a learned joint"),
        "{e}"
    );
    assert!(
        e.contains("right_arm/joint_4"),
        "lists the learned joints: {e}"
    );
    let panda = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../torobo-model/robots/panda/panda.toml"
    );
    let e = msg(setup_for(Some(std::path::Path::new(panda)), None));
    assert!(
        e.contains("panda.toml") && e.contains("--joint") && e.contains("panda_joint4"),
        "{e}"
    );
    let s = setup_for(Some(std::path::Path::new(panda)), Some("panda_joint4")).unwrap();
    assert_eq!((s.joint(), s.learned()), (3, 3));
    assert_eq!(s.centre(), -2.356194490192345);
    // Joint 4 at home -0.2 rad would swing to +0.3 rad, beyond its upper limit -0.07 rad.
    let text = std::fs::read_to_string(panda).unwrap().replace(
        "\"panda_joint4\" = -2.356194490192345",
        "\"panda_joint4\" = -0.2",
    );
    let robot =
        torobo_model::RobotDescription::with_model(&text, s.robot.model().clone(), "near.toml")
            .unwrap();
    let ctrl = crate::sim::control_loop::controller_config(&robot).unwrap();
    let e = msg(DemoSetup::new(robot, ctrl, "panda_joint4"));
    assert!(
        e.contains("near.toml") && e.contains("outside its limits"),
        "{e}"
    );
}

/// The demo on the Panda's elbow (joint 4): the person's push makes it compliant, the estimate
/// sees the push, opposing the motion moves it further than helping it.
#[test]
fn demo_runs_on_the_panda_elbow() {
    let panda = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../torobo-model/robots/panda/panda.toml"
    );
    let setup = setup_for(Some(std::path::Path::new(panda)), Some("panda_joint4")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let plan = crate::sim::record::RecordPlan::new(&rec, crate::sim::record::TrialSelection::all());
    let s = run_control_demo_recorded(dir.path(), 3, &setup, Some(&plan)).unwrap();
    for c in &s {
        assert!(c.rms_free < 0.05, "{:?}: rms {}", c.interaction, c.rms_free);
        assert!(
            c.max_tau_ext_free < setup.tau_th(),
            "{:?}: {}",
            c.interaction,
            c.max_tau_ext_free
        );
        assert!(
            c.compliant_share > 0.1,
            "{:?}: {}",
            c.interaction,
            c.compliant_share
        );
        assert!(
            c.estimate_rms_error_held < 0.2 * setup.tau_th(),
            "{:?}: {}",
            c.interaction,
            c.estimate_rms_error_held
        );
    }
    assert!(
        s[1].max_deviation_held > 2.0 * s[0].max_deviation_held,
        "{s:?}"
    );
    let svg = std::fs::read_to_string(&s[0].svg).unwrap();
    assert!(svg.contains("panda_joint4 angle"));
    let r = hri_record::read::Recording::open(&rec.join("control_demo_congruent.mcap")).unwrap();
    let desc: Vec<(u64, hri_record::msg::StringMsg)> = r.messages("/robot_description").unwrap();
    assert!(
        desc[0].1.data.contains("<robot name=\"panda\""),
        "the Panda's URDF is recorded"
    );
}

#[test]
fn demo_writes_figures_and_the_push_makes_the_elbow_compliant() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_control_demo(dir.path(), 7).unwrap();
    assert_eq!(s.len(), 2);
    for c in &s {
        assert!(c.png.exists() && c.svg.exists() && c.csv.exists());
        let rows = std::fs::read_to_string(&c.csv).unwrap().lines().count();
        assert_eq!(rows, 1 + (DURATION_S * 100.0) as usize);
        // No person: tracks and stays below the threshold.
        assert!(c.rms_free < 0.05, "{:?}: rms {}", c.interaction, c.rms_free);
        assert!(c.max_tau_ext_free < 0.5, "{:?}", c.interaction);
        assert!(
            c.compliant_share > 0.1,
            "{:?}: {}",
            c.interaction,
            c.compliant_share
        );
    }
    for c in &s {
        // The estimate sees the person's torque (filter lag aside).
        assert!(
            c.estimate_rms_error_held < 0.1,
            "{:?}: {}",
            c.interaction,
            c.estimate_rms_error_held
        );
        assert!(c.mean_human_torque > 0.3, "{:?}", c.interaction);
    }
    // Opposing the motion moves the elbow much further off its reference.
    let (con, inc) = (&s[0], &s[1]);
    assert!(inc.max_deviation_held > 2.0 * con.max_deviation_held);
}

/// The committed Fig. 7 (docs/figures, written by `cargo xtask reproduce` with seed 1) is what
/// the demo on the Torobo writes, byte for byte.
#[test]
fn torobo_demo_writes_the_committed_fig7() {
    let dir = tempfile::tempdir().unwrap();
    let s = run_control_demo(dir.path(), 1).unwrap();
    let figures = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/figures");
    for c in &s {
        for f in [&c.csv, &c.svg, &c.png] {
            let name = f.file_name().unwrap();
            let committed = std::fs::read(std::path::Path::new(figures).join(name)).unwrap();
            assert!(std::fs::read(f).unwrap() == committed, "{name:?} differs");
        }
    }
}
