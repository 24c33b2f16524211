//! Stage-wise inequality constraints `c_k(x_k, u_k) ≤ 0` (k < K) and
//! `c_K(x_K) ≤ 0`, and the augmented cost through which the
//! augmented-Lagrangian solver ([`crate::ConstrainedSolver`]) hands them to
//! the unconstrained iLQG.
//!
//! The augmented cost adds, for every constraint i at knot k, the
//! Powell–Hestenes–Rockafellar term for an inequality (Bertsekas 1982;
//! ALTRO, Howell, Jackson & Manchester, IROS 2019):
//!
//! `ψ(c, λ, μ) = max(0, λ + μ c)² / (2μ)`
//!
//! (shifted by the constant λ²/(2μ) so that it is never negative), with the
//! multiplier λ ≥ 0 and the penalty μ > 0 fixed during an inner solve. Its
//! gradient is `max(0, λ + μ c) ∇c` and its Gauss–Newton Hessian
//! `μ ∇c ∇cᵀ` where `λ + μ c > 0` (exact for constraints linear in (x, u),
//! as boxes are).

use faer::reborrow::ReborrowMut;
use faer::MatMut;

use crate::traits::{Cost, StageDerivatives};

/// Inequality constraints `c_k(x, u) ≤ 0` at every knot k = 0, …, K (at K the
/// terminal state alone, `u` empty). Methods take `&self` and a workspace
/// (like [`Cost`]) so that the linearisation may run on several threads.
pub trait Constraints: Sync {
    /// Scratch space for one thread.
    type Workspace: Send;
    /// A fresh workspace.
    fn workspace(&self) -> Self::Workspace;
    /// The most constraints at any knot (buffers are sized for it).
    fn max_len(&self) -> usize;
    /// The number of constraints at knot `k` (0 ≤ k ≤ K), at most
    /// [`Self::max_len`].
    fn len(&self, k: usize) -> usize;
    /// Writes `c_k(x, u)` into `c` (`len(k)` values; `u` is empty at k = K).
    fn evaluate(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64], c: &mut [f64]);
    /// Writes `c_k(x, u)` and its Jacobians `cx = ∂c/∂x` (len × nx) and
    /// `cu = ∂c/∂u` (len × nu; 0 columns at k = K).
    #[allow(clippy::too_many_arguments)]
    fn jacobians(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        c: &mut [f64],
        cx: MatMut<'_, f64>,
        cu: MatMut<'_, f64>,
    );
}

/// No constraints.
impl Constraints for () {
    type Workspace = ();
    fn workspace(&self) {}
    fn max_len(&self) -> usize {
        0
    }
    fn len(&self, _: usize) -> usize {
        0
    }
    fn evaluate(&self, _: &mut (), _: usize, _: &[f64], _: &[f64], _: &mut [f64]) {}
    fn jacobians(
        &self,
        _: &mut (),
        _: usize,
        _: &[f64],
        _: &[f64],
        _: &mut [f64],
        _: MatMut<'_, f64>,
        _: MatMut<'_, f64>,
    ) {
    }
}

/// A box on some state coordinates, `lower_i ≤ x_i ≤ upper_i`, at knots
/// `first_knot..=K` (default 1: x₀ is given, not chosen). An infinite bound
/// is no constraint. Each finite bound is one constraint row:
/// `x_i − upper_i ≤ 0` or `lower_i − x_i ≤ 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateBox {
    nx: usize,
    /// (state index, +1 for an upper bound / −1 for a lower one, bound).
    rows: Vec<(usize, f64, f64)>,
    first_knot: usize,
}

/// A box that cannot be: an index beyond the state, lower > upper or NaN.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConstraintError {
    /// A state index ≥ nx.
    #[error("state box: index {index} is not below the state dimension {nx}")]
    Index {
        /// The index.
        index: usize,
        /// The state dimension.
        nx: usize,
    },
    /// lower > upper, or a NaN bound.
    #[error("state box on x[{index}]: lower {lower} > upper {upper} (or NaN)")]
    Bounds {
        /// The state index.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// The constraints do not match the problem.
    #[error("constraints: {0}")]
    Mismatch(String),
}

impl StateBox {
    /// `lower[j] ≤ x[indices[j]] ≤ upper[j]` in a state of dimension `nx`.
    pub fn new(
        nx: usize,
        indices: &[usize],
        lower: &[f64],
        upper: &[f64],
    ) -> Result<Self, ConstraintError> {
        if lower.len() != indices.len() || upper.len() != indices.len() {
            return Err(ConstraintError::Mismatch(format!(
                "{} indices but {} lower and {} upper bounds",
                indices.len(),
                lower.len(),
                upper.len()
            )));
        }
        let mut rows = vec![];
        for (j, &index) in indices.iter().enumerate() {
            let (lo, hi) = (lower[j], upper[j]);
            if index >= nx {
                return Err(ConstraintError::Index { index, nx });
            }
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(ConstraintError::Bounds {
                    index,
                    lower: lo,
                    upper: hi,
                });
            }
            if hi.is_finite() {
                rows.push((index, 1.0, hi));
            }
            if lo.is_finite() {
                rows.push((index, -1.0, lo));
            }
        }
        Ok(Self {
            nx,
            rows,
            first_knot: 1,
        })
    }

    /// The same box from knot `k` on (0 includes the given x₀).
    pub fn from_knot(mut self, k: usize) -> Self {
        self.first_knot = k;
        self
    }

    /// The state dimension it was made for.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// The state index and side of constraint row `i`: (index, true for an
    /// upper bound).
    pub fn row(&self, i: usize) -> (usize, bool) {
        (self.rows[i].0, self.rows[i].1 > 0.0)
    }
}

