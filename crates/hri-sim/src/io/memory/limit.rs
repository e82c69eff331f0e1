//! The memory limit of this process: the smallest of the hard limits the system imposes
//! (`RLIMIT_AS`, `RLIMIT_DATA`, the cgroup v2 `memory.max` or v1 `memory.limit_in_bytes` of
//! the process's cgroup and its ancestors) and the soft one: [`MEMORY_LIMIT_ENV`] if set, else
//! three quarters of `MemTotal` (else [`FALLBACK_LIMIT`]). The environment variable replaces
//! the three quarters of `MemTotal` (it may be larger, to use more of the machine) but never
//! lifts a hard limit: an allocation beyond one aborts whatever the estimate says.
//!
//! The parsers take the files' text, so they are tested on fixture texts.

use std::fmt;
use std::path::{Path, PathBuf};

/// Environment variable setting the soft memory limit, e.g. `PVRNN_MEMORY_LIMIT=4G`.
pub const MEMORY_LIMIT_ENV: &str = "PVRNN_MEMORY_LIMIT";

/// The soft limit where the physical memory is unknown: 8 GiB.
pub const FALLBACK_LIMIT: u64 = 8 << 30;

/// cgroup v1 reports "no limit" as a huge page-aligned number; anything from 2^62 up is none.
const CGROUP_V1_UNLIMITED: u64 = 1 << 62;

/// What set the limit.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Bound {
    /// [`MEMORY_LIMIT_ENV`].
    Env,
    /// Three quarters of `MemTotal` of `/proc/meminfo`.
    MemTotal,
    /// Physical memory unknown: [`FALLBACK_LIMIT`].
    Fallback,
    /// `RLIMIT_AS` (`ulimit -v`), less the address space already mapped.
    RlimitAs,
    /// `RLIMIT_DATA` (`ulimit -d`), less the data segment already in use.
    RlimitData,
    /// A cgroup's memory limit file (v2 `memory.max`, v1 `memory.limit_in_bytes`).
    Cgroup(PathBuf),
}

impl Bound {
    /// Whether the user can change the bound with [`MEMORY_LIMIT_ENV`].
    pub fn is_soft(&self) -> bool {
        matches!(self, Bound::Env | Bound::MemTotal | Bound::Fallback)
    }
}

impl fmt::Display for Bound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Bound::Env => write!(f, "{MEMORY_LIMIT_ENV}"),
            Bound::MemTotal => write!(f, "3/4 of MemTotal in /proc/meminfo"),
            Bound::Fallback => write!(f, "the default; the physical memory is unknown"),
            Bound::RlimitAs => write!(
                f,
                "the process's RLIMIT_AS (ulimit -v) less the address space in use"
            ),
            Bound::RlimitData => write!(
                f,
                "the process's RLIMIT_DATA (ulimit -d) less the data segment in use"
            ),
            Bound::Cgroup(p) => write!(f, "the cgroup's {}", p.display()),
        }
    }
}

/// A memory limit and what set it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Limit {
    /// Bytes.
    pub bytes: u64,
    /// Which bound is the smallest.
    pub bound: Bound,
}

/// An unusable value of [`MEMORY_LIMIT_ENV`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{MEMORY_LIMIT_ENV} = '{value}': {why} (a size in bytes, or a number with a K, M, G or \
         T suffix, powers of 1024, e.g. 4G, 512MiB; docs/reliability.md)"
)]
pub struct BadLimit {
    /// The variable's value.
    pub value: String,
    /// What is wrong with it.
    pub why: &'static str,
}

