//! Issue 24: the command-line cases of recordings (`draw --input`, `--record-trials`),
//! `ros trial` and the memory limit, run on the built binary in temporary directories. Each
//! asserts the exit code, that the message names the file or the option and its value, and
//! that nothing ran (no output created).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use hri_record::msg::{Header, JointState, Time};
use hri_record::McapFile;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn primitives() -> PathBuf {
    repo().join("datasets/primitives")
}

fn fixture_model() -> PathBuf {
    repo().join("crates/experiment/tests/fixtures/models/mod.bin")
}

fn run(cwd: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args(args)
        .current_dir(cwd)
        .env_remove("PVRNN_MEMORY_LIMIT");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run xtask")
}

/// Asserts a failure with exit code `code` whose stderr holds every one of `needles`.
fn fails(out: &Output, code: i32, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "a panic: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks '{n}': {err}");
    }
    err
}

/// A recording of `/joint_states` naming `names` (10 messages, 1 kHz).
fn joint_states_recording(path: &Path, names: &[&str]) {
    recording(path, names, None);
}

/// [`joint_states_recording`], with `urdf` as a latched `/robot_description` first when given.
fn recording(path: &Path, names: &[&str], urdf: Option<&str>) {
    let mut f = McapFile::create(path).unwrap();
    if let Some(text) = urdf {
        let mut desc = f
            .ros2_channel::<hri_record::msg::StringMsg>("/robot_description", true)
            .unwrap();
        let msg = hri_record::msg::StringMsg { data: text.into() };
        f.write(&mut desc, 0, &msg).unwrap();
    }
    let mut ch = f
        .ros2_channel::<JointState>("/joint_states", false)
        .unwrap();
    for k in 0..10u64 {
        let msg = JointState {
            header: Header {
                stamp: Time::from_nanos(k * 1_000_000),
                frame_id: String::new(),
            },
            name: names.iter().map(|s| s.to_string()).collect(),
            position: vec![0.1; names.len()],
            velocity: vec![],
            effort: vec![],
        };
        f.write(&mut ch, k * 1_000_000, &msg).unwrap();
    }
    f.finish().unwrap();
}

