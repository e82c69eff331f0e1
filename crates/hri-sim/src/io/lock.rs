//! The advisory lock of a run directory ([`RunLock`]), held for the life of a job, and how a lock
//! left by a dead job is recognised from any host (docs/reliability.md, "Locks").
//!
//! The lock file [`LOCK_FILE`] holds the owner's pid, host and Slurm job id (`SLURM_JOB_ID`,
//! empty outside Slurm), one per line. While the lock is held, one process-wide thread refreshes
//! the file's modification time (the heartbeat) every quarter of the timeout. A lock is stale,
//! and is taken over, when
//! - its host is this host and its process no longer exists;
//! - its Slurm job is this process's own job on another host (an earlier run of a requeued
//!   job: Slurm runs one instance of a job at a time);
//! - its Slurm job is known to `squeue` (or `sacct`) in a state other than running,
//!   completing, configuring or suspended (a job Slurm knows to be in one of those keeps its
//!   lock: a suspended job's heartbeat pauses);
//! - otherwise, its heartbeat is older than the timeout ([`LOCK_TIMEOUT_ENV`], default
//!   [`LOCK_TIMEOUT_SECONDS`]), wherever it was written.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant, SystemTime};

use super::run::{hostname, RunError};

/// File name of a run directory's advisory lock ([`RunLock`]).
pub const LOCK_FILE: &str = "run.lock";

/// Environment variable: the heartbeat age, seconds, after which a lock is stale wherever it
/// was written (default [`LOCK_TIMEOUT_SECONDS`]; the holder refreshes it every quarter of it).
pub const LOCK_TIMEOUT_ENV: &str = "PVRNN_LOCK_TIMEOUT_SECONDS";

/// The default heartbeat timeout, seconds.
pub const LOCK_TIMEOUT_SECONDS: f64 = 120.0;

/// The longest a `squeue`/`sacct` query may take before it is given up.
const SLURM_QUERY_TIMEOUT: Duration = Duration::from_secs(10);

/// The heartbeat timeout: [`LOCK_TIMEOUT_ENV`] if it is a positive number of seconds, else
/// [`LOCK_TIMEOUT_SECONDS`].
pub fn lock_timeout() -> Duration {
    let secs = std::env::var(LOCK_TIMEOUT_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(LOCK_TIMEOUT_SECONDS);
    Duration::from_secs_f64(secs.min(1e9))
}

/// The locks this process holds: refreshed by the heartbeat thread, removed on a signal
/// ([`super::signals`]).
fn held() -> &'static Mutex<Vec<PathBuf>> {
    static HELD: OnceLock<Mutex<Vec<PathBuf>>> = OnceLock::new();
    HELD.get_or_init(|| Mutex::new(Vec::new()))
}

/// The lock files this process holds now.
pub(crate) fn held_locks() -> Vec<PathBuf> {
    held().lock().map(|v| v.clone()).unwrap_or_default()
}

/// Starts the heartbeat thread once: every quarter of the timeout it sets the modification time
/// of every held lock to now.
fn start_heartbeat() {
    static STARTED: OnceLock<()> = OnceLock::new();
    STARTED.get_or_init(|| {
        let period = (lock_timeout() / 4).clamp(Duration::from_millis(50), Duration::from_secs(30));
        let _ = std::thread::Builder::new()
            .name("run-lock-heartbeat".into())
            .spawn(move || loop {
                std::thread::sleep(period);
                for p in held_locks() {
                    touch(&p);
                }
            });
    });
}

fn touch(p: &Path) {
    if let Ok(f) = std::fs::OpenOptions::new().append(true).open(p) {
        let _ = f.set_modified(SystemTime::now());
    }
}

/// An advisory lock on a run directory, held for the life of a job: the file [`LOCK_FILE`],
/// created exclusively, refreshed by the heartbeat and removed on drop (and on SIGINT/SIGTERM
/// where [`super::signals::install`] was called). A stale lock (module docs) is taken over.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

/// What a lock file says.
struct Owner {
    pid: Option<u32>,
    host: String,
    slurm_job: Option<String>,
    /// Seconds since the last heartbeat (the file's modification time), if known.
    age: Option<f64>,
}

impl Owner {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let mut lines = text.lines();
        let pid = lines.next().and_then(|l| l.trim().parse::<u32>().ok());
        let host = lines.next().unwrap_or("").trim().to_owned();
        let slurm_job = lines
            .next()
            .map(|l| l.trim().to_owned())
            .filter(|l| !l.is_empty());
        let age = std::fs::metadata(path)
            .and_then(|m| m.modified())
            .ok()
            .map(|t| {
                SystemTime::now()
                    .duration_since(t)
                    .map_or(0.0, |d| d.as_secs_f64())
            });
        Self {
            pid,
            host,
            slurm_job,
            age,
        }
    }
}

/// Whether process `pid` exists on this host (`/proc/<pid>`; assumed alive where `/proc` is
/// unavailable).
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// This process's Slurm job id, if it runs under Slurm.
fn own_slurm_job() -> Option<String> {
    std::env::var("SLURM_JOB_ID")
        .ok()
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
}

/// The first word of the output of `program args`, or `None` if it is missing, fails, prints
/// nothing or takes longer than [`SLURM_QUERY_TIMEOUT`].
fn query(program: &str, args: &[&str]) -> Option<String> {
    let mut child = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let t0 = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if t0.elapsed() < SLURM_QUERY_TIMEOUT => {
                std::thread::sleep(Duration::from_millis(20))
            }
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
        }
    }
    let out = child.wait_with_output().ok()?;
    if !out.status.success() {
        return None;
    }
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .next()
        .map(|s| s.trim_end_matches('+').to_ascii_uppercase())
}

