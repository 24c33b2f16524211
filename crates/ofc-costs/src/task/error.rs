//! Everything that can be wrong with a task ([`TaskError`], each naming the
//! file, the key and the value), and reading a TOML configuration file within
//! the project's bounds.

use std::path::{Path, PathBuf};

use wam_model::ModelError;

use super::MAX_CONFIG_BYTES;

/// Reads a TOML configuration file with the project's bounds
/// ([`MAX_CONFIG_BYTES`], a regular file), refusing JSON (a policy file given
/// where a task goes), and parses it; errors name the file and are short.
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, TaskError> {
    let text =
        wam_model::read_text_file(path, MAX_CONFIG_BYTES).map_err(|source| TaskError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    parse_toml(&text, &path.display().to_string())
}

/// Parses TOML text (see [`read_toml`]); `name` labels the errors.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, name: &str) -> Result<T, TaskError> {
    if text.trim_start().starts_with('{') {
        return Err(TaskError::Toml {
            path: name.to_string(),
            message: "this is JSON (a policy file?), not a TOML configuration".into(),
        });
    }
    toml::from_str(text).map_err(|e| TaskError::Toml {
        path: name.to_string(),
        message: shorten_lines(&e.to_string()),
    })
}

/// Each line of a parser's message cut to 200 characters: its excerpt of a
/// long line must not print the whole line.
fn shorten_lines(message: &str) -> String {
    message
        .lines()
        .map(|l| {
            if l.chars().count() > 200 {
                let mut s: String = l.chars().take(200).collect();
                s.push_str(" …");
                s
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Everything that can be wrong with a task.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The task file could not be read.
    #[error("cannot read task file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown or missing key, or a value of the wrong type.
    #[error("{path}: {message}")]
    Toml {
        /// The file (or `<string>`).
        path: String,
        /// toml's message (names the key and line).
        message: String,
    },
    /// The robot could not be loaded.
    #[error("robot.urdf {path}: {source}")]
    Model {
        /// The URDF.
        path: PathBuf,
        /// Why.
        source: ModelError,
    },
    /// A value out of range or inconsistent with the robot.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// The config key, e.g. `limits.q_min`.
        key: String,
        /// The offending value.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// A policy file that was not solved for the task, or whose planning
    /// model cannot be rebuilt.
    #[error("{what}: {message}")]
    Policy {
        /// The policy (and the task) it is about.
        what: String,
        /// What differs, or why.
        message: String,
    },
    /// The target is farther from the first joint than the arm can reach.
    #[error("[target] position {target:?} is {distance:.3} m from the arm's first joint, beyond its reach of {reach:.3} m")]
    OutOfReach {
        /// The target position.
        target: [f64; 3],
        /// Its distance from the first joint.
        distance: f64,
        /// The arm's reach (sum of link lengths plus the tool offset).
        reach: f64,
    },
}

pub(super) fn invalid(
    key: &str,
    value: impl std::fmt::Debug,
    reason: impl Into<String>,
) -> TaskError {
    TaskError::Invalid {
        key: key.to_string(),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}
