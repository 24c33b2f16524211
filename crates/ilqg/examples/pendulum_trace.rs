//! Prints the iteration table of a torque-limited pendulum swing-up.
use ilqg::testing::*;
use ilqg::{Euler, Problem, Settings, Solver, TablePrinter};

fn main() {
    let dt = 0.01;
    let k = 300;
    let problem = Problem::new(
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
    .unwrap();
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let sol = solver
        .solve(&problem, &vec![0.0; k], &mut TablePrinter::stderr())
        .unwrap();
    println!(
        "{:?} after {} iterations, cost {}",
        sol.status, sol.iterations, sol.cost
    );
}
