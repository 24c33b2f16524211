//! Both constrained solvers, the primal-dual one (`PrimalDualSolver`, the
//! default) and the augmented-Lagrangian outer loop (`ConstrainedSolver`),
//! against answers found without them:
//! - an LQ problem with an active state box (and control bounds) has the
//!   solution of the condensed QP, solved here by an interior-point method
//!   written for the test;
//! - at convergence the multipliers are ≥ 0 and complementary to the
//!   constraints;
//! - constraints that are never active leave the plan of the unconstrained
//!   solver unchanged, bit for bit;
//! - an infeasible box ends with `ConstraintViolation` and the violation,
//!   never `Converged`.

mod common;
use common::*;
use ilqg::{
    AlSettings, ConstrainedProblem, ConstrainedSolver, Constraints, PrimalDualSettings,
    PrimalDualSolver, Problem, Settings, Solution, Solver, StateBox, Status, Stopping,
};
use proptest::prelude::*;

const DT: f64 = 0.1;

/// The condensed QP over the stacked controls U (K·nu): ½ UᵀHU + gᵀU with
/// x_k = s_k + S_k U, and the rows G U ≤ h of the state box (velocity ≤
/// `v_max`, position ≤ `p_max` at knots 1..K) and of the control bounds.
struct Qp {
    h: Vec<f64>,
    g: Vec<f64>,
    rows: Vec<(Vec<f64>, f64)>,
}

fn condensed(
    dynamics: &Affine,
    cost: &Quadratic,
    kk: usize,
    p_max: f64,
    v_max: f64,
    u_max: f64,
) -> Qp {
    let (nx, nu) = (2usize, 1usize);
    let nn = kk * nu;
    // s_k and S_k (nx × nn, column-major) by the recursion x_{k+1} = A x_k + B u_k.
    let mut s = vec![vec![0.0; nx]];
    let mut big_s = vec![vec![0.0; nx * nn]];
    for k in 0..kk {
        let (sk, bk) = (&s[k], &big_s[k]);
        let mut sn = vec![0.0; nx];
        let mut bn = vec![0.0; nx * nn];
        for i in 0..nx {
            for j in 0..nx {
                sn[i] += dynamics.a[i + j * nx] * sk[j];
                for c in 0..nn {
                    bn[i + c * nx] += dynamics.a[i + j * nx] * bk[j + c * nx];
                }
            }
            sn[i] += dynamics.c[i];
            for j in 0..nu {
                bn[i + (k * nu + j) * nx] += dynamics.b[i + j * nx];
            }
        }
        s.push(sn);
        big_s.push(bn);
    }
    let mut h = vec![0.0; nn * nn];
    let mut g = vec![0.0; nn];
    let mut add_state = |qm: &[f64], qv: &[f64], sk: &[f64], bk: &[f64]| {
        // H += Sᵀ Q S, g += Sᵀ (Q s + q).
        for a in 0..nn {
            for b in 0..nn {
                let mut v = 0.0;
                for i in 0..nx {
                    for j in 0..nx {
                        v += bk[i + a * nx] * qm[i + j * nx] * bk[j + b * nx];
                    }
                }
                h[a + b * nn] += v;
            }
            let mut v = 0.0;
            for i in 0..nx {
                let mut qs = qv[i];
                for j in 0..nx {
                    qs += qm[i + j * nx] * sk[j];
                }
                v += bk[i + a * nx] * qs;
            }
            g[a] += v;
        }
    };
    for k in 0..kk {
        add_state(&cost.q, &cost.qv, &s[k], &big_s[k]);
    }
    add_state(&cost.qf, &cost.qfv, &s[kk], &big_s[kk]);
    for k in 0..kk {
        h[k + k * nn] += cost.r[0];
        g[k] += cost.rv[0];
    }
    let mut rows = vec![];
    for k in 1..=kk {
        for (i, bound) in [(0usize, p_max), (1, v_max)] {
            let row: Vec<f64> = (0..nn).map(|c| big_s[k][i + c * nx]).collect();
            rows.push((row, bound - s[k][i]));
        }
    }
    for k in 0..kk {
        for sign in [1.0, -1.0] {
            let mut row = vec![0.0; nn];
            row[k] = sign;
            rows.push((row, u_max));
        }
    }
    Qp { h, g, rows }
}

impl Qp {
    fn objective(&self, u: &[f64]) -> f64 {
        let nn = u.len();
        let mut f = 0.0;
        for a in 0..nn {
            f += self.g[a] * u[a];
            for b in 0..nn {
                f += 0.5 * u[a] * self.h[a + b * nn] * u[b];
            }
        }
        f
    }
}

