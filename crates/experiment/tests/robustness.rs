//! Issue 13: every input a user can get wrong gets a clear error, and no run is ever stuck.
//! Library-level tests of the training job (resume, lock, temporaries, divergence) and of the
//! model/data-set check; the command-line cases are in `xtask/tests/cli.rs`.

use experiment::data::dataset::Dataset;
use experiment::jobs::models::check_model_fits;
use experiment::jobs::train::{run_training, TrainFile, TrainJob};
use experiment::Error;
use std::fs;
use std::path::{Path, PathBuf};

fn primitives() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives")
}

fn job(out: PathBuf, epochs: u64) -> TrainJob {
    let mut config = TrainFile::default();
    config.train.epochs = epochs;
    config.train.log_every = 5;
    config.train.checkpoint_every = 10;
    TrainJob {
        profile: "mod".into(),
        dataset: primitives(),
        out,
        config,
        resume: false,
        stop_after: None,
        progress: None,
    }
}

/// A copy of the primitives in `dir` with the manifest edited by `edit`.
fn copy_primitives(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    for f in ["A.csv", "B.csv", "C.csv"] {
        fs::copy(primitives().join(f), dir.join(f)).unwrap();
    }
    let m = fs::read_to_string(primitives().join("manifest.toml")).unwrap();
    fs::write(dir.join("manifest.toml"), edit(m)).unwrap();
    dir.to_path_buf()
}

/// A data set of the first `n` joints of the primitives (manifest and CSV columns cut).
fn first_joints(dir: &Path, n: usize) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    for f in ["A.csv", "B.csv", "C.csv"] {
        let text = fs::read_to_string(primitives().join(f)).unwrap();
        let cut: Vec<String> = text
            .lines()
            .map(|l| l.split(',').take(n).collect::<Vec<_>>().join(","))
            .collect();
        fs::write(dir.join(f), cut.join("\n") + "\n").unwrap();
    }
    let m = fs::read_to_string(primitives().join("manifest.toml")).unwrap();
    // keep the first n [[joints]] tables
    let mut out = String::new();
    let mut joints = 0;
    let mut skip = false;
    for line in m.lines() {
        if line.starts_with("[[joints]]") {
            joints += 1;
            skip = joints > n;
        } else if line.starts_with('[') {
            skip = false;
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    fs::write(dir.join("manifest.toml"), out).unwrap();
    dir.to_path_buf()
}

#[test]
fn resume_with_a_changed_configuration_is_refused_and_epochs_are_recorded() {
    // Item 4.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let mut j = job(out.clone(), 20);
    j.stop_after = Some(12);
    assert!(!run_training(j).unwrap().finished);
    let manifest_before = fs::read(out.join("manifest.json")).unwrap();
    let ck_before = fs::read(out.join("checkpoint.bin")).unwrap();
    let other_copy = copy_primitives(&tmp.path().join("copy"), |m| m);
    type Change = Box<dyn Fn(&mut TrainJob)>;
    let changed: Vec<(&str, Change)> = vec![
        (
            "config.train.seed: 1 -> 2",
            Box::new(|j| j.config.train.seed = 2),
        ),
        (
            "config.train.adam.alpha: 0.001 -> 0.002",
            Box::new(|j| j.config.train.adam.alpha = 0.002),
        ),
        (
            "config.network.layers[0].tau: 2.0 -> 3.0",
            Box::new(|j| j.config.network.layers[0].tau = 3.0),
        ),
        (
            "dataset: ",
            Box::new(move |j| j.dataset = other_copy.clone()),
        ),
    ];
    for (want, change) in changed {
        let mut j = job(out.clone(), 20);
        j.resume = true;
        change(&mut j);
        let e = run_training(j).unwrap_err();
        assert!(matches!(e, Error::ResumeMismatch { .. }), "{e}");
        let msg = e.to_string();
        assert!(msg.contains(&out.display().to_string()), "{msg}");
        assert!(msg.contains(want), "{msg} lacks {want}");
        assert_eq!(
            fs::read(out.join("manifest.json")).unwrap(),
            manifest_before
        );
        assert_eq!(fs::read(out.join("checkpoint.bin")).unwrap(), ck_before);
    }
    // More epochs: accepted, and the manifest says so.
    let mut j = job(out.clone(), 30);
    j.resume = true;
    let s = run_training(j).unwrap();
    assert!(s.finished && s.epoch == 30);
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["config"]["config"]["train"]["epochs"], 30);
    assert_eq!(m["config"]["profile"], "mod");
    let changes = m["changes"].as_array().unwrap();
    assert_eq!(changes.len(), 1);
    assert!(
        changes[0]
            .as_str()
            .unwrap()
            .contains("resumed at epoch 10 with config.train.epochs: 20 -> 30"),
        "{changes:?}"
    );
}

