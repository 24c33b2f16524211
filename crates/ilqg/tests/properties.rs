//! Invariants of the solver on nonlinear problems, and its adapters.

mod common;
use common::*;
use ilqg::faer::reborrow::ReborrowMut;
use ilqg::faer::Mat;
use ilqg::{
    AffinePolicy, ContinuousDynamics, ContinuousFiniteDiff, Dynamics, Euler, FiniteDiff, Problem,
    Recorder, Rk4, SemiImplicitEuler, Settings, Solver, Status, Step, Substeps, VectorField,
};
use proptest::prelude::*;

const DT: f64 = 0.02;
const K: usize = 150;

fn swing_up(limit: f64) -> Problem<Euler<Pendulum>, SwingUp> {
    Problem::new(
        Euler {
            system: Pendulum,
            dt: DT,
        },
        SwingUp::up(DT),
        vec![0.0, 0.0],
        K,
    )
    .unwrap()
    .with_control_bounds(vec![-limit], vec![limit])
    .unwrap()
}

#[test]
fn pendulum_swings_up_under_a_torque_limit() {
    let problem = swing_up(2.0);
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let sol = solver.solve(&problem, &vec![0.0; K], &mut ()).unwrap();
    assert_eq!(sol.status, Status::Converged);
    let x = sol.x(K);
    assert!(
        (x[0] - std::f64::consts::PI).abs() < 0.02,
        "final angle {}",
        x[0]
    );
    assert!(x[1].abs() < 0.05, "final velocity {}", x[1]);
    // the limit is active (m g l = 4.9 > 2): the solution saturates somewhere
    assert!(sol
        .u_nominal()
        .iter()
        .any(|u| (u.abs() - 2.0).abs() < 1e-12));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn accepted_cost_never_increases_and_bounds_hold(
        limit in 1.5..6.0f64,
        guess in prop::collection::vec(-3.0..3.0f64, K),
    ) {
        let problem = swing_up(limit);
        let mut solver = Solver::new(&problem, Settings::default()).unwrap();
        let mut rec = Recorder::default();
        let sol = solver.solve(&problem, &guess, &mut rec).unwrap();
        for w in sol.cost_history.windows(2) {
            prop_assert!(w[1] <= w[0], "cost rose from {} to {}", w[0], w[1]);
        }
        for s in rec.iterations.iter().filter(|s| s.accepted) {
            prop_assert!(s.actual_reduction > 0.0);
        }
        for &u in sol.u_nominal() {
            prop_assert!(u >= -limit && u <= limit, "u = {} outside ±{}", u, limit);
        }
        // Rows of L for controls clamped at a bound are zero.
        if sol.status == Status::Converged {
            for k in 0..K {
                let u = sol.u(k)[0];
                if (u.abs() - limit).abs() < 1e-12 {
                    let l = sol.feedback_gain(k);
                    prop_assert!(l[(0, 0)] == 0.0 && l[(0, 1)] == 0.0, "knot {} clamped but L = {:?}", k, l);
                }
            }
        }
        // The policy evaluated on the nominal reproduces the nominal controls.
        let policy = AffinePolicy::from_solution(sol, problem.bounds());
        let mut u = [0.0];
        for k in 0..K {
            policy.control(k, sol.x(k), &mut u);
            prop_assert!((u[0] - sol.u(k)[0]).abs() < 1e-12);
        }
    }

    #[test]
    fn finite_difference_adapters_agree_with_analytic_jacobians(
        x in prop::collection::vec(-3.0..3.0f64, 2),
        u in -5.0..5.0f64,
    ) {
        let u = [u];
        let (mut an_x, mut an_u) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
        let (mut fd_x, mut fd_u) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
        let mut xd = [0.0; 2];
        Pendulum.jacobians(&mut (), &x, &u, &mut xd, an_x.as_mut(), an_u.as_mut());
        let fdc = ContinuousFiniteDiff::new(Pendulum);
        let mut ws = fdc.workspace();
        fdc.jacobians(&mut ws, &x, &u, &mut xd, fd_x.as_mut(), fd_u.as_mut());
        for i in 0..2 {
            for j in 0..2 {
                prop_assert!((an_x[(i, j)] - fd_x[(i, j)]).abs() < 1e-6);
            }
            prop_assert!((an_u[(i, 0)] - fd_u[(i, 0)]).abs() < 1e-6);
        }
        // Discrete adapters: each integrator's analytic linearisation vs central
        // differences of its own step.
        fn compare<D: Dynamics + Clone>(d: D, x: &[f64], u: &[f64]) -> Result<(), TestCaseError> {
            let (mut ax, mut au) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
            let (mut bx, mut bu) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
            let (mut n1, mut n2) = ([0.0; 2], [0.0; 2]);
            let mut w = d.workspace();
            d.linearize(&mut w, 0, x, u, &mut n1, ax.as_mut(), au.as_mut());
            let fd = FiniteDiff::new(d);
            let mut w2 = fd.workspace();
            fd.linearize(&mut w2, 0, x, u, &mut n2, bx.as_mut(), bu.as_mut());
            prop_assert_eq!(n1, n2);
            for i in 0..2 {
                for j in 0..2 {
                    prop_assert!((ax[(i, j)] - bx[(i, j)]).abs() < 1e-7, "A[{},{}] {} vs {}", i, j, ax[(i, j)], bx[(i, j)]);
                }
                prop_assert!((au[(i, 0)] - bu[(i, 0)]).abs() < 1e-7);
            }
            Ok(())
        }
        compare(Euler { system: Pendulum, dt: 0.01 }, &x, &u)?;
        compare(SemiImplicitEuler { system: Pendulum, dt: 0.01 }, &x, &u)?;
        compare(Rk4 { system: Pendulum, dt: 0.01 }, &x, &u)?;
        // Sub-steps: the chain rule through three Euler steps and two RK4 steps.
        compare(Substeps { inner: Euler { system: Pendulum, dt: 0.01 / 3.0 }, substeps: 3 }, &x, &u)?;
        compare(Substeps { inner: Rk4 { system: Pendulum, dt: 0.005 }, substeps: 2 }, &x, &u)?;
    }
}

