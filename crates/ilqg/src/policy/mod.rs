//! The time-varying affine feedback policy, a type of its own apart from the
//! optimiser (as in MuJoCo MPC's `policy.h`): `u_k = clamp(ū_k + L_k (x − x̄_k))`,
//! in one flat, knot-major layout from the solver to the plant, the MPC and
//! the policy file.

mod json;
mod resample;

use crate::linalg::view;
use crate::problem::ControlBounds;
use crate::solver::Solution;

pub use json::{NestedGains, NestedRows};

/// `u_k = clamp(ū_k + L_k (x − x̄_k), u_min, u_max)`, paper eq. 7–8.
///
/// Flat and knot-major, the solver's own layout ([`Solution`]): x̄ is
/// (K+1)·nx values, ū K·nu, the gains K blocks of nu × nx, each column-major
/// (entry (i, j) of knot k at k·nu·nx + j·nu + i). Read one knot with
/// [`Self::x`], [`Self::u`] and [`Self::gain`] (a faer view). The buffers keep
/// their capacity when the horizon shrinks, so a re-planner can take a shorter
/// plan in place ([`Self::copy_from_solution`]) without allocating.
///
/// As JSON (serde) it is rows, as the policy file has always been:
/// `x_nominal` K+1 rows of nx, `u_nominal` K rows of nu, `feedback_gains` K
/// matrices of nu rows × nx columns, unbounded control limits as `null`;
/// reading checks every shape and number ([`Self::validate`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AffinePolicy {
    nx: usize,
    nu: usize,
    horizon: usize,
    x: Vec<f64>,
    u: Vec<f64>,
    gains: Vec<f64>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
}

/// A policy whose shapes do not fit together or that holds non-finite numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// No knots, states or controls.
    #[error("empty policy (K = {horizon}, nx = {nx}, nu = {nu})")]
    Empty {
        /// K.
        horizon: usize,
        /// State dimension.
        nx: usize,
        /// Control dimension.
        nu: usize,
    },
    /// A field with the wrong number of knots.
    #[error("{field} has {got} rows, expected {expected}")]
    Knots {
        /// `x_nominal` or `feedback_gains`.
        field: &'static str,
        /// Rows expected (K + 1 or K).
        expected: usize,
        /// Rows found.
        got: usize,
    },
    /// A knot whose row has the wrong length or a non-finite value.
    #[error("{field}[{knot}] must be {shape} finite values")]
    Row {
        /// `x_nominal`, `u_nominal` or `feedback_gains`.
        field: &'static str,
        /// The knot.
        knot: usize,
        /// The expected shape, in words ("14", "7 rows of 14").
        shape: String,
    },
    /// Control limits of the wrong length.
    #[error("u_min and u_max must have {nu} entries")]
    BoundsLength {
        /// nu.
        nu: usize,
    },
    /// A lower control limit above its upper one, or NaN.
    #[error("u_min[{index}] = {lower} > u_max[{index}] = {upper}")]
    Bounds {
        /// The control.
        index: usize,
        /// u_min.
        lower: f64,
        /// u_max.
        upper: f64,
    },
}

impl AffinePolicy {
    /// A policy of `horizon` knots, all zero, without control limits (fill it
    /// with the `*_mut` accessors).
    pub fn zeros(nx: usize, nu: usize, horizon: usize) -> Self {
        Self {
            nx,
            nu,
            horizon,
            x: vec![0.0; (horizon + 1) * nx],
            u: vec![0.0; horizon * nu],
            gains: vec![0.0; horizon * nu * nx],
            u_min: vec![f64::NEG_INFINITY; nu],
            u_max: vec![f64::INFINITY; nu],
        }
    }

    /// A policy from flat knot-major buffers (the layout of the type docs:
    /// x̄ (K+1)·nx, ū K·nu, gains K·nu·nx column-major per knot) and its
    /// control limits (±∞ = none), checked by [`Self::validate`].
    pub fn from_flat(
        nx: usize,
        nu: usize,
        x_nominal: Vec<f64>,
        u_nominal: Vec<f64>,
        feedback_gains: Vec<f64>,
        u_min: Vec<f64>,
        u_max: Vec<f64>,
    ) -> Result<Self, PolicyError> {
        let horizon = u_nominal.len().checked_div(nu).unwrap_or(0);
        let p = Self {
            nx,
            nu,
            horizon,
            x: x_nominal,
            u: u_nominal,
            gains: feedback_gains,
            u_min,
            u_max,
        };
        p.validate()?;
        Ok(p)
    }