#[test]
fn draw_refuses_unknown_joint_names_and_corrupted_recordings() {
    // R10: an unknown name drew the zero posture with exit 0.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let p = t.join("r.mcap");
    joint_states_recording(&p, &["left_arm/joint_1", "lefft_arm/joint_2"]);
    let out = run(t, &["draw", "--input", "r.mcap", "--no-gif"], &[]);
    fails(
        &out,
        1,
        &["r.mcap", "'lefft_arm/joint_2' is not a joint of the model"],
    );
    assert!(!t.join("r.png").exists());
    // Known names draw.
    joint_states_recording(&p, &["left_arm/joint_1", "left_arm/joint_2"]);
    let out = run(t, &["draw", "--input", "r.mcap", "--no-gif"], &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(t.join("r.png").exists());
    // R2: a chunk's uncompressed size overwritten: this aborted with "memory allocation of
    // 3474308516753584188 bytes failed". The chunk is the first record after the header.
    let mut b = fs::read(&p).unwrap();
    let header_len = u64::from_le_bytes(b[9..17].try_into().unwrap()) as usize;
    let chunk = 8 + 9 + header_len;
    assert_eq!(b[chunk], 0x06, "a chunk follows the header");
    b[chunk + 9 + 16..chunk + 9 + 24].copy_from_slice(&3_474_308_516_753_584_188u64.to_le_bytes());
    fs::write(t.join("bad.mcap"), &b).unwrap();
    let out = run(t, &["draw", "--input", "bad.mcap", "--no-gif"], &[]);
    fails(&out, 1, &["bad.mcap", "chunk at byte"]);
    assert!(!t.join("bad.png").exists());
}

/// A recording of the UR5 (its URDF as `/robot_description`, `/joint_states` by its names, the
/// wrist joints absent) draws without `--robot`: the tree is the recording's own, the absent
/// joints locked; a name the recorded URDF lacks is refused naming it.
#[test]
fn draw_takes_the_robot_from_the_recording() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let urdf =
        fs::read_to_string(repo().join("crates/torobo-model/robots/ur5/ur5_robot.urdf")).unwrap();
    let write = |path: &Path, names: &[&str]| recording(path, names, Some(&urdf));
    write(
        &t.join("ur5.mcap"),
        &["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"],
    );
    let out = run(t, &["draw", "--input", "ur5.mcap", "--no-gif"], &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(t.join("ur5.png").exists());
    write(
        &t.join("bad.mcap"),
        &["shoulder_pan_joint", "left_arm/joint_1"],
    );
    let out = run(t, &["draw", "--input", "bad.mcap", "--no-gif"], &[]);
    fails(
        &out,
        1,
        &["bad.mcap", "'left_arm/joint_1' is not a joint of the model"],
    );
}

#[test]
fn record_trials_that_match_no_trial_are_refused_before_anything_runs() {
    // R11: these were accepted; DIR stayed empty after a full run.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    fs::write(t.join("one.toml"), "trials = 1\n").unwrap();
    let ds = primitives();
    for (sel, config) in [("BC:4", None), ("BD:1", None), ("BC:3", Some("one.toml"))] {
        let mut args = vec![
            "protocol",
            "--runs",
            "no-runs",
            "--dataset",
            ds.to_str().unwrap(),
            "--out",
            "out",
            "--figures",
            "figs",
            "--record",
            "rec",
            "--record-trials",
            sel,
        ];
        if let Some(c) = config {
            args.extend(["--config", c]);
        }
        let out = run(t, &args, &[]);
        fails(
            &out,
            1,
            &["--record-trials", &format!("'{sel}'"), "matches no trial"],
        );
        for d in ["rec", "out", "figs"] {
            assert!(!t.join(d).exists(), "{sel}: {d} was created");
        }
    }
    let out = run(
        t,
        &[
            "simulate",
            "--runs",
            "no-runs",
            "--dataset",
            ds.to_str().unwrap(),
            "--out",
            "out",
            "--seeds",
            "2",
            "--record",
            "rec",
            "--record-trials",
            "BC:2",
        ],
        &[],
    );
    fails(
        &out,
        1,
        &[
            "'BC:2'",
            "matches no trial of the simulation",
            "seeds 0..=1",
        ],
    );
    assert!(!t.join("rec").exists() && !t.join("out").exists());
}

/// The primitives with the right arm's joints listed first in the manifest.
fn right_arm_first(dir: &Path) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    for f in ["A.csv", "B.csv", "C.csv"] {
        fs::copy(primitives().join(f), dir.join(f)).unwrap();
    }
    let m = fs::read_to_string(primitives().join("manifest.toml")).unwrap();
    let first = m.find("[[joints]]").unwrap();
    let seqs = m.find("[[sequences]]").unwrap();
    let blocks: Vec<String> = m[first..seqs]
        .split("[[joints]]")
        .filter(|b| !b.trim().is_empty())
        .map(|b| format!("[[joints]]{b}"))
        .collect();
    let (left, right): (Vec<_>, Vec<_>) = blocks.iter().partition(|b| b.contains("left_arm"));
    assert_eq!((left.len(), right.len()), (6, 6));
    let mut out = m[..first].to_string();
    for b in right.iter().chain(left.iter()) {
        out.push_str(b);
    }
    out.push_str(&m[seqs..]);
    fs::write(dir.join("manifest.toml"), out).unwrap();
    dir.to_path_buf()
}

