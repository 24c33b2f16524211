//! Backward pass per knot at (nx, nu) = (8, 4) and (14, 7), and a full solve of
//! the pendulum swing-up. `cargo bench -p ilqg` (figures in docs/performance.md).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use ilqg::testing::*;
use ilqg::{Euler, Problem, Settings, Solver};

fn bench(c: &mut Criterion) {
    let horizon = 100;
    let mut g = c.benchmark_group("backward_pass_per_knot");
    g.throughput(Throughput::Elements(horizon as u64));
    for (nx, nu) in [(8, 4), (14, 7)] {
        let problem = random_lq(nx, nu, horizon, 7);
        let mut solver = Solver::new(
            &problem,
            Settings {
                max_iterations: 1,
                ..Settings::default()
            },
        )
        .unwrap();
        solver
            .solve(&problem, &vec![0.0; horizon * nu], &mut ())
            .unwrap();
        assert!(solver.linearize_nominal(&problem));
        g.bench_function(BenchmarkId::from_parameter(format!("{nx}x{nu}")), |b| {
            b.iter(|| assert!(solver.backward_pass(&problem, 0.0)))
        });
    }
    g.finish();

    let mut g = c.benchmark_group("full_solve");
    let dt = 0.02;
    let problem = Problem::new(
        Euler {
            system: Pendulum,
            dt,
        },
        SwingUp::up(dt),
        vec![0.0, 0.0],
        150,
    )
    .unwrap()
    .with_control_bounds(vec![-2.0], vec![2.0])
    .unwrap();
    let mut solver = Solver::new(&problem, Settings::default()).unwrap();
    let guess = vec![0.0; 150];
    g.bench_function("pendulum_swing_up_K150", |b| {
        b.iter(|| solver.solve(&problem, &guess, &mut ()).unwrap().iterations)
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
