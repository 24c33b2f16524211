//! What a solve returns: the nominal trajectory, the time-varying feedback
//! gains (eq. 7-8) and the value function's derivatives.

use super::Status;
use super::Timings;
use crate::linalg::view;

/// The result of a solve: nominal trajectory, feedforward terms, time-varying
/// feedback gains and the value function's derivatives at every knot.
///
/// The control law is `u_k = ū_k + L_k (x_k − x̄_k)` (paper eq. 7–8), with
/// `L_k = feedback_gain(k)`.
#[derive(Clone, Debug)]
pub struct Solution {
    pub(super) nx: usize,
    pub(super) nu: usize,
    pub(super) horizon: usize,
    pub(super) x: Vec<f64>,
    pub(super) u: Vec<f64>,
    pub(super) k_ff: Vec<f64>,
    pub(super) gains: Vec<f64>,
    pub(super) vx: Vec<f64>,
    pub(super) vxx: Vec<f64>,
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
    /// Outer (augmented-Lagrangian) iterations, or the primal-dual solver's
    /// multiplier and penalty updates (0 for an unconstrained solve).
    pub outer_iterations: usize,
    /// The KKT residuals of the last nominal linearised (`None` before any
    /// iteration).
    pub kkt: Option<crate::KktResiduals>,
    /// The last backward pass's model decrease relative to 1 + |J|, the
    /// stationarity the KKT rule tests (`None` before any backward pass).
    pub model_decrease: Option<f64>,
}

impl Solution {
    pub(super) fn new(nx: usize, nu: usize, horizon: usize, max_iter: usize) -> Self {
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
            kkt: None,
            model_decrease: None,
        }
    }
    /// Resizes every per-knot buffer to `horizon` knots (no allocation up to
    /// the horizon it was made for).
    pub(super) fn resize(&mut self, horizon: usize) {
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
        dst.kkt = self.kkt;
        dst.model_decrease = self.model_decrease;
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
    /// All feedback gains, knot-major, each L_k column-major (entry (i, j)
    /// of knot k at k·nu·nx + j·nu + i; K·nu·nx): for a caller that keeps
    /// plans in flat buffers.
    pub fn feedback_gains_flat(&self) -> &[f64] {
        &self.gains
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
