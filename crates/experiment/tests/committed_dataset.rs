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
