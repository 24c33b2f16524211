//! The iLQG / DDP iteration (Todorov & Li 2005; Tassa, Erez & Todorov 2012;
//! control limits after Tassa, Mansard & Todorov 2014).

use std::time::Instant;

use crate::boxqp::BoxQp;
use crate::linalg::{gemm, view, view_mut, CholeskyScratch};
use crate::observer::{Control, IterStats, Observer};
use crate::policy::AffinePolicy;
use crate::problem::{check_finite, Problem, ProblemError};
use crate::settings::{BoundsStrategy, Regularization, Settings};
use crate::traits::{Cost, Dynamics, SecondOrderStructure, StageDerivatives};

/// How a solve ended. Numerical trouble is a status, never a panic or an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Status {
    /// A stopping criterion was met (relative cost change or feedforward step size).
    Converged,
    /// `max_iterations` reached.
    IterationLimit,
    /// Q_uu stayed indefinite up to `mu_max`.
    RegularizationLimit,
    /// No step length decreased the cost, up to `mu_max`.
    LineSearchFailed,
    /// The dynamics or cost returned NaN or ∞ at the initial guess or in a
    /// linearisation (the solution holds the last finite iterate).
    NonFinite,
    /// The observer asked to stop.
    StoppedByObserver,
    /// `time_limit_s` reached.
    TimeLimit,
    /// A constrained solve ([`crate::ConstrainedSolver`]) ended with a
    /// constraint still violated beyond its tolerance (by
    /// [`Solution::constraint_violation`]): the penalties reached their
    /// maximum or the outer iterations were spent. The constraints may be
    /// infeasible (x₀ outside them, a target no allowed state reaches).
    ConstraintViolation,
}

impl Status {
    /// Whether the solve converged.
    pub fn is_converged(self) -> bool {
        self == Status::Converged
    }
}

/// Time spent per phase over a whole solve (s).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timings {
    /// Linearising dynamics and cost.
    pub linearize_s: f64,
    /// Backward passes.
    pub backward_s: f64,
    /// Forward passes (initial rollout included).
    pub forward_s: f64,
    /// Whole solve.
    pub total_s: f64,
}

/// The result of a solve: nominal trajectory, feedforward terms, time-varying
/// feedback gains and the value function's derivatives at every knot.
///
/// The control law is `u_k = ū_k + L_k (x_k − x̄_k)` (paper eq. 7–8), with
/// `L_k = feedback_gain(k)`.
#[derive(Clone, Debug)]
pub struct Solution {
    nx: usize,
    nu: usize,
    horizon: usize,
    x: Vec<f64>,
    u: Vec<f64>,
    k_ff: Vec<f64>,
    gains: Vec<f64>,
    vx: Vec<f64>,
    vxx: Vec<f64>,
    /// Final total cost J.
    pub cost: f64,
    /// Cost after the initial rollout and after every accepted step.
    pub cost_history: Vec<f64>,
    /// How the solve ended.
    pub status: Status,
    /// Iterations (backward passes) performed.
    pub iterations: usize,
    /// Time per phase.
    pub timings: Timings,
    /// The regularisation μ the next iteration would have used (after the
    /// schedule's last update): pass it as `Settings::mu_init` to warm-start a
    /// re-plan with the trust region this solve ended with.
    pub mu: f64,
    /// The largest constraint violation max(0, c) of the trajectory (0 for an
    /// unconstrained solve).
    pub constraint_violation: f64,
    /// Outer (augmented-Lagrangian) iterations (0 for an unconstrained solve).
    pub outer_iterations: usize,
}

impl Solution {
    fn new(nx: usize, nu: usize, horizon: usize, max_iter: usize) -> Self {
        Self {
            nx,
            nu,
            horizon,
            x: vec![0.0; (horizon + 1) * nx],
            u: vec![0.0; horizon * nu],
            k_ff: vec![0.0; horizon * nu],
            gains: vec![0.0; horizon * nu * nx],
            vx: vec![0.0; (horizon + 1) * nx],
            vxx: vec![0.0; (horizon + 1) * nx * nx],
            cost: f64::NAN,
            cost_history: Vec::with_capacity(max_iter + 1),
            status: Status::IterationLimit,
            iterations: 0,
            timings: Timings::default(),
            mu: 0.0,
            constraint_violation: 0.0,
            outer_iterations: 0,
        }
    }
    /// Resizes every per-knot buffer to `horizon` knots (no allocation up to
    /// the horizon it was made for).
    fn resize(&mut self, horizon: usize) {
        let (nx, nu) = (self.nx, self.nu);
        self.horizon = horizon;
        self.x.resize((horizon + 1) * nx, 0.0);
        self.u.resize(horizon * nu, 0.0);
        self.k_ff.resize(horizon * nu, 0.0);
        self.gains.resize(horizon * nu * nx, 0.0);
        self.vx.resize((horizon + 1) * nx, 0.0);
        self.vxx.resize((horizon + 1) * nx * nx, 0.0);
    }

    /// Copies everything into `dst` (same sizes) without allocating.
    pub(crate) fn copy_into(&self, dst: &mut Solution) {
        if dst.horizon != self.horizon {
            dst.resize(self.horizon);
        }
        dst.x.copy_from_slice(&self.x);
        dst.u.copy_from_slice(&self.u);
        dst.k_ff.copy_from_slice(&self.k_ff);
        dst.gains.copy_from_slice(&self.gains);
        dst.vx.copy_from_slice(&self.vx);
        dst.vxx.copy_from_slice(&self.vxx);
        dst.cost = self.cost;
        dst.cost_history.clear();
        dst.cost_history.extend_from_slice(&self.cost_history);
        dst.status = self.status;
        dst.iterations = self.iterations;
        dst.timings = self.timings;
        dst.mu = self.mu;
        dst.constraint_violation = self.constraint_violation;
        dst.outer_iterations = self.outer_iterations;
    }
    /// State dimension.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Control dimension.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Number of steps K.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// x̄_k, k = 0..=K.
    pub fn x(&self, k: usize) -> &[f64] {
        &self.x[k * self.nx..(k + 1) * self.nx]
    }
    /// ū_k, k = 0..K.
    pub fn u(&self, k: usize) -> &[f64] {
        &self.u[k * self.nu..(k + 1) * self.nu]
    }
    /// All states, knot-major ((K+1)·nx).
    pub fn x_nominal(&self) -> &[f64] {
        &self.x
    }
    /// All controls, knot-major (K·nu).
    pub fn u_nominal(&self) -> &[f64] {
        &self.u
    }
    /// The feedforward term k_k of the last backward pass (nu).
    pub fn feedforward(&self, k: usize) -> &[f64] {
        &self.k_ff[k * self.nu..(k + 1) * self.nu]
    }
    /// The feedback gain L_k (nu × nx): u = ū_k + L_k (x − x̄_k).
    pub fn feedback_gain(&self, k: usize) -> faer::MatRef<'_, f64> {
        let s = self.nu * self.nx;
        view(&self.gains[k * s..(k + 1) * s], self.nu, self.nx)
    }
    /// ∂V/∂x at knot k (nx), from the last backward pass.
    pub fn value_gradient(&self, k: usize) -> &[f64] {
        &self.vx[k * self.nx..(k + 1) * self.nx]
    }
    /// ∂²V/∂x² at knot k (nx × nx), from the last backward pass.
    pub fn value_hessian(&self, k: usize) -> faer::MatRef<'_, f64> {
        let s = self.nx * self.nx;
        view(&self.vxx[k * s..(k + 1) * s], self.nx, self.nx)
    }
}

