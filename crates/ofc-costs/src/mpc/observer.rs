//! A joint-torque disturbance observer for the receding hold: integral action
//! for a plant that differs from the model by a slowly varying torque (heavier
//! links, more friction, a payload).
//!
//! Every tick it predicts the measured state from the previous one with the
//! planning model and the torques the plan asked for, and integrates the
//! velocity residual, as a torque, into an estimate d̂:
//!
//! `d̂ ← d̂ + β M(q) (q̇ − q̇_pred) / dt`,
//!
//! so that d̂ converges to the torque the plant adds to the model's (with a
//! time constant of about dt / β). Compensated, `u = u_plan − d̂` makes the
//! plant move as the model the re-plans assume; without it a receding hold on
//! a plant 10 % heavier than its model holds the tool 2 mm off and lets a
//! 7-DoF arm's null space turn at a steady speed.

use std::sync::Arc;

use ilqg::Step;
use wam_model::{Data, Model};

use super::MpcSettings;
use crate::arm::{ArmDynamics, ArmDynamicsWorkspace};
use crate::task::Task;

/// The observer's state and scratch (all allocated once, at construction).
/// Cloned with a fresh workspace (the scratch is not state).
#[derive(Debug)]
pub struct DisturbanceObserver {
    model: Arc<Model>,
    dynamics: ArmDynamics,
    ws: ArmDynamicsWorkspace,
    data: Data,
    /// β per tick (0 < β ≤ 1).
    gain: f64,
    dt: f64,
    /// The tick from which d̂ is compensated.
    from: usize,
    u_max: Vec<f64>,
    /// |d̂_i| ≤ this (N m): a fraction of the torque limit.
    bound: Vec<f64>,
    estimate: Vec<f64>,
    last_x: Vec<f64>,
    last_u: Vec<f64>,
    last_tick: Option<usize>,
    x_pred: Vec<f64>,
    m: Vec<f64>,
}

/// The largest estimate, as a fraction of each joint's torque limit: a
/// disturbance observer corrects model error, it does not replace the plan.
pub const DISTURBANCE_BOUND: f64 = 0.25;

impl DisturbanceObserver {
    /// The observer `settings` ask for on `task` (`None` with
    /// `disturbance_gain` = 0), compensating from the reach's first tick or
    /// from its end (`disturbance_in_reach`).
    pub fn for_task(task: &Task, settings: &MpcSettings) -> Option<Self> {
        (settings.disturbance_gain > 0.0).then(|| {
            let mut o = Self::new(task, settings.disturbance_gain);
            o.from = if settings.disturbance_in_reach {
                0
            } else {
                task.steps
            };
            o
        })
    }

    /// The observer of `task`'s planning model (its integrator, at its
    /// control period), with gain `gain` per tick, compensating from tick 0.
    pub fn new(task: &Task, gain: f64) -> Self {
        let dynamics = task.dynamics();
        let model = task.model.clone();
        let (dt, u_max) = (task.dt, &task.limits.u_max);
        let n = model.nq();
        Self {
            ws: dynamics.workspace(),
            data: Data::new(&model),
            dynamics,
            gain,
            dt,
            from: 0,
            u_max: u_max.to_vec(),
            bound: u_max
                .iter()
                .map(|u| {
                    if u.is_finite() {
                        DISTURBANCE_BOUND * u
                    } else {
                        f64::INFINITY
                    }
                })
                .collect(),
            estimate: vec![0.0; n],
            last_x: vec![0.0; 2 * n],
            last_u: vec![0.0; n],
            last_tick: None,
            x_pred: vec![0.0; 2 * n],
            m: vec![0.0; n * n],
            model,
        }
    }

    /// The estimate d̂ (N m).
    pub fn estimate(&self) -> &[f64] {
        &self.estimate
    }

    /// Updates d̂ from the state `x` measured at `tick`, if the previous tick's
    /// state and plan torques were recorded ([`Self::record`]); a gap in the
    /// ticks or a non-finite residual leaves d̂ as it is.
    pub fn observe(&mut self, tick: usize, x: &[f64]) {
        if self.last_tick.map(|t| t + 1) != Some(tick) {
            return;
        }
        let n = self.model.nq();
        let k = 0;
        self.dynamics.step(
            &mut self.ws,
            k,
            &self.last_x,
            &self.last_u,
            &mut self.x_pred,
        );
        wam_model::mass_matrix(&self.model, &mut self.data, &self.last_x[..n], &mut self.m);
        let scale = self.gain / self.dt;
        for i in 0..n {
            let mut torque = 0.0;
            for j in 0..n {
                torque += self.m[i + j * n] * (x[n + j] - self.x_pred[n + j]);
            }
            let d = self.estimate[i] + scale * torque;
            if d.is_finite() {
                self.estimate[i] = d.clamp(-self.bound[i], self.bound[i]);
            }
        }
    }

