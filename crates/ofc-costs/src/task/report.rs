//! What a solved task reports: the cost by term, the tool's error, the
//! orientation error, where the plan leaves the joint limits.

use ilqg::{Problem, Status};
use wam_model::Data;

pub use super::issues::{LimitKind, LimitViolation, PlanIssue};
use super::Task;
use crate::arm::ArmDynamics;
use crate::cost::{CostBreakdown, ReachingCost};
use crate::orientation::orientation_error_ypr;
use crate::terms::LimitBarrier;

/// What a solved task reports.
#[derive(Clone, Debug)]
pub struct ReachResult {
    /// The solver's solution (trajectory, gains, status, timings).
    pub solution: ilqg::Solution,
    /// The policy u = clamp(ū + L(x − x̄)).
    pub policy: ilqg::AffinePolicy,
    /// The cost by term.
    pub cost: CostBreakdown,
    /// Final tool position of x̄ (m).
    pub final_tool_position: [f64; 3],
    /// |r(q_K) − r_tar| (mm).
    pub error_mm: f64,
    /// Yaw, pitch, roll of R_tarᵀ R(q_K) (rad), for pose targets.
    pub orientation_error_ypr: Option<[f64; 3]>,
    /// Largest joint-angle limit violation along x̄ (rad): the largest
    /// position excess of `limit_violations`, 0 inside the limits.
    pub max_position_violation: f64,
    /// Largest joint-velocity limit violation along x̄ (rad/s), likewise.
    pub max_velocity_violation: f64,
    /// Every joint whose position or velocity leaves its limit along x̄, with
    /// the worst excess. The limits are soft barriers (eq. 14), so a plan may
    /// leave them; empty when it does not.
    pub limit_violations: Vec<LimitViolation>,
    /// The angle of R_tarᵀ R(q_K) (rad), for pose targets.
    pub orientation_error_rad: Option<f64>,
    /// For a hit (`[target] velocity`): the plan's tool velocity at T (m/s),
    /// and its error against the target's, [`HitError`].
    pub hit: Option<HitError>,
    /// |r(q_k) − r_via| at each via point's knot (mm), in `Task::via_points`'s
    /// order; empty without via points.
    pub via_errors_mm: Vec<f64>,
    /// The angle of R_viaᵀ R(q_k) (rad) at each via point's knot, for those
    /// given as a `pose` (`None` for a position); empty without via points.
    pub via_orientation_errors_rad: Vec<Option<f64>>,
    /// The tool velocity at each via point given a velocity (`[[via]]
    /// velocity`, a hit on the way) against it; `None` for the others.
    pub via_hits: Vec<Option<HitError>>,
    /// For a throw (`[throw]`): where the plan's release lands, [`ThrowError`].
    pub throw: Option<ThrowError>,
    /// With obstacles: the smallest clearance along the plan, [`Clearance`].
    pub clearance: Option<Clearance>,
    /// What makes this plan unfit to run, if anything; empty for a converged
    /// plan that reaches its target.
    pub issues: Vec<PlanIssue>,
    /// The coarse first stage (`[solver] coarse_steps`), if the solve had
    /// one: `solution` is then the refinement at K, whose iterations do not
    /// include the coarse ones and whose timings do.
    pub coarse: Option<CoarseStage>,
}

/// The coarse first stage of a solve ([`crate::SolverConfig::coarse_steps`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CoarseStage {
    /// Its knots K_c.
    pub steps: usize,
    /// Its iterations (each on K_c knots: about K_c/K of a fine one's work).
    pub iterations: usize,
    /// Its wall time (s).
    pub time_s: f64,
    /// Whether it converged; a coarse stage that ended otherwise still seeds
    /// the refinement when its plan is finite.
    pub converged: bool,
}

/// How a tool velocity at T misses a hit's.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HitError {
    /// The tool point's velocity (m/s, base frame).
    pub velocity: [f64; 3],
    /// |v − v_tar| (m/s).
    pub error: f64,
    /// |v| − |v_tar| (m/s): the speed's error.
    pub speed_error: f64,
    /// The angle between v and v_tar (rad).
    pub angle: f64,
}

