//! `ofc solve`: one task, its iteration table, the policy file and the plan's
//! figure; a plan unfit to run is not written without the flag that accepts it.

use std::path::PathBuf;

use experiments::console::{num, warn};
use experiments::{ExperimentError, Outputs};
use ofc_costs::{LimitKind, PlanIssue, ReachResult, Task};

use crate::say;

/// `ofc solve`.
#[derive(clap::Args)]
pub struct Args {
    /// The task file (TOML).
    task: PathBuf,
    /// Where to write the policy (ofc-policy/2 JSON); `-` for standard output.
    #[arg(short, long)]
    output: PathBuf,
    /// Also draw the plan (joint angles with their limits, velocities, torques,
    /// feedback gains; the tool path for via points, hits, throws, obstacles)
    /// into this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Overwrite existing output files (regular files only).
    #[arg(long)]
    force: bool,
    /// Do not print the iteration table.
    #[arg(long)]
    quiet: bool,
    /// Keep the plan of a solve that converged but is unfit to run (farther
    /// from the target than `[target] tolerance`, an orientation off, torque
    /// limits that cannot hold the arm at q0, a singular mass matrix).
    #[arg(long)]
    allow_far: bool,
    /// Keep the plan of a solve that stopped before converging (its last
    /// accepted iterate). A diverged solve has no plan to keep.
    #[arg(long)]
    force_partial: bool,
    /// Also write the solve's statistics as JSON: status, iterations,
    /// times, cost, the KKT residuals and the time to quality.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Warm-start from an initialisation library (`ofc library build`): of
    /// its `--candidates` entries nearest the task, the one whose rollout
    /// costs least here.
    #[arg(long)]
    library: Option<PathBuf>,
    /// Entries of the library screened by their rollout cost.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(1..=1000))]
    candidates: u64,
}

/// Time to quality: the cost within this of its final value…
const QUALITY_COST: f64 = 1e-3;
/// …and every limit within this (rad, rad/s; the suite's angle tolerance).
const QUALITY_VIOLATION: f64 = 1e-4;

/// What `ofc solve --json` writes.
#[derive(serde::Serialize)]
struct SolveStats<'a> {
    task: String,
    solver: String,
    status: ilqg::Status,
    iterations: usize,
    /// Multiplier and penalty updates (hard limits).
    updates: usize,
    /// The coarse first stage (`[solver] coarse_steps`), if any: its knots,
    /// iterations (not in `iterations`) and time (in `time_ms`).
    coarse: Option<ofc_costs::CoarseStage>,
    time_ms: f64,
    cost: f64,
    tool_error_mm: f64,
    /// |r(q_k) − r_via| at each via point (mm).
    via_errors_mm: &'a [f64],
    /// The angle of R_viaᵀ R(q_k) at each via point given as a pose (rad;
    /// null for a position).
    #[serde(skip_serializing_if = "experiments::measures::none_per_via")]
    via_orientation_errors_rad: &'a [Option<f64>],
    /// The tool velocity at each via point given a velocity, and its error
    /// (null for the others).
    #[serde(skip_serializing_if = "experiments::measures::none_per_via")]
    via_hits: &'a [Option<ofc_costs::HitError>],
    /// A hit's tool velocity at T and its error.
    hit: Option<ofc_costs::HitError>,
    /// A throw's release state, its landing and the landing's error.
    #[serde(skip_serializing_if = "Option::is_none")]
    throw: Option<ofc_costs::ThrowError>,
    /// With obstacles: the smallest clearance along the plan.
    #[serde(skip_serializing_if = "Option::is_none")]
    clearance: Option<ofc_costs::Clearance>,
    /// With obstacles: the arm's collision spheres as the solve used them
    /// (given or derived from the URDF), for a replay on another model
    /// (tools/replay_pinocchio.py --solve-json).
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    collision_spheres: &'a [ofc_costs::collision::CollisionSphere],
    /// With obstacles: the obstacles.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    obstacles: &'a [ofc_costs::collision::Obstacle],
    max_position_violation: f64,
    max_velocity_violation: f64,
    /// The KKT residuals of the last iteration's nominal.
    kkt: Option<ilqg::KktResiduals>,
    /// When the cost was first within 0.1 % of its final value with every
    /// limit within 1e-4 (None: never).
    time_to_quality: Option<ilqg::TimeToQuality>,
    per_iteration: &'a [ilqg::IterStats],
}

