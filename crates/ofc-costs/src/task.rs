//! A reaching task from TOML: robot, start, target, horizon, weights, limits and
//! solver choices, strictly parsed (unknown keys are errors) and validated with
//! errors that name the key and the value.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ilqg::{Observer, Problem, Settings, Solver, Status};
use serde::{Deserialize, Serialize};
use wam_model::{Data, Model, ModelError};

use crate::arm::{ArmDynamics, Derivatives, Integrator};
use crate::cost::{CostBreakdown, ReachingCost};
use crate::orientation::orientation_error_ypr;
use crate::terms::{LimitBarrier, SoftStartStop, SquaredNorm, TargetOrientation, TargetPosition};

/// The most integrator sub-steps per knot a task may ask for (`[solver]
/// substeps`).
pub const MAX_SUBSTEPS: usize = 64;

/// The paper's joint-velocity cap used where no velocity limit is configured
/// (rad/s); see docs/ofc-costs.md.
pub const DEFAULT_VELOCITY_CAP: f64 = 3.0;

/// Everything that can be wrong with a task.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The task file could not be read.
    #[error("cannot read task file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown or missing key, or a value of the wrong type.
    #[error("{path}: {message}")]
    Toml {
        /// The file (or `<string>`).
        path: String,
        /// toml's message (names the key and line).
        message: String,
    },
    /// The robot could not be loaded.
    #[error("robot.urdf {path}: {source}")]
    Model {
        /// The URDF.
        path: PathBuf,
        /// Why.
        source: ModelError,
    },
    /// A value out of range or inconsistent with the robot.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// The config key, e.g. `limits.q_min`.
        key: String,
        /// The offending value.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// The target is farther from the first joint than the arm can reach.
    #[error("target {target:?} is {distance:.3} m from the arm's first joint, beyond its reach of {reach:.3} m")]
    OutOfReach {
        /// The target position.
        target: [f64; 3],
        /// Its distance from the first joint.
        distance: f64,
        /// The arm's reach (sum of link lengths plus the tool offset).
        reach: f64,
    },
}

fn invalid(key: &str, value: impl std::fmt::Debug, reason: impl Into<String>) -> TaskError {
    TaskError::Invalid {
        key: key.to_string(),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}

/// `[robot]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// The URDF, relative to the task file.
    pub urdf: PathBuf,
    /// The tool (tip) link. Default "tool".
    #[serde(default = "default_tip")]
    pub tip: String,
    /// The base link (default: the URDF root).
    #[serde(default)]
    pub base: Option<String>,
    /// Friction of eq. 10 on or off. Default on.
    #[serde(default = "yes")]
    pub friction: bool,
    /// The arctan steepness s (default 20, the paper's).
    #[serde(default)]
    pub steepness: Option<f64>,
    /// Viscous friction B per joint (default: URDF `damping`).
    #[serde(default)]
    pub viscous: Option<Vec<f64>>,
    /// Coulomb friction b_c per joint (default: URDF `friction`).
    #[serde(default)]
    pub coulomb: Option<Vec<f64>>,
    /// Reflected rotor inertia per joint (default none).
    #[serde(default)]
    pub armature: Option<Vec<f64>>,
}

fn default_tip() -> String {
    "tool".into()
}
fn yes() -> bool {
    true
}

/// `[start]`: the initial posture (q̇0 = 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// q0 (rad), one entry per joint.
    pub q0: Vec<f64>,
}

/// `[target]`: a position, or a 4×4 pose (position and orientation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetConfig {
    /// Tool position in the base frame (m).
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// Homogeneous tool pose in the base frame (rows).
    #[serde(default)]
    pub pose: Option<[[f64; 4]; 4]>,
}

/// `[horizon]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HorizonConfig {
    /// Movement time T (s). Default 1.6 (paper Sec. IV-A).
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Number of steps K; dt = T/K. Default 800 (500 Hz).
    #[serde(default = "default_steps")]
    pub steps: usize,
}

fn default_duration() -> f64 {
    1.6
}
fn default_steps() -> usize {
    800
}

impl Default for HorizonConfig {
    fn default() -> Self {
        Self {
            duration: default_duration(),
            steps: default_steps(),
        }
    }
}

