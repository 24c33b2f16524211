//! The paper's cost as an `ilqg` [`Cost`] (eq. 12–15):
//!
//! `v* = w_p |r(q_K) − r_tar|² + w_v |q̇_K|² [+ w_o |log(R_tarᵀ R(q_K))|²]
//!      + dt Σ_{k=0}^{K−1} ( w_e |u_k|² + P(q_k) + V(q̇_k) + w*_v(k) |q̇_k|² )
//!      [+ Σ_via w_i |r(q_{k_i}) − r_i|² (+ w_o,i |log(R_iᵀ R(q_{k_i}))|²) (+ w_v,i |v(x_{k_i}) − v_i|²)] [+ w_hit |Jₚ(q_K) q̇_K − v_tar|²]
//!      [+ w_throw |l_xy(r(q_{k_r}), Jₚ q̇_{k_r}) − l_tar|²]`,
//!
//! the last sum over the via points (the paper's outlook, Sec. V): point
//! costs at their knots, like the target's at K, not multiplied by dt; then a
//! hit's tool velocity at T, and a throw's ballistic landing point
//! ([`crate::throw`]) from the tool's state at the release knot k_r.
//!
//! **Sum bounds.** The paper writes Σ_{k=0}^{K}; a K-step problem has controls
//! u_0 … u_{K−1} only, so the running sum stops at K−1 (as in Crocoddyl and the
//! comparison harness). The state part of the k = K term can be added to the
//! terminal cost with `final_knot_in_running_sum` (it is dominated by w_v anyway).
//! This is the one place where the running cost is multiplied by dt.

use std::sync::Arc;

use ilqg::faer::reborrow::ReborrowMut;
use ilqg::faer::MatMut;
use ilqg::{Cost, StageDerivatives};
use wam_model::{Data, Model};

use crate::collision::{CollisionsWorkspace, ObstacleBarrier};
use crate::terms::{
    LimitBarrier, SoftStartStop, SquaredNorm, TargetOrientation, TargetPosition, TargetVelocity,
};
use crate::throw::ThrowLanding;

/// The composite reaching cost. A term whose weight is 0 (or that is `None`) is off.
#[derive(Clone, Debug)]
pub struct ReachingCost {
    model: Arc<Model>,
    /// Time step dt multiplying the running cost (s).
    pub dt: f64,
    /// Terminal tool position (eq. 3).
    pub target_position: Option<TargetPosition>,
    /// Terminal tool orientation (Sec. IV-B2).
    pub target_orientation: Option<TargetOrientation>,
    /// Terminal tool velocity, a hit (beyond the paper): w_hit |Jₚ q̇_K − v_tar|².
    pub target_velocity: Option<TargetVelocity>,
    /// Terminal joint velocity, the stopping condition (eq. 3).
    pub final_velocity: SquaredNorm,
    /// Energy w_e |u|² (eq. 3).
    pub energy: SquaredNorm,
    /// Joint-angle barrier P(q) (eq. 13).
    pub position_barrier: LimitBarrier,
    /// Joint-velocity barrier V(q̇) (eq. 14).
    pub velocity_barrier: LimitBarrier,
    /// Soft-start / soft-stop (eq. 15).
    pub soft_start_stop: SoftStartStop,
    /// Add dt·(P + V + w*_v(K)|q̇|²) at k = K to the terminal cost.
    pub final_knot_in_running_sum: bool,
    /// The absolute knot of the problem's knot 0 (0; a shrinking-horizon
    /// re-plan from knot j sets j, so that the soft start/stop of eq. 15
    /// stays where it is in time).
    pub knot_offset: usize,
    /// The regulator terms of a receding hold after the reach (`None` for a
    /// reach, the paper's cost).
    pub hold: Option<HoldTerms>,
    /// Via points: `w |r(q_k) − r_via|²` at their (absolute) knots, sorted.
    pub via_points: Vec<ViaTerm>,
    /// A throw: the landing's miss at the release knot.
    pub throw: Option<ThrowTerm>,
    /// Obstacles under the paper's soft limits: dt Σ_k w Σ max(0, margin − d)²
    /// (under hard limits they are constraints, not costs).
    pub obstacle_barrier: Option<ObstacleBarrier>,
}

/// A throw's term at the (absolute) release knot `knot`.
#[derive(Clone, Debug)]
pub struct ThrowTerm {
    /// The release knot (1 ≤ knot ≤ K − 1).
    pub knot: usize,
    /// Its weight, landing point and gravity.
    pub landing: ThrowLanding,
}

pub use crate::via_term::ViaTerm;