/// The preallocated iLQG solver for one problem size. Create once, solve many
/// times: a second solve allocates nothing.
pub struct Solver<D: Dynamics, C: Cost> {
    settings: Settings,
    nx: usize,
    nu: usize,
    horizon: usize,
    /// The longest horizon the buffers hold (the problem it was made for).
    capacity: usize,
    dyn_ws: D::Workspace,
    cost_ws: C::Workspace,
    sol: Solution,
    x_trial: Vec<f64>,
    u_trial: Vec<f64>,
    u_guess: Vec<f64>,
    /// Per knot: Z = [f_x f_u] (nx × nz), or G_k (n × nz) with a second-order structure.
    fz: Vec<f64>,
    structure: Option<SecondOrderStructure>,
    /// Scratch of the default `linearize_second_order` (nx × nz).
    lin_scratch: Vec<f64>,
    /// Z rebuilt from G_k when the dense products are used (nx × nz).
    z_dense: Vec<f64>,
    s_p: Vec<f64>,
    s_x: Vec<f64>,
    s_ev: Vec<f64>,
    /// Full-DDP scratch: G at the base point and perturbed (n × nz), z (nz), x' (nx).
    h_g0: Vec<f64>,
    h_g1: Vec<f64>,
    h_z: Vec<f64>,
    h_xn: Vec<f64>,
    h_q: Vec<f64>,
    lx: Vec<f64>,
    lu: Vec<f64>,
    lxx: Vec<f64>,
    luu: Vec<f64>,
    lux: Vec<f64>,
    w: Vec<f64>,
    q: Vec<f64>,
    qz: Vec<f64>,
    quu_reg: Vec<f64>,
    qux_reg: Vec<f64>,
    zu: Vec<f64>,
    rhs: Vec<f64>,
    t: Vec<f64>,
    tmp_u: Vec<f64>,
    /// Free rows of Q_ux, row-major (nu·nx), for the box-QP feedback gains.
    gains_rhs: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    col: Vec<f64>,
    boxqp: BoxQp,
    chol: CholeskyScratch,
    dv: [f64; 2],
    bounds_active: bool,
    best: Solution,
    u_start: Vec<f64>,
    x_start: Vec<f64>,
    /// Per extra thread: workspaces and scratch (x_next, then nx × nz).
    pool: Vec<(D::Workspace, C::Workspace, Vec<f64>)>,
    /// With control noise: its weights ½ σ_j² d_kj from the last backward
    /// pass (K·nu), and the deterministic part of the current cost.
    noise_w: Vec<f64>,
    cost_det: f64,
}

