//! The immutable description of a serial chain: joints, bodies, limits, friction.

use std::path::Path;

use crate::error::ModelError;
use crate::spatial::{
    add3, axis_angle, mat3_mul, mat3_vec, rpy_to_matrix, transpose3, Mat3, SpatialInertia, Vec3,
    IDENTITY3,
};

/// A rigid transform: a point `x` in the child frame is `rot · x + pos` in the parent frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Rotation of the child frame in the parent frame.
    pub rot: Mat3,
    /// Origin of the child frame in the parent frame (m).
    pub pos: Vec3,
}

impl Placement {
    /// The identity transform.
    pub const IDENTITY: Placement = Placement {
        rot: IDENTITY3,
        pos: [0.0; 3],
    };

    /// From a URDF `<origin xyz rpy>`.
    pub fn from_xyz_rpy(xyz: Vec3, rpy: Vec3) -> Self {
        Self {
            rot: rpy_to_matrix(rpy),
            pos: xyz,
        }
    }

    /// `self ∘ other`: first `other`, then `self` (i.e. `other` is expressed in `self`'s child frame).
    pub fn compose(&self, other: &Placement) -> Placement {
        Placement {
            rot: mat3_mul(&self.rot, &other.rot),
            pos: add3(mat3_vec(&self.rot, other.pos), self.pos),
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Placement {
        let rt = transpose3(&self.rot);
        let p = mat3_vec(&rt, self.pos);
        Placement {
            rot: rt,
            pos: [-p[0], -p[1], -p[2]],
        }
    }
}

/// The kind of a moving joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` or `continuous`); q in rad.
    Revolute,
    /// Translation along the axis (URDF `prismatic`); q in m.
    Prismatic,
}

/// One moving joint of the chain and the body it carries.
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Placement of the joint frame in the previous body's frame (for the first
    /// joint: in the base frame) at q = 0, fixed joints in between folded in.
    pub placement: Placement,
    /// Unit axis in the joint frame.
    pub axis: Vec3,
    /// Inertia of the moving body (the child link plus everything rigidly attached
    /// to it through fixed joints), in the body (= joint) frame.
    pub inertia: SpatialInertia,
}

/// The joint friction of the paper's eq. 10, per joint:
/// `b(q̇) = b_c · (2/π) · arctan(s · q̇) + B · q̇`.
#[derive(Clone, Debug, PartialEq)]
pub struct Friction {
    /// Viscous coefficients `B` (N m s/rad), from URDF `<dynamics damping>`.
    pub viscous: Vec<f64>,
    /// Kinetic Coulomb coefficients `b_c` (N m), from URDF `<dynamics friction>`.
    pub coulomb: Vec<f64>,
    /// The arctan steepness `s` (s/rad); the paper uses 20 for every joint.
    pub steepness: f64,
    /// Whether forward dynamics includes `b(q̇)`.
    pub enabled: bool,
}

/// The paper's arctan steepness `s` (Sec. III-B, Fig. 3).
pub const PAPER_STEEPNESS: f64 = 20.0;

