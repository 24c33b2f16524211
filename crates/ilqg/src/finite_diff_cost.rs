//! A cost given by its values alone, differentiated by central differences
//! ([`FiniteDiffCost`]): for prototyping and for checking analytic cost
//! derivatives, never a hidden default.

use faer::MatMut;

use crate::traits::{Cost, StageDerivatives};

/// A cost by its values: ℓ_k(x, u) and ℓ_K(x). [`FiniteDiffCost`] turns it
/// into a [`Cost`].
pub trait CostValue: Sync {
    /// Scratch space for one thread.
    type Workspace: Send;
    /// A fresh workspace.
    fn workspace(&self) -> Self::Workspace;
    /// ℓ_k(x, u).
    fn running(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64]) -> f64;
    /// ℓ_K(x).
    fn terminal(&self, ws: &mut Self::Workspace, x: &[f64]) -> f64;
}

/// Central differences of a [`CostValue`] in z = (x, u): the gradient
/// `(ℓ(z + h eᵢ) − ℓ(z − h eᵢ)) / 2h`, the Hessian's diagonal
/// `(ℓ(z + h eᵢ) − 2ℓ(z) + ℓ(z − h eᵢ)) / h²` and its other entries from the
/// four points z ± hᵢ eᵢ ± hⱼ eⱼ, with `h = eps · max(1, |zᵢ|)`. The Hessian is
/// symmetric by construction. It costs 1 + 2 nz² evaluations per knot: fine
/// for small systems, slow for large ones (write the derivatives there).
#[derive(Clone, Debug)]
pub struct FiniteDiffCost<C> {
    /// The wrapped cost (its values are all it needs).
    pub inner: C,
    /// Relative step (default 1e-4, about the fourth root of the machine
    /// epsilon, which balances truncation and rounding in second differences).
    pub eps: f64,
    nx: usize,
    nu: usize,
}

impl<C> FiniteDiffCost<C> {
    /// Wraps `inner` for states of `nx` and controls of `nu` entries.
    pub fn new(inner: C, nx: usize, nu: usize) -> Self {
        Self {
            inner,
            eps: 1e-4,
            nx,
            nu,
        }
    }
}

/// Workspace of [`FiniteDiffCost`]: the inner workspace, the perturbed point
/// and the gradient (nx + nu each).
#[derive(Debug)]
pub struct FiniteDiffCostWorkspace<W> {
    inner: W,
    z: Vec<f64>,
    g: Vec<f64>,
}

/// ℓ(z), its gradient into `g` and its Hessian through `hess(i, j, value)`
/// (each unordered pair once, i ≥ j), by central differences around `z`
/// (restored on return).
fn differentiate(
    eps: f64,
    z: &mut [f64],
    g: &mut [f64],
    mut hess: impl FnMut(usize, usize, f64),
    mut f: impl FnMut(&[f64]) -> f64,
) -> f64 {
    let f0 = f(z);
    for i in 0..z.len() {
        let zi = z[i];
        let hi = eps * zi.abs().max(1.0);
        z[i] = zi + hi;
        let fp = f(z);
        z[i] = zi - hi;
        let fm = f(z);
        z[i] = zi;
        g[i] = (fp - fm) / (2.0 * hi);
        hess(i, i, (fp - 2.0 * f0 + fm) / (hi * hi));
        for j in 0..i {
            let zj = z[j];
            let hj = eps * zj.abs().max(1.0);
            let mut at = |a: f64, b: f64| {
                z[i] = zi + a;
                z[j] = zj + b;
                f(z)
            };
            let d = at(hi, hj) - at(hi, -hj) - at(-hi, hj) + at(-hi, -hj);
            z[i] = zi;
            z[j] = zj;
            hess(i, j, d / (4.0 * hi * hj));
        }
    }
    f0
}