    /// Records the state `x` at `tick` and the plan's torques `u_plan` for it
    /// (before compensation): the next tick's prediction starts there, with
    /// the plant's torque `u_plan − d̂` plus its disturbance, ≈ `u_plan`.
    pub fn record(&mut self, tick: usize, x: &[f64], u_plan: &[f64]) {
        self.last_x.copy_from_slice(x);
        self.last_u.copy_from_slice(u_plan);
        self.last_tick = Some(tick);
    }

    /// `u ← clamp(u − d̂, ±u_max)`.
    pub fn compensate(&self, u: &mut [f64]) {
        for ((u, d), m) in u.iter_mut().zip(&self.estimate).zip(&self.u_max) {
            *u = (*u - d).clamp(-m, *m);
        }
    }

    /// One control tick: updates d̂ from the state `x` measured at `tick`,
    /// records the plan's torques `u`, and compensates them from the
    /// compensation's first tick on.
    pub fn apply(&mut self, tick: usize, x: &[f64], u: &mut [f64]) {
        self.observe(tick, x);
        self.record(tick, x, u);
        if tick >= self.from {
            self.compensate(u);
        }
    }

    /// Forgets the estimate and the last tick (for the next reach).
    pub fn reset(&mut self) {
        self.estimate.fill(0.0);
        self.last_tick = None;
    }
}

impl Clone for DisturbanceObserver {
    fn clone(&self) -> Self {
        Self {
            model: self.model.clone(),
            ws: self.dynamics.workspace(),
            dynamics: self.dynamics.clone(),
            data: Data::new(&self.model),
            gain: self.gain,
            dt: self.dt,
            from: self.from,
            u_max: self.u_max.clone(),
            bound: self.bound.clone(),
            estimate: self.estimate.clone(),
            last_x: self.last_x.clone(),
            last_u: self.last_u.clone(),
            last_tick: self.last_tick,
            x_pred: self.x_pred.clone(),
            m: self.m.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a "plant" that is the planning model plus a constant joint torque,
    /// the estimate converges to that torque, and the compensated torques
    /// hold the arm where gravity compensation alone lets it fall.
    #[test]
    fn the_estimate_converges_to_a_constant_torque_and_holds_the_arm() {
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/tasks"));
        let task = Task::from_toml_file(dir.join("wam4_center.toml")).unwrap();
        let n = task.nq();
        let d: Vec<f64> = (0..n).map(|i| 0.5 - 0.3 * i as f64).collect();
        let mut obs = DisturbanceObserver::new(&task, 0.1);
        let dynamics = task.dynamics();
        let mut ws = dynamics.workspace();
        let mut x = task.x0();
        let mut next = x.clone();
        let g = task.gravity_compensation();
        for tick in 0..400 {
            let mut u = g[..n].to_vec();
            obs.apply(tick, &x, &mut u);
            for i in 0..n {
                u[i] += d[i];
            }
            dynamics.step(&mut ws, 0, &x, &u, &mut next);
            x.copy_from_slice(&next);
        }
        for i in 0..n {
            assert!(
                (obs.estimate()[i] - d[i]).abs() < 1e-3 * (1.0 + d[i].abs()),
                "{:?} vs {d:?}",
                obs.estimate()
            );
            assert!(
                x[n + i].abs() < 1e-3,
                "joint {i} still moves at {} rad/s",
                x[n + i]
            );
            assert!(
                (x[i] - task.q0[i]).abs() < 0.05,
                "joint {i} moved to {} from {}",
                x[i],
                task.q0[i]
            );
        }
        // A gap in the ticks (a missed call) leaves the estimate as it is.
        let before = obs.estimate().to_vec();
        obs.observe(1000, &x);
        assert_eq!(obs.estimate(), &before[..]);
        obs.reset();
        assert!(obs.estimate().iter().all(|v| *v == 0.0));
    }
}
