//! `jobs::import` (issue 22, section 4): a recording the project writes imports, resamples to
//! the known functions and trains; a file shaped as rosbag2 writes it (uncompressed chunks, no
//! chunk CRC, one message per arm, header stamps apart from log times) imports by name on
//! either time base; hand-made files with a gap, a missing joint, non-monotonic time and the
//! other faults each give their error, naming the file and the place; no input panics.

use std::collections::BTreeMap;
use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use experiment::data::dataset::Dataset;
use experiment::jobs::import::{
    build, import, manifest::fnv1a64, ImportConfig, ImportError, Segment, Segmentation, TimeBase,
};
use experiment::jobs::train::{run_training, TrainFile, TrainJob};
use hri_record::msg::{Header, JointState, StringMsg, Time};
use hri_record::{encode_cdr, JointStateCdr, McapFile, RosMessage};
use proptest::prelude::*;
use torobo_model::RobotDescription;

/// An absolute start time (ns since the epoch): the times must stay exact relative to it.
const T0_NS: u64 = 1_766_000_000_123_456_789;

fn robot() -> RobotDescription {
    RobotDescription::torobo()
}

/// The known angle of learned joint `j` at `t` s: a sinusoid well inside its limits.
fn known(robot: &RobotDescription, j: usize, t: f64) -> f64 {
    let s = &robot.learned()[j].spec;
    let (mid, half) = ((s.min + s.max) / 2.0, (s.max - s.min) / 2.0);
    let w = std::f64::consts::TAU * (0.2 + 0.03 * j as f64);
    mid + 0.25 * half * (w * t + j as f64).sin()
}

/// The bound of linear interpolation's error on the [`known`] functions sampled every `h` s:
/// max over joints of `a w^2 h^2 / 8`.
fn bound(robot: &RobotDescription, h: f64) -> f64 {
    robot
        .learned()
        .iter()
        .enumerate()
        .map(|(j, l)| {
            let a = 0.25 * (l.spec.max - l.spec.min) / 2.0;
            let w = std::f64::consts::TAU * (0.2 + 0.03 * j as f64);
            a * w * w * h * h / 8.0
        })
        .fold(0.0, f64::max)
}

/// The full posture (q order) at `t`: the learned joints follow [`known`], the others 0.1.
fn posture(robot: &RobotDescription, t: f64) -> Vec<f64> {
    let mut q = vec![0.1; robot.n_joints()];
    let learned: Vec<f64> = (0..robot.n_learned()).map(|j| known(robot, j, t)).collect();
    robot.scatter_learned(&learned, &mut q);
    q
}

/// A recording as the project writes one (`McapFile`, `JointStateCdr` as the trial recorder
/// uses them): `/joint_states` of all joints at `hz` for `secs`, plus a `/note` channel.
fn project_recording(path: &Path, hz: f64, secs: f64) {
    let robot = robot();
    let names = robot.model().joint_names().to_vec();
    let mut f = McapFile::create(path).unwrap();
    let mut ch = f
        .ros2_channel::<JointState>("/joint_states", false)
        .unwrap();
    let mut note = f.ros2_channel::<StringMsg>("/note", true).unwrap();
    f.write(
        &mut note,
        T0_NS,
        &StringMsg {
            data: "demonstrations".into(),
        },
    )
    .unwrap();
    let enc = JointStateCdr::new("", &names);
    let n = (secs * hz).round() as u64;
    for k in 0..=n {
        let ns = T0_NS + (k as f64 * 1e9 / hz).round() as u64;
        let t = (ns - T0_NS) as f64 * 1e-9;
        f.write_joint_state(&mut ch, ns, &enc, [&posture(&robot, t), &[], &[]])
            .unwrap();
    }
    f.finish().unwrap();
}

/// The largest difference between the data set and the known functions at its steps.
fn max_error(ds: &Dataset, starts: &[f64], rate: f64) -> f64 {
    let robot = robot();
    let mut worst: f64 = 0.0;
    for (seq, &start) in ds.sequences.iter().zip(starts) {
        for (k, row) in seq.rows().enumerate() {
            let t = start + k as f64 / rate;
            for (j, &v) in row.iter().enumerate() {
                worst = worst.max((v - known(&robot, j, t)).abs());
            }
        }
    }
    worst
}

fn ranges(r: &[(f64, f64)]) -> Segmentation {
    Segmentation::Ranges(
        r.iter()
            .map(|&(start, end)| Segment { start, end })
            .collect(),
    )
}