/// Standard gravity used by the paper (m/s²).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// An immutable serial-chain model (Model/Data split: scratch space lives in
/// [`crate::Data`]). Joint `i` moves body `i`; body `i − 1` is its parent (body −1
/// is the fixed base). `Send + Sync`.
#[derive(Clone, Debug)]
pub struct Model {
    /// Name of the robot in the URDF.
    pub robot_name: String,
    /// Base link name.
    pub base_link: String,
    /// Tip link name (the tool frame).
    pub tip_link: String,
    /// The moving joints from base to tip.
    pub joints: Vec<Joint>,
    /// Placement of the tip (tool) frame in the last body's frame.
    pub tool: Placement,
    /// Lower position limits (rad or m); −∞ for continuous joints.
    pub q_min: Vec<f64>,
    /// Upper position limits; +∞ for continuous joints.
    pub q_max: Vec<f64>,
    /// Velocity limits (symmetric, rad/s); +∞ where the URDF gives none.
    pub qd_max: Vec<f64>,
    /// Effort limits (symmetric, N m); +∞ where the URDF gives none.
    pub tau_max: Vec<f64>,
    /// Joint friction (eq. 10).
    pub friction: Friction,
    /// Reflected rotor inertia added to the diagonal of M (kg m²); zero by default.
    pub armature: Vec<f64>,
    /// Gravity in the base frame (m/s²); default (0, 0, −9.81).
    pub gravity: Vec3,
    /// Moving joints of the URDF off the chain from base to tip (a gripper's
    /// fingers…), frozen at their zero position: their links are fixed mass on
    /// the chain body they hang from, as in a reduced model.
    pub frozen_joints: Vec<String>,
    /// The links from the base to the tip, in chain order, each with the body
    /// it is rigidly attached to and its placement in that body's frame (what
    /// a point on a named link, a collision sphere, is expressed through).
    pub chain_links: Vec<ChainLink>,
}

/// A link of the chain from the base to the tip.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainLink {
    /// The URDF link name.
    pub name: String,
    /// The body it moves with (`None`: fixed to the base).
    pub body: Option<usize>,
    /// Its frame in that body's frame (or in the base frame).
    pub placement: Placement,
}

impl Model {
    /// The chain link named `name`, if it is on the chain from base to tip.
    pub fn chain_link(&self, name: &str) -> Option<&ChainLink> {
        self.chain_links.iter().find(|l| l.name == name)
    }

    /// Number of joints (= degrees of freedom).
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Total mass of the moving bodies (kg).
    pub fn total_mass(&self) -> f64 {
        self.joints.iter().map(|j| j.inertia.mass).sum()
    }

