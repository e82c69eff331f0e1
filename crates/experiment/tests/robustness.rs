//! Issue 13: every input a user can get wrong gets a clear error, and no run is ever stuck.
//! Library-level tests of the training job (resume, lock, temporaries, divergence) and of the
//! model/data-set check; the command-line cases are in `xtask/tests/cli.rs`.

use experiment::data::dataset::Dataset;
use experiment::jobs::models::check_model_fits;
use experiment::jobs::train::{run_training, TrainFile, TrainJob};
use hri_sim::Error;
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
    assert!(matches!(e.sim(), Some(Error::Mismatch { .. })), "{e}");
    assert!(!dump.exists());
    let e = experiment::jobs::eval::eval_dump(&model_path, &swapped, 1, &dump).unwrap_err();
    assert!(matches!(e.sim(), Some(Error::Mismatch { .. })), "{e}");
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

// ---- Issue 24: runs, sweeps and configs ----

/// Writes `text` to `dir/name` and returns the path.
fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

#[test]
fn out_of_range_regressor_values_are_refused_when_a_protocol_config_is_read() {
    // R6 (and R17: the file is named).
    let tmp = tempfile::tempdir().unwrap();
    for (body, key) in [
        ("window = 0", "regressor.window"),
        ("iterations = 0", "regressor.iterations"),
        ("adam = { alpha = -1.0 }", "regressor.adam.alpha"),
        ("w = -1.0", "regressor.w"),
        ("posterior_steps = 1000", "regressor.posterior_steps"),
    ] {
        let p = write(tmp.path(), "p.toml", &format!("[regressor]\n{body}\n"));
        let e = experiment::studies::protocol::ProtocolConfig::from_toml_file(&p)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("{}: `{key}` = ", p.display())),
            "{body}: {e}"
        );
    }
}

#[test]
fn training_and_teach_config_errors_name_the_file() {
    // R17: values a config file sets out of range are errors naming the file when it is read.
    let tmp = tempfile::tempdir().unwrap();
    for (body, key) in [
        ("[train]\nepochs = 0\n", "train.epochs"),
        ("[train.adam]\nalpha = -1.0\n", "train.adam.alpha"),
        ("dsoft_deg = 0.0\n", "dsoft_deg"),
    ] {
        let p = write(tmp.path(), "t.toml", body);
        let e = TrainFile::load(&p).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: `{key}` = ", p.display())),
            "{body}: {e}"
        );
    }
    for (body, key) in [
        ("lead_in_s = 0.3\n", "lead_in_s"),
        (
            "[controller]\ntick_rate_hz = 0.0\n",
            "controller.tick_rate_hz",
        ),
        (
            "[controller]\ntick_rate_hz = 10.0\nfilter_cutoff_hz = 2.0\n",
            "controller.tick_rate_hz",
        ),
        (
            "[plant]\nencoder_counts_per_rev = 1.0\n",
            "plant.encoder_counts_per_rev",
        ),
    ] {
        let p = write(tmp.path(), "teach.toml", body);
        let e = experiment::jobs::teach::TeachConfig::from_toml_file(&p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains(&format!("`{key}` = ")),
            "{body}: {e}"
        );
    }
}

#[test]
fn a_checkpoint_of_another_run_is_refused_on_resume() {
    // R13: checkpoint.bin copied from a run of another seed (same profile, same sizes).
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    let mut ja = job(a.clone(), 20);
    ja.stop_after = Some(10);
    assert!(!run_training(ja).unwrap().finished);
    let mut jb = job(b.clone(), 20);
    jb.config.train.seed = 9;
    jb.stop_after = Some(10);
    run_training(jb).unwrap();
    fs::copy(b.join("checkpoint.bin"), a.join("checkpoint.bin")).unwrap();
    let manifest = fs::read(a.join("manifest.json")).unwrap();
    let mut again = job(a.clone(), 20);
    again.resume = true;
    let e = run_training(again).unwrap_err().to_string();
    assert!(
        e.contains("checkpoint.bin") && e.contains("this checkpoint is of another run"),
        "{e}"
    );
    assert_eq!(fs::read(a.join("manifest.json")).unwrap(), manifest);
    // the run's own checkpoint still resumes, with more epochs too
    let mut own = job(b.clone(), 30);
    own.config.train.seed = 9;
    own.resume = true;
    assert!(run_training(own).unwrap().finished);
}

#[test]
fn a_lock_from_another_host_with_a_stale_heartbeat_is_taken_over() {
    // R1: a lock written on another host (a requeued Slurm task's earlier node) is stale once
    // its heartbeat is older than the timeout; a fresh one is respected and the message says
    // what is taken over automatically.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("l");
    fs::create_dir_all(&out).unwrap();
    let lock = out.join(experiment::io::run::LOCK_FILE);
    fs::write(&lock, "4242\nsome-other-node\n\n").unwrap();
    let e = run_training(job(out.clone(), 5)).unwrap_err().to_string();
    for n in [
        "in use by process 4242 on some-other-node",
        "heartbeat 0 s ago",
        "taken over automatically",
        "heartbeat is older than 120 s",
    ] {
        assert!(e.contains(n), "lacks '{n}': {e}");
    }
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(121);
    fs::File::options()
        .append(true)
        .open(&lock)
        .unwrap()
        .set_modified(old)
        .unwrap();
    assert!(run_training(job(out.clone(), 5)).unwrap().finished);
    assert!(!lock.exists());
}

