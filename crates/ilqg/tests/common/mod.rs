//! Shared test systems: a random affine-quadratic problem and a pendulum.
#![allow(dead_code)]

use ilqg::faer::MatMut;
use ilqg::{ContinuousDynamics, Cost, Dynamics, StageDerivatives, Step, VectorField};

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

/// x' = A x + B u + c.
#[derive(Clone, Debug)]
pub struct Affine {
    pub nx: usize,
    pub nu: usize,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
}

impl Step for Affine {
    type Workspace = ();
    fn nx(&self) -> usize {
        self.nx
    }
    fn nu(&self) -> usize {
        self.nu
    }
    fn workspace(&self) {}
    fn step(&self, _: &mut (), _k: usize, x: &[f64], u: &[f64], xn: &mut [f64]) {
        for i in 0..self.nx {
            let mut s = self.c[i];
            for j in 0..self.nx {
                s += self.a[i + j * self.nx] * x[j];
            }
            for j in 0..self.nu {
                s += self.b[i + j * self.nx] * u[j];
            }
            xn[i] = s;
        }
    }
}

impl Dynamics for Affine {
    fn linearize(
        &self,
        ws: &mut (),
        k: usize,
        x: &[f64],
        u: &[f64],
        xn: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        self.step(ws, k, x, u, xn);
        for j in 0..self.nx {
            for i in 0..self.nx {
                fx[(i, j)] = self.a[i + j * self.nx];
            }
        }
        for j in 0..self.nu {
            for i in 0..self.nx {
                fu[(i, j)] = self.b[i + j * self.nx];
            }
        }
    }
}

/// ℓ = ½ xᵀQx + ½ uᵀRu + uᵀNx + qᵀx + rᵀu;  ℓ_K = ½ xᵀQf x + qfᵀ x.
#[derive(Clone, Debug)]
pub struct Quadratic {
    pub nx: usize,
    pub nu: usize,
    pub q: Vec<f64>,
    pub r: Vec<f64>,
    pub n: Vec<f64>,
    pub qv: Vec<f64>,
    pub rv: Vec<f64>,
    pub qf: Vec<f64>,
    pub qfv: Vec<f64>,
}

fn quad(m: &[f64], n: usize, x: &[f64]) -> f64 {
    let mut s = 0.0;
    for j in 0..n {
        for i in 0..n {
            s += x[i] * m[i + j * n] * x[j];
        }
    }
    s
}

impl Cost for Quadratic {
    type Workspace = ();
    fn workspace(&self) {}
    fn running(&self, _: &mut (), _k: usize, x: &[f64], u: &[f64]) -> f64 {
        let (nx, nu) = (self.nx, self.nu);
        let mut cross = 0.0;
        for j in 0..nx {
            for i in 0..nu {
                cross += u[i] * self.n[i + j * nu] * x[j];
            }
        }
        0.5 * quad(&self.q, nx, x)
            + 0.5 * quad(&self.r, nu, u)
            + cross
            + (0..nx).map(|i| self.qv[i] * x[i]).sum::<f64>()
            + (0..nu).map(|i| self.rv[i] * u[i]).sum::<f64>()
    }
    fn running_derivatives(
        &self,
        ws: &mut (),
        k: usize,
        x: &[f64],
        u: &[f64],
        mut d: StageDerivatives<'_>,
    ) -> f64 {
        let (nx, nu) = (self.nx, self.nu);
        for i in 0..nx {
            let mut s = self.qv[i];
            for j in 0..nx {
                s += self.q[i + j * nx] * x[j];
            }
            for j in 0..nu {
                s += self.n[j + i * nu] * u[j];
            }
            d.lx[i] = s;
        }
        for i in 0..nu {
            let mut s = self.rv[i];
            for j in 0..nu {
                s += self.r[i + j * nu] * u[j];
            }
            for j in 0..nx {
                s += self.n[i + j * nu] * x[j];
            }
            d.lu[i] = s;
        }
        for j in 0..nx {
            for i in 0..nx {
                d.lxx[(i, j)] = self.q[i + j * nx];
            }
            for i in 0..nu {
                d.lux[(i, j)] = self.n[i + j * nu];
            }
        }
        for j in 0..nu {
            for i in 0..nu {
                d.luu[(i, j)] = self.r[i + j * nu];
            }
        }
        self.running(ws, k, x, u)
    }
    fn terminal(&self, _: &mut (), x: &[f64]) -> f64 {
        0.5 * quad(&self.qf, self.nx, x) + (0..self.nx).map(|i| self.qfv[i] * x[i]).sum::<f64>()
    }
    fn terminal_derivatives(
        &self,
        ws: &mut (),
        x: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        let nx = self.nx;
        for i in 0..nx {
            let mut s = self.qfv[i];
            for j in 0..nx {
                s += self.qf[i + j * nx] * x[j];
                lxx[(i, j)] = self.qf[i + j * nx];
            }
            lx[i] = s;
        }
        self.terminal(ws, x)
    }
}

/// A pendulum θ̈ = (u − m g l sin θ − b θ̇)/(m l²).
#[derive(Clone, Debug)]
pub struct Pendulum;

impl VectorField for Pendulum {
    type Workspace = ();
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn workspace(&self) {}
    fn derivative(&self, _: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64]) {
        xdot[0] = x[1];
        xdot[1] = (u[0] - 1.0 * 9.81 * 0.5 * x[0].sin() - 0.1 * x[1]) / 0.25;
    }
}

impl ContinuousDynamics for Pendulum {
    fn jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        self.derivative(ws, x, u, xdot);
        fx[(0, 0)] = 0.0;
        fx[(0, 1)] = 1.0;
        fx[(1, 0)] = -9.81 * 0.5 * x[0].cos() / 0.25;
        fx[(1, 1)] = -0.1 / 0.25;
        fu[(0, 0)] = 0.0;
        fu[(1, 0)] = 1.0 / 0.25;
    }
}

/// dt·r·u² running, w·((θ − target)² + θ̇²) terminal.
#[derive(Clone, Debug)]
pub struct SwingUp {
    pub dt: f64,
    pub target: f64,
}

impl SwingUp {
    /// Swing up to θ = π.
    pub fn up(dt: f64) -> Self {
        Self {
            dt,
            target: std::f64::consts::PI,
        }
    }
}

impl Cost for SwingUp {
    type Workspace = ();
    fn workspace(&self) {}
    fn running(&self, _: &mut (), _k: usize, _x: &[f64], u: &[f64]) -> f64 {
        self.dt * 0.1 * u[0] * u[0]
    }
    fn running_derivatives(
        &self,
        ws: &mut (),
        k: usize,
        x: &[f64],
        u: &[f64],
        mut d: StageDerivatives<'_>,
    ) -> f64 {
        d.lx.fill(0.0);
        d.lu[0] = 2.0 * self.dt * 0.1 * u[0];
        d.lxx.fill(0.0);
        d.luu[(0, 0)] = 2.0 * self.dt * 0.1;
        d.lux.fill(0.0);
        self.running(ws, k, x, u)
    }
    fn terminal(&self, _: &mut (), x: &[f64]) -> f64 {
        1000.0 * ((x[0] - self.target).powi(2) + x[1] * x[1])
    }
    fn terminal_derivatives(
        &self,
        ws: &mut (),
        x: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        lx[0] = 2000.0 * (x[0] - self.target);
        lx[1] = 2000.0 * x[1];
        lxx.fill(0.0);
        lxx[(0, 0)] = 2000.0;
        lxx[(1, 1)] = 2000.0;
        self.terminal(ws, x)
    }
}