    /// The policy of a solution, with the problem's control bounds (if any).
    pub fn from_solution(sol: &Solution, bounds: Option<&ControlBounds>) -> Self {
        let (u_min, u_max) = match bounds {
            Some(b) => (b.lower.clone(), b.upper.clone()),
            None => (
                vec![f64::NEG_INFINITY; sol.nu()],
                vec![f64::INFINITY; sol.nu()],
            ),
        };
        Self {
            nx: sol.nx(),
            nu: sol.nu(),
            horizon: sol.horizon(),
            x: sol.x_nominal().to_vec(),
            u: sol.u_nominal().to_vec(),
            gains: sol.feedback_gains_flat().to_vec(),
            u_min,
            u_max,
        }
    }

    /// Takes the nominal and gains of `sol` in place (its horizon may differ;
    /// no allocation up to the largest horizon this policy has held). The
    /// control limits stay.
    pub fn copy_from_solution(&mut self, sol: &Solution) {
        debug_assert!(sol.nx() == self.nx && sol.nu() == self.nu);
        self.horizon = sol.horizon();
        copy(&mut self.x, sol.x_nominal());
        copy(&mut self.u, sol.u_nominal());
        copy(&mut self.gains, sol.feedback_gains_flat());
    }

    /// Becomes a copy of `other` in place (no allocation up to the largest
    /// horizon this policy has held).
    pub fn copy_from(&mut self, other: &AffinePolicy) {
        self.nx = other.nx;
        self.nu = other.nu;
        self.horizon = other.horizon;
        copy(&mut self.x, &other.x);
        copy(&mut self.u, &other.u);
        copy(&mut self.gains, &other.gains);
        copy(&mut self.u_min, &other.u_min);
        copy(&mut self.u_max, &other.u_max);
    }

    /// Sets the number of knots to `horizon` in place: knots beyond the old
    /// end are zero, knots beyond the new end are dropped (their capacity
    /// kept).
    pub fn set_horizon(&mut self, horizon: usize) {
        let (nx, nu) = (self.nx, self.nu);
        self.horizon = horizon;
        self.x.resize((horizon + 1) * nx, 0.0);
        self.u.resize(horizon * nu, 0.0);
        self.gains.resize(horizon * nu * nx, 0.0);
    }

    /// Number of control steps K.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// State dimension.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Control dimension.
    pub fn nu(&self) -> usize {
        self.nu
    }

