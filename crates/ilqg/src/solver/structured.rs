//! Backward-pass products that use the Euler schemes' structure
//! [f_x f_u] = [S 0] + E G_k (the `structured_products` setting).

use super::*;

/// Scratch of the structured products: Z rebuilt from G_k for the dense
/// products, and the blocks of [S 0] + E G_k.
pub(super) struct StructuredScratch {
    /// Z rebuilt from G_k when the dense products are used (nx × nz).
    pub(super) z_dense: Vec<f64>,
    pub(super) s_p: Vec<f64>,
    pub(super) s_x: Vec<f64>,
    pub(super) s_ev: Vec<f64>,
}

/// Z = [S 0] + E G_k (nx × nz, column-major) from G_k (n × nz).
pub(super) fn dense_from_structure(
    st: SecondOrderStructure,
    nx: usize,
    nu: usize,
    g: &[f64],
    z: &mut [f64],
) {
    let n = nx / 2;
    for c in 0..nx + nu {
        let gc = &g[c * n..(c + 1) * n];
        let zc = &mut z[c * nx..(c + 1) * nx];
        for i in 0..n {
            zc[i] = st.c_q * gc[i];
            zc[n + i] = st.c_v * gc[i];
        }
        if c < n {
            zc[c] += 1.0;
        } else if c < nx {
            zc[c] += 1.0;
            zc[c - n] += st.h;
        }
    }
}

/// Inputs, outputs and scratch of [`structured_products`].
pub(super) struct StructuredIo<'a> {
    pub(super) nx: usize,
    pub(super) nu: usize,
    /// V'_xx (nx × nx) and V'_x (nx) of the next knot.
    pub(super) vxx: &'a [f64],
    pub(super) vx: &'a [f64],
    /// G_k (n × nz).
    pub(super) g: &'a [f64],
    /// Out: Q = Zᵀ V'_xx Z (nz × nz), q = Zᵀ V'_x (nz), and if wanted f_uᵀ Z (nu × nz).
    pub(super) q: &'a mut [f64],
    pub(super) qz: &'a mut [f64],
    pub(super) zu: Option<&'a mut [f64]>,
    /// Scratch: W = V'Z (nx × nz), P = V'E (nx × n), R (n × nz), Eᵀ V'_x (n).
    pub(super) w: &'a mut [f64],
    pub(super) p: &'a mut [f64],
    pub(super) r: &'a mut [f64],
    pub(super) ev: &'a mut [f64],
}

/// The products of the backward pass for Z = [S 0] + E G (see
/// [`SecondOrderStructure`]): `W = V'Z = [V'S 0] + (V'E) G` and
/// `Q = Zᵀ W = [SᵀW; 0] + Gᵀ (EᵀW)`, two n-wide products instead of two nx-wide
/// ones, the S and E parts as row and column combinations; `q = [Sᵀ V'_x; 0] +
/// Gᵀ Eᵀ V'_x` and `f_uᵀ Z = G_uᵀ (EᵀZ)`.
pub(super) fn structured_products(st: SecondOrderStructure, io: StructuredIo<'_>) {
    let StructuredIo {
        nx,
        nu,
        vxx,
        vx,
        g,
        q,
        qz,
        zu,
        w,
        p,
        r,
        ev,
    } = io;
    let n = nx / 2;
    let nz = nx + nu;
    let (h, cq, cv) = (st.h, st.c_q, st.c_v);
    let gv = view(g, n, nz);
    // P = V'E: column j = c_q V[:, j] + c_v V[:, n + j].
    for j in 0..n {
        let (a, b) = (
            &vxx[j * nx..(j + 1) * nx],
            &vxx[(n + j) * nx..(n + j + 1) * nx],
        );
        for (pi, (ai, bi)) in p[j * nx..(j + 1) * nx].iter_mut().zip(a.iter().zip(b)) {
            *pi = cq * ai + cv * bi;
        }
    }
    // W = [V'S 0] + P G; V'S = [V₁, h V₁ + V₂] by column blocks.
    w[..n * nx].copy_from_slice(&vxx[..n * nx]);
    for j in n..nx {
        let (a, b) = (
            &vxx[(j - n) * nx..(j - n + 1) * nx],
            &vxx[j * nx..(j + 1) * nx],
        );
        for (wi, (ai, bi)) in w[j * nx..(j + 1) * nx].iter_mut().zip(a.iter().zip(b)) {
            *wi = h * ai + bi;
        }
    }
    w[nx * nx..nx * nz].fill(0.0);
    gemm(view_mut(w, nx, nz), true, view(p, nx, n), gv);
    // R = EᵀW (rows: c_q W_q + c_v W_v), Q = Gᵀ R + [SᵀW; 0].
    for c in 0..nz {
        let col = &w[c * nx..(c + 1) * nx];
        for i in 0..n {
            r[i + c * n] = cq * col[i] + cv * col[n + i];
        }
    }
    gemm(view_mut(q, nz, nz), false, gv.transpose(), view(r, n, nz));
    for c in 0..nz {
        let col = &w[c * nx..(c + 1) * nx];
        let qc = &mut q[c * nz..c * nz + nx];
        for i in 0..n {
            qc[i] += col[i];
            qc[n + i] += col[n + i] + h * col[i];
        }
    }
    // q = [Sᵀ V'_x; 0] + Gᵀ (Eᵀ V'_x).
    for i in 0..n {
        ev[i] = cq * vx[i] + cv * vx[n + i];
    }
    gemm(view_mut(qz, nz, 1), false, gv.transpose(), view(ev, n, 1));
    for i in 0..n {
        qz[i] += vx[i];
        qz[n + i] += vx[n + i] + h * vx[i];
    }
    // f_uᵀ Z = G_uᵀ (EᵀZ), EᵀZ = [c_q I, (c_q h + c_v) I, 0] + (c_q² + c_v²) G.
    if let Some(zu) = zu {
        let e2 = cq * cq + cv * cv;
        for (ri, gi) in r.iter_mut().zip(&g[..n * nz]) {
            *ri = e2 * gi;
        }
        for i in 0..n {
            r[i + i * n] += cq;
            r[i + (n + i) * n] += cq * h + cv;
        }
        // zu = G_uᵀ R (nu × nz), by hand: at this size (7 × 7 × 21 on the
        // WAM7) a general product's dispatch costs more than the arithmetic.
        let gu = &g[nx * n..(nx + nu) * n];
        for c in 0..nz {
            let rc = &r[c * n..(c + 1) * n];
            for (j, zj) in zu[c * nu..(c + 1) * nu].iter_mut().enumerate() {
                let gj = &gu[j * n..(j + 1) * n];
                *zj = gj.iter().zip(rc).map(|(a, b)| a * b).sum();
            }
        }
    }
}