#[test]
fn project_recording_imports_resamples_and_trains() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("demo.mcap");
    project_recording(&rec, 50.0, 20.0);
    let out = tmp.path().join("imported");
    let robot = robot();
    let mut cfg = ImportConfig::new(&rec, &out, &robot);
    cfg.segmentation = ranges(&[(1.0, 9.0), (10.5, 18.5)]);
    cfg.command_line = vec!["xtask".into(), "import".into()];
    let report = import(&cfg).unwrap();
    assert_eq!(report.shape, (2, 33, 12));
    assert!(report.to_string().contains("2 sequence(s) of 33 steps"));

    let ds = Dataset::load(&out).unwrap();
    assert_eq!(ds.labels(), ["A", "B"]);
    assert_eq!(ds.steps(), 33);
    assert_eq!(ds.rate_hz(), 4.0);
    let names: Vec<String> = robot.learned_joints().into_iter().map(|j| j.name).collect();
    assert_eq!(ds.joint_names(), names);
    // linear interpolation of these sinusoids at 50 Hz is within max a w^2 h^2 / 8 (3.7e-4 rad)
    let err = max_error(&ds, &[1.0, 10.5], 4.0);
    let b = bound(&robot, 0.02);
    assert!(err <= b && b < 4e-4, "max error {err} rad, bound {b}");
    assert!(err > b / 100.0, "the steps fall between samples: {err}");

    let bytes = fs::read(&rec).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["input"]["bytes"], bytes.len() as u64);
    assert_eq!(m["input"]["fnv1a64"], format!("{:016x}", fnv1a64(&bytes)));
    assert_eq!(m["input"]["format"], "mcap");
    assert_eq!(m["input"]["samples"], 1001);
    assert_eq!(m["topic"], "/joint_states");
    assert_eq!(m["time_base"], "log");
    assert_eq!(m["rate_hz"], 4.0);
    assert_eq!(m["max_gap_s"], 0.5);
    assert!(m["interpolation"].as_str().unwrap().starts_with("linear"));
    assert!(m["origin"]
        .as_str()
        .unwrap()
        .starts_with(&T0_NS.to_string()));
    assert_eq!(m["segments"][1]["start_s"], 10.5);
    assert_eq!(m["segments"][1]["file"], "B.csv");
    assert_eq!(m["command_line"][1], "import");
    assert_eq!(m["joints"].as_array().unwrap().len(), 12);

    // the data set trains: finite loss, lower after a few hundred epochs
    let mut config = TrainFile::default();
    config.train.epochs = 200;
    config.train.log_every = 20;
    config.train.checkpoint_every = 200;
    let s = run_training(TrainJob {
        profile: "mod".into(),
        dataset: out.clone(),
        out: tmp.path().join("run"),
        config,
        resume: false,
        stop_after: None,
        progress: None,
    })
    .unwrap();
    assert!(s.finished);
    assert!(s.log.len() >= 2);
    assert!(s
        .log
        .iter()
        .all(|r| r.loss.is_finite() && r.recon.is_finite()));
    let (first, last) = (s.log[0].loss, s.log[s.log.len() - 1].loss);
    assert!(last < first, "loss {first} -> {last}");

    // a second import into the same directory needs --force
    let e = import(&cfg).unwrap_err().to_string();
    assert!(e.contains("holds a data set already"), "{e}");
    cfg.force = true;
    import(&cfg).unwrap();
}

