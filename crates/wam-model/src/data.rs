//! The reusable workspace of the algorithms (Model/Data split, as in Pinocchio).

use crate::model::Model;
use crate::spatial::{Mat3, Mat6, SpatialInertia, Vec3, Vec6, IDENTITY3};

/// Preallocated buffers and the latest results of the algorithms for one
/// [`Model`]. Create it once with [`Data::new`]; no algorithm allocates.
///
/// Results that callers read (body and tool placements) have accessors; the
/// rest is scratch space whose contents are unspecified between calls.
#[derive(Clone, Debug)]
pub struct Data {
    pub(crate) n: usize,
    pub(crate) body_rot: Vec<Mat3>,
    pub(crate) body_pos: Vec<Vec3>,
    pub(crate) tool_rot: Mat3,
    pub(crate) tool_pos: Vec3,
    /// Motion subspace S_i of every joint, world frame.
    pub(crate) s: Vec<Vec6>,
    /// Spatial inertia of every body about the world origin.
    pub(crate) inertia: Vec<SpatialInertia>,
    /// Composite inertia I^C_i = Σ_{k ≥ i} I_k.
    pub(crate) ic: Vec<SpatialInertia>,
    pub(crate) v: Vec<Vec6>,
    pub(crate) a: Vec<Vec6>,
    /// Body forces f_i, then (after the backward pass) subtree forces F_i.
    pub(crate) f: Vec<Vec6>,
    /// I^C_i S_i.
    pub(crate) ics: Vec<Vec6>,
    pub(crate) m: Vec<f64>,
    pub(crate) chol: Vec<f64>,
    pub(crate) tmp: Vec<f64>,
    pub(crate) tmp2: Vec<f64>,
    // implicit-friction Newton solve: τ', residual, q̇ + hā, step, trial q̇ + hā,
    // b at q̇ + hā and at the trial, reciprocal pivots
    pub(crate) imp_tau: Vec<f64>,
    pub(crate) imp_r: Vec<f64>,
    pub(crate) imp_w: Vec<f64>,
    pub(crate) imp_step: Vec<f64>,
    pub(crate) imp_trial: Vec<f64>,
    pub(crate) imp_b: Vec<f64>,
    pub(crate) imp_b_trial: Vec<f64>,
    pub(crate) imp_inv_diag: Vec<f64>,
    // derivatives
    pub(crate) psi_d: Vec<Vec6>,
    pub(crate) psi_dd: Vec<Vec6>,
    pub(crate) bc: Vec<Mat6>,
    pub(crate) btc_s: Vec<Vec6>,
    pub(crate) dtau_dq: Vec<f64>,
    pub(crate) dtau_dqd: Vec<f64>,
    // articulated-body algorithm
    pub(crate) ia: Vec<Mat6>,
    pub(crate) pa: Vec<Vec6>,
    pub(crate) u_aba: Vec<Vec6>,
    pub(crate) d_aba: Vec<f64>,
    pub(crate) tau_aba: Vec<f64>,
    pub(crate) c_aba: Vec<Vec6>,
}

impl Data {
    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nq();
        Self {
            n,
            body_rot: vec![IDENTITY3; n],
            body_pos: vec![[0.0; 3]; n],
            tool_rot: IDENTITY3,
            tool_pos: [0.0; 3],
            s: vec![[0.0; 6]; n],
            inertia: vec![SpatialInertia::default(); n],
            ic: vec![SpatialInertia::default(); n],
            v: vec![[0.0; 6]; n],
            a: vec![[0.0; 6]; n],
            f: vec![[0.0; 6]; n],
            ics: vec![[0.0; 6]; n],
            m: vec![0.0; n * n],
            chol: vec![0.0; n * n],
            tmp: vec![0.0; n],
            tmp2: vec![0.0; n],
            imp_tau: vec![0.0; n],
            imp_r: vec![0.0; n],
            imp_w: vec![0.0; n],
            imp_step: vec![0.0; n],
            imp_trial: vec![0.0; n],
            imp_b: vec![0.0; n],
            imp_b_trial: vec![0.0; n],
            imp_inv_diag: vec![0.0; n],
            psi_d: vec![[0.0; 6]; n],
            psi_dd: vec![[0.0; 6]; n],
            bc: vec![[[0.0; 6]; 6]; n],
            btc_s: vec![[0.0; 6]; n],
            dtau_dq: vec![0.0; n * n],
            dtau_dqd: vec![0.0; n * n],
            ia: vec![[[0.0; 6]; 6]; n],
            pa: vec![[0.0; 6]; n],
            u_aba: vec![[0.0; 6]; n],
            d_aba: vec![0.0; n],
            tau_aba: vec![0.0; n],
            c_aba: vec![[0.0; 6]; n],
        }
    }

    /// Tool (tip link) position in the base frame (m), as of the last call that
    /// ran forward kinematics.
    pub fn tool_position(&self) -> Vec3 {
        self.tool_pos
    }

    /// Tool rotation in the base frame (columns: tool x, y, z axes).
    pub fn tool_rotation(&self) -> Mat3 {
        self.tool_rot
    }

    /// Placement of body `i` (the frame of joint `i` after its motion) in the base
    /// frame: (rotation, origin).
    pub fn body_placement(&self, i: usize) -> (Mat3, Vec3) {
        (self.body_rot[i], self.body_pos[i])
    }

    /// The last mass matrix computed by [`crate::mass_matrix`],
    /// [`crate::forward_dynamics`] or [`crate::forward_dynamics_derivatives`]
    /// (n×n, column-major).
    pub fn last_mass_matrix(&self) -> &[f64] {
        &self.m
    }
}
