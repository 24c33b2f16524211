//! One solve from a nominal: linearise, backward pass, line search and the
//! regularisation schedule (Tassa, Erez & Todorov 2012), with the observer's
//! per-iteration statistics and control.

use super::*;

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// The iteration loop from the current nominal trajectory, until a stopping
    /// criterion or `max_iterations` (counted over the whole solve).
    pub(super) fn iterate(
        &mut self,
        problem: &Problem<D, C>,
        observer: &mut dyn Observer,
        start: Instant,
    ) -> Status {
        let mut mu = self.settings.mu_init;
        let status = self.iterate_with(problem, observer, start, &mut mu);
        self.sol.mu = mu;
        status
    }

    /// [`Self::iterate`] with the regularisation in `mu` (left at its last value).
    pub(super) fn iterate_with(
        &mut self,
        problem: &Problem<D, C>,
        observer: &mut dyn Observer,
        start: Instant,
        mu: &mut f64,
    ) -> Status {
        let s = self.settings.clone();
        let mut delta = 1.0;
        let mut need_linearize = true;
        let alphas_max = 1 + ((s.min_step.ln() / s.step_factor.ln()).floor() as usize);
        let abandon_trials = problem.cost.is_nonnegative() && !s.step_interpolation;
        // NoiseWeights::Settled: the first pass sets the weights, later passes
        // keep them; at convergence on their objective one pass recomputes
        // them (`checking`), and the solve ends if none moved.
        let settle = problem.noise().is_some() && s.noise_weights == NoiseWeights::Settled;
        let mut checking = false;
        self.noise_frozen = false;
        for iter in (self.sol.iterations + 1)..=s.max_iterations {
            if let Some(limit) = s.time_limit_s {
                if start.elapsed().as_secs_f64() > limit {
                    return Status::TimeLimit;
                }
            }
            self.sol.iterations = iter;
            let mut stats = IterStats {
                iteration: iter,
                cost: self.sol.cost,
                expected_reduction: 0.0,
                actual_reduction: 0.0,
                step: 0.0,
                line_search_trials: 0,
                mu: *mu,
                feedforward_norm: 0.0,
                accepted: false,
                linearize_s: 0.0,
                backward_s: 0.0,
                forward_s: 0.0,
            };
            if need_linearize {
                let t = Instant::now();
                let finite = self.linearize(problem);
                stats.linearize_s = t.elapsed().as_secs_f64();
                self.sol.timings.linearize_s += stats.linearize_s;
                if !finite {
                    return Status::NonFinite;
                }
                need_linearize = false;
            }
            // Backward pass, raising μ until Q_uu is positive definite.
            let t = Instant::now();
            loop {
                match self.backward(problem, *mu) {
                    Backward::Done => break,
                    Backward::NotPositiveDefinite => {
                        increase(mu, &mut delta, &s);
                        if *mu > s.mu_max {
                            stats.backward_s = t.elapsed().as_secs_f64();
                            self.sol.timings.backward_s += stats.backward_s;
                            return Status::RegularizationLimit;
                        }
                    }
                }
            }
            stats.backward_s = t.elapsed().as_secs_f64();
            self.sol.timings.backward_s += stats.backward_s;
            let mut settled = false;
            if settle {
                if checking {
                    settled = self.noise_weights_settled(s.noise_weight_tol);
                    checking = false;
                }
                self.noise_frozen = true;
            }
            if problem.noise().is_some() {
                // The expected cost of the current plan under this pass's noise
                // weights: what the trials below compare with.
                self.sol.cost = self.cost_det + self.noise_cost(&self.sol.u);
                stats.cost = self.sol.cost;
            }
            stats.mu = *mu;
            stats.feedforward_norm = self.feedforward_norm();
            stats.expected_reduction = -(self.dv[0] + self.dv[1]);
            // Converged without a line search: the step is negligible, or the
            // unregularised model predicts less than the cost tolerance (at an
            // optimum every trial would be rejected: 11 wasted rollouts).
            let negligible_model =
                *mu == 0.0 && stats.expected_reduction < s.tol_rel_cost * self.sol.cost.abs();
            if settled || stats.feedforward_norm < s.tol_step || negligible_model {
                stats.accepted = false;
                if observer.observe(&stats) == Control::Stop {
                    return Status::StoppedByObserver;
                }
                if settled || !settle {
                    return Status::Converged;
                }
                // Converged on these weights: recompute them at this plan.
                self.begin_noise_check();
                checking = true;
                continue;
            }

            // Forward line search.
            let t = Instant::now();
            let j = self.sol.cost;
            let mut alpha = 1.0;
            let mut accepted = None;
            for trial in 0..alphas_max {
                if alpha < s.min_step {
                    break;
                }
                stats.line_search_trials = trial + 1;
                let expected = -(alpha * self.dv[0] + alpha * alpha * self.dv[1]);
                // Rejected for sure once a non-negative cost's partial sum passes
                // this (with a margin for rounding in the test below; the
                // interpolating search needs the whole trial cost).
                let abandon_above = if abandon_trials {
                    let armijo_bound = if expected > 0.0 {
                        j - s.armijo * expected
                    } else {
                        j
                    };
                    armijo_bound + 1e-12 * j.abs()
                } else {
                    f64::INFINITY
                };
                let jn_det = self.forward(problem, alpha, abandon_above);
                let jn = if problem.noise().is_some() {
                    jn_det + self.noise_cost(&self.u_trial)
                } else {
                    jn_det
                };
                let actual = j - jn;
                if jn.is_finite()
                    && actual > 0.0
                    && (expected <= 0.0 || actual >= s.armijo * expected)
                {
                    accepted = Some((alpha, jn, expected, actual));
                    self.cost_det = jn_det;
                    break;
                }
                alpha = next_step(alpha, j, jn, self.dv[0], &s);
            }
            stats.forward_s = t.elapsed().as_secs_f64();
            self.sol.timings.forward_s += stats.forward_s;
            match accepted {
                Some((alpha, jn, expected, actual)) => {
                    std::mem::swap(&mut self.sol.x, &mut self.x_trial);
                    std::mem::swap(&mut self.sol.u, &mut self.u_trial);
                    self.sol.cost = jn;
                    self.sol.cost_history.push(jn);
                    if alpha >= s.mu_decrease_from_step {
                        decrease(mu, &mut delta, &s);
                    } else if alpha < s.mu_increase_below_step {
                        increase(mu, &mut delta, &s);
                    }
                    need_linearize = true;
                    stats.accepted = true;
                    stats.step = alpha;
                    stats.cost = jn;
                    stats.expected_reduction = expected;
                    stats.actual_reduction = actual;
                    if observer.observe(&stats) == Control::Stop {
                        return Status::StoppedByObserver;
                    }
                    if actual < s.tol_rel_cost * j.abs() {
                        if !settle {
                            return Status::Converged;
                        }
                        self.begin_noise_check();
                        checking = true;
                    }
                }
                None => {
                    if observer.observe(&stats) == Control::Stop {
                        return Status::StoppedByObserver;
                    }
                    increase(mu, &mut delta, &s);
                    if *mu > s.mu_max {
                        return Status::LineSearchFailed;
                    }
                }
            }
        }
        Status::IterationLimit
    }

    /// Keeps the current noise weights aside and lets the next backward pass
    /// recompute them ([`NoiseWeights::Settled`]).
    fn begin_noise_check(&mut self) {
        self.noise_w_prev.copy_from_slice(&self.noise_w);
        self.noise_frozen = false;
    }

    /// Whether the recomputed weights moved by at most `tol` of the largest.
    fn noise_weights_settled(&self, tol: f64) -> bool {
        let largest = self
            .noise_w
            .iter()
            .chain(&self.noise_w_prev)
            .fold(0.0f64, |m, w| m.max(w.abs()));
        let moved = self
            .noise_w
            .iter()
            .zip(&self.noise_w_prev)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        moved <= tol * largest
    }
}
