//! Dense Cholesky for the small (n ≤ ~10) symmetric positive-definite mass matrix,
//! column-major, in place, without allocation.

/// Factors the n×n column-major SPD matrix `a` in place: on success the lower
/// triangle holds L with A = L Lᵀ (the strict upper triangle is left untouched).
/// Returns `Err(k)` at the first non-positive pivot k.
#[inline]
pub fn cholesky_in_place(a: &mut [f64], n: usize) -> Result<(), usize> {
    debug_assert!(a.len() >= n * n);
    for j in 0..n {
        let mut d = a[j + j * n];
        for k in 0..j {
            let l = a[j + k * n];
            d -= l * l;
        }
        if d.is_nan() || d <= 0.0 || d.is_infinite() {
            return Err(j);
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        let inv = 1.0 / d;
        for i in (j + 1)..n {
            let mut s = a[i + j * n];
            for k in 0..j {
                s -= a[i + k * n] * a[j + k * n];
            }
            a[i + j * n] = s * inv;
        }
    }
    Ok(())
}

/// Solves L Lᵀ x = b in place for one right-hand side `b` (length n).
#[inline]
pub fn cholesky_solve_in_place(l: &[f64], n: usize, b: &mut [f64]) {
    // forward: L y = b
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i + k * n] * b[k];
        }
        b[i] = s / l[i + i * n];
    }
    // backward: Lᵀ x = y
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[k + i * n] * b[k];
        }
        b[i] = s / l[i + i * n];
    }
}

/// Writes A⁻¹ (n×n, column-major, full) from the Cholesky factor `l` into `inv`.
/// Column j solves L Lᵀ x = e_j; the forward substitution starts at row j (the
/// entries above are zero), with the same arithmetic as
/// [`cholesky_solve_in_place`] on the rest, so the result is bit-identical.
/// The n columns are advanced row by row together: each column's chain of
/// dependent divisions is the same, but the chains overlap instead of running
/// one after the other.
#[inline]
pub fn cholesky_inverse(l: &[f64], n: usize, inv: &mut [f64]) {
    let inv = &mut inv[..n * n];
    let l = &l[..n * n];
    inv.fill(0.0);
    // Forward: L y_j = e_j, rows i ≥ j of column j.
    for i in 0..n {
        let lii = l[i + i * n];
        for j in 0..=i {
            let col = &mut inv[j * n..(j + 1) * n];
            let mut s = if i == j { 1.0 } else { 0.0 };
            for k in j..i {
                s -= l[i + k * n] * col[k];
            }
            col[i] = s / lii;
        }
    }
    // Backward: Lᵀ x_j = y_j, every row.
    for i in (0..n).rev() {
        let lii = l[i + i * n];
        for j in 0..n {
            let col = &mut inv[j * n..(j + 1) * n];
            let mut s = col[i];
            for k in (i + 1)..n {
                s -= l[k + i * n] * col[k];
            }
            col[i] = s / lii;
        }
    }
}

/// `out = a · b` with a: n×n column-major, b: n×m column-major, out: n×m.
#[inline]
pub fn matmul_square(a: &[f64], n: usize, b: &[f64], m: usize, out: &mut [f64]) {
    for j in 0..m {
        let oj = &mut out[j * n..(j + 1) * n];
        oj.fill(0.0);
        for k in 0..n {
            let bkj = b[k + j * n];
            let ak = &a[k * n..(k + 1) * n];
            for i in 0..n {
                oj[i] += ak[i] * bkj;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_and_inverts() {
        let n = 3;
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let mut l = a;
        cholesky_in_place(&mut l, n).unwrap();
        let mut inv = [0.0; 9];
        cholesky_inverse(&l, n, &mut inv);
        let mut prod = [0.0; 9];
        matmul_square(&a, n, &inv, n, &mut prod);
        for i in 0..n {
            for j in 0..n {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((prod[i + j * n] - e).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn inverse_columns_are_bit_identical_to_single_solves() {
        // A 7×7 SPD matrix BᵀB + D with a spread of scales (like the WAM's
        // mass matrix).
        let n = 7;
        let b: Vec<f64> = (0..n * n).map(|i| (i as f64 * 0.73).sin()).collect();
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                for k in 0..n {
                    a[i + j * n] += b[k + i * n] * b[k + j * n];
                }
            }
            a[j + j * n] += 10f64.powi(-(j as i32));
        }
        let mut l = a.clone();
        cholesky_in_place(&mut l, n).unwrap();
        let mut inv = vec![0.0; n * n];
        cholesky_inverse(&l, n, &mut inv);
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            cholesky_solve_in_place(&l, n, &mut e);
            for i in 0..n {
                assert_eq!(inv[i + j * n].to_bits(), e[i].to_bits(), "({i}, {j})");
            }
        }
    }

    #[test]
    fn cholesky_reports_the_bad_pivot() {
        let mut a = [1.0, 2.0, 2.0, 1.0];
        assert_eq!(cholesky_in_place(&mut a, 2), Err(1));
    }
}
