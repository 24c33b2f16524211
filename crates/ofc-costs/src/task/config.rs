//! The task file's schema: serde structs with their defaults, strict (unknown
//! keys are errors).

use std::path::PathBuf;

use ilqg::Settings;
use serde::{Deserialize, Serialize};

use crate::arm::{Derivatives, Integrator};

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
    /// How far from the target a plan may end and still count as reaching it
    /// (m). Default 0.01; a converged plan farther away is reported as such
    /// (`ofc solve` exits with an error unless `--allow-far`).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// The same for the orientation of a pose target: the angle of
    /// R_tarᵀ R(q_K) (rad). Default 0.05.
    #[serde(default = "default_orientation_tolerance")]
    pub orientation_tolerance: f64,
    /// A hit: the tool point's linear velocity at T (m/s, base frame), the
    /// term `w_hit |Jₚ q̇_K − v|²` (`[weights] w_hit`). The arm then ends at
    /// speed: the final-velocity term w_v and the soft stop are off.
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
    /// How far the plan's tool velocity at T may be from `velocity` and still
    /// count as a hit (m/s). Default 0.05.
    #[serde(default = "default_velocity_tolerance")]
    pub velocity_tolerance: f64,
}

fn default_velocity_tolerance() -> f64 {
    0.05
}

fn default_tolerance() -> f64 {
    0.01
}
fn default_orientation_tolerance() -> f64 {
    0.05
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
    /// Terminal tool velocity w_hit (s²/m², used with `[target] velocity`).
    /// Default 5000.
    pub w_hit: f64,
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
            w_hit: 5000.0,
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
    /// Same for the joint-velocity barrier (rad/s), and in `mode = "hard"`
    /// the distance the plan keeps inside the velocity limits. Default 0.
    #[serde(default)]
    pub velocity_margin: f64,
    /// How the angle and velocity limits are imposed (docs/ofc-costs.md,
    /// "Hard limits"). Default `hard`; the tasks that reproduce the paper say
    /// `paper`.
    #[serde(default)]
    pub mode: LimitsMode,
    /// With `mode = "hard"`: the distance the plan keeps inside the angle
    /// limits (rad). Default 0.
    #[serde(default)]
    pub margin: f64,
}

/// How a task imposes its joint-angle and joint-velocity limits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LimitsMode {
    /// The paper's soft barriers (eq. 13–14, weights `w_pb`, `w_vb`): cheap,
    /// but a plan may leave a limit (the solve warns by how much).
    Paper,
    /// Constraints q_min + margin ≤ q_k ≤ q_max − margin and
    /// |q̇_k| ≤ q̇_max − velocity_margin at every knot k ≥ 1, imposed by ilqg's
    /// augmented-Lagrangian solver; the barrier terms are off.
    #[default]
    Hard,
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
    /// (λ·dt ≥ 2, see [`Task::friction_stiffness`](crate::Task::friction_stiffness)); m sub-steps divide λ·dt by
    /// m. The implicit step needs none.
    pub substeps: usize,
    /// Derivatives. Default analytic.
    pub derivatives: Derivatives,
    /// Initial guess. Default gravity compensation.
    pub initial_guess: InitialGuess,
    /// Add the k = K state terms of the running sum to the terminal cost. Default false.
    pub final_knot_in_running_sum: bool,
    /// Which solver imposes `[limits] mode = "hard"`. Default `primal-dual`.
    pub constrained: ConstrainedSolverKind,
    /// The primal-dual solver's constraint settings (`[solver.primal_dual]`;
    /// ilqg's defaults: violations to 5e-5, complementarity to 1e-4).
    pub primal_dual: ilqg::PrimalDualSettings,
    /// The augmented-Lagrangian outer loop's settings, with `constrained =
    /// "outer-loop"` (`[solver.constraints]`; ilqg's defaults: violations to
    /// 1e-5).
    pub constraints: ilqg::AlSettings,
    /// ilqg's settings (`[solver.settings]`). Without the table:
    /// [`task_settings`] for the integrator and the limit mode. A table
    /// starts from ilqg's own defaults (`ilqg::Settings::default()`, whose
    /// stopping rule is the KKT rule), with the keys it gives.
    pub settings: Option<Settings>,
    /// The knots K_c of a coarse first stage (the paper's Sec. IV-C scheme):
    /// the task is solved at dt = T/K_c (the soft-start ramp `k_s` scaled to
    /// it), that policy resampled to the task's K knots and replayed closed
    /// loop from x0, and the replay refined at K. 0: no coarse stage.
    /// Without the key: K/8 for a `[limits] mode = "hard"` task of K ≥
    /// 8·[`MIN_COARSE_STEPS`] knots whose via points and release fall on
    /// inner knots of the coarse grid, none otherwise. On the random-target suite it takes 2–3x less
    /// time than screening the first subproblem at K (docs/performance.md,
    /// "Coarse to fine").
    pub coarse_steps: Option<usize>,
}

