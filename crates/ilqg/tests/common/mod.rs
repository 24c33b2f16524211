//! Shared test helpers: dense matrix algebra independent of the solver's code,
//! and the systems of `ilqg::testing`.
#![allow(dead_code)]

/// Dense column-major matrix helpers, independent of the solver's code.
pub fn mat_mul(a: &[f64], ar: usize, ac: usize, b: &[f64], bc: usize) -> Vec<f64> {
    let mut out = vec![0.0; ar * bc];
    for j in 0..bc {
        for k in 0..ac {
            for i in 0..ar {
                out[i + j * ar] += a[i + k * ar] * b[k + j * ac];
            }
        }
    }
    out
}

pub fn transpose(a: &[f64], r: usize, c: usize) -> Vec<f64> {
    let mut t = vec![0.0; r * c];
    for j in 0..c {
        for i in 0..r {
            t[j + i * c] = a[i + j * r];
        }
    }
    t
}

/// Solves A X = B by Gaussian elimination with partial pivoting (A n×n, B n×m).
pub fn solve(a: &[f64], n: usize, b: &[f64], m: usize) -> Vec<f64> {
    let mut a = a.to_vec();
    let mut x = b.to_vec();
    for col in 0..n {
        let p = (col..n)
            .max_by(|&i, &j| a[i + col * n].abs().total_cmp(&a[j + col * n].abs()))
            .unwrap();
        for j in 0..n {
            a.swap(col + j * n, p + j * n);
        }
        for j in 0..m {
            x.swap(col + j * n, p + j * n);
        }
        for i in (col + 1)..n {
            let f = a[i + col * n] / a[col + col * n];
            for j in col..n {
                a[i + j * n] -= f * a[col + j * n];
            }
            for j in 0..m {
                x[i + j * n] -= f * x[col + j * n];
            }
        }
    }
    for j in 0..m {
        for i in (0..n).rev() {
            let mut s = x[i + j * n];
            for k in (i + 1)..n {
                s -= a[i + k * n] * x[k + j * n];
            }
            x[i + j * n] = s / a[i + i * n];
        }
    }
    x
}

#[allow(unused_imports)]
pub use ilqg::testing::{double_integrator, Affine, Pendulum, Quadratic, SwingUp};
