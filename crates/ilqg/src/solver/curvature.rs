//! Full DDP: the dynamics' second-order terms Σᵢ λᵢ ∇²F_i from the Euler
//! schemes' second-order structure.

use super::*;

/// Full-DDP scratch: G at the base point and perturbed (n × nz), z (nz), x' (nx),
/// and the curvature Σᵢ λᵢ ∇²F_i (nz × nz).
pub(super) struct CurvatureScratch {
    /// Full-DDP scratch: G at the base point and perturbed (n × nz), z (nz), x' (nx).
    pub(super) h_g0: Vec<f64>,
    pub(super) h_g1: Vec<f64>,
    pub(super) h_z: Vec<f64>,
    pub(super) h_xn: Vec<f64>,
    pub(super) h_q: Vec<f64>,
}

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// Full DDP at knot k: h_q = ∇²_z (λ_aᵀ a(z)) with λ_a = Eᵀ V'_x(k+1), the
    /// curvature term Σᵢ V'_x,ᵢ ∇²F_i of the structured dynamics, by forward
    /// differences of G_kᵀ λ_a along every state and control direction (an
    /// acceleration need not be affine in u: under a step implicit in the
    /// friction it is not).
    pub(super) fn dynamics_curvature(
        &mut self,
        problem: &Problem<D, C>,
        st: SecondOrderStructure,
        k: usize,
    ) {
        let nx = self.nx;
        let n = nx / 2;
        let vx = &self.sol.vx[(k + 1) * nx..(k + 2) * nx];
        for i in 0..n {
            self.structured.s_ev[i] = st.c_q * vx[i] + st.c_v * vx[n + i];
        }
        self.curvature_of_acceleration(problem, k);
    }

    /// h_q = ∇²_z (λ_aᵀ a(z)) at the nominal knot k, λ_a in `s_ev`.
    pub(super) fn curvature_of_acceleration(&mut self, problem: &Problem<D, C>, k: usize) {
        let (nx, nu) = (self.nx, self.nu);
        let (n, nz) = (nx / 2, nx + nu);
        let xk = &self.sol.x[k * nx..(k + 1) * nx];
        let uk = &self.sol.u[k * nu..(k + 1) * nu];
        let stride = self.fz_stride();
        self.curv
            .h_g0
            .copy_from_slice(&self.lin.fz[k * stride..(k + 1) * stride]);
        self.curv.h_z[..nx].copy_from_slice(xk);
        self.curv.h_z[nx..].copy_from_slice(uk);
        let (fx, fu) = self.lin.lin_scratch.split_at_mut(nx * nx);
        self.curv.h_q.fill(0.0);
        // Column j of the Hessian: (G(z + h e_j) − G(z))ᵀ λ_a / h, j over every
        // state and control direction; each entry is estimated twice (as (r, j)
        // and as (j, r)) and averaged.
        for j in 0..nz {
            let z0 = self.curv.h_z[j];
            let h = 1e-6 * (1.0 + z0.abs());
            self.curv.h_z[j] = z0 + h;
            let (x, u) = self.curv.h_z.split_at(nx);
            problem.dynamics.linearize_second_order(
                &mut self.dyn_ws,
                k,
                x,
                u,
                &mut self.curv.h_xn,
                view_mut(&mut self.curv.h_g1, n, nz),
                view_mut(fx, nx, nx),
                view_mut(fu, nx, nu),
            );
            self.curv.h_z[j] = z0;
            for r in 0..nz {
                let mut d = 0.0;
                for i in 0..n {
                    d += (self.curv.h_g1[i + r * n] - self.curv.h_g0[i + r * n])
                        * self.structured.s_ev[i];
                }
                let d = d / h;
                self.curv.h_q[r + j * nz] += 0.5 * d;
                self.curv.h_q[j + r * nz] += 0.5 * d;
            }
        }
    }
}
