//! Turning a [`TaskConfig`] into a [`Task`]: every value checked, with an error
//! naming the key and the value.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use wam_model::{Data, Model};

use super::{
    invalid, Limits, LimitsMode, Task, TaskConfig, TaskError, DEFAULT_VELOCITY_CAP, DT_RANGE,
    MAX_HIT_SPEED, MAX_STEPS, MAX_SUBSTEPS, MAX_WEIGHT, MIN_COARSE_STEPS,
};

impl Task {
    /// Validates a configuration; relative paths resolve against `dir`.
    pub fn from_config(config: TaskConfig, dir: &Path) -> Result<Self, TaskError> {
        let urdf_path = if config.robot.urdf.is_absolute() {
            config.robot.urdf.clone()
        } else {
            dir.join(&config.robot.urdf)
        };
        let urdf_xml =
            wam_model::read_text_file(&urdf_path, wam_model::MAX_URDF_BYTES).map_err(|source| {
                TaskError::Model {
                    path: urdf_path.clone(),
                    source: wam_model::ModelError::Io {
                        path: urdf_path.clone(),
                        source,
                    },
                }
            })?;
        Self::from_parts(config, urdf_path, urdf_xml.into())
    }

    /// A task from its configuration and the URDF's text, already read (from
    /// `urdf_path`, which only names it in messages): what [`Task::variant`]
    /// and a task sent to another process use, so that the URDF is not read
    /// from disk again.
    pub fn from_parts(
        config: TaskConfig,
        urdf_path: PathBuf,
        urdf_xml: Arc<str>,
    ) -> Result<Self, TaskError> {
        // In this order, so that the first error named is the first key wrong.
        let model = robot_model(&config, &urdf_path, &urdf_xml)?;
        let h = &config.horizon;
        let dt = horizon_dt(h)?;
        let limits = limits(&config, &model)?;
        let q0 = start(&config, &model, &limits)?;
        let (target_position, target_rotation) = target(&config, &model)?;
        let settings = weights_and_solver(&config)?;
        let via_points = super::outlook::via_points(&config, &model, dt)?;
        let throw = super::outlook::throw(&config, &model, dt)?;

        let model = Arc::new(model);
        let collisions = super::outlook::collisions(&config, &model, &q0, target_position)?;
        Ok(Task {
            via_points,
            throw,
            collisions,
            urdf_path,
            model,
            q0,
            target_position,
            target_rotation,
            dt,
            steps: h.steps,
            limits,
            settings,
            urdf_xml,
            config,
        })
    }
}

/// A `pose` (`key`, its rows `t`) as (position, rotation), the rotation
/// checked: finite, orthonormal, det +1, the last row [0, 0, 0, 1].
pub(super) fn pose_parts(
    key: &str,
    t: &[[f64; 4]; 4],
) -> Result<([f64; 3], wam_model::spatial::Mat3), TaskError> {
    let rot = [
        [t[0][0], t[0][1], t[0][2]],
        [t[1][0], t[1][1], t[1][2]],
        [t[2][0], t[2][1], t[2][2]],
    ];
    check_rotation(key, &rot, t)?;
    Ok(([t[0][3], t[1][3], t[2][3]], rot))
}

