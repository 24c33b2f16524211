//! The box-constrained QP of control-limited DDP (Tassa, Mansard & Todorov,
//! "Control-limited differential dynamic programming", ICRA 2014):
//! `min_x ½ xᵀ H x + gᵀ x  s.t.  lower ≤ x ≤ upper`, by projected Newton with an
//! Armijo line search on the projected path. Small and dense (x is one knot's
//! control), hand-written loops, no allocation after construction.

/// Scratch space and results of the box QP for dimension n.
#[derive(Clone, Debug)]
pub(crate) struct BoxQp {
    n: usize,
    grad: Vec<f64>,
    search: Vec<f64>,
    trial: Vec<f64>,
    rhs: Vec<f64>,
    /// Indices of the free (unclamped) variables at the solution.
    pub free: Vec<usize>,
    /// Number of free variables.
    pub nfree: usize,
    /// Cholesky factor of H restricted to the free set (nfree × nfree, column-major).
    pub chol: Vec<f64>,
    clamped: Vec<bool>,
    /// The clamped set `chol` was factored for, while `factor_valid`: H does not
    /// change within one solve, so the same free set gives the same factor.
    factored: Vec<bool>,
    factor_valid: bool,
}

const MAX_ITER: usize = 100;
const MIN_GRAD: f64 = 1e-10;
const MIN_REL_IMPROVE: f64 = 1e-12;
const STEP_DEC: f64 = 0.6;
const MIN_STEP: f64 = 1e-22;
const ARMIJO: f64 = 0.1;

fn value(n: usize, h: &[f64], g: &[f64], x: &[f64]) -> f64 {
    let mut v = 0.0;
    for j in 0..n {
        let mut hx = 0.0;
        for i in 0..n {
            hx += h[i + j * n] * x[i];
        }
        v += x[j] * (g[j] + 0.5 * hx);
    }
    v
}

