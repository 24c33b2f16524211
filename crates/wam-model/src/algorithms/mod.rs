//! The rigid-body algorithms, all written in the world (base) frame, in which a
//! serial chain needs no frame changes between bodies (Featherstone 2008, ch. 5–7;
//! Carpentier & Mansard, RSS 2018).
//!
//! Dimensions: `n = model.nq()`. Joint vectors (`q`, `qd`, `qdd`, `u`, `tau`) have
//! length n; n×n matrices are column-major slices of length n² (element (i, j) at
//! `i + j·n`), the layout of faer and nalgebra. Every output is overwritten
//! completely. Lengths are checked with `assert!` (a wrong length is a bug in the
//! caller, not bad input).

mod derivatives;
pub(crate) use derivatives::derivatives_after_solve;
pub use derivatives::{forward_dynamics_derivatives, rnea_derivatives, ForwardDynamicsDerivatives};

use crate::data::Data;
use crate::linalg::{cholesky_in_place, cholesky_inverse, cholesky_solve_in_place, matmul_square};
use crate::model::{joint_transform, JointKind, Model};
use crate::spatial::{
    add3, add6, axpy6, cross3, cross_force, cross_motion, dot3, dot6, mat3_mul, mat3_vec, mat6_vec,
    mat6t_vec, Mat6, Vec3, Vec6,
};

#[inline(always)]
pub(crate) fn check(n: usize, what: &str, len: usize, expected: usize) {
    assert!(
        len == expected,
        "{what}: length {len}, expected {expected} (model has {n} joints)"
    );
}

/// Spatial acceleration of the base that stands for gravity: `[0; −g]`.
#[inline(always)]
pub(crate) fn gravity_acceleration(model: &Model) -> Vec6 {
    let g = model.gravity;
    [0.0, 0.0, 0.0, -g[0], -g[1], -g[2]]
}

/// Forward kinematics: the placement of every body and of the tool in the base
/// frame, the world motion subspaces S_i and the world inertias. Read the results
/// with [`Data::tool_position`], [`Data::tool_rotation`], [`Data::body_placement`].
///
/// Body i: R_i = R_{i−1} R^0_i Rot(a_i, q_i), p_i = p_{i−1} + R_{i−1} p^0_i, where
/// (R^0_i, p^0_i) is joint i's placement in body i−1 and a_i its axis. Tool:
/// (R_n R_tool, p_n + R_n p_tool).
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nq();
    check(n, "q", q.len(), n);
    let mut rot = crate::spatial::IDENTITY3;
    let mut pos = [0.0; 3];
    for (i, joint) in model.joints.iter().enumerate() {
        let t = joint_transform(joint, q[i]);
        pos = add3(mat3_vec(&rot, t.pos), pos);
        rot = mat3_mul(&rot, &t.rot);
        data.body_rot[i] = rot;
        data.body_pos[i] = pos;
        let w = mat3_vec(&rot, joint.axis);
        data.s[i] = match joint.kind {
            JointKind::Revolute => {
                let v = cross3(pos, w);
                [w[0], w[1], w[2], v[0], v[1], v[2]]
            }
            JointKind::Prismatic => [0.0, 0.0, 0.0, w[0], w[1], w[2]],
        };
        data.inertia[i] = joint.inertia.transformed(&rot, pos);
    }
    data.tool_pos = add3(mat3_vec(&rot, model.tool.pos), pos);
    data.tool_rot = mat3_mul(&rot, &model.tool.rot);
}

/// The tool's 6×n geometric Jacobian, world-aligned, at the tool origin:
/// rows 0–2 the linear velocity ṗ_tool, rows 3–5 the angular velocity ω (both in
/// the base frame), so `[ṗ; ω] = J q̇` (Pinocchio's LOCAL_WORLD_ALIGNED). Runs
/// forward kinematics. `jac` is 6×n column-major.
///
/// Column j (revolute): `[ω_j × (p_tool − p_j); ω_j]`; (prismatic): `[a_j; 0]`.
pub fn tool_jacobian(model: &Model, data: &mut Data, q: &[f64], jac: &mut [f64]) {
    let n = model.nq();
    check(n, "jacobian", jac.len(), 6 * n);
    forward_kinematics(model, data, q);
    jacobian_from_kinematics(data, jac);
}

