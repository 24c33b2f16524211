//! The closed-loop rollout u = ū + α k + L (x − x̄) and the line-search step.

use super::*;

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// The closed-loop trial rollout at step α; its cost, or ∞ if it is not
    /// finite or (for a non-negative cost) its partial sum passed `abandon_above`,
    /// where the rollout stops: such a trial is rejected whatever follows.
    pub(super) fn forward(
        &mut self,
        problem: &Problem<D, C>,
        alpha: f64,
        abandon_above: f64,
    ) -> f64 {
        let bounds = self.active_bounds(problem);
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        self.x_trial[..nx].copy_from_slice(problem.x0());
        let mut j = 0.0;
        for k in 0..kk {
            let (head, tail) = self.x_trial.split_at_mut((k + 1) * nx);
            let xk = &head[k * nx..];
            let xbar = &self.sol.x[k * nx..(k + 1) * nx];
            let ut = &mut self.u_trial[k * nu..(k + 1) * nu];
            let ubar = &self.sol.u[k * nu..(k + 1) * nu];
            let kf = &self.sol.k_ff[k * nu..(k + 1) * nu];
            let gains = &self.sol.gains[k * nu * nx..(k + 1) * nu * nx];
            for ((u, ub), kfi) in ut.iter_mut().zip(ubar).zip(kf) {
                *u = ub + alpha * kfi;
            }
            for ((xj, xbj), lj) in xk.iter().zip(xbar).zip(gains.chunks_exact(nu)) {
                let dx = xj - xbj;
                for (u, l) in ut.iter_mut().zip(lj) {
                    *u += l * dx;
                }
            }
            if let Some(b) = bounds {
                b.clamp(ut);
            }
            j += problem.cost.running(&mut self.cost_ws, k, xk, ut);
            problem
                .dynamics
                .step(&mut self.dyn_ws, k, xk, ut, &mut tail[..nx]);
            if !j.is_finite() || j > abandon_above {
                return f64::INFINITY;
            }
        }
        j += problem
            .cost
            .terminal(&mut self.cost_ws, &self.x_trial[kk * nx..]);
        if j.is_finite() && self.x_trial.iter().all(|v| v.is_finite()) {
            j
        } else {
            f64::INFINITY
        }
    }
}

pub(super) fn rollout_open_loop<D: Dynamics, C: Cost>(
    problem: &Problem<D, C>,
    dws: &mut D::Workspace,
    cws: &mut C::Workspace,
    u: &[f64],
    x: &mut [f64],
) -> f64 {
    let (nx, nu, kk) = (problem.nx(), problem.nu(), problem.horizon());
    x[..nx].copy_from_slice(problem.x0());
    let mut j = 0.0;
    for k in 0..kk {
        let (head, tail) = x.split_at_mut((k + 1) * nx);
        let xk = &head[k * nx..];
        let uk = &u[k * nu..(k + 1) * nu];
        j += problem.cost.running(cws, k, xk, uk);
        problem.dynamics.step(dws, k, xk, uk, &mut tail[..nx]);
    }
    j += problem.cost.terminal(cws, &x[kk * nx..]);
    if j.is_finite() && x.iter().all(|v| v.is_finite()) {
        j
    } else {
        f64::NAN
    }
}

/// The next line-search step after α was rejected with cost `jn` (from `j`):
/// β·α, or (with `step_interpolation`) the minimiser of the quadratic through
/// J(0) = j, J'(0) = dv₁ and J(α) = jn when that is shorter, but at least α/10
/// (Nocedal & Wright, Sec. 3.5). A rollout that blew up goes straight to α/10
/// instead of halving its way down.
pub(super) fn next_step(alpha: f64, j: f64, jn: f64, dv1: f64, s: &Settings) -> f64 {
    let halved = alpha * s.step_factor;
    if !s.step_interpolation {
        return halved;
    }
    let floor = 0.1 * alpha;
    if !jn.is_finite() {
        return floor.min(halved);
    }
    let curvature = (jn - j - dv1 * alpha) / (alpha * alpha);
    if curvature <= 0.0 || dv1 >= 0.0 {
        return halved;
    }
    (-dv1 / (2.0 * curvature)).clamp(floor.min(halved), halved)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_search_step_follows_the_fitted_quadratic_within_its_bounds() {
        let s = Settings {
            step_interpolation: true,
            ..Settings::default()
        };
        // J(α) = 10 − 2α + cα²: rejected at α = 1 with J(1) = 10 + 0.5 → c = 2.5,
        // minimiser 0.4 (inside [0.1, 0.5]).
        assert!((next_step(1.0, 10.0, 10.5, -2.0, &s) - 0.4).abs() < 1e-12);
        // Far above the model: not below α/10.
        assert!((next_step(1.0, 10.0, 1e6, -2.0, &s) - 0.1).abs() < 1e-12);
        assert!((next_step(0.5, 10.0, f64::INFINITY, -2.0, &s) - 0.05).abs() < 1e-12);
        // Barely above: never longer than β·α.
        assert!((next_step(1.0, 10.0, 8.5, -2.0, &s) - 0.5).abs() < 1e-12);
        // Plain backtracking when switched off.
        let plain = Settings::default();
        assert!((next_step(1.0, 10.0, 1e6, -2.0, &plain) - 0.5).abs() < 1e-12);
    }
}
