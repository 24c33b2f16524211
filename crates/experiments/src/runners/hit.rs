//! Beyond reaching (the paper's outlook, Sec. V): hitting, the tool passing
//! the target at T with a given velocity; the plan's and the plant's velocity
//! error at T (norm, speed, angle) and position error.

use super::*;

pub(super) fn hit(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| task | target velocity [m/s] | plan: velocity error [m/s] | speed error [m/s] | angle [rad] | position error [mm] | plant: velocity error [m/s] | speed error [m/s] | angle [rad] | position error [mm] | ILQG iterations | solve time [ms] | plan: limit excursion [rad / rad/s] |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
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
        let plan = r.hit.unwrap_or(nan);
        let at_t: Vec<ofc_costs::HitError> = eps
            .iter()
            .map(|ep| task.hit_error(ep.state(ep.reach_end)).unwrap_or(nan))
            .collect();
        let err = final_errors_mm(task, &eps);
        let col = |f: fn(&ofc_costs::HitError) -> f64| at_t.iter().map(f).collect::<Vec<f64>>();
        let (ve, se, an) = (col(|h| h.error), col(|h| h.speed_error), col(|h| h.angle));
        let v = task.config.target.velocity.unwrap_or([f64::NAN; 3]);
        let _ = writeln!(
            md,
            "| {} | ({:.2}, {:.2}, {:.2}) | {:.3} | {:+.3} | {:.3} | {:.2} | {} | {} | {} | {} | {} | {:.0} | {} / {} |",
            tr.name,
            v[0],
            v[1],
            v[2],
            plan.error,
            plan.speed_error,
            plan.angle,
            r.error_mm,
            pm(&ve, 3),
            pm(&se, 3),
            pm(&an, 3),
            pm(&err, 2),
            iteration_cell(&r),
            1e3 * solve_s,
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
        );
        for (i, (h, e)) in at_t.iter().zip(&err).enumerate() {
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
        put("plan_error_mm", r.error_mm);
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