/// `[weights]`: the paper's cost weights; 0 switches a term off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    /// Terminal position w_p. Default 50000.
    pub w_p: f64,
    /// Terminal velocity w_v. Default 5000.
    pub w_v: f64,
    /// Energy w_e. Default 1.
    pub w_e: f64,
    /// Joint-angle barrier w_pb. Default 50 (the paper's; see docs for why a
    /// larger one is needed to stay inside the limits).
    pub w_pb: f64,
    /// Joint-velocity barrier w_vb. Default 100.
    pub w_vb: f64,
    /// Soft-start/stop ramp K_s (steps). Default 10.
    pub k_s: usize,
    /// Scale of the soft-start/stop weight w*_v. Default 1 (the paper's).
    pub w_soft: f64,
    /// Terminal orientation w_o (used with a pose target). Default 5000.
    pub w_o: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            w_p: 50000.0,
            w_v: 5000.0,
            w_e: 1.0,
            w_pb: 50.0,
            w_vb: 100.0,
            k_s: 10,
            w_soft: 1.0,
            w_o: 5000.0,
        }
    }
}

/// `[limits]`: overrides of the URDF's limits.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Lower joint limits (rad); default: URDF.
    #[serde(default)]
    pub q_min: Option<Vec<f64>>,
    /// Upper joint limits (rad); default: URDF.
    #[serde(default)]
    pub q_max: Option<Vec<f64>>,
    /// Symmetric velocity limits (rad/s); default: min(URDF, `velocity_cap`).
    #[serde(default)]
    pub qd_max: Option<Vec<f64>>,
    /// Cap applied to the URDF velocity limits when `qd_max` is not given
    /// (rad/s). Default 3.0.
    #[serde(default)]
    pub velocity_cap: Option<f64>,
    /// Symmetric torque limits (N m); default: URDF effort. Enforced by the solver.
    #[serde(default)]
    pub u_max: Option<Vec<f64>>,
    /// The joint-angle barrier acts from this distance inside the limits (rad),
    /// so that the small residual violation of a quadratic penalty stays inside
    /// the real limits. Default 0 (the paper's formulation).
    #[serde(default)]
    pub position_margin: f64,
    /// Same for the joint-velocity barrier (rad/s). Default 0.
    #[serde(default)]
    pub velocity_margin: f64,
}

/// The initial control sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialGuess {
    /// u_k = g(q0) for all k, the paper's choice.
    Gravity,
    /// u_k = 0.
    Zero,
}

/// `[solver]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Integrator. Default `implicit-euler`: explicit in the rigid-body terms,
    /// implicit in the friction of eq. 10, stable at any friction stiffness
    /// (without friction it is the semi-implicit Euler step). `euler` is the
    /// paper's eq. 4 (docs/ofc-costs.md).
    pub integrator: Integrator,
    /// Integrator steps per knot, the control held (≥ 1). Default 1. On a light
    /// link with a steep friction slope one explicit step of dt is unstable
    /// (λ·dt ≥ 2, see [`Task::friction_stiffness`]); m sub-steps divide λ·dt by
    /// m. The implicit step needs none.
    pub substeps: usize,
    /// Derivatives. Default analytic.
    pub derivatives: Derivatives,
    /// Initial guess. Default gravity compensation.
    pub initial_guess: InitialGuess,
    /// Add the k = K state terms of the running sum to the terminal cost. Default false.
    pub final_knot_in_running_sum: bool,
    /// ilqg's settings (`[solver.settings]`). Without the table:
    /// [`task_settings`] for the integrator. A table starts from ilqg's own
    /// defaults (`ilqg::Settings::default()`), with the keys it gives.
    pub settings: Option<Settings>,
}

impl SolverConfig {
    /// The solver settings in force: the `[solver.settings]` table, or
    /// [`task_settings`] for the integrator.
    pub fn settings(&self) -> Settings {
        self.settings
            .clone()
            .unwrap_or_else(|| task_settings(self.integrator))
    }

    /// The settings to edit (a variant of a task): the table, created from
    /// [`task_settings`] if there was none.
    pub fn settings_mut(&mut self) -> &mut Settings {
        let default = task_settings(self.integrator);
        self.settings.get_or_insert(default)
    }
}

