//! One re-plan grid of [`super::ReachMpc`]: its planner (the soft or the
//! hard-limit problem and solver, sized once), its last plan, and how a plan
//! before the reach is solved for it (the fine grid, the coarse grid, the
//! receding hold).

use ilqg::{
    AffinePolicy, AugmentedCost, ConstrainedProblem, Problem, ProblemError, Settings, Solver,
};

use super::checks::{check_grid, check_replay};
use super::correction::Correction;
use super::MpcSettings;
use crate::arm::ArmDynamics;
use crate::collision::TaskConstraints;
use crate::cost::{HoldTerms, ReachingCost};
use crate::task::{Task, TaskError};

pub(super) enum Planner {
    Soft {
        problem: Box<Problem<ArmDynamics, ReachingCost>>,
        solver: Box<Solver<ArmDynamics, ReachingCost>>,
    },
    Hard {
        problem: Box<ConstrainedProblem<ArmDynamics, ReachingCost, TaskConstraints>>,
        solver: Box<Solver<ArmDynamics, AugmentedCost<ReachingCost, TaskConstraints>>>,
    },
}

/// Where a grid's plan before the reach starts.
enum Warm<'a> {
    /// This policy's closed-loop rollout (the offline plan on its own grid).
    Policy(&'a AffinePolicy),
    /// These controls, open loop.
    Controls(Vec<f64>),
}

impl Planner {
    /// The problem of `t` from `x0` (the task's start if `None`) with the
    /// regulator terms `hold`, solved to convergence from `warm` (the
    /// constrained problem, with hard limits, from `warm`'s controls): the
    /// planner, its plan and final μ. A diverging solve is refused under `key`
    /// = `value` ([`check_grid`]).
    fn solved(
        t: &Task,
        x0: Option<&[f64]>,
        hold: Option<HoldTerms>,
        warm: Warm<'_>,
        (key, value): (&str, usize),
    ) -> Result<(Self, AffinePolicy, f64), TaskError> {
        let bad = |e: ProblemError| TaskError::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: e.to_string(),
        };
        let controls = |w: Warm<'_>| match w {
            Warm::Policy(p) => p.u_nominal().to_vec(),
            Warm::Controls(u) => u,
        };
        let base = t.settings.clone();
        // Via tolerances stay costs: a re-plan's knots are not the task's.
        match t.constrained(false) {
            None => {
                let mut problem = t.problem();
                problem.cost.hold = hold;
                if let Some(x) = x0 {
                    problem.set_x0(x).map_err(bad)?;
                }
                let mut solver = Box::new(Solver::new(&problem, base).map_err(bad)?);
                let sol = match warm {
                    Warm::Policy(p) => solver.solve_from_policy(&problem, p, &mut ()),
                    w => solver.solve(&problem, &controls(w), &mut ()),
                }
                .map_err(bad)?;
                check_grid(sol, t.dt, key, value)?;
                let (plan, mu) = (AffinePolicy::from_solution(sol, None), sol.mu);
                let problem = Box::new(problem);
                Ok((Planner::Soft { problem, solver }, plan, mu))
            }
            Some(mut problem) => {
                problem.cost_mut().hold = hold;
                if let Some(x) = x0 {
                    problem.set_x0(x).map_err(bad)?;
                }
                let sol = t
                    .solve_constrained(&mut problem, &controls(warm), &mut ())
                    .map_err(bad)?;
                check_grid(&sol, t.dt, key, value)?;
                let (plan, mu) = (AffinePolicy::from_solution(&sol, None), sol.mu);
                let solver = Box::new(Solver::new(problem.inner(), base).map_err(bad)?);
                let problem = Box::new(problem);
                Ok((Planner::Hard { problem, solver }, plan, mu))
            }
        }
    }

    /// The hold's regulator terms, if this planner has them.
    pub(super) fn hold_terms_mut(&mut self) -> Option<&mut HoldTerms> {
        match self {
            Planner::Soft { problem, .. } => problem.cost.hold.as_mut(),
            Planner::Hard { problem, .. } => problem.cost_mut().hold.as_mut(),
        }
    }

    /// One re-plan of the problem's knots `j..j + remaining` from `x`, with
    /// `settings`, warm-started by `law`.
    fn solve(
        &mut self,
        j: usize,
        remaining: usize,
        x: &[f64],
        settings: Settings,
        law: &mut ilqg::FeedbackLaw<'_>,
    ) -> Result<&ilqg::Solution, ProblemError> {
        match self {
            Planner::Soft { problem, solver } => {
                problem.cost.knot_offset = j;
                problem.set_x0(x)?;
                problem.set_horizon(remaining)?;
                solver.set_settings(settings)?;
                solver.solve_from_feedback(problem, law, &mut ())
            }
            Planner::Hard { problem, solver } => {
                problem.cost_mut().knot_offset = j;
                problem.set_x0(x)?;
                problem.set_window(j, remaining)?;
                solver.set_settings(settings)?;
                solver.solve_from_feedback(problem.inner(), law, &mut ())
            }
        }
    }
}

