//! The true robot: its own (perturbed) dynamics, integrated finely over every
//! control period through `ilqg`'s integrators, with sensors and actuators that
//! are not ideal.

use ilqg::{Discretized, IntegratorWorkspace, Step, Substeps, SubstepsWorkspace, VectorField};
use wam_model::{Data, Model};

use crate::config::{Obstacle, PlantConfig};
use crate::rng::Rng;

/// The true robot's continuous dynamics: the perturbed rigid-body model with
/// the friction of eq. 10, stiction the planning model ignores, and the contact
/// force of an obstacle on the tool point. Its velocity-implicit field (for the
/// `implicit-euler` integrator) takes the friction of eq. 10 implicitly and the
/// stiction and contact explicitly.
#[derive(Clone, Debug)]
pub struct TrueArm {
    /// The true model (perturbed copy of the planning model).
    pub model: Model,
    /// Stiction amplitude per joint (N m).
    pub stiction: Vec<f64>,
    /// Stiction velocity scale v_s (rad/s).
    pub stiction_velocity: f64,
    /// The obstacle, if any.
    pub obstacle: Option<Obstacle>,
}

/// Workspace of [`TrueArm`].
#[derive(Debug)]
pub struct TrueArmWorkspace {
    data: Data,
    tau: Vec<f64>,
    jac: Vec<f64>,
    jac_tau_contact: Vec<f64>,
}

impl TrueArm {
    /// τ = u − stiction(q̇) + Jₚᵀ F_contact at `x`, into `ws.tau`.
    fn torque(&self, ws: &mut TrueArmWorkspace, x: &[f64], u: &[f64]) {
        let n = self.model.nq();
        contact_at(self, ws, x, true);
        let vs = self.stiction_velocity;
        for i in 0..n {
            let z = x[n + i] / vs;
            let stiction =
                self.stiction[i] * std::f64::consts::FRAC_2_PI * z.atan() * (-z * z).exp();
            ws.tau[i] = u[i] - stiction + ws.jac_tau_contact[i];
        }
    }
}

impl VectorField for TrueArm {
    type Workspace = TrueArmWorkspace;
    fn nx(&self) -> usize {
        2 * self.model.nq()
    }
    fn nu(&self) -> usize {
        self.model.nq()
    }
    fn workspace(&self) -> TrueArmWorkspace {
        let n = self.model.nq();
        TrueArmWorkspace {
            data: Data::new(&self.model),
            tau: vec![0.0; n],
            jac: vec![0.0; 6 * n],
            jac_tau_contact: vec![0.0; n],
        }
    }
    fn is_second_order(&self) -> bool {
        true
    }
    fn derivative(&self, ws: &mut TrueArmWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let n = self.model.nq();
        self.torque(ws, x, u);
        let (q, qd) = x.split_at(n);
        xdot[..n].copy_from_slice(qd);
        wam_model::aba(&self.model, &mut ws.data, q, qd, &ws.tau, &mut xdot[n..]);
    }
    fn implicit_derivative(
        &self,
        ws: &mut TrueArmWorkspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
    ) {
        let n = self.model.nq();
        self.torque(ws, x, u);
        let (q, qd) = x.split_at(n);
        xdot[..n].copy_from_slice(qd);
        wam_model::implicit_forward_dynamics(
            &self.model,
            &mut ws.data,
            q,
            qd,
            &ws.tau,
            h,
            &mut xdot[n..],
        );
    }
}

/// Contact force (N) and penetration (m) at `x`; with `store = true` also the
/// joint torques Jₚᵀ F into `ws.jac_tau_contact`.
fn contact_at(arm: &TrueArm, ws: &mut TrueArmWorkspace, x: &[f64], store: bool) -> (f64, f64) {
    let n = arm.model.nq();
    if store {
        ws.jac_tau_contact.fill(0.0);
    }
    let Some(o) = &arm.obstacle else {
        return (0.0, 0.0);
    };
    let (q, qd) = x.split_at(n);
    wam_model::tool_jacobian(&arm.model, &mut ws.data, q, &mut ws.jac);
    let p = ws.data.tool_position();
    let r = [p[0] - o.center[0], p[1] - o.center[1], p[2] - o.center[2]];
    let dist = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    let pen = o.radius - dist;
    if pen <= 0.0 || dist < 1e-12 {
        return (0.0, pen.max(0.0));
    }
    let normal = [r[0] / dist, r[1] / dist, r[2] / dist];
    // tool velocity along the normal: ṗ = Jₚ q̇
    let mut vn = 0.0;
    for j in 0..n {
        for a in 0..3 {
            vn += normal[a] * ws.jac[6 * j + a] * qd[j];
        }
    }
    let force = (o.stiffness * pen - o.damping * vn).max(0.0);
    if store {
        for j in 0..n {
            let mut t = 0.0;
            for a in 0..3 {
                t += ws.jac[6 * j + a] * normal[a] * force;
            }
            ws.jac_tau_contact[j] = t;
        }
    }
    (force, pen)
}