/// The solver settings a task starts from: ilqg's defaults with a relative
/// cost tolerance of 1e-7 ("the cost cannot be significantly decreased anymore",
/// paper Sec. II-A), up to 1000 iterations, and torque bounds handled
/// unconstrained-first (the WAM's torque limits are inactive at its optima; the
/// paper: "control constraints are rarely violated"). With the arctan friction the last
/// digits of the cost come in steps of 1e-7 relative over hundreds of iterations
/// that change the trajectory by micrometres (docs/ofc-costs.md).
///
/// The regularisation follows ilqg's trust-region schedule, except under the
/// paper's explicit Euler step, where it is the plain schedule of Tassa et al.
/// (μ lowered after every accepted step, Δ₀ = 2), which needs fewer iterations
/// there (128/123/162 vs 396/173/108 on the 7-DoF targets). Under the implicit
/// step the trust region needs fewer (811 vs 905 iterations over the eight WAM
/// tasks, docs/performance.md).
pub fn task_settings(integrator: Integrator) -> Settings {
    let settings = Settings {
        tol_rel_cost: 1e-7,
        max_iterations: 1000,
        bounds_strategy: ilqg::BoundsStrategy::UnconstrainedFirst,
        ..Settings::default()
    };
    match integrator {
        Integrator::Euler => Settings {
            mu_factor: 2.0,
            mu_increase_below_step: 0.0,
            mu_decrease_from_step: 1e-3,
            ..settings
        },
        _ => settings,
    }
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            integrator: Integrator::ImplicitEuler,
            substeps: 1,
            derivatives: Derivatives::Analytic,
            initial_guess: InitialGuess::Gravity,
            final_knot_in_running_sum: false,
            settings: None,
        }
    }
}

/// A whole task file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// `[robot]`.
    pub robot: RobotConfig,
    /// `[start]`.
    pub start: StartConfig,
    /// `[target]`.
    pub target: TargetConfig,
    /// `[horizon]`.
    #[serde(default)]
    pub horizon: HorizonConfig,
    /// `[weights]`.
    #[serde(default)]
    pub weights: Weights,
    /// `[limits]`.
    #[serde(default)]
    pub limits: LimitsConfig,
    /// `[solver]`.
    #[serde(default)]
    pub solver: SolverConfig,
}

/// Limits in force for a task (all n entries).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Lower joint limits (rad).
    pub q_min: Vec<f64>,
    /// Upper joint limits (rad).
    pub q_max: Vec<f64>,
    /// Velocity limits (rad/s).
    pub qd_max: Vec<f64>,
    /// Torque limits (N m).
    pub u_max: Vec<f64>,
}

/// A validated task, ready to build its `ilqg` problem.
#[derive(Clone, Debug)]
pub struct Task {
    /// The configuration it came from (paths as given).
    pub config: TaskConfig,
    /// The URDF path, resolved.
    pub urdf_path: PathBuf,
    /// The robot model (friction and armature as configured).
    pub model: Arc<Model>,
    /// q0.
    pub q0: Vec<f64>,
    /// Target position (m).
    pub target_position: [f64; 3],
    /// Target orientation, if the target is a pose.
    pub target_rotation: Option<wam_model::spatial::Mat3>,
    /// dt = T/K (s).
    pub dt: f64,
    /// K.
    pub steps: usize,
    /// The limits in force.
    pub limits: Limits,
    /// The solver settings in force ([`SolverConfig::settings`]).
    pub settings: Settings,
}

/// What a solved task reports.
#[derive(Clone, Debug)]
pub struct ReachResult {
    /// The solver's solution (trajectory, gains, status, timings).
    pub solution: ilqg::Solution,
    /// The policy u = clamp(ū + L(x − x̄)).
    pub policy: ilqg::AffinePolicy,
    /// The cost by term.
    pub cost: CostBreakdown,
    /// Final tool position of x̄ (m).
    pub final_tool_position: [f64; 3],
    /// |r(q_K) − r_tar| (mm).
    pub error_mm: f64,
    /// Yaw, pitch, roll of R_tarᵀ R(q_K) (rad), for pose targets.
    pub orientation_error_ypr: Option<[f64; 3]>,
    /// Largest joint-angle limit violation along x̄ (rad): the largest
    /// position excess of `limit_violations`, 0 inside the limits.
    pub max_position_violation: f64,
    /// Largest joint-velocity limit violation along x̄ (rad/s), likewise.
    pub max_velocity_violation: f64,
    /// Every joint whose position or velocity leaves its limit along x̄, with
    /// the worst excess. The limits are soft barriers (eq. 14), so a plan may
    /// leave them; empty when it does not.
    pub limit_violations: Vec<LimitViolation>,
}

