//! `ofc bench`: solve times of the WAM reaching problems, printed as a table and
//! optionally written as JSON (the keys of the Speed issue).

use std::fmt::Write;
use std::path::Path;

use serde::Serialize;

use crate::error::ExperimentError;

/// One benchmark row.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// "wam4" or "wam7".
    pub robot: String,
    /// "left", "center", "right".
    pub target: String,
    /// "crocoddyl-comparable", "paper", or a variant of them.
    pub problem: String,
    /// Iterations.
    pub iterations: usize,
    /// Total solve time (ms).
    pub solve_ms: f64,
    /// Solve time per iteration (ms).
    pub ms_per_iter: f64,
    /// Final cost.
    pub final_cost: f64,
    /// Final tool error of the plan (mm).
    pub error_mm: f64,
    /// Linearisation time per iteration (ms).
    pub linearize_ms_per_iter: f64,
    /// Backward-pass time per iteration (ms).
    pub backward_ms_per_iter: f64,
    /// Forward-pass (line search) time per iteration (ms).
    pub forward_ms_per_iter: f64,
    /// Solver status.
    pub status: String,
    /// Crocoddyl FDDP's final cost on the same problem, if a harness summary was
    /// given (`--crocoddyl`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_cost: Option<f64>,
    /// Wall time (ms, from the call to solve) until our cost first fell to the
    /// reference cost or below (within [`REFERENCE_TOLERANCE`] relative); `None`
    /// if it never did (or no reference).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ms_to_reference: Option<f64>,
    /// Iterations until then.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iterations_to_reference: Option<usize>,
    /// (ms since the call to solve, iterations so far, cost) after every accepted
    /// step.
    #[serde(skip)]
    pub trace: Vec<(f64, usize, f64)>,
}

fn row(robot: &str, target: &str, problem: &str, r: &ofc_costs::ReachResult) -> BenchRow {
    let s = &r.solution;
    let it = s.iterations.max(1) as f64;
    BenchRow {
        robot: robot.into(),
        target: target.into(),
        problem: problem.into(),
        iterations: s.iterations,
        solve_ms: 1e3 * s.timings.total_s,
        ms_per_iter: 1e3 * s.timings.total_s / it,
        final_cost: r.cost.total,
        error_mm: r.error_mm,
        linearize_ms_per_iter: 1e3 * s.timings.linearize_s / it,
        backward_ms_per_iter: 1e3 * s.timings.backward_s / it,
        forward_ms_per_iter: 1e3 * s.timings.forward_s / it,
        status: format!("{:?}", s.status),
        reference_cost: None,
        ms_to_reference: None,
        iterations_to_reference: None,
        trace: vec![],
    }
}

/// Relative margin within which our cost counts as having reached FDDP's.
pub const REFERENCE_TOLERANCE: f64 = 1e-8;

