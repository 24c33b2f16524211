//! Model-predictive OFC: the reach re-planned from the measured state while
//! the arm moves (issue #14), a shrinking horizon to the task's fixed end
//! time, warm-started from the previous plan.
//!
//! [`ReachMpc::replan`] is one re-plan: from the state measured at control
//! tick k it solves the remaining reach, on knots `knot_spacing` ticks apart
//! (default 1: the task's own 2 ms grid) — on a coarser grid while more than
//! `max_knots` remain — with at most `iterations` iLQG iterations (or
//! `time_budget_s`) and `line_search_steps` step lengths, warm-started by the
//! closed-loop rollout of the previous plan; the result, resampled to the
//! control period, overwrites the plan from tick k on, in place (a re-plan
//! allocates nothing). Timing — when the new plan may be applied, missed
//! deadlines — is [`MpcController`]'s, the controller a control loop calls. With
//! `[limits] mode = "hard"` the re-plans solve the augmented problem with the
//! multipliers of a full constrained solve before the reach, held fixed (no
//! outer iterations at run time).

use ilqg::{
    AffinePolicy, AugmentedCost, ConstrainedProblem, Problem, ProblemError, Settings, Solver,
};

use crate::arm::ArmDynamics;
use crate::collision::TaskConstraints;
use crate::cost::{HoldTerms, ReachingCost};
use crate::task::{Task, TaskError};

mod checks;
mod controller;
mod observer;
mod settings;
use checks::{check_grid, check_replay};
pub use controller::{ticks_until_ready, MpcController, MpcStats, PlanSwitch};
pub use observer::{DisturbanceObserver, DISTURBANCE_BOUND};
pub use settings::{MpcSettings, MAX_LINE_SEARCH_STEPS};

impl std::fmt::Debug for ReachMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let spacings: Vec<usize> = self.levels.iter().map(|l| l.spacing).collect();
        f.debug_struct("ReachMpc")
            .field("settings", &self.settings)
            .field(
                "hard_limits",
                &matches!(self.levels[0].planner, Planner::Hard { .. }),
            )
            .field("spacings", &spacings)
            .field("failed", &self.failed)
            .finish_non_exhaustive()
    }
}

