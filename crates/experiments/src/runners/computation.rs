//! Sec. IV-C: iterations and time, coarse to fine, finite differences against analytic derivatives.

use super::*;

pub(super) fn computation(exp: &Experiment) -> Section {
    let mut sec = Section::default();
    let cc = &exp.config.computation;
    let mut md = String::from(
        "| task | method | iterations | time [ms] | ms / iteration | linearise ms / iteration | final cost |\n|---|---|---|---|---|---|---|\n",
    );
    let mut stiffness = vec![];
    let mut schemes = String::from(
        "| task | integrator | stable at rest | linearise [ms] | rollout [ms] |\n|---|---|---|---|---|\n",
    );
    let mut per_iteration = String::from(
        "| task | integrator | iterations | line-search trials / iteration | linearise | backward | forward | **ms / iteration** |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (tr, task) in &exp.tasks {
        let row = |md: &mut String, label: &str, r: &ReachResult| table_row(md, &tr.name, label, r);
        let (cold, _) = solve(task, &format!("{} cold", tr.name));
        row(
            &mut md,
            "from gravity compensation, dt = 0.002, analytic",
            &cold,
        );
        // Coarse to fine (Sec. IV-C): dt = T/coarse, resample, refine.
        let coarse_task = variant(task, |c| c.horizon.steps = cc.coarse_steps);
        // Of the paper's explicit step, whatever the task integrates with.
        let stiffest = |t: &Task| {
            let t = variant(t, |c| c.solver.integrator = ofc_costs::Integrator::Euler);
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
        // The coarse policy resampled to the fine knots (x̄ interpolated, ū and L
        // held) and replayed closed loop from x0: its rollout stays near the
        // coarse trajectory, where replaying the torques open loop drifts.
        let resampled = coarse.policy.resample(coarse_task.dt, task.dt, task.steps);
        let problem = task.problem();
        let mut solver =
            ilqg::Solver::new(&problem, task.settings.clone()).expect("valid settings");
        let fine = solver
            .solve_from_policy(&problem, &resampled, &mut ())
            .expect("a resampled policy of the task's own shape")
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
            "refinement at dt = 0.002 from the coarse policy, resampled, closed loop",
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
        analytic_vs_fd(
            &mut md,
            &mut sec,
            (&tr.name, task),
            cc,
            cold.solution.u_nominal(),
        );
        schemes.push_str(&scheme_rows(tr, task, cold.solution.u_nominal(), &mut sec));
        per_iteration.push_str(&iteration_rows(tr, task, cc.iteration_repeats, &mut sec));
    }
    let _ = writeln!(md, "\nPaper: refinement 2–4 iterations; analytic derivatives ≥ 10× faster; 2–5 s per 7-DoF solve (2008 laptop, finite differences).");
    let _ = writeln!(
        md,
        "\nLargest friction stiffness h·b'(0)·(M⁻¹)_ii of one explicit Euler step at rest (from 2 the step is unstable, docs/ofc-costs.md): {}.",
        stiffness.join("; ")
    );
    let _ = writeln!(
        md,
        "\nThe integrators on the same plan (the cold solve's controls), best of {LINEARISE_REPEATS} each: one linearisation (dynamics and cost derivatives at every knot) and one rollout (the step alone, what each line-search trial costs):\n\n{schemes}"
    );
    let _ = writeln!(
        md,
        "\nTime per iteration of a cold solve from gravity compensation, by integrator (ms per iteration; the fastest of {} solves each, taken in turns): the same task, weights and stopping rule, each with its own regularisation schedule (`task_settings`).\n\n{per_iteration}",
        exp.config.computation.iteration_repeats
    );
    sec.markdown = md;
    sec
}

/// One timed solve: ms per iteration, iterations, line-search trials per
/// iteration, and ms per iteration in linearisation, backward and forward passes.
type Timed = (f64, usize, f64, [f64; 3]);

/// Time per iteration of cold solves under the default implicit step and the
/// paper's explicit Euler step, `repeats` of each in turns, the fastest of
/// each shown (with its phases), and the ratio of the two.
fn iteration_rows(tr: &TaskRef, task: &Task, repeats: usize, sec: &mut Section) -> String {
    use ofc_costs::Integrator;
    let explicit = variant(task, |c| c.solver.integrator = Integrator::Euler);
    let schemes = [
        ("implicit Euler (default)", task),
        ("explicit Euler (eq. 4)", &explicit),
    ];
    let mut best: [Option<Timed>; 2] = [None, None];
    for rep in 0..repeats {
        for (i, (label, t)) in schemes.iter().enumerate() {
            let mut rec = ilqg::Recorder::default();
            let r = t.solve(&mut rec);
            let s = &r.solution;
            let it = s.iterations.max(1) as f64;
            let per = 1e3 * s.timings.total_s / it;
            progress(&format!(
                "{} {label}, timing {}/{repeats}: {} iterations, {per:.2} ms each",
                tr.name,
                rep + 1,
                s.iterations
            ));
            if best[i].is_none_or(|b| per < b.0) {
                let trials: usize = rec.iterations.iter().map(|x| x.line_search_trials).sum();
                let tm = s.timings;
                best[i] = Some((
                    per,
                    s.iterations,
                    trials as f64 / it,
                    [tm.linearize_s, tm.backward_s, tm.forward_s].map(|v| 1e3 * v / it),
                ));
            }
        }
    }
    let mut rows = String::new();
    for ((label, _), b) in schemes.iter().zip(&best) {
        let Some((per, iterations, trials, [lin, back, fwd])) = *b else {
            continue;
        };
        let _ = writeln!(
            rows,
            "| {} | {label} | {iterations} | {trials:.2} | {lin:.2} | {back:.2} | {fwd:.2} | **{per:.2}** |",
            tr.name
        );
    }
    if let [Some(imp), Some(exp)] = best {
        let ratio = imp.0 / exp.0;
        sec.headline
            .insert(format!("{}.implicit_ms_per_iteration", tr.name), imp.0);
        sec.headline
            .insert(format!("{}.explicit_ms_per_iteration", tr.name), exp.0);
        sec.headline.insert(
            format!("{}.implicit_over_explicit_per_iteration", tr.name),
            ratio,
        );
        let _ = writeln!(
            rows,
            "| {} | implicit / explicit | | | | | | **{:+.0} %** |",
            tr.name,
            100.0 * (ratio - 1.0)
        );
    }
    rows
}

/// The cost of one linearisation and one rollout of `task` under the paper's
/// explicit Euler step, the same with the sub-steps that make it stable at
/// rest, RK4 and the implicit step, along the controls `u`.
fn scheme_rows(tr: &TaskRef, task: &Task, u: &[f64], sec: &mut Section) -> String {
    use ofc_costs::Integrator;
    let stable = variant(task, |c| c.solver.integrator = Integrator::Euler).stable_substeps();
    let mut rows = String::new();
    for (label, integrator, substeps) in [
        ("explicit Euler (eq. 4)".to_string(), Integrator::Euler, 1),
        (
            format!("explicit Euler, {stable} sub-steps"),
            Integrator::Euler,
            stable,
        ),
        ("RK4".to_string(), Integrator::Rk4, 1),
        (
            "implicit Euler (default)".to_string(),
            Integrator::ImplicitEuler,
            1,
        ),
    ] {
        if substeps == 1 && label.contains("sub-steps") {
            continue;
        }
        let t = variant(task, |c| {
            c.solver.integrator = integrator;
            c.solver.substeps = substeps;
        });
        let at_rest = t
            .friction_stiffness()
            .iter()
            .all(|v| *v < t.stability_limit());
        let lin = best_linearisation(&t, u);
        let roll = best_rollout(&t, u);
        let key = format!("{}.{label}", tr.name);
        sec.headline
            .insert(format!("{key}.linearize_ms"), 1e3 * lin);
        sec.headline.insert(format!("{key}.rollout_ms"), 1e3 * roll);
        let _ = writeln!(
            rows,
            "| {} | {label} | {} | {:.2} | {:.2} |",
            tr.name,
            if at_rest { "yes" } else { "no" },
            1e3 * lin,
            1e3 * roll
        );
    }
    rows
}

/// The shortest of [`LINEARISE_REPEATS`] open-loop rollouts (s) of `task`'s
/// problem with the controls `u` (steps and running cost).
fn best_rollout(task: &Task, u: &[f64]) -> f64 {
    let problem = task.problem();
    let mut x = vec![0.0; (task.steps + 1) * 2 * task.nq()];
    (0..LINEARISE_REPEATS)
        .map(|_| {
            let t = Instant::now();
            let _ = problem.rollout(u, &mut x);
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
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
            let finite = solver.linearize_nominal(&problem);
            assert!(finite, "the plan linearises to finite values");
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// One row of the Sec. IV-C table: iterations, time, time per iteration and
/// per linearisation, final cost.
fn table_row(md: &mut String, name: &str, label: &str, r: &ReachResult) {
    let s = &r.solution;
    let it = s.iterations.max(1) as f64;
    let _ = writeln!(
        md,
        "| {} | {label} | {} | {:.0} | {:.2} | {:.3} | {:.4} |",
        name,
        s.iterations,
        1e3 * s.timings.total_s,
        1e3 * s.timings.total_s / it,
        1e3 * s.timings.linearize_s / it,
        r.cost.total
    );
}

/// The finite-difference rows: analytic against finite-difference
/// derivatives, capped solves and the linearisation along the plan `plan_u`.
fn analytic_vs_fd(
    md: &mut String,
    sec: &mut Section,
    (name, task): (&str, &Task),
    cc: &crate::config::ComputationConfig,
    plan_u: &[f64],
) {
    // Finite differences (the paper's choice) vs analytic derivatives, like for
    // like: the same capped number of iterations from the same start (the early
    // iterations need more line-search trials than the average of a whole
    // solve), and the linearisation of the same trajectory, the converged
    // analytic plan, best of LINEARISE_REPEATS.
    let capped = |d: ofc_costs::Derivatives| {
        variant(task, |c| {
            c.solver.derivatives = d;
            c.settings_mut().max_iterations = cc.fd_max_iterations;
        })
    };
    let an_task = capped(ofc_costs::Derivatives::Analytic);
    let fd_task = capped(ofc_costs::Derivatives::FiniteDifference);
    let (an, _) = solve(&an_task, &format!("{} analytic, capped", name));
    let (fd, _) = solve(&fd_task, &format!("{} finite differences", name));
    for (label, r) in [("analytic", &an), ("finite differences", &fd)] {
        let label = format!("{label} (capped at {} iterations)", cc.fd_max_iterations);
        table_row(md, name, &label, r);
    }
    let per_total =
        |r: &ReachResult| r.solution.timings.total_s / r.solution.iterations.max(1) as f64;
    let it_ratio = per_total(&fd) / per_total(&an);
    let lin_an = best_linearisation(&an_task, plan_u);
    let lin_fd = best_linearisation(&fd_task, plan_u);
    let lin_ratio = lin_fd / lin_an;
    sec.headline
        .insert(format!("{}.fd_linearize_speedup", name), lin_ratio);
    sec.headline
        .insert(format!("{}.fd_iteration_speedup", name), it_ratio);
    let _ = writeln!(
        md,
        "| {} | analytic vs finite differences (linearisation: {:.2} vs {:.2} ms, best of {LINEARISE_REPEATS} along the plan) | | | **{it_ratio:.1}× per iteration** | **{lin_ratio:.1}× per linearisation** | |",
        name,
        1e3 * lin_an,
        1e3 * lin_fd
    );
}
