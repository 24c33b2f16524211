//! The random-target suite (issue #13) on a short subset: every hard-limit
//! solve (the primal-dual solver) converges inside the limits, within 1 % of
//! the best plan inside them found by it or by the augmented-Lagrangian
//! outer loop. The whole suite is `ofc suite`
//! (docs/performance.md, "Random targets"). Also: each target is reached by
//! its witness posture under our kinematics, as under Pinocchio's.

use std::path::Path;

use experiments::suite::{load_suite, run_suite, verdicts, Variant};
use wam_model::{Data, Model};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

#[test]
fn every_witness_reaches_its_target_under_our_kinematics() {
    let suite = load_suite(Path::new(ROOT)).unwrap();
    assert!(suite.robots.len() >= 3);
    for r in &suite.robots {
        assert!(r.targets.len() >= 20, "{}", r.name);
        let model = Model::from_urdf_file(Path::new(ROOT).join(&r.urdf), None, &r.tip).unwrap();
        assert_eq!(model.frozen_joints, r.frozen);
        let mut data = Data::new(&model);
        let tool = |data: &mut Data, q: &[f64]| {
            wam_model::forward_kinematics(&model, data, q);
            data.tool_position()
        };
        let p0 = tool(&mut data, &r.q0);
        for k in 0..3 {
            assert!(
                (p0[k] - r.start_tool_position[k]).abs() < 1e-9,
                "{}",
                r.name
            );
        }
        for (i, t) in r.targets.iter().enumerate() {
            let p = tool(&mut data, &t.witness_q);
            let d = (0..3)
                .map(|k| (p[k] - t.position[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            // The targets are stored to 1 µm.
            assert!(d < 2e-6, "{} target {i}: {d} m", r.name);
            for (j, q) in t.witness_q.iter().enumerate() {
                assert!(
                    *q > model.q_min[j] && *q < model.q_max[j],
                    "{} target {i}",
                    r.name
                );
            }
        }
    }
}

#[test]
fn hard_limit_solves_converge_inside_the_limits_near_the_best_plan() {
    let suite = load_suite(Path::new(ROOT)).unwrap();
    // K = 200 (dt = 8 ms) keeps this short; `ofc suite` runs K = 800.
    let rows = run_suite(
        Path::new(ROOT),
        &suite,
        &[],
        &[0, 1],
        200,
        &[Variant::Hard, Variant::OuterLoop],
        &mut |_| {},
    )
    .unwrap();
    let v = verdicts(&rows, &[]);
    assert_eq!(v.len(), 2 * suite.robots.len());
    for v in &v {
        assert!(
            v.ok,
            "{} target {}: not converged inside the limits",
            v.robot, v.target
        );
        assert!(
            v.gap <= 0.01,
            "{} target {}: {:+.2} % from the best ({})",
            v.robot,
            v.target,
            100.0 * v.gap,
            v.best_by
        );
    }
}