impl BoxQp {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            n,
            grad: vec![0.0; n],
            search: vec![0.0; n],
            trial: vec![0.0; n],
            rhs: vec![0.0; n],
            free: vec![0; n],
            nfree: 0,
            chol: vec![0.0; n * n],
            clamped: vec![false; n],
            factored: vec![false; n],
            factor_valid: false,
        }
    }

    /// Factors H on the current free set into `self.chol`; false if not PD.
    fn factor_free(&mut self, h: &[f64]) -> bool {
        let n = self.n;
        let mut nf = 0;
        for i in 0..n {
            if !self.clamped[i] {
                self.free[nf] = i;
                nf += 1;
            }
        }
        self.nfree = nf;
        if self.factor_valid && self.factored == self.clamped {
            return true;
        }
        for (b, &j) in self.free[..nf].iter().enumerate() {
            for (a, &i) in self.free[..nf].iter().enumerate() {
                self.chol[a + b * nf] = h[i + j * n];
            }
        }
        self.factor_valid = cholesky(&mut self.chol[..nf * nf], nf);
        self.factored.copy_from_slice(&self.clamped);
        self.factor_valid
    }

    /// Solves `L Lᵀ y = b` on the free set (b of length nfree).
    pub(crate) fn solve_free(&self, b: &mut [f64]) {
        self.solve_free_rows(b, 1);
    }

    /// Solves `L Lᵀ Y = B` on the free set for `cols` right-hand sides at once,
    /// B stored transposed (row a of B at `bt[a·cols..(a+1)·cols]`): forward and
    /// back substitution row by row, each column through exactly the operations
    /// of a one-column solve (bit-identical to it), the columns' dependency chains
    /// side by side instead of one after the other.
    pub(crate) fn solve_free_rows(&self, bt: &mut [f64], cols: usize) {
        let nf = self.nfree;
        let l = &self.chol[..nf * nf];
        let bt = &mut bt[..nf * cols];
        for i in 0..nf {
            let (done, rest) = bt.split_at_mut(i * cols);
            let row = &mut rest[..cols];
            for k in 0..i {
                let lik = l[i + k * nf];
                for (r, d) in row.iter_mut().zip(&done[k * cols..(k + 1) * cols]) {
                    *r -= lik * d;
                }
            }
            let lii = l[i + i * nf];
            for r in row.iter_mut() {
                *r /= lii;
            }
        }
        for i in (0..nf).rev() {
            let (head, tail) = bt.split_at_mut((i + 1) * cols);
            let row = &mut head[i * cols..];
            for k in (i + 1)..nf {
                let lki = l[k + i * nf];
                for (r, d) in row
                    .iter_mut()
                    .zip(&tail[(k - i - 1) * cols..(k - i) * cols])
                {
                    *r -= lki * d;
                }
            }
            let lii = l[i + i * nf];
            for r in row.iter_mut() {
                *r /= lii;
            }
        }
    }

    fn set_clamped(&mut self, x: &[f64], lower: &[f64], upper: &[f64]) {
        for i in 0..self.n {
            self.clamped[i] = (x[i] <= lower[i] && self.grad[i] > 0.0)
                || (x[i] >= upper[i] && self.grad[i] < 0.0);
        }
    }

    fn gradient(&mut self, h: &[f64], g: &[f64], x: &[f64]) {
        let n = self.n;
        self.grad.copy_from_slice(g);
        for j in 0..n {
            let xj = x[j];
            for i in 0..n {
                self.grad[i] += h[i + j * n] * xj;
            }
        }
    }

    /// Solves the QP; `x` holds the warm start on entry and the solution on exit.
    /// On success `free`/`nfree`/`chol` describe the free set at the solution.
    /// Returns false if H restricted to a free set is not positive definite.
    pub(crate) fn solve(
        &mut self,
        h: &[f64],
        g: &[f64],
        lower: &[f64],
        upper: &[f64],
        x: &mut [f64],
    ) -> bool {
        let n = self.n;
        self.factor_valid = false;
        for i in 0..n {
            x[i] = x[i].clamp(lower[i], upper[i]);
        }
        let mut val = value(n, h, g, x);
        for iter in 0..MAX_ITER {
            self.gradient(h, g, x);
            self.set_clamped(x, lower, upper);
            if self.clamped.iter().all(|&c| c) {
                break;
            }
            if !self.factor_free(h) {
                return false;
            }
            let nf = self.nfree;
            let gnorm: f64 = self.free[..nf]
                .iter()
                .map(|&i| self.grad[i] * self.grad[i])
                .sum::<f64>()
                .sqrt();
            if gnorm < MIN_GRAD {
                break;
            }
            // Newton step on the free set with the clamped variables fixed:
            // x_f* = −H_ff⁻¹ (g_f + H_fc x_c).
            for (a, &i) in self.free[..nf].iter().enumerate() {
                let mut r = g[i];
                for j in 0..n {
                    if self.clamped[j] {
                        r += h[i + j * n] * x[j];
                    }
                }
                self.rhs[a] = r;
            }
            let mut rhs = std::mem::take(&mut self.rhs);
            self.solve_free(&mut rhs[..nf]);
            self.search.fill(0.0);
            for (a, &i) in self.free[..nf].iter().enumerate() {
                self.search[i] = -rhs[a] - x[i];
            }
            self.rhs = rhs;
            let sdotg: f64 = (0..n).map(|i| self.search[i] * self.grad[i]).sum();
            if sdotg >= 0.0 {
                break;
            }
            let mut step = 1.0;
            let accepted = loop {
                for i in 0..n {
                    self.trial[i] = (x[i] + step * self.search[i]).clamp(lower[i], upper[i]);
                }
                let vt = value(n, h, g, &self.trial);
                if (vt - val) / (step * sdotg) >= ARMIJO {
                    break Some(vt);
                }
                step *= STEP_DEC;
                if step < MIN_STEP {
                    break None;
                }
            };
            let Some(vt) = accepted else { break };
            x.copy_from_slice(&self.trial);
            let old = val;
            val = vt;
            if iter > 0 && (old - val) < MIN_REL_IMPROVE * old.abs() {
                break;
            }
        }
        // The free set and factor at the solution, for the feedback gains.
        self.gradient(h, g, x);
        self.set_clamped(x, lower, upper);
        self.factor_free(h)
    }
}

