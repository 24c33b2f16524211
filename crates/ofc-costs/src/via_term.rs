//! A via point's cost term (the paper's outlook, Sec. V): the tool at a point,
//! for a `[[via]] pose` also in an orientation, and for a `[[via]] velocity`
//! (a hit on the way) at a velocity, at one knot,
//!
//!   w |r(q_k) − r_via|² [+ w_o |log(R_viaᵀ R(q_k))|²] [+ w_v |Jₚ(q_k) q̇_k − v_via|²],
//!
//! a point cost like the target's at K, not multiplied by dt.

use ilqg::faer::reborrow::ReborrowMut;
use ilqg::faer::MatMut;
use wam_model::{Data, Model};

use crate::terms::{tool_velocity, TargetOrientation, TargetPosition, TargetVelocity};

/// A via point's term at the absolute knot `knot` (the problem's knot plus
/// [`crate::ReachingCost::knot_offset`]).
#[derive(Clone, Debug)]
pub struct ViaTerm {
    /// The knot (1 ≤ knot ≤ K − 1).
    pub knot: usize,
    /// Its weight and point.
    pub position: TargetPosition,
    /// Its orientation weight and rotation (a `[[via]] pose`), if any.
    pub orientation: Option<TargetOrientation>,
    /// Its velocity weight and tool velocity (a `[[via]] velocity`), if any.
    pub velocity: Option<TargetVelocity>,
}

impl ViaTerm {
    /// The value at x = (q, q̇): the tool frame into `data`, and for a
    /// velocity the tool Jacobian into `jac` (6 × n).
    pub fn value(&self, model: &Model, data: &mut Data, jac: &mut [f64], x: &[f64]) -> f64 {
        let (q, qd) = x.split_at(model.nq());
        match &self.velocity {
            None => wam_model::forward_kinematics(model, data, q),
            Some(_) => wam_model::tool_jacobian(model, data, q, jac),
        }
        self.position.value(data.tool_position())
            + (self.orientation.as_ref()).map_or(0.0, |o| o.value(&data.tool_rotation()))
            + (self.velocity.as_ref()).map_or(0.0, |t| t.value(tool_velocity(jac, qd)))
    }

    /// Adds the Gauss–Newton derivatives at x = (q, q̇) to `lx` (2n) and
    /// `lxx` (2n × 2n); returns the value. `data` and `jac` (6 × n,
    /// column-major) hold the tool frame and Jacobian at q; `je` (3·n) and
    /// `dv_dq` (3·n) are buffers. The position and orientation terms move the
    /// joint-angle block only, the velocity's the whole state.
    #[allow(clippy::too_many_arguments)]
    pub fn add_derivatives(
        &self,
        data: &Data,
        jac: &[f64],
        x: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
        je: &mut [f64],
        dv_dq: &mut [f64],
    ) -> f64 {
        let n = x.len() / 2;
        let (lq, mut lqq) = (&mut lx[..n], lxx.rb_mut().submatrix_mut(0, 0, n, n));
        let mut v = (self.position).add_derivatives(data.tool_position(), jac, lq, lqq.rb_mut());
        if let Some(o) = &self.orientation {
            v += o.add_derivatives(&data.tool_rotation(), jac, lq, lqq, je);
        }
        if let Some(t) = &self.velocity {
            let qd = &x[n..];
            crate::terms::tool_velocity_q_derivative(jac, qd, dv_dq);
            v += t.add_derivatives(jac, qd, dv_dq, lx, lxx);
        }
        v
    }
}
