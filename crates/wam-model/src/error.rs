//! Errors of model construction. The algorithms themselves never fail: they take
//! slices of the documented length (a wrong length is a programming error and
//! panics with the expected length).

use std::path::PathBuf;

/// What can go wrong while building a [`crate::Model`].
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// urdf-rs rejected the XML.
    #[error("invalid URDF{}: {message}", path.as_ref().map(|p| format!(" {}", p.display())).unwrap_or_default())]
    Parse {
        /// The file, if the URDF came from one.
        path: Option<PathBuf>,
        /// urdf-rs's message.
        message: String,
    },
    /// A link named as base or tip is not in the URDF.
    #[error("link {link:?} ({role}) is not in the URDF; links are: {available}")]
    MissingLink {
        /// The link's name.
        link: String,
        /// "base link" or "tip link".
        role: &'static str,
        /// The links the URDF has, comma-separated.
        available: String,
    },
    /// The base link is not an ancestor of the tip link.
    #[error("link {tip:?} is not a descendant of base link {base:?}")]
    NotAChain {
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// A link has two parent joints (the URDF is not a tree).
    #[error("link {link:?} is the child of two joints ({first:?} and {second:?})")]
    TwoParents {
        /// The link.
        link: String,
        /// One parent joint.
        first: String,
        /// The other.
        second: String,
    },
    /// A joint type other than revolute, continuous, prismatic or fixed.
    #[error("joint {joint:?} has unsupported type {kind}; supported: revolute, continuous, prismatic, fixed")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A revolute or prismatic joint without a usable `<limit>`.
    #[error("joint {joint:?} ({kind}) has no <limit> (lower = upper = 0, velocity = 0); the URDF spec requires one")]
    MissingLimit {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A joint limit that is not a number or has lower > upper.
    #[error("joint {joint:?}: invalid limit {field} = {value}")]
    InvalidLimit {
        /// The joint.
        joint: String,
        /// Which limit.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A joint axis of zero length or with non-finite entries.
    #[error("joint {joint:?}: axis {axis:?} is not a non-zero finite vector")]
    InvalidAxis {
        /// The joint.
        joint: String,
        /// The axis as given.
        axis: [f64; 3],
    },
    /// A non-finite number in an origin.
    #[error("joint {joint:?}: origin has a non-finite entry (xyz {xyz:?}, rpy {rpy:?})")]
    InvalidOrigin {
        /// The joint.
        joint: String,
        /// Translation.
        xyz: [f64; 3],
        /// Roll, pitch, yaw.
        rpy: [f64; 3],
    },
    /// A link's mass is negative or not finite, or zero with non-zero inertia.
    #[error("link {link:?}: mass {mass} is not physical (must be > 0, or 0 with zero inertia for a massless link)")]
    InvalidMass {
        /// The link.
        link: String,
        /// The mass.
        mass: f64,
    },
    /// A link's rotational inertia is not symmetric positive definite or violates
    /// the triangle inequality of principal moments.
    #[error("link {link:?}: inertia tensor {inertia:?} is not physical ({reason})")]
    InvalidInertia {
        /// The link.
        link: String,
        /// [ixx, ixy, ixz, iyy, iyz, izz].
        inertia: [f64; 6],
        /// What is wrong.
        reason: &'static str,
    },
    /// A moving body (with everything rigidly attached) has no inertia about its
    /// joint, so the mass matrix is singular.
    #[error("the mass matrix is singular at q = 0 (joint {joint:?} moves no inertia); give its child link an <inertial>")]
    SingularMassMatrix {
        /// The first joint whose pivot is not positive.
        joint: String,
    },
    /// The chain between base and tip has no moving joint.
    #[error("the chain from {base:?} to {tip:?} has no moving joint")]
    NoJoints {
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// Two links or two joints share a name: which one a name means is
    /// ambiguous.
    #[error("the URDF has two {kind}s named {name:?}; names must be unique")]
    DuplicateName {
        /// "link" or "joint".
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// A joint on the chain is a `<mimic>` of another: its angle is not free,
    /// and the model has no coupled joints.
    #[error("joint {joint:?} on the chain mimics joint {mimicked:?}; <mimic> joints are not supported (choose a tip before it, or make it fixed)")]
    MimicJoint {
        /// The mimic joint.
        joint: String,
        /// The joint it follows.
        mimicked: String,
    },
    /// The URDF is larger than this library builds models for.
    #[error("the URDF has {got} {what}, more than the {max} this library supports")]
    TooLarge {
        /// What was counted ("joints", "moving joints on the chain", "levels of XML nesting").
        what: &'static str,
        /// How many.
        got: usize,
        /// The most supported.
        max: usize,
    },
    /// A vector given to a builder method has the wrong length or bad values.
    #[error("{what}: expected {expected} finite non-negative values, got {got:?}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// What was given.
        got: Vec<f64>,
    },
}
