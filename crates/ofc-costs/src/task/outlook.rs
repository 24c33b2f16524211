//! Validation of the tasks beyond point-to-point reaching (the paper's
//! outlook, Sec. V): via points, a throw and obstacles.

use wam_model::Model;

use super::{
    invalid, reach_of, Task, TaskConfig, TaskError, Throw, ViaPoint, MAX_COLLISION_SPHERES,
    MAX_HIT_SPEED, MAX_OBSTACLES, MAX_THROW_SPEED, MAX_VIA_POINTS, MAX_WEIGHT,
};
use crate::collision::{Collisions, Obstacle};

/// The `[[via]]` points, validated, at their knots.
pub(super) fn via_points(
    config: &TaskConfig,
    model: &Model,
    dt: f64,
) -> Result<Vec<ViaPoint>, TaskError> {
    let w = &config.weights;
    if config.via.len() > MAX_VIA_POINTS {
        return Err(invalid(
            "via",
            config.via.len(),
            format!("at most {MAX_VIA_POINTS} via points"),
        ));
    }
    let mut via_points = Vec::with_capacity(config.via.len());
    for (i, v) in config.via.iter().enumerate() {
        let key = |k: &str| format!("via[{i}].{k}");
        let knot = inner_knot(&key("t"), v.t, dt, config)?;
        let (position, rotation) = match (v.position, &v.pose) {
            (Some(p), None) => (p, None),
            (None, Some(t)) => {
                let (p, r) = super::validate::pose_parts(&key("pose"), t)?;
                (p, Some(r))
            }
            (Some(_), Some(_)) => {
                return Err(invalid(
                    &key("pose"),
                    "position and pose",
                    "give either position or pose, not both",
                ))
            }
            (None, None) => {
                return Err(invalid(&key("position"), "{}", "missing position or pose"))
            }
        };
        if let Some(x) = position.iter().find(|x| !x.is_finite()) {
            return Err(invalid(&key("position"), position, format!("contains {x}")));
        }
        let (distance, reach) = reach_of(model, position);
        if distance > reach {
            return Err(invalid(
                &key(if rotation.is_some() { "pose" } else { "position" }),
                position,
                format!(
                    "is out of reach: {distance:.3} m from the first joint, the arm reaches {reach:.3} m"
                ),
            ));
        }
        // A weight given here, or the target's, within 0..=MAX_WEIGHT.
        let weight_of = |name: &str, given: Option<f64>, default: f64| {
            let w = given.unwrap_or(default);
            if w.is_finite() && (0.0..=MAX_WEIGHT).contains(&w) {
                Ok(w)
            } else {
                Err(invalid(
                    &key(name),
                    w,
                    format!("weights must be between 0 and {MAX_WEIGHT:e}"),
                ))
            }
        };
        let weight = weight_of("weight", v.weight, w.w_p)?;
        let orientation_weight = weight_of("orientation_weight", v.orientation_weight, w.w_o)?;
        if v.orientation_weight.is_some() && rotation.is_none() {
            return Err(invalid(
                &key("orientation_weight"),
                orientation_weight,
                "weighs a pose's orientation: give pose instead of position",
            ));
        }
        let velocity_weight = weight_of("velocity_weight", v.velocity_weight, w.w_hit)?;
        if let Some(u) = v.velocity {
            let speed = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            if !(speed.is_finite() && speed <= MAX_HIT_SPEED) {
                return Err(invalid(
                    &key("velocity"),
                    u,
                    format!("must be finite, at most {MAX_HIT_SPEED} m/s"),
                ));
            }
        } else if v.velocity_weight.is_some() {
            return Err(invalid(
                &key("velocity_weight"),
                velocity_weight,
                "weighs a via point's velocity: give velocity too",
            ));
        }
        let tolerance = v.tolerance.unwrap_or(config.target.tolerance);
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(invalid(
                &key("tolerance"),
                tolerance,
                "must be finite and > 0",
            ));
        }
        if let Some(prev) = via_points.last().map(|p: &ViaPoint| p.knot) {
            if knot <= prev {
                return Err(invalid(
                    &key("t"),
                    v.t,
                    "via points must be in time order, each on its own knot",
                ));
            }
        }
        via_points.push(ViaPoint {
            knot,
            position,
            rotation,
            weight,
            orientation_weight,
            tolerance,
            hard: v.tolerance.is_some(),
            velocity: v.velocity,
            velocity_weight,
        });
    }

    Ok(via_points)
}