fn check_rotation(
    key: &str,
    r: &wam_model::spatial::Mat3,
    t: &[[f64; 4]; 4],
) -> Result<(), TaskError> {
    if t.iter().flatten().any(|v| !v.is_finite()) {
        return Err(invalid(key, t, "contains a non-finite entry"));
    }
    if t[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(invalid(
            key,
            t[3],
            "the last row of a homogeneous pose must be [0, 0, 0, 1]",
        ));
    }
    let mut worst = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            worst = worst.max((d - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if worst > 1e-6 || det < 0.0 {
        return Err(invalid(
            key,
            r,
            format!(
                "the rotation part is not a rotation (RᵀR − I up to {worst:.1e}, det {det:.6})"
            ),
        ));
    }
    Ok(())
}

/// (distance of `target` from the first joint's origin, reach) where the reach is
/// the sum of the distances between consecutive joint origins plus the tool
/// offset: no configuration puts the tool farther from the first joint.
pub fn reach_of(model: &Model, target: [f64; 3]) -> (f64, f64) {
    let n = model.nq();
    let mut data = Data::new(model);
    wam_model::forward_kinematics(model, &mut data, &vec![0.0; n]);
    let norm = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut reach = 0.0;
    for i in 1..n {
        reach += norm(data.body_placement(i).1, data.body_placement(i - 1).1);
    }
    reach += norm(data.tool_position(), data.body_placement(n - 1).1);
    // Prismatic joints extend the reach by their stroke.
    for (i, j) in model.joints.iter().enumerate() {
        if j.kind == wam_model::JointKind::Prismatic {
            reach += model.q_min[i].abs().max(model.q_max[i].abs());
        }
    }
    (norm(target, data.body_placement(0).1), reach)
}

/// `v` must have one finite (not NaN) entry per joint of an `n`-joint model.
fn check_len(n: usize, key: &str, v: &[f64]) -> Result<(), TaskError> {
    if v.len() != n {
        return Err(invalid(
            key,
            v,
            format!("expected {n} entries (one per joint of the model)"),
        ));
    }
    if let Some(x) = v.iter().find(|x| x.is_nan()) {
        return Err(invalid(key, v, format!("contains {x}")));
    }
    Ok(())
}

/// `[robot]`: the model from the URDF text, with the task's friction and
/// rotor inertia.
fn robot_model(config: &TaskConfig, urdf_path: &Path, urdf_xml: &str) -> Result<Model, TaskError> {
    let r = &config.robot;
    let model_error = |source| TaskError::Model {
        path: urdf_path.to_path_buf(),
        source,
    };
    let mut model =
        Model::from_urdf_str(urdf_xml, r.base.as_deref(), &r.tip).map_err(|e| match e {
            wam_model::ModelError::Parse { message, .. } => {
                model_error(wam_model::ModelError::Parse {
                    path: Some(urdf_path.to_path_buf()),
                    message,
                })
            }
            other => model_error(other),
        })?;
    let n = model.nq();
    model = model.with_friction_enabled(r.friction);
    if let Some(s) = r.steepness {
        model = model
            .with_steepness(s)
            .map_err(|_| invalid("robot.steepness", s, "must be finite and > 0"))?;
    }
    if r.viscous.is_some() || r.coulomb.is_some() {
        let b = r
            .viscous
            .clone()
            .unwrap_or_else(|| model.friction.viscous.clone());
        let c = r
            .coulomb
            .clone()
            .unwrap_or_else(|| model.friction.coulomb.clone());
        check_len(n, "robot.viscous", &b)?;
        check_len(n, "robot.coulomb", &c)?;
        model = model
            .with_friction_coefficients(&b, &c)
            .map_err(|e| invalid("robot.viscous/coulomb", (&b, &c), e.to_string()))?;
    }
    if let Some(a) = &r.armature {
        check_len(n, "robot.armature", a)?;
        model = model
            .with_armature(a)
            .map_err(|_| invalid("robot.armature", a, "must be finite and >= 0"))?;
    }
    Ok(model)
}

/// `[horizon]`: the knot period dt = T / K.
fn horizon_dt(h: &super::HorizonConfig) -> Result<f64, TaskError> {
    // Horizon.
    if !(h.duration.is_finite() && h.duration > 0.0) {
        return Err(invalid(
            "horizon.duration",
            h.duration,
            "must be finite and > 0",
        ));
    }
    if !(1..=MAX_STEPS).contains(&h.steps) {
        return Err(invalid(
            "horizon.steps",
            h.steps,
            format!("must be between 1 and {MAX_STEPS}"),
        ));
    }
    let dt = h.duration / h.steps as f64;
    if !(DT_RANGE.0..=DT_RANGE.1).contains(&dt) {
        return Err(invalid(
            "horizon.duration / horizon.steps",
            (h.duration, h.steps),
            format!(
                "the knot period dt = {dt:e} s must be between {:e} and {} s",
                DT_RANGE.0, DT_RANGE.1
            ),
        ));
    }
    Ok(dt)
}

/// `[limits]`: the limits in force (the URDF's where the task gives none),
/// their margins checked against each other.
fn limits(config: &TaskConfig, model: &Model) -> Result<Limits, TaskError> {
    let n = model.nq();
    let lc = &config.limits;
    let q_min = lc.q_min.clone().unwrap_or_else(|| model.q_min.clone());
    let q_max = lc.q_max.clone().unwrap_or_else(|| model.q_max.clone());
    check_len(n, "limits.q_min", &q_min)?;
    check_len(n, "limits.q_max", &q_max)?;
    for i in 0..n {
        if q_min[i] >= q_max[i] {
            return Err(invalid(
                &format!("limits.q_min[{i}] / limits.q_max[{i}]"),
                (q_min[i], q_max[i]),
                "q_min must be < q_max",
            ));
        }
    }
    let cap = lc.velocity_cap.unwrap_or(DEFAULT_VELOCITY_CAP);
    if cap.is_nan() || cap <= 0.0 {
        return Err(invalid("limits.velocity_cap", cap, "must be > 0"));
    }
    let qd_max = match &lc.qd_max {
        Some(v) => v.clone(),
        None => model.qd_max.iter().map(|v| v.min(cap)).collect(),
    };
    check_len(n, "limits.qd_max", &qd_max)?;
    if let Some((i, v)) = qd_max.iter().enumerate().find(|(_, v)| **v <= 0.0) {
        return Err(invalid(
            &format!("limits.qd_max[{i}]"),
            v,
            "velocity limits are symmetric: must be > 0",
        ));
    }
    let hard = lc.mode == LimitsMode::Hard;
    if hard && lc.position_margin != 0.0 {
        return Err(invalid(
            "limits.position_margin",
            lc.position_margin,
            "is the paper barrier's margin; with mode = \"hard\" the angle margin is limits.margin",
        ));
    }
    if !hard && lc.margin != 0.0 {
        return Err(invalid(
            "limits.margin",
            lc.margin,
            "applies to mode = \"hard\"; the paper barrier's margin is limits.position_margin",
        ));
    }
    for (key, m) in [
        ("limits.position_margin", lc.position_margin),
        ("limits.velocity_margin", lc.velocity_margin),
        ("limits.margin", lc.margin),
    ] {
        if !(m.is_finite() && m >= 0.0) {
            return Err(invalid(key, m, "must be finite and >= 0"));
        }
    }
    for i in 0..n {
        let (key, margin) = if hard {
            ("limits.margin", lc.margin)
        } else {
            ("limits.position_margin", lc.position_margin)
        };
        if q_max[i] - q_min[i] <= 2.0 * margin {
            return Err(invalid(
                key,
                margin,
                format!("leaves no range for joint {i}"),
            ));
        }
        if qd_max[i] <= lc.velocity_margin {
            return Err(invalid(
                "limits.velocity_margin",
                lc.velocity_margin,
                format!("is not below qd_max[{i}] = {}", qd_max[i]),
            ));
        }
    }
    let u_max = lc.u_max.clone().unwrap_or_else(|| model.tau_max.clone());
    check_len(n, "limits.u_max", &u_max)?;
    if let Some((i, v)) = u_max.iter().enumerate().find(|(_, v)| **v <= 0.0) {
        return Err(invalid(
            &format!("limits.u_max[{i}]"),
            v,
            "torque limits are symmetric: must be > 0",
        ));
    }
    Ok(Limits {
        q_min,
        q_max,
        qd_max,
        u_max,
    })
}

/// `[start]` (inside the limits, and the hard ones with `mode = "hard"`),
/// `[noise]` and `[mpc]`.
fn start(config: &TaskConfig, model: &Model, limits: &Limits) -> Result<Vec<f64>, TaskError> {
    let n = model.nq();
    let (q_min, q_max) = (&limits.q_min, &limits.q_max);
    let lc = &config.limits;
    let hard = lc.mode == LimitsMode::Hard;
    let q0 = config.start.q0.clone();
    check_len(n, "start.q0", &q0)?;
    if let Some(noise) = &config.noise {
        check_len(n, "noise.control_dependent", &noise.control_dependent)?;
        let zeros = vec![0.0; n];
        let additive = noise.additive.as_ref().unwrap_or(&zeros);
        check_len(n, "noise.additive", additive)?;
        for (key, v) in [
            ("noise.control_dependent", &noise.control_dependent),
            ("noise.additive", additive),
        ] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(invalid(
                    key,
                    v,
                    format!("contains {x}: noise levels are finite and >= 0"),
                ));
            }
        }
    }
    // Dividing K is checked when re-planning starts (`ReachMpc::new`).
    config.mpc.validate()?;
    if let Some(x) = q0.iter().find(|x| !x.is_finite()) {
        return Err(invalid("start.q0", &q0, format!("contains {x}")));
    }
    for i in 0..n {
        if q0[i] < q_min[i] || q0[i] > q_max[i] {
            return Err(invalid(
                &format!("start.q0[{i}]"),
                q0[i],
                format!(
                    "outside the joint limits [{}, {}] of {}",
                    q_min[i], q_max[i], model.joints[i].name
                ),
            ));
        }
        // Hard limits hold from knot 1: a start outside them is infeasible.
        let m = lc.margin;
        if hard && (q0[i] < q_min[i] + m || q0[i] > q_max[i] - m) {
            return Err(invalid(
                &format!("start.q0[{i}]"),
                q0[i],
                format!(
                    "outside {}'s hard limits [{}, {}] (the joint limits less limits.margin = {m}): \
                     no plan can start there and keep them",
                    model.joints[i].name,
                    q_min[i] + m,
                    q_max[i] - m
                ),
            ));
        }
    }
    Ok(q0)
}

