//! A reaching task from TOML: robot, start, target, horizon, weights, limits and
//! solver choices, strictly parsed (unknown keys are errors) and validated with
//! errors that name the key and the value. The schema is in `config`, its
//! validation in `validate`, the stability of the task's integration in
//! `stability`, the report of a solved task in `report`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ilqg::{
    ConstrainedProblem, ConstrainedSolver, Observer, PrimalDualSolver, Problem, Settings, Solver,
    StateBox,
};
use serde::{Deserialize, Serialize};
use wam_model::{Data, Model};

use crate::arm::ArmDynamics;
use crate::collision::TaskConstraints;
use crate::cost::ReachingCost;
use crate::terms::{
    LimitBarrier, SoftStartStop, SquaredNorm, TargetOrientation, TargetPosition, TargetVelocity,
};

mod coarse;
mod config;
mod error;
mod issues;
mod outlook;
mod policy_file;
mod report;
mod stability;
mod validate;

pub use config::{
    task_settings, CollisionConfig, ConstrainedSolverKind, HorizonConfig, InitialGuess,
    LimitsConfig, LimitsMode, NoiseConfig, NoiseStart, ObstacleConfig, RobotConfig, SolverConfig,
    StartConfig, TargetConfig, TaskConfig, ThrowConfig, ViaConfig, Weights, COARSE_FACTOR,
    MIN_COARSE_STEPS,
};
use error::invalid;
pub use error::{parse_toml, read_toml, TaskError};
pub use policy_file::{check_against, planning_model, policy_file};
pub use report::{
    Clearance, CoarseStage, HitError, LimitKind, LimitViolation, PlanIssue, ReachResult, ThrowError,
};
pub use validate::reach_of;

/// The most integrator sub-steps per knot a task may ask for (`[solver]
/// substeps`).
pub const MAX_SUBSTEPS: usize = 64;

/// The most knots a task may have (`[horizon] steps`): 40 s at 500 Hz. The
/// solver's buffers grow with K (≈ 6 kB per knot for a 7-joint arm).
pub const MAX_STEPS: usize = 20_000;

/// The shortest and the longest knot period dt = T/K a task may have (s).
pub const DT_RANGE: (f64, f64) = (1e-5, 1.0);

/// The largest cost weight (`[weights]`): beyond it the cost's squares leave
/// the range in which the solver's tolerances mean anything.
pub const MAX_WEIGHT: f64 = 1e12;

/// The most `[[via]]` points a task may have (each is one knot's point cost).
pub const MAX_VIA_POINTS: usize = 100;

/// The fastest hit `[target] velocity` may ask for (m/s): beyond what an
/// arm's tool reaches (the WAM's is about 3 m/s at its joint speed caps).
pub const MAX_HIT_SPEED: f64 = 10.0;

/// The fastest release a `[throw]` is validated against (m/s): a landing that
/// no flight from the arm's reach at this speed reaches is refused.
pub const MAX_THROW_SPEED: f64 = 10.0;

/// The most `[[obstacle]]`s a task may have.
pub const MAX_OBSTACLES: usize = 100;

/// The most `[[collision.sphere]]`s a task may have.
pub const MAX_COLLISION_SPHERES: usize = 200;

/// The largest task, plant or experiment file read (bytes).
pub const MAX_CONFIG_BYTES: u64 = 1024 * 1024;

/// The paper's joint-velocity cap used where no velocity limit is configured
/// (rad/s); see docs/ofc-costs.md.
pub const DEFAULT_VELOCITY_CAP: f64 = 3.0;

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
    /// The URDF the model was built from, verbatim (for self-contained
    /// policy files).
    pub urdf_xml: Arc<str>,
    /// The via points (`[[via]]`), in time order, at their knots.
    pub via_points: Vec<ViaPoint>,
    /// The throw (`[throw]`), if the task throws.
    pub throw: Option<Throw>,
    /// The obstacles and the arm's collision spheres (`[[obstacle]]`,
    /// `[collision]`), if there are obstacles.
    pub collisions: Option<crate::collision::Collisions>,
}

/// A validated throw: the object leaves the tool at knot `knot` and should
/// land on `landing` (docs/ofc-costs.md, "Throwing").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Throw {
    /// The release knot k_r = round(t_release / dt), 1 ≤ k_r ≤ K − 1.
    pub knot: usize,
    /// The landing point aimed at (m); its z is the landing plane's height.
    pub landing: [f64; 3],
    /// w (1/m²).
    pub weight: f64,
    /// The distance (m) within which the planned flight counts as landing there.
    pub tolerance: f64,
    /// g (m/s²) along −z of the base frame, the robot's.
    pub gravity: f64,
}

