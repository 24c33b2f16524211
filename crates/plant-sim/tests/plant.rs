//! The plant and the controllers: replay identities, integration accuracy (its
//! own, and on a whole perturbed reach), energy, reproducibility, feedback vs
//! open loop, minimum-jerk boundary values.

use ofc_costs::Task;
use plant_sim::{
    run_episode, MinJerk, MinJerkPd, OfcController, OpenLoopController, Plant, PlantConfig,
    PlantIntegrator,
};
use proptest::prelude::*;
use std::sync::OnceLock;
use wam_model::{Data, Model};

fn configs() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

/// WAM4 centre reach at dt = 0.01 (K = 160), friction and armature on; solved once.
fn solved() -> &'static (Task, ilqg::AffinePolicy) {
    static CELL: OnceLock<(Task, ilqg::AffinePolicy)> = OnceLock::new();
    CELL.get_or_init(|| {
        let text = std::fs::read_to_string(configs().join("tasks/wam4_center.toml"))
            .unwrap()
            .replace("steps = 800", "steps = 160");
        let task = Task::from_toml_str(&text, &configs().join("tasks")).unwrap();
        let r = task.solve(&mut ());
        assert!(r.converged());
        (task, r.policy)
    })
}

fn ideal(dt: f64) -> PlantConfig {
    PlantConfig {
        dt: Some(dt),
        ..PlantConfig::ideal()
    }
}

#[test]
fn ideal_plant_with_the_planners_integrator_replays_the_plan_exactly() {
    let (task, policy) = solved();
    // The plan's own scheme (the tasks' default, implicit in the friction).
    assert_eq!(
        task.config.solver.integrator,
        PlantIntegrator::ImplicitEuler
    );
    let cfg = PlantConfig {
        integrator: task.config.solver.integrator,
        ..ideal(task.dt)
    };
    let mut plant = Plant::sample(&task.model, &cfg, 0);
    let mut c = OfcController { policy };
    let ep = run_episode(
        &task.model,
        &mut plant,
        &mut c,
        &task.q0,
        plant_sim::Phases {
            hold_before: 0.0,
            hold_after: 0.0,
            ..cfg.phases(task.steps)
        },
    );
    for k in 0..=task.steps {
        let (a, b) = (ep.state(k), &policy.x(k));
        for i in 0..a.len() {
            assert!(
                (a[i] - b[i]).abs() < 1e-9,
                "knot {k}, state {i}: {} vs {}",
                a[i],
                b[i]
            );
        }
    }
}

