//! Throwing (the paper's outlook, Sec. V): where an object let go by the tool
//! lands, and the cost of missing the landing point.
//!
//! An object released at the tool point p with the tool's velocity v flies
//! ballistically (gravity g along −z of the base frame, no drag) and lands on
//! the plane z = h after
//!
//! ```text
//! t* = (v_z + √D) / g,      D = v_z² + 2 g (p_z − h)
//! ```
//!
//! (the later root: an object released below the plane and thrown up lands on
//! its way down), at `l = (p_x + v_x t*, p_y + v_y t*, h)`. The throw's cost is
//! a point cost at the release knot k_r, `w_throw |l_xy − l_tar,xy|²`.
//!
//! **Smoothness.** Where D < δ (the flight only grazes the plane, or never
//! reaches it) √D is continued by its tangent at δ, so the cost and its
//! gradient are continuous everywhere and the solver is pushed back towards
//! flights that land; [`landing`] itself reports no landing there.

use ilqg::faer::MatMut;

/// Below this D (m²/s²), √D is continued by its tangent (a vertical speed of
/// 0.1 m/s at the plane).
pub const GRAZING_D: f64 = 1e-2;

/// Where a ballistic flight lands.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Landing {
    /// The landing point (m, base frame; z is the plane's height).
    pub point: [f64; 3],
    /// The flight time t* (s).
    pub time: f64,
}

/// The landing of an object released at `p` with velocity `v` under gravity
/// `g` (> 0, along −z) on the plane z = `height`; `None` if it never comes down
/// to that plane (D < 0).
pub fn landing(p: [f64; 3], v: [f64; 3], g: f64, height: f64) -> Option<Landing> {
    let d = v[2] * v[2] + 2.0 * g * (p[2] - height);
    if d.is_nan() || d < 0.0 {
        return None;
    }
    let t = (v[2] + d.sqrt()) / g;
    Some(Landing {
        point: [p[0] + v[0] * t, p[1] + v[1] * t, height],
        time: t,
    })
}

/// The throw's cost term: `w |l_xy(p, v) − l_tar,xy|²` with p = r(q) and
/// v = Jₚ(q) q̇ at the release knot.
#[derive(Clone, Debug, PartialEq)]
pub struct ThrowLanding {
    /// w_throw (1/m²).
    pub weight: f64,
    /// The landing point aimed at (m, base frame; its z is the plane's height).
    pub target: [f64; 3],
    /// g (m/s², > 0), along −z of the base frame.
    pub gravity: f64,
}

impl ThrowLanding {
    /// The smooth flight time and its derivatives along p_z and v_z.
    fn flight(&self, p: [f64; 3], v: [f64; 3]) -> (f64, f64, f64) {
        let g = self.gravity;
        let d = v[2] * v[2] + 2.0 * g * (p[2] - self.target[2]);
        // s(D) = √D, continued by its tangent below GRAZING_D.
        let (s, ds) = if d >= GRAZING_D {
            let r = d.sqrt();
            (r, 0.5 / r)
        } else {
            let r = GRAZING_D.sqrt();
            (r + (d - GRAZING_D) * 0.5 / r, 0.5 / r)
        };
        let t = (v[2] + s) / g;
        // ∂D/∂p_z = 2g, ∂D/∂v_z = 2 v_z.
        (t, 2.0 * ds, (1.0 + 2.0 * v[2] * ds) / g)
    }

    /// The residual l_xy − l_tar,xy and its 2×6 derivative along (p, v).
    pub fn residual(&self, p: [f64; 3], v: [f64; 3]) -> ([f64; 2], [[f64; 6]; 2]) {
        let (t, dt_dpz, dt_dvz) = self.flight(p, v);
        let e = [
            p[0] + v[0] * t - self.target[0],
            p[1] + v[1] * t - self.target[1],
        ];
        let mut g = [[0.0; 6]; 2];
        for (a, row) in g.iter_mut().enumerate() {
            row[a] = 1.0; // ∂/∂p_a
            row[2] = v[a] * dt_dpz; // ∂/∂p_z
            row[3 + a] = t; // ∂/∂v_a
            row[5] = v[a] * dt_dvz; // ∂/∂v_z
        }
        (e, g)
    }

    /// The value at release position `p` and velocity `v`.
    pub fn value(&self, p: [f64; 3], v: [f64; 3]) -> f64 {
        let (e, _) = self.residual(p, v);
        self.weight * (e[0] * e[0] + e[1] * e[1])
    }

