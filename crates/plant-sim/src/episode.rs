//! A hold–reach–hold episode on the plant at a fixed rate, and its measurements.

use wam_model::{Data, Model};

use crate::controllers::Controller;
use crate::plant::Plant;

/// Everything that happened in one episode, sample by sample (one sample per
/// control period; x and torques are stored knot-major).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    /// Number of joints.
    pub n: usize,
    /// Control period (s).
    pub dt: f64,
    /// Index of the first reach sample.
    pub reach_start: usize,
    /// Index one past the last reach sample (the state there is "the end of the reach").
    pub reach_end: usize,
    /// True states (samples + 1 rows of 2n).
    pub x: Vec<f64>,
    /// Commanded torques (samples rows of n).
    pub u_command: Vec<f64>,
    /// Applied torques (after noise and saturation).
    pub u_applied: Vec<f64>,
    /// Tool positions of the true robot (samples + 1).
    pub tool: Vec<[f64; 3]>,
    /// Contact force magnitude after each period (N).
    pub contact_force: Vec<f64>,
    /// Penetration after each period (m).
    pub penetration: Vec<f64>,
}

/// The most trials one run may ask for (an experiment's row, `ofc simulate`,
/// `ofc.simulate`).
pub const MAX_TRIALS: usize = 100_000;

/// One seeded trial: a plant drawn from `plant` with `seed`
/// ([`Plant::sample`]), and the episode on it (hold, a reach of `steps`
/// control periods, hold; [`run_episode`]) under `controller` from `q0`. The
/// one trial of the command line, the experiments and the Python package.
pub fn run_trial(
    planning: &Model,
    plant: &crate::PlantConfig,
    seed: u64,
    controller: &mut dyn Controller,
    q0: &[f64],
    steps: usize,
) -> Episode {
    let mut p = Plant::sample(planning, plant, seed);
    run_episode(planning, &mut p, controller, q0, plant.phases(steps))
}

/// Control periods of `dt` s in `seconds`, rounded: the steps of
/// [`run_episode`]'s holds.
pub fn steps_in(seconds: f64, dt: f64) -> usize {
    (seconds / dt).round() as usize
}

/// The phases of an episode at one control period: a hold, the reach, a hold
/// (`PlantConfig::phases` gives a plant file's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phases {
    /// The reach's control periods (the policy's K).
    pub reach_steps: usize,
    /// The control period (s).
    pub dt: f64,
    /// The hold before the reach (s).
    pub hold_before: f64,
    /// The hold after it (s).
    pub hold_after: f64,
}