#[test]
fn a_run_interrupted_before_its_first_checkpoint_restarts_under_resume() {
    // Item 5.
    let tmp = tempfile::tempdir().unwrap();
    let full = run_training(job(tmp.path().join("full"), 15)).unwrap();
    let out = tmp.path().join("cut");
    let mut j = job(out.clone(), 15);
    j.stop_after = Some(4);
    assert!(!run_training(j).unwrap().finished);
    assert!(out.join("manifest.json").exists());
    assert!(!out.join("checkpoint.bin").exists());
    // Without --resume the directory is refused as before ...
    let e = run_training(job(out.clone(), 15)).unwrap_err();
    assert!(e.to_string().contains("pass --resume"), "{e}");
    // ... with it the run starts again and ends as an uninterrupted one.
    let mut j = job(out.clone(), 15);
    j.resume = true;
    let s = run_training(j).unwrap();
    assert!(s.finished);
    assert_eq!(s.params, full.params);
    assert_eq!(
        fs::read(out.join("model.bin")).unwrap(),
        fs::read(tmp.path().join("full/model.bin")).unwrap()
    );
}

#[test]
fn divergence_stops_at_the_first_non_finite_loss_and_keeps_the_last_checkpoint() {
    // Item 6.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let mut j = job(out.clone(), 200);
    j.config.train.adam.alpha = 1e30;
    j.config.train.checkpoint_every = 1;
    let e = run_training(j).unwrap_err();
    let msg = e.to_string();
    let Error::Diverged {
        epoch,
        last_checkpoint,
        ..
    } = e
    else {
        panic!("not a divergence error: {msg}")
    };
    assert!(epoch < 200, "{msg}");
    assert!(
        msg.contains(&format!("training diverged at epoch {epoch}")),
        "{msg}"
    );
    assert!(msg.contains("lower train.adam.alpha"), "{msg}");
    // The checkpoint on disk is the last finite one: resuming it diverges at the same epoch.
    assert!(!out.join("model.bin").exists());
    if let Some(c) = last_checkpoint {
        assert!(c < epoch);
        assert!(
            msg.contains(&format!("(epoch {c}) is kept in checkpoint.bin")),
            "{msg}"
        );
        let mut j = job(out.clone(), 200);
        j.config.train.adam.alpha = 1e30;
        j.config.train.checkpoint_every = 1;
        j.resume = true;
        let e = run_training(j).unwrap_err();
        assert!(
            matches!(e, Error::Diverged { epoch: e2, .. } if e2 == epoch),
            "{e}"
        );
    }
}

