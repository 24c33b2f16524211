//! How the simulated robot differs from the planning model (TOML, strict).

use serde::{Deserialize, Serialize};

/// The plant's integrator over each control period: `ilqg`'s schemes
/// (`"euler"`, `"semi-implicit-euler"`, `"rk4"`, the default, or
/// `"implicit-euler"`), stepped `substeps` times per period.
pub type PlantIntegrator = ilqg::Scheme;

/// A compliant sphere on the path ("the balloon", paper Fig. 7): a spring-damper
/// contact on the tool point, F = max(0, k·δ + c·δ̇) along the outward normal,
/// δ = radius − |p − centre|.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre in the base frame (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// Stiffness (N/m). Default 2000 (a soft balloon).
    #[serde(default = "default_stiffness")]
    pub stiffness: f64,
    /// Damping (N s/m). Default 20.
    #[serde(default = "default_damping")]
    pub damping: f64,
}

fn default_stiffness() -> f64 {
    2000.0
}
fn default_damping() -> f64 {
    20.0
}

/// The true robot: every way it differs from the planning model, the sensors and
/// the actuators. Defaults are a plausible WAM (see docs/plant-sim.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Control period (s). Default: the plan's (a plant file that sets one
    /// different from the policy's is an error, not silently replaced).
    pub dt: Option<f64>,
    /// Integrator. Default RK4.
    pub integrator: PlantIntegrator,
    /// Integrator steps per control period. Default 4.
    pub substeps: usize,
    /// True viscous friction = factor × model's B. Default 1.2.
    pub viscous_factor: f64,
    /// True Coulomb friction = factor × model's b_c. Default 1.2.
    pub coulomb_factor: f64,
    /// Per-trial relative spread (std) of both friction factors. Default 0.05.
    pub friction_spread: f64,
    /// Static (stiction) friction the model ignores, as a multiple of b_c:
    /// τ_s = f_s (2/π) arctan(q̇/v_s) exp(−(q̇/v_s)²). Default 0.3.
    pub stiction_factor: f64,
    /// Stiction velocity scale v_s (rad/s). Default 0.02.
    pub stiction_velocity: f64,
    /// Mean scale of every link's mass and inertia. Default 1.0.
    pub mass_bias: f64,
    /// Per-trial, per-link relative spread (std) of mass and inertia. Default 0.02.
    pub mass_spread: f64,
    /// True reflected rotor inertia (kg m²); default: the planning model's.
    pub armature: Option<Vec<f64>>,
    /// Per-trial relative spread of the armature. Default 0.05.
    pub armature_spread: f64,
    /// Payload mass at the tool (kg). Default 0.
    pub payload_mass: f64,
    /// Payload position in the tool frame (m). Default 0.
    pub payload_position: [f64; 3],
    /// Encoder quantisation of joint angles (rad). Default 3.7e-5 (4096 counts
    /// per motor turn through a ~42:1 transmission).
    pub encoder_resolution: f64,
    /// Joint-angle measurement noise (std, rad). Default 0.
    pub position_noise: f64,
    /// Joint-velocity measurement noise (std, rad/s). Default 0.002.
    pub velocity_noise: f64,
    /// Torque noise added to every command (std, N m). Default 0.05.
    pub torque_noise: f64,
    /// Saturate applied torques at the model's effort limits. Default true.
    pub saturate_torques: bool,
    /// Commands take effect this many periods late (0 or 1). Default 0.
    pub delay_steps: usize,
    /// Hold at q0 under gravity compensation before the reach (s). Default 0.2.
    pub hold_before: f64,
    /// Hold under gravity compensation at the final posture after it (s). Default 0.4.
    pub hold_after: f64,
    /// An obstacle on the path (compliance test), if any.
    pub obstacle: Option<Obstacle>,
    /// A push on the arm during the episode (robustness tests), if any.
    pub push: Option<Push>,
}