/// Largest state difference from the plan when the plant integrates with
/// `integrator` and `substeps`.
fn replay_error(integrator: PlantIntegrator, substeps: usize, reference: &[Vec<f64>]) -> f64 {
    let (task, policy) = solved();
    let cfg = PlantConfig {
        integrator,
        substeps,
        ..ideal(task.dt)
    };
    let mut plant = Plant::sample(&task.model, &cfg, 0);
    let mut c = OpenLoopController { policy };
    let ep = run_episode(
        &task.model,
        &mut plant,
        &mut c,
        &task.q0,
        plant_sim::Phases {
            hold_before: 0.0,
            hold_after: 0.0,
            ..cfg.phases(task.steps)
        },
    );
    (0..=task.steps)
        .map(|k| {
            ep.state(k)
                .iter()
                .zip(&reference[k])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn finer_integration_converges_at_the_expected_order() {
    let (task, policy) = solved();
    // Reference: the same open-loop torques integrated with RK4 at 64 substeps.
    let cfg = PlantConfig {
        integrator: PlantIntegrator::Rk4,
        substeps: 64,
        ..ideal(task.dt)
    };
    let mut plant = Plant::sample(&task.model, &cfg, 0);
    let mut c = OpenLoopController { policy };
    let ep = run_episode(
        &task.model,
        &mut plant,
        &mut c,
        &task.q0,
        plant_sim::Phases {
            hold_before: 0.0,
            hold_after: 0.0,
            ..cfg.phases(task.steps)
        },
    );
    let reference: Vec<Vec<f64>> = (0..=task.steps).map(|k| ep.state(k).to_vec()).collect();
    let (e8, e16) = (
        replay_error(PlantIntegrator::Euler, 8, &reference),
        replay_error(PlantIntegrator::Euler, 16, &reference),
    );
    let ratio = e8 / e16;
    assert!(
        (1.7..2.3).contains(&ratio),
        "Euler: error {e8:e} -> {e16:e}, ratio {ratio}"
    );
    let (r2, r4) = (
        replay_error(PlantIntegrator::Rk4, 2, &reference),
        replay_error(PlantIntegrator::Rk4, 4, &reference),
    );
    let ratio = r2 / r4;
    assert!(
        ratio > 10.0,
        "RK4: error {r2:e} -> {r4:e}, ratio {ratio} (order 4: 16)"
    );
}

fn energy(model: &Model, data: &mut Data, x: &[f64]) -> f64 {
    let n = model.nq();
    wam_model::kinetic_energy(model, data, &x[..n], &x[n..])
        + wam_model::potential_energy(model, data, &x[..n])
}

/// A controller that commands nothing.
struct Passive;
impl plant_sim::Controller for Passive {
    fn control(&mut self, _: usize, _: &[f64], u: &mut [f64]) {
        u.fill(0.0);
    }
}

#[test]
fn passive_plant_conserves_energy_without_friction_and_loses_it_with() {
    let (task, _) = solved();
    let q0 = [0.3, -0.5, 0.4, 1.2];
    for friction in [false, true] {
        let factor = if friction { 1.0 } else { 0.0 };
        let cfg = PlantConfig {
            dt: Some(0.002),
            integrator: PlantIntegrator::Rk4,
            substeps: 4,
            viscous_factor: factor,
            coulomb_factor: factor,
            ..PlantConfig::ideal()
        };
        let mut plant = Plant::sample(&task.model, &cfg, 0);
        let mut data = Data::new(plant.model());
        let ep = run_episode(
            &task.model,
            &mut plant,
            &mut Passive,
            &q0,
            plant_sim::Phases {
                hold_before: 0.0,
                hold_after: 0.0,
                ..cfg.phases(500)
            },
        );
        let model = Plant::sample(&task.model, &cfg, 0).model().clone();
        let energies: Vec<f64> = (0..=500)
            .map(|s| energy(&model, &mut data, ep.state(s)))
            .collect();
        let e0 = energies[0];
        if friction {
            for w in energies.windows(2) {
                assert!(w[1] <= w[0] + 1e-9, "energy rose from {} to {}", w[0], w[1]);
            }
            assert!(energies[500] < e0 - 1.0);
        } else {
            let drift = energies.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max);
            assert!(drift < 1e-6 * (1.0 + e0.abs()), "energy drift {drift}");
        }
    }
}

#[test]
fn same_seed_same_log_different_seed_different_log() {
    let (task, policy) = solved();
    let cfg = PlantConfig {
        dt: Some(task.dt),
        ..PlantConfig::default()
    };
    let run = |seed| {
        let mut plant = Plant::sample(&task.model, &cfg, seed);
        let mut c = OfcController { policy };
        run_episode(
            &task.model,
            &mut plant,
            &mut c,
            &task.q0,
            cfg.phases(task.steps),
        )
    };
    let (a, b, c) = (run(11), run(11), run(12));
    assert_eq!(a.x, b.x);
    assert_eq!(a.u_applied, b.u_applied);
    assert_ne!(a.x, c.x);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    #[test]
    fn feedback_ends_closer_to_the_target_than_open_loop(seed in any::<u64>()) {
        let (task, policy) = solved();
        let cfg = PlantConfig { dt: Some(task.dt), ..PlantConfig::default() };
        let mut p1 = Plant::sample(&task.model, &cfg, seed);
        let mut p2 = Plant::sample(&task.model, &cfg, seed);
        let closed = run_episode(&task.model, &mut p1, &mut OfcController { policy }, &task.q0, plant_sim::Phases { hold_after: 0.0, ..cfg.phases(task.steps) });
        let open = run_episode(&task.model, &mut p2, &mut OpenLoopController { policy }, &task.q0, plant_sim::Phases { hold_after: 0.0, ..cfg.phases(task.steps) });
        let (ec, eo) = (closed.final_error_mm(task.target_position), open.final_error_mm(task.target_position));
        prop_assert!(ec < eo, "closed loop {} mm vs open loop {} mm", ec, eo);
    }
}

#[test]
fn minimum_jerk_meets_its_boundary_conditions_exactly() {
    let mj = MinJerk {
        q0: vec![0.1, -0.89, 0.3],
        qf: vec![-0.4, 0.43, 1.2],
        duration: 1.6,
        dt: 0.002,
    };
    let (mut q, mut qd, mut qdd) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    mj.sample(0.0, &mut q, &mut qd, &mut qdd);
    assert_eq!(q.to_vec(), mj.q0);
    assert_eq!(qd, [0.0; 3]);
    assert_eq!(qdd, [0.0; 3]);
    mj.sample(1.6, &mut q, &mut qd, &mut qdd);
    for i in 0..3 {
        assert!((q[i] - mj.qf[i]).abs() < 1e-15);
        assert!(qd[i].abs() < 1e-15 && qdd[i].abs() < 1e-12);
    }
    // midpoint: half way, peak velocity 15/8 Δq/T
    mj.sample(0.8, &mut q, &mut qd, &mut qdd);
    for i in 0..3 {
        let dq = mj.qf[i] - mj.q0[i];
        assert!((q[i] - (mj.q0[i] + 0.5 * dq)).abs() < 1e-15);
        assert!((qd[i] - 1.875 * dq / 1.6).abs() < 1e-12);
    }
}

#[test]
fn factory_gain_pd_is_stiff_against_an_obstacle_and_ofc_is_not() {
    let (task, policy) = solved();
    let n = task.nq();
    let qf = policy.x(task.steps)[..n].to_vec();
    // A balloon half way along both routes (the OFC plan's and the minimum-jerk
    // joint path's tool positions at T/2), large enough that both run into it.
    let mut data = Data::new(&task.model);
    wam_model::forward_kinematics(&task.model, &mut data, &policy.x(task.steps / 2)[..n]);
    let a = data.tool_position();
    let mj = MinJerk {
        q0: task.q0.clone(),
        qf: qf.clone(),
        duration: 1.6,
        dt: task.dt,
    };
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    mj.sample(0.8, &mut q, &mut qd, &mut qdd);
    wam_model::forward_kinematics(&task.model, &mut data, &q);
    let b = data.tool_position();
    let center = [
        (a[0] + b[0]) / 2.0,
        (a[1] + b[1]) / 2.0,
        (a[2] + b[2]) / 2.0,
    ];
    let half = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() / 2.0;
    let cfg = PlantConfig {
        dt: Some(task.dt),
        obstacle: Some(plant_sim::Obstacle {
            center,
            radius: half + 0.03,
            stiffness: 2000.0,
            damping: 20.0,
        }),
        ..PlantConfig::default()
    };
    let mut p1 = Plant::sample(&task.model, &cfg, 3);
    let ofc = run_episode(
        &task.model,
        &mut p1,
        &mut OfcController { policy },
        &task.q0,
        plant_sim::Phases {
            hold_before: 0.0,
            hold_after: 0.0,
            ..cfg.phases(task.steps)
        },
    );
    // P = 2000 with D = 40: the paper's D = 500 makes the sampled loop unstable (docs/plant-sim.md).
    let mut pd = MinJerkPd::pd(
        mj,
        vec![2000.0; n],
        vec![40.0; n],
        task.model.tau_max.clone(),
    );
    let mut p2 = Plant::sample(&task.model, &cfg, 3);
    let stiff = run_episode(
        &task.model,
        &mut p2,
        &mut pd,
        &task.q0,
        plant_sim::Phases {
            hold_before: 0.0,
            hold_after: 0.0,
            ..cfg.phases(task.steps)
        },
    );
    let (f_ofc, _) = ofc.peak_contact();
    let (f_pd, _) = stiff.peak_contact();
    assert!(f_ofc > 0.0, "the obstacle is on the path");
    assert!(
        f_pd > 1.5 * f_ofc,
        "peak contact force: PD {f_pd} N vs OFC {f_ofc} N"
    );
}

/// The default plant (RK4, 4 sub-steps per 2 ms period) is an accurate model of
/// the continuous robot, independent of the planner's discretisation: on a
/// whole perturbed reach of the WAM4 and the WAM7 under their OFC plans (noise,
/// stiction, mass and friction errors, seeded alike), the tool ends within
/// 0.1 mm of where the same plant integrated with 64 sub-steps ends.
#[test]
fn the_default_plants_integration_error_on_a_reach_is_below_a_tenth_of_a_millimetre() {
    for file in ["wam4_center", "wam7_center"] {
        let task = Task::from_toml_file(configs().join(format!("tasks/{file}.toml"))).unwrap();
        let r = task.solve(&mut ());
        assert!(r.converged(), "{file}");
        let end = |substeps: usize| {
            let cfg = PlantConfig {
                dt: Some(task.dt),
                substeps,
                ..PlantConfig::default()
            };
            let mut plant = Plant::sample(&task.model, &cfg, 3);
            let mut c = OfcController { policy: &r.policy };
            let ep = run_episode(
                &task.model,
                &mut plant,
                &mut c,
                &task.q0,
                cfg.phases(task.steps),
            );
            ep.tool[ep.reach_end]
        };
        let (a, b) = (end(PlantConfig::default().substeps), end(64));
        let d =
            1e3 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(d < 0.1, "{file}: {d} mm between 4 and 64 sub-steps");
        eprintln!("{file}: {d:.2e} mm between 4 and 64 RK4 sub-steps per period");
    }
}

/// The default plant takes as many RK4 sub-steps per period as its friction
/// at rest (stiction included) needs: the WAM7 with its rotor inertia (the
/// paper's tasks) the configured 4, so its results are unchanged; without it,
/// and the xArm7 with the friction its URDF declares (a palm of 1.4e-4 kg m²),
/// more. Held under gravity compensation, each stays finite and still.
#[test]
fn the_default_plant_takes_the_sub_steps_its_friction_needs() {
    let fixtures =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/robots");
    let wam_q0 = vec![0.0, -0.89, 0.0, 2.0, 0.0, 0.0, 0.0];
    let armature = [
        0.205190, 0.094428, 0.094428, 0.034628, 0.001584, 0.001641, 0.000318,
    ];
    let wam = Model::from_urdf_file(configs().join("wam7.urdf"), None, "tool").unwrap();
    let xarm = Model::from_urdf_file(fixtures.join("xarm7.urdf"), None, "link_eef").unwrap();
    let cases = [
        (
            "WAM7 with its rotor inertia",
            wam.clone().with_armature(&armature).unwrap(),
            wam_q0.clone(),
            Some(4),
        ),
        ("WAM7 without it", wam, wam_q0, None),
        (
            "xArm7",
            xarm,
            vec![0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0],
            None,
        ),
    ];
    for (name, model, q0, expected) in cases {
        let cfg = PlantConfig {
            dt: Some(0.002),
            ..PlantConfig::default()
        };
        let mut data = Data::new(&model);
        let mut g = vec![0.0; model.nq()];
        wam_model::gravity(&model, &mut data, &q0, &mut g);
        let mut p = Plant::sample(&model, &cfg, 1);
        p.reset(&q0, &g);
        let mut applied = vec![0.0; model.nq()];
        for _ in 0..500 {
            p.step(&g, &mut applied);
        }
        let x = p.state();
        assert!(x.iter().all(|v| v.is_finite()), "{name}: {x:?}");
        let speed = x[model.nq()..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // Still up to the torque noise (0.05 N m per period on a light wrist).
        assert!(speed < 0.5, "{name}: held arm moves at {speed} rad/s");
        match expected {
            Some(n) => assert_eq!(p.substeps(), n, "{name}"),
            None => assert!(p.substeps() > 4, "{name}: {} sub-steps", p.substeps()),
        }
    }
}
