//! Explicit Euler, the paper's eq. 4: `x' = x + dt f(x, u)`, its
//! linearisation `A = I + dt ∂f/∂x`, `B = dt ∂f/∂u`, and its second-order
//! structure.

use super::*;

/// `x' = x + dt ẋ` (explicit Euler).
pub(super) fn euler_update(dt: f64, x: &[f64], xdot: &[f64], x_next: &mut [f64]) {
    for i in 0..x.len() {
        x_next[i] = x[i] + dt * xdot[i];
    }
}

pub(super) fn euler_step<C: VectorField>(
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
pub(super) fn euler_linearize<C: ContinuousDynamics>(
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

pub(super) fn euler_structure<C: VectorField>(c: &C, dt: f64) -> Option<SecondOrderStructure> {
    (c.is_second_order() && c.nx().is_multiple_of(2)).then_some(SecondOrderStructure {
        h: dt,
        c_q: 0.0,
        c_v: dt,
    })
}

pub(super) fn euler_second_order<C: ContinuousDynamics>(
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
