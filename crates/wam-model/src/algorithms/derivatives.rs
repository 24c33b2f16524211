//! The analytic derivatives of the dynamics: of inverse dynamics (RNEA,
//! Carpentier & Mansard, RSS 2018, specialised to a serial chain in the world
//! frame) and, through M⁻¹, of forward dynamics (eq. 9–11) with the friction
//! of eq. 10.

use super::*;

/// Output buffers of [`forward_dynamics_derivatives`] (and of
/// [`crate::implicit_forward_dynamics_derivatives`], where `qdd` is the
/// velocity-implicit acceleration ā): q̈ and its partial derivatives, all
/// column-major n×n except `qdd`.
#[derive(Clone, Debug)]
pub struct ForwardDynamicsDerivatives {
    /// q̈ = FD(q, q̇, u) (eq. 11), length n.
    pub qdd: Vec<f64>,
    /// ∂q̈/∂q (n×n).
    pub dqdd_dq: Vec<f64>,
    /// ∂q̈/∂q̇ (n×n), friction included.
    pub dqdd_dqd: Vec<f64>,
    /// ∂q̈/∂u = M(q)⁻¹ (n×n).
    pub dqdd_du: Vec<f64>,
}

impl ForwardDynamicsDerivatives {
    /// Zeroed buffers for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nq();
        Self {
            qdd: vec![0.0; n],
            dqdd_dq: vec![0.0; n * n],
            dqdd_dqd: vec![0.0; n * n],
            dqdd_du: vec![0.0; n * n],
        }
    }

    /// NaN in every output (no forward dynamics at a singular mass matrix).
    pub(crate) fn fill_nan(&mut self) {
        for v in [
            &mut self.qdd,
            &mut self.dqdd_dq,
            &mut self.dqdd_dqd,
            &mut self.dqdd_du,
        ] {
            v.fill(f64::NAN);
        }
    }
}

/// Partial derivatives of inverse dynamics (RNEA, rigid body only, no friction)
/// at (q, q̇, q̈): `∂τ/∂q` and `∂τ/∂q̇` (n×n column-major), written to
/// `dtau_dq`, `dtau_dqd`; `tau` receives τ itself.
///
/// Carpentier & Mansard (RSS 2018), specialised to a serial chain in the world
/// frame. With Ψ̇_j = v_{j−1} ×ₘ S_j, Ψ̈_j = a_{j−1} ×ₘ S_j + v_{j−1} ×ₘ Ψ̇_j,
/// B_k x = I_k (x ×ₘ v_k) + x ×* (I_k v_k) + v_k ×* (I_k x), composites
/// I^C_i = Σ_{k≥i} I_k, B^C_i = Σ_{k≥i} B_k and subtree forces F_i:
/// - ∂τ_i/∂q_j = S_i · (I^C_i Ψ̈_j + B^C_i Ψ̇_j) for i ≥ j,
///   S_i · (I^C_j Ψ̈_j + B^C_j Ψ̇_j + S_j ×* F_j) for i < j;
/// - ∂τ_i/∂q̇_j = S_i · (2 I^C_k Ψ̇_j + B^C_k S_j) with k = max(i, j).
pub fn rnea_derivatives(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &mut [f64],
    dtau_dq: &mut [f64],
    dtau_dqd: &mut [f64],
) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "qdd", qdd.len(), n);
    check(n, "tau", tau.len(), n);
    check(n, "dtau_dq", dtau_dq.len(), n * n);
    check(n, "dtau_dqd", dtau_dqd.len(), n * n);
    forward_kinematics(model, data, q);
    crba_from_kinematics(model, data);
    velocity_pass(model, data, qd, Some(qdd));
    force_pass(data, tau);
    for i in 0..n {
        tau[i] += model.armature[i] * qdd[i];
    }
    derivatives_from_passes(model, data);
    dtau_dq.copy_from_slice(&data.dtau_dq);
    dtau_dqd.copy_from_slice(&data.dtau_dqd);
}

