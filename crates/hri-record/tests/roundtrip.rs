//! A trial recording written with [`TrialRecorder`] and read back with the bounded reader
//! (`hri_record::scan`): every channel present with the right schema and count, every value
//! decoded equal to what was written, the metadata record intact, and no temporary file left
//! behind.

use std::collections::BTreeMap;

use hri_record::msg::{JointState, StringMsg, TFMessage, WrenchStamped};
use hri_record::read::Recording;
use hri_record::trial::TOPICS;
use hri_record::{LatentSample, ObserverSample, RecordConfig, TfTree, TrialRecorder};

fn q_at(k: usize) -> Vec<f64> {
    (0..16)
        .map(|j| 0.01 * (k as f64) + 0.05 * j as f64)
        .collect()
}

#[test]
fn a_trial_recording_reads_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trial.mcap");
    let mut manifest = BTreeMap::new();
    manifest.insert("manifest".to_string(), r#"{"seed": 7}"#.to_string());
    manifest.insert("profile".to_string(), "mod".to_string());
    let cfg = RecordConfig {
        tf_every: 10,
        ..RecordConfig::default()
    };
    let mut rec =
        TrialRecorder::create(&path, TfTree::torobo().unwrap(), 12, cfg, manifest.clone()).unwrap();
    let labels = ["A", "B", "C"];
    let d = vec![vec![0.5, -0.5], vec![0.25]];
    let mu = vec![vec![0.1], vec![0.2]];
    let sigma = vec![vec![1.0], vec![2.0]];
    // 2 network steps of 25 controller periods of 10 sensor ticks.
    for k in 0..500usize {
        let t = k as u64 * 1_000_000;
        let q = q_at(k);
        let v: Vec<f64> = q.iter().map(|x| -x).collect();
        let tau: Vec<f64> = q.iter().map(|x| 2.0 * x).collect();
        rec.sensors(t, &q, &v, &tau).unwrap();
        rec.wrenches(
            t,
            ([k as f64, 1.0, 2.0], [0.0, 0.0, 0.5]),
            ([0.0; 3], [-1.0; 3]),
        )
        .unwrap();
        if k % 10 == 9 {
            let tau_ext: Vec<f64> = (0..16).map(|j| j as f64 * 0.1 + k as f64).collect();
            rec.controller(t, &q, &tau_ext, (0..16).map(|j| j == k % 16))
                .unwrap();
        }
        if k % 250 == 0 {
            let obs = ObserverSample {
                step: k / 250,
                class_net: labels[k / 250],
                class_hat: labels[0],
                class_net_index: k / 250,
                class_hat_index: 0,
                effort: 1.5,
                human_force: 3.0,
                regressed: k > 0,
            };
            let lat = LatentSample {
                step: k / 250,
                regressed: k > 0,
                loss: (k > 0).then_some(0.25),
                d: &d,
                d_generated: &d,
                mu: &mu,
                sigma: &sigma,
            };
            rec.network(t, &q[..12], Some(&obs), Some(&lat)).unwrap();
        }
    }
    let out = rec.finish().unwrap();
    assert_eq!(out, path);
    // Only the recording is in the folder: the temporary file was renamed.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, vec!["trial.mcap".to_string()]);

    let r = Recording::open(&path).unwrap();
    let chans = r.channels().unwrap();
    let count = |t: &str| chans.iter().find(|c| c.topic == t).map(|c| c.count);
    for t in TOPICS {
        assert!(count(t).is_some(), "no channel {t}");
    }
    assert_eq!(count("/joint_states"), Some(500));
    assert_eq!(count("/tf"), Some(50));
    assert_eq!(count("/target"), Some(50));
    assert_eq!(count("/compliant_joints"), Some(50));
    assert_eq!(count("/human/left_wrench"), Some(500));
    assert_eq!(count("/theta_net"), Some(2));
    assert_eq!(count("/robot_description"), Some(1));
    let js = chans.iter().find(|c| c.topic == "/joint_states").unwrap();
    assert_eq!(
        (
            js.schema.as_str(),
            js.schema_encoding.as_str(),
            js.message_encoding.as_str()
        ),
        ("sensor_msgs/msg/JointState", "ros2msg", "cdr")
    );

    let states: Vec<(u64, JointState)> = r.messages("/joint_states").unwrap();
    for (k, (t, m)) in states.iter().enumerate() {
        assert_eq!(*t, k as u64 * 1_000_000);
        assert_eq!(m.header.stamp.nanos(), *t);
        assert_eq!(m.position, q_at(k));
        assert_eq!(m.velocity[3], -q_at(k)[3]);
        assert_eq!(m.effort[15], 2.0 * q_at(k)[15]);
        assert_eq!(m.name.len(), 16);
        assert_eq!(m.name[0], "left_arm/joint_1");
    }
    let tau: Vec<(u64, JointState)> = r.messages("/tau_ext").unwrap();
    assert_eq!(tau[3].1.effort[2], 0.2 + 39.0);
    let net: Vec<(u64, JointState)> = r.messages("/theta_net").unwrap();
    assert_eq!(net[1].1.position, q_at(250)[..12].to_vec());
    assert_eq!(net[1].1.name.len(), 12);
    let w: Vec<(u64, WrenchStamped)> = r.messages("/human/left_wrench").unwrap();
    assert_eq!(w[42].1.wrench.force.x, 42.0);
    assert_eq!(w[42].1.wrench.torque.z, 0.5);
    let wr: Vec<(u64, WrenchStamped)> = r.messages("/human/right_wrench").unwrap();
    assert_eq!(wr[7].1.wrench.torque.y, -1.0);
    let tf: Vec<(u64, TFMessage)> = r.messages("/tf").unwrap();
    let mut tree = TfTree::torobo().unwrap();
    let want = tree
        .update(&q_at(10), hri_record::msg::Time::from_nanos(10_000_000))
        .unwrap();
    assert_eq!(&tf[1].1, want);
    let desc: Vec<(u64, StringMsg)> = r.messages("/robot_description").unwrap();
    assert_eq!(desc[0].1.data, torobo_model::TOROBO_URDF);

    let obs = r.json("/observer").unwrap();
    assert_eq!(obs[1].1["class_net"], "B");
    assert_eq!(obs[1].1["regressed"], true);
    let lat = r.json("/latent").unwrap();
    assert_eq!(lat[1].1["sigma"][1][0], 2.0);
    assert!(lat[0].1["loss"].is_null());
    let comp = r.json("/compliant_joints").unwrap();
    assert_eq!(comp[0].1["count"], 1);
    assert_eq!(comp[0].1["compliant"][9], true);

    assert_eq!(r.metadata("manifest").unwrap(), manifest);

    // Asking for the wrong type, a missing topic or a missing record is a clear error.
    let e = r.messages::<JointState>("/tf").unwrap_err().to_string();
    assert!(e.contains("tf2_msgs/msg/TFMessage"), "{e}");
    let e = r.messages::<JointState>("/nope").unwrap_err().to_string();
    assert!(e.contains("no channel '/nope'"), "{e}");
    assert!(r.metadata("nope").is_err());
}

