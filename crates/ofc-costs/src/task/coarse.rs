//! The coarse stage of a cold solve (`[solver] coarse_steps`, the paper's
//! Sec. IV-C scheme): solve at K_c knots, resample, replay closed loop at K,
//! refine (docs/ofc-costs.md, "Coarse to fine").

use ilqg::Observer;

use super::{CoarseStage, ReachResult, Task};

impl Task {
    /// [`Self::solve_warm`] from `guess`, or [`Self::solve`] (a cold start,
    /// with the coarse stage) without one.
    pub fn solve_with(&self, guess: Option<&[f64]>, observer: &mut dyn Observer) -> ReachResult {
        match guess {
            Some(guess) => self.solve_warm(guess, observer),
            None => self.solve_from_start(&|t| t.initial_guess(), observer),
        }
    }

    /// A cold solve ([`Self::solve`]) whose initial guess is `start(task)`
    /// for the task it starts: the coarse stage's task if there is one, this
    /// task otherwise (e.g. the task's guess perturbed at rounding level, to
    /// measure how much a figure depends on the start).
    pub fn solve_from_start(
        &self,
        start: &dyn Fn(&Task) -> Vec<f64>,
        observer: &mut dyn Observer,
    ) -> ReachResult {
        let Some(coarse_steps) = self.config.coarse_steps() else {
            return self.solve_warm(&start(self), observer);
        };
        let clock = std::time::Instant::now();
        let coarse_task = self
            .variant(|c| {
                c.horizon.steps = coarse_steps;
                c.solver.coarse_steps = Some(0);
                c.noise = None;
                if c.weights.k_s > 0 {
                    // The same ramp duration (eq. 15), at least one knot.
                    let scaled = (c.weights.k_s * coarse_steps) as f64 / self.steps as f64;
                    c.weights.k_s = scaled.round().max(1.0) as usize;
                }
            })
            .expect("a coarse stage of a valid task is valid (validated K_c)");
        // Screening both bounds strategies costs K_c/K of what it costs at K,
        // so at K_c each runs to convergence and the lower cost goes on.
        let strategies: &[ilqg::BoundsStrategy] =
            if self.settings.bounds_strategy == ilqg::BoundsStrategy::BestOfBoth {
                &[
                    ilqg::BoundsStrategy::BoxQp,
                    ilqg::BoundsStrategy::UnconstrainedFirst,
                ]
            } else {
                &[self.settings.bounds_strategy]
            };
        let mut coarse: Option<ReachResult> = None;
        let mut coarse_iterations = 0;
        for &strategy in strategies {
            let t = coarse_task
                .variant(|c| c.settings_mut().bounds_strategy = strategy)
                .expect("another bounds strategy of a valid task is valid");
            let r = t.solve_warm(&start(&t), &mut ());
            coarse_iterations += r.solution.iterations;
            let better = |a: &ReachResult, b: &ReachResult| {
                let usable =
                    |r: &ReachResult| r.solution.status.is_converged() && r.cost.total.is_finite();
                (usable(a), -a.cost.total) > (usable(b), -b.cost.total)
            };
            if coarse.as_ref().is_none_or(|c| better(&r, c)) {
                coarse = Some(r);
            }
        }
        let coarse = coarse.expect("at least one strategy");
        let stage = CoarseStage {
            steps: coarse_steps,
            iterations: coarse_iterations,
            time_s: clock.elapsed().as_secs_f64(),
            converged: coarse.solution.status.is_converged(),
        };
        let guess =
            self.replay_controls(&coarse.policy.resample(coarse_task.dt, self.dt, self.steps));
        // The refinement: the box QP from the replay (no screening), within
        // what is left of a time limit (the limit is the whole solve's).
        let refine = self
            .variant(|c| {
                let s = c.settings_mut();
                if s.bounds_strategy == ilqg::BoundsStrategy::BestOfBoth {
                    s.bounds_strategy = ilqg::BoundsStrategy::BoxQp;
                }
                if let Some(limit) = s.time_limit_s.as_mut() {
                    *limit = (*limit - stage.time_s).max(1e-3);
                }
            })
            .expect("another bounds strategy or time limit of a valid task is valid");
        let mut r = match guess {
            Some(guess) => refine.solve_warm(&guess, observer),
            // The coarse plan does not replay at K (non-finite): solve at K
            // from the task's own guess, as without a coarse stage.
            None => self.solve_warm(&start(self), observer),
        };
        r.solution.timings.total_s += stage.time_s;
        r.coarse = Some(stage);
        r
    }

    /// The controls of `policy`'s closed-loop rollout from x0 on the task's
    /// dynamics (what the refinement of a coarse stage starts from), or
    /// `None` if the rollout is not finite.
    fn replay_controls(&self, policy: &ilqg::AffinePolicy) -> Option<Vec<f64>> {
        use ilqg::Step;
        let dynamics = self.dynamics();
        let mut ws = dynamics.workspace();
        let n = self.nq();
        let mut x = self.x0();
        let mut x_next = x.clone();
        let mut u = vec![0.0; self.steps * n];
        for (k, uk) in u.chunks_exact_mut(n).enumerate() {
            policy.control(k, &x, uk);
            dynamics.step(&mut ws, k, &x, uk, &mut x_next);
            std::mem::swap(&mut x, &mut x_next);
        }
        (u.iter().chain(&x).all(|v| v.is_finite())).then_some(u)
    }
}
