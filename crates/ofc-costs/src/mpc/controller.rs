//! The MPC controller a control loop calls (after MuJoCo MPC's planner and
//! agent): it owns the re-planner ([`ReachMpc`]) and the plans, answers
//! "torques from the measured state" on the caller's clock, and applies a new
//! plan only from the tick after it is ready. The plans themselves live in a
//! [`PlanSwitch`], which a control thread can own on its own while the
//! re-planner runs on another ([`MpcController::into_parts`]).

use std::time::Instant;

use ilqg::AffinePolicy;
use serde::Serialize;

use super::{DisturbanceObserver, MpcSettings, ReachMpc};
use crate::task::{Task, TaskError};

/// The law in force and the next plan, applied from its first tick:
/// `u = clamp(ū_k + L_k (x − x̄_k))` of the newest plan whose tick has come,
/// less the disturbance observer's estimate when there is one
/// ([`DisturbanceObserver`], `[mpc] disturbance_gain`). Two buffers of the
/// whole plan, swapped (a switch allocates nothing).
#[derive(Clone, Debug)]
pub struct PlanSwitch {
    /// The disturbance observer of the control side, if any.
    observer: Option<DisturbanceObserver>,
    active: AffinePolicy,
    next: AffinePolicy,
    /// The tick from which `next` applies (`None`: nothing pending).
    next_from: Option<usize>,
    /// The tick from which the plan in force applies.
    active_from: usize,
    /// Plans switched in.
    switched: usize,
}

impl PlanSwitch {
    /// In force: `plan` (the whole reach on the control grid, and any hold).
    pub fn new(plan: AffinePolicy) -> Self {
        Self {
            observer: None,
            next: plan.clone(),
            active: plan,
            next_from: None,
            active_from: 0,
            switched: 0,
        }
    }

    /// With the disturbance observer `observer` on the torques it gives.
    pub fn with_observer(mut self, observer: Option<DisturbanceObserver>) -> Self {
        self.observer = observer;
        self
    }

    /// The disturbance observer, if any.
    pub fn observer(&self) -> Option<&DisturbanceObserver> {
        self.observer.as_ref()
    }

    /// The tick from which the plan in force applies (0 for the first).
    pub fn plan_from(&self) -> usize {
        self.active_from
    }

    /// The plan in force.
    pub fn plan(&self) -> &AffinePolicy {
        &self.active
    }

    /// The plan waiting for its tick, and that tick.
    pub fn pending(&self) -> Option<(&AffinePolicy, usize)> {
        self.next_from.map(|t| (&self.next, t))
    }

    /// The buffer a new plan is written into (the plan in force is not
    /// touched); [`Self::publish`] then says from which tick it applies.
    /// Ticks before the ones written may hold an older plan: only the ticks
    /// from the published one on are read.
    pub fn next_mut(&mut self) -> &mut AffinePolicy {
        &mut self.next
    }

    /// The plan written into [`Self::next_mut`] applies from `tick` on.
    pub fn publish(&mut self, tick: usize) {
        self.next_from = Some(tick);
    }

    /// Writes the newest due plan's law at `tick` (the pending plan once its
    /// tick has come; the last knot's law past the end); true when it
    /// switched to a new plan at this tick.
    pub fn control(&mut self, tick: usize, x: &[f64], u: &mut [f64]) -> bool {
        let switched = self.advance(tick);
        self.active
            .control(tick.min(self.active.horizon() - 1), x, u);
        if let Some(o) = self.observer.as_mut() {
            o.apply(tick, x, u);
        }
        switched
    }

    /// Switches to the pending plan if its tick has come; true if it did.
    pub fn advance(&mut self, tick: usize) -> bool {
        let due = matches!(self.next_from, Some(t) if tick >= t);
        if due {
            std::mem::swap(&mut self.active, &mut self.next);
            self.active_from = self.next_from.take().unwrap_or(tick);
            self.switched += 1;
        }
        due
    }

    /// Plans switched in since construction or [`Self::reset`].
    pub fn switched(&self) -> usize {
        self.switched
    }

    /// Back to `plan`, nothing pending (in place).
    pub fn reset(&mut self, plan: &AffinePolicy) {
        self.active.copy_from(plan);
        self.next.copy_from(plan);
        self.next_from = None;
        self.active_from = 0;
        self.switched = 0;
        if let Some(o) = self.observer.as_mut() {
            o.reset();
        }
    }
}

