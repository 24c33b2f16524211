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

/// Writes `text` to `path` through a temporary file and a rename, so that no
/// partial file is left behind; refuses what [`Outputs::check`] refuses (checked
/// again here, in case something appeared meanwhile).
pub fn write_new(path: &Path, text: &str, force: bool) -> Result<(), ExperimentError> {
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
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ExperimentError::io(&tmp, e)
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ExperimentError::io(path, e)
    })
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
/// the folder; empty if there was none.
pub fn read_manifest(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join(MANIFEST))
        .ok()
        .and_then(|t| serde_json::from_str::<BTreeMap<String, Vec<String>>>(&t).ok())
        .and_then(|mut m| m.remove("files"))
        .unwrap_or_default()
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

    #[test]
    fn two_spellings_of_one_file_are_the_same_output() {
        let mut o = Outputs::new();
        o.add(Path::new("out/x.json"), "policy").unwrap();
        let e = o.add(Path::new("out/./y/../x.json"), "plot").unwrap_err();
        assert!(e.to_string().contains("both the policy"), "{e}");
    }
}