impl Constraints for StateBox {
    type Workspace = ();
    fn workspace(&self) {}
    fn max_len(&self) -> usize {
        self.rows.len()
    }
    fn len(&self, k: usize) -> usize {
        if k >= self.first_knot {
            self.rows.len()
        } else {
            0
        }
    }
    fn evaluate(&self, _: &mut (), k: usize, x: &[f64], _: &[f64], c: &mut [f64]) {
        if k >= self.first_knot {
            for (ci, &(i, sign, bound)) in c.iter_mut().zip(&self.rows) {
                *ci = sign * (x[i] - bound);
            }
        }
    }
    fn jacobians(
        &self,
        ws: &mut (),
        k: usize,
        x: &[f64],
        u: &[f64],
        c: &mut [f64],
        mut cx: MatMut<'_, f64>,
        mut cu: MatMut<'_, f64>,
    ) {
        self.evaluate(ws, k, x, u, c);
        cx.fill(0.0);
        cu.fill(0.0);
        if k >= self.first_knot {
            for (r, &(i, sign, _)) in self.rows.iter().enumerate() {
                cx[(r, i)] = sign;
            }
        }
    }
}

/// The objective with the augmented-Lagrangian terms of `constraints` added
/// (module docs): what the inner iLQG minimises. Multipliers and penalties
/// are stored per knot and constraint, `(K+1) × max_len`, knot-major.
#[derive(Clone, Debug)]
pub struct AugmentedCost<C, G> {
    /// The objective.
    pub cost: C,
    /// The constraints.
    pub constraints: G,
    pub(crate) horizon: usize,
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) multipliers: Vec<f64>,
    pub(crate) penalties: Vec<f64>,
    /// The stored knot of the problem's knot 0 (a shrinking-horizon re-plan).
    pub(crate) knot_offset: usize,
}

/// Scratch space of an [`AugmentedCost`].
#[derive(Debug)]
pub struct AugmentedWorkspace<CW, GW> {
    pub(crate) cost: CW,
    pub(crate) constraints: GW,
    c: Vec<f64>,
    cx: Vec<f64>,
    cu: Vec<f64>,
}

impl<C, G: Constraints> AugmentedCost<C, G> {
    pub(crate) fn new(cost: C, constraints: G, horizon: usize, nx: usize, nu: usize) -> Self {
        let m = constraints.max_len();
        Self {
            cost,
            constraints,
            horizon,
            nx,
            nu,
            multipliers: vec![0.0; (horizon + 1) * m],
            penalties: vec![1.0; (horizon + 1) * m],
            knot_offset: 0,
        }
    }

    /// Where knot k's multipliers and penalties start.
    pub(crate) fn slot(&self, k: usize) -> usize {
        (k + self.knot_offset) * self.constraints.max_len()
    }

    /// λ at knot k (`len(k)` values).
    pub fn multipliers(&self, k: usize) -> &[f64] {
        let j = self.slot(k);
        &self.multipliers[j..j + self.constraints.len(k)]
    }

    /// μ at knot k (`len(k)` values).
    pub fn penalties(&self, k: usize) -> &[f64] {
        let j = self.slot(k);
        &self.penalties[j..j + self.constraints.len(k)]
    }

    /// Σ_i ψ(c_i, λ_i, μ_i) at knot k.
    fn penalty_value(&self, k: usize, c: &[f64]) -> f64 {
        let j = self.slot(k);
        let (lam, mu) = (&self.multipliers[j..], &self.penalties[j..]);
        c.iter()
            .enumerate()
            .map(|(i, &ci)| {
                let w = (lam[i] + mu[i] * ci).max(0.0);
                w * w / (2.0 * mu[i])
            })
            .sum()
    }

