//! `[mpc]`: how a reach is re-planned (grids, iterations, time budget, line
//! search, the receding hold), validated with the key named.

use serde::{Deserialize, Serialize};

use crate::task::TaskError;

/// The most line-search step lengths a re-plan may try (`[mpc]
/// line_search_steps`): the solver's own default range (1 down to 1e-3).
pub const MAX_LINE_SEARCH_STEPS: usize = 11;

/// `[mpc]`: how the reach is re-planned.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcSettings {
    /// Control ticks between the re-plan's knots (≥ 1; must divide K).
    /// Default 1: the task's own grid (2 ms at 500 Hz), for the last
    /// `max_knots` knots of the reach; before, the coarse grid.
    pub knot_spacing: usize,
    /// iLQG iterations per re-plan. Default 1.
    pub iterations: usize,
    /// Wall-clock limit of one re-plan (s); `None`: iterations only.
    pub time_budget_s: Option<f64>,
    /// Step lengths the line search of a re-plan tries (1, β, β², …; β the
    /// task's `solver.step_factor`). Default 1, a real-time iteration: the
    /// full step or none. A rejected step leaves the previous plan's
    /// closed-loop rollout from the measured state, with the gains of the new
    /// backward pass, and raises μ for the next re-plan, one grid period later. The re-plan's time is then at most
    /// two rollouts, one linearisation and one backward pass (plus any backward
    /// pass repeated with a larger μ): its p99, not its median, is what the
    /// control period bounds.
    pub line_search_steps: usize,
    /// The most knots one re-plan solves (≥ 1; at least the reach's knots: no
    /// coarse grid). While more than
    /// this remain on the `knot_spacing` grid, the re-plans run on a coarser
    /// grid of `c · knot_spacing` ticks, c the smallest divisor of the reach's
    /// knots with at most `max_knots` of them (its own solver and plan, solved
    /// before the reach; re-plans only on its ticks); the rest of the reach
    /// on the `knot_spacing` grid, warm-started from the coarse plan. A
    /// re-plan's cost grows with its knots, so the cap bounds the worst re-plan
    /// (the first) while the end of the reach, which decides the error, keeps
    /// the fine grid. Default 80: the paper's 1.6 s reach on 20 ms knots, its
    /// last 0.16 s on the task's 2 ms grid.
    pub max_knots: usize,
    /// The coarse grid's re-plans correct the fine plan rather than replace
    /// it (default true): a re-plan is solved from the measured state less
    /// the offset between the fine offline plan and the coarse grid's plan
    /// before the reach (the coarse discretisation's error), and what it
    /// writes is the fine plan plus the coarse plan's change since before the
    /// reach (`mpc/correction.rs`). Without a deviation it is the fixed
    /// policy; false: the coarse plan itself, whose 20 ms discretisation moves
    /// a throw's release velocity and an arm's final approach (docs/ofc-costs.md,
    /// "Grids").
    pub coarse_correction: bool,
    /// The receding hold after the reach: knots (of `knot_spacing` ticks) of a
    /// window re-planned every tick from the measured state while the arm
    /// holds at the target, always this long ahead, with regulator terms
    /// ([`crate::HoldTerms`]). Default 50 (0.1 s at 2 ms); 0: no hold, the
    /// robot's gravity compensation takes over at the end of the reach, as in
    /// the paper. A plan given to [`ReachMpc::replan`](super::ReachMpc::replan) longer than the reach
    /// carries the hold's ticks.
    pub hold_knots: usize,
    /// The receding hold's posture weight w_q (1/(rad² s)): `dt Σ w_q |q_k −
    /// q̄_K|²` about the plan's final posture ([`crate::HoldTerms`]). It holds
    /// the joints the tool target leaves free (a 7-DoF arm's null space),
    /// which a plant heavier than the model otherwise turns at a steady
    /// speed. Default 1e3 (docs/plant-sim.md, "The receding hold"); 0: none.
    pub hold_posture_weight: f64,
    /// The receding hold's joint damping w_qd (s/rad²): `dt Σ w_qd |q̇_k|²`.
    /// Default 1e1; 0: none.
    pub hold_damping_weight: f64,
    /// Gain β per tick of the joint-torque disturbance observer
    /// ([`super::DisturbanceObserver`]), whose estimate is subtracted from
    /// the torques during the receding hold (integral action: the hold ends
    /// at the target on a plant heavier than the model). Default 0.02 (a
    /// time constant of 50 ticks, 0.1 s at 500 Hz); 0: none.
    pub disturbance_gain: f64,
    /// Compensate the estimate during the reach too, from its first tick
    /// (false: from the end of the reach; it is estimated from the start
    /// either way). Default true. Switching it on mid-reach would apply the
    /// estimate as a torque step: a jolt of several mm, measured.
    pub disturbance_in_reach: bool,
}