/// A file as `ros2 bag record -s mcap /joint_states` writes it with its defaults (chunked,
/// uncompressed, no chunk CRC nor data-section CRC, profile `ros2`, a `rosbag2` metadata
/// record; the C++ writer's `enableDataCRC` is off by default, and the `mcap` crate's data-section
/// CRC is wrong when chunk CRCs are off, 0.26), from two drivers:
/// one message per arm (names in reverse q order, the held joints with the left arm), header
/// stamps at the sampling time, log times a varying latency later.
fn rosbag2_recording(path: &Path, hz: f64, secs: f64) {
    let robot = robot();
    let names = robot.model().joint_names().to_vec();
    let file = fs::File::create(path).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library("libmcap 1.4.0")
        .compression(None)
        .calculate_chunk_crcs(false)
        .calculate_data_section_crc(false)
        .create(BufWriter::new(file))
        .unwrap();
    let schema = w
        .add_schema(
            JointState::TYPE_NAME,
            "ros2msg",
            JointState::definition().as_bytes(),
        )
        .unwrap();
    let meta = BTreeMap::from([(
        "offered_qos_profiles".to_string(),
        "- history: 3\n  depth: 0\n  reliability: 1\n".to_string(),
    )]);
    let ch = w
        .add_channel(schema, "/joint_states", "cdr", &meta)
        .unwrap();
    let (left, right): (Vec<usize>, Vec<usize>) =
        (0..names.len()).partition(|&i| !names[i].starts_with("right_arm"));
    let n = (secs * hz).round() as u64;
    let mut seq = 0;
    for k in 0..=n {
        for (arm, idx) in [(0u64, &left), (1, &right)] {
            let stamp = T0_NS + (k as f64 * 1e9 / hz).round() as u64 + arm * 1_000_000;
            let latency = 2_000_000 + (k * 7919 + arm * 31) % 3_000_000;
            let t = (stamp - T0_NS) as f64 * 1e-9;
            let q = posture(&robot, t);
            let msg = JointState {
                header: Header {
                    stamp: Time::from_nanos(stamp),
                    frame_id: String::new(),
                },
                name: idx.iter().rev().map(|&i| names[i].clone()).collect(),
                position: idx.iter().rev().map(|&i| q[i]).collect(),
                velocity: vec![],
                effort: vec![],
            };
            let mut data = Vec::new();
            encode_cdr(&msg, &mut data).unwrap();
            seq += 1;
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: seq,
                    log_time: stamp + latency,
                    publish_time: stamp,
                },
                &data,
            )
            .unwrap();
        }
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "rosbag2".into(),
        metadata: BTreeMap::from([(
            "serialized_metadata".into(),
            "rosbag2_bagfile_information: {}".into(),
        )]),
    })
    .unwrap();
    w.finish().unwrap();
}

#[test]
fn rosbag2_recording_imports_by_name_on_either_time_base() {
    let tmp = tempfile::tempdir().unwrap();
    // `ros2 bag record -o bag` writes the folder bag/ with bag_0.mcap and metadata.yaml
    let bag = tmp.path().join("bag");
    fs::create_dir(&bag).unwrap();
    rosbag2_recording(&bag.join("bag_0.mcap"), 100.0, 12.0);
    fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information: {}\n",
    )
    .unwrap();
    let robot = robot();
    let mut cfg = ImportConfig::new(&bag, tmp.path().join("ds"), &robot);
    cfg.segmentation = Segmentation::Markers(vec![0.5, 5.5, 10.5]);
    cfg.names = Some(vec!["wave".into(), "reach".into()]);
    cfg.time_base = TimeBase::Header;
    let got = build(&cfg).unwrap();
    assert_eq!(got.dataset.labels(), ["wave", "reach"]);
    assert_eq!(got.dataset.steps(), 21);
    assert_eq!(got.manifest.time_base, "header");
    assert_eq!(got.manifest.input.samples, 2 * 1201);
    assert!(got.manifest.input.path.ends_with("bag_0.mcap"));
    let header_err = max_error(&got.dataset, &[0.5, 5.5], 4.0);
    let b = bound(&robot, 0.01);
    assert!(
        header_err <= b,
        "header time: max error {header_err} rad, bound {b}"
    );
    // log times are the receipt: 2-5 ms of varying latency shift the samples a little
    cfg.time_base = TimeBase::Log;
    let got = build(&cfg).unwrap();
    assert_eq!(got.manifest.time_base, "log");
    let log_err = max_error(&got.dataset, &[0.5, 5.5], 4.0);
    assert!(
        log_err > header_err && log_err < 1e-2,
        "log time: max error {log_err} rad"
    );
}

const HAND_HZ: f64 = 20.0;

/// A hand-made CSV of the learned joints at 20 Hz for `secs`, with `edit` applied to the rows
/// (time first, then the joints; `None` drops the row) and `skip` joints left out.
fn csv_file(path: &Path, secs: f64, skip: &[&str], edit: impl Fn(usize, &mut Vec<String>) -> bool) {
    let robot = robot();
    let names: Vec<String> = robot.learned_joints().into_iter().map(|j| j.name).collect();
    let keep: Vec<usize> = (0..names.len())
        .filter(|&j| !skip.contains(&names[j].as_str()))
        .collect();
    let mut text = String::from("time");
    for &j in &keep {
        text.push(',');
        text.push_str(&names[j]);
    }
    text.push('\n');
    let n = (secs * HAND_HZ).round() as usize;
    for k in 0..=n {
        let t = 3.0 + k as f64 / HAND_HZ;
        let mut row = vec![format!("{t}")];
        row.extend(
            keep.iter()
                .map(|&j| format!("{}", known(&robot, j, t - 3.0))),
        );
        if edit(k, &mut row) {
            text.push_str(&row.join(","));
            text.push('\n');
        }
    }
    fs::write(path, text).unwrap();
}