pub fn solve(a: Args) -> Result<(), ExperimentError> {
    let to_stdout = a.output.as_os_str() == "-";
    let mut outputs = Outputs::new();
    if !to_stdout {
        outputs.add(&a.output, "policy")?;
    }
    if let Some(p) = &a.plot {
        outputs.add(p, "plot")?;
    }
    if let Some(p) = &a.json {
        outputs.add(p, "solve statistics")?;
    }
    outputs.check(a.force)?;
    let t = Task::from_toml_file(&a.task)?;
    if !t.model.frozen_joints.is_empty() {
        experiments::console::note(format_args!(
            "note: {} frozen at 0: moving joints off the chain from {} to {}, planned as fixed mass",
            t.model.frozen_joints.join(", "),
            t.model.base_link,
            t.model.tip_link
        ));
    }
    warn_unstable_integration(&t);
    if t.target_rotation.is_some() && t.nq() < 6 {
        warn(format_args!(
            "the arm has {} joints: a pose target constrains 6 coordinates, which it may not reach together",
            t.nq()
        ));
    }
    let guess = match &a.library {
        Some(lib) => Some(crate::library::warm_start(lib, &t, a.candidates as usize)?),
        // A cold start: with the task's coarse stage, if it has one.
        None => None,
    };
    let mut recorder = ilqg::Recorder::default();
    let r = if a.quiet {
        t.solve_with(guess.as_deref(), &mut recorder)
    } else {
        experiments::console::note(format_args!("{}", t.solver_description()));
        if let (Some(n), None) = (t.config.coarse_steps(), &guess) {
            experiments::console::note(format_args!(
                "coarse to fine: first solved at K = {n} knots ([solver] coarse_steps; not in the table), then refined at K = {} from that plan",
                t.steps
            ));
        }
        if t.solves_in_two_stages() {
            experiments::console::note(format_args!(
                "[noise] start = \"plan\": the task is solved without its noise terms, then the plan refined with them (the table numbers the refinement from 1 again)"
            ));
        }
        let mut both = (recorder, ilqg::TablePrinter::stderr());
        let r = t.solve_with(guess.as_deref(), &mut both);
        recorder = both.0;
        r
    };
    let quality = recorder.time_to_quality(
        QUALITY_COST,
        QUALITY_VIOLATION,
        r.solution.constraint_violation,
    );
    // The summary goes to standard error when the policy goes to standard output.
    let summary = summary(&a.task, &t, &r, quality);
    if to_stdout {
        experiments::console::note(format_args!("{summary}"));
    } else {
        say!("{summary}");
    }
    warn_limit_violations(&t, &r.limit_violations);
    check_issues(&t, &r, a.allow_far, a.force_partial)?;
    let json = experiments::policy_file(&t, &r.policy).to_json();
    if to_stdout {
        say!("{json}");
    } else {
        experiments::write_new(&a.output, &json, a.force)?;
        say!("wrote {}", a.output.display());
    }
    if let Some(path) = &a.json {
        let stats = SolveStats {
            task: a.task.display().to_string(),
            solver: t.solver_description(),
            status: r.solution.status,
            iterations: r.solution.iterations,
            updates: r.solution.outer_iterations,
            coarse: r.coarse,
            time_ms: 1e3 * r.solution.timings.total_s,
            cost: r.cost.total,
            tool_error_mm: r.error_mm,
            via_errors_mm: &r.via_errors_mm,
            via_orientation_errors_rad: &r.via_orientation_errors_rad,
            via_hits: &r.via_hits,
            hit: r.hit,
            throw: r.throw,
            clearance: r.clearance,
            collision_spheres: t.collisions.as_ref().map_or(&[], |c| c.spheres()),
            obstacles: t.collisions.as_ref().map_or(&[], |c| c.obstacles()),
            max_position_violation: r.max_position_violation,
            max_velocity_violation: r.max_velocity_violation,
            kkt: recorder.iterations.last().and_then(|s| s.kkt),
            time_to_quality: quality,
            per_iteration: &recorder.iterations,
        };
        let text = serde_json::to_string_pretty(&stats).unwrap_or_default();
        experiments::write_new(path, &text, a.force)?;
        if to_stdout {
            experiments::console::note(format_args!("wrote {}", path.display()));
        } else {
            say!("wrote {}", path.display());
        }
    }
    if let Some(plot) = &a.plot {
        experiments::write_new(plot, &experiments::figures::plan_figure(&t, &r), a.force)?;
        if to_stdout {
            experiments::console::note(format_args!("wrote {}", plot.display()));
        } else {
            say!("wrote {}", plot.display());
        }
    }
    Ok(())
}