/// min ½ UᵀHU + gᵀU s.t. G U ≤ h by a log-barrier interior-point method
/// (Boyd & Vandenberghe, ch. 11) from U = 0, which must be strictly feasible.
fn interior_point(qp: &Qp) -> Vec<f64> {
    let nn = qp.g.len();
    let mut u = vec![0.0; nn];
    let slack = |u: &[f64]| -> Vec<f64> {
        qp.rows
            .iter()
            .map(|(r, b)| b - r.iter().zip(u).map(|(a, x)| a * x).sum::<f64>())
            .collect()
    };
    let phi = |u: &[f64], t: f64| -> f64 {
        let sl = slack(u);
        if sl.iter().any(|&v| v <= 0.0) {
            return f64::INFINITY;
        }
        t * qp.objective(u) - sl.iter().map(|v| v.ln()).sum::<f64>()
    };
    assert!(
        slack(&u).iter().all(|&v| v > 0.0),
        "U = 0 must be strictly feasible"
    );
    let mut t = 1.0;
    while t < 1e13 {
        for _ in 0..100 {
            let sl = slack(&u);
            let mut grad = vec![0.0; nn];
            let mut hess = vec![0.0; nn * nn];
            for a in 0..nn {
                grad[a] = t * qp.g[a];
                for b in 0..nn {
                    grad[a] += t * qp.h[a + b * nn] * u[b];
                    hess[a + b * nn] = t * qp.h[a + b * nn];
                }
            }
            for ((r, _), s) in qp.rows.iter().zip(&sl) {
                for a in 0..nn {
                    grad[a] += r[a] / s;
                    for b in 0..nn {
                        hess[a + b * nn] += r[a] * r[b] / (s * s);
                    }
                }
            }
            let step = solve(&hess, nn, &grad, 1);
            let decrement: f64 = step.iter().zip(&grad).map(|(a, b)| a * b).sum();
            if decrement < 1e-14 {
                break;
            }
            let (f0, mut alpha) = (phi(&u, t), 1.0);
            loop {
                let trial: Vec<f64> = u.iter().zip(&step).map(|(x, d)| x - alpha * d).collect();
                if phi(&trial, t) <= f0 - 0.25 * alpha * decrement {
                    u = trial;
                    break;
                }
                alpha *= 0.5;
                if alpha < 1e-12 {
                    break;
                }
            }
        }
        t *= 10.0;
    }
    u
}

/// Tight tolerances: violations of 1e-9 need inner solves that still take
/// the steps that small a violation asks for (a cost change of μ c² ≈ 1e-9 of
/// J at μ = 1e9, a control change of 1e-8).
/// The two constrained solvers.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Which {
    PrimalDual,
    OuterLoop,
}

/// The augmented-Lagrangian outer loop's inner settings: the cost-change rule
/// it was built with.
fn outer_loop_settings() -> Settings {
    Settings {
        stopping: Stopping::CostChange,
        ..Settings::default()
    }
}

/// Either solver with tight tolerances (violations to 1e-9).
fn tight_solve(
    which: Which,
    cp: &mut ConstrainedProblem<Affine, Quadratic, StateBox>,
    kk: usize,
) -> Solution {
    match which {
        Which::OuterLoop => {
            let settings = Settings {
                tol_rel_cost: 1e-14,
                tol_step: 1e-14,
                ..outer_loop_settings()
            };
            let al = AlSettings {
                constraint_tolerance: 1e-9,
                ..AlSettings::default()
            };
            let mut solver = ConstrainedSolver::new(cp, settings, al).unwrap();
            solver.solve(cp, &vec![0.0; kk], &mut ()).unwrap().clone()
        }
        Which::PrimalDual => {
            let settings = Settings {
                tol_stationarity: 1e-13,
                ..Settings::default()
            };
            // An active constraint that ends 1e-10 inside its bound with a
            // positive multiplier is complementary to rounding.
            let pd = PrimalDualSettings {
                tol_feasibility: 1e-10,
                tol_complementarity: 1e-10,
                ..PrimalDualSettings::default()
            };
            let mut solver = PrimalDualSolver::new(cp, settings, pd).unwrap();
            solver.solve(cp, &vec![0.0; kk], &mut ()).unwrap().clone()
        }
    }
}

/// Either solver with its default settings.
fn default_solve(
    which: Which,
    cp: &mut ConstrainedProblem<Affine, Quadratic, StateBox>,
    u: &[f64],
) -> Solution {
    match which {
        Which::OuterLoop => {
            let mut solver =
                ConstrainedSolver::new(cp, outer_loop_settings(), AlSettings::default()).unwrap();
            solver.solve(cp, u, &mut ()).unwrap().clone()
        }
        Which::PrimalDual => {
            let mut solver =
                PrimalDualSolver::new(cp, Settings::default(), PrimalDualSettings::default())
                    .unwrap();
            solver.solve(cp, u, &mut ()).unwrap().clone()
        }
    }
}