fn csv_import(
    name: &str,
    secs: f64,
    skip: &[&str],
    edit: impl Fn(usize, &mut Vec<String>) -> bool,
) -> (
    PathBuf,
    Result<experiment::jobs::import::Imported, ImportError>,
    tempfile::TempDir,
) {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join(name);
    csv_file(&path, secs, skip, edit);
    let cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot());
    let r = build(&cfg);
    (path, r, tmp)
}

fn err_text(path: &Path, r: Result<experiment::jobs::import::Imported, ImportError>) -> String {
    let e = r.expect_err("an error").to_string();
    assert!(
        e.contains(&path.display().to_string()),
        "does not name the file: {e}"
    );
    e
}

#[test]
fn hand_made_csv_imports_with_its_time_origin() {
    let (_, r, _tmp) = csv_import("ok.csv", 10.0, &[], |_, _| true);
    let got = r.unwrap();
    assert_eq!(got.dataset.steps(), 41);
    assert_eq!(got.manifest.time_base, "csv");
    assert!(got.manifest.origin.starts_with("3 s"));
    let err = max_error(&got.dataset, &[0.0], 4.0);
    assert!(err < 1e-3, "max error {err} rad");
}

#[test]
fn gap_is_an_error_naming_the_joint_and_the_times() {
    // rows of 3.0 + (40..=63) / 20 s are missing: a 1.25 s gap from 5.0 s to 6.25 s
    let (path, r, _tmp) = csv_import("gap.csv", 10.0, &[], |k, _| !(41..=64).contains(&k));
    let e = err_text(&path, r);
    assert!(e.contains("gap of 1.250 s"), "{e}");
    assert!(e.contains("between 2.000000 s and 3.250000 s"), "{e}");
    assert!(e.contains("left_arm/joint_1"), "{e}");
    assert!(e.contains("--max-gap 0.5"), "{e}");
}

#[test]
fn missing_joint_is_an_error_naming_it() {
    let (path, r, _tmp) = csv_import("missing.csv", 5.0, &["right_arm/joint_4"], |_, _| true);
    let e = err_text(&path, r);
    assert!(e.contains("missing joint 'right_arm/joint_4'"), "{e}");
    assert!(e.contains("names seen: left_arm/joint_1"), "{e}");
}

#[test]
fn joints_named_otherwise_are_renamed() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("renamed.csv");
    csv_file(&path, 5.0, &[], |_, _| true);
    let text = fs::read_to_string(&path).unwrap();
    fs::write(
        &path,
        text.replacen("time,left_arm/joint_1,", "time,j1,", 1),
    )
    .unwrap();
    let robot = robot();
    let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(
        e.contains("missing joint 'left_arm/joint_1'") && e.contains("seen: j1,"),
        "{e}"
    );
    cfg.rename = vec![("j1".into(), "left_arm/joint_1".into())];
    let got = build(&cfg).unwrap();
    assert_eq!(got.dataset.joint_names()[0], "left_arm/joint_1");
    assert_eq!(got.manifest.rename, ["j1=left_arm/joint_1"]);
    assert!((got.dataset.sequences[0].row(4)[0] - known(&robot, 0, 1.0)).abs() < 1e-3);
    cfg.rename = vec![("j1".into(), "elbow".into())];
    let e = build(&cfg).err().unwrap().to_string();
    assert!(
        e.contains("'elbow' is not one of the selected joints"),
        "{e}"
    );
    cfg.rename = vec![("left_arm/joint_2".into(), "left_arm/joint_1".into())];
    let e = build(&cfg).err().unwrap().to_string();
    assert!(
        e.contains("the recording's 'left_arm/joint_2' would give two joints"),
        "{e}"
    );
}

#[test]
fn non_monotonic_time_is_an_error_naming_the_line() {
    // row 30 (line 32) gets the time of row 10
    let (path, r, _tmp) = csv_import("order.csv", 5.0, &[], |k, row| {
        if k == 30 {
            row[0] = format!("{}", 3.0 + 10.0 / HAND_HZ);
        }
        true
    });
    let e = err_text(&path, r);
    assert!(e.contains("line 32"), "{e}");
    assert!(e.contains("non-monotonic time"), "{e}");
    assert!(
        e.contains("at 0.500000 s, after a sample at 1.450000 s"),
        "{e}"
    );
}