#[test]
fn substeps_are_the_inner_steps_repeated_and_one_is_the_inner_system() {
    let (x, u) = ([0.7, -1.3], [2.0]);
    let inner = Euler {
        system: Pendulum,
        dt: 0.004,
    };
    let mut w = inner.workspace();
    let mut manual = x;
    for _ in 0..5 {
        let mut next = [0.0; 2];
        inner.step(&mut w, 0, &manual, &u, &mut next);
        manual = next;
    }
    let five = Substeps {
        inner: inner.clone(),
        substeps: 5,
    };
    let mut w5 = five.workspace();
    let mut stepped = [0.0; 2];
    five.step(&mut w5, 0, &x, &u, &mut stepped);
    assert_eq!(stepped, manual);
    let (mut ax, mut au) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
    let mut linearised = [0.0; 2];
    five.linearize(
        &mut w5,
        0,
        &x,
        &u,
        &mut linearised,
        ax.as_mut(),
        au.as_mut(),
    );
    assert_eq!(linearised, manual);
    assert!(five.second_order_structure().is_none());
    // One sub-step: the inner system, bit for bit, structure included.
    let one = Substeps {
        inner: inner.clone(),
        substeps: 1,
    };
    let (mut bx, mut bu) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
    let (mut cx, mut cu) = (Mat::<f64>::zeros(2, 2), Mat::<f64>::zeros(2, 1));
    let (mut n1, mut n2) = ([0.0; 2], [0.0; 2]);
    one.linearize(
        &mut one.workspace(),
        0,
        &x,
        &u,
        &mut n1,
        bx.as_mut(),
        bu.as_mut(),
    );
    inner.linearize(&mut w, 0, &x, &u, &mut n2, cx.as_mut(), cu.as_mut());
    assert_eq!((n1, bx, bu), (n2, cx, cu));
    assert_eq!(
        one.second_order_structure().map(|s| (s.h, s.c_q, s.c_v)),
        inner.second_order_structure().map(|s| (s.h, s.c_q, s.c_v))
    );
}