/// `[push]`: a disturbance held for `duration_s` from `at_s` seconds after the
/// episode starts (the hold before the reach included: with the default 0.2 s
/// hold, `at_s = 1.0` pushes at mid-reach of a 1.6 s reach). Joint torques
/// and a force on the tool point (base frame, applied through Jₚᵀ) add up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// When it starts (s after the episode's start).
    pub at_s: f64,
    /// How long it lasts (s). Default 0.05.
    #[serde(default = "default_push_duration")]
    pub duration_s: f64,
    /// Torque on each joint (N m); default none.
    #[serde(default)]
    pub joint_torque: Option<Vec<f64>>,
    /// Force on the tool point (N, base frame); default none.
    #[serde(default)]
    pub tool_force: Option<[f64; 3]>,
}

fn default_push_duration() -> f64 {
    0.05
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            dt: None,
            integrator: PlantIntegrator::Rk4,
            substeps: 4,
            viscous_factor: 1.2,
            coulomb_factor: 1.2,
            friction_spread: 0.05,
            stiction_factor: 0.3,
            stiction_velocity: 0.02,
            mass_bias: 1.0,
            mass_spread: 0.02,
            armature: None,
            armature_spread: 0.05,
            payload_mass: 0.0,
            payload_position: [0.0; 3],
            encoder_resolution: 3.7e-5,
            position_noise: 0.0,
            velocity_noise: 0.002,
            torque_noise: 0.05,
            saturate_torques: true,
            delay_steps: 0,
            hold_before: 0.2,
            hold_after: 0.4,
            obstacle: None,
            push: None,
        }
    }
}

/// The most integrator sub-steps per control period of a plant.
pub const MAX_PLANT_SUBSTEPS: usize = 1024;

/// The longest hold before or after a reach (s).
pub const MAX_HOLD_S: f64 = 60.0;

/// A plant setting out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A value out of range.
    #[error("plant.{key} = {value}: {reason}")]
    Invalid {
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// TOML syntax or an unknown key.
    #[error("{path}: {message}")]
    Toml {
        /// The file.
        path: String,
        /// toml's message.
        message: String,
    },
}

impl PlantConfig {
    /// The control period: `dt`, or the WAM's 0.002 s (500 Hz) if unset.
    pub fn period(&self) -> f64 {
        self.dt.unwrap_or(0.002)
    }

    /// The phases of an episode of this plant around a reach of
    /// `reach_steps` periods ([`crate::run_episode`]).
    pub fn phases(&self, reach_steps: usize) -> crate::Phases {
        crate::Phases {
            reach_steps,
            dt: self.period(),
            hold_before: self.hold_before,
            hold_after: self.hold_after,
        }
    }

    /// Control periods of the hold after the reach, as
    /// [`crate::run_episode`] counts them.
    pub fn hold_after_steps(&self) -> usize {
        crate::episode::steps_in(self.hold_after, self.period())
    }

    /// This plant at the control period `dt` of a plan; an error if the
    /// plant sets another one.
    pub fn at_period(&self, dt: f64) -> Result<PlantConfig, PlantError> {
        match self.dt {
            Some(d) if (d - dt).abs() > 1e-12 * dt => Err(PlantError::Invalid {
                key: "dt",
                value: d.to_string(),
                reason: format!(
                    "differs from the plan's control period {dt} s; remove it or make it equal"
                ),
            }),
            _ => Ok(PlantConfig {
                dt: Some(dt),
                ..self.clone()
            }),
        }
    }

    /// The plant that *is* the model: no perturbation, no noise, explicit Euler,
    /// one step per period, no holds (for replay checks).
    pub fn ideal() -> Self {
        Self {
            integrator: PlantIntegrator::Euler,
            substeps: 1,
            viscous_factor: 1.0,
            coulomb_factor: 1.0,
            friction_spread: 0.0,
            stiction_factor: 0.0,
            mass_bias: 1.0,
            mass_spread: 0.0,
            armature_spread: 0.0,
            encoder_resolution: 0.0,
            velocity_noise: 0.0,
            torque_noise: 0.0,
            saturate_torques: false,
            hold_before: 0.0,
            hold_after: 0.0,
            ..Self::default()
        }
    }