/// Runs hold (u = g_model(q0)) – reach (the controller, `reach_steps` periods) –
/// hold (u = g_model at the measured final posture, or the controller's steps
/// `reach_steps..` if it [`Controller::holds`]) on `plant`, starting at rest at
/// `q0`. The holds use the planning model, as the robot's gravity compensation does.
pub fn run_episode(
    planning: &Model,
    plant: &mut Plant,
    controller: &mut dyn Controller,
    q0: &[f64],
    phases: Phases,
) -> Episode {
    let Phases {
        reach_steps,
        dt,
        hold_before,
        hold_after,
    } = phases;
    let n = planning.nq();
    let (nb, na) = (steps_in(hold_before, dt), steps_in(hold_after, dt));
    let total = nb + reach_steps + na;
    let mut data = Data::new(planning);
    let mut g0 = vec![0.0; n];
    wam_model::gravity(planning, &mut data, q0, &mut g0);
    plant.reset(q0, &g0);
    let mut ep = Episode {
        n,
        dt,
        reach_start: nb,
        reach_end: nb + reach_steps,
        x: Vec::with_capacity((total + 1) * 2 * n),
        u_command: Vec::with_capacity(total * n),
        u_applied: Vec::with_capacity(total * n),
        tool: Vec::with_capacity(total + 1),
        contact_force: Vec::with_capacity(total),
        penetration: Vec::with_capacity(total),
    };
    let mut pmodel_data = Data::new(plant.model());
    let record_state = |ep: &mut Episode, plant: &Plant, d: &mut Data| {
        ep.x.extend_from_slice(plant.state());
        wam_model::forward_kinematics(plant.model(), d, &plant.state()[..n]);
        ep.tool.push(d.tool_position());
    };
    record_state(&mut ep, plant, &mut pmodel_data);
    let (mut xm, mut u, mut applied, mut g_end) =
        (vec![0.0; 2 * n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for s in 0..total {
        plant.measure(&mut xm);
        if s < nb {
            u.copy_from_slice(&g0);
        } else if s < nb + reach_steps || controller.holds() {
            controller.control(s - nb, &xm, &mut u);
        } else {
            if s == nb + reach_steps {
                wam_model::gravity(planning, &mut data, &xm[..n], &mut g_end);
            }
            u.copy_from_slice(&g_end);
        }
        plant.step(&u, &mut applied);
        ep.u_command.extend_from_slice(&u);
        ep.u_applied.extend_from_slice(&applied);
        ep.contact_force.push(plant.contact_force);
        ep.penetration.push(plant.penetration);
        record_state(&mut ep, plant, &mut pmodel_data);
    }
    ep
}

/// The window over which [`Episode::end_joint_speed`] averages (s): 20 ms,
/// ten periods at 500 Hz, long enough that the period-to-period jitter torque
/// noise gives a light wrist (the WAM7's last joint: ±0.2 rad/s at 0.05 N m)
/// averages out, short against any drift.
pub const REST_WINDOW_S: f64 = 0.02;

impl Episode {
    /// The first sample whose true state is not finite (the plant's
    /// integration diverged there), if any: an episode with one has no
    /// meaningful statistic.
    pub fn first_non_finite(&self) -> Option<usize> {
        let w = 2 * self.n;
        self.x
            .chunks_exact(w.max(1))
            .position(|x| x.iter().any(|v| !v.is_finite()))
    }

    /// True state at sample s.
    pub fn state(&self, s: usize) -> &[f64] {
        &self.x[2 * self.n * s..2 * self.n * (s + 1)]
    }

    /// Euclidean tool error at the end of the reach (mm).
    pub fn final_error_mm(&self, target: [f64; 3]) -> f64 {
        1e3 * wam_model::spatial::distance(self.tool[self.reach_end], target)
    }

    /// Euclidean tool error at the end of the episode, after the hold (mm).
    pub fn end_error_mm(&self, target: [f64; 3]) -> f64 {
        1e3 * wam_model::spatial::distance(self.tool[self.tool.len() - 1], target)
    }

    /// The paper's energy (Fig. 6): Σ_i Σ_k |u_k(i)| over the reach (N m), commanded.
    pub fn energy(&self) -> f64 {
        self.u_command[self.n * self.reach_start..self.n * self.reach_end]
            .iter()
            .map(|u| u.abs())
            .sum()
    }

    /// |q̇| at the end of the reach (rad/s).
    pub fn final_velocity(&self) -> f64 {
        let x = self.state(self.reach_end);
        x[self.n..].iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// The samples recorded (states).
    pub fn samples(&self) -> usize {
        self.x.len() / (2 * self.n).max(1)
    }

    /// Largest |q̇_i| at sample s (rad/s).
    pub fn largest_joint_speed(&self, s: usize) -> f64 {
        let x = self.state(s);
        x[self.n..].iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// Largest mean joint speed over the `samples` periods that end at sample
    /// s, `max_i |q_i(s) − q_i(s − samples)| / (samples · dt)` (rad/s): the
    /// arm's motion, without the period-to-period jitter that torque noise
    /// gives a light joint's velocity.
    pub fn largest_mean_joint_speed(&self, s: usize, samples: usize) -> f64 {
        if s == 0 {
            return 0.0;
        }
        let samples = samples.clamp(1, s);
        let (a, b) = (self.state(s - samples), self.state(s));
        (0..self.n).fold(0.0f64, |m, i| m.max((b[i] - a[i]).abs())) / (samples as f64 * self.dt)
    }

    /// Largest mean joint speed over the [`REST_WINDOW_S`] that end at
    /// sample s (rad/s): whether the arm is at rest there.
    pub fn rest_joint_speed(&self, s: usize) -> f64 {
        let samples = (REST_WINDOW_S / self.dt).round().max(1.0) as usize;
        self.largest_mean_joint_speed(s, samples)
    }

    /// [`Self::rest_joint_speed`] at the episode's end.
    pub fn end_joint_speed(&self) -> f64 {
        self.rest_joint_speed(self.samples().saturating_sub(1))
    }

    /// Largest |u| commanded over the episode (N m).
    pub fn peak_torque(&self) -> f64 {
        self.u_command.iter().fold(0.0, |m, u| m.max(u.abs()))
    }

    /// Largest joint-angle and joint-velocity limit violations over the episode.
    pub fn limit_violations(&self, q_min: &[f64], q_max: &[f64], qd_max: &[f64]) -> (f64, f64) {
        self.limit_violations_from(0, q_min, q_max, qd_max)
    }

    /// Largest joint-angle (rad) and joint-velocity (rad/s) limit violations
    /// from sample `from` on (0 where every sample is inside).
    pub fn limit_violations_from(
        &self,
        from: usize,
        q_min: &[f64],
        q_max: &[f64],
        qd_max: &[f64],
    ) -> (f64, f64) {
        let n = self.n;
        let (mut p, mut v) = (0.0f64, 0.0f64);
        for s in from..self.samples() {
            let x = self.state(s);
            for i in 0..n {
                p = p.max((x[i] - q_max[i]).max(q_min[i] - x[i]));
                v = v.max(x[n + i].abs() - qd_max[i]);
            }
        }
        (p, v)
    }

    /// Peak contact force (N) and peak penetration (m).
    pub fn peak_contact(&self) -> (f64, f64) {
        (
            self.contact_force.iter().fold(0.0, |m, f| m.max(*f)),
            self.penetration.iter().fold(0.0, |m, f| m.max(*f)),
        )
    }
}