fn summary(
    path: &std::path::Path,
    t: &Task,
    r: &ReachResult,
    quality: Option<ilqg::TimeToQuality>,
) -> String {
    let s = &r.solution;
    let orientation = r
        .orientation_error_rad
        .map(|e| {
            let [y, p, rl] = r.orientation_error_ypr.unwrap_or([f64::NAN; 3]);
            format!(
                "; orientation error {} rad (yaw/pitch/roll {} / {} / {})",
                num(e, 4),
                num(y.abs(), 4),
                num(p.abs(), 4),
                num(rl.abs(), 4)
            )
        })
        .unwrap_or_default();
    let unit = if t
        .model
        .joints
        .iter()
        .all(|j| j.kind == wam_model::JointKind::Revolute)
    {
        "rad"
    } else {
        "rad or m"
    };
    let quality = match quality {
        Some(q) => format!(
            "; within {} % of its final cost and {} of the limits after {} iterations ({} ms)",
            100.0 * QUALITY_COST,
            QUALITY_VIOLATION,
            q.iterations,
            num(1e3 * q.seconds, 0)
        ),
        None => String::new(),
    };
    let via = if r.via_errors_mm.is_empty() {
        String::new()
    } else {
        let each: Vec<String> = t
            .via_points
            .iter()
            .zip(&r.via_errors_mm)
            .zip(&r.via_orientation_errors_rad)
            .zip(&r.via_hits)
            .map(|(((v, e), o), h)| {
                let turned = o.map_or(String::new(), |o| format!(" and {} rad", num(o, 3)));
                let hit = h.map_or(String::new(), |h| {
                    format!(
                        " and {} m/s ({} rad) off its velocity",
                        num(h.error, 3),
                        num(h.angle, 3)
                    )
                });
                format!(
                    "{} mm{turned}{hit} at {} s",
                    num(*e, 3),
                    num(v.knot as f64 * t.dt, 3)
                )
            })
            .collect();
        format!("; via points {}", each.join(", "))
    };
    let hit = r
        .hit
        .map(|h| {
            format!(
                "; tool velocity at T ({}, {}, {}) m/s, {} m/s from the hit's ({} rad)",
                num(h.velocity[0], 3),
                num(h.velocity[1], 3),
                num(h.velocity[2], 3),
                num(h.error, 3),
                num(h.angle, 3)
            )
        })
        .unwrap_or_default();
    let throw = r.throw.map(|e| throw_summary(&e)).unwrap_or_default();
    let clearance = r
        .clearance
        .map(|c| {
            format!(
                "; smallest obstacle clearance {} mm (sphere {} on {}, knot {})",
                num(c.smallest_mm, 2),
                c.sphere,
                t.collisions
                    .as_ref()
                    .map_or("", |col| col.spheres()[c.sphere].link.as_str()),
                c.knot
            )
        })
        .unwrap_or_default();
    let coarse = r
        .coarse
        .map(|c| {
            format!(
                " (after a coarse stage of {} iterations at K = {}, {} ms)",
                c.iterations,
                c.steps,
                num(1e3 * c.time_s, 0)
            )
        })
        .unwrap_or_default();
    format!(
        "{}: {:?} after {} iterations{coarse} in {} ms; cost {}; tool error {} mm{orientation}{hit}{throw}{via}{clearance}; max joint-limit violation {} {unit}, {} {unit}/s{quality}",
        path.display(),
        s.status,
        s.iterations,
        num(1e3 * s.timings.total_s, 0),
        num(r.cost.total, 6),
        num(r.error_mm, 3),
        num(r.max_position_violation, 4),
        num(r.max_velocity_violation, 4)
    )
}