#[test]
fn nan_and_text_cells_are_errors_naming_the_line() {
    let (path, r, _tmp) = csv_import("nan.csv", 5.0, &[], |k, row| {
        if k == 7 {
            row[3] = "NaN".into();
        }
        true
    });
    let e = err_text(&path, r);
    assert!(e.contains("line 9, column 4"), "{e}");
    assert!(e.contains("is NaN, not a finite number"), "{e}");
    let (path, r, _tmp) = csv_import("text.csv", 5.0, &[], |k, row| {
        if k == 2 {
            row[1] = "1,5".into();
        }
        true
    });
    let e = err_text(&path, r);
    assert!(e.contains("line 4"), "{e}");
}

#[test]
fn segment_faults_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("ok.csv");
    csv_file(&path, 10.0, &[], |_, _| true);
    let robot = robot();
    let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
    fn check(cfg: &mut ImportConfig, seg: Segmentation, trim: bool, needle: &str) {
        cfg.segmentation = seg;
        cfg.trim = trim;
        match build(cfg).err().map(|e| e.to_string()) {
            Some(e) => assert!(!needle.is_empty() && e.contains(needle), "{needle}: {e}"),
            None => assert!(needle.is_empty(), "{needle}: no error"),
        }
    }
    let outside = "outside the recording: the recording's samples span 0 s to 10.000000 s";
    check(&mut cfg, ranges(&[(2.0, 12.0)]), false, outside);
    let short = "gives 2 step(s) at 4 Hz; a sequence needs at least 3";
    check(&mut cfg, ranges(&[(2.0, 2.4)]), false, short);
    let two = ranges(&[(0.0, 2.0), (3.0, 6.0)]);
    check(&mut cfg, two.clone(), false, "A: 9 steps, B: 13 steps");
    check(&mut cfg, two, true, "");
    assert_eq!(
        build(&cfg).unwrap().manifest.segments[1].steps_before_trim,
        13
    );
    let one = Segmentation::Markers(vec![4.0]);
    check(&mut cfg, one, false, "--markers 4: needs at least two");
    cfg.names = Some(vec!["x".into()]);
    let two = ranges(&[(0.0, 2.0), (3.0, 5.0)]);
    check(
        &mut cfg,
        two,
        false,
        "--names x: 1 name(s) for 2 segment(s)",
    );
    cfg.names = None;
    cfg.rate_hz = 0.0;
    check(
        &mut cfg,
        Segmentation::Whole,
        false,
        "--rate 0: must be finite and > 0",
    );
}

#[test]
fn angles_outside_the_limits_are_errors_or_clamped() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("far.csv");
    // right_arm/joint_2 is column 8 (limits -0.698..1.745 rad): 3 rad from row 20 to 30
    csv_file(&path, 10.0, &[], |k, row| {
        if (20..=30).contains(&k) {
            row[8] = "3".into();
        }
        true
    });
    let robot = robot();
    let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains("joint 'right_arm/joint_2' is"), "{e}");
    assert!(e.contains("outside the robot's limits"), "{e}");
    cfg.clamp = true;
    let got = build(&cfg).unwrap();
    assert!(got.manifest.clamp);
    assert!(got.manifest.segments[0].clamped >= 2);
    let hi = robot.learned()[7].spec.max;
    assert_eq!(got.dataset.sequences[0].row(5)[7], hi);
}

/// An MCAP whose `/joint_states` messages come from `positions(k)` (names, angles) at 50 Hz.
fn mcap_with(path: &Path, n: usize, positions: impl Fn(usize) -> Option<(Vec<String>, Vec<f64>)>) {
    let mut f = McapFile::create(path).unwrap();
    let mut ch = f
        .ros2_channel::<JointState>("/joint_states", false)
        .unwrap();
    for k in 0..n {
        let ns = T0_NS + k as u64 * 20_000_000;
        if let Some((name, position)) = positions(k) {
            let msg = JointState {
                header: Header {
                    stamp: Time::from_nanos(ns),
                    frame_id: String::new(),
                },
                name,
                position,
                velocity: vec![],
                effort: vec![],
            };
            f.write(&mut ch, ns, &msg).unwrap();
        }
    }
    f.finish().unwrap();
}

