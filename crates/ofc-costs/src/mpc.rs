//! Model-predictive OFC: the reach re-planned from the measured state while
//! the arm moves (issue #14), a shrinking horizon to the task's fixed end
//! time, warm-started from the previous plan.
//!
//! [`ReachMpc::replan`] is one re-plan: from the state measured at control
//! tick k it solves the remaining reach, on knots `knot_spacing` ticks apart
//! (1: the task's own 2 ms grid), with at most `iterations` iLQG iterations
//! (or `time_budget_s`), warm-started by the closed-loop rollout of the
//! previous plan; the result, resampled to the control period, overwrites the
//! plan from tick k on. Timing — when the new plan may be applied, missed
//! deadlines — is the caller's (`plant_sim::MpcController`). With
//! `[limits] mode = "hard"` the re-plans solve the augmented problem with the
//! multipliers of a full constrained solve before the reach, held fixed (no
//! outer iterations at run time).

use ilqg::{
    AffinePolicy, AugmentedCost, ConstrainedProblem, ConstrainedSolver, Problem, ProblemError,
    Settings, Solver, StateBox,
};
use serde::{Deserialize, Serialize};

use crate::arm::ArmDynamics;
use crate::cost::ReachingCost;
use crate::task::{Task, TaskError};

/// `[mpc]`: how the reach is re-planned.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcSettings {
    /// Control ticks between the re-plan's knots (≥ 1; must divide K).
    /// Default 5: 10 ms knots at 500 Hz, 160 knots over the paper's 1.6 s.
    pub knot_spacing: usize,
    /// iLQG iterations per re-plan. Default 1.
    pub iterations: usize,
    /// Wall-clock limit of one re-plan (s); `None`: iterations only.
    pub time_budget_s: Option<f64>,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            knot_spacing: 5,
            iterations: 1,
            time_budget_s: None,
        }
    }
}

impl std::fmt::Debug for ReachMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReachMpc")
            .field("settings", &self.settings)
            .field("hard_limits", &matches!(self.planner, Planner::Hard { .. }))
            .field("start", &self.start)
            .field("knots", &self.knots)
            .field("dt", &self.dt)
            .field("mu", &self.mu)
            .finish_non_exhaustive()
    }
}

enum Planner {
    Soft {
        problem: Problem<ArmDynamics, ReachingCost>,
        solver: Box<Solver<ArmDynamics, ReachingCost>>,
    },
    Hard {
        problem: ConstrainedProblem<ArmDynamics, ReachingCost, StateBox>,
        solver: Box<Solver<ArmDynamics, AugmentedCost<ReachingCost, StateBox>>>,
    },
}

/// The re-planner of one reach (module docs).
pub struct ReachMpc {
    settings: MpcSettings,
    planner: Planner,
    /// The last re-plan, on its own knots; its knot 0 is re-plan knot `start`.
    plan: AffinePolicy,
    start: usize,
    /// Re-plan knots over the reach.
    knots: usize,
    dt: f64,
    mu: f64,
    base: Settings,
    /// The plan and μ before the reach, for [`Self::reset`].
    initial: (AffinePolicy, f64),
    /// Re-plans whose solve diverged since construction or [`Self::reset`].
    failed: usize,
}

impl ReachMpc {
    /// A re-planner for `task`, starting from `offline` (the task's plan on its
    /// own grid). With `knot_spacing` > 1 the re-plan grid's plan is first
    /// solved to convergence from `offline`, before the reach (not timed).
    pub fn new(
        task: &Task,
        offline: &AffinePolicy,
        settings: MpcSettings,
    ) -> Result<Self, TaskError> {
        let m = settings.knot_spacing;
        let bad = |key: &str, v: String, why: &str| TaskError::Invalid {
            key: key.to_string(),
            value: v,
            reason: why.to_string(),
        };
        if m == 0 || !task.steps.is_multiple_of(m) {
            return Err(bad(
                "mpc.knot_spacing",
                m.to_string(),
                &format!("must be ≥ 1 and divide the task's steps K = {}", task.steps),
            ));
        }
        if settings.iterations == 0 || settings.iterations > ilqg::MAX_ITERATIONS {
            return Err(bad(
                "mpc.iterations",
                settings.iterations.to_string(),
                "must be between 1 and ilqg::MAX_ITERATIONS",
            ));
        }
        if let Some(b) = settings.time_budget_s {
            if !(b.is_finite() && b > 0.0) {
                return Err(bad("mpc.time_budget_s", b.to_string(), "must be > 0"));
            }
        }
        let knots = task.steps / m;
        let coarse = if m == 1 {
            task.clone()
        } else {
            let k_s = task.config.weights.k_s;
            task.variant(|c| {
                c.horizon.steps = knots;
                if k_s > 0 {
                    c.weights.k_s = ((k_s as f64 / m as f64).round() as usize).max(1);
                }
            })?
        };
        let warm = if m == 1 {
            offline.clone()
        } else {
            offline.resample(task.dt, coarse.dt, knots)
        };
        let invalid = |e: ProblemError| bad("mpc", String::new(), &e.to_string());
        let base = coarse.settings.clone();
        let (planner, plan, mu) = match coarse.constrained_problem() {
            None => {
                let problem = coarse.problem();
                let mut solver = Box::new(Solver::new(&problem, base.clone()).map_err(invalid)?);
                let sol = solver
                    .solve_from_policy(&problem, &warm, &mut ())
                    .map_err(invalid)?;
                check_grid(sol, m, coarse.dt)?;
                let plan = AffinePolicy::from_solution(sol, problem.bounds());
                let mu = sol.mu;
                (Planner::Soft { problem, solver }, plan, mu)
            }
            Some(mut problem) => {
                let mut full = ConstrainedSolver::new(
                    &problem,
                    base.clone(),
                    coarse.config.solver.constraints.clone(),
                )
                .map_err(invalid)?;
                let u: Vec<f64> = warm.u_nominal.concat();
                let sol = full.solve(&mut problem, &u, &mut ()).map_err(invalid)?;
                check_grid(sol, m, coarse.dt)?;
                let plan = AffinePolicy::from_solution(sol, problem.inner().bounds());
                let mu = sol.mu;
                let solver = Box::new(Solver::new(problem.inner(), base.clone()).map_err(invalid)?);
                (Planner::Hard { problem, solver }, plan, mu)
            }
        };
        Ok(Self {
            settings,
            planner,
            initial: (plan.clone(), mu),
            plan,
            start: 0,
            knots,
            dt: task.dt,
            mu,
            base,
            failed: 0,
        })
    }

