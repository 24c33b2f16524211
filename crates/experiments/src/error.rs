//! Errors of the experiments and the `ofc` command: each names the file, the key
//! and the value.

use std::path::Path;

/// The exit status of a command that ends with this error (the `ofc`
/// command's convention, README "Exit status").
pub const EXIT_ERROR: u8 = 1;
/// The exit status when a plan is unfit to run and was not written.
pub const EXIT_UNFIT: u8 = 3;
/// The exit status when standard output was closed (SIGPIPE's 128 + 13).
pub const EXIT_BROKEN_PIPE: u8 = 141;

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
    /// An initialisation library's file, or a task it does not fit.
    #[error(transparent)]
    Library(#[from] ofc_costs::LibraryError),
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
    /// A bad policy file.
    #[error(transparent)]
    Policy(#[from] ofc_policy::PolicyError),
    /// A plan unfit to run (not converged, far from its target…), not written
    /// without the flag that accepts the risk.
    #[error("{message}")]
    Unfit {
        /// What is wrong and which flag keeps the plan anyway.
        message: String,
    },
    /// Standard output was closed (piped into `head`): the command ends
    /// quietly.
    #[error("standard output closed")]
    BrokenPipe,
}

impl From<ofc_policy::write::WriteError> for ExperimentError {
    fn from(e: ofc_policy::write::WriteError) -> Self {
        use ofc_policy::write::WriteError as W;
        match e {
            W::Exists { path } => Self::Exists { path },
            W::Refused { path, message } => Self::Invalid {
                what: path,
                message,
            },
            W::Io { path, message } => Self::Io { path, message },
            other => Self::Io {
                path: String::new(),
                message: other.to_string(),
            },
        }
    }
}

impl ExperimentError {
    pub(crate) fn io(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }

    /// The exit status this error ends a command with.
    pub fn exit_status(&self) -> u8 {
        match self {
            Self::Unfit { .. } => EXIT_UNFIT,
            Self::BrokenPipe => EXIT_BROKEN_PIPE,
            _ => EXIT_ERROR,
        }
    }
}
