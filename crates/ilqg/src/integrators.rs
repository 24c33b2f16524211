//! Integrator adapters: a [`ContinuousDynamics`] `ẋ = f(x, u)` becomes a discrete
//! [`Dynamics`] with time step `dt`. This is the one place where dt enters the
//! dynamics and their linearisation.

use faer::linalg::matmul::matmul;
use faer::reborrow::ReborrowMut;
use faer::{Accum, Mat, MatMut, MatRef, Par};

use crate::traits::{ContinuousDynamics, Dynamics, SecondOrderStructure};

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

/// Workspace of the integrator adapters.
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

fn workspace<C: ContinuousDynamics>(c: &C) -> IntegratorWorkspace<C::Workspace> {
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

impl<C: ContinuousDynamics> Dynamics for Euler<C> {
    type Workspace = IntegratorWorkspace<C::Workspace>;
    fn nx(&self) -> usize {
        self.system.nx()
    }
    fn nu(&self) -> usize {
        self.system.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        workspace(&self.system)
    }
    fn step(&self, ws: &mut Self::Workspace, _k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        self.system.derivative(&mut ws.inner, x, u, &mut ws.xdot);
        euler_update(self.dt, x, &ws.xdot, x_next);
    }
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        self.system
            .jacobians(&mut ws.inner, x, u, &mut ws.xdot, fx.rb_mut(), fu.rb_mut());
        let dt = self.dt;
        euler_update(dt, x, &ws.xdot, x_next);
        scale_add_identity(fx, dt, 1.0);
        scale(fu, dt);
    }
    fn second_order_structure(&self) -> Option<SecondOrderStructure> {
        (self.system.is_second_order() && self.system.nx() % 2 == 0).then_some(
            SecondOrderStructure {
                h: self.dt,
                c_q: 0.0,
                c_v: self.dt,
            },
        )
    }
    fn linearize_second_order(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        g: MatMut<'_, f64>,
        _fx: MatMut<'_, f64>,
        _fu: MatMut<'_, f64>,
    ) {
        acceleration_jacobian(&self.system, ws, x, u, g);
        euler_update(self.dt, x, &ws.xdot, x_next);
    }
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

/// G = [∂a/∂x ∂a/∂u], the velocity rows of the continuous Jacobians, into `g`
/// (and ẋ into `ws.xdot`).
fn acceleration_jacobian<C: ContinuousDynamics>(
    system: &C,
    ws: &mut IntegratorWorkspace<C::Workspace>,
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
    system.jacobians(inner, x, u, xdot, jx[0].as_mut(), ju[0].as_mut());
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

impl<C: ContinuousDynamics> Dynamics for SemiImplicitEuler<C> {
    type Workspace = IntegratorWorkspace<C::Workspace>;
    fn nx(&self) -> usize {
        self.system.nx()
    }
    fn nu(&self) -> usize {
        self.system.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        assert!(
            self.system.nx() % 2 == 0,
            "SemiImplicitEuler needs x = (q, v) with nx even"
        );
        workspace(&self.system)
    }
    fn step(&self, ws: &mut Self::Workspace, _k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        self.system.derivative(&mut ws.inner, x, u, &mut ws.xdot);
        semi_implicit_update(self.dt, x, &ws.xdot, x_next);
    }
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        self.system
            .jacobians(&mut ws.inner, x, u, &mut ws.xdot, fx.rb_mut(), fu.rb_mut());
        semi_implicit_update(self.dt, x, &ws.xdot, x_next);
        let (nq, dt) = (x.len() / 2, self.dt);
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
    fn second_order_structure(&self) -> Option<SecondOrderStructure> {
        Some(SecondOrderStructure {
            h: self.dt,
            c_q: self.dt * self.dt,
            c_v: self.dt,
        })
    }
    fn linearize_second_order(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        g: MatMut<'_, f64>,
        _fx: MatMut<'_, f64>,
        _fu: MatMut<'_, f64>,
    ) {
        acceleration_jacobian(&self.system, ws, x, u, g);
        semi_implicit_update(self.dt, x, &ws.xdot, x_next);
    }
}

impl<C: ContinuousDynamics> Dynamics for Rk4<C> {
    type Workspace = IntegratorWorkspace<C::Workspace>;
    fn nx(&self) -> usize {
        self.system.nx()
    }
    fn nu(&self) -> usize {
        self.system.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        workspace(&self.system)
    }
    fn step(&self, ws: &mut Self::Workspace, _k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]) {
        let h = self.dt;
        let n = x.len();
        let IntegratorWorkspace { inner, xs, k, .. } = ws;
        self.system.derivative(inner, x, u, &mut k[0]);
        for (s, c) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
            for i in 0..n {
                xs[i] = x[i] + c * h * k[s - 1][i];
            }
            self.system.derivative(inner, xs, u, &mut k[s]);
        }
        for i in 0..n {
            x_next[i] = x[i] + h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
    }
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        _k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        let h = self.dt;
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
            self.system
                .jacobians(inner, xs, u, &mut k[s], jx[s].as_mut(), ju[s].as_mut());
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
