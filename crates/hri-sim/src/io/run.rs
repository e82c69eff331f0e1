//! Run directories: one per job, holding `manifest.json` (config, seed, code version, host,
//! times) and the job's outputs, every file written atomically (docs/figures.md).
//!
//! [`RunDir::create`] writes the manifest with `status = "running"`; [`RunDir::finish`] rewrites
//! it with `status = "finished"` and the end time, so a finished job is one whose manifest says so;
//! [`RunDir::fail`] with `status = "failed"` and the error.

use std::fmt::Display;
use std::path::{Component, Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::SystemTime;

use serde::{Deserialize, Serialize};

use crate::io::atomic::write_atomic;

/// File name of a run's manifest.
pub const MANIFEST_FILE: &str = "manifest.json";

/// Errors of run directories and table writing.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A file or directory could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The directory already holds a run.
    #[error("{}: already holds a run ({MANIFEST_FILE} exists); choose another directory", .path.display())]
    Exists {
        /// The run directory.
        path: PathBuf,
    },
    /// A value could not be serialised, or a manifest could not be parsed.
    #[error("{}: {message}", .path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// serde_json's message.
        message: String,
    },
    /// A table row has the wrong number of cells.
    #[error("{}: row {row} has {found} cell(s), the header has {expected}", .path.display())]
    CsvRow {
        /// The CSV file.
        path: PathBuf,
        /// 0-based data row.
        row: usize,
        /// Header length.
        expected: usize,
        /// Cells in the row.
        found: usize,
    },
    /// A file name inside a run directory is absolute or leaves the directory.
    #[error("'{name}': a run file name must be a relative path inside the run directory")]
    BadName {
        /// The name given.
        name: String,
    },
    /// A process that may be alive holds the run directory's lock ([`RunLock`]).
    #[error("{}: the run directory is in use by process {pid} on {host} (lock file {LOCK_FILE}{}); \
             wait for it to finish or choose another directory. The lock is taken over \
             automatically once its process is gone (same host), its Slurm job no longer runs, \
             or its heartbeat is older than {timeout_s} s (PVRNN_LOCK_TIMEOUT_SECONDS)",
        .path.display(), if .detail.is_empty() { String::new() } else { format!(": {}", .detail) })]
    Locked {
        /// The run directory.
        path: PathBuf,
        /// The process that holds the lock.
        pid: u32,
        /// Its host.
        host: String,
        /// What was found: the heartbeat's age, the Slurm job's state.
        detail: String,
        /// The heartbeat timeout, seconds.
        timeout_s: f64,
    },
}

pub use super::lock::{RunLock, LOCK_FILE};

/// Removes the temporary files an interrupted atomic write leaves in `dir` (hidden files whose
/// name ends in `.tmp`, e.g. `.checkpoint.bin.<pid>.tmp`); returns the paths removed. Call it
/// only while holding the directory's [`RunLock`], so no live writer owns them.
pub fn clean_temporaries(dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let mut removed = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(removed),
        Err(e) => return Err(io_err(dir)(e)),
    };
    for entry in entries {
        let entry = entry.map_err(io_err(dir))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') && name.ends_with(".tmp") && entry.path().is_file() {
            let p = entry.path();
            std::fs::remove_file(&p).map_err(io_err(&p))?;
            removed.push(p);
        }
    }
    Ok(removed)
}

/// Removes the temporary files an interrupted atomic write of `target` left beside it (hidden
/// siblings named `.<file name>.*`: [`write_atomic`]'s and `AtomicFile`'s temporaries); returns
/// the paths removed. For outputs one process writes at a time (a figure, a summary).
pub fn remove_temporaries_of(target: &Path) -> Result<Vec<PathBuf>, RunError> {
    let mut removed = Vec::new();
    let (Some(dir), Some(name)) = (target.parent(), target.file_name()) else {
        return Ok(removed);
    };
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let prefix = format!(".{}.", name.to_string_lossy());
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(removed),
        Err(e) => return Err(io_err(dir)(e)),
    };
    for entry in entries {
        let entry = entry.map_err(io_err(dir))?;
        if entry.file_name().to_string_lossy().starts_with(&prefix) && entry.path().is_file() {
            let p = entry.path();
            match std::fs::remove_file(&p) {
                Ok(()) => removed.push(p),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err(&p)(e)),
            }
        }
    }
    Ok(removed)
}

/// Whether a run has finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Started, not finished (or crashed).
    Running,
    /// [`RunDir::finish`] was called.
    Finished,
    /// The job stopped with an error ([`RunDir::fail`]; the manifest's `error`).
    Failed,
}

