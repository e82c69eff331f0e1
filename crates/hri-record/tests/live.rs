//! `--live`: a recording streamed to a client of the Foxglove WebSocket protocol
//! (subprotocol `foxglove.sdk.v1`, what Foxglove's app speaks), here a plain WebSocket client
//! that subscribes as the app does and decodes what arrives.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::time::{Duration, Instant};

use hri_record::live::Live;
use hri_record::msg::{JointState, StringMsg};
use hri_record::{decode_cdr, LiveServer, RecordConfig, TfTree, TrialRecorder};
use test_support::viewer::{Event, Viewer};

/// Advertised channels: topic -> (channel id, schema name, message encoding).
type Channels = HashMap<String, (u64, String, String)>;

fn connect(port: u16) -> Viewer {
    Viewer::connect(port, Duration::from_millis(100))
}

/// Reads until `until` holds (true) or `timeout` passes (false): the advertised channels and
/// the message frames (subscription id, payload).
fn pump(
    ws: &mut Viewer,
    channels: &mut Channels,
    frames: &mut Vec<(u32, Vec<u8>)>,
    timeout: Duration,
    until: impl Fn(&Channels, &[(u32, Vec<u8>)]) -> bool,
) -> bool {
    let t0 = Instant::now();
    while !until(channels, frames) {
        if t0.elapsed() >= timeout {
            return false;
        }
        match ws.read() {
            Event::Advertise(list) => {
                for c in list {
                    channels.insert(c.topic, (c.id, c.schema_name, c.encoding));
                }
            }
            Event::Message {
                subscription,
                payload,
            } => frames.push((subscription, payload)),
            Event::Idle => {}
        }
    }
    true
}

const T20: Duration = Duration::from_secs(20);

#[test]
fn a_recording_streams_its_joint_states_and_urdf_to_a_subscriber() {
    let server = LiveServer::start("127.0.0.1:0").unwrap();
    let mut ws = connect(server.port());
    assert!(server.wait_for_client(Duration::from_secs(10)));
    let tmp = tempfile::tempdir().unwrap();
    let cfg = RecordConfig {
        live: Some(Live(Arc::clone(&server))),
        ..RecordConfig::default()
    };
    let tf = TfTree::torobo().unwrap();
    let n = tf.model().nq();
    let mut rec =
        TrialRecorder::create(&tmp.path().join("t.mcap"), tf, 12, cfg, BTreeMap::new()).unwrap();
    let (mut channels, mut frames) = (HashMap::new(), Vec::new());
    assert!(pump(&mut ws, &mut channels, &mut frames, T20, |c, _| {
        c.contains_key("/joint_states")
    }));
    let (js, schema, enc) = channels["/joint_states"].clone();
    assert_eq!(
        (schema.as_str(), enc.as_str()),
        ("sensor_msgs/msg/JointState", "cdr")
    );
    ws.subscribe(&[(7, js)]);
    // The subscription takes effect on the server's task: record until frames arrive.
    let mut k = 0u64;
    let t0 = Instant::now();
    while frames.len() < 50 {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no joint states arrived"
        );
        for _ in 0..100 {
            let q: Vec<f64> = (0..n).map(|j| 0.001 * (k as f64) + j as f64).collect();
            rec.sensors(k * 1_000_000, &q, &vec![0.0; n], &vec![0.0; n])
                .unwrap();
            k += 1;
        }
        rec.drain().unwrap();
        let want = frames.len() + 1;
        pump(
            &mut ws,
            &mut channels,
            &mut frames,
            Duration::from_millis(200),
            |_, f| f.len() >= want,
        );
    }
    let names = rec.joint_names().to_vec();
    for (sub, payload) in &frames {
        assert_eq!(*sub, 7);
        let m: JointState = decode_cdr(payload).unwrap();
        assert_eq!(m.name, names);
        let k = (m.position[0] / 0.001).round();
        assert!(
            (m.position[3] - (0.001 * k + 3.0)).abs() < 1e-12,
            "{:?}",
            m.position
        );
    }
    // A client that subscribes after the start still gets the latched URDF.
    let mut late = connect(server.port());
    let (mut ch2, mut fr2) = (HashMap::new(), Vec::new());
    assert!(pump(&mut late, &mut ch2, &mut fr2, T20, |c, _| {
        c.contains_key("/robot_description")
    }));
    late.subscribe(&[(1, ch2["/robot_description"].0)]);
    assert!(
        pump(&mut late, &mut ch2, &mut fr2, T20, |_, f| !f.is_empty()),
        "the latched URDF did not arrive"
    );
    let urdf: StringMsg = decode_cdr(&fr2[0].1).unwrap();
    assert!(urdf.data.contains("<robot"), "the URDF");
    rec.finish().unwrap();
}

#[test]
fn a_bad_address_is_an_error_naming_it() {
    for (addr, needle) in [
        ("localhost", "HOST:PORT"),
        ("127.0.0.1:99999", "not a number"),
    ] {
        let e = LiveServer::start(addr).unwrap_err().to_string();
        assert!(e.contains(addr) && e.contains(needle), "{e}");
    }
    let a = LiveServer::start("127.0.0.1:0").unwrap();
    let taken = format!("127.0.0.1:{}", a.port());
    let e = LiveServer::start(&taken).unwrap_err().to_string();
    assert!(e.contains(&taken), "a port in use: {e}");
}
