//! Why a plan is unfit to run as it is ([`PlanIssue`]: not converged, far
//! from its target, outside its limits, torques beyond theirs, too close to
//! an obstacle…), and where it leaves a joint's limits ([`LimitViolation`]).

use ilqg::Status;

use super::report::Clearance;

/// Why a plan is unfit to run as it is.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PlanIssue {
    /// The solve stopped without converging (the plan is its last accepted
    /// iterate; with `NonFinite` it diverged and there is no plan).
    NotConverged {
        /// How it stopped.
        status: Status,
        /// Iterations performed.
        iterations: usize,
        /// The KKT residuals of its last iterate, where computed.
        kkt: Option<ilqg::KktResiduals>,
        /// Its model decrease relative to the cost (the tested stationarity).
        model_decrease: Option<f64>,
    },
    /// The plan ends farther from the target than `[target] tolerance`.
    FarFromTarget {
        /// Its distance (mm).
        error_mm: f64,
        /// The tolerance (mm).
        tolerance_mm: f64,
    },
    /// The plan's end orientation is off by more than `[target]
    /// orientation_tolerance`.
    OrientationOff {
        /// The angle of R_tarᵀ R(q_K) (rad).
        error_rad: f64,
        /// The tolerance (rad).
        tolerance_rad: f64,
    },
    /// The plan's tool velocity at T is farther from a hit's than `[target]
    /// velocity_tolerance`.
    HitOff {
        /// |v − v_tar| (m/s).
        error: f64,
        /// The tolerance (m/s).
        tolerance: f64,
    },
    /// The plan's tool velocity at a via point given a velocity (a hit on the
    /// way) is farther from it than `[target] velocity_tolerance`.
    ViaHitOff {
        /// The via point's index in `[[via]]`.
        index: usize,
        /// Its time (s).
        t: f64,
        /// |v − v_via| (m/s).
        error: f64,
        /// The tolerance (m/s).
        tolerance: f64,
    },
    /// The plan passes a via point farther than its tolerance.
    ViaPointMissed {
        /// The via point's index in `[[via]]`.
        index: usize,
        /// Its time (s).
        t: f64,
        /// The distance at its knot (mm).
        error_mm: f64,
        /// Its tolerance (mm).
        tolerance_mm: f64,
    },
    /// The plan passes a via point given as a pose farther from its
    /// orientation than `[target] orientation_tolerance`.
    ViaOrientationMissed {
        /// The via point's index in `[[via]]`.
        index: usize,
        /// Its time (s).
        t: f64,
        /// The angle of R_viaᵀ R(q_k) (rad).
        error_rad: f64,
        /// The tolerance (rad).
        tolerance_rad: f64,
    },
    /// The plan's release sends the object farther from the landing point
    /// than `[throw] tolerance`, or never down to its plane.
    ThrowOff {
        /// |l − l_tar| (mm), infinite without a landing.
        error_mm: f64,
        /// The tolerance (mm).
        tolerance_mm: f64,
    },
    /// The plan keeps less than `[collision] margin` from an obstacle
    /// (beyond the solver's feasibility tolerance).
    TooClose {
        /// Where and how close.
        clearance: Clearance,
        /// The margin (mm).
        margin_mm: f64,
    },
    /// The torque limits cannot hold the arm against gravity at q0.
    CannotHoldGravity {
        /// The joint.
        joint: usize,
        /// |g(q0)| of that joint (N m).
        torque: f64,
        /// Its limit (N m).
        limit: f64,
    },
    /// The mass matrix is singular (to 1e-12 relative) somewhere along the
    /// plan: some joint moves nothing there, and its motion is undetermined.
    SingularMassMatrix {
        /// The first such knot.
        knot: usize,
    },
}

impl PlanIssue {
    /// A stop before convergence (`ofc solve` keeps such a plan only with
    /// `--force-partial`), as opposed to a plan that converged to something
    /// unfit (`--allow-far`).
    pub fn is_partial(&self) -> bool {
        matches!(self, PlanIssue::NotConverged { .. })
    }
}

