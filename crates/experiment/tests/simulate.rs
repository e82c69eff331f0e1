//! The simulation study on a briefly trained model, and the nearest-primitive classifier.

use experiment::data::dataset::Dataset;
use experiment::jobs::train::{run_training, TrainFile, TrainJob};
use experiment::studies::simulate::{
    nearest_primitive, run_simulation, run_simulation_opts, simulate_run_cfg, Intentions,
    SimOptions, EVIDENCE,
};
use mtrnn_cells::model_file::Model;
use mtrnn_cells::regress::RegressorConfig;
use mtrnn_cells::{AVars, Network, NetworkConfig};
use pvrnn_core::{rng_from_seed, SoftmaxCode};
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
    assert_eq!(lines[0].split(',').count(), 5 + 12 + 10 + 1);
    let tr = std::fs::read_to_string(out.join("transitions.csv")).unwrap();
    assert_eq!(tr.lines().count(), 1 + 9);
    let row = std::fs::read_to_string(out.join("sim_row.csv")).unwrap();
    assert_eq!(row.lines().count(), 1 + 3, "{row}");
    assert!(report.contains("Sim row"), "{report}");
    // all 6 pairs with a preroll of 10
    let opts = SimOptions {
        seeds: 1,
        steps: 40,
        preroll: 10,
        intentions: Intentions::All,
        ..SimOptions::default()
    };
    let out_all = tmp.path().join("out-all");
    run_simulation_opts(&runs, &dataset(), &out_all, &opts).unwrap();
    let tr = std::fs::read_to_string(out_all.join("transitions.csv")).unwrap();
    assert_eq!(tr.lines().count(), 1 + 3 * 6);
    assert!(
        tr.lines()
            .skip(1)
            .all(|l| l.split(',').nth(9) == Some("10")),
        "{tr}"
    );
    for f in ["fig6_pca.png", "fig6_pca.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    // `simulate --burn-in 6 --freeze-first-a`: the same measured steps (rows), other values.
    let out_b = tmp.path().join("out-burn");
    let burn = SimOptions {
        burn_in: 6,
        freeze_first_a: true,
        ..opts
    };
    run_simulation_opts(&runs, &dataset(), &out_b, &burn).unwrap();
    let (a, b) = (
        std::fs::read_to_string(out_all.join("simulation.csv")).unwrap(),
        std::fs::read_to_string(out_b.join("simulation.csv")).unwrap(),
    );
    assert_eq!(
        a.lines().count(),
        b.lines().count(),
        "the measured steps only"
    );
    assert_ne!(a, b, "the burn-in and the frozen slot change the runs");
    // a missing model is an error naming its file
    std::fs::remove_file(runs.join("train-flex/model.bin")).unwrap();
    let e = run_simulation(&runs, &dataset(), &out, 1, 25).unwrap_err();
    assert!(e.to_string().contains("train-flex"), "{e}");
}

/// An untrained paper-sized network with three sequences (the playback, not the learning, is
/// under test).
fn untrained() -> Model {
    let mut rng = rng_from_seed(3);
    let net = Network::<f32>::new(
        NetworkConfig::paper(0.001),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .unwrap();
    let mut a = AVars::zeros(net.config(), 3, 90);
    a.init(net.config(), &mut rng);
    Model {
        net,
        a,
        labels: vec!["A".into(), "B".into(), "C".into()],
    }
}

#[test]
fn with_a_preroll_the_run_follows_the_intention_until_the_evidence_changes() {
    let ds = Dataset::load(dataset()).unwrap();
    let (b, c) = (
        ds.sequence("B").unwrap().values().to_vec(),
        ds.sequence("C").unwrap().values().to_vec(),
    );
    let model = untrained();
    let cfg = RegressorConfig {
        window: 6,
        iterations: 3,
        intention: 1,
        seed: 4,
        ..RegressorConfig::default()
    };
    let p = 9;
    let pre = simulate_run_cfg(&model, &b, &c, p, 16, &cfg).unwrap();
    let own = simulate_run_cfg(&model, &b, &b, 0, 16, &cfg).unwrap();
    let other = simulate_run_cfg(&model, &c, &c, 0, 16, &cfg).unwrap();
    // the first P calls saw the intention's recording: identical to playing B throughout
    assert_eq!(pre.theta[..p * 12], own.theta[..p * 12]);
    assert_ne!(pre.theta[..p * 12], other.theta[..p * 12]);
    // afterwards the evidence is C's and the runs part
    assert_ne!(pre.theta[p * 12..], own.theta[p * 12..]);
}

#[test]
fn a_burn_in_precedes_the_run_and_is_not_in_its_trace() {
    // B calls of open-loop generation first; the run's `steps` calls follow with the playback
    // from its first frame, and only they are in the trace (measured).
    let ds = Dataset::load(dataset()).unwrap();
    let (b, c) = (
        ds.sequence("B").unwrap().values().to_vec(),
        ds.sequence("C").unwrap().values().to_vec(),
    );
    let model = untrained();
    let (burn, steps) = (7, 16);
    let cfg = RegressorConfig {
        window: 6,
        iterations: 3,
        intention: 1,
        seed: 4,
        burn_in: burn,
        ..RegressorConfig::default()
    };
    let run = simulate_run_cfg(&model, &b, &c, 0, steps, &cfg).unwrap();
    assert_eq!(run.theta.len(), steps * 12);
    assert_eq!(run.loss.len(), steps);
    let mut reg = mtrnn_cells::Regressor::new(&model.net, &model.a, cfg.clone()).unwrap();
    for n in 1..=burn {
        // the burn-in discards its postures
        reg.step(&b[(n % 5) * 12..(n % 5) * 12 + 12]).unwrap();
    }
    let mut theta = Vec::new();
    for n in 1..=steps {
        let p = experiment::studies::simulate::playback_posture(n, &b, &c, 0, 12);
        theta.extend_from_slice(&reg.step(p).unwrap().theta_net);
    }
    assert_eq!(run.theta, theta);
    // regression starts W + 1 calls into the run, as without a burn-in
    assert!(run.loss[..6].iter().all(|l| l.is_nan()));
    assert!(run.loss[6..].iter().all(|l| l.is_finite()));
    // and the burn-in changes the run
    let plain = RegressorConfig { burn_in: 0, ..cfg };
    let none = simulate_run_cfg(&model, &b, &c, 0, steps, &plain).unwrap();
    assert_ne!(none.theta, run.theta);
}
