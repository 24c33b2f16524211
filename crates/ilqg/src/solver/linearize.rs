//! Derivatives of the dynamics and the cost along the nominal trajectory.

use super::*;

/// The stored linearisation along the nominal: dynamics (Z or G_k per knot) and
/// cost derivatives (l_x, l_u, l_xx, l_uu, l_ux per knot).
pub(super) struct Linearization {
    /// Per knot: Z = [f_x f_u] (nx × nz), or G_k (n × nz) with a second-order structure.
    pub(super) fz: Vec<f64>,
    /// Scratch of the default `linearize_second_order` (nx × nz).
    pub(super) lin_scratch: Vec<f64>,
    pub(super) lx: Vec<f64>,
    pub(super) lu: Vec<f64>,
    pub(super) lxx: Vec<f64>,
    pub(super) luu: Vec<f64>,
    pub(super) lux: Vec<f64>,
}

impl<D: Dynamics, C: Cost> Solver<D, C> {
    /// Linearises dynamics and cost along the nominal trajectory; false if any
    /// value is not finite. With `settings.threads > 1` the knots are split into
    /// contiguous blocks linearised in parallel (rayon), each with its own
    /// workspaces: the results are bit-identical to the sequential run.
    pub(super) fn linearize(&mut self, problem: &Problem<D, C>) -> bool {
        let (nx, kk) = (self.nx, self.horizon);
        let stored = self.stored_structure();
        let threads = self.settings.threads.clamp(1, kk);
        let mut finite = true;
        if threads == 1 {
            finite &= linearize_knots(
                problem,
                0,
                KnotsMut {
                    x: &self.sol.x[..kk * nx],
                    u: &self.sol.u,
                    fz: &mut self.lin.fz,
                    lx: &mut self.lin.lx[..kk * nx],
                    lu: &mut self.lin.lu,
                    lxx: &mut self.lin.lxx[..kk * nx * nx],
                    luu: &mut self.lin.luu,
                    lux: &mut self.lin.lux,
                },
                &mut self.dyn_ws,
                &mut self.cost_ws,
                &mut self.x_trial[..nx],
                &mut self.lin.lin_scratch,
                stored.is_some(),
            );
        } else {
            finite &= self.linearize_parallel(problem, threads);
        }
        let xk = &self.sol.x[kk * nx..];
        let l = problem.cost.terminal_derivatives(
            &mut self.cost_ws,
            xk,
            &mut self.lin.lx[kk * nx..],
            view_mut(&mut self.lin.lxx[kk * nx * nx..], nx, nx),
        );
        finite &= l.is_finite()
            && all_finite(&self.lin.lx[kk * nx..])
            && all_finite(&self.lin.lxx[kk * nx * nx..]);
        finite
    }

    /// The cost's derivatives along the nominal again, the dynamics' kept
    /// (the cost changed, the trajectory did not: new multipliers or
    /// penalties of an augmented Lagrangian); false if a value is not
    /// finite.
    pub(crate) fn relinearize_cost(&mut self, problem: &Problem<D, C>) -> bool {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let t = Instant::now();
        let mut finite = true;
        for k in 0..kk {
            let d = StageDerivatives {
                lx: &mut self.lin.lx[k * nx..(k + 1) * nx],
                lu: &mut self.lin.lu[k * nu..(k + 1) * nu],
                lxx: view_mut(&mut self.lin.lxx[k * nx * nx..(k + 1) * nx * nx], nx, nx),
                luu: view_mut(&mut self.lin.luu[k * nu * nu..(k + 1) * nu * nu], nu, nu),
                lux: view_mut(&mut self.lin.lux[k * nu * nx..(k + 1) * nu * nx], nu, nx),
            };
            let xk = &self.sol.x[k * nx..(k + 1) * nx];
            let uk = &self.sol.u[k * nu..(k + 1) * nu];
            let l = problem
                .cost
                .running_derivatives(&mut self.cost_ws, k, xk, uk, d);
            finite &= l.is_finite()
                && all_finite(&self.lin.lx[k * nx..(k + 1) * nx])
                && all_finite(&self.lin.lu[k * nu..(k + 1) * nu])
                && all_finite(&self.lin.lxx[k * nx * nx..(k + 1) * nx * nx])
                && all_finite(&self.lin.luu[k * nu * nu..(k + 1) * nu * nu])
                && all_finite(&self.lin.lux[k * nu * nx..(k + 1) * nu * nx]);
        }
        let l = problem.cost.terminal_derivatives(
            &mut self.cost_ws,
            &self.sol.x[kk * nx..],
            &mut self.lin.lx[kk * nx..],
            view_mut(&mut self.lin.lxx[kk * nx * nx..], nx, nx),
        );
        finite &= l.is_finite()
            && all_finite(&self.lin.lx[kk * nx..])
            && all_finite(&self.lin.lxx[kk * nx * nx..]);
        self.sol.timings.linearize_s += t.elapsed().as_secs_f64();
        finite
    }

