//! Identities and invariants of the dynamics, as property tests over random states
//! of the WAM 4-DoF and 7-DoF (friction and armature on).

use proptest::prelude::*;
use wam_model::{Data, ForwardDynamicsDerivatives, Model};

fn wam(n: usize) -> Model {
    let path = format!("{}/../../configs/wam{n}.urdf", env!("CARGO_MANIFEST_DIR"));
    let arm = [
        0.205190, 0.094428, 0.094428, 0.034628, 0.001584, 0.001641, 0.000318,
    ];
    Model::from_urdf_file(path, None, "tool")
        .unwrap()
        .with_armature(&arm[..n])
        .unwrap()
}

fn state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    (
        prop::collection::vec(-2.5..2.5f64, n),
        prop::collection::vec(-3.0..3.0f64, n),
        prop::collection::vec(-1.0..1.0f64, n),
    )
        .prop_map(move |(q, qd, u)| {
            // torques within the WAM's peak limits
            let tau_max = [82.1, 109.5, 65.2, 31.2, 12.4, 12.4, 2.2];
            let u = u.iter().zip(tau_max).map(|(a, t)| a * t).collect();
            (q, qd, u)
        })
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

fn check_mass_matrix_spd(model: &Model, q: &[f64]) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    let mut m = vec![0.0; n * n];
    wam_model::mass_matrix(model, &mut data, q, &mut m);
    for i in 0..n {
        for j in 0..n {
            prop_assert_eq!(m[i + j * n], m[j + i * n]);
        }
    }
    let mut l = m.clone();
    prop_assert!(wam_model::linalg::cholesky_in_place(&mut l, n).is_ok());
    Ok(())
}

fn check_inverse_of_forward(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    let (mut qdd, mut qdd_aba, mut tau, mut b) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    wam_model::forward_dynamics(model, &mut data, q, qd, u, &mut qdd);
    wam_model::aba(model, &mut data, q, qd, u, &mut qdd_aba);
    wam_model::rnea(model, &mut data, q, qd, &qdd, &mut tau);
    wam_model::friction_torque(model, qd, &mut b);
    for i in 0..n {
        prop_assert!(
            close(tau[i] + b[i], u[i], 1e-10),
            "joint {}: {} + {} vs {}",
            i,
            tau[i],
            b[i],
            u[i]
        );
        prop_assert!(
            close(qdd_aba[i], qdd[i], 1e-10),
            "aba {} vs cholesky {}",
            qdd_aba[i],
            qdd[i]
        );
    }
    let zero = vec![0.0; n];
    let mut g = vec![0.0; n];
    wam_model::gravity(model, &mut data, q, &mut g);
    wam_model::rnea(model, &mut data, q, &zero, &zero, &mut tau);
    for i in 0..n {
        prop_assert!(close(tau[i], g[i], 1e-12));
    }
    Ok(())
}

