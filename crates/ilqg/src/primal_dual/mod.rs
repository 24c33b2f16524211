//! Primal-dual augmented-Lagrangian iLQG: inequality constraints
//! `c_k(x_k, u_k) ≤ 0` in **one** iLQG loop whose multipliers move while it
//! iterates (after ProxDDP, Jallet et al., IROS 2022 / T-RO 2025, with the
//! bound-constrained Lagrangian schedule of Conn, Gould & Toint, in Nocedal &
//! Wright, *Numerical Optimization*, Alg. 17.4), stopped on the KKT
//! conditions.
//!
//! Every iteration linearises the augmented Lagrangian
//! `L_A = J + Σ_{k,i} max(0, λ_e,ki + ρ c_ki)² / (2ρ)` ([`AugmentedCost`]) at
//! the nominal, where λ_e are the multiplier estimates and ρ the penalty; the
//! duals of the nominal are λ = max(0, λ_e + ρ c), so they move with every
//! step the primal takes, and the backward pass's Newton step on L_A is the
//! primal part of the primal-dual Newton step on the KKT system (for
//! constraints linear in (x, u), as boxes are, the two coincide). The line
//! search is on L_A. After each backward pass:
//!
//! 1. **KKT test** (converged): the model decrease of the full step within
//!    `Settings::tol_stationarity` (1 + |L_A|) (the stationarity of the
//!    Lagrangian at λ, [`crate::Stopping::Kkt`]), the largest violation within
//!    [`PrimalDualSettings::tol_feasibility`] and the complementarity
//!    max min(λ_i, −c_i) within [`PrimalDualSettings::tol_complementarity`].
//! 2. **Multiplier and penalty update** once the subproblem is solved to its
//!    current tolerance ω (the model decrease within ω): if the violation is
//!    within the current target η, the estimates take the duals, λ_e ← λ,
//!    and ω and η tighten by their factors; otherwise the penalty ρ grows by
//!    `penalty_factor`. The cost's derivatives are then recomputed (the
//!    dynamics' are kept) and the backward pass repeated, in the same
//!    iteration: no inner solve restarts, the regularisation and the
//!    iteration count carry on.
//!
//! The returned feedback gains are the last backward pass's: those of L_A at
//! the final multipliers and penalty. On an active constraint the term
//! ρ ∇c ∇cᵀ stiffens V_xx along its normal, so the plan's feedback holds the
//! plant against that limit with a gain that grows with ρ; on an inactive one
//! (λ = 0) it changes nothing. Control bounds stay in the box QP.
//!
//! With control bounds and [`crate::BoundsStrategy::BestOfBoth`] the first
//! subproblem is **screened**: run from the same start once without the
//! bounds (then clamped into the box, `UnconstrainedFirst`) and once with the
//! box QP, each to its tolerance ω or for
//! [`PrimalDualSettings::screening_iterations`], and the lower L_A goes on.
//! The two starts often reach different local minima of a 7-DoF reach; the
//! iteration count includes both.
//!
//! A problem whose violation no longer halves while ρ is at its maximum ends
//! with [`Status::ConstraintViolation`] and the violation in
//! [`Solution::constraint_violation`]; it is never reported converged.

use std::time::Instant;

use crate::constraints::{AugmentedCost, Constraints};
use crate::observer::{Control, KktResiduals, Observer};
use crate::problem::ProblemError;
use crate::settings::{Settings, Stopping};
use crate::solver::{Solution, Solver, Status};
use crate::traits::{Cost, Dynamics};
use crate::ConstrainedProblem;

mod settings;
mod updates;
pub use settings::PrimalDualSettings;

/// A model decrease (relative to 1 + |L_A|) at or below this is rounding: no
/// line search can tell it from zero.
const ROUNDING: f64 = 1e-14;

/// Iterations in a row at [`ROUNDING`] (each moving the multipliers or the
/// penalty) after which the solve stops: the tolerances ask for more than
/// the arithmetic resolves.
const MAX_STALLED: usize = 10;

/// The primal-dual solver (module docs): an iLQG [`Solver`] on the augmented
/// Lagrangian and the buffers of its multiplier updates.
pub struct PrimalDualSolver<D: Dynamics, C: Cost, G: Constraints> {
    inner: Solver<D, AugmentedCost<C, G>>,
    pd: PrimalDualSettings,
    sol: Solution,
    c: Vec<f64>,
    cost_ws: C::Workspace,
    constraint_ws: G::Workspace,
}

impl<D: Dynamics, C: Cost, G: Constraints> std::fmt::Debug for PrimalDualSolver<D, C, G> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PrimalDualSolver")
            .field("inner", &self.inner)
            .field("pd", &self.pd)
            .finish_non_exhaustive()
    }
}