enum Initial<'a> {
    Controls(&'a [f64]),
    Policy(&'a AffinePolicy),
}

enum Backward {
    Done,
    NotPositiveDefinite,
}

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// A solver sized for `problem`, with validated `settings`.
    pub fn new(problem: &Problem<D, C>, settings: Settings) -> Result<Self, ProblemError> {
        settings.validate()?;
        let structure = usable_structure(problem);
        check_supported(structure, &settings)?;
        let (nx, nu, kk) = (problem.nx(), problem.nu(), problem.horizon());
        let nz = nx + nu;
        let settings_max_iterations = settings.max_iterations;
        let n2 = nx / 2;
        Ok(Self {
            nx,
            nu,
            horizon: kk,
            capacity: kk,
            dyn_ws: problem.dynamics.workspace(),
            cost_ws: problem.cost.workspace(),
            sol: Solution::new(nx, nu, kk, settings.max_iterations),
            settings,
            x_trial: vec![0.0; (kk + 1) * nx],
            u_trial: vec![0.0; kk * nu],
            u_guess: vec![0.0; kk * nu],
            fz: vec![0.0; kk * nx * nz],
            structure,
            lin_scratch: vec![0.0; nx * nz],
            z_dense: vec![0.0; nx * nz],
            s_p: vec![0.0; nx * n2],
            s_x: vec![0.0; n2 * nz],
            s_ev: vec![0.0; n2],
            h_g0: vec![0.0; n2 * nz],
            h_g1: vec![0.0; n2 * nz],
            h_z: vec![0.0; nz],
            h_xn: vec![0.0; nx],
            h_q: vec![0.0; nz * nz],
            lx: vec![0.0; (kk + 1) * nx],
            lu: vec![0.0; kk * nu],
            lxx: vec![0.0; (kk + 1) * nx * nx],
            luu: vec![0.0; kk * nu * nu],
            lux: vec![0.0; kk * nu * nx],
            w: vec![0.0; nx * nz],
            q: vec![0.0; nz * nz],
            qz: vec![0.0; nz],
            quu_reg: vec![0.0; nu * nu],
            qux_reg: vec![0.0; nu * nx],
            zu: vec![0.0; nu * (nx + nu)],
            rhs: vec![0.0; nu * (1 + nx)],
            t: vec![0.0; nu * nx],
            tmp_u: vec![0.0; nu],
            gains_rhs: vec![0.0; nu * nx],
            lo: vec![0.0; nu],
            hi: vec![0.0; nu],
            col: vec![0.0; nu],
            boxqp: BoxQp::new(nu),
            chol: CholeskyScratch::new(nu, 1 + nx),
            dv: [0.0; 2],
            bounds_active: true,
            best: Solution::new(nx, nu, kk, settings_max_iterations),
            u_start: vec![0.0; kk * nu],
            x_start: vec![0.0; (kk + 1) * nx],
            pool: Vec::new(),
            noise_w: if problem.noise().is_some() {
                vec![0.0; kk * nu]
            } else {
                Vec::new()
            },
            cost_det: f64::NAN,
        })
    }

    /// Sizes the solver for problems of `horizon` knots, at most the horizon
    /// of the problem it was made for: the per-knot buffers shrink (or grow
    /// back) within the memory they have, without allocating (a
    /// shrinking-horizon re-plan). [`Self::solve`] calls it for a problem of
    /// another horizon.
    pub fn set_horizon(&mut self, horizon: usize) -> Result<(), ProblemError> {
        if horizon == 0 {
            return Err(ProblemError::ZeroHorizon);
        }
        if horizon > self.capacity {
            return Err(ProblemError::Dimension {
                what: "horizon (at most the solver's original)",
                expected: self.capacity,
                got: horizon,
            });
        }
        if horizon == self.horizon {
            return Ok(());
        }
        let (nx, nu, h) = (self.nx, self.nu, horizon);
        let nz = nx + nu;
        self.horizon = h;
        self.x_trial.resize((h + 1) * nx, 0.0);
        self.u_trial.resize(h * nu, 0.0);
        self.u_guess.resize(h * nu, 0.0);
        self.fz.resize(h * nx * nz, 0.0);
        self.lx.resize((h + 1) * nx, 0.0);
        self.lu.resize(h * nu, 0.0);
        self.lxx.resize((h + 1) * nx * nx, 0.0);
        self.luu.resize(h * nu * nu, 0.0);
        self.lux.resize(h * nu * nx, 0.0);
        self.u_start.resize(h * nu, 0.0);
        self.x_start.resize((h + 1) * nx, 0.0);
        self.sol.resize(h);
        self.best.resize(h);
        if !self.noise_w.is_empty() || self.noise_w.capacity() > 0 {
            self.noise_w.resize(h * nu, 0.0);
        }
        Ok(())
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Replaces the settings (validated; `max_iterations` may not grow beyond the
    /// value the solver was created with without reallocating the history).
    pub fn set_settings(&mut self, settings: Settings) -> Result<(), ProblemError> {
        settings.validate()?;
        check_supported(self.structure, &settings)?;
        if settings.max_iterations + 1 > self.sol.cost_history.capacity() {
            self.sol.cost_history.reserve(settings.max_iterations + 1);
        }
        self.settings = settings;
        Ok(())
    }

    /// The latest solution.
    pub fn solution(&self) -> &Solution {
        &self.sol
    }

    /// Solves `problem` from the control sequence `u_init` (K·nu, knot-major;
    /// clamped into the bounds), reporting every iteration to `observer`.
    /// Errors only for inputs of the wrong size or non-finite `u_init`; every
    /// numerical outcome is a [`Status`] in the returned solution.
    pub fn solve(
        &mut self,
        problem: &Problem<D, C>,
        u_init: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        self.solve_from(problem, Initial::Controls(u_init), observer)
    }

    /// Solves `problem` starting from the closed-loop rollout of `policy`
    /// (u_k = clamp(ū_k + L_k (x̂_k − x̄_k)) from x0): the warm start for unstable
    /// systems, where replaying controls open loop drifts away (e.g. a
    /// coarse-to-fine refinement with [`AffinePolicy::resample`]). The policy's
    /// horizon and dimensions must match the problem.
    pub fn solve_from_policy(
        &mut self,
        problem: &Problem<D, C>,
        policy: &AffinePolicy,
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        policy.validate().map_err(|e| ProblemError::Policy(e.0))?;
        if problem.horizon() != self.horizon {
            self.set_horizon(problem.horizon())?;
        }
        if policy.horizon() != self.horizon || policy.nx() != self.nx || policy.nu() != self.nu {
            return Err(ProblemError::Dimension {
                what: "policy horizon",
                expected: self.horizon,
                got: policy.horizon(),
            });
        }
        self.solve_from(problem, Initial::Policy(policy), observer)
    }

    fn solve_from(
        &mut self,
        problem: &Problem<D, C>,
        initial: Initial<'_>,
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        let u_init = match initial {
            Initial::Controls(u) => u,
            Initial::Policy(p) => {
                // The closed-loop rollout's controls become the initial sequence.
                let (nx, nu) = (self.nx, self.nu);
                self.x_trial[..nx].copy_from_slice(problem.x0());
                for k in 0..self.horizon {
                    let (head, tail) = self.x_trial.split_at_mut((k + 1) * nx);
                    let uk = &mut self.u_guess[k * nu..(k + 1) * nu];
                    p.control(k, &head[k * nx..], uk);
                    if let Some(b) = problem.bounds() {
                        b.clamp(uk);
                    }
                    problem.dynamics.step(
                        &mut self.dyn_ws,
                        k,
                        &head[k * nx..],
                        uk,
                        &mut tail[..nx],
                    );
                    for v in uk.iter_mut() {
                        if !v.is_finite() {
                            *v = 0.0;
                        }
                    }
                }
                let u = std::mem::take(&mut self.u_guess);
                let r = self
                    .solve_from(problem, Initial::Controls(&u), observer)
                    .map(|_| ());
                self.u_guess = u;
                r?;
                return Ok(&self.sol);
            }
        };
        if problem.horizon() != self.horizon {
            self.set_horizon(problem.horizon())?;
        }
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        if problem.nx() != nx || problem.nu() != nu || problem.horizon() != kk {
            return Err(ProblemError::Dimension {
                what: "problem (nx, nu, K) differs from the solver's",
                expected: nx * 1_000_000 + nu * 1000 + kk,
                got: problem.nx() * 1_000_000 + problem.nu() * 1000 + problem.horizon(),
            });
        }
        if u_init.len() != kk * nu {
            return Err(ProblemError::Dimension {
                what: "u_init (K·nu)",
                expected: kk * nu,
                got: u_init.len(),
            });
        }
        check_finite("u_init", u_init)?;
        if problem.noise().is_some() && self.noise_w.len() != kk * nu {
            self.noise_w.resize(kk * nu, 0.0);
        }
        let start = Instant::now();
        let s = self.settings.clone();
        self.sol.cost_history.clear();
        self.sol.iterations = 0;
        self.sol.timings = Timings::default();
        self.sol.u.copy_from_slice(u_init);
        if let Some(b) = problem.bounds() {
            for k in 0..kk {
                b.clamp(&mut self.sol.u[k * nu..(k + 1) * nu]);
            }
        }
        self.sol.k_ff.fill(0.0);
        self.sol.gains.fill(0.0);

        let j0 = self.rollout_nominal(problem);
        if !j0.is_finite() {
            return Ok(self.finish(Status::NonFinite, start));
        }

        let status = match (s.bounds_strategy, problem.bounds().is_some()) {
            (BoundsStrategy::BestOfBoth, true) => {
                // Unconstrained-first, kept aside; then the box QP from the same
                // start; the lower final cost wins. Iterations and timings add up.
                self.u_start.copy_from_slice(&self.sol.u);
                self.x_start.copy_from_slice(&self.sol.x);
                let first =
                    self.run_strategy(problem, observer, start, BoundsStrategy::UnconstrainedFirst);
                let it1 = self.sol.iterations;
                self.sol.copy_into(&mut self.best);
                let j0 = self.sol.cost_history[0];
                self.sol.iterations = 0;
                self.sol.cost_history.clear();
                self.sol.cost_history.push(j0);
                self.sol.u.copy_from_slice(&self.u_start);
                self.sol.x.copy_from_slice(&self.x_start);
                self.sol.cost = j0;
                self.cost_det = j0;
                self.noise_w.fill(0.0);
                self.sol.k_ff.fill(0.0);
                self.sol.gains.fill(0.0);
                let second = self.run_strategy(problem, observer, start, BoundsStrategy::BoxQp);
                let total = self.sol.iterations + it1;
                let timings = self.sol.timings;
                let first_better = self.best.cost < self.sol.cost || !self.sol.cost.is_finite();
                if first_better {
                    std::mem::swap(&mut self.sol, &mut self.best);
                }
                self.sol.iterations = total;
                self.sol.timings = timings;
                if first_better {
                    first
                } else {
                    second
                }
            }
            (strategy, _) => self.run_strategy(problem, observer, start, strategy),
        };
        self.bounds_active = true;
        Ok(self.finish(status, start))
    }

    /// The iterations from the initial rollout with one bounds strategy.
    fn run_strategy(
        &mut self,
        problem: &Problem<D, C>,
        observer: &mut dyn Observer,
        start: Instant,
        strategy: BoundsStrategy,
    ) -> Status {
        let (nu, kk) = (self.nu, self.horizon);
        let unconstrained_first =
            problem.bounds().is_some() && strategy == BoundsStrategy::UnconstrainedFirst;
        self.bounds_active = !unconstrained_first;
        let mut status = self.iterate(problem, observer, start);
        if unconstrained_first
            && !matches!(
                status,
                Status::StoppedByObserver | Status::TimeLimit | Status::NonFinite
            )
        {
            // Phase 2 only if the unconstrained solution leaves the box.
            let b = problem.bounds().expect("bounded");
            let outside = (0..kk).any(|k| {
                let u = &self.sol.u[k * nu..(k + 1) * nu];
                (0..nu).any(|i| u[i] < b.lower[i] || u[i] > b.upper[i])
            });
            if outside {
                for k in 0..kk {
                    b.clamp(&mut self.sol.u[k * nu..(k + 1) * nu]);
                }
                let j = self.rollout_nominal(problem);
                self.bounds_active = true;
                status = if j.is_finite() {
                    self.iterate(problem, observer, start)
                } else {
                    Status::NonFinite
                };
            }
        }
        self.bounds_active = true;
        status
    }

    /// Open-loop rollout of the nominal controls into the nominal states; the cost
    /// becomes the solution's and enters its history (timed as forward pass).
    fn rollout_nominal(&mut self, problem: &Problem<D, C>) -> f64 {
        let t0 = Instant::now();
        let j = rollout_open_loop(
            problem,
            &mut self.dyn_ws,
            &mut self.cost_ws,
            &self.sol.u,
            &mut self.sol.x,
        );
        self.sol.timings.forward_s += t0.elapsed().as_secs_f64();
        self.sol.cost = j;
        self.cost_det = j;
        self.noise_w.fill(0.0);
        self.sol.cost_history.push(j);
        j
    }

    /// Σ_k Σ_j ½ σ_j² d_kj u_kj²: the control noise's part of the expected
    /// cost of controls `u` under the last backward pass (0 without noise).
    fn noise_cost(&self, u: &[f64]) -> f64 {
        self.noise_w.iter().zip(u).map(|(w, v)| w * v * v).sum()
    }

    /// The iteration loop from the current nominal trajectory, until a stopping
    /// criterion or `max_iterations` (counted over the whole solve).
    fn iterate(
        &mut self,
        problem: &Problem<D, C>,
        observer: &mut dyn Observer,
        start: Instant,
    ) -> Status {
        let mut mu = self.settings.mu_init;
        let status = self.iterate_with(problem, observer, start, &mut mu);
        self.sol.mu = mu;
        status
    }

    /// [`Self::iterate`] with the regularisation in `mu` (left at its last value).
    fn iterate_with(
        &mut self,
        problem: &Problem<D, C>,
        observer: &mut dyn Observer,
        start: Instant,
        mu: &mut f64,
    ) -> Status {
        let s = self.settings.clone();
        let mut delta = 1.0;
        let mut need_linearize = true;
        let alphas_max = 1 + ((s.min_step.ln() / s.step_factor.ln()).floor() as usize);
        let abandon_trials = problem.cost.is_nonnegative() && !s.step_interpolation;
        for iter in (self.sol.iterations + 1)..=s.max_iterations {
            if let Some(limit) = s.time_limit_s {
                if start.elapsed().as_secs_f64() > limit {
                    return Status::TimeLimit;
                }
            }
            self.sol.iterations = iter;
            let mut stats = IterStats {
                iteration: iter,
                cost: self.sol.cost,
                expected_reduction: 0.0,
                actual_reduction: 0.0,
                step: 0.0,
                line_search_trials: 0,
                mu: *mu,
                feedforward_norm: 0.0,
                accepted: false,
                linearize_s: 0.0,
                backward_s: 0.0,
                forward_s: 0.0,
            };
            if need_linearize {
                let t = Instant::now();
                let finite = self.linearize(problem);
                stats.linearize_s = t.elapsed().as_secs_f64();
                self.sol.timings.linearize_s += stats.linearize_s;
                if !finite {
                    return Status::NonFinite;
                }
                need_linearize = false;
            }
            // Backward pass, raising μ until Q_uu is positive definite.
            let t = Instant::now();
            loop {
                match self.backward(problem, *mu) {
                    Backward::Done => break,
                    Backward::NotPositiveDefinite => {
                        increase(mu, &mut delta, &s);
                        if *mu > s.mu_max {
                            stats.backward_s = t.elapsed().as_secs_f64();
                            self.sol.timings.backward_s += stats.backward_s;
                            return Status::RegularizationLimit;
                        }
                    }
                }
            }
            stats.backward_s = t.elapsed().as_secs_f64();
            self.sol.timings.backward_s += stats.backward_s;
            if problem.noise().is_some() {
                // The expected cost of the current plan under this pass's noise
                // weights: what the trials below compare with.
                self.sol.cost = self.cost_det + self.noise_cost(&self.sol.u);
                stats.cost = self.sol.cost;
            }
            stats.mu = *mu;
            stats.feedforward_norm = self.feedforward_norm();
            stats.expected_reduction = -(self.dv[0] + self.dv[1]);
            // Converged without a line search: the step is negligible, or the
            // unregularised model predicts less than the cost tolerance (at an
            // optimum every trial would be rejected: 11 wasted rollouts).
            let negligible_model =
                *mu == 0.0 && stats.expected_reduction < s.tol_rel_cost * self.sol.cost.abs();
            if stats.feedforward_norm < s.tol_step || negligible_model {
                stats.accepted = false;
                if observer.observe(&stats) == Control::Stop {
                    return Status::StoppedByObserver;
                }
                return Status::Converged;
            }

            // Forward line search.
            let t = Instant::now();
            let j = self.sol.cost;
            let mut alpha = 1.0;
            let mut accepted = None;
            for trial in 0..alphas_max {
                if alpha < s.min_step {
                    break;
                }
                stats.line_search_trials = trial + 1;
                let expected = -(alpha * self.dv[0] + alpha * alpha * self.dv[1]);
                // Rejected for sure once a non-negative cost's partial sum passes
                // this (with a margin for rounding in the test below; the
                // interpolating search needs the whole trial cost).
                let abandon_above = if abandon_trials {
                    let armijo_bound = if expected > 0.0 {
                        j - s.armijo * expected
                    } else {
                        j
                    };
                    armijo_bound + 1e-12 * j.abs()
                } else {
                    f64::INFINITY
                };
                let jn_det = self.forward(problem, alpha, abandon_above);
                let jn = if problem.noise().is_some() {
                    jn_det + self.noise_cost(&self.u_trial)
                } else {
                    jn_det
                };
                let actual = j - jn;
                if jn.is_finite()
                    && actual > 0.0
                    && (expected <= 0.0 || actual >= s.armijo * expected)
                {
                    accepted = Some((alpha, jn, expected, actual));
                    self.cost_det = jn_det;
                    break;
                }
                alpha = next_step(alpha, j, jn, self.dv[0], &s);
            }
            stats.forward_s = t.elapsed().as_secs_f64();
            self.sol.timings.forward_s += stats.forward_s;
            match accepted {
                Some((alpha, jn, expected, actual)) => {
                    std::mem::swap(&mut self.sol.x, &mut self.x_trial);
                    std::mem::swap(&mut self.sol.u, &mut self.u_trial);
                    self.sol.cost = jn;
                    self.sol.cost_history.push(jn);
                    if alpha >= s.mu_decrease_from_step {
                        decrease(mu, &mut delta, &s);
                    } else if alpha < s.mu_increase_below_step {
                        increase(mu, &mut delta, &s);
                    }
                    need_linearize = true;
                    stats.accepted = true;
                    stats.step = alpha;
                    stats.cost = jn;
                    stats.expected_reduction = expected;
                    stats.actual_reduction = actual;
                    if observer.observe(&stats) == Control::Stop {
                        return Status::StoppedByObserver;
                    }
                    if actual < s.tol_rel_cost * j.abs() {
                        return Status::Converged;
                    }
                }
                None => {
                    if observer.observe(&stats) == Control::Stop {
                        return Status::StoppedByObserver;
                    }
                    increase(mu, &mut delta, &s);
                    if *mu > s.mu_max {
                        return Status::LineSearchFailed;
                    }
                }
            }
        }
        Status::IterationLimit
    }

    /// Benchmark hook: linearise along the current nominal trajectory (after a
    /// solve); false if a value is not finite. Not part of the stable API.
    #[doc(hidden)]
    pub fn bench_linearize(&mut self, problem: &Problem<D, C>) -> bool {
        self.linearize(problem)
    }

    /// Benchmark hook: one backward pass with regularisation `mu` on the last
    /// linearisation; false if Q_uu was not positive definite.
    #[doc(hidden)]
    pub fn bench_backward(&mut self, problem: &Problem<D, C>, mu: f64) -> bool {
        matches!(self.backward(problem, mu), Backward::Done)
    }

    /// Diagnostic hook: the closed-loop rollout with step `alpha` from the last
    /// backward pass (trial buffers only); returns its cost. Not part of the stable API.
    #[doc(hidden)]
    pub fn bench_forward(&mut self, problem: &Problem<D, C>, alpha: f64) -> f64 {
        self.forward(problem, alpha, f64::INFINITY)
    }

    /// Diagnostic hook: the expected-change coefficients (dv₁, dv₂) of the last
    /// backward pass (ΔJ(α) ≈ α dv₁ + α² dv₂). Not part of the stable API.
    #[doc(hidden)]
    pub fn bench_expected(&self) -> [f64; 2] {
        self.dv
    }

    /// Test hook: Σᵢ λᵢ ∇²_z F_i (nz × nz, column-major) at the nominal knot k as
    /// the full-DDP option computes it; `None` without a second-order structure.
    /// Not part of the stable API.
    #[doc(hidden)]
    pub fn bench_dynamics_curvature(
        &mut self,
        problem: &Problem<D, C>,
        k: usize,
        lambda: &[f64],
    ) -> Option<&[f64]> {
        let st = self.structure?;
        // G_k must be stored and belong to the current nominal (after a solve the
        // last accepted step has moved it); the linearisation is restored after.
        let saved = self.settings.second_order_dynamics;
        self.settings.second_order_dynamics = true;
        self.linearize(problem);
        let n = self.nx / 2;
        for i in 0..n {
            self.s_ev[i] = st.c_q * lambda[i] + st.c_v * lambda[n + i];
        }
        self.curvature_of_acceleration(problem, k);
        self.settings.second_order_dynamics = saved;
        self.linearize(problem);
        Some(&self.h_q)
    }

    fn finish(&mut self, status: Status, start: Instant) -> &Solution {
        self.sol.status = status;
        self.sol.timings.total_s = start.elapsed().as_secs_f64();
        &self.sol
    }

    fn active_bounds<'p>(&self, problem: &'p Problem<D, C>) -> Option<&'p crate::ControlBounds> {
        if self.bounds_active {
            problem.bounds()
        } else {
            None
        }
    }

    fn feedforward_norm(&self) -> f64 {
        let (nu, kk) = (self.nu, self.horizon);
        let mut sum = 0.0;
        for k in 0..kk {
            let kf = &self.sol.k_ff[k * nu..(k + 1) * nu];
            let u = &self.sol.u[k * nu..(k + 1) * nu];
            let kmax = kf.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let umax = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            sum += kmax / (1.0 + umax);
        }
        sum / kk as f64
    }

    /// The structure the linearisation is stored in: G_k (n × nz) per knot when the
    /// structured products or full DDP use it, else the dense Z (nx × nz), as the
    /// integrator writes it.
    fn stored_structure(&self) -> Option<SecondOrderStructure> {
        let s = &self.settings;
        self.structure
            .filter(|_| s.structured_products || s.second_order_dynamics)
    }

    /// Entries of `fz` per knot in the layout [`Self::stored_structure`] picks.
    fn fz_stride(&self) -> usize {
        knot_stride(self.nx, self.nu, self.stored_structure().is_some())
    }

    /// Linearises dynamics and cost along the nominal trajectory; false if any
    /// value is not finite. With `settings.threads > 1` the knots are split into
    /// contiguous blocks linearised in parallel (rayon), each with its own
    /// workspaces: the results are bit-identical to the sequential run.
    fn linearize(&mut self, problem: &Problem<D, C>) -> bool {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let nz = nx + nu;
        let stored = self.stored_structure();
        let stride = self.fz_stride();
        let threads = self.settings.threads.clamp(1, kk);
        let mut finite = true;
        if threads == 1 {
            finite &= linearize_knots(
                problem,
                0,
                KnotsMut {
                    x: &self.sol.x[..kk * nx],
                    u: &self.sol.u,
                    fz: &mut self.fz,
                    lx: &mut self.lx[..kk * nx],
                    lu: &mut self.lu,
                    lxx: &mut self.lxx[..kk * nx * nx],
                    luu: &mut self.luu,
                    lux: &mut self.lux,
                },
                &mut self.dyn_ws,
                &mut self.cost_ws,
                &mut self.x_trial[..nx],
                &mut self.lin_scratch,
                stored.is_some(),
            );
        } else {
            while self.pool.len() < threads {
                self.pool.push((
                    problem.dynamics.workspace(),
                    problem.cost.workspace(),
                    vec![0.0; nx + nx * nz],
                ));
            }
            let per = kk.div_ceil(threads);
            let mut results = [true; 64];
            let results = &mut results[..threads.min(64)];
            let chunks = self.sol.x[..kk * nx]
                .chunks(per * nx)
                .zip(self.sol.u.chunks(per * nu))
                .zip(self.fz.chunks_mut(per * stride))
                .zip(self.lx[..kk * nx].chunks_mut(per * nx))
                .zip(self.lu.chunks_mut(per * nu))
                .zip(self.lxx[..kk * nx * nx].chunks_mut(per * nx * nx))
                .zip(self.luu.chunks_mut(per * nu * nu))
                .zip(self.lux.chunks_mut(per * nu * nx));
            let pool = &mut self.pool;
            let structured = stored.is_some();
            rayon::scope(|scope| {
                for (c, (((((((((x, u), fz), lx), lu), lxx), luu), lux), res), ws)) in chunks
                    .zip(results.iter_mut())
                    .zip(pool.iter_mut())
                    .enumerate()
                {
                    let knots = KnotsMut {
                        x,
                        u,
                        fz,
                        lx,
                        lu,
                        lxx,
                        luu,
                        lux,
                    };
                    let (d, cw, scratch) = ws;
                    let (x_next, lin) = scratch.split_at_mut(nx);
                    scope.spawn(move |_| {
                        *res =
                            linearize_knots(problem, c * per, knots, d, cw, x_next, lin, structured)
                    });
                }
            });
            finite &= results.iter().all(|r| *r);
        }
        let xk = &self.sol.x[kk * nx..];
        let l = problem.cost.terminal_derivatives(
            &mut self.cost_ws,
            xk,
            &mut self.lx[kk * nx..],
            view_mut(&mut self.lxx[kk * nx * nx..], nx, nx),
        );
        finite &= l.is_finite()
            && all_finite(&self.lx[kk * nx..])
            && all_finite(&self.lxx[kk * nx * nx..]);
        finite
    }

    /// The Riccati-like backward pass with regularisation μ on Q_uu.
    fn backward(&mut self, problem: &Problem<D, C>, mu: f64) -> Backward {
        let bounds = self.active_bounds(problem);
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let nz = nx + nu;
        self.sol.vx[kk * nx..].copy_from_slice(&self.lx[kk * nx..]);
        self.sol.vxx[kk * nx * nx..].copy_from_slice(&self.lxx[kk * nx * nx..]);
        self.dv = [0.0; 2];
        let stored = self.stored_structure();
        let stride = self.fz_stride();
        let full_ddp = self.settings.second_order_dynamics && self.structure.is_some();
        let state_reg = self.settings.regularization == Regularization::State && mu > 0.0;
        let structured = stored.filter(|_| self.settings.structured_products);
        for k in (0..kk).rev() {
            if let (true, Some(st)) = (full_ddp, self.structure) {
                self.dynamics_curvature(problem, st, k);
            }
            let (vx_now, vx_next) = self.sol.vx.split_at_mut((k + 1) * nx);
            let (vxx_now, vxx_next) = self.sol.vxx.split_at_mut((k + 1) * nx * nx);
            let vx_next = &vx_next[..nx];
            let vxx_next = &vxx_next[..nx * nx];
            let fz_k = &self.fz[k * stride..(k + 1) * stride];
            let fz_k = match (stored, structured) {
                (Some(st), None) => {
                    // Full DDP without structured products: rebuild Z from G.
                    dense_from_structure(st, nx, nu, fz_k, &mut self.z_dense);
                    &self.z_dense[..]
                }
                _ => fz_k,
            };
            match structured {
                None => {
                    let z = view(fz_k, nx, nz);
                    // W = V'xx Z, Q = Zᵀ W, q = Zᵀ V'x (cost terms added below).
                    gemm(
                        view_mut(&mut self.w, nx, nz),
                        false,
                        view(vxx_next, nx, nx),
                        z,
                    );
                    gemm(
                        view_mut(&mut self.q, nz, nz),
                        false,
                        z.transpose(),
                        view(&self.w, nx, nz),
                    );
                    gemm(
                        view_mut(&mut self.qz, nz, 1),
                        false,
                        z.transpose(),
                        view(vx_next, nx, 1),
                    );
                    if state_reg {
                        // f_uᵀ [f_x f_u] for Q̃ = Q + μ f_uᵀ [f_x f_u].
                        gemm(
                            view_mut(&mut self.zu, nu, nz),
                            false,
                            z.submatrix(0, nx, nx, nu).transpose(),
                            z,
                        );
                    }
                }
                Some(st) => structured_products(
                    st,
                    StructuredIo {
                        nx,
                        nu,
                        vxx: vxx_next,
                        vx: vx_next,
                        g: fz_k,
                        q: &mut self.q,
                        qz: &mut self.qz,
                        zu: state_reg.then_some(&mut self.zu[..]),
                        w: &mut self.w,
                        p: &mut self.s_p,
                        r: &mut self.s_x,
                        ev: &mut self.s_ev,
                    },
                ),
            }
            // The control noise (Todorov & Li 2005): d_j = (f_uᵀ V'_xx f_u)_jj,
            // the uu diagonal of Q before the cost terms, weighs σ_j² u_j².
            if let Some(noise) = problem.noise() {
                for j in 0..nu {
                    let d = self.q[(nx + j) * nz + nx + j].max(0.0);
                    let sigma = noise.control_dependent[j];
                    self.noise_w[k * nu + j] = 0.5 * sigma * sigma * d;
                }
            }
            if full_ddp {
                for (a, b) in self.q.iter_mut().zip(&self.h_q) {
                    *a += b;
                }
            }
            let q = &mut self.q;
            let lxx = &self.lxx[k * nx * nx..(k + 1) * nx * nx];
            let luu = &self.luu[k * nu * nu..(k + 1) * nu * nu];
            let lux = &self.lux[k * nu * nx..(k + 1) * nu * nx];
            // Element-wise loops over column slices (no index checks in the
            // inner loops; the same operations in the same order).
            fn add_to(dst: &mut [f64], src: &[f64]) {
                for (a, b) in dst.iter_mut().zip(src) {
                    *a += b;
                }
            }
            for j in 0..nx {
                let qj = &mut q[j * nz..(j + 1) * nz];
                add_to(&mut qj[..nx], &lxx[j * nx..(j + 1) * nx]);
                add_to(&mut qj[nx..], &lux[j * nu..(j + 1) * nu]);
            }
            for j in 0..nu {
                let qj = &mut q[(nx + j) * nz + nx..(nx + j + 1) * nz];
                add_to(qj, &luu[j * nu..(j + 1) * nu]);
            }
            add_to(&mut self.qz[..nx], &self.lx[k * nx..(k + 1) * nx]);
            add_to(&mut self.qz[nx..], &self.lu[k * nu..(k + 1) * nu]);
            if problem.noise().is_some() {
                for j in 0..nu {
                    let w2 = 2.0 * self.noise_w[k * nu + j];
                    q[(nx + j) * nz + nx + j] += w2;
                    self.qz[nx + j] += w2 * self.sol.u[k * nu + j];
                }
            }
            // Q̃_uu = Q_uu + μ I, or Q_uu + μ f_uᵀ f_u with Q̃_ux = Q_ux + μ f_uᵀ f_x.
            for j in 0..nz {
                let qj = &q[j * nz + nx..(j + 1) * nz];
                let dst = if j < nx {
                    &mut self.qux_reg[j * nu..(j + 1) * nu]
                } else {
                    &mut self.quu_reg[(j - nx) * nu..(j - nx + 1) * nu]
                };
                if state_reg {
                    let zj = &self.zu[j * nu..(j + 1) * nu];
                    for ((d, a), z) in dst.iter_mut().zip(qj).zip(zj) {
                        *d = a + mu * z;
                    }
                } else {
                    for (i, (d, a)) in dst.iter_mut().zip(qj).enumerate() {
                        *d = a + if j >= nx && i == j - nx { mu } else { 0.0 };
                    }
                }
            }
            let kf = &mut self.sol.k_ff[k * nu..(k + 1) * nu];
            let gains = &mut self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
            match bounds {
                None => {
                    if self
                        .chol
                        .factor(view_mut(&mut self.quu_reg, nu, nu))
                        .is_err()
                    {
                        return Backward::NotPositiveDefinite;
                    }
                    // rhs = [Q_u | Q_ux] → −Q_uu⁻¹ rhs = [k | L].
                    for i in 0..nu {
                        self.rhs[i] = self.qz[nx + i];
                    }
                    self.rhs[nu..].copy_from_slice(&self.qux_reg);
                    self.chol.solve(
                        view(&self.quu_reg, nu, nu),
                        view_mut(&mut self.rhs, nu, 1 + nx),
                    );
                    for i in 0..nu {
                        kf[i] = -self.rhs[i];
                    }
                    for (g, r) in gains.iter_mut().zip(&self.rhs[nu..]) {
                        *g = -r;
                    }
                }
                Some(b) => {
                    let uk = &self.sol.u[k * nu..(k + 1) * nu];
                    for i in 0..nu {
                        self.lo[i] = b.lower[i] - uk[i];
                        self.hi[i] = b.upper[i] - uk[i];
                    }
                    // Warm start from the next knot's feedforward term.
                    if k + 1 < kk {
                        let (a, bb) = self.sol.k_ff.split_at_mut((k + 1) * nu);
                        a[k * nu..].copy_from_slice(&bb[..nu]);
                    }
                    let kf = &mut self.sol.k_ff[k * nu..(k + 1) * nu];
                    for i in 0..nu {
                        self.col[i] = self.qz[nx + i];
                    }
                    if !self
                        .boxqp
                        .solve(&self.quu_reg, &self.col, &self.lo, &self.hi, kf)
                    {
                        return Backward::NotPositiveDefinite;
                    }
                    // Clamped rows of L are zero; free rows −Q_ff⁻¹ Q_fx.
                    gains.fill(0.0);
                    let nf = self.boxqp.nfree;
                    // All nx columns at once, rows of Q_fx stored contiguously.
                    for (a, &i) in self.boxqp.free[..nf].iter().enumerate() {
                        for j in 0..nx {
                            self.gains_rhs[j + a * nx] = self.qux_reg[i + j * nu];
                        }
                    }
                    self.boxqp.solve_free_rows(&mut self.gains_rhs, nx);
                    for (a, &i) in self.boxqp.free[..nf].iter().enumerate() {
                        for j in 0..nx {
                            gains[i + j * nu] = -self.gains_rhs[j + a * nx];
                        }
                    }
                }
            }
            let kf = &self.sol.k_ff[k * nu..(k + 1) * nu];
            let gains = &self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
            // Expected reduction terms (unregularised Q_uu).
            let q = &self.q;
            for j in 0..nu {
                let mut quu_k = 0.0;
                for i in 0..nu {
                    quu_k += q[nx + i + (nx + j) * nz] * kf[i];
                }
                self.dv[0] += kf[j] * self.qz[nx + j];
                self.dv[1] += 0.5 * kf[j] * quu_k;
                // tmp_u = Q_uu k + Q_u (Q_uu symmetric)
                self.tmp_u[j] = quu_k + self.qz[nx + j];
            }
            let qv = view(&self.q, nz, nz);
            let quu = qv.submatrix(nx, nx, nu, nu);
            let qux = qv.submatrix(nx, 0, nu, nx);
            let lmat = view(gains, nu, nx);
            // T = Q_uu L + Q_ux; V_xx = Q_xx + Lᵀ T + Q_uxᵀ L.
            gemm(view_mut(&mut self.t, nu, nx), false, quu, lmat);
            for j in 0..nx {
                add_to(
                    &mut self.t[j * nu..(j + 1) * nu],
                    &q[j * nz + nx..(j + 1) * nz],
                );
            }
            let vxx = &mut vxx_now[k * nx * nx..];
            for j in 0..nx {
                vxx[j * nx..(j + 1) * nx].copy_from_slice(&q[j * nz..j * nz + nx]);
            }
            gemm(
                view_mut(vxx, nx, nx),
                true,
                lmat.transpose(),
                view(&self.t, nu, nx),
            );
            gemm(view_mut(vxx, nx, nx), true, qux.transpose(), lmat);
            for j in 0..nx {
                for i in 0..j {
                    let a = 0.5 * (vxx[i + j * nx] + vxx[j + i * nx]);
                    vxx[i + j * nx] = a;
                    vxx[j + i * nx] = a;
                }
            }
            // V_x = Q_x + Lᵀ (Q_uu k + Q_u) + Q_uxᵀ k.
            let vx = &mut vx_now[k * nx..];
            vx.copy_from_slice(&self.qz[..nx]);
            gemm(
                view_mut(vx, nx, 1),
                true,
                lmat.transpose(),
                view(&self.tmp_u, nu, 1),
            );
            gemm(view_mut(vx, nx, 1), true, qux.transpose(), view(kf, nu, 1));
        }
        Backward::Done
    }

    /// Full DDP at knot k: h_q = ∇²_z (λ_aᵀ a(z)) with λ_a = Eᵀ V'_x(k+1), the
    /// curvature term Σᵢ V'_x,ᵢ ∇²F_i of the structured dynamics, by forward
    /// differences of G_kᵀ λ_a along every state and control direction (an
    /// acceleration need not be affine in u: under a step implicit in the
    /// friction it is not).
    fn dynamics_curvature(&mut self, problem: &Problem<D, C>, st: SecondOrderStructure, k: usize) {
        let nx = self.nx;
        let n = nx / 2;
        let vx = &self.sol.vx[(k + 1) * nx..(k + 2) * nx];
        for i in 0..n {
            self.s_ev[i] = st.c_q * vx[i] + st.c_v * vx[n + i];
        }
        self.curvature_of_acceleration(problem, k);
    }

    /// h_q = ∇²_z (λ_aᵀ a(z)) at the nominal knot k, λ_a in `s_ev`.
    fn curvature_of_acceleration(&mut self, problem: &Problem<D, C>, k: usize) {
        let (nx, nu) = (self.nx, self.nu);
        let (n, nz) = (nx / 2, nx + nu);
        let xk = &self.sol.x[k * nx..(k + 1) * nx];
        let uk = &self.sol.u[k * nu..(k + 1) * nu];
        let stride = self.fz_stride();
        self.h_g0
            .copy_from_slice(&self.fz[k * stride..(k + 1) * stride]);
        self.h_z[..nx].copy_from_slice(xk);
        self.h_z[nx..].copy_from_slice(uk);
        let (fx, fu) = self.lin_scratch.split_at_mut(nx * nx);
        self.h_q.fill(0.0);
        // Column j of the Hessian: (G(z + h e_j) − G(z))ᵀ λ_a / h, j over every
        // state and control direction; each entry is estimated twice (as (r, j)
        // and as (j, r)) and averaged.
        for j in 0..nz {
            let z0 = self.h_z[j];
            let h = 1e-6 * (1.0 + z0.abs());
            self.h_z[j] = z0 + h;
            let (x, u) = self.h_z.split_at(nx);
            problem.dynamics.linearize_second_order(
                &mut self.dyn_ws,
                k,
                x,
                u,
                &mut self.h_xn,
                view_mut(&mut self.h_g1, n, nz),
                view_mut(fx, nx, nx),
                view_mut(fu, nx, nu),
            );
            self.h_z[j] = z0;
            for r in 0..nz {
                let mut d = 0.0;
                for i in 0..n {
                    d += (self.h_g1[i + r * n] - self.h_g0[i + r * n]) * self.s_ev[i];
                }
                let d = d / h;
                self.h_q[r + j * nz] += 0.5 * d;
                self.h_q[j + r * nz] += 0.5 * d;
            }
        }
    }

    /// The closed-loop trial rollout at step α; its cost, or ∞ if it is not
    /// finite or (for a non-negative cost) its partial sum passed `abandon_above`,
    /// where the rollout stops: such a trial is rejected whatever follows.
    fn forward(&mut self, problem: &Problem<D, C>, alpha: f64, abandon_above: f64) -> f64 {
        let bounds = self.active_bounds(problem);
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        self.x_trial[..nx].copy_from_slice(problem.x0());
        let mut j = 0.0;
        for k in 0..kk {
            let (head, tail) = self.x_trial.split_at_mut((k + 1) * nx);
            let xk = &head[k * nx..];
            let xbar = &self.sol.x[k * nx..(k + 1) * nx];
            let ut = &mut self.u_trial[k * nu..(k + 1) * nu];
            let ubar = &self.sol.u[k * nu..(k + 1) * nu];
            let kf = &self.sol.k_ff[k * nu..(k + 1) * nu];
            let gains = &self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
            for ((u, ub), kfi) in ut.iter_mut().zip(ubar).zip(kf) {
                *u = ub + alpha * kfi;
            }
            for ((xj, xbj), lj) in xk.iter().zip(xbar).zip(gains.chunks_exact(nu)) {
                let dx = xj - xbj;
                for (u, l) in ut.iter_mut().zip(lj) {
                    *u += l * dx;
                }
            }
            if let Some(b) = bounds {
                b.clamp(ut);
            }
            j += problem.cost.running(&mut self.cost_ws, k, xk, ut);
            problem
                .dynamics
                .step(&mut self.dyn_ws, k, xk, ut, &mut tail[..nx]);
            if !j.is_finite() || j > abandon_above {
                return f64::INFINITY;
            }
        }
        j += problem
            .cost
            .terminal(&mut self.cost_ws, &self.x_trial[kk * nx..]);
        if j.is_finite() && self.x_trial.iter().all(|v| v.is_finite()) {
            j
        } else {
            f64::INFINITY
        }
    }
}