#[test]
fn an_unfinished_recording_leaves_no_file_and_bad_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.mcap");
    {
        let mut rec = TrialRecorder::create(
            &path,
            TfTree::torobo().unwrap(),
            12,
            RecordConfig::default(),
            BTreeMap::new(),
        )
        .unwrap();
        let e = rec
            .sensors(0, &[0.0; 12], &[0.0; 16], &[0.0; 16])
            .unwrap_err();
        assert!(e.to_string().contains("12 values, expected 16"), "{e}");
        // Dropped without finish.
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    let e = TrialRecorder::create(
        &dir.path().join("missing/t.mcap"),
        TfTree::torobo().unwrap(),
        12,
        RecordConfig::default(),
        BTreeMap::new(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("missing"), "{e}");
    // A truncated file is reported, not a panic.
    std::fs::write(&path, b"\x89MCAP0\r\n garbage").unwrap();
    let e = Recording::open(&path).unwrap_err();
    assert!(e.to_string().contains("t.mcap"), "{e}");
}

/// Issue 26: every channel a ROS 2 tool can decode (`ros2msg` schemas, the JSON texts as
/// `std_msgs/msg/String`), times from a real start, and a rosbag2 directory whose
/// `metadata.yaml` counts what the MCAP file holds.
#[test]
fn a_rosbag2_recording_from_a_start_time_is_ros2_throughout() {
    let dir = tempfile::tempdir().unwrap();
    let start = 1_766_500_000_123_456_789u64;
    let cfg = RecordConfig {
        start_ns: start,
        rosbag2: true,
        ..RecordConfig::default()
    };
    let path = dir.path().join("trial.mcap");
    let mut rec =
        TrialRecorder::create(&path, TfTree::torobo().unwrap(), 12, cfg, BTreeMap::new()).unwrap();
    let d = vec![vec![0.5], vec![0.25]];
    for k in 0..20usize {
        let t = k as u64 * 1_000_000;
        let q = q_at(k);
        rec.sensors(t, &q, &q, &q).unwrap();
        rec.wrenches(t, ([1.0; 3], [0.0; 3]), ([0.0; 3], [2.0; 3]))
            .unwrap();
        rec.controller(t, &q, &q, (0..16).map(|j| j < 3)).unwrap();
        if k % 10 == 0 {
            let obs = ObserverSample {
                step: k / 10 + 1,
                class_net: "A",
                class_hat: "B",
                class_net_index: 0,
                class_hat_index: 1,
                effort: 0.5,
                human_force: 1.0,
                regressed: true,
            };
            let lat = LatentSample {
                step: k / 10 + 1,
                regressed: true,
                loss: Some(0.1),
                d: &d,
                d_generated: &d,
                mu: &d,
                sigma: &d,
            };
            rec.network(t, &q[..12], Some(&obs), Some(&lat)).unwrap();
        }
    }
    let bag = rec.finish().unwrap();
    assert_eq!(bag, dir.path().join("trial"));
    let mut names: Vec<String> = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["metadata.yaml", "trial_0.mcap"]);

    let r = Recording::open(&bag.join("trial_0.mcap")).unwrap();
    let chans = r.channels().unwrap();
    assert_eq!(chans.len(), TOPICS.len());
    for c in &chans {
        assert_eq!(
            (c.schema_encoding.as_str(), c.message_encoding.as_str()),
            ("ros2msg", "cdr"),
            "{}",
            c.topic
        );
    }
    let states: Vec<(u64, JointState)> = r.messages("/joint_states").unwrap();
    assert_eq!(states[3].0, start + 3_000_000);
    assert_eq!(states[3].1.header.stamp.nanos(), start + 3_000_000);
    let desc: Vec<(u64, StringMsg)> = r.messages("/robot_description").unwrap();
    assert_eq!(desc[0].0, start);
    let texts: Vec<(u64, StringMsg)> = r.messages("/observer").unwrap();
    let obs: serde_json::Value = serde_json::from_str(&texts[1].1.data).unwrap();
    assert_eq!(obs["step"], 2);
    assert_eq!(r.json("/observer").unwrap()[1].1, obs);
    assert_eq!(r.json("/latent").unwrap()[0].1["loss"], 0.1);
    assert_eq!(r.json("/compliant_joints").unwrap()[5].1["count"], 3);
    let schemas = r.metadata("json_schemas").unwrap();
    assert!(schemas["/observer"].contains("class_net"));

    let yaml = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    assert!(yaml.contains("  storage_identifier: mcap\n"));
    assert!(yaml.contains(&format!("nanoseconds_since_epoch: {start}\n")));
    assert!(yaml.contains("    nanoseconds: 19000000\n"), "{yaml}");
    let total: u64 = chans.iter().map(|c| c.count).sum();
    assert!(yaml.contains(&format!("  message_count: {total}\n")));
    for c in &chans {
        let entry = format!("        name: {}\n        type: {}\n", c.topic, c.schema);
        let at = yaml.find(&entry).unwrap_or_else(|| panic!("{entry}"));
        let count = format!("      message_count: {}\n", c.count);
        assert!(yaml[at..].contains(&count), "{}: {count}", c.topic);
    }
}
