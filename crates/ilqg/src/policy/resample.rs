//! A policy moved in time, in one place: shifted by whole knots (the
//! receding-horizon warm start), resampled to another knot period (the
//! paper's Sec. IV-C coarse to fine), upsampled into another policy in place
//! (an MPC re-plan written into the control grid), and held at its last law
//! beyond its end. Everywhere x̄ is interpolated linearly between knots and ū
//! and L are held (zero-order hold): the resampled law applies what the
//! original would at the same time.

use super::AffinePolicy;

impl AffinePolicy {
    /// The receding-horizon warm start: the same horizon, `knots` knots later
    /// ([`Self::shift`] on a copy).
    pub fn shifted(&self, knots: usize) -> AffinePolicy {
        let mut p = self.clone();
        p.shift(knots);
        p
    }

    /// Shifts the policy `knots` knots on in place: the first `knots` knots
    /// are dropped and the last knot (x̄_K, and ū, L of knot K − 1) is
    /// repeated to fill the end. Warm-start the next solve with it through
    /// [`crate::Solver::solve_from_policy`], whose closed-loop rollout absorbs
    /// the deviation of the measured state from x̄.
    pub fn shift(&mut self, knots: usize) {
        fn shift(v: &mut [f64], width: usize, n: usize) {
            let rows = v.len() / width;
            let n = n.min(rows - 1);
            v.copy_within(n * width.., 0);
            let last = (rows - 1 - n) * width;
            for r in rows - n..rows {
                v.copy_within(last..last + width, r * width);
            }
        }
        let (nx, nu) = (self.nx, self.nu);
        shift(&mut self.x, nx, knots);
        shift(&mut self.u, nu, knots);
        shift(&mut self.gains, nu * nx, knots);
    }

    /// The policy resampled from time step `dt_from` to `dt_to` with `k_to`
    /// control steps (paper Sec. IV-C, coarse to fine).
    pub fn resample(&self, dt_from: f64, dt_to: f64, k_to: usize) -> AffinePolicy {
        let (nx, nu, kk) = (self.nx, self.nu, self.horizon);
        let mut out = AffinePolicy::zeros(nx, nu, k_to);
        out.u_min.clone_from(&self.u_min);
        out.u_max.clone_from(&self.u_max);
        let ratio = dt_to / dt_from;
        for k in 0..=k_to {
            let s = k as f64 * ratio;
            let i = (s.floor() as usize).min(kk);
            let j = (i + 1).min(kk);
            let w = (s - i as f64).clamp(0.0, 1.0);
            let (a, b) = (self.x(i), self.x(j));
            for ((d, va), vb) in out.x_mut(k).iter_mut().zip(a).zip(b) {
                *d = (1.0 - w) * va + w * vb;
            }
        }
        for k in 0..k_to {
            let h = ((k as f64 * ratio + 1e-9).floor() as usize).min(kk - 1);
            out.u_mut(k).copy_from_slice(self.u(h));
            out.gain_flat_mut(k).copy_from_slice(self.gain_flat(h));
        }
        out
    }

    /// Writes this policy, upsampled to `m` knots per knot, into `dst` in
    /// place: the upsampled knots `from..from + len` become `dst`'s knots
    /// `at..at + len` (x̄ of knot `at + len` too). What [`Self::resample`]
    /// gives for the ratio 1/m, without allocating.
    pub fn upsample_into(
        &self,
        m: usize,
        from: usize,
        len: usize,
        dst: &mut AffinePolicy,
        at: usize,
    ) {
        let (nx, nu) = (self.nx, self.nu);
        for t in 0..=len {
            let (a, r) = ((from + t) / m, (from + t) % m);
            let xa = self.x(a);
            let d = dst.x_mut(at + t);
            if r == 0 {
                d.copy_from_slice(xa);
            } else {
                let w = r as f64 / m as f64;
                let xb = &self.x[(a + 1) * nx..(a + 2) * nx];
                for ((d, va), vb) in d.iter_mut().zip(xa).zip(xb) {
                    *d = (1.0 - w) * va + w * vb;
                }
            }
            if t < len {
                dst.u_mut(at + t)
                    .copy_from_slice(&self.u[a * nu..(a + 1) * nu]);
                dst.gain_flat_mut(at + t).copy_from_slice(self.gain_flat(a));
            }
        }
    }