/// Which limit of a joint a plan leaves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitKind {
    /// The joint-angle limits `[q_min, q_max]` (rad, or m for a prismatic joint).
    Position,
    /// The joint-velocity limit `|q̇| ≤ q̇_max` (rad/s, or m/s).
    Velocity,
}

/// The worst excess of one joint over one of its limits along a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitViolation {
    /// The joint's index in the chain (0 = nearest the base).
    pub joint: usize,
    /// Which limit.
    pub kind: LimitKind,
    /// How far beyond the limit the plan goes, at its worst (> 0).
    pub excess: f64,
    /// The knot k where that happens (t = k·dt).
    pub knot: usize,
}

impl Task {
    /// Reads and validates a task file (paths inside are relative to it).
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| TaskError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let config: TaskConfig = toml::from_str(&text).map_err(|e| TaskError::Toml {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_config(config, dir)
    }

    /// Parses and validates TOML text; relative paths resolve against `dir`.
    pub fn from_toml_str(text: &str, dir: &Path) -> Result<Self, TaskError> {
        let config: TaskConfig = toml::from_str(text).map_err(|e| TaskError::Toml {
            path: "<string>".into(),
            message: e.to_string(),
        })?;
        Self::from_config(config, dir)
    }

    /// This task with its configuration changed by `edit` (another target, horizon,
    /// derivatives, solver settings…), validated like a task file. The URDF stays
    /// the one this task loaded, wherever its file was.
    pub fn variant(&self, edit: impl FnOnce(&mut TaskConfig)) -> Result<Self, TaskError> {
        let mut config = self.config.clone();
        edit(&mut config);
        config.robot.urdf = self.urdf_path.clone();
        // The path is resolved already (absolute, or relative to the working
        // directory, as `urdf_path` is), so it is joined to nothing.
        Self::from_config(config, Path::new(""))
    }

    /// Validates a configuration; relative paths resolve against `dir`.
    pub fn from_config(config: TaskConfig, dir: &Path) -> Result<Self, TaskError> {
        let urdf_path = if config.robot.urdf.is_absolute() {
            config.robot.urdf.clone()
        } else {
            dir.join(&config.robot.urdf)
        };
        let r = &config.robot;
        let mut model =
            Model::from_urdf_file(&urdf_path, r.base.as_deref(), &r.tip).map_err(|source| {
                TaskError::Model {
                    path: urdf_path.clone(),
                    source,
                }
            })?;
        let n = model.nq();
        let check_len = |key: &str, v: &[f64]| -> Result<(), TaskError> {
            if v.len() != n {
                return Err(invalid(
                    key,
                    v,
                    format!("expected {n} entries (one per joint of the model)"),
                ));
            }
            if let Some(x) = v.iter().find(|x| x.is_nan()) {
                return Err(invalid(key, v, format!("contains {x}")));
            }
            Ok(())
        };
        model = model.with_friction_enabled(r.friction);
        if let Some(s) = r.steepness {
            model = model
                .with_steepness(s)
                .map_err(|_| invalid("robot.steepness", s, "must be finite and > 0"))?;
        }
        if r.viscous.is_some() || r.coulomb.is_some() {
            let b = r
                .viscous
                .clone()
                .unwrap_or_else(|| model.friction.viscous.clone());
            let c = r
                .coulomb
                .clone()
                .unwrap_or_else(|| model.friction.coulomb.clone());
            check_len("robot.viscous", &b)?;
            check_len("robot.coulomb", &c)?;
            model = model
                .with_friction_coefficients(&b, &c)
                .map_err(|e| invalid("robot.viscous/coulomb", (&b, &c), e.to_string()))?;
        }
        if let Some(a) = &r.armature {
            check_len("robot.armature", a)?;
            model = model
                .with_armature(a)
                .map_err(|_| invalid("robot.armature", a, "must be finite and >= 0"))?;
        }

        // Horizon.
        let h = &config.horizon;
        if !(h.duration.is_finite() && h.duration > 0.0) {
            return Err(invalid(
                "horizon.duration",
                h.duration,
                "must be finite and > 0",
            ));
        }
        if h.steps == 0 {
            return Err(invalid("horizon.steps", h.steps, "must be at least 1"));
        }
        let dt = h.duration / h.steps as f64;

        // Limits.
        let lc = &config.limits;
        let q_min = lc.q_min.clone().unwrap_or_else(|| model.q_min.clone());
        let q_max = lc.q_max.clone().unwrap_or_else(|| model.q_max.clone());
        check_len("limits.q_min", &q_min)?;
        check_len("limits.q_max", &q_max)?;
        for i in 0..n {
            if q_min[i] >= q_max[i] {
                return Err(invalid(
                    &format!("limits.q_min[{i}] / limits.q_max[{i}]"),
                    (q_min[i], q_max[i]),
                    "q_min must be < q_max",
                ));
            }
        }
        let cap = lc.velocity_cap.unwrap_or(DEFAULT_VELOCITY_CAP);
        if cap.is_nan() || cap <= 0.0 {
            return Err(invalid("limits.velocity_cap", cap, "must be > 0"));
        }
        let qd_max = match &lc.qd_max {
            Some(v) => v.clone(),
            None => model.qd_max.iter().map(|v| v.min(cap)).collect(),
        };
        check_len("limits.qd_max", &qd_max)?;
        if let Some((i, v)) = qd_max.iter().enumerate().find(|(_, v)| **v <= 0.0) {
            return Err(invalid(
                &format!("limits.qd_max[{i}]"),
                v,
                "velocity limits are symmetric: must be > 0",
            ));
        }
        for (key, m) in [
            ("limits.position_margin", lc.position_margin),
            ("limits.velocity_margin", lc.velocity_margin),
        ] {
            if !(m.is_finite() && m >= 0.0) {
                return Err(invalid(key, m, "must be finite and >= 0"));
            }
        }
        for i in 0..n {
            if q_max[i] - q_min[i] <= 2.0 * lc.position_margin {
                return Err(invalid(
                    "limits.position_margin",
                    lc.position_margin,
                    format!("leaves no range for joint {i}"),
                ));
            }
            if qd_max[i] <= lc.velocity_margin {
                return Err(invalid(
                    "limits.velocity_margin",
                    lc.velocity_margin,
                    format!("is not below qd_max[{i}] = {}", qd_max[i]),
                ));
            }
        }
        let u_max = lc.u_max.clone().unwrap_or_else(|| model.tau_max.clone());
        check_len("limits.u_max", &u_max)?;
        if let Some((i, v)) = u_max.iter().enumerate().find(|(_, v)| **v <= 0.0) {
            return Err(invalid(
                &format!("limits.u_max[{i}]"),
                v,
                "torque limits are symmetric: must be > 0",
            ));
        }

        // Start.
        let q0 = config.start.q0.clone();
        check_len("start.q0", &q0)?;
        if let Some(x) = q0.iter().find(|x| !x.is_finite()) {
            return Err(invalid("start.q0", &q0, format!("contains {x}")));
        }
        for i in 0..n {
            if q0[i] < q_min[i] || q0[i] > q_max[i] {
                return Err(invalid(
                    &format!("start.q0[{i}]"),
                    q0[i],
                    format!(
                        "outside the joint limits [{}, {}] of {}",
                        q_min[i], q_max[i], model.joints[i].name
                    ),
                ));
            }
        }

        // Target.
        let (target_position, target_rotation) =
            match (&config.target.position, &config.target.pose) {
                (Some(p), None) => (*p, None),
                (None, Some(t)) => {
                    let rot = [
                        [t[0][0], t[0][1], t[0][2]],
                        [t[1][0], t[1][1], t[1][2]],
                        [t[2][0], t[2][1], t[2][2]],
                    ];
                    check_rotation(&rot, t)?;
                    ([t[0][3], t[1][3], t[2][3]], Some(rot))
                }
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        "target",
                        "position and pose",
                        "give either target.position or target.pose, not both",
                    ))
                }
                (None, None) => {
                    return Err(invalid(
                        "target",
                        "{}",
                        "missing target.position or target.pose",
                    ))
                }
            };
        if let Some(x) = target_position.iter().find(|x| !x.is_finite()) {
            return Err(invalid(
                "target.position",
                target_position,
                format!("contains {x}"),
            ));
        }
        let (distance, reach) = reach_of(&model, target_position);
        if distance > reach {
            return Err(TaskError::OutOfReach {
                target: target_position,
                distance,
                reach,
            });
        }

        // Weights.
        let w = &config.weights;
        for (key, v) in [
            ("weights.w_p", w.w_p),
            ("weights.w_v", w.w_v),
            ("weights.w_e", w.w_e),
            ("weights.w_pb", w.w_pb),
            ("weights.w_vb", w.w_vb),
            ("weights.w_soft", w.w_soft),
            ("weights.w_o", w.w_o),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(key, v, "weights must be finite and >= 0"));
            }
        }
        if w.k_s * 2 > h.steps {
            return Err(invalid(
                "weights.k_s",
                w.k_s,
                format!("the ramps overlap: must be at most K/2 = {}", h.steps / 2),
            ));
        }
        if !(1..=MAX_SUBSTEPS).contains(&config.solver.substeps) {
            return Err(invalid(
                "solver.substeps",
                config.solver.substeps,
                format!("must be between 1 and {MAX_SUBSTEPS}"),
            ));
        }
        let settings = config.solver.settings();
        settings.validate().map_err(|e| {
            invalid(
                &format!("solver.settings.{}", e.field),
                e.value,
                e.requirement,
            )
        })?;

        Ok(Task {
            urdf_path,
            model: Arc::new(model),
            q0,
            target_position,
            target_rotation,
            dt,
            steps: h.steps,
            limits: Limits {
                q_min,
                q_max,
                qd_max,
                u_max,
            },
            settings,
            config,
        })
    }

    /// Number of joints.
    pub fn nq(&self) -> usize {
        self.model.nq()
    }

    /// x0 = (q0, 0).
    pub fn x0(&self) -> Vec<f64> {
        let mut x = self.q0.clone();
        x.resize(2 * self.nq(), 0.0);
        x
    }

    /// How stiff the friction of each joint is for one integrator sub-step:
    /// `h · b'_i(0) · (M(q0)⁻¹)_ii` with `h = dt / substeps` and `b'(0)` the
    /// slope of eq. 10 at rest (Coulomb × 2s/π + viscous). At rest, which the
    /// soft start and stop make every plan pass through, velocity errors of
    /// joint i decay by the factor `1 − h λ_i` per explicit Euler step: at 2 or
    /// more the discrete model oscillates and grows where the arm stops, and the
    /// optimal feedback gains compensate with positive velocity feedback that
    /// destabilises the real arm. Zero without friction.
    pub fn friction_stiffness(&self) -> Vec<f64> {
        let h = self.dt / self.config.solver.substeps as f64;
        self.friction_rates().iter().map(|rate| h * rate).collect()
    }

    /// λ_i = b'_i(0) · (M(q0)⁻¹)_ii (1/s), the rate at which the friction of
    /// eq. 10 stops joint i at rest.
    fn friction_rates(&self) -> Vec<f64> {
        let n = self.nq();
        let mut slope = vec![0.0; n];
        wam_model::friction_derivative(&self.model, &vec![0.0; n], &mut slope);
        let mut data = Data::new(&self.model);
        let mut m = vec![0.0; n * n];
        wam_model::mass_matrix(&self.model, &mut data, &self.q0, &mut m);
        let mut inv = vec![0.0; n * n];
        if wam_model::linalg::cholesky_in_place(&mut m, n).is_err() {
            return vec![f64::INFINITY; n];
        }
        wam_model::linalg::cholesky_inverse(&m, n, &mut inv);
        (0..n).map(|i| slope[i] * inv[i + i * n]).collect()
    }

    /// The fewest integrator sub-steps per knot for which every joint's
    /// [`Task::friction_stiffness`] is inside the integrator's stability limit
    /// on a damped mode ([`Task::stability_limit`]), whatever `substeps` is
    /// configured: 1 when one step of dt is already stable.
    pub fn stable_substeps(&self) -> usize {
        let worst = self
            .friction_rates()
            .iter()
            .fold(0.0, |a: f64, &r| a.max(r));
        ((self.dt * worst / self.stability_limit()).floor() as usize).saturating_add(1)
    }

    /// The largest h·λ on a damped mode for which the task's integrator
    /// decays: 2 for both explicit Euler schemes, 2.785 for RK4, ∞ for the
    /// implicit Euler step, which takes the friction implicitly
    /// ([`ilqg::Scheme::stability_limit`]).
    pub fn stability_limit(&self) -> f64 {
        self.config.solver.integrator.stability_limit()
    }

    /// The discrete arm dynamics of the task.
    pub fn dynamics(&self) -> ArmDynamics {
        let s = &self.config.solver;
        ArmDynamics::new(
            self.model.clone(),
            s.integrator,
            s.derivatives,
            self.dt,
            s.substeps,
        )
    }

    /// The cost of the task (eq. 12–15 with the configured weights).
    pub fn cost(&self) -> ReachingCost {
        let w = &self.config.weights;
        let l = &self.limits;
        let mut c = ReachingCost::new(self.model.clone(), self.dt, self.steps);
        if w.w_p > 0.0 {
            c.target_position = Some(TargetPosition {
                weight: w.w_p,
                target: self.target_position,
            });
        }
        if let (Some(r), true) = (self.target_rotation, w.w_o > 0.0) {
            c.target_orientation = Some(TargetOrientation {
                weight: w.w_o,
                rotation: r,
            });
        }
        c.final_velocity = SquaredNorm { weight: w.w_v };
        c.energy = SquaredNorm { weight: w.w_e };
        let (pm, vm) = (
            self.config.limits.position_margin,
            self.config.limits.velocity_margin,
        );
        c.position_barrier = LimitBarrier {
            weight: w.w_pb,
            lower: l.q_min.iter().map(|v| v + pm).collect(),
            upper: l.q_max.iter().map(|v| v - pm).collect(),
        };
        c.velocity_barrier = LimitBarrier {
            weight: w.w_vb,
            lower: l.qd_max.iter().map(|v| -(v - vm)).collect(),
            upper: l.qd_max.iter().map(|v| v - vm).collect(),
        };
        c.soft_start_stop = SoftStartStop {
            k_s: w.k_s,
            horizon: self.steps,
            scale: w.w_soft,
        };
        c.final_knot_in_running_sum = self.config.solver.final_knot_in_running_sum;
        c
    }

    /// The `ilqg` problem: dynamics, cost, x0, K and the torque bounds ±u_max.
    pub fn problem(&self) -> Problem<ArmDynamics, ReachingCost> {
        let u_max = self.limits.u_max.clone();
        Problem::new(self.dynamics(), self.cost(), self.x0(), self.steps)
            .and_then(|p| p.with_control_bounds(u_max.iter().map(|v| -v).collect(), u_max))
            .expect("validated task")
    }

    /// Gravity compensation u_k = g(q0) (the paper's initial guess and u_init).
    pub fn gravity_compensation(&self) -> Vec<f64> {
        let mut data = Data::new(&self.model);
        let mut g = vec![0.0; self.nq()];
        wam_model::gravity(&self.model, &mut data, &self.q0, &mut g);
        g
    }

    /// The configured initial control sequence (K·n).
    pub fn initial_guess(&self) -> Vec<f64> {
        let u0 = match self.config.solver.initial_guess {
            InitialGuess::Gravity => self.gravity_compensation(),
            InitialGuess::Zero => vec![0.0; self.nq()],
        };
        u0.iter()
            .copied()
            .cycle()
            .take(self.steps * self.nq())
            .collect()
    }

    /// Solves the task from its initial guess and reports the result.
    pub fn solve(&self, observer: &mut dyn Observer) -> ReachResult {
        let problem = self.problem();
        let mut solver = Solver::new(&problem, self.settings.clone()).expect("validated settings");
        let guess = self.initial_guess();
        let sol = solver
            .solve(&problem, &guess, observer)
            .expect("validated inputs")
            .clone();
        self.report(&problem, sol)
    }

    /// Solves the task from the given initial control sequence (K·n), e.g. from an
    /// [`crate::InitLibrary`] or a coarse solution.
    pub fn solve_from(
        &self,
        guess: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<ReachResult, ilqg::ProblemError> {
        let problem = self.problem();
        let mut solver = Solver::new(&problem, self.settings.clone())?;
        let sol = solver.solve(&problem, guess, observer)?.clone();
        Ok(self.report(&problem, sol))
    }

    /// The metrics of a solution of this task's problem.
    pub fn report(
        &self,
        problem: &Problem<ArmDynamics, ReachingCost>,
        solution: ilqg::Solution,
    ) -> ReachResult {
        let n = self.nq();
        let kk = self.steps;
        let cost = problem
            .cost
            .breakdown(solution.x_nominal(), solution.u_nominal());
        let mut data = Data::new(&self.model);
        wam_model::forward_kinematics(&self.model, &mut data, &solution.x(kk)[..n]);
        let p = data.tool_position();
        let t = self.target_position;
        let error_mm =
            1000.0 * ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt();
        let orientation_error_ypr = self
            .target_rotation
            .map(|r| orientation_error_ypr(&r, &data.tool_rotation()));
        // Violations of the real limits (not of the barrier's, which may have a margin).
        let l = &self.limits;
        let pb = LimitBarrier {
            weight: 0.0,
            lower: l.q_min.clone(),
            upper: l.q_max.clone(),
        };
        let vb = LimitBarrier {
            weight: 0.0,
            lower: l.qd_max.iter().map(|v| -v).collect(),
            upper: l.qd_max.clone(),
        };
        let mut limit_violations = Vec::new();
        for (kind, barrier, offset) in
            [(LimitKind::Position, &pb, 0), (LimitKind::Velocity, &vb, n)]
        {
            for joint in 0..n {
                let mut worst: Option<(f64, usize)> = None;
                for k in 0..=kk {
                    let excess = barrier.excess(joint, solution.x(k)[offset + joint]);
                    if excess > 0.0 && worst.map_or(true, |(e, _)| excess > e) {
                        worst = Some((excess, k));
                    }
                }
                if let Some((excess, knot)) = worst {
                    limit_violations.push(LimitViolation {
                        joint,
                        kind,
                        excess,
                        knot,
                    });
                }
            }
        }
        let largest = |kind| {
            limit_violations
                .iter()
                .filter(|v: &&LimitViolation| v.kind == kind)
                .map(|v| v.excess)
                .fold(0.0, f64::max)
        };
        let (mp, mv) = (largest(LimitKind::Position), largest(LimitKind::Velocity));
        let policy = ilqg::AffinePolicy::from_solution(&solution, problem.bounds());
        ReachResult {
            policy,
            cost,
            final_tool_position: p,
            error_mm,
            orientation_error_ypr,
            max_position_violation: mp,
            max_velocity_violation: mv,
            limit_violations,
            solution,
        }
    }
}

