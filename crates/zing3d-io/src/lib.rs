//! Durable file writes shared by every zing3d crate that writes results.
//!
//! # Concepts
//! [`write_atomic`] replaces a file so that a reader, or a run killed at any moment, sees either the old
//! content or the new, never a mix or a truncated file, and so that the new content survives a power cut
//! once the call returns: the bytes go to a temporary file in the same folder (unique per process and
//! call), which is flushed to disk (`fsync`), renamed over the target, and the folder itself is flushed so
//! the rename is durable. On error the temporary file is removed and the target is untouched.
//!
//! [`OwnerLock`] is the other write: a lock file held exclusively by the one process that owns a
//! folder (the service's store), with that process's id in it.
#![deny(missing_docs)]

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes the temporary files of concurrent writes within one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary file a write of `path` goes through: hidden, in the same folder, unique.
fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Writes `bytes` to `path` atomically and durably (see the crate docs).
///
/// # Errors
/// The I/O error of the step that failed (create, write, fsync, rename); the target is then untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary_path(path);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)?;
        sync_parent(path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Flushes the folder holding `path`, so that a rename into it is on disk.
fn sync_parent(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        std::fs::File::open(parent)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        Ok(())
    }
}

/// An exclusive, advisory lock on a file (`flock`), held until dropped; the OS drops it with the
/// process however that ends.
#[derive(Debug)]
pub struct OwnerLock {
    _file: std::fs::File,
}

/// Why [`OwnerLock::take`] did not get the lock.
#[derive(Debug)]
pub enum LockError {
    /// Another process (or another lock in this one) holds it; what the file says of its holder.
    Held(String),
    /// The file could not be opened, locked or written.
    Io(std::io::Error),
}

impl OwnerLock {
    /// Creates or opens `path`, locks it exclusively without waiting, and writes this process's id
    /// into it.
    ///
    /// # Errors
    /// [`LockError::Held`] when it is locked already, with the file's text (the holder's process id);
    /// [`LockError::Io`] when it cannot be opened, locked or written.
    pub fn take(path: &Path) -> Result<Self, LockError> {
        use std::io::Seek as _;
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(LockError::Io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(path).unwrap_or_default();
                return Err(LockError::Held(holder.trim().to_owned()));
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(LockError::Io(e)),
        }
        file.set_len(0).map_err(LockError::Io)?;
        file.rewind().map_err(LockError::Io)?;
        writeln!(file, "{}", std::process::id()).map_err(LockError::Io)?;
        file.flush().map_err(LockError::Io)?;
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn an_owner_lock_is_held_once_names_its_holder_and_is_free_again_when_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("owner.lock");
        let first = OwnerLock::take(&path).unwrap();
        match OwnerLock::take(&path) {
            Err(LockError::Held(holder)) => assert_eq!(holder, std::process::id().to_string()),
            other => panic!("a second lock was not refused: {other:?}"),
        }
        drop(first);
        assert!(OwnerLock::take(&path).is_ok());
        assert!(matches!(OwnerLock::take(&dir.path().join("no/such/dir/owner.lock")), Err(LockError::Io(_))));
    }

    #[test]
    fn replaces_the_file_and_leaves_no_temporary_behind() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("graph.json");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new content").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new content");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, [std::ffi::OsString::from("graph.json")]);
    }

    #[test]
    fn a_failed_write_leaves_the_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.json");
        write_atomic(&path, b"kept").unwrap();
        // Renaming a file over a non-empty folder fails: the old content stays, no temporary is left.
        let blocked = dir.path().join("blocked");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("inside"), b"x").unwrap();
        assert!(write_atomic(&blocked, b"new").is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"kept");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        // A missing folder is an error, not a panic.
        assert!(write_atomic(&dir.path().join("missing/x.json"), b"x").is_err());
    }

    #[test]
    fn concurrent_writes_use_distinct_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("entry.json");
        std::thread::scope(|s| {
            for i in 0..8 {
                let path = &path;
                s.spawn(move || write_atomic(path, format!("writer {i}").as_bytes()).unwrap());
            }
        });
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("writer "), "{text}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
