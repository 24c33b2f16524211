//! A second solve on a warm solver allocates nothing (counting allocator).
#![allow(unsafe_code)] // a counting global allocator needs it; test-only

mod common;
use common::*;
use ilqg::{Dynamics, Euler, Problem, SemiImplicitEuler, Settings, Solver, Substeps};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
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
    let before = ALLOCS.load(Ordering::SeqCst);
    let sol = solver.solve(&problem, &guess, &mut ()).unwrap();
    let after = ALLOCS.load(Ordering::SeqCst);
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
        let before = ALLOCS.load(Ordering::SeqCst);
        let sol = solver.solve(&problem, &guess, &mut ()).unwrap();
        let after = ALLOCS.load(Ordering::SeqCst);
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
