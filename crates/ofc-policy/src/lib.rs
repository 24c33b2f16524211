//! # ofc-policy
//!
//! The policy file of optimal feedback control, `ofc-policy/2`: the
//! time-varying affine feedback law of Mitrovic et al. (ICRA 2010, eq. 7–8),
//!
//! `u_k = clamp(ū_k + L_k (x − x̄_k), u_min, u_max)`,
//!
//! with what is needed to run it and to check it against the robot: the
//! control period, the joints, the planning model (its URDF text, friction,
//! rotor inertia and integrator), the start and the target. A robot-side
//! controller depends on this crate alone (and on `ilqg` for the law); the
//! format is documented in the project's docs/policy-format.md. Files of the
//! first format, `ofc-policy/1`, still read (without the planning model).
//!
//! ```
//! use ofc_policy::PolicyFile;
//! // A one-joint, two-knot policy (normally written by `ofc solve`).
//! let json = r#"{
//!   "format": "ofc-policy/1", "dt": 0.01, "joint_names": ["j1"],
//!   "urdf": "arm.urdf", "tip_link": "tool", "friction": true,
//!   "integrator": "implicit-euler", "substeps": 1,
//!   "target_position": [0.5, 0.0, 0.2], "target_rotation": null,
//!   "x_nominal": [[0.0, 0.0], [0.1, 1.0], [0.2, 0.0]],
//!   "u_nominal": [[1.0], [-1.0]],
//!   "feedback_gains": [[[-10.0, -2.0]], [[-20.0, -3.0]]],
//!   "u_min": [-5.0], "u_max": [5.0]
//! }"#;
//! let file = PolicyFile::from_json_str(json, "example.json")?;
//! let policy = file.policy();
//! let mut u = [0.0];
//! policy.control(0, &[0.01, 0.0], &mut u); // 1 − 10 · 0.01 = 0.9
//! assert!((u[0] - 0.9).abs() < 1e-12);
//! # Ok::<(), ofc_policy::PolicyError>(())
//! ```

use std::io::Read;
use std::path::Path;

use ilqg::AffinePolicy;
use serde::{Deserialize, Serialize};

mod json;
pub mod write;

/// The format this crate writes.
pub const FORMAT: &str = "ofc-policy/2";
/// The first format, still read (it has no planning model).
pub const FORMAT_V1: &str = "ofc-policy/1";
/// The largest policy file read (bytes): K = 20 000 knots of a 7-joint arm
/// take about 50 MB of JSON.
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;

/// A policy file that cannot be read or is not a valid policy.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The file could not be read.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// Larger than [`MAX_FILE_BYTES`], or not a regular file.
    #[error("{path}: {message}")]
    NotReadable {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// Not JSON of this shape (an unknown or missing key, a wrong type).
    #[error("{path}: not an ofc policy file: {message}")]
    Json {
        /// The file.
        path: String,
        /// serde_json's message (with line and column), shortened.
        message: String,
    },
    /// A format tag this crate does not read.
    #[error("{path}: format {found:?}, expected {FORMAT:?} or {FORMAT_V1:?}")]
    Format {
        /// The file.
        path: String,
        /// The tag found.
        found: String,
    },
    /// A field out of range or inconsistent with the others.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// The key.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// The planning model a policy was computed with (`ofc-policy/2`), enough to
/// rebuild it: the URDF text and the model parameters a task sets on top.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanningModel {
    /// The URDF, verbatim.
    pub urdf_xml: String,
    /// The base link (`None`: the URDF's root).
    pub base_link: Option<String>,
    /// The arctan steepness s of the friction (s/rad).
    pub steepness: f64,
    /// Viscous friction B per joint (N m s/rad).
    pub viscous: Vec<f64>,
    /// Coulomb friction b_c per joint (N m).
    pub coulomb: Vec<f64>,
    /// Reflected rotor inertia per joint (kg m²).
    pub armature: Vec<f64>,
    /// Gravity in the base frame (m/s²).
    pub gravity: [f64; 3],
}

