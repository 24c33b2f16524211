//! Forward dynamics with the friction of eq. 10 taken **implicitly** over a
//! step of length h (the velocity update of an implicit-in-friction Euler step),
//! and its analytic derivatives.
//!
//! The velocity-implicit acceleration ā of one step solves
//!
//! `M(q) ā + C(q, q̇) q̇ + g(q) + b(q̇ + h ā) = u`,
//!
//! i.e. `M (q̇' − q̇) = h (u − C q̇ − g − b(q̇'))` with `q̇' = q̇ + h ā`: backward
//! Euler in the friction, forward in the rigid-body terms. At h = 0 it is the
//! forward dynamics of eq. 11. Its map q̇ ↦ q̇' contracts for any h: at fixed
//! q it has the derivative `(M + h B')⁻¹ (M − h ∂(Cq̇)/∂q̇)` with `B' =
//! diag(b'(q̇')) > 0`, where one explicit step has `I − h M⁻¹(B' + …)`, which
//! leaves the unit circle once `h b'/M ≥ 2` (4.3 on the WAM's palm at 2 ms).
//!
//! The equation is the gradient of the strictly convex
//! `Φ(ā) = ½ āᵀ M ā − τ'ᵀ ā + (1/h) Σ_i β_i(q̇_i + h ā_i)` with
//! `τ' = u − C q̇ − g` and `β_i' = b_i`, so it has exactly one solution. Newton's
//! method finds it, each step one Cholesky factorisation of `W = M + h B'`
//! (positive definite), with a backtracking line search on the squared
//! residual, for which the Newton step is always a descent direction: it
//! converges from any start, however stiff the friction (a plain Newton step,
//! the *linearly* implicit step, over-shoots through zero on a stiff joint and
//! can grow into a limit cycle). The start is that linearly implicit step
//! `(M + h B'(q̇)) ā₀ = τ' − b(q̇)`; two to three Newton steps follow on the
//! WAM's reaches.

use crate::algorithms::{
    check, crba_from_kinematics, derivatives_after_solve, force_pass, forward_kinematics,
    friction_derivative, friction_torque, velocity_pass, ForwardDynamicsDerivatives,
};
use crate::data::Data;
use crate::linalg::{cholesky_in_place, cholesky_solve_in_place};
use crate::model::Model;

/// Newton iterations allowed per solve; it converges in far fewer (typically
/// 1–4).
const MAX_NEWTON: usize = 60;

/// `f::<N>(args)` for the sizes N ≤ 8 compiled for their n, else `any`.
macro_rules! by_size {
    ($n:expr, $f:ident($($arg:expr),*), $any:expr) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            _ => $any,
        }
    };
}

/// `L Lᵀ = A` in place (lower triangle) with the reciprocal pivots 1/L_jj in
/// `inv_diag`; false at a non-positive pivot. For the Newton solve, where
/// multiplications by the stored reciprocals replace the dependent divisions of
/// the substitutions. Sizes up to 8 are compiled for their n (unrolled loops,
/// the same arithmetic); the WAM's 4 and 7 joints are among them.
fn factor(a: &mut [f64], n: usize, inv_diag: &mut [f64]) -> bool {
    by_size!(n, factor_n(a, inv_diag), factor_any(a, n, inv_diag))
}

#[inline(always)]
fn factor_n<const N: usize>(a: &mut [f64], inv_diag: &mut [f64]) -> bool {
    factor_any(&mut a[..N * N], N, &mut inv_diag[..N])
}