/// The tool Jacobian from the kinematics already in `data` (no recomputation).
pub fn jacobian_from_kinematics(data: &Data, jac: &mut [f64]) {
    let p = data.tool_pos;
    for (j, s) in data.s.iter().enumerate() {
        let w = [s[0], s[1], s[2]];
        let v = add3([s[3], s[4], s[5]], cross3(w, p));
        let col = &mut jac[6 * j..6 * j + 6];
        col[..3].copy_from_slice(&v);
        col[3..].copy_from_slice(&w);
    }
}

/// The base-frame position of the point `offset` (m, in the frame of the
/// chain link `link`), from the kinematics already in `data`.
pub fn link_point(data: &Data, link: &crate::model::ChainLink, offset: Vec3) -> Vec3 {
    let local = add3(mat3_vec(&link.placement.rot, offset), link.placement.pos);
    match link.body {
        Some(i) => add3(mat3_vec(&data.body_rot[i], local), data.body_pos[i]),
        None => local,
    }
}

/// The 3×n linear Jacobian (column-major) of a point `p` (base frame) moving
/// with the chain link `link`, from the kinematics already in `data`: column j
/// is `ω_j × (p − p_j)` (revolute) or `a_j` (prismatic) for the joints that
/// move the link, 0 for the others.
pub fn link_point_jacobian(data: &Data, link: &crate::model::ChainLink, p: Vec3, jac: &mut [f64]) {
    check(data.n, "point jacobian", jac.len(), 3 * data.n);
    jac.fill(0.0);
    let Some(body) = link.body else {
        return;
    };
    for (j, s) in data.s.iter().enumerate().take(body + 1) {
        let w = [s[0], s[1], s[2]];
        let v = add3([s[3], s[4], s[5]], cross3(w, p));
        jac[3 * j..3 * j + 3].copy_from_slice(&v);
    }
}

/// Velocity/acceleration outward pass and body forces (after kinematics):
/// v_i = v_{i−1} + S_i q̇_i, a_i = a_{i−1} + S_i q̈_i + v_i ×ₘ S_i q̇_i (a_{−1} =
/// gravity), f_i = I_i a_i + v_i ×* I_i v_i. `qdd = None` means q̈ = 0.
#[inline]
pub(crate) fn velocity_pass(model: &Model, data: &mut Data, qd: &[f64], qdd: Option<&[f64]>) {
    let mut v = [0.0; 6];
    let mut a = gravity_acceleration(model);
    for i in 0..data.n {
        let s = data.s[i];
        axpy6(&mut v, qd[i], &s);
        if let Some(qdd) = qdd {
            axpy6(&mut a, qdd[i], &s);
        }
        let vs = cross_motion(&v, &s);
        axpy6(&mut a, qd[i], &vs);
        data.v[i] = v;
        data.a[i] = a;
        let iv = data.inertia[i].mul_motion(&v);
        data.f[i] = add6(&data.inertia[i].mul_motion(&a), &cross_force(&v, &iv));
    }
}

/// Backward pass: F_i = f_i + F_{i+1} (in place in `data.f`), τ_i = S_i·F_i.
#[inline]
pub(crate) fn force_pass(data: &mut Data, tau: &mut [f64]) {
    let n = data.n;
    for i in (0..n).rev() {
        if i + 1 < n {
            let next = data.f[i + 1];
            data.f[i] = add6(&data.f[i], &next);
        }
        tau[i] = dot6(&data.s[i], &data.f[i]);
    }
}

/// Inverse dynamics by the recursive Newton–Euler algorithm (paper eq. 9 without
/// friction): `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`, armature included in M.
/// Friction is not included: add [`friction_torque`] for the full eq. 9.
pub fn rnea(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "qdd", qdd.len(), n);
    check(n, "tau", tau.len(), n);
    forward_kinematics(model, data, q);
    velocity_pass(model, data, qd, Some(qdd));
    force_pass(data, tau);
    for i in 0..n {
        tau[i] += model.armature[i] * qdd[i];
    }
}