enum Planner {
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
    fn hold_terms_mut(&mut self) -> Option<&mut HoldTerms> {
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
struct Level {
    /// Control ticks per knot.
    spacing: usize,
    /// Knots over the whole reach.
    knots: usize,
    planner: Planner,
    /// The last plan, on this grid's knots from knot `start` on, in buffers
    /// sized for the whole reach (its gains unclamped: a warm start's law).
    plan: AffinePolicy,
    start: usize,
    mu: f64,
    /// The settings of every re-plan (iterations, budget; μ set per re-plan).
    replan_settings: Settings,
    /// The plan and μ before the reach, for [`ReachMpc::reset`].
    initial: (AffinePolicy, f64),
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
    fn new(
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
    fn replan(&mut self, j: usize, x: &[f64], out: &mut AffinePolicy) -> bool {
        let shift = j - self.start;
        self.replan_window(j, shift, j, 0, x, out)
    }

    /// The problem's knots `j..` from `x`, warm-started by the own last plan
    /// `shift` knots on (its last knot held beyond its end); the result becomes
    /// the plan from knot `start` and is written into `out` from tick
    /// `base + start · spacing`.
    fn replan_window(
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
        match self.planner.solve(j, self.knots - j, x, s, &mut law) {
            Ok(sol) if sol.status != ilqg::Status::NonFinite && sol.cost.is_finite() => {
                self.mu = sol.mu;
                self.plan.copy_from_solution(sol);
                self.start = start;
                // Into the control grid from tick base + start · spacing, up
                // to its end.
                let m = self.spacing;
                let tick0 = base + start * m;
                let len = (self.plan.horizon() * m).min(out.horizon().saturating_sub(tick0));
                self.plan.upsample_into(m, 0, len, out, tick0);
                true
            }
            _ => false,
        }
    }

    /// The receding hold after the reach: a window of `window` knots of `m`
    /// ticks from the offline plan's final state, to the same target (the
    /// reach's cost on a reach of that length, without its soft start/stop,
    /// plus the regulator terms of [`crate::HoldTerms`]), solved to convergence
    /// before the reach from gravity compensation.
    fn hold(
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

/// `plan` followed by `ticks` more of its last law (ū_{K−1}, L_{K−1} about
/// x̄_K): the hold's plan before its first re-plan (what `ReachMpc::replan`
/// writes the receding hold into).
pub fn with_hold(plan: &AffinePolicy, ticks: usize) -> AffinePolicy {
    let mut p = plan.clone();
    p.extend_held(ticks);
    p
}

/// The re-planner of one reach (module docs).
pub struct ReachMpc {
    settings: MpcSettings,
    /// The `knot_spacing` grid, then (with `max_knots`) the coarse one.
    levels: Vec<Level>,
    /// The fine level's plan has been taken over from the coarse one.
    handed_over: bool,
    /// The receding hold after the reach (`hold_knots` > 0).
    hold: Option<Level>,
    /// Control ticks of the reach (K).
    steps: usize,
    /// Re-plans whose solve diverged since construction or [`Self::reset`].
    failed: usize,
    /// Where the hold's posture is anchored at its first re-plan.
    anchor: PostureAnchor,
}

/// The hold's posture term is anchored where the hold starts (the measured
/// posture at its first re-plan, and the tool task's null space there), not
/// at the offline plan's x̄_K: re-plans during the reach move the arm along
/// its null space, and pulling it back to x̄_K's posture would pull the
/// tool off the target (measured: 16 mm on the Panda under the heavy plant).
struct PostureAnchor {
    model: std::sync::Arc<wam_model::Model>,
    data: wam_model::Data,
    jac: Vec<f64>,
    /// Tool Jacobian rows the target constrains (3, or 6 for a pose).
    rows: usize,
    anchored: bool,
}

impl ReachMpc {
    /// A re-planner for `task`, starting from `offline` (the task's plan on its
    /// own grid). With `knot_spacing` > 1 the re-plan grid's plan is first
    /// solved to convergence from `offline`, before the reach (not timed), and
    /// so is the coarse grid's with `max_knots`.
    pub fn new(
        task: &Task,
        offline: &AffinePolicy,
        settings: MpcSettings,
    ) -> Result<Self, TaskError> {
        settings.validate()?;
        let m = settings.knot_spacing;
        if !task.steps.is_multiple_of(m) {
            return Err(TaskError::Invalid {
                key: "mpc.knot_spacing".into(),
                value: m.to_string(),
                reason: format!("must divide the task's steps K = {}", task.steps),
            });
        }
        let knots = task.steps / m;
        let mut levels = vec![Level::new(task, offline, m, &settings, "mpc.knot_spacing")?];
        if let Some(c) = settings.coarse_factor(knots) {
            levels.push(Level::new(
                task,
                offline,
                c * m,
                &settings,
                "mpc.max_knots",
            )?);
        }
        let hold = if settings.hold_knots > 0 {
            Some(Level::hold(
                task,
                offline,
                m,
                settings.hold_knots,
                &settings,
            )?)
        } else {
            None
        };
        Ok(Self {
            settings,
            levels,
            handed_over: false,
            hold,
            steps: task.steps,
            failed: 0,
            anchor: PostureAnchor {
                model: task.model.clone(),
                data: wam_model::Data::new(&task.model),
                jac: vec![0.0; 6 * task.nq()],
                rows: if task.target_rotation.is_some() { 6 } else { 3 },
                anchored: false,
            },
        })
    }

    /// Back to the plan before the reach (the next trial of the same task).
    pub fn reset(&mut self) {
        for l in self.levels.iter_mut().chain(self.hold.as_mut()) {
            l.plan.copy_from(&l.initial.0);
            l.start = 0;
            l.mu = l.initial.1;
        }
        self.handed_over = false;
        self.failed = 0;
        self.anchor.anchored = false;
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
    /// the new plan into `out` (the task's full horizon on its control grid,
    /// and the hold's ticks after it with `hold_knots`) from tick `tick` on.
    /// `false`, and `out` unchanged, when `tick` is not on the re-plan grid in
    /// use, the reach is over (without a hold), or the solve failed (NaN): the
    /// previous plan stays.
    pub fn replan(&mut self, tick: usize, x: &[f64], out: &mut AffinePolicy) -> bool {
        let fine = &self.levels[0];
        let (m, knots) = (fine.spacing, fine.knots);
        if out.horizon() < knots * m || !tick.is_multiple_of(m) {
            return false;
        }
        if tick / m >= knots {
            // The receding hold: the window from the measured state, always
            // `hold_knots` ahead, warm-started by the last hold plan.
            let Some(hold) = self.hold.as_mut() else {
                return false;
            };
            let h = (tick - self.steps) / m;
            if tick >= out.horizon() || h < hold.start {
                return false;
            }
            let a = &mut self.anchor;
            if !a.anchored {
                let n = a.model.nq();
                wam_model::tool_jacobian(&a.model, &mut a.data, &x[..n], &mut a.jac);
                if let Some(terms) = hold.planner.hold_terms_mut() {
                    terms.posture.set_in_null_space(&x[..n], &a.jac, a.rows);
                }
                a.anchored = true;
            }
            let shift = h - hold.start;
            let done = hold.replan_window(0, shift, h, self.steps, x, out);
            if !done {
                self.failed += 1;
            }
            return done;
        }
        let j = tick / m;
        let cap = self.settings.max_knots;
        let on_coarse = self.levels.len() > 1 && knots - j > cap;
        let done = if on_coarse {
            let coarse = &mut self.levels[1];
            if !tick.is_multiple_of(coarse.spacing) || tick / coarse.spacing < coarse.start {
                return false;
            }
            coarse.replan(tick / coarse.spacing, x, out)
        } else {
            if self.levels.len() > 1 && !self.handed_over {
                // The first fine re-plan starts from the coarse plan.
                let (fine, coarse) = self.levels.split_at_mut(1);
                let c = coarse[0].spacing / m;
                let (fine, coarse) = (&mut fine[0], &coarse[0]);
                let end = (coarse.start + coarse.plan.horizon()) * c;
                fine.plan.set_horizon(end - j);
                let from = j - coarse.start * c;
                coarse
                    .plan
                    .upsample_into(c, from, end - j, &mut fine.plan, 0);
                fine.start = j;
                fine.mu = coarse.mu;
                self.handed_over = true;
            }
            let fine = &mut self.levels[0];
            if j < fine.start {
                return false;
            }
            fine.replan(j, x, out)
        };
        if !done {
            self.failed += 1;
        }
        done
    }
}