/// Dynamics that return NaN once the angle passes 1 rad.
#[derive(Clone)]
struct Exploding;

impl VectorField for Exploding {
    type Workspace = ();
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn workspace(&self) {}
    fn derivative(&self, ws: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64]) {
        Pendulum.derivative(ws, x, u, xdot);
        if x[0].abs() > 1.0 {
            xdot[1] = f64::NAN;
        }
    }
}

impl ContinuousDynamics for Exploding {
    fn jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: ilqg::faer::MatMut<'_, f64>,
        fu: ilqg::faer::MatMut<'_, f64>,
    ) {
        Pendulum.jacobians(ws, x, u, xdot, fx, fu);
        if x[0].abs() > 1.0 {
            xdot[1] = f64::NAN;
        }
    }
}

#[test]
fn non_finite_dynamics_end_with_a_status_not_a_panic() {
    // From an initial guess that already leaves the valid region: NonFinite at once.
    let problem = Problem::new(
        Euler {
            system: Exploding,
            dt: DT,
        },
        SwingUp::up(DT),
        vec![0.0, 0.0],
        K,
    )
    .unwrap();
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let sol = solver.solve(&problem, &vec![3.0; K], &mut ()).unwrap();
    assert_eq!(sol.status, Status::NonFinite);
    // From a valid guess the line search rejects the NaN trials and stops cleanly,
    // keeping a finite iterate.
    let sol = solver.solve(&problem, &vec![0.0; K], &mut ()).unwrap();
    assert!(sol.cost.is_finite());
    assert!(
        matches!(
            sol.status,
            Status::LineSearchFailed | Status::Converged | Status::RegularizationLimit
        ),
        "{:?}",
        sol.status
    );
    assert!(sol.x_nominal().iter().all(|v| v.is_finite()));
}

#[test]
fn bad_inputs_are_errors() {
    let problem = swing_up(2.0);
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    assert!(solver.solve(&problem, &[0.0; 3], &mut ()).is_err());
    let mut nan = vec![0.0; K];
    nan[7] = f64::NAN;
    let e = solver.solve(&problem, &nan, &mut ()).unwrap_err();
    assert!(e.to_string().contains("u_init[7]"), "{e}");
    assert!(Problem::new(
        Euler {
            system: Pendulum,
            dt: DT
        },
        SwingUp::up(DT),
        vec![0.0],
        K
    )
    .is_err());
    assert!(Problem::new(
        Euler {
            system: Pendulum,
            dt: DT
        },
        SwingUp::up(DT),
        vec![0.0, 0.0],
        0
    )
    .is_err());
    let e = Problem::new(
        Euler {
            system: Pendulum,
            dt: DT,
        },
        SwingUp::up(DT),
        vec![0.0, 0.0],
        K,
    )
    .unwrap()
    .with_control_bounds(vec![1.0], vec![-1.0])
    .unwrap_err();
    assert!(e.to_string().contains("lower 1"), "{e}");
    let bad = Settings {
        step_factor: 1.5,
        ..Settings::default()
    };
    let e = Solver::new(&problem, bad).err().unwrap();
    assert!(e.to_string().contains("step_factor"), "{e}");
    // A warm start on a problem of other dimensions than the solver's is an
    // error before its rollout, not a panic inside it.
    let small = ilqg::testing::random_lq(2, 1, 10, 1);
    let other = ilqg::testing::random_lq(3, 2, 10, 1);
    let mut lq = Solver::new(&small, Settings::default()).unwrap();
    let mut law = |_: usize, _: &[f64], u: &mut [f64]| u.fill(0.0);
    let e = lq
        .solve_from_feedback(&other, &mut law, &mut ())
        .unwrap_err();
    assert!(e.to_string().contains("differs from the solver's"), "{e}");
}