/// The fewest knots a coarse stage may have (`[solver] coarse_steps`): at the
/// suite's 1.6 s, dt = 32 ms.
pub const MIN_COARSE_STEPS: usize = 50;

/// The factor K / K_c of the default coarse stage.
pub const COARSE_FACTOR: usize = 8;

/// Which constrained solver imposes `[limits] mode = "hard"` (`[solver]
/// constrained`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConstrainedSolverKind {
    /// ilqg's primal-dual augmented-Lagrangian solver: one iLQG loop whose
    /// multipliers move while it iterates, stopped on the KKT conditions
    /// (`[solver.primal_dual]`). Default.
    #[default]
    PrimalDual,
    /// ilqg's augmented-Lagrangian outer loop, each inner problem solved to
    /// convergence (`[solver.constraints]`): the solver before the
    /// primal-dual one, kept for comparison.
    OuterLoop,
}

impl TaskConfig {
    /// The knots of the coarse stage in force (`[solver] coarse_steps`, or
    /// its default), or `None`.
    pub fn coarse_steps(&self) -> Option<usize> {
        match self.solver.coarse_steps {
            Some(0) => None,
            Some(n) => Some(n),
            None => {
                let n = self.horizon.steps / COARSE_FACTOR;
                (self.limits.mode == LimitsMode::Hard
                    && n >= MIN_COARSE_STEPS
                    && self.fits_coarse_knots(n))
                .then_some(n)
            }
        }
    }

    /// Whether every via point's time and a throw's release fall on an inner
    /// knot (1 ≤ k ≤ n − 1) of a grid of `n` knots over the horizon.
    pub fn fits_coarse_knots(&self, n: usize) -> bool {
        let dt = self.horizon.duration / n as f64;
        let inner = |t: f64| {
            let k = (t / dt).round();
            k >= 1.0 && k <= (n - 1) as f64
        };
        self.via.iter().all(|v| inner(v.t))
            && self.throw.as_ref().is_none_or(|t| inner(t.t_release))
    }

    /// The solver settings in force: the `[solver.settings]` table, or
    /// [`task_settings`] for the integrator and the limit mode.
    pub fn settings(&self) -> Settings {
        self.solver
            .settings
            .clone()
            .unwrap_or_else(|| task_settings(self.solver.integrator, self.limits.mode))
    }

    /// The settings to edit (a variant of a task): the table, created from
    /// [`task_settings`] if there was none.
    pub fn settings_mut(&mut self) -> &mut Settings {
        let default = task_settings(self.solver.integrator, self.limits.mode);
        self.solver.settings.get_or_insert(default)
    }
}