struct Solved {
    status: Status,
    u: Vec<f64>,
    x: Vec<f64>,
    violation: f64,
    multipliers: Vec<Vec<f64>>,
    constraints: Vec<Vec<f64>>,
}

fn solve_constrained(which: Which, kk: usize, p_max: f64, v_max: f64, u_max: f64) -> Solved {
    let (dynamics, cost) = double_integrator(DT);
    let problem = Problem::new(dynamics, cost, vec![0.0, 0.0], kk)
        .unwrap()
        .with_control_bounds(vec![-u_max], vec![u_max])
        .unwrap();
    let bounds = StateBox::new(2, &[0, 1], &[f64::NEG_INFINITY; 2], &[p_max, v_max]).unwrap();
    let mut cp = ConstrainedProblem::new(problem, bounds);
    let sol = tight_solve(which, &mut cp, kk);
    let mut c = [0.0; 2];
    let constraints = (0..=kk)
        .map(|k| {
            let m = cp.constraints().len(k);
            cp.constraints()
                .evaluate(&mut (), k, sol.x(k), &[], &mut c[..m]);
            c[..m].to_vec()
        })
        .collect();
    Solved {
        status: sol.status,
        u: sol.u_nominal().to_vec(),
        x: sol.x_nominal().to_vec(),
        violation: sol.constraint_violation,
        multipliers: (0..=kk).map(|k| cp.multipliers(k).to_vec()).collect(),
        constraints,
    }
}

fn check_against_qp(
    which: Which,
    kk: usize,
    p_max: f64,
    v_max: f64,
    u_max: f64,
) -> Result<(), TestCaseError> {
    let s = solve_constrained(which, kk, p_max, v_max, u_max);
    prop_assert_eq!(s.status, Status::Converged, "{:?}", which);
    prop_assert!(s.violation <= 1e-9, "violation {}", s.violation);
    let (dynamics, cost) = double_integrator(DT);
    let qp = condensed(&dynamics, &cost, kk, p_max, v_max, u_max);
    let reference = interior_point(&qp);
    let diff =
        s.u.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    // The costs agree to what the tolerated violation (1e-9, priced by
    // multipliers up to ~50) allows; the QP is flat along some directions
    // (r = 0.01), where the controls agree less closely.
    let (j, j_qp) = (qp.objective(&s.u), qp.objective(&reference));
    // The primal-dual solver's KKT rule (violation 1e-10, complementarity
    // 1e-10) pins the optimum to 1e-8 in cost, and the controls to 1e-5
    // along the QP's flat directions.
    let (tol_j, tol_u) = match which {
        Which::PrimalDual => (1e-8, 1e-5),
        Which::OuterLoop => (1e-6, 1e-5),
    };
    prop_assert!(
        (j - j_qp).abs() <= tol_j,
        "{:?}: J = {j}, J_qp = {j_qp}",
        which
    );
    prop_assert!(diff < tol_u, "{:?}: |U − U_qp| = {diff:e}", which);
    // KKT: λ ≥ 0, λ c = 0.
    for (k, (lam, c)) in s.multipliers.iter().zip(&s.constraints).enumerate() {
        for (l, ci) in lam.iter().zip(c) {
            prop_assert!(*l >= 0.0);
            prop_assert!((l * ci).abs() < 1e-6, "knot {k}: λ = {l}, c = {ci}");
        }
    }
    Ok(())
}