/// The dynamics' declared second-order structure, if its shape can hold it
/// (x = (q, v) with nx even, c_v usable as a divisor).
fn usable_structure<D: Dynamics, C: Cost>(problem: &Problem<D, C>) -> Option<SecondOrderStructure> {
    let nx = problem.nx();
    problem
        .dynamics
        .second_order_structure()
        .filter(|s| nx.is_multiple_of(2) && nx > 0 && s.c_v != 0.0 && s.c_v.is_finite())
}

/// Full DDP is computed from the second-order structure: without it the setting
/// would silently do nothing, so it is an error.
fn check_supported(
    structure: Option<SecondOrderStructure>,
    settings: &Settings,
) -> Result<(), ProblemError> {
    if settings.second_order_dynamics && structure.is_none() {
        return Err(ProblemError::Unsupported {
            setting: "second_order_dynamics",
            needs: "dynamics that declare a SecondOrderStructure (x = (q, v), Euler-integrated)",
        });
    }
    Ok(())
}

/// Entries per knot of the stored linearisation: G_k (n × nz) with a stored
/// second-order structure, else Z = [f_x f_u] (nx × nz).
fn knot_stride(nx: usize, nu: usize, structured: bool) -> usize {
    let rows = if structured { nx / 2 } else { nx };
    rows * (nx + nu)
}

