//! Small systems for tests, examples and benchmarks (feature `testing`): an
//! affine system with a quadratic cost (an LQ problem, which iLQG solves exactly
//! in one iteration), and a torque-limited pendulum swing-up. They are what this
//! crate's tests, benches and examples use, and a quick way to try the solver.
//!
//! ```
//! use ilqg::testing::{Pendulum, SwingUp};
//! use ilqg::{Euler, Problem, Settings, Solver};
//! let dt = 0.02;
//! let problem = Problem::new(Euler { system: Pendulum, dt }, SwingUp::up(dt), vec![0.0, 0.0], 150)?
//!     .with_control_bounds(vec![-2.0], vec![2.0])?;
//! let mut solver = Solver::new(&problem, Settings::default())?;
//! assert!(solver.solve(&problem, &[0.0; 150], &mut ())?.status.is_converged());
//! # Ok::<(), ilqg::ProblemError>(())
//! ```

use faer::MatMut;

use crate::{ContinuousDynamics, Cost, Dynamics, Problem, StageDerivatives, Step, VectorField};

/// x' = A x + B u + c.
#[derive(Clone, Debug)]
pub struct Affine {
    /// State dimension.
    pub nx: usize,
    /// Control dimension.
    pub nu: usize,
    /// A (nx × nx, column-major).
    pub a: Vec<f64>,
    /// B (nx × nu, column-major).
    pub b: Vec<f64>,
    /// c (nx).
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
    /// State dimension.
    pub nx: usize,
    /// Control dimension.
    pub nu: usize,
    /// Q (nx × nx, column-major, symmetric).
    pub q: Vec<f64>,
    /// R (nu × nu, column-major, symmetric).
    pub r: Vec<f64>,
    /// N (nu × nx, column-major).
    pub n: Vec<f64>,
    /// q (nx).
    pub qv: Vec<f64>,
    /// r (nu).
    pub rv: Vec<f64>,
    /// Q_f (nx × nx, column-major, symmetric).
    pub qf: Vec<f64>,
    /// q_f (nx).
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

/// A pendulum θ̈ = (u − m g l sin θ − b θ̇)/(m l²) with m = 1 kg, l = 0.5 m,
/// b = 0.1 N m s/rad: x = (θ, θ̇), u = torque. Integrate it with [`crate::Euler`],
/// [`crate::Rk4`]… to get a [`Dynamics`].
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
    /// The time step (the running cost is dt·r·u²).
    pub dt: f64,
    /// The target angle θ (rad).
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

/// Uniform numbers in [−½, ½) from a seeded linear congruential generator
/// (the same on every platform).
fn uniform(n: usize, seed: &mut u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
        .collect()
}

/// A seeded random LQ problem of `horizon` knots: stable-ish A (entries in
/// ±0.15), random B, c, x₀, and a cost whose Hessian [[Q Nᵀ] [N R]] = GᵀG + 0.1 I
/// is positive definite (Q_f = Q).
pub fn random_lq(nx: usize, nu: usize, horizon: usize, seed: u64) -> Problem<Affine, Quadratic> {
    let mut seed = seed;
    let nz = nx + nu;
    let g = uniform(nz * nz, &mut seed);
    let mut h = vec![0.0; nz * nz];
    for j in 0..nz {
        for i in 0..nz {
            h[i + j * nz] = (0..nz).map(|k| g[k + i * nz] * g[k + j * nz]).sum::<f64>();
        }
        h[j + j * nz] += 0.1;
    }
    let block = |r0: usize, c0: usize, r: usize, c: usize| {
        let mut m = vec![0.0; r * c];
        for j in 0..c {
            for i in 0..r {
                m[i + j * r] = h[r0 + i + (c0 + j) * nz];
            }
        }
        m
    };
    let a = uniform(nx * nx, &mut seed)
        .iter()
        .map(|v| 0.3 * v)
        .collect();
    let dynamics = Affine {
        nx,
        nu,
        a,
        b: uniform(nx * nu, &mut seed),
        c: uniform(nx, &mut seed),
    };
    let cost = Quadratic {
        nx,
        nu,
        q: block(0, 0, nx, nx),
        r: block(nx, nx, nu, nu),
        n: block(nx, 0, nu, nx),
        qv: uniform(nx, &mut seed),
        rv: uniform(nu, &mut seed),
        qf: block(0, 0, nx, nx),
        qfv: uniform(nx, &mut seed),
    };
    Problem::new(dynamics, cost, uniform(nx, &mut seed), horizon)
        .expect("the shapes are consistent by construction")
}

/// A double integrator p̈ = u sampled exactly at `dt` (x = (p, ṗ)), and the cost
/// of moving it from rest to p = 1 at the end: 10⁻³|x|² + 0.01 u² per knot,
/// 100 ((p − 1)² + ṗ²) − 100 at the end (the constant dropped). The LQ problem
/// of the constrained and shrinking-horizon tests.
pub fn double_integrator(dt: f64) -> (Affine, Quadratic) {
    let dynamics = Affine {
        nx: 2,
        nu: 1,
        a: vec![1.0, 0.0, dt, 1.0],
        b: vec![0.5 * dt * dt, dt],
        c: vec![0.0, 0.0],
    };
    let w = 100.0;
    let cost = Quadratic {
        nx: 2,
        nu: 1,
        q: vec![1e-3, 0.0, 0.0, 1e-3],
        r: vec![0.01],
        n: vec![0.0, 0.0],
        qv: vec![0.0, 0.0],
        rv: vec![0.0],
        qf: vec![w, 0.0, 0.0, w],
        qfv: vec![-w, 0.0],
    };
    (dynamics, cost)
}