/// Gravity torques `g(q) = RNEA(q, 0, 0)`.
pub fn gravity(model: &Model, data: &mut Data, q: &[f64], g: &mut [f64]) {
    let n = model.nq();
    check(n, "g", g.len(), n);
    forward_kinematics(model, data, q);
    let a0 = gravity_acceleration(model);
    for i in (0..n).rev() {
        let f = data.inertia[i].mul_motion(&a0);
        data.f[i] = if i + 1 < n {
            add6(&f, &data.f[i + 1])
        } else {
            f
        };
        g[i] = dot6(&data.s[i], &data.f[i]);
    }
}

/// `C(q, q̇) q̇ + g(q) = RNEA(q, q̇, 0)`.
pub fn nonlinear_effects(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], out: &mut [f64]) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "out", out.len(), n);
    forward_kinematics(model, data, q);
    velocity_pass(model, data, qd, None);
    force_pass(data, out);
}

/// Composite inertias I^C_i = Σ_{k≥i} I_k and the mass matrix from them
/// (composite-rigid-body algorithm in the world frame):
/// `M_ij = S_i · I^C_i S_j` for i ≥ j, plus armature on the diagonal.
#[inline]
pub(crate) fn crba_from_kinematics(model: &Model, data: &mut Data) {
    let n = data.n;
    for i in (0..n).rev() {
        let mut c = data.inertia[i];
        if i + 1 < n {
            c.add_assign(&data.ic[i + 1]);
        }
        data.ic[i] = c;
        data.ics[i] = c.mul_motion(&data.s[i]);
    }
    for i in 0..n {
        for j in 0..=i {
            let mij = dot6(&data.ics[i], &data.s[j]);
            data.m[i + j * n] = mij;
            data.m[j + i * n] = mij;
        }
        data.m[i + i * n] += model.armature[i];
    }
}

/// The joint-space inertia matrix M(q) (n×n, column-major, symmetric) by the
/// composite-rigid-body algorithm, armature included.
pub fn mass_matrix(model: &Model, data: &mut Data, q: &[f64], m: &mut [f64]) {
    let n = model.nq();
    check(n, "M", m.len(), n * n);
    forward_kinematics(model, data, q);
    crba_from_kinematics(model, data);
    m.copy_from_slice(&data.m);
}

/// Joint friction of the paper's eq. 10:
/// `b_i(q̇_i) = b_c,i · (2/π) · arctan(s · q̇_i) + B_i · q̇_i`, zero if friction is
/// disabled in the model.
pub fn friction_torque(model: &Model, qd: &[f64], b: &mut [f64]) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "b", b.len(), n);
    let fr = &model.friction;
    if !fr.enabled {
        b.fill(0.0);
        return;
    }
    let s = fr.steepness;
    for i in 0..n {
        b[i] = fr.coulomb[i] * std::f64::consts::FRAC_2_PI * (s * qd[i]).atan()
            + fr.viscous[i] * qd[i];
    }
}

/// ∂b_i/∂q̇_i of eq. 10: `b_c,i · (2/π) · s / (1 + (s q̇_i)²) + B_i` (b is diagonal
/// in q̇); zero if friction is disabled.
pub fn friction_derivative(model: &Model, qd: &[f64], db: &mut [f64]) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "db", db.len(), n);
    let fr = &model.friction;
    if !fr.enabled {
        db.fill(0.0);
        return;
    }
    let s = fr.steepness;
    for i in 0..n {
        let x = s * qd[i];
        db[i] = fr.coulomb[i] * std::f64::consts::FRAC_2_PI * s / (1.0 + x * x) + fr.viscous[i];
    }
}

