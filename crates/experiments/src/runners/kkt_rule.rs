//! Tables II–IV's rows under the paper's stopping rule, solved again with the
//! KKT rule of new tasks (issue #24): where that rule would have stopped, at
//! what cost, and how that plan does on the plant.

use super::*;

/// One row solved with the KKT rule.
pub(super) struct KktRow {
    name: String,
    paper_rule_iterations: usize,
    paper_rule_s: f64,
    iterations: usize,
    time_s: f64,
    cost_gap: f64,
    plan_error_mm: f64,
    plant_error_mm: Vec<f64>,
    converged: bool,
}

/// Whether a row's task stops on the paper's rule (the others need no
/// second solve: they stop on the KKT rule already).
pub(super) fn applies(task: &Task) -> bool {
    task.settings.stopping == ilqg::Stopping::CostChange
}

/// The row's task solved again with [`ilqg::Stopping::Kkt`] at the
/// tolerance of new tasks, run on the plant for the row's trials; its
/// headline figures go into `sec` as `<row>.kkt_rule.*`.
pub(super) fn measure(
    exp: &Experiment,
    row: &str,
    task: &Task,
    plant: &PlantConfig,
    trials: usize,
    paper_rule: (&ReachResult, f64),
    sec: &mut Section,
) -> KktRow {
    let tol = ofc_costs::task_settings(task.config.solver.integrator, ofc_costs::LimitsMode::Hard)
        .tol_stationarity;
    let kkt = task
        .variant(|c| {
            let s = c.settings_mut();
            s.stopping = ilqg::Stopping::Kkt;
            s.tol_stationarity = tol;
        })
        .expect("the same task with another stopping rule");
    let (r, s) = solve(&kkt, &format!("{row}, KKT rule"));
    let eps = run_policy(&kkt, plant, trials, exp.config.seed, &r.policy);
    let err = final_errors_mm(&kkt, &eps);
    let (paper, paper_s) = paper_rule;
    let out = KktRow {
        name: row.to_string(),
        paper_rule_iterations: paper.solution.iterations,
        paper_rule_s: paper_s,
        iterations: r.solution.iterations,
        time_s: s,
        cost_gap: (r.cost.total - paper.cost.total) / paper.cost.total.abs(),
        plan_error_mm: r.error_mm,
        plant_error_mm: err,
        converged: r.solution.status.is_converged(),
    };
    let (plant_mean, _) = mean_std(&out.plant_error_mm);
    for (key, v) in [
        ("iterations", out.iterations as f64),
        ("cost_gap", out.cost_gap),
        ("plan_error_mm", out.plan_error_mm),
        ("plant_error_mm", plant_mean),
    ] {
        sec.headline.insert(format!("{row}.kkt_rule.{key}"), v);
    }
    out
}

/// The table of every measured row (empty without rows).
pub(super) fn table(rows: &[KktRow], trials: usize) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut md = String::new();
    let tol = ofc_costs::task_settings(
        ofc_costs::Integrator::ImplicitEuler,
        ofc_costs::LimitsMode::Hard,
    )
    .tol_stationarity;
    let _ = writeln!(
        md,
        "\nThe rows that stop on the paper's rule (a relative cost change), solved again from the same start with the KKT rule of new tasks (`[solver.settings] stopping = \"kkt\"`, the model's decrease within {tol:e} of the cost, docs/ofc-costs.md): where that rule stops, the cost it stops at against the paper's rule's, and its plan on the plant ({trials} trials).\n"
    );
    let _ = writeln!(
        md,
        "| row | paper's rule: iterations | time [ms] | KKT rule: iterations | time [ms] | cost against the paper's rule | plan error [mm] | error on the plant [mm] |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.0} | {}{} | {:.0} | {:+.3} % | {:.2} | {} |",
            r.name,
            r.paper_rule_iterations,
            1e3 * r.paper_rule_s,
            r.iterations,
            if r.converged { "" } else { " (not converged)" },
            1e3 * r.time_s,
            100.0 * r.cost_gap,
            r.plan_error_mm,
            pm(&r.plant_error_mm, 2)
        );
    }
    md
}
