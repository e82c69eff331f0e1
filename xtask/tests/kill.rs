//! Issue 13: a real-signal test. `xtask train` runs as a child process and is killed (SIGKILL)
//! at several moments, including before its first checkpoint and while checkpoints are being
//! written; `--resume` then finishes it, and the final `model.bin` equals, byte for byte, the
//! one of an uninterrupted run.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const EPOCHS: &str = "3000";

fn train(runs: &Path, resume: bool, checkpoint_seconds: Option<&str>) -> Command {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../datasets/primitives");
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args([
        "train",
        "--profile",
        "mod",
        "--epochs",
        EPOCHS,
        "--checkpoint-every",
        "1000",
        "--log-every",
        "100",
        "--dataset",
        data.to_str().unwrap(),
        "--runs",
        runs.to_str().unwrap(),
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    if resume {
        c.arg("--resume");
    }
    if let Some(s) = checkpoint_seconds {
        c.env("PVRNN_CHECKPOINT_SECONDS", s);
    }
    c
}

fn wait_for(p: &Path, child: &mut Child, timeout: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if p.exists() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return p.exists();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

fn kill(mut child: Child) {
    let _ = child.kill(); // SIGKILL
    let _ = child.wait(); // reaped: its pid is gone, its lock is stale
}

fn finish(runs: &Path) {
    let out = train(runs, true, None).output().unwrap();
    assert!(
        out.status.success(),
        "resume failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn killed_training_resumes_to_the_same_model_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let out = train(&full, false, None).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference = fs::read(full.join("train-mod/model.bin")).unwrap();

    let runs = tmp.path().join("cut");
    let dir = runs.join("train-mod");
    // 1. killed before its first checkpoint (the manifest is there, no checkpoint)
    let mut c = train(&runs, false, None).spawn().unwrap();
    assert!(wait_for(
        &dir.join("manifest.json"),
        &mut c,
        Duration::from_secs(60)
    ));
    kill(c);
    assert!(
        !dir.join("checkpoint.bin").exists(),
        "killed too late for this case"
    );
    // 2. killed after its first checkpoint, between two (--resume restarts it from epoch 0)
    let mut c = train(&runs, true, None).spawn().unwrap();
    assert!(wait_for(
        &dir.join("checkpoint.bin"),
        &mut c,
        Duration::from_secs(60)
    ));
    std::thread::sleep(Duration::from_millis(200));
    kill(c);
    // 3. killed at a few moments while checkpoints are written every few milliseconds
    for ms in [30, 170, 90] {
        let mut c = train(&runs, true, Some("0.005")).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(ms));
        if c.try_wait().unwrap().is_some() {
            break;
        }
        kill(c);
    }
    finish(&runs);
    assert_eq!(
        fs::read(dir.join("model.bin")).unwrap(),
        reference,
        "model.bin differs from the uninterrupted run's"
    );
    assert!(!dir.join("run.lock").exists());
    let leftovers: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
