//! Every cost term against finite differences, near and across the limits; the
//! barriers vanish inside the limits; the orientation error on known rotations.

use ilqg::faer::Mat;
use ilqg::{Cost, StageDerivatives};
use ofc_costs::orientation::{log_so3, transpose_mul};
use ofc_costs::terms::{LimitBarrier, TargetOrientation};
use ofc_costs::{ReachingCost, Task};
use proptest::prelude::*;
use wam_model::spatial::{axis_angle, Mat3};

fn configs() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

/// A 7-DoF task with every term on: pose target, margins, soft start/stop.
fn full_task() -> Task {
    Task::from_toml_str(
        r#"
        [robot]
        urdf = "wam7.urdf"
        [start]
        q0 = [0.0, -0.89, 0.0, 2.0, 0.0, 0.0, 0.0]
        [target]
        pose = [[0.0, 0.0, 1.0, 0.45], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.25], [0.0, 0.0, 0.0, 1.0]]
        [horizon]
        duration = 1.6
        steps = 100
        [weights]
        w_pb = 500.0
        w_vb = 100.0
        k_s = 10
        [limits]
        mode = "paper"
        position_margin = 0.05
        velocity_margin = 0.1
        "#,
        &configs(),
    )
    .unwrap()
}

/// The Franka Panda of the test fixtures (a tree: its fingers frozen).
fn panda() -> wam_model::Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/robots/panda.urdf");
    wam_model::Model::from_urdf_file(path, None, "panda_hand_tcp").unwrap()
}

fn state_near_limits() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, usize)> {
    // q and q̇ spread over and beyond the WAM7 limits, knots at the ramps and inside.
    (
        prop::collection::vec(-3.5..3.5f64, 7),
        prop::collection::vec(-5.0..5.0f64, 14),
        prop::sample::select(vec![0usize, 3, 9, 50, 91, 95, 99]),
    )
        .prop_map(|(q, xu, k)| {
            let mut x = q;
            x.extend_from_slice(&xu[..7]);
            (x, xu[7..].iter().map(|v| v * 10.0).collect(), k)
        })
}

/// |a − b| within tol, unless the point is within `h` of a barrier kink.
fn near_kink(cost: &ReachingCost, x: &[f64], h: f64) -> bool {
    let n = 7;
    let pb = &cost.position_barrier;
    let vb = &cost.velocity_barrier;
    (0..n).any(|i| {
        (x[i] - pb.upper[i]).abs() < h
            || (x[i] - pb.lower[i]).abs() < h
            || (x[n + i] - vb.upper[i]).abs() < h
            || (x[n + i] - vb.lower[i]).abs() < h
    })
}

