//! The committed `datasets/primitives` is exactly what the generator makes from its recorded seed.

use std::path::PathBuf;

use experiment::data::dataset::Dataset;
use experiment::data::primitives::{generate_primitives, GENERATOR};

fn committed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

#[test]
fn committed_primitives_match_the_generator() {
    let ds = Dataset::load(committed_dir()).unwrap_or_else(|e| panic!("{e}"));
    let p = &ds.manifest.provenance;
    assert_eq!(p.generator, GENERATOR);
    let regenerated = generate_primitives(p.seed);
    assert_eq!(
        ds.sequences, regenerated.sequences,
        "datasets/primitives is stale: regenerate with `cargo run -p experiment --example make_primitives -- {}`",
        p.seed
    );
    assert_eq!(ds.manifest.joints, regenerated.manifest.joints);
    assert_eq!(ds.labels(), vec!["A", "B", "C"]);
    assert_eq!((ds.steps(), ds.n_joints(), ds.rate_hz()), (90, 12, 4.0));
}

fn panda() -> torobo_model::RobotDescription {
    torobo_model::RobotDescription::from_file(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../torobo-model/robots/panda/panda.toml"),
    )
    .unwrap()
}

#[test]
fn committed_panda_primitives_match_the_generator() {
    use experiment::data::panda::{generate_panda_primitives, GENERATOR};
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/panda-primitives");
    let ds = Dataset::load(&dir).unwrap_or_else(|e| panic!("{e}"));
    let p = &ds.manifest.provenance;
    assert_eq!(p.generator, GENERATOR);
    let robot = panda();
    let regenerated = generate_panda_primitives(&robot, p.seed).unwrap();
    assert_eq!(
        ds.sequences, regenerated.sequences,
        "datasets/panda-primitives is stale: regenerate with `cargo xtask make-primitives \
         --robot crates/torobo-model/robots/panda/panda.toml --seed {}`",
        p.seed
    );
    assert_eq!(ds.manifest.joints, robot.learned_joints());
    assert_eq!(ds.labels(), vec!["A", "B", "C"]);
    assert_eq!((ds.steps(), ds.n_joints(), ds.rate_hz()), (90, 7, 4.0));
}

#[test]
fn panda_primitives_keep_10_degrees_from_the_limits_and_differ() {
    use experiment::data::panda::generate_panda_primitives;
    let robot = panda();
    let margin = 10f64.to_radians();
    let mut worst = f64::INFINITY;
    for seed in 0..20 {
        let ds = generate_panda_primitives(&robot, seed).unwrap();
        for seq in &ds.sequences {
            for row in seq.rows() {
                for (x, j) in row.iter().zip(robot.learned()) {
                    assert!(
                        j.spec.min + margin <= *x && *x <= j.spec.max - margin,
                        "seed {seed} {} {}: {x}",
                        seq.label,
                        j.spec.name
                    );
                }
            }
        }
        // Two primitives never share a posture: the closest rows of two (7-joint Euclidean).
        for a in 0..3 {
            for b in a + 1..3 {
                let closest = ds.sequences[a]
                    .rows()
                    .flat_map(|r| {
                        ds.sequences[b].rows().map(move |s| {
                            r.iter().zip(s).map(|(x, y)| (x - y).powi(2)).sum::<f64>()
                        })
                    })
                    .fold(f64::INFINITY, f64::min)
                    .sqrt();
                worst = worst.min(closest);
            }
        }
    }
    println!(
        "closest postures of two primitives: {:.1} deg",
        worst.to_degrees()
    );
    assert!(worst > 40f64.to_radians(), "{} deg", worst.to_degrees());
}

#[test]
fn a_design_of_the_wrong_joint_count_is_an_error() {
    use experiment::data::panda::{generate_designed, panda_designs};
    let mut designs = panda_designs();
    designs[1].joints.pop();
    let e = generate_designed(&panda(), &designs, "x", "x", "x", 1).unwrap_err();
    assert!(e.to_string().contains("6 joint waves"), "{e}");
}