/// Forward dynamics, paper eq. 11: `q̈ = M(q)⁻¹ (u − C(q, q̇) q̇ − g(q) − b(q̇))`,
/// by CRBA + RNEA bias + Cholesky of M. Friction b as configured in the model.
pub fn forward_dynamics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    qdd: &mut [f64],
) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "u", u.len(), n);
    check(n, "qdd", qdd.len(), n);
    forward_kinematics(model, data, q);
    velocity_pass(model, data, qd, None);
    let mut bias = std::mem::take(&mut data.tmp);
    force_pass(data, &mut bias);
    friction_torque(model, qd, &mut data.tmp2);
    for i in 0..n {
        qdd[i] = u[i] - bias[i] - data.tmp2[i];
    }
    data.tmp = bias;
    crba_from_kinematics(model, data);
    data.chol.copy_from_slice(&data.m);
    if cholesky_in_place(&mut data.chol, n).is_err() {
        // A singular mass matrix has no forward dynamics: NaN, which callers
        // (the solver, the plant) report instead of a panic.
        qdd.fill(f64::NAN);
        return;
    }
    cholesky_solve_in_place(&data.chol, n, qdd);
}

/// Forward dynamics (eq. 11) by the articulated-body algorithm in the world frame,
/// O(n): the same result as [`forward_dynamics`] without forming M.
pub fn aba(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    check(n, "u", u.len(), n);
    check(n, "qdd", qdd.len(), n);
    forward_kinematics(model, data, q);
    friction_torque(model, qd, &mut data.tau_aba);
    let mut v = [0.0; 6];
    for i in 0..n {
        let s = data.s[i];
        axpy6(&mut v, qd[i], &s);
        data.v[i] = v;
        let mut c = cross_motion(&v, &s);
        for c in c.iter_mut() {
            *c *= qd[i];
        }
        data.c_aba[i] = c;
        data.ia[i] = data.inertia[i].to_matrix();
        let iv = data.inertia[i].mul_motion(&v);
        data.pa[i] = cross_force(&v, &iv);
        data.tau_aba[i] = u[i] - data.tau_aba[i];
    }
    for i in (0..n).rev() {
        let s = data.s[i];
        let ui = mat6_vec(&data.ia[i], &s);
        let d = dot6(&s, &ui) + model.armature[i];
        let uu = data.tau_aba[i] - dot6(&s, &data.pa[i]);
        data.u_aba[i] = ui;
        data.d_aba[i] = d;
        data.tau_aba[i] = uu;
        if i > 0 {
            let inv_d = 1.0 / d;
            let mut ia: Mat6 = data.ia[i];
            for r in 0..6 {
                for k in 0..6 {
                    ia[r][k] -= ui[r] * ui[k] * inv_d;
                }
            }
            let mut pa = add6(&data.pa[i], &mat6_vec(&ia, &data.c_aba[i]));
            axpy6(&mut pa, uu * inv_d, &ui);
            let parent = &mut data.ia[i - 1];
            for r in 0..6 {
                for k in 0..6 {
                    parent[r][k] += ia[r][k];
                }
            }
            data.pa[i - 1] = add6(&data.pa[i - 1], &pa);
        }
    }
    let mut a = gravity_acceleration(model);
    for i in 0..n {
        a = add6(&a, &data.c_aba[i]);
        let qddi = (data.tau_aba[i] - dot6(&data.u_aba[i], &a)) / data.d_aba[i];
        qdd[i] = qddi;
        axpy6(&mut a, qddi, &data.s[i]);
        data.a[i] = a;
    }
}

/// Kinetic energy ½ q̇ᵀ M(q) q̇ (armature included) (J).
pub fn kinetic_energy(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> f64 {
    let n = model.nq();
    check(n, "qd", qd.len(), n);
    forward_kinematics(model, data, q);
    crba_from_kinematics(model, data);
    let mut e = 0.0;
    for j in 0..n {
        for i in 0..n {
            e += qd[i] * data.m[i + j * n] * qd[j];
        }
    }
    0.5 * e
}

/// Potential energy in gravity, `−Σ_i m_i g · c_i` (J), zero at the base origin.
pub fn potential_energy(model: &Model, data: &mut Data, q: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    -data
        .inertia
        .iter()
        .map(|b| dot3(model.gravity, b.h))
        .sum::<f64>()
}