impl MpcSettings {
    /// Checks every range (the task loader and [`ReachMpc::new`](super::ReachMpc::new) both call
    /// it; that `knot_spacing` divides the reach's steps is checked by the
    /// latter, which knows the task).
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |key: &str, value: String, reason: String| TaskError::Invalid {
            key: key.to_string(),
            value,
            reason,
        };
        let max = crate::MAX_STEPS;
        let in_range = |key: &str, v: usize, lo: usize, hi: usize| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(bad(
                    key,
                    v.to_string(),
                    format!("must be between {lo} and {hi}"),
                ))
            }
        };
        in_range("mpc.knot_spacing", self.knot_spacing, 1, max)?;
        in_range("mpc.iterations", self.iterations, 1, ilqg::MAX_ITERATIONS)?;
        in_range(
            "mpc.line_search_steps",
            self.line_search_steps,
            1,
            MAX_LINE_SEARCH_STEPS,
        )?;
        in_range("mpc.max_knots", self.max_knots, 1, max)?;
        in_range("mpc.hold_knots", self.hold_knots, 0, max)?;
        for (key, w) in [
            ("mpc.hold_posture_weight", self.hold_posture_weight),
            ("mpc.hold_damping_weight", self.hold_damping_weight),
        ] {
            if !(w.is_finite() && (0.0..=1e9).contains(&w)) {
                return Err(bad(key, w.to_string(), "must be between 0 and 1e9".into()));
            }
        }
        if !(self.disturbance_gain.is_finite() && (0.0..=1.0).contains(&self.disturbance_gain)) {
            return Err(bad(
                "mpc.disturbance_gain",
                self.disturbance_gain.to_string(),
                "must be between 0 and 1 (per control tick)".into(),
            ));
        }
        if let Some(b) = self.time_budget_s {
            if !(b.is_finite() && b > 0.0) {
                return Err(bad(
                    "mpc.time_budget_s",
                    b.to_string(),
                    "must be > 0".into(),
                ));
            }
        }
        Ok(())
    }

    /// The coarse grid's knots per `knot_spacing` knot for a reach of `knots`
    /// such knots: the smallest divisor c ≥ 2 of `knots` with at most
    /// `max_knots` coarse knots; `None` when `knots ≤ max_knots`.
    pub fn coarse_factor(&self, knots: usize) -> Option<usize> {
        (knots > self.max_knots).then(|| {
            (2..=knots)
                .find(|c| knots.is_multiple_of(*c) && knots / c <= self.max_knots)
                .unwrap_or(knots)
        })
    }

    /// The receding hold's window (s) for control periods of `dt` s: its
    /// `hold_knots` knots of `knot_spacing` ticks (0 without a hold).
    pub fn hold_window_s(&self, dt: f64) -> f64 {
        dt * (self.hold_knots * self.knot_spacing) as f64
    }

    /// The re-plan schedule in words, for a task of `steps` control periods of
    /// `dt` seconds: "on 2 ms knots for the last 80 (0.16 s), 20 ms knots
    /// before; 1 iteration and 1 step length per re-plan; after the reach a
    /// receding hold …".
    pub fn describe(&self, steps: usize, dt: f64) -> String {
        let m = self.knot_spacing.max(1);
        let knots = steps / m;
        let ms = |ticks: usize| format!("{} ms", (1e3 * dt * ticks as f64 * 1e3).round() / 1e3);
        let grid = match self.coarse_factor(knots) {
            Some(c) => format!(
                "on {} knots for the last {} ({} s), {} knots before{}",
                ms(m),
                self.max_knots,
                (dt * (self.max_knots * m) as f64 * 1e3).round() / 1e3,
                ms(c * m),
                if self.coarse_correction {
                    " (as corrections of the fine plan)"
                } else {
                    ""
                }
            ),
            None => format!("on {} knots", ms(m)),
        };
        let hold = if self.hold_knots > 0 {
            format!(
                "; after the reach a receding hold, a {} s window re-planned every tick",
                (self.hold_window_s(dt) * 1e3).round() / 1e3
            )
        } else {
            "; after the reach gravity compensation".to_string()
        };
        let observer = if self.disturbance_gain > 0.0 {
            format!(
                "; a torque disturbance observer (gain {} per tick) compensated {}",
                self.disturbance_gain,
                if self.disturbance_in_reach {
                    "from the start of the reach"
                } else {
                    "after the reach"
                }
            )
        } else {
            String::new()
        };
        format!(
            "{grid}; {} iteration(s) and {} line-search step length(s) per re-plan{hold}{observer}",
            self.iterations, self.line_search_steps
        )
    }
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            knot_spacing: 1,
            iterations: 1,
            time_budget_s: None,
            line_search_steps: 1,
            max_knots: 80,
            coarse_correction: true,
            hold_knots: 50,
            hold_posture_weight: 1e3,
            hold_damping_weight: 1e1,
            disturbance_gain: 0.02,
            disturbance_in_reach: true,
        }
    }
}
