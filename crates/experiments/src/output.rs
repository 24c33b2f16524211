//! Every file a command writes, known and checked before any work: nothing a
//! user gave is lost or overwritten without asking.
//!
//! Rules (README, "Outputs"):
//! - without `--force` an existing path is refused;
//! - with `--force` only a regular file is replaced: a symbolic link, a
//!   directory, a FIFO, a socket or a device is an error (write elsewhere, or
//!   `-o -` for standard output where a command offers it);
//! - two outputs of one command may not be the same file;
//! - files are written through a temporary file in the same directory and a
//!   rename, so a failed write leaves no partial file.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use crate::error::ExperimentError;

/// The outputs of one command.
#[derive(Debug, Default)]
pub struct Outputs {
    /// (as given, identity for duplicate detection, role)
    planned: Vec<(PathBuf, PathBuf, String)>,
}

/// A path with `.` and `..` resolved against the current directory and, where
/// its directory exists, that directory's symbolic links: two spellings of one
/// file compare equal.
fn identity(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut clean = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::ParentDir => {
                clean.pop();
            }
            Component::CurDir => {}
            other => clean.push(other),
        }
    }
    match (clean.parent(), clean.file_name()) {
        (Some(dir), Some(name)) => dir
            .canonicalize()
            .map(|d| d.join(name))
            .unwrap_or(clean.clone()),
        _ => clean,
    }
}

/// What kind of thing sits at `path`, if anything: `Ok(None)` for nothing,
/// `Ok(Some(()))` for a regular file, an error naming what else it is.
fn existing(path: &Path) -> Result<Option<()>, ExperimentError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(ExperimentError::io(path, e)),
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
    Err(ExperimentError::Invalid {
        what: path.display().to_string(),
        message: format!(
            "is {what}; refusing to write over it (choose another output path; \
             `ofc solve -o -` writes the policy to standard output)"
        ),
    })
}

impl Outputs {
    /// No outputs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `path` as the output `role` ("policy", "plot", …). Errors at once
    /// if another output of this command is the same file.
    pub fn add(&mut self, path: &Path, role: &str) -> Result<(), ExperimentError> {
        let id = identity(path);
        if let Some((other, _, other_role)) = self.planned.iter().find(|(_, i, _)| *i == id) {
            return Err(ExperimentError::Invalid {
                what: path.display().to_string(),
                message: format!(
                    "is both the {other_role} ({}) and the {role}: give them different paths",
                    other.display()
                ),
            });
        }
        self.planned
            .push((path.to_path_buf(), id, role.to_string()));
        Ok(())
    }

    /// The planned paths.
    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.planned.iter().map(|(p, _, _)| p.as_path())
    }

    /// Checks every planned path: refused if it exists and `force` is false,
    /// or if it is anything but a regular file. Call before any work.
    pub fn check(&self, force: bool) -> Result<(), ExperimentError> {
        for (path, _, _) in &self.planned {
            check_one(path, force)?;
        }
        Ok(())
    }
}

fn check_one(path: &Path, force: bool) -> Result<(), ExperimentError> {
    if existing(path)?.is_some() && !force {
        return Err(ExperimentError::Exists {
            path: path.display().to_string(),
        });
    }
    // No component of the directory may be a file.
    if let Some(dir) = path.parent() {
        let mut d = PathBuf::new();
        for c in dir.components() {
            d.push(c);
            if let Ok(m) = std::fs::metadata(&d) {
                if !m.is_dir() {
                    return Err(ExperimentError::Invalid {
                        what: path.display().to_string(),
                        message: format!("{} is not a directory", d.display()),
                    });
                }
            }
        }
    }
    Ok(())
}

/// Fails on the first of `paths` that exists (unless `force`) or is not a
/// regular file: the check of [`Outputs::check`] for a few paths at once.
pub fn refuse_existing<'a>(
    paths: impl IntoIterator<Item = &'a Path>,
    force: bool,
) -> Result<(), ExperimentError> {
    for p in paths {
        check_one(p, force)?;
    }
    Ok(())
}