fn check_derivatives_by_finite_differences(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    let mut d = ForwardDynamicsDerivatives::new(model);
    wam_model::forward_dynamics_derivatives(model, &mut data, q, qd, u, &mut d);
    // Richardson's extrapolation of central differences at h and h/2,
    // (4 D(h/2) − D(h)) / 3: truncation O(h⁴), so h can be large enough that
    // rounding stays small. Plain central differences at h = 1e-6 lose about
    // cond(M)·eps·|q̈|/h (the light wrist links have |q̈| up to 1e4 rad/s²
    // under full torque): on the WAM7 they missed a correct entry by 1.7e-4
    // (1.542363 against 1.542532, which h = 1e-4 gives to 1e-6).
    let h = 1e-4;
    let rounding = 10.0 * f64::EPSILON * d.qdd.iter().fold(1.0f64, |m, v| m.max(v.abs())) / h;
    let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
    let mut central = |which: usize, j: usize, step: f64, out: &mut [f64]| {
        let (mut qp, mut qdp, mut up) = (q.to_vec(), qd.to_vec(), u.to_vec());
        let (mut qm, mut qdm, mut um) = (q.to_vec(), qd.to_vec(), u.to_vec());
        let (p, m) = match which {
            0 => (&mut qp[j], &mut qm[j]),
            1 => (&mut qdp[j], &mut qdm[j]),
            _ => (&mut up[j], &mut um[j]),
        };
        *p += step;
        *m -= step;
        wam_model::forward_dynamics(model, &mut data, &qp, &qdp, &up, &mut plus);
        wam_model::forward_dynamics(model, &mut data, &qm, &qdm, &um, &mut minus);
        for i in 0..n {
            out[i] = (plus[i] - minus[i]) / (2.0 * step);
        }
    };
    let (mut coarse, mut fine) = (vec![0.0; n], vec![0.0; n]);
    for (which, analytic) in [(0, &d.dqdd_dq), (1, &d.dqdd_dqd), (2, &d.dqdd_du)] {
        for j in 0..n {
            central(which, j, h, &mut coarse);
            central(which, j, h / 2.0, &mut fine);
            let scale = analytic.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                let fd = (4.0 * fine[i] - coarse[i]) / 3.0;
                let an = analytic[i + j * n];
                prop_assert!(
                    (fd - an).abs() <= 1e-5 * (1.0 + an.abs()) + 1e-6 * scale + rounding,
                    "d qdd[{}]/d x{}[{}]: analytic {} vs central difference {}",
                    i,
                    which,
                    j,
                    an,
                    fd
                );
            }
        }
    }
    Ok(())
}