/// The content of `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunManifest {
    /// Running or finished.
    pub status: RunStatus,
    /// The job's configuration, as given by the caller.
    pub config: serde_json::Value,
    /// The job's master seed.
    pub seed: u64,
    /// Version of this crate (the workspace version).
    pub crate_version: String,
    /// `git rev-parse HEAD` in the working directory, if available.
    pub git_commit: Option<String>,
    /// Whether tracked files differed from that commit, if known.
    pub git_dirty: Option<bool>,
    /// Host name.
    pub hostname: String,
    /// The process's command line.
    pub command: Vec<String>,
    /// Start time, RFC 3339 UTC.
    pub start_time: String,
    /// End time, RFC 3339 UTC, once finished.
    pub end_time: Option<String>,
    /// Changes of the configuration accepted on resume (e.g. more epochs), oldest first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<String>,
    /// The error a failed job stopped with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A run directory with its manifest.
#[derive(Debug, Clone)]
pub struct RunDir {
    path: PathBuf,
    manifest: RunManifest,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl RunDir {
    /// Creates `path` (and its parents) and writes `manifest.json` with status running. Fails if
    /// the directory already holds a manifest.
    pub fn create(
        path: impl AsRef<Path>,
        config: serde_json::Value,
        seed: u64,
    ) -> Result<Self, RunError> {
        let path = path.as_ref().to_path_buf();
        std::fs::create_dir_all(&path).map_err(io_err(&path))?;
        if path.join(MANIFEST_FILE).exists() {
            return Err(RunError::Exists { path });
        }
        let (git_commit, git_dirty) = git_state();
        let manifest = RunManifest {
            status: RunStatus::Running,
            config,
            seed,
            crate_version: env!("CARGO_PKG_VERSION").to_owned(),
            git_commit,
            git_dirty,
            hostname: hostname(),
            command: std::env::args().collect(),
            start_time: rfc3339_utc(SystemTime::now()),
            end_time: None,
            changes: Vec::new(),
            error: None,
        };
        let run = Self { path, manifest };
        run.write_manifest()?;
        Ok(run)
    }

    /// Opens an existing run directory by reading its manifest.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, RunError> {
        let path = path.as_ref().to_path_buf();
        let mpath = path.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&mpath).map_err(io_err(&mpath))?;
        let manifest = serde_json::from_str(&text).map_err(|e| RunError::Json {
            path: mpath,
            message: format!("malformed run manifest: {e}"),
        })?;
        Ok(Self { path, manifest })
    }

    /// Whether `path` holds a finished run.
    pub fn is_finished(path: impl AsRef<Path>) -> bool {
        Self::open(path).is_ok_and(|r| r.manifest.status == RunStatus::Finished)
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The manifest as last written.
    pub fn manifest(&self) -> &RunManifest {
        &self.manifest
    }

    /// The path of `name` inside the run directory (e.g. `log.csv`, `figures/fig4`). Parent
    /// directories are created.
    pub fn file(&self, name: &str) -> Result<PathBuf, RunError> {
        let rel = Path::new(name);
        if name.is_empty() || !rel.components().all(|c| matches!(c, Component::Normal(_))) {
            return Err(RunError::BadName { name: name.into() });
        }
        let p = self.path.join(rel);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        Ok(p)
    }

    /// Writes `bytes` to `name` atomically.
    pub fn write_bytes(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, RunError> {
        let p = self.file(name)?;
        write_atomic(&p, bytes).map_err(io_err(&p))?;
        Ok(p)
    }

    /// Writes `value` as pretty JSON to `name` atomically.
    pub fn write_json<T: Serialize + ?Sized>(
        &self,
        name: &str,
        value: &T,
    ) -> Result<PathBuf, RunError> {
        let p = self.file(name)?;
        write_json_atomic(&p, value)?;
        Ok(p)
    }

    /// Writes a CSV table to `name` atomically (see [`write_csv_table`]).
    pub fn write_csv<R, C, V>(
        &self,
        name: &str,
        headers: &[&str],
        rows: R,
    ) -> Result<PathBuf, RunError>
    where
        R: IntoIterator<Item = C>,
        C: IntoIterator<Item = V>,
        V: Display,
    {
        let p = self.file(name)?;
        write_csv_table(&p, headers, rows)?;
        Ok(p)
    }

    /// Replaces the recorded configuration with `config` and appends `change` (what changed,
    /// with the time) to the manifest's `changes`; rewrites the manifest.
    pub fn record_change(
        &mut self,
        config: serde_json::Value,
        change: &str,
    ) -> Result<(), RunError> {
        self.manifest.config = config;
        self.manifest
            .changes
            .push(format!("{}: {change}", rfc3339_utc(SystemTime::now())));
        self.write_manifest()
    }

    /// Marks the run finished: sets the end time and rewrites the manifest.
    pub fn finish(&mut self) -> Result<(), RunError> {
        self.manifest.status = RunStatus::Finished;
        self.manifest.end_time = Some(rfc3339_utc(SystemTime::now()));
        self.write_manifest()
    }

    /// Marks the run failed with `error`: sets the end time and rewrites the manifest.
    pub fn fail(&mut self, error: &str) -> Result<(), RunError> {
        self.manifest.status = RunStatus::Failed;
        self.manifest.error = Some(error.to_owned());
        self.manifest.end_time = Some(rfc3339_utc(SystemTime::now()));
        self.write_manifest()
    }

    fn write_manifest(&self) -> Result<(), RunError> {
        write_json_atomic(&self.path.join(MANIFEST_FILE), &self.manifest)
    }
}

/// Writes `value` as pretty JSON (with a final newline) to `path` atomically.
pub fn write_json_atomic<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), RunError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| RunError::Json {
        path: path.to_path_buf(),
        message: format!("cannot serialise: {e}"),
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes()).map_err(io_err(path))
}

