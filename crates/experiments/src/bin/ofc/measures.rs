//! `ofc simulate --task` and `ofc mpc`: the trials' task measures
//! ([`experiments::measures`]) printed as mean ± std.

use experiments::console::num;
use experiments::measures::TaskMeasures;
use experiments::ExperimentError;
use ofc_costs::Task;

use crate::say;

/// Prints the trials' measures of `task`, mean ± std (nothing for a plain
/// reach).
pub fn print_summary<'a>(
    task: &Task,
    trials: impl Iterator<Item = &'a TaskMeasures> + Clone,
) -> Result<(), ExperimentError> {
    for (i, v) in task.via_points.iter().enumerate() {
        let e: Vec<f64> = trials.clone().map(|tr| tr.via_errors_mm[i]).collect();
        let (m, s) = experiments::mean_std(&e);
        let turned = if v.rotation.is_some() {
            let o: Vec<f64> = (trials.clone())
                .filter_map(|tr| tr.via_orientation_errors_rad[i])
                .collect();
            let (om, os) = experiments::mean_std(&o);
            format!(", turned {} ± {} rad from its pose", num(om, 3), num(os, 3))
        } else {
            String::new()
        };
        let hit = if v.velocity.is_some() {
            let hits = trials.clone().filter_map(|tr| tr.via_hits[i]);
            format!(", tool velocity {}", hit_summary(hits, "its velocity"))
        } else {
            String::new()
        };
        say!(
            "via point {} at {} s: {} ± {} mm from it{turned}{hit}",
            i + 1,
            num(v.knot as f64 * task.dt, 3),
            num(m, 3),
            num(s, 3)
        );
    }
    if task.config.target.velocity.is_some() {
        let hits = trials.clone().filter_map(|tr| tr.hit);
        say!(
            "hit: tool velocity at T {}",
            hit_summary(hits, "the task's")
        );
    }
    if task.collisions.is_some() {
        let c: Vec<f64> = trials
            .clone()
            .filter_map(|tr| tr.clearance.map(|c| c.smallest_mm))
            .collect();
        let smallest = c.iter().copied().fold(f64::INFINITY, f64::min);
        say!(
            "obstacles: smallest clearance {} mm over all trials (mean of the trials' smallest {} mm; the plan keeps {} mm)",
            num(smallest, 2),
            num(experiments::mean_std(&c).0, 2),
            num(1e3 * task.config.collision.margin, 1)
        );
    }
    if task.throw().is_some() {
        let errors: Vec<f64> = trials
            .filter_map(|tr| tr.throw.map(|e| e.error_mm))
            .collect();
        let (m, s) = experiments::mean_std(&errors);
        say!(
            "throw: lands {} ± {} mm from the landing point",
            num(m, 1),
            num(s, 1)
        );
    }
    Ok(())
}

/// "E ± S m/s from {from}, A rad off in direction" over the trials' hits
/// (the velocity error's mean and spread, the mean angle).
fn hit_summary(hits: impl Iterator<Item = ofc_costs::HitError>, from: &str) -> String {
    let hits: Vec<ofc_costs::HitError> = hits.collect();
    let (m, s) = experiments::mean_std(&hits.iter().map(|h| h.error).collect::<Vec<_>>());
    let (a, _) = experiments::mean_std(&hits.iter().map(|h| h.angle).collect::<Vec<_>>());
    format!(
        "{} ± {} m/s from {from}, {} rad off in direction",
        num(m, 3),
        num(s, 3),
        num(a, 3)
    )
}
