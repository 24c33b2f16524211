//! The policy file of a solved task (`ofc-policy/2`, crate `ofc-policy`,
//! docs/policy-format.md): writing it self-contained, rebuilding its planning
//! model, and checking it against a task.

use ofc_policy::{PlanningModel, PolicyFile, PolicyMeta, FORMAT};
use wam_model::Model;

use super::{Task, TaskError};

/// The policy file of `policy`, solved for `task`: the law and everything needed
/// to run it (the URDF text, friction, rotor inertia, gravity, integrator).
pub fn policy_file(task: &Task, policy: &ilqg::AffinePolicy) -> PolicyFile {
    let m = &task.model;
    let meta = PolicyMeta {
        format: FORMAT.into(),
        dt: task.dt,
        joint_names: m.joint_names(),
        urdf: task.config.robot.urdf.display().to_string(),
        tip_link: task.config.robot.tip.clone(),
        friction: m.friction.enabled,
        integrator: task.config.solver.integrator,
        substeps: task.config.solver.substeps,
        target_position: task.target_position,
        target_rotation: task.target_rotation,
        planning_model: Some(PlanningModel {
            urdf_xml: task.urdf_xml.to_string(),
            base_link: task.config.robot.base.clone(),
            steepness: m.friction.steepness,
            viscous: m.friction.viscous.clone(),
            coulomb: m.friction.coulomb.clone(),
            armature: m.armature.clone(),
            gravity: m.gravity,
        }),
    };
    PolicyFile {
        meta,
        policy: policy.clone(),
    }
}

fn invalid(what: &str, message: String) -> TaskError {
    TaskError::Policy {
        what: what.to_string(),
        message,
    }
}

/// The planning model a policy file carries (`ofc-policy/2`), rebuilt: the
/// robot `simulate` runs the policy on when no task is given.
pub fn planning_model(pf: &PolicyFile, name: &str) -> Result<Model, TaskError> {
    let Some(pm) = &pf.meta.planning_model else {
        return Err(invalid(
            name,
            format!(
                "{} carries no planning model: give the task it was solved for (--task)",
                pf.meta.format
            ),
        ));
    };
    let model = Model::from_urdf_str(&pm.urdf_xml, pm.base_link.as_deref(), &pf.meta.tip_link)
        .and_then(|m| {
            m.with_friction_enabled(pf.meta.friction)
                .with_steepness(pm.steepness)
        })
        .and_then(|m| m.with_friction_coefficients(&pm.viscous, &pm.coulomb))
        .and_then(|m| m.with_armature(&pm.armature))
        .map(|m| m.with_gravity(pm.gravity))
        .map_err(|e| invalid(&format!("{name}: planning_model"), e.to_string()))?;
    if model.joint_names() != pf.meta.joint_names {
        return Err(invalid(
            &format!("{name}: joint_names"),
            format!(
                "{:?}, but its URDF's chain to {:?} has {:?}",
                pf.meta.joint_names,
                pf.meta.tip_link,
                model.joint_names()
            ),
        ));
    }
    Ok(model)
}

