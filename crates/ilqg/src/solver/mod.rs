//! The iLQG / DDP iteration (Todorov & Li 2005; Tassa, Erez & Todorov 2012;
//! control limits after Tassa, Mansard & Todorov 2014).
//!
//! One file per phase of an iteration, all `impl Solver` blocks on the
//! workspace defined here:
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | the workspace [`Solver`], its construction, `solve` and the bounds strategies |
//! | [`status`], [`solution`] | how a solve ended, and what it returns |
//! | `iterate.rs` | one solve: linearise, backward pass, line search, regularisation (Tassa et al. 2012) |
//! | `linearize.rs` | derivatives of dynamics and cost along the nominal, optionally in parallel |
//! | `backward.rs` | the Riccati backward pass with the box QP for control limits |
//! | `structured.rs` | the backward-pass products that use the Euler schemes' structure |
//! | `curvature.rs` | the dynamics' second-order terms of full DDP |
//! | `driver.rs` | entry points for a solver that runs the loop itself (the primal-dual one) |
//! | `forward.rs` | the closed-loop rollout and the line-search step |
//! | `schedule.rs` | the regularisation schedule μ, Δ |
//! | `phases.rs` | the phases as public methods, for benchmarks and diagnostics |

use std::time::Instant;

use crate::boxqp::BoxQp;
use crate::linalg::{gemm, view, view_mut, CholeskyScratch};
use crate::observer::{Control, IterStats, KktResiduals, Observer};
use crate::policy::AffinePolicy;
use crate::problem::{check_finite, Problem, ProblemError};
use crate::settings::{BoundsStrategy, NoiseWeights, Regularization, Settings, Stopping};
use crate::traits::{Cost, Dynamics, SecondOrderStructure, StageDerivatives};

mod backward;
mod curvature;
mod driver;
mod forward;
mod iterate;
mod kkt;
mod linearize;
mod noise;
mod phases;
mod schedule;
pub(crate) mod solution;
pub(crate) mod status;
mod structured;

use backward::BackwardScratch;
use curvature::CurvatureScratch;
use forward::{next_step, rollout_open_loop};
pub(crate) use iterate::LoopState;
use linearize::{knot_stride, Linearization};
use schedule::{decrease, increase};
pub use solution::Solution;
pub use status::{Status, Timings};
use structured::{dense_from_structure, structured_products, StructuredIo, StructuredScratch};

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
    /// The line search's trial trajectory.
    x_trial: Vec<f64>,
    u_trial: Vec<f64>,
    u_guess: Vec<f64>,
    /// The linearisation along the nominal (linearize.rs).
    lin: Linearization,
    structure: Option<SecondOrderStructure>,
    /// Scratch of the structured products (structured.rs).
    structured: StructuredScratch,
    /// Scratch of the full-DDP curvature (curvature.rs).
    curv: CurvatureScratch,
    /// Scratch of the backward pass (backward.rs).
    bw: BackwardScratch,
    /// Expected change (dv₁, dv₂) of the last backward pass.
    dv: [f64; 2],
    bounds_active: bool,
    /// The best solution of a multi-start strategy.
    best: Solution,
    /// The initial guess, kept for the second start of `best-of-both`.
    u_start: Vec<f64>,
    x_start: Vec<f64>,
    /// Per extra thread: workspaces and scratch (x_next, then nx × nz).
    #[cfg_attr(not(feature = "parallel"), allow(dead_code))]
    pool: Vec<(D::Workspace, C::Workspace, Vec<f64>)>,
    /// With control noise: its weights from the last backward pass.
    noise: noise::NoiseTerms,
    /// The deterministic part of the current cost.
    cost_det: f64,
    /// The costate recursion's two knots (2·nx), for the KKT residuals.
    kkt_p: Vec<f64>,
    /// The objective's gradient with respect to the controls (K·nu).
    kkt_g: Vec<f64>,
}

impl<D: Dynamics, C: Cost> std::fmt::Debug for Solver<D, C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solver")
            .field("nx", &self.nx)
            .field("nu", &self.nu)
            .field("horizon", &self.horizon)
            .field("capacity", &self.capacity)
            .field("settings", &self.settings)
            .field("status", &self.sol.status)
            .finish_non_exhaustive()
    }
}

/// A feedback law `law(k, x_k, u_k)`: writes the control of knot k for the
/// state x_k ([`Solver::solve_from_feedback`]).
pub type FeedbackLaw<'a> = dyn FnMut(usize, &[f64], &mut [f64]) + 'a;