    /// Adds the terms' gradient and Gauss–Newton Hessian at knot k to the
    /// given derivatives (`c`, `cx` (m × nx), `cu` (m × nu) evaluated).
    #[allow(clippy::too_many_arguments)]
    fn add_penalty_derivatives(
        &self,
        k: usize,
        c: &[f64],
        cx: &[f64],
        cu: &[f64],
        lx: &mut [f64],
        lu: &mut [f64],
        mut lxx: MatMut<'_, f64>,
        mut luu: MatMut<'_, f64>,
        mut lux: MatMut<'_, f64>,
    ) -> f64 {
        let (nx, nu, j) = (self.nx, self.nu, self.slot(k));
        let m = c.len();
        let (lam, mu) = (&self.multipliers[j..], &self.penalties[j..]);
        let nu_k = lu.len().min(nu);
        let mut value = 0.0;
        for i in 0..m {
            let w = lam[i] + mu[i] * c[i];
            if w <= 0.0 {
                continue;
            }
            value += w * w / (2.0 * mu[i]);
            let cxi = |j: usize| cx[i + j * m];
            let cui = |j: usize| cu[i + j * m];
            for a in 0..nx {
                let ca = cxi(a);
                if ca == 0.0 {
                    continue;
                }
                lx[a] += w * ca;
                for b in 0..nx {
                    lxx[(a, b)] += mu[i] * ca * cxi(b);
                }
                for b in 0..nu_k {
                    lux[(b, a)] += mu[i] * cui(b) * ca;
                }
            }
            for a in 0..nu_k {
                let ca = cui(a);
                if ca == 0.0 {
                    continue;
                }
                lu[a] += w * ca;
                for b in 0..nu_k {
                    luu[(a, b)] += mu[i] * ca * cui(b);
                }
            }
        }
        value
    }
}

impl<C: Cost, G: Constraints> Cost for AugmentedCost<C, G> {
    type Workspace = AugmentedWorkspace<C::Workspace, G::Workspace>;

    fn workspace(&self) -> Self::Workspace {
        let m = self.constraints.max_len();
        AugmentedWorkspace {
            cost: self.cost.workspace(),
            constraints: self.constraints.workspace(),
            c: vec![0.0; m],
            cx: vec![0.0; m * self.nx],
            cu: vec![0.0; m * self.nu],
        }
    }

    fn running(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64]) -> f64 {
        let l = self.cost.running(&mut ws.cost, k, x, u);
        let m = self.constraints.len(k);
        if m == 0 {
            return l;
        }
        self.constraints
            .evaluate(&mut ws.constraints, k, x, u, &mut ws.c[..m]);
        l + self.penalty_value(k, &ws.c[..m])
    }

    fn running_derivatives(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        d: StageDerivatives<'_>,
    ) -> f64 {
        let StageDerivatives {
            lx,
            lu,
            mut lxx,
            mut luu,
            mut lux,
        } = d;
        let l = self.cost.running_derivatives(
            &mut ws.cost,
            k,
            x,
            u,
            StageDerivatives {
                lx: &mut *lx,
                lu: &mut *lu,
                lxx: lxx.rb_mut(),
                luu: luu.rb_mut(),
                lux: lux.rb_mut(),
            },
        );
        let m = self.constraints.len(k);
        if m == 0 {
            return l;
        }
        let (nx, nu) = (self.nx, self.nu);
        let (c, cx, cu) = (&mut ws.c[..m], &mut ws.cx[..m * nx], &mut ws.cu[..m * nu]);
        self.constraints.jacobians(
            &mut ws.constraints,
            k,
            x,
            u,
            c,
            MatMut::from_column_major_slice_mut(cx, m, nx),
            MatMut::from_column_major_slice_mut(cu, m, nu),
        );
        l + self.add_penalty_derivatives(k, c, cx, cu, lx, lu, lxx, luu, lux)
    }

    fn terminal(&self, ws: &mut Self::Workspace, x: &[f64]) -> f64 {
        let l = self.cost.terminal(&mut ws.cost, x);
        let k = self.horizon;
        let m = self.constraints.len(k);
        if m == 0 {
            return l;
        }
        self.constraints
            .evaluate(&mut ws.constraints, k, x, &[], &mut ws.c[..m]);
        l + self.penalty_value(k, &ws.c[..m])
    }

    fn terminal_derivatives(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        let l = self
            .cost
            .terminal_derivatives(&mut ws.cost, x, &mut *lx, lxx.rb_mut());
        let k = self.horizon;
        let m = self.constraints.len(k);
        if m == 0 {
            return l;
        }
        let nx = self.nx;
        let (c, cx) = (&mut ws.c[..m], &mut ws.cx[..m * nx]);
        self.constraints.jacobians(
            &mut ws.constraints,
            k,
            x,
            &[],
            c,
            MatMut::from_column_major_slice_mut(cx, m, nx),
            MatMut::from_column_major_slice_mut(&mut [], m, 0),
        );
        let mut none: [f64; 0] = [];
        l + self.add_penalty_derivatives(
            k,
            c,
            cx,
            &[],
            lx,
            &mut none,
            lxx,
            MatMut::from_column_major_slice_mut(&mut [], 0, 0),
            MatMut::from_column_major_slice_mut(&mut [], 0, nx),
        )
    }

    fn is_nonnegative(&self) -> bool {
        // ψ ≥ 0 (the shifted form).
        self.cost.is_nonnegative()
    }
}