impl HitError {
    /// The error of `v` against `target`.
    pub fn of(v: [f64; 3], target: [f64; 3]) -> Self {
        let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let d = [v[0] - target[0], v[1] - target[1], v[2] - target[2]];
        let (nv, nt) = (norm(v), norm(target));
        let cos = (v[0] * target[0] + v[1] * target[1] + v[2] * target[2]) / (nv * nt);
        Self {
            velocity: v,
            error: norm(d),
            speed_error: nv - nt,
            angle: if nv > 0.0 && nt > 0.0 {
                cos.clamp(-1.0, 1.0).acos()
            } else {
                0.0
            },
        }
    }
}

/// Where a throw's release state sends the object, against the landing
/// point aimed at.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThrowError {
    /// The tool's position at the release (m).
    pub release_position: [f64; 3],
    /// The tool's velocity at the release (m/s).
    pub release_velocity: [f64; 3],
    /// The ballistic landing; `None` if the flight never comes down to the
    /// landing plane.
    pub landing: Option<crate::throw::Landing>,
    /// |l − l_tar| (mm); infinite without a landing.
    pub error_mm: f64,
}

/// The smallest clearance between the arm's collision spheres and the
/// obstacles along a trajectory.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Clearance {
    /// |p_s − c_o| − r_s − r_o at its smallest (mm; < 0: they overlap).
    pub smallest_mm: f64,
    /// Where: the knot (or plant tick), the collision sphere and the obstacle.
    pub knot: usize,
    /// The collision sphere's index.
    pub sphere: usize,
    /// The obstacle's index in `[[obstacle]]`.
    pub obstacle: usize,
}

impl Task {
    /// The metrics of a solution of this task's problem.
    pub fn report(
        &self,
        problem: &Problem<ArmDynamics, ReachingCost>,
        solution: ilqg::Solution,
    ) -> ReachResult {
        let n = self.nq();
        let kk = self.steps;
        let cost = problem
            .cost
            .breakdown(solution.x_nominal(), solution.u_nominal());
        let mut data = Data::new(&self.model);
        wam_model::forward_kinematics(&self.model, &mut data, &solution.x(kk)[..n]);
        let p = data.tool_position();
        let error_mm = 1e3 * wam_model::spatial::distance(p, self.target_position);
        let orientation_error_ypr = self
            .target_rotation
            .map(|r| orientation_error_ypr(&r, &data.tool_rotation()));
        // Violations of the real limits (not of the barrier's, which may have a margin).
        let l = &self.limits;
        let pb = LimitBarrier {
            weight: 0.0,
            lower: l.q_min.clone(),
            upper: l.q_max.clone(),
        };
        let vb = LimitBarrier {
            weight: 0.0,
            lower: l.qd_max.iter().map(|v| -v).collect(),
            upper: l.qd_max.clone(),
        };
        let mut limit_violations = Vec::new();
        for (kind, barrier, offset) in
            [(LimitKind::Position, &pb, 0), (LimitKind::Velocity, &vb, n)]
        {
            for joint in 0..n {
                let mut worst: Option<(f64, usize)> = None;
                for k in 0..=kk {
                    let excess = barrier.excess(joint, solution.x(k)[offset + joint]);
                    if excess > 0.0 && worst.is_none_or(|(e, _)| excess > e) {
                        worst = Some((excess, k));
                    }
                }
                if let Some((excess, knot)) = worst {
                    limit_violations.push(LimitViolation {
                        joint,
                        kind,
                        excess,
                        knot,
                    });
                }
            }
        }
        let largest = |kind| {
            limit_violations
                .iter()
                .filter(|v: &&LimitViolation| v.kind == kind)
                .map(|v| v.excess)
                .fold(0.0, f64::max)
        };
        let (mp, mv) = (largest(LimitKind::Position), largest(LimitKind::Velocity));
        let policy = ilqg::AffinePolicy::from_solution(&solution, problem.bounds());
        let orientation_error_rad = self
            .target_rotation
            .map(|r| crate::orientation::angle_between(&r, &data.tool_rotation()));
        let via_errors_mm = self.via_errors_mm(|k| &solution.x(k)[..n]);
        let via_orientation_errors_rad = self.via_orientation_errors_rad(|k| &solution.x(k)[..n]);
        let via_hits = self.via_hit_errors(|k| solution.x(k));
        let hit = self.hit_error(solution.x(kk));
        let throw = (self.throw.as_ref()).and_then(|t| self.throw_error(solution.x(t.knot)));
        let mut issues = self.issues(&solution, error_mm, orientation_error_rad);
        issues.extend(self.via_issues(&via_errors_mm, &via_orientation_errors_rad, &via_hits));
        if let Some(h) = &hit {
            let tolerance = self.config.target.velocity_tolerance;
            if h.error.is_nan() || h.error > tolerance {
                issues.push(PlanIssue::HitOff {
                    error: h.error,
                    tolerance,
                });
            }
        }
        if let (Some(e), Some(t)) = (&throw, &self.throw) {
            if e.error_mm.is_nan() || e.error_mm > 1e3 * t.tolerance {
                issues.push(PlanIssue::ThrowOff {
                    error_mm: e.error_mm,
                    tolerance_mm: 1e3 * t.tolerance,
                });
            }
        }
        let clearance = self.clearance(|k| &solution.x(k)[..n], 0..=kk);
        if let Some(c) = &clearance {
            let margin = self.config.collision.margin;
            // The constrained solver's own tolerance on the violation.
            let slack = 1e-4;
            if c.smallest_mm.is_nan() || c.smallest_mm < 1e3 * (margin - slack) {
                issues.push(PlanIssue::TooClose {
                    clearance: *c,
                    margin_mm: 1e3 * margin,
                });
            }
        }
        ReachResult {
            clearance,
            throw,
            hit,
            via_errors_mm,
            via_orientation_errors_rad,
            via_hits,
            orientation_error_rad,
            issues,
            policy,
            cost,
            final_tool_position: p,
            error_mm,
            orientation_error_ypr,
            max_position_violation: mp,
            max_velocity_violation: mv,
            limit_violations,
            solution,
            coarse: None,
        }
    }
}