/// The B_k matrix of body k at velocity v (see [`rnea_derivatives`]):
/// B = −A − Aᵀ + H(I v) with A = I [v×ₘ] and H(h) x = x ×* h.
#[inline(always)]
fn coriolis_matrix(i: &crate::spatial::SpatialInertia, v: &Vec6) -> Mat6 {
    // With I = [[Io, X], [Xᵀ, m]] (X = [h]×) and [v×ₘ] = [[W, 0], [U, W]]
    // (W = [ω]×, U = [v_O]×): A = I [v×ₘ] = [[Io W + X U, X W], [Xᵀ W + m U, m W]].
    let sk = |x: [f64; 3]| [[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]];
    let w = sk([v[0], v[1], v[2]]);
    let u = sk([v[3], v[4], v[5]]);
    let x = sk(i.h);
    let m = i.mass;
    let iow = mat3_mul(&i.i_o, &w);
    let xu = mat3_mul(&x, &u);
    let xw = mat3_mul(&x, &w);
    // Xᵀ W = −X W
    let mut a = [[0.0; 6]; 6];
    for r in 0..3 {
        for c in 0..3 {
            a[r][c] = iow[r][c] + xu[r][c];
            a[r][c + 3] = xw[r][c];
            a[r + 3][c] = -xw[r][c] + m * u[r][c];
            a[r + 3][c + 3] = m * w[r][c];
        }
    }
    let h = i.mul_motion(v);
    let (nx, fx) = (sk([h[0], h[1], h[2]]), sk([h[3], h[4], h[5]]));
    let mut b = [[0.0; 6]; 6];
    for r in 0..6 {
        for c in 0..6 {
            b[r][c] = -a[r][c] - a[c][r];
        }
    }
    // + H(I v) = [[−[n]×, −[f]×], [−[f]×, 0]]
    for r in 0..3 {
        for c in 0..3 {
            b[r][c] -= nx[r][c];
            b[r][c + 3] -= fx[r][c];
            b[r + 3][c] -= fx[r][c];
        }
    }
    b
}

/// The derivative sweep after kinematics, CRBA and the velocity/force passes.
fn derivatives_from_passes(model: &Model, data: &mut Data) {
    let n = data.n;
    let mut v_prev = [0.0; 6];
    let mut a_prev = gravity_acceleration(model);
    for j in 0..n {
        let s = data.s[j];
        let pd = cross_motion(&v_prev, &s);
        let pdd = add6(&cross_motion(&a_prev, &s), &cross_motion(&v_prev, &pd));
        data.psi_d[j] = pd;
        data.psi_dd[j] = pdd;
        v_prev = data.v[j];
        a_prev = data.a[j];
    }
    for k in (0..n).rev() {
        let mut b = coriolis_matrix(&data.inertia[k], &data.v[k]);
        if k + 1 < n {
            let next = &data.bc[k + 1];
            for r in 0..6 {
                for c in 0..6 {
                    b[r][c] += next[r][c];
                }
            }
        }
        data.bc[k] = b;
        data.btc_s[k] = mat6t_vec(&b, &data.s[k]);
    }
    for j in 0..n {
        let s_j = data.s[j];
        let pd = data.psi_d[j];
        let pdd = data.psi_dd[j];
        // rows i >= j
        for i in j..n {
            data.dtau_dq[i + j * n] = dot6(&data.ics[i], &pdd) + dot6(&data.btc_s[i], &pd);
            data.dtau_dqd[i + j * n] = 2.0 * dot6(&data.ics[i], &pd) + dot6(&data.btc_s[i], &s_j);
        }
        if j > 0 {
            let icj = &data.ic[j];
            let bcj = &data.bc[j];
            let g = add6(
                &add6(&icj.mul_motion(&pdd), &mat6_vec(bcj, &pd)),
                &cross_force(&s_j, &data.f[j]),
            );
            let mut hv = icj.mul_motion(&pd);
            for x in hv.iter_mut() {
                *x *= 2.0;
            }
            let hv = add6(&hv, &mat6_vec(bcj, &s_j));
            for i in 0..j {
                data.dtau_dq[i + j * n] = dot6(&data.s[i], &g);
                data.dtau_dqd[i + j * n] = dot6(&data.s[i], &hv);
            }
        }
    }
}

