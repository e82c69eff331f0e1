//! `cargo xtask import` on the built binary: a hand-made CSV and a project recording import
//! into data sets that load; a recording with a gap fails with exit code 1, a message naming
//! the file and the gap, and nothing written; a malformed option is a usage error (2).

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use experiment::data::dataset::Dataset;
use hri_record::msg::{Header, JointState, Time};
use hri_record::McapFile;
use torobo_model::RobotDescription;

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .expect("run xtask")
}

/// A CSV of the Torobo's learned joints at 20 Hz for 10 s; rows whose index `drop` accepts
/// are left out.
fn csv(path: &Path, drop: impl Fn(usize) -> bool) {
    let joints = RobotDescription::torobo().learned_joints();
    let mut text = String::from("time");
    for j in &joints {
        text.push(',');
        text.push_str(&j.name);
    }
    text.push('\n');
    for k in (0..=200).filter(|&k| !drop(k)) {
        let t = k as f64 / 20.0;
        text.push_str(&format!("{t}"));
        for (i, j) in joints.iter().enumerate() {
            let mid = (j.min + j.max) / 2.0;
            text.push_str(&format!(",{}", mid + 0.1 * (t + i as f64).sin()));
        }
        text.push('\n');
    }
    fs::write(path, text).unwrap();
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn import_writes_data_sets_that_load_and_refuses_a_gap() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("demo.csv");
    csv(&input, |_| false);
    let out = tmp.path().join("ds");
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    let r = xtask(&[
        "import",
        "--input",
        i,
        "--out",
        o,
        "--segment",
        "0:4",
        "--segment",
        "5:9",
        "--names",
        "up,down",
    ]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    assert!(
        text(&r.stdout).contains("2 sequence(s) of 17 steps x 12 joints at 4 Hz"),
        "{}",
        text(&r.stdout)
    );
    let ds = Dataset::load(&out).unwrap();
    assert_eq!(ds.labels(), ["up", "down"]);
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert!(m["command_line"]
        .as_array()
        .unwrap()
        .iter()
        .any(|a| a == "--segment"));

    // a project recording, stamped: header time, cut by markers
    let rec = tmp.path().join("rec.mcap");
    let robot = RobotDescription::torobo();
    let names: Vec<String> = robot.learned_joints().into_iter().map(|j| j.name).collect();
    let mut f = McapFile::create(&rec).unwrap();
    let mut ch = f
        .ros2_channel::<JointState>("/joint_states", false)
        .unwrap();
    for k in 0..500u64 {
        let ns = 1_000_000_000_000 + k * 20_000_000;
        let msg = JointState {
            header: Header {
                stamp: Time::from_nanos(ns),
                frame_id: String::new(),
            },
            name: names.clone(),
            position: vec![0.2; names.len()],
            velocity: vec![],
            effort: vec![],
        };
        f.write(&mut ch, ns + 3_000_000, &msg).unwrap();
    }
    f.finish().unwrap();
    let out2 = tmp.path().join("ds2");
    let r = xtask(&[
        "import",
        "--input",
        rec.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
        "--time",
        "header",
        "--markers",
        "1,5,9",
    ]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    assert_eq!(Dataset::load(&out2).unwrap().steps(), 17);

    // a gap: exit 1, the file and the gap named, nothing written
    let gap = tmp.path().join("gap.csv");
    csv(&gap, |k| (60..80).contains(&k));
    let out3 = tmp.path().join("ds3");
    let r = xtask(&[
        "import",
        "--input",
        gap.to_str().unwrap(),
        "--out",
        out3.to_str().unwrap(),
    ]);
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("gap.csv") && err.contains("gap of 1.050 s"),
        "{err}"
    );
    assert!(!out3.exists());

    // a file that would not fit the memory limit: exit 1, the estimate and the limit named
    let r = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["import", "--input", i, "--out", out3.to_str().unwrap()])
        .env("PVRNN_MEMORY_LIMIT", "64K")
        .output()
        .unwrap();
    let err = text(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("demo.csv: importing a file of"), "{err}");
    assert!(err.contains("above the memory limit of 64.0 KiB"), "{err}");
    assert!(!out3.exists());

    // a malformed segment is a usage error
    let r = xtask(&["import", "--input", i, "--out", o, "--segment", "5"]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r.stderr));
    assert!(text(&r.stderr).contains("expected START:END"));
}