impl Task {
    /// The via points a plan passes off their tolerances: too far,
    /// turned too far from a pose, or off a velocity.
    fn via_issues(
        &self,
        via_errors_mm: &[f64],
        via_orientation_errors_rad: &[Option<f64>],
        via_hits: &[Option<HitError>],
    ) -> Vec<PlanIssue> {
        let mut issues = vec![];
        for (i, (v, &e)) in self.via_points.iter().zip(via_errors_mm).enumerate() {
            if e.is_nan() || e > 1e3 * v.tolerance {
                issues.push(PlanIssue::ViaPointMissed {
                    index: i,
                    t: v.knot as f64 * self.dt,
                    error_mm: e,
                    tolerance_mm: 1e3 * v.tolerance,
                });
            }
        }
        let orientation_tolerance = self.config.target.orientation_tolerance;
        for (i, (v, e)) in self
            .via_points
            .iter()
            .zip(via_orientation_errors_rad)
            .enumerate()
        {
            if let Some(e) = e.filter(|e| e.is_nan() || *e > orientation_tolerance) {
                issues.push(PlanIssue::ViaOrientationMissed {
                    index: i,
                    t: v.knot as f64 * self.dt,
                    error_rad: e,
                    tolerance_rad: orientation_tolerance,
                });
            }
        }
        let tolerance = self.config.target.velocity_tolerance;
        for (i, (v, h)) in self.via_points.iter().zip(via_hits).enumerate() {
            if let Some(h) = h.filter(|h| h.error.is_nan() || h.error > tolerance) {
                issues.push(PlanIssue::ViaHitOff {
                    index: i,
                    t: v.knot as f64 * self.dt,
                    error: h.error,
                    tolerance,
                });
            }
        }
        issues
    }
}