/// Parses a size: a positive number of bytes with an optional `K`, `M`, `G` or `T` suffix
/// (powers of 1024), optionally followed by `i`, `B` or `iB` (`2G`, `2Gi`, `2GB`, `2GiB` are
/// all 2 GiB). A size that is empty, not a number, not finite, not positive, below one byte
/// or beyond `u64::MAX` is an error.
pub fn parse_size(text: &str) -> Result<u64, &'static str> {
    let t = text.trim().to_ascii_uppercase();
    if t.is_empty() {
        return Err("empty");
    }
    let t = t
        .strip_suffix("IB")
        .or_else(|| t.strip_suffix('B'))
        .or_else(|| t.strip_suffix('I'))
        .unwrap_or(&t);
    let (num, shift) = match t.chars().last() {
        Some('K') => (&t[..t.len() - 1], 10),
        Some('M') => (&t[..t.len() - 1], 20),
        Some('G') => (&t[..t.len() - 1], 30),
        Some('T') => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    let num = num.trim();
    if num.is_empty() || !num.bytes().all(|b| b.is_ascii_digit() || b == b'.') {
        return Err("not a number of bytes");
    }
    let v: f64 = num.parse().map_err(|_| "not a number of bytes")?;
    let bytes = v * (1u64 << shift) as f64;
    if bytes < 1.0 {
        return Err("must be at least one byte");
    }
    if bytes >= u64::MAX as f64 {
        return Err("beyond the largest size (2^64 bytes)");
    }
    Ok(bytes as u64)
}

