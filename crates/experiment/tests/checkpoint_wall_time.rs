//! Issue 13, item 5: a checkpoint is written at least every `PVRNN_CHECKPOINT_SECONDS` of wall
//! time (default 30 s), whatever `train.checkpoint_every` says, so an interrupted run loses at
//! most that much work. Alone in its test binary: it sets the environment variable.

use experiment::jobs::train::{run_training, TrainFile, TrainJob, CHECKPOINT_SECONDS_ENV};
use std::path::PathBuf;

fn job(out: PathBuf) -> TrainJob {
    let mut config = TrainFile::default();
    config.train.epochs = 12;
    config.train.log_every = 4;
    config.train.checkpoint_every = 1_000_000;
    TrainJob {
        profile: "flex".into(),
        dataset: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives"),
        out,
        config,
        resume: false,
        stop_after: None,
        progress: None,
    }
}

#[test]
fn an_interrupted_run_keeps_the_work_of_the_last_interval() {
    std::env::set_var(CHECKPOINT_SECONDS_ENV, "0");
    let tmp = tempfile::tempdir().unwrap();
    let full = run_training(job(tmp.path().join("full"))).unwrap();
    let out = tmp.path().join("cut");
    let mut j = job(out.clone());
    j.stop_after = Some(7);
    assert!(!run_training(j).unwrap().finished);
    assert!(
        out.join("checkpoint.bin").exists(),
        "no checkpoint after 7 epochs with a zero interval"
    );
    // the log on disk holds the rows of the work done (epoch 4)
    let log = experiment::jobs::train::read_log(&out.join("log.csv")).unwrap();
    assert_eq!(log.iter().map(|r| r.epoch).collect::<Vec<_>>(), vec![4]);
    let mut j = job(out.clone());
    j.resume = true;
    let s = run_training(j).unwrap();
    assert!(s.finished);
    assert_eq!(s.params, full.params);
}