impl std::fmt::Display for PlanIssue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlanIssue::NotConverged {
                status,
                iterations,
                kkt,
                model_decrease,
            } => {
                write!(
                    f,
                    "the solve stopped without converging ({status:?} after {iterations} iterations"
                )?;
                if let Some(d) = model_decrease {
                    write!(f, "; model decrease {d:.2e} of the cost")?;
                }
                if let Some(k) = kkt {
                    if k.feasibility != 0.0 || k.complementarity != 0.0 {
                        write!(
                            f,
                            ", violation {:.2e}, complementarity {:.2e}",
                            k.feasibility, k.complementarity
                        )?;
                    }
                    write!(f, ", largest gradient {:.2e}", k.stationarity)?;
                }
                write!(f, ")")
            }
            PlanIssue::FarFromTarget {
                error_mm,
                tolerance_mm,
            } => write!(
                f,
                "the plan ends {error_mm:.1} mm from the target, beyond [target] tolerance = {:.1} mm",
                tolerance_mm
            ),
            PlanIssue::HitOff { error, tolerance } => write!(
                f,
                "the plan's tool velocity at T is {error:.3} m/s off the hit's, beyond [target] velocity_tolerance = {tolerance} m/s \
                 (raise [weights] w_hit, or ask for a speed the arm reaches inside its limits)"
            ),
            PlanIssue::ViaHitOff {
                index,
                t,
                error,
                tolerance,
            } => write!(
                f,
                "the plan's tool velocity at via point {} ({t:.3} s) is {error:.3} m/s off its velocity, beyond [target] velocity_tolerance = {tolerance} m/s \
                 (raise [[via]] velocity_weight, or ask for a speed the arm reaches inside its limits)",
                index + 1
            ),
            PlanIssue::ViaPointMissed {
                index,
                t,
                error_mm,
                tolerance_mm,
            } => write!(
                f,
                "the plan passes via point {index} (t = {t:.3} s) {error_mm:.1} mm away, beyond its tolerance {tolerance_mm:.1} mm \
                 (raise via[{index}].weight, or move the point or its time)"
            ),
            PlanIssue::ViaOrientationMissed {
                index,
                t,
                error_rad,
                tolerance_rad,
            } => write!(
                f,
                "the plan passes via point {index} (t = {t:.3} s) turned {error_rad:.3} rad from its pose, beyond [target] orientation_tolerance = {tolerance_rad} rad \
                 (raise via[{index}].orientation_weight, or give the pose a time the arm can turn by)"
            ),
            PlanIssue::TooClose {
                clearance: c,
                margin_mm,
            } => write!(
                f,
                "the plan comes within {:.1} mm of obstacle[{}] (collision sphere {} at knot {}), closer than [collision] margin = {margin_mm:.1} mm \
                 (with [limits] mode = \"paper\" raise [collision] weight, or give the arm a longer [horizon] duration to go around)",
                c.smallest_mm, c.obstacle, c.sphere, c.knot
            ),
            PlanIssue::ThrowOff {
                error_mm,
                tolerance_mm,
            } => {
                if error_mm.is_finite() {
                    write!(
                        f,
                        "the plan's throw lands {error_mm:.1} mm from [throw] landing, beyond [throw] tolerance = {tolerance_mm:.1} mm"
                    )?;
                } else {
                    write!(f, "the plan's throw never comes down to the landing plane")?;
                }
                write!(
                    f,
                    " (raise [throw] weight, move the release time, or aim where a throw inside the limits lands)"
                )
            }
            PlanIssue::OrientationOff {
                error_rad,
                tolerance_rad,
            } => write!(
                f,
                "the plan's end orientation is {error_rad:.3} rad off, beyond [target] orientation_tolerance = {tolerance_rad} rad"
            ),
            PlanIssue::CannotHoldGravity {
                joint,
                torque,
                limit,
            } => write!(
                f,
                "joint {joint} needs {torque:.3} N m to hold the arm against gravity at q0, more than its limit {limit} N m"
            ),
            PlanIssue::SingularMassMatrix { knot } => write!(
                f,
                "the mass matrix is singular at knot {knot}: some joint moves nothing there"
            ),
        }
    }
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
