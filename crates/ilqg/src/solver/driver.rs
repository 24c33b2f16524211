//! Crate-internal entry points for a solver that runs the iteration loop
//! itself (the primal-dual solver): the first nominal, the control bounds'
//! phases, and the solution's bookkeeping.

use super::*;

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// Whether the control bounds are in force (false during the first phase
    /// of [`BoundsStrategy::UnconstrainedFirst`]).
    pub(crate) fn set_bounds_active(&mut self, active: bool) {
        self.bounds_active = active;
    }

    /// Ends the unconstrained phase of [`BoundsStrategy::UnconstrainedFirst`]:
    /// the bounds come into force, and a nominal that leaves them is clamped
    /// into them and rolled out again. Returns whether the nominal changed
    /// (false if it was inside), or `None` if the clamped rollout is not
    /// finite.
    pub(crate) fn enter_bounds(&mut self, problem: &Problem<D, C>) -> Option<bool> {
        self.bounds_active = true;
        let Some(b) = problem.bounds() else {
            return Some(false);
        };
        let (nu, kk) = (self.nu, self.horizon);
        let outside = (0..kk).any(|k| {
            let u = &self.sol.u[k * nu..(k + 1) * nu];
            (0..nu).any(|i| u[i] < b.lower[i] || u[i] > b.upper[i])
        });
        if !outside {
            return Some(false);
        }
        for k in 0..kk {
            b.clamp(&mut self.sol.u[k * nu..(k + 1) * nu]);
        }
        let j = self.rollout_nominal(problem);
        j.is_finite().then_some(true)
    }

    /// Sets the iteration count of the solve under way (a solver that runs
    /// the loop itself).
    pub(crate) fn set_iterations(&mut self, iterations: usize) {
        self.sol.iterations = iterations;
    }

    /// Sets the KKT residuals and the model decrease a solve ended with (a
    /// solver that runs the loop itself).
    pub(crate) fn set_kkt(&mut self, kkt: Option<KktResiduals>) {
        self.sol.kkt = kkt;
        self.sol.model_decrease = Some(self.model_decrease());
    }

    /// Sets the regularisation a solve ended with (a solver that runs the
    /// loop itself).
    pub(crate) fn set_mu(&mut self, mu: f64) {
        self.sol.mu = mu;
    }

    /// The first nominal: `u_init` (K·nu) clamped into the bounds and rolled
    /// out (or, with `rolled`, its rollout already in `x_trial` with that
    /// cost); the history, iteration count and timings start anew. Returns
    /// its cost (not finite if the rollout blew up).
    pub(crate) fn start_nominal(
        &mut self,
        problem: &Problem<D, C>,
        u_init: &[f64],
        rolled: Option<f64>,
        start: Instant,
    ) -> Result<f64, ProblemError> {
        let (nu, kk) = (self.nu, self.horizon);
        if u_init.len() != kk * nu {
            return Err(ProblemError::Dimension {
                what: "u_init (K·nu)",
                expected: kk * nu,
                got: u_init.len(),
            });
        }
        check_finite("u_init", u_init)?;
        if problem.noise().is_some() && self.noise.w.len() != kk * nu {
            self.noise.resize(kk * nu);
        }
        self.sol.cost_history.clear();
        self.sol.iterations = 0;
        self.sol.timings = Timings::default();
        self.sol.kkt = None;
        self.sol.model_decrease = None;
        self.sol.u.copy_from_slice(u_init);
        if let Some(b) = problem.bounds() {
            for k in 0..kk {
                b.clamp(&mut self.sol.u[k * nu..(k + 1) * nu]);
            }
        }
        self.sol.k_ff.fill(0.0);
        self.sol.gains.fill(0.0);
        Ok(match rolled {
            Some(j) => {
                self.sol.x.copy_from_slice(&self.x_trial);
                self.sol.timings.forward_s += start.elapsed().as_secs_f64();
                self.record_nominal(j)
            }
            None => self.rollout_nominal(problem),
        })
    }

    /// The paper's rule for the plan's feedback (Sec. III-C): a row of L_k
    /// whose control lies on its bound is zero. The box QP zeroes the rows of
    /// the controls it clamps; this also catches a control the last step
    /// moved onto its bound after that pass.
    pub(crate) fn zero_gains_on_bounds(&mut self, bounds: Option<&crate::ControlBounds>) {
        let Some(b) = bounds else {
            return;
        };
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        for k in 0..kk {
            for i in 0..nu {
                let u = self.sol.u[k * nu + i];
                if u <= b.lower[i] || u >= b.upper[i] {
                    let g = &mut self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
                    for j in 0..nx {
                        g[i + j * nu] = 0.0;
                    }
                }
            }
        }
    }

    /// Keeps the solution aside (a screened start), for
    /// [`Self::take_back_aside`] or [`Self::merge_aside_timings`].
    pub(crate) fn keep_aside(&mut self) {
        self.sol.copy_into(&mut self.best);
    }

    /// The cost of the solution kept aside.
    pub(crate) fn aside_cost(&self) -> f64 {
        self.best.cost
    }

    /// The solution kept aside becomes the current one again, with the time
    /// the current one took added to its timings.
    pub(crate) fn take_back_aside(&mut self) {
        std::mem::swap(&mut self.sol, &mut self.best);
        let other = self.best.timings;
        self.sol.timings += other;
    }

    /// The current solution goes on; the time the one kept aside took is
    /// added to its timings.
    pub(crate) fn merge_aside_timings(&mut self) {
        let other = self.best.timings;
        self.sol.timings += other;
    }
}
