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

/// The model of an uninterrupted run of [`train`], computed once per test binary.
fn reference_model() -> &'static [u8] {
    static REF: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    REF.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let runs = tmp.path().join("full");
        let out = train(&runs, false, None).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        fs::read(runs.join("train-mod/model.bin")).unwrap()
    })
}

/// Sends `sig` (`TERM`, `INT`) to `child` with kill(1).
fn signal(child: &Child, sig: &str) {
    let st = Command::new("kill")
        .args([&format!("-{sig}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

/// `cmd` run under another host name in a new UTS namespace (`unshare --uts`, as root), or
/// `None` (with a note on stderr) where that is unavailable.
fn on_another_host(cmd: &Command, host: &str) -> Option<Command> {
    let probe = Command::new("unshare")
        .args(["--uts", "sh", "-c", &format!("hostname {host}")])
        .stderr(Stdio::null())
        .status();
    if !probe.is_ok_and(|s| s.success()) {
        eprintln!("SKIPPED: `unshare --uts` is unavailable (needs root and util-linux)");
        return None;
    }
    let mut c = Command::new("unshare");
    c.args([
        "--uts",
        "sh",
        "-c",
        &format!("hostname {host} && exec \"$0\" \"$@\""),
    ])
    .arg(cmd.get_program())
    .args(cmd.get_args());
    for (k, v) in cmd.get_envs() {
        if let Some(v) = v {
            c.env(k, v);
        }
    }
    if let Some(d) = cmd.get_current_dir() {
        c.current_dir(d);
    }
    c.stdout(Stdio::null()).stderr(Stdio::piped());
    Some(c)
}

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn sigint_checkpoints_releases_the_lock_and_exits_130() {
    // Issue 24, R1.
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("int");
    let dir = runs.join("train-mod");
    let mut c = train(&runs, false, None).spawn().unwrap();
    assert!(wait_for(
        &dir.join("checkpoint.bin"),
        &mut c,
        Duration::from_secs(60)
    ));
    std::thread::sleep(Duration::from_millis(100));
    signal(&c, "INT");
    let out = c.wait_with_output().unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    assert!(!dir.join("run.lock").exists(), "the lock outlived SIGINT");
    assert!(
        !dir.join("model.bin").exists(),
        "finished before the signal"
    );
    finish(&runs);
    assert_eq!(fs::read(dir.join("model.bin")).unwrap(), reference_model());
}

#[test]
fn a_sigkilled_holders_lock_is_stale_elsewhere_after_the_heartbeat_timeout() {
    // Issue 24, R1: kill -9 leaves the lock; on another host it is respected while its
    // heartbeat is fresh and taken over once it is older than PVRNN_LOCK_TIMEOUT_SECONDS.
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("k9");
    let dir = runs.join("train-mod");
    let mut c = train(&runs, false, None).spawn().unwrap();
    assert!(wait_for(
        &dir.join("checkpoint.bin"),
        &mut c,
        Duration::from_secs(60)
    ));
    kill(c);
    assert!(dir.join("run.lock").exists(), "kill -9 cannot release it");
    let lock = dir.join("run.lock");
    let age = || {
        fs::metadata(&lock)
            .and_then(|m| m.modified())
            .map(|t| t.elapsed().unwrap_or_default())
            .unwrap()
    };
    // within the timeout (an hour here): respected on another host
    let mut patient = train(&runs, true, None);
    patient.env("PVRNN_LOCK_TIMEOUT_SECONDS", "3600");
    let Some(mut elsewhere) = on_another_host(&patient, "other-node") else {
        return;
    };
    let out = elsewhere.output().unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    for n in ["in use by process", "heartbeat", "older than 3600 s"] {
        assert!(err.contains(n), "lacks '{n}': {err}");
    }
    // past the timeout (3 s): stale there, taken over, and the run resumes
    while age() < Duration::from_millis(3500) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut resume = train(&runs, true, None);
    resume.env("PVRNN_LOCK_TIMEOUT_SECONDS", "3");
    let mut elsewhere = on_another_host(&resume, "other-node").unwrap();
    let out = elsewhere.output().unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(!dir.join("run.lock").exists());
    assert_eq!(fs::read(dir.join("model.bin")).unwrap(), reference_model());
}

/// A sweep of one training long enough to be signalled mid-way and two simulate jobs.
fn small_grid(dir: &Path) -> PathBuf {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../datasets/primitives");
    let grid = dir.join("grid.toml");
    fs::write(
        &grid,
        format!(
            "[base]\ndataset = {:?}\n\n[base.train.train]\nepochs = 3000\nlog_every = 100\n\
             checkpoint_every = 500\n\n[base.simulate]\nsteps = 12\nseeds = 1\n\
             intentions = \"b\"\n\n[base.simulate.regressor]\nwindow = 4\niterations = 2\n\n\
             [axes]\nprofile = [\"mod\"]\n\"simulate.preroll\" = [0, 4]\n",
            data.to_str().unwrap()
        ),
    )
    .unwrap();
    grid
}

fn sweep(grid: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args([
        "sweep",
        "run",
        "--grid",
        grid.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "1",
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    c
}

#[test]
fn a_sigtermed_sweep_resumes_on_another_host_and_completes() {
    // Issue 24, R1: Slurm's time limit, preemption and scancel send SIGTERM; the requeued task
    // runs on another node.
    let tmp = tempfile::tempdir().unwrap();
    let grid = small_grid(tmp.path());
    let out = tmp.path().join("sweep");
    let mut c = sweep(&grid, &out).spawn().unwrap();
    let train_dir = |out: &Path| -> PathBuf {
        let t = out.join("train");
        let id = fs::read_dir(&t)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .file_name();
        t.join(id).join("run")
    };
    let t0 = Instant::now();
    while !(out.join("train").exists()
        && fs::read_dir(out.join("train")).unwrap().next().is_some()
        && train_dir(&out).join("checkpoint.bin").exists())
    {
        assert!(
            c.try_wait().unwrap().is_none(),
            "finished before the signal"
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint");
        std::thread::sleep(Duration::from_millis(5));
    }
    let run = train_dir(&out);
    let started = fs::read_to_string(run.join("manifest.json")).unwrap();
    signal(&c, "TERM");
    let res = c.wait_with_output().unwrap();
    let err = stderr_of(&res);
    assert_eq!(res.status.code(), Some(143), "{err}");
    assert!(err.contains("interrupted by SIGTERM"), "{err}");
    assert!(!run.join("run.lock").exists(), "the lock outlived SIGTERM");
    assert!(
        !run.join("model.bin").exists(),
        "finished before the signal"
    );
    std::thread::sleep(Duration::from_millis(1100)); // a restart would get another start_time
    let Some(mut again) = on_another_host(&sweep(&grid, &out), "requeued-node") else {
        return;
    };
    let res = again.output().unwrap();
    assert!(res.status.success(), "{}", stderr_of(&res));
    // resumed from the checkpoint, not started again: the run directory's manifest is the
    // first attempt's (same start time), and the model is the uninterrupted one's
    let after: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    let before: serde_json::Value = serde_json::from_str(&started).unwrap();
    assert_eq!(after["start_time"], before["start_time"]);
    assert_eq!(after["status"], "finished");
    let full = tmp.path().join("full");
    let res = sweep(&grid, &full).output().unwrap();
    assert!(res.status.success(), "{}", stderr_of(&res));
    assert_eq!(
        fs::read(run.join("model.bin")).unwrap(),
        fs::read(train_dir(&full).join("model.bin")).unwrap()
    );
    let per_seed = fs::read_to_string(out.join("per_seed.csv")).unwrap();
    assert_eq!(per_seed.lines().count(), 3, "{per_seed}");
    assert_eq!(per_seed.matches(",done,").count(), 2, "{per_seed}");
}