/// Per-knot inputs and outputs of a block of consecutive knots.
struct KnotsMut<'a> {
    x: &'a [f64],
    u: &'a [f64],
    fz: &'a mut [f64],
    lx: &'a mut [f64],
    lu: &'a mut [f64],
    lxx: &'a mut [f64],
    luu: &'a mut [f64],
    lux: &'a mut [f64],
}

/// Linearises the knots of a block starting at knot `k0`; false if a value is not finite.
#[allow(clippy::too_many_arguments)]
fn linearize_knots<D: Dynamics, C: Cost>(
    problem: &Problem<D, C>,
    k0: usize,
    b: KnotsMut<'_>,
    dws: &mut D::Workspace,
    cws: &mut C::Workspace,
    scratch: &mut [f64],
    lin_scratch: &mut [f64],
    structured: bool,
) -> bool {
    let (nx, nu) = (problem.nx(), problem.nu());
    let nz = nx + nu;
    let stride = knot_stride(nx, nu, structured);
    let mut finite = true;
    for i in 0..b.u.len() / nu {
        let k = k0 + i;
        let xk = &b.x[i * nx..(i + 1) * nx];
        let uk = &b.u[i * nu..(i + 1) * nu];
        let fz = &mut b.fz[i * stride..(i + 1) * stride];
        if structured {
            let (fx, fu) = lin_scratch.split_at_mut(nx * nx);
            problem.dynamics.linearize_second_order(
                dws,
                k,
                xk,
                uk,
                scratch,
                view_mut(fz, nx / 2, nz),
                view_mut(fx, nx, nx),
                view_mut(fu, nx, nu),
            );
        } else {
            let (fx, fu) = fz.split_at_mut(nx * nx);
            problem.dynamics.linearize(
                dws,
                k,
                xk,
                uk,
                scratch,
                view_mut(fx, nx, nx),
                view_mut(fu, nx, nu),
            );
        }
        let d = StageDerivatives {
            lx: &mut b.lx[i * nx..(i + 1) * nx],
            lu: &mut b.lu[i * nu..(i + 1) * nu],
            lxx: view_mut(&mut b.lxx[i * nx * nx..(i + 1) * nx * nx], nx, nx),
            luu: view_mut(&mut b.luu[i * nu * nu..(i + 1) * nu * nu], nu, nu),
            lux: view_mut(&mut b.lux[i * nu * nx..(i + 1) * nu * nx], nu, nx),
        };
        let l = problem.cost.running_derivatives(cws, k, xk, uk, d);
        // Checked per knot while the outputs are still in cache.
        finite &= l.is_finite()
            && all_finite(fz)
            && all_finite(&b.lx[i * nx..(i + 1) * nx])
            && all_finite(&b.lu[i * nu..(i + 1) * nu])
            && all_finite(&b.lxx[i * nx * nx..(i + 1) * nx * nx])
            && all_finite(&b.luu[i * nu * nu..(i + 1) * nu * nu])
            && all_finite(&b.lux[i * nu * nx..(i + 1) * nu * nx]);
    }
    finite
}

