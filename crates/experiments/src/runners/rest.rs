//! MPC at rest (issue #28): does a re-planned reach end at rest, and does the
//! receding hold after it keep the arm there — tool on the target, inside the
//! limits, no joint turning — on a plant heavier than the model? Beside it,
//! the fixed policy and then gravity compensation, on the same plants.

use super::*;

/// What one controller's trials measure.
#[derive(Default)]
struct Measures {
    error_t: Vec<f64>,
    speed_t: Vec<f64>,
    error_end: Vec<f64>,
    speed_end: Vec<f64>,
    speed_end_now: Vec<f64>,
    violation: Vec<f64>,
}

impl Measures {
    fn add(&mut self, task: &Task, ep: &Episode) {
        let last = ep.samples() - 1;
        let l = &task.limits;
        self.error_t.push(ep.final_error_mm(task.target_position));
        self.speed_t.push(ep.largest_joint_speed(ep.reach_end));
        self.error_end.push(ep.end_error_mm(task.target_position));
        self.speed_end.push(ep.end_joint_speed());
        self.speed_end_now.push(ep.largest_joint_speed(last));
        let (angle, _) = ep.limit_violations_from(ep.reach_end, &l.q_min, &l.q_max, &l.qd_max);
        self.violation.push(angle);
    }

    /// Means over the trials, and the worst trial's speed at T and at the
    /// end of the hold and its violation ("every trial").
    fn cells(&self) -> [f64; 7] {
        let max = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(*x));
        [
            mean_std(&self.error_t).0,
            mean_std(&self.speed_t).0,
            max(&self.speed_t),
            mean_std(&self.error_end).0,
            max(&self.speed_end),
            max(&self.speed_end_now),
            max(&self.violation),
        ]
    }
}

pub(super) fn rest(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let rc = &exp.config.robustness;
    let seed = exp.config.seed;
    let mut md = String::new();
    let (_, t0) = first_task(exp);
    let _ = writeln!(
        md,
        "{trials} trials per row. MPC: re-planned {}; \
         the hold's posture weight {} in the tool task's null space and damping {} (`[mpc]`, docs/plant-sim.md). \
         Speeds are the largest joint's (rad/s). At T: the mean over the trials and the worst trial (the \
         paper's plans stop the wrist from 3-4 rad/s within the last 20 ms, so the speed at T moves with the \
         tick at which each re-plan applies). At the end of the hold: the worst trial's mean over the last {} ms, \
         and beside it its last period's (the plant's torque noise makes the WAM7's light last joint jitter by \
         about 0.2 rad/s from one period to the next). Violation: the largest joint-angle limit violation (rad) \
         during the hold, over the trials.\n",
        rc.mpc.describe(t0.steps, t0.dt),
        rc.mpc.hold_posture_weight,
        rc.mpc.hold_damping_weight,
        (1e3 * plant_sim::REST_WINDOW_S).round(),
    );
    let _ = writeln!(
        md,
        "| target | plant | controller | error at T [mm] | speed at T | (worst trial) | error after the hold [mm] | speed at its end (mean) | (last period) | violation |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for (tr, task) in &exp.tasks {
        let (r, _) = solve(task, &tr.name);
        for (label, plant) in &exp.plants {
            let plant = check_rate(task, plant);
            let hold_s = plant.hold_after;
            let mut mpc = Measures::default();
            let run = crate::mpc::mpc_trials(
                task,
                &r.policy,
                &plant,
                trials,
                seed,
                &rc.mpc,
                &mut |_, ep| mpc.add(task, ep),
            );
            let mut fixed = Measures::default();
            for ep in run_policy(task, &plant, trials, seed, &r.policy) {
                fixed.add(task, &ep);
            }
            let rows: [(&str, &Measures, bool); 2] = [
                ("MPC", &mpc, run.is_ok()),
                ("fixed policy, then gravity compensation", &fixed, true),
            ];
            for (controller, m, ok) in rows {
                if !ok {
                    let _ = writeln!(
                        md,
                        "| {} | {label} | {controller} | failed | | | | | |",
                        tr.name
                    );
                    continue;
                }
                let c = m.cells();
                let _ = writeln!(
                    md,
                    "| {} | {label}, {hold_s} s hold | {controller} | {:.2} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} |",
                    tr.name, c[0], c[1], c[2], c[3], c[4], c[5], c[6]
                );
                let key = |what: &str| {
                    format!(
                        "{}.{}.{}.{what}",
                        slug(&tr.name),
                        slug(controller.split(',').next().unwrap_or(controller)),
                        slug(label)
                    )
                };
                for (what, v) in [
                    ("error_at_t_mm", c[0]),
                    ("speed_at_t", c[1]),
                    ("speed_at_t_worst", c[2]),
                    ("error_after_hold_mm", c[3]),
                    ("speed_after_hold", c[4]),
                    ("violation_in_hold", c[6]),
                ] {
                    sec.headline.insert(key(what), v);
                }
            }
            if let Err(e) = run {
                crate::console::warn(format_args!("{}: MPC on {label}: {e}", tr.name));
            }
        }
    }
    sec.markdown = md;
    sec
}
