//! The time-varying affine feedback policy, a type of its own apart from the
//! optimiser (as in MuJoCo MPC): `u_k = clamp(ū_k + L_k (x − x̄_k))`.

use serde::{Deserialize, Serialize};

use crate::problem::ControlBounds;
use crate::solver::Solution;

/// `u_k = clamp(ū_k + L_k (x − x̄_k), u_min, u_max)`, paper eq. 7–8.
///
/// Stored row by row for serde (JSON): `x_nominal` K+1 rows of nx, `u_nominal`
/// K rows of nu, `feedback_gains` K matrices of nu rows × nx columns. Unbounded
/// control limits are written as `null`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AffinePolicy {
    /// x̄_k, k = 0..=K.
    pub x_nominal: Vec<Vec<f64>>,
    /// ū_k, k = 0..K.
    pub u_nominal: Vec<Vec<f64>>,
    /// L_k (nu × nx, row-major rows), k = 0..K.
    pub feedback_gains: Vec<Vec<Vec<f64>>>,
    /// Lower control limits (−∞ = none).
    #[serde(with = "bound_lower")]
    pub u_min: Vec<f64>,
    /// Upper control limits (+∞ = none).
    #[serde(with = "bound_upper")]
    pub u_max: Vec<f64>,
}

/// A policy whose shapes do not fit together or that holds non-finite numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// No knots, states or controls.
    #[error("empty policy (K = {horizon}, nx = {nx}, nu = {nu})")]
    Empty {
        /// K.
        horizon: usize,
        /// State dimension.
        nx: usize,
        /// Control dimension.
        nu: usize,
    },
    /// A field with the wrong number of knots.
    #[error("{field} has {got} rows, expected {expected}")]
    Knots {
        /// `x_nominal` or `feedback_gains`.
        field: &'static str,
        /// Rows expected (K + 1 or K).
        expected: usize,
        /// Rows found.
        got: usize,
    },
    /// A knot whose row has the wrong length or a non-finite value.
    #[error("{field}[{knot}] must be {shape} finite values")]
    Row {
        /// `x_nominal`, `u_nominal` or `feedback_gains`.
        field: &'static str,
        /// The knot.
        knot: usize,
        /// The expected shape, in words ("14", "7 rows of 14").
        shape: String,
    },
    /// Control limits of the wrong length.
    #[error("u_min and u_max must have {nu} entries")]
    BoundsLength {
        /// nu.
        nu: usize,
    },
    /// A lower control limit above its upper one, or NaN.
    #[error("u_min[{index}] = {lower} > u_max[{index}] = {upper}")]
    Bounds {
        /// The control.
        index: usize,
        /// u_min.
        lower: f64,
        /// u_max.
        upper: f64,
    },
}

impl AffinePolicy {
    /// The receding-horizon warm start: the same horizon, `knots` knots later. The
    /// first `knots` knots are dropped and the last knot (x̄_K, and ū, L of knot
    /// K − 1) is repeated to fill the end. Warm-start the next solve with it through
    /// [`crate::Solver::solve_from_policy`], whose closed-loop rollout absorbs the
    /// deviation of the measured state from x̄.
    pub fn shifted(&self, knots: usize) -> AffinePolicy {
        fn shift<T: Clone>(v: &[T], n: usize) -> Vec<T> {
            let n = n.min(v.len() - 1);
            let mut out = v[n..].to_vec();
            out.extend(std::iter::repeat_n(v[v.len() - 1].clone(), n));
            out
        }
        AffinePolicy {
            x_nominal: shift(&self.x_nominal, knots),
            u_nominal: shift(&self.u_nominal, knots),
            feedback_gains: shift(&self.feedback_gains, knots),
            u_min: self.u_min.clone(),
            u_max: self.u_max.clone(),
        }
    }

    /// The policy of a solution, with the problem's control bounds (if any).
    pub fn from_solution(sol: &Solution, bounds: Option<&ControlBounds>) -> Self {
        let (nx, nu, kk) = (sol.nx(), sol.nu(), sol.horizon());
        let gains = (0..kk)
            .map(|k| {
                let l = sol.feedback_gain(k);
                (0..nu)
                    .map(|i| (0..nx).map(|j| l[(i, j)]).collect())
                    .collect()
            })
            .collect();
        let (u_min, u_max) = match bounds {
            Some(b) => (b.lower.clone(), b.upper.clone()),
            None => (vec![f64::NEG_INFINITY; nu], vec![f64::INFINITY; nu]),
        };
        Self {
            x_nominal: (0..=kk).map(|k| sol.x(k).to_vec()).collect(),
            u_nominal: (0..kk).map(|k| sol.u(k).to_vec()).collect(),
            feedback_gains: gains,
            u_min,
            u_max,
        }
    }

    /// Number of control steps K.
    pub fn horizon(&self) -> usize {
        self.u_nominal.len()
    }
    /// State dimension.
    pub fn nx(&self) -> usize {
        self.x_nominal.first().map_or(0, Vec::len)
    }
    /// Control dimension.
    pub fn nu(&self) -> usize {
        self.u_nominal.first().map_or(0, Vec::len)
    }

