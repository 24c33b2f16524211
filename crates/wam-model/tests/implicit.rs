//! The velocity-implicit acceleration (`implicit_aba`) and its analytic
//! derivatives: the defining equation, central differences, the friction's
//! secant slope, and h = 0 equal to the explicit forward dynamics to the bit.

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

/// Joint velocities both near rest (where the arctan is steep and the secant
/// takes its series branch) and at speed.
fn state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    let speed = prop_oneof![-3.0..3.0f64, -0.2..0.2f64, -1e-4..1e-4f64];
    (
        prop::collection::vec(-2.5..2.5f64, n),
        prop::collection::vec(speed, n),
        prop::collection::vec(-1.0..1.0f64, n),
    )
        .prop_map(move |(q, qd, u)| {
            let tau_max = [82.1, 109.5, 65.2, 31.2, 12.4, 12.4, 2.2];
            let u = u.iter().zip(tau_max).map(|(a, t)| a * t).collect();
            (q, qd, u)
        })
}

/// RNEA(q, q̇, ā) + b(q̇) + h D(q̇) ā = u, and the Cholesky route agrees with ABA.
fn check_defining_equation(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    h: f64,
) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    let (mut a, mut tau, mut b, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    wam_model::implicit_aba(model, &mut data, q, qd, u, h, &mut a);
    wam_model::rnea(model, &mut data, q, qd, &a, &mut tau);
    wam_model::friction_torque(model, qd, &mut b);
    wam_model::friction_secant(model, qd, &mut d);
    let mut out = ForwardDynamicsDerivatives::new(model);
    wam_model::implicit_forward_dynamics_derivatives(model, &mut data, q, qd, u, h, &mut out);
    for i in 0..n {
        let lhs = tau[i] + b[i] + h * d[i] * a[i];
        prop_assert!(
            (lhs - u[i]).abs() <= 1e-9 * (1.0 + u[i].abs()),
            "joint {i}: {lhs} vs u = {}",
            u[i]
        );
        prop_assert!((out.qdd[i] - a[i]).abs() <= 1e-9 * (1.0 + a[i].abs()));
    }
    Ok(())
}