/// How a run of the iteration loop ended.
enum Outcome {
    /// The solve ended with this status.
    Done(Status),
    /// A screened start solved the first subproblem to its tolerance, or ran
    /// its `screening_iterations`.
    Screened,
}

/// The iteration loop's state: the iLQG schedule and the multiplier
/// schedule's tolerances and counters.
struct LoopVars {
    st: crate::solver::LoopState,
    rho: f64,
    omega: f64,
    eta: f64,
    updates: usize,
    /// The violation at the last penalty increase that found ρ at its
    /// maximum: a violation that no longer halves there will not go.
    violation_at_max: f64,
    /// Iterations in a row whose model decrease was at rounding level.
    stalled: usize,
    /// BoundsStrategy::UnconstrainedFirst: the control bounds come into force
    /// once the first subproblem is solved without them.
    unconstrained_phase: bool,
}

/// The constraint state of a nominal: its violation, complementarity, and
/// whether the subproblem's penalties are at their maximum.
#[derive(Clone, Copy, Debug)]
struct Residuals {
    feasibility: f64,
    complementarity: f64,
}

impl<D: Dynamics, C: Cost, G: Constraints> PrimalDualSolver<D, C, G> {
    /// A solver sized for `problem`. `settings` are the iLQG settings (its
    /// `stopping` is taken as [`Stopping::Kkt`] whatever it says: the
    /// multiplier schedule runs on the model decrease).
    pub fn new(
        problem: &ConstrainedProblem<D, C, G>,
        settings: Settings,
        pd: PrimalDualSettings,
    ) -> Result<Self, ProblemError> {
        pd.validate()?;
        let settings = Settings {
            stopping: Stopping::Kkt,
            ..settings
        };
        let inner = Solver::new(problem.inner(), settings)?;
        let sol = inner.solution().clone();
        Ok(Self {
            inner,
            pd,
            sol,
            c: vec![0.0; problem.constraints().max_len()],
            cost_ws: problem.cost().workspace(),
            constraint_ws: problem.constraints().workspace(),
        })
    }

    /// The constraint settings.
    pub fn primal_dual_settings(&self) -> &PrimalDualSettings {
        &self.pd
    }

    /// The iLQG settings.
    pub fn settings(&self) -> &Settings {
        self.inner.settings()
    }

    /// The latest solution: trajectory and gains of the last iterate; `cost`
    /// is the objective J alone (without the augmented terms),
    /// `cost_history` that of L_A after every accepted step (it jumps where
    /// the multipliers or the penalty changed), `outer_iterations` the number
    /// of multiplier and penalty updates.
    pub fn solution(&self) -> &Solution {
        &self.sol
    }

    /// Solves from the controls `u_init` (K·nu) and the multipliers and
    /// penalties `problem` holds (λ_e = 0 and `penalty_initial` for a new
    /// problem; a previous solve's for a warm start: a re-plan passes them
    /// on), leaving the final ones in `problem`. With control bounds and
    /// [`crate::BoundsStrategy::BestOfBoth`] the first subproblem is screened:
    /// solved to its tolerance (or for [`PrimalDualSettings::screening_iterations`])
    /// once unconstrained-first and once with the box QP from the same start,
    /// and the lower augmented Lagrangian goes on (iterations count both).
    pub fn solve(
        &mut self,
        problem: &mut ConstrainedProblem<D, C, G>,
        u_init: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        let start = Instant::now();
        if problem.cold {
            problem.inner.cost.multipliers.fill(0.0);
            problem.inner.cost.penalties.fill(self.pd.penalty_initial);
            problem.cold = false;
        }
        if problem.inner.horizon() != self.inner.solution().horizon() {
            self.inner.set_horizon(problem.inner.horizon())?;
        }
        let sol = self.inner.solution();
        if problem.inner.nx() != sol.nx() || problem.inner.nu() != sol.nu() {
            return Err(ProblemError::Dimension {
                what: "problem (nx, nu) differs from the solver's",
                expected: sol.nx() * 1000 + sol.nu(),
                got: problem.inner.nx() * 1000 + problem.inner.nu(),
            });
        }
        let strategy = self.inner.settings().bounds_strategy;
        let bounded = problem.inner.bounds().is_some();
        let screen = bounded && strategy == crate::BoundsStrategy::BestOfBoth;
        let j0 = self
            .inner
            .start_nominal(&problem.inner, u_init, None, start)?;
        let status = if !j0.is_finite() {
            Status::NonFinite
        } else if screen {
            self.screened(problem, u_init, observer, start)?
        } else {
            let unconstrained = bounded && strategy != crate::BoundsStrategy::BoxQp;
            let mut v = self.loop_vars(problem, unconstrained);
            match self.iterate(problem, observer, start, &mut v, 1, false) {
                Outcome::Done(s) => s,
                Outcome::Screened => unreachable!("not screening"),
            }
        };
        if status != Status::NonFinite {
            // The problem keeps the duals of the final iterate, λ = max(0,
            // λ_e + ρ c): the multipliers of the solution, and the next
            // solve's warm start.
            self.update_multipliers(problem);
        }
        self.finish(problem, status, start);
        Ok(&self.sol)
    }

