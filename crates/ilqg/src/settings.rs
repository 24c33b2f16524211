//! Solver settings: one flat serde struct, every field with a documented default.

use serde::{Deserialize, Serialize};

/// Where the Levenberg–Marquardt term μ enters the backward pass
/// (Tassa, Erez & Todorov, IROS 2012, Sec. II-F).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regularization {
    /// `Q̃_uu = Q_uu + μ I`: damps the feedforward step only.
    Control,
    /// `Q̃_uu = Q_uu + μ f_uᵀ f_u`, `Q̃_ux = Q_ux + μ f_uᵀ f_x` (μ added to V'_xx):
    /// also makes the feedback gains conservative, keeping the new trajectory
    /// close to the old one. Default.
    State,
}

/// How control bounds are handled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundsStrategy {
    /// The box QP at every knot from the first iteration (Tassa et al. 2014). Default.
    BoxQp,
    /// Solve without bounds first; if the solution leaves the box, clamp it and
    /// continue with the box QP. Where the bounds are inactive at the optimum (the
    /// WAM's torque limits), this avoids early clamped iterations steering the
    /// solve into a worse local minimum.
    UnconstrainedFirst,
    /// Both of the above from the same start; the lower final cost wins (a
    /// two-start for nonconvex problems; twice the work). The primal-dual
    /// solver compares them after its first subproblem, at most
    /// `PrimalDualSettings::screening_iterations` each.
    BestOfBoth,
}

/// How the noise weights of a problem with [`crate::ControlNoise`] are kept
/// (w_kj = ½ σ_j² (f_uᵀ V'_xx f_u)_jj, from a backward pass's V'_xx).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseWeights {
    /// Recomputed by every backward pass, the cost of each iteration measured
    /// under its own pass's weights. The objective moves with the plan: on
    /// the 7-DoF WAM at σ = 0.2 it drifts upward and the solve never meets
    /// its stopping rule (docs/performance.md).
    EveryPass,
    /// Frozen while the solve converges on the expected cost they define (a
    /// fixed objective, so the cost never rises within it), then recomputed
    /// from the converged plan's V'_xx; the solve has converged when an update
    /// changes no weight by more than `noise_weight_tol` of the largest.
    /// Default.
    Settled,
}

/// How a solve decides that it has converged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stopping {
    /// On the cost's progress: an accepted step that lowers the cost by less
    /// than `tol_rel_cost` of it, a feedforward step below `tol_step`, or an
    /// unregularised model that predicts less than `tol_rel_cost`. The rule the
    /// paper's reproduction keeps (the paper: "the cost v cannot be
    /// significantly decreased anymore").
    CostChange,
    /// On first-order optimality: the decrease the local model predicts for
    /// its full step, −Σ_k k_kᵀ Q_u,k = Σ_k Q_u,kᵀ Q̃_uu,k⁻¹ Q_u,k (the Q_u
    /// residual measured in the model's own metric, the Newton decrement), at
    /// most `tol_stationarity` · (1 + |J|); for a constrained solve also the
    /// largest violation and the complementarity within their tolerances
    /// ([`crate::PrimalDualSettings`]). The raw residual max ‖Q_u‖∞ is
    /// reported ([`crate::KktResiduals`]) but not tested: on a stiff problem
    /// it is set by the stiffest direction, where a large gradient meets a
    /// larger curvature and moves nothing (the project's docs/performance.md).
    /// Default.
    Kkt,
}