/// Warns of every issue; refuses the plan unless its flag accepts it.
fn check_issues(
    t: &Task,
    r: &ReachResult,
    allow_far: bool,
    force_partial: bool,
) -> Result<(), ExperimentError> {
    if r.solution.status == ilqg::Status::NonFinite {
        return Err(ExperimentError::Invalid {
            what: "solve".into(),
            message: format!(
                "diverged: the dynamics or the cost became NaN or infinite after {} iterations; \
                 no policy written (check the task's torques, weights and model; a smaller dt helps an explicit integrator)",
                r.solution.iterations
            ),
        });
    }
    let (mut partial, mut far) = (vec![], vec![]);
    for issue in &r.issues {
        warn(format_args!("{issue}{}", advice(t, r, issue)));
        if issue.is_partial() {
            partial.push(issue);
        } else {
            far.push(issue);
        }
    }
    if !partial.is_empty() && !force_partial {
        return Err(ExperimentError::Unfit {
            message: format!(
                "{}: no policy written (pass --force-partial to keep the last accepted iterate)",
                partial[0]
            ),
        });
    }
    if !far.is_empty() && !allow_far {
        return Err(ExperimentError::Unfit {
            message: format!(
                "{}: no policy written (pass --allow-far to keep it)",
                far[0]
            ),
        });
    }
    Ok(())
}

/// The setting to change for an issue. A plan that ends off its target or
/// pose with joints at their limits is held back by those limits, not by the
/// horizon or the weights: the advice names them.
fn advice(t: &Task, r: &ReachResult, issue: &PlanIssue) -> String {
    if matches!(
        issue,
        PlanIssue::FarFromTarget { .. } | PlanIssue::OrientationOff { .. }
    ) {
        let bound = t.joints_at_limits(&r.solution.x(t.steps)[..t.nq()]);
        if !bound.is_empty() {
            return format!(
                "; at T {}: these limits hold the tool back, not the horizon or the weights \
                 (move the target, or change [start] q0 or the limits if the robot allows)",
                bound.join(", ")
            );
        }
    }
    static_advice(issue).to_string()
}

/// The setting to change for an issue, without looking at the plan.
fn static_advice(issue: &PlanIssue) -> &'static str {
    use ilqg::Status;
    match issue {
        PlanIssue::NotConverged { status, .. } => match status {
            Status::IterationLimit => "; raise [solver.settings] max_iterations",
            Status::TimeLimit => "; raise [solver.settings] time_limit_s",
            Status::RegularizationLimit => {
                "; Q_uu stayed indefinite up to [solver.settings] mu_max: check the cost's weights"
            }
            Status::LineSearchFailed => "; no step length decreased the cost any more",
            Status::ConstraintViolation => {
                "; a hard limit is still violated: the target may need a posture outside the limits \
                 (check [limits] margin and the target), or raise [solver.primal_dual] penalty_max \
                 ([solver.constraints] max_outer_iterations with constrained = \"outer-loop\")"
            }
            _ => "",
        },
        PlanIssue::FarFromTarget { .. } => {
            "; check that the target is reachable in [horizon] duration, or raise [weights] w_p"
        }
        PlanIssue::OrientationOff { .. } => {
            "; raise [weights] w_o, or check that the arm can reach this pose"
        }
        PlanIssue::CannotHoldGravity { .. } => "; raise [limits] u_max or change [start] q0",
        PlanIssue::SingularMassMatrix { .. } => {
            "; check the URDF's inertias (a moving link without mass)"
        }
        _ => "",
    }
}

