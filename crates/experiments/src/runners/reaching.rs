//! Tables II and III: ILQG reaches on the plant, error and energy per target.

use super::*;

pub(super) fn reaching(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(md, "| target | error [mm] ours | error [mm] paper | energy [N·m] ours | energy [N·m] paper | ILQG iterations ours | paper | solve time [ms] | ms / iteration | plan: limit excursion [rad / rad/s] | plan error [mm] | largest \\|q − q̄\\| on the plant [rad] | largest L_D(i,i) [N m s/rad] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = CSV_HEADER.to_string();
    let mut limits = vec![];
    let mut spreads = vec![];
    let mut kkt_rows = vec![];
    for (tr, task) in &exp.tasks {
        let (r, solve_s) = solve(task, &tr.name);
        limits.push(format!("{}: {}", tr.name, plan_limits(task, &r)));
        let plant = check_rate(task, &exp.plant);
        let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
        let err: Vec<f64> = final_errors_mm(task, &eps);
        let en: Vec<f64> = eps.iter().map(Episode::energy).collect();
        let (excursion, ej) = largest_excursion(task, &r, &eps);
        let (gain, gj) = largest_velocity_gain(&r.policy);
        let joint = |j: usize| task.model.joints[j].name.as_str();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.2} | {} / {} | {:.2} | {excursion:.3} (`{}`) | {gain:+.2} (`{}`) |",
            tr.name,
            pm(&err, 3),
            paper_pm(&tr.paper, "error_mm", 3),
            pm(&en, 0),
            paper_pm(&tr.paper, "energy", 0),
            iteration_cell(&r),
            tr.paper
                .get("iterations")
                .map_or("–".into(), |v| format!("{v:.0}")),
            1e3 * solve_s,
            ms_per_iteration(&r, solve_s),
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
            r.error_mm,
            joint(ej),
            joint(gj)
        );
        sec.headline
            .insert(format!("{}.largest_excursion_rad", tr.name), excursion);
        sec.headline.insert(
            format!("{}.plan_position_violation_rad", tr.name),
            r.max_position_violation,
        );
        sec.headline.insert(
            format!("{}.plan_velocity_violation_rad_s", tr.name),
            r.max_velocity_violation,
        );
        sec.headline
            .insert(format!("{}.largest_velocity_gain", tr.name), gain);
        csv.push_str(&csv_trials(name, &tr.name, &eps, task, exp.config.seed));
        let (me, _) = mean_std(&err);
        let (mn, _) = mean_std(&en);
        sec.headline.insert(format!("{}.error_mm", tr.name), me);
        sec.headline.insert(format!("{}.energy", tr.name), mn);
        sec.headline.insert(
            format!("{}.iterations", tr.name),
            r.solution.iterations as f64,
        );
        if let Some(c) = r.coarse {
            sec.headline.insert(
                format!("{}.coarse_iterations", tr.name),
                c.iterations as f64,
            );
        }
        sec.files.push(policy_file(name, &tr.name, task, &r));
        if exp.config.reaching.perturbed_starts > 0 {
            let first = spread::Draw::of(&r, &err, excursion);
            spreads.push(spread::measure(
                exp, &tr.name, task, &plant, trials, first, &mut sec,
            ));
        }
        if kkt_rule::applies(task) {
            kkt_rows.push(kkt_rule::measure(
                exp,
                &tr.name,
                task,
                &plant,
                trials,
                (&r, solve_s),
                &mut sec,
            ));
        }
    }
    sec.files.push((csv_name(name), csv));
    // Computed comparison with the paper, row by row.
    let mut ratios = vec![];
    for (tr, _) in &exp.tasks {
        if let (Some(pe), Some(pn)) = (tr.paper.get("error_mm"), tr.paper.get("energy")) {
            let e = sec.headline[&format!("{}.error_mm", tr.name)];
            let n = sec.headline[&format!("{}.energy", tr.name)];
            ratios.push(format!(
                "{}: error {:.2}×, energy {:.2}×",
                tr.name,
                e / pe,
                n / pn
            ));
        }
    }
    if !ratios.is_empty() {
        let _ = writeln!(md, "\nOurs / paper: {}.", ratios.join("; "));
    }
    let _ = writeln!(
        md,
        "\nJoint limits along the plans (soft barriers, eq. 14, except the rows 'hard limits'): {}.",
        limits.join("; ")
    );
    md.push_str(&spread::table(exp, trials, &spreads));
    md.push_str(&kkt_rule::table(&kkt_rows, trials));
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}