/// A validated via point: the tool at `position` at knot `knot`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViaPoint {
    /// The knot k = round(t / dt), 1 ≤ k ≤ K − 1.
    pub knot: usize,
    /// r_via (m).
    pub position: [f64; 3],
    /// R_via, for a `[[via]] pose`.
    pub rotation: Option<wam_model::spatial::Mat3>,
    /// w (1/m²).
    pub weight: f64,
    /// w_o (1/rad²), for a pose.
    pub orientation_weight: f64,
    /// The distance (m) within which the plan counts as passing it.
    pub tolerance: f64,
    /// Whether the tolerance was given (`[[via]] tolerance`): under hard
    /// limits it is then a constraint, |r(q_k) − r_via| ≤ tolerance.
    pub hard: bool,
    /// v_via (m/s), for a `[[via]] velocity`: a hit on the way.
    pub velocity: Option<[f64; 3]>,
    /// Its weight (s²/m²).
    pub velocity_weight: f64,
}

impl Task {
    /// Reads and validates a task file (paths inside are relative to it).
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, TaskError> {
        let path = path.as_ref();
        let dir = path.parent().unwrap_or(Path::new("."));
        let config: TaskConfig = read_toml(path)?;
        Self::from_config(config, dir)
    }

    /// Parses and validates TOML text; relative paths resolve against `dir`.
    pub fn from_toml_str(text: &str, dir: &Path) -> Result<Self, TaskError> {
        let config: TaskConfig = parse_toml(text, "<string>")?;
        Self::from_config(config, dir)
    }

    /// This task with its configuration changed by `edit` (another target, horizon,
    /// derivatives, solver settings…), validated like a task file. The URDF stays
    /// the one this task loaded (its text, not read from disk again).
    pub fn variant(&self, edit: impl FnOnce(&mut TaskConfig)) -> Result<Self, TaskError> {
        let mut config = self.config.clone();
        edit(&mut config);
        config.robot.urdf = self.urdf_path.clone();
        Self::from_parts(config, self.urdf_path.clone(), self.urdf_xml.clone())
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
        let hit = self.config.target.velocity;
        c.target_velocity = hit.map(|v| TargetVelocity {
            weight: w.w_hit,
            velocity: v,
        });
        // A hit ends at speed: no stopping condition at T.
        c.final_velocity = SquaredNorm {
            weight: if hit.is_some() { 0.0 } else { w.w_v },
        };
        c.energy = SquaredNorm { weight: w.w_e };
        let (pm, vm) = (
            self.config.limits.position_margin,
            self.config.limits.velocity_margin,
        );
        // Hard limits are constraints (`Task::hard_limits`), not barriers.
        let barriers = self.config.limits.mode == LimitsMode::Paper;
        c.position_barrier = LimitBarrier {
            weight: if barriers { w.w_pb } else { 0.0 },
            lower: l.q_min.iter().map(|v| v + pm).collect(),
            upper: l.q_max.iter().map(|v| v - pm).collect(),
        };
        c.velocity_barrier = LimitBarrier {
            weight: if barriers { w.w_vb } else { 0.0 },
            lower: l.qd_max.iter().map(|v| -(v - vm)).collect(),
            upper: l.qd_max.iter().map(|v| v - vm).collect(),
        };
        c.soft_start_stop = SoftStartStop {
            k_s: w.k_s,
            horizon: self.steps,
            scale: w.w_soft,
            stop: hit.is_none(),
        };
        c.final_knot_in_running_sum = self.config.solver.final_knot_in_running_sum;
        c.via_points = self
            .via_points
            .iter()
            .filter(|v| {
                v.weight > 0.0
                    || (v.rotation.is_some() && v.orientation_weight > 0.0)
                    || (v.velocity.is_some() && v.velocity_weight > 0.0)
            })
            .map(|v| crate::cost::ViaTerm {
                knot: v.knot,
                position: TargetPosition {
                    weight: v.weight,
                    target: v.position,
                },
                orientation: (v.rotation)
                    .filter(|_| v.orientation_weight > 0.0)
                    .map(|rotation| TargetOrientation {
                        weight: v.orientation_weight,
                        rotation,
                    }),
                velocity: (v.velocity)
                    .filter(|_| v.velocity_weight > 0.0)
                    .map(|velocity| TargetVelocity {
                        weight: v.velocity_weight,
                        velocity,
                    }),
            })
            .collect();
        // Obstacles are constraints under hard limits, a barrier otherwise.
        c.obstacle_barrier = match (&self.collisions, barriers) {
            (Some(col), true) if self.config.collision.weight > 0.0 => {
                Some(crate::collision::ObstacleBarrier {
                    weight: self.config.collision.weight,
                    collisions: col.clone(),
                })
            }
            _ => None,
        };
        c.throw = self
            .throw
            .as_ref()
            .filter(|t| t.weight > 0.0)
            .map(|t| crate::cost::ThrowTerm {
                knot: t.knot,
                landing: crate::throw::ThrowLanding {
                    weight: t.weight,
                    target: t.landing,
                    gravity: t.gravity,
                },
            });
        c
    }