/// Forward dynamics (eq. 11, friction as configured) and its **analytic** partial
/// derivatives: differentiating `τ(q, q̇, q̈) + b(q̇) = u` gives
/// `∂q̈/∂q = −M⁻¹ ∂τ/∂q`, `∂q̈/∂q̇ = −M⁻¹ (∂τ/∂q̇ + diag(b'(q̇)))`, `∂q̈/∂u = M⁻¹`,
/// with ∂τ from [`rnea_derivatives`] at q̈ = FD(q, q̇, u).
///
/// A singular mass matrix writes NaN into every output.
pub fn forward_dynamics_derivatives(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    out: &mut ForwardDynamicsDerivatives,
) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "u", u.len(), n);
    check(n, "out.qdd", out.qdd.len(), n);
    check(n, "out.dqdd_dq", out.dqdd_dq.len(), n * n);
    check(n, "out.dqdd_dqd", out.dqdd_dqd.len(), n * n);
    check(n, "out.dqdd_du", out.dqdd_du.len(), n * n);
    forward_kinematics(model, data, q);
    velocity_pass(model, data, qd, None);
    let mut bias = std::mem::take(&mut data.tmp);
    force_pass(data, &mut bias);
    friction_torque(model, qd, &mut data.tmp2);
    for i in 0..n {
        out.qdd[i] = u[i] - bias[i] - data.tmp2[i];
    }
    data.tmp = bias;
    crba_from_kinematics(model, data);
    data.chol.copy_from_slice(&data.m);
    if cholesky_in_place(&mut data.chol, n).is_err() {
        out.fill_nan();
        return;
    }
    cholesky_solve_in_place(&data.chol, n, &mut out.qdd);
    friction_derivative(model, qd, &mut data.tmp2);
    derivatives_after_solve(model, data, out);
}

/// The derivatives of `τ(q, q̇, ā) + f(q̇, ā) = u` for an acceleration ā already
/// solved (in `out.qdd`), when `∂f/∂ā` is diagonal-plus-M: with `data.chol`
/// the Cholesky factor of `W = ∂(τ + f)/∂ā`, `data.tmp2` the diagonal of
/// `∂f/∂q̇`, and kinematics, CRBA and the ā = 0 velocity and force passes in
/// `data`: `∂ā/∂u = W⁻¹`, `∂ā/∂q = −W⁻¹ ∂τ/∂q`, `∂ā/∂q̇ = −W⁻¹ (∂τ/∂q̇ +
/// diag(tmp2))`, with ∂τ the RNEA derivatives at ā.
pub(crate) fn derivatives_after_solve(
    model: &Model,
    data: &mut Data,
    out: &mut ForwardDynamicsDerivatives,
) {
    let n = model.nq();
    cholesky_inverse(&data.chol, n, &mut out.dqdd_du);
    // At the actual q̈, by linearity in q̈ (data.f holds the subtree forces F_k of
    // the q̈ = 0 pass): a_k += σ_k, F_k += Σ_{m≥k} I_m σ_m with σ_k = Σ_{l≤k} S_l q̈_l.
    let mut sigma = [0.0; 6];
    for k in 0..n {
        axpy6(&mut sigma, out.qdd[k], &data.s[k]);
        data.a[k] = add6(&data.a[k], &sigma);
        data.ics[k] = data.inertia[k].mul_motion(&sigma); // scratch, restored below
    }
    let mut df = [0.0; 6];
    for k in (0..n).rev() {
        df = add6(&df, &data.ics[k]);
        data.f[k] = add6(&data.f[k], &df);
        data.ics[k] = data.ic[k].mul_motion(&data.s[k]);
    }
    derivatives_from_passes(model, data);
    for i in 0..n {
        data.dtau_dqd[i + i * n] += data.tmp2[i];
    }
    // ∂q̈/∂x = −M⁻¹ ∂τ/∂x.
    for x in data.dtau_dq.iter_mut().chain(data.dtau_dqd.iter_mut()) {
        *x = -*x;
    }
    matmul_square(&out.dqdd_du, n, &data.dtau_dq, n, &mut out.dqdd_dq);
    matmul_square(&out.dqdd_du, n, &data.dtau_dqd, n, &mut out.dqdd_dqd);
}
