//! The URDF parser: a serial chain from base to tip built from urdf-rs's
//! robot description (Pinocchio keeps its parsers apart from the model the
//! same way, `parsers/urdf/`), with every inertia, limit and friction value
//! checked, and the links of moving joints off the chain frozen as fixed mass.

use std::collections::HashMap;

use crate::error::ModelError;
use crate::model::{ChainLink, Friction, Joint, JointKind, Model, Placement};
use crate::spatial::SpatialInertia;
use crate::{PAPER_STEEPNESS, STANDARD_GRAVITY};

/// A joint's origin must be finite (on the chain and off it).
fn check_origin(j: &urdf_rs::Joint) -> Result<(), ModelError> {
    let o = &j.origin;
    if o.xyz.0.iter().chain(o.rpy.0.iter()).any(|v| !v.is_finite()) {
        return Err(ModelError::InvalidOrigin {
            joint: j.name.clone(),
            xyz: o.xyz.0,
            rpy: o.rpy.0,
        });
    }
    Ok(())
}

fn kind_name(t: &urdf_rs::JointType) -> String {
    format!("{t:?}").to_lowercase()
}

fn link_inertia(link: &urdf_rs::Link) -> Result<SpatialInertia, ModelError> {
    let m = link.inertial.mass.value;
    let i = &link.inertial.inertia;
    let six = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    let name = || link.name.clone();
    if !m.is_finite() || m < 0.0 {
        return Err(ModelError::InvalidMass {
            link: name(),
            mass: m,
        });
    }
    if six.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::InvalidInertia {
            link: name(),
            inertia: six,
            reason: "non-finite entry",
        });
    }
    if m == 0.0 {
        if six.iter().any(|v| *v != 0.0) {
            return Err(ModelError::InvalidMass {
                link: name(),
                mass: m,
            });
        }
        return Ok(SpatialInertia::default());
    }
    let ic = [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ];
    // Positive semi-definite: every principal minor non-negative (up to rounding).
    let tol = 1e-12 * (i.ixx.abs() + i.iyy.abs() + i.izz.abs());
    let minors2 = [
        ic[0][0] * ic[1][1] - ic[0][1] * ic[0][1],
        ic[0][0] * ic[2][2] - ic[0][2] * ic[0][2],
        ic[1][1] * ic[2][2] - ic[1][2] * ic[1][2],
    ];
    let det = crate::spatial::dot3(ic[0], crate::spatial::cross3(ic[1], ic[2]));
    if ic[0][0] < -tol
        || ic[1][1] < -tol
        || ic[2][2] < -tol
        || minors2.iter().any(|&d| d < -tol * tol)
        || det < -tol * tol * tol
    {
        return Err(ModelError::InvalidInertia {
            link: name(),
            inertia: six,
            reason: "not positive semi-definite",
        });
    }
    let (a, b, c) = (i.ixx, i.iyy, i.izz);
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Err(ModelError::InvalidInertia {
            link: name(),
            inertia: six,
            reason: "violates the triangle inequality Ixx + Iyy >= Izz (and permutations)",
        });
    }
    let o = &link.inertial.origin;
    let frame = Placement::from_xyz_rpy(o.xyz.0, o.rpy.0);
    let local = SpatialInertia::from_com(m, [0.0; 3], &ic);
    Ok(local.transformed(&frame.rot, frame.pos))
}

/// The most joints a URDF may have (the whole tree: the chain's and every
/// other). Real robots have tens; the limit bounds memory and time.
pub const MAX_URDF_JOINTS: usize = 4096;

/// The most moving joints on the chain: the dense n×n derivatives grow with n².
pub const MAX_CHAIN_JOINTS: usize = 64;

/// The deepest XML nesting accepted (a URDF needs 4–6 levels; Gazebo plugin
/// blocks a few more). Deeper input is refused before the XML parser, whose
/// recursion would overflow the stack.
pub const MAX_XML_DEPTH: usize = 100;

