//! Model-predictive OFC: the reach re-planned from the measured state while
//! the arm moves (issue #14), a shrinking horizon to the task's fixed end
//! time, warm-started from the previous plan.
//!
//! [`ReachMpc::replan`] is one re-plan: from the state measured at control
//! tick k it solves the remaining reach, on knots `knot_spacing` ticks apart
//! (default 1: the task's own 2 ms grid) — on a coarser grid while more than
//! `max_knots` remain, whose re-plans correct the fine plan rather than replace
//! it (`coarse_correction`, `correction.rs`) — with at most `iterations` iLQG
//! iterations (or
//! `time_budget_s`) and `line_search_steps` step lengths, warm-started by the
//! closed-loop rollout of the previous plan; the result, resampled to the
//! control period, overwrites the plan from tick k on, in place (a re-plan
//! allocates nothing). Timing — when the new plan may be applied, missed
//! deadlines — is [`MpcController`]'s, the controller a control loop calls. With
//! `[limits] mode = "hard"` the re-plans solve the augmented problem with the
//! multipliers of a full constrained solve before the reach, held fixed (no
//! outer iterations at run time).

use ilqg::AffinePolicy;

use crate::task::{Task, TaskError};

mod checks;
mod controller;
mod correction;
mod level;
mod observer;
mod settings;
pub use controller::{ticks_until_ready, MpcController, MpcStats, PlanSwitch};
use level::{Level, Planner};
pub use observer::{DisturbanceObserver, DISTURBANCE_BOUND};
pub use settings::{MpcSettings, MAX_LINE_SEARCH_STEPS};

impl std::fmt::Debug for ReachMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let spacings: Vec<usize> = self.levels.iter().map(|l| l.spacing).collect();
        f.debug_struct("ReachMpc")
            .field("settings", &self.settings)
            .field(
                "hard_limits",
                &matches!(self.levels[0].planner, Planner::Hard { .. }),
            )
            .field("spacings", &spacings)
            .field("failed", &self.failed)
            .finish_non_exhaustive()
    }
}

/// `plan` followed by `ticks` more of its last law (ū_{K−1}, L_{K−1} about
/// x̄_K): the hold's plan before its first re-plan (what `ReachMpc::replan`
/// writes the receding hold into).
pub fn with_hold(plan: &AffinePolicy, ticks: usize) -> AffinePolicy {
    let mut p = plan.clone();
    p.extend_held(ticks);
    p
}

/// The re-planner of one reach (module docs).
pub struct ReachMpc {
    settings: MpcSettings,
    /// The `knot_spacing` grid, then (with `max_knots`) the coarse one.
    levels: Vec<Level>,
    /// The fine level's plan has been taken over from the coarse one.
    handed_over: bool,
    /// The receding hold after the reach (`hold_knots` > 0).
    hold: Option<Level>,
    /// Control ticks of the reach (K).
    steps: usize,
    /// Re-plans whose solve diverged since construction or [`Self::reset`].
    failed: usize,
    /// Where the hold's posture is anchored at its first re-plan.
    anchor: PostureAnchor,
}

/// The hold's posture term is anchored where the hold starts (the measured
/// posture at its first re-plan, and the tool task's null space there), not
/// at the offline plan's x̄_K: re-plans during the reach move the arm along
/// its null space, and pulling it back to x̄_K's posture would pull the
/// tool off the target (measured: 16 mm on the Panda under the heavy plant).
struct PostureAnchor {
    model: std::sync::Arc<wam_model::Model>,
    data: wam_model::Data,
    jac: Vec<f64>,
    /// Tool Jacobian rows the target constrains (3, or 6 for a pose).
    rows: usize,
    anchored: bool,
}