/// One explicit step of dt on a light joint with a steep friction slope is
/// unstable at rest: the model oscillates where the arm stops, and the plan's
/// feedback gains push that joint instead of damping it. The advice names only
/// settings that are allowed: the implicit step (the default), and sub-steps
/// when at most [`ofc_costs::MAX_SUBSTEPS`] of them suffice.
fn warn_unstable_integration(t: &Task) {
    let needed = t.stable_substeps();
    if needed <= t.config.solver.substeps {
        return;
    }
    let stiff: Vec<String> = t
        .friction_stiffness()
        .iter()
        .enumerate()
        .filter(|(_, s)| **s >= t.stability_limit())
        .map(|(j, s)| format!("{} {s:.2}", t.model.joints[j].name))
        .collect();
    let or_substeps = if needed <= ofc_costs::MAX_SUBSTEPS {
        format!(" or [solver] substeps = {needed}")
    } else {
        String::new()
    };
    warn(format_args!(
        "{} sub-step(s) of {:?} at dt = {} s are unstable at rest for the friction of {} \
         (h·b'(0)/M at or above {}: the discrete model oscillates where the arm stops and the feedback \
         gains there push instead of damp); set [solver] integrator = \"implicit-euler\" (the default){or_substeps} \
         (docs/ofc-costs.md)",
        t.config.solver.substeps,
        t.config.solver.integrator,
        t.dt,
        stiff.join(", "),
        t.stability_limit()
    ));
}

/// With the paper's soft barriers (eq. 14) a converged plan may still leave
/// the limits, and the user should hear which joint, by how much and when.
/// Hard limits hold to the constrained solver's feasibility tolerance; beyond
/// it (a solve that did not meet them) the same warning names the joint.
fn warn_limit_violations(t: &Task, violations: &[ofc_costs::LimitViolation]) {
    let l = &t.limits;
    let hard = t.config.limits.mode == ofc_costs::LimitsMode::Hard;
    let tolerance = match t.config.solver.constrained {
        ofc_costs::ConstrainedSolverKind::PrimalDual => t.config.solver.primal_dual.tol_feasibility,
        ofc_costs::ConstrainedSolverKind::OuterLoop => {
            t.config.solver.constraints.constraint_tolerance
        }
    };
    for v in violations.iter().filter(|v| !hard || v.excess > tolerance) {
        let j = &t.model.joints[v.joint];
        let unit = if j.kind == wam_model::JointKind::Prismatic {
            "m"
        } else {
            "rad"
        };
        let (what, range, unit, key) = match v.kind {
            LimitKind::Position => (
                "position",
                format!("[{:.3}, {:.3}] {unit}", l.q_min[v.joint], l.q_max[v.joint]),
                unit.to_string(),
                "[weights] w_pb or [limits] position_margin",
            ),
            LimitKind::Velocity => (
                "velocity",
                format!("±{:.3} {unit}/s", l.qd_max[v.joint]),
                format!("{unit}/s"),
                "[weights] w_vb or [limits] velocity_margin",
            ),
        };
        let why = if hard {
            "a hard limit the solve did not meet: see its status".to_string()
        } else {
            format!("the limits are soft barriers, eq. 14; raise {key}, or set [limits] mode = \"hard\"")
        };
        warn(format_args!(
            "the plan leaves {}'s {what} limit {range} by {} {unit} at t = {:.3} s ({why})",
            j.name,
            num(v.excess, 4),
            v.knot as f64 * t.dt,
        ));
    }
}

/// "; release at … m/s, lands … mm from the landing point" for a throw.
fn throw_summary(e: &ofc_costs::ThrowError) -> String {
    let v = e.release_velocity;
    let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    match e.landing {
        Some(l) => format!(
            "; release at {} m/s, lands at ({}, {}) m after {} s, {} mm from the landing point",
            num(speed, 3),
            num(l.point[0], 3),
            num(l.point[1], 3),
            num(l.time, 3),
            num(e.error_mm, 1)
        ),
        None => format!(
            "; release at {} m/s, never comes down to the landing plane",
            num(speed, 3)
        ),
    }
}