#[test]
fn hand_made_mcap_with_a_gap_or_a_missing_joint_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let robot = robot();
    let all: Vec<String> = robot.learned_joints().into_iter().map(|j| j.name).collect();
    let row = |k: usize| -> Vec<f64> {
        (0..all.len())
            .map(|j| known(&robot, j, k as f64 * 0.02))
            .collect()
    };
    // a gap: no message from 2.0 s to 3.0 s
    let gap = tmp.path().join("gap.mcap");
    mcap_with(&gap, 300, |k| {
        (!(101..150).contains(&k)).then(|| (all.clone(), row(k)))
    });
    let cfg = ImportConfig::new(&gap, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains(&gap.display().to_string()), "{e}");
    assert!(
        e.contains("gap of 1.000 s") && e.contains("between 2.000000 s and 3.000000 s"),
        "{e}"
    );
    // the same file imports around the gap
    let mut cfg2 = cfg.clone();
    cfg2.segmentation = ranges(&[(0.0, 1.5), (3.5, 5.0)]);
    assert_eq!(build(&cfg2).unwrap().dataset.steps(), 7);
    // a joint missing from every message
    let missing = tmp.path().join("missing.mcap");
    mcap_with(&missing, 100, |k| {
        Some((all[1..].to_vec(), row(k)[1..].to_vec()))
    });
    let cfg = ImportConfig::new(&missing, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains(&missing.display().to_string()), "{e}");
    assert!(e.contains("missing joint 'left_arm/joint_1'"), "{e}");
    // a joint that stops half way: the segment is outside its samples
    let stops = tmp.path().join("stops.mcap");
    mcap_with(&stops, 200, |k| {
        Some(if k < 100 {
            (all.clone(), row(k))
        } else {
            (all[1..].to_vec(), row(k)[1..].to_vec())
        })
    });
    let cfg = ImportConfig::new(&stops, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(
        e.contains("joint 'left_arm/joint_1' has its last sample at 1.980000 s"),
        "{e}"
    );
    // names and positions that do not match; a NaN
    let bad = tmp.path().join("bad.mcap");
    mcap_with(&bad, 50, |k| {
        Some((
            all.clone(),
            if k == 9 { row(k)[1..].to_vec() } else { row(k) },
        ))
    });
    let e = build(&ImportConfig::new(&bad, tmp.path().join("ds"), &robot))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("message 10 on '/joint_states': 12 names but 11 positions"),
        "{e}"
    );
    mcap_with(&bad, 50, |k| {
        let mut r = row(k);
        if k == 4 {
            r[2] = f64::NAN;
        }
        Some((all.clone(), r))
    });
    let e = build(&ImportConfig::new(&bad, tmp.path().join("ds"), &robot))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("message 5 on '/joint_states' (0.080000 s): joint 'left_arm/joint_3' is NaN"),
        "{e}"
    );
}

#[test]
fn header_stamps_out_of_order_are_non_monotonic() {
    let tmp = tempfile::tempdir().unwrap();
    let robot = robot();
    let all: Vec<String> = robot.learned_joints().into_iter().map(|j| j.name).collect();
    let path = tmp.path().join("stamps.mcap");
    let mut f = McapFile::create(&path).unwrap();
    let mut ch = f
        .ros2_channel::<JointState>("/joint_states", false)
        .unwrap();
    for k in 0..40u64 {
        let log = T0_NS + k * 20_000_000;
        let stamp = if k == 25 { log - 100_000_000 } else { log };
        let msg = JointState {
            header: Header {
                stamp: Time::from_nanos(stamp),
                frame_id: String::new(),
            },
            name: all.clone(),
            position: vec![0.1; all.len()],
            velocity: vec![],
            effort: vec![],
        };
        f.write(&mut ch, log, &msg).unwrap();
    }
    f.finish().unwrap();
    let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
    assert!(build(&cfg).is_ok(), "log times increase");
    cfg.time_base = TimeBase::Header;
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains("message 26 on '/joint_states'"), "{e}");
    assert!(
        e.contains("non-monotonic time") && e.contains("try --time log"),
        "{e}"
    );

    // stamps from 0 (the project's simulated recordings start there) are fine; an unstamped
    // publisher's zeros are not
    for (name, stamp_of) in [("from0.mcap", 1u64), ("zeros.mcap", 0)] {
        let path = tmp.path().join(name);
        let mut f = McapFile::create(&path).unwrap();
        let mut ch = f
            .ros2_channel::<JointState>("/joint_states", false)
            .unwrap();
        for k in 0..40u64 {
            let msg = JointState {
                header: Header {
                    stamp: Time::from_nanos(stamp_of * k * 20_000_000),
                    frame_id: String::new(),
                },
                name: all.clone(),
                position: vec![0.1; all.len()],
                velocity: vec![],
                effort: vec![],
            };
            f.write(&mut ch, k * 20_000_000, &msg).unwrap();
        }
        f.finish().unwrap();
        let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
        cfg.time_base = TimeBase::Header;
        match (stamp_of, build(&cfg)) {
            (1, r) => assert_eq!(r.unwrap().dataset.steps(), 4),
            (_, r) => {
                let e = r.err().unwrap().to_string();
                assert!(e.contains("message 2 on '/joint_states'"), "{e}");
                assert!(e.contains("leaves them all zero"), "{e}");
            }
        }
    }
}

