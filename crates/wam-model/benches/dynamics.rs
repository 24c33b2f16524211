//! One criterion group per algorithm, WAM 4-DoF and 7-DoF, at a fixed seeded state.
//! `cargo bench -p wam-model` (figures in docs/performance.md).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use wam_model::{Data, ForwardDynamicsDerivatives, Model};

fn models() -> Vec<(&'static str, Model)> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    vec![
        (
            "wam4",
            Model::from_urdf_file(format!("{root}/wam4.urdf"), None, "tool").unwrap(),
        ),
        (
            "wam7",
            Model::from_urdf_file(format!("{root}/wam7.urdf"), None, "tool").unwrap(),
        ),
    ]
}

fn state(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = [0.31, -0.72, 0.44, 1.83, -0.27, 0.61, -0.15];
    let qd = [0.5, -0.3, 0.8, -0.6, 1.1, -0.9, 0.4];
    let u = [2.0, 9.0, -1.0, -3.0, 0.1, -0.2, 0.01];
    (q[..n].to_vec(), qd[..n].to_vec(), u[..n].to_vec())
}

fn bench(c: &mut Criterion) {
    let models = models();
    macro_rules! group {
        ($name:expr, |$m:ident, $d:ident, $q:ident, $qd:ident, $u:ident, $out:ident| $body:expr) => {{
            let mut g = c.benchmark_group($name);
            for (robot, $m) in &models {
                let n = $m.nq();
                let mut $d = Data::new($m);
                let ($q, $qd, $u) = state(n);
                let _ = (&$qd, &$u);
                let mut $out = vec![0.0; 6 * n * n.max(6)];
                g.bench_function(BenchmarkId::from_parameter(robot), |b| {
                    b.iter(|| {
                        $body;
                        black_box(&$out);
                    })
                });
            }
            g.finish();
        }};
    }
    group!("forward_kinematics", |m, d, q, qd, u, out| {
        wam_model::forward_kinematics(m, &mut d, black_box(&q));
        out[0] = d.tool_position()[0];
    });
    group!("tool_jacobian", |m, d, q, qd, u, out| {
        wam_model::tool_jacobian(m, &mut d, black_box(&q), &mut out[..6 * q.len()])
    });
    group!("rnea", |m, d, q, qd, u, out| wam_model::rnea(
        m,
        &mut d,
        black_box(&q),
        &qd,
        &u,
        &mut out[..q.len()]
    ));
    group!("crba", |m, d, q, qd, u, out| wam_model::mass_matrix(
        m,
        &mut d,
        black_box(&q),
        &mut out[..q.len() * q.len()]
    ));
    group!("aba", |m, d, q, qd, u, out| wam_model::aba(
        m,
        &mut d,
        black_box(&q),
        &qd,
        &u,
        &mut out[..q.len()]
    ));
    group!("forward_dynamics_cholesky", |m, d, q, qd, u, out| {
        wam_model::forward_dynamics(m, &mut d, black_box(&q), &qd, &u, &mut out[..q.len()])
    });
    let mut g = c.benchmark_group("forward_dynamics_derivatives");
    for (robot, m) in &models {
        let n = m.nq();
        let mut d = Data::new(m);
        let (q, qd, u) = state(n);
        let mut out = ForwardDynamicsDerivatives::new(m);
        g.bench_function(BenchmarkId::from_parameter(robot), |b| {
            b.iter(|| {
                wam_model::forward_dynamics_derivatives(m, &mut d, black_box(&q), &qd, &u, &mut out)
            })
        });
    }
    g.finish();
    // The implicit-in-friction step of the planner (dt = 2 ms) with the paper's
    // friction (eq. 10) and the WAM's rotor inertia, near rest on the wrist
    // (where the arctan is steep) and at speed elsewhere; beside it the
    // explicit forward dynamics (ABA) of the same model.
    let arm = [
        0.205190, 0.094428, 0.094428, 0.034628, 0.001584, 0.001641, 0.000318,
    ];
    let frictional: Vec<(&str, Model)> = models
        .iter()
        .map(|(r, m)| {
            let m = m
                .clone()
                .with_friction_enabled(true)
                .with_armature(&arm[..m.nq()])
                .unwrap();
            (*r, m)
        })
        .collect();
    let slow_wrist = |n: usize| {
        let (q, mut qd, u) = state(n);
        for v in qd.iter_mut().skip(4) {
            *v *= 0.01;
        }
        (q, qd, u)
    };
    type Step = fn(&Model, &mut Data, &[f64], &[f64], &[f64], &mut [f64]);
    let implicit: Step =
        |m, d, q, qd, u, a| wam_model::implicit_forward_dynamics(m, d, q, qd, u, 0.002, a);
    for (name, step) in [
        ("implicit_forward_dynamics_with_friction", implicit),
        ("aba_with_friction", wam_model::aba as Step),
    ] {
        let mut g = c.benchmark_group(name);
        for (robot, m) in &frictional {
            let n = m.nq();
            let mut d = Data::new(m);
            let (q, qd, u) = slow_wrist(n);
            let mut a = vec![0.0; n];
            g.bench_function(BenchmarkId::from_parameter(robot), |b| {
                b.iter(|| step(m, &mut d, black_box(&q), &qd, &u, &mut a))
            });
        }
        g.finish();
    }
    let mut g = c.benchmark_group("rnea_derivatives");
    for (robot, m) in &models {
        let n = m.nq();
        let mut d = Data::new(m);
        let (q, qd, u) = state(n);
        let (mut t, mut a, mut b2) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; n * n]);
        g.bench_function(BenchmarkId::from_parameter(robot), |b| {
            b.iter(|| {
                wam_model::rnea_derivatives(
                    m,
                    &mut d,
                    black_box(&q),
                    &qd,
                    &u,
                    &mut t,
                    &mut a,
                    &mut b2,
                )
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