/// A hold's running terms, beside the reach's: the tool at the target at every
/// knot, `dt Σ w_h |r(q_k) − r_tar|²`, and the energy measured from a torque
/// reference (gravity at the held posture), `dt Σ w_e |u_k − u_ref|²` in place
/// of `w_e |u_k|²`: a window that holds the arm where it is, not one that lets
/// it sag until the window's end. Two joint-space terms hold what the tool
/// target leaves free (a 7-DoF arm's null space, which a plant heavier than
/// the model otherwise lets drift at a steady speed): the held posture in the
/// tool task's null space ([`crate::terms::JointPosture`], `dt Σ w_q (q_k −
/// q_ref)ᵀ N (q_k − q_ref)`), and a damping `dt Σ w_qd |q̇_k|²`. Not split
/// out by [`ReachingCost::breakdown`] (a reach's report).
#[derive(Clone, Debug)]
pub struct HoldTerms {
    /// w_h (1/(m² s)) and r_tar.
    pub position: TargetPosition,
    /// u_ref (N m), one per joint.
    pub u_ref: Vec<f64>,
    /// w_q (1/(rad² s)), q_ref (the plan's final posture) and N.
    pub posture: crate::terms::JointPosture,
    /// w_qd (s/rad²); 0: no damping term.
    pub damping: SquaredNorm,
}

/// The cost of a trajectory split by term (the same numbers the solver sees).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CostBreakdown {
    /// w_p |r(q_K) − r_tar|².
    pub target_position: f64,
    /// w_o |log(R_tarᵀ R)|².
    pub target_orientation: f64,
    /// w_hit |Jₚ q̇_K − v_tar|².
    #[serde(default)]
    pub target_velocity: f64,
    /// w_v |q̇_K|².
    pub final_velocity: f64,
    /// dt Σ w_e |u_k|².
    pub energy: f64,
    /// dt Σ P(q_k).
    pub position_barrier: f64,
    /// dt Σ V(q̇_k).
    pub velocity_barrier: f64,
    /// dt Σ w*_v(k) |q̇_k|².
    pub soft_start_stop: f64,
    /// Σ_via w |r(q_k) − r_via|².
    #[serde(default)]
    pub via_points: f64,
    /// w_throw |l_xy − l_tar|² at the release knot.
    #[serde(default)]
    pub throw_landing: f64,
    /// dt Σ w Σ max(0, margin − d)², the obstacles' barrier.
    #[serde(default)]
    pub obstacle_barrier: f64,
    /// The sum.
    pub total: f64,
}

/// Workspace of [`ReachingCost`].
#[derive(Debug)]
pub struct ReachingCostWorkspace {
    data: Data,
    jac: Vec<f64>,
    je: Vec<f64>,
    dv_dq: Vec<f64>,
    collisions: Option<CollisionsWorkspace>,
    /// Clearances and their gradients (pairs, pairs × n).
    clearance: Vec<f64>,
    clearance_grad: Vec<f64>,
}

impl ReachingCost {
    /// A cost over `model`'s joints; fill the public fields to configure it.
    pub fn new(model: Arc<Model>, dt: f64, horizon: usize) -> Self {
        Self {
            dt,
            target_position: None,
            target_orientation: None,
            target_velocity: None,
            final_velocity: SquaredNorm { weight: 0.0 },
            energy: SquaredNorm { weight: 0.0 },
            position_barrier: LimitBarrier {
                weight: 0.0,
                lower: model.q_min.clone(),
                upper: model.q_max.clone(),
            },
            velocity_barrier: LimitBarrier {
                weight: 0.0,
                lower: model.qd_max.iter().map(|v| -v).collect(),
                upper: model.qd_max.clone(),
            },
            soft_start_stop: SoftStartStop {
                k_s: 0,
                horizon,
                scale: 1.0,
                stop: true,
            },
            final_knot_in_running_sum: false,
            knot_offset: 0,
            hold: None,
            via_points: Vec::new(),
            throw: None,
            obstacle_barrier: None,
            model,
        }
    }

    /// The robot model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The via point at the problem's knot k, if any.
    fn via_at(&self, k: usize) -> Option<&ViaTerm> {
        let abs = k + self.knot_offset;
        self.via_points
            .binary_search_by_key(&abs, |v| v.knot)
            .ok()
            .map(|i| &self.via_points[i])
    }

    fn obstacle_pairs(&self) -> usize {
        (self.obstacle_barrier.as_ref()).map_or(0, |b| b.collisions.pairs())
    }

