//! Turning a control sequence at one time step into an initial guess at another
//! (the paper's Sec. IV-C coarse-to-fine scheme: solve at dt = 0.01, resample,
//! refine at dt = 0.002).

/// How controls between coarse knots are filled in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Interpolation {
    /// u(t) = u_i on [t_i, t_{i+1}): the input the coarse solution actually applied.
    ZeroOrderHold,
    /// Linear between the coarse knots t_i = i·dt (held after the last one).
    Linear,
}

/// Resamples `u` (K_from·nu, knot-major, step `dt_from`) to `k_to` knots of step
/// `dt_to`, writing `out` (k_to·nu).
pub fn resample_controls(
    u: &[f64],
    nu: usize,
    dt_from: f64,
    dt_to: f64,
    k_to: usize,
    interpolation: Interpolation,
    out: &mut [f64],
) {
    assert!(
        nu > 0 && u.len().is_multiple_of(nu) && !u.is_empty(),
        "u must hold K·nu values, K ≥ 1"
    );
    assert!(dt_from > 0.0 && dt_to > 0.0, "time steps must be positive");
    assert_eq!(out.len(), k_to * nu, "out must hold k_to·nu values");
    let k_from = u.len() / nu;
    for k in 0..k_to {
        let s = k as f64 * dt_to / dt_from;
        let dst = &mut out[k * nu..(k + 1) * nu];
        match interpolation {
            Interpolation::ZeroOrderHold => {
                let i = ((s + 1e-9).floor() as usize).min(k_from - 1);
                dst.copy_from_slice(&u[i * nu..(i + 1) * nu]);
            }
            Interpolation::Linear => {
                let i = (s.floor() as usize).min(k_from - 1);
                let j = (i + 1).min(k_from - 1);
                let w = (s - i as f64).clamp(0.0, 1.0);
                for c in 0..nu {
                    dst[c] = (1.0 - w) * u[i * nu + c] + w * u[j * nu + c];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_order_hold_repeats_each_coarse_control() {
        let u = [1.0, 2.0, 3.0];
        let mut out = [0.0; 15];
        resample_controls(
            &u,
            1,
            0.01,
            0.002,
            15,
            Interpolation::ZeroOrderHold,
            &mut out,
        );
        assert_eq!(
            out,
            [1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.0, 3.0]
        );
    }

    #[test]
    fn linear_interpolates_between_knots() {
        let u = [0.0, 10.0];
        let mut out = [0.0; 4];
        resample_controls(&u, 1, 0.01, 0.005, 4, Interpolation::Linear, &mut out);
        assert_eq!(out, [0.0, 5.0, 10.0, 10.0]);
    }
}