#[test]
fn observer_can_stop_the_solve() {
    let problem = swing_up(2.0);
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let mut stop_at_3 = |s: &ilqg::IterStats| {
        if s.iteration >= 3 {
            ilqg::Control::Stop
        } else {
            ilqg::Control::Continue
        }
    };
    let sol = solver
        .solve(&problem, &vec![0.0; K], &mut stop_at_3)
        .unwrap();
    assert_eq!(sol.status, Status::StoppedByObserver);
    assert_eq!(sol.iterations, 3);
}

#[test]
fn a_pair_of_observers_both_hear_every_iteration_and_either_stops() {
    let problem = swing_up(2.0);
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let stop_at_3 = |s: &ilqg::IterStats| {
        if s.iteration >= 3 {
            ilqg::Control::Stop
        } else {
            ilqg::Control::Continue
        }
    };
    let mut pair = (ilqg::Recorder::default(), stop_at_3);
    let sol = solver.solve(&problem, &vec![0.0; K], &mut pair).unwrap();
    assert_eq!(sol.status, Status::StoppedByObserver);
    assert_eq!(pair.0.iterations.len(), 3);
    let mut pair = (stop_at_3, ilqg::Recorder::default());
    solver.solve(&problem, &vec![0.0; K], &mut pair).unwrap();
    assert_eq!(
        pair.1.iterations.len(),
        3,
        "the second hears the stopping iteration too"
    );
}

#[test]
fn iteration_limit_is_reported() {
    let problem = swing_up(2.0);
    let mut solver = Solver::new(
        &problem,
        Settings {
            max_iterations: 2,
            ..Settings::default()
        },
    )
    .unwrap();
    let sol = solver.solve(&problem, &vec![0.0; K], &mut ()).unwrap();
    assert_eq!(sol.status, Status::IterationLimit);
    assert_eq!(sol.iterations, 2);
}

