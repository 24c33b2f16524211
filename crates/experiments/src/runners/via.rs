//! Beyond reaching (the paper's outlook, Sec. V): via-point tasks, the tool
//! passing given points at given times on its way to the target; the plan's
//! and the plant's distance at each point, and a tool-path figure.

use super::*;

pub(super) fn via(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| task | point | t [s] | position [m] | plan: distance [mm] | plant: distance [mm] | tolerance [mm] |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    let mut summary = String::from(
        "\n| task | target error [mm] plan | plant | energy [N·m] | ILQG iterations | solve time [ms] | plan: limit excursion [rad / rad/s] |\n|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from("experiment,row,trial,seed,error_mm,energy_Nm");
    let most = exp
        .tasks
        .iter()
        .map(|(_, t)| t.via_points.len())
        .max()
        .unwrap_or(0);
    for i in 0..most {
        let _ = write!(csv, ",via{i}_mm");
    }
    csv.push('\n');
    let mut figure_panels = None;
    let mut plans = vec![];
    for (tr, task) in &exp.tasks {
        let (r, solve_s) = solve(task, &tr.name);
        plans.push((tr.name.clone(), task, r.policy.clone()));
        let plant = check_rate(task, &exp.plant);
        let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
        let n = task.nq();
        // Each trial's distance at each via point's time.
        let plant_via: Vec<Vec<f64>> = eps
            .iter()
            .map(|ep| task.via_errors_mm(|k| &ep.state(ep.reach_start + k)[..n]))
            .collect();
        let err = final_errors_mm(task, &eps);
        let en: Vec<f64> = eps.iter().map(Episode::energy).collect();
        for (i, v) in task.via_points.iter().enumerate() {
            let at: Vec<f64> = plant_via.iter().map(|e| e[i]).collect();
            let _ = writeln!(
                md,
                "| {} | {i} | {:.3} | ({:.3}, {:.3}, {:.3}) | {:.2} | {} | {:.1} |",
                tr.name,
                v.knot as f64 * task.dt,
                v.position[0],
                v.position[1],
                v.position[2],
                r.via_errors_mm[i],
                pm(&at, 2),
                1e3 * v.tolerance
            );
            sec.headline
                .insert(format!("{}.via{i}.plan_mm", tr.name), r.via_errors_mm[i]);
            sec.headline
                .insert(format!("{}.via{i}.plant_mm", tr.name), mean_std(&at).0);
        }
        let _ = writeln!(
            summary,
            "| {} | {:.2} | {} | {} | {} | {:.0} | {} / {} |",
            tr.name,
            r.error_mm,
            pm(&err, 2),
            pm(&en, 0),
            iteration_cell(&r),
            1e3 * solve_s,
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
        );
        for (i, ((e, energy), at)) in err.iter().zip(&en).zip(&plant_via).enumerate() {
            let _ = write!(
                csv,
                "{name},{},{},{},{e:.6},{energy:.3}",
                tr.name,
                i + 1,
                exp.config.seed + i as u64,
            );
            for d in at {
                let _ = write!(csv, ",{d:.6}");
            }
            csv.push('\n');
        }
        sec.headline
            .insert(format!("{}.plan_error_mm", tr.name), r.error_mm);
        sec.headline
            .insert(format!("{}.error_mm", tr.name), mean_std(&err).0);
        sec.headline
            .insert(format!("{}.energy", tr.name), mean_std(&en).0);
        sec.headline.insert(
            format!("{}.iterations", tr.name),
            r.solution.iterations as f64,
        );
        sec.headline.insert(
            format!("{}.plan_position_violation_rad", tr.name),
            r.max_position_violation,
        );
        if figure_panels.is_none() {
            figure_panels = Some(crate::figures::tool_path_panels(
                task,
                r.policy.x_nominal(),
                &eps,
            ));
        }
        sec.files.push(policy_file(name, &tr.name, task, &r));
    }
    md.push_str(&summary);
    outlook::path_figure(
        exp,
        &mut sec,
        &mut md,
        figure_panels,
        "tool path (plan dashed, plant trials solid; + via points, × target)",
        "tool path",
    );
    sec.files.push((csv_name(name), csv));
    md.push_str(&outlook::mpc_table(exp, trials, &plans, &mut sec));
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}