    /// The throw, if its release is at the problem's knot k.
    fn throw_at(&self, k: usize) -> Option<&ThrowTerm> {
        self.throw
            .as_ref()
            .filter(|t| t.knot == k + self.knot_offset)
    }

    /// The running cost split by term at knot k (without dt).
    fn running_parts(&self, k: usize, q: &[f64], qd: &[f64], u: &[f64]) -> [f64; 4] {
        [
            self.energy.value(u),
            self.position_barrier.value(q),
            self.velocity_barrier.value(qd),
            self.soft_start_stop.weight(k + self.knot_offset)
                * qd.iter().map(|v| v * v).sum::<f64>(),
        ]
    }

    /// The cost of a trajectory (`x`: (K+1)·2n, `u`: K·n, knot-major) by term.
    pub fn breakdown(&self, x: &[f64], u: &[f64]) -> CostBreakdown {
        let n = self.model.nq();
        let kk = u.len() / n;
        let mut b = CostBreakdown::default();
        for k in 0..kk {
            let (q, qd) = x[2 * n * k..2 * n * (k + 1)].split_at(n);
            let p = self.running_parts(k, q, qd, &u[n * k..n * (k + 1)]);
            b.energy += self.dt * p[0];
            b.position_barrier += self.dt * p[1];
            b.velocity_barrier += self.dt * p[2];
            b.soft_start_stop += self.dt * p[3];
        }
        if let Some(ob) = &self.obstacle_barrier {
            let mut ws = ob.collisions.new_workspace();
            let mut c = vec![0.0; ob.collisions.pairs()];
            for k in 0..kk {
                b.obstacle_barrier +=
                    self.dt * ob.value(&mut ws, &mut c, &x[2 * n * k..2 * n * k + n]);
            }
        }
        let mut data = Data::new(&self.model);
        let mut jac = vec![0.0; 6 * n];
        for k in 0..kk {
            if let Some(v) = self.via_at(k) {
                let xk = &x[2 * n * k..2 * n * (k + 1)];
                b.via_points += v.value(&self.model, &mut data, &mut jac, xk);
            }
            if let Some(t) = self.throw_at(k) {
                let xk = &x[2 * n * k..2 * n * (k + 1)];
                b.throw_landing += throw_value(&self.model, &mut data, &mut jac, t, xk);
            }
        }
        let (q, qd) = x[2 * n * kk..2 * n * (kk + 1)].split_at(n);
        wam_model::forward_kinematics(&self.model, &mut data, q);
        if let Some(t) = &self.target_position {
            b.target_position = t.value(data.tool_position());
        }
        if let Some(t) = &self.target_orientation {
            b.target_orientation = t.value(&data.tool_rotation());
        }
        if let Some(t) = &self.target_velocity {
            wam_model::tool_jacobian(&self.model, &mut data, q, &mut jac);
            b.target_velocity = t.value(crate::terms::tool_velocity(&jac, qd));
        }
        b.final_velocity = self.final_velocity.value(qd);
        if self.final_knot_in_running_sum {
            let p = self.running_parts(kk, q, qd, &[]);
            b.position_barrier += self.dt * p[1];
            b.velocity_barrier += self.dt * p[2];
            b.soft_start_stop += self.dt * p[3];
        }
        b.total = b.target_position
            + b.target_orientation
            + b.target_velocity
            + b.final_velocity
            + b.energy
            + b.position_barrier
            + b.velocity_barrier
            + b.soft_start_stop
            + b.via_points
            + b.throw_landing
            + b.obstacle_barrier;
        b
    }
}

impl Cost for ReachingCost {
    type Workspace = ReachingCostWorkspace;

    fn workspace(&self) -> ReachingCostWorkspace {
        let n = self.model.nq();
        ReachingCostWorkspace {
            data: Data::new(&self.model),
            jac: vec![0.0; 6 * n],
            je: vec![0.0; 3 * n],
            dv_dq: vec![0.0; 3 * n],
            collisions: (self.obstacle_barrier.as_ref()).map(|b| b.collisions.new_workspace()),
            clearance: vec![0.0; self.obstacle_pairs()],
            clearance_grad: vec![0.0; self.obstacle_pairs() * n],
        }
    }

