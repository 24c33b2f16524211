//! The total cost the solver sees equals a straightforward evaluation of the
//! paper's eq. 12–15 written here, on a stored (random) trajectory.

use ilqg::Cost;
use ofc_costs::Task;

fn configs() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

#[test]
fn total_cost_equals_an_independent_evaluation_of_eq_15() {
    let task = Task::from_toml_str(
        r#"
        [robot]
        urdf = "wam4.urdf"
        [start]
        q0 = [0.0, -0.89, 0.0, 2.0]
        [target]
        position = [0.55, 0.3, 0.25]
        [horizon]
        duration = 0.6
        steps = 60
        [weights]
        w_pb = 50.0
        w_vb = 100.0
        k_s = 10
        [limits]
        mode = "paper"
        "#,
        &configs(),
    )
    .unwrap();
    let (n, kk, dt) = (4, 60, 0.01);
    // A stored trajectory that crosses joint and velocity limits.
    let x: Vec<f64> = (0..=kk)
        .flat_map(|k| {
            let t = k as f64 * dt;
            let q = [
                2.0 * (3.0 * t).sin() + 0.8,
                -0.89 + 3.0 * t,
                0.5 * t,
                2.0 + 1.5 * t,
            ];
            let qd = [6.0 * (3.0 * t).cos(), 3.0, 0.5, 4.0 * t];
            q.into_iter().chain(qd)
        })
        .collect();
    let u: Vec<f64> = (0..kk * n)
        .map(|i| ((i * 37 % 11) as f64 - 5.0) * 1.7)
        .collect();

    // Eq. 12–15, term by term, with the paper's sum over k = 0..K−1 (docs).
    let (w_p, w_v, w_e, w_pb, w_vb, k_s) = (50000.0, 5000.0, 1.0, 50.0, 100.0, 10.0);
    let (q_min, q_max) = ([-2.6, -2.0, -2.8, -0.9], [2.6, 2.0, 2.8, 3.1]);
    let qd_max = [2.39, 3.0, 3.0, 3.0]; // min(URDF, 3 rad/s)
    let pos = |v: f64| if v > 0.0 { v } else { 0.0 };
    let mut running = 0.0;
    for k in 0..kk {
        let q = &x[2 * n * k..2 * n * k + n];
        let qd = &x[2 * n * k + n..2 * n * (k + 1)];
        let uk = &u[n * k..n * (k + 1)];
        let energy: f64 = w_e * uk.iter().map(|v| v * v).sum::<f64>();
        let p: f64 = w_pb
            * (0..n)
                .map(|i| pos(q[i] - q_max[i]).powi(2) + pos(q_min[i] - q[i]).powi(2))
                .sum::<f64>();
        let v: f64 = w_vb
            * (0..n)
                .map(|i| pos(qd[i] - qd_max[i]).powi(2) + pos(-qd_max[i] - qd[i]).powi(2))
                .sum::<f64>();
        let kf = k as f64;
        let ws = if kf < k_s {
            1.0 - kf / k_s
        } else if kf > kk as f64 - k_s {
            1.0 - (kk as f64 - kf) / k_s
        } else {
            0.0
        };
        let soft = ws * qd.iter().map(|v| v * v).sum::<f64>();
        running += dt * (energy + p + v + soft);
    }
    let model = &task.model;
    let mut data = wam_model::Data::new(model);
    let q_k = &x[2 * n * kk..2 * n * kk + n];
    let qd_k = &x[2 * n * kk + n..];
    wam_model::forward_kinematics(model, &mut data, q_k);
    let r = data.tool_position();
    let t = [0.55, 0.3, 0.25];
    let terminal = w_p * ((r[0] - t[0]).powi(2) + (r[1] - t[1]).powi(2) + (r[2] - t[2]).powi(2))
        + w_v * qd_k.iter().map(|v| v * v).sum::<f64>();
    let expected = running + terminal;

    let cost = task.cost();
    let mut ws = cost.workspace();
    let mut total = cost.terminal(&mut ws, &x[2 * n * kk..]);
    for k in 0..kk {
        total += cost.running(
            &mut ws,
            k,
            &x[2 * n * k..2 * n * (k + 1)],
            &u[n * k..n * (k + 1)],
        );
    }
    assert!(
        (total - expected).abs() < 1e-10 * expected,
        "{total} vs {expected}"
    );
    let b = cost.breakdown(&x, &u);
    assert!((b.total - expected).abs() < 1e-10 * expected);
    assert!(b.position_barrier > 0.0 && b.velocity_barrier > 0.0 && b.soft_start_stop > 0.0);
}
