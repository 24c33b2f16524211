//! The backward pass that uses the second-order structure of the Euler schemes
//! (`ilqg::SecondOrderStructure`: G_k stored, Z rebuilt for the dense products, or
//! the structured products) computes what the dense one computes: the same
//! iterates, gains and value functions to rounding, on both arms with both
//! integrators, with regularisation and with the box QP.

use ilqg::faer::MatMut;
use ilqg::{BoundsStrategy, Dynamics, Problem, Settings, Solver, Step};
use ofc_costs::{ArmDynamics, Task};

/// The arm's dynamics through the trait's defaults only: without their structure
/// (`declared = false`: the solver takes the dense path), or declaring it but
/// leaving G_k to the trait's default recovery from the dense linearisation.
struct Forwarded {
    arm: ArmDynamics,
    declared: bool,
}

impl Step for Forwarded {
    type Workspace = <ArmDynamics as Step>::Workspace;
    fn nx(&self) -> usize {
        self.arm.nx()
    }
    fn nu(&self) -> usize {
        self.arm.nu()
    }
    fn workspace(&self) -> Self::Workspace {
        self.arm.workspace()
    }
    fn step(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64], xn: &mut [f64]) {
        self.arm.step(ws, k, x, u, xn)
    }
}

impl Dynamics for Forwarded {
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        xn: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        self.arm.linearize(ws, k, x, u, xn, fx, fu)
    }
    fn second_order_structure(&self) -> Option<ilqg::SecondOrderStructure> {
        self.arm.second_order_structure().filter(|_| self.declared)
    }
}

fn compare(file: &str, strategy: BoundsStrategy) {
    for structured_products in [false, true] {
        compare_with(file, strategy, structured_products);
    }
}

fn compare_with(file: &str, strategy: BoundsStrategy, structured_products: bool) {
    let path = format!("{}/../../configs/{file}", env!("CARGO_MANIFEST_DIR"));
    let task = Task::from_toml_file(path).unwrap();
    let structured = task.problem();
    assert!(structured.dynamics.second_order_structure().is_some());
    let b = structured.bounds().unwrap().clone();
    let forwarded = |declared: bool| {
        Problem::new(
            Forwarded {
                arm: task.dynamics(),
                declared,
            },
            task.cost(),
            task.x0(),
            structured.horizon(),
        )
        .unwrap()
        .with_control_bounds(b.lower.clone(), b.upper.clone())
        .unwrap()
    };
    let dense = forwarded(false);
    let settings = Settings {
        max_iterations: 4,
        bounds_strategy: strategy,
        structured_products,
        ..Settings::default()
    };
    let guess = task.initial_guess();
    let mut s1 = Solver::new(&structured, settings.clone()).unwrap();
    let mut s2 = Solver::new(&dense, settings).unwrap();
    let mut mus = vec![];
    let mut record = |st: &ilqg::IterStats| {
        mus.push(st.mu);
        ilqg::Control::Continue
    };
    let a = s1.solve(&structured, &guess, &mut record).unwrap().clone();
    let d = s2.solve(&dense, &guess, &mut ()).unwrap().clone();
    let declared = forwarded(true);
    let mut s3 = Solver::new(&declared, s2.settings().clone()).unwrap();
    let c = s3.solve(&declared, &guess, &mut ()).unwrap();
    assert_eq!(c.iterations, d.iterations, "{file}");
    assert!(
        (c.cost - d.cost).abs() < 1e-7 * d.cost.abs(),
        "{file}: default G recovery {} vs dense {}",
        c.cost,
        d.cost
    );
    assert!(
        mus.iter().any(|&m| m > 0.0),
        "{file}: no regularised pass tested"
    );
    assert_eq!(a.iterations, d.iterations, "{file}");
    let rel = |x: f64, y: f64| (x - y).abs() / (1.0 + x.abs().max(y.abs()));
    assert!(
        rel(a.cost, d.cost) < 1e-7,
        "{file}: {} vs {}",
        a.cost,
        d.cost
    );
    let (nx, nu) = (a.nx(), a.nu());
    let mut worst: f64 = 0.0;
    for k in (0..a.horizon()).step_by(37) {
        let (la, ld) = (a.feedback_gain(k), d.feedback_gain(k));
        let scale = (0..nu)
            .flat_map(|i| (0..nx).map(move |j| (i, j)))
            .map(|(i, j)| ld[(i, j)].abs())
            .fold(1.0, f64::max);
        for i in 0..nu {
            for j in 0..nx {
                worst = worst.max((la[(i, j)] - ld[(i, j)]).abs() / scale);
            }
        }
        for (x, y) in a.value_gradient(k).iter().zip(d.value_gradient(k)) {
            worst = worst.max(rel(*x, *y));
        }
    }
    assert!(worst < 1e-6, "{file}: gains/value differ by {worst:e}");
}

