//! The cost terms of the paper (eq. 3, 12–15), each a small type with value,
//! gradient and Hessian. Terms see joint-space quantities only; the dt factor of
//! the running cost is applied once, in [`crate::ReachingCost`].
//!
//! Gradients and Hessians are *added* into the caller's buffers (the composite
//! cost zeroes them first). Hessians of residuals that go through forward
//! kinematics are Gauss–Newton: `2 w JᵀJ`.

use ilqg::faer::MatMut;
use wam_model::spatial::Mat3;

use crate::orientation::{log_so3, right_jacobian_inverse, transpose_mul};

/// Terminal tool position, eq. 3: `w_p |r(q_K) − r_tar|²`.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetPosition {
    /// w_p (1/m²).
    pub weight: f64,
    /// r_tar in the base frame (m).
    pub target: [f64; 3],
}

impl TargetPosition {
    /// The value at tool position `p`.
    pub fn value(&self, p: [f64; 3]) -> f64 {
        let d = [
            p[0] - self.target[0],
            p[1] - self.target[1],
            p[2] - self.target[2],
        ];
        self.weight * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    }

    /// Adds `2 w Jₚᵀ (r − r_tar)` to `lq` and `2 w JₚᵀJₚ` to `lqq`, with Jₚ the
    /// linear rows of the 6×n tool Jacobian `jac` (column-major). Returns the value.
    pub fn add_derivatives(
        &self,
        p: [f64; 3],
        jac: &[f64],
        lq: &mut [f64],
        mut lqq: MatMut<'_, f64>,
    ) -> f64 {
        let n = lq.len();
        let d = [
            p[0] - self.target[0],
            p[1] - self.target[1],
            p[2] - self.target[2],
        ];
        let w2 = 2.0 * self.weight;
        for j in 0..n {
            let cj = &jac[6 * j..6 * j + 3];
            lq[j] += w2 * (cj[0] * d[0] + cj[1] * d[1] + cj[2] * d[2]);
            for i in 0..=j {
                let ci = &jac[6 * i..6 * i + 3];
                let h = w2 * (ci[0] * cj[0] + ci[1] * cj[1] + ci[2] * cj[2]);
                lqq[(i, j)] += h;
                if i != j {
                    lqq[(j, i)] += h;
                }
            }
        }
        self.value(p)
    }
}

/// Terminal tool velocity, a hit (beyond the paper): `w_hit |Jₚ(q) q̇ − v_tar|²`,
/// the tool point's linear velocity at T against the target's.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetVelocity {
    /// w_hit (s²/m²).
    pub weight: f64,
    /// v_tar in the base frame (m/s).
    pub velocity: [f64; 3],
}

/// The tool point's linear velocity v = Jₚ q̇ from the 6×n tool Jacobian
/// `jac` (column-major, linear rows first).
pub fn tool_velocity(jac: &[f64], qd: &[f64]) -> [f64; 3] {
    let mut v = [0.0; 3];
    for (j, w) in qd.iter().enumerate() {
        for r in 0..3 {
            v[r] += jac[6 * j + r] * w;
        }
    }
    v
}

