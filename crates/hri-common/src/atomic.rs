//! Atomic file writes: the new content goes to a temporary file in the target's directory,
//! which is synced, renamed over the target, and the directory synced. A reader sees the old
//! file or the new one, never a mix; a crash or an error leaves the old file (or none) and no
//! temporary file; a returned `Ok` survives a power cut.
//!
//! [`write_atomic`] writes bytes held in memory; [`AtomicFile`] is the streaming form for
//! writers that produce their output piece by piece (an MCAP writer, an encoder that takes a
//! [`Write`] or a path).
//!
//! The target's directory must exist: a missing one is an error, not silently created (a
//! mistyped output path is reported). The new file gets the mode a plain
//! [`std::fs::File::create`] would give it (`rw-rw-rw-` less the umask), not the owner-only
//! mode of a temporary file. Errors of [`write_atomic`], [`AtomicFile::create`] and
//! [`AtomicFile::commit`] name the target ([`PathError`]); [`strip_path`] recovers the bare
//! cause for callers whose own error type names the file.

use std::fmt;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The cause of a failed atomic write, naming the target: displays as `{path}: {source}`. It
/// travels inside the [`io::Error`] the functions of this module return (same
/// [`io::ErrorKind`] as the cause).
#[derive(Debug)]
pub struct PathError {
    /// The file being written.
    pub path: PathBuf,
    /// What the operating system said.
    pub source: io::Error,
}

impl fmt::Display for PathError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.source)
    }
}

impl std::error::Error for PathError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// `source` as an [`io::Error`] naming `path` (kind unchanged).
fn named(path: &Path, source: io::Error) -> io::Error {
    io::Error::new(
        source.kind(),
        PathError {
            path: path.to_path_buf(),
            source,
        },
    )
}

/// The cause of an error returned by this module without the path it names (a [`PathError`]
/// unwrapped); any other error unchanged. For callers whose own error type already names the
/// file.
pub fn strip_path(e: io::Error) -> io::Error {
    if !e.get_ref().is_some_and(|inner| inner.is::<PathError>()) {
        return e;
    }
    let kind = e.kind();
    match e.into_inner().map(|inner| inner.downcast::<PathError>()) {
        Some(Ok(p)) => p.source,
        Some(Err(other)) => io::Error::new(kind, other),
        None => io::Error::from(kind),
    }
}

/// The directory a file lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Flushes a directory's entries to disk (after a rename into it), so a power cut cannot lose a
/// file reported written. A no-op where directories cannot be opened or synced (not Unix, or a
/// file system that refuses `fsync` on a directory).
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        match std::fs::File::open(dir).and_then(|d| d.sync_all()) {
            Ok(()) => Ok(()),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::InvalidInput | io::ErrorKind::Unsupported
                ) =>
            {
                Ok(())
            }
            Err(e) => Err(e),
        }
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// Writes `bytes` to `path` atomically (see the module docs): on success `path` holds exactly
/// `bytes`; on an error the old file (if any) is unchanged and no temporary file is left. The
/// error names `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|e| named(path, e))?;
    f.commit()
}

