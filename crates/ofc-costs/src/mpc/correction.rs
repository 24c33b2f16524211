//! The coarse re-plan grid as a correction of the fine plan (`[mpc]
//! coarse_correction`, issue #28).
//!
//! A plan on 20 ms knots is not the plan on the task's 2 ms grid: its
//! discretisation moves the trajectory (a throw's release velocity by a few
//! per cent, a UR5's final approach by millimetres). Replacing the fine plan
//! by the coarse one makes the re-planned reach worse than the fixed policy
//! when the plant barely differs from the model. Instead the coarse grid keeps
//! the offset between the two plans before the reach, on the control grid,
//!
//!   b_x(t) = x̄_fine(t) − x̄_coarse(t),   b_u(t) = ū_fine(t) − ū_coarse(t),
//!
//! re-plans from the measured state less b_x at its tick (the state in the
//! coarse plan's frame), and writes the new coarse plan plus b (its gains
//! the coarse plan's). Without a deviation the re-plan is the coarse plan before the
//! reach, and what it writes is the fine plan: the fixed policy. With one, the
//! fine plan moves by the coarse plan's change.

use ilqg::AffinePolicy;

/// The offset b of the module docs and a buffer for the shifted state.
pub(super) struct Correction {
    nx: usize,
    nu: usize,
    /// Control ticks of the reach (K).
    steps: usize,
    /// b_x at ticks 0..=K, knot-major.
    x: Vec<f64>,
    /// b_u at ticks 0..K, knot-major.
    u: Vec<f64>,
    /// The measured state less b_x at its tick.
    shifted: Vec<f64>,
}

impl Correction {
    /// The offset between `fine` (`fine_spacing` ticks per knot) and
    /// `coarse` (`coarse_spacing`), both plans of the whole reach of `steps`
    /// control ticks.
    pub(super) fn new(
        fine: &AffinePolicy,
        fine_spacing: usize,
        coarse: &AffinePolicy,
        coarse_spacing: usize,
        steps: usize,
    ) -> Self {
        let (nx, nu) = (fine.nx(), fine.nu());
        let mut f = AffinePolicy::zeros(nx, nu, steps);
        fine.upsample_into(fine_spacing, 0, steps, &mut f, 0);
        let mut c = AffinePolicy::zeros(nx, nu, steps);
        coarse.upsample_into(coarse_spacing, 0, steps, &mut c, 0);
        let minus = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a - b).collect();
        Self {
            nx,
            nu,
            steps,
            x: minus(f.x_nominal(), c.x_nominal()),
            u: minus(f.u_nominal(), c.u_nominal()),
            shifted: vec![0.0; nx],
        }
    }

    /// b_x at control tick `tick` (the last one past the end).
    fn bx(&self, tick: usize) -> &[f64] {
        knot(&self.x, self.nx, tick.min(self.steps))
    }

    /// b_u at control tick `tick` (the last one past the end).
    fn bu(&self, tick: usize) -> &[f64] {
        knot(&self.u, self.nu, tick.min(self.steps - 1))
    }

    /// The state `x` measured at control tick `tick`, in the coarse plan's
    /// frame: x − b_x(tick).
    pub(super) fn shifted(&mut self, tick: usize, x: &[f64]) -> &[f64] {
        let b = knot(&self.x, self.nx, tick.min(self.steps));
        for ((d, v), b) in self.shifted.iter_mut().zip(x).zip(b) {
            *d = v - b;
        }
        &self.shifted
    }

    /// Adds b to `dst`'s knots `at..=at + len` (ū up to `at + len − 1`), knot
    /// `at + t` taking b at tick `tick0 + t · stride`. The gains stay the
    /// coarse plan's: the fine plan's 2 ms gains about the coarse plan's
    /// corrected feedforward made the Panda's light wrist diverge (29 re-plans
    /// of 10 trials, 66 mm at T, measured), the coarse ones hold it (1.1 mm).
    pub(super) fn add_to(
        &self,
        dst: &mut AffinePolicy,
        at: usize,
        len: usize,
        tick0: usize,
        stride: usize,
    ) {
        for t in 0..=len {
            let tick = tick0 + t * stride;
            for (d, v) in dst.x_mut(at + t).iter_mut().zip(self.bx(tick)) {
                *d += v;
            }
            if t < len {
                for (d, v) in dst.u_mut(at + t).iter_mut().zip(self.bu(tick)) {
                    *d += v;
                }
            }
        }
    }
}

/// Knot `t` of a knot-major buffer of `n` values per knot.
fn knot(v: &[f64], n: usize, t: usize) -> &[f64] {
    &v[t * n..(t + 1) * n]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A policy of `k` knots whose x̄, ū and gains are `f(knot)`.
    fn ramp(k: usize, f: impl Fn(usize) -> f64) -> AffinePolicy {
        let mut p = AffinePolicy::zeros(2, 1, k);
        for t in 0..=k {
            p.x_mut(t).fill(f(t));
            if t < k {
                p.u_mut(t).fill(f(t));
                p.gain_flat_mut(t).fill(f(t));
            }
        }
        p
    }

    #[test]
    fn the_coarse_plan_before_the_reach_becomes_the_fine_plan() {
        // 12 ticks: a fine plan on the control grid, a coarse one on 4 ticks.
        let fine = ramp(12, |t| (t * t) as f64);
        let coarse = ramp(3, |t| 3.0 * t as f64);
        let mut c = Correction::new(&fine, 1, &coarse, 4, 12);
        // The fine plan's state at tick 8 is the coarse plan's at its knot 2.
        assert_eq!(c.shifted(8, &[64.0, 64.0]), &[6.0, 6.0]);
        let mut out = AffinePolicy::zeros(2, 1, 12);
        coarse.upsample_into(4, 0, 12, &mut out, 0);
        c.add_to(&mut out, 0, 12, 0, 1);
        for t in 0..=12 {
            assert!((out.x(t)[0] - fine.x(t)[0]).abs() < 1e-12, "x at {t}");
            if t < 12 {
                assert_eq!(out.u(t), fine.u(t), "u at {t}");
            }
        }
        // On a grid of 2 ticks per knot, from tick 4: knots sample ticks 4, 6, ….
        let mut half = AffinePolicy::zeros(2, 1, 4);
        coarse.upsample_into(2, 2, 4, &mut half, 0);
        c.add_to(&mut half, 0, 4, 4, 2);
        for t in 0..=4 {
            assert!((half.x(t)[0] - fine.x(4 + 2 * t)[0]).abs() < 1e-12);
        }
    }
}