/// ∂(Jₚ q̇)/∂q (3×n, column-major, into `out`) of a serial chain from its 6×n
/// tool Jacobian: the column i's derivative along joint j is
/// `ω_{min(i,j)} × Jₚ_{max(i,j)}` (a joint rotates what lies beyond it; a
/// prismatic joint's ω column is 0, and it turns nothing), so
/// `∂v/∂q_j = Σ_i q̇_i ω_{min(i,j)} × Jₚ_{max(i,j)}`.
pub fn tool_velocity_q_derivative(jac: &[f64], qd: &[f64], out: &mut [f64]) {
    let n = qd.len();
    let lin = |k: usize| [jac[6 * k], jac[6 * k + 1], jac[6 * k + 2]];
    let ang = |k: usize| [jac[6 * k + 3], jac[6 * k + 4], jac[6 * k + 5]];
    for j in 0..n {
        let mut col = [0.0; 3];
        for (i, w) in qd.iter().enumerate() {
            let c = cross(ang(i.min(j)), lin(i.max(j)));
            for r in 0..3 {
                col[r] += w * c[r];
            }
        }
        out[3 * j..3 * j + 3].copy_from_slice(&col);
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl TargetVelocity {
    /// The value at tool velocity `v`.
    pub fn value(&self, v: [f64; 3]) -> f64 {
        let d = [
            v[0] - self.velocity[0],
            v[1] - self.velocity[1],
            v[2] - self.velocity[2],
        ];
        self.weight * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    }

    /// Adds the Gauss–Newton derivatives in x = (q, q̇): `2 w Jᵀ d` to `lx`
    /// and `2 w JᵀJ` to `lxx` (2n×2n), with d = v − v_tar and J = [∂v/∂q,
    /// Jₚ] (∂v/∂q in `dv_dq`, 3×n, from [`tool_velocity_q_derivative`]).
    /// Returns the value.
    pub fn add_derivatives(
        &self,
        jac: &[f64],
        qd: &[f64],
        dv_dq: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        let n = qd.len();
        let v = tool_velocity(jac, qd);
        let d = [
            v[0] - self.velocity[0],
            v[1] - self.velocity[1],
            v[2] - self.velocity[2],
        ];
        // Column c of J (c < n: ∂v/∂q_c; else Jₚ column c − n).
        let col = |c: usize| -> [f64; 3] {
            if c < n {
                [dv_dq[3 * c], dv_dq[3 * c + 1], dv_dq[3 * c + 2]]
            } else {
                let k = c - n;
                [jac[6 * k], jac[6 * k + 1], jac[6 * k + 2]]
            }
        };
        let w2 = 2.0 * self.weight;
        for b in 0..2 * n {
            let cb = col(b);
            lx[b] += w2 * (cb[0] * d[0] + cb[1] * d[1] + cb[2] * d[2]);
            for a in 0..=b {
                let ca = col(a);
                let h = w2 * (ca[0] * cb[0] + ca[1] * cb[1] + ca[2] * cb[2]);
                lxx[(a, b)] += h;
                if a != b {
                    lxx[(b, a)] += h;
                }
            }
        }
        self.value(v)
    }
}

/// Terminal tool orientation (Sec. IV-B2): `w_o |log(R_tarᵀ R(q_K))|²`, the
/// squared geodesic angle between achieved and target orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetOrientation {
    /// w_o (1/rad²).
    pub weight: f64,
    /// R_tar in the base frame.
    pub rotation: Mat3,
}

impl TargetOrientation {
    /// The rotation-vector error `e = log(R_tarᵀ R)`.
    pub fn error(&self, r: &Mat3) -> [f64; 3] {
        log_so3(&transpose_mul(&self.rotation, r))
    }

    /// The value at tool rotation `r`.
    pub fn value(&self, r: &Mat3) -> f64 {
        let e = self.error(r);
        self.weight * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    }

    /// Adds the Gauss–Newton derivatives with the residual Jacobian
    /// `J_e = J_r⁻¹(e) Rᵀ J_ω` (J_ω: angular rows of the world-aligned Jacobian).
    pub fn add_derivatives(
        &self,
        r: &Mat3,
        jac: &[f64],
        lq: &mut [f64],
        mut lqq: MatMut<'_, f64>,
        je: &mut [f64],
    ) -> f64 {
        let n = lq.len();
        let e = self.error(r);
        let jinv = right_jacobian_inverse(e);
        // M = J_r⁻¹ Rᵀ
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = (0..3).map(|k| jinv[i][k] * r[j][k]).sum();
            }
        }
        for c in 0..n {
            let w = &jac[6 * c + 3..6 * c + 6];
            for i in 0..3 {
                je[3 * c + i] = m[i][0] * w[0] + m[i][1] * w[1] + m[i][2] * w[2];
            }
        }
        let w2 = 2.0 * self.weight;
        for j in 0..n {
            let cj = &je[3 * j..3 * j + 3];
            lq[j] += w2 * (cj[0] * e[0] + cj[1] * e[1] + cj[2] * e[2]);
            for i in 0..=j {
                let ci = &je[3 * i..3 * i + 3];
                let h = w2 * (ci[0] * cj[0] + ci[1] * cj[1] + ci[2] * cj[2]);
                lqq[(i, j)] += h;
                if i != j {
                    lqq[(j, i)] += h;
                }
            }
        }
        self.weight * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    }
}

/// A weighted squared norm `w |v|²` of a joint vector: the final-velocity term
/// `w_v |q̇_K|²` (eq. 3), the energy term `w_e |u_k|²` (eq. 3) and, with a
/// time-varying weight, the soft-start/stop term (eq. 15).
#[derive(Clone, Debug, PartialEq)]
pub struct SquaredNorm {
    /// The weight.
    pub weight: f64,
}