/// Crocoddyl FDDP final costs by (robot, target) at K = 800, from the summary JSON
/// that `../shared/bench/run_all.sh` writes (a list of objects with `robot`,
/// `solver`, `target_name`, `K`, `final_cost`).
pub fn crocoddyl_costs(path: &Path) -> Result<Vec<(String, String, f64)>, ExperimentError> {
    let invalid = |message: String| ExperimentError::Invalid {
        what: format!("Crocoddyl summary {}", path.display()),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| invalid(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| invalid(e.to_string()))?;
    let list = v
        .as_array()
        .ok_or_else(|| invalid("expected a JSON list of runs".into()))?;
    let mut out = vec![];
    for r in list {
        let field = |k: &str| r.get(k).and_then(|x| x.as_str()).unwrap_or_default();
        let k = r.get("K").and_then(|x| x.as_u64()).unwrap_or(0);
        if field("solver") == "fddp" && k == 800 {
            let cost = r
                .get("final_cost")
                .and_then(|x| x.as_f64())
                .filter(|c| c.is_finite())
                .ok_or_else(|| invalid(format!("run without a finite final_cost: {r}")))?;
            out.push((
                field("robot").to_string(),
                field("target_name").to_string(),
                cost,
            ));
        }
    }
    if out.is_empty() {
        return Err(invalid("no FDDP run with K = 800".into()));
    }
    Ok(out)
}

/// Runs the benchmark from the workspace root `root` and returns the rows. With
/// `reference` (Crocoddyl FDDP's final costs, [`crocoddyl_costs`]) the
/// Crocoddyl-comparable rows also say when our cost first reached FDDP's.
pub fn run_bench(
    root: &Path,
    reference: Option<&[(String, String, f64)]>,
) -> Result<Vec<BenchRow>, ExperimentError> {
    let mut rows = vec![];
    for (dir, problem) in [
        ("configs/bench", "crocoddyl-comparable"),
        ("configs/tasks", "paper"),
    ] {
        for robot in ["wam4", "wam7"] {
            for target in ["left", "center", "right"] {
                let task = ofc_costs::Task::from_toml_file(
                    root.join(format!("{dir}/{robot}_{target}.toml")),
                )?;
                let t0 = std::time::Instant::now();
                let mut trace = vec![];
                // Iterations counted over the whole solve: a best-of-both solve
                // numbers its second start's iterations from 1 again.
                let mut iterations = 0;
                let mut record = |st: &ilqg::IterStats| {
                    iterations += 1;
                    if st.accepted {
                        trace.push((1e3 * t0.elapsed().as_secs_f64(), iterations, st.cost));
                    }
                    ilqg::Control::Continue
                };
                let r = task.solve(&mut record);
                let mut b = row(robot, target, problem, &r);
                b.trace = trace;
                if problem == "crocoddyl-comparable" {
                    b.reference_cost = reference.and_then(|refs| {
                        refs.iter()
                            .find(|(rb, t, _)| rb == robot && t == target)
                            .map(|r| r.2)
                    });
                    if let Some(c) = b.reference_cost {
                        // Reached: within 1e-8 relative (both solvers stop on
                        // tolerances; equal optima differ in the 9th digit).
                        let reached = c + REFERENCE_TOLERANCE * c.abs();
                        if let Some(&(ms, it, _)) = b.trace.iter().find(|p| p.2 <= reached) {
                            b.ms_to_reference = Some(ms);
                            b.iterations_to_reference = Some(it);
                        }
                    }
                }
                crate::console::note(format_args!(
                    "  {robot} {target} {problem}: {} iterations, {:.0} ms",
                    b.iterations, b.solve_ms
                ));
                rows.push(b);
                if target == "center" && problem == "paper" {
                    // Finite differences (the paper's derivatives), capped.
                    let fd = task.variant(|c| {
                        c.solver.derivatives = ofc_costs::Derivatives::FiniteDifference;
                        c.settings_mut().max_iterations = 20;
                    })?;
                    rows.push(row(
                        robot,
                        target,
                        "paper, finite differences (20 iterations)",
                        &fd.solve(&mut ()),
                    ));
                }
            }
        }
    }
    // One warm-started iteration at K = 160 (dt = 0.01): the step towards
    // re-planning on the robot within its 2 ms period. Twice: at the plan's own
    // optimum (the iteration only confirms it), and re-planning one knot later
    // from a perturbed state with the shifted controls (what a receding-horizon
    // controller does every period).
    for robot in ["wam4", "wam7"] {
        for trust_region in [false, true] {
            for replan in [false, true] {
                rows.push(warm_iteration(root, robot, replan, trust_region)?);
            }
        }
    }
    // One MPC tick: `ReachMpc::replan` at the start of the reach (the default
    // `[mpc]`: 80 knots of 20 ms, one iteration, one step length; warm from
    // the offline plan, the state perturbed), as `ofc mpc` and the robustness
    // experiment run it.
    for robot in ["wam4", "wam7"] {
        rows.push(mpc_tick(root, robot)?);
    }
    // Initialisation library (Sec. IV-C): the paper's three targets stored, new
    // targets solved cold and from their nearest stored solution.
    for robot in ["wam4", "wam7"] {
        let base = ofc_costs::Task::from_toml_file(
            root.join(format!("configs/tasks/{robot}_center.toml")),
        )?;
        let mut lib = ofc_costs::InitLibrary::default();
        for target in ["left", "center", "right"] {
            let task = ofc_costs::Task::from_toml_file(
                root.join(format!("configs/tasks/{robot}_{target}.toml")),
            )?;
            let r = task.solve(&mut ());
            lib.insert_result(&task, &r)?;
        }
        for (name, p) in [
            ("new1", [0.55, 0.15, 0.25]),
            ("new2", [0.50, -0.10, 0.30]),
            ("new3", [0.60, 0.05, 0.20]),
        ] {
            let task = base.variant(|c| c.target.position = Some(p))?;
            let cold = task.solve(&mut ());
            rows.push(row(
                robot,
                name,
                "paper, cold (gravity compensation)",
                &cold,
            ));
            let guess = lib.warm_start(&task).expect("library entry");
            let warm = task
                .solve_from(&guess, &mut ())
                .map_err(|e| ExperimentError::Invalid {
                    what: "library warm start".into(),
                    message: e.to_string(),
                })?;
            rows.push(row(robot, name, "paper, library warm start", &warm));
            crate::console::note(format_args!(
                "  {robot} {name}: cold {} iterations, library {} iterations",
                cold.solution.iterations, warm.solution.iterations
            ));
        }
    }
    for robot in ["wam4", "wam7"] {
        rows.extend(dense_library(root, robot)?);
    }
    Ok(rows)
}

/// Spacing of the dense library's grid of targets (m).
pub const DENSE_LIBRARY_SPACING: f64 = 0.03;
/// The time budget of the budgeted library solve (s): a re-planning rate of 10 Hz.
pub const LIBRARY_BUDGET_S: f64 = 0.1;
/// Candidates the screened library warm start rolls out (the corners of a grid cell).
pub const LIBRARY_CANDIDATES: usize = 8;

/// A dense initialisation library (memory of motion): the paper's problem solved
/// for a 3 × 3 × 3 grid of targets [`DENSE_LIBRARY_SPACING`] apart around the
/// centre target, then four targets inside the grid (not on it) solved four
/// ways (problems "paper, dense library: …"): `cold` (gravity compensation),
/// `nearest` (from the nearest stored solution, to the task's tolerance),
/// `screened` (from the cheapest rollout of the [`LIBRARY_CANDIDATES`] nearest,
/// [`ofc_costs::InitLibrary::screened_warm_start`]; the screening's time is
/// counted) and `screened, 100 ms budget` (the same within [`LIBRARY_BUDGET_S`]
/// including the screening, by `time_limit_s`: the last iteration may overrun
/// it). [`library_table`] puts them side by side.
pub fn dense_library(root: &Path, robot: &str) -> Result<Vec<BenchRow>, ExperimentError> {
    let base =
        ofc_costs::Task::from_toml_file(root.join(format!("configs/tasks/{robot}_center.toml")))?;
    let centre = base.target_position;
    let task_at = |p: [f64; 3], budget: Option<f64>| {
        base.variant(|c| {
            c.target.position = Some(p);
            c.settings_mut().time_limit_s = budget;
        })
    };
    let h = DENSE_LIBRARY_SPACING;
    let t0 = std::time::Instant::now();
    let mut lib = ofc_costs::InitLibrary::default();
    for i in -1..=1 {
        for j in -1..=1 {
            for k in -1..=1 {
                let d = [i as f64, j as f64, k as f64];
                let task = task_at(std::array::from_fn(|a| centre[a] + h * d[a]), None)?;
                let r = task.solve(&mut ());
                lib.insert_result(&task, &r)?;
            }
        }
    }
    crate::console::note(format_args!(
        "  {robot} dense library: 27 targets {:.0} mm apart solved in {:.1} s",
        1e3 * h,
        t0.elapsed().as_secs_f64()
    ));
    let invalid = |e: ilqg::ProblemError| ExperimentError::Invalid {
        what: "dense library warm start".into(),
        message: e.to_string(),
    };
    let mut rows = vec![];
    // Offsets in units of the spacing: inside the grid, none on a grid point.
    for (n, d) in [
        [0.26, 0.42, -0.34],
        [-0.62, 0.16, 0.44],
        [0.48, -0.54, 0.22],
        [-0.24, -0.70, -0.58],
    ]
    .iter()
    .enumerate()
    {
        let p: [f64; 3] = std::array::from_fn(|a| centre[a] + h * d[a]);
        let name = format!("grid{}", n + 1);
        let task = task_at(p, None)?;
        let cold = task.solve(&mut ());
        rows.push(row(robot, &name, "paper, dense library: cold", &cold));
        let guess = lib.warm_start(&task).expect("library entry");
        let warm = task.solve_from(&guess, &mut ()).map_err(invalid)?;
        rows.push(row(robot, &name, "paper, dense library: nearest", &warm));
        // Screened: the cheapest rollout of the 8 nearest (the enclosing cell);
        // the screening's time is counted in the solve's.
        let t = std::time::Instant::now();
        let screened = lib
            .screened_warm_start(&task, LIBRARY_CANDIDATES)
            .expect("library entry");
        let screen_ms = 1e3 * t.elapsed().as_secs_f64();
        let with_screening = |mut b: BenchRow| {
            b.solve_ms += screen_ms;
            b.ms_per_iter = b.solve_ms / b.iterations.max(1) as f64;
            b
        };
        let warm = task.solve_from(&screened, &mut ()).map_err(invalid)?;
        rows.push(with_screening(row(
            robot,
            &name,
            "paper, dense library: screened",
            &warm,
        )));
        let budgeted = task_at(p, Some(LIBRARY_BUDGET_S - 1e-3 * screen_ms))?;
        let quick = budgeted.solve_from(&screened, &mut ()).map_err(invalid)?;
        rows.push(with_screening(row(
            robot,
            &name,
            "paper, dense library: screened, 100 ms budget",
            &quick,
        )));
        crate::console::note(format_args!(
            "  {robot} {name}: cold {} iterations ({:.0} ms), screened library {} ({:.0} ms), budget: cost {:+.3} % vs cold",
            cold.solution.iterations,
            1e3 * cold.solution.timings.total_s,
            warm.solution.iterations,
            1e3 * warm.solution.timings.total_s + screen_ms,
            100.0 * (quick.cost.total / cold.cost.total - 1.0)
        ));
    }
    Ok(rows)
}

/// The dense-library rows ([`dense_library`]) side by side, with the budgeted
/// solve's cost relative to the cold solve's (empty if there are none).
pub fn library_table(rows: &[BenchRow]) -> String {
    let find = |c: &BenchRow, suffix: &str| {
        rows.iter().find(|r| {
            r.robot == c.robot
                && r.target == c.target
                && r.problem == format!("paper, dense library: {suffix}")
        })
    };
    let cell = |r: &BenchRow| format!("{} / {:.0} / {:.3}", r.iterations, r.solve_ms, r.final_cost);
    let mut s = String::new();
    for c in rows
        .iter()
        .filter(|r| r.problem == "paper, dense library: cold")
    {
        let (Some(n), Some(w), Some(b)) = (
            find(c, "nearest"),
            find(c, "screened"),
            find(c, "screened, 100 ms budget"),
        ) else {
            continue;
        };
        if s.is_empty() {
            s.push_str("| robot | target | cold: iterations / ms / cost | nearest | screened | screened, 100 ms budget | budget vs cold | budget: error mm |\n|---|---|---|---|---|---|---|---|\n");
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:+.2} % | {:.2} |",
            c.robot,
            c.target,
            cell(c),
            cell(n),
            cell(w),
            cell(b),
            100.0 * (b.final_cost / c.final_cost - 1.0),
            b.error_mm
        );
    }
    s
}