#[test]
fn a_log_axis_over_extreme_values_is_drawn_and_a_killed_saves_temporary_is_removed() {
    // R9: w = 1e300 or 1e-300 on the log axis of compliance_vs_w used to spin forever.
    use experiment::plot::{Figure, LineChart, Panel, Series};
    let tmp = tempfile::tempdir().unwrap();
    for (k, xs) in [
        vec![1e-5, 1e300],
        vec![1e-300, 1e-3],
        vec![1e-300, 1e300],
        vec![1e300, 1e300],
    ]
    .into_iter()
    .enumerate()
    {
        let stem = tmp.path().join(format!("f{k}"));
        if k == 0 {
            // what a kill during an earlier save leaves
            fs::write(tmp.path().join(".f0.png.Ab12Cd.png"), b"").unwrap();
        }
        let (tx, rx) = std::sync::mpsc::channel();
        let s = stem.clone();
        std::thread::spawn(move || {
            let fig = Figure::single(Panel::Line(LineChart {
                title: "w".into(),
                series: vec![Series::line("s", xs, vec![0.5, 0.7])],
                log_x: true,
                ..LineChart::default()
            }));
            let _ = tx.send(fig.save(&s).map(|_| ()).map_err(|e| e.to_string()));
        });
        let r = rx
            .recv_timeout(std::time::Duration::from_secs(120))
            .unwrap_or_else(|_| panic!("case {k}: the figure did not finish in 120 s"));
        r.unwrap();
        assert!(fs::metadata(stem.with_extension("png")).unwrap().len() > 0);
    }
    let left: Vec<String> = fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_protocol_that_fails_after_starting_is_marked_failed() {
    // R16: here Fig. 8 cannot be written (its directory is a file), after every trial ran.
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    for p in ["rigid", "mod", "flex"] {
        let mut j = job(runs.join(format!("train-{p}")), 2);
        j.profile = p.into();
        run_training(j).unwrap();
    }
    let mut cfg = experiment::studies::protocol::ProtocolConfig {
        steps: 6,
        trials: 1,
        playback_preroll: 2,
        ..Default::default()
    };
    cfg.regressor.window = 3;
    cfg.regressor.iterations = 1;
    cfg.observer.epochs = 5;
    let out = tmp.path().join("protocol");
    let figures = write(tmp.path(), "not-a-directory", "");
    let e = experiment::studies::protocol::run_protocol(&runs, &primitives(), &out, &figures, &cfg)
        .unwrap_err()
        .to_string();
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "failed", "{m}");
    assert_eq!(m["error"].as_str(), Some(e.as_str()));
    assert!(m["end_time"].is_string());
}

/// A grid of `mod` x the training seeds `seeds` x prerolls `prerolls`, tiny stages.
fn small_grid(dir: &Path, name: &str, seeds: &str, prerolls: &str) -> PathBuf {
    write(
        dir,
        name,
        &format!(
            "[base]\ndataset = {:?}\n[base.train.train]\nepochs = 4\nlog_every = 2\n\
             checkpoint_every = 2\n[base.simulate]\nsteps = 8\nseeds = 1\n\
             [base.simulate.regressor]\nwindow = 3\niterations = 1\n[axes]\n\
             profile = [\"mod\"]\n\"train.seed\" = [{seeds}]\n\"simulate.preroll\" = [{prerolls}]\n",
            primitives().to_str().unwrap()
        ),
    )
}

#[test]
fn a_second_grid_in_a_sweep_directory_is_refused_unless_it_extends_the_first() {
    // R7: sweep.json was last-writer-wins, so grid B's run summarised grid A.
    use experiment::sweep::{jobs::SweepIndex, run_grid, Grid, RunOptions};
    let tmp = tempfile::tempdir().unwrap();
    let a = Grid::load(&small_grid(tmp.path(), "a.toml", "1", "0")).unwrap();
    let b = Grid::load(&small_grid(tmp.path(), "b.toml", "1", "2")).unwrap();
    let ext = Grid::load(&small_grid(tmp.path(), "more-seeds.toml", "1, 2", "0")).unwrap();
    let out = tmp.path().join("out");
    let mut opts = RunOptions::new(&out);
    opts.progress = false;
    opts.stop_after_epochs = Some(0); // writes the index, trains nothing
    run_grid(&a, &opts).unwrap();
    let recorded = fs::read(out.join("sweep.json")).unwrap();
    let e = run_grid(&b, &opts).unwrap_err().to_string();
    for n in ["a.toml", "b.toml", "sweep.json", "lacks 1 of them"] {
        assert!(e.contains(n), "lacks '{n}': {e}");
    }
    assert_eq!(fs::read(out.join("sweep.json")).unwrap(), recorded);
    // an extension (more seeds) keeps every recorded job: accepted, its index replaces
    run_grid(&ext, &opts).unwrap();
    let idx = SweepIndex::load(&out).unwrap();
    assert_eq!(idx.jobs.len(), 2);
    assert!(idx.grid.ends_with("more-seeds.toml"), "{}", idx.grid);
    // and the first grid is now a part of the recorded one, not all of it
    assert!(run_grid(&a, &opts).is_err());
}