/// What a policy file says besides the law: the control period, the joints,
/// the planning model, the start's robot and the target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyMeta {
    /// [`FORMAT`] (or [`FORMAT_V1`] in files read).
    pub format: String,
    /// Control period (s).
    pub dt: f64,
    /// Joint names, in state order.
    pub joint_names: Vec<String>,
    /// The URDF path as the task gave it (informative; the model itself is
    /// in `planning_model`).
    pub urdf: String,
    /// The tool link.
    pub tip_link: String,
    /// Whether the planning model had the friction of eq. 10.
    pub friction: bool,
    /// The planning integrator.
    pub integrator: ilqg::Scheme,
    /// Integrator steps per knot of the planning model (1 when absent, as in
    /// files written before it existed).
    #[serde(default = "one")]
    pub substeps: usize,
    /// The task's target position (m).
    pub target_position: [f64; 3],
    /// The task's target rotation (rows), for pose targets.
    pub target_rotation: Option<[[f64; 3]; 3]>,
    /// The planning model (`ofc-policy/2`; absent in `/1` files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planning_model: Option<PlanningModel>,
}

/// An ILQG feedback policy with what is needed to run it on the robot: the
/// metadata, and the law itself, [`ilqg::AffinePolicy`], which the JSON holds
/// as the keys `x_nominal` (K+1 knots of 2n values, q then q̇; x̄₀ = (q0, 0)),
/// `u_nominal` (K knots of n), `feedback_gains` (K matrices of n rows × 2n),
/// `u_min` and `u_max` (null = none), read straight into the law's flat
/// buffers (no copy).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PolicyFile {
    /// Everything but the law.
    #[serde(flatten)]
    pub meta: PolicyMeta,
    /// The law u_k = clamp(ū_k + L_k (x − x̄_k)).
    #[serde(flatten)]
    pub policy: AffinePolicy,
}

fn one() -> usize {
    1
}

/// The most integrator sub-steps per knot a policy may record.
pub const MAX_SUBSTEPS: usize = 64;

/// The knot periods a policy may have (as a task's, `ofc_costs::DT_RANGE`):
/// the plant holds the hold phases at this period, so a tiny one would ask
/// for memory without bound.
pub const DT_RANGE: (f64, f64) = (1e-5, 1.0);

/// serde_json's message, at most this long (a misplaced file must not print
/// a megabyte of parser text).
const MAX_MESSAGE: usize = 300;

/// The keys of the law, as an error names them.
const LAW_FIELDS: &str = "x_nominal/u_nominal/feedback_gains/u_min/u_max";

fn shorten(message: String) -> String {
    if message.chars().count() <= MAX_MESSAGE {
        message
    } else {
        let mut s: String = message.chars().take(MAX_MESSAGE).collect();
        s.push_str(" …");
        s
    }
}