/// The solver settings a task starts from: ilqg's defaults with up to 1000
/// iterations, and the torque bounds and stopping rule of the limit mode:
///
/// - `[limits] mode = "hard"`: the first subproblem screened from both bounds
///   strategies ([`ilqg::BoundsStrategy::BestOfBoth`]: either alone ends in a
///   worse basin on some targets, docs/ofc-costs.md), and the KKT rule
///   ([`ilqg::Stopping::Kkt`], the model decrease within 3e-5 of the cost,
///   violations within 5e-5 and complementarity within 1e-4, the primal-dual
///   solver's defaults);
/// - `mode = "paper"`: torque bounds unconstrained-first (the WAM's torque
///   limits are inactive at its optima; the paper: "control constraints are
///   rarely violated"), and the paper's rule, kept for the reproduction ("the
///   cost cannot be significantly decreased anymore", Sec. II-A): a relative
///   cost change of 1e-7. With the arctan friction the last digits of the
///   cost come in steps of 1e-7 relative over hundreds of iterations that
///   change the trajectory by micrometres (docs/ofc-costs.md).
///
/// The regularisation follows ilqg's trust-region schedule, except under the
/// paper's explicit Euler step, where it is the plain schedule of Tassa et al.
/// (μ lowered after every accepted step, Δ₀ = 2), which needs fewer iterations
/// there (128/123/162 vs 396/173/108 on the 7-DoF targets). Under the implicit
/// step the trust region needs fewer (811 vs 905 iterations over the eight WAM
/// tasks, docs/performance.md).
pub fn task_settings(integrator: Integrator, mode: LimitsMode) -> Settings {
    let settings = Settings {
        tol_rel_cost: 1e-7,
        max_iterations: 1000,
        bounds_strategy: match mode {
            // The primal-dual solver screens its first subproblem from both
            // strategies (docs/ofc-costs.md, "Hard limits").
            LimitsMode::Hard => ilqg::BoundsStrategy::BestOfBoth,
            LimitsMode::Paper => ilqg::BoundsStrategy::UnconstrainedFirst,
        },
        stopping: match mode {
            LimitsMode::Hard => ilqg::Stopping::Kkt,
            LimitsMode::Paper => ilqg::Stopping::CostChange,
        },
        // Measured on the suite's WAM7, Panda and UR5 targets: at 1e-6 the
        // slow tail of these problems takes 75–889 iterations for a cost
        // lower by at most 0.4 %; at 1e-5, 36–280; after a coarse stage 3e-5
        // ends within 0.1 % of 1e-5's cost in half its iterations
        // (docs/performance.md, "Coarse to fine").
        tol_stationarity: 3e-5,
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
            constrained: ConstrainedSolverKind::PrimalDual,
            primal_dual: ilqg::PrimalDualSettings::default(),
            constraints: ilqg::AlSettings::default(),
            settings: None,
            coarse_steps: None,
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
    /// `[noise]`: control noise for the stochastic terms of iLQG (Todorov &
    /// Li 2005); absent: the paper's deterministic ILQG.
    #[serde(default)]
    pub noise: Option<NoiseConfig>,
    /// `[mpc]`: re-planning while the arm moves (`ofc mpc`).
    #[serde(default)]
    pub mpc: crate::MpcSettings,
    /// `[[via]]`: points the tool passes on its way (the paper's outlook,
    /// Sec. V); none by default.
    #[serde(default)]
    pub via: Vec<ViaConfig>,
    /// `[throw]`: let go of an object at `t_release` so that it lands on a
    /// point (the paper's outlook, Sec. V); none by default.
    #[serde(default)]
    pub throw: Option<ThrowConfig>,
    /// `[[obstacle]]`: spheres the arm keeps clear of; none by default.
    #[serde(default)]
    pub obstacle: Vec<ObstacleConfig>,
    /// `[collision]`: the arm's collision spheres and the clearance kept.
    #[serde(default)]
    pub collision: CollisionConfig,
}

/// One `[[obstacle]]`: a sphere fixed in the base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Its centre (m, base frame).
    pub center: [f64; 3],
    /// Its radius (m).
    pub radius: f64,
}

/// `[collision]`: how the arm is kept clear of `[[obstacle]]`s
/// (docs/ofc-costs.md, "Obstacles").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollisionConfig {
    /// The clearance every collision sphere keeps from every obstacle (m).
    /// Default 0.02.
    pub margin: f64,
    /// The radius of the spheres derived from the URDF's link frames when
    /// `sphere` is empty (m). Default 0.06.
    pub default_radius: f64,
    /// The barrier weight under `[limits] mode = "paper"`:
    /// `dt Σ_k w Σ_pairs max(0, margin − d)²` (1/(m² s)). Default 1e6.
    pub weight: f64,
    /// `[[collision.sphere]]`: the arm's collision spheres; empty: derived
    /// from the URDF's link frames.
    pub sphere: Vec<crate::collision::CollisionSphere>,
}

