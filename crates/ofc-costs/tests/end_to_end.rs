//! The paper's reaching tasks end to end (K = 800, dt = 0.002, friction on, from
//! gravity compensation) and the barrier comparison of Fig. 4. Prints the figures
//! the issue asks to report (run with `--nocapture`).

use ilqg::Status;
use ofc_costs::{LimitKind, ReachResult, Task};

/// The per-joint report names each joint that leaves a limit, by the excess
/// found at its knot, and its worst entry is the reported maximum.
fn check_violation_report(t: &Task, r: &ReachResult) {
    let n = t.nq();
    let l = &t.limits;
    for (kind, max) in [
        (LimitKind::Position, r.max_position_violation),
        (LimitKind::Velocity, r.max_velocity_violation),
    ] {
        let of_kind: Vec<_> = r
            .limit_violations
            .iter()
            .filter(|v| v.kind == kind)
            .collect();
        let worst = of_kind.iter().map(|v| v.excess).fold(0.0, f64::max);
        assert_eq!(worst, max, "{kind:?}");
        for v in &of_kind {
            let x = r.solution.x(v.knot);
            let excess = match kind {
                LimitKind::Position => {
                    (x[v.joint] - l.q_max[v.joint]).max(l.q_min[v.joint] - x[v.joint])
                }
                LimitKind::Velocity => x[n + v.joint].abs() - l.qd_max[v.joint],
            };
            assert_eq!(excess, v.excess, "{v:?}");
        }
        let mut joints: Vec<_> = of_kind.iter().map(|v| v.joint).collect();
        joints.dedup();
        assert_eq!(joints.len(), of_kind.len(), "one entry per joint and kind");
    }
}

fn task(dof: usize, target: &str) -> Task {
    let path = format!(
        "{}/../../configs/tasks/wam{dof}_{target}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Task::from_toml_file(path).unwrap()
}

fn reach(dof: usize) {
    for target in ["left", "center", "right"] {
        let t = task(dof, target);
        let r = t.solve(&mut ());
        eprintln!(
            "WAM{dof} {target:<6}: {:?} after {} iterations, {:.0} ms; error {:.2} mm; cost {:.4} (initial {:.1}); \
             max violation q {:.4} rad, qd {:.4} rad/s",
            r.solution.status,
            r.solution.iterations,
            1e3 * r.solution.timings.total_s,
            r.error_mm,
            r.cost.total,
            r.solution.cost_history[0],
            r.max_position_violation,
            r.max_velocity_violation
        );
        assert!(r.error_mm < 5.0, "WAM{dof} {target}: {} mm", r.error_mm);
        assert!(r.cost.total < 0.02 * r.solution.cost_history[0]);
        assert_eq!(r.solution.status, Status::Converged, "WAM{dof} {target}");
        check_violation_report(&t, &r);
        // The policy reproduces the plan on the model it was computed for.
        let mut u = vec![0.0; t.nq()];
        r.policy.control(0, r.solution.x(0), &mut u);
        assert_eq!(u, r.solution.u(0));
    }
}

#[test]
fn wam4_reaches_the_three_paper_targets() {
    reach(4);
}

#[test]
fn wam7_reaches_the_three_paper_targets() {
    reach(7);
}

#[test]
fn barrier_terms_keep_the_arm_inside_its_limits() {
    // Friction off (the Crocoddyl-comparable problem), where the unconstrained
    // optimum folds joint 2 past its limit (paper Fig. 4).
    let mut violations = vec![];
    for (w_pb, margin) in [(0.0, 0.0), (50.0, 0.0), (50000.0, 0.02)] {
        let mut t = task(4, "center");
        t.config.robot.friction = false;
        t.config.weights.w_pb = w_pb;
        t.config.limits.position_margin = margin;
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tasks");
        let t = Task::from_config(t.config.clone(), &dir).unwrap();
        let r = t.solve(&mut ());
        eprintln!(
            "WAM4 center, friction off, w_pb = {w_pb}, margin {margin}: {:?}, {} iterations, error {:.2} mm, max violation {:.4} rad",
            r.solution.status, r.solution.iterations, r.error_mm, r.max_position_violation
        );
        assert!(r.error_mm < 5.0);
        check_violation_report(&t, &r);
        violations.push(r.max_position_violation);
    }
    assert!(
        violations[0] > 0.3,
        "without barriers the arm leaves its limits"
    );
    assert!(
        violations[1] < 0.5 * violations[0],
        "the paper's w_pb shrinks the violation"
    );
    assert_eq!(
        violations[2], 0.0,
        "w_pb = 5e4 with a 0.02 rad margin keeps the arm inside"
    );
}
