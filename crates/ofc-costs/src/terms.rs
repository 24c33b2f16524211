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

/// A joint posture held in the tool task's null space:
/// `w (q − q_ref)ᵀ N (q − q_ref)`, N = I − Jᵀ(J Jᵀ + λ² I)⁻¹ J the projector
/// onto the joint motions that leave the tool where it is, at q_ref (J: the
/// rows of the tool Jacobian the task constrains; λ = 1e-3 keeps N defined
/// at a singular posture). Constant N: the term is quadratic. It holds what a
/// tool target leaves free (a 7-DoF arm's elbow, a position target's wrist)
/// without pulling the tool away from the target.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPosture {
    /// w (1/(rad² s) in a running cost).
    pub weight: f64,
    /// q_ref (rad).
    pub q_ref: Vec<f64>,
    /// N (n×n, column-major, symmetric).
    pub metric: Vec<f64>,
}

impl JointPosture {
    /// No posture term (w = 0, n joints).
    pub fn none(n: usize) -> Self {
        Self {
            weight: 0.0,
            q_ref: vec![0.0; n],
            metric: vec![0.0; n * n],
        }
    }

    /// The posture `q_ref` with weight `weight` in the null space of the
    /// first `rows` rows (3: position, 6: pose) of the 6×n tool Jacobian
    /// `jac` (column-major) at q_ref.
    pub fn in_null_space(weight: f64, q_ref: &[f64], jac: &[f64], rows: usize) -> Self {
        let mut p = Self::none(q_ref.len());
        p.weight = weight;
        p.set_in_null_space(q_ref, jac, rows);
        p
    }

    /// Moves the posture to `q_ref` and N to the null space there (in place,
    /// no allocation; `rows` ≤ 6).
    pub fn set_in_null_space(&mut self, q_ref: &[f64], jac: &[f64], rows: usize) {
        let n = q_ref.len();
        let rows = rows.min(6);
        let j = |r: usize, c: usize| jac[6 * c + r];
        // A = J Jᵀ + λ² I (rows × rows), by Cholesky: A = C Cᵀ.
        let mut ch = [0.0; 36];
        for r in 0..rows {
            for s in 0..=r {
                let a = (0..n).map(|c| j(r, c) * j(s, c)).sum::<f64>()
                    + if r == s { 1e-6 } else { 0.0 };
                let v = a - (0..s).map(|t| ch[r * 6 + t] * ch[s * 6 + t]).sum::<f64>();
                ch[r * 6 + s] = if r == s {
                    v.max(1e-12).sqrt()
                } else {
                    v / ch[s * 6 + s]
                };
            }
        }
        // Columns of A⁻¹ J: solve C Cᵀ y = J e_c for every joint c.
        let mut y = [0.0; 6];
        for c in 0..n {
            for r in 0..rows {
                y[r] =
                    (j(r, c) - (0..r).map(|t| ch[r * 6 + t] * y[t]).sum::<f64>()) / ch[r * 6 + r];
            }
            for r in (0..rows).rev() {
                y[r] = (y[r] - (r + 1..rows).map(|t| ch[t * 6 + r] * y[t]).sum::<f64>())
                    / ch[r * 6 + r];
            }
            // Column c of N: e_c − Jᵀ y.
            for i in 0..n {
                let jt_y: f64 = (0..rows).map(|r| j(r, i) * y[r]).sum();
                self.metric[i + c * n] = if i == c { 1.0 } else { 0.0 } - jt_y;
            }
        }
        self.q_ref.copy_from_slice(q_ref);
    }

    /// `w (q − q_ref)ᵀ N (q − q_ref)`.
    pub fn value(&self, q: &[f64]) -> f64 {
        if self.weight == 0.0 {
            return 0.0;
        }
        let n = q.len();
        let mut v = 0.0;
        for c in 0..n {
            let dc = q[c] - self.q_ref[c];
            for i in 0..n {
                v += (q[i] - self.q_ref[i]) * self.metric[i + c * n] * dc;
            }
        }
        self.weight * v
    }

    /// Adds `2 w N (q − q_ref)` to `g` and `2 w N` to `h`; returns the value.
    pub fn add_derivatives(&self, q: &[f64], g: &mut [f64], mut h: MatMut<'_, f64>) -> f64 {
        if self.weight == 0.0 {
            return 0.0;
        }
        let n = q.len();
        let w2 = 2.0 * self.weight;
        for c in 0..n {
            let dc = q[c] - self.q_ref[c];
            for i in 0..n {
                let m = self.metric[i + c * n];
                g[i] += w2 * m * dc;
                h[(i, c)] += w2 * m;
            }
        }
        self.value(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// N is the projector onto J's null space: J N = 0, N² = N, N = Nᵀ, and
    /// the term's derivatives are those of its quadratic form.
    #[test]
    fn the_null_space_posture_projects_out_the_tool_task() {
        let n = 7;
        // A 6×7 Jacobian with no structure (column-major).
        let jac: Vec<f64> = (0..6 * n)
            .map(|i| ((i * 37 % 11) as f64 - 5.0) / 7.0)
            .collect();
        for rows in [3, 6] {
            let q_ref = vec![0.1; n];
            let p = JointPosture::in_null_space(2.0, &q_ref, &jac, rows);
            let m = |i: usize, c: usize| p.metric[i + c * n];
            for r in 0..rows {
                for c in 0..n {
                    let jn: f64 = (0..n).map(|i| jac[6 * i + r] * m(i, c)).sum();
                    assert!(jn.abs() < 1e-5, "rows {rows}: (J N)[{r},{c}] = {jn}");
                }
            }
            for i in 0..n {
                for c in 0..n {
                    let nn: f64 = (0..n).map(|t| m(i, t) * m(t, c)).sum();
                    assert!((nn - m(i, c)).abs() < 1e-5 && (m(i, c) - m(c, i)).abs() < 1e-12);
                }
            }
            let trace: f64 = (0..n).map(|i| m(i, i)).sum();
            assert!((trace - (n - rows) as f64).abs() < 1e-4, "rank {trace}");
            let q: Vec<f64> = (0..n).map(|i| 0.3 * i as f64).collect();
            let (mut g, mut h) = (vec![0.0; n], ilqg::faer::Mat::<f64>::zeros(n, n));
            let v = p.add_derivatives(&q, &mut g, h.as_mut());
            assert_eq!(v, p.value(&q));
            for i in 0..n {
                let mut qp = q.clone();
                qp[i] += 1e-6;
                let mut qm = q.clone();
                qm[i] -= 1e-6;
                let fd = (p.value(&qp) - p.value(&qm)) / 2e-6;
                assert!(
                    (fd - g[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{i}: {fd} vs {}",
                    g[i]
                );
            }
        }
    }
}
