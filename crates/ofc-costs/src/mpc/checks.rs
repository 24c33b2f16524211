//! What a re-plan grid must pass before the reach: its own plan finite, and
//! that plan, replayed closed loop on the task's own grid, still reaching.

use ilqg::AffinePolicy;

use crate::task::{Task, TaskError};

/// The re-plan grid's own plan (solved before the reach) must be finite: a
/// grid too coarse for the dynamics diverges there, and every re-plan would
/// then fail and leave the offline plan in force.
pub(super) fn check_grid(
    sol: &ilqg::Solution,
    dt: f64,
    key: &str,
    value: usize,
) -> Result<(), TaskError> {
    if sol.status == ilqg::Status::NonFinite || !sol.cost.is_finite() {
        return Err(TaskError::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: format!(
                "the re-plan grid's problem (knots of dt = {dt} s) diverged ({:?}), from the offline plan's controls and from the task's initial guess: use finer re-plan knots{}",
                sol.status,
                if key == "mpc.max_knots" {
                    " (a larger mpc.max_knots makes the coarse grid finer)"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(())
}

/// The re-plan grid's plan, run closed loop on the task's own grid (its
/// model at the task's dt), must still reach: a grid too coarse to represent
/// the arm plans a reach that the arm does not make, and re-planning on it
/// ends far off (80 ms knots: 39 mm on the heavier WAM7, against 9 mm without
/// re-planning). Refused beyond the offline plan's error plus the task's
/// `[target] tolerance`.
pub(super) fn check_replay(
    task: &Task,
    offline: &AffinePolicy,
    plan: &AffinePolicy,
    m: usize,
    (key, value): (&str, usize),
) -> Result<(), TaskError> {
    use ilqg::Step;
    let mut fine = offline.clone();
    let len = (plan.horizon() * m).min(fine.horizon());
    plan.upsample_into(m, 0, len, &mut fine, 0);
    let dynamics = task.dynamics();
    let n = task.nq();
    // The closed-loop rollout of `policy` on the task's model; its final tool
    // error (mm).
    let error_mm = |policy: &AffinePolicy| {
        let mut ws = dynamics.workspace();
        let (mut x, mut next, mut u) = (task.x0(), vec![0.0; 2 * n], vec![0.0; n]);
        for k in 0..task.steps {
            policy.control(k, &x, &mut u);
            dynamics.step(&mut ws, k, &x, &u, &mut next);
            std::mem::swap(&mut x, &mut next);
        }
        let mut data = wam_model::Data::new(&task.model);
        wam_model::forward_kinematics(&task.model, &mut data, &x[..n]);
        1e3 * wam_model::spatial::distance(data.tool_position(), task.target_position)
    };
    let (replayed, own) = (error_mm(&fine), error_mm(offline));
    let allowed = own + 1e3 * task.config.target.tolerance;
    if replayed.is_nan() || replayed > allowed {
        return Err(TaskError::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: format!(
                "the plan on the re-plan grid ({m}-tick knots, {} ms), run on the task's own {} ms grid, ends {replayed:.1} mm from the target, beyond the offline plan's {own:.1} mm plus the [target] tolerance: the grid is too coarse for this arm; use finer re-plan knots",
                1e3 * task.dt * m as f64,
                1e3 * task.dt
            ),
        });
    }
    Ok(())
}
