//! Small fixed-size 3D and spatial (6D) algebra used by the dynamics algorithms.
//!
//! Conventions (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, written in the
//! world frame as in Carpentier & Mansard, RSS 2018):
//! - a **motion** vector (twist, spatial velocity or acceleration) is `[ω; v_O]`:
//!   angular part first, then the linear velocity of the body-fixed point that is
//!   momentarily at the world origin O;
//! - a **force** vector (wrench) is `[n_O; f]`: moment about O first, then force;
//! - the pairing `m · f` is the plain dot product of the two 6-vectors (power).
//!
//! Everything here is `Copy` arrays; nothing allocates.

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A 3×3 matrix stored by rows: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];
/// A spatial motion or force vector (see module docs for the ordering).
pub type Vec6 = [f64; 6];
/// A 6×6 matrix stored by rows.
pub type Mat6 = [[f64; 6]; 6];

/// The 3×3 identity.
pub const IDENTITY3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

#[inline(always)]
pub(crate) fn add3(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub(crate) fn sub3(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub(crate) fn scale3(s: f64, a: Vec3) -> Vec3 {
    [s * a[0], s * a[1], s * a[2]]
}
/// The Euclidean distance |a − b| (m for positions).
pub fn distance(a: Vec3, b: Vec3) -> f64 {
    let d = sub3(a, b);
    dot3(d, d).sqrt()
}

#[inline(always)]
pub(crate) fn dot3(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline(always)]
pub(crate) fn cross3(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// `m · v`.
#[inline(always)]
pub(crate) fn mat3_vec(m: &Mat3, v: Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}
/// `a · b`.
#[inline(always)]
pub(crate) fn mat3_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}
/// `mᵀ`.
#[inline(always)]
pub(crate) fn transpose3(m: &Mat3) -> Mat3 {
    [
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]
}

/// Rotation matrix of the URDF `rpy` triple: `R = Rz(yaw) · Ry(pitch) · Rx(roll)`.
pub fn rpy_to_matrix(rpy: Vec3) -> Mat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
#[inline]
pub fn axis_angle(axis: Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let [x, y, z] = axis;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// Spatial cross product of two motions: `a ×ₘ b = [ωa × ωb; ωa × vb + va × ωb]`.
#[inline(always)]
pub(crate) fn cross_motion(a: &Vec6, b: &Vec6) -> Vec6 {
    let wa = [a[0], a[1], a[2]];
    let va = [a[3], a[4], a[5]];
    let wb = [b[0], b[1], b[2]];
    let vb = [b[3], b[4], b[5]];
    let w = cross3(wa, wb);
    let v = add3(cross3(wa, vb), cross3(va, wb));
    [w[0], w[1], w[2], v[0], v[1], v[2]]
}

/// Spatial cross product of a motion with a force: `a ×* f = [ω × n + v × f; ω × f]`.
#[inline(always)]
pub(crate) fn cross_force(a: &Vec6, f: &Vec6) -> Vec6 {
    let w = [a[0], a[1], a[2]];
    let v = [a[3], a[4], a[5]];
    let n = [f[0], f[1], f[2]];
    let ff = [f[3], f[4], f[5]];
    let top = add3(cross3(w, n), cross3(v, ff));
    let bot = cross3(w, ff);
    [top[0], top[1], top[2], bot[0], bot[1], bot[2]]
}

#[inline(always)]
pub(crate) fn dot6(a: &Vec6, b: &Vec6) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

#[inline(always)]
pub(crate) fn axpy6(y: &mut Vec6, s: f64, x: &Vec6) {
    for i in 0..6 {
        y[i] += s * x[i];
    }
}

#[inline(always)]
pub(crate) fn add6(a: &Vec6, b: &Vec6) -> Vec6 {
    [
        a[0] + b[0],
        a[1] + b[1],
        a[2] + b[2],
        a[3] + b[3],
        a[4] + b[4],
        a[5] + b[5],
    ]
}

#[inline(always)]
pub(crate) fn mat6_vec(m: &Mat6, v: &Vec6) -> Vec6 {
    let mut out = [0.0; 6];
    for i in 0..6 {
        out[i] = dot6(&m[i], v);
    }
    out
}

#[inline(always)]
pub(crate) fn mat6t_vec(m: &Mat6, v: &Vec6) -> Vec6 {
    let mut out = [0.0; 6];
    for k in 0..6 {
        let vk = v[k];
        for i in 0..6 {
            out[i] += m[k][i] * vk;
        }
    }
    out
}

/// A rigid body's spatial inertia about the world origin, stored by its ten
/// parameters: mass `m`, first moment `h = m·c` (c: centre of mass) and the
/// rotational inertia `i_o` about the origin. As a 6×6 matrix it is
/// `[[i_o, [h]×], [[h]×ᵀ, m·1]]` (symmetric).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpatialInertia {
    /// Mass (kg).
    pub mass: f64,
    /// First moment of mass `m·c` (kg m).
    pub h: Vec3,
    /// Rotational inertia about the frame origin (kg m²), symmetric.
    pub i_o: Mat3,
}

impl SpatialInertia {
    /// The inertia of a body of mass `mass` with centre of mass `com` and
    /// rotational inertia `i_com` about the centre of mass, all in one frame.
    pub fn from_com(mass: f64, com: Vec3, i_com: &Mat3) -> Self {
        let c2 = dot3(com, com);
        let mut i_o = *i_com;
        for r in 0..3 {
            for k in 0..3 {
                i_o[r][k] += mass * ((if r == k { c2 } else { 0.0 }) - com[r] * com[k]);
            }
        }
        Self {
            mass,
            h: scale3(mass, com),
            i_o,
        }
    }

    /// `I · m` for a motion `m`: `[i_o ω + h × v; m v − h × ω]`.
    #[inline(always)]
    pub fn mul_motion(&self, m: &Vec6) -> Vec6 {
        let w = [m[0], m[1], m[2]];
        let v = [m[3], m[4], m[5]];
        let top = add3(mat3_vec(&self.i_o, w), cross3(self.h, v));
        let bot = sub3(scale3(self.mass, v), cross3(self.h, w));
        [top[0], top[1], top[2], bot[0], bot[1], bot[2]]
    }

    /// Adds `other` to `self` (inertias about the same origin add).
    #[inline(always)]
    pub fn add_assign(&mut self, other: &SpatialInertia) {
        self.mass += other.mass;
        self.h = add3(self.h, other.h);
        for r in 0..3 {
            for k in 0..3 {
                self.i_o[r][k] += other.i_o[r][k];
            }
        }
    }

    /// The inertia expressed in the parent frame, where this frame has rotation
    /// `rot` and origin `pos` (both in parent coordinates).
    pub fn transformed(&self, rot: &Mat3, pos: Vec3) -> SpatialInertia {
        // I_parent = R I_o Rᵀ − ([Rh]×[p]× + [p]×[Rh]×) − m [p]×²
        let rh = mat3_vec(rot, self.h);
        // R I Rᵀ, symmetric: compute the upper triangle only.
        let ri = mat3_mul(rot, &self.i_o);
        let mut rio = [[0.0; 3]; 3];
        for r in 0..3 {
            for k in r..3 {
                let v = ri[r][0] * rot[k][0] + ri[r][1] * rot[k][1] + ri[r][2] * rot[k][2];
                rio[r][k] = v;
                rio[k][r] = v;
            }
        }
        let p = pos;
        let pd = dot3(p, p);
        let phd = dot3(p, rh);
        let mut i_o = rio;
        for r in 0..3 {
            for k in 0..3 {
                let delta = if r == k { 1.0 } else { 0.0 };
                // [a]×[b]× = b aᵀ − (a·b) 1
                let cross_term = (p[r] * rh[k] - phd * delta) + (rh[r] * p[k] - phd * delta);
                let p2 = p[r] * p[k] - pd * delta;
                i_o[r][k] -= cross_term + self.mass * p2;
            }
        }
        SpatialInertia {
            mass: self.mass,
            h: add3(rh, scale3(self.mass, p)),
            i_o,
        }
    }

    /// The 6×6 matrix form.
    pub fn to_matrix(&self) -> Mat6 {
        let mut m = [[0.0; 6]; 6];
        let h = self.h;
        let hx = [[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]];
        for r in 0..3 {
            for k in 0..3 {
                m[r][k] = self.i_o[r][k];
                m[r][k + 3] = hx[r][k];
                m[r + 3][k] = hx[k][r];
            }
            m[r + 3][r + 3] = self.mass;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inertia_transform_matches_from_com() {
        let ic = [[0.3, 0.01, -0.02], [0.01, 0.2, 0.03], [-0.02, 0.03, 0.25]];
        let c = [0.1, -0.2, 0.3];
        let local = SpatialInertia::from_com(2.0, c, &ic);
        let rot = rpy_to_matrix([0.3, -0.7, 1.1]);
        let p = [0.5, 0.4, -0.3];
        let a = local.transformed(&rot, p);
        let c_w = add3(mat3_vec(&rot, c), p);
        let ic_w = mat3_mul(&mat3_mul(&rot, &ic), &transpose3(&rot));
        let b = SpatialInertia::from_com(2.0, c_w, &ic_w);
        for r in 0..3 {
            assert!((a.h[r] - b.h[r]).abs() < 1e-14);
            for k in 0..3 {
                assert!((a.i_o[r][k] - b.i_o[r][k]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn axis_angle_matches_rpy_about_z() {
        let a = axis_angle([0.0, 0.0, 1.0], 0.4);
        let b = rpy_to_matrix([0.0, 0.0, 0.4]);
        for r in 0..3 {
            for k in 0..3 {
                assert!((a[r][k] - b[r][k]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn matrix_form_matches_mul_motion() {
        let s = SpatialInertia::from_com(
            1.5,
            [0.1, 0.2, -0.1],
            &[[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]],
        );
        let m = [0.3, -0.2, 0.5, 1.0, 2.0, -1.0];
        let a = s.mul_motion(&m);
        let b = mat6_vec(&s.to_matrix(), &m);
        for i in 0..6 {
            assert!((a[i] - b[i]).abs() < 1e-14);
        }
    }
}