/// `[target]`: a position or a pose, within the arm's reach.
fn target(
    config: &TaskConfig,
    model: &Model,
) -> Result<([f64; 3], Option<wam_model::spatial::Mat3>), TaskError> {
    let (target_position, target_rotation) = match (&config.target.position, &config.target.pose) {
        (Some(p), None) => (*p, None),
        (None, Some(t)) => {
            let (p, rot) = pose_parts("target.pose", t)?;
            (p, Some(rot))
        }
        (Some(_), Some(_)) => {
            return Err(invalid(
                "target",
                "position and pose",
                "give either target.position or target.pose, not both",
            ))
        }
        (None, None) => {
            return Err(invalid(
                "target",
                "{}",
                "missing target.position or target.pose",
            ))
        }
    };
    if let Some(x) = target_position.iter().find(|x| !x.is_finite()) {
        return Err(invalid(
            "target.position",
            target_position,
            format!("contains {x}"),
        ));
    }
    for (key, v) in [
        ("target.tolerance", config.target.tolerance),
        (
            "target.orientation_tolerance",
            config.target.orientation_tolerance,
        ),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(key, v, "must be finite and > 0"));
        }
    }
    if let Some(v) = config.target.velocity {
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(speed.is_finite() && speed <= MAX_HIT_SPEED) {
            return Err(invalid(
                "target.velocity",
                v,
                format!("must be finite, at most {MAX_HIT_SPEED} m/s"),
            ));
        }
    }
    // The tolerance of a hit at T and of every via point's velocity.
    if config.target.velocity.is_some() || config.via.iter().any(|v| v.velocity.is_some()) {
        let tol = config.target.velocity_tolerance;
        if !(tol.is_finite() && tol > 0.0) {
            return Err(invalid(
                "target.velocity_tolerance",
                tol,
                "must be finite and > 0",
            ));
        }
    }
    let (distance, reach) = reach_of(model, target_position);
    if distance > reach {
        return Err(TaskError::OutOfReach {
            target: target_position,
            distance,
            reach,
        });
    }
    Ok((target_position, target_rotation))
}

