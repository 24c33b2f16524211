//! Integrator adapters: a [`VectorField`] `ẋ = f(x, u)` becomes a discrete
//! [`Step`] (and with [`ContinuousDynamics`] a [`Dynamics`]) with time step
//! `dt`. This is the one place where dt enters the dynamics and their
//! linearisation.
//!
//! Each scheme is one set of functions, used by its static adapter ([`Euler`],
//! [`SemiImplicitEuler`], [`Rk4`], [`ImplicitEuler`]) and by the runtime choice
//! [`Discretized`] with a [`Scheme`], which therefore agree to the bit.

use faer::linalg::matmul::matmul;
use faer::reborrow::ReborrowMut;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::traits::{ContinuousDynamics, Dynamics, SecondOrderStructure, Step, VectorField};

/// Explicit Euler, the paper's eq. 4: `x' = x + dt f(x, u)`,
/// `A = I + dt ∂f/∂x`, `B = dt ∂f/∂u`.
#[derive(Clone, Debug)]
pub struct Euler<C> {
    /// The continuous system.
    pub system: C,
    /// Time step (s).
    pub dt: f64,
}

/// Semi-implicit (symplectic) Euler for mechanical systems with state
/// `x = (q, v)`, `nx = 2 nq`, and `ẋ = (v, a(q, v, u))`: `v' = v + dt a`,
/// `q' = q + dt v'` (Crocoddyl's `IntegratedActionModelEuler`). Only the lower
/// half of `f` and of its Jacobians (the acceleration rows) is used.
#[derive(Clone, Debug)]
pub struct SemiImplicitEuler<C> {
    /// The continuous system.
    pub system: C,
    /// Time step (s).
    pub dt: f64,
}

/// Classical fourth-order Runge–Kutta, linearised exactly through its stages.
#[derive(Clone, Debug)]
pub struct Rk4<C> {
    /// The continuous system.
    pub system: C,
    /// Time step (s).
    pub dt: f64,
}

/// Linearly implicit Euler in the velocity-dependent forces, for second-order
/// systems `x = (q, v)`: `v' = v + dt ā_dt(x, u)`, `q' = q + dt v'`, with the
/// system's velocity-implicit acceleration ā_dt
/// ([`VectorField::implicit_derivative`]). For `M v̇ = τ − D v` it is
/// `M (v' − v) = dt (τ − D v')`: damping however stiff cannot make the step
/// unstable (MuJoCo's implicit-in-velocity integrators treat damping alike).
/// Linearised exactly from [`ContinuousDynamics::implicit_jacobians`]:
/// `∂v'/∂z = [0 I 0] + dt ∂ā/∂z`, `∂q'/∂z = [I 0 0] + dt ∂v'/∂z`. A system that
/// takes nothing implicitly makes it the [`SemiImplicitEuler`] step.
#[derive(Clone, Debug)]
pub struct ImplicitEuler<C> {
    /// The continuous system.
    pub system: C,
    /// Time step (s).
    pub dt: f64,
}

/// A time-discretisation scheme, chosen at run time ([`Discretized`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Scheme {
    /// [`Euler`]: explicit Euler (Mitrovic et al., eq. 4).
    Euler,
    /// [`SemiImplicitEuler`] (Crocoddyl's).
    SemiImplicitEuler,
    /// [`Rk4`].
    Rk4,
    /// [`ImplicitEuler`]: implicit in the velocity-dependent forces.
    ImplicitEuler,
}

impl Scheme {
    /// The largest h·λ on a damped mode `v̇ = −λ v` for which one step of the
    /// scheme decays: 2 for the explicit and semi-implicit Euler steps, 2.785 for
    /// RK4, ∞ for [`Scheme::ImplicitEuler`] when the damping is among the forces
    /// the system takes implicitly.
    pub fn stability_limit(self) -> f64 {
        match self {
            Scheme::Euler | Scheme::SemiImplicitEuler => 2.0,
            Scheme::Rk4 => 2.785,
            Scheme::ImplicitEuler => f64::INFINITY,
        }
    }
}

/// A continuous system discretised with a [`Scheme`] chosen at run time: the
/// same steps and linearisations as the static adapters, to the bit.
#[derive(Clone, Debug)]
pub struct Discretized<C> {
    /// The continuous system.
    pub system: C,
    /// The scheme.
    pub scheme: Scheme,
    /// Time step (s).
    pub dt: f64,
}