#[inline(always)]
fn factor_any(a: &mut [f64], n: usize, inv_diag: &mut [f64]) -> bool {
    for j in 0..n {
        let mut d = a[j + j * n];
        for k in 0..j {
            let l = a[j + k * n];
            d -= l * l;
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        let inv = 1.0 / d;
        inv_diag[j] = inv;
        for i in (j + 1)..n {
            let mut s = a[i + j * n];
            for k in 0..j {
                s -= a[i + k * n] * a[j + k * n];
            }
            a[i + j * n] = s * inv;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place with [`factor`]'s reciprocal pivots.
fn solve(l: &[f64], n: usize, inv_diag: &[f64], b: &mut [f64]) {
    by_size!(n, solve_n(l, inv_diag, b), solve_any(l, n, inv_diag, b))
}

#[inline(always)]
fn solve_n<const N: usize>(l: &[f64], inv_diag: &[f64], b: &mut [f64]) {
    solve_any(&l[..N * N], N, &inv_diag[..N], &mut b[..N])
}

#[inline(always)]
fn solve_any(l: &[f64], n: usize, inv_diag: &[f64], b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i + k * n] * b[k];
        }
        b[i] = s * inv_diag[i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[k + i * n] * b[k];
        }
        b[i] = s * inv_diag[i];
    }
}

/// Solves `M ā + b(q̇ + h ā) = τ'` (M in `data.m`, τ' in `data.imp_tau`) into `a`
/// (to rounding: it stops after a Newton step below 1e-8 of ā, whose error is of
/// order its square). False if M is not positive definite.
fn solve_implicit(model: &Model, data: &mut Data, qd: &[f64], h: f64, a: &mut [f64]) -> bool {
    let n = model.nq();
    let Data {
        m,
        chol,
        tmp2: slope,
        imp_tau: tau,
        imp_r: r,
        imp_w: w,
        imp_step: step,
        imp_trial: trial,
        imp_b: b_w,
        imp_b_trial: b_trial,
        imp_inv_diag: inv_diag,
        ..
    } = data;
    if !model.friction.enabled || h == 0.0 {
        // Linear in ā: M ā = τ' − b(q̇), W = M, B' = b'(q̇); the explicit
        // forward dynamics' own arithmetic, so that h = 0 is it to the bit.
        friction_torque(model, qd, b_w);
        for i in 0..n {
            a[i] = tau[i] - b_w[i];
        }
        chol.copy_from_slice(m);
        if cholesky_in_place(chol, n).is_err() {
            return false;
        }
        cholesky_solve_in_place(chol, n, a);
        friction_derivative(model, qd, slope);
        return true;
    }
    // The start: the linearly implicit step (M + h B'(q̇)) ā₀ = τ' − b(q̇), i.e.
    // the first Newton iterate from q̇' = q̇.
    friction_derivative(model, qd, slope);
    friction_torque(model, qd, b_w);
    chol.copy_from_slice(m);
    for i in 0..n {
        chol[i + i * n] += h * slope[i];
        a[i] = tau[i] - b_w[i];
    }
    if !factor(chol, n, inv_diag) {
        return false;
    }
    solve(chol, n, inv_diag, a);
    for i in 0..n {
        w[i] = qd[i] + h * a[i];
    }
    // Its residual r = M ā₀ + b(w) − τ' = b(w) − b(q̇) − B' (w − q̇), since
    // M ā₀ = τ' − b(q̇) − h B' ā₀.
    friction_torque(model, w, trial);
    let mut norm = 0.0;
    for i in 0..n {
        r[i] = trial[i] - b_w[i] - slope[i] * (w[i] - qd[i]);
        b_w[i] = trial[i];
        norm += r[i] * r[i];
    }
    if at_rounding(r, tau, b_w) {
        return true;
    }
    // Newton on r(ā) = 0, backtracking on |r|²: the Newton step δ = −W⁻¹ r is a
    // descent direction of |r|² (slope −2|r|²), and W = M + h B' is positive
    // definite, so the only stationary point of |r|² is the solution. Along
    // a + tδ, with M δ = −r − h B' δ, the residual is
    // (1 − t) r − t h B' δ + b(w + t h δ) − b(w): no product with M.
    for _ in 0..MAX_NEWTON {
        friction_derivative(model, w, slope);
        chol.copy_from_slice(m);
        for j in 0..n {
            chol[j + j * n] += h * slope[j];
        }
        if !factor(chol, n, inv_diag) {
            return false;
        }
        for i in 0..n {
            step[i] = -r[i];
        }
        solve(chol, n, inv_diag, step);
        let scale = a.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let size = step.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if size <= 1e-8 * scale {
            // Newton converges quadratically: after a step this short the error
            // is of order its square, below rounding.
            for i in 0..n {
                a[i] += step[i];
            }
            return true;
        }
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..40 {
            for i in 0..n {
                trial[i] = w[i] + t * h * step[i];
            }
            friction_torque(model, trial, b_trial);
            let mut norm_t = 0.0;
            for i in 0..n {
                let rt = (1.0 - t) * r[i] - t * h * slope[i] * step[i] + b_trial[i] - b_w[i];
                norm_t += rt * rt;
            }
            if norm_t <= (1.0 - 2e-4 * t) * norm {
                for i in 0..n {
                    r[i] = (1.0 - t) * r[i] - t * h * slope[i] * step[i] + b_trial[i] - b_w[i];
                    a[i] += t * step[i];
                }
                w.copy_from_slice(trial);
                b_w.copy_from_slice(b_trial);
                norm = norm_t;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted || at_rounding(r, tau, b_w) {
            // Solved to rounding, or no decrease left in floating point.
            break;
        }
    }
    true
}

/// Whether every residual r_i = (M ā)_i + b_i − τ'_i is at rounding level
/// beside the terms it balances: |r_i| ≤ 1e-13 (|τ'_i| + |b_i|). Then ā is
/// within W⁻¹ r of the solution, below 1e-8 rad/s² on the WAM (λ_min(W) ≥
/// λ_min(M) ≈ 4e-4 kg m²).
fn at_rounding(r: &[f64], tau: &[f64], b: &[f64]) -> bool {
    r.iter()
        .zip(tau.iter().zip(b))
        .all(|(r, (t, b))| r.abs() <= 1e-13 * (t.abs() + b.abs()))
}

/// `data.chol` = the Cholesky factor of `W = M + h B'(q̇ + h ā)` and `data.tmp2`
/// = `b'(q̇ + h ā)`, exactly at `a` (the solve may leave W of the iterate
/// before its last, negligible step). False if W is not positive definite.
fn factor_at(model: &Model, data: &mut Data, qd: &[f64], h: f64, a: &[f64]) -> bool {
    let n = model.nq();
    if !model.friction.enabled || h == 0.0 {
        return true; // the linear case's factor is exact already
    }
    for i in 0..n {
        data.imp_w[i] = qd[i] + h * a[i];
    }
    friction_derivative(model, &data.imp_w, &mut data.tmp2);
    data.chol.copy_from_slice(&data.m);
    for j in 0..n {
        data.chol[j + j * n] += h * data.tmp2[j];
    }
    factor(&mut data.chol, n, &mut data.imp_inv_diag)
}

/// Kinematics, the ā = 0 passes (bias in `data.tmp`), CRBA, and τ' = u − C q̇ − g
/// into `data.imp_tau`.
fn prepare(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], u: &[f64]) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "u", u.len(), n);
    forward_kinematics(model, data, q);
    velocity_pass(model, data, qd, None);
    let mut bias = std::mem::take(&mut data.tmp);
    force_pass(data, &mut bias);
    for i in 0..n {
        data.imp_tau[i] = u[i] - bias[i];
    }
    data.tmp = bias;
    crba_from_kinematics(model, data);
}

