//! The paper's reaching tasks end to end (K = 800, dt = 0.002, friction on, from
//! gravity compensation) and the barrier comparison of Fig. 4. Prints the figures
//! the issue asks to report (run with `--nocapture`).

use ilqg::Status;
use ofc_costs::{Integrator, LimitKind, ReachResult, Task};

/// The per-joint report names each joint that leaves a limit, by the excess
/// found at its knot; its worst entry, and the reported maximum, are the
/// largest excess over every state of the plan.
fn check_violation_report(t: &Task, r: &ReachResult) {
    let n = t.nq();
    let l = &t.limits;
    let excess = |kind, x: &[f64], j: usize| match kind {
        LimitKind::Position => (x[j] - l.q_max[j]).max(l.q_min[j] - x[j]),
        LimitKind::Velocity => x[n + j].abs() - l.qd_max[j],
    };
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
        let from_states = (0..=t.steps)
            .flat_map(|k| (0..n).map(move |j| (k, j)))
            .map(|(k, j)| excess(kind, r.solution.x(k), j))
            .fold(0.0, f64::max);
        assert_eq!(worst, max, "{kind:?}");
        assert_eq!(max, from_states, "{kind:?}");
        for v in &of_kind {
            assert_eq!(
                excess(kind, r.solution.x(v.knot), v.joint),
                v.excess,
                "{v:?}"
            );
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

/// The largest diagonal velocity gain L_D(i,i) over the plan, joints `from..`.
fn largest_velocity_gain(t: &Task, r: &ReachResult, from: usize) -> f64 {
    let n = t.nq();
    let p = &r.policy;
    (0..p.horizon())
        .flat_map(|k| (from..n).map(move |j| p.gain(k)[(j, n + j)]))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The task with the paper's explicit Euler step (eq. 4).
fn explicit(t: &Task) -> Task {
    t.variant(|c| c.solver.integrator = Integrator::Euler)
        .unwrap()
}

#[test]
fn one_euler_step_is_unstable_for_the_wrist_friction_and_three_sub_steps_or_the_implicit_step_are_not(
) {
    let implicit = task(7, "center");
    assert_eq!(implicit.config.solver.integrator, Integrator::ImplicitEuler);
    let t = explicit(&implicit);
    let stiff = t.friction_stiffness();
    assert!(stiff[..4].iter().all(|&s| s < 0.5), "{stiff:?}");
    assert!(stiff[4..].iter().all(|&s| s > 2.0), "{stiff:?}");
    assert_eq!(t.stable_substeps(), 3);
    assert_eq!(explicit(&task(4, "center")).stable_substeps(), 1);
    // The implicit step is stable at any stiffness: one step suffices.
    assert_eq!(implicit.stability_limit(), f64::INFINITY);
    assert_eq!(implicit.stable_substeps(), 1);
    let no_friction = t.variant(|c| c.robot.friction = false).unwrap();
    assert!(no_friction.friction_stiffness().iter().all(|&s| s == 0.0));
    let r1 = t.solve(&mut ());
    let t3 = t.variant(|c| c.solver.substeps = 3).unwrap();
    assert!(t3.friction_stiffness().iter().all(|&s| s < 2.0));
    assert_eq!(
        t3.stable_substeps(),
        3,
        "the count needed, whatever is configured"
    );
    assert_eq!(t3.dynamics().dt(), t.dt, "the knots keep their period");
    let r3 = t3.solve(&mut ());
    assert_eq!(r3.solution.status, Status::Converged);
    assert!(r3.error_mm < 5.0, "{} mm", r3.error_mm);
    // With one step the plan pushes the moving wrist (it cancels the model's
    // overshoot); with three it does not, to a tenth.
    let (g1, g3) = (
        largest_velocity_gain(&t, &r1, 4),
        largest_velocity_gain(&t3, &r3, 4),
    );
    // The implicit step: one step per knot, no velocity gain that pushes.
    let ri = implicit.solve(&mut ());
    assert_eq!(ri.solution.status, Status::Converged);
    assert!(ri.error_mm < 5.0, "{} mm", ri.error_mm);
    let gi = largest_velocity_gain(&implicit, &ri, 0);
    eprintln!(
        "largest wrist L_D(i,i): one explicit step {g1:+.3}, three sub-steps {g3:+.3}, implicit {gi:+.3} N m s/rad"
    );
    assert!(g1 > 1.0, "{g1}");
    assert!(g3 < 0.1 * g1, "{g3} vs {g1}");
    assert!(gi < 0.05, "{gi}");
}

/// `[noise]` starts from the task's plan without noise by default (a
/// continuation): the solve counts both solves' iterations and ends at a plan
/// of its own; `start = "initial-guess"` solves with the noise terms directly;
/// an unknown start is refused by name.
#[test]
fn noise_terms_refine_the_plan_by_default() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/tasks"));
    let text = std::fs::read_to_string(dir.join("wam4_center.toml")).unwrap();
    let with = |start: &str| {
        Task::from_toml_str(
            &format!("{text}\n[noise]\ncontrol_dependent = [0.1, 0.1, 0.1, 0.1]\n{start}"),
            dir,
        )
    };
    let plain = Task::from_toml_str(&text, dir).unwrap().solve(&mut ());
    let mut rec = ilqg::Recorder::default();
    let refined = with("").unwrap().solve(&mut rec);
    assert_eq!(refined.solution.status, Status::Converged);
    let second = refined.solution.iterations - plain.solution.iterations;
    assert!(second >= 1, "{} iterations", refined.solution.iterations);
    assert_eq!(rec.iterations.len(), refined.solution.iterations);
    assert_eq!(
        rec.iterations[plain.solution.iterations].iteration, 1,
        "the refinement numbers its iterations from 1"
    );
    assert_ne!(refined.solution.u_nominal(), plain.solution.u_nominal());
    let direct = with("start = \"initial-guess\"").unwrap().solve(&mut ());
    assert_eq!(direct.solution.status, Status::Converged);
    assert_ne!(direct.solution.u_nominal(), refined.solution.u_nominal());
    let err = with("start = \"warm\"").unwrap_err().to_string();
    assert!(err.contains("warm") && err.contains("start"), "{err}");
}

/// A via-point task (docs/ofc-costs.md, "Via points"): the plan passes each
/// point within its tolerance and still reaches the target, inside the hard
/// limits; without the points the same reach passes them far away.
#[test]
fn a_plan_passes_its_via_points() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam4_via.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 200");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    assert_eq!(t.via_points.len(), 3);
    let r = t.solve(&mut ());
    assert!(r.converged(), "{:?}", r.solution.status);
    assert!(r.issues.is_empty(), "{:?}", r.issues);
    assert_eq!(r.via_errors_mm.len(), 3);
    for (v, e) in t.via_points.iter().zip(&r.via_errors_mm) {
        assert!(
            *e < 1e3 * v.tolerance,
            "via point at knot {}: {e} mm",
            v.knot
        );
    }
    assert!(r.error_mm < 10.0, "{} mm", r.error_mm);
    assert!(r.cost.via_points > 0.0 && r.cost.via_points < r.cost.total);
    let plain = t.variant(|c| c.via.clear()).unwrap();
    let r0 = plain.solve(&mut ());
    let missed = plain_errors(&t, &r0);
    assert!(
        missed.iter().any(|e| *e > 50.0),
        "the straight reach passes them: {missed:?}"
    );
}

/// A via point given as a pose (`[[via]] pose`): the plan passes it in its
/// orientation too. The pose is the position-only plan's tool frame at that
/// knot turned by 0.4 rad about the base z axis; the plan with the pose ends
/// within `[target] orientation_tolerance` of it, the position-only plan 0.4 rad
/// away.
#[test]
fn a_plan_passes_a_via_pose_in_its_orientation() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam7_via.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 200");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    let r0 = t.solve(&mut ());
    assert!(r0.converged() && r0.issues.is_empty(), "{:?}", r0.issues);
    assert!(r0.via_orientation_errors_rad.iter().all(Option::is_none));
    let k = t.via_points[1].knot;
    let mut data = wam_model::Data::new(&t.model);
    wam_model::forward_kinematics(&t.model, &mut data, &r0.solution.x(k)[..t.nq()]);
    let r = data.tool_rotation();
    let rz = wam_model::spatial::axis_angle([0.0, 0.0, 1.0], 0.4);
    let turned: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|m| rz[i][m] * r[m][j]).sum()));
    let p = t.via_points[1].position;
    let pose: [[f64; 4]; 4] = std::array::from_fn(|i| {
        if i == 3 {
            [0.0, 0.0, 0.0, 1.0]
        } else {
            [turned[i][0], turned[i][1], turned[i][2], p[i]]
        }
    });
    let posed = t
        .variant(|c| {
            c.via[1].position = None;
            c.via[1].pose = Some(pose);
        })
        .unwrap();
    let before = posed.via_orientation_errors_rad(|k| &r0.solution.x(k)[..7])[1].unwrap();
    assert!((before - 0.4).abs() < 1e-9, "{before} rad");
    let r1 = posed.solve(&mut ());
    assert!(r1.converged() && r1.issues.is_empty(), "{:?}", r1.issues);
    let after = r1.via_orientation_errors_rad[1].expect("a pose");
    assert!(
        after < posed.config.target.orientation_tolerance,
        "{after} rad"
    );
    assert!(r1.via_orientation_errors_rad[0].is_none());
    assert!(r1.via_errors_mm[1] < 1e3 * posed.via_points[1].tolerance);
}

