//! Semi-implicit Euler (velocity first, then position with the new velocity;
//! Crocoddyl's) and the implicit Euler step that also takes the
//! velocity-dependent forces implicitly: step, linearisation, structure.

use super::*;

/// `v' = v + dt a`, `q' = q + dt v'` for x = (q, v) (semi-implicit Euler).
pub(super) fn semi_implicit_update(dt: f64, x: &[f64], xdot: &[f64], x_next: &mut [f64]) {
    let nq = x.len() / 2;
    for i in 0..nq {
        let v = x[nq + i] + dt * xdot[nq + i];
        x_next[nq + i] = v;
        x_next[i] = x[i] + dt * v;
    }
}

/// One (semi-)implicit Euler step: with `implicit` the velocity-implicit field
/// ā_dt, else the plain acceleration.
pub(super) fn semi_implicit_step<C: VectorField>(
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
pub(super) fn semi_implicit_linearize<C: ContinuousDynamics>(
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

pub(super) fn semi_implicit_structure(dt: f64) -> SecondOrderStructure {
    SecondOrderStructure {
        h: dt,
        c_q: dt * dt,
        c_v: dt,
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn semi_implicit_second_order<C: ContinuousDynamics>(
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
pub(super) fn acceleration_jacobian<C: ContinuousDynamics>(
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
