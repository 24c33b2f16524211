//! MPC with its defaults on arms that are not the WAM (issue #28): on the
//! heavy plant (`configs/plants/heavy.toml`: links 10 % heavier than the
//! model, friction ×1.2, sensor and torque noise), the shipped UR5 and Kinova
//! examples' re-planned reaches end nearer the target than their fixed
//! policies on the same plants, and the receding hold keeps the tool within a
//! millimetre. Before the coarse grid corrected the fine plan
//! (`[mpc] coarse_correction`), the UR5's MPC ended 2.9 mm off on the default
//! plant against its fixed policy's 1.6.

use std::path::Path;

use ofc_costs::Task;
use plant_sim::{run_trial, OfcController, PlantConfig};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
const TRIALS: usize = 2;

/// MPC's and the fixed policy's mean error at T, and MPC's worst error at the
/// end of the hold (mm), on `TRIALS` seeded heavy plants.
fn mpc_and_fixed(example: &str) -> (f64, f64, f64) {
    let task =
        Task::from_toml_file(Path::new(ROOT).join("configs/examples").join(example)).unwrap();
    let r = task.solve(&mut ());
    assert!(r.converged() && r.issues.is_empty(), "{:?}", r.issues);
    let file = Path::new(ROOT).join("configs/plants/heavy.toml");
    let plant = PlantConfig::from_toml_str(
        &std::fs::read_to_string(&file).unwrap(),
        &file.display().to_string(),
    )
    .unwrap()
    .at_period(task.dt)
    .unwrap();
    let target = task.target_position;
    let fixed: f64 = (0..TRIALS as u64)
        .map(|i| {
            let c = &mut OfcController { policy: &r.policy };
            run_trial(&task.model, &plant, 1 + i, c, &task.q0, task.steps).final_error_mm(target)
        })
        .sum::<f64>()
        / TRIALS as f64;
    let (mut at_t, mut after) = (0.0, 0.0_f64);
    let settings = task.config.mpc.clone();
    experiments::mpc::mpc_trials(
        &task,
        &r.policy,
        &plant,
        TRIALS,
        1,
        &settings,
        &mut |_, ep| {
            at_t += ep.final_error_mm(target) / TRIALS as f64;
            after = after.max(ep.end_error_mm(target));
        },
    )
    .unwrap();
    (at_t, fixed, after)
}

#[test]
fn mpc_beats_the_fixed_policy_on_a_heavier_ur5() {
    let (mpc, fixed, after) = mpc_and_fixed("ur5_reach.toml");
    assert!(mpc < fixed, "MPC {mpc:.2} mm, fixed policy {fixed:.2} mm");
    assert!(after < 1.0, "after the hold {after:.2} mm");
}

#[test]
fn mpc_beats_the_fixed_policy_on_a_heavier_kinova() {
    let (mpc, fixed, after) = mpc_and_fixed("kinova_reach.toml");
    assert!(mpc < fixed, "MPC {mpc:.2} mm, fixed policy {fixed:.2} mm");
    assert!(after < 1.0, "after the hold {after:.2} mm");
}

/// On a plant that is the model, a coarse re-plan is the coarse plan before
/// the reach and writes the fine plan: the re-planned UR5 reach ends where its
/// fixed policy does. The coarse plan itself (`coarse_correction = false`)
/// ends elsewhere: its 20 ms discretisation is not the plan's.
#[test]
fn without_a_deviation_the_re_planned_reach_is_the_plan() {
    let task =
        Task::from_toml_file(Path::new(ROOT).join("configs/examples/ur5_reach.toml")).unwrap();
    let r = task.solve(&mut ());
    let plant = PlantConfig::ideal().at_period(task.dt).unwrap();
    let target = task.target_position;
    let c = &mut OfcController { policy: &r.policy };
    let fixed = run_trial(&task.model, &plant, 1, c, &task.q0, task.steps).final_error_mm(target);
    let end = |coarse_correction: bool| {
        let mut settings = task.config.mpc.clone();
        settings.coarse_correction = coarse_correction;
        let mut e = 0.0;
        experiments::mpc::mpc_trials(&task, &r.policy, &plant, 1, 1, &settings, &mut |_, ep| {
            e = ep.final_error_mm(target)
        })
        .unwrap();
        e
    };
    let (corrected, replaced) = (end(true), end(false));
    eprintln!("fixed {fixed:.4} mm, corrected {corrected:.4}, replaced {replaced:.4}");
    assert!(
        (corrected - fixed).abs() < 0.05,
        "MPC {corrected:.3} mm, fixed policy {fixed:.3} mm"
    );
    assert!(
        (replaced - fixed).abs() > 0.5,
        "the coarse plan itself: {replaced:.3} mm, fixed policy {fixed:.3} mm"
    );
}
