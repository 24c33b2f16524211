//! # ilqg
//!
//! A generic, control-limited **iLQG / DDP** solver (Todorov & Li, ACC 2005;
//! Tassa, Erez & Todorov, IROS 2012; Tassa, Mansard & Todorov, ICRA 2014). It
//! knows nothing of robots: implement [`Dynamics`] (or [`ContinuousDynamics`]
//! plus an integrator adapter, [`Discretized`] to choose the [`Scheme`] at run
//! time) and [`Cost`] for any system and get an optimal
//! nominal trajectory **and** the time-varying feedback gains of the local
//! control law `u_k = ū_k + L_k (x_k − x̄_k)`.
//!
//! ## The problem
//! Minimise `J = Σ_{k=0}^{K−1} ℓ_k(x_k, u_k) + ℓ_K(x_K)` subject to
//! `x_{k+1} = F_k(x_k, u_k)`, `x_0` given and optional box bounds
//! `lower ≤ u_k ≤ upper`. The running cost is the discrete stage cost (a
//! continuous integrand is multiplied by dt by the caller); derivatives are the
//! true ones (no ½ factors).
//!
//! ## The algorithm
//! Each iteration linearises the dynamics and quadratises the cost along the
//! nominal trajectory, runs a Riccati-like backward pass (on faer) and a forward
//! line search:
//! - `Q_x = ℓ_x + f_xᵀ V'_x`, `Q_u = ℓ_u + f_uᵀ V'_x`,
//!   `Q_xx = ℓ_xx + f_xᵀ V'_xx f_x`, `Q_uu = ℓ_uu + f_uᵀ V'_xx f_u`,
//!   `Q_ux = ℓ_ux + f_uᵀ V'_xx f_x`;
//! - without bounds `k = −Q̃_uu⁻¹ Q_u`, `L = −Q̃_uu⁻¹ Q_ux` with `Q̃_uu = Q_uu + μ I`
//!   (Cholesky; a non-positive-definite `Q̃_uu` raises μ by the schedule of
//!   Tassa et al. 2012); with bounds `k` solves the box QP
//!   `min ½ δuᵀ Q̃_uu δu + Q_uᵀ δu, lower ≤ ū + δu ≤ upper` by projected Newton and
//!   the rows of `L` of clamped controls are zero (the paper's rule, Tassa 2014);
//! - `V_x = Q_x + Lᵀ Q_uu k + Lᵀ Q_u + Q_uxᵀ k`,
//!   `V_xx = Q_xx + Lᵀ Q_uu L + Lᵀ Q_ux + Q_uxᵀ L`;
//! - forward pass `u = clamp(ū + α k + L (x̂ − x̄))`, α = 1, β, β², …, accepted when
//!   the actual reduction is at least `armijo` times the expected
//!   `−(α Σ kᵀQ_u + ½ α² Σ kᵀQ_uu k)`.
//!
//! It stops on a small relative cost change or a small feedforward step
//! ([`Status::Converged`]) and reports numerical trouble as a [`Status`], never
//! as a panic.
//!
//! ## When the full step is useless: the regularisation schedule
//! On badly conditioned problems (a light, cheap-to-move link; stiff dynamics)
//! the Gauss–Newton step can be good in some directions and far too long in
//! others, and a line search only shortens all of them alike. By default μ is
//! therefore also raised after an accepted step shorter than
//! `mu_increase_below_step` and lowered only after one of at least
//! `mu_decrease_from_step` (a trust region on V'_xx): the damped directions shrink,
//! the others keep near-Newton steps. The plain schedule of Tassa et al. (μ lowered
//! after every accepted step) is `mu_increase_below_step = 0.0` with
//! `mu_decrease_from_step = min_step`:
//! ```
//! let plain = ilqg::Settings {
//!     mu_increase_below_step: 0.0,
//!     mu_decrease_from_step: 1e-3,
//!     mu_factor: 2.0,
//!     ..ilqg::Settings::default()
//! };
//! plain.validate().unwrap();
//! ```
//! Mechanical systems integrated by Euler schemes can declare their structure
//! ([`SecondOrderStructure`]); two options build on it: `structured_products` (the
//! backward pass on `[f_x f_u] = [S 0] + E G_k`) and `second_order_dynamics` (full
//! DDP, the dynamics' curvature in Q). Both are off by default; when they pay is
//! measured in the project's docs/performance.md.
//!
//! ## Quick start: a step function and a cost, nothing else
//! Derivatives by central differences ([`FiniteDiff`], [`FiniteDiffCost`]): a
//! cart pushed to x = 1 and stopped there.
//! ```
//! use ilqg::{CostValue, FiniteDiff, FiniteDiffCost, Problem, Settings, Solver, Step};
//! struct Cart; // x = (position, velocity), u = force, dt = 0.1
//! impl Step for Cart {
//!     type Workspace = ();
//!     fn nx(&self) -> usize { 2 }
//!     fn nu(&self) -> usize { 1 }
//!     fn workspace(&self) {}
//!     fn step(&self, _: &mut (), _k: usize, x: &[f64], u: &[f64], next: &mut [f64]) {
//!         next[0] = x[0] + 0.1 * x[1];
//!         next[1] = x[1] + 0.1 * u[0];
//!     }
//! }
//! struct Reach;
//! impl CostValue for Reach {
//!     type Workspace = ();
//!     fn workspace(&self) {}
//!     fn running(&self, _: &mut (), _k: usize, _x: &[f64], u: &[f64]) -> f64 { 0.01 * u[0] * u[0] }
//!     fn terminal(&self, _: &mut (), x: &[f64]) -> f64 { 100.0 * ((x[0] - 1.0).powi(2) + x[1] * x[1]) }
//! }
//! let problem = Problem::new(FiniteDiff::new(Cart), FiniteDiffCost::new(Reach, 2, 1), vec![0.0, 0.0], 30)?;
//! let solution = Solver::new(&problem, Settings::default())?.solve(&problem, &[0.0; 30], &mut ())?.clone();
//! assert!((solution.x(30)[0] - 1.0).abs() < 0.01 && solution.x(30)[1].abs() < 0.05);
//! # Ok::<(), ilqg::ProblemError>(())
//! ```
//!
//! ## Example: pendulum swing-up with a torque limit, analytic derivatives
//! ```
//! use ilqg::faer::MatMut;
//! use ilqg::{
//!     ContinuousDynamics, Cost, Euler, Problem, Settings, Solver, StageDerivatives, VectorField,
//! };
//!
//! /// θ̈ = (u − m g l sin θ − b θ̇) / (m l²), x = (θ, θ̇), u = torque.
//! struct Pendulum;
//! const M: f64 = 1.0;
//! const L: f64 = 0.5;
//! const G: f64 = 9.81;
//! const B: f64 = 0.1;
//!
//! impl VectorField for Pendulum {
//!     type Workspace = ();
//!     fn nx(&self) -> usize { 2 }
//!     fn nu(&self) -> usize { 1 }
//!     fn workspace(&self) {}
//!     fn derivative(&self, _: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64]) {
//!         xdot[0] = x[1];
//!         xdot[1] = (u[0] - M * G * L * x[0].sin() - B * x[1]) / (M * L * L);
//!     }
//! }
//!
//! impl ContinuousDynamics for Pendulum {
//!     fn jacobians(&self, ws: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64],
//!                  mut fx: MatMut<'_, f64>, mut fu: MatMut<'_, f64>) {
//!         self.derivative(ws, x, u, xdot);
//!         let ml2 = M * L * L;
//!         fx[(0, 0)] = 0.0;
//!         fx[(0, 1)] = 1.0;
//!         fx[(1, 0)] = -M * G * L * x[0].cos() / ml2;
//!         fx[(1, 1)] = -B / ml2;
//!         fu[(0, 0)] = 0.0;
//!         fu[(1, 0)] = 1.0 / ml2;
//!     }
//! }
//!
//! /// dt·r·u² per step; w·((θ − π)² + θ̇²) at the end.
//! struct SwingUp { dt: f64 }
//! const R: f64 = 0.1;
//! const W: f64 = 1000.0;
//!
//! impl Cost for SwingUp {
//!     type Workspace = ();
//!     fn workspace(&self) {}
//!     fn running(&self, _: &mut (), _k: usize, _x: &[f64], u: &[f64]) -> f64 {
//!         self.dt * R * u[0] * u[0]
//!     }
//!     fn running_derivatives(&self, ws: &mut (), k: usize, x: &[f64], u: &[f64],
//!                            mut d: StageDerivatives<'_>) -> f64 {
//!         d.lx.fill(0.0);
//!         d.lu[0] = 2.0 * self.dt * R * u[0];
//!         d.lxx.fill(0.0);
//!         d.luu[(0, 0)] = 2.0 * self.dt * R;
//!         d.lux.fill(0.0);
//!         self.running(ws, k, x, u)
//!     }
//!     fn terminal(&self, _: &mut (), x: &[f64]) -> f64 {
//!         W * ((x[0] - std::f64::consts::PI).powi(2) + x[1] * x[1])
//!     }
//!     fn terminal_derivatives(&self, ws: &mut (), x: &[f64], lx: &mut [f64],
//!                             mut lxx: MatMut<'_, f64>) -> f64 {
//!         lx[0] = 2.0 * W * (x[0] - std::f64::consts::PI);
//!         lx[1] = 2.0 * W * x[1];
//!         lxx.fill(0.0);
//!         lxx[(0, 0)] = 2.0 * W;
//!         lxx[(1, 1)] = 2.0 * W;
//!         self.terminal(ws, x)
//!     }
//! }
//!
//! let dt = 0.02;
//! let horizon = 150; // 3 s
//! let problem = Problem::new(Euler { system: Pendulum, dt }, SwingUp { dt }, vec![0.0, 0.0], horizon)?
//!     .with_control_bounds(vec![-2.0], vec![2.0])?; // m g l = 4.9 N m: must swing
//! let mut solver = Solver::new(&problem, Settings::default())?;
//! let solution = solver.solve(&problem, &vec![0.0; horizon], &mut ())?;
//! assert!(solution.status.is_converged(), "{:?}", solution.status);
//! let x_end = solution.x(horizon);
//! assert!((x_end[0] - std::f64::consts::PI).abs() < 0.05 && x_end[1].abs() < 0.1);
//! // Time-varying feedback gains of u_k = ū_k + L_k (x_k − x̄_k):
//! let l_0 = solution.feedback_gain(0); // 1 × 2
//! assert!(l_0.nrows() == 1 && l_0.ncols() == 2);
//! # Ok::<(), ilqg::ProblemError>(())
//! ```
//!
//! ## Glossary
//! | symbol | name here | meaning |
//! |---|---|---|
//! | x, u | `x`, `u` | state (nx), control (nu) |
//! | K | `horizon` | number of control steps |
//! | f_x, f_u | `fx`, `fu` | ∂F/∂x (nx × nx), ∂F/∂u (nx × nu) |
//! | ℓ_x, ℓ_u, ℓ_xx, ℓ_uu, ℓ_ux | `lx`, `lu`, `lxx`, `luu`, `lux` | cost derivatives |
//! | Q_x … Q_ux | `qx` … `qux` | derivatives of the local Q-function |
//! | V_x, V_xx | `vx`, `vxx` | value-function gradient and Hessian |
//! | k, L | `feedforward`, `feedback_gain` | δu = α k + L δx |
//! | μ | `mu` | Levenberg–Marquardt regularisation of Q_uu |
//! | α | `step` | line-search step length |

