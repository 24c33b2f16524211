//! # ofc-costs
//!
//! The optimal-feedback-control reaching problem of Mitrovic et al. (ICRA 2010)
//! for any URDF arm: the cost terms of eq. 3 and 12–15 ([`terms`]), composed into
//! an `ilqg` [`Cost`](ilqg::Cost) ([`ReachingCost`]), the arm as an `ilqg` system
//! ([`ArmDynamics`]: x = (q, q̇), u = torques, eq. 11 with the friction of eq. 10,
//! analytic or finite-difference derivatives), and TOML tasks ([`Task`]): reaches,
//! via points, hits, throws ([`throw`]) and obstacles ([`collision`]).
//!
//! ```
//! use ofc_costs::Task;
//! let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs"));
//! let task = Task::from_toml_str(r#"
//!     [robot]
//!     urdf = "wam4.urdf"
//!     [start]
//!     q0 = [0.0, -0.89, 0.0, 2.0]
//!     [target]
//!     position = [0.55, 0.0, 0.25]
//!     [horizon]
//!     duration = 1.6
//!     steps = 160          # dt = 0.01 for a quick example
//! "#, dir)?;
//! let result = task.solve(&mut ());
//! assert!(result.converged());
//! assert!(result.error_mm < 5.0);
//! # Ok::<(), ofc_costs::TaskError>(())
//! ```

mod arm;
mod check_model;
pub mod collision;
mod cost;
mod library;
mod mpc;
pub mod orientation;
mod task;
pub mod terms;
pub mod throw;
mod via_term;

pub use arm::{Arm, ArmDynamics, ArmDynamicsWorkspace, ArmWorkspace, Derivatives, Integrator};
pub use check_model::check_model;
pub use cost::{CostBreakdown, HoldTerms, ReachingCost, ReachingCostWorkspace, ThrowTerm, ViaTerm};
pub use library::{
    build_library, retarget, solve_entry, BuildProgress, EntrySolve, InitLibrary, LibraryBuild,
    LibraryEntry, LibraryError, LibraryFingerprint, WarmStart, LIBRARY_FORMAT, MAX_LIBRARY_BYTES,
    MAX_LIBRARY_ENTRIES,
};
pub use mpc::{
    ticks_until_ready, with_hold, DisturbanceObserver, MpcController, MpcSettings, MpcStats,
    PlanSwitch, ReachMpc, DISTURBANCE_BOUND, MAX_LINE_SEARCH_STEPS,
};
pub use task::{
    check_against, parse_toml, planning_model, policy_file, reach_of, read_toml, task_settings,
    Clearance, CoarseStage, CollisionConfig, ConstrainedSolverKind, HitError, HorizonConfig,
    InitialGuess, LimitKind, LimitViolation, Limits, LimitsConfig, LimitsMode, NoiseConfig,
    NoiseStart, ObstacleConfig, PlanIssue, ReachResult, RobotConfig, SolverConfig, StartConfig,
    TargetConfig, Task, TaskConfig, TaskError, Throw, ThrowConfig, ThrowError, ViaConfig, ViaPoint,
    Weights, COARSE_FACTOR, DEFAULT_VELOCITY_CAP, DT_RANGE, MAX_COLLISION_SPHERES,
    MAX_CONFIG_BYTES, MAX_HIT_SPEED, MAX_OBSTACLES, MAX_STEPS, MAX_SUBSTEPS, MAX_THROW_SPEED,
    MAX_VIA_POINTS, MAX_WEIGHT, MIN_COARSE_STEPS,
};
