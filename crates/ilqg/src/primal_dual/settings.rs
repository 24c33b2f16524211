//! The primal-dual solver's settings ([`PrimalDualSettings`]) and their
//! validation.

use serde::{Deserialize, Serialize};

use crate::settings::ConstraintSettingsError;

/// Settings of the primal-dual solver's constraint handling (the
/// stationarity tolerance is `Settings::tol_stationarity`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrimalDualSettings {
    /// The largest violation max(0, c) accepted at convergence, in the
    /// constraints' units. Default 5e-5 (half of the 1e-4 rad that a plan
    /// inside its angle limits is held to in the random-target suite; 1e-5
    /// takes a fifth more iterations there for the same plans within 0.1 %,
    /// docs/performance.md).
    pub tol_feasibility: f64,
    /// The largest complementarity residual max_i min(λ_i, −c_i) over the
    /// constraints with λ_i > 0 accepted at convergence. Default 1e-4.
    pub tol_complementarity: f64,
    /// The penalty ρ every constraint starts with (a cold start). Default 100
    /// (on the random-target suite, 1 and 10 need more iterations and end in
    /// worse minima on some targets; docs/performance.md).
    pub penalty_initial: f64,
    /// The factor ρ grows by when a solved subproblem leaves the violation
    /// above its target η. Default 10.
    pub penalty_factor: f64,
    /// The largest penalty. Default 1e8.
    pub penalty_max: f64,
    /// The first subproblem's tolerance ω on the model decrease, relative to
    /// 1 + |L_A|. Default 1e-3.
    pub subproblem_tolerance: f64,
    /// The first violation target η, in the constraints' units. Default 1e-2.
    pub feasibility_target: f64,
    /// The factor ω and η shrink by after each multiplier update (down to
    /// the final tolerances). Default 0.1.
    pub tighten_factor: f64,
    /// With [`crate::BoundsStrategy::BestOfBoth`]: the most iterations each
    /// screened start of the first subproblem runs before their augmented
    /// Lagrangians are compared. Default 30 (on the WAM7's random-target
    /// suite, 15 picks the worse start on 3 of 20 targets; 30 picks the start
    /// that solving both to their tolerance picks on 17 of 20, within 2.3 %,
    /// for 15 % fewer iterations; docs/performance.md).
    pub screening_iterations: usize,
}

impl Default for PrimalDualSettings {
    fn default() -> Self {
        Self {
            tol_feasibility: 5e-5,
            tol_complementarity: 1e-4,
            penalty_initial: 100.0,
            penalty_factor: 10.0,
            penalty_max: 1e8,
            subproblem_tolerance: 1e-3,
            feasibility_target: 1e-2,
            tighten_factor: 0.1,
            screening_iterations: 30,
        }
    }
}

impl PrimalDualSettings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConstraintSettingsError> {
        let err = |field, value, requirement| {
            Err(ConstraintSettingsError {
                solver: "primal-dual",
                field,
                value,
                requirement,
            })
        };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.tol_feasibility) {
            return err(
                "tol_feasibility",
                self.tol_feasibility,
                "must be finite and > 0",
            );
        }
        if !positive(self.tol_complementarity) {
            return err(
                "tol_complementarity",
                self.tol_complementarity,
                "must be finite and > 0",
            );
        }
        if !positive(self.penalty_initial) {
            return err(
                "penalty_initial",
                self.penalty_initial,
                "must be finite and > 0",
            );
        }
        if !(self.penalty_factor.is_finite() && self.penalty_factor > 1.0) {
            return err(
                "penalty_factor",
                self.penalty_factor,
                "must be finite and > 1",
            );
        }
        if !(self.penalty_max.is_finite() && self.penalty_max >= self.penalty_initial) {
            return err(
                "penalty_max",
                self.penalty_max,
                "must be finite and >= penalty_initial",
            );
        }
        if !positive(self.subproblem_tolerance) {
            return err(
                "subproblem_tolerance",
                self.subproblem_tolerance,
                "must be finite and > 0",
            );
        }
        if !positive(self.feasibility_target) {
            return err(
                "feasibility_target",
                self.feasibility_target,
                "must be finite and > 0",
            );
        }
        if !(self.tighten_factor > 0.0 && self.tighten_factor < 1.0) {
            return err("tighten_factor", self.tighten_factor, "must be in (0, 1)");
        }
        if self.screening_iterations == 0 {
            return err(
                "screening_iterations",
                self.screening_iterations as f64,
                "must be >= 1",
            );
        }
        Ok(())
    }
}