/// One re-plan grid: its problem and solver, sized once, and its last plan.
pub(super) struct Level {
    /// Control ticks per knot.
    pub(super) spacing: usize,
    /// Knots over the whole reach.
    pub(super) knots: usize,
    pub(super) planner: Planner,
    /// The last plan, on this grid's knots from knot `start` on, in buffers
    /// sized for the whole reach (its gains unclamped: a warm start's law).
    pub(super) plan: AffinePolicy,
    pub(super) start: usize,
    pub(super) mu: f64,
    /// The settings of every re-plan (iterations, budget; μ set per re-plan).
    pub(super) replan_settings: Settings,
    /// The plan and μ before the reach, for [`ReachMpc::reset`].
    pub(super) initial: (AffinePolicy, f64),
    /// The coarse grid's correction of the fine plan (`[mpc]
    /// coarse_correction`); `None` on the fine grid and the hold.
    pub(super) correction: Option<Correction>,
}

impl Level {
    /// A grid of `spacing` ticks per knot from its solved planner; the
    /// re-plans' settings are the task's `base` with `settings`' iterations,
    /// budget and step lengths.
    fn from_solved(
        spacing: usize,
        (planner, plan, mu): (Planner, AffinePolicy, f64),
        base: &Settings,
        settings: &MpcSettings,
    ) -> Self {
        let mut replan_settings = base.clone();
        replan_settings.max_iterations = settings.iterations;
        replan_settings.time_limit_s = settings.time_budget_s;
        // Step lengths 1, β, …, β^(n−1): the smallest tried is β^(n−1) (a
        // hair below, so that rounding does not drop it).
        replan_settings.min_step = replan_settings
            .step_factor
            .powi(settings.line_search_steps as i32 - 1)
            * (1.0 - 1e-12);
        Self {
            spacing,
            knots: plan.horizon(),
            planner,
            initial: (plan.clone(), mu),
            correction: None,
            plan,
            start: 0,
            mu,
            replan_settings,
        }
    }

    /// The grid of `m` ticks per knot, its plan solved to convergence from
    /// `offline` (before the reach, not timed). On its own grid the offline
    /// plan is warm-started closed loop; on a coarser one open loop: its 2 ms
    /// gains, held over longer steps, make the closed-loop rollout unstable
    /// (costs of 1e7 where the open loop starts at 1e4 on the WAM7), and the
    /// solve from there ends in other optima (a wrist turned by 2π).
    ///
    /// On a coarser grid the resampled offline controls can drive the arm
    /// away open loop (a light wrist spins up over 20 ms steps: the Panda's
    /// rollout is not finite); the grid's plan is then solved from the task's
    /// own initial guess instead, and kept if it passes the same checks.
    pub(super) fn new(
        task: &Task,
        offline: &AffinePolicy,
        m: usize,
        settings: &MpcSettings,
        key: &str,
    ) -> Result<Self, TaskError> {
        let knots = task.steps / m;
        let value = if m == 1 || key == "mpc.knot_spacing" {
            m
        } else {
            settings.max_knots
        };
        if m == 1 {
            let solved = Planner::solved(task, None, None, Warm::Policy(offline), (key, value))?;
            return Ok(Self::from_solved(m, solved, &task.settings, settings));
        }
        let k_s = task.config.weights.k_s;
        let grid = task.variant(|c| {
            c.horizon.steps = knots;
            if k_s > 0 {
                c.weights.k_s = ((k_s as f64 / m as f64).round() as usize).max(1);
            }
        })?;
        let resampled = offline
            .resample(task.dt, grid.dt, knots)
            .u_nominal()
            .to_vec();
        let attempt = |u: Vec<f64>| {
            let solved = Planner::solved(&grid, None, None, Warm::Controls(u), (key, value))?;
            check_replay(task, offline, &solved.1, m, (key, value))?;
            Ok::<_, TaskError>(solved)
        };
        let solved = match attempt(resampled) {
            Ok(s) => s,
            Err(first) => attempt(grid.initial_guess()).map_err(|_| first)?,
        };
        Ok(Self::from_solved(m, solved, &grid.settings, settings))
    }

    /// Re-plans from `x` at knot `j` of this grid, warm-started from the own
    /// last plan shifted to j; the new plan is written into `out`. False if
    /// the solve failed (the previous plan stays).
    pub(super) fn replan(&mut self, j: usize, x: &[f64], out: &mut AffinePolicy) -> bool {
        let shift = j - self.start;
        self.replan_window(j, shift, j, 0, x, out)
    }

