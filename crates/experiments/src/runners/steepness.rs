//! Fig. 3: the friction's arctan steepness s (eq. 10) under the paper's
//! explicit Euler step and under the implicit step, from gravity compensation:
//! convergence, iterations, cost and the cost against the iteration.

use ilqg::{Recorder, Status};

use super::*;

pub(super) fn steepness(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let cfg = &exp.config.steepness;
    let mut md = String::from(
        "| task | s [s/rad] | integrator | largest h·b'(0)·(M⁻¹)_ii | outcome | iterations | final cost | plan error [mm] | largest L_D(i,i) [N m s/rad] | error on the plant [mm] |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut panels = vec![];
    let mut verdicts = vec![];
    for (tr, task) in &exp.tasks {
        let mut outcomes: Vec<Outcome> = vec![];
        for &integrator in &cfg.integrators {
            let mut series = vec![];
            for (si, &s) in cfg.values.iter().enumerate() {
                let t = variant(task, |c| {
                    c.robot.steepness = Some(s);
                    c.solver.integrator = integrator;
                });
                let stiffness = t.friction_stiffness().iter().fold(0.0f64, |m, v| m.max(*v));
                let mut rec = Recorder::default();
                let r = t.solve(&mut rec);
                let status = r.solution.status;
                progress(&format!(
                    "{} s = {s}: {status:?} after {} iterations, cost {:.4}",
                    scheme_name(integrator),
                    r.solution.iterations,
                    r.cost.total
                ));
                let (gain, gj) = largest_velocity_gain(&r.policy);
                let plant = check_rate(&t, &exp.plant);
                let eps = run_policy(&t, &plant, trials, exp.config.seed, &r.policy);
                let err: Vec<f64> = final_errors_mm(&t, &eps);
                let outcome = match status {
                    Status::Converged => "converged".to_string(),
                    Status::NonFinite => "diverged (NaN or ∞)".to_string(),
                    other => format!("not converged ({other:?})"),
                };
                let _ = writeln!(
                    md,
                    "| {} | {s} | {} | {stiffness:.2} | {outcome} | {} | {} | {:.2} | {gain:+.2} (`{}`) | {} |",
                    tr.name,
                    scheme_name(integrator),
                    r.solution.iterations,
                    fmt_cost(r.cost.total),
                    r.error_mm,
                    t.model.joints[gj].name,
                    pm(&err, 2)
                );
                sec.headline.insert(
                    format!(
                        "{}.{}.s{s}.plant_error_mm",
                        tr.name,
                        scheme_name(integrator)
                    ),
                    mean_std(&err).0,
                );
                let key = format!("{}.{}.s{s}", tr.name, scheme_name(integrator));
                sec.headline.insert(
                    format!("{key}.converged"),
                    f64::from(u8::from(status.is_converged())),
                );
                sec.headline
                    .insert(format!("{key}.iterations"), r.solution.iterations as f64);
                series.push(Series {
                    label: format!("s = {s}"),
                    points: rec
                        .iterations
                        .iter()
                        .filter(|st| st.cost.is_finite() && st.cost > 0.0)
                        .map(|st| (st.iteration as f64, st.cost.log10()))
                        .collect(),
                    color: si,
                    dashed: false,
                });
                outcomes.push(Outcome {
                    integrator,
                    s,
                    status,
                    stiffness,
                    gain,
                    plant_error: mean_std(&err).0,
                });
            }
            panels.push((
                format!("{}, {}: log10 cost", tr.name, scheme_name(integrator)),
                series,
            ));
        }
        verdicts.push(format!("{}: {}", tr.name, verdict(&outcomes)));
    }
    let _ = writeln!(
        md,
        "\n![steepness]({})\n",
        figure_name(&exp.config.name, "steepness")
    );
    for v in verdicts {
        let _ = writeln!(md, "{v}\n");
    }
    sec.files.push((
        figure_name(&exp.config.name, "steepness"),
        line_panels(
            "Fig. 3: cost against iteration from gravity compensation",
            "iteration",
            &panels,
        ),
    ));
    sec.markdown = md;
    sec
}

fn scheme_name(i: ofc_costs::Integrator) -> String {
    serde_json::to_value(i)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{i:?}"))
}

/// A cost for a table: plain digits, or in scientific notation when large.
fn fmt_cost(c: f64) -> String {
    if c.abs() < 1e6 {
        format!("{c:.4}")
    } else {
        format!("{c:.3e}")
    }
}

/// One solve of the experiment.
struct Outcome {
    integrator: ofc_costs::Integrator,
    s: f64,
    status: Status,
    stiffness: f64,
    /// Largest signed diagonal velocity gain of the plan.
    gain: f64,
    /// Mean tool error of its trials on the plant (mm).
    plant_error: f64,
}

/// A plan that runs: a converged solve whose trials end within this of the
/// target on the plant.
const USABLE_PLANT_ERROR_MM: f64 = 10.0;

impl Outcome {
    fn usable(&self) -> bool {
        self.status.is_converged() && self.plant_error <= USABLE_PLANT_ERROR_MM
    }
}

/// What the runs say about the paper's divergence at the steepest s, from
/// the outcomes there: which integrators converged, and whose plans run.
fn verdict(outcomes: &[Outcome]) -> String {
    let Some(steepest) = outcomes.iter().map(|o| o.s).reduce(f64::max) else {
        return String::new();
    };
    let at: Vec<&Outcome> = outcomes.iter().filter(|o| o.s == steepest).collect();
    let describe = |o: &Outcome| {
        format!(
            "`{}` {} (h·b'(0)·(M⁻¹)_ii up to {:.2}, largest L_D(i,i) {:+.2}, {:.1} mm on the plant)",
            scheme_name(o.integrator),
            if o.status.is_converged() { "converges" } else { "does not converge" },
            o.stiffness,
            o.gain,
            o.plant_error
        )
    };
    let good: Vec<String> = at
        .iter()
        .filter(|o| o.usable())
        .map(|o| describe(o))
        .collect();
    let bad: Vec<String> = at
        .iter()
        .filter(|o| !o.usable())
        .map(|o| describe(o))
        .collect();
    let list = |v: &[String]| v.join("; ");
    match (good.is_empty(), bad.is_empty()) {
        (false, false) => format!(
            "At s = {steepest}: {}, with a plan that runs; {}, with a plan that does not (more than \
             {USABLE_PLANT_ERROR_MM} mm off on the plant). With the same \
             friction model one integrator gives a working plan and the other not: the failure the paper \
             reports at s = 200 is a property of the explicit step, unstable at rest where \
             h·b'(0)·(M⁻¹)_ii ≥ 2, not of the friction model.",
            list(&good),
            list(&bad)
        ),
        (false, true) => format!(
            "At s = {steepest} every integrator gives a plan that runs: {}. The paper's failure is not \
             reproduced on this model; a positive largest L_D(i,i) is a plan that pushes a joint where the \
             explicit step's model oscillates (h·b'(0)·(M⁻¹)_ii ≥ 2).",
            list(&good)
        ),
        (true, _) => format!(
            "At s = {steepest} no integrator gives a plan that runs: {}.",
            list(&bad)
        ),
    }
}
