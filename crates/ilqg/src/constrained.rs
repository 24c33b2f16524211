//! Augmented-Lagrangian iLQG: inequality constraints on states and controls
//! (ALTRO's outer loop, Howell, Jackson & Manchester, IROS 2019; the
//! multiplier and penalty updates of Bertsekas, *Constrained Optimization and
//! Lagrange Multiplier Methods*, 1982, ch. 2–3).
//!
//! Outer iteration j solves, with iLQG and warm-started from the previous
//! controls, the unconstrained problem whose cost is the objective plus
//! ψ(c, λ, μ) for every constraint ([`crate::AugmentedCost`]). Then
//! - the multipliers become `λ ← max(0, λ + μ c)`: the first-order estimate of
//!   the KKT multipliers at that solution (the inner stationarity condition is
//!   ∇J + Σ max(0, λ + μ c) ∇c = 0);
//! - the penalty of every constraint still violated by more than
//!   [`AlSettings::constraint_tolerance`] is multiplied by
//!   [`AlSettings::penalty_factor`], up to [`AlSettings::penalty_max`].
//!
//! It stops when the inner solve converged *and* the largest violation is
//! within the tolerance (status `Converged`); with `ConstraintViolation` when
//! a constraint is still violated and either the outer iterations are spent
//! or, at the largest penalty, an outer iteration no longer halves the
//! violation (infeasible, or too hard for the settings; the violation is in
//! [`crate::Solution::constraint_violation`]);
//! with the inner status if an inner solve fails. Control bounds stay in the
//! inner box QP. The returned feedback gains are the final inner problem's:
//! u = ū + L(x − x̄) is the controller that plan was optimised with.

use serde::{Deserialize, Serialize};

use crate::constraints::{AugmentedCost, Constraints};
use crate::observer::Observer;
use crate::problem::{Problem, ProblemError};
use crate::settings::{BoundsStrategy, ConstraintSettingsError, Settings};
use crate::solver::{Solution, Solver, Status};
use crate::traits::{Cost, Dynamics};

/// Settings of the augmented-Lagrangian outer loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlSettings {
    /// The largest violation max(0, c) accepted at convergence, in the
    /// constraints' units. Default 1e-5.
    pub constraint_tolerance: f64,
    /// The penalty μ every constraint starts with. Default 1.
    pub penalty_initial: f64,
    /// The factor a still-violated constraint's penalty grows by per outer
    /// iteration. Default 10.
    pub penalty_factor: f64,
    /// The largest penalty. Default 1e9.
    pub penalty_max: f64,
    /// The most outer iterations. Default 30.
    pub max_outer_iterations: usize,
    /// Which penalties grow after an outer iteration that leaves a
    /// constraint violated. Default `uniform`.
    pub penalty_update: PenaltyUpdate,
    /// The inner bounds strategy of the first outer iteration (`None`: the
    /// inner settings' own). Default `best-of-both`: the first inner problem
    /// is solved from the same start with the box QP and unconstrained-first,
    /// and the lower cost goes on (a two-start screening: on the random-target
    /// suite either strategy alone ends in a worse basin on some arms).
    pub first_bounds_strategy: Option<BoundsStrategy>,
}

/// Which penalties an outer iteration raises while a constraint is violated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PenaltyUpdate {
    /// Every constraint's (ALTRO's rule). On the WAM7 reaching tasks with hard
    /// limits: 138–196 iterations, against 173–304 for `violated`, at costs
    /// within 0.06 % (docs/ofc-costs.md, "Hard limits").
    Uniform,
    /// Only the penalties of the constraints violated beyond the tolerance.
    /// A constraint that becomes active late starts at a low penalty, so the
    /// active set keeps moving for more outer iterations.
    Violated,
}

impl Default for AlSettings {
    fn default() -> Self {
        Self {
            constraint_tolerance: 1e-5,
            penalty_initial: 1.0,
            penalty_factor: 10.0,
            penalty_max: 1e9,
            max_outer_iterations: 30,
            penalty_update: PenaltyUpdate::Uniform,
            first_bounds_strategy: Some(BoundsStrategy::BestOfBoth),
        }
    }
}