impl<C: CostValue> Cost for FiniteDiffCost<C> {
    type Workspace = FiniteDiffCostWorkspace<C::Workspace>;
    fn workspace(&self) -> Self::Workspace {
        let nz = self.nx + self.nu;
        FiniteDiffCostWorkspace {
            inner: self.inner.workspace(),
            z: vec![0.0; nz],
            g: vec![0.0; nz],
        }
    }
    fn running(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64]) -> f64 {
        self.inner.running(&mut ws.inner, k, x, u)
    }
    fn running_derivatives(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        d: StageDerivatives<'_>,
    ) -> f64 {
        let nx = self.nx;
        let FiniteDiffCostWorkspace { inner, z, g } = ws;
        z[..nx].copy_from_slice(x);
        z[nx..].copy_from_slice(u);
        let StageDerivatives {
            lx,
            lu,
            mut lxx,
            mut luu,
            mut lux,
        } = d;
        let inner_cost = &self.inner;
        let value = differentiate(
            self.eps,
            z,
            g,
            |i, j, v| match (i >= nx, j >= nx) {
                (false, false) => {
                    lxx[(i, j)] = v;
                    lxx[(j, i)] = v;
                }
                (true, true) => {
                    luu[(i - nx, j - nx)] = v;
                    luu[(j - nx, i - nx)] = v;
                }
                // i ≥ j, so i is the control and j the state.
                _ => lux[(i - nx, j)] = v,
            },
            |z| inner_cost.running(inner, k, &z[..nx], &z[nx..]),
        );
        lx.copy_from_slice(&g[..nx]);
        lu.copy_from_slice(&g[nx..]);
        value
    }
    fn terminal(&self, ws: &mut Self::Workspace, x: &[f64]) -> f64 {
        self.inner.terminal(&mut ws.inner, x)
    }
    fn terminal_derivatives(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        let nx = self.nx;
        let FiniteDiffCostWorkspace { inner, z, g } = ws;
        z[..nx].copy_from_slice(x);
        let inner_cost = &self.inner;
        let value = differentiate(
            self.eps,
            &mut z[..nx],
            &mut g[..nx],
            |i, j, v| {
                lxx[(i, j)] = v;
                lxx[(j, i)] = v;
            },
            |z| inner_cost.terminal(inner, z),
        );
        lx.copy_from_slice(&g[..nx]);
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cost with known derivatives: ℓ = x₀² x₁ + 3 x₀ u₀ + u₀³ + sin x₁.
    struct Known;
    impl CostValue for Known {
        type Workspace = ();
        fn workspace(&self) {}
        fn running(&self, _: &mut (), _k: usize, x: &[f64], u: &[f64]) -> f64 {
            x[0] * x[0] * x[1] + 3.0 * x[0] * u[0] + u[0].powi(3) + x[1].sin()
        }
        fn terminal(&self, _: &mut (), x: &[f64]) -> f64 {
            x[0].powi(4) + x[0] * x[1]
        }
    }

    #[test]
    fn central_differences_match_the_analytic_derivatives() {
        let c = FiniteDiffCost::new(Known, 2, 1);
        let mut ws = c.workspace();
        let (x, u) = ([0.7, -0.4], [1.3]);
        let (mut lx, mut lu) = ([0.0; 2], [0.0; 1]);
        let (mut lxx, mut luu, mut lux) = (
            faer::Mat::<f64>::zeros(2, 2),
            faer::Mat::<f64>::zeros(1, 1),
            faer::Mat::<f64>::zeros(1, 2),
        );
        let v = c.running_derivatives(
            &mut ws,
            0,
            &x,
            &u,
            StageDerivatives {
                lx: &mut lx,
                lu: &mut lu,
                lxx: lxx.as_mut(),
                luu: luu.as_mut(),
                lux: lux.as_mut(),
            },
        );
        assert_eq!(v, Known.running(&mut (), 0, &x, &u));
        let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        close(lx[0], 2.0 * x[0] * x[1] + 3.0 * u[0]);
        close(lx[1], x[0] * x[0] + x[1].cos());
        close(lu[0], 3.0 * x[0] + 3.0 * u[0] * u[0]);
        close(lxx[(0, 0)], 2.0 * x[1]);
        close(lxx[(0, 1)], 2.0 * x[0]);
        close(lxx[(1, 0)], 2.0 * x[0]);
        close(lxx[(1, 1)], -x[1].sin());
        close(luu[(0, 0)], 6.0 * u[0]);
        close(lux[(0, 0)], 3.0);
        close(lux[(0, 1)], 0.0);
        let mut txx = faer::Mat::<f64>::zeros(2, 2);
        let mut tx = [0.0; 2];
        c.terminal_derivatives(&mut ws, &x, &mut tx, txx.as_mut());
        close(tx[0], 4.0 * x[0].powi(3) + x[1]);
        close(tx[1], x[0]);
        close(txx[(0, 0)], 12.0 * x[0] * x[0]);
        close(txx[(0, 1)], 1.0);
        close(txx[(1, 1)], 0.0);
    }
}