impl SquaredNorm {
    /// `w |v|²`.
    pub fn value(&self, v: &[f64]) -> f64 {
        self.weight * v.iter().map(|x| x * x).sum::<f64>()
    }
    /// Adds `2 w v` to `g` and `2 w I` to `h`; returns the value.
    pub fn add_derivatives(&self, v: &[f64], g: &mut [f64], h: MatMut<'_, f64>) -> f64 {
        self.add_scaled_derivatives(v, 1.0, g, h)
    }
    /// Adds `scale` times the gradient and Hessian; returns `scale` times the value.
    pub fn add_scaled_derivatives(
        &self,
        v: &[f64],
        scale: f64,
        g: &mut [f64],
        mut h: MatMut<'_, f64>,
    ) -> f64 {
        let w2 = 2.0 * scale * self.weight;
        for i in 0..v.len() {
            g[i] += w2 * v[i];
            h[(i, i)] += w2;
        }
        scale * self.value(v)
    }
    /// `w |v − r|²` (the same as [`Self::value`] at r = 0).
    pub fn value_about(&self, v: &[f64], r: &[f64]) -> f64 {
        self.weight * v.iter().zip(r).map(|(a, b)| (a - b) * (a - b)).sum::<f64>()
    }
    /// Adds `2 w (v − r)` to `g` and `2 w I` to `h`; returns `w |v − r|²`.
    pub fn add_derivatives_about(
        &self,
        v: &[f64],
        r: &[f64],
        g: &mut [f64],
        mut h: MatMut<'_, f64>,
    ) -> f64 {
        let w2 = 2.0 * self.weight;
        for i in 0..v.len() {
            g[i] += w2 * (v[i] - r[i]);
            h[(i, i)] += w2;
        }
        self.value_about(v, r)
    }
}

/// The joint-limit barrier of eq. 13 (positions) and eq. 14 (velocities):
/// `w Σ_i ([v_i − upper_i]_+² + [lower_i − v_i]_+²)` over **all** joints; exactly
/// zero strictly inside the limits.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitBarrier {
    /// w_pb or w_vb.
    pub weight: f64,
    /// Lower limits (−∞ for none).
    pub lower: Vec<f64>,
    /// Upper limits (+∞ for none).
    pub upper: Vec<f64>,
}

impl LimitBarrier {
    /// The value.
    pub fn value(&self, v: &[f64]) -> f64 {
        let mut s = 0.0;
        for i in 0..v.len() {
            let over = (v[i] - self.upper[i]).max(0.0);
            let under = (self.lower[i] - v[i]).max(0.0);
            s += over * over + under * under;
        }
        self.weight * s
    }
    /// Adds the gradient and the (diagonal, piecewise constant) Hessian.
    pub fn add_derivatives(&self, v: &[f64], g: &mut [f64], h: MatMut<'_, f64>) -> f64 {
        self.add_scaled_derivatives(v, 1.0, g, h)
    }
    /// Adds `scale` times the gradient and Hessian; returns `scale` times the value.
    pub fn add_scaled_derivatives(
        &self,
        v: &[f64],
        scale: f64,
        g: &mut [f64],
        mut h: MatMut<'_, f64>,
    ) -> f64 {
        let w2 = 2.0 * scale * self.weight;
        for i in 0..v.len() {
            let over = v[i] - self.upper[i];
            let under = self.lower[i] - v[i];
            if over > 0.0 {
                g[i] += w2 * over;
                h[(i, i)] += w2;
            } else if under > 0.0 {
                g[i] -= w2 * under;
                h[(i, i)] += w2;
            }
        }
        scale * self.value(v)
    }
    /// How far `v_i` lies beyond limit i: `max(v_i − upper_i, lower_i − v_i)`
    /// (negative inside).
    pub fn excess(&self, i: usize, v_i: f64) -> f64 {
        (v_i - self.upper[i]).max(self.lower[i] - v_i)
    }
    /// The largest violation `max_i max(excess_i, 0)`.
    pub fn violation(&self, v: &[f64]) -> f64 {
        (0..v.len())
            .map(|i| self.excess(i, v[i]).max(0.0))
            .fold(0.0, f64::max)
    }
}

/// The soft-start / soft-stop weight of eq. 15:
/// `w*_v(k) = 1 − k/K_s` for k < K_s, `1 − (K − k)/K_s` for k > K − K_s, else 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftStartStop {
    /// Ramp length K_s (steps); 0 switches the term off.
    pub k_s: usize,
    /// Horizon K.
    pub horizon: usize,
    /// A scale on w*_v (1 in the paper).
    pub scale: f64,
    /// The ramp at the end (the soft stop) on; off for a hit, which ends at
    /// speed.
    pub stop: bool,
}

impl SoftStartStop {
    /// `w*_v(k)` times the scale.
    pub fn weight(&self, k: usize) -> f64 {
        if self.k_s == 0 {
            return 0.0;
        }
        let ks = self.k_s as f64;
        let w = if k < self.k_s {
            1.0 - k as f64 / ks
        } else if self.stop && k + self.k_s > self.horizon {
            1.0 - (self.horizon - k.min(self.horizon)) as f64 / ks
        } else {
            0.0
        };
        self.scale * w
    }
}