/// True if no entry is NaN or ±∞ (no early exit: the loop vectorises, and in the
/// solver the answer is almost always true).
#[inline]
fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}

fn rollout_open_loop<D: Dynamics, C: Cost>(
    problem: &Problem<D, C>,
    dws: &mut D::Workspace,
    cws: &mut C::Workspace,
    u: &[f64],
    x: &mut [f64],
) -> f64 {
    let (nx, nu, kk) = (problem.nx(), problem.nu(), problem.horizon());
    x[..nx].copy_from_slice(problem.x0());
    let mut j = 0.0;
    for k in 0..kk {
        let (head, tail) = x.split_at_mut((k + 1) * nx);
        let xk = &head[k * nx..];
        let uk = &u[k * nu..(k + 1) * nu];
        j += problem.cost.running(cws, k, xk, uk);
        problem.dynamics.step(dws, k, xk, uk, &mut tail[..nx]);
    }
    j += problem.cost.terminal(cws, &x[kk * nx..]);
    if j.is_finite() && x.iter().all(|v| v.is_finite()) {
        j
    } else {
        f64::NAN
    }
}

/// The next line-search step after α was rejected with cost `jn` (from `j`):
/// β·α, or (with `step_interpolation`) the minimiser of the quadratic through
/// J(0) = j, J'(0) = dv₁ and J(α) = jn when that is shorter, but at least α/10
/// (Nocedal & Wright, Sec. 3.5). A rollout that blew up goes straight to α/10
/// instead of halving its way down.
fn next_step(alpha: f64, j: f64, jn: f64, dv1: f64, s: &Settings) -> f64 {
    let halved = alpha * s.step_factor;
    if !s.step_interpolation {
        return halved;
    }
    let floor = 0.1 * alpha;
    if !jn.is_finite() {
        return floor.min(halved);
    }
    let curvature = (jn - j - dv1 * alpha) / (alpha * alpha);
    if curvature <= 0.0 || dv1 >= 0.0 {
        return halved;
    }
    (-dv1 / (2.0 * curvature)).clamp(floor.min(halved), halved)
}