/// Settings of [`crate::Solver`]. `Settings::default()` is a sound start; check a
/// hand-made one with [`Settings::validate`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// Maximum number of iterations (backward + forward pass). Default 500.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction of
    /// the cost, or (without regularisation) when the local model predicts less.
    /// Default 1e-9.
    pub tol_rel_cost: f64,
    /// Stop when the feedforward step is this small relative to the controls:
    /// mean_k max_i |k_ki| / (1 + max_i |u_ki|). Default 1e-7.
    pub tol_step: f64,
    /// Which stopping rule decides convergence. Default [`Stopping::Kkt`].
    pub stopping: Stopping,
    /// [`Stopping::Kkt`]: the largest model decrease, relative to 1 + |J|, at
    /// which the nominal counts as stationary (at least 1e-13). Default 1e-6.
    pub tol_stationarity: f64,
    /// Initial Levenberg–Marquardt regularisation μ added to Q_uu. Default 0.
    pub mu_init: f64,
    /// Smallest non-zero μ (below it μ is set to 0). Default 1e-9.
    pub mu_min: f64,
    /// Largest μ; beyond it the solve stops with `RegularizationLimit` (or
    /// `LineSearchFailed` if the forward pass kept failing). Default 1e10.
    pub mu_max: f64,
    /// Factor Δ₀ of the regularisation schedule of Tassa, Erez & Todorov
    /// (IROS 2012). Default 10.
    pub mu_factor: f64,
    /// Line-search step lengths α are 1, β, β², … down to `min_step`. β default 0.5.
    pub step_factor: f64,
    /// Smallest step length tried. Default 1e-3 (at most 11 trials).
    pub min_step: f64,
    /// After a rejected step, try the minimiser of the quadratic fitted to the cost
    /// at 0 (value and slope) and at the rejected step when it is shorter than
    /// β·α (never below α/10): a rollout far above the model is not halved six
    /// times. Default false: on the 7-DoF problems it halves the rollouts per
    /// iteration (3.5 → 1.7) but needs more iterations, and on the paper's
    /// problem it ended in worse minima (docs/performance.md).
    pub step_interpolation: bool,
    /// Accept a step when actual / expected cost reduction exceeds this. Default 1e-4.
    pub armijo: f64,
    /// An accepted step shorter than this raises μ (like a failed one): the local
    /// model was trusted too far, so the next step is damped instead of cut short
    /// by the line search. Default 0.25; 0 (with `mu_decrease_from_step` =
    /// `min_step`) restores the plain schedule of Tassa et al. (μ lowered after
    /// every accepted step, raised only on failure).
    pub mu_increase_below_step: f64,
    /// An accepted step at least this long lowers μ; steps between the two
    /// thresholds keep it. Default 0.5.
    pub mu_decrease_from_step: f64,
    /// Wall-clock limit in seconds (`None`: no limit). Default `None`.
    pub time_limit_s: Option<f64>,
    /// Where μ enters. Default `State`.
    pub regularization: Regularization,
    /// How control bounds are handled. Default `BoxQp`.
    pub bounds_strategy: BoundsStrategy,
    /// Threads for the linearisation (1: sequential). The knots are split into
    /// contiguous blocks, each with its own workspaces; results are bit-identical
    /// to the sequential run. Default 1.
    pub threads: usize,
    /// With a [`crate::SecondOrderStructure`], form Q = Zᵀ V' Z from G_k directly
    /// (two n-wide products) instead of rebuilding Z and using the dense ones.
    /// Measured on the WAM backward pass: a few per cent faster for the 7-DoF arm,
    /// slower for the 4-DoF arm (docs/performance.md). It rounds differently, and the 7-DoF paper problem is sensitive enough
    /// that its solves then end in other local minima (docs/performance.md).
    /// Default false.
    pub structured_products: bool,
    /// Full DDP: add the dynamics' curvature Σᵢ V'_x,ᵢ ∇²F_i to Q (Gauss–Newton
    /// iLQG leaves it out). Needs a [`crate::SecondOrderStructure`] (without one
    /// `Solver::new` refuses the setting); computed by differencing the
    /// acceleration Jacobian along every state and control direction: nx + nu
    /// extra linearisations per knot, in the (sequential) backward pass. The local model
    /// becomes exact to second order, but where the problem is not convex Q_uu is
    /// indefinite and μ must cover it (docs/performance.md). Default false.
    pub second_order_dynamics: bool,
    /// How the noise weights are kept (only with [`crate::ControlNoise`]).
    /// Default [`NoiseWeights::Settled`].
    pub noise_weights: NoiseWeights,
    /// [`NoiseWeights::Settled`]: the largest change of a weight at an update,
    /// relative to the largest weight, at which the weights count as settled.
    /// Default 1e-2: the weights model a noise whose σ is itself a rough
    /// guess; on the WAM7 a tenth of that can take hundreds of updates.
    pub noise_weight_tol: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            tol_rel_cost: 1e-9,
            tol_step: 1e-7,
            stopping: Stopping::Kkt,
            tol_stationarity: 1e-6,
            mu_init: 0.0,
            mu_min: 1e-9,
            mu_max: 1e10,
            mu_factor: 10.0,
            step_factor: 0.5,
            min_step: 1e-3,
            step_interpolation: false,
            armijo: 1e-4,
            mu_increase_below_step: 0.25,
            mu_decrease_from_step: 0.5,
            time_limit_s: None,
            regularization: Regularization::State,
            bounds_strategy: BoundsStrategy::BoxQp,
            threads: 1,
            structured_products: false,
            second_order_dynamics: false,
            noise_weights: NoiseWeights::Settled,
            noise_weight_tol: 1e-2,
        }
    }
}