/// A via point of weight 0 changes nothing: its term adds exactly 0 to the
/// cost and its derivatives, so the plan is bit-identical to the plan without
/// it (docs/ofc-costs.md, "Via points").
#[test]
fn a_zero_weight_via_point_changes_nothing() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam4_via.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 120");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    let zero = t
        .variant(|c| c.via.iter_mut().for_each(|v| v.weight = Some(0.0)))
        .unwrap();
    let plain = t.variant(|c| c.via.clear()).unwrap();
    let (rz, rp) = (zero.solve(&mut ()), plain.solve(&mut ()));
    assert!(rp.converged(), "{:?}", rp.solution.status);
    assert_eq!(rz.solution.iterations, rp.solution.iterations);
    assert_eq!(rz.solution.u_nominal(), rp.solution.u_nominal());
    assert_eq!(rz.cost.via_points, 0.0);
    // The weighted points do change it (the comparison can fail).
    let r = t.solve(&mut ());
    assert_ne!(r.solution.u_nominal(), rp.solution.u_nominal());
}

/// A via point's `tolerance` under hard limits is a constraint: with every
/// point's weight 0 (no cost pulls the tool there) the plan still passes the
/// one with a tolerance within it, and misses the others as the plain reach
/// does; the constraint row's Jacobian matches central differences.
#[test]
fn a_via_tolerance_is_a_hard_constraint() {
    use ilqg::Constraints;
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam4_via.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 200");
    let t = Task::from_toml_str(&text, &configs.join("tasks"))
        .unwrap()
        .variant(|c| {
            c.via.iter_mut().for_each(|v| v.weight = Some(0.0));
            c.via[1].tolerance = Some(0.002);
        })
        .unwrap();
    assert!(t.via_points[1].hard && !t.via_points[0].hard);
    let r = t.solve(&mut ());
    assert!(r.converged(), "{:?}", r.solution.status);
    let e = &r.via_errors_mm;
    assert!(e[1] <= 2.0 + 0.1, "{e:?}");
    assert!(
        e[0] > 20.0 && e[2] > 20.0,
        "the free points are missed: {e:?}"
    );
    // The row at the point's knot: its value and Jacobian.
    let cp = t.constrained_problem().unwrap();
    let g = cp.constraints();
    let k = t.via_points[1].knot;
    let (m, n) = (g.len(k), t.nq());
    assert_eq!(m, g.len(k - 1) + 1);
    let mut ws = g.workspace();
    let x: Vec<f64> = r.solution.x(k).iter().map(|v| v + 0.01).collect();
    let u = vec![0.0; n];
    let (mut c, mut cx, mut cu) = (
        vec![0.0; m],
        ilqg::faer::Mat::<f64>::zeros(m, 2 * n),
        ilqg::faer::Mat::<f64>::zeros(m, n),
    );
    g.jacobians(&mut ws, k, &x, &u, &mut c, cx.as_mut(), cu.as_mut());
    let h = 1e-6;
    for j in 0..2 * n {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let (mut cp_, mut cm) = (vec![0.0; m], vec![0.0; m]);
        g.evaluate(&mut ws, k, &xp, &u, &mut cp_);
        g.evaluate(&mut ws, k, &xm, &u, &mut cm);
        let fd = (cp_[m - 1] - cm[m - 1]) / (2.0 * h);
        assert!(
            (cx[(m - 1, j)] - fd).abs() < 1e-6,
            "∂c/∂x{j}: {} vs {fd}",
            cx[(m - 1, j)]
        );
    }
}

