//! `--live` on the command line: `cargo xtask control-demo --live 127.0.0.1:0 --live-wait 30`
//! waits for a viewer, a WebSocket client speaking Foxglove's protocol (subprotocol
//! `foxglove.sdk.v1`) connects, subscribes to `/joint_states` and decodes what arrives; the run
//! then finishes, and without `--record` it leaves no recording behind.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hri_record::msg::JointState;
use test_support::viewer::{Event, Viewer};

#[test]
fn control_demo_streams_its_joint_states_live() {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "control-demo",
            "--live",
            "127.0.0.1:0",
            "--live-wait",
            "30",
            "--out",
        ])
        .arg(tmp.path().join("fig"))
        .env("TMPDIR", tmp.path())
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let port: u16 = line
        .split("ws://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    let mut ws = Viewer::connect(port, Duration::from_millis(200));
    let t0 = Instant::now();
    let (mut subscribed, mut states) = (false, Vec::new());
    while states.len() < 20 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no joint states arrived"
        );
        match ws.read() {
            Event::Advertise(channels) => {
                for c in channels.iter().filter(|c| c.topic == "/joint_states") {
                    assert_eq!(c.schema_name, "sensor_msgs/msg/JointState");
                    ws.subscribe(&[(3, c.id)]);
                    subscribed = true;
                }
            }
            Event::Message { payload, .. } => {
                let m: JointState = hri_record::decode_cdr(&payload).unwrap();
                states.push(m);
            }
            Event::Idle => {}
        }
    }
    assert!(subscribed);
    for m in &states {
        assert_eq!(m.name.len(), 16, "the Torobo's joints");
        assert_eq!(m.name[9], "right_arm/joint_4");
        assert!(m.position.iter().all(|x| x.is_finite()));
    }
    drop(ws);
    let status = child.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert!(status.success(), "{line}{rest}");
    assert!(tmp.path().join("fig/fig7_congruent.png").exists());
    let left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("pvrnn-live-"))
        .collect();
    assert!(left.is_empty(), "the temporary recordings are removed");
}