/// The velocity-implicit acceleration ā of a step of length `h` (s): the
/// solution of `M(q) ā + C(q, q̇) q̇ + g(q) + b(q̇ + h ā) = u` (module docs), so
/// that `q̇' = q̇ + h ā` is backward Euler in the friction of eq. 10. At h = 0
/// it is the forward dynamics of eq. 11 ([`crate::forward_dynamics`]). NaN if
/// the mass matrix is not positive definite.
pub fn implicit_forward_dynamics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    h: f64,
    qdd: &mut [f64],
) {
    let n = model.nq();
    check(n, "qdd", qdd.len(), n);
    prepare(model, data, q, qd, u);
    if !solve_implicit(model, data, qd, h, qdd) {
        qdd.fill(f64::NAN);
    }
}

/// [`implicit_forward_dynamics`]'s ā and its **analytic** partial derivatives,
/// into `out` (`qdd` = ā). Differentiating `τ(q, q̇, ā) + b(q̇ + h ā) = u` (τ
/// the RNEA, armature included) at the solution, with `W = M(q) + h B'` and
/// `B' = diag(b'(q̇ + h ā))`:
/// - `∂ā/∂q = −W⁻¹ ∂τ/∂q`,
/// - `∂ā/∂q̇ = −W⁻¹ (∂τ/∂q̇ + B')`,
/// - `∂ā/∂u = W⁻¹`,
///
/// with ∂τ from [`crate::rnea_derivatives`] at (q, q̇, ā): the explicit
/// derivatives with M replaced by W and b' taken at the new velocity. NaN in
/// every output if the mass matrix is not positive definite.
pub fn implicit_forward_dynamics_derivatives(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    h: f64,
    out: &mut ForwardDynamicsDerivatives,
) {
    let n = model.nq();
    check(n, "out.qdd", out.qdd.len(), n);
    check(n, "out.dqdd_dq", out.dqdd_dq.len(), n * n);
    check(n, "out.dqdd_dqd", out.dqdd_dqd.len(), n * n);
    check(n, "out.dqdd_du", out.dqdd_du.len(), n * n);
    prepare(model, data, q, qd, u);
    if !solve_implicit(model, data, qd, h, &mut out.qdd) || !factor_at(model, data, qd, h, &out.qdd)
    {
        out.fill_nan();
        return;
    }
    // data.chol = W, data.tmp2 = b'(q̇'): what the post-solve derivatives need.
    derivatives_after_solve(model, data, out);
}

/// [`implicit_forward_dynamics_derivatives`] at a known solution `a` (the ā
/// that [`implicit_forward_dynamics`] returned for the same q, q̇, u and h,
/// e.g. in the rollout the linearisation follows): the same outputs, to the
/// bit, without solving again. `out.qdd` is set to `a`.
pub fn implicit_derivatives_at_solution(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    h: f64,
    a: &[f64],
    out: &mut ForwardDynamicsDerivatives,
) {
    let n = model.nq();
    check(n, "a", a.len(), n);
    check(n, "out.qdd", out.qdd.len(), n);
    check(n, "out.dqdd_dq", out.dqdd_dq.len(), n * n);
    check(n, "out.dqdd_dqd", out.dqdd_dqd.len(), n * n);
    check(n, "out.dqdd_du", out.dqdd_du.len(), n * n);
    prepare(model, data, q, qd, u);
    out.qdd.copy_from_slice(a);
    if !model.friction.enabled || h == 0.0 {
        // The linear case: W = M and B' = b'(q̇), as the solve leaves them.
        data.chol.copy_from_slice(&data.m);
        if cholesky_in_place(&mut data.chol, n).is_err() {
            out.fill_nan();
            return;
        }
        friction_derivative(model, qd, &mut data.tmp2);
    } else if !factor_at(model, data, qd, h, a) {
        out.fill_nan();
        return;
    }
    derivatives_after_solve(model, data, out);
}
