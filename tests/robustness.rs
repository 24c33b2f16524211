//! The 7-DoF plan on a robot that is not the model (issue #14): a heavier,
//! more frictional WAM, integrated accurately (RK4, 8 sub-steps per 2 ms,
//! rotor inertia included, no sensor or torque noise). Re-planned while the
//! arm moves (MPC), the reach ends as near the target as the plan does on its
//! own model, and closer than the fixed policy does; so does the policy of iLQG with its stochastic terms
//! (no re-planning) within 6 mm; the push of `configs/plants/push.toml` moves
//! the arm.

use std::path::Path;

use ofc_costs::{MpcSettings, Task};
use plant_sim::{run_episode, OfcController, Plant, PlantConfig};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// An accurate model of a heavier WAM: +10 % mass and inertia, friction ×1.2.
fn heavy_accurate() -> PlantConfig {
    PlantConfig {
        substeps: 8,
        mass_bias: 1.1,
        mass_spread: 0.0,
        friction_spread: 0.0,
        armature_spread: 0.0,
        stiction_factor: 0.0,
        encoder_resolution: 0.0,
        velocity_noise: 0.0,
        torque_noise: 0.0,
        ..PlantConfig::default()
    }
}

#[test]
fn mpc_reaches_as_planned_on_a_heavier_wam7() {
    let task = Task::from_toml_file(Path::new(ROOT).join("configs/tasks/wam7_right.toml")).unwrap();
    let r = task.solve(&mut ());
    let plant = heavy_accurate().at_period(task.dt).unwrap();
    let mut fixed = Plant::sample(&task.model, &plant, 1);
    let ep = run_episode(
        &task.model,
        &mut fixed,
        &mut OfcController { policy: &r.policy },
        &task.q0,
        plant.phases(task.steps),
    );
    let fixed_mm = ep.final_error_mm(task.target_position);
    let mut mpc_mm = vec![];
    let timing = experiments::mpc::mpc_trials(
        &task,
        &r.policy,
        &plant,
        2,
        1,
        &MpcSettings::default(),
        &mut |_, ep| mpc_mm.push(ep.final_error_mm(task.target_position)),
    )
    .unwrap();
    // The plan itself ends r.error_mm (4.4 mm) from the target on its own
    // model: the paper's weights trade the last millimetres against energy.
    // Re-planned on the heavier robot, the reach ends no farther than that.
    let planned = r.error_mm;
    for e in &mpc_mm {
        assert!(
            *e <= planned,
            "MPC {e:.2} mm, the plan on its model {planned:.2} mm (fixed policy {fixed_mm:.2} mm)"
        );
        assert!(
            *e < fixed_mm,
            "MPC {e:.2} mm, fixed policy {fixed_mm:.2} mm"
        );
    }
    // At most one re-plan per re-plan knot, per trial: the default re-plans on
    // 20 ms knots (every 10th tick) until 80 knots of 2 ms remain, then every
    // tick. A re-plan longer than the period (a loaded machine) makes the
    // controller skip the next ones, so the count depends on the machine: most
    // of them, not all.
    let s = MpcSettings::default();
    let fine = s.max_knots * s.knot_spacing;
    let c = s.coarse_factor(task.steps / s.knot_spacing).unwrap();
    // Then, with the receding hold, every tick of the hold after the reach.
    let hold_ticks = plant.hold_after_steps();
    let per_trial = (task.steps - fine) / (c * s.knot_spacing) + s.max_knots + hold_ticks;
    let replans = timing.solve_s.len();
    let knots = 2 * per_trial;
    assert!(
        replans <= knots && 2 * replans >= knots,
        "{replans} re-plans for {knots} re-plan knots"
    );
    assert!(timing.applied > 0);
}