    /// Adds the Gauss–Newton derivatives in x = (q, q̇), `2 w Gᵀ e` to `lx` and
    /// `2 w GᵀG` to `lxx` (2n×2n), with G = ∂l/∂p [Jₚ 0] + ∂l/∂v [∂v/∂q Jₚ]
    /// (`jac`: the 6×n tool Jacobian, column-major; `dv_dq`: 3×n from
    /// [`crate::terms::tool_velocity_q_derivative`]). Returns the value.
    pub fn add_derivatives(
        &self,
        p: [f64; 3],
        jac: &[f64],
        qd: &[f64],
        dv_dq: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        let n = qd.len();
        let v = crate::terms::tool_velocity(jac, qd);
        let (e, g) = self.residual(p, v);
        // Column c of G (2 entries).
        let col = |c: usize| -> [f64; 2] {
            let mut out = [0.0; 2];
            for (a, row) in g.iter().enumerate() {
                out[a] = if c < n {
                    (0..3)
                        .map(|r| row[r] * jac[6 * c + r] + row[3 + r] * dv_dq[3 * c + r])
                        .sum()
                } else {
                    let k = c - n;
                    (0..3).map(|r| row[3 + r] * jac[6 * k + r]).sum()
                };
            }
            out
        };
        let w2 = 2.0 * self.weight;
        for b in 0..2 * n {
            let cb = col(b);
            lx[b] += w2 * (cb[0] * e[0] + cb[1] * e[1]);
            for a in 0..=b {
                let ca = col(a);
                let h = w2 * (ca[0] * cb[0] + ca[1] * cb[1]);
                lxx[(a, b)] += h;
                if a != b {
                    lxx[(b, a)] += h;
                }
            }
        }
        self.weight * (e[0] * e[0] + e[1] * e[1])
    }
}

/// The farthest horizontal distance a flight released at height `z0` above the
/// plane, at speed at most `speed`, covers under gravity `g`; `None` if no such
/// flight comes down to the plane from a release point that high (the plane is
/// above what the speed can reach).
pub fn max_range(speed: f64, g: f64, z0: f64) -> Option<f64> {
    let r = speed * speed + 2.0 * g * z0;
    (r >= 0.0).then(|| speed / g * r.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landing_of_a_horizontal_throw_is_closed_form() {
        // From 1.25 m at 2 m/s: t* = √(2·1.25/10) = 0.5 s, 1 m away.
        let l = landing([0.0, 0.0, 1.25], [2.0, 0.0, 0.0], 10.0, 0.0).unwrap();
        assert!((l.time - 0.5).abs() < 1e-15);
        assert!((l.point[0] - 1.0).abs() < 1e-15 && l.point[1] == 0.0);
        // Up at 45° from the plane: range v²/g.
        let s = 3.0 / 2f64.sqrt();
        let l = landing([0.0, 0.0, 0.0], [0.0, s, s], 9.0, 0.0).unwrap();
        assert!((l.point[1] - 1.0).abs() < 1e-12, "{l:?}");
        assert!((max_range(3.0, 9.0, 0.0).unwrap() - 1.0).abs() < 1e-12);
        // Never comes down to a plane 1 m above at 1 m/s upwards.
        assert!(landing([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 9.81, 1.0).is_none());
        assert!(max_range(1.0, 9.81, -1.0).is_none());
    }

    #[test]
    fn residual_derivatives_match_central_differences() {
        let term = ThrowLanding {
            weight: 1.0,
            target: [1.5, 0.2, -0.3],
            gravity: 9.81,
        };
        for (p, v) in [
            ([0.4, 0.1, 0.8], [2.0, 0.5, 1.5]),
            ([0.4, 0.1, -0.3005], [2.0, 0.5, -0.05]), // D < 0: the tangent branch
        ] {
            let (_, g) = term.residual(p, v);
            let mut z = [p[0], p[1], p[2], v[0], v[1], v[2]];
            for c in 0..6 {
                let h = 1e-6;
                let z0 = z[c];
                z[c] = z0 + h;
                let (ep, _) = term.residual([z[0], z[1], z[2]], [z[3], z[4], z[5]]);
                z[c] = z0 - h;
                let (em, _) = term.residual([z[0], z[1], z[2]], [z[3], z[4], z[5]]);
                z[c] = z0;
                for a in 0..2 {
                    let fd = (ep[a] - em[a]) / (2.0 * h);
                    assert!((fd - g[a][c]).abs() < 1e-6, "{a},{c}: {fd} vs {}", g[a][c]);
                }
            }
        }
    }
}
