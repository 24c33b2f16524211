//! The stochastic terms of iLQG (control-dependent noise, Todorov & Li 2005)
//! against a closed form: on a linear-quadratic problem with noise
//! `u_j (1 + σ_j ξ_j)`, the optimal policy is the Riccati recursion with
//! `σ_j² (Bᵀ S B)_jj` added to the diagonal of Q_uu, written here on its own.
//! Zero noise solves bit for bit as no noise.

mod common;
use common::*;
use ilqg::{ControlNoise, Problem, Settings, Solver, Status};
use proptest::prelude::*;

/// Dense n × n inverse by the test's own Gaussian elimination.
fn inverse(a: &[f64], n: usize) -> Vec<f64> {
    let mut eye = vec![0.0; n * n];
    for i in 0..n {
        eye[i + i * n] = 1.0;
    }
    solve(a, n, &eye, n)
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

/// Per-knot vectors (or flattened matrices).
type Rows = Vec<Vec<f64>>;

/// The closed-form optimal affine policy u_k = L_k x + l_k and its expected
/// trajectory from x0.
fn stochastic_riccati(
    d: &Affine,
    c: &Quadratic,
    sigma: &[f64],
    x0: &[f64],
    kk: usize,
) -> (Rows, Rows, Rows) {
    let (nx, nu) = (d.nx, d.nu);
    let (a, b) = (&d.a, &d.b);
    let at = transpose(a, nx, nx);
    let bt = transpose(b, nx, nu);
    let mut s_mat = c.qf.clone();
    let mut s_vec = c.qfv.clone();
    let mut gains = vec![vec![]; kk];
    let mut ff = vec![vec![]; kk];
    for k in (0..kk).rev() {
        let sb = mat_mul(&s_mat, nx, nx, b, nu);
        let btsb = mat_mul(&bt, nu, nx, &sb, nu);
        let mut quu = add(&c.r, &btsb);
        for j in 0..nu {
            quu[j + j * nu] += sigma[j] * sigma[j] * btsb[j + j * nu];
        }
        let sa = mat_mul(&s_mat, nx, nx, a, nx);
        let qux = add(&c.n, &mat_mul(&bt, nu, nx, &sa, nx));
        let s_plus = add(&s_vec, &mat_mul(&s_mat, nx, nx, &d.c, 1));
        let qu = add(&c.rv, &mat_mul(&bt, nu, nx, &s_plus, 1));
        let inv = inverse(&quu, nu);
        let l: Vec<f64> = mat_mul(&inv, nu, nu, &qux, nx).iter().map(|v| -v).collect();
        let lf: Vec<f64> = mat_mul(&inv, nu, nu, &qu, 1).iter().map(|v| -v).collect();
        // S = Q + AᵀSA + Quxᵀ L, s = q + Aᵀ s⁺ + Quxᵀ l.
        let quxt = transpose(&qux, nu, nx);
        s_mat = add(
            &add(&c.q, &mat_mul(&at, nx, nx, &sa, nx)),
            &mat_mul(&quxt, nx, nu, &l, nx),
        );
        s_vec = add(
            &add(&c.qv, &mat_mul(&at, nx, nx, &s_plus, 1)),
            &mat_mul(&quxt, nx, nu, &lf, 1),
        );
        gains[k] = l;
        ff[k] = lf;
    }
    let mut xs = vec![x0.to_vec()];
    let mut us = vec![];
    for k in 0..kk {
        let x = &xs[k];
        let u = add(&mat_mul(&gains[k], nu, nx, x, 1), &ff[k]);
        let xn = add(
            &add(&mat_mul(a, nx, nx, x, 1), &mat_mul(b, nx, nu, &u, 1)),
            &d.c,
        );
        us.push(u);
        xs.push(xn);
    }
    (gains, us, xs)
}

fn lq(seed: u64) -> (Affine, Quadratic, Vec<f64>) {
    // A mildly unstable 3-state, 2-input system; costs positive definite.
    let mut r = seed;
    let mut rnd = || {
        r = r
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((r >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let (nx, nu) = (3, 2);
    let mut a = vec![0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            a[i + 3 * j] = if i == j { 1.02 } else { 0.1 * rnd() };
        }
    }
    let b: Vec<f64> = (0..6).map(|_| 0.5 * rnd()).collect();
    let d = Affine {
        nx,
        nu,
        a,
        b,
        c: (0..3).map(|_| 0.05 * rnd()).collect(),
    };
    let diag = |n: usize, v: f64| {
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            m[i + i * n] = v;
        }
        m
    };
    let c = Quadratic {
        nx,
        nu,
        q: diag(3, 0.1),
        r: diag(2, 0.05),
        n: vec![0.0; 6],
        qv: (0..3).map(|_| 0.1 * rnd()).collect(),
        rv: (0..2).map(|_| 0.1 * rnd()).collect(),
        qf: diag(3, 20.0),
        qfv: (0..3).map(|_| rnd()).collect(),
    };
    let x0 = (0..3).map(|_| rnd()).collect();
    (d, c, x0)
}

fn tight() -> Settings {
    Settings {
        tol_rel_cost: 1e-14,
        tol_step: 1e-13,
        ..Settings::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn control_dependent_noise_gives_the_stochastic_riccati_policy(
        seed in 0u64..1000,
        s0 in 0.0..0.8f64,
        s1 in 0.0..0.8f64,
        kk in 2usize..30,
    ) {
        let (d, c, x0) = lq(seed);
        let sigma = [s0, s1];
        let (gains, us, xs) = stochastic_riccati(&d, &c, &sigma, &x0, kk);
        let problem = Problem::new(d, c, x0, kk)
            .unwrap()
            .with_noise(ControlNoise { control_dependent: sigma.to_vec(), additive: vec![0.3, 0.0] })
            .unwrap();
        let mut solver = Solver::new(&problem, tight()).unwrap();
        let sol = solver.solve(&problem, &vec![0.0; 2 * kk], &mut ()).unwrap();
        prop_assert_eq!(sol.status, Status::Converged);
        for k in 0..kk {
            for j in 0..2 {
                prop_assert!((sol.u(k)[j] - us[k][j]).abs() < 1e-7 * (1.0 + us[k][j].abs()),
                    "u[{k}][{j}] = {} vs {}", sol.u(k)[j], us[k][j]);
            }
            let l = sol.feedback_gain(k);
            for i in 0..2 {
                for j in 0..3 {
                    let g = gains[k][i + 2 * j];
                    prop_assert!((l[(i, j)] - g).abs() < 1e-7 * (1.0 + g.abs()),
                        "L[{k}][{i},{j}] = {} vs {g}", l[(i, j)]);
                }
            }
        }
        for k in 0..=kk {
            for j in 0..3 {
                prop_assert!((sol.x(k)[j] - xs[k][j]).abs() < 1e-7 * (1.0 + xs[k][j].abs()));
            }
        }
    }
}

#[test]
fn zero_noise_solves_bit_for_bit_as_no_noise() {
    for seed in 0..5 {
        let (d, c, x0) = lq(seed);
        let plain = Problem::new(d.clone(), c.clone(), x0.clone(), 20).unwrap();
        let zero = Problem::new(d, c, x0, 20)
            .unwrap()
            .with_noise(ControlNoise {
                control_dependent: vec![0.0; 2],
                additive: vec![0.0; 2],
            })
            .unwrap();
        let a = Solver::new(&plain, Settings::default())
            .unwrap()
            .solve(&plain, &[0.1; 40], &mut ())
            .unwrap()
            .clone();
        let b = Solver::new(&zero, Settings::default())
            .unwrap()
            .solve(&zero, &[0.1; 40], &mut ())
            .unwrap()
            .clone();
        assert_eq!(a.u_nominal(), b.u_nominal());
        assert_eq!(a.x_nominal(), b.x_nominal());
        assert_eq!(a.cost_history, b.cost_history);
        for k in 0..20 {
            assert_eq!(a.feedback_gain(k), b.feedback_gain(k));
        }
    }
}

#[test]
fn noise_shrinks_the_controls_and_their_gains() {
    let (d, c, x0) = lq(7);
    let plain = Problem::new(d.clone(), c.clone(), x0.clone(), 20).unwrap();
    let noisy = Problem::new(d, c, x0, 20)
        .unwrap()
        .with_noise(ControlNoise {
            control_dependent: vec![0.5; 2],
            additive: vec![0.0; 2],
        })
        .unwrap();
    let a = Solver::new(&plain, tight())
        .unwrap()
        .solve(&plain, &[0.0; 40], &mut ())
        .unwrap()
        .clone();
    let b = Solver::new(&noisy, tight())
        .unwrap()
        .solve(&noisy, &[0.0; 40], &mut ())
        .unwrap()
        .clone();
    let norm = |s: &ilqg::Solution| s.u_nominal().iter().map(|v| v * v).sum::<f64>();
    assert!(norm(&b) < norm(&a));
    let gain = |s: &ilqg::Solution| s.feedback_gain(0).norm_l2();
    assert!(gain(&b) < gain(&a));
    // Negative or non-finite noise levels are refused by name.
    let (d, c, x0) = lq(1);
    let e = Problem::new(d, c, x0, 5)
        .unwrap()
        .with_noise(ControlNoise {
            control_dependent: vec![0.1, -0.1],
            additive: vec![0.0; 2],
        })
        .unwrap_err();
    assert!(
        e.to_string().contains("noise.control_dependent[1] = -0.1"),
        "{e}"
    );
}

type SwingUpProblem = Problem<ilqg::Euler<ilqg::testing::Pendulum>, ilqg::testing::SwingUp>;

/// The pendulum swing-up (K = 60, dt = 0.05 s).
fn swing_up() -> SwingUpProblem {
    let dt = 0.05;
    Problem::new(
        ilqg::Euler {
            system: ilqg::testing::Pendulum,
            dt,
        },
        ilqg::testing::SwingUp::up(dt),
        vec![0.0, 0.0],
        60,
    )
    .unwrap()
}

/// The swing-up with control-dependent noise: nonlinear, so the noise weights
/// ½σ²(f_uᵀV'_xx f_u)_jj move with the plan.
fn noisy_swing_up(sigma: f64) -> SwingUpProblem {
    swing_up()
        .with_noise(ControlNoise {
            control_dependent: vec![sigma],
            additive: vec![0.0],
        })
        .unwrap()
}

/// `NoiseWeights::Settled` (the default) ends where the weights are a fixed
/// point of their update: the solve converges, and a solve started from its
/// plan stops at once with the same cost. `EveryPass`, which re-bases the
/// weights at every pass, is still available and takes its own path.
#[test]
fn settled_noise_weights_end_at_a_fixed_point() {
    let problem = noisy_swing_up(0.3);
    // Weights settled to 1e-8 of the largest: a fixed point to rounding.
    let settings = Settings {
        max_iterations: 2000,
        noise_weight_tol: 1e-8,
        ..Settings::default()
    };
    let solve = |p: &SwingUpProblem, s: &Settings, u: &[f64]| {
        Solver::new(p, s.clone())
            .unwrap()
            .solve(p, u, &mut ())
            .unwrap()
            .clone()
    };
    let near = |a: f64, b: f64, rel: f64| {
        assert!((a - b).abs() <= rel * b, "{a} vs {b}");
    };
    let first = solve(&problem, &settings, &[0.0; 60]);
    assert_eq!(first.status, Status::Converged, "{first:?}");
    let det = solve(&swing_up(), &settings, &[0.0; 60]);
    // The noise changed the plan (its weights are not zero).
    assert!(first.cost > det.cost, "{} vs {}", first.cost, det.cost);
    let again = solve(&problem, &settings, first.u_nominal());
    assert_eq!(again.status, Status::Converged);
    assert!(again.iterations <= 3, "{} iterations", again.iterations);
    near(again.cost, first.cost, 1e-6);
    let every = Settings {
        noise_weights: ilqg::NoiseWeights::EveryPass,
        ..settings
    };
    let e = solve(&problem, &every, &[0.0; 60]);
    // On this small problem the every-pass weights settle too, near the same
    // expected cost, by another path.
    assert_eq!(e.status, Status::Converged);
    assert_ne!(e.cost_history, first.cost_history);
    near(e.cost, first.cost, 1e-5);
    // A weight tolerance out of range is refused by name.
    let bad = Settings {
        noise_weight_tol: 0.0,
        ..Settings::default()
    };
    let err = Solver::new(&problem, bad).unwrap_err();
    assert!(err.to_string().contains("noise_weight_tol"), "{err}");
}