    fn is_nonnegative(&self) -> bool {
        // Squared norms and one-sided quadratic barriers: ≥ 0 with weights ≥ 0.
        let weights = [
            self.dt,
            self.final_velocity.weight,
            self.energy.weight,
            self.position_barrier.weight,
            self.velocity_barrier.weight,
            self.soft_start_stop.scale,
            self.target_position.as_ref().map_or(0.0, |t| t.weight),
            self.target_orientation.as_ref().map_or(0.0, |t| t.weight),
            self.target_velocity.as_ref().map_or(0.0, |t| t.weight),
            self.throw.as_ref().map_or(0.0, |t| t.landing.weight),
            self.obstacle_barrier.as_ref().map_or(0.0, |b| b.weight),
        ];
        weights.iter().all(|&w| w >= 0.0)
            && self.via_points.iter().all(|v| v.position.weight >= 0.0)
    }

    fn running(&self, ws: &mut ReachingCostWorkspace, k: usize, x: &[f64], u: &[f64]) -> f64 {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        let via = self
            .via_at(k)
            .map_or(0.0, |v| v.value(&self.model, &mut ws.data, &mut ws.jac, x))
            + self.throw_at(k).map_or(0.0, |t| {
                throw_value(&self.model, &mut ws.data, &mut ws.jac, t, x)
            })
            + match (&self.obstacle_barrier, ws.collisions.as_mut()) {
                (Some(b), Some(cws)) => self.dt * b.value(cws, &mut ws.clearance, q),
                _ => 0.0,
            };
        let Some(h) = &self.hold else {
            return self.dt * self.running_parts(k, q, qd, u).iter().sum::<f64>() + via;
        };
        let p = self.running_parts(k, q, qd, &[]);
        let energy = self.energy.value_about(u, &h.u_ref);
        wam_model::forward_kinematics(&self.model, &mut ws.data, q);
        let position = h.position.value(ws.data.tool_position());
        let joints = h.posture.value(q) + h.damping.value(qd);
        self.dt * (energy + p[1] + p[2] + p[3] + position + joints) + via
    }

    fn running_derivatives(
        &self,
        ws: &mut ReachingCostWorkspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        d: StageDerivatives<'_>,
    ) -> f64 {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        let StageDerivatives {
            lx,
            lu,
            mut lxx,
            mut luu,
            mut lux,
        } = d;
        lx.fill(0.0);
        lu.fill(0.0);
        lxx.fill(0.0);
        luu.fill(0.0);
        lux.fill(0.0);
        let (lq, lqd) = lx.split_at_mut(n);
        let mut v = match &self.hold {
            None => self.energy.add_derivatives(u, lu, luu.rb_mut()),
            Some(h) => {
                let e = self
                    .energy
                    .add_derivatives_about(u, &h.u_ref, lu, luu.rb_mut());
                wam_model::tool_jacobian(&self.model, &mut ws.data, q, &mut ws.jac);
                let joints =
                    h.posture
                        .add_derivatives(q, lq, lxx.rb_mut().submatrix_mut(0, 0, n, n))
                        + h.damping.add_derivatives(
                            qd,
                            lqd,
                            lxx.rb_mut().submatrix_mut(n, n, n, n),
                        );
                e + joints
                    + h.position.add_derivatives(
                        ws.data.tool_position(),
                        &ws.jac,
                        lq,
                        lxx.rb_mut().submatrix_mut(0, 0, n, n),
                    )
            }
        };
        v += self
            .position_barrier
            .add_derivatives(q, lq, lxx.rb_mut().submatrix_mut(0, 0, n, n));
        v += self
            .velocity_barrier
            .add_derivatives(qd, lqd, lxx.rb_mut().submatrix_mut(n, n, n, n));
        let w_soft = self.soft_start_stop.weight(k + self.knot_offset);
        if w_soft != 0.0 {
            v += SquaredNorm { weight: w_soft }.add_derivatives(
                qd,
                lqd,
                lxx.rb_mut().submatrix_mut(n, n, n, n),
            );
        }
        if let (Some(b), Some(cws)) = (&self.obstacle_barrier, ws.collisions.as_mut()) {
            v += b.add_derivatives(
                cws,
                &mut ws.clearance,
                &mut ws.clearance_grad,
                q,
                &mut lx[..n],
                lxx.rb_mut().submatrix_mut(0, 0, n, n),
            );
        }
        // × dt, the one place where the running cost meets the time step.
        let dt = self.dt;
        for g in lx.iter_mut().chain(lu.iter_mut()) {
            *g *= dt;
        }
        scale(lxx.rb_mut(), dt);
        scale(luu, dt);
        v *= dt;
        // A via point's term is a point cost, not multiplied by dt.
        if let Some(via) = self.via_at(k) {
            wam_model::tool_jacobian(&self.model, &mut ws.data, q, &mut ws.jac);
            v += via.add_derivatives(
                &ws.data,
                &ws.jac,
                x,
                lx,
                lxx.rb_mut(),
                &mut ws.je,
                &mut ws.dv_dq,
            );
        }
        if let Some(t) = self.throw_at(k) {
            wam_model::tool_jacobian(&self.model, &mut ws.data, q, &mut ws.jac);
            crate::terms::tool_velocity_q_derivative(&ws.jac, qd, &mut ws.dv_dq);
            v +=
                t.landing
                    .add_derivatives(ws.data.tool_position(), &ws.jac, qd, &ws.dv_dq, lx, lxx);
        }
        v
    }