#[test]
fn an_active_velocity_limit_gives_the_qp_solution() {
    for which in [Which::PrimalDual, Which::OuterLoop] {
        let kk = 30;
        // Unconstrained, the integrator peaks near 0.5 (m/s): the limit binds.
        let s = solve_constrained(which, kk, 10.0, 0.4, 10.0);
        let v_peak = (1..=kk).map(|k| s.x[2 * k + 1]).fold(f64::MIN, f64::max);
        assert!(
            (v_peak - 0.4).abs() < 1e-8,
            "{which:?}: the limit is active: {v_peak}"
        );
        let active_multipliers = s.multipliers.iter().flatten().filter(|l| **l > 0.0).count();
        assert!(active_multipliers > 0, "{which:?}");
        check_against_qp(which, kk, 10.0, 0.4, 10.0).unwrap();
        // With control bounds active too (the box QP) and a position limit that
        // the terminal cost pushes against.
        check_against_qp(which, kk, 0.9, 0.45, 0.3).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn random_boxes_give_the_qp_solution(
        kk in 10usize..40,
        p_max in 0.5..2.0f64,
        v_max in 0.2..1.0f64,
        u_max in 0.3..3.0f64,
    ) {
        check_against_qp(Which::PrimalDual, kk, p_max, v_max, u_max)?;
        check_against_qp(Which::OuterLoop, kk, p_max, v_max, u_max)?;
    }
}

#[test]
fn inactive_constraints_leave_the_plan_unchanged() {
    for which in [Which::PrimalDual, Which::OuterLoop] {
        let kk = 25;
        let (dynamics, cost) = double_integrator(DT);
        let problem = Problem::new(dynamics, cost, vec![0.0, 0.0], kk)
            .unwrap()
            .with_control_bounds(vec![-2.0], vec![2.0])
            .unwrap();
        let settings = match which {
            Which::OuterLoop => outer_loop_settings(),
            Which::PrimalDual => Settings::default(),
        };
        let mut plain = Solver::new(&problem, settings).unwrap();
        let reference = plain
            .solve(&problem, &vec![0.0; kk], &mut ())
            .unwrap()
            .clone();
        let far = StateBox::new(2, &[0, 1], &[-1e3, -1e3], &[1e3, 1e3]).unwrap();
        let mut cp = ConstrainedProblem::new(problem, far);
        let sol = default_solve(which, &mut cp, &vec![0.0; kk]);
        assert_eq!(sol.status, Status::Converged, "{which:?}");
        if which == Which::OuterLoop {
            assert_eq!(sol.outer_iterations, 1);
        }
        assert_eq!(sol.u_nominal(), reference.u_nominal(), "{which:?}");
        assert_eq!(sol.x_nominal(), reference.x_nominal(), "{which:?}");
        for k in 0..kk {
            assert_eq!(
                sol.feedback_gain(k),
                reference.feedback_gain(k),
                "{which:?}"
            );
        }
        assert_eq!(sol.cost, reference.cost, "{which:?}");
        if which == Which::PrimalDual {
            assert_eq!(sol.iterations, reference.iterations);
        }
        assert!((0..=kk).all(|k| cp.multipliers(k).iter().all(|l| *l == 0.0)));
    }
}

#[test]
fn an_infeasible_box_is_never_converged() {
    for which in [Which::PrimalDual, Which::OuterLoop] {
        // From rest at 0 with |u| ≤ 0.1, the position cannot be ≥ 0.5 at knot 1.
        let kk = 10;
        let (dynamics, cost) = double_integrator(DT);
        let problem = Problem::new(dynamics, cost, vec![0.0, 0.0], kk)
            .unwrap()
            .with_control_bounds(vec![-0.1], vec![0.1])
            .unwrap();
        let bounds = StateBox::new(2, &[0], &[0.5], &[f64::INFINITY]).unwrap();
        let mut cp = ConstrainedProblem::new(problem, bounds);
        let sol = default_solve(which, &mut cp, &vec![0.0; kk]);
        assert_eq!(sol.status, Status::ConstraintViolation, "{which:?}");
        // Knot 1 is at most ½·0.1·dt² = 5e-4 from 0.
        assert!(
            sol.constraint_violation > 0.49,
            "{which:?}: {}",
            sol.constraint_violation
        );
    }
}

#[test]
fn a_warm_start_from_the_solution_is_done_at_once() {
    for which in [Which::PrimalDual, Which::OuterLoop] {
        let kk = 30;
        let (dynamics, cost) = double_integrator(DT);
        let problem = Problem::new(dynamics, cost, vec![0.0, 0.0], kk).unwrap();
        let bounds = StateBox::new(2, &[1], &[f64::NEG_INFINITY], &[0.4]).unwrap();
        let mut cp = ConstrainedProblem::new(problem, bounds);
        let first = default_solve(which, &mut cp, &vec![0.0; kk]);
        assert_eq!(first.status, Status::Converged, "{which:?}");
        assert!(first.outer_iterations > 1, "{which:?}");
        // The multipliers stay in the problem: from the solution (primal and
        // dual), the solve is done at once.
        let again = default_solve(which, &mut cp, first.u_nominal());
        assert_eq!(again.status, Status::Converged, "{which:?}");
        match which {
            Which::OuterLoop => assert_eq!(again.outer_iterations, 1),
            Which::PrimalDual => assert!(
                again.iterations <= 5 && 2 * again.iterations < first.iterations,
                "{} iterations ({} updates) against {} cold",
                again.iterations,
                again.outer_iterations,
                first.iterations
            ),
        }
        cp.reset_multipliers();
        let cold = default_solve(which, &mut cp, first.u_nominal());
        assert!(cold.outer_iterations > 1, "{which:?}");
    }
}
