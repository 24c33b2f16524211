//! First-order optimality of the nominal: the exact gradient of the objective
//! with respect to every control, by the adjoint (costate) recursion on the
//! stored linearisation, projected on the control bounds.
//!
//! With the costate p_K = ℓ_x(x_K) and p_k = ℓ_x,k + f_x,kᵀ p_{k+1}, the
//! gradient of J(u) = Σ ℓ_k + ℓ_K along the rollout is g_k = ℓ_u,k + f_u,kᵀ
//! p_{k+1} (single shooting). The stationarity residual is
//! max_k ‖u_k − clamp(u_k − g_k)‖∞: |g_k,i| for a free control, 0 for one at
//! its bound with the gradient pushing it out. It is the Q_u of the backward
//! pass at a converged nominal (where k = 0 and V_x is the costate), computed
//! without the backward pass's second-order terms, so it is exact at every
//! iterate. A cost that carries constraint terms (the augmented Lagrangian)
//! makes it the stationarity of the Lagrangian at their multipliers.

use super::*;

/// The stationarity residual of a nominal and the size of the terms that
/// cancel in it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stationarity {
    /// max_k ‖u_k − clamp(u_k − g_k)‖∞, in the cost's units per control unit.
    pub(crate) residual: f64,
    /// max_k max(‖ℓ_u,k‖∞, ‖f_u,kᵀ p_{k+1}‖∞): the two terms whose sum g_k is.
    pub(crate) scale: f64,
}

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// The gradient g (K·nu) of the objective with respect to the controls
    /// from the stored linearisation (module docs), and its scale.
    pub(crate) fn gradient_into(&mut self, problem: &Problem<D, C>, g: &mut [f64]) -> f64 {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let nz = nx + nu;
        let stored = self.stored_structure();
        let stride = self.fz_stride();
        let noisy = problem.noise().is_some() && self.noise.w.len() == kk * nu;
        let (p, p_next) = self.kkt_p.split_at_mut(nx);
        p_next.copy_from_slice(&self.lin.lx[kk * nx..(kk + 1) * nx]);
        let mut scale = 0.0f64;
        for k in (0..kk).rev() {
            let fz_k = &self.lin.fz[k * stride..(k + 1) * stride];
            let z = match stored {
                Some(st) => {
                    dense_from_structure(st, nx, nu, fz_k, &mut self.structured.z_dense);
                    &self.structured.z_dense[..nx * nz]
                }
                None => fz_k,
            };
            // g = ℓ_u + f_uᵀ p', p = ℓ_x + f_xᵀ p' (columns of Z dotted with p').
            for i in 0..nu {
                let col = &z[(nx + i) * nx..(nx + i + 1) * nx];
                let mut lu = self.lin.lu[k * nu + i];
                if noisy {
                    // The noise terms' expected cost Σ w u² is part of the objective.
                    lu += 2.0 * self.noise.w[k * nu + i] * self.sol.u[k * nu + i];
                }
                let fu_p = dot(col, p_next);
                g[k * nu + i] = lu + fu_p;
                scale = scale.max(lu.abs()).max(fu_p.abs());
            }
            for j in 0..nx {
                let col = &z[j * nx..(j + 1) * nx];
                p[j] = self.lin.lx[k * nx + j] + dot(col, p_next);
            }
            p_next.copy_from_slice(p);
        }
        scale
    }

    /// The projected stationarity residual of the nominal from the stored
    /// linearisation (module docs). The linearisation must belong to the
    /// nominal (call after linearising, before the nominal moves).
    pub(crate) fn stationarity(&mut self, problem: &Problem<D, C>) -> Stationarity {
        let mut g = std::mem::take(&mut self.kkt_g);
        g.resize(self.horizon * self.nu, 0.0);
        let scale = self.gradient_into(problem, &mut g);
        let nu = self.nu;
        let bounds = self.active_bounds(problem);
        let mut worst = 0.0f64;
        for (k, gk) in g.chunks_exact(nu).enumerate() {
            let uk = &self.sol.u[k * nu..(k + 1) * nu];
            for i in 0..nu {
                let r = match bounds {
                    Some(b) => (uk[i] - (uk[i] - gk[i]).clamp(b.lower[i], b.upper[i])).abs(),
                    None => gk[i].abs(),
                };
                worst = if r.is_nan() { f64::NAN } else { worst.max(r) };
            }
        }
        self.kkt_g = g;
        Stationarity {
            residual: worst,
            scale,
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
