//! Finite-difference adapters: explicit wrappers that give a model without
//! derivatives its linearisation by central differences (never a hidden default;
//! also the test oracle for analytic derivatives).

use faer::MatMut;

use crate::traits::{ContinuousDynamics, Dynamics, Step, VectorField};

/// Central differences of a discrete [`Step`]: column j of `fx` is
/// `(F(x + h e_j, u) − F(x − h e_j, u)) / 2h` with `h = eps · max(1, |x_j|)`,
/// likewise for `fu`. Costs 2 (nx + nu) + 1 steps per linearisation.
#[derive(Clone, Debug)]
pub struct FiniteDiff<D> {
    /// The wrapped dynamics (a step is all it needs).
    pub inner: D,
    /// Relative step (default 1e-6).
    pub eps: f64,
}

impl<D> FiniteDiff<D> {
    /// Wraps `inner` with the default step 1e-6.
    pub fn new(inner: D) -> Self {
        Self { inner, eps: 1e-6 }
    }
}

/// Central differences of a [`VectorField`]: a [`ContinuousDynamics`] whose
/// Jacobians (and implicit Jacobians) difference `derivative` (and
/// `implicit_derivative`).
#[derive(Clone, Debug)]
pub struct ContinuousFiniteDiff<C> {
    /// The wrapped system (its vector field is all it needs).
    pub inner: C,
    /// Relative step (default 1e-6).
    pub eps: f64,
}

impl<C> ContinuousFiniteDiff<C> {
    /// Wraps `inner` with the default step 1e-6.
    pub fn new(inner: C) -> Self {
        Self { inner, eps: 1e-6 }
    }
}

/// Workspace of the finite-difference adapters.
#[derive(Debug)]
pub struct FiniteDiffWorkspace<W> {
    inner: W,
    x: Vec<f64>,
    u: Vec<f64>,
    plus: Vec<f64>,
    minus: Vec<f64>,
}

fn fd_workspace<W>(inner: W, nx: usize, nu: usize) -> FiniteDiffWorkspace<W> {
    FiniteDiffWorkspace {
        inner,
        x: vec![0.0; nx],
        u: vec![0.0; nu],
        plus: vec![0.0; nx],
        minus: vec![0.0; nx],
    }
}

/// Central differences of `eval(x, u, out)` into `fx`, `fu`.
fn central<W>(
    ws: &mut FiniteDiffWorkspace<W>,
    eps: f64,
    x: &[f64],
    u: &[f64],
    mut fx: MatMut<'_, f64>,
    mut fu: MatMut<'_, f64>,
    mut eval: impl FnMut(&mut W, &[f64], &[f64], &mut [f64]),
) {
    let FiniteDiffWorkspace {
        inner,
        x: xb,
        u: ub,
        plus,
        minus,
    } = ws;
    xb.copy_from_slice(x);
    ub.copy_from_slice(u);
    for j in 0..x.len() {
        let h = eps * x[j].abs().max(1.0);
        xb[j] = x[j] + h;
        eval(inner, xb, ub, plus);
        xb[j] = x[j] - h;
        eval(inner, xb, ub, minus);
        xb[j] = x[j];
        for i in 0..plus.len() {
            fx[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
    for j in 0..u.len() {
        let h = eps * u[j].abs().max(1.0);
        ub[j] = u[j] + h;
        eval(inner, xb, ub, plus);
        ub[j] = u[j] - h;
        eval(inner, xb, ub, minus);
        ub[j] = u[j];
        for i in 0..plus.len() {
            fu[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
}

impl<D: Step> Step for FiniteDiff<D> {
    type Workspace = FiniteDiffWorkspace<D::Workspace>;
    fn nx(&self) -> usize {
        self.inner.nx()
    }
    fn nu(&self) -> usize {
        self.inner.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        fd_workspace(self.inner.workspace(), self.nx(), self.nu())
    }
    fn step(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        self.inner.step(&mut ws.inner, k, x, u, x_next);
    }
}

impl<D: Step> Dynamics for FiniteDiff<D> {
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        self.inner.step(&mut ws.inner, k, x, u, x_next);
        let inner = &self.inner;
        central(ws, self.eps, x, u, fx, fu, |w, x, u, out| {
            inner.step(w, k, x, u, out)
        });
    }
}

impl<C: VectorField> VectorField for ContinuousFiniteDiff<C> {
    type Workspace = FiniteDiffWorkspace<C::Workspace>;
    fn nx(&self) -> usize {
        self.inner.nx()
    }
    fn nu(&self) -> usize {
        self.inner.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        fd_workspace(self.inner.workspace(), self.nx(), self.nu())
    }
    fn is_second_order(&self) -> bool {
        self.inner.is_second_order()
    }
    fn derivative(&self, ws: &mut Self::Workspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        self.inner.derivative(&mut ws.inner, x, u, xdot);
    }
    fn implicit_derivative(
        &self,
        ws: &mut Self::Workspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
    ) {
        self.inner.implicit_derivative(&mut ws.inner, h, x, u, xdot);
    }
}

impl<C: VectorField> ContinuousDynamics for ContinuousFiniteDiff<C> {
    fn jacobians(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        self.inner.derivative(&mut ws.inner, x, u, xdot);
        let inner = &self.inner;
        central(ws, self.eps, x, u, fx, fu, |w, x, u, out| {
            inner.derivative(w, x, u, out)
        });
    }
    fn implicit_jacobians(
        &self,
        ws: &mut Self::Workspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        self.inner.implicit_derivative(&mut ws.inner, h, x, u, xdot);
        let inner = &self.inner;
        central(ws, self.eps, x, u, fx, fu, |w, x, u, out| {
            inner.implicit_derivative(w, h, x, u, out)
        });
    }
}