    /// Appends `knots` knots of the last law (ū_{K−1}, L_{K−1} about x̄_K):
    /// a plan followed by a hold at its end.
    pub fn extend_held(&mut self, knots: usize) {
        let kk = self.horizon;
        self.set_horizon(kk + knots);
        for k in kk..kk + knots {
            self.x
                .copy_within(kk * self.nx..(kk + 1) * self.nx, (k + 1) * self.nx);
            self.u
                .copy_within((kk - 1) * self.nu..kk * self.nu, k * self.nu);
            let s = self.nu * self.nx;
            self.gains.copy_within((kk - 1) * s..kk * s, k * s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 4 knots, nx = 2, nu = 1, distinct numbers everywhere.
    fn plan() -> AffinePolicy {
        AffinePolicy::from_flat(
            2,
            1,
            (0..10).map(|i| i as f64 * 0.5).collect(),
            vec![1.0, 2.0, 3.0, 4.0],
            (0..8).map(|i| -(i as f64)).collect(),
            vec![f64::NEG_INFINITY],
            vec![f64::INFINITY],
        )
        .unwrap()
    }

    /// Upsampling in place gives what `resample` gives (x̄ linear, ū and L
    /// held), from any knot on.
    #[test]
    fn upsampling_in_place_is_the_resampled_policy() {
        let p = plan();
        let expected = p.resample(0.01, 0.002, 20);
        let mut out = AffinePolicy::zeros(2, 1, 20);
        out.x.fill(f64::NAN);
        p.upsample_into(5, 0, 20, &mut out, 0);
        for (a, b) in out.x_nominal().iter().zip(expected.x_nominal()) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert_eq!(out.u_nominal(), expected.u_nominal());
        assert_eq!(out.feedback_gains(), expected.feedback_gains());
        // Knots 7.. of the upsampled plan at knot 2 of another.
        let mut part = AffinePolicy::zeros(2, 1, 15);
        p.upsample_into(5, 7, 13, &mut part, 2);
        assert_eq!(part.u(2), expected.u(7));
        assert_eq!(part.gain_flat(14), expected.gain_flat(19));
        assert!((part.x(15)[1] - expected.x(20)[1]).abs() < 1e-12);
    }

    #[test]
    fn shifting_in_place_drops_the_first_knots_and_repeats_the_last() {
        let mut p = plan();
        p.shift(1);
        assert_eq!(p.u_nominal(), &[2.0, 3.0, 4.0, 4.0]);
        assert_eq!(p.x(0), &[1.0, 1.5]);
        assert_eq!(p.x(3), p.x(4));
        assert_eq!(p.gain_flat(3), &[-6.0, -7.0]);
    }

    #[test]
    fn a_held_end_repeats_the_last_law_about_the_final_state() {
        let mut p = plan();
        p.extend_held(3);
        assert_eq!(p.horizon(), 7);
        assert_eq!(p.u_nominal(), &[1.0, 2.0, 3.0, 4.0, 4.0, 4.0, 4.0]);
        assert_eq!(p.x(7), &[4.0, 4.5]);
        assert_eq!(p.gain_flat(6), &[-6.0, -7.0]);
        p.validate().unwrap();
    }

    /// `control_at` on the coarse policy is the resampled policy's law at
    /// the same time.
    #[test]
    fn the_law_at_a_time_is_the_resampled_laws() {
        let p = plan();
        let fine = p.resample(0.01, 0.002, 20);
        let x = [0.3, -0.2];
        for k in 0..20 {
            let (mut a, mut b) = ([0.0], [0.0]);
            fine.control(k, &x, &mut a);
            p.control_at(k as f64 * 0.002, 0.01, &x, &mut b);
            assert!((a[0] - b[0]).abs() < 1e-12, "knot {k}: {a:?} vs {b:?}");
        }
    }

    #[test]
    fn json_is_rows_and_reads_back_bit_for_bit() {
        let mut p = plan();
        p.set_bounds(&[-5.0], &[f64::INFINITY]).unwrap();
        let json = serde_json::to_string(&p).unwrap();
        assert!(
            json.contains(r#""feedback_gains":[[[-0.0,-1.0]],[[-2.0,-3.0]]"#),
            "{json}"
        );
        assert!(json.contains(r#""u_min":[-5.0],"u_max":[null]"#), "{json}");
        let back: AffinePolicy = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        // A gain matrix of 2 × 2 where the first is 1 × 2, a row cut short.
        let bad = json.replace("[[-2.0,-3.0]]", "[[-2.0,-3.0],[1.0,1.0]]");
        let e = serde_json::from_str::<AffinePolicy>(&bad).unwrap_err();
        assert!(
            e.to_string()
                .contains("feedback_gains[1] must be 1 rows of 2"),
            "{e}"
        );
        let bad = json.replace("[1.0,1.5]", "[1.0]");
        let e = serde_json::from_str::<AffinePolicy>(&bad).unwrap_err();
        assert!(
            e.to_string()
                .contains("x_nominal[1] must be 2 finite values"),
            "{e}"
        );
        let bad = json.replace(",[4.0,4.5]", "");
        let e = serde_json::from_str::<AffinePolicy>(&bad).unwrap_err();
        assert!(
            e.to_string().contains("x_nominal has 4 rows, expected 5"),
            "{e}"
        );
        let bad = json.replace("\"u_max\"", "\"u_mux\"");
        assert!(serde_json::from_str::<AffinePolicy>(&bad).is_err());
    }
}
