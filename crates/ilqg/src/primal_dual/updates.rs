//! The primal-dual solver's outer updates and residuals: the KKT residuals
//! of the nominal, the multipliers' and the penalties' updates once a
//! subproblem is solved, and the end of a solve.

use super::*;
use crate::IterStats;

impl<D: Dynamics, C: Cost, G: Constraints> PrimalDualSolver<D, C, G> {
    /// The subproblem is solved to its tolerance ω: the multipliers move
    /// (the violation is within η) or the penalties grow, then the cost is
    /// re-evaluated and re-linearised and the backward pass runs again.
    /// `Err(status)` ends the solve (a violation that growing penalties no
    /// longer halve, a non-finite cost, a failed backward pass).
    pub(super) fn outer_update(
        &mut self,
        problem: &mut ConstrainedProblem<D, C, G>,
        kkt: KktResiduals,
        v: &mut LoopVars,
        stats: &mut IterStats,
        observer: &mut dyn Observer,
        (floor_s, floor_p): (f64, f64),
    ) -> Result<(), Status> {
        if kkt.feasibility <= v.eta {
            self.update_multipliers(problem);
            let r = v.rho / self.rho_ref();
            v.omega = (v.omega / r).max(floor_s);
            v.eta = (v.eta / r.powf(0.9)).max(floor_p);
        } else {
            let at_max = self.grow_penalties(problem);
            v.rho = problem.penalty_scale();
            (v.omega, v.eta) = self.tolerances_at(v.rho);
            if at_max {
                if kkt.feasibility > 0.5 * v.violation_at_max {
                    stats.kkt = Some(kkt);
                    let _ = observer.observe(stats);
                    return Err(Status::ConstraintViolation);
                }
                v.violation_at_max = kkt.feasibility;
            }
        }
        v.updates += 1;
        let st = &mut v.st;
        self.inner.reevaluate_cost(&problem.inner);
        if !self.inner.relinearize_cost(&problem.inner) {
            return Err(Status::NonFinite);
        }
        st.kkt = Some(self.residuals(problem));
        self.inner.backward_regularized(&problem.inner, st, stats)?;
        stats.cost = self.inner.solution().cost;
        Ok(())
    }

    /// The KKT residuals of the nominal: stationarity of L_A (the Lagrangian
    /// at λ = max(0, λ_e + ρ c)) from its linearisation, the largest violation
    /// and the complementarity.
    pub(super) fn residuals(&mut self, problem: &ConstrainedProblem<D, C, G>) -> KktResiduals {
        let r = self.inner.stationarity(&problem.inner);
        let c = self.constraint_residuals(problem);
        KktResiduals {
            stationarity: r.residual,
            scale: r.scale,
            feasibility: c.feasibility,
            complementarity: c.complementarity,
        }
    }

    pub(super) fn constraint_residuals(
        &mut self,
        problem: &ConstrainedProblem<D, C, G>,
    ) -> Residuals {
        let p = &problem.inner;
        let (nx, nu, kk) = (p.nx(), p.nu(), p.horizon());
        let (x, u) = {
            let s = self.inner.solution();
            (s.x_nominal(), s.u_nominal())
        };
        let cost = &p.cost;
        let (mut feasibility, mut complementarity) = (0.0f64, 0.0f64);
        for k in 0..=kk {
            let m = evaluate_at(
                &cost.constraints,
                &mut self.constraint_ws,
                &mut self.c,
                (x, u),
                (nx, nu, kk),
                k,
            );
            if m == 0 {
                continue;
            }
            let slot = cost.slot(k);
            for (i, &ci) in self.c[..m].iter().enumerate() {
                let lambda = (cost.multipliers[slot + i] + cost.penalties[slot + i] * ci).max(0.0);
                if ci.is_nan() {
                    feasibility = f64::NAN;
                }
                feasibility = feasibility.max(ci);
                if lambda > 0.0 && ci < 0.0 {
                    complementarity = complementarity.max(lambda.min(-ci));
                }
            }
        }
        Residuals {
            feasibility,
            complementarity,
        }
    }

    /// λ_e ← max(0, λ_e + ρ c) at the nominal.
    pub(super) fn update_multipliers(&mut self, problem: &mut ConstrainedProblem<D, C, G>) {
        let p = &mut problem.inner;
        let (nx, nu, kk) = (p.nx(), p.nu(), p.horizon());
        let (x, u) = {
            let s = self.inner.solution();
            (s.x_nominal(), s.u_nominal())
        };
        let cost = &mut p.cost;
        for k in 0..=kk {
            let m = evaluate_at(
                &cost.constraints,
                &mut self.constraint_ws,
                &mut self.c,
                (x, u),
                (nx, nu, kk),
                k,
            );
            if m == 0 {
                continue;
            }
            let slot = cost.slot(k);
            for i in 0..m {
                let j = slot + i;
                cost.multipliers[j] =
                    (cost.multipliers[j] + cost.penalties[j] * self.c[i]).max(0.0);
            }
        }
    }

    /// ρ ← min(ρ · factor, ρ_max) for every constraint of the problem's
    /// window; whether all were at the maximum already.
    pub(super) fn grow_penalties(&mut self, problem: &mut ConstrainedProblem<D, C, G>) -> bool {
        let p = &mut problem.inner;
        let kk = p.horizon();
        let cost = &mut p.cost;
        let mut at_max = true;
        for k in 0..=kk {
            let m = cost.constraints.len(k);
            let slot = cost.slot(k);
            for rho in &mut cost.penalties[slot..slot + m] {
                let grown = (*rho * self.pd.penalty_factor).min(self.pd.penalty_max);
                if grown > *rho {
                    at_max = false;
                }
                *rho = grown;
            }
        }
        at_max
    }

    pub(super) fn finish(
        &mut self,
        problem: &ConstrainedProblem<D, C, G>,
        status: Status,
        start: Instant,
    ) {
        let updates = self.sol.outer_iterations;
        self.inner.zero_gains_on_bounds(problem.inner.bounds());
        self.inner.solution().copy_into(&mut self.sol);
        let p = &problem.inner;
        let (nx, nu, kk) = (p.nx(), p.nu(), p.horizon());
        let cost = problem.cost();
        let (x, u) = (self.sol.x_nominal(), self.sol.u_nominal());
        let mut j = 0.0;
        for k in 0..kk {
            j += cost.running(
                &mut self.cost_ws,
                k,
                &x[k * nx..(k + 1) * nx],
                &u[k * nu..(k + 1) * nu],
            );
        }
        j += cost.terminal(&mut self.cost_ws, &x[kk * nx..]);
        let violation = problem.violation(&mut self.constraint_ws, x, u, &mut self.c);
        self.sol.cost = j;
        self.sol.status = status;
        self.sol.outer_iterations = updates;
        self.sol.constraint_violation = violation;
        self.sol.timings.total_s = start.elapsed().as_secs_f64();
    }
}

/// c_k of the nominal (x, u) into `c` (knot-major, `dims` = (nx, nu, K); no
/// control at k = K); returns the number of constraints at k.
pub(super) fn evaluate_at<G: Constraints>(
    constraints: &G,
    ws: &mut G::Workspace,
    c: &mut [f64],
    (x, u): (&[f64], &[f64]),
    (nx, nu, kk): (usize, usize, usize),
    k: usize,
) -> usize {
    let m = constraints.len(k);
    if m > 0 {
        let uk = if k < kk {
            &u[k * nu..(k + 1) * nu]
        } else {
            &[]
        };
        constraints.evaluate(ws, k, &x[k * nx..(k + 1) * nx], uk, &mut c[..m]);
    }
    m
}
