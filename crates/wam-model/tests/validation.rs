//! The WAM URDFs against the values of the facts sheet they were written from
//! (tool positions, distances to the paper's targets, g(q0), diag M(q0), masses).
//! Numbers copied from the sheet's `[validation]` block (Pinocchio 4 on the
//! sheet's own URDFs).

use wam_model::{Data, Model};

fn wam(n: usize) -> Model {
    let path = format!("{}/../../configs/wam{n}.urdf", env!("CARGO_MANIFEST_DIR"));
    Model::from_urdf_file(path, None, "tool").unwrap()
}

fn assert_vec(what: &str, ours: &[f64], sheet: &[f64], tol: f64) {
    for (i, (a, b)) in ours.iter().zip(sheet).enumerate() {
        assert!((a - b).abs() <= tol, "{what}[{i}]: {a} vs sheet {b}");
    }
}

#[test]
fn wam4_matches_the_facts_sheet() {
    let m = wam(4);
    let mut d = Data::new(&m);
    let q0 = [0.0, -0.89, 0.0, 2.0];
    wam_model::forward_kinematics(&m, &mut d, &q0);
    assert_vec(
        "tool(q0)",
        &d.tool_position(),
        &[-0.096624, 0.0, 0.581529],
        1e-6,
    );
    let dist = |t: [f64; 3]| {
        let p = d.tool_position();
        ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt()
    };
    assert!((dist([0.55, 0.3, 0.25]) - 0.7862).abs() < 1e-4);
    assert!((dist([0.55, 0.0, 0.25]) - 0.7267).abs() < 1e-4);
    wam_model::forward_kinematics(&m, &mut d, &[0.3, 0.5, -0.4, 1.2]);
    assert_vec(
        "tool(q_test)",
        &d.tool_position(),
        &[0.654039, 0.05385, 0.473122],
        1e-6,
    );
    wam_model::forward_kinematics(&m, &mut d, &[0.0; 4]);
    assert_vec("tool(0)", &d.tool_position(), &[0.0, 0.0, 0.91], 1e-12);
    let mut g = [0.0; 4];
    wam_model::gravity(&m, &mut d, &q0, &mut g);
    assert_vec("g(q0)", &g, &[0.0, 8.15528, -0.00017, -1.15709], 1e-5);
    wam_model::gravity(&m, &mut d, &[0.3, 0.5, -0.4, 1.2], &mut g);
    assert_vec(
        "g(q_test)",
        &g,
        &[0.0, -7.752837, -0.34139, -1.469363],
        1e-5,
    );
    let mut mm = [0.0; 16];
    wam_model::mass_matrix(&m, &mut d, &q0, &mut mm);
    let diag: Vec<f64> = (0..4).map(|i| mm[i * 5]).collect();
    assert_vec(
        "diag M(q0)",
        &diag,
        &[0.397662, 0.632383, 0.057402, 0.041189],
        1e-6,
    );
    assert!((m.total_mass() - 17.51).abs() < 1e-3);
}

#[test]
fn wam7_matches_the_facts_sheet() {
    let m = wam(7);
    let mut d = Data::new(&m);
    let q0 = [0.0, -0.89, 0.0, 2.0, 0.0, 0.0, 0.0];
    wam_model::forward_kinematics(&m, &mut d, &q0);
    assert_vec(
        "tool(q0)",
        &d.tool_position(),
        &[-0.095818, 0.0, 0.58193],
        1e-6,
    );
    let r = d.tool_rotation();
    let sheet_r = [
        [0.444662, 0.0, 0.895699],
        [0.0, 1.0, 0.0],
        [-0.895699, 0.0, 0.444662],
    ];
    for i in 0..3 {
        assert_vec("R(q0)", &r[i], &sheet_r[i], 1e-6);
    }
    wam_model::forward_kinematics(&m, &mut d, &[0.3, 0.5, -0.4, 1.2, 0.2, -0.3, 0.5]);
    assert_vec(
        "tool(q_test)",
        &d.tool_position(),
        &[0.653896, 0.053655, 0.491209],
        1e-6,
    );
    let mut g = [0.0; 7];
    wam_model::gravity(&m, &mut d, &q0, &mut g);
    assert_vec(
        "g(q0)",
        &g,
        &[0.0, 12.95135, 0.04697, -3.9901, -0.05592, -0.12508, 0.00005],
        1e-5,
    );
    let mut mm = [0.0; 49];
    wam_model::mass_matrix(&m, &mut d, &q0, &mut mm);
    let diag: Vec<f64> = (0..7).map(|i| mm[i * 8]).collect();
    assert_vec(
        "diag M(q0)",
        &diag,
        &[
            0.53133, 1.263864, 0.175732, 0.126108, 0.000839, 0.000767, 0.000076,
        ],
        1e-6,
    );
    assert!((m.total_mass() - 19.45876).abs() < 1e-5);
}

#[test]
fn urdf_limits_and_friction_are_read() {
    let m = wam(7);
    assert_eq!(m.q_min[3], -0.9);
    assert_eq!(m.q_max[4], 1.24);
    assert_eq!(m.qd_max[0], 2.39);
    assert_eq!(m.tau_max[1], 109.5);
    assert_eq!(
        m.friction.viscous,
        vec![1.142, 0.946, 0.309, 0.255, 0.025, 0.039, 0.004]
    );
    assert_eq!(
        m.friction.coulomb,
        vec![2.516, 2.581, 2.038, 0.956, 0.323, 0.315, 0.066]
    );
    assert_eq!(m.friction.steepness, 20.0);
    assert!(m.friction.enabled);
}