    /// Checks that every shape fits and every number is finite (limits may be ±∞).
    pub fn validate(&self) -> Result<(), PolicyError> {
        let (nx, nu, kk) = (self.nx(), self.nu(), self.horizon());
        if kk == 0 || nx == 0 || nu == 0 {
            return Err(PolicyError::Empty {
                horizon: kk,
                nx,
                nu,
            });
        }
        let knots = |field, expected, got| {
            (got != expected).then_some(PolicyError::Knots {
                field,
                expected,
                got,
            })
        };
        if let Some(e) = knots("x_nominal", kk + 1, self.x_nominal.len())
            .or_else(|| knots("feedback_gains", kk, self.feedback_gains.len()))
        {
            return Err(e);
        }
        let finite = |r: &[f64], n: usize| r.len() == n && r.iter().all(|v| v.is_finite());
        let row = |field, knot, shape: String| PolicyError::Row { field, knot, shape };
        for (k, x) in self.x_nominal.iter().enumerate() {
            if !finite(x, nx) {
                return Err(row("x_nominal", k, nx.to_string()));
            }
        }
        for (k, u) in self.u_nominal.iter().enumerate() {
            if !finite(u, nu) {
                return Err(row("u_nominal", k, nu.to_string()));
            }
        }
        for (k, l) in self.feedback_gains.iter().enumerate() {
            if l.len() != nu || !l.iter().all(|r| finite(r, nx)) {
                return Err(row("feedback_gains", k, format!("{nu} rows of {nx}")));
            }
        }
        if self.u_min.len() != nu || self.u_max.len() != nu {
            return Err(PolicyError::BoundsLength { nu });
        }
        for i in 0..nu {
            let (lower, upper) = (self.u_min[i], self.u_max[i]);
            if lower.is_nan() || upper.is_nan() || lower > upper {
                return Err(PolicyError::Bounds {
                    index: i,
                    lower,
                    upper,
                });
            }
        }
        Ok(())
    }

    /// Writes `u = clamp(ū_k + L_k (x − x̄_k))` for `k < K` (allocation-free).
    #[inline]
    pub fn control(&self, k: usize, x: &[f64], u: &mut [f64]) {
        let xbar = &self.x_nominal[k];
        let ubar = &self.u_nominal[k];
        let l = &self.feedback_gains[k];
        for i in 0..u.len() {
            let mut v = ubar[i];
            let row = &l[i];
            for j in 0..x.len() {
                v += row[j] * (x[j] - xbar[j]);
            }
            u[i] = v.clamp(self.u_min[i], self.u_max[i]);
        }
    }

    /// The policy resampled from time step `dt_from` to `dt_to` with `k_to`
    /// control steps (paper Sec. IV-C, coarse to fine): x̄ is interpolated
    /// linearly between knots, ū and L are held (zero-order hold), so the fine
    /// policy applies what the coarse one would at the same time.
    pub fn resample(&self, dt_from: f64, dt_to: f64, k_to: usize) -> AffinePolicy {
        let kk = self.horizon();
        let ratio = dt_to / dt_from;
        let x_nominal = (0..=k_to)
            .map(|k| {
                let s = k as f64 * ratio;
                let i = (s.floor() as usize).min(kk);
                let j = (i + 1).min(kk);
                let w = (s - i as f64).clamp(0.0, 1.0);
                self.x_nominal[i]
                    .iter()
                    .zip(&self.x_nominal[j])
                    .map(|(a, b)| (1.0 - w) * a + w * b)
                    .collect()
            })
            .collect();
        let hold = |k: usize| ((k as f64 * ratio + 1e-9).floor() as usize).min(kk - 1);
        AffinePolicy {
            x_nominal,
            u_nominal: (0..k_to).map(|k| self.u_nominal[hold(k)].clone()).collect(),
            feedback_gains: (0..k_to)
                .map(|k| self.feedback_gains[hold(k)].clone())
                .collect(),
            u_min: self.u_min.clone(),
            u_max: self.u_max.clone(),
        }
    }

    /// The feedforward part only, `clamp(ū_k)` (open loop).
    pub fn open_loop_control(&self, k: usize, u: &mut [f64]) {
        for i in 0..u.len() {
            u[i] = self.u_nominal[k][i].clamp(self.u_min[i], self.u_max[i]);
        }
    }
}

fn to_nullable(v: &[f64]) -> Vec<Option<f64>> {
    v.iter().map(|x| x.is_finite().then_some(*x)).collect()
}

mod bound_lower {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        super::to_nullable(v).serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let v: Vec<Option<f64>> = Vec::deserialize(d)?;
        Ok(v.into_iter()
            .map(|x| x.unwrap_or(f64::NEG_INFINITY))
            .collect())
    }
}

mod bound_upper {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        super::to_nullable(v).serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let v: Vec<Option<f64>> = Vec::deserialize(d)?;
        Ok(v.into_iter().map(|x| x.unwrap_or(f64::INFINITY)).collect())
    }
}