/// The deepest element nesting of `xml` exceeds [`MAX_XML_DEPTH`]: an error.
/// A scan of tags (comments, CDATA, processing instructions and quoted
/// attribute values skipped); malformed XML is left to the parser.
pub(crate) fn check_xml_depth(xml: &str) -> Result<(), ModelError> {
    let b = xml.as_bytes();
    let (mut i, mut depth, mut deepest) = (0usize, 0usize, 0usize);
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // An opening tag: to its '>', outside quoted attribute values.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'"' | b'\'') => quote = Some(b[j]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            let self_closing = j > i + 1 && j < b.len() && b[j - 1] == b'/';
            if !self_closing {
                depth += 1;
                deepest = deepest.max(depth);
                if deepest > MAX_XML_DEPTH {
                    return Err(ModelError::TooLarge {
                        what: "levels of XML nesting",
                        got: deepest,
                        max: MAX_XML_DEPTH,
                    });
                }
            }
            i = j + 1;
        }
    }
    Ok(())
}

pub(crate) fn build(
    robot: &urdf_rs::Robot,
    base: Option<&str>,
    tip: &str,
) -> Result<Model, ModelError> {
    check_names(robot)?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let (path, base_name) = chain_path(robot, &links, base, tip)?;

    // Children of every link (for merging fixed subtrees and detecting branches).
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let on_path: std::collections::HashSet<&str> = path.iter().map(|j| j.name.as_str()).collect();

    let mut joints: Vec<Joint> = Vec::new();
    let mut frozen: Vec<String> = Vec::new();
    let (mut q_min, mut q_max, mut qd_max, mut tau_max) = (vec![], vec![], vec![], vec![]);
    let (mut viscous, mut coulomb) = (vec![], vec![]);
    // Transform from the current body frame (or base) to the frame reached so far.
    let mut pending = Placement::IDENTITY;
    let mut chain_links: Vec<ChainLink> = Vec::new();
    for j in &path {
        // Where j's parent link sits: on the current body, at `pending`.
        chain_links.push(ChainLink {
            name: j.parent.link.clone(),
            body: joints.len().checked_sub(1),
            placement: pending,
        });
        let origin = Placement::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        // The parent link of j is either the base or a link already folded into
        // the current body through `pending`.
        let parent_link = j.parent.link.as_str();
        // Inertia of everything rigid at the parent link (off the chain): add it to
        // the current body, expressed through `pending`. The base's is irrelevant.
        if let Some(last) = joints.last_mut() {
            let sub = rigid_subtree(parent_link, &links, &children, &on_path, 0, &mut frozen)?;
            last.inertia
                .add_assign(&sub.transformed(&pending.rot, pending.pos));
        } else {
            // What hangs off the base does not move: its inertia is irrelevant
            // (but its numbers are checked, and its moving joints noted).
            rigid_subtree(parent_link, &links, &children, &on_path, 0, &mut frozen)?;
        }
        pending = pending.compose(&origin);
        use urdf_rs::JointType as T;
        let kind = match j.joint_type {
            T::Fixed => continue,
            T::Prismatic => JointKind::Prismatic,
            _ => JointKind::Revolute,
        };
        let MovingJoint {
            axis,
            lo,
            hi,
            vel,
            eff,
            damping,
            friction,
        } = moving_joint(j)?;
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            placement: pending,
            axis,
            inertia: SpatialInertia::default(),
        });
        pending = Placement::IDENTITY;
        q_min.push(lo);
        q_max.push(hi);
        qd_max.push(vel);
        tau_max.push(eff);
        viscous.push(damping);
        coulomb.push(friction);
    }
    if joints.is_empty() {
        return Err(ModelError::NoJoints {
            base: base_name,
            tip: tip.to_string(),
        });
    }
    // The tip link and its rigid subtree belong to the last body too.
    let sub = rigid_subtree(tip, &links, &children, &on_path, 0, &mut frozen)?;
    joints
        .last_mut()
        .expect("non-empty")
        .inertia
        .add_assign(&sub.transformed(&pending.rot, pending.pos));

    chain_links.push(ChainLink {
        name: tip.to_string(),
        body: Some(joints.len() - 1),
        placement: pending,
    });
    let n = joints.len();
    let model = Model {
        robot_name: robot.name.clone(),
        base_link: base_name,
        tip_link: tip.to_string(),
        joints,
        tool: pending,
        q_min,
        q_max,
        qd_max,
        tau_max,
        friction: Friction {
            viscous,
            coulomb,
            steepness: PAPER_STEEPNESS,
            enabled: true,
        },
        armature: vec![0.0; n],
        gravity: [0.0, 0.0, -STANDARD_GRAVITY],
        frozen_joints: frozen,
        chain_links,
    };
    // A singular mass matrix means some joint moves nothing.
    let mut data = crate::Data::new(&model);
    let mut m = vec![0.0; n * n];
    crate::mass_matrix(&model, &mut data, &vec![0.0; n], &mut m);
    if let Err(k) = crate::linalg::cholesky_in_place(&mut m, n) {
        return Err(ModelError::SingularMassMatrix {
            joint: model.joints[k].name.clone(),
        });
    }
    Ok(model)
}

