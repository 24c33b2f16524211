//! On linear-quadratic problems iLQG is exact in one iteration: compare with an
//! independent affine discrete Riccati recursion written here.

mod common;
use common::*;
use ilqg::{Problem, Settings, Solver, Status};
use proptest::prelude::*;

#[derive(Clone, Debug)]
struct Lq {
    dynamics: Affine,
    cost: Quadratic,
    x0: Vec<f64>,
    horizon: usize,
}

fn lq_strategy() -> impl Strategy<Value = Lq> {
    (1usize..5, 1usize..4, 1usize..25).prop_flat_map(|(nx, nu, horizon)| {
        let nz = nx + nu;
        (
            prop::collection::vec(-1.0..1.0f64, nx * nx),
            prop::collection::vec(-1.0..1.0f64, nx * nu),
            prop::collection::vec(-1.0..1.0f64, nx),
            prop::collection::vec(-1.0..1.0f64, nz * nz),
            prop::collection::vec(-1.0..1.0f64, nx * nx),
            prop::collection::vec(-1.0..1.0f64, nz + nx),
            prop::collection::vec(-2.0..2.0f64, nx),
        )
            .prop_map(move |(a, b, c, h, f, lin, x0)| {
                // H = GᵀG + 0.1 I is positive definite: Q, R, N are its blocks.
                let g = h;
                let mut hh = mat_mul(&transpose(&g, nz, nz), nz, nz, &g, nz);
                for i in 0..nz {
                    hh[i + i * nz] += 0.1;
                }
                let block = |r0: usize, c0: usize, r: usize, cc: usize| {
                    let mut m = vec![0.0; r * cc];
                    for j in 0..cc {
                        for i in 0..r {
                            m[i + j * r] = hh[r0 + i + (c0 + j) * nz];
                        }
                    }
                    m
                };
                let qf = mat_mul(&transpose(&f, nx, nx), nx, nx, &f, nx);
                // Scale A to keep the rollout tame over 25 steps.
                let a: Vec<f64> = a.iter().map(|v| 0.6 * v).collect();
                Lq {
                    dynamics: Affine { nx, nu, a, b, c },
                    cost: Quadratic {
                        nx,
                        nu,
                        q: block(0, 0, nx, nx),
                        r: block(nx, nx, nu, nu),
                        n: block(nx, 0, nu, nx),
                        qv: lin[..nx].to_vec(),
                        rv: lin[nx..nz].to_vec(),
                        qf,
                        qfv: lin[nz..].to_vec(),
                    },
                    x0,
                    horizon,
                }
            })
    })
}

