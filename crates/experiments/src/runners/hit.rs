//! Beyond reaching (the paper's outlook, Sec. V): hitting, the tool passing
//! the target at T with a given velocity, or a via point on the way (`[[via]]
//! velocity`) after which the arm brakes to rest at the target by T; the
//! plan's and the plant's velocity error at the hit (norm, speed, angle) and
//! position error, and the plant's largest limit excursion after the hit.

use super::*;
use crate::measures::TaskMeasures;

pub(super) fn hit(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| task | hit at [s] | target velocity [m/s] | plan: velocity error [m/s] | speed error [m/s] | angle [rad] | position error [mm] | plant: velocity error [m/s] | speed error [m/s] | angle [rad] | position error [mm] | plant: after the hit, largest limit excursion [rad / rad/s] | at rest at T [mm] | ILQG iterations | solve time [ms] | plan: limit excursion [rad / rad/s] |"
    );
    let _ = writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = String::from(
        "experiment,row,trial,seed,error_mm,velocity_error_m_s,speed_error_m_s,angle_rad\n",
    );
    let mut plans = vec![];
    for (tr, task) in &exp.tasks {
        let (r, solve_s) = solve(task, &tr.name);
        plans.push((tr.name.clone(), task, r.policy.clone()));
        let plant = check_rate(task, &exp.plant);
        let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
        let nan = ofc_costs::HitError {
            velocity: [f64::NAN; 3],
            error: f64::NAN,
            speed_error: f64::NAN,
            angle: f64::NAN,
        };
        // A hit at T (`[target] velocity`), or on the way: the first via point
        // with a velocity (`via_hit`), after which the arm brakes to rest at
        // the target by T.
        let via_hit = match task.config.target.velocity {
            Some(_) => None,
            None => task.via_points.iter().position(|v| v.velocity.is_some()),
        };
        let (hit_knot, v) = match via_hit {
            Some(i) => (
                task.via_points[i].knot,
                task.via_points[i].velocity.unwrap_or_default(),
            ),
            None => (
                task.steps,
                task.config.target.velocity.unwrap_or([f64::NAN; 3]),
            ),
        };
        // The plan's and each trial's velocity and position errors at the hit.
        let (plan, plan_position_mm) = match via_hit {
            Some(i) => (r.via_hits[i].unwrap_or(nan), r.via_errors_mm[i]),
            None => (r.hit.unwrap_or(nan), r.error_mm),
        };
        let rest = final_errors_mm(task, &eps);
        let measured: Vec<TaskMeasures> = eps.iter().map(|ep| TaskMeasures::of(task, ep)).collect();
        let (at_hit, err): (Vec<ofc_costs::HitError>, Vec<f64>) = match via_hit {
            Some(i) => (measured.iter())
                .map(|m| (m.via_hits[i].unwrap_or(nan), m.via_errors_mm[i]))
                .unzip(),
            None => (
                measured.iter().map(|m| m.hit.unwrap_or(nan)).collect(),
                rest.clone(),
            ),
        };
        let after = excursion_after(task, &eps, hit_knot);
        let col = |f: fn(&ofc_costs::HitError) -> f64| at_hit.iter().map(f).collect::<Vec<f64>>();
        let (ve, se, an) = (col(|h| h.error), col(|h| h.speed_error), col(|h| h.angle));
        let rest_cell = if hit_knot < task.steps {
            pm(&rest, 2)
        } else {
            "–".into()
        };
        let _ = writeln!(
            md,
            "| {} | {:.2} | ({:.2}, {:.2}, {:.2}) | {:.3} | {:+.3} | {:.3} | {:.2} | {} | {} | {} | {} | {} / {} | {rest_cell} | {} | {:.0} | {} / {} |",
            tr.name,
            hit_knot as f64 * task.dt,
            v[0],
            v[1],
            v[2],
            plan.error,
            plan.speed_error,
            plan.angle,
            plan_position_mm,
            pm(&ve, 3),
            pm(&se, 3),
            pm(&an, 3),
            pm(&err, 2),
            crate::console::num(after.0, 3),
            crate::console::num(after.1, 3),
            iteration_cell(&r),
            1e3 * solve_s,
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
        );
        for (i, (h, e)) in at_hit.iter().zip(&err).enumerate() {
            let _ = writeln!(
                csv,
                "{name},{},{},{},{e:.6},{:.6},{:.6},{:.6}",
                tr.name,
                i + 1,
                exp.config.seed + i as u64,
                h.error,
                h.speed_error,
                h.angle
            );
        }
        let mut put = |k: &str, v: f64| {
            sec.headline.insert(format!("{}.{k}", tr.name), v);
        };
        put("plan.velocity_error_m_s", plan.error);
        put("plan.angle_rad", plan.angle);
        put("plan_error_mm", plan_position_mm);
        put("after_hit_position_excursion_rad", after.0);
        put("after_hit_velocity_excursion_rad_s", after.1);
        if hit_knot < task.steps {
            put("rest_error_mm", mean_std(&rest).0);
        }
        put("velocity_error_m_s", mean_std(&ve).0);
        put("speed_error_m_s", mean_std(&se).0);
        put("angle_rad", mean_std(&an).0);
        put("error_mm", mean_std(&err).0);
        put("iterations", r.solution.iterations as f64);
        put("plan_position_violation_rad", r.max_position_violation);
        sec.files.push(policy_file(name, &tr.name, task, &r));
    }
    sec.files.push((csv_name(name), csv));
    md.push_str(&outlook::mpc_table(exp, trials, &plans, &mut sec));
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}

/// The largest excursion beyond the angle and the velocity limits (rad,
/// rad/s) over every trial from the tick after the hit to the trial's end
/// (the hold phase included): whether the arm brakes inside its limits.
fn excursion_after(task: &Task, eps: &[Episode], hit_knot: usize) -> (f64, f64) {
    let l = &task.limits;
    eps.iter().fold((0.0f64, 0.0f64), |(angle, speed), ep| {
        let from = ep.reach_start + hit_knot + 1;
        let (a, s) = ep.limit_violations_from(from, &l.q_min, &l.q_max, &l.qd_max);
        (angle.max(a), speed.max(s))
    })
}