/// The URDF's size, and its link and joint names unique.
fn check_names(robot: &urdf_rs::Robot) -> Result<(), ModelError> {
    if robot.joints.len() > MAX_URDF_JOINTS {
        return Err(ModelError::TooLarge {
            what: "joints",
            got: robot.joints.len(),
            max: MAX_URDF_JOINTS,
        });
    }
    let mut seen = std::collections::HashSet::new();
    for l in &robot.links {
        if !seen.insert(l.name.as_str()) {
            return Err(ModelError::DuplicateName {
                kind: "link",
                name: l.name.clone(),
            });
        }
    }
    seen.clear();
    for j in &robot.joints {
        if !seen.insert(j.name.as_str()) {
            return Err(ModelError::DuplicateName {
                kind: "joint",
                name: j.name.clone(),
            });
        }
    }
    Ok(())
}

/// The joints from `base` (or the root) to `tip`, base first, each of a
/// supported kind with a finite origin, and the base link's name.
fn chain_path<'r>(
    robot: &'r urdf_rs::Robot,
    links: &HashMap<&str, &urdf_rs::Link>,
    base: Option<&str>,
    tip: &'r str,
) -> Result<(Vec<&'r urdf_rs::Joint>, String), ModelError> {
    let available = || {
        robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        if let Some(prev) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(ModelError::TwoParents {
                link: j.child.link.clone(),
                first: prev.name.clone(),
                second: j.name.clone(),
            });
        }
    }
    if !links.contains_key(tip) {
        return Err(ModelError::MissingLink {
            link: tip.to_string(),
            role: "tip link",
            available: available(),
        });
    }
    if let Some(b) = base {
        if !links.contains_key(b) {
            return Err(ModelError::MissingLink {
                link: b.to_string(),
                role: "base link",
                available: available(),
            });
        }
    }
    // Walk from the tip up to the base (or the root).
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    let mut cur = tip;
    loop {
        if Some(cur) == base {
            break;
        }
        match parent_joint.get(cur) {
            Some(j) => {
                if path.len() > robot.joints.len() {
                    return Err(ModelError::NotAChain {
                        base: base.unwrap_or("<root>").to_string(),
                        tip: tip.to_string(),
                    });
                }
                path.push(j);
                cur = j.parent.link.as_str();
            }
            None => {
                if base.is_some() {
                    return Err(ModelError::NotAChain {
                        base: base.unwrap_or_default().to_string(),
                        tip: tip.to_string(),
                    });
                }
                break;
            }
        }
    }
    let base_name = cur.to_string();
    path.reverse();

    let moving = path
        .iter()
        .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
        .count();
    if moving > MAX_CHAIN_JOINTS {
        return Err(ModelError::TooLarge {
            what: "moving joints on the chain",
            got: moving,
            max: MAX_CHAIN_JOINTS,
        });
    }
    // Validate joint types along the path.
    for j in &path {
        if let (Some(m), false) = (&j.mimic, j.joint_type == urdf_rs::JointType::Fixed) {
            return Err(ModelError::MimicJoint {
                joint: j.name.clone(),
                mimicked: m.joint.clone(),
            });
        }
        use urdf_rs::JointType as T;
        match j.joint_type {
            T::Revolute | T::Continuous | T::Prismatic | T::Fixed => {}
            _ => {
                return Err(ModelError::UnsupportedJoint {
                    joint: j.name.clone(),
                    kind: kind_name(&j.joint_type),
                })
            }
        }
        check_origin(j)?;
    }
    Ok((path, base_name))
}