impl AlSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConstraintSettingsError> {
        let bad = |field: &'static str, value: f64, requirement: &'static str| {
            Err(ConstraintSettingsError {
                solver: "augmented-Lagrangian",
                field,
                value,
                requirement,
            })
        };
        if !(self.constraint_tolerance.is_finite() && self.constraint_tolerance > 0.0) {
            return bad(
                "constraint_tolerance",
                self.constraint_tolerance,
                "must be finite and > 0",
            );
        }
        if !(self.penalty_initial.is_finite() && self.penalty_initial > 0.0) {
            return bad(
                "penalty_initial",
                self.penalty_initial,
                "must be finite and > 0",
            );
        }
        if !(self.penalty_factor.is_finite() && self.penalty_factor > 1.0) {
            return bad(
                "penalty_factor",
                self.penalty_factor,
                "must be finite and > 1",
            );
        }
        if !(self.penalty_max.is_finite() && self.penalty_max >= self.penalty_initial) {
            return bad(
                "penalty_max",
                self.penalty_max,
                "must be finite and >= penalty_initial",
            );
        }
        if !(1..=10_000).contains(&self.max_outer_iterations) {
            return bad(
                "max_outer_iterations",
                self.max_outer_iterations as f64,
                "must be between 1 and 10000",
            );
        }
        Ok(())
    }
}

/// A problem with inequality constraints: the objective's [`Problem`] with
/// its cost wrapped in the [`AugmentedCost`] that carries the multipliers and
/// penalties between solves (so a re-plan warm-starts them too).
#[derive(Debug)]
pub struct ConstrainedProblem<D, C, G> {
    pub(crate) inner: Problem<D, AugmentedCost<C, G>>,
    /// Multipliers and penalties not set by a solve yet: the next solve
    /// starts from λ = 0 and its settings' initial penalty.
    pub(crate) cold: bool,
}

impl<D: Dynamics, C: Cost, G: Constraints> ConstrainedProblem<D, C, G> {
    /// `problem` subject to `constraints`; the first solve starts cold.
    pub fn new(problem: Problem<D, C>, constraints: G) -> Self {
        let (kk, nx, nu) = (problem.horizon(), problem.nx(), problem.nu());
        Self {
            inner: problem.map_cost(|cost| AugmentedCost::new(cost, constraints, kk, nx, nu)),
            cold: true,
        }
    }

    /// The unconstrained problem the inner iLQG solves (dynamics, augmented
    /// cost, x₀, K, control bounds).
    pub fn inner(&self) -> &Problem<D, AugmentedCost<C, G>> {
        &self.inner
    }

    /// The objective.
    pub fn cost(&self) -> &C {
        &self.inner.cost.cost
    }

    /// The constraints.
    pub fn constraints(&self) -> &G {
        &self.inner.cost.constraints
    }

    /// Replaces x₀ (a re-plan from a measured state).
    pub fn set_x0(&mut self, x0: &[f64]) -> Result<(), ProblemError> {
        self.inner.set_x0(x0)
    }

    /// The objective, to change between solves (e.g. its own time offset).
    pub fn cost_mut(&mut self) -> &mut C {
        &mut self.inner.cost.cost
    }

    /// A shrinking-horizon re-plan: the problem's knot 0 becomes stored knot
    /// `offset` (whose multipliers and penalties it uses) and the horizon
    /// `horizon`; `offset + horizon` may not pass the original horizon.
    pub fn set_window(&mut self, offset: usize, horizon: usize) -> Result<(), ProblemError> {
        let m = self.inner.cost.constraints.max_len().max(1);
        let stored = self.inner.cost.multipliers.len() / m;
        let original = if self.inner.cost.constraints.max_len() == 0 {
            usize::MAX
        } else {
            stored - 1
        };
        if offset + horizon > original {
            return Err(ProblemError::Dimension {
                what: "re-plan window end (offset + horizon)",
                expected: original,
                got: offset + horizon,
            });
        }
        self.inner.set_horizon(horizon)?;
        self.inner.cost.horizon = horizon;
        self.inner.cost.knot_offset = offset;
        Ok(())
    }

    /// The multipliers λ ≥ 0 at knot k, as the last solve left them.
    pub fn multipliers(&self, k: usize) -> &[f64] {
        self.inner.cost.multipliers(k)
    }

    /// The penalties μ at knot k, as the last solve left them.
    pub fn penalties(&self, k: usize) -> &[f64] {
        self.inner.cost.penalties(k)
    }

    /// The largest penalty of the problem's window (the primal-dual
    /// solver's schedule runs on it).
    pub(crate) fn penalty_scale(&self) -> f64 {
        let c = &self.inner.cost;
        let kk = self.inner.horizon();
        let (first, last) = (c.slot(0), c.slot(kk) + c.constraints.len(kk));
        c.penalties[first..last.min(c.penalties.len())]
            .iter()
            .fold(0.0f64, |m, &v| m.max(v))
    }

