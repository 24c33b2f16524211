//! A re-plan's plan on its own knots, in flat buffers sized once for the
//! reach (the solver's layout): read as the next re-plan's warm start, taken
//! over from a coarser grid, and written into the control-grid plan in place.

use ilqg::AffinePolicy;

/// A plan on the re-plan knots in flat buffers (the solver's layout), sized
/// once for the whole reach: a re-plan reads and writes it without allocating.
#[derive(Clone, Debug)]
pub(super) struct KnotPlan {
    pub(super) nx: usize,
    pub(super) nu: usize,
    /// Knots held; knot 0 is re-plan knot `start`.
    pub(super) len: usize,
    pub(super) start: usize,
    /// x̄: (len + 1)·nx.
    pub(super) x: Vec<f64>,
    /// ū: len·nu.
    pub(super) u: Vec<f64>,
    /// L per knot, column-major nu × nx (entry (i, j) at j·nu + i).
    pub(super) gains: Vec<f64>,
}

impl KnotPlan {
    pub(super) fn from_solution(sol: &ilqg::Solution) -> Self {
        Self {
            nx: sol.nx(),
            nu: sol.nu(),
            len: sol.horizon(),
            start: 0,
            x: sol.x_nominal().to_vec(),
            u: sol.u_nominal().to_vec(),
            gains: sol.feedback_gains_flat().to_vec(),
        }
    }

    /// Takes `sol` (a solve of the knots from `start` on) in place.
    pub(super) fn copy_from(&mut self, sol: &ilqg::Solution, start: usize) {
        let (nx, nu, len) = (self.nx, self.nu, sol.horizon());
        self.x[..(len + 1) * nx].copy_from_slice(sol.x_nominal());
        self.u[..len * nu].copy_from_slice(sol.u_nominal());
        self.gains[..len * nu * nx].copy_from_slice(sol.feedback_gains_flat());
        self.len = len;
        self.start = start;
    }

    /// `coarse` (a plan of `c` of these knots per knot) on this grid from knot
    /// `start` to the end of the reach, in place: x̄ interpolated linearly, ū
    /// and L held.
    pub(super) fn resample_from(&mut self, coarse: &KnotPlan, c: usize, start: usize) {
        let (nx, nu) = (self.nx, self.nu);
        let end = (coarse.start + coarse.len) * c;
        let len = end - start;
        let rel = |i: usize| i - coarse.start * c;
        for i in 0..=len {
            let t = rel(start + i);
            let (a, r) = (t / c, t % c);
            let dst = &mut self.x[i * nx..(i + 1) * nx];
            let xa = &coarse.x[a * nx..(a + 1) * nx];
            if r == 0 {
                dst.copy_from_slice(xa);
            } else {
                let w = r as f64 / c as f64;
                let xb = &coarse.x[(a + 1) * nx..(a + 2) * nx];
                for ((d, va), vb) in dst.iter_mut().zip(xa).zip(xb) {
                    *d = (1.0 - w) * va + w * vb;
                }
            }
            if i < len {
                self.u[i * nu..(i + 1) * nu].copy_from_slice(&coarse.u[a * nu..(a + 1) * nu]);
                self.gains[i * nu * nx..(i + 1) * nu * nx]
                    .copy_from_slice(&coarse.gains[a * nu * nx..(a + 1) * nu * nx]);
            }
        }
        self.len = len;
        self.start = start;
    }

    /// u = ū_i + L_i (x − x̄_i) at knot `i` of the plan (unclamped).
    pub(super) fn control(&self, i: usize, x: &[f64], u: &mut [f64]) {
        let (nx, nu) = (self.nx, self.nu);
        let i = i.min(self.len - 1);
        u.copy_from_slice(&self.u[i * nu..(i + 1) * nu]);
        let xbar = &self.x[i * nx..(i + 1) * nx];
        let gains = &self.gains[i * nu * nx..(i + 1) * nu * nx];
        for ((xj, xbj), lj) in x.iter().zip(xbar).zip(gains.chunks_exact(nu)) {
            let dx = xj - xbj;
            for (ui, l) in u.iter_mut().zip(lj) {
                *ui += l * dx;
            }
        }
    }