#[test]
fn ros_trial_checks_its_options_the_memory_and_the_model_against_the_data_set() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let model = fixture_model();
    let m = model.to_str().unwrap();
    let ds = primitives();
    let d = ds.to_str().unwrap();
    let trial = |extra: &[&str]| {
        let mut args = vec![
            "ros",
            "trial",
            "--model",
            m,
            "--dataset",
            d,
            "--domain",
            "97",
        ];
        args.extend_from_slice(extra);
        run(t, &args, &[])
    };
    // R15: p(I) NaN with exit 0; trial 0 ran though the help says 1..=3.
    fails(
        &trial(&["--steps", "0"]),
        1,
        &["--steps", "0", "at least one network step"],
    );
    fails(&trial(&["--trial", "0"]), 1, &["--trial", "0", "1..=3"]);
    fails(&trial(&["--trial", "4"]), 1, &["--trial", "4", "1..=3"]);
    // R4: this aborted ("memory allocation of 200000000000 bytes failed").
    fails(
        &trial(&["--steps", "1000000000"]),
        1,
        &[
            "ros2 trial: --steps 1000000000: the records of the trial's steps",
            "needs about",
            "above the memory limit",
        ],
    );
    // R17: the option and the value.
    fails(
        &trial(&["--target", "Z"]),
        1,
        &["--target", "Z", "has no primitive"],
    );
    fails(
        &trial(&["--intention", "Z"]),
        1,
        &["--intention", "Z", "mod.bin"],
    );
    // The robot comes from its description file: an unreadable one is refused, named.
    let missing = t.join("no_robot.toml");
    fails(
        &trial(&["--robot", missing.to_str().unwrap()]),
        1,
        &["--robot", "no_robot.toml"],
    );
    // R3: exit 0 and p(I) 0.917.
    let swapped = right_arm_first(&t.join("swapped"));
    let out = run(
        t,
        &[
            "ros",
            "trial",
            "--model",
            m,
            "--dataset",
            swapped.to_str().unwrap(),
            "--steps",
            "4",
        ],
        &[],
    );
    fails(
        &out,
        1,
        &[
            "mod.bin",
            "does not fit the data set",
            "swapped",
            "joint 1 is 'left_arm/joint_1'",
        ],
    );
}

#[test]
fn the_memory_limit_honours_rlimit_as_and_names_its_bound() {
    // R5: only MemTotal was read; under `ulimit -v` a job estimated inside the limit aborted.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let model = fixture_model();
    // About 2.2 GiB of generated steps: below 3/4 of this machine's memory, above 1.5 GiB.
    let args = [
        "generate",
        "--model",
        model.to_str().unwrap(),
        "--steps",
        "3000000",
        "--out",
        "g.csv",
    ];
    let out = Command::new("prlimit")
        .arg(format!("--as={}", 3u64 << 29))
        .arg("--")
        .arg(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(t)
        .env_remove("PVRNN_MEMORY_LIMIT")
        .output()
        .expect("run prlimit");
    fails(&out, 1, &["needs about", "RLIMIT_AS (ulimit -v)", "ulimit"]);
    assert!(!t.join("g.csv").exists());
    // The soft limit, when it is the smallest, is named and can be raised.
    let out = run(t, &args, &[("PVRNN_MEMORY_LIMIT", "1Gi")]);
    fails(
        &out,
        1,
        &[
            "above the memory limit of 1.0 GiB (PVRNN_MEMORY_LIMIT)",
            "set PVRNN_MEMORY_LIMIT",
        ],
    );
}

#[test]
fn an_unparsable_memory_limit_is_an_error_naming_the_variable_and_value() {
    // R8: each silently fell back to the default.
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let model = fixture_model();
    let args = [
        "generate",
        "--model",
        model.to_str().unwrap(),
        "--steps",
        "10",
        "--out",
        "g.csv",
    ];
    for bad in ["2Gx", "abc", "", "0", "-1", "inf", "nan"] {
        let out = run(t, &args, &[("PVRNN_MEMORY_LIMIT", bad)]);
        fails(&out, 1, &["PVRNN_MEMORY_LIMIT", &format!("'{bad}'")]);
        assert!(!t.join("g.csv").exists(), "{bad:?}");
    }
    let out = run(t, &args, &[("PVRNN_MEMORY_LIMIT", "2Gi")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