/// The distances of a plan of another task from `t`'s via points (mm).
fn plain_errors(t: &Task, r: &ReachResult) -> Vec<f64> {
    let n = t.nq();
    t.via_errors_mm(|k| &r.solution.x(k)[..n])
}

/// A hit (docs/ofc-costs.md, "Hitting"): the plan passes the target at T with
/// the asked tool velocity, inside the hard limits, and the stopping terms are
/// off (the arm ends at speed).
#[test]
fn a_plan_hits_with_the_asked_velocity() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam4_hit.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 200");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    let c = t.cost();
    assert_eq!(c.final_velocity.weight, 0.0);
    assert_eq!(c.soft_start_stop.weight(199), 0.0);
    assert!(c.soft_start_stop.weight(1) > 0.0, "the soft start stays");
    let r = t.solve(&mut ());
    assert!(r.converged(), "{:?}", r.solution.status);
    assert!(r.issues.is_empty(), "{:?}", r.issues);
    let h = r.hit.expect("a hit task reports its velocity");
    assert!(h.error < 0.05 && h.angle < 0.05, "{h:?}");
    assert!(r.cost.target_velocity > 0.0 && r.cost.final_velocity == 0.0);
    assert!(
        r.max_velocity_violation < 1e-3,
        "{}",
        r.max_velocity_violation
    );
}

