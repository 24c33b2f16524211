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
#[non_exhaustive]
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
    /// A noise level that is negative or not finite.
    #[error("{what}[{index}] = {value}: a noise level must be finite and >= 0")]
    Noise {
        /// Which noise.
        what: &'static str,
        /// The control.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An initial policy that does not fit the problem.
    #[error("initial policy: {0}")]
    Policy(String),
    /// An initial policy whose own shapes do not fit together.
    #[error("initial policy: {0}")]
    InvalidPolicy(#[from] crate::PolicyError),
    /// Invalid solver settings.
    #[error(transparent)]
    Settings(#[from] crate::SettingsError),
    /// Invalid settings of a constrained solver.
    #[error(transparent)]
    ConstraintSettings(#[from] crate::ConstraintSettingsError),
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
    noise: Option<ControlNoise>,
}

/// Noise on the controls, the stochastic part of iLQG (Todorov & Li 2005):
/// the control applied is `u_j (1 + σ_j ξ_j) + a_j η_j` with independent
/// standard normal ξ, η at every knot. The control-dependent part enters the
/// backward pass: with `d_j = (f_uᵀ V'_xx f_u)_jj` (clamped at 0), the
/// expected cost-to-go gains `½ σ_j² d_j (ū_j + δu_j)²`, so Q_uu gains
/// `σ_j² d_j` on its diagonal and Q_u gains `σ_j² d_j ū_j`: controls that the
/// value function is sensitive to are made smaller, and so are their gains.
/// The additive part adds a constant to the expected cost (it changes neither
/// the plan nor the gains: certainty equivalence). The same for every knot.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlNoise {
    /// σ_j: the standard deviation of control j's relative error (0.05: 5 %).
    pub control_dependent: Vec<f64>,
    /// a_j: the standard deviation of control j's additive error (control units).
    pub additive: Vec<f64>,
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
            noise: None,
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
            noise: self.noise,
        }
    }

    /// Changes the horizon K (≥ 1): a shrinking-horizon re-plan solves the
    /// remaining knots. The cost and dynamics must make sense for it (e.g. a
    /// cost that knows the time of its knot 0).
    pub fn set_horizon(&mut self, horizon: usize) -> Result<(), ProblemError> {
        if horizon == 0 {
            return Err(ProblemError::ZeroHorizon);
        }
        self.horizon = horizon;
        Ok(())
    }

    /// The problem with control noise (the stochastic terms of iLQG);
    /// `ControlNoise` with zeros solves exactly as without.
    pub fn with_noise(mut self, noise: ControlNoise) -> Result<Self, ProblemError> {
        let nu = self.dynamics.nu();
        for (what, v) in [
            ("noise.control_dependent", &noise.control_dependent),
            ("noise.additive", &noise.additive),
        ] {
            if v.len() != nu {
                return Err(ProblemError::Dimension {
                    what,
                    expected: nu,
                    got: v.len(),
                });
            }
            if let Some(index) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(ProblemError::Noise {
                    what,
                    index,
                    value: v[index],
                });
            }
        }
        self.noise = Some(noise);
        Ok(self)
    }

    /// The control noise, if any.
    pub fn noise(&self) -> Option<&ControlNoise> {
        self.noise.as_ref()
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