/// Workspace of the integrator adapters.
#[derive(Debug)]
pub struct IntegratorWorkspace<W> {
    inner: W,
    xdot: Vec<f64>,
    xs: Vec<f64>,
    k: [Vec<f64>; 4],
    jx: [Mat<f64>; 4],
    ju: [Mat<f64>; 4],
    dkx: [Mat<f64>; 4],
    dku: [Mat<f64>; 4],
}

impl<W> IntegratorWorkspace<W> {
    /// The wrapped system's workspace.
    pub fn inner(&mut self) -> &mut W {
        &mut self.inner
    }
}

fn workspace<C: VectorField>(c: &C) -> IntegratorWorkspace<C::Workspace> {
    let (nx, nu) = (c.nx(), c.nu());
    IntegratorWorkspace {
        inner: c.workspace(),
        xdot: vec![0.0; nx],
        xs: vec![0.0; nx],
        k: std::array::from_fn(|_| vec![0.0; nx]),
        jx: std::array::from_fn(|_| Mat::zeros(nx, nx)),
        ju: std::array::from_fn(|_| Mat::zeros(nx, nu)),
        dkx: std::array::from_fn(|_| Mat::zeros(nx, nx)),
        dku: std::array::from_fn(|_| Mat::zeros(nx, nu)),
    }
}

fn second_order_workspace<C: VectorField>(c: &C, name: &str) -> IntegratorWorkspace<C::Workspace> {
    assert!(
        c.nx().is_multiple_of(2),
        "{name} needs x = (q, v) with nx even, got nx = {}",
        c.nx()
    );
    workspace(c)
}

/// `x' = x + dt ẋ` (explicit Euler).
fn euler_update(dt: f64, x: &[f64], xdot: &[f64], x_next: &mut [f64]) {
    for i in 0..x.len() {
        x_next[i] = x[i] + dt * xdot[i];
    }
}

/// `v' = v + dt a`, `q' = q + dt v'` for x = (q, v) (semi-implicit Euler).
fn semi_implicit_update(dt: f64, x: &[f64], xdot: &[f64], x_next: &mut [f64]) {
    let nq = x.len() / 2;
    for i in 0..nq {
        let v = x[nq + i] + dt * xdot[nq + i];
        x_next[nq + i] = v;
        x_next[i] = x[i] + dt * v;
    }
}

// ---- explicit Euler ------------------------------------------------------

fn euler_step<C: VectorField>(
    c: &C,
    dt: f64,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
) {
    c.derivative(&mut ws.inner, x, u, &mut ws.xdot);
    euler_update(dt, x, &ws.xdot, x_next);
}

#[allow(clippy::too_many_arguments)]
fn euler_linearize<C: ContinuousDynamics>(
    c: &C,
    dt: f64,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    mut fx: MatMut<'_, f64>,
    mut fu: MatMut<'_, f64>,
) {
    c.jacobians(&mut ws.inner, x, u, &mut ws.xdot, fx.rb_mut(), fu.rb_mut());
    euler_update(dt, x, &ws.xdot, x_next);
    scale_add_identity(fx, dt, 1.0);
    scale(fu, dt);
}

fn euler_structure<C: VectorField>(c: &C, dt: f64) -> Option<SecondOrderStructure> {
    (c.is_second_order() && c.nx().is_multiple_of(2)).then_some(SecondOrderStructure {
        h: dt,
        c_q: 0.0,
        c_v: dt,
    })
}

fn euler_second_order<C: ContinuousDynamics>(
    c: &C,
    dt: f64,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    g: MatMut<'_, f64>,
) {
    acceleration_jacobian(c, ws, None, x, u, g);
    euler_update(dt, x, &ws.xdot, x_next);
}

// ---- semi-implicit and implicit Euler ------------------------------------

/// One (semi-)implicit Euler step: with `implicit` the velocity-implicit field
/// ā_dt, else the plain acceleration.
fn semi_implicit_step<C: VectorField>(
    c: &C,
    dt: f64,
    implicit: bool,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
) {
    if implicit {
        c.implicit_derivative(&mut ws.inner, dt, x, u, &mut ws.xdot);
    } else {
        c.derivative(&mut ws.inner, x, u, &mut ws.xdot);
    }
    semi_implicit_update(dt, x, &ws.xdot, x_next);
}

