//! Several integrator steps per control period, with the control held: the
//! cure for dynamics too stiff for one explicit step of the control period.

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Mat, MatMut};

use crate::linalg::gemm;
use crate::traits::{Dynamics, SecondOrderStructure, Step};

/// `m` steps of an inner discrete system per knot, the control held over all of
/// them: `F(x, u) = F_in(…F_in(F_in(x, u), u)…, u)`. The inner system is built
/// with the sub-step `dt / m`; the knots (and the policy) keep the period `dt`.
///
/// Linearised exactly by the chain rule: with `A_i, B_i` the inner Jacobians
/// at the i-th intermediate state, `F_x = A_m ⋯ A_1` and
/// `F_u = Σ_i A_m ⋯ A_{i+1} B_i`.
///
/// Explicit Euler is stable on a mode with damping rate λ only while
/// `λ·dt < 2`; a stiff friction slope on a light link (the WAM's wrist under the
/// arctan friction of Mitrovic et al.) can exceed that at 500 Hz, and the
/// discrete model then oscillates where the physical system stops. `m`
/// sub-steps divide λ·dt by `m`.
///
/// With `m = 1` every call goes straight to the inner system (same results to
/// the bit, the inner structure declared).
#[derive(Clone, Debug)]
pub struct Substeps<D> {
    /// The inner system, stepping `dt / substeps`.
    pub inner: D,
    /// Sub-steps per knot (≥ 1).
    pub substeps: usize,
}

/// Workspace of [`Substeps`].
#[derive(Debug)]
pub struct SubstepsWorkspace<W> {
    inner: W,
    /// Intermediate states.
    x_a: Vec<f64>,
    x_b: Vec<f64>,
    /// Inner Jacobians of one sub-step.
    a: Mat<f64>,
    b: Mat<f64>,
    /// Products so far (and their scratch copies).
    fx_tmp: Mat<f64>,
    fu_tmp: Mat<f64>,
}

impl<W> SubstepsWorkspace<W> {
    /// The inner system's workspace.
    pub fn inner(&mut self) -> &mut W {
        &mut self.inner
    }
}

impl<D: Step> Step for Substeps<D> {
    type Workspace = SubstepsWorkspace<D::Workspace>;
    fn nx(&self) -> usize {
        self.inner.nx()
    }
    fn nu(&self) -> usize {
        self.inner.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        assert!(self.substeps >= 1, "Substeps needs at least one sub-step");
        let (nx, nu) = (self.nx(), self.nu());
        SubstepsWorkspace {
            inner: self.inner.workspace(),
            x_a: vec![0.0; nx],
            x_b: vec![0.0; nx],
            a: Mat::zeros(nx, nx),
            b: Mat::zeros(nx, nu),
            fx_tmp: Mat::zeros(nx, nx),
            fu_tmp: Mat::zeros(nx, nu),
        }
    }
    fn step(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        if self.substeps == 1 {
            return self.inner.step(&mut ws.inner, k, x, u, x_next);
        }
        ws.x_a.copy_from_slice(x);
        for _ in 0..self.substeps - 1 {
            self.inner.step(&mut ws.inner, k, &ws.x_a, u, &mut ws.x_b);
            std::mem::swap(&mut ws.x_a, &mut ws.x_b);
        }
        self.inner.step(&mut ws.inner, k, &ws.x_a, u, x_next);
    }
}

impl<D: Dynamics> Dynamics for Substeps<D> {
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        if self.substeps == 1 {
            return self.inner.linearize(&mut ws.inner, k, x, u, x_next, fx, fu);
        }
        let SubstepsWorkspace {
            inner,
            x_a,
            x_b,
            a,
            b,
            fx_tmp,
            fu_tmp,
        } = ws;
        // First sub-step: F_x = A_1, F_u = B_1.
        self.inner
            .linearize(inner, k, x, u, x_a, fx.rb_mut(), fu.rb_mut());
        for i in 1..self.substeps {
            let last = i + 1 == self.substeps;
            let out: &mut [f64] = if last { &mut *x_next } else { &mut *x_b };
            self.inner
                .linearize(inner, k, x_a, u, out, a.as_mut(), b.as_mut());
            // F_x ← A F_x; F_u ← A F_u + B.
            fx_tmp.as_mut().copy_from(fx.rb());
            gemm(fx.rb_mut(), false, a.as_ref(), fx_tmp.as_ref());
            fu_tmp.as_mut().copy_from(fu.rb());
            fu.copy_from(b.as_ref());
            gemm(fu.rb_mut(), true, a.as_ref(), fu_tmp.as_ref());
            if !last {
                std::mem::swap(x_a, x_b);
            }
        }
    }
    fn second_order_structure(&self) -> Option<SecondOrderStructure> {
        // The composition of several Euler steps is no longer [S 0] + E G.
        if self.substeps == 1 {
            self.inner.second_order_structure()
        } else {
            None
        }
    }
    fn linearize_second_order(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        g: MatMut<'_, f64>,
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        // Only called when a structure is declared, i.e. with one sub-step.
        debug_assert_eq!(self.substeps, 1, "no second-order structure with sub-steps");
        self.inner
            .linearize_second_order(&mut ws.inner, k, x, u, x_next, g, fx, fu)
    }
}