#[test]
fn wrong_topic_type_and_unreadable_files_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let robot = robot();
    let path = tmp.path().join("strings.mcap");
    let mut f = McapFile::create(&path).unwrap();
    let mut ch = f.ros2_channel::<StringMsg>("/joint_states", false).unwrap();
    f.write(&mut ch, T0_NS, &StringMsg { data: "x".into() })
        .unwrap();
    f.finish().unwrap();
    let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains("carries 'std_msgs/msg/String'"), "{e}");
    cfg.topic = "/joints".into();
    let e = build(&cfg).err().unwrap().to_string();
    assert!(
        e.contains("no channel '/joints' (topics: /joint_states)"),
        "{e}"
    );
    for (name, bytes, needle) in [
        (
            "junk.mcap",
            &b"not an mcap file at all"[..],
            "not an MCAP file",
        ),
        ("empty.csv", &b""[..], "no header row"),
        (
            "notime.csv",
            &b"t,left_arm/joint_1\n0,0\n"[..],
            "the first column is 't', not 'time'",
        ),
        ("data.txt", &b"1,2\n"[..], "not an .mcap or .csv file"),
    ] {
        let p = tmp.path().join(name);
        fs::write(&p, bytes).unwrap();
        let e = build(&ImportConfig::new(&p, tmp.path().join("ds"), &robot))
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains(needle),
            "{name}: {e}"
        );
    }
    let p = tmp.path().join("absent.mcap");
    let e = build(&ImportConfig::new(&p, tmp.path().join("ds"), &robot))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("absent.mcap"), "{e}");
}

