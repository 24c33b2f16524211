//! A problem: dynamics, cost, initial state, horizon and optional control bounds.

use crate::traits::{Cost, Dynamics};

/// Box bounds on every control: `lower ≤ u_k ≤ upper` (±∞ allowed).
#[derive(Clone, Debug, PartialEq)]
pub struct ControlBounds {
    /// Lower bounds (nu).
    pub lower: Vec<f64>,
    /// Upper bounds (nu).
    pub upper: Vec<f64>,
}

impl ControlBounds {
    /// Clamps `u` into the box in place.
    #[inline]
    pub fn clamp(&self, u: &mut [f64]) {
        for i in 0..u.len() {
            u[i] = u[i].clamp(self.lower[i], self.upper[i]);
        }
    }
}

/// Bad problem data (an error at construction, never during a solve).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// A vector of the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A NaN or infinite entry where a finite number is required.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Index of the entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// lower > upper, or a NaN bound.
    #[error("control bound {index}: lower {lower} > upper {upper} (or NaN)")]
    Bounds {
        /// Control index.
        index: usize,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// A horizon of zero steps.
    #[error("the horizon must have at least one step")]
    ZeroHorizon,
    /// An initial policy that does not fit together.
    #[error("initial policy: {0}")]
    Policy(String),
    /// Invalid solver settings.
    #[error(transparent)]
    Settings(#[from] crate::SettingsError),
    /// A setting this problem's dynamics cannot honour.
    #[error("setting {setting} = true needs {needs}")]
    Unsupported {
        /// The setting.
        setting: &'static str,
        /// What the dynamics would have to provide.
        needs: &'static str,
    },
}

/// An optimal control problem: minimise
/// `J = Σ_{k=0}^{K−1} ℓ_k(x_k, u_k) + ℓ_K(x_K)` subject to
/// `x_{k+1} = F_k(x_k, u_k)`, `x_0` given, and optionally `lower ≤ u_k ≤ upper`.
#[derive(Clone, Debug)]
pub struct Problem<D, C> {
    /// The discrete dynamics.
    pub dynamics: D,
    /// The cost.
    pub cost: C,
    x0: Vec<f64>,
    horizon: usize,
    bounds: Option<ControlBounds>,
}

pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), ProblemError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ProblemError::NonFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

impl<D: Dynamics, C: Cost> Problem<D, C> {
    /// A problem with horizon K = `horizon` steps from `x0`.
    pub fn new(dynamics: D, cost: C, x0: Vec<f64>, horizon: usize) -> Result<Self, ProblemError> {
        if x0.len() != dynamics.nx() {
            return Err(ProblemError::Dimension {
                what: "x0",
                expected: dynamics.nx(),
                got: x0.len(),
            });
        }
        check_finite("x0", &x0)?;
        if horizon == 0 {
            return Err(ProblemError::ZeroHorizon);
        }
        Ok(Self {
            dynamics,
            cost,
            x0,
            horizon,
            bounds: None,
        })
    }

    /// Adds box bounds on the controls.
    pub fn with_control_bounds(
        mut self,
        lower: Vec<f64>,
        upper: Vec<f64>,
    ) -> Result<Self, ProblemError> {
        let nu = self.dynamics.nu();
        for (what, v) in [("lower bounds", &lower), ("upper bounds", &upper)] {
            if v.len() != nu {
                return Err(ProblemError::Dimension {
                    what,
                    expected: nu,
                    got: v.len(),
                });
            }
        }
        for i in 0..nu {
            if lower[i].is_nan() || upper[i].is_nan() || lower[i] > upper[i] {
                return Err(ProblemError::Bounds {
                    index: i,
                    lower: lower[i],
                    upper: upper[i],
                });
            }
        }
        self.bounds = Some(ControlBounds { lower, upper });
        Ok(self)
    }

    /// State dimension.
    pub fn nx(&self) -> usize {
        self.dynamics.nx()
    }
    /// Control dimension.
    pub fn nu(&self) -> usize {
        self.dynamics.nu()
    }
    /// Number of steps K.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// Initial state.
    pub fn x0(&self) -> &[f64] {
        &self.x0
    }
    /// Replaces the initial state (same dimension, finite).
    pub fn set_x0(&mut self, x0: &[f64]) -> Result<(), ProblemError> {
        if x0.len() != self.nx() {
            return Err(ProblemError::Dimension {
                what: "x0",
                expected: self.nx(),
                got: x0.len(),
            });
        }
        check_finite("x0", x0)?;
        self.x0.copy_from_slice(x0);
        Ok(())
    }
    /// This problem with its cost replaced by `f(cost)`.
    pub(crate) fn map_cost<C2>(self, f: impl FnOnce(C) -> C2) -> Problem<D, C2> {
        Problem {
            dynamics: self.dynamics,
            cost: f(self.cost),
            x0: self.x0,
            horizon: self.horizon,
            bounds: self.bounds,
        }
    }

    /// Control bounds, if any.
    pub fn bounds(&self) -> Option<&ControlBounds> {
        self.bounds.as_ref()
    }

    /// Rolls out `u` (K·nu, knot-major) from x0 into `x` ((K+1)·nx) and returns
    /// the total cost. Allocates workspaces: a convenience, not for hot loops.
    pub fn rollout(&self, u: &[f64], x: &mut [f64]) -> f64 {
        let (nx, nu, k_steps) = (self.nx(), self.nu(), self.horizon);
        assert_eq!(u.len(), k_steps * nu, "u: K·nu entries");
        assert_eq!(x.len(), (k_steps + 1) * nx, "x: (K+1)·nx entries");
        let mut dws = self.dynamics.workspace();
        let mut cws = self.cost.workspace();
        x[..nx].copy_from_slice(&self.x0);
        let mut j = 0.0;
        for k in 0..k_steps {
            let (head, tail) = x.split_at_mut((k + 1) * nx);
            let xk = &head[k * nx..];
            let uk = &u[k * nu..(k + 1) * nu];
            j += self.cost.running(&mut cws, k, xk, uk);
            self.dynamics.step(&mut dws, k, xk, uk, &mut tail[..nx]);
        }
        j + self.cost.terminal(&mut cws, &x[k_steps * nx..])
    }
}
