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

    /// Adds the Gauss–Newton derivatives in q to `lq`, `lqq` (the tool frame
    /// of `data`, its Jacobian `jac` (6 × n, column-major), `je` a 3·n
    /// buffer); returns the value. The velocity's part, which also moves
    /// q̇, is [`TargetVelocity::add_derivatives`] on the whole state.
    pub fn add_derivatives(
        &self,
        data: &Data,
        jac: &[f64],
        lq: &mut [f64],
        mut lqq: MatMut<'_, f64>,
        je: &mut [f64],
    ) -> f64 {
        let mut v = self
            .position
            .add_derivatives(data.tool_position(), jac, lq, lqq.rb_mut());
        if let Some(o) = &self.orientation {
            v += o.add_derivatives(&data.tool_rotation(), jac, lq, lqq, je);
        }
        v
    }
}