#[test]
fn truncated_recordings_are_errors_not_panics() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("full.mcap");
    project_recording(&rec, 20.0, 3.0);
    let bytes = fs::read(&rec).unwrap();
    let robot = robot();
    for cut in [8, 40, bytes.len() / 3, bytes.len() / 2, bytes.len() - 9] {
        let p = tmp.path().join(format!("cut{cut}.mcap"));
        fs::write(&p, &bytes[..cut]).unwrap();
        let e = build(&ImportConfig::new(&p, tmp.path().join("ds"), &robot));
        assert!(e.is_err(), "cut at {cut}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Any CSV text gives a data set or an error, never a panic.
    #[test]
    fn any_csv_is_an_error_or_a_data_set(lines in proptest::collection::vec("[-0-9a-z_/,.:;\" ]{0,40}", 0..12)) {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("x.csv");
        fs::write(&p, format!("time,left_arm/joint_1\n{}", lines.join("\n"))).unwrap();
        let robot = robot();
        let mut cfg = ImportConfig::new(&p, tmp.path().join("ds"), &robot);
        cfg.joints = experiment::jobs::import::select_joints(&robot, Some(&["left_arm/joint_1".to_string()])).unwrap();
        let _ = build(&cfg);
    }
}

#[test]
fn joints_are_selected_by_name_from_the_description() {
    let robot = robot();
    let j = experiment::jobs::import::select_joints(
        &robot,
        Some(&["right_arm/joint_4".into(), "left_arm/joint_1".into()]),
    )
    .unwrap();
    assert_eq!(j[0].name, "right_arm/joint_4");
    assert_eq!(j[1], robot.learned()[0].spec);
    let e = experiment::jobs::import::select_joints(&robot, Some(&["elbow".into()]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'elbow' is not a joint of the robot 'torobo'"),
        "{e}"
    );
}

/// A trial recording as the study writes it (`TrialRecorder`: the control demo of Fig. 7,
/// `/joint_states` at 1 kHz) imports; its network steps fall on recorded samples, so the data
/// set holds the recorded angles exactly; it trains.
#[test]
fn trial_recording_of_the_study_imports_at_its_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let rec_dir = tmp.path().join("rec");
    let plan = experiment::sim::record::RecordPlan::new(
        &rec_dir,
        experiment::sim::record::TrialSelection::all(),
    );
    experiment::studies::control_demo::run_control_demo_recorded(
        &tmp.path().join("fig"),
        1,
        &experiment::studies::control_demo::DemoSetup::torobo(),
        Some(&plan),
    )
    .unwrap();
    let rec = rec_dir.join("control_demo_congruent.mcap");
    let robot = robot();
    let out = tmp.path().join("demo");
    let mut cfg = ImportConfig::new(&rec, &out, &robot);
    cfg.segmentation = ranges(&[(0.0, 7.0), (7.5, 14.5)]);
    cfg.time_base = TimeBase::Header;
    let report = import(&cfg).unwrap();
    assert_eq!(report.shape, (2, 29, 12));
    let ds = Dataset::load(&out).unwrap();

    let msgs = hri_record::read::Recording::open(&rec)
        .unwrap()
        .messages::<JointState>("/joint_states")
        .unwrap();
    let t0 = msgs[0].1.header.stamp.nanos();
    let idx: Vec<usize> = robot
        .learned_joints()
        .iter()
        .map(|j| msgs[0].1.name.iter().position(|n| *n == j.name).unwrap())
        .collect();
    for (seq, start) in ds.sequences.iter().zip([0.0, 7.5]) {
        for (k, row) in seq.rows().enumerate() {
            let ns = t0 + ((start + k as f64 / 4.0) * 1e9).round() as u64;
            let m = &msgs
                .iter()
                .find(|(_, m)| m.header.stamp.nanos() == ns)
                .expect("a sample at the step")
                .1;
            for (j, &i) in idx.iter().enumerate() {
                assert_eq!(row[j], m.position[i], "{} step {k} joint {j}", seq.label);
            }
        }
    }

    let mut config = TrainFile::default();
    config.train.epochs = 200;
    config.train.log_every = 50;
    config.train.checkpoint_every = 200;
    let s = run_training(TrainJob {
        profile: "mod".into(),
        dataset: out,
        out: tmp.path().join("run"),
        config,
        resume: false,
        stop_after: None,
        progress: None,
    })
    .unwrap();
    let (first, last) = (s.log[0].loss, s.log[s.log.len() - 1].loss);
    assert!(
        first.is_finite() && last.is_finite() && last < first,
        "loss {first} -> {last}"
    );
}

/// A rosbag2 file written with a zstd preset (`--storage-preset-profile zstd_fast`): the reader
/// has no zstd, so the import fails naming the file and the compression. Made from an
/// uncompressed file by naming its first chunk's compression `zstd` (the record's length
/// grows by the 4 bytes; the CRCs are off).
#[test]
fn zstd_chunks_are_refused_naming_the_compression() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("zstd.mcap");
    rosbag2_recording(&path, 10.0, 2.0);
    let mut b = fs::read(&path).unwrap();
    let u64_at = |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    // the header record follows the magic; the first chunk follows the schema and channel
    // records before it
    let mut p = 8;
    while b[p] != 0x06 {
        p += 9 + u64_at(&b, p + 1) as usize;
    }
    let comp = p + 9 + 8 + 8 + 8 + 4;
    assert_eq!(&b[comp..comp + 4], &[0, 0, 0, 0], "an uncompressed chunk");
    let len = u64_at(&b, p + 1) + 4;
    b[p + 1..p + 9].copy_from_slice(&len.to_le_bytes());
    b[comp..comp + 4].copy_from_slice(&4u32.to_le_bytes());
    b.splice(comp + 4..comp + 4, *b"zstd");
    fs::write(&path, &b).unwrap();
    let e = build(&ImportConfig::new(&path, tmp.path().join("ds"), &robot()))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains(&path.display().to_string()), "{e}");
    assert!(e.contains("compression 'zstd' is not supported"), "{e}");
}

/// A time column in the wrong unit (ns read as s) with the gap check off: the steps would not
/// fit in memory; an error, not an allocation failure.
#[test]
fn a_huge_segment_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("ns.csv");
    csv_file(&path, 1.0, &[], |_, row| {
        let t: f64 = row[0].parse().unwrap();
        row[0] = format!("{}", t * 1e12);
        true
    });
    let robot = robot();
    let mut cfg = ImportConfig::new(&path, tmp.path().join("ds"), &robot);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains("gap of"), "{e}");
    cfg.max_gap_s = Some(1e300);
    let e = build(&cfg).err().unwrap().to_string();
    assert!(e.contains(&path.display().to_string()), "{e}");
    assert!(
        e.contains("steps of 12 joints") && e.contains("above the memory limit"),
        "{e}"
    );
}
