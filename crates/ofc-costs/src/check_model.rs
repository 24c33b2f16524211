//! The model check of a URDF arm, as text a user reads before planning: its
//! joints and limits, friction, total mass, the tool position at q0 and its
//! distance to each named target, g(q0) and diag M(q0) (`ofc check-model`,
//! `ofc.check_model`).

use std::fmt::Write;
use std::path::Path;

use wam_model::{Data, Model, ModelError};

/// The model check of a URDF arm: joints and limits, friction, total mass, the tool
/// position at `q0`, its distance to each named target, g(q0) and diag M(q0), as
/// printable text. `q0` shorter than the model is padded with zeros.
pub fn check_model(
    urdf: impl AsRef<Path>,
    tip: &str,
    q0: &[f64],
    targets: &[(&str, [f64; 3])],
) -> Result<String, ModelError> {
    let model = Model::from_urdf_file(urdf.as_ref(), None, tip)?;
    let n = model.nq();
    if q0.len() > n {
        return Err(ModelError::InvalidParameter {
            what: "q0 (more entries than joints)",
            expected: n,
            got: q0.to_vec(),
        });
    }
    let mut q = vec![0.0; n];
    q[..q0.len()].copy_from_slice(q0);
    let mut data = Data::new(&model);
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(
        w,
        "model {:?} from {}: {} joints, base {:?}, tip {:?}",
        model.robot_name,
        urdf.as_ref().display(),
        n,
        model.base_link,
        model.tip_link
    );
    if !model.frozen_joints.is_empty() {
        let _ = writeln!(
            w,
            "note: {} moving joint(s) off the chain from base to tip, frozen at 0 (their links are fixed mass, as in a reduced model): {}",
            model.frozen_joints.len(),
            model.frozen_joints.join(", ")
        );
    }
    let _ = writeln!(
        w,
        "{:<22} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>7}",
        "joint", "q_min", "q_max", "qd_max", "qd_solve", "tau_max", "B", "b_c"
    );
    // What a task uses by default: the URDF's velocity limit capped at
    // `[limits] velocity_cap` (crate::DEFAULT_VELOCITY_CAP).
    let cap = crate::DEFAULT_VELOCITY_CAP;
    for (i, j) in model.joints.iter().enumerate() {
        let _ = writeln!(
            w,
            "{:<22} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>7.3} {:>7.3}",
            j.name,
            model.q_min[i],
            model.q_max[i],
            model.qd_max[i],
            model.qd_max[i].min(cap),
            model.tau_max[i],
            model.friction.viscous[i],
            model.friction.coulomb[i]
        );
    }
    let _ = writeln!(
        w,
        "qd_solve: the velocity limits a task uses by default, the URDF's capped at [limits] velocity_cap = {cap} rad/s"
    );
    for (i, j) in model.joints.iter().enumerate() {
        if !(model.q_min[i]..=model.q_max[i]).contains(&q[i]) {
            let _ = writeln!(
                w,
                "warning: q0[{i}] = {:.4} is outside {}'s limits [{:.4}, {:.4}]: a task with hard limits refuses this start",
                q[i], j.name, model.q_min[i], model.q_max[i]
            );
        }
    }
    let _ = writeln!(w, "total moving mass: {:.5} kg", model.total_mass());
    wam_model::forward_kinematics(&model, &mut data, &q);
    let p = data.tool_position();
    let _ = writeln!(w, "q0 = [{}]", fmt_vec(&q, 6));
    let _ = writeln!(
        w,
        "tool position at q0: [{:.6}, {:.6}, {:.6}] m",
        p[0], p[1], p[2]
    );
    for (name, t) in targets {
        let d = wam_model::spatial::distance(p, *t);
        let _ = writeln!(w, "distance to target {name} [{}]: {d:.4} m", fmt_vec(t, 4));
    }
    let mut g = vec![0.0; n];
    wam_model::gravity(&model, &mut data, &q, &mut g);
    let _ = writeln!(w, "g(q0) = [{}] N m", fmt_vec(&g, 5));
    let mut m = vec![0.0; n * n];
    wam_model::mass_matrix(&model, &mut data, &q, &mut m);
    let diag: Vec<f64> = (0..n).map(|i| m[i + i * n]).collect();
    let _ = writeln!(w, "diag M(q0) = [{}] kg m^2", fmt_vec(&diag, 6));
    Ok(out)
}

fn fmt_vec(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}