    /// Loads the chain from `base` (or the URDF's root link if `None`) to `tip`.
    pub fn from_urdf_file(
        path: impl AsRef<Path>,
        base: Option<&str>,
        tip: &str,
    ) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let xml = crate::read_text_file(path, crate::MAX_URDF_BYTES).map_err(|source| {
            ModelError::Io {
                path: path.to_path_buf(),
                source,
            }
        })?;
        Self::from_urdf_str(&xml, base, tip).map_err(|e| match e {
            ModelError::Parse { message, .. } => ModelError::Parse {
                path: Some(path.to_path_buf()),
                message,
            },
            other => other,
        })
    }

    /// Like [`Model::from_urdf_file`], from the XML text.
    pub fn from_urdf_str(xml: &str, base: Option<&str>, tip: &str) -> Result<Self, ModelError> {
        crate::urdf::check_xml_depth(xml)?;
        let robot = urdf_rs::read_from_string(xml).map_err(|e| ModelError::Parse {
            path: None,
            message: e.to_string(),
        })?;
        crate::urdf::build(&robot, base, tip)
    }

    /// The same model with friction switched on or off.
    pub fn with_friction_enabled(mut self, enabled: bool) -> Self {
        self.friction.enabled = enabled;
        self
    }

    /// The same model with another arctan steepness `s` (must be > 0).
    pub fn with_steepness(mut self, steepness: f64) -> Result<Self, ModelError> {
        if !(steepness.is_finite() && steepness > 0.0) {
            return Err(ModelError::InvalidParameter {
                what: "friction steepness",
                expected: 1,
                got: vec![steepness],
            });
        }
        self.friction.steepness = steepness;
        Ok(self)
    }

    /// The same model with other friction coefficients (`viscous` B, `coulomb` b_c; n each).
    pub fn with_friction_coefficients(
        mut self,
        viscous: &[f64],
        coulomb: &[f64],
    ) -> Result<Self, ModelError> {
        check_vec("viscous friction B", viscous, self.nq())?;
        check_vec("Coulomb friction b_c", coulomb, self.nq())?;
        self.friction.viscous = viscous.to_vec();
        self.friction.coulomb = coulomb.to_vec();
        Ok(self)
    }

    /// The same model with reflected rotor inertia (armature) on each joint.
    pub fn with_armature(mut self, armature: &[f64]) -> Result<Self, ModelError> {
        check_vec("armature", armature, self.nq())?;
        self.armature = armature.to_vec();
        Ok(self)
    }

    /// The same model with the inertia of body `joint` scaled: mass and first and
    /// second moments multiplied by `factor` (a link-mass error of a plant model).
    pub fn with_body_scaled(mut self, joint: usize, factor: f64) -> Result<Self, ModelError> {
        if joint >= self.nq() || !(factor.is_finite() && factor > 0.0) {
            return Err(ModelError::InvalidParameter {
                what: "body scale (joint index, factor > 0)",
                expected: 2,
                got: vec![joint as f64, factor],
            });
        }
        let i = &mut self.joints[joint].inertia;
        i.mass *= factor;
        i.h = crate::spatial::scale3(factor, i.h);
        for r in 0..3 {
            for c in 0..3 {
                i.i_o[r][c] *= factor;
            }
        }
        Ok(self)
    }

    /// The same model with a point mass `mass` at `pos` (in the tool frame) fixed
    /// to the last body: a payload.
    pub fn with_payload(mut self, mass: f64, pos: Vec3) -> Result<Self, ModelError> {
        if !(mass.is_finite() && mass >= 0.0 && pos.iter().all(|v| v.is_finite())) {
            return Err(ModelError::InvalidParameter {
                what: "payload (mass, x, y, z)",
                expected: 4,
                got: vec![mass, pos[0], pos[1], pos[2]],
            });
        }
        let p = add3(mat3_vec(&self.tool.rot, pos), self.tool.pos);
        let point = SpatialInertia::from_com(mass, p, &[[0.0; 3]; 3]);
        let n = self.nq();
        self.joints[n - 1].inertia.add_assign(&point);
        Ok(self)
    }

    /// The same model with other gravity (base frame, m/s²).
    pub fn with_gravity(mut self, gravity: Vec3) -> Self {
        self.gravity = gravity;
        self
    }

    /// Position of a joint configuration relative to the limits: the largest
    /// violation `max_i max(q_i − q_max_i, q_min_i − q_i, 0)`.
    pub fn position_limit_violation(&self, q: &[f64]) -> f64 {
        q.iter()
            .zip(self.q_min.iter().zip(&self.q_max))
            .map(|(&q, (&lo, &hi))| (q - hi).max(lo - q).max(0.0))
            .fold(0.0, f64::max)
    }
}

fn check_vec(what: &'static str, v: &[f64], n: usize) -> Result<(), ModelError> {
    if v.len() != n || v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(ModelError::InvalidParameter {
            what,
            expected: n,
            got: v.to_vec(),
        });
    }
    Ok(())
}

/// The transform of body `i` relative to its parent at joint position `q`.
/// Axes along a coordinate axis (the common URDF case) take a cheaper path.
#[inline(always)]
pub(crate) fn joint_transform(joint: &Joint, q: f64) -> Placement {
    match joint.kind {
        JointKind::Revolute => {
            let r0 = &joint.placement.rot;
            let rot = match joint.axis {
                [0.0, 0.0, 1.0] => {
                    // R0 · Rz(q): columns x' = c x + s y, y' = −s x + c y, z' = z.
                    let (s, c) = q.sin_cos();
                    let mut r = *r0;
                    for row in r.iter_mut() {
                        let (x, y) = (row[0], row[1]);
                        row[0] = c * x + s * y;
                        row[1] = c * y - s * x;
                    }
                    r
                }
                _ => mat3_mul(r0, &axis_angle(joint.axis, q)),
            };
            Placement {
                rot,
                pos: joint.placement.pos,
            }
        }
        JointKind::Prismatic => Placement {
            rot: joint.placement.rot,
            pos: add3(
                joint.placement.pos,
                mat3_vec(&joint.placement.rot, crate::spatial::scale3(q, joint.axis)),
            ),
        },
    }
}