    /// The cost of the nominal trajectory again (the cost changed, the
    /// trajectory did not); it becomes the solution's cost.
    pub(crate) fn reevaluate_cost(&mut self, problem: &Problem<D, C>) -> f64 {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let mut j = 0.0;
        for k in 0..kk {
            j += problem.cost.running(
                &mut self.cost_ws,
                k,
                &self.sol.x[k * nx..(k + 1) * nx],
                &self.sol.u[k * nu..(k + 1) * nu],
            );
        }
        j += problem
            .cost
            .terminal(&mut self.cost_ws, &self.sol.x[kk * nx..]);
        self.sol.cost = j;
        self.cost_det = j;
        j
    }

    /// The knots in `threads` contiguous blocks, linearised in parallel
    /// (rayon), each with its own workspaces; false if a value is not finite.
    #[cfg(feature = "parallel")]
    fn linearize_parallel(&mut self, problem: &Problem<D, C>, threads: usize) -> bool {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let nz = nx + nu;
        let stored = self.stored_structure();
        let stride = self.fz_stride();
        while self.pool.len() < threads {
            self.pool.push((
                problem.dynamics.workspace(),
                problem.cost.workspace(),
                vec![0.0; nx + nx * nz],
            ));
        }
        let per = kk.div_ceil(threads);
        let mut results = [true; 64];
        let results = &mut results[..threads.min(64)];
        let chunks = self.sol.x[..kk * nx]
            .chunks(per * nx)
            .zip(self.sol.u.chunks(per * nu))
            .zip(self.lin.fz.chunks_mut(per * stride))
            .zip(self.lin.lx[..kk * nx].chunks_mut(per * nx))
            .zip(self.lin.lu.chunks_mut(per * nu))
            .zip(self.lin.lxx[..kk * nx * nx].chunks_mut(per * nx * nx))
            .zip(self.lin.luu.chunks_mut(per * nu * nu))
            .zip(self.lin.lux.chunks_mut(per * nu * nx));
        let pool = &mut self.pool;
        let structured = stored.is_some();
        rayon::scope(|scope| {
            for (c, (((((((((x, u), fz), lx), lu), lxx), luu), lux), res), ws)) in chunks
                .zip(results.iter_mut())
                .zip(pool.iter_mut())
                .enumerate()
            {
                let knots = KnotsMut {
                    x,
                    u,
                    fz,
                    lx,
                    lu,
                    lxx,
                    luu,
                    lux,
                };
                let (d, cw, scratch) = ws;
                let (x_next, lin) = scratch.split_at_mut(nx);
                scope.spawn(move |_| {
                    *res = linearize_knots(problem, c * per, knots, d, cw, x_next, lin, structured)
                });
            }
        });
        results.iter().all(|r| *r)
    }