// Inertia of a link plus everything attached below it off the chain,
// expressed in that link's frame. A moving joint off the chain (a gripper's
// fingers, a second arm) is frozen at its zero position, as a reduced model
// would (Pinocchio's buildReducedModel): its subtree becomes fixed mass,
// and its name goes into `frozen`.
fn rigid_subtree(
    link: &str,
    links: &HashMap<&str, &urdf_rs::Link>,
    children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
    on_path: &std::collections::HashSet<&str>,
    depth: usize,
    frozen: &mut Vec<String>,
) -> Result<SpatialInertia, ModelError> {
    let mut total = match links.get(link) {
        Some(l) => link_inertia(l)?,
        None => SpatialInertia::default(),
    };
    if depth > 10_000 {
        return Ok(total);
    }
    for j in children.get(link).map(|v| v.as_slice()).unwrap_or(&[]) {
        if on_path.contains(j.name.as_str()) {
            continue;
        }
        check_origin(j)?;
        if j.joint_type != urdf_rs::JointType::Fixed {
            frozen.push(j.name.clone());
        }
        let sub = rigid_subtree(&j.child.link, links, children, on_path, depth + 1, frozen)?;
        let pl = Placement::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        total.add_assign(&sub.transformed(&pl.rot, pl.pos));
    }
    Ok(total)
}

/// What a moving joint of the chain brings: its unit axis, position limits
/// (±∞ for a continuous joint), velocity and effort limits (∞ when the file
/// gives 0) and its URDF damping and friction.
struct MovingJoint {
    axis: crate::spatial::Vec3,
    lo: f64,
    hi: f64,
    vel: f64,
    eff: f64,
    damping: f64,
    friction: f64,
}

/// Joint `j`'s axis, limits and dynamics, each finite and in range.
fn moving_joint(j: &urdf_rs::Joint) -> Result<MovingJoint, ModelError> {
    use urdf_rs::JointType as T;
    let ax = j.axis.xyz.0;
    let norm = crate::spatial::dot3(ax, ax).sqrt();
    if !(norm.is_finite() && norm > 1e-12) {
        return Err(ModelError::InvalidAxis {
            joint: j.name.clone(),
            axis: ax,
        });
    }
    let axis = crate::spatial::scale3(1.0 / norm, ax);
    let lim = &j.limit;
    let is_continuous = j.joint_type == T::Continuous;
    if !is_continuous && lim.lower == 0.0 && lim.upper == 0.0 && lim.velocity == 0.0 {
        return Err(ModelError::MissingLimit {
            joint: j.name.clone(),
            kind: kind_name(&j.joint_type),
        });
    }
    let (lo, hi) = if is_continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (lim.lower, lim.upper)
    };
    // A file's limits are finite numbers (a continuous joint's position
    // limits are not read; 0 velocity or effort means "none given").
    let unread = if is_continuous { 2 } else { 0 };
    let limits = [
        (lim.lower, "lower"),
        (lim.upper, "upper"),
        (lim.velocity, "velocity"),
        (lim.effort, "effort"),
    ];
    if let Some(&(value, field)) = limits[unread..].iter().find(|(v, _)| !v.is_finite()) {
        return Err(ModelError::InvalidLimit {
            joint: j.name.clone(),
            field,
            value,
        });
    }
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return Err(ModelError::InvalidLimit {
            joint: j.name.clone(),
            field: "lower > upper",
            value: lo,
        });
    }
    let positive_or_inf = |v: f64, field: &'static str| -> Result<f64, ModelError> {
        if v.is_nan() || v < 0.0 {
            Err(ModelError::InvalidLimit {
                joint: j.name.clone(),
                field,
                value: v,
            })
        } else if v == 0.0 {
            Ok(f64::INFINITY)
        } else {
            Ok(v)
        }
    };
    let vel = positive_or_inf(lim.velocity, "velocity")?;
    let eff = positive_or_inf(lim.effort, "effort")?;
    let (damping, friction) = j
        .dynamics
        .as_ref()
        .map(|d| (d.damping, d.friction))
        .unwrap_or((0.0, 0.0));
    for (v, field) in [
        (damping, "dynamics damping"),
        (friction, "dynamics friction"),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ModelError::InvalidLimit {
                joint: j.name.clone(),
                field,
                value: v,
            });
        }
    }
    Ok(MovingJoint {
        axis,
        lo,
        hi,
        vel,
        eff,
        damping,
        friction,
    })
}

#[cfg(test)]
#[path = "urdf_tests.rs"]
mod tests;
