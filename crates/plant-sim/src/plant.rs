//! The true robot: its own (perturbed) dynamics, integrated finely over every
//! control period, with sensors and actuators that are not ideal.

use wam_model::{Data, Model};

use crate::config::{PlantConfig, PlantIntegrator};
use crate::rng::Rng;

/// One sampled "real" robot and its state.
#[derive(Clone, Debug)]
pub struct Plant {
    /// The true dynamics (perturbed copy of the planning model).
    pub model: Model,
    /// Stiction amplitude per joint (N m).
    pub stiction: Vec<f64>,
    cfg: PlantConfig,
    rng: Rng,
    data: Data,
    /// True state x = (q, q̇).
    x: Vec<f64>,
    pending: Vec<f64>,
    tau: Vec<f64>,
    k: [Vec<f64>; 4],
    xs: Vec<f64>,
    jac: Vec<f64>,
    jac_tau_contact: Vec<f64>,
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
        let data = Data::new(&model);
        Self {
            stiction,
            cfg: cfg.clone(),
            rng,
            data,
            x: vec![0.0; 2 * n],
            pending: vec![0.0; n],
            tau: vec![0.0; n],
            k: std::array::from_fn(|_| vec![0.0; 2 * n]),
            xs: vec![0.0; 2 * n],
            jac: vec![0.0; 6 * n],
            jac_tau_contact: vec![0.0; n],
            contact_force: 0.0,
            penetration: 0.0,
            model,
        }
    }

    /// Number of joints.
    pub fn nq(&self) -> usize {
        self.model.nq()
    }

    /// Puts the robot at rest at `q` and clears the actuator queue.
    pub fn reset(&mut self, q: &[f64], u_hold: &[f64]) {
        let n = self.nq();
        self.x[..n].copy_from_slice(q);
        self.x[n..].fill(0.0);
        self.pending.copy_from_slice(u_hold);
        self.contact_force = 0.0;
        self.penetration = 0.0;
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
                let m = self.model.tau_max[i];
                a = a.clamp(-m, m);
            }
            applied[i] = a;
        }
        self.pending.copy_from_slice(u);
        let h = self.cfg.dt / self.cfg.substeps as f64;
        for _ in 0..self.cfg.substeps {
            match self.cfg.integrator {
                PlantIntegrator::Euler => {
                    self.derivative_into(0, applied, None);
                    for i in 0..2 * n {
                        self.x[i] += h * self.k[0][i];
                    }
                }
                PlantIntegrator::SemiImplicitEuler => {
                    self.derivative_into(0, applied, None);
                    for i in 0..n {
                        self.x[n + i] += h * self.k[0][n + i];
                        self.x[i] += h * self.x[n + i];
                    }
                }
                PlantIntegrator::Rk4 => {
                    self.derivative_into(0, applied, None);
                    for (s, c) in [(1usize, 0.5), (2, 0.5), (3, 1.0)] {
                        for i in 0..2 * n {
                            self.xs[i] = self.x[i] + c * h * self.k[s - 1][i];
                        }
                        self.derivative_into(s, applied, Some(()));
                    }
                    for i in 0..2 * n {
                        self.x[i] += h / 6.0
                            * (self.k[0][i]
                                + 2.0 * self.k[1][i]
                                + 2.0 * self.k[2][i]
                                + self.k[3][i]);
                    }
                }
            }
        }
        // Contact state at the end of the period, for the logs.
        let (f, d) = self.contact_at(false);
        self.contact_force = f;
        self.penetration = d;
    }

    /// k[slot] = f(x or xs, u): ẋ of the true robot with stiction and contact.
    fn derivative_into(&mut self, slot: usize, u: &[f64], staged: Option<()>) {
        let n = self.nq();
        let use_staged = staged.is_some();
        if use_staged {
            std::mem::swap(&mut self.x, &mut self.xs);
        }
        self.contact_at(true);
        let vs = self.cfg.stiction_velocity;
        for i in 0..n {
            let v = self.x[n + i];
            let z = v / vs;
            let stiction =
                self.stiction[i] * std::f64::consts::FRAC_2_PI * z.atan() * (-z * z).exp();
            self.tau[i] = u[i] - stiction + self.tau_contact_buf(i);
        }
        let (q, qd) = self.x.split_at(n);
        let out = &mut self.k[slot];
        out[..n].copy_from_slice(qd);
        wam_model::aba(&self.model, &mut self.data, q, qd, &self.tau, &mut out[n..]);
        if use_staged {
            std::mem::swap(&mut self.x, &mut self.xs);
        }
    }

    #[inline]
    fn tau_contact_buf(&self, i: usize) -> f64 {
        self.jac_tau_contact[i]
    }

    /// Contact force (N) and penetration (m) at the current state; with
    /// `store = true` also stores the joint torques Jₚᵀ F.
    fn contact_at(&mut self, store: bool) -> (f64, f64) {
        let n = self.nq();
        if store {
            self.jac_tau_contact.fill(0.0);
        }
        let Some(o) = self.cfg.obstacle.clone() else {
            return (0.0, 0.0);
        };
        let (q, qd) = self.x.split_at(n);
        wam_model::tool_jacobian(&self.model, &mut self.data, q, &mut self.jac);
        let p = self.data.tool_position();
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
                vn += normal[a] * self.jac[6 * j + a] * qd[j];
            }
        }
        let force = (o.stiffness * pen - o.damping * vn).max(0.0);
        if store {
            for j in 0..n {
                let mut t = 0.0;
                for a in 0..3 {
                    t += self.jac[6 * j + a] * normal[a] * force;
                }
                self.jac_tau_contact[j] = t;
            }
        }
        (force, pen)
    }
}