/// One sampled "real" robot and its state.
#[derive(Debug)]
pub struct Plant {
    /// The true dynamics, integrated in `substeps` steps of the configured
    /// scheme per control period.
    dynamics: Substeps<Discretized<TrueArm>>,
    ws: SubstepsWorkspace<IntegratorWorkspace<TrueArmWorkspace>>,
    cfg: PlantConfig,
    rng: Rng,
    /// True state x = (q, q̇).
    x: Vec<f64>,
    x_next: Vec<f64>,
    pending: Vec<f64>,
    /// Time since [`Self::reset`] (s), for the push.
    t: f64,
    /// The applied torques plus the push (scratch).
    total: Vec<f64>,
    /// Contact force magnitude at the end of the last period (N).
    pub contact_force: f64,
    /// Penetration into the obstacle at the end of the last period (m).
    pub penetration: f64,
}

impl Plant {
    /// Draws a plant from `planning` with the perturbations of `cfg`, seeded.
    pub fn sample(planning: &Model, cfg: &PlantConfig, seed: u64) -> Self {
        let n = planning.nq();
        let mut rng = Rng::new(seed);
        let mut model = planning.clone();
        let fv = (cfg.viscous_factor * (1.0 + cfg.friction_spread * rng.normal())).max(0.0);
        let fc = (cfg.coulomb_factor * (1.0 + cfg.friction_spread * rng.normal())).max(0.0);
        let viscous: Vec<f64> = planning.friction.viscous.iter().map(|b| b * fv).collect();
        let coulomb: Vec<f64> = planning.friction.coulomb.iter().map(|b| b * fc).collect();
        model = model
            .with_friction_coefficients(&viscous, &coulomb)
            .expect("scaled friction is valid");
        for i in 0..n {
            let f = (cfg.mass_bias * (1.0 + cfg.mass_spread * rng.normal())).max(0.05);
            model = model.with_body_scaled(i, f).expect("positive factor");
        }
        let arm: Vec<f64> = cfg
            .armature
            .clone()
            .unwrap_or_else(|| planning.armature.clone())
            .iter()
            .map(|a| (a * (1.0 + cfg.armature_spread * rng.normal())).max(0.0))
            .collect();
        model = model.with_armature(&arm).expect("non-negative armature");
        if cfg.payload_mass > 0.0 {
            model = model
                .with_payload(cfg.payload_mass, cfg.payload_position)
                .expect("valid payload");
        }
        let stiction = planning
            .friction
            .coulomb
            .iter()
            .map(|b| cfg.stiction_factor * b * fc)
            .collect();
        let substeps = cfg.substeps.max(1);
        let dynamics = Substeps {
            inner: Discretized {
                system: TrueArm {
                    model,
                    stiction,
                    stiction_velocity: cfg.stiction_velocity,
                    obstacle: cfg.obstacle.clone(),
                },
                scheme: cfg.integrator,
                dt: cfg.period() / substeps as f64,
            },
            substeps,
        };
        let ws = dynamics.workspace();
        Self {
            dynamics,
            ws,
            cfg: cfg.clone(),
            rng,
            x: vec![0.0; 2 * n],
            x_next: vec![0.0; 2 * n],
            pending: vec![0.0; n],
            t: 0.0,
            total: vec![0.0; n],
            contact_force: 0.0,
            penetration: 0.0,
        }
    }

    /// Adds the configured push, if it acts during this period, to
    /// `self.total` (held over the period; a tool force through Jₚᵀ at the
    /// period's start).
    fn add_push(&mut self) {
        let Some(p) = &self.cfg.push else {
            return;
        };
        // The period [t, t + dt) overlaps the push [at, at + duration).
        let dt = self.cfg.period();
        if self.t + dt <= p.at_s || self.t >= p.at_s + p.duration_s {
            return;
        }
        if let Some(tau) = &p.joint_torque {
            for (a, b) in self.total.iter_mut().zip(tau) {
                *a += b;
            }
        }
        if let Some(f) = p.tool_force {
            let n = self.nq();
            let arm = &self.dynamics.inner.system;
            let ws = self.ws.inner().inner();
            wam_model::tool_jacobian(&arm.model, &mut ws.data, &self.x[..n], &mut ws.jac);
            for j in 0..n {
                self.total[j] += (0..3).map(|a| ws.jac[6 * j + a] * f[a]).sum::<f64>();
            }
        }
    }

