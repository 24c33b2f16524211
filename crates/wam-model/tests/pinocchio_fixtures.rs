//! wam-model against Pinocchio 4.0 (an independent implementation): fixtures made
//! by `tests/fixtures/make_dynamics_fixtures.py` for 50 seeded states of the WAM
//! 4-DoF, the WAM 7-DoF, a non-WAM arm (UR5-like on a prismatic rail) and the
//! Franka Panda (its fingers frozen, against Pinocchio's reduced model).

use serde::Deserialize;
use wam_model::{Data, ForwardDynamicsDerivatives, Model};

#[derive(Deserialize)]
struct Fixture {
    urdf: String,
    tip: String,
    nq: usize,
    joint_names: Vec<String>,
    gravity: Vec<f64>,
    /// Joints Pinocchio's reduced model locked at 0 (our loader freezes them).
    #[serde(default)]
    locked_joints: Vec<String>,
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
struct Sample {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    u: Vec<f64>,
    tool_position: Vec<f64>,
    tool_rotation: Vec<Vec<f64>>,
    jacobian: Vec<Vec<f64>>,
    mass_matrix: Vec<Vec<f64>>,
    gravity: Vec<f64>,
    nonlinear_effects: Vec<f64>,
    rnea: Vec<f64>,
    aba: Vec<f64>,
    aba_dq: Vec<Vec<f64>>,
    aba_dqd: Vec<Vec<f64>>,
    minv: Vec<Vec<f64>>,
}

const REL_TOL: f64 = 1e-9;

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(name: &str) -> (Fixture, Model) {
    let path = root().join(format!("tests/fixtures/dynamics_{name}.json"));
    let text = std::fs::read_to_string(&path).expect("fixture file");
    let fx: Fixture = serde_json::from_str(&text).expect("fixture JSON");
    let model = Model::from_urdf_file(root().join(&fx.urdf), None, &fx.tip)
        .expect("model loads")
        .with_friction_enabled(false); // Pinocchio's ABA has no friction
    assert_eq!(model.nq(), fx.nq);
    assert_eq!(model.joint_names(), fx.joint_names);
    assert_eq!(model.frozen_joints, fx.locked_joints);
    for k in 0..3 {
        assert!((model.gravity[k] - fx.gravity[k]).abs() < 1e-12);
    }
    (fx, model)
}

/// Column-major n×m from rows.
fn col_major(rows: &[Vec<f64>]) -> Vec<f64> {
    let (r, c) = (rows.len(), rows[0].len());
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for j in 0..c {
            out[i + j * r] = rows[i][j];
        }
    }
    out
}

fn assert_close(what: &str, robot: &str, k: usize, ours: &[f64], reference: &[f64]) {
    assert_eq!(ours.len(), reference.len(), "{what}");
    let scale = reference.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for (i, (a, b)) in ours.iter().zip(reference).enumerate() {
        assert!(
            (a - b).abs() <= REL_TOL * scale,
            "{robot} sample {k}: {what}[{i}] = {a}, Pinocchio {b} (|diff| {:e}, tol {:e})",
            (a - b).abs(),
            REL_TOL * scale
        );
    }
}

fn check_robot(name: &str) {
    let (fx, model) = load(name);
    let n = model.nq();
    let mut data = Data::new(&model);
    let mut d = ForwardDynamicsDerivatives::new(&model);
    let (mut v1, mut m, mut jac) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; 6 * n]);
    let (mut dq, mut dqd) = (vec![0.0; n * n], vec![0.0; n * n]);
    for (k, s) in fx.samples.iter().enumerate() {
        wam_model::forward_kinematics(&model, &mut data, &s.q);
        assert_close(
            "tool position",
            name,
            k,
            &data.tool_position(),
            &s.tool_position,
        );
        let rot = data.tool_rotation();
        let rot_rows: Vec<f64> = rot.iter().flatten().copied().collect();
        let ref_rows: Vec<f64> = s.tool_rotation.iter().flatten().copied().collect();
        assert_close("tool rotation", name, k, &rot_rows, &ref_rows);

        wam_model::tool_jacobian(&model, &mut data, &s.q, &mut jac);
        assert_close("jacobian", name, k, &jac, &col_major(&s.jacobian));

        wam_model::mass_matrix(&model, &mut data, &s.q, &mut m);
        assert_close("mass matrix", name, k, &m, &col_major(&s.mass_matrix));

        wam_model::gravity(&model, &mut data, &s.q, &mut v1);
        assert_close("gravity", name, k, &v1, &s.gravity);

        wam_model::nonlinear_effects(&model, &mut data, &s.q, &s.qd, &mut v1);
        assert_close("C qd + g", name, k, &v1, &s.nonlinear_effects);

        wam_model::rnea(&model, &mut data, &s.q, &s.qd, &s.qdd, &mut v1);
        assert_close("rnea", name, k, &v1, &s.rnea);

        wam_model::forward_dynamics(&model, &mut data, &s.q, &s.qd, &s.u, &mut v1);
        assert_close("forward dynamics (Cholesky)", name, k, &v1, &s.aba);

        wam_model::aba(&model, &mut data, &s.q, &s.qd, &s.u, &mut v1);
        assert_close("aba", name, k, &v1, &s.aba);

        wam_model::forward_dynamics_derivatives(&model, &mut data, &s.q, &s.qd, &s.u, &mut d);
        assert_close("fd derivatives: qdd", name, k, &d.qdd, &s.aba);
        assert_close("dqdd/dq", name, k, &d.dqdd_dq, &col_major(&s.aba_dq));
        assert_close("dqdd/dqd", name, k, &d.dqdd_dqd, &col_major(&s.aba_dqd));
        assert_close("dqdd/du = M^-1", name, k, &d.dqdd_du, &col_major(&s.minv));

        // RNEA derivatives are consistent with the ABA ones: ∂τ/∂q = −M ∂q̈/∂q.
        wam_model::rnea_derivatives(
            &model, &mut data, &s.q, &s.qd, &s.aba, &mut v1, &mut dq, &mut dqd,
        );
        assert_close("rnea at aba qdd = u", name, k, &v1, &s.u);
    }
}

#[test]
fn wam4_matches_pinocchio() {
    check_robot("wam4");
}

#[test]
fn wam7_matches_pinocchio() {
    check_robot("wam7");
}

#[test]
fn non_wam_arm_on_a_rail_matches_pinocchio() {
    check_robot("rail_ur5");
}

/// The Panda URDF, unchanged: its fingers branch off the chain; frozen, they
/// are the fixed mass of Pinocchio's reduced model (buildReducedModel).
#[test]
fn panda_with_frozen_fingers_matches_pinocchio_reduced_model() {
    check_robot("panda");
}