/// Affine LQR by backward Riccati recursion; returns (x, u, gains) of the optimum.
fn riccati(p: &Lq) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
    let (nx, nu, kk) = (p.dynamics.nx, p.dynamics.nu, p.horizon);
    let (a, b, c) = (&p.dynamics.a, &p.dynamics.b, &p.dynamics.c);
    let cst = &p.cost;
    let at = transpose(a, nx, nx);
    let bt = transpose(b, nx, nu);
    let mut pm = cst.qf.clone();
    let mut pv = cst.qfv.clone();
    let mut gains = vec![vec![]; kk];
    let mut ffs = vec![vec![]; kk];
    for k in (0..kk).rev() {
        let pa = mat_mul(&pm, nx, nx, a, nx);
        let pb = mat_mul(&pm, nx, nx, b, nu);
        let pc = mat_mul(&pm, nx, nx, c, 1);
        let s: Vec<f64> = (0..nx).map(|i| pv[i] + pc[i]).collect();
        let qxx: Vec<f64> = mat_mul(&at, nx, nx, &pa, nx)
            .iter()
            .zip(&cst.q)
            .map(|(x, y)| x + y)
            .collect();
        let quu: Vec<f64> = mat_mul(&bt, nu, nx, &pb, nu)
            .iter()
            .zip(&cst.r)
            .map(|(x, y)| x + y)
            .collect();
        let qux: Vec<f64> = mat_mul(&bt, nu, nx, &pa, nx)
            .iter()
            .zip(&cst.n)
            .map(|(x, y)| x + y)
            .collect();
        let qx: Vec<f64> = mat_mul(&at, nx, nx, &s, 1)
            .iter()
            .zip(&cst.qv)
            .map(|(x, y)| x + y)
            .collect();
        let qu: Vec<f64> = mat_mul(&bt, nu, nx, &s, 1)
            .iter()
            .zip(&cst.rv)
            .map(|(x, y)| x + y)
            .collect();
        let kg: Vec<f64> = solve(&quu, nu, &qux, nx).iter().map(|v| -v).collect();
        let kf: Vec<f64> = solve(&quu, nu, &qu, 1).iter().map(|v| -v).collect();
        let quxt = transpose(&qux, nu, nx);
        pm = qxx
            .iter()
            .zip(mat_mul(&quxt, nx, nu, &kg, nx))
            .map(|(x, y)| x + y)
            .collect();
        pv = qx
            .iter()
            .zip(mat_mul(&quxt, nx, nu, &kf, 1))
            .map(|(x, y)| x + y)
            .collect();
        gains[k] = kg;
        ffs[k] = kf;
    }
    let mut x = p.x0.clone();
    let mut xs = x.clone();
    let mut us = vec![];
    for k in 0..kk {
        let kx = mat_mul(&gains[k], nu, nx, &x, 1);
        let u: Vec<f64> = (0..nu).map(|i| kx[i] + ffs[k][i]).collect();
        let ax = mat_mul(a, nx, nx, &x, 1);
        let bu = mat_mul(b, nx, nu, &u, 1);
        x = (0..nx).map(|i| ax[i] + bu[i] + c[i]).collect();
        xs.extend_from_slice(&x);
        us.extend_from_slice(&u);
    }
    (xs, us, gains)
}

fn check(p: &Lq, settings: Settings) -> Result<(usize, Status), TestCaseError> {
    let (xs, us, gains) = riccati(p);
    let problem =
        Problem::new(p.dynamics.clone(), p.cost.clone(), p.x0.clone(), p.horizon).unwrap();
    let mut solver = Solver::new(&problem, settings).unwrap();
    let u0 = vec![0.0; p.horizon * p.dynamics.nu];
    let sol = solver.solve(&problem, &u0, &mut ()).unwrap();
    let scale = 1.0 + xs.iter().chain(&us).fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (a, b)) in sol.x_nominal().iter().zip(&xs).enumerate() {
        prop_assert!(
            (a - b).abs() < 1e-8 * scale,
            "x[{}]: {} vs Riccati {}",
            i,
            a,
            b
        );
    }
    for (i, (a, b)) in sol.u_nominal().iter().zip(&us).enumerate() {
        prop_assert!(
            (a - b).abs() < 1e-8 * scale,
            "u[{}]: {} vs Riccati {}",
            i,
            a,
            b
        );
    }
    let (nx, nu) = (p.dynamics.nx, p.dynamics.nu);
    for k in 0..p.horizon {
        let l = sol.feedback_gain(k);
        for j in 0..nx {
            for i in 0..nu {
                let r = gains[k][i + j * nu];
                prop_assert!(
                    (l[(i, j)] - r).abs() < 1e-8 * (1.0 + r.abs()),
                    "L_{}[{},{}]",
                    k,
                    i,
                    j
                );
            }
        }
    }
    Ok((sol.iterations, sol.status))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn one_iteration_solves_random_lq_problems_exactly(p in lq_strategy()) {
        let settings = Settings { max_iterations: 1, ..Settings::default() };
        check(&p, settings)?;
    }

    #[test]
    fn the_default_solver_then_stops_converged(p in lq_strategy()) {
        let (iterations, status) = check(&p, Settings::default())?;
        prop_assert_eq!(status, Status::Converged);
        prop_assert!(iterations <= 2, "{} iterations", iterations);
    }
}