/// One warm-started iteration of the paper's centre reach at K = 160 (best of 20
/// runs): from the plan's own optimum, or (`replan`) from the state one knot later
/// perturbed by 5 mrad and 0.05 rad/s per joint (alternating signs), warm-started
/// from the plan's policy shifted by one knot (its closed loop absorbs the
/// perturbation).
///
/// With `trust_region` the K = 160 problem is solved with ilqg's default
/// (trust-region) regularisation schedule instead of the paper tasks' plain one,
/// and the iteration starts from the μ that solve ended with
/// ([`ilqg::Solution::mu`]), as a receding-horizon controller would carry it.
pub fn warm_iteration(
    root: &Path,
    robot: &str,
    replan: bool,
    trust_region: bool,
) -> Result<BenchRow, ExperimentError> {
    let invalid = |e: ilqg::ProblemError| ExperimentError::Invalid {
        what: "warm iteration".into(),
        message: e.to_string(),
    };
    let base =
        ofc_costs::Task::from_toml_file(root.join(format!("configs/tasks/{robot}_center.toml")))?;
    let task = base.variant(|c| {
        c.horizon.steps = 160;
        if trust_region {
            let d = ilqg::Settings::default();
            let s = c.settings_mut();
            s.mu_factor = d.mu_factor;
            s.mu_increase_below_step = d.mu_increase_below_step;
            s.mu_decrease_from_step = d.mu_decrease_from_step;
        }
    })?;
    let solved = task.solve(&mut ());
    let one = task.variant(|c| {
        c.settings_mut().max_iterations = 1;
        if trust_region {
            c.settings_mut().mu_init = solved.solution.mu;
        }
    })?;
    let mut problem = one.problem();
    let n = one.nq();
    let bounds = problem.bounds().cloned();
    let mut policy = ilqg::AffinePolicy::from_solution(&solved.solution, bounds.as_ref());
    if replan {
        policy = policy.shifted(1);
        let mut x0 = solved.solution.x(1).to_vec();
        for (i, v) in x0.iter_mut().enumerate() {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            *v += sign * if i < n { 0.001 } else { 0.01 };
        }
        problem.set_x0(&x0).map_err(invalid)?;
    }
    let mut solver = ilqg::Solver::new(&problem, one.settings.clone()).map_err(invalid)?;
    let mut best = f64::INFINITY;
    for _ in 0..20 {
        let s = solver
            .solve_from_policy(&problem, &policy, &mut ())
            .map_err(invalid)?;
        best = best.min(s.timings.total_s);
    }
    let r = one.report(&problem, solver.solution().clone());
    let case = if replan {
        "one iteration re-planning from a shifted, perturbed start (best of 20)"
    } else {
        "one warm-started iteration at its own optimum (best of 20)"
    };
    let schedule = if trust_region {
        "trust-region schedule, μ carried over"
    } else {
        "plain schedule"
    };
    let what = format!("paper, K = 160 ({schedule}), {case}");
    let mut b = row(robot, "center", &what, &r);
    b.solve_ms = 1e3 * best;
    b.ms_per_iter = 1e3 * best;
    crate::console::note(format_args!(
        "  {robot} K = 160 {} ({schedule}): {:.2} ms",
        if replan {
            "re-planning iteration"
        } else {
            "warm iteration"
        },
        b.solve_ms
    ));
    Ok(b)
}