    /// Writes the plan into `out` (the control grid, `m` ticks per knot) from
    /// tick `base + m · start` on, in place, up to `out`'s end: x̄ interpolated
    /// linearly between knots, ū and L held (what [`AffinePolicy::resample`]
    /// gives).
    pub(super) fn write_into(&self, m: usize, base: usize, out: &mut AffinePolicy) {
        let (nx, nu) = (self.nx, self.nu);
        let tick0 = base + self.start * m;
        let end = (self.len * m).min(out.horizon().saturating_sub(tick0));
        for t in 0..=end {
            let (a, r) = (t / m, t % m);
            let dst = &mut out.x_nominal[tick0 + t];
            let xa = &self.x[a * nx..(a + 1) * nx];
            if r == 0 {
                dst.copy_from_slice(xa);
            } else {
                let w = r as f64 / m as f64;
                let xb = &self.x[(a + 1) * nx..(a + 2) * nx];
                for ((d, va), vb) in dst.iter_mut().zip(xa).zip(xb) {
                    *d = (1.0 - w) * va + w * vb;
                }
            }
            if t == end {
                break;
            }
            out.u_nominal[tick0 + t].copy_from_slice(&self.u[a * nu..(a + 1) * nu]);
            let g = &self.gains[a * nu * nx..(a + 1) * nu * nx];
            for (i, row) in out.feedback_gains[tick0 + t].iter_mut().enumerate() {
                for (j, v) in row.iter_mut().enumerate() {
                    *v = g[j * nu + i];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan of 4 knots, nx = 2, nu = 1, with distinct numbers everywhere.
    fn plan() -> KnotPlan {
        KnotPlan {
            nx: 2,
            nu: 1,
            len: 4,
            start: 0,
            x: (0..10).map(|i| i as f64 * 0.5).collect(),
            u: vec![1.0, 2.0, 3.0, 4.0],
            gains: (0..8).map(|i| -(i as f64)).collect(),
        }
    }

    fn as_policy(p: &KnotPlan) -> AffinePolicy {
        AffinePolicy {
            x_nominal: p.x.chunks(2).map(<[f64]>::to_vec).collect(),
            u_nominal: p.u.chunks(1).map(<[f64]>::to_vec).collect(),
            feedback_gains: p.gains.chunks(2).map(|g| vec![g.to_vec()]).collect(),
            u_min: vec![f64::NEG_INFINITY],
            u_max: vec![f64::INFINITY],
        }
    }

    /// Writing a knot plan into the control grid in place gives what
    /// `AffinePolicy::resample` gives (x̄ linear, ū and L held).
    #[test]
    fn write_into_is_the_resampled_policy() {
        let p = plan();
        let expected = as_policy(&p).resample(0.01, 0.002, 20);
        let mut out = as_policy(&plan()).resample(0.01, 0.002, 20);
        for v in out.x_nominal.iter_mut().flatten() {
            *v = f64::NAN;
        }
        p.write_into(5, 0, &mut out);
        for (a, b) in out
            .x_nominal
            .iter()
            .flatten()
            .zip(expected.x_nominal.iter().flatten())
        {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert_eq!(out.u_nominal, expected.u_nominal);
        assert_eq!(out.feedback_gains, expected.feedback_gains);
    }

    /// The hand-over from the coarse grid: knots 2.. of the fine grid (2 fine
    /// knots per coarse knot) are the coarse plan's, interpolated and held.
    #[test]
    fn resample_from_takes_the_coarse_plan_over() {
        let coarse = plan();
        let mut fine = KnotPlan {
            len: 8,
            x: vec![0.0; 18],
            u: vec![0.0; 8],
            gains: vec![0.0; 16],
            ..plan()
        };
        fine.resample_from(&coarse, 2, 3);
        assert_eq!((fine.start, fine.len), (3, 5));
        // Fine knot 3 is halfway between coarse knots 1 and 2.
        assert_eq!(&fine.x[..2], &[(1.0 + 2.0) / 2.0, (1.5 + 2.5) / 2.0]);
        assert_eq!(&fine.x[2..4], &coarse.x[4..6]); // fine knot 4 = coarse knot 2
        assert_eq!(&fine.u[..3], &[2.0, 3.0, 3.0]);
        assert_eq!(&fine.gains[..2], &coarse.gains[2..4]);
        assert_eq!(&fine.x[10..12], &coarse.x[8..10]); // the final state
    }
}