#[test]
fn a_run_directory_in_use_is_refused_and_a_stale_lock_is_taken_over() {
    // Item 7.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("l");
    fs::create_dir_all(&out).unwrap();
    let host = experiment::io::run::hostname();
    let lock = out.join(experiment::io::run::LOCK_FILE);
    // held by a live process (this one)
    fs::write(&lock, format!("{}\n{host}\n", std::process::id())).unwrap();
    let e = run_training(job(out.clone(), 5)).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("in use by process {}", std::process::id())),
        "{msg}"
    );
    assert!(!out.join("manifest.json").exists(), "the second run wrote");
    // held by a process that no longer exists: stale, taken over, removed at the end
    fs::write(&lock, format!("{}\n{host}\n", u32::MAX - 1)).unwrap();
    assert!(run_training(job(out.clone(), 5)).unwrap().finished);
    assert!(!lock.exists());
    // Two jobs at once on one directory: exactly one of them runs.
    let out2 = tmp.path().join("two");
    let results: Vec<_> = std::thread::scope(|s| {
        let h: Vec<_> = (0..2)
            .map(|_| {
                let j = job(out2.clone(), 40);
                s.spawn(move || run_training(j))
            })
            .collect();
        h.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let ok = results.iter().filter(|r| r.is_ok()).count();
    assert_eq!(
        ok,
        1,
        "{:?}",
        results
            .iter()
            .map(|r| r.as_ref().err().map(|e| e.to_string()))
            .collect::<Vec<_>>()
    );
    let err = results
        .iter()
        .find_map(|r| r.as_ref().err())
        .unwrap()
        .to_string();
    assert!(
        err.contains("in use by process") || err.contains("a run is already there"),
        "{err}"
    );
}

#[test]
fn temporary_files_of_a_killed_write_are_removed_on_the_next_start() {
    // Item 8.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t");
    let mut j = job(out.clone(), 20);
    j.stop_after = Some(10);
    run_training(j).unwrap();
    let stale = [
        out.join(".checkpoint.bin.4242.tmp"),
        out.join(".log.csv.Ab3dEf.tmp"),
    ];
    for p in &stale {
        fs::write(p, b"half a file").unwrap();
    }
    let keep = out.join("notes.tmp");
    fs::write(&keep, b"user file").unwrap();
    let mut j = job(out.clone(), 20);
    j.resume = true;
    assert!(run_training(j).unwrap().finished);
    for p in &stale {
        assert!(!p.exists(), "{} left", p.display());
    }
    assert!(keep.exists(), "a user's file was removed");
}

#[test]
fn a_model_and_a_data_set_that_do_not_fit_are_an_error_naming_both() {
    // Item 2 (the command line: xtask/tests/cli.rs).
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("m");
    assert!(run_training(job(out.clone(), 3)).unwrap().finished);
    let model_path = out.join("model.bin");
    let model = mtrnn_cells::model_file::load_model(&model_path).unwrap();
    let fits = |dir: &Path| {
        let ds = Dataset::load(dir).unwrap();
        check_model_fits(&model, &model_path, &ds, dir)
    };
    fits(&primitives()).unwrap();
    // the same joints in another order
    let swapped = copy_primitives(&tmp.path().join("swapped"), |m| {
        // joints 3 and 5 share their limits
        m.replacen("left_arm/joint_3", "TMP", 1)
            .replacen("left_arm/joint_5", "left_arm/joint_3", 1)
            .replacen("TMP", "left_arm/joint_5", 1)
    });
    let e = fits(&swapped).unwrap_err().to_string();
    assert!(e.contains(&model_path.display().to_string()), "{e}");
    assert!(e.contains(&swapped.display().to_string()), "{e}");
    assert!(
        e.contains(
            "joint 3 is 'left_arm/joint_3' in the model, 'left_arm/joint_5' in the data set"
        ),
        "{e}"
    );
    // other limits
    let limits = copy_primitives(&tmp.path().join("limits"), |m| {
        m.replacen("min_rad = -1.1344640137963142", "min_rad = -1.2", 1)
    });
    let e = fits(&limits).unwrap_err().to_string();
    assert!(e.contains("joint 1 (left_arm/joint_1) has limits"), "{e}");
    // fewer joints: an error, not a panic, in check and in eval
    let six = first_joints(&tmp.path().join("six"), 6);
    let e = fits(&six).unwrap_err().to_string();
    assert!(
        e.contains("the model has 12 joints, the data set 6; the first missing from the data set is joint 7 (right_arm/joint_1)"),
        "{e}"
    );
    let dump = tmp.path().join("eval.safetensors");
    let e = experiment::jobs::eval::eval_dump(&model_path, &six, 1, &dump).unwrap_err();
    assert!(matches!(e, Error::Mismatch { .. }), "{e}");
    assert!(!dump.exists());
    let e = experiment::jobs::eval::eval_dump(&model_path, &swapped, 1, &dump).unwrap_err();
    assert!(matches!(e, Error::Mismatch { .. }), "{e}");
    // a 6-joint model on the 12-joint data
    let out6 = tmp.path().join("m6");
    let mut j = job(out6.clone(), 3);
    j.dataset = six.clone();
    assert!(run_training(j).unwrap().finished);
    let e = experiment::jobs::eval::eval_dump(&out6.join("model.bin"), &primitives(), 1, &dump)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the model has 6 joints, the data set 12; the first missing from the model is joint 7 (right_arm/joint_1)"),
        "{e}"
    );
}