/// A file being written atomically: [`Write`] (and [`Seek`]) into a temporary file beside the
/// target, then [`AtomicFile::commit`] syncs it and renames it over the target. Dropped
/// without a commit (an error, a panic), it removes the temporary file and leaves the target as
/// it was.
///
/// Writes go straight to the file: wrap it in a [`io::BufWriter`] for small writes, and take it
/// back with [`io::BufWriter::into_inner`] before committing. [`Write`] and [`Seek`] errors are
/// the operating system's, unchanged (the caller knows which file it streams to).
#[derive(Debug)]
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    dst: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path`: creates the temporary file `.{name}.XXXXXX.tmp` in its directory,
    /// which must exist. The error names `path`.
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        Self::with_suffix(path, ".tmp")
    }

    /// [`AtomicFile::create`] with a temporary file whose name ends in `suffix` instead of
    /// `.tmp`, for encoders that pick their format from the extension of a path they are given
    /// ([`AtomicFile::temp_path`]), e.g. `".png"`.
    pub fn with_suffix(path: &Path, suffix: &str) -> io::Result<AtomicFile> {
        let dir = parent_dir(path);
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "file".to_owned());
        let prefix = format!(".{name}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(suffix);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            // The mode is given to open(2), so the umask applies as for File::create.
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let tmp = builder.tempfile_in(&dir).map_err(|e| {
            if e.kind() == io::ErrorKind::NotFound && !dir.is_dir() {
                let msg = format!("directory {} does not exist", dir.display());
                named(path, io::Error::new(io::ErrorKind::NotFound, msg))
            } else {
                named(path, e)
            }
        })?;
        Ok(AtomicFile {
            tmp,
            dst: path.to_path_buf(),
        })
    }

    /// The target: the path [`AtomicFile::commit`] renames the file to.
    pub fn path(&self) -> &Path {
        &self.dst
    }

    /// The temporary file being written, for an encoder that writes to a path itself: it may
    /// reopen and truncate the file (as [`std::fs::File::create`] does) but not replace it.
    /// Removed unless committed.
    pub fn temp_path(&self) -> &Path {
        self.tmp.path()
    }

    /// Finishes the write: syncs the temporary file, renames it over the target and syncs the
    /// directory. On an error the target is unchanged (unless only the directory sync failed)
    /// and the temporary file removed; the error names the target.
    pub fn commit(self) -> io::Result<()> {
        let AtomicFile { tmp, dst } = self;
        // Flushes the file's data whichever handle wrote it (an encoder given `temp_path`).
        tmp.as_file().sync_all().map_err(|e| named(&dst, e))?;
        // On an error the returned temporary file is dropped, which removes it.
        tmp.persist(&dst).map_err(|e| named(&dst, e.error))?;
        sync_dir(&parent_dir(&dst)).map_err(|e| named(&dst, e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.tmp.as_file_mut().write(buf)
    }

    fn write_vectored(&mut self, bufs: &[io::IoSlice<'_>]) -> io::Result<usize> {
        self.tmp.as_file_mut().write_vectored(bufs)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.tmp.as_file_mut().write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.tmp.as_file_mut().flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.tmp.as_file_mut().seek(pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn content_lands_and_replaces_the_old_without_a_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"first").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"first");
        write_atomic(&p, b"second, longer").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second, longer");
        write_atomic(&p, b"").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"");
        assert_eq!(names(dir.path()), ["a.txt"]);
    }

    #[cfg(unix)]
    #[test]
    fn the_file_gets_the_mode_of_a_plain_create() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"x").unwrap();
        let plain = dir.path().join("plain.txt");
        std::fs::File::create(&plain).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&p), mode(&plain));
        assert_eq!(mode(&p) & 0o600, 0o600);
    }

    #[test]
    fn the_directory_of_a_bare_file_name_is_the_current_one() {
        assert_eq!(parent_dir(Path::new("x.bin")), PathBuf::from("."));
        assert_eq!(parent_dir(Path::new("d/x.bin")), PathBuf::from("d"));
    }

    #[test]
    fn streaming_commits_and_seeks() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.bin");
        let mut f = AtomicFile::create(&p).unwrap();
        assert_eq!(f.path(), p);
        assert_eq!(f.temp_path().parent().unwrap(), dir.path());
        let mut w = io::BufWriter::new(f);
        w.write_all(b"hello world").unwrap();
        w.seek(SeekFrom::Start(0)).unwrap();
        w.write_all(b"J").unwrap();
        f = w.into_inner().unwrap();
        assert!(!p.exists(), "nothing at the target before the commit");
        f.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"Jello world");
        assert_eq!(names(dir.path()), ["s.bin"]);
    }

    #[test]
    fn an_encoder_may_write_through_the_temporary_path() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fig.png");
        let f = AtomicFile::with_suffix(&p, ".png").unwrap();
        assert!(f.temp_path().to_string_lossy().ends_with(".png"));
        std::fs::write(f.temp_path(), b"\x89PNG...").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"\x89PNG...");
        assert_eq!(names(dir.path()), ["fig.png"]);
    }

    #[test]
    fn dropped_without_commit_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("keep.txt");
        write_atomic(&p, b"old").unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"half of the new").unwrap();
        assert_eq!(
            names(dir.path()).len(),
            2,
            "the temporary file exists meanwhile"
        );
        drop(f);
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["keep.txt"]);
        // The same when the producer panics mid-stream.
        let r = std::panic::catch_unwind(|| {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"new").unwrap();
            panic!("encoder failed");
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["keep.txt"]);
    }

    #[test]
    fn a_failed_rename_leaves_the_old_target_and_no_temporary() {
        // The target is a non-empty directory: the rename over it fails.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("occupied");
        std::fs::create_dir(&p).unwrap();
        std::fs::write(p.join("inner.txt"), b"old").unwrap();
        let e = write_atomic(&p, b"new").unwrap_err();
        assert!(e.to_string().starts_with(&p.display().to_string()), "{e}");
        assert_eq!(std::fs::read(p.join("inner.txt")).unwrap(), b"old");
        assert_eq!(names(dir.path()), ["occupied"]);
    }

    #[test]
    fn a_missing_directory_is_an_error_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/a.txt");
        let e = write_atomic(&p, b"x").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
        let msg = e.to_string();
        assert!(msg.starts_with(&p.display().to_string()), "{msg}");
        assert!(msg.ends_with("no/such/dir does not exist"), "{msg}");
        assert!(!dir.path().join("no").exists(), "no directory created");
        let e = AtomicFile::create(&p).unwrap_err();
        assert!(e.to_string().contains("a.txt"), "{e}");
        // The bare cause, for callers that name the file themselves.
        let cause = strip_path(e);
        assert_eq!(cause.kind(), io::ErrorKind::NotFound);
        assert!(!cause.to_string().contains("a.txt"), "{cause}");
        assert!(cause.to_string().ends_with("does not exist"), "{cause}");
        // Any other error passes through.
        let other = strip_path(io::Error::other("unrelated"));
        assert_eq!(other.to_string(), "unrelated");
    }

    #[test]
    fn the_path_error_keeps_its_cause() {
        let e = named(
            Path::new("/x/y.bin"),
            io::Error::new(io::ErrorKind::PermissionDenied, "denied"),
        );
        assert_eq!(e.kind(), io::ErrorKind::PermissionDenied);
        assert_eq!(e.to_string(), "/x/y.bin: denied");
        let inner = e.get_ref().unwrap();
        assert_eq!(
            std::error::Error::source(inner).unwrap().to_string(),
            "denied"
        );
    }
}
