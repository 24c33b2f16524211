//! The stochastic terms of iLQG (Todorov & Li 2005) that the paper drops:
//! control-dependent noise σ_j u_j makes the expected cost grow by
//! ½ σ_j² d_kj u_kj², with d_kj = (f_uᵀ V'_xx f_u)_jj of the backward pass.
//! Its weights are kept here, with the copy that tells when they have
//! settled ([`crate::NoiseWeights::Settled`]).

/// The noise weights w_kj = ½ σ_j² d_kj (K·nu) of the last backward pass,
/// the weights before their latest update, and whether the backward pass
/// keeps them (frozen) instead of recomputing them.
#[derive(Debug, Default)]
pub(super) struct NoiseTerms {
    pub(super) w: Vec<f64>,
    w_prev: Vec<f64>,
    pub(super) frozen: bool,
}

impl NoiseTerms {
    /// Weights for `len` = K·nu controls, all zero.
    pub(super) fn new(len: usize) -> Self {
        Self {
            w: vec![0.0; len],
            w_prev: vec![0.0; len],
            frozen: false,
        }
    }

    /// Resizes to `len` weights (no allocation up to the largest so far).
    pub(super) fn resize(&mut self, len: usize) {
        self.w.resize(len, 0.0);
        self.w_prev.resize(len, 0.0);
    }

    /// Sets the weights of knot `k` from Q before its cost terms (`q`, nz ×
    /// nz column-major, its uu block (f_uᵀ V'_xx f_u)), unless frozen.
    #[inline]
    pub(super) fn record(&mut self, k: usize, nx: usize, q: &[f64], sigma: &[f64]) {
        if self.frozen {
            return;
        }
        let nu = sigma.len();
        let nz = nx + nu;
        for (j, s) in sigma.iter().enumerate() {
            let d = q[(nx + j) * nz + nx + j].max(0.0);
            self.w[k * nu + j] = 0.5 * s * s * d;
        }
    }

    /// Adds knot `k`'s noise terms to Q (`q`, nz × nz) and Q_z (`qz`): 2 w on
    /// the uu diagonal, 2 w u to Q_u (the gradient of Σ w u² at the nominal
    /// `u`).
    #[inline]
    pub(super) fn add_to_q(&self, k: usize, nx: usize, u: &[f64], q: &mut [f64], qz: &mut [f64]) {
        let nu = u.len();
        let nz = nx + nu;
        for j in 0..nu {
            let w2 = 2.0 * self.w[k * nu + j];
            q[(nx + j) * nz + nx + j] += w2;
            qz[nx + j] += w2 * u[j];
        }
    }

    /// Σ_k Σ_j w_kj u_kj²: the noise's part of the expected cost of the
    /// controls `u` (0 without noise, or with the weights cleared).
    pub(super) fn cost(&self, u: &[f64]) -> f64 {
        self.w.iter().zip(u).map(|(w, v)| w * v * v).sum()
    }

    /// Keeps the current weights aside and lets the next backward pass
    /// recompute them.
    pub(super) fn begin_check(&mut self) {
        self.w_prev.copy_from_slice(&self.w);
        self.frozen = false;
    }

    /// Whether the recomputed weights moved by at most `tol` of the largest.
    pub(super) fn settled(&self, tol: f64) -> bool {
        let largest = self
            .w
            .iter()
            .chain(&self.w_prev)
            .fold(0.0f64, |m, w| m.max(w.abs()));
        let moved = self
            .w
            .iter()
            .zip(&self.w_prev)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        moved <= tol * largest
    }
}