    /// Parses TOML (unknown keys are errors) and validates.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, PlantError> {
        let c: PlantConfig = toml_from_str(text).map_err(|message| PlantError::Toml {
            path: path.to_string(),
            message,
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every range.
    pub fn validate(&self) -> Result<(), PlantError> {
        let bad = invalid;
        if let Some(dt) = self.dt {
            if !(dt.is_finite() && (1e-5..=1.0).contains(&dt)) {
                return bad("dt", dt, "must be between 1e-5 and 1 s");
            }
        }
        if !(1..=MAX_PLANT_SUBSTEPS).contains(&self.substeps) {
            return bad(
                "substeps",
                self.substeps as f64,
                "must be between 1 and 1024",
            );
        }
        for (key, v) in [
            ("hold_before", self.hold_before),
            ("hold_after", self.hold_after),
        ] {
            if v > MAX_HOLD_S {
                return bad(key, v, "must be at most 60 s");
            }
        }
        for (key, v) in [
            ("viscous_factor", self.viscous_factor),
            ("coulomb_factor", self.coulomb_factor),
            ("friction_spread", self.friction_spread),
            ("stiction_factor", self.stiction_factor),
            ("mass_spread", self.mass_spread),
            ("armature_spread", self.armature_spread),
            ("payload_mass", self.payload_mass),
            ("encoder_resolution", self.encoder_resolution),
            ("position_noise", self.position_noise),
            ("velocity_noise", self.velocity_noise),
            ("torque_noise", self.torque_noise),
            ("hold_before", self.hold_before),
            ("hold_after", self.hold_after),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, v, "must be finite and >= 0");
            }
        }
        if !(self.mass_bias.is_finite() && self.mass_bias > 0.0) {
            return bad("mass_bias", self.mass_bias, "must be finite and > 0");
        }
        if !(self.stiction_velocity.is_finite() && self.stiction_velocity > 0.0) {
            return bad(
                "stiction_velocity",
                self.stiction_velocity,
                "must be finite and > 0",
            );
        }
        if self.delay_steps > 1 {
            return bad("delay_steps", self.delay_steps as f64, "must be 0 or 1");
        }
        // Upper bounds: beyond them a value is a typo, not a robot (1e300 or
        // a factor of a million would be accepted above and give nonsense).
        for (key, v, max) in [
            ("viscous_factor", self.viscous_factor, 100.0),
            ("coulomb_factor", self.coulomb_factor, 100.0),
            ("friction_spread", self.friction_spread, 1.0),
            ("stiction_factor", self.stiction_factor, 100.0),
            ("stiction_velocity", self.stiction_velocity, 10.0),
            ("mass_bias", self.mass_bias, 100.0),
            ("mass_spread", self.mass_spread, 1.0),
            ("armature_spread", self.armature_spread, 1.0),
            ("payload_mass", self.payload_mass, 1000.0),
            ("encoder_resolution", self.encoder_resolution, 1.0),
            ("position_noise", self.position_noise, 1.0),
            ("velocity_noise", self.velocity_noise, 100.0),
            ("torque_noise", self.torque_noise, 1e4),
        ] {
            if v > max {
                return bad(key, v, &format!("must be at most {max}"));
            }
        }
        if let Some(v) = self
            .payload_position
            .iter()
            .find(|v| !(v.is_finite() && v.abs() <= 10.0))
        {
            return bad(
                "payload_position",
                *v,
                "each coordinate must be finite and within 10 m of the tool",
            );
        }
        if let Some(a) = &self.armature {
            if let Some(v) = a
                .iter()
                .find(|v| !(v.is_finite() && (0.0..=1e3).contains(*v)))
            {
                return bad(
                    "armature",
                    *v,
                    "each value must be finite, >= 0 and at most 1e3 kg m²",
                );
            }
        }
        self.validate_contacts()
    }