    /// Back to the plan before the reach (the next trial of the same task).
    pub fn reset(&mut self) {
        self.plan.clone_from(&self.initial.0);
        self.mu = self.initial.1;
        self.start = 0;
        self.failed = 0;
    }

    /// Re-plans whose solve diverged (NaN) since construction or
    /// [`Self::reset`]: the previous plan stayed in force for them.
    pub fn failed_replans(&self) -> usize {
        self.failed
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Re-plans from the state `x` measured at control tick `tick` and writes
    /// the new plan into `out` (the task's full horizon on its control grid)
    /// from tick `tick` on. `false`, and `out` unchanged, when `tick` is not on
    /// the re-plan grid, the reach is over, or the solve failed (NaN): the
    /// previous plan stays.
    pub fn replan(&mut self, tick: usize, x: &[f64], out: &mut AffinePolicy) -> bool {
        let m = self.settings.knot_spacing;
        if !tick.is_multiple_of(m) {
            return false;
        }
        let j = tick / m;
        if j >= self.knots || out.horizon() != self.knots * m {
            return false;
        }
        let remaining = self.knots - j;
        let mut warm = self.plan.shifted(j - self.start);
        warm.x_nominal.truncate(remaining + 1);
        warm.u_nominal.truncate(remaining);
        warm.feedback_gains.truncate(remaining);
        let mut s = self.base.clone();
        s.max_iterations = self.settings.iterations;
        s.time_limit_s = self.settings.time_budget_s;
        s.mu_init = self.mu.max(s.mu_init);
        let solved = match &mut self.planner {
            Planner::Soft { problem, solver } => {
                problem.cost.knot_offset = j;
                (|| -> Result<AffinePolicy, ProblemError> {
                    problem.set_x0(x)?;
                    problem.set_horizon(remaining)?;
                    solver.set_settings(s)?;
                    let sol = solver.solve_from_policy(problem, &warm, &mut ())?;
                    self.mu = sol.mu;
                    ok_plan(sol, problem.bounds())
                })()
            }
            Planner::Hard { problem, solver } => {
                problem.cost_mut().knot_offset = j;
                (|| -> Result<AffinePolicy, ProblemError> {
                    problem.set_x0(x)?;
                    problem.set_window(j, remaining)?;
                    solver.set_settings(s)?;
                    let sol = solver.solve_from_policy(problem.inner(), &warm, &mut ())?;
                    self.mu = sol.mu;
                    ok_plan(sol, problem.inner().bounds())
                })()
            }
        };
        let Ok(plan) = solved else {
            self.failed += 1;
            return false;
        };
        let fine = if m == 1 {
            plan.clone()
        } else {
            plan.resample(self.dt * m as f64, self.dt, remaining * m)
        };
        for (i, xk) in fine.x_nominal.into_iter().enumerate() {
            out.x_nominal[tick + i] = xk;
        }
        for (i, (uk, lk)) in fine
            .u_nominal
            .into_iter()
            .zip(fine.feedback_gains)
            .enumerate()
        {
            out.u_nominal[tick + i] = uk;
            out.feedback_gains[tick + i] = lk;
        }
        self.plan = plan;
        self.start = j;
        true
    }
}

/// The re-plan grid's own plan (solved before the reach) must be finite: a
/// grid too coarse for the dynamics diverges there, and every re-plan would
/// then fail and leave the offline plan in force.
fn check_grid(sol: &ilqg::Solution, m: usize, dt: f64) -> Result<(), TaskError> {
    if sol.status == ilqg::Status::NonFinite || !sol.cost.is_finite() {
        return Err(TaskError::Invalid {
            key: "mpc.knot_spacing".into(),
            value: m.to_string(),
            reason: format!(
                "the re-plan grid's problem (dt = {dt} s) diverged ({:?}): use a smaller knot spacing",
                sol.status
            ),
        });
    }
    Ok(())
}

/// The policy of a solve that produced a finite plan.
fn ok_plan(
    sol: &ilqg::Solution,
    bounds: Option<&ilqg::ControlBounds>,
) -> Result<AffinePolicy, ProblemError> {
    if sol.status == ilqg::Status::NonFinite || !sol.cost.is_finite() {
        return Err(ProblemError::Policy("the re-plan diverged".into()));
    }
    Ok(AffinePolicy::from_solution(sol, bounds))
}