#[test]
fn settings_and_policy_round_trip_through_serde() {
    let s = Settings {
        max_iterations: 77,
        time_limit_s: Some(2.5),
        ..Settings::default()
    };
    let text = serde_json::to_string(&s).unwrap();
    assert_eq!(serde_json::from_str::<Settings>(&text).unwrap(), s);
    assert!(serde_json::from_str::<Settings>(r#"{"max_iteration": 3}"#).is_err());

    let problem = swing_up(2.0);
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let sol = solver.solve(&problem, &vec![0.0; K], &mut ()).unwrap();
    let policy = AffinePolicy::from_solution(sol, None);
    policy.validate().unwrap();
    let json = serde_json::to_string(&policy).unwrap();
    assert!(
        json.contains("null"),
        "unbounded limits are written as null"
    );
    let back: AffinePolicy = serde_json::from_str(&json).unwrap();
    assert_eq!(back, policy);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(back.feedback_gains()), bits(policy.feedback_gains()));
    let gains = policy.feedback_gains();
    let broken = AffinePolicy::from_flat(
        policy.nx(),
        policy.nu(),
        policy.x_nominal().to_vec(),
        policy.u_nominal().to_vec(),
        gains[..gains.len() - policy.nu() * policy.nx()].to_vec(),
        policy.u_min().to_vec(),
        policy.u_max().to_vec(),
    );
    assert!(broken.is_err());
}

#[test]
fn coarse_policy_resampled_warm_starts_a_fine_solve() {
    // Paper Sec. IV-C: solve coarse, resample, refine. The pendulum is unstable at
    // the top, so the coarse solution is replayed closed loop (with its gains).
    let bounded = |dt: f64, k: usize| {
        Problem::new(
            Euler {
                system: Pendulum,
                dt,
            },
            SwingUp::up(dt),
            vec![0.0, 0.0],
            k,
        )
        .unwrap()
        .with_control_bounds(vec![-2.0], vec![2.0])
        .unwrap()
    };
    let coarse = bounded(0.05, 60);
    let mut s1 = Solver::new(&coarse, Settings::default()).unwrap();
    let sol = s1.solve(&coarse, &vec![0.0; 60], &mut ()).unwrap();
    assert!(sol.status.is_converged());
    let fine_guess = AffinePolicy::from_solution(sol, coarse.bounds()).resample(0.05, 0.01, 300);
    fine_guess.validate().unwrap();
    let fine = bounded(0.01, 300);
    let mut s2 = Solver::new(&fine, Settings::default()).unwrap();
    // Iterations until the cost is within 1e-4 of the optimum (the long, flat tail
    // of the swing-up is the same for both starts).
    let near =
        |hist: &[f64], best: f64| hist.iter().position(|&j| j <= best * (1.0 + 1e-4)).unwrap();
    let cold = s2.solve(&fine, &vec![0.0; 300], &mut ()).unwrap();
    assert!(cold.status.is_converged());
    let cold_cost = cold.cost;
    let cold_hist = cold.cost_history.clone();
    let warm = s2.solve_from_policy(&fine, &fine_guess, &mut ()).unwrap();
    assert!(warm.status.is_converged());
    assert!(
        warm.cost <= cold_cost * (1.0 + 1e-6),
        "warm cost {} vs cold {}",
        warm.cost,
        cold_cost
    );
    let best = warm.cost.min(cold_cost);
    let (nc, nw) = (near(&cold_hist, best), near(&warm.cost_history, best));
    assert!(nw < nc, "iterations to within 1e-4: warm {nw} vs cold {nc}");
    assert!(
        warm.cost_history[0] < cold_hist[0],
        "initial cost warm {} vs cold {}",
        warm.cost_history[0],
        cold_hist[0]
    );
}

#[test]
fn coarse_controls_resampled_warm_start_a_stable_reach() {
    // A reach to θ = 1 rad (damped, below the horizontal): replaying the coarse
    // controls open loop (zero-order hold) is a good start, as on the WAM.
    let reach = |dt: f64, k: usize| {
        Problem::new(
            Euler {
                system: Pendulum,
                dt,
            },
            SwingUp { dt, target: 1.0 },
            vec![0.0, 0.0],
            k,
        )
        .unwrap()
    };
    let coarse = reach(0.05, 30);
    let mut s1 = Solver::new(&coarse, Settings::default()).unwrap();
    let sol = s1.solve(&coarse, &vec![0.0; 30], &mut ()).unwrap();
    assert!(sol.status.is_converged());
    let mut guess = vec![0.0; 150];
    ilqg::resample_controls(
        sol.u_nominal(),
        1,
        0.05,
        0.01,
        150,
        ilqg::Interpolation::ZeroOrderHold,
        &mut guess,
    );
    let fine = reach(0.01, 150);
    // Both solves to a model decrease of 1e-10: their costs then agree to 1e-6.
    let tight = Settings {
        tol_stationarity: 1e-10,
        ..Settings::default()
    };
    let mut s2 = Solver::new(&fine, tight).unwrap();
    let cold = s2.solve(&fine, &vec![0.0; 150], &mut ()).unwrap();
    assert!(cold.status.is_converged());
    let (cold_iters, cold_cost) = (cold.iterations, cold.cost);
    let warm = s2.solve(&fine, &guess, &mut ()).unwrap();
    assert!(warm.status.is_converged());
    assert!((warm.cost - cold_cost).abs() <= 1e-6 * cold_cost);
    assert!(
        warm.iterations < cold_iters,
        "warm {} vs cold {} iterations",
        warm.iterations,
        cold_iters
    );
}

#[test]
fn unconstrained_first_matches_the_unbounded_optimum_when_bounds_are_inactive() {
    // A stable reach whose optimal torques stay far inside ±50: both strategies agree
    // with the unbounded solve; with active bounds (±2, swing-up) the result respects them.
    let reach = |limit: Option<f64>, strategy: ilqg::BoundsStrategy| {
        let dt = 0.01;
        let mut p = Problem::new(
            Euler {
                system: Pendulum,
                dt,
            },
            SwingUp { dt, target: 1.0 },
            vec![0.0, 0.0],
            150,
        )
        .unwrap();
        if let Some(l) = limit {
            p = p.with_control_bounds(vec![-l], vec![l]).unwrap();
        }
        let mut s = Solver::new(
            &p,
            Settings {
                bounds_strategy: strategy,
                ..Settings::default()
            },
        )
        .unwrap();
        s.solve(&p, &vec![0.0; 150], &mut ()).unwrap().clone()
    };
    let free = reach(None, ilqg::BoundsStrategy::BoxQp);
    let first = reach(Some(50.0), ilqg::BoundsStrategy::UnconstrainedFirst);
    assert!(first.status.is_converged());
    assert!((first.cost - free.cost).abs() < 1e-9 * free.cost);
    assert_eq!(first.iterations, free.iterations);

    let problem = swing_up(2.0);
    let mut solver = Solver::new(
        &problem,
        Settings {
            bounds_strategy: ilqg::BoundsStrategy::UnconstrainedFirst,
            ..Settings::default()
        },
    )
    .unwrap();
    let sol = solver.solve(&problem, &vec![0.0; K], &mut ()).unwrap();
    assert!(sol.u_nominal().iter().all(|u| u.abs() <= 2.0));
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    let x = sol.x(K);
    assert!((x[0] - std::f64::consts::PI).abs() < 0.05, "{}", x[0]);
}

#[test]
fn best_of_both_keeps_the_lower_of_the_two_strategies() {
    let solve = |strategy| {
        let problem = swing_up(2.0);
        let mut s = Solver::new(
            &problem,
            Settings {
                bounds_strategy: strategy,
                ..Settings::default()
            },
        )
        .unwrap();
        s.solve(&problem, &vec![0.0; K], &mut ()).unwrap().clone()
    };
    let a = solve(ilqg::BoundsStrategy::UnconstrainedFirst);
    let b = solve(ilqg::BoundsStrategy::BoxQp);
    let best = solve(ilqg::BoundsStrategy::BestOfBoth);
    assert_eq!(best.cost, a.cost.min(b.cost));
    assert_eq!(best.iterations, a.iterations + b.iterations);
    assert!(best.u_nominal().iter().all(|u| u.abs() <= 2.0));
}

#[test]
fn parallel_linearisation_is_bit_identical_to_the_sequential_run() {
    let problem = swing_up(2.0);
    let solve = |threads| {
        let mut s = Solver::new(
            &problem,
            Settings {
                threads,
                ..Settings::default()
            },
        )
        .unwrap();
        s.solve(&problem, &vec![0.0; K], &mut ()).unwrap().clone()
    };
    let one = solve(1);
    for threads in [2, 3, 7] {
        let many = solve(threads);
        assert_eq!(many.iterations, one.iterations);
        assert_eq!(many.x_nominal(), one.x_nominal(), "{threads} threads");
        assert_eq!(many.u_nominal(), one.u_nominal());
        for k in 0..K {
            assert_eq!(many.feedback_gain(k), one.feedback_gain(k));
        }
        assert_eq!(many.cost_history, one.cost_history);
    }
}

#[test]
fn the_regularisation_follows_the_accepted_step_length() {
    // Trust-region schedule (default): a short accepted step raises μ for the next
    // backward pass, a long one lowers it (or keeps it at 0), a middle one keeps it.
    let problem = swing_up(2.0);
    let s = Settings::default();
    let mut solver = Solver::new(&problem, s.clone()).unwrap();
    let mut log = vec![];
    let mut record = |st: &ilqg::IterStats| {
        log.push(*st);
        ilqg::Control::Continue
    };
    solver.solve(&problem, &vec![0.0; K], &mut record).unwrap();
    let mut checked = 0;
    for w in log.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if !a.accepted {
            continue;
        }
        checked += 1;
        if a.step < s.mu_increase_below_step {
            assert!(
                b.mu > a.mu,
                "short step {} kept μ {} → {}",
                a.step,
                a.mu,
                b.mu
            );
        } else if a.step >= s.mu_decrease_from_step {
            assert!(
                b.mu < a.mu || b.mu == 0.0,
                "long step raised μ {} → {}",
                a.mu,
                b.mu
            );
        } else {
            assert_eq!(b.mu, a.mu, "middle step changed μ");
        }
    }
    assert!(checked > 3, "too few accepted steps to check: {checked}");
    // The plain schedule: every accepted step lowers μ.
    let plain = Settings {
        mu_increase_below_step: 0.0,
        mu_decrease_from_step: s.min_step,
        ..s
    };
    let mut solver = Solver::new(&problem, plain).unwrap();
    let mut log = vec![];
    let mut record = |st: &ilqg::IterStats| {
        log.push(*st);
        ilqg::Control::Continue
    };
    solver.solve(&problem, &vec![0.0; K], &mut record).unwrap();
    for w in log.windows(2) {
        if w[0].accepted {
            assert!(w[1].mu < w[0].mu || w[1].mu == 0.0);
        }
    }
    let bad = Settings {
        mu_increase_below_step: 0.6,
        mu_decrease_from_step: 0.5,
        ..Settings::default()
    };
    let e = bad.validate().unwrap_err();
    assert!(e.to_string().contains("mu_decrease_from_step = 0.5"), "{e}");
}