fn check_derivatives(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    h: f64,
) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    let mut d = ForwardDynamicsDerivatives::new(model);
    wam_model::implicit_forward_dynamics_derivatives(model, &mut data, q, qd, u, h, &mut d);
    let eps = 1e-6;
    let rounding = 10.0 * f64::EPSILON * d.qdd.iter().fold(1.0f64, |m, v| m.max(v.abs())) / eps;
    let (mut plus, mut minus) = (vec![0.0; n], vec![0.0; n]);
    for (which, analytic) in [(0, &d.dqdd_dq), (1, &d.dqdd_dqd), (2, &d.dqdd_du)] {
        let scale = analytic.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for j in 0..n {
            let mut xp = [q.to_vec(), qd.to_vec(), u.to_vec()];
            let mut xm = xp.clone();
            xp[which][j] += eps;
            xm[which][j] -= eps;
            wam_model::implicit_aba(model, &mut data, &xp[0], &xp[1], &xp[2], h, &mut plus);
            wam_model::implicit_aba(model, &mut data, &xm[0], &xm[1], &xm[2], h, &mut minus);
            for i in 0..n {
                let fd = (plus[i] - minus[i]) / (2.0 * eps);
                let an = analytic[i + j * n];
                prop_assert!(
                    (fd - an).abs() <= 1e-5 * (1.0 + an.abs()) + 1e-6 * scale + rounding,
                    "h = {h}: d a[{i}]/d x{which}[{j}]: analytic {an} vs central difference {fd}"
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn the_implicit_acceleration_solves_its_equation((q, qd, u) in state(7), h in prop_oneof![Just(0.0), 1e-4..0.01f64]) {
        check_defining_equation(&wam(7), &q, &qd, &u, h)?;
        check_defining_equation(&wam(4), &q[..4], &qd[..4], &u[..4], h)?;
    }

    #[test]
    fn implicit_derivatives_match_central_differences_wam7((q, qd, u) in state(7), h in 1e-4..0.01f64) {
        check_derivatives(&wam(7), &q, &qd, &u, h)?;
    }

    #[test]
    fn implicit_derivatives_match_central_differences_wam4((q, qd, u) in state(4), h in 1e-4..0.01f64) {
        check_derivatives(&wam(4), &q, &qd, &u, h)?;
    }

    /// The explicit forward dynamics is the h = 0 case, bit for bit.
    #[test]
    fn at_h_zero_the_implicit_functions_are_the_explicit_ones((q, qd, u) in state(7)) {
        let model = wam(7);
        let mut data = Data::new(&model);
        let (mut a, mut b) = (vec![0.0; 7], vec![0.0; 7]);
        wam_model::implicit_aba(&model, &mut data, &q, &qd, &u, 0.0, &mut a);
        wam_model::aba(&model, &mut data, &q, &qd, &u, &mut b);
        prop_assert_eq!(&a, &b);
        let mut di = ForwardDynamicsDerivatives::new(&model);
        let mut de = ForwardDynamicsDerivatives::new(&model);
        wam_model::implicit_forward_dynamics_derivatives(&model, &mut data, &q, &qd, &u, 0.0, &mut di);
        wam_model::forward_dynamics_derivatives(&model, &mut data, &q, &qd, &u, &mut de);
        prop_assert_eq!(di.qdd, de.qdd);
        prop_assert_eq!(di.dqdd_dq, de.dqdd_dq);
        prop_assert_eq!(di.dqdd_dqd, de.dqdd_dqd);
        prop_assert_eq!(di.dqdd_du, de.dqdd_du);
    }

    /// d(q̇) q̇ = b(q̇), d ≥ 0, and d' against central differences, on both
    /// sides of the series switch at s|q̇| = 1e-3.
    #[test]
    fn the_secant_slope_reproduces_the_friction(qd in prop::collection::vec(prop_oneof![-3.0..3.0f64, -1e-4..1e-4f64], 7)) {
        let model = wam(7);
        let (mut b, mut d, mut dd, mut db) = (vec![0.0; 7], vec![0.0; 7], vec![0.0; 7], vec![0.0; 7]);
        wam_model::friction_torque(&model, &qd, &mut b);
        wam_model::friction_secant(&model, &qd, &mut d);
        wam_model::friction_secant_derivative(&model, &qd, &mut dd);
        wam_model::friction_derivative(&model, &qd, &mut db);
        for i in 0..7 {
            prop_assert!(d[i] >= 0.0);
            prop_assert!((d[i] * qd[i] - b[i]).abs() <= 1e-14 * (1.0 + b[i].abs()));
            // The arctan is concave for q̇ > 0: the secant lies above the tangent.
            prop_assert!(d[i] >= db[i] - 1e-12);
            let h = 1e-7;
            let (mut p, mut m) = (qd.clone(), qd.clone());
            p[i] += h;
            m[i] -= h;
            let (mut dp, mut dm) = (vec![0.0; 7], vec![0.0; 7]);
            wam_model::friction_secant(&model, &p, &mut dp);
            wam_model::friction_secant(&model, &m, &mut dm);
            let fd = (dp[i] - dm[i]) / (2.0 * h);
            prop_assert!((fd - dd[i]).abs() <= 1e-5 * (1.0 + dd[i].abs()), "joint {}: d' {} vs {}", i, dd[i], fd);
        }
    }
}

#[test]
fn at_rest_the_secant_is_the_tangent_and_flat() {
    let model = wam(7);
    let zero = [0.0; 7];
    let (mut d, mut db, mut dd) = ([0.0; 7], [0.0; 7], [1.0; 7]);
    wam_model::friction_secant(&model, &zero, &mut d);
    wam_model::friction_derivative(&model, &zero, &mut db);
    wam_model::friction_secant_derivative(&model, &zero, &mut dd);
    assert_eq!(d, db);
    assert_eq!(dd, [0.0; 7]);
    // The two branches of φ(z) = atan(z)/z meet at the switch.
    let s = model.friction.steepness;
    for z in [1e-3 * (1.0 - 1e-12), 1e-3 * (1.0 + 1e-12)] {
        let qd = [z / s; 7];
        wam_model::friction_secant(&model, &qd, &mut d);
        wam_model::friction_torque(&model, &qd, &mut db);
        for i in 0..7 {
            assert!((d[i] * qd[i] - db[i]).abs() <= 1e-15 * db[i].abs().max(1e-300));
        }
    }
}

/// A mass matrix that is not positive definite gives NaN, not a panic.
#[test]
fn a_singular_mass_matrix_gives_nan_not_a_panic() {
    // Friction off: h·D would otherwise make W = M + h D regular.
    let mut model = wam(4)
        .with_armature(&[0.0; 4])
        .unwrap()
        .with_friction_enabled(false);
    for j in &mut model.joints {
        j.inertia = Default::default();
    }
    let mut data = Data::new(&model);
    let mut qdd = [0.0; 4];
    wam_model::forward_dynamics(&model, &mut data, &[0.0; 4], &[0.0; 4], &[1.0; 4], &mut qdd);
    assert!(qdd.iter().all(|v| v.is_nan()));
    let mut d = ForwardDynamicsDerivatives::new(&model);
    wam_model::implicit_forward_dynamics_derivatives(
        &model, &mut data, &[0.0; 4], &[0.0; 4], &[1.0; 4], 0.002, &mut d,
    );
    assert!(d.qdd.iter().chain(&d.dqdd_dq).all(|v| v.is_nan()));
}
