//! How a solve ended, and where its time went.

/// How a solve ended. Numerical trouble is a status, never a panic or an error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[non_exhaustive]
pub enum Status {
    /// A stopping criterion was met (relative cost change or feedforward step size).
    Converged,
    /// `max_iterations` reached.
    IterationLimit,
    /// Q_uu stayed indefinite up to `mu_max`.
    RegularizationLimit,
    /// No step length decreased the cost, up to `mu_max`.
    LineSearchFailed,
    /// The dynamics or cost returned NaN or ∞ at the initial guess or in a
    /// linearisation (the solution holds the last finite iterate).
    NonFinite,
    /// The observer asked to stop.
    StoppedByObserver,
    /// `time_limit_s` reached.
    TimeLimit,
    /// A constrained solve ([`crate::ConstrainedSolver`]) ended with a
    /// constraint still violated beyond its tolerance (by
    /// [`Solution::constraint_violation`](crate::Solution::constraint_violation)): the penalties reached their
    /// maximum or the outer iterations were spent. The constraints may be
    /// infeasible (x₀ outside them, a target no allowed state reaches).
    ConstraintViolation,
}

impl Status {
    /// Whether the solve converged.
    pub fn is_converged(self) -> bool {
        self == Status::Converged
    }
}

/// Time spent per phase over a whole solve (s).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timings {
    /// Linearising dynamics and cost.
    pub linearize_s: f64,
    /// Backward passes.
    pub backward_s: f64,
    /// Forward passes (initial rollout included).
    pub forward_s: f64,
    /// Whole solve.
    pub total_s: f64,
}

/// Phase by phase: the time of two solves one after the other.
impl std::ops::AddAssign for Timings {
    fn add_assign(&mut self, o: Timings) {
        self.linearize_s += o.linearize_s;
        self.backward_s += o.backward_s;
        self.forward_s += o.forward_s;
        self.total_s += o.total_s;
    }
}