#[test]
fn structured_backward_pass_matches_the_dense_one() {
    compare("bench/wam7_center.toml", BoundsStrategy::UnconstrainedFirst);
    compare("bench/wam7_left.toml", BoundsStrategy::BoxQp);
    compare("tasks/wam7_center.toml", BoundsStrategy::BoxQp);
    compare("bench/wam4_center.toml", BoundsStrategy::BoxQp);
}

#[test]
fn full_ddp_curvature_is_the_hessian_of_the_costate_weighted_dynamics() {
    // Σᵢ λᵢ ∇²F_i as the solver computes it (differenced analytic Jacobians)
    // against central second differences of λᵀF(x, u) from `step` alone.
    for (file, integrator) in [
        ("bench/wam7_center.toml", None),
        ("tasks/wam7_center.toml", Some(ofc_costs::Integrator::Euler)),
        ("tasks/wam7_center.toml", None),
    ] {
        let path = format!("{}/../../configs/{file}", env!("CARGO_MANIFEST_DIR"));
        let mut task = Task::from_toml_file(path).unwrap();
        if let Some(i) = integrator {
            task = task.variant(|c| c.solver.integrator = i).unwrap();
        }
        let problem = task.problem();
        let settings = Settings {
            max_iterations: 3,
            ..Settings::default()
        };
        let mut solver = Solver::new(&problem, settings).unwrap();
        solver
            .solve(&problem, &task.initial_guess(), &mut ())
            .unwrap();
        let sol = solver.solution().clone();
        let (nx, nu) = (sol.nx(), sol.nu());
        let nz = nx + nu;
        let lambda: Vec<f64> = (0..nx).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
        for k in [311, 640] {
            let h_solver = solver
                .dynamics_curvature_at(&problem, k, &lambda)
                .unwrap()
                .to_vec();
            let z0: Vec<f64> = sol.x(k).iter().chain(sol.u(k)).copied().collect();
            let dynamics = &problem.dynamics;
            let mut ws = dynamics.workspace();
            let mut xn = vec![0.0; nx];
            let mut phi = |z: &[f64]| {
                dynamics.step(&mut ws, k, &z[..nx], &z[nx..], &mut xn);
                xn.iter().zip(&lambda).map(|(a, b)| a * b).sum::<f64>()
            };
            let mut worst: f64 = 0.0;
            let scale = h_solver.iter().fold(1e-12, |m: f64, v| m.max(v.abs()));
            for i in 0..nz {
                for j in 0..=i {
                    let (hi, hj) = (1e-5 * (1.0 + z0[i].abs()), 1e-5 * (1.0 + z0[j].abs()));
                    let mut z = z0.clone();
                    let mut f = |di: f64, dj: f64| {
                        z.copy_from_slice(&z0);
                        z[i] += di * hi;
                        z[j] += dj * hj;
                        phi(&z)
                    };
                    let d = (f(1.0, 1.0) - f(1.0, -1.0) - f(-1.0, 1.0) + f(-1.0, -1.0))
                        / (4.0 * hi * hj);
                    worst = worst.max((d - h_solver[i + j * nz]).abs() / scale);
                    assert_eq!(h_solver[i + j * nz], h_solver[j + i * nz], "not symmetric");
                }
            }
            assert!(
                worst < 1e-3,
                "{file} ({integrator:?}) knot {k}: curvature off by {worst:e} of its scale {scale:e}"
            );
        }
    }
}