/// `[weights]` and `[solver]`: the solver's settings.
fn weights_and_solver(config: &TaskConfig) -> Result<ilqg::Settings, TaskError> {
    let h = &config.horizon;
    let w = &config.weights;
    for (key, v) in [
        ("weights.w_p", w.w_p),
        ("weights.w_v", w.w_v),
        ("weights.w_e", w.w_e),
        ("weights.w_pb", w.w_pb),
        ("weights.w_vb", w.w_vb),
        ("weights.w_soft", w.w_soft),
        ("weights.w_o", w.w_o),
        ("weights.w_hit", w.w_hit),
    ] {
        if !(v.is_finite() && (0.0..=MAX_WEIGHT).contains(&v)) {
            return Err(invalid(
                key,
                v,
                format!("weights must be between 0 and {MAX_WEIGHT:e}"),
            ));
        }
    }
    if w.k_s * 2 > h.steps {
        return Err(invalid(
            "weights.k_s",
            w.k_s,
            format!("the ramps overlap: must be at most K/2 = {}", h.steps / 2),
        ));
    }
    if !(1..=MAX_SUBSTEPS).contains(&config.solver.substeps) {
        return Err(invalid(
            "solver.substeps",
            config.solver.substeps,
            format!("must be between 1 and {MAX_SUBSTEPS}"),
        ));
    }
    if let Some(n) = config.solver.coarse_steps.filter(|&n| n > 0) {
        if n < MIN_COARSE_STEPS || n >= h.steps {
            return Err(invalid(
                "solver.coarse_steps",
                n,
                format!(
                    "must be 0 (no coarse stage) or between {MIN_COARSE_STEPS} and K - 1 = {}",
                    h.steps - 1
                ),
            ));
        }
        if !config.fits_coarse_knots(n) {
            return Err(invalid(
                "solver.coarse_steps",
                n,
                "a [[via]] t or [throw] t_release falls on the first or last knot of the \
                 coarse grid (dt = T / coarse_steps): set more coarse steps, or 0 for none",
            ));
        }
    }
    let settings = config.settings();
    settings.validate().map_err(|e| {
        invalid(
            &format!("solver.settings.{}", e.field),
            e.value,
            e.requirement,
        )
    })?;
    config.solver.primal_dual.validate().map_err(|e| {
        invalid(
            &format!("solver.primal_dual.{}", e.field),
            e.value,
            e.requirement,
        )
    })?;
    config.solver.constraints.validate().map_err(|e| {
        invalid(
            &format!("solver.constraints.{}", e.field),
            e.value,
            e.requirement,
        )
    })?;
    Ok(settings)
}