    /// Forgets the multipliers and penalties: the next solve starts cold.
    pub fn reset_multipliers(&mut self) {
        self.cold = true;
    }

    /// The largest violation max(0, c_k,i) of a trajectory (x: (K+1)·nx,
    /// u: K·nu).
    pub fn violation(&self, ws: &mut G::Workspace, x: &[f64], u: &[f64], c: &mut [f64]) -> f64 {
        let (nx, nu, kk) = (self.inner.nx(), self.inner.nu(), self.inner.horizon());
        let g = &self.inner.cost.constraints;
        let mut worst = 0.0f64;
        for k in 0..=kk {
            let m = g.len(k);
            if m == 0 {
                continue;
            }
            let uk = if k < kk {
                &u[k * nu..(k + 1) * nu]
            } else {
                &[]
            };
            g.evaluate(ws, k, &x[k * nx..(k + 1) * nx], uk, &mut c[..m]);
            for &v in &c[..m] {
                worst = if v.is_nan() { f64::NAN } else { worst.max(v) };
            }
        }
        worst
    }
}

/// The augmented-Lagrangian solver (module docs): an iLQG [`Solver`] for the
/// inner problems and the outer loop's buffers.
pub struct ConstrainedSolver<D: Dynamics, C: Cost, G: Constraints> {
    inner: Solver<D, AugmentedCost<C, G>>,
    al: AlSettings,
    sol: Solution,
    u: Vec<f64>,
    c: Vec<f64>,
    cost_ws: C::Workspace,
    constraint_ws: G::Workspace,
}

impl<D: Dynamics, C: Cost, G: Constraints> std::fmt::Debug for ConstrainedSolver<D, C, G> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstrainedSolver")
            .field("inner", &self.inner)
            .field("al", &self.al)
            .finish_non_exhaustive()
    }
}

impl<D: Dynamics, C: Cost, G: Constraints> ConstrainedSolver<D, C, G> {
    /// A solver sized for `problem`; `settings` for the inner solves.
    pub fn new(
        problem: &ConstrainedProblem<D, C, G>,
        settings: Settings,
        al: AlSettings,
    ) -> Result<Self, ProblemError> {
        al.validate()?;
        let inner = Solver::new(&problem.inner, settings)?;
        let sol = inner.solution().clone();
        Ok(Self {
            inner,
            al,
            sol,
            u: vec![0.0; problem.inner.horizon() * problem.inner.nu()],
            c: vec![0.0; problem.constraints().max_len()],
            cost_ws: problem.cost().workspace(),
            constraint_ws: problem.constraints().workspace(),
        })
    }

    /// The outer loop's settings.
    pub fn al_settings(&self) -> &AlSettings {
        &self.al
    }

    /// The latest solution: the final inner problem's trajectory and gains;
    /// `cost` is the objective J alone (without the augmented terms),
    /// `cost_history` the final inner solve's (of its augmented cost),
    /// `iterations` the inner iterations of all outer ones.
    pub fn solution(&self) -> &Solution {
        &self.sol
    }