    /// [`Self::solve`] with the first subproblem screened from both bounds
    /// strategies (the first nominal already rolled out from `u_init`). The
    /// screened starts end before any multiplier or penalty update, so both
    /// solve the same subproblem.
    fn screened(
        &mut self,
        problem: &mut ConstrainedProblem<D, C, G>,
        u_init: &[f64],
        observer: &mut dyn Observer,
        start: Instant,
    ) -> Result<Status, ProblemError> {
        // Unconstrained-first to its first subproblem, kept aside.
        let mut first = self.loop_vars(problem, true);
        if let Outcome::Done(s) = self.iterate(problem, observer, start, &mut first, 1, true) {
            return Ok(s);
        }
        let first_iterations = self.inner.solution().iterations;
        self.inner.keep_aside();
        // The box QP from the same start.
        let j0 = self
            .inner
            .start_nominal(&problem.inner, u_init, None, start)?;
        let mut second = self.loop_vars(problem, false);
        let outcome = if j0.is_finite() {
            self.iterate(
                problem,
                observer,
                start,
                &mut second,
                first_iterations + 1,
                true,
            )
        } else {
            Outcome::Done(Status::NonFinite)
        };
        let second_cost = match outcome {
            Outcome::Screened | Outcome::Done(Status::Converged) => self.inner.solution().cost,
            Outcome::Done(_) => f64::INFINITY,
        };
        let total = first_iterations.max(self.inner.solution().iterations);
        let mut v = if self.inner.aside_cost() <= second_cost || second_cost.is_nan() {
            self.inner.take_back_aside();
            first.st.need_linearize = true;
            first.st.kkt = None;
            first
        } else {
            self.inner.merge_aside_timings();
            if let Outcome::Done(s) = outcome {
                return Ok(s);
            }
            second
        };
        self.inner.set_iterations(total);
        Ok(
            match self.iterate(problem, observer, start, &mut v, total + 1, false) {
                Outcome::Done(s) => s,
                Outcome::Screened => unreachable!("not screening"),
            },
        )
    }

    /// The loop's state at the start of a solve (or of one screened start).
    fn loop_vars(&self, problem: &ConstrainedProblem<D, C, G>, unconstrained: bool) -> LoopVars {
        let s = self.inner.settings();
        let rho = problem.penalty_scale();
        let (omega, eta) = self.tolerances_at(rho);
        LoopVars {
            st: self.inner.loop_state(&problem.inner, s.mu_init),
            rho,
            omega,
            eta,
            updates: 0,
            violation_at_max: f64::INFINITY,
            stalled: 0,
            unconstrained_phase: unconstrained,
        }
    }

    /// The bound-constrained Lagrangian schedule's tolerances (ω, η) after a
    /// penalty change to ρ (Nocedal & Wright, Alg. 17.4, in the penalty
    /// normalised by its start: ω = ω₀ / r, η = η₀ / r^0.1, r = ρ / ρ_ref).
    fn tolerances_at(&self, rho: f64) -> (f64, f64) {
        let r = rho / self.rho_ref();
        let s = self.inner.settings();
        (
            (self.pd.subproblem_tolerance / r).max(s.tol_stationarity),
            (self.pd.feasibility_target / r.powf(0.1)).max(self.pd.tol_feasibility),
        )
    }

    fn rho_ref(&self) -> f64 {
        self.pd.penalty_initial / self.pd.penalty_factor
    }