    /// The problem's knots `j..` from `x`, warm-started by the own last plan
    /// `shift` knots on (its last knot held beyond its end); the result becomes
    /// the plan from knot `start` and is written into `out` from tick
    /// `base + start · spacing`.
    pub(super) fn replan_window(
        &mut self,
        j: usize,
        shift: usize,
        start: usize,
        base: usize,
        x: &[f64],
        out: &mut AffinePolicy,
    ) -> bool {
        let mut s = self.replan_settings.clone();
        s.mu_init = self.mu.max(s.mu_init);
        let plan = &self.plan;
        let last = plan.horizon() - 1;
        let mut law = |k: usize, xk: &[f64], uk: &mut [f64]| {
            plan.control_unclamped((k + shift).min(last), xk, uk)
        };
        // A correction's re-plan starts in the coarse plan's frame.
        let x0 = match self.correction.as_mut() {
            Some(c) => c.shifted(base + start * self.spacing, x),
            None => x,
        };
        match self.planner.solve(j, self.knots - j, x0, s, &mut law) {
            Ok(sol) if sol.status != ilqg::Status::NonFinite && sol.cost.is_finite() => {
                self.mu = sol.mu;
                self.plan.copy_from_solution(sol);
                self.start = start;
                // Into the control grid from tick base + start · spacing, up
                // to its end.
                let m = self.spacing;
                let tick0 = base + start * m;
                let len = (self.plan.horizon() * m).min(out.horizon().saturating_sub(tick0));
                self.upsample_into(m, 0, len, out, tick0);
                true
            }
            _ => false,
        }
    }

    /// This grid's plan from its knot `from` on, upsampled by `ratio` into
    /// `dst`'s knots `at..=at + len` ([`AffinePolicy::upsample_into`]), with
    /// the coarse grid's correction of the fine plan added (`[mpc]
    /// coarse_correction`): `dst`'s knots are `spacing / ratio` control ticks
    /// apart, the first at tick `(start · ratio + from) · spacing / ratio` (a
    /// correction lives on the coarse grid, whose ticks count from the reach's
    /// start). Both the write into the control grid and the fine grid's
    /// hand-over go through here.
    pub(super) fn upsample_into(
        &self,
        ratio: usize,
        from: usize,
        len: usize,
        dst: &mut AffinePolicy,
        at: usize,
    ) {
        self.plan.upsample_into(ratio, from, len, dst, at);
        if let Some(c) = &self.correction {
            let stride = self.spacing / ratio;
            c.add_to(dst, at, len, (self.start * ratio + from) * stride, stride);
        }
    }

    /// The receding hold after the reach: a window of `window` knots of `m`
    /// ticks from the offline plan's final state, to the same target (the
    /// reach's cost on a reach of that length, without its soft start/stop,
    /// plus the regulator terms of [`crate::HoldTerms`]), solved to convergence
    /// before the reach from gravity compensation.
    pub(super) fn hold(
        task: &Task,
        offline: &AffinePolicy,
        m: usize,
        window: usize,
        settings: &MpcSettings,
    ) -> Result<Self, TaskError> {
        let n = task.nq();
        let x_end = offline.x(task.steps);
        // The window's task starts at the final posture, inside the limits
        // (its problem is then set to start at x̄_K itself).
        let (lo, hi) = (&task.limits.q_min, &task.limits.q_max);
        let margin = task.config.limits.margin.max(0.0) + 1e-6;
        let q_start: Vec<f64> = (0..n)
            .map(|i| {
                let (a, b) = (lo[i] + margin, hi[i] - margin);
                if a < b {
                    x_end[i].clamp(a, b)
                } else {
                    0.5 * (lo[i] + hi[i])
                }
            })
            .collect();
        let dt = task.dt * m as f64;
        let hold = task.variant(|c| {
            c.start.q0 = q_start;
            c.horizon.steps = window;
            c.horizon.duration = dt * window as f64;
            c.weights.k_s = 0;
            // What happened during the reach is over: its via points, its
            // release and its hit's velocity are not the hold's (its
            // obstacles stay).
            c.via.clear();
            c.throw = None;
            c.target.velocity = None;
        })?;
        // The regulator terms: the target at every knot (w_p spread over the
        // window: w_p / T_window per second) and the energy from gravity at
        // the plan's final posture.
        let mut u_ref = vec![0.0; n];
        let mut data = wam_model::Data::new(&task.model);
        wam_model::gravity(&task.model, &mut data, &x_end[..n], &mut u_ref);
        let terms = HoldTerms {
            position: crate::terms::TargetPosition {
                weight: task.config.weights.w_p / (dt * window as f64),
                target: task.target_position,
            },
            u_ref,
            posture: {
                let mut jac = vec![0.0; 6 * n];
                wam_model::tool_jacobian(&task.model, &mut data, &x_end[..n], &mut jac);
                let rows = if task.target_rotation.is_some() { 6 } else { 3 };
                crate::terms::JointPosture::in_null_space(
                    settings.hold_posture_weight,
                    &x_end[..n],
                    &jac,
                    rows,
                )
            },
            damping: crate::terms::SquaredNorm {
                weight: settings.hold_damping_weight,
            },
        };
        let warm = Warm::Controls(hold.gravity_compensation().repeat(window));
        let solved = Planner::solved(
            &hold,
            Some(x_end),
            Some(terms),
            warm,
            ("mpc.hold_knots", window),
        )?;
        Ok(Self::from_solved(m, solved, &hold.settings, settings))
    }
}
