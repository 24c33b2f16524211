//! One solve from a nominal: linearise, backward pass, line search and the
//! regularisation schedule (Tassa, Erez & Todorov 2012), with the observer's
//! per-iteration statistics and control.

use super::*;

/// The iteration loop's state between iterations: the regularisation
/// schedule and whether the nominal must be linearised again.
pub(crate) struct LoopState {
    /// The regularisation μ.
    pub(crate) mu: f64,
    /// The schedule's factor Δ.
    pub(crate) delta: f64,
    /// The nominal moved since its last linearisation.
    pub(crate) need_linearize: bool,
    /// The KKT residuals of the nominal, from its linearisation.
    pub(crate) kkt: Option<KktResiduals>,
    alphas_max: usize,
    abandon_trials: bool,
}

/// An accepted line-search trial.
pub(crate) struct Accepted {
    pub(crate) alpha: f64,
    /// Its cost (with the noise terms' expected cost, if any).
    pub(crate) cost: f64,
    pub(crate) cost_deterministic: f64,
    pub(crate) expected: f64,
    pub(crate) actual: f64,
}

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
        let mut st = self.loop_state(problem, *mu);
        // NoiseWeights::Settled: the first pass sets the weights, later passes
        // keep them; at convergence on their objective one pass recomputes
        // them (`checking`), and the solve ends if none moved.
        let settle = problem.noise().is_some() && s.noise_weights == NoiseWeights::Settled;
        let mut checking = false;
        self.noise.frozen = false;
        let status = 'solve: {
            for iter in (self.sol.iterations + 1)..=s.max_iterations {
                if let Some(limit) = s.time_limit_s {
                    if start.elapsed().as_secs_f64() > limit {
                        break 'solve Status::TimeLimit;
                    }
                }
                self.sol.iterations = iter;
                let mut stats = self.new_stats(iter, st.mu);
                let linearized = st.need_linearize;
                if !self.linearize_if_needed(problem, &mut st, &mut stats) {
                    break 'solve Status::NonFinite;
                }
                if linearized {
                    let r = self.stationarity(problem);
                    st.kkt = Some(KktResiduals {
                        stationarity: r.residual,
                        scale: r.scale,
                        feasibility: 0.0,
                        complementarity: 0.0,
                    });
                }
                stats.kkt = st.kkt;
                if let Err(status) = self.backward_regularized(problem, &mut st, &mut stats) {
                    break 'solve status;
                }
                let mut settled = false;
                if settle {
                    if checking {
                        settled = self.noise.settled(s.noise_weight_tol);
                        checking = false;
                    }
                    self.noise.frozen = true;
                }
                if problem.noise().is_some() {
                    // The expected cost of the current plan under this pass's noise
                    // weights: what the trials below compare with.
                    self.sol.cost = self.cost_det + self.noise_cost(&self.sol.u);
                    stats.cost = self.sol.cost;
                }
                // Converged without a line search: the step is negligible, or the
                // unregularised model predicts less than the cost tolerance (at an
                // optimum every trial would be rejected: 11 wasted rollouts); with
                // the KKT rule, the model's decrease is within its tolerance.
                let stop_here = match s.stopping {
                    Stopping::CostChange => {
                        let negligible_model = st.mu == 0.0
                            && stats.expected_reduction < s.tol_rel_cost * self.sol.cost.abs();
                        stats.feedforward_norm < s.tol_step || negligible_model
                    }
                    Stopping::Kkt => self.model_decrease() <= s.tol_stationarity,
                };
                if settled || stop_here {
                    stats.accepted = false;
                    if observer.observe(&stats) == Control::Stop {
                        break 'solve Status::StoppedByObserver;
                    }
                    if settled || !settle {
                        break 'solve Status::Converged;
                    }
                    // Converged on these weights: recompute them at this plan.
                    self.begin_noise_check();
                    checking = true;
                    continue;
                }
                let j = self.sol.cost;
                match self.line_search(problem, &st, &mut stats) {
                    Some(accepted) => {
                        self.take_step(&mut st, &accepted, &mut stats);
                        if observer.observe(&stats) == Control::Stop {
                            break 'solve Status::StoppedByObserver;
                        }
                        if s.stopping == Stopping::CostChange
                            && accepted.actual < s.tol_rel_cost * j.abs()
                        {
                            if !settle {
                                break 'solve Status::Converged;
                            }
                            self.begin_noise_check();
                            checking = true;
                        }
                    }
                    None => {
                        if observer.observe(&stats) == Control::Stop {
                            break 'solve Status::StoppedByObserver;
                        }
                        if let Err(status) = self.reject_step(&mut st) {
                            break 'solve status;
                        }
                    }
                }
            }
            Status::IterationLimit
        };
        *mu = st.mu;
        self.sol.kkt = st.kkt;
        self.sol.model_decrease = Some(self.model_decrease());
        status
    }

    /// The loop's state at its start, with regularisation `mu`.
    pub(crate) fn loop_state(&self, problem: &Problem<D, C>, mu: f64) -> LoopState {
        let s = &self.settings;
        LoopState {
            mu,
            delta: 1.0,
            need_linearize: true,
            kkt: None,
            alphas_max: 1 + ((s.min_step.ln() / s.step_factor.ln()).floor() as usize),
            abandon_trials: problem.cost.is_nonnegative() && !s.step_interpolation,
        }
    }

    /// An iteration's record before its phases run.
    pub(crate) fn new_stats(&self, iteration: usize, mu: f64) -> IterStats {
        IterStats {
            iteration,
            cost: self.sol.cost,
            expected_reduction: 0.0,
            actual_reduction: 0.0,
            step: 0.0,
            line_search_trials: 0,
            mu,
            feedforward_norm: 0.0,
            accepted: false,
            linearize_s: 0.0,
            backward_s: 0.0,
            forward_s: 0.0,
            kkt: None,
        }
    }

    /// Linearises the nominal if the last step moved it; false if a value is
    /// not finite.
    pub(crate) fn linearize_if_needed(
        &mut self,
        problem: &Problem<D, C>,
        st: &mut LoopState,
        stats: &mut IterStats,
    ) -> bool {
        if !st.need_linearize {
            return true;
        }
        let t = Instant::now();
        let finite = self.linearize(problem);
        stats.linearize_s = t.elapsed().as_secs_f64();
        self.sol.timings.linearize_s += stats.linearize_s;
        st.need_linearize = false;
        finite
    }

    /// The backward pass, raising μ until Q̃_uu is positive definite; the
    /// expected reduction and the feedforward norm into `stats`.
    pub(crate) fn backward_regularized(
        &mut self,
        problem: &Problem<D, C>,
        st: &mut LoopState,
        stats: &mut IterStats,
    ) -> Result<(), Status> {
        let t = Instant::now();
        let result = loop {
            match self.backward(problem, st.mu) {
                Backward::Done => break Ok(()),
                Backward::NotPositiveDefinite => {
                    increase(&mut st.mu, &mut st.delta, &self.settings);
                    if st.mu > self.settings.mu_max {
                        break Err(Status::RegularizationLimit);
                    }
                }
            }
        };
        stats.backward_s = t.elapsed().as_secs_f64();
        self.sol.timings.backward_s += stats.backward_s;
        stats.mu = st.mu;
        stats.feedforward_norm = self.feedforward_norm();
        stats.expected_reduction = -(self.dv[0] + self.dv[1]);
        result
    }

    /// The forward line search from the nominal: the first step length whose
    /// closed-loop rollout lowers the cost enough (Armijo), or `None`.
    pub(crate) fn line_search(
        &mut self,
        problem: &Problem<D, C>,
        st: &LoopState,
        stats: &mut IterStats,
    ) -> Option<Accepted> {
        let (min_step, armijo) = (self.settings.min_step, self.settings.armijo);
        let t = Instant::now();
        let j = self.sol.cost;
        let mut alpha = 1.0;
        let mut accepted = None;
        for trial in 0..st.alphas_max {
            if alpha < min_step {
                break;
            }
            stats.line_search_trials = trial + 1;
            let expected = -(alpha * self.dv[0] + alpha * alpha * self.dv[1]);
            // Rejected for sure once a non-negative cost's partial sum passes
            // this (with a margin for rounding in the test below; the
            // interpolating search needs the whole trial cost).
            let abandon_above = if st.abandon_trials {
                let armijo_bound = if expected > 0.0 {
                    j - armijo * expected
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
            if jn.is_finite() && actual > 0.0 && (expected <= 0.0 || actual >= armijo * expected) {
                accepted = Some(Accepted {
                    alpha,
                    cost: jn,
                    cost_deterministic: jn_det,
                    expected,
                    actual,
                });
                break;
            }
            alpha = next_step(alpha, j, jn, self.dv[0], &self.settings);
        }
        stats.forward_s = t.elapsed().as_secs_f64();
        self.sol.timings.forward_s += stats.forward_s;
        accepted
    }

    /// The full step's rollout, accepted if its cost is finite and within
    /// `rounding` · (1 + |J|) of the nominal's: a step whose predicted
    /// decrease no line search can measure (a solver whose multipliers moved,
    /// so that the primal must follow them).
    pub(crate) fn rounding_step(
        &mut self,
        problem: &Problem<D, C>,
        rounding: f64,
    ) -> Option<Accepted> {
        let j = self.sol.cost;
        let t = Instant::now();
        let jn = self.forward(problem, 1.0, f64::INFINITY);
        self.sol.timings.forward_s += t.elapsed().as_secs_f64();
        (jn.is_finite() && jn <= j + 10.0 * rounding * (1.0 + j.abs())).then(|| Accepted {
            alpha: 1.0,
            cost: jn,
            cost_deterministic: jn,
            expected: -(self.dv[0] + self.dv[1]),
            actual: j - jn,
        })
    }

    /// The accepted trial becomes the nominal; the schedule moves μ by the
    /// step length (trust-region rule).
    pub(crate) fn take_step(&mut self, st: &mut LoopState, a: &Accepted, stats: &mut IterStats) {
        let s = &self.settings;
        self.cost_det = a.cost_deterministic;
        std::mem::swap(&mut self.sol.x, &mut self.x_trial);
        std::mem::swap(&mut self.sol.u, &mut self.u_trial);
        self.sol.cost = a.cost;
        self.sol.cost_history.push(a.cost);
        if a.alpha >= s.mu_decrease_from_step {
            decrease(&mut st.mu, &mut st.delta, s);
        } else if a.alpha < s.mu_increase_below_step {
            increase(&mut st.mu, &mut st.delta, s);
        }
        st.need_linearize = true;
        stats.accepted = true;
        stats.step = a.alpha;
        stats.cost = a.cost;
        stats.expected_reduction = a.expected;
        stats.actual_reduction = a.actual;
    }

    /// The decrease the last backward pass's model predicts for its full
    /// step, −Σ kᵀQ_u, relative to 1 + |J| ([`Stopping::Kkt`]).
    pub(crate) fn model_decrease(&self) -> f64 {
        (-self.dv[0]).max(0.0) / (1.0 + self.sol.cost.abs())
    }

    /// No step length was accepted: μ rises, up to `mu_max`.
    pub(crate) fn reject_step(&mut self, st: &mut LoopState) -> Result<(), Status> {
        increase(&mut st.mu, &mut st.delta, &self.settings);
        if st.mu > self.settings.mu_max {
            Err(Status::LineSearchFailed)
        } else {
            Ok(())
        }
    }

    /// Keeps the current noise weights aside and lets the next backward pass
    /// recompute them ([`NoiseWeights::Settled`]).
    fn begin_noise_check(&mut self) {
        self.noise.begin_check();
    }
}
