//! The controllers the paper runs on the robot, behind one trait.

use std::sync::Arc;

use ilqg::AffinePolicy;
use wam_model::{Data, Model};

use crate::minjerk::MinJerk;

/// A feedback controller sampled once per control period during the reach.
pub trait Controller {
    /// Writes the torque command for reach step `k` from the measured state.
    fn control(&mut self, k: usize, x_measured: &[f64], u: &mut [f64]);

    /// Whether the controller also commands the hold after the reach (steps
    /// k ≥ K of [`crate::run_episode`]) instead of the planning model's
    /// gravity compensation. Default false.
    fn holds(&self) -> bool {
        false
    }
}

/// The OFC law of eq. 7–8: `u_k = clamp(ū_k + L_k (x_k − x̄_k))`.
#[derive(Debug)]
pub struct OfcController<'a> {
    /// The ILQG policy.
    pub policy: &'a AffinePolicy,
}

impl Controller for OfcController<'_> {
    fn control(&mut self, k: usize, x: &[f64], u: &mut [f64]) {
        self.policy.control(k, x, u);
    }
}

/// The nominal torques alone (no feedback): the open-loop optimal controller.
#[derive(Debug)]
pub struct OpenLoopController<'a> {
    /// The ILQG policy whose ū is replayed.
    pub policy: &'a AffinePolicy,
}

impl Controller for OpenLoopController<'_> {
    fn control(&mut self, k: usize, _x: &[f64], u: &mut [f64]) {
        self.policy.open_loop_control(k, u);
    }
}

/// Minimum-jerk tracking: eq. 16 `u = P (q* − q) + D (q̇* − q̇)`, or with the
/// inverse-dynamics feedforward of eq. 17 `u = τ(q*, q̇*, q̈*) + P (q* − q) + D (q̇* − q̇)`
/// (τ from the planning model, friction included as in eq. 9).
#[derive(Debug)]
pub struct MinJerkPd {
    /// The reference trajectory.
    pub trajectory: MinJerk,
    /// Position gains P per joint.
    pub p: Vec<f64>,
    /// Velocity gains D per joint.
    pub d: Vec<f64>,
    /// Torque limits (the command is clamped to ±u_max).
    pub u_max: Vec<f64>,
    feedforward: Option<(Arc<Model>, Data)>,
    buf: [Vec<f64>; 4],
}

impl MinJerkPd {
    /// PD tracking, eq. 16 (no gravity compensation, exactly as printed).
    pub fn pd(trajectory: MinJerk, p: Vec<f64>, d: Vec<f64>, u_max: Vec<f64>) -> Self {
        let n = p.len();
        Self {
            trajectory,
            p,
            d,
            u_max,
            feedforward: None,
            buf: std::array::from_fn(|_| vec![0.0; n]),
        }
    }

    /// Inverse-dynamics feedforward + PD, eq. 17.
    pub fn feedforward_pd(
        trajectory: MinJerk,
        p: Vec<f64>,
        d: Vec<f64>,
        u_max: Vec<f64>,
        model: Arc<Model>,
    ) -> Self {
        let data = Data::new(&model);
        let mut c = Self::pd(trajectory, p, d, u_max);
        c.feedforward = Some((model, data));
        c
    }
}

impl Controller for MinJerkPd {
    fn control(&mut self, k: usize, x: &[f64], u: &mut [f64]) {
        let n = self.p.len();
        let t = k as f64 * self.trajectory.dt;
        let [q, qd, qdd, b] = &mut self.buf;
        self.trajectory.sample(t, q, qd, qdd);
        for i in 0..n {
            u[i] = self.p[i] * (q[i] - x[i]) + self.d[i] * (qd[i] - x[n + i]);
        }
        if let Some((model, data)) = &mut self.feedforward {
            let mut tau = std::mem::take(b);
            wam_model::rnea(model, data, q, qd, qdd, &mut tau);
            for i in 0..n {
                u[i] += tau[i];
            }
            wam_model::friction_torque(model, qd, &mut tau);
            for i in 0..n {
                u[i] += tau[i];
            }
            *b = tau;
        }
        for i in 0..n {
            u[i] = u[i].clamp(-self.u_max[i], self.u_max[i]);
        }
    }
}

/// The paper's condition (b)/(d) gains: P = max_k,i |L_P,k(i, i)|,
/// D = max_k,i |L_D,k(i, i)| over the ILQG feedback gains L_k = [L_P L_D].
pub fn max_diagonal_gains(policy: &AffinePolicy) -> (f64, f64) {
    let n = policy.nu();
    let (mut p, mut d) = (0.0f64, 0.0f64);
    for k in 0..policy.horizon() {
        let l = policy.gain(k);
        for i in 0..n {
            p = p.max(l[(i, i)].abs());
            d = d.max(l[(i, n + i)].abs());
        }
    }
    (p, d)
}

/// The largest signed diagonal velocity gain max_k,i L_D,k(i, i) and its joint i.
/// With u = ū + L(x − x̄) (eq. 7–8) a positive one pushes a moving joint further.
pub fn largest_velocity_gain(policy: &AffinePolicy) -> (f64, usize) {
    let n = policy.nu();
    let mut worst = (f64::NEG_INFINITY, 0);
    for k in 0..policy.horizon() {
        let l = policy.gain(k);
        for i in 0..n {
            if l[(i, n + i)] > worst.0 {
                worst = (l[(i, n + i)], i);
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_velocity_gain_is_signed_and_diagonal() {
        // Two joints, two knots, L = [L_P L_D]: the off-diagonal 9.0 and the
        // position gain 5.0 are not velocity diagonals; −7.0 is larger in size
        // than 0.5 but not larger.
        // Column-major 2 × 4: rows [5 0 d0 9] and [0 5 9 d1].
        let gains = |d0: f64, d1: f64| [5.0, 0.0, 0.0, 5.0, d0, 9.0, 9.0, d1];
        let mut policy = AffinePolicy::zeros(4, 2, 2);
        policy.gain_flat_mut(0).copy_from_slice(&gains(-7.0, -1.0));
        policy.gain_flat_mut(1).copy_from_slice(&gains(-2.0, 0.5));
        assert_eq!(largest_velocity_gain(&policy), (0.5, 1));
        assert_eq!(max_diagonal_gains(&policy), (5.0, 7.0));
    }
}
