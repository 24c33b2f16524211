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

mod euler;
mod rk4;
mod semi_implicit;
use euler::*;
use rk4::*;
use semi_implicit::*;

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