#[test]
fn figures_with_zero_seeds_is_an_error() {
    // Item 10.
    let tmp = tempfile::tempdir().unwrap();
    let e = experiment::studies::figures::training_figures(tmp.path(), &tmp.path().join("f"), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--seeds 0"), "{e}");
    assert!(!tmp.path().join("f").exists());
}

#[test]
fn a_bad_plant_table_in_the_protocol_config_names_the_file() {
    // Item 16: used to surface during the first trial as "control demo: plant: ..." without
    // the file.
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("p.toml");
    for (text, key) in [
        (
            "[plant]\nviscous = [0.1, 0.2]\n",
            "`plant.viscous` = 2 values, the robot `torobo` has 16 joints: must have one value per \
             joint (the robot's description gives them)",
        ),
        (
            "[plant]\nservo_damping = -1.0\n",
            "`plant.servo_damping` = -1: must be finite and > 0",
        ),
        (
            "[plant]\nmodel_perturbation = 2.0\n",
            "`plant.model_perturbation` = 2:",
        ),
    ] {
        fs::write(&p, text).unwrap();
        let e = experiment::studies::protocol::ProtocolConfig::from_toml_file(&p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&format!("{}: {key}", p.display())), "{e}");
        assert!(!e.contains("control demo"), "{e}");
    } // A partial table keeps the robot's values for the keys it omits.
    fs::write(&p, "[plant]\nseed = 3\n[controller]\ndelta = 0.01\n").unwrap();
    let c = experiment::studies::protocol::ProtocolConfig::from_toml_file(&p).unwrap();
    let d = experiment::studies::protocol::ProtocolConfig::default();
    assert_eq!((c.plant.seed, &c.plant.viscous), (3, &d.plant.viscous));
    assert_eq!(
        (&c.controller.delta, &c.controller.tau_th),
        (&vec![0.01], &d.controller.tau_th)
    );
}

#[test]
fn figures_name_the_run_manifest_and_do_not_fall_back_to_another_data_set() {
    // Item 13.
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let mut j = job(runs.join("train-rigid"), 3);
    j.profile = "rigid".into();
    assert!(run_training(j).unwrap().finished);
    let mpath = runs.join("train-rigid/manifest.json");
    let text = fs::read_to_string(&mpath).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["config"].as_object_mut().unwrap().remove("dataset");
    fs::write(&mpath, serde_json::to_string(&m).unwrap()).unwrap();
    let out = tmp.path().join("fig");
    let e = experiment::studies::figures::training_figures(&runs, &out, 1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&mpath.display().to_string()) && e.contains("config.dataset"),
        "{e}"
    );
    fs::remove_file(&mpath).unwrap();
    let e = experiment::studies::figures::training_figures(&runs, &out, 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&mpath.display().to_string()), "{e}");
}

#[test]
fn values_a_profile_or_the_protocol_would_replace_are_reported() {
    // Item 3: a layer's w under a profile is reported (printed by the command line; the
    // manifest records the w used); regressor.intention/seed in a protocol config are errors.
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("t.toml");
    fs::write(
        &p,
        "[[network.layers]]\nd = 40\nz = 4\ntau = 2.0\nw = 0.005\n\n\
         [[network.layers]]\nd = 10\nz = 1\ntau = 10.0\nw = 0.001\n",
    )
    .unwrap();
    TrainFile::load(&p).unwrap();
    let notes = experiment::jobs::train::profile_w_overrides(&p, 0.001).unwrap();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(notes[0].starts_with(&p.display().to_string()), "{notes:?}");
    assert!(
        notes[0].contains("network.layers[0].w = 0.005 is replaced by the profile's w = 0.001"),
        "{notes:?}"
    );
    let notes = experiment::jobs::train::profile_w_overrides(&p, 0.01).unwrap();
    assert_eq!(notes.len(), 2, "{notes:?}");
    fs::write(&p, "[train]\nepochs = 10\n").unwrap();
    let notes = experiment::jobs::train::profile_w_overrides(&p, 0.01).unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    for key in ["intention = 1", "seed = 4"] {
        fs::write(&p, format!("[regressor]\n{key}\n")).unwrap();
        let e = experiment::studies::protocol::ProtocolConfig::from_toml_file(&p)
            .unwrap_err()
            .to_string();
        let (k, v) = key.split_once(" = ").unwrap();
        assert!(
            e.starts_with(&format!("{}: `regressor.{k}` = {v}: ", p.display()))
                && e.contains("the protocol sets it per trial"),
            "{e}"
        );
    }
    fs::write(&p, "[regressor]\nwindow = 10\n").unwrap();
    assert_eq!(
        experiment::studies::protocol::ProtocolConfig::from_toml_file(&p)
            .unwrap()
            .regressor
            .window,
        10
    );
}
