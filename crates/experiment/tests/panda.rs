//! The second robot end to end (issue 22 section 5): the Franka Panda's description and data
//! set through training, the simulation study, the protocol with the simulated human holding
//! `panda_hand`, and a recording whose `/tf` tree is the Panda's. A small configuration; the
//! same run as `scripts/panda_e2e.sh` through the command line.

use std::path::{Path, PathBuf};

use experiment::jobs::train::{train_profiles, TrainFile};
use experiment::paper::Profile;
use experiment::sim::record::{RecordPlan, TrialSelection};
use experiment::studies::protocol::{run_protocol_recorded, ProtocolConfig};
use experiment::studies::simulate::{run_simulation_recorded, SimOptions};
use hri_record::msg::{JointState, TFMessage};
use hri_record::read::Recording;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn panda_toml() -> PathBuf {
    root().join("crates/torobo-model/robots/panda/panda.toml")
}

fn dataset() -> PathBuf {
    root().join("datasets/panda-primitives")
}

/// The protocol config of the run: the Panda, one trial; the human's joint-space skill gains are
/// the description's `[human]` (scaled from the Torobo's like its other values).
const PROTOCOL: &str = "trials = 1\nthreads = 2\nsteps = 30\n";

fn train(runs: &Path) {
    let mut cfg = TrainFile::default();
    cfg.train.epochs = 30;
    let profiles: Vec<String> = Profile::ALL.iter().map(|p| p.name().to_string()).collect();
    for r in train_profiles(&profiles, &dataset(), runs, &cfg, false, None).unwrap() {
        r.unwrap();
    }
}

#[test]
fn the_panda_trains_simulates_and_runs_a_recorded_protocol_trial() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    train(&runs);

    // Error regression: the simulation study, one seed, recorded on the Panda.
    let mut plan = RecordPlan::new(
        &tmp.path().join("sim_rec"),
        TrialSelection::parse("mod/BA:0").unwrap(),
    );
    plan.robot = Some(panda_toml());
    let opts = SimOptions {
        seeds: 1,
        steps: 12,
        preroll: 4,
        ..Default::default()
    };
    run_simulation_recorded(
        &runs,
        &dataset(),
        &tmp.path().join("sim"),
        &opts,
        Some(&plan),
    )
    .unwrap();
    assert!(tmp.path().join("sim/simulation.csv").exists());
    let sim = Recording::open(&tmp.path().join("sim_rec/sim_mod_BA_seed0.mcap")).unwrap();
    let js: Vec<(u64, JointState)> = sim.messages("/joint_states").unwrap();
    assert_eq!(js.len(), 12);
    assert_eq!(js[0].1.name[0], "panda_joint1");
    assert_eq!(js[0].1.position.len(), 7);

    // The protocol on the Panda (its plant and controller), the human holding panda_hand.
    let cfg_path = tmp.path().join("protocol.toml");
    std::fs::write(&cfg_path, PROTOCOL).unwrap();
    let cfg = ProtocolConfig::from_toml_file_on(&cfg_path, Some(&panda_toml())).unwrap();
    assert_eq!(cfg.plant.viscous.len(), 7, "the Panda's plant");
    assert_eq!(
        cfg.human.joint_stiffness,
        [26.1, 26.1, 26.1, 26.1, 3.6, 3.6, 3.6]
    );
    assert_eq!(
        cfg.human.joint_damping,
        [1.45, 1.45, 1.45, 1.45, 0.2, 0.2, 0.2]
    );
    let mut plan = RecordPlan::new(
        &tmp.path().join("rec"),
        TrialSelection::parse("mod/BC:1").unwrap(),
    );
    plan.robot = cfg.robot.clone();
    let out = tmp.path().join("protocol");
    let r = run_protocol_recorded(
        &runs,
        &dataset(),
        &out,
        &tmp.path().join("fig"),
        &cfg,
        Some(&plan),
    )
    .unwrap();
    assert!(
        r.markdown.contains("over the 7 arm joints"),
        "{}",
        r.markdown
    );
    let trials = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    assert!(trials.lines().count() > 1);

    let rec = Recording::open(&tmp.path().join("rec/mod_BC_1.mcap")).unwrap();
    let tf: Vec<(u64, TFMessage)> = rec.messages("/tf").unwrap();
    assert!(!tf.is_empty());
    let children: Vec<&str> = tf[0]
        .1
        .transforms
        .iter()
        .map(|t| t.child_frame_id.as_str())
        .collect();
    for link in [
        "panda_link1",
        "panda_link7",
        "panda_hand",
        "panda_leftfinger",
    ] {
        assert!(children.contains(&link), "{link} in {children:?}");
    }
    assert!(
        !children.iter().any(|c| c.contains("arm/")),
        "no Torobo frame"
    );
    let js: Vec<(u64, JointState)> = rec.messages("/joint_states").unwrap();
    assert_eq!(js[0].1.name.len(), 7);
    // The human pushed: some wrench on the Panda's one hand (the first hand's channel).
    let wrench: Vec<(u64, hri_record::msg::WrenchStamped)> =
        rec.messages("/human/left_wrench").unwrap();
    assert!(wrench.iter().any(|(_, w)| {
        let f = &w.wrench.force;
        f.x != 0.0 || f.y != 0.0 || f.z != 0.0
    }));
}