/// Tassa et al. (IROS 2012): Δ ← max(Δ₀, Δ·Δ₀), μ ← max(μ_min, μ·Δ).
fn increase(mu: &mut f64, delta: &mut f64, s: &Settings) {
    *delta = (*delta * s.mu_factor).max(s.mu_factor);
    *mu = (*mu * *delta).max(s.mu_min);
}

/// Δ ← min(1/Δ₀, Δ/Δ₀), μ ← μ·Δ, or 0 below μ_min.
fn decrease(mu: &mut f64, delta: &mut f64, s: &Settings) {
    *delta = (*delta / s.mu_factor).min(1.0 / s.mu_factor);
    let m = *mu * *delta;
    *mu = if m > s.mu_min { m } else { 0.0 };
}

/// Z = [S 0] + E G_k (nx × nz, column-major) from G_k (n × nz).
fn dense_from_structure(st: SecondOrderStructure, nx: usize, nu: usize, g: &[f64], z: &mut [f64]) {
    let n = nx / 2;
    for c in 0..nx + nu {
        let gc = &g[c * n..(c + 1) * n];
        let zc = &mut z[c * nx..(c + 1) * nx];
        for i in 0..n {
            zc[i] = st.c_q * gc[i];
            zc[n + i] = st.c_v * gc[i];
        }
        if c < n {
            zc[c] += 1.0;
        } else if c < nx {
            zc[c] += 1.0;
            zc[c - n] += st.h;
        }
    }
}