    /// Solves from the controls `u_init` (K·nu) and the multipliers and
    /// penalties `problem` holds (zero and `penalty_initial` for a new
    /// problem; a previous solve's for a warm start), leaving the final
    /// multipliers in `problem`.
    pub fn solve(
        &mut self,
        problem: &mut ConstrainedProblem<D, C, G>,
        u_init: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        if problem.cold {
            problem.inner.cost.multipliers.fill(0.0);
            problem.inner.cost.penalties.fill(self.al.penalty_initial);
            problem.cold = false;
        }
        // A shorter horizon (a re-plan window) fits in the buffers.
        let len = problem.inner.horizon() * problem.inner.nu();
        if len <= self.u.capacity() {
            self.u.resize(len, 0.0);
        }
        if u_init.len() != self.u.len() {
            return Err(ProblemError::Dimension {
                what: "u_init (K·nu)",
                expected: self.u.len(),
                got: u_init.len(),
            });
        }
        self.u.copy_from_slice(u_init);
        let base_settings = self.inner.settings().clone();
        if let Some(b) = self.al.first_bounds_strategy {
            let mut s = base_settings.clone();
            s.bounds_strategy = b;
            self.inner.set_settings(s)?;
        }
        let (mut iterations, mut outer) = (0, 0);
        let mut total_s = 0.0;
        let mut previous_violation = f64::INFINITY;
        let status = loop {
            outer += 1;
            let sol = self.inner.solve(&problem.inner, &self.u, observer)?;
            iterations += sol.iterations;
            total_s += sol.timings.total_s;
            self.u.copy_from_slice(sol.u_nominal());
            let inner_status = sol.status;
            let mu_next = sol.mu;
            let violation = {
                let x = self.inner.solution().x_nominal();
                problem.violation(&mut self.constraint_ws, x, &self.u, &mut self.c)
            };
            if !matches!(inner_status, Status::Converged | Status::IterationLimit) {
                break inner_status;
            }
            if violation.is_nan() {
                break Status::NonFinite;
            }
            let satisfied = violation <= self.al.constraint_tolerance;
            if satisfied && inner_status == Status::Converged {
                self.update_multipliers(problem, false);
                break Status::Converged;
            }
            let saturated = self.update_multipliers(problem, true);
            if outer >= self.al.max_outer_iterations {
                break if satisfied {
                    inner_status
                } else {
                    Status::ConstraintViolation
                };
            }
            // At the largest penalty only the multipliers still move: a
            // violation that no longer shrinks will not go.
            if !satisfied && saturated && violation > 0.5 * previous_violation {
                break Status::ConstraintViolation;
            }
            previous_violation = violation;
            // The next inner solve starts with the trust region this one
            // ended with.
            let mut s = base_settings.clone();
            s.mu_init = mu_next.max(s.mu_init);
            self.inner.set_settings(s)?;
        };
        self.inner.set_settings(base_settings)?;
        self.finish(problem, status, iterations, outer, total_s);
        Ok(&self.sol)
    }

    /// λ ← max(0, λ + μ c) at the current solution; with `grow`, the penalty
    /// of each constraint violated beyond the tolerance grows. Returns whether
    /// every still-violated constraint's penalty is at its maximum.
    fn update_multipliers(
        &mut self,
        problem: &mut ConstrainedProblem<D, C, G>,
        grow: bool,
    ) -> bool {
        let p = &mut problem.inner;
        let (nx, nu, kk) = (p.nx(), p.nu(), p.horizon());
        let x = self.inner.solution().x_nominal();
        let cost = &mut p.cost;
        let mut saturated = true;
        for k in 0..=kk {
            let m = cost.constraints.len(k);
            if m == 0 {
                continue;
            }
            let uk = if k < kk {
                &self.u[k * nu..(k + 1) * nu]
            } else {
                &[]
            };
            cost.constraints.evaluate(
                &mut self.constraint_ws,
                k,
                &x[k * nx..(k + 1) * nx],
                uk,
                &mut self.c[..m],
            );
            let slot = cost.slot(k);
            for i in 0..m {
                let j = slot + i;
                let (ci, mu) = (self.c[i], cost.penalties[j]);
                cost.multipliers[j] = (cost.multipliers[j] + mu * ci).max(0.0);
                let grows = match self.al.penalty_update {
                    PenaltyUpdate::Uniform => true,
                    PenaltyUpdate::Violated => ci > self.al.constraint_tolerance,
                };
                if grow && grows {
                    let grown = (mu * self.al.penalty_factor).min(self.al.penalty_max);
                    if grown > mu {
                        saturated = false;
                    }
                    cost.penalties[j] = grown;
                }
            }
        }
        saturated
    }

    fn finish(
        &mut self,
        problem: &ConstrainedProblem<D, C, G>,
        status: Status,
        iterations: usize,
        outer: usize,
        total_s: f64,
    ) {
        self.inner.solution().copy_into(&mut self.sol);
        let (nx, nu, kk) = (
            problem.inner.nx(),
            problem.inner.nu(),
            problem.inner.horizon(),
        );
        let cost = problem.cost();
        let (x, u) = (self.sol.x_nominal(), self.sol.u_nominal());
        let mut j = 0.0;
        for k in 0..kk {
            j += cost.running(
                &mut self.cost_ws,
                k,
                &x[k * nx..(k + 1) * nx],
                &u[k * nu..(k + 1) * nu],
            );
        }
        j += cost.terminal(&mut self.cost_ws, &x[kk * nx..]);
        let violation = problem.violation(&mut self.constraint_ws, x, u, &mut self.c);
        self.sol.cost = j;
        self.sol.status = status;
        self.sol.iterations = iterations;
        self.sol.outer_iterations = outer;
        self.sol.constraint_violation = violation;
        self.sol.timings.total_s = total_s;
    }
}