/// The state of Slurm job `id` (`squeue`, else `sacct`), if either knows it.
fn slurm_state(id: &str) -> Option<String> {
    query("squeue", &["-h", "-j", id, "-o", "%T"])
        .or_else(|| query("sacct", &["-n", "-X", "-P", "-j", id, "-o", "State"]))
}

/// Whether a job in Slurm state `s` may still have a live process.
fn slurm_state_live(s: &str) -> bool {
    matches!(
        s,
        "RUNNING"
            | "COMPLETING"
            | "CONFIGURING"
            | "SUSPENDED"
            | "STOPPED"
            | "SIGNALING"
            | "STAGE_OUT"
    )
}

/// Why a lock is stale, or `None` if its holder may be alive; `detail` gets what was found
/// (the heartbeat age, the Slurm state) for the error message.
fn stale_reason(o: &Owner, young: bool, detail: &mut Vec<String>) -> Option<String> {
    let Some(pid) = o.pid else {
        // being written right now by another process, or garbage
        return (!young).then(|| "unreadable and not being written".into());
    };
    let here = hostname();
    if o.host == here && !process_alive(pid) {
        return Some(format!("its process {pid} no longer exists"));
    }
    if let Some(job) = &o.slurm_job {
        if o.host != here && own_slurm_job().as_deref() == Some(job.as_str()) {
            return Some(format!(
                "it was written by an earlier run of this Slurm job {job} (requeued)"
            ));
        }
        if let Some(state) = slurm_state(job) {
            if !slurm_state_live(&state) {
                return Some(format!("its Slurm job {job} is {state}"));
            }
            detail.push(format!("Slurm job {job} is {state}"));
            if let Some(age) = o.age {
                detail.push(format!("heartbeat {age:.0} s ago"));
            }
            // Slurm knows the job is alive (perhaps suspended, its heartbeat paused)
            return None;
        }
    }
    let timeout = lock_timeout().as_secs_f64();
    if let Some(age) = o.age {
        if age > timeout {
            return Some(format!(
                "its heartbeat is {age:.0} s old (timeout {timeout:.0} s)"
            ));
        }
        detail.push(format!("heartbeat {age:.0} s ago"));
    }
    None
}

impl RunLock {
    /// Takes the lock of `dir` (created if needed); fails with [`RunError::Locked`] if a holder
    /// may be alive (module docs).
    pub fn acquire(dir: impl AsRef<Path>) -> Result<Self, RunError> {
        use std::io::Write as _;
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|source| RunError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join(LOCK_FILE);
        let io = |source| RunError::Io {
            path: path.clone(),
            source,
        };
        let me = std::process::id();
        let host = hostname();
        let job = own_slurm_job().unwrap_or_default();
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    f.write_all(format!("{me}\n{host}\n{job}\n").as_bytes())
                        .and_then(|()| f.sync_all())
                        .map_err(io)?;
                    if let Ok(mut v) = held().lock() {
                        v.push(path.clone());
                    }
                    start_heartbeat();
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let owner = Owner::read(&path);
                    let young = owner.age.is_some_and(|a| a < 5.0);
                    let mut detail = Vec::new();
                    if stale_reason(&owner, young, &mut detail).is_none() {
                        return Err(RunError::Locked {
                            path: dir.to_path_buf(),
                            pid: owner.pid.unwrap_or(0),
                            host: if owner.host.is_empty() {
                                "unknown host".into()
                            } else {
                                owner.host
                            },
                            detail: detail.join(", "),
                            timeout_s: lock_timeout().as_secs_f64(),
                        });
                    }
                    match std::fs::remove_file(&path) {
                        Ok(()) => {}
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                        Err(e) => return Err(io(e)),
                    }
                }
                Err(e) => return Err(io(e)),
            }
        }
        Err(io(std::io::Error::other(
            "could not take the lock (contended)",
        )))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if let Ok(mut v) = held().lock() {
            v.retain(|p| p != &self.path);
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Removes every lock this process holds (the signal path: the process exits next).
pub(crate) fn release_all() {
    for p in held_locks() {
        let _ = std::fs::remove_file(&p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_and_dead_slurm_states() {
        for s in ["RUNNING", "COMPLETING", "SUSPENDED"] {
            assert!(slurm_state_live(s), "{s}");
        }
        for s in [
            "PENDING",
            "REQUEUED",
            "CANCELLED",
            "COMPLETED",
            "FAILED",
            "TIMEOUT",
            "PREEMPTED",
            "NODE_FAIL",
        ] {
            assert!(!slurm_state_live(s), "{s}");
        }
    }

    #[test]
    fn a_lock_of_a_dead_process_elsewhere_is_stale_only_after_the_timeout() {
        let dead_elsewhere = |age| Owner {
            pid: Some(1),
            host: "another-host-that-is-not-this-one".into(),
            slurm_job: None,
            age: Some(age),
        };
        let mut d = Vec::new();
        assert!(stale_reason(&dead_elsewhere(1.0), false, &mut d).is_none());
        assert!(d.iter().any(|s| s.contains("heartbeat 1 s ago")), "{d:?}");
        let why = stale_reason(&dead_elsewhere(LOCK_TIMEOUT_SECONDS + 1.0), false, &mut d);
        assert!(why.is_some_and(|w| w.contains("heartbeat")));
    }
}