/// The most iterations a solve may be given (`Settings::max_iterations`).
pub const MAX_ITERATIONS: usize = 1_000_000;

/// The most step lengths one line search may try: 1 + ln(min_step)/ln(step_factor)
/// (the defaults give 10). A β near 1 with a tiny `min_step` would otherwise
/// try millions of rollouts per iteration, between two checks of
/// `time_limit_s`.
pub const MAX_LINE_SEARCH_TRIALS: usize = 100;

/// A setting out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("solver setting {field} = {value}: {requirement}")]
pub struct SettingsError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must satisfy.
    pub requirement: &'static str,
}

/// A setting of a constrained solver out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{solver} setting {field} = {value}: {requirement}")]
pub struct ConstraintSettingsError {
    /// Which solver's settings: "primal-dual" or "augmented-Lagrangian".
    pub solver: &'static str,
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must satisfy.
    pub requirement: &'static str,
}

impl Settings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let err = |field, value, requirement| {
            Err(SettingsError {
                field,
                value,
                requirement,
            })
        };
        let fin_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(1..=MAX_ITERATIONS).contains(&self.max_iterations) {
            return err(
                "max_iterations",
                self.max_iterations as f64,
                "must be between 1 and 1000000 (the solve keeps one cost per iteration)",
            );
        }
        if self.threads == 0 || self.threads > 64 {
            return err("threads", self.threads as f64, "must be between 1 and 64");
        }
        if self.threads > 1 && !cfg!(feature = "parallel") {
            return err(
                "threads",
                self.threads as f64,
                "must be 1: ilqg was built without its `parallel` feature",
            );
        }
        if !fin_nonneg(self.tol_rel_cost) {
            return err("tol_rel_cost", self.tol_rel_cost, "must be finite and >= 0");
        }
        if !fin_nonneg(self.tol_step) {
            return err("tol_step", self.tol_step, "must be finite and >= 0");
        }
        if !(self.tol_stationarity.is_finite() && self.tol_stationarity >= 1e-13) {
            return err(
                "tol_stationarity",
                self.tol_stationarity,
                "must be finite and >= 1e-13 (below it a line search cannot tell a decrease from rounding)",
            );
        }
        if !fin_nonneg(self.mu_init) {
            return err("mu_init", self.mu_init, "must be finite and >= 0");
        }
        if !(self.mu_min.is_finite() && self.mu_min > 0.0) {
            return err("mu_min", self.mu_min, "must be finite and > 0");
        }
        if !(self.mu_max.is_finite() && self.mu_max > self.mu_min) {
            return err("mu_max", self.mu_max, "must be finite and > mu_min");
        }
        if !(self.mu_factor.is_finite() && self.mu_factor > 1.0) {
            return err("mu_factor", self.mu_factor, "must be finite and > 1");
        }
        if !(self.step_factor > 0.0 && self.step_factor < 1.0) {
            return err("step_factor", self.step_factor, "must be in (0, 1)");
        }
        if !(self.min_step > 0.0 && self.min_step <= 1.0) {
            return err("min_step", self.min_step, "must be in (0, 1]");
        }
        let trials = 1.0 + (self.min_step.ln() / self.step_factor.ln()).floor();
        if trials > MAX_LINE_SEARCH_TRIALS as f64 {
            return err(
                "min_step",
                self.min_step,
                "with this step_factor gives more than 100 line-search step lengths (1 + ln(min_step)/ln(step_factor) must be at most 100)",
            );
        }
        if !(self.armijo >= 0.0 && self.armijo < 1.0) {
            return err("armijo", self.armijo, "must be in [0, 1)");
        }
        if !(self.mu_increase_below_step >= 0.0 && self.mu_increase_below_step <= 1.0) {
            return err(
                "mu_increase_below_step",
                self.mu_increase_below_step,
                "must be in [0, 1]",
            );
        }
        if !(self.mu_decrease_from_step > 0.0
            && self.mu_decrease_from_step <= 1.0
            && self.mu_decrease_from_step >= self.mu_increase_below_step)
        {
            return err(
                "mu_decrease_from_step",
                self.mu_decrease_from_step,
                "must be in (0, 1] and >= mu_increase_below_step",
            );
        }
        if !(self.noise_weight_tol.is_finite() && self.noise_weight_tol > 0.0) {
            return err(
                "noise_weight_tol",
                self.noise_weight_tol,
                "must be finite and > 0",
            );
        }
        if let Some(t) = self.time_limit_s {
            if !(t.is_finite() && t > 0.0) {
                return err("time_limit_s", t, "must be finite and > 0");
            }
        }
        Ok(())
    }
}