/// Writes `contents` to `path` through a temporary file, so that no partial file
/// is left behind; refuses what [`Outputs::check`] refuses (checked again
/// here, in case something appeared meanwhile). Without `force` the file is
/// created exclusively (a hard link of the finished temporary file, which
/// fails if the path exists): of two writers to one new path, one succeeds
/// and the other is refused, never silently replaced. With `force` it
/// replaces the file by a rename.
pub fn write_new(path: &Path, text: &str, force: bool) -> Result<(), ExperimentError> {
    write_new_bytes(path, text.as_bytes(), force)
}

/// [`write_new`] for bytes (a library file).
pub fn write_new_bytes(path: &Path, contents: &[u8], force: bool) -> Result<(), ExperimentError> {
    check_one(path, force)?;
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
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
        .map_err(|e| ExperimentError::io(&tmp, e))?;
    let _cleanup = RemoveOnDrop::new(&tmp);
    {
        use std::io::Write;
        let mut f = f;
        f.write_all(contents)
            .and_then(|()| f.sync_all())
            .map_err(|e| ExperimentError::io(&tmp, e))?;
    }
    if force {
        std::fs::rename(&tmp, path).map_err(|e| ExperimentError::io(path, e))
    } else {
        match std::fs::hard_link(&tmp, path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                Err(ExperimentError::Exists {
                    path: path.display().to_string(),
                })
            }
            // A file system without hard links: a rename after the check.
            Err(_) => std::fs::rename(&tmp, path).map_err(|e| ExperimentError::io(path, e)),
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

/// Installs the SIGINT / SIGTERM handler: remove the temporary files being
/// written, then exit with 130 (128 + SIGINT), as an interrupted shell
/// command does. Commands call it once at start; a second call is a no-op.
pub fn remove_temporaries_on_interrupt() {
    let _ = ctrlc::set_handler(|| {
        remove_temporaries();
        std::process::exit(130);
    });
}

/// Refuses a symbolic link at any component of `rel` below `root` (a report
/// folder's sub-folders and files): a link there would send output, or a
/// stale file's removal, outside the folder.
pub fn refuse_links_below(root: &Path, rel: &str) -> Result<(), ExperimentError> {
    let mut p = root.to_path_buf();
    for c in Path::new(rel).components() {
        p.push(c);
        if std::fs::symlink_metadata(&p).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(ExperimentError::Invalid {
                what: p.display().to_string(),
                message: format!(
                    "is a symbolic link inside the report folder {}; refusing to write \
                     through it (remove the link, or write the report elsewhere)",
                    root.display()
                ),
            });
        }
    }
    Ok(())
}

/// A name safe as one path component: letters, digits, `-`, `_` and `.`
/// (not first), 1–100 characters. Experiment names must be.
pub fn is_file_name_safe(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 100
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// A row label as a file-name component: lowercase, every run of other
/// characters one `-` ("t_center, explicit Euler" → "t_center-explicit-euler").
pub fn slug(label: &str) -> String {
    let mut s = String::new();
    for c in label.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('-') && !s.is_empty() {
            s.push('-');
        }
    }
    while s.ends_with('-') {
        s.pop();
    }
    if s.is_empty() {
        s.push_str("row");
    }
    s
}

/// The files a report folder's previous run wrote (its manifest), relative to
/// the folder; empty if there was none. A manifest is trusted with nothing:
/// every entry must be a relative path of plain components (no `..`, no root,
/// no hidden component) that a report could have written, else the folder is
/// refused, since its stale entries are deleted.
pub fn read_manifest(dir: &Path) -> Result<Vec<String>, ExperimentError> {
    let path = dir.join(MANIFEST);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(ExperimentError::io(&path, e)),
    };
    let bad = |message: String| ExperimentError::Invalid {
        what: path.display().to_string(),
        message: format!(
            "{message}; this folder's manifest was not written by `ofc report` \
             (delete {MANIFEST} to start the folder afresh, or choose another folder)"
        ),
    };
    let files = serde_json::from_str::<BTreeMap<String, Vec<String>>>(&text)
        .map_err(|e| bad(format!("is not a manifest ({e})")))?
        .remove("files")
        .ok_or_else(|| bad("has no \"files\" list".into()))?;
    for f in &files {
        let plain = !f.is_empty() && f.len() <= 300 && Path::new(f).components().all(|c| {
            matches!(c, Component::Normal(n) if n.to_str().is_some_and(|n| {
                n.len() <= 255
                    && !n.starts_with('.')
                    && n.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
            }))
        });
        if !plain {
            return Err(bad(format!(
                "lists {f:?}, which is not a file inside the folder"
            )));
        }
    }
    Ok(files)
}

