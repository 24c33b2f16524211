//! What a solved task reports: the cost by term, the tool's error, the
//! orientation error, where the plan leaves the joint limits.

use ilqg::{Problem, Status};
use wam_model::Data;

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
}

/// Which limit of a joint a plan leaves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitKind {
    /// The joint-angle limits `[q_min, q_max]` (rad, or m for a prismatic joint).
    Position,
    /// The joint-velocity limit `|q̇| ≤ q̇_max` (rad/s, or m/s).
    Velocity,
}

/// The worst excess of one joint over one of its limits along a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitViolation {
    /// The joint's index in the chain (0 = nearest the base).
    pub joint: usize,
    /// Which limit.
    pub kind: LimitKind,
    /// How far beyond the limit the plan goes, at its worst (> 0).
    pub excess: f64,
    /// The knot k where that happens (t = k·dt).
    pub knot: usize,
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
        let t = self.target_position;
        let error_mm =
            1000.0 * ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt();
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
                    if excess > 0.0 && worst.map_or(true, |(e, _)| excess > e) {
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
        ReachResult {
            policy,
            cost,
            final_tool_position: p,
            error_mm,
            orientation_error_ypr,
            max_position_violation: mp,
            max_velocity_violation: mv,
            limit_violations,
            solution,
        }
    }
}

impl ReachResult {
    /// Whether the solver converged.
    pub fn converged(&self) -> bool {
        self.solution.status == Status::Converged
    }
}
