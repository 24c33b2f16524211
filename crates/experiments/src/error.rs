//! Errors of the experiments and the `ofc` command: each names the file, the key
//! and the value.

use std::path::Path;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// A bad task file.
    #[error(transparent)]
    Task(#[from] ofc_costs::TaskError),
    /// A bad plant file.
    #[error(transparent)]
    Plant(#[from] plant_sim::PlantError),
    /// A bad experiment or policy file.
    #[error("{what}: {message}")]
    Invalid {
        /// File and key.
        what: String,
        /// Why.
        message: String,
    },
    /// An output file exists and `--force` was not given.
    #[error("{path} exists; pass --force to overwrite it")]
    Exists {
        /// The file.
        path: String,
    },
}

impl ExperimentError {
    pub(crate) fn io(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

/// Fails on the first of `paths` that exists, unless `force`: called before any
/// work, so that a long run does not end in a refused write.
pub fn refuse_existing<'a>(
    paths: impl IntoIterator<Item = &'a Path>,
    force: bool,
) -> Result<(), ExperimentError> {
    match paths.into_iter().find(|p| p.exists()) {
        Some(p) if !force => Err(ExperimentError::Exists {
            path: p.display().to_string(),
        }),
        _ => Ok(()),
    }
}

/// Writes `text` to `path` through a temporary file and a rename, so that no
/// partial file is left behind; refuses to overwrite unless `force`.
pub fn write_new(path: &Path, text: &str, force: bool) -> Result<(), ExperimentError> {
    refuse_existing([path], force)?;
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
        }
    }
    let tmp = path.with_extension(format!(
        "{}.tmp-{}",
        path.extension().and_then(|e| e.to_str()).unwrap_or(""),
        std::process::id()
    ));
    std::fs::write(&tmp, text).map_err(|e| ExperimentError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ExperimentError::io(path, e)
    })
}
