//! What the "Beyond reaching" sections share: the MPC table (each row's
//! task re-planned from the measured state, its task file's `[mpc]` as
//! `ofc mpc` runs it, on the same plants and seeds as the fixed policy, with
//! the task's own measures), the plan's headline figures and the tool-path
//! figure.

use super::*;
use crate::measures::TaskMeasures;

/// The MPC table of a "Beyond reaching" section over `rows` (each row's name,
/// task and offline plan), `trials` trials each; its headline numbers go into
/// `sec` under `{row}.mpc.*`.
pub(super) fn mpc_table(
    exp: &Experiment,
    trials: usize,
    rows: &[(String, &Task, ilqg::AffinePolicy)],
    sec: &mut Section,
) -> String {
    let mut md = String::from(
        "\nUnder MPC (each task's `[mpc]` re-planning from the measured state, on the same plants and seeds; its re-plans apply from the tick after their measured compute time, so these figures move a little with the machine):\n\n\
         | task | target error [mm] | what the task is for | re-plan p50 / max [ms] |\n|---|---|---|---|\n",
    );
    for (name, task, policy) in rows {
        progress(&format!("{name}: MPC, {trials} trials"));
        let plant = check_rate(task, &exp.plant);
        let (mut err, mut measures) = (vec![], vec![]);
        let timing = crate::mpc::mpc_trials(
            task,
            policy,
            &plant,
            trials,
            exp.config.seed,
            &task.config.mpc,
            &mut |_, ep| {
                err.push(ep.final_error_mm(task.target_position));
                measures.push(TaskMeasures::of(task, ep));
            },
        );
        let timing = match timing {
            Ok(t) => t,
            Err(e) => {
                crate::console::warn(format_args!("{name}: MPC: {e}"));
                // No headline numbers: a claim on this row fails as missing.
                let _ = writeln!(md, "| {name} | failed: {e} | | |");
                continue;
            }
        };
        let mut put = |k: &str, v: f64| {
            sec.headline.insert(format!("{name}.mpc.{k}"), v);
        };
        put("error_mm", mean_std(&err).0);
        let mut what = vec![];
        for i in 0..task.via_points.len() {
            let e: Vec<f64> = measures.iter().map(|m| m.via_errors_mm[i]).collect();
            put(&format!("via{i}_mm"), mean_std(&e).0);
            what.push(format!("via {} {} mm", i + 1, pm(&e, 2)));
        }
        if crate::measures::hits(task) {
            let v: Vec<f64> = measures
                .iter()
                .filter_map(|m| m.the_hit().map(|h| h.error))
                .collect();
            let a: Vec<f64> = measures
                .iter()
                .filter_map(|m| m.the_hit().map(|h| h.angle))
                .collect();
            put("hit_velocity_error_m_s", mean_std(&v).0);
            what.push(format!(
                "hit velocity error {} m/s, {} rad",
                pm(&v, 3),
                pm(&a, 3)
            ));
        }
        if task.throw().is_some() {
            let l: Vec<f64> = measures
                .iter()
                .filter_map(|m| m.throw.map(|t| t.error_mm))
                .collect();
            put("landing_error_mm", mean_std(&l).0);
            what.push(format!("lands {} mm off", pm(&l, 1)));
        }
        if task.collisions.is_some() {
            let c: Vec<f64> = measures
                .iter()
                .filter_map(|m| m.clearance.map(|c| c.smallest_mm))
                .collect();
            let worst = c.iter().copied().fold(f64::INFINITY, f64::min);
            put("clearance_worst_mm", worst);
            what.push(format!("clearance {} mm (worst {worst:.2})", pm(&c, 2)));
        }
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {:.2} / {:.2} |",
            pm(&err, 2),
            what.join("; "),
            1e3 * timing.quantile(0.5),
            1e3 * timing.quantile(1.0),
        );
    }
    md
}

/// The headline figures of a row's plan and plant (`error_mm`: the plant's
/// mean target error at the end of the reach).
pub(super) fn put_plan_figures(sec: &mut Section, row: &str, r: &ReachResult, error_mm: f64) {
    let mut put = |k: &str, v: f64| {
        sec.headline.insert(format!("{row}.{k}"), v);
    };
    put("plan_error_mm", r.error_mm);
    put("error_mm", error_mm);
    put("iterations", r.solution.iterations as f64);
    if let Some(c) = r.coarse {
        put("coarse_iterations", c.iterations as f64);
    }
    put("plan_position_violation_rad", r.max_position_violation);
    put("plan_velocity_violation_rad_s", r.max_velocity_violation);
}

/// The section's tool-path figure (`{name}_path.svg`) from its first row's
/// panels, titled `"{row}: {what}"`, and its Markdown line with `alt`.
pub(super) fn path_figure(
    exp: &Experiment,
    sec: &mut Section,
    md: &mut String,
    panels: Option<Vec<(String, Vec<Series>)>>,
    what: &str,
    alt: &str,
) {
    let Some(panels) = panels else {
        return;
    };
    let name = &exp.config.name;
    let (tr, _) = first_task(exp);
    sec.files.push((
        figure_name(name, "path"),
        line_panels(&format!("{}: {what}", tr.name), "x [m]", &panels),
    ));
    let _ = writeln!(md, "\n![{alt}]({})", figure_name(name, "path"));
}
