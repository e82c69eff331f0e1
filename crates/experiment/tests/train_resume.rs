//! Training jobs: an interrupted run resumed from its checkpoint ends with exactly the
//! parameters of an uninterrupted one; and the paper's training claims on a shortened run.

use experiment::jobs::train::{read_log, run_training, TrainFile, TrainJob};
use std::path::PathBuf;

fn job(profile: &str, out: PathBuf, epochs: u64) -> TrainJob {
    let mut config = TrainFile::default();
    config.train.epochs = epochs;
    config.train.log_every = 50;
    config.train.checkpoint_every = 100;
    TrainJob {
        profile: profile.into(),
        dataset: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives"),
        out,
        config,
        resume: false,
        stop_after: None,
        progress: None,
    }
}

#[test]
fn killed_run_resumes_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let full = run_training(job("mod", tmp.path().join("full"), 300)).unwrap();
    assert!(full.finished);
    // Interrupted after 250 epochs of the first session: the checkpoint is at 200.
    let mut j = job("mod", tmp.path().join("cut"), 300);
    j.stop_after = Some(250);
    let cut = run_training(j).unwrap();
    assert!(!cut.finished);
    assert!(!experiment::io::run::RunDir::is_finished(
        tmp.path().join("cut")
    ));
    let mut j = job("mod", tmp.path().join("cut"), 300);
    j.resume = true;
    let resumed = run_training(j).unwrap();
    assert!(resumed.finished);
    assert_eq!(resumed.params, full.params, "resumed parameters differ");
    let a = read_log(&tmp.path().join("full/log.csv")).unwrap();
    let b = read_log(&tmp.path().join("cut/log.csv")).unwrap();
    assert_eq!(a.len(), 6);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (x.epoch, x.recon, x.loss, x.gen_mse),
            (y.epoch, y.recon, y.loss, y.gen_mse)
        );
    }
    assert!(tmp.path().join("cut/model.bin").exists());
    assert!(experiment::io::run::RunDir::is_finished(
        tmp.path().join("cut")
    ));
    // A second fresh run into the same directory is refused, naming it.
    let e = run_training(job("mod", tmp.path().join("full"), 300)).unwrap_err();
    assert!(e.to_string().contains("a run is already there"), "{e}");
}

#[test]
fn unknown_profile_and_bad_config_are_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let e = run_training(job("soft", tmp.path().join("x"), 10)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown profile 'soft': expected rigid, mod or flex"
    );
    let p = tmp.path().join("bad.toml");
    std::fs::write(&p, "[train]\nepochs = 10\nlearning_rate = 3\n").unwrap();
    let e = TrainFile::load(&p).unwrap_err().to_string();
    assert!(
        e.starts_with(&p.display().to_string()) && e.contains("learning_rate"),
        "{e}"
    );
    let mut j = job("mod", tmp.path().join("y"), 10);
    j.config.train.adam.alpha = -1.0;
    let e = run_training(j).unwrap_err().to_string();
    assert_eq!(e, "`train.adam.alpha` = -1: must be > 0");
}

#[test]
fn eval_dump_has_noise_terms_and_gradients() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run_training(job("rigid", tmp.path().join("r"), 20)).unwrap();
    assert!(s.finished);
    let out = tmp.path().join("eval.safetensors");
    let ds = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives");
    let loss =
        experiment::jobs::eval::eval_dump(&tmp.path().join("r/model.bin"), &ds, 7, &out).unwrap();
    let d = mtrnn_cells::export::read_eval_dump(&out).unwrap();
    let get = |n: &str| {
        d.tensors
            .iter()
            .find(|t| t.0 == n)
            .unwrap_or_else(|| panic!("{n} missing"))
    };
    assert_eq!(get("noise.layer0.eps").1, vec![90, 3, 4]);
    assert_eq!(get("grad.out.W_dx").1, vec![286, 40]);
    assert_eq!(get("grad.a.layer1.a_mu").1, vec![3, 90, 1]);
    match &get("loss.total").2 {
        mtrnn_cells::export::TensorData::F64(v) => assert!((v[0] - loss).abs() < 1e-12),
        _ => panic!("loss.total should be f64"),
    }
    let e =
        experiment::jobs::eval::eval_dump(&tmp.path().join("nope.bin"), &ds, 7, &out).unwrap_err();
    assert!(e.to_string().contains("nope.bin"), "{e}");
}

#[test]
fn a_profile_run_resumes_as_custom_only_with_the_same_w() {
    let tmp = tempfile::tempdir().unwrap();
    let mut j = job("rigid", tmp.path().join("r"), 200);
    j.stop_after = Some(100);
    assert!(!run_training(j).unwrap().finished);
    let custom = |w: f64| {
        let mut j = job(
            experiment::jobs::train::CONFIGURED_W,
            tmp.path().join("r"),
            200,
        );
        j.config.network.layers.iter_mut().for_each(|l| l.w = w);
        j.resume = true;
        j
    };
    let e = run_training(custom(0.02)).unwrap_err().to_string();
    assert!(
        e.contains("checkpoint is of profile 'rigid', not 'custom'"),
        "{e}"
    );
    assert!(run_training(custom(0.01)).unwrap().finished);
}