    /// x̄_k, k = 0..=K.
    #[inline]
    pub fn x(&self, k: usize) -> &[f64] {
        &self.x[k * self.nx..(k + 1) * self.nx]
    }
    /// ū_k, k = 0..K.
    #[inline]
    pub fn u(&self, k: usize) -> &[f64] {
        &self.u[k * self.nu..(k + 1) * self.nu]
    }
    /// The feedback gain L_k (nu × nx), k = 0..K.
    #[inline]
    pub fn gain(&self, k: usize) -> faer::MatRef<'_, f64> {
        view(self.gain_flat(k), self.nu, self.nx)
    }
    /// L_k's nu·nx entries, column-major.
    #[inline]
    pub fn gain_flat(&self, k: usize) -> &[f64] {
        let s = self.nu * self.nx;
        &self.gains[k * s..(k + 1) * s]
    }
    /// x̄_k, writable.
    pub fn x_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.x[k * self.nx..(k + 1) * self.nx]
    }
    /// ū_k, writable.
    pub fn u_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.u[k * self.nu..(k + 1) * self.nu]
    }
    /// L_k's entries, column-major, writable.
    pub fn gain_flat_mut(&mut self, k: usize) -> &mut [f64] {
        let s = self.nu * self.nx;
        &mut self.gains[k * s..(k + 1) * s]
    }
    /// Every x̄_k, knot-major ((K+1)·nx).
    pub fn x_nominal(&self) -> &[f64] {
        &self.x
    }
    /// Every ū_k, knot-major (K·nu): a warm start's controls.
    pub fn u_nominal(&self) -> &[f64] {
        &self.u
    }
    /// Every L_k, knot-major, each column-major (K·nu·nx).
    pub fn feedback_gains(&self) -> &[f64] {
        &self.gains
    }
    /// Lower control limits (−∞ = none).
    pub fn u_min(&self) -> &[f64] {
        &self.u_min
    }
    /// Upper control limits (+∞ = none).
    pub fn u_max(&self) -> &[f64] {
        &self.u_max
    }
    /// Sets the control limits (±∞ = none; nu each).
    pub fn set_bounds(&mut self, u_min: &[f64], u_max: &[f64]) -> Result<(), PolicyError> {
        check_bounds(self.nu, u_min, u_max)?;
        copy(&mut self.u_min, u_min);
        copy(&mut self.u_max, u_max);
        Ok(())
    }

    /// Checks that every shape fits and every number is finite (limits may be ±∞).
    pub fn validate(&self) -> Result<(), PolicyError> {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        if kk == 0 || nx == 0 || nu == 0 {
            return Err(PolicyError::Empty {
                horizon: kk,
                nx,
                nu,
            });
        }
        let knots = |field, expected, got| {
            (got != expected).then_some(PolicyError::Knots {
                field,
                expected,
                got,
            })
        };
        let row = |field, knot, shape: String| PolicyError::Row { field, knot, shape };
        // A buffer of whole rows but the wrong number of them, or a last row
        // cut short.
        let shape = |field, len: usize, width: usize, expected: usize, words: String| {
            if len == expected * width {
                None
            } else if len.is_multiple_of(width) {
                knots(field, expected, len / width)
            } else {
                Some(row(field, len / width, words))
            }
        };
        if let Some(e) = shape("x_nominal", self.x.len(), nx, kk + 1, nx.to_string())
            .or_else(|| shape("u_nominal", self.u.len(), nu, kk, nu.to_string()))
            .or_else(|| {
                let words = format!("{nu} rows of {nx}");
                shape("feedback_gains", self.gains.len(), nu * nx, kk, words)
            })
        {
            return Err(e);
        }
        let bad = |v: &[f64], w: usize| v.iter().position(|v| !v.is_finite()).map(|i| i / w);
        if let Some(k) = bad(&self.x, nx) {
            return Err(row("x_nominal", k, nx.to_string()));
        }
        if let Some(k) = bad(&self.u, nu) {
            return Err(row("u_nominal", k, nu.to_string()));
        }
        if let Some(k) = bad(&self.gains, nu * nx) {
            return Err(row("feedback_gains", k, format!("{nu} rows of {nx}")));
        }
        check_bounds(nu, &self.u_min, &self.u_max)
    }

    /// Writes `u = clamp(ū_k + L_k (x − x̄_k))` for `k < K` (allocation-free).
    #[inline]
    pub fn control(&self, k: usize, x: &[f64], u: &mut [f64]) {
        self.control_unclamped(k, x, u);
        self.clamp_to_limits(u);
    }

    /// `u = clamp(u, u_min, u_max)`.
    #[inline]
    fn clamp_to_limits(&self, u: &mut [f64]) {
        for ((ui, lo), hi) in u.iter_mut().zip(&self.u_min).zip(&self.u_max) {
            *ui = ui.clamp(*lo, *hi);
        }
    }

    /// Writes `u = ū_k + L_k (x − x̄_k)` for `k < K`, without the limits (a
    /// warm start's law, which the solver clamps itself).
    #[inline]
    pub fn control_unclamped(&self, k: usize, x: &[f64], u: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        u.copy_from_slice(self.u(k));
        let xbar = self.x(k);
        let gains = self.gain_flat(k);
        for j in 0..nx {
            let dx = x[j] - xbar[j];
            let col = &gains[j * nu..(j + 1) * nu];
            for i in 0..nu {
                u[i] += col[i] * dx;
            }
        }
    }

    /// The law at time `t` (s) of a policy of knot period `dt`: ū and L of
    /// the knot whose interval holds t, x̄ interpolated linearly between its
    /// knots (what [`Self::resample`] gives at any finer period), clamped;
    /// the last knot's law beyond the end.
    pub fn control_at(&self, t: f64, dt: f64, x: &[f64], u: &mut [f64]) {
        let s = (t / dt).max(0.0);
        let k = ((s + 1e-9).floor() as usize).min(self.horizon - 1);
        let w = (s - k as f64).clamp(0.0, 1.0);
        let (nx, nu) = (self.nx, self.nu);
        u.copy_from_slice(self.u(k));
        let (xa, xb) = (self.x(k), self.x(k + 1));
        let gains = self.gain_flat(k);
        for j in 0..nx {
            let dx = x[j] - ((1.0 - w) * xa[j] + w * xb[j]);
            for i in 0..nu {
                u[i] += gains[j * nu + i] * dx;
            }
        }
        self.clamp_to_limits(u);
    }

    /// The feedforward part only, `clamp(ū_k)` (open loop).
    pub fn open_loop_control(&self, k: usize, u: &mut [f64]) {
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = self.u[k * self.nu + i].clamp(self.u_min[i], self.u_max[i]);
        }
    }
}

/// `dst = src`, reusing `dst`'s capacity.
fn copy(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

fn check_bounds(nu: usize, u_min: &[f64], u_max: &[f64]) -> Result<(), PolicyError> {
    if u_min.len() != nu || u_max.len() != nu {
        return Err(PolicyError::BoundsLength { nu });
    }
    for (index, (&lower, &upper)) in u_min.iter().zip(u_max).enumerate() {
        if lower.is_nan() || upper.is_nan() || lower > upper {
            return Err(PolicyError::Bounds {
                index,
                lower,
                upper,
            });
        }
    }
    Ok(())
}
