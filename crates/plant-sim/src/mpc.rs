//! A receding-horizon controller with an honest clock: each control tick it
//! applies u = ū + L(x − x̄) of the newest plan that is *ready*, and starts a
//! re-plan from the measured state when the solver is free.
//!
//! Timing model (a robot with one solver thread beside the control loop): a
//! re-plan started at tick k from x_k takes its measured wall time w; its plan
//! is applied from tick k + max(1, ⌈w / dt⌉), the first tick after it would
//! have finished, and no other re-plan starts before then. A re-plan longer
//! than one control period is a missed deadline: the loop keeps applying the
//! previous plan meanwhile, as the robot would. The simulation itself runs the
//! solve at once (it has no second thread), but nothing of its result is used
//! before its time.

use std::time::Instant;

use ilqg::AffinePolicy;

use crate::controllers::Controller;

/// What the re-plans cost, over one episode.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MpcStats {
    /// Wall time of every re-plan started (s), in order.
    pub solve_s: Vec<f64>,
    /// Re-plans that took longer than one control period.
    pub missed_deadlines: usize,
    /// Re-plans whose plan was applied.
    pub applied: usize,
    /// Control ticks of the reach.
    pub ticks: usize,
}

impl MpcStats {
    /// The `p`-quantile (0 ≤ p ≤ 1) of the re-plan times (s); 0 with none.
    pub fn quantile(&self, p: f64) -> f64 {
        quantile(&self.solve_s, p)
    }
}

/// The `p`-quantile (0 ≤ p ≤ 1) of `samples`, the nearest-rank sample; 0 for
/// none.
pub fn quantile(samples: &[f64], p: f64) -> f64 {
    if samples.is_empty() {
        return 0.0;
    }
    let mut v = samples.to_vec();
    v.sort_by(f64::total_cmp);
    let i = ((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1);
    v[i]
}

/// The receding-horizon controller (module docs). `replan(k, x, plan)`
/// re-plans from the state measured at tick k, writes the new plan into
/// `plan` from tick k on and says whether it did.
#[derive(Debug)]
pub struct MpcController<F: FnMut(usize, &[f64], &mut AffinePolicy) -> bool> {
    replan: F,
    active: AffinePolicy,
    pending: AffinePolicy,
    /// The tick from which `pending` is ready (`None`: the solver is free).
    ready_at: Option<usize>,
    dt: f64,
    /// Commands the hold after the reach too (its plan covers it).
    hold: bool,
    /// The episode's statistics.
    pub stats: MpcStats,
}

impl<F: FnMut(usize, &[f64], &mut AffinePolicy) -> bool> MpcController<F> {
    /// Starts from `plan` (the full reach on the control grid), control period
    /// `dt` (s).
    pub fn new(plan: AffinePolicy, dt: f64, replan: F) -> Self {
        Self {
            replan,
            pending: plan.clone(),
            active: plan,
            ready_at: None,
            dt,
            hold: false,
            stats: MpcStats::default(),
        }
    }

    /// Also commands the hold after the reach ([`Controller::holds`]): the
    /// plan must then cover the hold's ticks after the reach's.
    pub fn holding(mut self) -> Self {
        self.hold = true;
        self
    }

    /// The plan in force.
    pub fn plan(&self) -> &AffinePolicy {
        &self.active
    }
}

impl<F: FnMut(usize, &[f64], &mut AffinePolicy) -> bool> Controller for MpcController<F> {
    fn control(&mut self, k: usize, x: &[f64], u: &mut [f64]) {
        self.stats.ticks = self.stats.ticks.max(k + 1);
        if let Some(t) = self.ready_at {
            if k >= t {
                std::mem::swap(&mut self.active, &mut self.pending);
                self.stats.applied += 1;
                self.ready_at = None;
            }
        }
        if self.ready_at.is_none() {
            // A re-plan overwrites the pending plan from tick k on, and only
            // ticks after k read it: what lies before k may be stale.
            let start = Instant::now();
            let done = (self.replan)(k, x, &mut self.pending);
            let w = start.elapsed().as_secs_f64();
            if done {
                self.stats.solve_s.push(w);
                if w > self.dt {
                    self.stats.missed_deadlines += 1;
                }
                let ticks = ((w / self.dt).ceil() as usize).max(1);
                self.ready_at = Some(k + ticks);
            }
        }
        self.active.control(k.min(self.active.horizon() - 1), x, u);
    }

    fn holds(&self) -> bool {
        self.hold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(k: usize, u: f64) -> AffinePolicy {
        let mut p = AffinePolicy::zeros(1, 1, k);
        for i in 0..k {
            p.u_mut(i)[0] = u;
        }
        p
    }

    /// A re-plan that takes 5 ms at a 2 ms period is applied 3 ticks after it
    /// started, counts as a missed deadline, and blocks other re-plans.
    #[test]
    fn a_plan_is_applied_only_after_its_compute_time() {
        let mut started = vec![];
        let mut c = MpcController::new(
            policy(20, 0.0),
            0.002,
            |k, _x: &[f64], p: &mut AffinePolicy| {
                started.push(k);
                std::thread::sleep(std::time::Duration::from_millis(5));
                for t in k..20 {
                    p.u_mut(t)[0] = 1.0 + k as f64;
                }
                true
            },
        );
        let mut u = [0.0];
        let mut applied = vec![];
        for k in 0..8 {
            c.control(k, &[0.0], &mut u);
            applied.push(u[0]);
        }
        // Ticks 0–2 run the initial plan; the re-plan of tick 0 (≥ 5 ms, so
        // ready at tick 3) from tick 3; the next starts at tick 3.
        assert_eq!(&applied[..3], &[0.0, 0.0, 0.0]);
        assert_eq!(applied[3], 1.0);
        let stats = c.stats.clone();
        drop(c);
        assert_eq!(started[..2], [0, 3]);
        assert!(stats.missed_deadlines >= 2);
        assert!(stats.solve_s.iter().all(|w| *w >= 0.005));
    }
}