/// The knot of a time strictly inside the horizon (1 ≤ k ≤ K − 1), or an
/// error naming `key`.
fn inner_knot(key: &str, t: f64, dt: f64, config: &TaskConfig) -> Result<usize, TaskError> {
    let h = &config.horizon;
    if !(t.is_finite() && t > 0.0 && t < h.duration) {
        return Err(invalid(
            key,
            t,
            format!("must be inside the horizon, 0 < t < {} s", h.duration),
        ));
    }
    let knot = (t / dt).round() as usize;
    if knot < 1 || knot >= h.steps {
        return Err(invalid(
            key,
            t,
            format!(
                "falls on knot {knot}, not between 1 and K − 1 = {} (dt = {dt} s)",
                h.steps - 1
            ),
        ));
    }
    Ok(knot)
}

/// The `[throw]`, validated: its release knot, a landing that some flight from
/// the arm's reach at most [`MAX_THROW_SPEED`] reaches, and gravity along −z.
pub(super) fn throw(
    config: &TaskConfig,
    model: &Model,
    dt: f64,
) -> Result<Option<Throw>, TaskError> {
    let Some(c) = &config.throw else {
        return Ok(None);
    };
    let knot = inner_knot("throw.t_release", c.t_release, dt, config)?;
    if config.target.velocity.is_some() {
        return Err(invalid(
            "throw",
            c.t_release,
            "a task either hits ([target] velocity) or throws, not both",
        ));
    }
    if let Some(x) = c.landing.iter().find(|x| !x.is_finite()) {
        return Err(invalid("throw.landing", c.landing, format!("contains {x}")));
    }
    let gv = model.gravity;
    let g = -gv[2];
    if !(g > 0.0 && gv[0].abs() <= 1e-9 * g && gv[1].abs() <= 1e-9 * g) {
        return Err(invalid(
            "throw",
            gv,
            "a throw needs gravity along −z of the base frame (the robot's gravity)",
        ));
    }
    // The highest and farthest a release point can be: anywhere within the
    // arm's reach of its first joint.
    let (_, reach) = reach_of(model, c.landing);
    let origin = first_joint_origin(model);
    let horizontal = (c.landing[0] - origin[0]).hypot(c.landing[1] - origin[1]);
    let top = origin[2] + reach - c.landing[2];
    let range = crate::throw::max_range(MAX_THROW_SPEED, g, top);
    if range.is_none_or(|r| horizontal > reach + r) {
        return Err(invalid(
            "throw.landing",
            c.landing,
            format!(
                "no flight released within the arm's reach ({reach:.3} m) at {MAX_THROW_SPEED} m/s or less lands there \
                 ({horizontal:.3} m from the first joint, the plane {:.3} m below the reach's top)",
                top
            ),
        ));
    }
    let weight = c.weight.unwrap_or(config.weights.w_p);
    if !(weight.is_finite() && (0.0..=MAX_WEIGHT).contains(&weight)) {
        return Err(invalid(
            "throw.weight",
            weight,
            format!("weights must be between 0 and {MAX_WEIGHT:e}"),
        ));
    }
    if !(c.tolerance.is_finite() && c.tolerance > 0.0) {
        return Err(invalid(
            "throw.tolerance",
            c.tolerance,
            "must be finite and > 0",
        ));
    }
    Ok(Some(Throw {
        knot,
        landing: c.landing,
        weight,
        tolerance: c.tolerance,
        gravity: g,
    }))
}

fn first_joint_origin(model: &Model) -> [f64; 3] {
    let mut data = wam_model::Data::new(model);
    wam_model::forward_kinematics(model, &mut data, &vec![0.0; model.nq()]);
    data.body_placement(0).1
}

impl Task {
    /// The throw's release knot and landing, if the task throws.
    pub fn throw(&self) -> Option<&Throw> {
        self.throw.as_ref()
    }
}