    /// The true dynamics (the perturbed model, stiction, contact).
    pub fn true_arm(&self) -> &TrueArm {
        &self.dynamics.inner.system
    }

    /// The true model (perturbed copy of the planning model).
    pub fn model(&self) -> &Model {
        &self.true_arm().model
    }

    /// Number of joints.
    pub fn nq(&self) -> usize {
        self.model().nq()
    }

    /// Puts the robot at rest at `q` and clears the actuator queue.
    pub fn reset(&mut self, q: &[f64], u_hold: &[f64]) {
        let n = self.nq();
        self.ensure_stable_substeps(q);
        self.x[..n].copy_from_slice(q);
        self.x[n..].fill(0.0);
        self.pending.copy_from_slice(u_hold);
        self.t = 0.0;
        self.contact_force = 0.0;
        self.penetration = 0.0;
    }

    /// The integrator steps per control period: the configured `substeps`,
    /// or more where the plant's friction at rest is too stiff for them
    /// ([`Self::reset`]).
    pub fn substeps(&self) -> usize {
        self.dynamics.substeps
    }

    /// Raises the sub-steps per period to the fewest for which every joint's
    /// friction at rest, stiction included, decays under one explicit step:
    /// h · b'_i(0) · (M(q)⁻¹)_ii below the scheme's stability limit (2 for the
    /// Euler schemes, 2.785 for RK4, none for the implicit step).
    /// A configured number that is already enough is kept: the step is the
    /// user's, the floor only what the friction demands (the planning model's
    /// check is ofc-costs' `Task::stable_substeps`).
    fn ensure_stable_substeps(&mut self, q: &[f64]) {
        let limit = self.cfg.integrator.stability_limit();
        if !limit.is_finite() {
            return;
        }
        let arm = &self.dynamics.inner.system;
        let n = arm.model.nq();
        let mut slope = vec![0.0; n];
        wam_model::friction_derivative(&arm.model, &vec![0.0; n], &mut slope);
        let mut m = vec![0.0; n * n];
        let data = &mut self.ws.inner().inner().data;
        wam_model::mass_matrix(&arm.model, data, q, &mut m);
        if wam_model::linalg::cholesky_in_place(&mut m, n).is_err() {
            return;
        }
        let mut inv = vec![0.0; n * n];
        wam_model::linalg::cholesky_inverse(&m, n, &mut inv);
        let rate = (0..n)
            .map(|i| {
                let stiction =
                    arm.stiction[i] * std::f64::consts::FRAC_2_PI / arm.stiction_velocity;
                (slope[i] + stiction) * inv[i + i * n]
            })
            .fold(0.0f64, f64::max);
        let needed =
            ((self.cfg.period() * rate / (0.9 * limit)).floor() as usize).saturating_add(1);
        let needed = needed.min(crate::config::MAX_PLANT_SUBSTEPS);
        if needed > self.dynamics.substeps {
            self.dynamics.substeps = needed;
            self.dynamics.inner.dt = self.cfg.period() / needed as f64;
        }
    }

    /// The true state (q, q̇).
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// What the controller sees: quantised, noisy joint angles and noisy velocities.
    pub fn measure(&mut self, out: &mut [f64]) {
        let n = self.nq();
        let res = self.cfg.encoder_resolution;
        for i in 0..n {
            let mut q = self.x[i] + self.cfg.position_noise * self.rng.normal();
            if res > 0.0 {
                q = (q / res).round() * res;
            }
            out[i] = q;
            out[n + i] = self.x[n + i] + self.cfg.velocity_noise * self.rng.normal();
        }
    }

    /// Applies the command `u` for one control period (with torque noise,
    /// saturation and the configured delay) and integrates the true dynamics.
    /// Writes the torque actually applied to `applied`.
    pub fn step(&mut self, u: &[f64], applied: &mut [f64]) {
        let n = self.nq();
        for i in 0..n {
            let cmd = if self.cfg.delay_steps == 1 {
                self.pending[i]
            } else {
                u[i]
            };
            let mut a = cmd + self.cfg.torque_noise * self.rng.normal();
            if self.cfg.saturate_torques {
                let m = self.model().tau_max[i];
                a = a.clamp(-m, m);
            }
            applied[i] = a;
        }
        self.pending.copy_from_slice(u);
        self.total.copy_from_slice(applied);
        self.add_push();
        self.dynamics
            .step(&mut self.ws, 0, &self.x, &self.total, &mut self.x_next);
        self.t += self.cfg.period();
        std::mem::swap(&mut self.x, &mut self.x_next);
        // Contact state at the end of the period, for the logs.
        let arm = &self.dynamics.inner.system;
        let (f, d) = contact_at(arm, self.ws.inner().inner(), &self.x, false);
        self.contact_force = f;
        self.penetration = d;
    }
}
