//! Backward pass per knot at (nx, nu) = (8, 4) and (14, 7), and a full solve of
//! the pendulum swing-up. `cargo bench -p ilqg` (figures in docs/performance.md).

#[path = "../tests/common/mod.rs"]
mod common;
use common::*;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use ilqg::{Euler, Problem, Settings, Solver};

fn random(n: usize, seed: &mut u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
        .collect()
}

fn lq(nx: usize, nu: usize, horizon: usize) -> Problem<Affine, Quadratic> {
    let mut seed = 7;
    let nz = nx + nu;
    let g = random(nz * nz, &mut seed);
    let mut h = mat_mul(&transpose(&g, nz, nz), nz, nz, &g, nz);
    for i in 0..nz {
        h[i + i * nz] += 0.1;
    }
    let block = |r0: usize, c0: usize, r: usize, c: usize| {
        let mut m = vec![0.0; r * c];
        for j in 0..c {
            for i in 0..r {
                m[i + j * r] = h[r0 + i + (c0 + j) * nz];
            }
        }
        m
    };
    let a: Vec<f64> = random(nx * nx, &mut seed).iter().map(|v| 0.3 * v).collect();
    let dynamics = Affine {
        nx,
        nu,
        a,
        b: random(nx * nu, &mut seed),
        c: random(nx, &mut seed),
    };
    let cost = Quadratic {
        nx,
        nu,
        q: block(0, 0, nx, nx),
        r: block(nx, nx, nu, nu),
        n: block(nx, 0, nu, nx),
        qv: random(nx, &mut seed),
        rv: random(nu, &mut seed),
        qf: block(0, 0, nx, nx),
        qfv: random(nx, &mut seed),
    };
    Problem::new(dynamics, cost, random(nx, &mut seed), horizon).unwrap()
}

fn bench(c: &mut Criterion) {
    let horizon = 100;
    let mut g = c.benchmark_group("backward_pass_per_knot");
    g.throughput(Throughput::Elements(horizon as u64));
    for (nx, nu) in [(8, 4), (14, 7)] {
        let problem = lq(nx, nu, horizon);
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