#[test]
fn a_shifted_policy_keeps_its_horizon_and_repeats_the_last_knot() {
    let problem = swing_up(2.0);
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let sol = solver.solve(&problem, &vec![0.0; K], &mut ()).unwrap();
    let p = AffinePolicy::from_solution(sol, problem.bounds());
    let s = p.shifted(3);
    s.validate().unwrap();
    assert_eq!(s.horizon(), p.horizon());
    assert_eq!(s.x(0), p.x(3));
    assert_eq!(s.u(K - 4), p.u(K - 1));
    assert_eq!(s.u(K - 1), p.u(K - 1));
    assert_eq!(s.x(K), p.x(K));
    assert_eq!(s.gain_flat(0), p.gain_flat(3));
    // Shifting by more than the horizon keeps only the last knot.
    let all = p.shifted(10 * K);
    assert!((0..K).all(|k| all.u(k) == p.u(K - 1)));
}

#[test]
fn full_ddp_without_a_second_order_structure_is_refused() {
    // Euler<Pendulum> does not declare x = (q, v) structure: the setting would do
    // nothing, so the solver says so instead.
    let problem = swing_up(2.0);
    let s = Settings {
        second_order_dynamics: true,
        ..Settings::default()
    };
    let e = Solver::new(&problem, s.clone()).err().unwrap();
    assert!(e.to_string().contains("second_order_dynamics"), "{e}");
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    assert!(solver.set_settings(s).is_err());
}