/// Inputs, outputs and scratch of [`structured_products`].
struct StructuredIo<'a> {
    nx: usize,
    nu: usize,
    /// V'_xx (nx × nx) and V'_x (nx) of the next knot.
    vxx: &'a [f64],
    vx: &'a [f64],
    /// G_k (n × nz).
    g: &'a [f64],
    /// Out: Q = Zᵀ V'_xx Z (nz × nz), q = Zᵀ V'_x (nz), and if wanted f_uᵀ Z (nu × nz).
    q: &'a mut [f64],
    qz: &'a mut [f64],
    zu: Option<&'a mut [f64]>,
    /// Scratch: W = V'Z (nx × nz), P = V'E (nx × n), R (n × nz), Eᵀ V'_x (n).
    w: &'a mut [f64],
    p: &'a mut [f64],
    r: &'a mut [f64],
    ev: &'a mut [f64],
}

/// The products of the backward pass for Z = [S 0] + E G (see
/// [`SecondOrderStructure`]): `W = V'Z = [V'S 0] + (V'E) G` and
/// `Q = Zᵀ W = [SᵀW; 0] + Gᵀ (EᵀW)`, two n-wide products instead of two nx-wide
/// ones, the S and E parts as row and column combinations; `q = [Sᵀ V'_x; 0] +
/// Gᵀ Eᵀ V'_x` and `f_uᵀ Z = G_uᵀ (EᵀZ)`.
fn structured_products(st: SecondOrderStructure, io: StructuredIo<'_>) {
    let StructuredIo {
        nx,
        nu,
        vxx,
        vx,
        g,
        q,
        qz,
        zu,
        w,
        p,
        r,
        ev,
    } = io;
    let n = nx / 2;
    let nz = nx + nu;
    let (h, cq, cv) = (st.h, st.c_q, st.c_v);
    let gv = view(g, n, nz);
    // P = V'E: column j = c_q V[:, j] + c_v V[:, n + j].
    for j in 0..n {
        let (a, b) = (
            &vxx[j * nx..(j + 1) * nx],
            &vxx[(n + j) * nx..(n + j + 1) * nx],
        );
        for (pi, (ai, bi)) in p[j * nx..(j + 1) * nx].iter_mut().zip(a.iter().zip(b)) {
            *pi = cq * ai + cv * bi;
        }
    }
    // W = [V'S 0] + P G; V'S = [V₁, h V₁ + V₂] by column blocks.
    w[..n * nx].copy_from_slice(&vxx[..n * nx]);
    for j in n..nx {
        let (a, b) = (
            &vxx[(j - n) * nx..(j - n + 1) * nx],
            &vxx[j * nx..(j + 1) * nx],
        );
        for (wi, (ai, bi)) in w[j * nx..(j + 1) * nx].iter_mut().zip(a.iter().zip(b)) {
            *wi = h * ai + bi;
        }
    }
    w[nx * nx..nx * nz].fill(0.0);
    gemm(view_mut(w, nx, nz), true, view(p, nx, n), gv);
    // R = EᵀW (rows: c_q W_q + c_v W_v), Q = Gᵀ R + [SᵀW; 0].
    for c in 0..nz {
        let col = &w[c * nx..(c + 1) * nx];
        for i in 0..n {
            r[i + c * n] = cq * col[i] + cv * col[n + i];
        }
    }
    gemm(view_mut(q, nz, nz), false, gv.transpose(), view(r, n, nz));
    for c in 0..nz {
        let col = &w[c * nx..(c + 1) * nx];
        let qc = &mut q[c * nz..c * nz + nx];
        for i in 0..n {
            qc[i] += col[i];
            qc[n + i] += col[n + i] + h * col[i];
        }
    }
    // q = [Sᵀ V'_x; 0] + Gᵀ (Eᵀ V'_x).
    for i in 0..n {
        ev[i] = cq * vx[i] + cv * vx[n + i];
    }
    gemm(view_mut(qz, nz, 1), false, gv.transpose(), view(ev, n, 1));
    for i in 0..n {
        qz[i] += vx[i];
        qz[n + i] += vx[n + i] + h * vx[i];
    }
    // f_uᵀ Z = G_uᵀ (EᵀZ), EᵀZ = [c_q I, (c_q h + c_v) I, 0] + (c_q² + c_v²) G.
    if let Some(zu) = zu {
        let e2 = cq * cq + cv * cv;
        for (ri, gi) in r.iter_mut().zip(&g[..n * nz]) {
            *ri = e2 * gi;
        }
        for i in 0..n {
            r[i + i * n] += cq;
            r[i + (n + i) * n] += cq * h + cv;
        }
        gemm(
            view_mut(zu, nu, nz),
            false,
            gv.submatrix(0, nx, n, nu).transpose(),
            view(r, n, nz),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_search_step_follows_the_fitted_quadratic_within_its_bounds() {
        let s = Settings {
            step_interpolation: true,
            ..Settings::default()
        };
        // J(α) = 10 − 2α + cα²: rejected at α = 1 with J(1) = 10 + 0.5 → c = 2.5,
        // minimiser 0.4 (inside [0.1, 0.5]).
        assert!((next_step(1.0, 10.0, 10.5, -2.0, &s) - 0.4).abs() < 1e-12);
        // Far above the model: not below α/10.
        assert!((next_step(1.0, 10.0, 1e6, -2.0, &s) - 0.1).abs() < 1e-12);
        assert!((next_step(0.5, 10.0, f64::INFINITY, -2.0, &s) - 0.05).abs() < 1e-12);
        // Barely above: never longer than β·α.
        assert!((next_step(1.0, 10.0, 8.5, -2.0, &s) - 0.5).abs() < 1e-12);
        // Plain backtracking when switched off.
        let plain = Settings::default();
        assert!((next_step(1.0, 10.0, 1e6, -2.0, &plain) - 0.5).abs() < 1e-12);
    }
}