impl ReachResult {
    /// Whether the solver converged.
    pub fn converged(&self) -> bool {
        self.solution.status == Status::Converged
    }
}

fn check_rotation(r: &wam_model::spatial::Mat3, t: &[[f64; 4]; 4]) -> Result<(), TaskError> {
    if t.iter().flatten().any(|v| !v.is_finite()) {
        return Err(invalid("target.pose", t, "contains a non-finite entry"));
    }
    if t[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(invalid(
            "target.pose",
            t[3],
            "the last row of a homogeneous pose must be [0, 0, 0, 1]",
        ));
    }
    let mut worst = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let d: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            worst = worst.max((d - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if worst > 1e-6 || det < 0.0 {
        return Err(invalid(
            "target.pose",
            r,
            format!(
                "the rotation part is not a rotation (RᵀR − I up to {worst:.1e}, det {det:.6})"
            ),
        ));
    }
    Ok(())
}

/// (distance of `target` from the first joint's origin, reach) where the reach is
/// the sum of the distances between consecutive joint origins plus the tool
/// offset: no configuration puts the tool farther from the first joint.
pub fn reach_of(model: &Model, target: [f64; 3]) -> (f64, f64) {
    let n = model.nq();
    let mut data = Data::new(model);
    wam_model::forward_kinematics(model, &mut data, &vec![0.0; n]);
    let norm = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut reach = 0.0;
    for i in 1..n {
        reach += norm(data.body_placement(i).1, data.body_placement(i - 1).1);
    }
    reach += norm(data.tool_position(), data.body_placement(n - 1).1);
    // Prismatic joints extend the reach by their stroke.
    for (i, j) in model.joints.iter().enumerate() {
        if j.kind == wam_model::JointKind::Prismatic {
            reach += model.q_min[i].abs().max(model.q_max[i].abs());
        }
    }
    (norm(target, data.body_placement(0).1), reach)
}