enum Initial<'a> {
    Controls(&'a [f64]),
    Feedback(&'a mut FeedbackLaw<'a>),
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
        // The noise weights, with control noise only.
        let noise_len = if problem.noise().is_some() {
            kk * nu
        } else {
            0
        };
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
            lin: Linearization {
                fz: vec![0.0; kk * nx * nz],
                lin_scratch: vec![0.0; nx * nz],
                lx: vec![0.0; (kk + 1) * nx],
                lu: vec![0.0; kk * nu],
                lxx: vec![0.0; (kk + 1) * nx * nx],
                luu: vec![0.0; kk * nu * nu],
                lux: vec![0.0; kk * nu * nx],
            },
            structure,
            structured: StructuredScratch {
                z_dense: vec![0.0; nx * nz],
                s_p: vec![0.0; nx * n2],
                s_x: vec![0.0; n2 * nz],
                s_ev: vec![0.0; n2],
            },
            curv: CurvatureScratch {
                h_g0: vec![0.0; n2 * nz],
                h_g1: vec![0.0; n2 * nz],
                h_z: vec![0.0; nz],
                h_xn: vec![0.0; nx],
                h_q: vec![0.0; nz * nz],
            },
            bw: BackwardScratch {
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
            },
            dv: [0.0; 2],
            bounds_active: true,
            best: Solution::new(nx, nu, kk, settings_max_iterations),
            u_start: vec![0.0; kk * nu],
            x_start: vec![0.0; (kk + 1) * nx],
            pool: Vec::new(),
            noise: noise::NoiseTerms::new(noise_len),
            cost_det: f64::NAN,
            kkt_p: vec![0.0; 2 * nx],
            kkt_g: vec![0.0; kk * nu],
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
        self.lin.fz.resize(h * nx * nz, 0.0);
        self.lin.lx.resize((h + 1) * nx, 0.0);
        self.lin.lu.resize(h * nu, 0.0);
        self.lin.lxx.resize((h + 1) * nx * nx, 0.0);
        self.lin.luu.resize(h * nu * nu, 0.0);
        self.lin.lux.resize(h * nu * nx, 0.0);
        self.u_start.resize(h * nu, 0.0);
        self.x_start.resize((h + 1) * nx, 0.0);
        self.sol.resize(h);
        self.best.resize(h);
        if !self.noise.w.is_empty() || self.noise.w.capacity() > 0 {
            self.noise.resize(h * nu);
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
        policy.validate()?;
        if policy.horizon() != problem.horizon()
            || policy.nx() != problem.nx()
            || policy.nu() != problem.nu()
        {
            return Err(ProblemError::Dimension {
                what: "policy horizon",
                expected: problem.horizon(),
                got: policy.horizon(),
            });
        }
        self.solve_from(
            problem,
            Initial::Feedback(&mut |k, x, u| policy.control(k, x, u)),
            observer,
        )
    }

    /// Solves `problem` starting from the closed-loop rollout of any feedback
    /// law: `law(k, x̂_k, u_k)` writes the control of knot k for the state x̂_k
    /// of the rollout from x0 (the result is clamped into the bounds). The warm
    /// start of a re-planner that keeps its previous plan in its own buffers
    /// (shifted in time, say) without building an [`AffinePolicy`]; allocates
    /// nothing. [`Self::solve_from_policy`] is this with `policy.control`.
    pub fn solve_from_feedback(
        &mut self,
        problem: &Problem<D, C>,
        law: &mut FeedbackLaw<'_>,
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        self.solve_from(problem, Initial::Feedback(law), observer)
    }

    fn solve_from(
        &mut self,
        problem: &Problem<D, C>,
        initial: Initial<'_>,
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        // The shapes first: the warm start's rollout below runs on them.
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
        let mut rolled = None;
        let start = Instant::now();
        let u_init = match initial {
            Initial::Controls(u) => u,
            Initial::Feedback(law) => {
                // The closed-loop rollout's controls become the initial
                // sequence; its states and cost are the first nominal (what an
                // open-loop rollout of those controls would give again).
                let (nx, nu) = (self.nx, self.nu);
                let mut u = std::mem::take(&mut self.u_guess);
                let mut j = 0.0;
                let mut finite = true;
                self.x_trial[..nx].copy_from_slice(problem.x0());
                for k in 0..self.horizon {
                    let (head, tail) = self.x_trial.split_at_mut((k + 1) * nx);
                    let xk = &head[k * nx..];
                    let uk = &mut u[k * nu..(k + 1) * nu];
                    law(k, xk, uk);
                    if let Some(b) = problem.bounds() {
                        b.clamp(uk);
                    }
                    finite &= uk.iter().all(|v| v.is_finite());
                    if finite {
                        j += problem.cost.running(&mut self.cost_ws, k, xk, uk);
                    }
                    problem
                        .dynamics
                        .step(&mut self.dyn_ws, k, xk, uk, &mut tail[..nx]);
                    for v in uk.iter_mut() {
                        if !v.is_finite() {
                            *v = 0.0;
                        }
                    }
                }
                if finite {
                    let kk = self.horizon;
                    j += problem
                        .cost
                        .terminal(&mut self.cost_ws, &self.x_trial[kk * nx..]);
                    if j.is_finite() && self.x_trial.iter().all(|v| v.is_finite()) {
                        rolled = Some(j);
                    }
                }
                let r = self
                    .solve_prepared(problem, &u, rolled, start, observer)
                    .map(|_| ());
                self.u_guess = u;
                r?;
                return Ok(&self.sol);
            }
        };
        self.solve_prepared(problem, u_init, None, start, observer)
    }

    /// The solve from `u_init`, timed from `start`; `rolled`: its rollout is
    /// already in `x_trial` with this cost (a finite closed-loop warm start,
    /// since `start`), not to be repeated.
    fn solve_prepared(
        &mut self,
        problem: &Problem<D, C>,
        u_init: &[f64],
        rolled: Option<f64>,
        start: Instant,
        observer: &mut dyn Observer,
    ) -> Result<&Solution, ProblemError> {
        let s = self.settings.clone();
        let j0 = self.start_nominal(problem, u_init, rolled, start)?;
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
                self.noise.w.fill(0.0);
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
        self.zero_gains_on_bounds(problem.bounds());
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
        self.record_nominal(j)
    }

    /// `j` becomes the nominal's cost and the history's first entry.
    fn record_nominal(&mut self, j: f64) -> f64 {
        self.sol.cost = j;
        self.cost_det = j;
        self.noise.w.fill(0.0);
        self.sol.cost_history.push(j);
        j
    }

    /// Σ_k Σ_j ½ σ_j² d_kj u_kj²: the control noise's part of the expected
    /// cost of controls `u` under the last backward pass (0 without noise).
    fn noise_cost(&self, u: &[f64]) -> f64 {
        self.noise.cost(u)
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
