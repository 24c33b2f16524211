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
    Ok(ofc_policy::write::check_writable(path, force)?)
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

/// Writes `text` to `path` so that nothing is lost or overwritten without
/// asking ([`ofc_policy::write::write_new`]: through a temporary file,
/// exclusively without `force`).
pub fn write_new(path: &Path, text: &str, force: bool) -> Result<(), ExperimentError> {
    write_new_bytes(path, text.as_bytes(), force)
}

/// [`write_new`] for bytes (a library file).
pub fn write_new_bytes(path: &Path, contents: &[u8], force: bool) -> Result<(), ExperimentError> {
    Ok(ofc_policy::write::write_new(path, contents, force)?)
}

/// Removes every temporary file being written
/// ([`ofc_policy::write::remove_temporaries`]).
pub fn remove_temporaries() {
    ofc_policy::write::remove_temporaries();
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