#[allow(clippy::too_many_arguments)]
fn semi_implicit_linearize<C: ContinuousDynamics>(
    c: &C,
    dt: f64,
    implicit: bool,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    mut fx: MatMut<'_, f64>,
    mut fu: MatMut<'_, f64>,
) {
    if implicit {
        c.implicit_jacobians(
            &mut ws.inner,
            dt,
            x,
            u,
            &mut ws.xdot,
            fx.rb_mut(),
            fu.rb_mut(),
        );
    } else {
        c.jacobians(&mut ws.inner, x, u, &mut ws.xdot, fx.rb_mut(), fu.rb_mut());
    }
    semi_implicit_update(dt, x, &ws.xdot, x_next);
    let nq = x.len() / 2;
    // bottom rows: [dt a_q, I + dt a_v]; top rows: [I, 0] + dt · bottom.
    let nx = x.len();
    for j in 0..nx {
        for i in 0..nq {
            let b = dt * fx[(nq + i, j)] + if j == nq + i { 1.0 } else { 0.0 };
            fx[(nq + i, j)] = b;
            fx[(i, j)] = dt * b + if j == i { 1.0 } else { 0.0 };
        }
    }
    for j in 0..fu.ncols() {
        for i in 0..nq {
            let b = dt * fu[(nq + i, j)];
            fu[(nq + i, j)] = b;
            fu[(i, j)] = dt * b;
        }
    }
}

fn semi_implicit_structure(dt: f64) -> SecondOrderStructure {
    SecondOrderStructure {
        h: dt,
        c_q: dt * dt,
        c_v: dt,
    }
}

#[allow(clippy::too_many_arguments)]
fn semi_implicit_second_order<C: ContinuousDynamics>(
    c: &C,
    dt: f64,
    implicit: bool,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    g: MatMut<'_, f64>,
) {
    acceleration_jacobian(c, ws, implicit.then_some(dt), x, u, g);
    semi_implicit_update(dt, x, &ws.xdot, x_next);
}

/// G = [∂a/∂x ∂a/∂u], the velocity rows of the continuous Jacobians (of the
/// velocity-implicit field with `Some(h)`), into `g` (and ẋ into `ws.xdot`).
fn acceleration_jacobian<C: ContinuousDynamics>(
    system: &C,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    implicit: Option<f64>,
    x: &[f64],
    u: &[f64],
    mut g: MatMut<'_, f64>,
) {
    let IntegratorWorkspace {
        inner,
        xdot,
        jx,
        ju,
        ..
    } = ws;
    match implicit {
        Some(h) => system.implicit_jacobians(inner, h, x, u, xdot, jx[0].as_mut(), ju[0].as_mut()),
        None => system.jacobians(inner, x, u, xdot, jx[0].as_mut(), ju[0].as_mut()),
    }
    let (nx, n) = (x.len(), x.len() / 2);
    for j in 0..nx {
        for i in 0..n {
            g[(i, j)] = jx[0][(n + i, j)];
        }
    }
    for j in 0..u.len() {
        for i in 0..n {
            g[(i, nx + j)] = ju[0][(n + i, j)];
        }
    }
}

// ---- RK4 -----------------------------------------------------------------