/// Checks that `pf` was solved for `task`: every field that must agree, the
/// first mismatch named with both values.
pub fn check_against(
    pf: &PolicyFile,
    name: &str,
    task: &Task,
    task_name: &str,
) -> Result<(), TaskError> {
    let mismatch = |field: &str, policy: String, in_task: String| {
        Err(invalid(
            &format!("{name} and {task_name}"),
            format!("{field} differs: {policy} in the policy, {in_task} in the task"),
        ))
    };
    if pf.horizon() != task.steps {
        return mismatch(
            "K (steps)",
            pf.horizon().to_string(),
            task.steps.to_string(),
        );
    }
    if !close(pf.meta.dt, task.dt) {
        return mismatch("dt", pf.meta.dt.to_string(), task.dt.to_string());
    }
    let names = task.model.joint_names();
    if pf.meta.joint_names != names {
        return mismatch(
            "joint_names",
            format!("{:?}", pf.meta.joint_names),
            format!("{names:?}"),
        );
    }
    if !close_all(pf.q0(), &task.q0) || pf.policy.x(0)[names.len()..].iter().any(|v| *v != 0.0) {
        return mismatch(
            "the start x̄₀ (q0, at rest)",
            format!("{:?}", pf.policy.x(0)),
            format!("{:?}", task.x0()),
        );
    }
    if !close_all(&pf.meta.target_position, &task.target_position) {
        return mismatch(
            "target position",
            format!("{:?}", pf.meta.target_position),
            format!("{:?}", task.target_position),
        );
    }
    let rot = |r: &Option<[[f64; 3]; 3]>| r.map(|r| r.concat());
    if rot(&pf.meta.target_rotation).map(|v| v.to_vec())
        != rot(&task.target_rotation).map(|v| v.to_vec())
    {
        return mismatch(
            "target rotation",
            format!("{:?}", pf.meta.target_rotation),
            format!("{:?}", task.target_rotation),
        );
    }
    if pf.meta.integrator != task.config.solver.integrator {
        return mismatch(
            "integrator",
            format!("{:?}", pf.meta.integrator),
            format!("{:?}", task.config.solver.integrator),
        );
    }
    if pf.meta.substeps != task.config.solver.substeps {
        return mismatch(
            "substeps",
            pf.meta.substeps.to_string(),
            task.config.solver.substeps.to_string(),
        );
    }
    if pf.meta.tip_link != task.config.robot.tip {
        return mismatch(
            "tip link",
            format!("{:?}", pf.meta.tip_link),
            format!("{:?}", task.config.robot.tip),
        );
    }
    let u_max = &task.limits.u_max;
    let (lo, hi) = (pf.policy.u_min(), pf.policy.u_max());
    if hi != u_max.as_slice() || lo.iter().zip(u_max).any(|(l, u)| *l != -u) {
        return mismatch(
            "torque limits",
            format!("{lo:?} to {hi:?}"),
            format!("±{u_max:?}"),
        );
    }
    if pf.meta.friction != task.model.friction.enabled {
        return mismatch(
            "friction",
            pf.meta.friction.to_string(),
            task.model.friction.enabled.to_string(),
        );
    }
    match &pf.meta.planning_model {
        Some(pm) => check_planning_model(pm, task, &mismatch),
        None => Ok(()),
    }
}

/// The close-enough test of two recorded numbers (1e-9 relative).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

fn close_all(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y))
}

/// The planning model a policy records against the task's robot: the URDF
/// text, the base link, gravity, friction and rotor inertia.
fn check_planning_model(
    pm: &PlanningModel,
    task: &Task,
    mismatch: &dyn Fn(&str, String, String) -> Result<(), TaskError>,
) -> Result<(), TaskError> {
    let m = &task.model;
    if pm.urdf_xml != *task.urdf_xml {
        let at = pm
            .urdf_xml
            .lines()
            .zip(task.urdf_xml.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(
                pm.urdf_xml
                    .lines()
                    .count()
                    .min(task.urdf_xml.lines().count()),
            );
        return mismatch(
            "the URDF",
            format!("{} bytes", pm.urdf_xml.len()),
            format!(
                "{} bytes ({}), first different at line {}",
                task.urdf_xml.len(),
                task.urdf_path.display(),
                at + 1
            ),
        );
    }
    if pm.base_link != task.config.robot.base {
        return mismatch(
            "base link",
            format!("{:?}", pm.base_link),
            format!("{:?}", task.config.robot.base),
        );
    }
    if !close_all(&pm.gravity, &m.gravity) {
        return mismatch(
            "gravity",
            format!("{:?}", pm.gravity),
            format!("{:?}", m.gravity),
        );
    }
    for (field, a, b) in [
        ("viscous friction", &pm.viscous, &m.friction.viscous),
        ("Coulomb friction", &pm.coulomb, &m.friction.coulomb),
        ("armature", &pm.armature, &m.armature),
    ] {
        if !close_all(a, b) {
            return mismatch(field, format!("{a:?}"), format!("{b:?}"));
        }
    }
    if !close(pm.steepness, m.friction.steepness) {
        return mismatch(
            "friction steepness",
            pm.steepness.to_string(),
            m.friction.steepness.to_string(),
        );
    }
    Ok(())
}
