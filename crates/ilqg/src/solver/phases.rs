//! The phases of an iteration as public methods, for benchmarks, diagnostics and
//! tests (as Crocoddyl's `backwardPass` / `forwardPass`): each works on the
//! state the last solve or phase left in the workspace.

use super::*;

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// Linearises dynamics and cost along the current nominal trajectory (the
    /// solution of the last solve); false if a value is not finite.
    pub fn linearize_nominal(&mut self, problem: &Problem<D, C>) -> bool {
        self.linearize(problem)
    }

    /// One backward pass with regularisation `mu` on the last linearisation:
    /// it overwrites the solution's feedforward terms, feedback gains and value
    /// derivatives. False if Q_uu was not positive definite.
    pub fn backward_pass(&mut self, problem: &Problem<D, C>, mu: f64) -> bool {
        matches!(self.backward(problem, mu), Backward::Done)
    }

    /// The closed-loop rollout u = ū + α k + L (x − x̄) with step `alpha` from
    /// the last backward pass, into the workspace's trial buffers (the solution
    /// is not changed); returns its cost (NaN if it blew up).
    pub fn forward_pass(&mut self, problem: &Problem<D, C>, alpha: f64) -> f64 {
        self.forward(problem, alpha, f64::INFINITY)
    }

    /// The first-order optimality residuals of the current nominal from its
    /// linearisation (call [`Self::linearize_nominal`] first): the projected
    /// gradient of the objective with respect to the controls, by the adjoint
    /// recursion (`feasibility` and `complementarity` are 0: the
    /// unconstrained solver has no constraints).
    pub fn kkt_residuals(&mut self, problem: &Problem<D, C>) -> KktResiduals {
        let r = self.stationarity(problem);
        KktResiduals {
            stationarity: r.residual,
            scale: r.scale,
            feasibility: 0.0,
            complementarity: 0.0,
        }
    }

    /// The exact gradient of the objective with respect to the controls of
    /// the current nominal (K·nu, knot-major), from its linearisation (call
    /// [`Self::linearize_nominal`] first): the adjoint recursion of
    /// [`Self::kkt_residuals`] without the projection on the bounds.
    pub fn control_gradient(&mut self, problem: &Problem<D, C>, out: &mut [f64]) {
        self.gradient_into(problem, out);
    }

    /// The expected-change coefficients (dv₁, dv₂) of the last backward pass:
    /// ΔJ(α) ≈ α dv₁ + α² dv₂.
    pub fn expected_change(&self) -> [f64; 2] {
        self.dv
    }

    /// Σᵢ λᵢ ∇²_z F_i (nz × nz, column-major) at the nominal knot k, as the
    /// full-DDP option (`second_order_dynamics`) computes it; `None` without a
    /// second-order structure.
    pub fn dynamics_curvature_at(
        &mut self,
        problem: &Problem<D, C>,
        k: usize,
        lambda: &[f64],
    ) -> Option<&[f64]> {
        let st = self.structure?;
        // G_k must be stored and belong to the current nominal (after a solve the
        // last accepted step has moved it); the linearisation is restored after.
        let saved = self.settings.second_order_dynamics;
        self.settings.second_order_dynamics = true;
        self.linearize(problem);
        let n = self.nx / 2;
        for i in 0..n {
            self.structured.s_ev[i] = st.c_q * lambda[i] + st.c_v * lambda[n + i];
        }
        self.curvature_of_acceleration(problem, k);
        self.settings.second_order_dynamics = saved;
        self.linearize(problem);
        Some(&self.curv.h_q)
    }
}