    fn terminal(&self, ws: &mut ReachingCostWorkspace, x: &[f64]) -> f64 {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        let mut v = self.final_velocity.value(qd);
        if self.target_position.is_some() || self.target_orientation.is_some() {
            wam_model::forward_kinematics(&self.model, &mut ws.data, q);
            if let Some(t) = &self.target_position {
                v += t.value(ws.data.tool_position());
            }
            if let Some(t) = &self.target_orientation {
                v += t.value(&ws.data.tool_rotation());
            }
        }
        if let Some(t) = &self.target_velocity {
            wam_model::tool_jacobian(&self.model, &mut ws.data, q, &mut ws.jac);
            v += t.value(crate::terms::tool_velocity(&ws.jac, qd));
        }
        if self.final_knot_in_running_sum {
            let p = self.running_parts(self.soft_start_stop.horizon, q, qd, &[]);
            v += self.dt * (p[1] + p[2] + p[3]);
        }
        v
    }

    fn terminal_derivatives(
        &self,
        ws: &mut ReachingCostWorkspace,
        x: &[f64],
        lx: &mut [f64],
        mut lxx: MatMut<'_, f64>,
    ) -> f64 {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        lx.fill(0.0);
        lxx.fill(0.0);
        let (lq, lqd) = lx.split_at_mut(n);
        let mut v =
            self.final_velocity
                .add_derivatives(qd, lqd, lxx.rb_mut().submatrix_mut(n, n, n, n));
        if self.target_position.is_some() || self.target_orientation.is_some() {
            wam_model::tool_jacobian(&self.model, &mut ws.data, q, &mut ws.jac);
            if let Some(t) = &self.target_position {
                v += t.add_derivatives(
                    ws.data.tool_position(),
                    &ws.jac,
                    lq,
                    lxx.rb_mut().submatrix_mut(0, 0, n, n),
                );
            }
            if let Some(t) = &self.target_orientation {
                let r = ws.data.tool_rotation();
                v += t.add_derivatives(
                    &r,
                    &ws.jac,
                    lq,
                    lxx.rb_mut().submatrix_mut(0, 0, n, n),
                    &mut ws.je,
                );
            }
        }
        if let Some(t) = &self.target_velocity {
            wam_model::tool_jacobian(&self.model, &mut ws.data, q, &mut ws.jac);
            crate::terms::tool_velocity_q_derivative(&ws.jac, qd, &mut ws.dv_dq);
            v += t.add_derivatives(&ws.jac, qd, &ws.dv_dq, lx, lxx.rb_mut());
        }
        if self.final_knot_in_running_sum {
            // The k = K state terms of the running sum, times dt.
            let dt = self.dt;
            let (lq, lqd) = lx.split_at_mut(n);
            v += self.position_barrier.add_scaled_derivatives(
                q,
                dt,
                lq,
                lxx.rb_mut().submatrix_mut(0, 0, n, n),
            );
            v += self.velocity_barrier.add_scaled_derivatives(
                qd,
                dt,
                lqd,
                lxx.rb_mut().submatrix_mut(n, n, n, n),
            );
            let soft = SquaredNorm {
                weight: self.soft_start_stop.weight(self.soft_start_stop.horizon),
            };
            v += soft.add_scaled_derivatives(qd, dt, lqd, lxx.rb_mut().submatrix_mut(n, n, n, n));
        }
        v
    }
}

/// The throw's term at the state x = (q, q̇) of its release knot.
/// `jac`: a 6n buffer.
fn throw_value(model: &Model, data: &mut Data, jac: &mut [f64], t: &ThrowTerm, x: &[f64]) -> f64 {
    let n = model.nq();
    wam_model::tool_jacobian(model, data, &x[..n], jac);
    let v = crate::terms::tool_velocity(jac, &x[n..2 * n]);
    t.landing.value(data.tool_position(), v)
}

fn scale(mut m: MatMut<'_, f64>, s: f64) {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            m[(i, j)] *= s;
        }
    }
}