/// Integrates (q, q̇, W) with RK4, W = ∫ q̇ᵀ(u − b(q̇)) dt, and checks that the
/// change of kinetic + potential energy equals the work W.
fn check_energy_balance(
    model: &Model,
    q0: &[f64],
    u: &[f64],
    friction: bool,
) -> Result<(), TestCaseError> {
    let model = model.clone().with_friction_enabled(friction);
    let n = model.nq();
    let mut data = Data::new(&model);
    let deriv = |data: &mut Data, x: &[f64], out: &mut [f64]| {
        let (q, qd) = x[..2 * n].split_at(n);
        let mut qdd = vec![0.0; n];
        let mut b = vec![0.0; n];
        wam_model::forward_dynamics(&model, data, q, qd, u, &mut qdd);
        wam_model::friction_torque(&model, qd, &mut b);
        out[..n].copy_from_slice(qd);
        out[n..2 * n].copy_from_slice(&qdd);
        out[2 * n] = (0..n).map(|i| qd[i] * (u[i] - b[i])).sum();
    };
    let energy = |data: &mut Data, x: &[f64]| {
        wam_model::kinetic_energy(&model, data, &x[..n], &x[n..2 * n])
            + wam_model::potential_energy(&model, data, &x[..n])
    };
    let mut x = vec![0.0; 2 * n + 1];
    x[..n].copy_from_slice(q0);
    let e0 = energy(&mut data, &x);
    let dt = 2e-4;
    let (mut k1, mut k2, mut k3, mut k4) = (x.clone(), x.clone(), x.clone(), x.clone());
    let mut tmp = x.clone();
    for _ in 0..1500 {
        deriv(&mut data, &x, &mut k1);
        for i in 0..x.len() {
            tmp[i] = x[i] + 0.5 * dt * k1[i];
        }
        deriv(&mut data, &tmp, &mut k2);
        for i in 0..x.len() {
            tmp[i] = x[i] + 0.5 * dt * k2[i];
        }
        deriv(&mut data, &tmp, &mut k3);
        for i in 0..x.len() {
            tmp[i] = x[i] + dt * k3[i];
        }
        deriv(&mut data, &tmp, &mut k4);
        for i in 0..x.len() {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    let e1 = energy(&mut data, &x);
    let work = x[2 * n];
    prop_assert!(
        ((e1 - e0) - work).abs() < 1e-6 * (1.0 + work.abs() + e0.abs()),
        "energy change {} vs work {} (friction {})",
        e1 - e0,
        work,
        friction
    );
    Ok(())
}

/// A point on every chain link (the tip's origin among them): its position is
/// the tool point at the tip, and its Jacobian is the central difference of
/// its position (the collision spheres of ofc-costs stand on these two).
fn check_link_points(model: &Model, q: &[f64], offset: [f64; 3]) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    wam_model::forward_kinematics(model, &mut data, q);
    let tip = model.chain_links.last().unwrap();
    let p_tip = wam_model::link_point(&data, tip, [0.0; 3]);
    for (a, b) in p_tip.iter().zip(data.tool_position()) {
        prop_assert!(
            (a - b).abs() < 1e-12,
            "tip {p_tip:?} vs tool {:?}",
            data.tool_position()
        );
    }
    let h = 1e-6;
    let mut jac = vec![0.0; 3 * n];
    for link in &model.chain_links {
        wam_model::forward_kinematics(model, &mut data, q);
        let p = wam_model::link_point(&data, link, offset);
        wam_model::link_point_jacobian(&data, link, p, &mut jac);
        for j in 0..n {
            let mut qp = q.to_vec();
            qp[j] += h;
            wam_model::forward_kinematics(model, &mut data, &qp);
            let pp = wam_model::link_point(&data, link, offset);
            qp[j] -= 2.0 * h;
            wam_model::forward_kinematics(model, &mut data, &qp);
            let pm = wam_model::link_point(&data, link, offset);
            for i in 0..3 {
                let fd = (pp[i] - pm[i]) / (2.0 * h);
                prop_assert!(
                    (jac[3 * j + i] - fd).abs() < 1e-7,
                    "{}: ∂p{i}/∂q{j} {} vs {fd}",
                    link.name,
                    jac[3 * j + i]
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_wam4((q, _, _) in state(4)) {
        check_mass_matrix_spd(&wam(4), &q)?;
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_wam7((q, _, _) in state(7)) {
        check_mass_matrix_spd(&wam(7), &q)?;
    }

    #[test]
    fn inverse_dynamics_inverts_forward_dynamics_wam4((q, qd, u) in state(4)) {
        check_inverse_of_forward(&wam(4), &q, &qd, &u)?;
    }

    #[test]
    fn inverse_dynamics_inverts_forward_dynamics_wam7((q, qd, u) in state(7)) {
        check_inverse_of_forward(&wam(7), &q, &qd, &u)?;
    }

    #[test]
    fn analytic_derivatives_match_central_differences_wam4((q, qd, u) in state(4)) {
        check_derivatives_by_finite_differences(&wam(4), &q, &qd, &u)?;
    }

    #[test]
    fn analytic_derivatives_match_central_differences_wam7((q, qd, u) in state(7)) {
        check_derivatives_by_finite_differences(&wam(7), &q, &qd, &u)?;
    }

    #[test]
    fn link_point_jacobians_match_central_differences(
        (q, _, _) in state(7),
        offset in prop::array::uniform3(-0.2..0.2f64),
    ) {
        check_link_points(&wam(4), &q[..4], offset)?;
        check_link_points(&wam(7), &q, offset)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    #[test]
    fn energy_change_equals_work_of_torque_and_friction_wam4((q, _, u) in state(4), friction in any::<bool>()) {
        let u: Vec<f64> = u.iter().map(|v| v * 0.1).collect();
        check_energy_balance(&wam(4), &q, &u, friction)?;
    }

    #[test]
    fn energy_change_equals_work_of_torque_and_friction_wam7((q, _, u) in state(7), friction in any::<bool>()) {
        let u: Vec<f64> = u.iter().map(|v| v * 0.05).collect();
        check_energy_balance(&wam(7), &q, &u, friction)?;
    }
}

#[test]
fn passive_frictionless_arm_conserves_energy() {
    let model = wam(4);
    let q0 = [0.3, -0.5, 0.7, 1.4];
    check_energy_balance(&model, &q0, &[0.0; 4], false).unwrap();
}
