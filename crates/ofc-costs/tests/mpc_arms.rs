//! Re-planning with its defaults on an arm that is not the WAM: the shipped
//! Panda example (issue #28). Its light wrist spins up when the offline plan's
//! controls are held open loop over the coarse grid's 20 ms knots, so the
//! coarse plan's first solve from them diverged and `ofc mpc` refused the
//! task; the grid's plan now falls back to the task's own initial guess.

use ofc_costs::{ReachMpc, Task};

#[test]
fn the_panda_example_replans_with_the_default_grid() {
    let t = Task::from_toml_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/examples/panda_reach.toml"
    ))
    .unwrap();
    let r = t.solve(&mut ());
    assert!(r.converged() && r.issues.is_empty(), "{:?}", r.issues);
    let settings = t.config.mpc.clone();
    assert!(
        settings.max_knots < t.steps,
        "the default uses a coarse grid"
    );
    let mut mpc = ReachMpc::new(&t, &r.policy, settings).expect("the default grid works");
    // Room for the receding hold's ticks after the reach.
    let hold = mpc.settings().hold_knots * mpc.settings().knot_spacing;
    let mut out = ofc_costs::with_hold(&r.policy, hold);
    assert!(
        mpc.replan(0, &t.x0(), &mut out),
        "the first re-plan is solved"
    );
    assert!(out.u_nominal().iter().all(|u| u.is_finite()));
    assert_eq!(mpc.failed_replans(), 0);
}