#[test]
fn a_protocol_config_with_a_robot_key_takes_that_robots_plant_and_controller() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("p.toml");
    std::fs::write(
        &path,
        format!(
            "robot = {:?}\n{PROTOCOL}",
            panda_toml().display().to_string()
        ),
    )
    .unwrap();
    let cfg = ProtocolConfig::from_toml_file(&path).unwrap();
    assert_eq!(cfg.plant.viscous.len(), 7);
    assert_eq!(cfg.controller.tau_th.len(), 7);
    assert_eq!(cfg.controller.tau_th[0], 1.74);

    // A command-line robot other than the file's is refused, naming the key.
    let other = root().join("crates/torobo-model/robots/torobo/torobo.toml");
    let e = ProtocolConfig::from_toml_file_on(&path, Some(&other))
        .unwrap_err()
        .to_string();
    assert!(e.contains("robot") && e.contains("p.toml"), "{e}");
}

#[test]
fn the_torobos_data_set_is_refused_on_the_panda() {
    let robot = torobo_model::RobotDescription::from_file(panda_toml()).unwrap();
    let dir = root().join("datasets/primitives");
    let ds = experiment::data::dataset::Dataset::load(&dir).unwrap();
    let e = experiment::data::panda::check_dataset_robot(&ds, &dir, &robot)
        .unwrap_err()
        .to_string();
    assert!(e.contains("12 joints") && e.contains("learns 7"), "{e}");
    let panda = experiment::data::dataset::Dataset::load(dataset()).unwrap();
    experiment::data::panda::check_dataset_robot(&panda, &dataset(), &robot).unwrap();
    let torobo = torobo_model::RobotDescription::torobo();
    experiment::data::panda::check_dataset_robot(&ds, &dir, &torobo).unwrap();
}

/// The Panda's teaching: the teaching defaults, the demonstrator's joint-space gains for the
/// 7-joint arm from the description's `[demonstrator]`; a short recording.
const TEACH: &str = "steps = 8\nlead_in_s = 0.5\n";

#[test]
fn kinesthetic_teaching_records_the_pandas_primitives() {
    use experiment::data::dataset::Dataset;
    use experiment::jobs::teach::{teach_primitives, TeachConfig};
    let robot = panda_toml();
    let cfg = TeachConfig::from_toml_str_on(TEACH, "panda-teach.toml", Some(&robot)).unwrap();
    assert_eq!(cfg.robot.as_deref(), Some(robot.as_path()));
    assert_eq!(
        cfg.demonstrator.joint_stiffness,
        [90.0, 90.0, 90.0, 90.0, 11.25, 11.25, 11.25]
    );
    assert_eq!(
        cfg.demonstrator.joint_damping,
        [3.0, 3.0, 3.0, 3.0, 0.3, 0.3, 0.3]
    );
    let designed = Dataset::load(dataset()).unwrap();
    let (ds, report) = teach_primitives(&designed, &cfg).unwrap();
    assert_eq!(ds.n_joints(), 7);
    assert_eq!(ds.manifest.joints, designed.manifest.joints);
    assert_eq!(ds.sequences.len(), 3);
    for (seq, r) in ds.sequences.iter().zip(&report.primitives) {
        assert_eq!(seq.values().len(), 8 * 7, "{}", seq.label);
        assert!(
            r.min_limit_margin_rad > 0.0,
            "{}: outside the limits",
            seq.label
        );
        assert!(
            r.mean_force_n > 0.0,
            "{}: the demonstrator never pushed",
            seq.label
        );
        assert!(r.rms_deviation_rad.is_finite());
    }
    // Deterministic from the seed.
    let (again, _) = teach_primitives(&designed, &cfg).unwrap();
    assert_eq!(ds.sequences[0].values(), again.sequences[0].values());
}

#[test]
fn teaching_the_torobos_primitives_on_the_panda_is_refused() {
    use experiment::data::primitives::generate_primitives;
    use experiment::jobs::teach::{teach_primitives, TeachConfig, TeachError};
    let cfg =
        TeachConfig::from_toml_str_on(TEACH, "panda-teach.toml", Some(&panda_toml())).unwrap();
    let e = teach_primitives(&generate_primitives(1), &cfg).unwrap_err();
    assert!(matches!(e, TeachError::Designed { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("12 joints, expected the 7 learned joints of panda"),
        "{e}"
    );
    // A config naming another robot than the command line's is refused, naming the file.
    let e =
        TeachConfig::from_toml_str_on("robot = \"other.toml\"\n", "t.toml", Some(&panda_toml()))
            .unwrap_err();
    assert!(
        e.to_string().contains("t.toml") && e.to_string().contains("robot"),
        "{e}"
    );
}
