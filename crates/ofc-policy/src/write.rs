//! Writing a file so that nothing a user gave is lost or overwritten without
//! asking (README, "Outputs"): the policy file's writer, and every command's
//! and the Python package's.
//!
//! - Without `force` an existing path is refused; with it only a regular file
//!   is replaced (a symbolic link, a directory, a FIFO, a socket or a device
//!   is an error).
//! - The file is written through a temporary file in the same directory and
//!   a rename, so a failed write leaves no partial file; without `force` it is
//!   created exclusively (a hard link of the finished temporary file), so of
//!   two writers to one new path one succeeds and the other is refused.

use std::path::{Path, PathBuf};

/// A file that could not be written, or that would have replaced one.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// The path exists and `force` was not given.
    #[error("{path} exists; pass --force to overwrite it")]
    Exists {
        /// The file.
        path: String,
    },
    /// The path is not a regular file, or a directory on the way is a file.
    #[error("{path}: {message}")]
    Refused {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// The file system said no.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
}

fn io(path: &Path, e: impl std::fmt::Display) -> WriteError {
    WriteError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Whether `path` is a regular file (`Some`), absent (`None`), or something a
/// write must not replace (an error).
fn existing(path: &Path) -> Result<Option<()>, WriteError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(path, e)),
    };
    let t = meta.file_type();
    let what = if t.is_file() {
        return Ok(Some(()));
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a directory"
    } else {
        "not a regular file (a FIFO, socket or device)"
    };
    Err(WriteError::Refused {
        path: path.display().to_string(),
        message: format!(
            "is {what}; refusing to write over it (choose another output path; \
             `ofc solve -o -` writes the policy to standard output)"
        ),
    })
}

/// Refuses `path` if it exists (unless `force`), is anything but a regular
/// file, or has a file where a directory of it should be: the check before
/// any work.
pub fn check_writable(path: &Path, force: bool) -> Result<(), WriteError> {
    if existing(path)?.is_some() && !force {
        return Err(WriteError::Exists {
            path: path.display().to_string(),
        });
    }
    if let Some(dir) = path.parent() {
        let mut d = PathBuf::new();
        for c in dir.components() {
            d.push(c);
            if let Ok(m) = std::fs::metadata(&d) {
                if !m.is_dir() {
                    return Err(WriteError::Refused {
                        path: path.display().to_string(),
                        message: format!("{} is not a directory", d.display()),
                    });
                }
            }
        }
    }
    Ok(())
}

/// Writes `contents` to `path` (module docs): refused as
/// [`check_writable`] refuses (checked again here, in case something
/// appeared meanwhile), through a temporary file, exclusively without
/// `force`.
pub fn write_new(path: &Path, contents: &[u8], force: bool) -> Result<(), WriteError> {
    check_writable(path, force)?;
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        }
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    // Unique per process and per call: two writers never share a temporary.
    static SERIAL: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let serial = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_file_name(format!(".{name}.tmp-{}-{serial}", std::process::id()));
    let f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| io(&tmp, e))?;
    let _cleanup = RemoveOnDrop::new(&tmp);
    {
        use std::io::Write;
        let mut f = f;
        f.write_all(contents)
            .and_then(|()| f.sync_all())
            .map_err(|e| io(&tmp, e))?;
    }
    if force {
        std::fs::rename(&tmp, path).map_err(|e| io(path, e))
    } else {
        match std::fs::hard_link(&tmp, path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(WriteError::Exists {
                path: path.display().to_string(),
            }),
            // A file system without hard links: a rename after the check.
            Err(_) => std::fs::rename(&tmp, path).map_err(|e| io(path, e)),
        }
    }
}

/// Removes a temporary file when dropped (after a successful rename there is
/// nothing left to remove), and while it lives, lists it for
/// [`remove_temporaries`] on an interrupt.
struct RemoveOnDrop<'a>(&'a Path);

/// The temporary files being written now.
static IN_FLIGHT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

impl<'a> RemoveOnDrop<'a> {
    fn new(path: &'a Path) -> Self {
        if let Ok(mut v) = IN_FLIGHT.lock() {
            v.push(path.to_path_buf());
        }
        Self(path)
    }
}

impl Drop for RemoveOnDrop<'_> {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(self.0);
        if let Ok(mut v) = IN_FLIGHT.lock() {
            v.retain(|p| p != self.0);
        }
    }
}

/// Removes every temporary file being written (an interrupt's handler calls
/// it before the process exits, so SIGINT or SIGTERM leaves no
/// `.NAME.tmp-PID-N` file behind).
pub fn remove_temporaries() {
    if let Ok(v) = IN_FLIGHT.lock() {
        for p in v.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tests that write through [`write_new`] take turns: the interrupt
    /// test's [`remove_temporaries`] removes every temporary in flight in the
    /// process, another test's too.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
        ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Of writers racing to one new path without `force`, exactly one
    /// succeeds; the others are refused and no temporary file is left.
    #[test]
    fn concurrent_writers_cannot_both_succeed() {
        let _turn = one_at_a_time();
        let dir = std::env::temp_dir().join(format!("ofc-race-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for round in 0..20 {
            let path = dir.join(format!("out-{round}.json"));
            let results: Vec<_> = std::thread::scope(|s| {
                let handles: Vec<_> = (0..4)
                    .map(|i| {
                        let path = &path;
                        s.spawn(move || write_new(path, format!("writer {i}").as_bytes(), false))
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            let ok: Vec<usize> = (0..4).filter(|&i| results[i].is_ok()).collect();
            assert_eq!(ok.len(), 1, "round {round}: {results:?}");
            for r in results.iter().filter(|r| r.is_err()) {
                assert!(matches!(r, Err(WriteError::Exists { .. })), "{r:?}");
            }
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(text, format!("writer {}", ok[0]));
        }
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .collect();
        assert!(left.is_empty(), "temporary files left: {left:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// What an interrupt's handler removes: the temporaries in flight, and
    /// nothing once they are done.
    #[test]
    fn an_interrupt_removes_the_temporaries_in_flight() {
        let _turn = one_at_a_time();
        let dir = std::env::temp_dir().join(format!("ofc-interrupt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tmp = dir.join(".x.json.tmp-1-1");
        std::fs::write(&tmp, "partial").unwrap();
        let guard = RemoveOnDrop::new(&tmp);
        remove_temporaries();
        assert!(!tmp.exists());
        drop(guard);
        assert!(IN_FLIGHT.lock().unwrap().iter().all(|p| p != &tmp));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_existing_file_is_kept_without_force_and_a_link_always() {
        let _turn = one_at_a_time();
        let dir = std::env::temp_dir().join(format!("ofc-keep-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("mine.json");
        std::fs::write(&f, "the user's").unwrap();
        assert!(matches!(
            write_new(&f, b"x", false),
            Err(WriteError::Exists { .. })
        ));
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "the user's");
        write_new(&f, b"replaced", true).unwrap();
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "replaced");
        #[cfg(unix)]
        {
            let link = dir.join("link.json");
            std::os::unix::fs::symlink(&f, &link).unwrap();
            let e = write_new(&link, b"x", true).unwrap_err();
            assert!(e.to_string().contains("symbolic link"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