impl Task {
    /// |r(q_k) − r_via| (mm) at each via point's knot k, the joint angles at
    /// knot k given by `q_at(k)` (a plan's, or a plant's at the knot's time).
    pub fn via_errors_mm<'a>(&self, q_at: impl Fn(usize) -> &'a [f64]) -> Vec<f64> {
        let mut data = Data::new(&self.model);
        self.via_points
            .iter()
            .map(|v| {
                wam_model::forward_kinematics(&self.model, &mut data, q_at(v.knot));
                1e3 * wam_model::spatial::distance(data.tool_position(), v.position)
            })
            .collect()
    }
}

impl Task {
    /// The angle of R_viaᵀ R(q_k) (rad) at each via point's knot k for those
    /// given as a pose, `None` for the others; `q_at` as for
    /// [`Self::via_errors_mm`].
    pub fn via_orientation_errors_rad<'a>(
        &self,
        q_at: impl Fn(usize) -> &'a [f64],
    ) -> Vec<Option<f64>> {
        let mut data = Data::new(&self.model);
        (self.via_points.iter())
            .map(|v| {
                let r = v.rotation?;
                wam_model::forward_kinematics(&self.model, &mut data, q_at(v.knot));
                Some(crate::orientation::angle_between(&r, &data.tool_rotation()))
            })
            .collect()
    }

    /// For a hit: the tool velocity at the state `x` = (q, q̇) against
    /// `[target] velocity`; `None` without one.
    pub fn hit_error(&self, x: &[f64]) -> Option<HitError> {
        Some(self.velocity_error(x, self.config.target.velocity?))
    }

    /// The tool velocity at each via point's knot k against its `[[via]]
    /// velocity` (`None` for a via point without one), the state at knot k
    /// given by `x_at(k)` = (q, q̇).
    pub fn via_hit_errors<'a>(&self, x_at: impl Fn(usize) -> &'a [f64]) -> Vec<Option<HitError>> {
        (self.via_points.iter())
            .map(|v| Some(self.velocity_error(x_at(v.knot), v.velocity?)))
            .collect()
    }

    /// The tool velocity Jₚ(q) q̇ at `x` against `target`.
    fn velocity_error(&self, x: &[f64], target: [f64; 3]) -> HitError {
        let n = self.nq();
        let mut data = Data::new(&self.model);
        let mut jac = vec![0.0; 6 * n];
        wam_model::tool_jacobian(&self.model, &mut data, &x[..n], &mut jac);
        HitError::of(crate::terms::tool_velocity(&jac, &x[n..2 * n]), target)
    }
}

impl Task {
    /// Where an object let go at the state `x` = (q, q̇) lands, against
    /// `[throw] landing` (a plan's release knot, or a plant's state there);
    /// `None` if the task does not throw.
    pub fn throw_error(&self, x: &[f64]) -> Option<ThrowError> {
        let t = self.throw.as_ref()?;
        let n = self.nq();
        let mut data = Data::new(&self.model);
        let mut jac = vec![0.0; 6 * n];
        wam_model::tool_jacobian(&self.model, &mut data, &x[..n], &mut jac);
        let p = data.tool_position();
        let v = crate::terms::tool_velocity(&jac, &x[n..2 * n]);
        let landing = crate::throw::landing(p, v, t.gravity, t.landing[2]);
        Some(ThrowError {
            release_position: p,
            release_velocity: v,
            error_mm: landing.map_or(f64::INFINITY, |l| {
                1e3 * wam_model::spatial::distance(l.point, t.landing)
            }),
            landing,
        })
    }
}

impl Task {
    /// With obstacles: the smallest clearance over the knots (or ticks)
    /// `knots`, the joint angles at each given by `q_at`; `None` without.
    pub fn clearance<'a>(
        &self,
        q_at: impl Fn(usize) -> &'a [f64],
        knots: impl IntoIterator<Item = usize>,
    ) -> Option<Clearance> {
        let col = self.collisions.as_ref()?;
        let mut ws = col.new_workspace();
        let mut best: Option<Clearance> = None;
        for k in knots {
            let (d, sphere, obstacle) = col.smallest_clearance(&mut ws, q_at(k));
            if best.is_none_or(|b| 1e3 * d < b.smallest_mm) {
                best = Some(Clearance {
                    smallest_mm: 1e3 * d,
                    knot: k,
                    sphere,
                    obstacle,
                });
            }
        }
        best
    }
}

