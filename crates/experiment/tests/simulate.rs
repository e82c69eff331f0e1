//! The simulation study on a briefly trained model, and the nearest-primitive classifier.

use experiment::dataset::Dataset;
use experiment::simulate::{nearest_primitive, run_simulation, EVIDENCE};
use experiment::train::{run_training, TrainFile, TrainJob};
use std::path::PathBuf;

fn dataset() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

#[test]
fn recorded_primitives_are_classified_as_themselves() {
    let ds = Dataset::load(dataset()).unwrap();
    let prims: Vec<&[f64]> = EVIDENCE
        .iter()
        .map(|l| ds.sequence(l).unwrap().values())
        .collect();
    let j = ds.n_joints();
    for (p, prim) in prims.iter().enumerate() {
        for (t, row) in prim.chunks_exact(j).enumerate() {
            assert_eq!(
                nearest_primitive(row, &prims),
                p,
                "{} step {t}",
                EVIDENCE[p]
            );
        }
    }
}

#[test]
fn short_simulation_writes_csv_table_and_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let mut config = TrainFile::default();
    config.train.epochs = 100;
    config.train.log_every = 50;
    config.train.checkpoint_every = 100;
    run_training(TrainJob {
        profile: "mod".into(),
        dataset: dataset(),
        out: runs.join("train-mod"),
        config,
        resume: false,
        stop_after: None,
        progress: None,
    })
    .unwrap();
    for p in ["rigid", "flex"] {
        std::fs::create_dir_all(runs.join(format!("train-{p}"))).unwrap();
        std::fs::copy(
            runs.join("train-mod/model.bin"),
            runs.join(format!("train-{p}/model.bin")),
        )
        .unwrap();
    }
    let out = tmp.path().join("out");
    let report = run_simulation(&runs, &dataset(), &out, 1, 40).unwrap();
    assert!(report.contains("| rigid | B to C |"), "{report}");
    let csv = std::fs::read_to_string(out.join("simulation.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 3 * 3 * 40);
    assert_eq!(lines[0].split(',').count(), 5 + 12 + 10);
    let tr = std::fs::read_to_string(out.join("transitions.csv")).unwrap();
    assert_eq!(tr.lines().count(), 1 + 9);
    for f in ["fig6_pca.png", "fig6_pca.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    // a missing model is an error naming its file
    std::fs::remove_file(runs.join("train-flex/model.bin")).unwrap();
    let e = run_simulation(&runs, &dataset(), &out, 1, 5).unwrap_err();
    assert!(e.to_string().contains("train-flex"), "{e}");
}