fn rk4_step<C: VectorField>(
    c: &C,
    h: f64,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
) {
    let n = x.len();
    let IntegratorWorkspace { inner, xs, k, .. } = ws;
    c.derivative(inner, x, u, &mut k[0]);
    for (s, cs) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
        for i in 0..n {
            xs[i] = x[i] + cs * h * k[s - 1][i];
        }
        c.derivative(inner, xs, u, &mut k[s]);
    }
    for i in 0..n {
        x_next[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
}

#[allow(clippy::too_many_arguments)]
fn rk4_linearize<C: ContinuousDynamics>(
    c: &C,
    h: f64,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    mut fx: MatMut<'_, f64>,
    mut fu: MatMut<'_, f64>,
) {
    let n = x.len();
    let IntegratorWorkspace {
        inner,
        xs,
        k,
        jx,
        ju,
        dkx,
        dku,
        ..
    } = ws;
    // Stage s: k_s = f(x + c_s h k_{s−1}, u);
    // dk_s/dx = J_s (I + c_s h dk_{s−1}/dx), dk_s/du = J_s c_s h dk_{s−1}/du + G_s.
    let cs = [0.0, 0.5, 0.5, 1.0];
    for s in 0..4 {
        if s == 0 {
            xs.copy_from_slice(x);
        } else {
            for i in 0..n {
                xs[i] = x[i] + cs[s] * h * k[s - 1][i];
            }
        }
        c.jacobians(inner, xs, u, &mut k[s], jx[s].as_mut(), ju[s].as_mut());
        if s == 0 {
            dkx[0].copy_from(&jx[0]);
            dku[0].copy_from(&ju[0]);
        } else {
            let (prev, cur) = dkx.split_at_mut(s);
            matmul(
                cur[0].as_mut(),
                Accum::Replace,
                jx[s].as_ref(),
                prev[s - 1].as_ref(),
                cs[s] * h,
                Par::Seq,
            );
            add_into(cur[0].as_mut(), jx[s].as_ref());
            let (prevu, curu) = dku.split_at_mut(s);
            matmul(
                curu[0].as_mut(),
                Accum::Replace,
                jx[s].as_ref(),
                prevu[s - 1].as_ref(),
                cs[s] * h,
                Par::Seq,
            );
            add_into(curu[0].as_mut(), ju[s].as_ref());
        }
    }
    let w = [1.0, 2.0, 2.0, 1.0];
    for i in 0..n {
        x_next[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
    for j in 0..n {
        for i in 0..n {
            let mut s = 0.0;
            for st in 0..4 {
                s += w[st] * dkx[st][(i, j)];
            }
            fx[(i, j)] = h / 6.0 * s + if i == j { 1.0 } else { 0.0 };
        }
    }
    for j in 0..fu.ncols() {
        for i in 0..n {
            let mut s = 0.0;
            for st in 0..4 {
                s += w[st] * dku[st][(i, j)];
            }
            fu[(i, j)] = h / 6.0 * s;
        }
    }
}

// ---- the adapters --------------------------------------------------------

/// `Step` and `Dynamics` of a static adapter from its scheme's functions.
macro_rules! adapter {
    ($ty:ident, $ws:expr, $step:expr, $lin:expr, $structure:expr, $second:expr) => {
        impl<C: VectorField> Step for $ty<C> {
            type Workspace = IntegratorWorkspace<C::Workspace>;
            fn nx(&self) -> usize {
                self.system.nx()
            }
            fn nu(&self) -> usize {
                self.system.nu()
            }
            fn workspace(&self) -> Self::Workspace {
                $ws(&self.system)
            }
            fn step(
                &self,
                ws: &mut Self::Workspace,
                _k: usize,
                x: &[f64],
                u: &[f64],
                x_next: &mut [f64],
            ) {
                $step(&self.system, self.dt, ws, x, u, x_next)
            }
        }

        impl<C: ContinuousDynamics> Dynamics for $ty<C> {
            fn linearize(
                &self,
                ws: &mut Self::Workspace,
                _k: usize,
                x: &[f64],
                u: &[f64],
                x_next: &mut [f64],
                fx: MatMut<'_, f64>,
                fu: MatMut<'_, f64>,
            ) {
                $lin(&self.system, self.dt, ws, x, u, x_next, fx, fu)
            }
            fn second_order_structure(&self) -> Option<SecondOrderStructure> {
                $structure(&self.system, self.dt)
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
                $second(&self.system, self.dt, ws, k, x, u, x_next, g, fx, fu)
            }
        }
    };
}

adapter!(
    Euler,
    workspace,
    euler_step,
    euler_linearize,
    euler_structure,
    |c, dt, ws, _k, x, u, xn, g, _fx, _fu| euler_second_order(c, dt, ws, x, u, xn, g)
);

adapter!(
    SemiImplicitEuler,
    |c| second_order_workspace(c, "SemiImplicitEuler"),
    |c, dt, ws, x, u, xn| semi_implicit_step(c, dt, false, ws, x, u, xn),
    |c, dt, ws, x, u, xn, fx, fu| semi_implicit_linearize(c, dt, false, ws, x, u, xn, fx, fu),
    |_c, dt| Some(semi_implicit_structure(dt)),
    |c, dt, ws, _k, x, u, xn, g, _fx, _fu| semi_implicit_second_order(
        c, dt, false, ws, x, u, xn, g
    )
);

adapter!(
    ImplicitEuler,
    |c| second_order_workspace(c, "ImplicitEuler"),
    |c, dt, ws, x, u, xn| semi_implicit_step(c, dt, true, ws, x, u, xn),
    |c, dt, ws, x, u, xn, fx, fu| semi_implicit_linearize(c, dt, true, ws, x, u, xn, fx, fu),
    |_c, dt| Some(semi_implicit_structure(dt)),
    |c, dt, ws, _k, x, u, xn, g, _fx, _fu| semi_implicit_second_order(c, dt, true, ws, x, u, xn, g)
);

/// RK4 declares no structure (its linearisation is dense); asked anyway, it
/// answers as the trait's default does, from `[f_x f_u]`.
#[allow(clippy::too_many_arguments)]
fn rk4_second_order<C: ContinuousDynamics>(
    c: &C,
    dt: f64,
    ws: &mut IntegratorWorkspace<C::Workspace>,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    g: MatMut<'_, f64>,
    mut fx: MatMut<'_, f64>,
    mut fu: MatMut<'_, f64>,
) {
    use faer::reborrow::Reborrow;
    rk4_linearize(c, dt, ws, x, u, x_next, fx.rb_mut(), fu.rb_mut());
    crate::traits::structure_from_dense(fx.rb(), fu.rb(), 1.0, g);
}

adapter!(
    Rk4,
    workspace,
    rk4_step,
    rk4_linearize,
    |_c, _dt| None,
    |c, dt, ws, _k, x, u, xn, g, fx, fu| rk4_second_order(c, dt, ws, x, u, xn, g, fx, fu)
);

impl<C: VectorField> Step for Discretized<C> {
    type Workspace = IntegratorWorkspace<C::Workspace>;
    fn nx(&self) -> usize {
        self.system.nx()
    }
    fn nu(&self) -> usize {
        self.system.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        match self.scheme {
            Scheme::Euler | Scheme::Rk4 => workspace(&self.system),
            Scheme::SemiImplicitEuler => second_order_workspace(&self.system, "SemiImplicitEuler"),
            Scheme::ImplicitEuler => second_order_workspace(&self.system, "ImplicitEuler"),
        }
    }
    fn step(&self, ws: &mut Self::Workspace, _k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        let (c, dt) = (&self.system, self.dt);
        match self.scheme {
            Scheme::Euler => euler_step(c, dt, ws, x, u, x_next),
            Scheme::SemiImplicitEuler => semi_implicit_step(c, dt, false, ws, x, u, x_next),
            Scheme::Rk4 => rk4_step(c, dt, ws, x, u, x_next),
            Scheme::ImplicitEuler => semi_implicit_step(c, dt, true, ws, x, u, x_next),
        }
    }
}

impl<C: ContinuousDynamics> Dynamics for Discretized<C> {
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        let (c, dt) = (&self.system, self.dt);
        match self.scheme {
            Scheme::Euler => euler_linearize(c, dt, ws, x, u, x_next, fx, fu),
            Scheme::SemiImplicitEuler => {
                semi_implicit_linearize(c, dt, false, ws, x, u, x_next, fx, fu)
            }
            Scheme::Rk4 => rk4_linearize(c, dt, ws, x, u, x_next, fx, fu),
            Scheme::ImplicitEuler => semi_implicit_linearize(c, dt, true, ws, x, u, x_next, fx, fu),
        }
    }
    fn second_order_structure(&self) -> Option<SecondOrderStructure> {
        match self.scheme {
            Scheme::Euler => euler_structure(&self.system, self.dt),
            Scheme::SemiImplicitEuler | Scheme::ImplicitEuler => {
                Some(semi_implicit_structure(self.dt))
            }
            Scheme::Rk4 => None,
        }
    }
    fn linearize_second_order(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        g: MatMut<'_, f64>,
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        let (c, dt) = (&self.system, self.dt);
        match self.scheme {
            Scheme::Euler => euler_second_order(c, dt, ws, x, u, x_next, g),
            Scheme::SemiImplicitEuler => {
                semi_implicit_second_order(c, dt, false, ws, x, u, x_next, g)
            }
            Scheme::ImplicitEuler => semi_implicit_second_order(c, dt, true, ws, x, u, x_next, g),
            Scheme::Rk4 => rk4_second_order(c, dt, ws, x, u, x_next, g, fx, fu),
        }
    }
}

fn add_into(mut dst: MatMut<'_, f64>, src: MatRef<'_, f64>) {
    for j in 0..dst.ncols() {
        for i in 0..dst.nrows() {
            dst[(i, j)] += src[(i, j)];
        }
    }
}

fn scale(mut m: MatMut<'_, f64>, s: f64) {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            m[(i, j)] *= s;
        }
    }
}

fn scale_add_identity(mut m: MatMut<'_, f64>, s: f64, d: f64) {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            m[(i, j)] *= s;
        }
        m[(j, j)] += d;
    }
}