/// `MemTotal` of a `/proc/meminfo` text, bytes.
pub fn parse_meminfo(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// A `/proc/self/status` field in kB (`VmSize`, `VmData`), bytes.
pub fn parse_status_kib(text: &str, key: &str) -> Option<u64> {
    let line = text
        .lines()
        .find(|l| l.strip_prefix(key).is_some_and(|r| r.starts_with(':')))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// The memory limit files of the cgroups a `/proc/self/cgroup` text names, relative to the
/// cgroup mount `root` (usually `/sys/fs/cgroup`): for v2 (`0::/path`) `root/path/memory.max`
/// and each ancestor's, for v1 (`N:...memory...:/path`) `root/memory/path/memory.limit_in_bytes`
/// and each ancestor's. Innermost first.
pub fn cgroup_limit_files(proc_cgroup: &str, root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for line in proc_cgroup.lines() {
        let mut parts = line.splitn(3, ':');
        let (Some(id), Some(controllers), Some(path)) = (parts.next(), parts.next(), parts.next())
        else {
            continue;
        };
        let (base, file) = if id == "0" && controllers.is_empty() {
            (root.to_path_buf(), "memory.max")
        } else if controllers.split(',').any(|c| c == "memory") {
            (root.join("memory"), "memory.limit_in_bytes")
        } else {
            continue;
        };
        let mut dir = PathBuf::from(path.trim());
        loop {
            let rel = dir.strip_prefix("/").unwrap_or(&dir);
            out.push(base.join(rel).join(file));
            if !dir.pop() {
                break;
            }
        }
    }
    out
}

/// The limit in a cgroup memory limit file's text: `max` (v2) or a v1 "unlimited" value is
/// none.
pub fn parse_cgroup_limit(text: &str) -> Option<u64> {
    let t = text.trim();
    if t == "max" {
        return None;
    }
    t.parse::<u64>().ok().filter(|&v| v < CGROUP_V1_UNLIMITED)
}

/// The smallest of the limits of these cgroup files (missing or unreadable files: none).
fn cgroup_limit(files: &[PathBuf]) -> Option<(u64, PathBuf)> {
    files
        .iter()
        .filter_map(|f| {
            let v = parse_cgroup_limit(&std::fs::read_to_string(f).ok()?)?;
            Some((v, f.clone()))
        })
        .min_by_key(|(v, _)| *v)
}

/// The soft limit `get` reads (`getrlimit` of one resource), if finite.
fn rlimit(get: impl FnOnce(&mut libc::rlimit) -> libc::c_int) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    if get(&mut r) != 0 || r.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    Some(r.rlim_cur)
}

/// The memory limit from these sources (each `None` where absent): the smallest, with the
/// bound that set it. `env` is the value of [`MEMORY_LIMIT_ENV`].
pub fn combine(
    env: Option<&str>,
    mem_total: Option<u64>,
    hard: impl IntoIterator<Item = (u64, Bound)>,
) -> Result<Limit, BadLimit> {
    let soft = match env {
        Some(v) => Limit {
            bytes: parse_size(v).map_err(|why| BadLimit {
                value: v.to_string(),
                why,
            })?,
            bound: Bound::Env,
        },
        None => match mem_total {
            Some(m) => Limit {
                bytes: m / 4 * 3,
                bound: Bound::MemTotal,
            },
            None => Limit {
                bytes: FALLBACK_LIMIT,
                bound: Bound::Fallback,
            },
        },
    };
    Ok(hard.into_iter().fold(soft, |best, (bytes, bound)| {
        if bytes < best.bytes {
            Limit { bytes, bound }
        } else {
            best
        }
    }))
}

/// The memory limit of this process (see the module documentation).
pub fn memory_limit() -> Result<Limit, BadLimit> {
    let env = std::env::var_os(MEMORY_LIMIT_ENV).map(|v| v.to_string_lossy().into_owned());
    let mem_total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| parse_meminfo(&t));
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let mut hard = Vec::new();
    // SAFETY: getrlimit writes one `rlimit` through a valid pointer.
    if let Some(l) = rlimit(|r| unsafe { libc::getrlimit(libc::RLIMIT_AS, r) }) {
        let used = parse_status_kib(&status, "VmSize").unwrap_or(0);
        hard.push((l.saturating_sub(used), Bound::RlimitAs));
    }
    // SAFETY: as above.
    if let Some(l) = rlimit(|r| unsafe { libc::getrlimit(libc::RLIMIT_DATA, r) }) {
        let used = parse_status_kib(&status, "VmData").unwrap_or(0);
        hard.push((l.saturating_sub(used), Bound::RlimitData));
    }
    if let Ok(text) = std::fs::read_to_string("/proc/self/cgroup") {
        let files = cgroup_limit_files(&text, Path::new("/sys/fs/cgroup"));
        if let Some((v, f)) = cgroup_limit(&files) {
            hard.push((v, Bound::Cgroup(f)));
        }
    }
    combine(env.as_deref(), mem_total, hard)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_suffixes_and_bad_ones_are_errors() {
        assert_eq!(parse_size("1024"), Ok(1024));
        assert_eq!(parse_size("4G"), Ok(4 << 30));
        assert_eq!(parse_size("2Gi"), Ok(2 << 30));
        assert_eq!(parse_size("2GiB"), Ok(2 << 30));
        assert_eq!(parse_size("2gb"), Ok(2 << 30));
        assert_eq!(parse_size("512 MiB"), Ok(512 << 20));
        assert_eq!(parse_size("1.5k"), Ok(1536));
        for bad in [
            "",
            " ",
            "0",
            "-1",
            "-3G",
            "inf",
            "nan",
            "NaN",
            "abc",
            "lots",
            "G",
            "1e3",
            "0.1",
            "2Gx",
            "1P",
            "99999999999T",
        ] {
            assert!(parse_size(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn a_bad_environment_value_is_an_error_naming_the_variable_and_value() {
        for bad in ["2Gx", "abc", "", "0", "-1", "inf", "nan"] {
            let e = combine(Some(bad), Some(16 << 30), [])
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(MEMORY_LIMIT_ENV) && e.contains(&format!("'{bad}'")),
                "{e}"
            );
        }
    }

    #[test]
    fn the_smallest_bound_wins_and_is_named() {
        let l = combine(None, Some(16 << 30), []).unwrap();
        assert_eq!((l.bytes, &l.bound), (12 << 30, &Bound::MemTotal));
        let l = combine(Some("20G"), Some(16 << 30), []).unwrap();
        assert_eq!((l.bytes, &l.bound), (20 << 30, &Bound::Env));
        let l = combine(None, None, []).unwrap();
        assert_eq!(l.bound, Bound::Fallback);
        let cg = Bound::Cgroup(PathBuf::from("/sys/fs/cgroup/job/memory.max"));
        let l = combine(
            Some("20G"),
            Some(16 << 30),
            [
                (3 << 30, Bound::RlimitAs),
                (2 << 30, cg.clone()),
                (5 << 30, Bound::RlimitData),
            ],
        )
        .unwrap();
        assert_eq!((l.bytes, &l.bound), (2 << 30, &cg));
        assert!(!l.bound.is_soft());
        let l = combine(Some("1G"), None, [(3 << 30, Bound::RlimitAs)]).unwrap();
        assert_eq!((l.bytes, &l.bound), (1 << 30, &Bound::Env));
    }

    #[test]
    fn proc_texts_parse() {
        let meminfo = "MemTotal:       24591804 kB\nMemFree:         1234 kB\n";
        assert_eq!(parse_meminfo(meminfo), Some(24591804 * 1024));
        assert_eq!(parse_meminfo("MemFree: 1 kB\n"), None);
        let status = "Name:\txtask\nVmPeak:\t  300 kB\nVmSize:\t  204800 kB\nVmData:\t 1024 kB\n";
        assert_eq!(parse_status_kib(status, "VmSize"), Some(204800 * 1024));
        assert_eq!(parse_status_kib(status, "VmData"), Some(1024 * 1024));
        assert_eq!(parse_status_kib(status, "Vm"), None);
    }

    #[test]
    fn cgroup_files_of_v2_and_v1_with_their_ancestors() {
        let root = Path::new("/sys/fs/cgroup");
        let v2 = cgroup_limit_files("0::/system.slice/slurmstepd.scope/job_7\n", root);
        assert_eq!(
            v2,
            [
                "/sys/fs/cgroup/system.slice/slurmstepd.scope/job_7/memory.max",
                "/sys/fs/cgroup/system.slice/slurmstepd.scope/memory.max",
                "/sys/fs/cgroup/system.slice/memory.max",
                "/sys/fs/cgroup/memory.max",
            ]
            .map(PathBuf::from)
        );
        let v1 = cgroup_limit_files(
            "12:pids:/user.slice\n4:cpuacct,cpu:/x\n3:memory:/slurm/uid_1/job_9\n1:name=systemd:/\n",
            root,
        );
        assert_eq!(
            v1,
            [
                "/sys/fs/cgroup/memory/slurm/uid_1/job_9/memory.limit_in_bytes",
                "/sys/fs/cgroup/memory/slurm/uid_1/memory.limit_in_bytes",
                "/sys/fs/cgroup/memory/slurm/memory.limit_in_bytes",
                "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            ]
            .map(PathBuf::from)
        );
        assert_eq!(parse_cgroup_limit("max\n"), None);
        assert_eq!(parse_cgroup_limit("2147483648\n"), Some(2 << 30));
        assert_eq!(parse_cgroup_limit("9223372036854771712\n"), None);
        assert_eq!(parse_cgroup_limit("garbage"), None);
    }

    #[test]
    fn the_innermost_or_an_ancestor_limit_is_read_from_the_files() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        std::fs::create_dir_all(root.join("a/b")).unwrap();
        std::fs::write(root.join("a/b/memory.max"), "max\n").unwrap();
        std::fs::write(root.join("a/memory.max"), "1073741824\n").unwrap();
        let files = cgroup_limit_files("0::/a/b\n", root);
        assert_eq!(
            cgroup_limit(&files),
            Some((1 << 30, root.join("a/memory.max")))
        );
        std::fs::write(root.join("a/b/memory.max"), "536870912\n").unwrap();
        assert_eq!(
            cgroup_limit(&files),
            Some((512 << 20, root.join("a/b/memory.max")))
        );
    }
}
