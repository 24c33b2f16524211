//! The Riccati backward pass (Todorov & Li 2005; Tassa, Mansard & Todorov 2014
//! for the box QP of the control limits), knot by knot in phases, with the
//! noise terms of iLQG (`noise.rs`).

use super::*;

/// Scratch of one backward-pass knot: W = V'Z, Q and its regularised blocks,
/// the right-hand sides of the gains, and the box QP of the control limits.
pub(super) struct BackwardScratch {
    /// W = V'_xx Z (nx × nz).
    pub(super) w: Vec<f64>,
    /// Q = Zᵀ W + l_zz (nz × nz).
    pub(super) q: Vec<f64>,
    /// Q_z = (Q_x, Q_u) (nz).
    pub(super) qz: Vec<f64>,
    /// Q_uu + μ-regularisation (nu × nu).
    pub(super) quu_reg: Vec<f64>,
    /// Q_ux, regularised (nu × nx).
    pub(super) qux_reg: Vec<f64>,
    /// f_uᵀ V'_xx Z for the state regularisation (nu × nz).
    pub(super) zu: Vec<f64>,
    /// Right-hand sides [Q_u Q_ux] of the gains (nu × (1 + nx)).
    pub(super) rhs: Vec<f64>,
    /// Q_uu L (nu × nx), for the value update.
    pub(super) t: Vec<f64>,
    /// Per-control scratch (nu).
    pub(super) tmp_u: Vec<f64>,
    /// Free rows of Q_ux, row-major (nu·nx), for the box-QP feedback gains.
    pub(super) gains_rhs: Vec<f64>,
    /// Control bounds relative to ū_k (nu).
    pub(super) lo: Vec<f64>,
    /// Control bounds relative to ū_k (nu).
    pub(super) hi: Vec<f64>,
    /// Q_u for the box QP (nu).
    pub(super) col: Vec<f64>,
    /// The box QP of the control limits.
    pub(super) boxqp: BoxQp,
    /// Cholesky factor of Q_uu.
    pub(super) chol: CholeskyScratch,
}

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// The Riccati-like backward pass with regularisation μ on Q_uu, knot by
    /// knot from K − 1 down: Q from V' ([`Self::knot_products`]), the noise
    /// terms, the cost terms ([`Self::add_cost_terms`]), the regularised
    /// blocks ([`Self::regularise`]), the gains ([`Self::knot_gains`]) and
    /// V ([`Self::value_update`]).
    pub(super) fn backward(&mut self, problem: &Problem<D, C>, mu: f64) -> Backward {
        let bounds = self.active_bounds(problem);
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        self.sol.vx[kk * nx..].copy_from_slice(&self.lin.lx[kk * nx..]);
        self.sol.vxx[kk * nx * nx..].copy_from_slice(&self.lin.lxx[kk * nx * nx..]);
        self.dv = [0.0; 2];
        let stored = self.stored_structure();
        let full_ddp = self.settings.second_order_dynamics && self.structure.is_some();
        let state_reg = self.settings.regularization == Regularization::State && mu > 0.0;
        let structured = stored.filter(|_| self.settings.structured_products);
        for k in (0..kk).rev() {
            if let (true, Some(st)) = (full_ddp, self.structure) {
                self.dynamics_curvature(problem, st, k);
            }
            self.knot_products(k, stored, structured, state_reg);
            // The control noise (Todorov & Li 2005): d_j = (f_uᵀ V'_xx f_u)_jj,
            // the uu diagonal of Q before the cost terms, weighs σ_j² u_j².
            if let Some(noise) = problem.noise() {
                self.noise
                    .record(k, nx, &self.bw.q, &noise.control_dependent);
            }
            self.add_cost_terms(k, full_ddp);
            if problem.noise().is_some() {
                let u = &self.sol.u[k * nu..(k + 1) * nu];
                self.noise
                    .add_to_q(k, nx, u, &mut self.bw.q, &mut self.bw.qz);
            }
            self.regularise(mu, state_reg);
            if !self.knot_gains(k, bounds) {
                return Backward::NotPositiveDefinite;
            }
            self.value_update(k);
        }
        Backward::Done
    }

    /// W = V'_xx Z, Q = Zᵀ W and q = Zᵀ V'_x at knot `k` (dense, or from the
    /// second-order structure), and with state regularisation f_uᵀ Z.
    fn knot_products(
        &mut self,
        k: usize,
        stored: Option<SecondOrderStructure>,
        structured: Option<SecondOrderStructure>,
        state_reg: bool,
    ) {
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let stride = self.fz_stride();
        let vx_next = &self.sol.vx[(k + 1) * nx..(k + 2) * nx];
        let vxx_next = &self.sol.vxx[(k + 1) * nx * nx..(k + 2) * nx * nx];
        let fz_k = &self.lin.fz[k * stride..(k + 1) * stride];
        let fz_k = match (stored, structured) {
            (Some(st), None) => {
                // Full DDP without structured products: rebuild Z from G.
                dense_from_structure(st, nx, nu, fz_k, &mut self.structured.z_dense);
                &self.structured.z_dense[..]
            }
            _ => fz_k,
        };
        match structured {
            None => {
                let z = view(fz_k, nx, nz);
                // W = V'xx Z, Q = Zᵀ W, q = Zᵀ V'x (cost terms added below).
                gemm(
                    view_mut(&mut self.bw.w, nx, nz),
                    false,
                    view(vxx_next, nx, nx),
                    z,
                );
                gemm(
                    view_mut(&mut self.bw.q, nz, nz),
                    false,
                    z.transpose(),
                    view(&self.bw.w, nx, nz),
                );
                gemm(
                    view_mut(&mut self.bw.qz, nz, 1),
                    false,
                    z.transpose(),
                    view(vx_next, nx, 1),
                );
                if state_reg {
                    // f_uᵀ [f_x f_u] for Q̃ = Q + μ f_uᵀ [f_x f_u].
                    gemm(
                        view_mut(&mut self.bw.zu, nu, nz),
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
                    q: &mut self.bw.q,
                    qz: &mut self.bw.qz,
                    zu: state_reg.then_some(&mut self.bw.zu[..]),
                    w: &mut self.bw.w,
                    p: &mut self.structured.s_p,
                    r: &mut self.structured.s_x,
                    ev: &mut self.structured.s_ev,
                },
            ),
        }
    }

    /// Q += the cost's second derivatives at knot `k` (and with full DDP the
    /// dynamics' curvature), q += its gradient.
    fn add_cost_terms(&mut self, k: usize, full_ddp: bool) {
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        if full_ddp {
            for (a, b) in self.bw.q.iter_mut().zip(&self.curv.h_q) {
                *a += b;
            }
        }
        let q = &mut self.bw.q;
        let lxx = &self.lin.lxx[k * nx * nx..(k + 1) * nx * nx];
        let luu = &self.lin.luu[k * nu * nu..(k + 1) * nu * nu];
        let lux = &self.lin.lux[k * nu * nx..(k + 1) * nu * nx];
        // Element-wise loops over column slices (no index checks in the
        // inner loops; the same operations in the same order).
        for j in 0..nx {
            let qj = &mut q[j * nz..(j + 1) * nz];
            add_to(&mut qj[..nx], &lxx[j * nx..(j + 1) * nx]);
            add_to(&mut qj[nx..], &lux[j * nu..(j + 1) * nu]);
        }
        for j in 0..nu {
            let qj = &mut q[(nx + j) * nz + nx..(nx + j + 1) * nz];
            add_to(qj, &luu[j * nu..(j + 1) * nu]);
        }
        add_to(&mut self.bw.qz[..nx], &self.lin.lx[k * nx..(k + 1) * nx]);
        add_to(&mut self.bw.qz[nx..], &self.lin.lu[k * nu..(k + 1) * nu]);
    }

    /// Q̃_uu = Q_uu + μ I, or Q_uu + μ f_uᵀ f_u with Q̃_ux = Q_ux + μ f_uᵀ f_x.
    fn regularise(&mut self, mu: f64, state_reg: bool) {
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let q = &self.bw.q;
        for j in 0..nz {
            let qj = &q[j * nz + nx..(j + 1) * nz];
            let dst = if j < nx {
                &mut self.bw.qux_reg[j * nu..(j + 1) * nu]
            } else {
                &mut self.bw.quu_reg[(j - nx) * nu..(j - nx + 1) * nu]
            };
            if state_reg {
                let zj = &self.bw.zu[j * nu..(j + 1) * nu];
                for ((d, a), z) in dst.iter_mut().zip(qj).zip(zj) {
                    *d = a + mu * z;
                }
            } else {
                for (i, (d, a)) in dst.iter_mut().zip(qj).enumerate() {
                    *d = a + if j >= nx && i == j - nx { mu } else { 0.0 };
                }
            }
        }
    }

    /// The feedforward k_k and the feedback gains L_k of knot `k`: by
    /// Cholesky of Q̃_uu, or under control `bounds` by the box QP (clamped
    /// rows of L zero). False if Q̃_uu is not positive definite.
    fn knot_gains(&mut self, k: usize, bounds: Option<&crate::ControlBounds>) -> bool {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let kf = &mut self.sol.k_ff[k * nu..(k + 1) * nu];
        let gains = &mut self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
        match bounds {
            None => {
                if self
                    .bw
                    .chol
                    .factor(view_mut(&mut self.bw.quu_reg, nu, nu))
                    .is_err()
                {
                    return false;
                }
                // rhs = [Q_u | Q_ux] → −Q_uu⁻¹ rhs = [k | L].
                for i in 0..nu {
                    self.bw.rhs[i] = self.bw.qz[nx + i];
                }
                self.bw.rhs[nu..].copy_from_slice(&self.bw.qux_reg);
                self.bw.chol.solve(
                    view(&self.bw.quu_reg, nu, nu),
                    view_mut(&mut self.bw.rhs, nu, 1 + nx),
                );
                for i in 0..nu {
                    kf[i] = -self.bw.rhs[i];
                }
                for (g, r) in gains.iter_mut().zip(&self.bw.rhs[nu..]) {
                    *g = -r;
                }
            }
            Some(b) => {
                let uk = &self.sol.u[k * nu..(k + 1) * nu];
                for i in 0..nu {
                    self.bw.lo[i] = b.lower[i] - uk[i];
                    self.bw.hi[i] = b.upper[i] - uk[i];
                }
                // Warm start from the next knot's feedforward term.
                if k + 1 < kk {
                    let (a, bb) = self.sol.k_ff.split_at_mut((k + 1) * nu);
                    a[k * nu..].copy_from_slice(&bb[..nu]);
                }
                let kf = &mut self.sol.k_ff[k * nu..(k + 1) * nu];
                for i in 0..nu {
                    self.bw.col[i] = self.bw.qz[nx + i];
                }
                if !self.bw.boxqp.solve(
                    &self.bw.quu_reg,
                    &self.bw.col,
                    &self.bw.lo,
                    &self.bw.hi,
                    kf,
                ) {
                    return false;
                }
                // Clamped rows of L are zero; free rows −Q_ff⁻¹ Q_fx.
                gains.fill(0.0);
                let nf = self.bw.boxqp.nfree;
                // All nx columns at once, rows of Q_fx stored contiguously.
                for (a, &i) in self.bw.boxqp.free[..nf].iter().enumerate() {
                    for j in 0..nx {
                        self.bw.gains_rhs[j + a * nx] = self.bw.qux_reg[i + j * nu];
                    }
                }
                self.bw.boxqp.solve_free_rows(&mut self.bw.gains_rhs, nx);
                for (a, &i) in self.bw.boxqp.free[..nf].iter().enumerate() {
                    for j in 0..nx {
                        gains[i + j * nu] = -self.bw.gains_rhs[j + a * nx];
                    }
                }
            }
        }
        true
    }

    /// The expected reduction terms (unregularised Q_uu) and the value
    /// function at knot `k`: V_xx = Q_xx + Lᵀ (Q_uu L + Q_ux) + Q_uxᵀ L,
    /// V_x = Q_x + Lᵀ (Q_uu k + Q_u) + Q_uxᵀ k.
    fn value_update(&mut self, k: usize) {
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let (vx_now, _) = self.sol.vx.split_at_mut((k + 1) * nx);
        let (vxx_now, _) = self.sol.vxx.split_at_mut((k + 1) * nx * nx);
        let kf = &self.sol.k_ff[k * nu..(k + 1) * nu];
        let gains = &self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
        let q = &self.bw.q;
        for j in 0..nu {
            let mut quu_k = 0.0;
            for i in 0..nu {
                quu_k += q[nx + i + (nx + j) * nz] * kf[i];
            }
            self.dv[0] += kf[j] * self.bw.qz[nx + j];
            self.dv[1] += 0.5 * kf[j] * quu_k;
            // tmp_u = Q_uu k + Q_u (Q_uu symmetric)
            self.bw.tmp_u[j] = quu_k + self.bw.qz[nx + j];
        }
        let qv = view(&self.bw.q, nz, nz);
        let quu = qv.submatrix(nx, nx, nu, nu);
        let qux = qv.submatrix(nx, 0, nu, nx);
        let lmat = view(gains, nu, nx);
        // T = Q_uu L + Q_ux; V_xx = Q_xx + Lᵀ T + Q_uxᵀ L.
        gemm(view_mut(&mut self.bw.t, nu, nx), false, quu, lmat);
        for j in 0..nx {
            add_to(
                &mut self.bw.t[j * nu..(j + 1) * nu],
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
            view(&self.bw.t, nu, nx),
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
        vx.copy_from_slice(&self.bw.qz[..nx]);
        gemm(
            view_mut(vx, nx, 1),
            true,
            lmat.transpose(),
            view(&self.bw.tmp_u, nu, 1),
        );
        gemm(view_mut(vx, nx, 1), true, qux.transpose(), view(kf, nu, 1));
    }
}

/// dst += src, element by element.
#[inline(always)]
fn add_to(dst: &mut [f64], src: &[f64]) {
    for (a, b) in dst.iter_mut().zip(src) {
        *a += b;
    }
}
