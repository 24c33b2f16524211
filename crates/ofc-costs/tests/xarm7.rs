//! An arm that is not the WAM, with a light and frictional wrist: the xArm7 of
//! example-robot-data (tests/fixtures/robots/, unchanged, BSD-2-Clause), with
//! the friction its URDF declares. Its palm is so light (M_77 = 1.4e-4 kg m²)
//! that one explicit Euler step of 2 ms is unstable at rest by two orders of
//! magnitude; the implicit step solves it in one step per knot.

use ilqg::Status;
use ofc_costs::{Integrator, Task, MAX_SUBSTEPS};

/// A reach of the xArm7 in 1.6 s at 500 Hz from gravity compensation. The
/// URDF's damping (5–10 N m s/rad on joints 1–5, 4–40× the WAM's) makes
/// accuracy costly in torque: with the paper's w_p = 5e4 the optimum stops
/// 5.6–7.3 mm short of such targets, so this task weighs the target twice as
/// much.
fn task(target: [f64; 3]) -> Task {
    let dir = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/robots"
    ));
    Task::from_toml_str(
        &format!(
            r#"
            [robot]
            urdf = "xarm7.urdf"
            tip = "link_eef"
            [start]
            q0 = [0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0]
            [target]
            position = {target:?}
            [weights]
            w_p = 1e5
            # The integrator is the subject here; hard limits are tested on
            # the random-target suite.
            [limits]
            mode = "paper"
            "#
        ),
        dir,
    )
    .unwrap()
}

#[test]
fn the_xarm7_solves_in_one_implicit_step_per_knot_where_explicit_euler_diverges() {
    for target in [[0.45, 0.15, 0.25], [0.35, -0.2, 0.35]] {
        let t = task(target);
        assert_eq!(t.model.nq(), 7);
        assert_eq!(t.dt, 0.002);
        assert_eq!(t.config.solver.integrator, Integrator::ImplicitEuler);
        assert_eq!(t.config.solver.substeps, 1);
        // The paper's explicit step: the palm's friction is ~100x past its
        // stability limit, more than any allowed number of sub-steps repairs.
        let explicit = t
            .variant(|c| c.solver.integrator = Integrator::Euler)
            .unwrap();
        let stiff = explicit.friction_stiffness();
        assert!(stiff[6] > 100.0, "{stiff:?}");
        assert!(explicit.stable_substeps() > MAX_SUBSTEPS);
        let re = explicit.solve(&mut ());
        assert_ne!(
            re.solution.status,
            Status::Converged,
            "{:?}",
            re.solution.status
        );

        let r = t.solve(&mut ());
        assert_eq!(r.solution.status, Status::Converged, "{target:?}");
        assert!(r.error_mm < 5.0, "{target:?}: {} mm", r.error_mm);
        // No velocity feedback pushes: a positive diagonal gain stays below
        // 0.05 N m s/rad (the WAM criterion) or 5 % of the joint's own viscous
        // damping, whichever is larger, so the joint's closed-loop velocity
        // dynamics keep at least 95 % of their damping.
        let n = t.nq();
        let viscous = &t.model.friction.viscous;
        let mut pushing = (f64::NEG_INFINITY, 0);
        for k in 0..r.policy.horizon() {
            let l = r.policy.gain(k);
            for i in 0..n {
                let g = l[(i, n + i)];
                assert!(
                    g <= (0.05f64).max(0.05 * viscous[i]),
                    "{target:?}: L_D({i},{i}) = {g} against B = {}",
                    viscous[i]
                );
                if g > pushing.0 {
                    pushing = (g, i);
                }
            }
        }
        let pushing = pushing.0;
        eprintln!(
            "xArm7 {target:?}: {} iterations, {:.2} mm, largest L_D(i,i) {pushing:+.3}; explicit: {:?}",
            r.solution.iterations, r.error_mm, re.solution.status
        );
    }
}