/// The terminal cost's derivatives at `x`: the value they return is the cost's,
/// and the gradient matches central differences with step `h`. Points on the log
/// map's cut locus (rotation angle near π, where it is not smooth) are skipped.
/// Returns the Hessian for further checks.
fn checked_terminal_gradient(
    cost: &ReachingCost,
    x: &[f64],
    h: f64,
) -> Result<Mat<f64>, TestCaseError> {
    let mut ws = cost.workspace();
    let mut data = wam_model::Data::new(cost.model());
    wam_model::forward_kinematics(cost.model(), &mut data, &x[..7]);
    let e = cost
        .target_orientation
        .as_ref()
        .unwrap()
        .error(&data.tool_rotation());
    prop_assume!((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt() < 3.0);
    let mut lx = vec![0.0; 14];
    let mut lxx = Mat::<f64>::zeros(14, 14);
    let v = cost.terminal_derivatives(&mut ws, x, &mut lx, lxx.as_mut());
    prop_assert!((v - cost.terminal(&mut ws, x)).abs() < 1e-9 * (1.0 + v.abs()));
    for j in 0..14 {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let fd = (cost.terminal(&mut ws, &xp) - cost.terminal(&mut ws, &xm)) / (2.0 * h);
        prop_assert!(
            (fd - lx[j]).abs() < 1e-4 * (1.0 + lx[j].abs()),
            "gradient {}: {} vs {}",
            j,
            lx[j],
            fd
        );
    }
    Ok(lxx)
}

/// The running cost's derivatives at (x, u, k).
struct RunningDerivatives {
    lx: Vec<f64>,
    lu: Vec<f64>,
    lxx: Mat<f64>,
    luu: Mat<f64>,
    lux: Mat<f64>,
}

/// The running cost's derivatives at (x, u, k) and the value they return.
fn running_derivatives(
    cost: &ReachingCost,
    x: &[f64],
    u: &[f64],
    k: usize,
) -> (RunningDerivatives, f64) {
    let mut ws = cost.workspace();
    let mut d = RunningDerivatives {
        lx: vec![0.0; 14],
        lu: vec![0.0; 7],
        lxx: Mat::zeros(14, 14),
        luu: Mat::zeros(7, 7),
        lux: Mat::zeros(7, 14),
    };
    let v = cost.running_derivatives(
        &mut ws,
        k,
        x,
        u,
        StageDerivatives {
            lx: &mut d.lx,
            lu: &mut d.lu,
            lxx: d.lxx.as_mut(),
            luu: d.luu.as_mut(),
            lux: d.lux.as_mut(),
        },
    );
    (d, v)
}

/// The central-difference Jacobian (R × 7) of `f` at the joint angles
/// `q[..7]`, step `h`.
fn joint_jacobian<const R: usize>(
    q: &[f64],
    h: f64,
    f: impl Fn(&[f64]) -> [f64; R],
) -> [[f64; 7]; R] {
    let mut jac = [[0.0; 7]; R];
    for j in 0..7 {
        let (mut qp, mut qm) = (q[..7].to_vec(), q[..7].to_vec());
        qp[j] += h;
        qm[j] -= h;
        let (fp, fm) = (f(&qp), f(&qm));
        for r in 0..R {
            jac[r][j] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    jac
}

/// The running cost's derivatives at (x, u, k): the value they return is the
/// cost's, and the gradient matches central differences with step `h`.
fn checked_running_gradient(
    cost: &ReachingCost,
    x: &[f64],
    u: &[f64],
    k: usize,
    h: f64,
) -> Result<RunningDerivatives, TestCaseError> {
    let mut ws = cost.workspace();
    let (d, v) = running_derivatives(cost, x, u, k);
    prop_assert!((v - cost.running(&mut ws, k, x, u)).abs() < 1e-12 * (1.0 + v.abs()));
    for j in 0..21 {
        let (mut xp, mut up, mut xm, mut um) = (x.to_vec(), u.to_vec(), x.to_vec(), u.to_vec());
        if j < 14 {
            xp[j] += h;
            xm[j] -= h;
        } else {
            up[j - 14] += h;
            um[j - 14] -= h;
        }
        let fd =
            (cost.running(&mut ws, k, &xp, &up) - cost.running(&mut ws, k, &xm, &um)) / (2.0 * h);
        let an = if j < 14 { d.lx[j] } else { d.lu[j - 14] };
        prop_assert!(
            (fd - an).abs() < 1e-5 * (1.0 + an.abs()),
            "gradient {}: {} vs {}",
            j,
            an,
            fd
        );
    }
    Ok(d)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The receding hold's regulator terms (`HoldTerms`): the value the
    /// derivatives return is the cost's, the gradient matches central
    /// differences, the energy block stays 2 w_e dt I, and the terms add
    /// Gauss–Newton's 2 w_h dt JₚᵀJₚ to the joint-angle block (Jₚ from central
    /// differences of the tool position).
    #[test]
    fn hold_terms_derivatives_match_central_differences((x, u, k) in state_near_limits()) {
        let task = full_task();
        let plain = task.cost();
        let mut cost = plain.clone();
        let w = 3e4;
        cost.hold = Some(ofc_costs::HoldTerms {
            position: ofc_costs::terms::TargetPosition { weight: w, target: [0.4, 0.1, 0.3] },
            u_ref: (0..7).map(|i| 5.0 - i as f64).collect(),
            posture: ofc_costs::terms::JointPosture::none(7),
            damping: ofc_costs::terms::SquaredNorm { weight: 0.0 },
        });
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        let held = checked_running_gradient(&cost, &x, &u, k, h)?;
        let without = checked_running_gradient(&plain, &x, &u, k, h)?;
        for i in 0..7 {
            for j in 0..7 {
                let expected = if i == j { 2.0 * cost.energy.weight * cost.dt } else { 0.0 };
                prop_assert!((held.luu[(i, j)] - expected).abs() < 1e-12);
            }
        }
        let model = cost.model();
        let tool = |q: &[f64]| {
            let mut d = wam_model::Data::new(model);
            wam_model::forward_kinematics(model, &mut d, q);
            d.tool_position()
        };
        let jp = joint_jacobian(&x, h, tool);
        for i in 0..7 {
            for j in 0..7 {
                let gn = 2.0 * w * cost.dt * (0..3).map(|r| jp[r][i] * jp[r][j]).sum::<f64>();
                let added = held.lxx[(i, j)] - without.lxx[(i, j)];
                prop_assert!((added - gn).abs() < 1e-4 * (1.0 + gn.abs()), "({}, {}): {} vs {}", i, j, added, gn);
            }
        }
    }

    /// A via point's term at its knot (with the problem's knot offset of a
    /// re-plan): the value is the cost's plus w |r − r_via|² (not × dt), the
    /// gradient matches central differences, and the term adds Gauss–Newton's
    /// 2 w JₚᵀJₚ to the joint-angle block; at other knots it adds nothing.
    #[test]
    fn via_point_derivatives_match_central_differences((x, u, k) in state_near_limits(), offset in 0usize..3) {
        let task = full_task();
        let plain = task.cost();
        let mut cost = plain.clone();
        let w = 2e4;
        let target = [0.45, -0.1, 0.35];
        cost.knot_offset = offset;
        let mut plain = plain;
        plain.knot_offset = offset;
        cost.via_points = vec![ofc_costs::ViaTerm {
            knot: k + offset,
            position: ofc_costs::terms::TargetPosition { weight: w, target },
            orientation: None,
            velocity: None,
        }];
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        let with = checked_running_gradient(&cost, &x, &u, k, h)?;
        let without = checked_running_gradient(&plain, &x, &u, k, h)?;
        let model = cost.model();
        let tool = |q: &[f64]| {
            let mut d = wam_model::Data::new(model);
            wam_model::forward_kinematics(model, &mut d, q);
            d.tool_position()
        };
        let p = tool(&x[..7]);
        let term = w * (0..3).map(|r| (p[r] - target[r]).powi(2)).sum::<f64>();
        let mut ws = cost.workspace();
        let (a, b) = (cost.running(&mut ws, k, &x, &u), plain.running(&mut ws, k, &x, &u));
        prop_assert!((a - b - term).abs() < 1e-9 * (1.0 + term));
        let jp = joint_jacobian(&x, h, tool);
        for i in 0..7 {
            for j in 0..7 {
                let gn = 2.0 * w * (0..3).map(|r| jp[r][i] * jp[r][j]).sum::<f64>();
                let added = with.lxx[(i, j)] - without.lxx[(i, j)];
                prop_assert!((added - gn).abs() < 1e-4 * (1.0 + gn.abs()), "({}, {}): {} vs {}", i, j, added, gn);
            }
        }
        // One knot later the term is off.
        cost.via_points[0].knot += 1;
        prop_assert_eq!(cost.running(&mut ws, k, &x, &u), plain.running(&mut ws, k, &x, &u));
    }

    /// A throw's term at its release knot: the value is the cost's plus
    /// w |l_xy − l_tar|² (not × dt), the gradient matches central differences,
    /// and the term adds Gauss–Newton's 2 w GᵀG to the state block, G the
    /// landing's derivative along x = (q, q̇) from central differences of the
    /// ballistic landing map; one knot later it adds nothing.
    #[test]
    fn throw_derivatives_match_central_differences((x, u, k) in state_near_limits()) {
        let task = full_task();
        let plain = task.cost();
        let mut cost = plain.clone();
        // Small: flights of 10 m/s land metres away, and central differences
        // of a large cost lose digits.
        let w = 10.0;
        let landing = ofc_costs::throw::ThrowLanding { weight: w, target: [1.5, 0.2, -0.1], gravity: 9.81 };
        cost.throw = Some(ofc_costs::ThrowTerm { knot: k, landing: landing.clone() });
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        let with = checked_running_gradient(&cost, &x, &u, k, h)?;
        let without = checked_running_gradient(&plain, &x, &u, k, h)?;
        let model = cost.model();
        let residual = |x: &[f64]| {
            let mut d = wam_model::Data::new(model);
            let mut jac = vec![0.0; 42];
            wam_model::tool_jacobian(model, &mut d, &x[..7], &mut jac);
            let v = ofc_costs::terms::tool_velocity(&jac, &x[7..]);
            landing.residual(d.tool_position(), v).0
        };
        let e = residual(&x);
        let mut ws = cost.workspace();
        let (a, b) = (cost.running(&mut ws, k, &x, &u), plain.running(&mut ws, k, &x, &u));
        let term = w * (e[0] * e[0] + e[1] * e[1]);
        prop_assert!((a - b - term).abs() < 1e-9 * (1.0 + term));
        let g: Vec<[f64; 2]> = (0..14)
            .map(|j| {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += h;
                xm[j] -= h;
                let (ep, em) = (residual(&xp), residual(&xm));
                [(ep[0] - em[0]) / (2.0 * h), (ep[1] - em[1]) / (2.0 * h)]
            })
            .collect();
        for i in 0..14 {
            for j in 0..14 {
                let gn = 2.0 * w * (g[i][0] * g[j][0] + g[i][1] * g[j][1]);
                let added = with.lxx[(i, j)] - without.lxx[(i, j)];
                prop_assert!((added - gn).abs() < 1e-4 * (1.0 + gn.abs()), "({}, {}): {} vs {}", i, j, added, gn);
            }
        }
        cost.throw.as_mut().unwrap().knot += 1;
        prop_assert_eq!(cost.running(&mut ws, k, &x, &u), plain.running(&mut ws, k, &x, &u));
    }

    /// Obstacles: each pair's clearance gradient (through the point Jacobian
    /// of a sphere on its link) against central differences of the clearance,
    /// the hard-limit constraints' rows against them, and the paper-mode
    /// barrier's gradient through the whole running cost.
    #[test]
    fn obstacle_clearance_derivatives_match_central_differences((x, u, k) in state_near_limits()) {
        let task = full_task();
        let model = task.model.clone();
        let spheres = ofc_costs::collision::Collisions::default_spheres(&model, 0.06);
        let obstacles = vec![
            ofc_costs::collision::Obstacle { center: [0.3, 0.1, 0.4], radius: 0.1 },
            ofc_costs::collision::Obstacle { center: [-0.2, -0.3, 0.8], radius: 0.05 },
        ];
        let col = ofc_costs::collision::Collisions::new(model.clone(), &spheres, obstacles, 0.02);
        let (m, n) = (col.pairs(), 7);
        let mut ws = col.new_workspace();
        let (mut c, mut g) = (vec![0.0; m], vec![0.0; m * n]);
        col.clearances(&mut ws, &x[..n], &mut c, Some(&mut g));
        let h = 1e-6;
        for j in 0..n {
            let (mut qp, mut qm) = (x[..n].to_vec(), x[..n].to_vec());
            qp[j] += h;
            qm[j] -= h;
            let (mut cp, mut cm) = (vec![0.0; m], vec![0.0; m]);
            col.clearances(&mut ws, &qp, &mut cp, None);
            col.clearances(&mut ws, &qm, &mut cm, None);
            for r in 0..m {
                let fd = (cp[r] - cm[r]) / (2.0 * h);
                prop_assert!((fd - g[r * n + j]).abs() < 1e-6, "pair {} joint {}: {} vs {}", r, j, g[r * n + j], fd);
            }
        }
        // The constraint rows: margin − d, −∇d in q, 0 in q̇ and u.
        let limits = ilqg::StateBox::new(14, &[0, 9], &[-1.0, -2.0], &[1.0, 2.0]).unwrap();
        let tc = ofc_costs::collision::TaskConstraints {
            limits: limits.clone(),
            collisions: Some(col.clone()),
            via: None,
        };
        use ilqg::Constraints;
        let kk = k.max(1);
        let len = tc.len(kk);
        let nb = limits.len(kk);
        prop_assert_eq!(len, nb + m);
        let mut cws = tc.workspace();
        let (mut cc, mut cx, mut cu) = (vec![0.0; len], ilqg::faer::Mat::<f64>::zeros(len, 14), ilqg::faer::Mat::<f64>::zeros(len, 7));
        tc.jacobians(&mut cws, kk, &x, &u, &mut cc, cx.as_mut(), cu.as_mut());
        for r in 0..m {
            prop_assert!((cc[nb + r] - (0.02 - c[r])).abs() < 1e-15);
            for j in 0..14 {
                let expected = if j < n { -g[r * n + j] } else { 0.0 };
                prop_assert_eq!(cx[(nb + r, j)], expected);
            }
            for j in 0..7 {
                prop_assert_eq!(cu[(nb + r, j)], 0.0);
            }
        }
        prop_assert_eq!(tc.len(0), 0);
        // The barrier under the paper's limits, through the running cost.
        let mut cost = task.cost();
        cost.obstacle_barrier = Some(ofc_costs::collision::ObstacleBarrier { weight: 1e3, collisions: col });
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        checked_running_gradient(&cost, &x, &u, k, h)?;
    }

    /// A hit's terminal term: ∂(Jₚ q̇)/∂q (the analytic formula of
    /// `tool_velocity_q_derivative`) against central differences of the tool
    /// velocity, on the WAM7 and on the Panda (a tree with frozen fingers); the
    /// terminal gradient with the term against central differences of the
    /// terminal cost; the term's Gauss–Newton block 2 w JᵀJ in (q, q̇).
    #[test]
    fn hit_velocity_derivatives_match_central_differences((x, _u, _k) in state_near_limits()) {
        let task = full_task();
        for model in [task.model.as_ref(), &panda()] {
            let n = model.nq();
            let (q, qd) = (&x[..n], &x[7..7 + n]);
            let mut data = wam_model::Data::new(model);
            let mut jac = vec![0.0; 6 * n];
            let velocity = |qq: &[f64], data: &mut wam_model::Data, jac: &mut Vec<f64>| {
                wam_model::tool_jacobian(model, data, qq, jac);
                ofc_costs::terms::tool_velocity(jac, qd)
            };
            wam_model::tool_jacobian(model, &mut data, q, &mut jac);
            let mut dv = vec![0.0; 3 * n];
            ofc_costs::terms::tool_velocity_q_derivative(&jac, qd, &mut dv);
            let h = 1e-6;
            for j in 0..n {
                let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
                qp[j] += h;
                qm[j] -= h;
                let (vp, vm) = (velocity(&qp, &mut data, &mut jac), velocity(&qm, &mut data, &mut jac));
                for r in 0..3 {
                    let fd = (vp[r] - vm[r]) / (2.0 * h);
                    let an = dv[3 * j + r];
                    prop_assert!((fd - an).abs() < 1e-6 * (1.0 + an.abs()), "n = {}: dv{}/dq{}: {} vs {}", n, r, j, an, fd);
                }
            }
        }
        let mut cost = task.cost();
        cost.target_velocity = Some(ofc_costs::terms::TargetVelocity { weight: 3e3, velocity: [1.5, 0.2, -0.3] });
        let h = 1e-6;
        let lxx = checked_terminal_gradient(&cost, &x, h)?;
        let mut ws = cost.workspace();
        let mut plain = task.cost();
        plain.target_velocity = None;
        let mut lx0 = vec![0.0; 14];
        let mut lxx0 = Mat::<f64>::zeros(14, 14);
        plain.terminal_derivatives(&mut ws, &x, &mut lx0, lxx0.as_mut());
        // The added block is symmetric positive semi-definite: 2 w JᵀJ.
        for a in 0..14 {
            for b in 0..14 {
                let (ab, ba) = (lxx[(a, b)] - lxx0[(a, b)], lxx[(b, a)] - lxx0[(b, a)]);
                prop_assert!((ab - ba).abs() < 1e-9 * (1.0 + ab.abs()));
            }
            prop_assert!(lxx[(a, a)] - lxx0[(a, a)] >= -1e-12);
        }
    }

    #[test]
    fn running_cost_derivatives_match_central_differences((x, u, k) in state_near_limits()) {
        let task = full_task();
        let cost = task.cost();
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        // The value and gradient (against differences of the value), then the
        // Hessian against differences of the gradient.
        let d = checked_running_gradient(&cost, &x, &u, k, h)?;
        let grad = |xx: &[f64], uu: &[f64]| {
            let (g, _) = running_derivatives(&cost, xx, uu, k);
            let mut gx = g.lx;
            gx.extend(g.lu);
            gx
        };
        for j in 0..21 {
            let (mut xp, mut up, mut xm, mut um) = (x.clone(), u.clone(), x.clone(), u.clone());
            if j < 14 { xp[j] += h; xm[j] -= h; } else { up[j - 14] += h; um[j - 14] -= h; }
            let (gp, gm) = (grad(&xp, &up), grad(&xm, &um));
            for i in 0..21 {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                let an = match (i < 14, j < 14) {
                    (true, true) => d.lxx[(i, j)],
                    (false, false) => d.luu[(i - 14, j - 14)],
                    (false, true) => d.lux[(i - 14, j)],
                    (true, false) => d.lux[(j - 14, i)],
                };
                prop_assert!((fd - an).abs() < 1e-5 * (1.0 + an.abs()), "hessian ({}, {}): {} vs {}", i, j, an, fd);
            }
        }
    }

    #[test]
    fn terminal_cost_gradient_and_gauss_newton_hessian((x, _u, _k) in state_near_limits()) {
        let task = full_task();
        let cost = task.cost();
        let h = 1e-6;
        let lxx = checked_terminal_gradient(&cost, &x, h)?;
        // Gauss–Newton: lqq = 2 w_p JₚᵀJₚ + 2 w_o J_eᵀJ_e with J from differences of the residuals.
        let model = cost.model();
        let residual = |q: &[f64]| {
            let mut d = wam_model::Data::new(model);
            wam_model::forward_kinematics(model, &mut d, q);
            let t = cost.target_position.as_ref().unwrap();
            let p = d.tool_position();
            let e = cost.target_orientation.as_ref().unwrap().error(&d.tool_rotation());
            [p[0] - t.target[0], p[1] - t.target[1], p[2] - t.target[2], e[0], e[1], e[2]]
        };
        let jr = joint_jacobian(&x, h, residual);
        let (wp, wo) = (cost.target_position.as_ref().unwrap().weight, cost.target_orientation.as_ref().unwrap().weight);
        for i in 0..7 {
            for j in 0..7 {
                let gn: f64 = (0..3).map(|r| 2.0 * wp * jr[r][i] * jr[r][j]).sum::<f64>()
                    + (3..6).map(|r| 2.0 * wo * jr[r][i] * jr[r][j]).sum::<f64>();
                prop_assert!((gn - lxx[(i, j)]).abs() < 1e-4 * (1.0 + gn.abs()), "GN ({}, {}): {} vs {}", i, j, lxx[(i, j)], gn);
            }
        }
    }

    /// A via point's term is the terminal target's, moved to its knot (issue
    /// #25's "a via point at the final time equals the terminal target";
    /// `[[via]] t` must lie strictly inside the horizon, so the two terms are
    /// compared at the same state): with the target's weight and point, the
    /// via point adds at its knot what the target adds at K, in the value,
    /// the gradient and the Gauss–Newton block, to rounding.
    #[test]
    fn a_via_term_is_the_terminal_target_term_at_its_knot((x, u, k) in state_near_limits()) {
        let task = full_task();
        let plain = task.cost();
        let target = plain.target_position.clone().expect("a position target");
        let mut via = plain.clone();
        via.via_points = vec![ofc_costs::ViaTerm {
            knot: k,
            position: target.clone(),
            orientation: None,
            velocity: None,
        }];
        let (with, v1) = running_derivatives(&via, &x, &u, k);
        let (without, v0) = running_derivatives(&plain, &x, &u, k);
        // The terminal cost with the target alone, and with nothing.
        let mut only = plain.clone();
        only.final_velocity.weight = 0.0;
        only.target_orientation = None;
        only.target_velocity = None;
        only.final_knot_in_running_sum = false;
        let mut nothing = only.clone();
        nothing.target_position = None;
        let mut ws = only.workspace();
        let (mut lx, mut lxx) = (vec![0.0; 14], Mat::<f64>::zeros(14, 14));
        let t1 = only.terminal_derivatives(&mut ws, &x, &mut lx, lxx.as_mut());
        let (mut lx0, mut lxx0) = (vec![0.0; 14], Mat::<f64>::zeros(14, 14));
        let t0 = nothing.terminal_derivatives(&mut ws, &x, &mut lx0, lxx0.as_mut());
        prop_assert_eq!(t0, 0.0);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
        prop_assert!(close(v1 - v0, t1), "value {} vs {}", v1 - v0, t1);
        for i in 0..14 {
            prop_assert!(close(with.lx[i] - without.lx[i], lx[i]), "lx[{}]", i);
            for j in 0..14 {
                let added = with.lxx[(i, j)] - without.lxx[(i, j)];
                prop_assert!(close(added, lxx[(i, j)]), "lxx[({}, {})]: {} vs {}", i, j, added, lxx[(i, j)]);
            }
        }
    }

    /// A via point with a velocity (`[[via]] velocity`, a hit on the way):
    /// at its knot the value is the cost's plus w_p |r − r_via|² +
    /// w_v |Jₚ q̇ − v_via|² (not × dt), the gradient in (q, q̇) matches central
    /// differences, and the term adds the Gauss–Newton 2 w_v GᵀG (G = ∂v/∂x,
    /// by differences of the tool velocity) to the state block beside the
    /// position's 2 w_p JₚᵀJₚ.
    #[test]
    fn via_velocity_derivatives_match_central_differences((x, u, k) in state_near_limits()) {
        let task = full_task();
        let plain = task.cost();
        let mut cost = plain.clone();
        let (w, wv) = (2e4, 3e3);
        let target = [0.45, -0.1, 0.35];
        let velocity = [1.5, 0.2, -0.3];
        cost.via_points = vec![ofc_costs::ViaTerm {
            knot: k,
            position: ofc_costs::terms::TargetPosition { weight: w, target },
            orientation: None,
            velocity: Some(ofc_costs::terms::TargetVelocity { weight: wv, velocity }),
        }];
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        let with = checked_running_gradient(&cost, &x, &u, k, h)?;
        let without = checked_running_gradient(&plain, &x, &u, k, h)?;
        let model = cost.model();
        // The tool position and velocity at a state.
        let tool = |xs: &[f64]| {
            let mut d = wam_model::Data::new(model);
            let mut jac = vec![0.0; 42];
            wam_model::tool_jacobian(model, &mut d, &xs[..7], &mut jac);
            (d.tool_position(), ofc_costs::terms::tool_velocity(&jac, &xs[7..]))
        };
        let (p, v) = tool(&x);
        let term = w * (0..3).map(|r| (p[r] - target[r]).powi(2)).sum::<f64>()
            + wv * (0..3).map(|r| (v[r] - velocity[r]).powi(2)).sum::<f64>();
        let mut ws = cost.workspace();
        let (a, b) = (cost.running(&mut ws, k, &x, &u), plain.running(&mut ws, k, &x, &u));
        prop_assert!((a - b - term).abs() < 1e-9 * (1.0 + term), "{} vs {}", a - b, term);
        // G = ∂(r, v)/∂x by central differences.
        let mut g = [[[0.0; 14]; 3]; 2];
        for j in 0..14 {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[j] += h;
            xm[j] -= h;
            let ((pp, vp), (pm, vm)) = (tool(&xp), tool(&xm));
            for r in 0..3 {
                g[0][r][j] = (pp[r] - pm[r]) / (2.0 * h);
                g[1][r][j] = (vp[r] - vm[r]) / (2.0 * h);
            }
        }
        for i in 0..14 {
            for j in 0..14 {
                let gn = (0..3)
                    .map(|r| 2.0 * w * g[0][r][i] * g[0][r][j] + 2.0 * wv * g[1][r][i] * g[1][r][j])
                    .sum::<f64>();
                let added = with.lxx[(i, j)] - without.lxx[(i, j)];
                prop_assert!((added - gn).abs() < 1e-4 * (1.0 + gn.abs()), "({}, {}): {} vs {}", i, j, added, gn);
            }
        }
    }

    /// A via point given as a pose (`[[via]] pose`): its orientation term at
    /// its knot matches central differences in the gradient and adds the
    /// Gauss–Newton 2 w JₚᵀJₚ + 2 w_o J_eᵀJ_e to the joint-angle block, as
    /// the target's pose does at K.
    #[test]
    fn via_pose_derivatives_match_central_differences((x, u, k) in state_near_limits()) {
        let task = full_task();
        let plain = task.cost();
        let mut cost = plain.clone();
        let (w, wo) = (2e4, 40.0);
        let target = [0.45, -0.1, 0.35];
        let rotation = plain.target_orientation.as_ref().unwrap().rotation;
        let orientation = TargetOrientation { weight: wo, rotation };
        cost.via_points = vec![ofc_costs::ViaTerm {
            knot: k,
            position: ofc_costs::terms::TargetPosition { weight: w, target },
            orientation: Some(orientation.clone()),
            velocity: None,
        }];
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        let model = cost.model();
        let angle = {
            let mut d = wam_model::Data::new(model);
            wam_model::forward_kinematics(model, &mut d, &x[..7]);
            let e = orientation.error(&d.tool_rotation());
            (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
        };
        // At a half turn log(R_viaᵀ R) has two values: no derivative there.
        prop_assume!(angle < 3.0);
        let with = checked_running_gradient(&cost, &x, &u, k, h)?;
        let without = checked_running_gradient(&plain, &x, &u, k, h)?;
        let residual = |q: &[f64]| {
            let mut d = wam_model::Data::new(model);
            wam_model::forward_kinematics(model, &mut d, q);
            let (p, e) = (d.tool_position(), orientation.error(&d.tool_rotation()));
            [p[0] - target[0], p[1] - target[1], p[2] - target[2], e[0], e[1], e[2]]
        };
        let jr = joint_jacobian(&x, h, residual);
        for i in 0..7 {
            for j in 0..7 {
                let gn: f64 = (0..3).map(|r| 2.0 * w * jr[r][i] * jr[r][j]).sum::<f64>()
                    + (3..6).map(|r| 2.0 * wo * jr[r][i] * jr[r][j]).sum::<f64>();
                let added = with.lxx[(i, j)] - without.lxx[(i, j)];
                prop_assert!((added - gn).abs() < 1e-4 * (1.0 + gn.abs()), "({}, {}): {} vs {}", i, j, added, gn);
            }
        }
    }

    #[test]
    fn barriers_are_exactly_zero_strictly_inside_the_limits(f in prop::collection::vec(0.001..0.999f64, 7)) {
        let b = LimitBarrier { weight: 1e6, lower: vec![-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0], upper: vec![2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0] };
        let v: Vec<f64> = (0..7).map(|i| b.lower[i] + f[i] * (b.upper[i] - b.lower[i])).collect();
        prop_assert_eq!(b.value(&v), 0.0);
        let mut g = vec![0.0; 7];
        let mut hh = Mat::<f64>::zeros(7, 7);
        b.add_derivatives(&v, &mut g, hh.as_mut());
        prop_assert!(g.iter().all(|x| *x == 0.0));
        prop_assert!((0..7).all(|i| (0..7).all(|j| hh[(i, j)] == 0.0)));
        prop_assert_eq!(b.violation(&v), 0.0);
    }
}

#[test]
fn orientation_error_is_zero_at_the_target_and_the_angle_of_known_rotations() {
    let target: Mat3 = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
    let term = TargetOrientation {
        weight: 2.0,
        rotation: target,
    };
    assert_eq!(term.value(&target), 0.0);
    for (axis, angle) in [
        ([0.0, 0.0, 1.0], 0.3),
        ([1.0, 0.0, 0.0], -1.2),
        ([0.0, 0.6, 0.8], 2.5),
    ] {
        // R = R_tar · Rot(axis, angle): the error vector is angle·axis (in the tool frame)
        let d = axis_angle(axis, angle);
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| target[i][k] * d[k][j]).sum();
            }
        }
        let e = term.error(&r);
        for i in 0..3 {
            assert!((e[i] - angle * axis[i]).abs() < 1e-12, "{e:?}");
        }
        assert!((term.value(&r) - 2.0 * angle * angle).abs() < 1e-12);
        let back = log_so3(&transpose_mul(&target, &r));
        assert!((back[0] - e[0]).abs() < 1e-15);
    }
    // yaw/pitch/roll of a pure yaw error
    let yaw = axis_angle([0.0, 0.0, 1.0], 0.01);
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| target[i][k] * yaw[k][j]).sum();
        }
    }
    let ypr = ofc_costs::orientation::orientation_error_ypr(&target, &r);
    assert!((ypr[0] - 0.01).abs() < 1e-12 && ypr[1].abs() < 1e-12 && ypr[2].abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn final_knot_terms_add_their_gradient((x, _u, _k) in state_near_limits()) {
        let task = full_task();
        let mut cost = task.cost();
        cost.final_knot_in_running_sum = true;
        let h = 1e-6;
        prop_assume!(!near_kink(&cost, &x, 10.0 * h));
        checked_terminal_gradient(&cost, &x, h)?;
    }
}