/// A hit on the way, then braking (`[[via]] velocity`, docs/ofc-costs.md,
/// "Hitting"): the plan passes the via point at its velocity, then comes to
/// rest at the target by T, inside the hard limits throughout; the same
/// task without the velocity passes the point nearly at rest.
#[test]
fn a_plan_hits_on_the_way_and_brakes_to_rest() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam7_hit_brake.toml"))
        .unwrap()
        .replace("steps = 1000", "steps = 250");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    let c = t.cost();
    assert!(c.final_velocity.weight > 0.0 && c.soft_start_stop.weight(249) > 0.0);
    assert!(c.target_velocity.is_none(), "the hit is the via point's");
    let r = t.solve(&mut ());
    assert!(r.converged() && r.issues.is_empty(), "{:?}", r.issues);
    let h = r.via_hits[0].expect("a via point with a velocity reports it");
    assert!(h.error < 0.05 && h.angle < 0.05, "{h:?}");
    assert!(r.hit.is_none());
    assert!(r.via_errors_mm[0] < 10.0 && r.error_mm < 10.0);
    let n = t.nq();
    let rest = r.solution.x(t.steps)[n..]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(rest < 0.05, "largest joint speed at T {rest} rad/s");
    assert!(r.max_position_violation < 1e-3 && r.max_velocity_violation < 1e-3);
    let still = t.variant(|c| c.via[0].velocity = None).unwrap();
    let slow = still.via_hit_errors(|k| r.solution.x(k));
    assert!(slow[0].is_none(), "no velocity, nothing to measure");
    let r0 = still.solve(&mut ());
    let v0 = t.via_hit_errors(|k| r0.solution.x(k))[0].unwrap();
    assert!(
        v0.error > 0.5,
        "without the velocity the tool passes at {:?} m/s",
        v0.velocity
    );
}

