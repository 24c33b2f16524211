//! The minimum-jerk joint trajectory (Flash & Hogan 1985): a fifth-order
//! polynomial from q0 to qf in time T with zero velocity and acceleration at both
//! ends: q*(t) = q0 + (qf − q0)(10τ³ − 15τ⁴ + 6τ⁵), τ = t/T.

/// A minimum-jerk trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct MinJerk {
    /// Start posture.
    pub q0: Vec<f64>,
    /// End posture.
    pub qf: Vec<f64>,
    /// Duration T (s).
    pub duration: f64,
    /// Control period used to map reach steps to time (s).
    pub dt: f64,
}

impl MinJerk {
    /// q*, q̇*, q̈* at time t (held at the ends outside [0, T]).
    pub fn sample(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let tt = self.duration;
        let s = (t / tt).clamp(0.0, 1.0);
        let (s2, s3) = (s * s, s * s * s);
        let pos = 10.0 * s3 - 15.0 * s3 * s + 6.0 * s3 * s2;
        let vel = (30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2) / tt;
        let acc = (60.0 * s - 180.0 * s2 + 120.0 * s3) / (tt * tt);
        let inside = (0.0..=tt).contains(&t);
        for i in 0..q.len() {
            let dq = self.qf[i] - self.q0[i];
            q[i] = self.q0[i] + dq * pos;
            qd[i] = if inside { dq * vel } else { 0.0 };
            qdd[i] = if inside { dq * acc } else { 0.0 };
        }
    }
}