impl ReachMpc {
    /// A re-planner for `task`, starting from `offline` (the task's plan on its
    /// own grid). With `knot_spacing` > 1 the re-plan grid's plan is first
    /// solved to convergence from `offline`, before the reach (not timed), and
    /// so is the coarse grid's with `max_knots`.
    pub fn new(
        task: &Task,
        offline: &AffinePolicy,
        settings: MpcSettings,
    ) -> Result<Self, TaskError> {
        settings.validate()?;
        let m = settings.knot_spacing;
        if !task.steps.is_multiple_of(m) {
            return Err(TaskError::Invalid {
                key: "mpc.knot_spacing".into(),
                value: m.to_string(),
                reason: format!("must divide the task's steps K = {}", task.steps),
            });
        }
        let knots = task.steps / m;
        let mut levels = vec![Level::new(task, offline, m, &settings, "mpc.knot_spacing")?];
        if let Some(c) = settings.coarse_factor(knots) {
            let mut coarse = Level::new(task, offline, c * m, &settings, "mpc.max_knots")?;
            if settings.coarse_correction {
                coarse.correction = Some(correction::Correction::new(
                    &levels[0].initial.0,
                    m,
                    &coarse.initial.0,
                    c * m,
                    task.steps,
                ));
            }
            levels.push(coarse);
        }
        let hold = if settings.hold_knots > 0 {
            Some(Level::hold(
                task,
                offline,
                m,
                settings.hold_knots,
                &settings,
            )?)
        } else {
            None
        };
        Ok(Self {
            settings,
            levels,
            handed_over: false,
            hold,
            steps: task.steps,
            failed: 0,
            anchor: PostureAnchor {
                model: task.model.clone(),
                data: wam_model::Data::new(&task.model),
                jac: vec![0.0; 6 * task.nq()],
                rows: if task.target_rotation.is_some() { 6 } else { 3 },
                anchored: false,
            },
        })
    }

    /// Back to the plan before the reach (the next trial of the same task).
    pub fn reset(&mut self) {
        for l in self.levels.iter_mut().chain(self.hold.as_mut()) {
            l.plan.copy_from(&l.initial.0);
            l.start = 0;
            l.mu = l.initial.1;
        }
        self.handed_over = false;
        self.failed = 0;
        self.anchor.anchored = false;
    }

    /// Re-plans whose solve diverged (NaN) since construction or
    /// [`Self::reset`]: the previous plan stayed in force for them.
    pub fn failed_replans(&self) -> usize {
        self.failed
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Re-plans from the state `x` measured at control tick `tick` and writes
    /// the new plan into `out` (the task's full horizon on its control grid,
    /// and the hold's ticks after it with `hold_knots`) from tick `tick` on.
    /// `false`, and `out` unchanged, when `tick` is not on the re-plan grid in
    /// use, the reach is over (without a hold), or the solve failed (NaN): the
    /// previous plan stays.
    pub fn replan(&mut self, tick: usize, x: &[f64], out: &mut AffinePolicy) -> bool {
        let fine = &self.levels[0];
        let (m, knots) = (fine.spacing, fine.knots);
        if out.horizon() < knots * m || !tick.is_multiple_of(m) {
            return false;
        }
        if tick / m >= knots {
            // The receding hold: the window from the measured state, always
            // `hold_knots` ahead, warm-started by the last hold plan.
            let Some(hold) = self.hold.as_mut() else {
                return false;
            };
            let h = (tick - self.steps) / m;
            if tick >= out.horizon() || h < hold.start {
                return false;
            }
            let a = &mut self.anchor;
            if !a.anchored {
                let n = a.model.nq();
                wam_model::tool_jacobian(&a.model, &mut a.data, &x[..n], &mut a.jac);
                if let Some(terms) = hold.planner.hold_terms_mut() {
                    terms.posture.set_in_null_space(&x[..n], &a.jac, a.rows);
                }
                a.anchored = true;
            }
            let shift = h - hold.start;
            let done = hold.replan_window(0, shift, h, self.steps, x, out);
            if !done {
                self.failed += 1;
            }
            return done;
        }
        let j = tick / m;
        let cap = self.settings.max_knots;
        let on_coarse = self.levels.len() > 1 && knots - j > cap;
        let done = if on_coarse {
            let coarse = &mut self.levels[1];
            if !tick.is_multiple_of(coarse.spacing) || tick / coarse.spacing < coarse.start {
                return false;
            }
            coarse.replan(tick / coarse.spacing, x, out)
        } else {
            if self.levels.len() > 1 && !self.handed_over {
                // The first fine re-plan starts from the coarse plan.
                let (fine, coarse) = self.levels.split_at_mut(1);
                let c = coarse[0].spacing / m;
                let (fine, coarse) = (&mut fine[0], &coarse[0]);
                let end = (coarse.start + coarse.plan.horizon()) * c;
                fine.plan.set_horizon(end - j);
                let from = j - coarse.start * c;
                coarse.upsample_into(c, from, end - j, &mut fine.plan, 0);
                fine.start = j;
                fine.mu = coarse.mu;
                self.handed_over = true;
            }
            let fine = &mut self.levels[0];
            if j < fine.start {
                return false;
            }
            fine.replan(j, x, out)
        };
        if !done {
            self.failed += 1;
        }
        done
    }
}
