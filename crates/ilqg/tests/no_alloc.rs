//! A second solve on a warm solver allocates nothing (counting allocator).
#![allow(unsafe_code)] // a counting global allocator needs it; test-only

mod common;
use common::*;
use ilqg::{Dynamics, Euler, Problem, SemiImplicitEuler, Settings, Solver, Substeps};
use std::alloc::{GlobalAlloc, Layout, System};

struct Counting;

thread_local! {
    /// This thread's allocations: the tests run in parallel, and another
    /// test's allocations must not count.
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Allocations made by the calling thread so far.
fn my_allocs() -> usize {
    MINE.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = MINE.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn warm_solve_allocations<D: Dynamics>(dynamics: D, bounded: bool, settings: Settings) -> usize {
    let dt = 0.02;
    let mut problem = Problem::new(dynamics, SwingUp::up(dt), vec![0.0, 0.0], 150).unwrap();
    if bounded {
        problem = problem.with_control_bounds(vec![-2.0], vec![2.0]).unwrap();
    }
    let mut solver = Solver::new(&problem, settings).unwrap();
    let guess = vec![0.5; 150];
    let first = solver.solve(&problem, &guess, &mut ()).unwrap().iterations;
    let before = my_allocs();
    let sol = solver.solve(&problem, &guess, &mut ()).unwrap();
    let after = my_allocs();
    assert_eq!(sol.iterations, first);
    after - before
}

#[test]
fn second_solve_on_a_warm_workspace_does_not_allocate() {
    let dt = 0.02;
    for bounded in [false, true] {
        let dense = warm_solve_allocations(
            Euler {
                system: Pendulum,
                dt,
            },
            bounded,
            Settings::default(),
        );
        assert_eq!(dense, 0, "allocations in a warm solve (bounded: {bounded})");
        // The structured backward pass and full DDP (semi-implicit Euler declares
        // x = (q, v)).
        let structured = warm_solve_allocations(
            SemiImplicitEuler {
                system: Pendulum,
                dt,
            },
            bounded,
            Settings {
                structured_products: true,
                second_order_dynamics: true,
                ..Settings::default()
            },
        );
        assert_eq!(
            structured, 0,
            "allocations in a warm structured solve (bounded: {bounded})"
        );
        let substepped = warm_solve_allocations(
            Substeps {
                inner: Euler {
                    system: Pendulum,
                    dt: dt / 3.0,
                },
                substeps: 3,
            },
            bounded,
            Settings::default(),
        );
        assert_eq!(
            substepped, 0,
            "allocations in a warm sub-stepped solve (bounded: {bounded})"
        );
    }
}

/// A shrinking-horizon re-plan: the same solver, told a shorter horizon,
/// allocates nothing and solves exactly as a solver made for that horizon.
#[test]
fn a_shorter_horizon_reuses_the_buffers() {
    let (dynamics, cost) = ilqg::testing::double_integrator(0.1);
    let mut problem = Problem::new(dynamics, cost, vec![0.0, 0.0], 40)
        .unwrap()
        .with_control_bounds(vec![-0.5], vec![0.5])
        .unwrap();
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    solver.solve(&problem, &[0.0; 40], &mut ()).unwrap();
    for horizon in [25, 10, 40] {
        problem.set_horizon(horizon).unwrap();
        let guess = vec![0.1; horizon];
        let mut fresh = Solver::new(&problem, Settings::default()).unwrap();
        let expected = fresh.solve(&problem, &guess, &mut ()).unwrap().clone();
        let before = my_allocs();
        let sol = solver.solve(&problem, &guess, &mut ()).unwrap();
        let after = my_allocs();
        assert_eq!(after - before, 0, "horizon {horizon}");
        assert_eq!(sol.horizon(), horizon);
        assert_eq!(sol.u_nominal(), expected.u_nominal());
        assert_eq!(sol.x_nominal(), expected.x_nominal());
        for k in 0..horizon {
            assert_eq!(sol.feedback_gain(k), expected.feedback_gain(k));
        }
    }
    // Beyond the original horizon: an error, not a reallocation.
    problem.set_horizon(41).unwrap();
    assert!(solver.solve(&problem, &[0.0; 41], &mut ()).is_err());
}

/// A warm start from a feedback law (a re-planner's previous plan, kept in
/// its own buffers) allocates nothing, and solves exactly as the controls of
/// its closed-loop rollout would: the rollout is the first nominal, not
/// repeated.
#[test]
fn a_feedback_warm_start_allocates_nothing_and_equals_its_rollout() {
    let (dynamics, cost) = ilqg::testing::double_integrator(0.1);
    let problem = Problem::new(dynamics, cost, vec![0.3, -0.2], 40)
        .unwrap()
        .with_control_bounds(vec![-0.5], vec![0.5])
        .unwrap();
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    solver.solve(&problem, &[0.0; 40], &mut ()).unwrap();
    // A law u = 0.1 − 0.8 q − 0.5 v (clamped by the solver).
    let law = |_k: usize, x: &[f64], u: &mut [f64]| u[0] = 0.1 - 0.8 * x[0] - 0.5 * x[1];
    let mut l = law;
    solver
        .solve_from_feedback(&problem, &mut l, &mut ())
        .unwrap();
    let before = my_allocs();
    solver
        .solve_from_feedback(&problem, &mut l, &mut ())
        .unwrap();
    let after = my_allocs();
    assert_eq!(after - before, 0, "allocations in a feedback warm start");
    let sol = solver.solution().clone();
    // The same solve from the rollout's controls.
    let (mut x, mut u) = (vec![0.3, -0.2], vec![0.0; 40]);
    for k in 0..40 {
        let mut uk = [0.0];
        law(k, &x, &mut uk);
        uk[0] = uk[0].clamp(-0.5, 0.5);
        u[k] = uk[0];
        let mut next = [0.0; 2];
        ilqg::Step::step(
            &problem.dynamics,
            &mut ilqg::Step::workspace(&problem.dynamics),
            k,
            &x,
            &uk,
            &mut next,
        );
        x.copy_from_slice(&next);
    }
    let mut fresh = Solver::new(&problem, Settings::default()).unwrap();
    let expected = fresh.solve(&problem, &u, &mut ()).unwrap();
    assert_eq!(sol.cost_history, expected.cost_history);
    assert_eq!(sol.u_nominal(), expected.u_nominal());
    assert_eq!(sol.x_nominal(), expected.x_nominal());
    assert_eq!(sol.iterations, expected.iterations);
}