mod boxqp;
mod constrained;
mod constraints;
mod finite_diff;
mod finite_diff_cost;
mod integrators;
mod linalg;
mod observer;
mod policy;
mod primal_dual;
mod problem;
mod resample;
mod settings;
mod solver;
mod substeps;
#[cfg(feature = "testing")]
pub mod testing;
mod traits;

pub use constrained::{AlSettings, ConstrainedProblem, ConstrainedSolver, PenaltyUpdate};
pub use constraints::{AugmentedCost, AugmentedWorkspace, ConstraintError, Constraints, StateBox};
pub use faer;
pub use finite_diff::{ContinuousFiniteDiff, FiniteDiff, FiniteDiffWorkspace};
pub use finite_diff_cost::{CostValue, FiniteDiffCost, FiniteDiffCostWorkspace};
pub use integrators::{
    Discretized, Euler, ImplicitEuler, IntegratorWorkspace, Rk4, Scheme, SemiImplicitEuler,
};
pub use observer::{
    Control, IterStats, KktResiduals, Observer, Recorder, TablePrinter, TimeToQuality,
};
pub use policy::{AffinePolicy, NestedGains, NestedRows, PolicyError};
pub use primal_dual::{PrimalDualSettings, PrimalDualSolver};
pub use problem::{ControlBounds, ControlNoise, Problem, ProblemError};
pub use resample::{resample_controls, Interpolation};
pub use settings::{
    BoundsStrategy, ConstraintSettingsError, NoiseWeights, Regularization, Settings, SettingsError,
    Stopping, MAX_ITERATIONS, MAX_LINE_SEARCH_TRIALS,
};
pub use solver::{FeedbackLaw, Solution, Solver, Status, Timings};
pub use substeps::{Substeps, SubstepsWorkspace};
pub use traits::{
    ContinuousDynamics, Cost, Dynamics, SecondOrderStructure, StageDerivatives, Step, VectorField,
};