/// The rows with a Crocoddyl reference as a markdown table: when our cost first
/// reached FDDP's final cost (empty if no row has a reference).
pub fn reference_table(rows: &[BenchRow]) -> String {
    let with: Vec<&BenchRow> = rows.iter().filter(|r| r.reference_cost.is_some()).collect();
    if with.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "| robot | target | FDDP final cost | ours: iterations to reach it (± 1e-8 relative) | ours: ms to reach it | ours: final cost |\n|---|---|---|---|---|---|\n",
    );
    for r in with {
        let (it, ms) = match (r.iterations_to_reference, r.ms_to_reference) {
            (Some(i), Some(m)) => (i.to_string(), format!("{m:.0}")),
            _ => ("not reached".into(), "–".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {} | {} | {:.4} |",
            r.robot,
            r.target,
            r.reference_cost.unwrap_or(f64::NAN),
            it,
            ms,
            r.final_cost
        );
    }
    s
}

/// The rows as a markdown table.
pub fn bench_table(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "| robot | target | problem | iterations | solve ms | ms/iter | linearise | backward | forward | final cost | error mm | status |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {:.4} | {:.2} | {} |",
            r.robot,
            r.target,
            r.problem,
            r.iterations,
            r.solve_ms,
            r.ms_per_iter,
            r.linearize_ms_per_iter,
            r.backward_ms_per_iter,
            r.forward_ms_per_iter,
            r.final_cost,
            r.error_mm,
            r.status
        );
    }
    s
}