/// A throw (docs/ofc-costs.md, "Throwing"): the plan's release lands within
/// the tolerance, the arm comes to rest at the target inside the hard limits,
/// and the landing is the ballistic flight from the release state.
#[test]
fn a_plan_throws_to_its_landing_point() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam4_throw.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 200");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    let th = t.throw().unwrap().clone();
    assert_eq!(th.knot, 125);
    let r = t.solve(&mut ());
    assert!(r.converged(), "{:?}", r.solution.status);
    assert!(r.issues.is_empty(), "{:?}", r.issues);
    let e = r.throw.unwrap();
    assert!(e.error_mm < 30.0, "{e:?}");
    let l = e.landing.unwrap();
    let (p, v) = (e.release_position, e.release_velocity);
    let z = p[2] + v[2] * l.time - 0.5 * th.gravity * l.time * l.time;
    assert!((z - th.landing[2]).abs() < 1e-9, "{z}");
    assert!(r.cost.throw_landing > 0.0 && r.cost.throw_landing < r.cost.total);
    assert!(r.error_mm < 10.0 && r.max_position_violation < 1e-4);
}

/// Obstacles (docs/ofc-costs.md, "Obstacles"): around a sphere across the
/// straight path the plan keeps the margin at every knot, where the same reach
/// without it goes through it; a sphere far from the arm leaves the plan
/// bit-identical. (K = 200, dt = 8 ms.)
#[test]
fn a_plan_goes_around_an_obstacle() {
    let configs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let text = std::fs::read_to_string(configs.join("tasks/wam4_obstacle.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 200");
    let t = Task::from_toml_str(&text, &configs.join("tasks")).unwrap();
    let r = t.solve(&mut ());
    assert!(r.converged(), "{:?}", r.solution.status);
    assert!(r.issues.is_empty(), "{:?}", r.issues);
    let c = r.clearance.unwrap();
    assert!(c.smallest_mm > 19.9, "{c:?}");
    let n = t.nq();
    let plain = t.variant(|c| c.obstacle.clear()).unwrap();
    let r0 = plain.solve(&mut ());
    let through = t
        .clearance(|k| &r0.solution.x(k)[..n], 0..=t.steps)
        .unwrap();
    assert!(through.smallest_mm < 0.0, "{through:?}");
    let far = t
        .variant(|c| {
            c.obstacle[0].center = [5.0, 5.0, 5.0];
        })
        .unwrap();
    let rf = far.solve(&mut ());
    assert_eq!(rf.solution.u_nominal(), r0.solution.u_nominal());
    assert_eq!(rf.solution.iterations, r0.solution.iterations);
}

/// A hard-limit reach solved coarse to fine (the default at K = 800) ends
/// inside its limits at the target, reports its coarse stage, and reaches a
/// cost within a few per cent of the same task solved at K only.
#[test]
fn a_coarse_stage_seeds_the_refinement() {
    let t = task(4, "center")
        .variant(|c| c.limits.mode = ofc_costs::LimitsMode::Hard)
        .unwrap();
    assert_eq!(t.config.coarse_steps(), Some(100));
    let r = t.solve(&mut ());
    let coarse = r.coarse.expect("a coarse stage ran");
    assert_eq!(coarse.steps, 100);
    assert!(coarse.iterations > 0 && coarse.time_s > 0.0);
    assert!(r.solution.status.is_converged(), "{:?}", r.solution.status);
    assert!(r.error_mm < 10.0, "{} mm", r.error_mm);
    assert!(r.max_position_violation <= 1e-4 && r.max_velocity_violation <= 1e-3);
    let single = t
        .variant(|c| c.solver.coarse_steps = Some(0))
        .unwrap()
        .solve(&mut ());
    assert!(single.coarse.is_none());
    let gap = (r.cost.total - single.cost.total) / single.cost.total;
    assert!(
        gap.abs() < 0.05,
        "coarse to fine {} vs single grid {}",
        r.cost.total,
        single.cost.total
    );
}
