//! Beyond reaching (the paper's outlook, Sec. V): a reach around obstacles;
//! the plan's and the plant's smallest clearance between the arm's collision
//! spheres and the obstacles, against the same reach planned without them.

use super::*;

pub(super) fn obstacle(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| task | collision spheres | margin [mm] | without obstacles: plan clearance [mm] | plan: clearance [mm] | target error [mm] | plant: smallest clearance [mm] (mean, worst trial) | target error [mm] | ILQG iterations | solve time [ms] | plan: limit excursion [rad / rad/s] |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = String::from("experiment,row,trial,seed,error_mm,clearance_mm\n");
    let mut figure_panels = None;
    let mut plans = vec![];
    for (tr, task) in &exp.tasks {
        let Some(col) = &task.collisions else {
            unreachable!(
                "{}: an obstacle experiment's tasks are checked at load",
                tr.name
            );
        };
        let n = task.nq();
        let (r, solve_s) = solve(task, &tr.name);
        plans.push((tr.name.clone(), task, r.policy.clone()));
        // The same reach planned without the obstacles, measured against them.
        let plain = variant(task, |c| c.obstacle.clear());
        let (r0, _) = solve(&plain, &format!("{} without obstacles", tr.name));
        let plain_clearance = task
            .clearance(|k| &r0.solution.x(k)[..n], 0..=task.steps)
            .map_or(f64::NAN, |c| c.smallest_mm);
        let plan_clearance = r.clearance.map_or(f64::NAN, |c| c.smallest_mm);
        let plant = check_rate(task, &exp.plant);
        let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
        let clearances: Vec<f64> = eps
            .iter()
            .map(|ep| {
                task.clearance(
                    |i| &ep.state(ep.reach_start + i)[..n],
                    0..=ep.reach_end - ep.reach_start,
                )
                .map_or(f64::NAN, |c| c.smallest_mm)
            })
            .collect();
        let worst = clearances.iter().copied().fold(f64::INFINITY, f64::min);
        let err = final_errors_mm(task, &eps);
        let _ = writeln!(
            md,
            "| {} | {} | {:.0} | {:.1} | {:.2} | {:.2} | {} ({:.2}) | {} | {} | {:.0} | {} / {} |",
            tr.name,
            col.spheres().len(),
            1e3 * col.margin,
            plain_clearance,
            plan_clearance,
            r.error_mm,
            pm(&clearances, 2),
            worst,
            pm(&err, 2),
            iteration_cell(&r),
            1e3 * solve_s,
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
        );
        for (i, (e, c)) in err.iter().zip(&clearances).enumerate() {
            let _ = writeln!(
                csv,
                "{name},{},{},{},{e:.6},{c:.6}",
                tr.name,
                i + 1,
                exp.config.seed + i as u64,
            );
        }
        let mut put = |k: &str, v: f64| {
            sec.headline.insert(format!("{}.{k}", tr.name), v);
        };
        put("plain.clearance_mm", plain_clearance);
        put("plan.clearance_mm", plan_clearance);
        put("clearance_mm", mean_std(&clearances).0);
        put("clearance_worst_mm", worst);
        outlook::put_plan_figures(&mut sec, &tr.name, &r, mean_std(&err).0);
        if figure_panels.is_none() {
            let panels = crate::figures::tool_path_panels(task, r.policy.x_nominal(), &eps);
            figure_panels = Some(panels);
        }
        sec.files.push(policy_file(name, &tr.name, task, &r));
    }
    outlook::path_figure(
        exp,
        &mut sec,
        &mut md,
        figure_panels,
        "tool path around the obstacle (circle; plan dashed, plant trials solid; × target)",
        "tool path",
    );
    sec.files.push((csv_name(name), csv));
    md.push_str(&outlook::mpc_table(exp, trials, &plans, &mut sec));
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}
