//! A robot description's `[human]` and `[demonstrator]` over the simulated human's defaults:
//! the Panda's gains, and a bad value named with the description file and its section.

use hri_sim::sim::human::HumanConfig;
use hri_sim::trial::ProtocolConfig;
use torobo_model::RobotDescription;

fn panda_toml() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../torobo-model/robots/panda/panda.toml")
}

#[test]
fn the_pandas_human_comes_from_its_description() {
    let cfg = ProtocolConfig::for_robot(&panda_toml()).unwrap();
    assert_eq!(
        cfg.human.joint_stiffness,
        [26.1, 26.1, 26.1, 26.1, 3.6, 3.6, 3.6]
    );
    let rest = HumanConfig {
        joint_stiffness: cfg.human.joint_stiffness.clone(),
        joint_damping: cfg.human.joint_damping.clone(),
        ..HumanConfig::default()
    };
    assert_eq!(cfg.human, rest, "only the description's keys change");
    // The Torobo's description has no [human]: the defaults (its own gains) stay.
    let t = RobotDescription::torobo();
    let base = HumanConfig::default();
    assert_eq!(HumanConfig::on_robot(&base, &t, "human").unwrap(), base);
}

#[test]
fn a_bad_human_section_names_the_file_and_the_section() {
    let p = RobotDescription::from_file(panda_toml()).unwrap();
    let text = std::fs::read_to_string(panda_toml()).unwrap();
    let cases = [
        (
            "joint_damping = [1.45",
            "joint_damping = [-1.45",
            "human",
            "joint_damping",
        ),
        (
            "joint_stiffness = [26.1",
            "joint_stifness = [26.1",
            "human",
            "joint_stifness",
        ),
        (
            "joint_stiffness = [90.0",
            "joint_stiffness = [\"x\"",
            "demonstrator",
            "joint_stiffness",
        ),
    ];
    for (from, to, section, key) in cases {
        let bad = RobotDescription::with_model(
            &text.replacen(from, to, 1),
            p.model().clone(),
            "bad-panda.toml",
        )
        .unwrap();
        let e = HumanConfig::on_robot(&HumanConfig::default(), &bad, section)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad-panda.toml") && e.contains(&format!("[{section}]")) && e.contains(key),
            "{e}"
        );
    }
}
