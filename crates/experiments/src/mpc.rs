//! Re-planning while the arm moves, on the plant: the trials of `ofc mpc` and
//! of the robustness experiment (ofc-costs' `MpcController` on plant-sim's
//! plant, with its honest clock).

use ilqg::AffinePolicy;
pub use ofc_costs::with_hold;
use ofc_costs::{MpcController, MpcSettings, MpcStats, Task};
use plant_sim::{Episode, PlantConfig};

use crate::error::ExperimentError;

/// The library's [`MpcController`] on the simulated plant, with its honest
/// clock ([`MpcController::step_timed`]: a re-plan of wall time w applies
/// from the first tick after it would have finished).
#[derive(Debug)]
pub struct OnPlant<'a>(pub &'a mut MpcController);

impl plant_sim::Controller for OnPlant<'_> {
    fn control(&mut self, k: usize, x: &[f64], u: &mut [f64]) {
        self.0.step_timed(k, x, u);
    }
    fn holds(&self) -> bool {
        self.0.holds()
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
) -> Result<MpcStats, ExperimentError> {
    // The plan covers the plant's hold after the reach when it re-plans it.
    let hold_ticks = if settings.hold_knots > 0 {
        plant.hold_after_steps()
    } else {
        0
    };
    let mut mpc = MpcController::new(task, offline, settings.clone(), hold_ticks)?;
    let mut timing = MpcStats::default();
    for i in 0..trials {
        mpc.reset();
        let seed = seed.wrapping_add(i as u64);
        let c = &mut OnPlant(&mut mpc);
        let ep = plant_sim::run_trial(&task.model, plant, seed, c, &task.q0, task.steps);
        timing.extend(mpc.stats());
        each(i, &ep);
    }
    Ok(timing)
}