#[test]
fn the_solution_reports_the_regularisation_the_next_iteration_would_use() {
    // Stopped after each of the first iterations, the reported μ follows the
    // schedule from the last iteration's μ and step, so a warm start can carry it.
    let problem = swing_up(2.0);
    for stop in 1..6 {
        let s = Settings {
            max_iterations: stop,
            ..Settings::default()
        };
        let mut solver = Solver::new(&problem, s.clone()).unwrap();
        let mut last = None;
        let mut record = |st: &ilqg::IterStats| {
            last = Some(*st);
            ilqg::Control::Continue
        };
        let sol = solver.solve(&problem, &vec![0.0; K], &mut record).unwrap();
        let last = last.unwrap();
        assert!(sol.mu.is_finite() && sol.mu >= 0.0);
        if !last.accepted || last.step < s.mu_increase_below_step {
            assert!(sol.mu > last.mu, "stop {stop}: {} -> {}", last.mu, sol.mu);
        } else if last.step >= s.mu_decrease_from_step {
            assert!(sol.mu < last.mu || sol.mu == 0.0);
        } else {
            assert_eq!(sol.mu, last.mu);
        }
    }
}

/// The swing-up with a running tracking term dt·w(θ − π)², declaring itself
/// non-negative or not, and counting its running-cost evaluations.
struct Tracking {
    inner: SwingUp,
    weight: f64,
    nonnegative: bool,
    running_calls: std::sync::atomic::AtomicUsize,
}

