//! Beyond reaching (the paper's outlook, Sec. V): throwing, an object let go
//! at the release knot flies ballistically to a landing point; the plan's and
//! the plant's landing error (from each trial's own release state), the
//! follow-through's rest at T, and a tool-path figure with the flights.

use super::*;

pub(super) fn throw(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| task | release [s] | landing [m] | plan: release speed [m/s] | landing error [mm] | plant: release speed [m/s] | landing error [mm] | rest error at T [mm] plan / plant | final speed [rad/s] plant | ILQG iterations | solve time [ms] | plan: limit excursion [rad / rad/s] |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = String::from(
        "experiment,row,trial,seed,landing_error_mm,release_speed_m_s,rest_error_mm\n",
    );
    let mut figure_panels = None;
    let mut plans = vec![];
    for (tr, task) in &exp.tasks {
        let Some(th) = task.throw() else {
            unreachable!(
                "{}: a throw experiment's tasks are checked at load",
                tr.name
            );
        };
        let (r, solve_s) = solve(task, &tr.name);
        plans.push((tr.name.clone(), task, r.policy.clone()));
        let plant = check_rate(task, &exp.plant);
        let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
        let at_release: Vec<ofc_costs::ThrowError> = eps
            .iter()
            .filter_map(|ep| task.throw_error(ep.state(ep.reach_start + th.knot)))
            .collect();
        let speed = |e: &ofc_costs::ThrowError| norm(e.release_velocity);
        let landing_err: Vec<f64> = at_release.iter().map(|e| e.error_mm).collect();
        let speeds: Vec<f64> = at_release.iter().map(speed).collect();
        let rest = final_errors_mm(task, &eps);
        let final_speed: Vec<f64> = eps.iter().map(Episode::final_velocity).collect();
        let plan = r.throw.expect("a throw task's plan reports its throw");
        let _ = writeln!(
            md,
            "| {} | {:.3} | ({:.2}, {:.2}, {:.2}) | {:.3} | {:.1} | {} | {} | {:.2} / {} | {} | {} | {:.0} | {} / {} |",
            tr.name,
            th.knot as f64 * task.dt,
            th.landing[0],
            th.landing[1],
            th.landing[2],
            speed(&plan),
            plan.error_mm,
            pm(&speeds, 3),
            pm(&landing_err, 1),
            r.error_mm,
            pm(&rest, 2),
            pm(&final_speed, 3),
            iteration_cell(&r),
            1e3 * solve_s,
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
        );
        for (i, ((e, s), q)) in landing_err.iter().zip(&speeds).zip(&rest).enumerate() {
            let _ = writeln!(
                csv,
                "{name},{},{},{},{e:.6},{s:.6},{q:.6}",
                tr.name,
                i + 1,
                exp.config.seed + i as u64,
            );
        }
        let mut put = |k: &str, v: f64| {
            sec.headline.insert(format!("{}.{k}", tr.name), v);
        };
        put("plan.landing_error_mm", plan.error_mm);
        put("landing_error_mm", mean_std(&landing_err).0);
        put(
            "landing_error_max_mm",
            landing_err.iter().fold(0.0, |a, &b| a.max(b)),
        );
        outlook::put_plan_figures(&mut sec, &tr.name, &r, mean_std(&rest).0);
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
        "tool path and flight (plan dashed, plant trials solid; × target and landing point)",
        "tool path and flight",
    );
    sec.files.push((csv_name(name), csv));
    md.push_str(&outlook::mpc_table(exp, trials, &plans, &mut sec));
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