    /// The iteration loop (module docs), from iteration `first_iter`; with
    /// `screening`, it returns [`Outcome::Screened`] once the first
    /// subproblem is solved to its tolerance or after `screening_iterations`,
    /// before any update.
    fn iterate(
        &mut self,
        problem: &mut ConstrainedProblem<D, C, G>,
        observer: &mut dyn Observer,
        start: Instant,
        v: &mut LoopVars,
        first_iter: usize,
        screening: bool,
    ) -> Outcome {
        let s = self.inner.settings().clone();
        let (floor_s, floor_p) = (s.tol_stationarity, self.pd.tol_feasibility);
        self.inner.set_bounds_active(!v.unconstrained_phase);
        let status = 'solve: {
            for iter in first_iter..=s.max_iterations {
                if let Some(limit) = s.time_limit_s {
                    if start.elapsed().as_secs_f64() > limit {
                        break 'solve Status::TimeLimit;
                    }
                }
                let st = &mut v.st;
                self.inner.set_iterations(iter);
                let mut stats = self.inner.new_stats(iter, st.mu);
                let linearized = st.need_linearize;
                if !self
                    .inner
                    .linearize_if_needed(&problem.inner, st, &mut stats)
                {
                    break 'solve Status::NonFinite;
                }
                if linearized || st.kkt.is_none() {
                    st.kkt = Some(self.residuals(problem));
                }
                if let Err(status) = self
                    .inner
                    .backward_regularized(&problem.inner, st, &mut stats)
                {
                    break 'solve status;
                }
                let kkt = st.kkt.expect("computed above");
                let decrease = self.inner.model_decrease();
                if screening
                    && (decrease <= v.omega
                        || iter + 1 - first_iter >= self.pd.screening_iterations)
                {
                    stats.kkt = Some(kkt);
                    if observer.observe(&stats) == Control::Stop {
                        break 'solve Status::StoppedByObserver;
                    }
                    return Outcome::Screened;
                }
                if v.unconstrained_phase && decrease <= v.omega {
                    // UnconstrainedFirst: the subproblem without the control
                    // bounds is solved; they come into force now.
                    v.unconstrained_phase = false;
                    match self.inner.enter_bounds(&problem.inner) {
                        None => break 'solve Status::NonFinite,
                        Some(true) => {
                            st.need_linearize = true;
                            let _ = observer.observe(&stats);
                            continue;
                        }
                        Some(false) => {
                            if let Err(status) =
                                self.inner
                                    .backward_regularized(&problem.inner, st, &mut stats)
                            {
                                break 'solve status;
                            }
                        }
                    }
                }
                let decrease = self.inner.model_decrease();
                if decrease <= s.tol_stationarity
                    && kkt.feasibility <= self.pd.tol_feasibility
                    && kkt.complementarity <= self.pd.tol_complementarity
                {
                    stats.kkt = Some(kkt);
                    if observer.observe(&stats) == Control::Stop {
                        break 'solve Status::StoppedByObserver;
                    }
                    break 'solve Status::Converged;
                }
                if decrease <= v.omega {
                    // The subproblem is solved to its tolerance: update.
                    let floors = (floor_s, floor_p);
                    if let Err(status) =
                        self.outer_update(problem, kkt, v, &mut stats, observer, floors)
                    {
                        break 'solve status;
                    }
                }
                let st = &mut v.st;
                stats.kkt = st.kkt;
                if self.inner.model_decrease() <= ROUNDING {
                    // Nothing a line search could measure: the full step is
                    // taken if its cost is the nominal's to rounding (the
                    // multipliers moved above, and the primal must follow
                    // them), else the nominal stays.
                    if let Some(accepted) = self.inner.rounding_step(&problem.inner, ROUNDING) {
                        self.inner.take_step(st, &accepted, &mut stats);
                    }
                    v.stalled += 1;
                    if observer.observe(&stats) == Control::Stop {
                        break 'solve Status::StoppedByObserver;
                    }
                    if v.stalled >= MAX_STALLED {
                        break 'solve Status::LineSearchFailed;
                    }
                    continue;
                }
                v.stalled = 0;
                match self.inner.line_search(&problem.inner, st, &mut stats) {
                    Some(accepted) => {
                        self.inner.take_step(st, &accepted, &mut stats);
                        if observer.observe(&stats) == Control::Stop {
                            break 'solve Status::StoppedByObserver;
                        }
                    }
                    None => {
                        if observer.observe(&stats) == Control::Stop {
                            break 'solve Status::StoppedByObserver;
                        }
                        if let Err(status) = self.inner.reject_step(st) {
                            break 'solve status;
                        }
                    }
                }
            }
            Status::IterationLimit
        };
        self.inner.set_mu(v.st.mu);
        self.inner.set_kkt(v.st.kkt);
        self.inner.set_bounds_active(true);
        self.sol.outer_iterations = v.updates;
        // A solve that could not go on while a constraint is still violated
        // beyond its tolerance ends on the violation, whatever stopped it.
        let violated =
            v.st.kkt
                .is_some_and(|k| k.feasibility.is_nan() || k.feasibility > self.pd.tol_feasibility);
        Outcome::Done(match status {
            Status::LineSearchFailed | Status::RegularizationLimit if violated => {
                Status::ConstraintViolation
            }
            other => other,
        })
    }
}