impl ilqg::Cost for Tracking {
    type Workspace = ();
    fn workspace(&self) {}
    fn running(&self, ws: &mut (), k: usize, x: &[f64], u: &[f64]) -> f64 {
        self.running_calls
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let e = x[0] - self.inner.target;
        self.inner.running(ws, k, x, u) + self.inner.dt * self.weight * e * e
    }
    fn running_derivatives(
        &self,
        ws: &mut (),
        k: usize,
        x: &[f64],
        u: &[f64],
        mut d: ilqg::StageDerivatives<'_>,
    ) -> f64 {
        let inner = ilqg::StageDerivatives {
            lx: &mut *d.lx,
            lu: &mut *d.lu,
            lxx: d.lxx.rb_mut(),
            luu: d.luu.rb_mut(),
            lux: d.lux.rb_mut(),
        };
        let l = self.inner.running_derivatives(ws, k, x, u, inner);
        let e = x[0] - self.inner.target;
        d.lx[0] += 2.0 * self.inner.dt * self.weight * e;
        d.lxx[(0, 0)] += 2.0 * self.inner.dt * self.weight;
        l + self.inner.dt * self.weight * e * e
    }
    fn terminal(&self, ws: &mut (), x: &[f64]) -> f64 {
        self.inner.terminal(ws, x)
    }
    fn terminal_derivatives(
        &self,
        ws: &mut (),
        x: &[f64],
        lx: &mut [f64],
        lxx: ilqg::faer::MatMut<'_, f64>,
    ) -> f64 {
        self.inner.terminal_derivatives(ws, x, lx, lxx)
    }
    fn is_nonnegative(&self) -> bool {
        self.nonnegative
    }
}

#[test]
fn abandoning_rejected_trials_early_changes_nothing_but_the_work() {
    let solve = |nonnegative| {
        let cost = Tracking {
            inner: SwingUp::up(DT),
            weight: 5.0,
            nonnegative,
            running_calls: 0.into(),
        };
        let problem = Problem::new(
            Euler {
                system: Pendulum,
                dt: DT,
            },
            cost,
            vec![0.0, 0.0],
            K,
        )
        .unwrap()
        .with_control_bounds(vec![-2.0], vec![2.0])
        .unwrap();
        let mut s = Solver::new(&problem, Settings::default()).unwrap();
        let sol = s.solve(&problem, &vec![0.0; K], &mut ()).unwrap().clone();
        let calls = problem
            .cost
            .running_calls
            .load(std::sync::atomic::Ordering::Relaxed);
        (sol, calls)
    };
    let (full, full_calls) = solve(false);
    let (early, early_calls) = solve(true);
    assert_eq!(early.status, Status::Converged);
    assert_eq!(early.iterations, full.iterations);
    assert_eq!(early.cost_history, full.cost_history);
    assert_eq!(early.x_nominal(), full.x_nominal());
    assert_eq!(early.u_nominal(), full.u_nominal());
    for k in 0..K {
        assert_eq!(early.feedback_gain(k), full.feedback_gain(k));
    }
    assert!(
        early_calls < full_calls,
        "rejected trials should stop early: {early_calls} vs {full_calls} running-cost calls"
    );
}