    /// The `ilqg` problem: dynamics, cost, x0, K and the torque bounds ±u_max.
    pub fn problem(&self) -> Problem<ArmDynamics, ReachingCost> {
        let u_max = self.limits.u_max.clone();
        let p = Problem::new(self.dynamics(), self.cost(), self.x0(), self.steps)
            .and_then(|p| p.with_control_bounds(u_max.iter().map(|v| -v).collect(), u_max))
            .expect("validated task");
        match self.control_noise() {
            Some(noise) => p.with_noise(noise).expect("validated noise"),
            None => p,
        }
    }

    /// The `[noise]` of the task as ilqg's noise model.
    pub fn control_noise(&self) -> Option<ilqg::ControlNoise> {
        self.config.noise.as_ref().map(|n| ilqg::ControlNoise {
            control_dependent: n.control_dependent.clone(),
            additive: n.additive.clone().unwrap_or_else(|| vec![0.0; self.nq()]),
        })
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

    /// With `[limits] mode = "hard"`: the box q_min + margin ≤ q ≤ q_max −
    /// margin, |q̇| ≤ q̇_max − velocity_margin on the state, from knot 1.
    pub fn hard_limits(&self) -> Option<StateBox> {
        let lc = &self.config.limits;
        if lc.mode != LimitsMode::Hard {
            return None;
        }
        let (n, l) = (self.nq(), &self.limits);
        let indices: Vec<usize> = (0..2 * n).collect();
        let lower: Vec<f64> = (0..n)
            .map(|i| l.q_min[i] + lc.margin)
            .chain((0..n).map(|i| -(l.qd_max[i] - lc.velocity_margin)))
            .collect();
        let upper: Vec<f64> = (0..n)
            .map(|i| l.q_max[i] - lc.margin)
            .chain((0..n).map(|i| l.qd_max[i] - lc.velocity_margin))
            .collect();
        Some(StateBox::new(2 * n, &indices, &lower, &upper).expect("validated limits"))
    }

    /// The constrained problem of `[limits] mode = "hard"` ([`Self::problem`]
    /// subject to [`Self::hard_limits`]).
    pub fn constrained_problem(
        &self,
    ) -> Option<ConstrainedProblem<ArmDynamics, ReachingCost, TaskConstraints>> {
        self.constrained(true)
    }

    /// [`Self::constrained_problem`], with or without the via points' hard
    /// tolerances (a re-plan keeps them as costs: its knots are not the
    /// task's).
    pub(crate) fn constrained(
        &self,
        with_via: bool,
    ) -> Option<ConstrainedProblem<ArmDynamics, ReachingCost, TaskConstraints>> {
        let points: Vec<_> = (self.via_points.iter())
            .filter(|v| v.hard && with_via)
            .map(|v| (v.knot, v.position, v.tolerance))
            .collect();
        self.hard_limits().map(|limits| {
            let constraints = TaskConstraints {
                limits,
                collisions: self.collisions.clone(),
                via: (!points.is_empty()).then(|| crate::collision::ViaConstraints {
                    model: self.model.clone(),
                    points,
                }),
            };
            ConstrainedProblem::new(self.problem(), constraints)
        })
    }

    /// Which solver runs, under which limit mode and stopping rule, in one
    /// line (what `ofc solve` prints above its iteration table).
    pub fn solver_description(&self) -> String {
        let s = &self.settings;
        let stopping = match s.stopping {
            ilqg::Stopping::Kkt => format!(
                "the KKT conditions (model decrease ≤ {:e} of the cost{})",
                s.tol_stationarity,
                match (self.config.limits.mode, self.config.solver.constrained) {
                    (LimitsMode::Hard, ConstrainedSolverKind::PrimalDual) => format!(
                        ", violation ≤ {:e}, complementarity ≤ {:e}",
                        self.config.solver.primal_dual.tol_feasibility,
                        self.config.solver.primal_dual.tol_complementarity
                    ),
                    _ => String::new(),
                }
            ),
            ilqg::Stopping::CostChange => format!(
                "a relative cost change below {:e} (or a step below {:e})",
                s.tol_rel_cost, s.tol_step
            ),
        };
        match (self.config.limits.mode, self.config.solver.constrained) {
            (LimitsMode::Paper, _) => format!(
                "solver: iLQG with the paper's soft limit barriers (eq. 13–14, [limits] mode = \"paper\"); stops on {stopping}"
            ),
            (LimitsMode::Hard, ConstrainedSolverKind::PrimalDual) => format!(
                "solver: primal-dual augmented-Lagrangian iLQG, hard joint limits ([limits] mode = \"hard\"); stops on {stopping}; the cost column is the augmented Lagrangian, which jumps where the multipliers move"
            ),
            (LimitsMode::Hard, ConstrainedSolverKind::OuterLoop) => format!(
                "solver: iLQG inside an augmented-Lagrangian outer loop, hard joint limits ([limits] mode = \"hard\"); each inner solve stops on {stopping} and the table numbers it from 1 again; the outer loop stops when violations are within {:e}",
                self.config.solver.constraints.constraint_tolerance
            ),
        }
    }

    /// Whether [`Self::solve`] solves without the noise terms first and then
    /// refines that plan with them (`[noise] start = "plan"`).
    pub fn solves_in_two_stages(&self) -> bool {
        self.config
            .noise
            .as_ref()
            .is_some_and(|n| n.start == NoiseStart::Plan)
    }

    /// Solves the task from its initial guess and reports the result. With
    /// `[noise] start = "plan"` (the default for noise terms) the task is first
    /// solved without them and the plan refined with them: the result's
    /// iterations and timings count both solves, its cost history is the
    /// second's (the observer hears both, numbered from 1 each).
    ///
    /// With a coarse stage ([`TaskConfig::coarse_steps`]) the task is first
    /// solved at K_c knots (silently: the observer hears the refinement),
    /// and its policy, resampled to K and replayed closed loop from x0, is
    /// the refinement's initial guess; a screening of both bounds strategies
    /// ([`ilqg::BoundsStrategy::BestOfBoth`]) is then done at K_c only. The
    /// result's [`ReachResult::coarse`] says what the coarse stage took.
    pub fn solve(&self, observer: &mut dyn Observer) -> ReachResult {
        self.solve_with(None, observer)
    }

    /// [`Self::solve`] from another initial control sequence (K·n): a warm
    /// start from an [`crate::InitLibrary`]. With `[noise] start = "plan"`
    /// the plan without noise terms starts from it.
    ///
    /// # Panics
    /// If `guess` does not have K·n entries.
    pub fn solve_warm(&self, guess: &[f64], observer: &mut dyn Observer) -> ReachResult {
        assert_eq!(
            guess.len(),
            self.steps * self.nq(),
            "a guess of K·n controls"
        );
        if !self.solves_in_two_stages() {
            return self.solve_from(guess, observer).expect("validated inputs");
        }
        let plan = self
            .variant(|c| c.noise = None)
            .expect("the task without its noise is valid")
            .solve_from(guess, observer)
            .expect("validated inputs");
        let mut r = self
            .solve_from(plan.solution.u_nominal(), observer)
            .expect("validated inputs");
        r.solution.iterations += plan.solution.iterations;
        r.solution.timings += plan.solution.timings;
        r
    }

    /// Solves the constrained problem of `[limits] mode = "hard"` (`cp`, from
    /// [`Self::constrained_problem`], with whatever window, start or hold
    /// terms the caller set) from `guess` with the solver `[solver]
    /// constrained` names, leaving its final multipliers in `cp`.
    pub fn solve_constrained(
        &self,
        cp: &mut ConstrainedProblem<ArmDynamics, ReachingCost, TaskConstraints>,
        guess: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<ilqg::Solution, ilqg::ProblemError> {
        Ok(match self.config.solver.constrained {
            ConstrainedSolverKind::PrimalDual => {
                let mut solver = PrimalDualSolver::new(
                    cp,
                    self.settings.clone(),
                    self.config.solver.primal_dual.clone(),
                )?;
                solver.solve(cp, guess, observer)?.clone()
            }
            ConstrainedSolverKind::OuterLoop => {
                let mut solver = ConstrainedSolver::new(
                    cp,
                    self.settings.clone(),
                    self.config.solver.constraints.clone(),
                )?;
                solver.solve(cp, guess, observer)?.clone()
            }
        })
    }

    /// Solves the task from the given initial control sequence (K·n), e.g. from an
    /// [`crate::InitLibrary`] or a coarse solution: with iLQG, or with
    /// `[limits] mode = "hard"` with ilqg's augmented-Lagrangian solver (the
    /// gains are those of its final inner problem).
    pub fn solve_from(
        &self,
        guess: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<ReachResult, ilqg::ProblemError> {
        let problem = self.problem();
        let sol = match self.constrained_problem() {
            None => {
                let mut solver = Solver::new(&problem, self.settings.clone())?;
                solver.solve(&problem, guess, observer)?.clone()
            }
            Some(mut cp) => self.solve_constrained(&mut cp, guess, observer)?,
        };
        Ok(self.report(&problem, sol))
    }
}