/// Writes a CSV table (header row, then one line per row; cells formatted with `Display`, so an
/// `f64` is written in its shortest round-trip form) to `path` atomically. Every row must have
/// one cell per header.
pub fn write_csv_table<R, C, V>(path: &Path, headers: &[&str], rows: R) -> Result<(), RunError>
where
    R: IntoIterator<Item = C>,
    C: IntoIterator<Item = V>,
    V: Display,
{
    let csv_err = |e: csv::Error| RunError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    };
    let mut w = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    w.write_record(headers).map_err(csv_err)?;
    let mut cells: Vec<String> = Vec::with_capacity(headers.len());
    for (i, row) in rows.into_iter().enumerate() {
        cells.clear();
        cells.extend(row.into_iter().map(|v| v.to_string()));
        if cells.len() != headers.len() {
            return Err(RunError::CsvRow {
                path: path.to_path_buf(),
                row: i,
                expected: headers.len(),
                found: cells.len(),
            });
        }
        w.write_record(&cells).map_err(csv_err)?;
    }
    let bytes = w.into_inner().map_err(|e| RunError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })?;
    write_atomic(path, &bytes).map_err(io_err(path))
}

/// `git rev-parse HEAD` and whether tracked files are modified, in the current directory; `None`
/// where git or a repository is unavailable.
pub fn git_state() -> (Option<String>, Option<bool>) {
    let run = |args: &[&str]| -> Option<String> {
        let out = Command::new("git")
            .args(args)
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
    };
    let commit = run(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    let dirty = commit
        .as_ref()
        .and_then(|_| run(&["status", "--porcelain", "--untracked-files=no"]))
        .map(|s| !s.is_empty());
    (commit, dirty)
}

/// The host name (`/proc/sys/kernel/hostname`, `/etc/hostname`, `$HOSTNAME`), or `unknown`.
pub fn hostname() -> String {
    ["/proc/sys/kernel/hostname", "/etc/hostname"]
        .iter()
        .find_map(|p| std::fs::read_to_string(p).ok())
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok().filter(|s| !s.is_empty()))
        .unwrap_or_else(|| "unknown".into())
}

/// RFC 3339 UTC time with second resolution, e.g. `2026-12-13T18:30:05Z`.
pub fn rfc3339_utc(t: SystemTime) -> String {
    let secs = match t.duration_since(SystemTime::UNIX_EPOCH) {
        Ok(d) => d.as_secs() as i64,
        Err(e) => -(e.duration().as_secs() as i64),
    };
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    // days since 1970-01-01 to a civil date (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// `v` as `a / b / c` in 4-digit scientific notation (per-layer values in console reports).
pub fn sci_list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.4e}"))
        .collect::<Vec<_>>()
        .join(" / ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn rfc3339_of_known_instants() {
        let at = |s: u64| rfc3339_utc(SystemTime::UNIX_EPOCH + Duration::from_secs(s));
        assert_eq!(at(0), "1970-01-01T00:00:00Z");
        assert_eq!(at(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(at(1_589_000_000), "2020-05-09T04:53:20Z");
        assert_eq!(at(4_102_444_799), "2099-12-31T23:59:59Z");
    }
}