impl PolicyFile {
    /// Reads and validates a policy file (at most [`MAX_FILE_BYTES`], a
    /// regular file).
    pub fn read(path: &Path) -> Result<Self, PolicyError> {
        let name = path.display().to_string();
        let io = |e: std::io::Error| PolicyError::Io {
            path: name.clone(),
            message: e.to_string(),
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(PolicyError::NotReadable {
                path: name,
                message: "not a regular file".into(),
            });
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(PolicyError::NotReadable {
                path: name,
                message: format!(
                    "{} bytes, more than the {MAX_FILE_BYTES} a policy file may have",
                    meta.len()
                ),
            });
        }
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(MAX_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(io)?;
        Self::from_json_str(&text, &name)
    }

    /// Parses and validates policy JSON; `name` labels the errors.
    pub fn from_json_str(text: &str, name: &str) -> Result<Self, PolicyError> {
        let j: json::FileJson = serde_json::from_str(text).map_err(|e| PolicyError::Json {
            path: name.to_string(),
            message: shorten(e.to_string()),
        })?;
        let file = j.into_file().map_err(|e| PolicyError::Invalid {
            path: name.to_string(),
            field: LAW_FIELDS.into(),
            message: e.to_string(),
        })?;
        file.validate(name)?;
        Ok(file)
    }

    /// Checks every field: the format, the shapes against K, n and 2n, the
    /// numbers finite (limits may be null), the model's lengths.
    pub fn validate(&self, name: &str) -> Result<(), PolicyError> {
        let bad = |field: &str, message: String| {
            Err(PolicyError::Invalid {
                path: name.to_string(),
                field: field.to_string(),
                message,
            })
        };
        if self.meta.format != FORMAT && self.meta.format != FORMAT_V1 {
            return Err(PolicyError::Format {
                path: name.to_string(),
                found: self.meta.format.clone(),
            });
        }
        if !(self.meta.dt.is_finite() && (DT_RANGE.0..=DT_RANGE.1).contains(&self.meta.dt)) {
            return bad(
                "dt",
                format!(
                    "{} s is not a knot period between {:e} s and {} s",
                    self.meta.dt, DT_RANGE.0, DT_RANGE.1
                ),
            );
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.meta.substeps) {
            return bad(
                "substeps",
                format!("{} is not between 1 and {MAX_SUBSTEPS}", self.meta.substeps),
            );
        }
        if let Some(v) = self.meta.target_position.iter().find(|v| !v.is_finite()) {
            return bad("target_position", format!("contains {v}"));
        }
        if let Some(r) = &self.meta.target_rotation {
            if r.iter().flatten().any(|v| !v.is_finite()) {
                return bad("target_rotation", "contains a non-finite entry".into());
            }
        }
        let n = self.meta.joint_names.len();
        if n == 0 {
            return bad("joint_names", "no joints".into());
        }
        let policy = &self.policy;
        if let Err(e) = policy.validate() {
            return bad(LAW_FIELDS, e.to_string());
        }
        if policy.nu() != n || policy.nx() != 2 * n {
            return bad(
                "joint_names",
                format!(
                    "{n} joint names but states of {} and controls of {} values",
                    policy.nx(),
                    policy.nu()
                ),
            );
        }
        if let Some(m) = &self.meta.planning_model {
            if self.meta.format == FORMAT_V1 {
                return bad("planning_model", format!("is not part of {FORMAT_V1}"));
            }
            for (field, v) in [
                ("planning_model.viscous", &m.viscous),
                ("planning_model.coulomb", &m.coulomb),
                ("planning_model.armature", &m.armature),
            ] {
                if v.len() != n || v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return bad(field, format!("must be {n} finite values >= 0"));
                }
            }
            if !(m.steepness.is_finite() && m.steepness > 0.0) {
                return bad(
                    "planning_model.steepness",
                    format!("{} is not finite and > 0", m.steepness),
                );
            }
            if m.gravity.iter().any(|v| !v.is_finite()) {
                return bad(
                    "planning_model.gravity",
                    "contains a non-finite entry".into(),
                );
            }
        } else if self.meta.format == FORMAT {
            return bad("planning_model", format!("missing (required in {FORMAT})"));
        }
        Ok(())
    }

    /// The feedback law it holds.
    pub fn policy(&self) -> &AffinePolicy {
        &self.policy
    }

    /// The feedback law, taken out of the file (no copy).
    pub fn into_policy(self) -> AffinePolicy {
        self.policy
    }

    /// The start posture q0 = the position part of x̄₀.
    pub fn q0(&self) -> &[f64] {
        &self.policy.x(0)[..self.meta.joint_names.len()]
    }

    /// Number of control steps K.
    pub fn horizon(&self) -> usize {
        self.policy.horizon()
    }

    /// Writes the file as JSON to `path`; an existing file is kept unless
    /// `force` ([`write::write_new`]: through a temporary file, nothing left
    /// half-written).
    pub fn write(&self, path: &Path, force: bool) -> Result<(), write::WriteError> {
        write::write_new(path, self.to_json().as_bytes(), force)
    }

    /// As JSON text (numbers round-trip exactly).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}