/// The policy of iLQG with its stochastic terms (σ = 0.1 on every joint's
/// torque, the robustness experiment's), refined from the deterministic plan:
/// on the heavier WAM7 it ends within 6 mm of t_right, where the fixed
/// policy ends farther off (no re-planning).
#[test]
fn the_stochastic_terms_policy_holds_on_a_heavier_wam7() {
    let task = Task::from_toml_file(Path::new(ROOT).join("configs/tasks/wam7_right.toml")).unwrap();
    let r = task.solve(&mut ());
    let n = task.nq();
    let noisy = task
        .variant(|c| {
            c.noise = Some(ofc_costs::NoiseConfig {
                control_dependent: vec![0.1; n],
                additive: None,
                start: ofc_costs::NoiseStart::Plan,
            })
        })
        .unwrap();
    let rs = noisy.solve_from(r.solution.u_nominal(), &mut ()).unwrap();
    assert!(
        rs.solution.status.is_converged(),
        "{:?}",
        rs.solution.status
    );
    let plant = heavy_accurate().at_period(task.dt).unwrap();
    let end = |policy: &ilqg::AffinePolicy| {
        experiments::run_policy(&task, &plant, 1, 1, policy)[0].final_error_mm(task.target_position)
    };
    let (fixed_mm, stochastic_mm) = (end(&r.policy), end(&rs.policy));
    assert!(
        stochastic_mm <= 6.0 && stochastic_mm < fixed_mm,
        "stochastic terms {stochastic_mm:.2} mm, fixed policy {fixed_mm:.2} mm"
    );
}

#[test]
fn the_push_moves_the_arm() {
    let task =
        Task::from_toml_file(Path::new(ROOT).join("configs/tasks/wam4_center.toml")).unwrap();
    let r = task.solve(&mut ());
    let pushed: PlantConfig =
        ofc_costs::read_toml(&Path::new(ROOT).join("configs/plants/push.toml")).unwrap();
    let run = |cfg: &PlantConfig| {
        let cfg = cfg.at_period(task.dt).unwrap();
        let mut p = Plant::sample(&task.model, &cfg, 3);
        run_episode(
            &task.model,
            &mut p,
            &mut OfcController { policy: &r.policy },
            &task.q0,
            cfg.phases(task.steps),
        )
    };
    let (a, b) = (run(&PlantConfig::default()), run(&pushed));
    let at = |ep: &plant_sim::Episode| ep.tool[ep.reach_start + 450];
    let dy = (at(&b)[1] - at(&a)[1]).abs();
    assert!(
        dy > 1e-3,
        "the tool 50 ms after the push moved {dy} m sideways"
    );
    // Before the push, identical.
    assert_eq!(a.tool[ep_before(&a)], b.tool[ep_before(&b)]);
}

fn ep_before(ep: &plant_sim::Episode) -> usize {
    ep.reach_start + 300
}

/// The receding hold after the reach: on the heavier WAM7 the model's gravity
/// compensation lets the arm sag off the target within the 0.4 s hold; the
/// default 0.1 s window, re-planned to the target every tick, holds it.
#[test]
fn the_receding_hold_keeps_the_heavier_wam7_nearer_the_target() {
    let task =
        Task::from_toml_file(Path::new(ROOT).join("configs/tasks/wam7_center.toml")).unwrap();
    let r = task.solve(&mut ());
    let plant = heavy_accurate().at_period(task.dt).unwrap();
    let end = |ep: &plant_sim::Episode| ep.end_error_mm(task.target_position);
    let mut after = vec![];
    for hold_knots in [0, MpcSettings::default().hold_knots] {
        let settings = MpcSettings {
            hold_knots,
            ..MpcSettings::default()
        };
        let mut e = 0.0;
        let t = experiments::mpc::mpc_trials(
            &task,
            &r.policy,
            &plant,
            1,
            1,
            &settings,
            &mut |_, ep| {
                e = end(ep);
            },
        )
        .unwrap();
        assert_eq!(t.failed, 0);
        after.push(e);
    }
    assert!(
        after[1] < 0.25 * after[0] && after[1] < 1.0,
        "after the hold: {:.2} mm re-planned, {:.2} mm with gravity compensation",
        after[1],
        after[0]
    );
}

#[test]
fn a_re_plan_grid_too_coarse_for_the_arm_is_refused() {
    // 40-tick knots are 80 ms steps: the WAM7's plan on that grid, run on the
    // task's 2 ms grid, ends centimetres off, and so would every re-plan.
    let task = Task::from_toml_file(Path::new(ROOT).join("configs/tasks/wam7_right.toml")).unwrap();
    let r = task.solve(&mut ());
    let settings = MpcSettings {
        knot_spacing: 40,
        ..MpcSettings::default()
    };
    let e = ofc_costs::ReachMpc::new(&task, &r.policy, settings)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("mpc.knot_spacing") && e.contains("too coarse") && e.contains("80 ms"),
        "{e}"
    );
}