/// The manifest of a report folder: the files its last run wrote, so that the
/// next run removes those it does not write again (a report folder belongs to
/// the command that writes it; files it did not write are never touched).
pub const MANIFEST: &str = ".ofc-report.json";

/// The manifest text for `files` (relative to the folder).
pub fn manifest_text(files: &[String]) -> String {
    let mut m = BTreeMap::new();
    m.insert("files", files);
    serde_json::to_string_pretty(&m).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_and_names() {
        assert_eq!(slug("t_center, explicit Euler"), "t_center-explicit-euler");
        assert_eq!(slug("../../etc"), "etc");
        assert_eq!(slug("  "), "row");
        assert!(is_file_name_safe("table3"));
        for bad in ["", "../x", "a/b", ".hidden", "a b", "x\0"] {
            assert!(!is_file_name_safe(bad), "{bad:?}");
        }
    }

    /// Of writers racing to one new path without --force, exactly one
    /// succeeds; the others are refused and no temporary file is left.
    #[test]
    fn concurrent_writers_cannot_both_succeed() {
        let dir = std::env::temp_dir().join(format!("ofc-race-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for round in 0..20 {
            let path = dir.join(format!("out-{round}.json"));
            let results: Vec<_> = std::thread::scope(|s| {
                let handles: Vec<_> = (0..4)
                    .map(|i| {
                        let path = &path;
                        s.spawn(move || write_new(path, &format!("writer {i}"), false))
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap()).collect()
            });
            let ok: Vec<usize> = (0..4).filter(|&i| results[i].is_ok()).collect();
            assert_eq!(ok.len(), 1, "round {round}: {results:?}");
            for r in results.iter().filter(|r| r.is_err()) {
                assert!(matches!(r, Err(ExperimentError::Exists { .. })), "{r:?}");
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
    fn a_forged_manifest_is_refused() {
        let dir = std::env::temp_dir().join(format!("ofc-manifest-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for bad in [
            r#"{"files": ["../victim.txt"]}"#,
            r#"{"files": ["/etc/passwd"]}"#,
            r#"{"files": ["policies/../../x"]}"#,
            r#"{"files": [".ssh/id"]}"#,
            r#"{"files": [""]}"#,
            r#"{"other": []}"#,
            "not json",
        ] {
            std::fs::write(dir.join(MANIFEST), bad).unwrap();
            let e = read_manifest(&dir).unwrap_err().to_string();
            assert!(e.contains("manifest"), "{bad}: {e}");
        }
        std::fs::write(
            dir.join(MANIFEST),
            manifest_text(&["a.csv".into(), "policies/a-b.json".into()]),
        )
        .unwrap();
        assert_eq!(read_manifest(&dir).unwrap(), ["a.csv", "policies/a-b.json"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn two_spellings_of_one_file_are_the_same_output() {
        let mut o = Outputs::new();
        o.add(Path::new("out/x.json"), "policy").unwrap();
        let e = o.add(Path::new("out/./y/../x.json"), "plot").unwrap_err();
        assert!(e.to_string().contains("both the policy"), "{e}");
    }
}