/// What the re-plans of one or more reaches cost.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MpcStats {
    /// Wall time of every re-plan that gave a plan (s), in order.
    pub solve_s: Vec<f64>,
    /// Re-plans that took longer than one control period.
    pub missed_deadlines: usize,
    /// Plans applied (switched in).
    pub applied: usize,
    /// Re-plans whose solve diverged (the previous plan stayed in force).
    pub failed: usize,
}

impl MpcStats {
    /// The `p`-quantile (0 ≤ p ≤ 1) of the re-plan times (s), the
    /// nearest-rank sample; 0 with none.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.solve_s.is_empty() {
            return 0.0;
        }
        let mut v = self.solve_s.clone();
        v.sort_by(f64::total_cmp);
        let i = ((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1);
        v[i]
    }

    /// Adds `other`'s re-plans (another reach).
    pub fn extend(&mut self, other: &MpcStats) {
        self.solve_s.extend_from_slice(&other.solve_s);
        self.missed_deadlines += other.missed_deadlines;
        self.applied += other.applied;
        self.failed += other.failed;
    }

    /// "re-plan p50 / p99 / max (ms); missed deadlines of re-plans".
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

/// Control ticks of `dt` after a re-plan of `wall_s` started until its plan
/// applies: the first tick after it would have finished (at least the next).
pub fn ticks_until_ready(wall_s: f64, dt: f64) -> usize {
    ((wall_s / dt).ceil() as usize).max(1)
}

/// Model-predictive OFC for a control loop (module docs): the reach, and its
/// receding hold, re-planned from the measured state while the arm moves.
///
/// ```no_run
/// # fn main() -> Result<(), ofc_costs::TaskError> {
/// let task = ofc_costs::Task::from_toml_file("configs/tasks/wam4_center.toml")?;
/// let offline = task.solve(&mut ()).policy;
/// let mut mpc = ofc_costs::MpcController::new(&task, &offline, task.config.mpc.clone(), 0)?;
/// let (mut x, mut u) = (task.x0(), vec![0.0; task.nq()]);
/// for k in 0..task.steps {
///     mpc.step(k as f64 * task.dt, &x, &mut u); // re-plans on its grid, then the law
///     // … send u to the robot, read the next x …
/// #   x = offline.x(k + 1).to_vec();
/// }
/// println!("{}", mpc.stats().summary());
/// # Ok(()) }
/// ```
#[derive(Debug)]
pub struct MpcController {
    planner: ReachMpc,
    law: PlanSwitch,
    /// The plan before the reach (the offline plan and its hold), for reset.
    initial: AffinePolicy,
    dt: f64,
    hold_ticks: usize,
    stats: MpcStats,
}

impl MpcController {
    /// The controller of `task` from `offline` (its solved plan), re-planned
    /// by `settings`, its plan covering `hold_ticks` control ticks after the
    /// reach (0: none, and no receding hold; with `hold_knots` = 0 the hold
    /// applies the last knot's law).
    pub fn new(
        task: &Task,
        offline: &AffinePolicy,
        mut settings: MpcSettings,
        hold_ticks: usize,
    ) -> Result<Self, TaskError> {
        if hold_ticks == 0 {
            settings.hold_knots = 0;
        }
        let observer = DisturbanceObserver::for_task(task, &settings);
        let planner = ReachMpc::new(task, offline, settings)?;
        let initial = super::with_hold(offline, hold_ticks);
        Ok(Self {
            planner,
            law: PlanSwitch::new(initial.clone()).with_observer(observer),
            initial,
            dt: task.dt,
            hold_ticks,
            stats: MpcStats::default(),
        })
    }

    /// The control tick of time `t` (s since the reach started).
    pub fn tick(&self, t: f64) -> usize {
        (t / self.dt).round().max(0.0) as usize
    }

    /// The torques for the state `x` measured at time `t` (s since the reach
    /// started), on the caller's clock: the newest plan due, then (when no
    /// plan is pending) a re-plan from `x` if `t` is on the re-plan grid,
    /// whose plan applies from the next tick. The re-plan runs inside the
    /// call; to run it beside the loop, see [`Self::into_parts`].
    pub fn step(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        self.step_tick(self.tick(t), x, u, |_| 1);
    }

    /// As [`Self::step`] at control tick `tick`, with a simulated honest
    /// clock: a re-plan of wall time w applies from the tick
    /// [`ticks_until_ready`] after it started, as on a robot with one solver
    /// thread beside the loop, and no other re-plan starts before then.
    pub fn step_timed(&mut self, tick: usize, x: &[f64], u: &mut [f64]) {
        let dt = self.dt;
        self.step_tick(tick, x, u, |w| ticks_until_ready(w, dt));
    }