impl Default for CollisionConfig {
    fn default() -> Self {
        Self {
            margin: 0.02,
            default_radius: 0.06,
            weight: 1e6,
            sphere: Vec::new(),
        }
    }
}

/// `[throw]`: the object leaves the tool point at `t_release` with the tool's
/// velocity and flies ballistically (no drag) to the plane z = `landing[2]`;
/// the point cost `w |l_xy − landing_xy|²` at the release knot
/// (docs/ofc-costs.md, "Throwing"). `[target]` is where the tool comes to
/// rest after the release (the follow-through), at T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrowConfig {
    /// The release time (s), strictly inside the horizon.
    pub t_release: f64,
    /// The landing point (m, base frame); its z is the landing plane's height.
    pub landing: [f64; 3],
    /// The weight w (1/m²). Default: `[weights] w_p`, the target's.
    #[serde(default)]
    pub weight: Option<f64>,
    /// How far from `landing` the planned flight may land and still count as
    /// a hit of the spot (m). Default 0.03.
    #[serde(default = "default_throw_tolerance")]
    pub tolerance: f64,
}

fn default_throw_tolerance() -> f64 {
    0.03
}

/// One `[[via]]` entry: the tool at `position` (or in `pose`) at time `t`, a
/// point cost `w |r(q_k) − r_via|² [+ w_o |log(R_viaᵀ R(q_k))|²]` at the knot
/// k = round(t / dt) (docs/ofc-costs.md, "Via points").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViaConfig {
    /// When (s), strictly inside the horizon (0 < t < T, at least one knot
    /// from either end).
    pub t: f64,
    /// Tool position in the base frame (m); or give `pose`.
    #[serde(default)]
    pub position: Option<[f64; 3]>,
    /// Homogeneous tool pose in the base frame (rows), as `[target] pose`.
    #[serde(default)]
    pub pose: Option<[[f64; 4]; 4]>,
    /// The orientation weight w_o of a `pose` (1/rad²). Default: `[weights]
    /// w_o`, the target's.
    #[serde(default)]
    pub orientation_weight: Option<f64>,
    /// The weight w (1/m²). Default: `[weights] w_p`, the target's.
    #[serde(default)]
    pub weight: Option<f64>,
    /// How far from the point the plan may pass and still count as passing
    /// it (m). Default: `[target] tolerance`. A converged plan farther away is
    /// reported (`ofc solve` exits 3 unless `--allow-far`), as for the target.
    /// Given here, under `[limits] mode = "hard"`, it is also a constraint:
    /// |r(q_k) − r_via| ≤ tolerance.
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// The tool's linear velocity at `t` (m/s, base frame): a hit on the way,
    /// `w_v,via |Jₚ(q_k) q̇_k − v_via|²`, after which the arm brakes to rest
    /// at `[target]` by T (docs/ofc-costs.md, "Hitting"). Default none.
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
    /// Its weight (s²/m²). Default: `[weights] w_hit`.
    #[serde(default)]
    pub velocity_weight: Option<f64>,
}

/// `[noise]`: `u_j (1 + σ_j ξ_j) + a_j η_j` on every control (ilqg::ControlNoise).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseConfig {
    /// σ_j per joint: the relative torque error (0.1: 10 %).
    pub control_dependent: Vec<f64>,
    /// a_j per joint (N m); default none.
    #[serde(default)]
    pub additive: Option<Vec<f64>>,
    /// Where the solve starts. Default `"plan"`.
    #[serde(default)]
    pub start: NoiseStart,
}

/// `[noise] start`: where a task with noise terms starts its solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseStart {
    /// Solve the task without noise from `[solver] initial_guess`, then refine
    /// that plan with the noise terms (a continuation; iterations and times add
    /// up). Default: on the WAM7's Table III targets it ended at a lower
    /// expected cost than the direct solve in every case measured (σ = 0.1 and
    /// 0.2), where the direct solve once stopped at 338.8 against 186.4
    /// (docs/performance.md).
    #[default]
    Plan,
    /// Solve with the noise terms from `[solver] initial_guess` directly.
    InitialGuess,
}
