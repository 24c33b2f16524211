//! The solver's only contact with faer: column-major views over its own buffers,
//! products into preallocated destinations and an in-place Cholesky. Keeping it
//! here keeps the choice of backend local (STYLE rule 9).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// A column-major `rows × cols` view of `s[..rows·cols]`.
#[inline(always)]
pub(crate) fn view(s: &[f64], rows: usize, cols: usize) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(&s[..rows * cols], rows, cols)
}

/// A mutable column-major `rows × cols` view of `s[..rows·cols]`.
#[inline(always)]
pub(crate) fn view_mut(s: &mut [f64], rows: usize, cols: usize) -> MatMut<'_, f64> {
    MatMut::from_column_major_slice_mut(&mut s[..rows * cols], rows, cols)
}

/// `dst = a·b` (`add = false`) or `dst += a·b` (`add = true`).
#[inline(always)]
pub(crate) fn gemm(dst: MatMut<'_, f64>, add: bool, a: MatRef<'_, f64>, b: MatRef<'_, f64>) {
    let acc = if add { Accum::Add } else { Accum::Replace };
    matmul(dst, acc, a, b, 1.0, Par::Seq);
}

/// Scratch memory for the Cholesky factorisation and solve of an n×n matrix.
pub(crate) struct CholeskyScratch {
    buf: MemBuffer,
}

impl CholeskyScratch {
    pub(crate) fn new(n: usize, rhs_cols: usize) -> Self {
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(n, rhs_cols, Par::Seq),
        ]);
        Self {
            buf: MemBuffer::new(req),
        }
    }

    /// Factors the SPD matrix in place (lower triangle read and written).
    /// `Err(pivot)` if it is not positive definite.
    pub(crate) fn factor(&mut self, a: MatMut<'_, f64>) -> Result<(), usize> {
        let stack = MemStack::new(&mut self.buf);
        llt::factor::cholesky_in_place(a, Default::default(), Par::Seq, stack, Default::default())
            .map(|_| ())
            .map_err(|e| match e {
                llt::factor::LltError::NonPositivePivot { index } => index,
            })
    }

    /// Solves `L Lᵀ X = B` in place for all columns of `rhs`.
    pub(crate) fn solve(&mut self, l: MatRef<'_, f64>, rhs: MatMut<'_, f64>) {
        let stack = MemStack::new(&mut self.buf);
        llt::solve::solve_in_place(l, rhs, Par::Seq, stack);
    }
}
