//! The velocity-implicit acceleration ā (`implicit_forward_dynamics`: backward
//! Euler in the friction of eq. 10) and its analytic derivatives: the defining
//! equation, central differences, contraction of the velocity map, a joint too
//! stiff for any explicit step, and h = 0 equal to the explicit forward
//! dynamics to the bit.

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

/// Joint velocities near rest (where the arctan is steep) and at speed,
/// torques up to the WAM's peak limits.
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

/// [`state`] with joint speeds below 0.2 rad/s.
fn slow_state(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    state(n).prop_map(|(q, qd, u)| (q, qd.iter().map(|v| v.clamp(-0.2, 0.2)).collect(), u))
}

fn steps() -> impl Strategy<Value = f64> {
    prop_oneof![1e-4..0.002f64, 0.002..0.02f64]
}

/// RNEA(q, q̇, ā) + b(q̇ + h ā) = u, by both functions.
fn check_defining_equation(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    h: f64,
) -> Result<(), TestCaseError> {
    let n = model.nq();
    let mut data = Data::new(model);
    let (mut a, mut tau, mut b) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    wam_model::implicit_forward_dynamics(model, &mut data, q, qd, u, h, &mut a);
    wam_model::rnea(model, &mut data, q, qd, &a, &mut tau);
    let w: Vec<f64> = (0..n).map(|i| qd[i] + h * a[i]).collect();
    wam_model::friction_torque(model, &w, &mut b);
    let mut out = ForwardDynamicsDerivatives::new(model);
    wam_model::implicit_forward_dynamics_derivatives(model, &mut data, q, qd, u, h, &mut out);
    for i in 0..n {
        let lhs = tau[i] + b[i];
        prop_assert!(
            (lhs - u[i]).abs() <= 1e-9 * (1.0 + u[i].abs()),
            "joint {i}: {lhs} vs u = {}",
            u[i]
        );
        prop_assert_eq!(out.qdd[i], a[i]);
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
            wam_model::implicit_forward_dynamics(
                model, &mut data, &xp[0], &xp[1], &xp[2], h, &mut plus,
            );
            wam_model::implicit_forward_dynamics(
                model, &mut data, &xm[0], &xm[1], &xm[2], h, &mut minus,
            );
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
    fn the_implicit_acceleration_solves_its_equation((q, qd, u) in state(7), h in steps()) {
        check_defining_equation(&wam(7), &q, &qd, &u, h)?;
        check_defining_equation(&wam(4), &q[..4], &qd[..4], &u[..4], h)?;
    }

    #[test]
    fn implicit_derivatives_match_central_differences_wam7((q, qd, u) in state(7), h in steps()) {
        check_derivatives(&wam(7), &q, &qd, &u, h)?;
    }

    #[test]
    fn implicit_derivatives_match_central_differences_wam4((q, qd, u) in state(4), h in steps()) {
        check_derivatives(&wam(4), &q, &qd, &u, h)?;
    }

    /// The derivatives at a known solution are the full routine's, to the bit.
    #[test]
    fn derivatives_at_the_solution_are_the_full_routines((q, qd, u) in state(7), h in prop_oneof![Just(0.0), steps()]) {
        let model = wam(7);
        let mut data = Data::new(&model);
        let mut a = vec![0.0; 7];
        wam_model::implicit_forward_dynamics(&model, &mut data, &q, &qd, &u, h, &mut a);
        let mut full = ForwardDynamicsDerivatives::new(&model);
        let mut at = ForwardDynamicsDerivatives::new(&model);
        wam_model::implicit_forward_dynamics_derivatives(&model, &mut data, &q, &qd, &u, h, &mut full);
        wam_model::implicit_derivatives_at_solution(&model, &mut data, &q, &qd, &u, h, &a, &mut at);
        prop_assert_eq!(full.qdd, at.qdd);
        prop_assert_eq!(full.dqdd_dq, at.dqdd_dq);
        prop_assert_eq!(full.dqdd_dqd, at.dqdd_dqd);
        prop_assert_eq!(full.dqdd_du, at.dqdd_du);
    }

    /// The explicit forward dynamics and its derivatives are the h = 0 case,
    /// bit for bit.
    #[test]
    fn at_h_zero_the_implicit_functions_are_the_explicit_ones((q, qd, u) in state(7)) {
        let model = wam(7);
        let mut data = Data::new(&model);
        let (mut a, mut b) = (vec![0.0; 7], vec![0.0; 7]);
        wam_model::implicit_forward_dynamics(&model, &mut data, &q, &qd, &u, 0.0, &mut a);
        wam_model::forward_dynamics(&model, &mut data, &q, &qd, &u, &mut b);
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

    /// The velocity map q̇ ↦ q̇ + h ā of a joint contracts under any torque and
    /// any step, where an explicit step of dt = 2 ms does not at the wrist.
    /// Near rest, where the friction is steep: at speed the Coriolis terms
    /// (∂(C q̇)/∂q̇ grows with q̇) can expand the map of the heavy base joint by
    /// more than its friction contracts it (1.05 at q̇ = 2.8 rad/s, h = 20 ms),
    /// with or without the implicit step.
    #[test]
    fn the_implicit_velocity_map_contracts_joint_by_joint((q, qd, u) in slow_state(7), h in steps()) {
        let model = wam(7);
        let mut data = Data::new(&model);
        let mut d = ForwardDynamicsDerivatives::new(&model);
        wam_model::implicit_forward_dynamics_derivatives(&model, &mut data, &q, &qd, &u, h, &mut d);
        for i in 0..7 {
            // Diagonal of ∂q̇'/∂q̇ = I + h ∂ā/∂q̇: in (0, 1] up to the Coriolis
            // terms, which are small beside the friction at these speeds.
            let diag = 1.0 + h * d.dqdd_dqd[i + i * 7];
            prop_assert!(diag < 1.0 + 0.05 && diag > -0.05, "joint {i}: {diag}");
        }
    }

}

/// A joint too stiff for any explicit step (h·b'(0)/I = 1000) is brought to
/// rest monotonically from any speed, without torque.
#[test]
fn a_stiff_wrist_stops_monotonically() {
    let mut model = wam(7);
    // h·b'(0)/I ≈ 1000 on the palm at h = 2 ms: the armature ÷ 60.
    let mut arm = model.armature.clone();
    arm[6] /= 60.0;
    model = model.with_armature(&arm).unwrap();
    let mut data = Data::new(&model);
    let q = [0.0, -0.89, 0.0, 2.0, 0.0, 0.0, 0.0];
    let mut g = [0.0; 7];
    wam_model::gravity(&model, &mut data, &q, &mut g);
    let h = 0.002;
    for v0 in [1e-6, 0.01, 0.1, 3.0] {
        let mut qd = [0.0; 7];
        qd[6] = v0;
        let mut a = [0.0; 7];
        for _ in 0..50 {
            wam_model::implicit_forward_dynamics(&model, &mut data, &q, &qd, &g, h, &mut a);
            let next = qd[6] + h * a[6];
            assert!(
                next.abs() <= qd[6].abs() && next * v0 >= 0.0,
                "{v0}: {} then {next}",
                qd[6]
            );
            for i in 0..7 {
                qd[i] += h * a[i];
            }
        }
        assert!(qd[6].abs() < 1e-6 * v0.max(1.0), "{v0}: {}", qd[6]);
    }
}

/// A mass matrix that is not positive definite gives NaN, not a panic.
#[test]
fn a_singular_mass_matrix_gives_nan_not_a_panic() {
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
    wam_model::forward_dynamics_derivatives(
        &model, &mut data, &[0.0; 4], &[0.0; 4], &[1.0; 4], &mut d,
    );
    assert!(d.qdd.iter().chain(&d.dqdd_dq).all(|v| v.is_nan()));
    wam_model::implicit_forward_dynamics_derivatives(
        &model, &mut data, &[0.0; 4], &[0.0; 4], &[1.0; 4], 0.002, &mut d,
    );
    assert!(d.qdd.iter().chain(&d.dqdd_du).all(|v| v.is_nan()));
}