    /// The obstacle and the push, each number finite and in range.
    fn validate_contacts(&self) -> Result<(), PlantError> {
        let bad = invalid;
        if let Some(o) = &self.obstacle {
            if let Some(v) = o
                .center
                .iter()
                .chain([o.radius, o.stiffness, o.damping].iter())
                .find(|v| !(v.is_finite() && v.abs() <= 1e9))
            {
                return bad(
                    "obstacle",
                    *v,
                    "centre, radius, stiffness and damping must be finite (at most 1e9)",
                );
            }
            if !(o.radius > 0.0 && o.stiffness >= 0.0 && o.damping >= 0.0) {
                return bad(
                    "obstacle",
                    o.radius,
                    "radius must be > 0, stiffness and damping >= 0",
                );
            }
        }
        if let Some(p) = &self.push {
            if !(p.at_s.is_finite() && (0.0..=MAX_HOLD_S * 3.0).contains(&p.at_s)) {
                return bad("push.at_s", p.at_s, "must be between 0 and 180 s");
            }
            if !(p.duration_s.is_finite() && p.duration_s > 0.0 && p.duration_s <= MAX_HOLD_S) {
                return bad(
                    "push.duration_s",
                    p.duration_s,
                    "must be > 0 and at most 60 s",
                );
            }
            let values = p
                .joint_torque
                .iter()
                .flatten()
                .chain(p.tool_force.iter().flatten());
            for v in values {
                if !(v.is_finite() && v.abs() <= 1e6) {
                    return bad(
                        "push",
                        *v,
                        "torques and forces must be finite (at most 1e6)",
                    );
                }
            }
        }
        Ok(())
    }

    /// Checks what depends on the arm: a push's joint torques, one per joint.
    pub fn validate_for(&self, joints: usize) -> Result<(), PlantError> {
        if let Some(a) = &self.armature {
            if a.len() != joints {
                return Err(PlantError::Invalid {
                    key: "armature",
                    value: format!("{a:?}"),
                    reason: format!("has {} values for an arm of {joints} joints", a.len()),
                });
            }
        }
        if let Some(t) = self.push.as_ref().and_then(|p| p.joint_torque.as_ref()) {
            if t.len() != joints {
                return Err(PlantError::Invalid {
                    key: "push.joint_torque",
                    value: format!("{t:?}"),
                    reason: format!("has {} values for an arm of {joints} joints", t.len()),
                });
            }
        }
        Ok(())
    }
}

fn toml_from_str(text: &str) -> Result<PlantConfig, String> {
    // The plant section may stand alone or under [plant] in a larger file.
    toml::from_str(text).map_err(|e: toml::de::Error| e.to_string())
}

/// A plant value out of range, named.
fn invalid(key: &'static str, value: f64, reason: &str) -> Result<(), PlantError> {
    Err(PlantError::Invalid {
        key,
        value: value.to_string(),
        reason: reason.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values a plant file may not give, each refused naming its key.
    #[test]
    fn out_of_range_values_are_refused_by_key() {
        type Edit = fn(&mut PlantConfig);
        let cases: [(&str, Edit); 8] = [
            ("payload_mass", |c| c.payload_mass = 1e300),
            ("viscous_factor", |c| c.viscous_factor = 1e6),
            ("mass_spread", |c| c.mass_spread = 5.0),
            ("payload_position", |c| {
                c.payload_position = [0.0, f64::NAN, 0.0]
            }),
            ("armature", |c| c.armature = Some(vec![0.1, -1.0])),
            ("armature", |c| c.armature = Some(vec![f64::INFINITY])),
            ("torque_noise", |c| c.torque_noise = 1e9),
            ("stiction_velocity", |c| c.stiction_velocity = 1e3),
        ];
        for (key, edit) in cases {
            let mut c = PlantConfig::default();
            edit(&mut c);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{key}: {e}");
        }
        let c = PlantConfig {
            armature: Some(vec![0.1; 3]),
            ..PlantConfig::default()
        };
        c.validate().unwrap();
        let e = c.validate_for(7).unwrap_err().to_string();
        assert!(e.contains("armature") && e.contains("3 values"), "{e}");
        PlantConfig::default().validate().unwrap();
    }
}