/// In-place Cholesky (lower), column-major; false on a non-positive pivot.
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j + j * n];
        for k in 0..j {
            d -= a[j + k * n] * a[j + k * n];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        for i in (j + 1)..n {
            let mut s = a[i + j * n];
            for k in 0..j {
                s -= a[i + k * n] * a[j + k * n];
            }
            a[i + j * n] = s / d;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook one-column solve `L Lᵀ y = b` (the reference for the
    /// row-by-row multi-column one).
    fn chol_solve(l: &[f64], n: usize, b: &mut [f64]) {
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i + k * n] * b[k];
            }
            b[i] = s / l[i + i * n];
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for k in (i + 1)..n {
                s -= l[k + i * n] * b[k];
            }
            b[i] = s / l[i + i * n];
        }
    }

    #[test]
    fn unconstrained_solution_is_newton_step() {
        let h = [2.0, 0.5, 0.5, 1.0];
        let g = [-1.0, 0.3];
        let mut qp = BoxQp::new(2);
        let mut x = [0.0, 0.0];
        assert!(qp.solve(&h, &g, &[-10.0; 2], &[10.0; 2], &mut x));
        // H x = −g
        assert!((2.0 * x[0] + 0.5 * x[1] + g[0]).abs() < 1e-12);
        assert!((0.5 * x[0] + 1.0 * x[1] + g[1]).abs() < 1e-12);
        assert_eq!(qp.nfree, 2);
    }

    /// A deterministic SPD matrix and gradient of dimension n.
    fn random_qp(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut st = seed;
        let mut rnd = || {
            st = st
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((st >> 11) as f64) / (1u64 << 53) as f64 - 0.5
        };
        let b: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
        let mut h = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                for k in 0..n {
                    h[i + j * n] += b[k + i * n] * b[k + j * n];
                }
            }
            h[j + j * n] += 0.1;
        }
        let g = (0..n).map(|_| 3.0 * rnd()).collect();
        (h, g)
    }

    #[test]
    fn multi_column_solve_is_bit_identical_to_single_solves() {
        let (n, cols) = (7, 14);
        let (h, g) = random_qp(n, 3);
        let mut qp = BoxQp::new(n);
        let mut x = vec![0.0; n];
        assert!(qp.solve(&h, &g, &[-0.4; 7], &[0.4; 7], &mut x));
        let nf = qp.nfree;
        assert!(
            nf > 0 && nf < n,
            "want a partly clamped solution, nfree = {nf}"
        );
        let b: Vec<f64> = (0..nf * cols).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut rows = b.clone(); // row a of B at rows[a·cols..]
        qp.solve_free_rows(&mut rows, cols);
        for c in 0..cols {
            let mut col: Vec<f64> = (0..nf).map(|a| b[c + a * cols]).collect();
            chol_solve(&qp.chol[..nf * nf], nf, &mut col);
            for a in 0..nf {
                assert_eq!(rows[c + a * cols].to_bits(), col[a].to_bits());
            }
        }
    }

    #[test]
    fn factor_at_the_solution_is_of_its_free_set() {
        // The factor is reused while the clamped set is unchanged; at the end it
        // must be the factor of H on the final free set, also across solves.
        let n = 7;
        let mut qp = BoxQp::new(n);
        let mut x = vec![0.0; n];
        for seed in 0..40 {
            // Every other QP is the previous one scaled by 2, warm-started at its
            // solution: same clamped set from the start, different factor.
            let (mut h, mut g) = random_qp(n, seed / 2);
            if seed % 2 == 1 {
                h.iter_mut().chain(g.iter_mut()).for_each(|v| *v *= 2.0);
            } else {
                x.fill(0.0);
            }
            assert!(qp.solve(&h, &g, &[-0.3; 7], &[0.5; 7], &mut x));
            let nf = qp.nfree;
            let mut fresh = vec![0.0; nf * nf];
            for (b, &j) in qp.free[..nf].iter().enumerate() {
                for (a, &i) in qp.free[..nf].iter().enumerate() {
                    fresh[a + b * nf] = h[i + j * n];
                }
            }
            assert!(cholesky(&mut fresh, nf));
            for j in 0..nf {
                for i in j..nf {
                    assert_eq!(fresh[i + j * nf], qp.chol[i + j * nf], "seed {seed}");
                }
            }
            // KKT: free gradient zero, clamped ones pointing out of the box.
            for i in 0..n {
                let gi: f64 = g[i] + (0..n).map(|j| h[i + j * n] * x[j]).sum::<f64>();
                if qp.free[..nf].contains(&i) {
                    assert!(gi.abs() < 1e-9, "seed {seed}: free gradient {gi}");
                } else {
                    assert!(
                        (x[i] <= -0.3 && gi >= 0.0) || (x[i] >= 0.5 && gi <= 0.0),
                        "seed {seed}: clamped x{i} = {} with gradient {gi}",
                        x[i]
                    );
                }
            }
        }
    }

    #[test]
    fn active_bound_is_clamped_and_kkt_holds() {
        let h = [1.0, 0.0, 0.0, 1.0];
        let g = [-5.0, 2.0];
        let mut qp = BoxQp::new(2);
        let mut x = [0.0, 0.0];
        assert!(qp.solve(&h, &g, &[-1.0, -1.0], &[1.0, 1.0], &mut x));
        assert_eq!(x, [1.0, -1.0]);
        assert_eq!(qp.nfree, 0);
    }
}