impl ReachResult {
    /// Whether the solver converged.
    pub fn converged(&self) -> bool {
        self.solution.status == Status::Converged
    }
}

impl Task {
    /// What makes a solution of this task unfit to run (see [`PlanIssue`]).
    fn issues(
        &self,
        solution: &ilqg::Solution,
        error_mm: f64,
        orientation_error_rad: Option<f64>,
    ) -> Vec<PlanIssue> {
        let mut issues = vec![];
        if solution.status != Status::Converged {
            issues.push(PlanIssue::NotConverged {
                status: solution.status,
                iterations: solution.iterations,
                kkt: solution.kkt,
                model_decrease: solution.model_decrease,
            });
        }
        let tol = &self.config.target;
        // NaN counts as far: only a finite error within tolerance passes.
        if error_mm.is_nan() || error_mm > 1e3 * tol.tolerance {
            issues.push(PlanIssue::FarFromTarget {
                error_mm,
                tolerance_mm: 1e3 * tol.tolerance,
            });
        }
        if let Some(e) = orientation_error_rad {
            if e.is_nan() || e > tol.orientation_tolerance {
                issues.push(PlanIssue::OrientationOff {
                    error_rad: e,
                    tolerance_rad: tol.orientation_tolerance,
                });
            }
        }
        let g = self.gravity_compensation();
        if let Some(j) = (0..self.nq()).find(|&j| g[j].abs() > self.limits.u_max[j]) {
            issues.push(PlanIssue::CannotHoldGravity {
                joint: j,
                torque: g[j].abs(),
                limit: self.limits.u_max[j],
            });
        }
        if let Some(knot) = self.singular_knot(solution) {
            issues.push(PlanIssue::SingularMassMatrix { knot });
        }
        issues
    }

    /// The first knot of the plan where M(q̄_k) is singular to 1e-12 relative
    /// (the smallest squared Cholesky pivot against the largest diagonal).
    fn singular_knot(&self, solution: &ilqg::Solution) -> Option<usize> {
        let n = self.nq();
        let mut data = Data::new(&self.model);
        let mut m = vec![0.0; n * n];
        (0..=self.steps).find(|&k| {
            let q = &solution.x(k)[..n];
            if q.iter().any(|v| !v.is_finite()) {
                return false;
            }
            wam_model::mass_matrix(&self.model, &mut data, q, &mut m);
            let largest = (0..n).map(|i| m[i + i * n]).fold(0.0, f64::max);
            if wam_model::linalg::cholesky_in_place(&mut m, n).is_err() {
                return true;
            }
            let smallest = (0..n)
                .map(|i| m[i + i * n].powi(2))
                .fold(f64::INFINITY, f64::min);
            smallest.is_nan() || smallest <= 1e-12 * largest
        })
    }
}

impl Task {
    /// The joints at a joint-angle limit in the posture `q`, within the margin
    /// the solve keeps from it (`[limits] margin` under hard limits,
    /// `position_margin` under the paper's barriers) plus 1 mrad, each as
    /// "NAME at its lower limit −2.000 rad": what holds a plan back when it
    /// ends far from its target with these joints there (`ofc solve`'s advice).
    pub fn joints_at_limits(&self, q: &[f64]) -> Vec<String> {
        let l = &self.config.limits;
        let margin = match l.mode {
            super::config::LimitsMode::Hard => l.margin,
            super::config::LimitsMode::Paper => l.position_margin,
        }
        .max(0.0)
            + 1e-3;
        let names = self.model.joint_names();
        (q.iter().enumerate())
            .filter_map(|(i, &v)| {
                let (lo, hi) = (self.limits.q_min[i], self.limits.q_max[i]);
                let side = if v - lo <= margin {
                    Some(("lower", lo))
                } else if hi - v <= margin {
                    Some(("upper", hi))
                } else {
                    None
                };
                side.map(|(s, limit)| format!("{} at its {s} limit {limit:.3} rad", names[i]))
            })
            .collect()
    }
}