/// One re-plan of model-predictive OFC (`ofc_costs::ReachMpc::replan`) at the
/// first tick of the paper's centre reach, from a perturbed state: the
/// compute of an MPC tick that re-plans (best and median of 20).
pub fn mpc_tick(root: &Path, robot: &str) -> Result<BenchRow, ExperimentError> {
    let task =
        ofc_costs::Task::from_toml_file(root.join(format!("configs/tasks/{robot}_center.toml")))?;
    let r = task.solve(&mut ());
    let settings = ofc_costs::MpcSettings::default();
    let mut mpc = ofc_costs::ReachMpc::new(&task, &r.policy, settings.clone())?;
    let n = task.nq();
    let mut x = r.policy.x(0).to_vec();
    for (i, v) in x.iter_mut().enumerate() {
        *v += if i < n { 0.001 } else { 0.01 };
    }
    let mut plan = r.policy.clone();
    let mut times = vec![];
    for _ in 0..20 {
        mpc.reset();
        let t0 = std::time::Instant::now();
        let done = mpc.replan(0, &x, &mut plan);
        times.push(t0.elapsed().as_secs_f64());
        if !done {
            return Err(ExperimentError::Invalid {
                what: "MPC tick".into(),
                message: "the re-plan did not run".into(),
            });
        }
    }
    times.sort_by(f64::total_cmp);
    let what = format!(
        "paper, MPC re-plan at the reach's start (the largest), re-planning {} (best of 20; median {:.2} ms)",
        settings.describe(task.steps, task.dt),
        1e3 * times[10]
    );
    let mut b = row(robot, "center", &what, &r);
    b.solve_ms = 1e3 * times[0];
    b.ms_per_iter = 1e3 * times[0];
    b.iterations = settings.iterations;
    crate::console::note(format_args!(
        "  {robot} MPC re-plan: best {:.2} ms, median {:.2} ms",
        1e3 * times[0],
        1e3 * times[10]
    ));
    Ok(b)
}

#[cfg(test)]
#[path = "bench_tests.rs"]
mod tests;