    fn step_tick(&mut self, tick: usize, x: &[f64], u: &mut [f64], delay: impl Fn(f64) -> usize) {
        // The plan due at this tick first: a re-plan writes the spare buffer.
        if self.law.advance(tick) {
            self.stats.applied += 1;
        }
        if self.law.pending().is_none() {
            let failed = self.planner.failed_replans();
            let start = Instant::now();
            let done = self.planner.replan(tick, x, self.law.next_mut());
            let w = start.elapsed().as_secs_f64();
            self.stats.failed += self.planner.failed_replans() - failed;
            if done {
                self.stats.solve_s.push(w);
                if w > self.dt {
                    self.stats.missed_deadlines += 1;
                }
                self.law.publish(tick + delay(w));
            }
        }
        self.law.control(tick, x, u);
    }

    /// The disturbance observer's estimate d̂ (N m), if it runs.
    pub fn disturbance_estimate(&self) -> Option<&[f64]> {
        self.law.observer().map(DisturbanceObserver::estimate)
    }

    /// The plan in force.
    pub fn plan(&self) -> &AffinePolicy {
        self.law.plan()
    }

    /// The plan waiting for its tick, and that tick.
    pub fn pending(&self) -> Option<(&AffinePolicy, usize)> {
        self.law.pending()
    }

    /// What the re-plans cost since construction or [`Self::reset`].
    pub fn stats(&self) -> &MpcStats {
        &self.stats
    }

    /// Whether the plan covers a hold after the reach (`hold_ticks` > 0).
    pub fn holds(&self) -> bool {
        self.hold_ticks > 0
    }

    /// The control period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Back to the plan before the reach, for the next reach of the same task.
    pub fn reset(&mut self) {
        self.planner.reset();
        self.law.reset(&self.initial);
        self.stats = MpcStats::default();
    }

    /// The re-planner and the plans apart, to re-plan on a thread of its own
    /// beside the control loop: the worker calls
    /// `planner.replan(tick, x, spare)` on the latest measured (tick, x) into
    /// a plan buffer of its own (a clone of `law.plan()`), then hands it to
    /// the loop's [`PlanSwitch`] (`next_mut().copy_from(spare)`, `publish`
    /// from the tick after the loop's current one). Both are `Send`
    /// (`examples/mpc_loop.rs` in `ofc-costs`).
    pub fn into_parts(self) -> (ReachMpc, PlanSwitch) {
        (self.planner, self.law)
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

    /// A re-plan that takes 5 ms at a 2 ms period applies 3 ticks after it
    /// started; one of 1 µs applies at the next tick.
    #[test]
    fn a_replan_applies_from_the_first_tick_after_it_is_ready() {
        assert_eq!(ticks_until_ready(0.005, 0.002), 3);
        assert_eq!(ticks_until_ready(1e-6, 0.002), 1);
        assert_eq!(ticks_until_ready(0.0, 0.002), 1);
    }

    /// The switch applies the pending plan from its tick on, not before, and
    /// the last knot's law past the end.
    #[test]
    fn the_switch_applies_a_plan_from_its_tick() {
        let mut s = PlanSwitch::new(policy(10, 1.0));
        let mut u = [0.0];
        s.next_mut().copy_from(&policy(10, 2.0));
        s.publish(4);
        assert_eq!(s.pending().map(|(_, t)| t), Some(4));
        for k in 0..4 {
            assert!(!s.control(k, &[0.0], &mut u));
            assert_eq!(u[0], 1.0, "tick {k}");
        }
        assert!(s.control(4, &[0.0], &mut u));
        assert_eq!((u[0], s.switched(), s.plan_from()), (2.0, 1, 4));
        s.control(50, &[0.0], &mut u);
        assert_eq!(u[0], 2.0);
        s.reset(&policy(10, 3.0));
        s.control(0, &[0.0], &mut u);
        assert_eq!((u[0], s.switched(), s.pending().is_none()), (3.0, 0, true));
    }

    #[test]
    fn the_controller_and_its_parts_can_move_to_another_thread() {
        fn send<T: Send>() {}
        send::<MpcController>();
        send::<ReachMpc>();
        send::<PlanSwitch>();
    }

    #[test]
    fn the_stats_quantiles_are_nearest_rank() {
        let s = MpcStats {
            solve_s: vec![3.0, 1.0, 2.0, 4.0],
            ..MpcStats::default()
        };
        assert_eq!(
            (s.quantile(0.0), s.quantile(0.5), s.quantile(1.0)),
            (1.0, 3.0, 4.0)
        );
        assert_eq!(MpcStats::default().quantile(0.99), 0.0);
    }
}