    /// Without the `parallel` feature, `Settings::validate` refuses threads > 1.
    #[cfg(not(feature = "parallel"))]
    fn linearize_parallel(&mut self, _: &Problem<D, C>, _: usize) -> bool {
        unreachable!("threads > 1 is refused without the `parallel` feature")
    }
}

/// Entries per knot of the stored linearisation: G_k (n × nz) with a stored
/// second-order structure, else Z = [f_x f_u] (nx × nz).
pub(super) fn knot_stride(nx: usize, nu: usize, structured: bool) -> usize {
    let rows = if structured { nx / 2 } else { nx };
    rows * (nx + nu)
}

/// Per-knot inputs and outputs of a block of consecutive knots.
pub(super) struct KnotsMut<'a> {
    x: &'a [f64],
    u: &'a [f64],
    fz: &'a mut [f64],
    lx: &'a mut [f64],
    lu: &'a mut [f64],
    lxx: &'a mut [f64],
    luu: &'a mut [f64],
    lux: &'a mut [f64],
}

/// Linearises the knots of a block starting at knot `k0`; false if a value is not finite.
#[allow(clippy::too_many_arguments)]
pub(super) fn linearize_knots<D: Dynamics, C: Cost>(
    problem: &Problem<D, C>,
    k0: usize,
    b: KnotsMut<'_>,
    dws: &mut D::Workspace,
    cws: &mut C::Workspace,
    scratch: &mut [f64],
    lin_scratch: &mut [f64],
    structured: bool,
) -> bool {
    let (nx, nu) = (problem.nx(), problem.nu());
    let nz = nx + nu;
    let stride = knot_stride(nx, nu, structured);
    let mut finite = true;
    for i in 0..b.u.len() / nu {
        let k = k0 + i;
        let xk = &b.x[i * nx..(i + 1) * nx];
        let uk = &b.u[i * nu..(i + 1) * nu];
        let fz = &mut b.fz[i * stride..(i + 1) * stride];
        if structured {
            let (fx, fu) = lin_scratch.split_at_mut(nx * nx);
            problem.dynamics.linearize_second_order(
                dws,
                k,
                xk,
                uk,
                scratch,
                view_mut(fz, nx / 2, nz),
                view_mut(fx, nx, nx),
                view_mut(fu, nx, nu),
            );
        } else {
            let (fx, fu) = fz.split_at_mut(nx * nx);
            problem.dynamics.linearize(
                dws,
                k,
                xk,
                uk,
                scratch,
                view_mut(fx, nx, nx),
                view_mut(fu, nx, nu),
            );
        }
        let d = StageDerivatives {
            lx: &mut b.lx[i * nx..(i + 1) * nx],
            lu: &mut b.lu[i * nu..(i + 1) * nu],
            lxx: view_mut(&mut b.lxx[i * nx * nx..(i + 1) * nx * nx], nx, nx),
            luu: view_mut(&mut b.luu[i * nu * nu..(i + 1) * nu * nu], nu, nu),
            lux: view_mut(&mut b.lux[i * nu * nx..(i + 1) * nu * nx], nu, nx),
        };
        let l = problem.cost.running_derivatives(cws, k, xk, uk, d);
        // Checked per knot while the outputs are still in cache.
        finite &= l.is_finite()
            && all_finite(fz)
            && all_finite(&b.lx[i * nx..(i + 1) * nx])
            && all_finite(&b.lu[i * nu..(i + 1) * nu])
            && all_finite(&b.lxx[i * nx * nx..(i + 1) * nx * nx])
            && all_finite(&b.luu[i * nu * nu..(i + 1) * nu * nu])
            && all_finite(&b.lux[i * nu * nx..(i + 1) * nu * nx]);
    }
    finite
}

/// True if no entry is NaN or ±∞ (no early exit: the loop vectorises, and in the
/// solver the answer is almost always true).
#[inline]
pub(super) fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}
