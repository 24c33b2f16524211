//! The classical fourth-order Runge–Kutta step and its linearisation (the
//! chain rule through the four stages).

use super::*;

pub(super) fn rk4_step<C: VectorField>(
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
pub(super) fn rk4_linearize<C: ContinuousDynamics>(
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

/// RK4 declares no structure (its linearisation is dense); asked anyway, it
/// answers as the trait's default does, from `[f_x f_u]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn rk4_second_order<C: ContinuousDynamics>(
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
