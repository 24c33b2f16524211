//! Rotation errors on SO(3): the log map, its right-Jacobian inverse, and the
//! yaw/pitch/roll of an error rotation (for Table IV).

use wam_model::spatial::Mat3;

/// `log(R)` as a rotation vector θ·a (rad), for a proper rotation matrix R.
pub fn log_so3(r: &Mat3) -> [f64; 3] {
    let tr = r[0][0] + r[1][1] + r[2][2];
    let c = ((tr - 1.0) * 0.5).clamp(-1.0, 1.0);
    let theta = c.acos();
    let w = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    if theta < 1e-6 {
        // θ/(2 sin θ) → ½ (1 + θ²/6)
        let f = 0.5 * (1.0 + theta * theta / 6.0);
        return [f * w[0], f * w[1], f * w[2]];
    }
    if std::f64::consts::PI - theta < 1e-6 {
        // Near π: axis from the symmetric part, R ≈ 2 a aᵀ − I.
        let mut axis = [0.0; 3];
        let d = [r[0][0], r[1][1], r[2][2]];
        let k = (0..3).max_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(0);
        let ak = ((d[k] + 1.0) * 0.5).max(0.0).sqrt();
        axis[k] = ak;
        for i in 0..3 {
            if i != k {
                axis[i] = (r[i][k] + r[k][i]) / (4.0 * ak);
            }
        }
        // sign from the antisymmetric part (vanishing at π exactly)
        let s = axis[0] * w[0] + axis[1] * w[1] + axis[2] * w[2];
        let sign = if s < 0.0 { -1.0 } else { 1.0 };
        return [
            sign * theta * axis[0],
            sign * theta * axis[1],
            sign * theta * axis[2],
        ];
    }
    let f = theta / (2.0 * theta.sin());
    [f * w[0], f * w[1], f * w[2]]
}

/// The inverse right Jacobian of SO(3) at the rotation vector `e`:
/// `J_r⁻¹(e) = I + ½[e]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [e]×²`, so that
/// `log(R exp(δ)) ≈ log(R) + J_r⁻¹(log R) δ`.
pub fn right_jacobian_inverse(e: [f64; 3]) -> Mat3 {
    let t2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let theta = t2.sqrt();
    let coef = if theta < 1e-4 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        1.0 / t2 - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    let ex = [[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]];
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let mut ex2 = 0.0;
            for k in 0..3 {
                ex2 += ex[i][k] * ex[k][j];
            }
            out[i][j] = if i == j { 1.0 } else { 0.0 } + 0.5 * ex[i][j] + coef * ex2;
        }
    }
    out
}

/// `aᵀ b`.
pub fn transpose_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[0][i] * b[0][j] + a[1][i] * b[1][j] + a[2][i] * b[2][j];
        }
    }
    c
}

/// Yaw, pitch, roll (ZYX Euler angles, rad) of `r = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn yaw_pitch_roll(r: &Mat3) -> [f64; 3] {
    let pitch = (-r[2][0]).clamp(-1.0, 1.0).asin();
    let yaw = r[1][0].atan2(r[0][0]);
    let roll = r[2][1].atan2(r[2][2]);
    [yaw, pitch, roll]
}

/// The orientation error of `achieved` relative to `target` reported in Table IV:
/// the yaw, pitch and roll of `R_err = R_targetᵀ R_achieved` (rad; all zero when
/// the orientations agree).
pub fn orientation_error_ypr(target: &Mat3, achieved: &Mat3) -> [f64; 3] {
    yaw_pitch_roll(&transpose_mul(target, achieved))
}

/// The angle (rad) of the rotation from `target` to `achieved`: |log(targetᵀ achieved)|.
pub fn angle_between(target: &Mat3, achieved: &Mat3) -> f64 {
    let e = log_so3(&transpose_mul(target, achieved));
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wam_model::spatial::{axis_angle, rpy_to_matrix};

    #[test]
    fn log_inverts_axis_angle() {
        for &(axis, angle) in &[
            ([1.0, 0.0, 0.0], 0.3),
            ([0.0, 0.6, 0.8], 2.0),
            ([0.0, 0.0, 1.0], 1e-8),
            ([0.48, 0.6, 0.64], std::f64::consts::PI - 1e-4),
            ([0.0, 1.0, 0.0], std::f64::consts::PI),
        ] {
            let e = log_so3(&axis_angle(axis, angle));
            for i in 0..3 {
                assert!(
                    (e[i] - angle * axis[i]).abs() < 1e-6,
                    "{axis:?} {angle}: {e:?}"
                );
            }
        }
    }

    #[test]
    fn yaw_pitch_roll_recovers_rpy() {
        let r = rpy_to_matrix([0.1, -0.2, 0.3]);
        let [y, p, ro] = yaw_pitch_roll(&r);
        assert!((y - 0.3).abs() < 1e-12 && (p + 0.2).abs() < 1e-12 && (ro - 0.1).abs() < 1e-12);
    }

    #[test]
    fn right_jacobian_inverse_linearises_the_log() {
        let r = axis_angle([0.0, 0.6, 0.8], 1.1);
        let e = log_so3(&r);
        let jinv = right_jacobian_inverse(e);
        let d = [1e-6, -2e-6, 0.5e-6];
        let n: f64 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let dr = axis_angle(
            [d[0] / n.sqrt(), d[1] / n.sqrt(), d[2] / n.sqrt()],
            n.sqrt(),
        );
        let mut rd = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                rd[i][j] = (0..3).map(|k| r[i][k] * dr[k][j]).sum();
            }
        }
        let e2 = log_so3(&rd);
        for i in 0..3 {
            let pred: f64 = (0..3).map(|j| jinv[i][j] * d[j]).sum();
            assert!((e2[i] - e[i] - pred).abs() < 1e-11);
        }
    }
}
