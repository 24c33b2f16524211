//! Re-planning while the arm moves, on the plant: the trials of `ofc mpc` and
//! of the robustness experiment (ofc-costs' `ReachMpc` behind plant-sim's
//! honest clock, `MpcController`).

use ilqg::AffinePolicy;
pub use ofc_costs::with_hold;
use ofc_costs::{MpcSettings, ReachMpc, Task};
use plant_sim::{run_episode, Episode, MpcController, Plant, PlantConfig};

use crate::error::ExperimentError;

/// What the re-plans of a set of trials cost.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct MpcTiming {
    /// Wall time of every re-plan, all trials (s).
    pub solve_s: Vec<f64>,
    /// Re-plans longer than one control period.
    pub missed_deadlines: usize,
    /// Re-plans whose plan was applied.
    pub applied: usize,
    /// Re-plans whose solve diverged (the previous plan stayed in force).
    pub failed: usize,
}

impl MpcTiming {
    /// The `p`-quantile of the re-plan times (s).
    pub fn quantile(&self, p: f64) -> f64 {
        plant_sim::quantile(&self.solve_s, p)
    }

    /// "p50 / p99 / max (ms), missed deadlines / re-plans".
    pub fn summary(&self) -> String {
        format!(
            "re-plan p50 {:.2} / p99 {:.2} / max {:.2} ms; {} of {} re-plans longer than the control period{}",
            1e3 * self.quantile(0.5),
            1e3 * self.quantile(0.99),
            1e3 * self.quantile(1.0),
            self.missed_deadlines,
            self.solve_s.len(),
            if self.failed > 0 {
                format!("; {} re-plans diverged (the previous plan kept)", self.failed)
            } else {
                String::new()
            }
        )
    }
}

/// `trials` seeded episodes of `task` on `plant` with the plan re-planned
/// from `offline` (the task's solved policy) by `settings`; `each` hears every
/// episode (trial index, episode) as it ends, so that a caller can stream.
pub fn mpc_trials(
    task: &Task,
    offline: &AffinePolicy,
    plant: &PlantConfig,
    trials: usize,
    seed: u64,
    settings: &MpcSettings,
    each: &mut dyn FnMut(usize, &Episode),
) -> Result<MpcTiming, ExperimentError> {
    let mut mpc = ReachMpc::new(task, offline, settings.clone())?;
    let mut timing = MpcTiming::default();
    // The plan before the first re-plan, the hold's ticks included.
    let hold_ticks = if settings.hold_knots > 0 {
        plant.hold_after_steps()
    } else {
        0
    };
    let first_plan = with_hold(offline, hold_ticks);
    for i in 0..trials {
        mpc.reset();
        let mut p = Plant::sample(&task.model, plant, seed.wrapping_add(i as u64));
        let c = MpcController::new(first_plan.clone(), task.dt, |k, x, plan| {
            mpc.replan(k, x, plan)
        });
        let mut c = if hold_ticks > 0 { c.holding() } else { c };
        let ep = run_episode(
            &task.model,
            &mut p,
            &mut c,
            &task.q0,
            plant.phases(task.steps),
        );
        timing.solve_s.extend_from_slice(&c.stats.solve_s);
        timing.missed_deadlines += c.stats.missed_deadlines;
        timing.applied += c.stats.applied;
        drop(c);
        timing.failed += mpc.failed_replans();
        each(i, &ep);
    }
    Ok(timing)
}