/// The `[[obstacle]]`s and `[collision]`, validated: finite centres and
/// radii, spheres on chain links, and neither the start posture's spheres nor
/// the target inside an obstacle's margin. `None` without obstacles.
pub(super) fn collisions(
    config: &TaskConfig,
    model: &std::sync::Arc<Model>,
    q0: &[f64],
    target: [f64; 3],
) -> Result<Option<Collisions>, TaskError> {
    let c = &config.collision;
    if config.obstacle.len() > MAX_OBSTACLES {
        return Err(invalid(
            "obstacle",
            config.obstacle.len(),
            format!("at most {MAX_OBSTACLES} obstacles"),
        ));
    }
    if !(c.margin.is_finite() && (0.0..=1.0).contains(&c.margin)) {
        return Err(invalid(
            "collision.margin",
            c.margin,
            "must be between 0 and 1 m",
        ));
    }
    if !(c.default_radius.is_finite() && c.default_radius >= 0.005 && c.default_radius <= 1.0) {
        return Err(invalid(
            "collision.default_radius",
            c.default_radius,
            "must be between 0.005 and 1 m",
        ));
    }
    if !(c.weight.is_finite() && (0.0..=MAX_WEIGHT).contains(&c.weight)) {
        return Err(invalid(
            "collision.weight",
            c.weight,
            format!("weights must be between 0 and {MAX_WEIGHT:e}"),
        ));
    }
    if c.sphere.len() > MAX_COLLISION_SPHERES {
        return Err(invalid(
            "collision.sphere",
            c.sphere.len(),
            format!("at most {MAX_COLLISION_SPHERES} collision spheres"),
        ));
    }
    for (i, s) in c.sphere.iter().enumerate() {
        let key = |k: &str| format!("collision.sphere[{i}].{k}");
        if model.chain_link(&s.link).is_none() {
            let names: Vec<&str> = model.chain_links.iter().map(|l| l.name.as_str()).collect();
            return Err(invalid(
                &key("link"),
                &s.link,
                format!(
                    "is not a link of the chain from base to tip ({})",
                    names.join(", ")
                ),
            ));
        }
        if let Some(x) = s.offset.iter().find(|x| !x.is_finite()) {
            return Err(invalid(&key("offset"), s.offset, format!("contains {x}")));
        }
        if !(s.radius.is_finite() && s.radius > 0.0 && s.radius <= 1.0) {
            return Err(invalid(
                &key("radius"),
                s.radius,
                "must be > 0 and at most 1 m",
            ));
        }
    }
    let mut obstacles = Vec::with_capacity(config.obstacle.len());
    for (i, o) in config.obstacle.iter().enumerate() {
        let key = |k: &str| format!("obstacle[{i}].{k}");
        if let Some(x) = o.center.iter().find(|x| !x.is_finite()) {
            return Err(invalid(&key("center"), o.center, format!("contains {x}")));
        }
        if !(o.radius.is_finite() && o.radius > 0.0 && o.radius <= 100.0) {
            return Err(invalid(
                &key("radius"),
                o.radius,
                "must be > 0 and at most 100 m",
            ));
        }
        let to_target = wam_model::spatial::distance(target, o.center);
        if to_target < o.radius + c.margin {
            return Err(invalid(
                &key("center"),
                o.center,
                format!(
                    "the target is {to_target:.3} m from it, inside its radius {} m plus [collision] margin {} m",
                    o.radius, c.margin
                ),
            ));
        }
        obstacles.push(Obstacle {
            center: o.center,
            radius: o.radius,
        });
    }
    if obstacles.is_empty() {
        return Ok(None);
    }
    let spheres = if c.sphere.is_empty() {
        Collisions::default_spheres(model, c.default_radius)
    } else {
        c.sphere.clone()
    };
    let col = Collisions::new(model.clone(), &spheres, obstacles, c.margin);
    let mut ws = col.new_workspace();
    let (d, s, o) = col.smallest_clearance(&mut ws, q0);
    if d < c.margin {
        return Err(invalid(
            &format!("obstacle[{o}]"),
            config.obstacle[o].center,
            format!(
                "at the start q0 the collision sphere {s} (on {}) is {:.3} m from it, less than [collision] margin {} m",
                spheres[s].link,
                d.max(-1.0),
                c.margin
            ),
        ));
    }
    Ok(Some(col))
}
