//! Atomic file writes: a temporary file in the target's directory, synced, then renamed over the
//! target, so a reader never sees a half-written file.

use std::io;
use std::path::{Path, PathBuf};

/// The directory a file lives in (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` atomically: the workspace's one atomic writer,
/// [`hri_common::write_atomic`] (temporary file in the same directory, fsync, rename, fsync of
/// the directory). The parent directory must exist: a missing one is an error (a mistyped
/// output path is not silently created). The error is the bare cause; callers name the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    hri_common::write_atomic(path, bytes).map_err(hri_common::strip_path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_content_and_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.txt")]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o644);
        }
    }

    #[test]
    fn missing_directory_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/a.txt");
        let e = write_atomic(&p, b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        let msg = e.to_string();
        assert!(msg.starts_with("directory ") && msg.ends_with("no/such/dir does not exist"));
        assert!(!msg.contains("a.txt"), "the caller names the file: {msg}");
        assert!(!dir.path().join("no").exists());
    }
}
