//! Sec. IV-C: iterations and time, coarse to fine, finite differences against analytic derivatives.

use super::*;

pub(super) fn computation(exp: &Experiment) -> Section {
    let mut sec = Section::default();
    let cc = &exp.config.computation;
    let mut md = String::from(
        "| task | method | iterations | time [ms] | ms / iteration | linearise ms / iteration | final cost |\n|---|---|---|---|---|---|---|\n",
    );
    let mut stiffness = vec![];
    for (tr, task) in &exp.tasks {
        let row = |md: &mut String, label: &str, r: &ReachResult| {
            let s = &r.solution;
            let it = s.iterations.max(1) as f64;
            let _ = writeln!(
                md,
                "| {} | {label} | {} | {:.0} | {:.2} | {:.3} | {:.4} |",
                tr.name,
                s.iterations,
                1e3 * s.timings.total_s,
                1e3 * s.timings.total_s / it,
                1e3 * s.timings.linearize_s / it,
                r.cost.total
            );
        };
        let (cold, _) = solve(task, &format!("{} cold", tr.name));
        row(
            &mut md,
            "from gravity compensation, dt = 0.002, analytic",
            &cold,
        );
        // Coarse to fine (Sec. IV-C): dt = T/coarse, resample, refine.
        let coarse_task = variant(task, |c| c.horizon.steps = cc.coarse_steps);
        let stiffest = |t: &Task| {
            let s = t.friction_stiffness();
            let j = (0..s.len())
                .max_by(|&a, &b| s[a].total_cmp(&s[b]))
                .unwrap_or(0);
            format!(
                "{:.2} at dt = {:.3} (`{}`; stable from {} sub-steps)",
                s.get(j).copied().unwrap_or(0.0),
                t.dt,
                t.model.joints[j].name,
                t.stable_substeps()
            )
        };
        stiffness.push(format!(
            "{}: {}, {}",
            tr.name,
            stiffest(task),
            stiffest(&coarse_task)
        ));
        let t0 = Instant::now();
        let (coarse, _) = solve(&coarse_task, &format!("{} coarse", tr.name));
        let mut guess = vec![0.0; task.steps * task.nq()];
        ilqg::resample_controls(
            coarse.solution.u_nominal(),
            task.nq(),
            coarse_task.dt,
            task.dt,
            task.steps,
            ilqg::Interpolation::ZeroOrderHold,
            &mut guess,
        );
        let problem = task.problem();
        let mut solver =
            ilqg::Solver::new(&problem, task.settings.clone()).expect("valid settings");
        let fine = solver
            .solve(&problem, &guess, &mut ())
            .expect("valid guess")
            .clone();
        let total = t0.elapsed().as_secs_f64();
        let fine = task.report(&problem, fine);
        row(
            &mut md,
            &format!(
                "coarse dt = {:.3}: {} iterations, then",
                coarse_task.dt, coarse.solution.iterations
            ),
            &coarse,
        );
        row(
            &mut md,
            "refinement at dt = 0.002 from the resampled coarse solution",
            &fine,
        );
        let _ = writeln!(
            md,
            "| {} | coarse to fine, total | {} | {:.0} | | | |",
            tr.name,
            coarse.solution.iterations + fine.solution.iterations,
            1e3 * total
        );
        sec.headline.insert(
            format!("{}.refinement_iterations", tr.name),
            fine.solution.iterations as f64,
        );
        sec.headline.insert(
            format!("{}.cold_iterations", tr.name),
            cold.solution.iterations as f64,
        );
        // Finite differences (the paper's choice) vs analytic derivatives, like for
        // like: the same capped number of iterations from the same start (the early
        // iterations need more line-search trials than the average of a whole
        // solve), and the linearisation of the same trajectory, the converged
        // analytic plan, best of LINEARISE_REPEATS.
        let capped = |d: ofc_costs::Derivatives| {
            variant(task, |c| {
                c.solver.derivatives = d;
                c.solver.settings_mut().max_iterations = cc.fd_max_iterations;
            })
        };
        let an_task = capped(ofc_costs::Derivatives::Analytic);
        let fd_task = capped(ofc_costs::Derivatives::FiniteDifference);
        let (an, _) = solve(&an_task, &format!("{} analytic, capped", tr.name));
        let (fd, _) = solve(&fd_task, &format!("{} finite differences", tr.name));
        for (label, r) in [("analytic", &an), ("finite differences", &fd)] {
            row(
                &mut md,
                &format!("{label} (capped at {} iterations)", cc.fd_max_iterations),
                r,
            );
        }
        let per_total =
            |r: &ReachResult| r.solution.timings.total_s / r.solution.iterations.max(1) as f64;
        let it_ratio = per_total(&fd) / per_total(&an);
        let lin_an = best_linearisation(&an_task, cold.solution.u_nominal());
        let lin_fd = best_linearisation(&fd_task, cold.solution.u_nominal());
        let lin_ratio = lin_fd / lin_an;
        sec.headline
            .insert(format!("{}.fd_linearize_speedup", tr.name), lin_ratio);
        sec.headline
            .insert(format!("{}.fd_iteration_speedup", tr.name), it_ratio);
        let _ = writeln!(
            md,
            "| {} | analytic vs finite differences (linearisation: {:.2} vs {:.2} ms, best of {LINEARISE_REPEATS} along the plan) | | | **{it_ratio:.1}× per iteration** | **{lin_ratio:.1}× per linearisation** | |",
            tr.name,
            1e3 * lin_an,
            1e3 * lin_fd
        );
    }
    let _ = writeln!(md, "\nPaper: refinement 2–4 iterations; analytic derivatives ≥ 10× faster; 2–5 s per 7-DoF solve (2008 laptop, finite differences).");
    let _ = writeln!(
        md,
        "\nLargest friction stiffness h·b'(0)·(M⁻¹)_ii of one explicit Euler step at rest (from 2 the step is unstable, docs/ofc-costs.md): {}.",
        stiffness.join("; ")
    );
    sec.markdown = md;
    sec
}

/// Repeats of the linearisation timing in the computational-cost experiment.
const LINEARISE_REPEATS: usize = 20;

/// The shortest of [`LINEARISE_REPEATS`] linearisations (s) of `task`'s problem
/// along the plan `u` (one iteration from it: at a converged plan, the same).
pub(super) fn best_linearisation(task: &Task, u: &[f64]) -> f64 {
    let problem = task.problem();
    let mut settings = task.settings.clone();
    settings.max_iterations = 1;
    let mut solver = ilqg::Solver::new(&problem, settings).expect("valid settings");
    solver.solve(&problem, u, &mut ()).expect("valid controls");
    (0..LINEARISE_REPEATS)
        .map(|_| {
            let t = Instant::now();
            let finite = solver.bench_linearize(&problem);
            assert!(finite, "the plan linearises to finite values");
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}
