//! Versioned binary file headers and atomic writes.
//!
//! Layout: 8 magic bytes, format version (u32 LE), payload length (u64 LE), CRC-32 of the
//! payload (u32 LE), then the payload.

use std::path::{Path, PathBuf};

/// Size of the header in bytes.
pub const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// Errors reading or writing a versioned file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The operating system refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Shorter than its header or than the length the header announces.
    #[error("{path}: truncated file ({got} bytes, expected {expected})")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Bytes read.
        got: usize,
        /// Bytes the header announces.
        expected: usize,
    },
    /// Not one of our files.
    #[error("{path}: not a {kind} file (magic bytes {found:?})")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// The kind of file expected.
        kind: &'static str,
        /// The magic bytes found.
        found: String,
    },
    /// Written by an incompatible format version.
    #[error("{path}: format version {found}, this build reads version {supported}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Its format version.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// The payload does not match its checksum.
    #[error("{path}: checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupted")]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The checksum in the header.
        stored: u32,
        /// The checksum of the payload read.
        computed: u32,
    },
    /// Trailing bytes after the payload.
    #[error("{path}: {extra} unexpected bytes after the payload")]
    Trailing {
        /// The file.
        path: PathBuf,
        /// Bytes after the payload.
        extra: usize,
    },
}

/// Wraps `payload` in a header.
pub fn with_header(magic: &[u8; 8], version: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(magic);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Checks the header of `bytes` (read from `path`) and returns the payload.
pub fn check_header<'a>(
    path: &Path,
    bytes: &'a [u8],
    magic: &[u8; 8],
    kind: &'static str,
    version: u32,
) -> Result<&'a [u8], FileError> {
    let path_buf = || path.to_path_buf();
    if bytes.len() < 8 || &bytes[..8] != magic {
        let n = bytes.len().min(8);
        return Err(FileError::Foreign {
            path: path_buf(),
            kind,
            found: String::from_utf8_lossy(&bytes[..n]).into_owned(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(FileError::Truncated {
            path: path_buf(),
            got: bytes.len(),
            expected: HEADER_LEN,
        });
    }
    let found = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if found != version {
        return Err(FileError::Version {
            path: path_buf(),
            found,
            supported: version,
        });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
    let stored = u32::from_le_bytes(bytes[20..24].try_into().unwrap());
    let body = &bytes[HEADER_LEN..];
    if body.len() < len {
        return Err(FileError::Truncated {
            path: path_buf(),
            got: bytes.len(),
            expected: HEADER_LEN.saturating_add(len),
        });
    }
    if body.len() > len {
        return Err(FileError::Trailing {
            path: path_buf(),
            extra: body.len() - len,
        });
    }
    let computed = crc32fast::hash(body);
    if computed != stored {
        return Err(FileError::Checksum {
            path: path_buf(),
            stored,
            computed,
        });
    }
    Ok(body)
}

/// Reads a whole file, naming it in the error.
pub fn read_file(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Flushes a directory's entries to disk (after a rename into it), so a power cut cannot lose a
/// file reported written. A no-op where directories cannot be opened or synced (not Unix, or a
/// file system that refuses `fsync` on a directory). The workspace's one implementation,
/// [`hri_common::sync_dir`].
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    hri_common::sync_dir(dir)
}

/// Writes `bytes` to `path` atomically with the workspace's one atomic writer,
/// [`hri_common::write_atomic`]: a temporary file in the same directory, synced, then renamed
/// over the target, then the directory synced. A crash leaves either the old file or the new
/// one, never a mix, and a returned `Ok` survives a power cut. Unlike
/// [`hri_common::write_atomic`], a missing parent directory is created first.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => std::fs::create_dir_all(d).map_err(io)?,
        _ => {}
    }
    hri_common::write_atomic(path, bytes).map_err(|e| io(hri_common::strip_path(e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAGIC: &[u8; 8] = b"TESTFILE";

    #[test]
    fn round_trip_and_every_rejection() {
        let dir = std::env::temp_dir().join(format!("pvrnn-fileio-{}", std::process::id()));
        let p = dir.join("x.bin");
        let bytes = with_header(MAGIC, 3, b"hello world");
        write_atomic(&p, &bytes).unwrap();
        let back = read_file(&p).unwrap();
        assert_eq!(
            check_header(&p, &back, MAGIC, "test", 3).unwrap(),
            b"hello world"
        );

        let e = check_header(&p, &back, MAGIC, "test", 4).unwrap_err();
        assert!(e
            .to_string()
            .ends_with("format version 3, this build reads version 4"));
        let e = check_header(&p, &back[..back.len() - 2], MAGIC, "test", 3).unwrap_err();
        assert!(
            e.to_string()
                .contains("truncated file (33 bytes, expected 35)"),
            "{e}"
        );
        let e = check_header(&p, &back[..10], MAGIC, "test", 3).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let e = check_header(&p, b"PK\x03\x04zipfile....", MAGIC, "test", 3).unwrap_err();
        assert!(e.to_string().contains("not a test file"), "{e}");
        let mut bad = back.clone();
        *bad.last_mut().unwrap() ^= 1;
        let e = check_header(&p, &bad, MAGIC, "test", 3).unwrap_err();
        assert!(e.to_string().contains("checksum mismatch"), "{e}");
        let mut long = back.clone();
        long.push(0);
        let e = check_header(&p, &long, MAGIC, "test", 3).unwrap_err();
        assert!(e.to_string().contains("1 unexpected bytes"), "{e}");
        assert!(e.to_string().starts_with(&p.display().to_string()));
        let e = read_file(&dir.join("missing.bin")).unwrap_err();
        assert!(e.to_string().contains("missing.bin"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_atomic_creates_the_directory_and_names_the_file_once() {
        let dir = std::env::temp_dir().join(format!("pvrnn-fileio-w-{}", std::process::id()));
        let p = dir.join("a/b/x.bin");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(read_file(&p).unwrap(), b"two");
        let left: Vec<_> = std::fs::read_dir(p.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary file left");
        // A directory in the way: the rename fails, the error names the target once.
        let blocked = dir.join("a/b");
        let e = write_atomic(&blocked, b"x").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, FileError::Io { .. }), "{msg}");
        let shown = blocked.display().to_string();
        assert!(msg.starts_with(&format!("{shown}: ")), "{msg}");
        assert_eq!(msg.matches(&shown).count(), 1, "{msg}");
        assert_eq!(read_file(&p).unwrap(), b"two");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
