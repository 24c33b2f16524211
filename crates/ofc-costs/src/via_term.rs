//! A via point's cost term (the paper's outlook, Sec. V): the tool at a point,
//! and for a `[[via]] pose` also in an orientation, at one knot,
//!
//!   w |r(q_k) − r_via|² [+ w_o |log(R_viaᵀ R(q_k))|²],
//!
//! a point cost like the target's at K, not multiplied by dt.

use ilqg::faer::reborrow::ReborrowMut;
use ilqg::faer::MatMut;
use wam_model::Data;

use crate::terms::{TargetOrientation, TargetPosition};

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
}

impl ViaTerm {
    /// The value at the tool frame of `data` (forward kinematics done).
    pub fn value(&self, data: &Data) -> f64 {
        self.position.value(data.tool_position())
            + (self.orientation.as_ref()).map_or(0.0, |o| o.value(&data.tool_rotation()))
    }

    /// Adds the Gauss–Newton derivatives in q to `lq`, `lqq` (the tool frame
    /// of `data`, its Jacobian `jac` (6 × n, column-major), `je` a 3·n
    /// buffer); returns the value.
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
