//! # experiments
//!
//! TOML-configured experiments that regenerate the paper's Tables II–IV and its
//! figure-level claims ([`Experiment`], [`run`], [`run_all`]), the policy file
//! format ([`PolicyFile`], `ofc-policy/2`), and the `ofc` command-line tool
//! (`src/bin/ofc/`). Also the model check of a URDF arm ([`check_model`], from
//! `ofc-costs`):
//!
//! ```
//! let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/wam4.urdf");
//! let report = experiments::check_model(urdf, "tool", &[0.0, -0.89, 0.0, 2.0], &[("center", [0.55, 0.0, 0.25])])?;
//! assert!(report.contains("0.7267"));
//! # Ok::<(), wam_model::ModelError>(())
//! ```

mod bench;
pub mod check;
mod config;
pub mod console;
mod error;
pub mod figures;
pub mod library;
pub mod measures;
pub mod mpc;
pub mod output;
mod report;
mod runners;
pub mod suite;

pub use bench::{
    bench_table, crocoddyl_costs, dense_library, library_table, mpc_tick, reference_table,
    run_bench, warm_iteration, BenchRow, DENSE_LIBRARY_SPACING, LIBRARY_BUDGET_S,
    LIBRARY_CANDIDATES, REFERENCE_TOLERANCE,
};
pub use config::{
    check_trials, read_plant, ComplianceConfig, ComputationConfig, Experiment, ExperimentConfig,
    Kind, MinJerkConfig, PlantRef, ReachingConfig, RobustnessConfig, SteepnessConfig, TaskRef,
    MAX_TRIALS,
};
pub use error::{ExperimentError, EXIT_BROKEN_PIPE, EXIT_ERROR, EXIT_UNFIT};
pub use ofc_costs::{check_against, planning_model, policy_file};
pub use ofc_policy::{PolicyFile, FORMAT as POLICY_FORMAT};
pub use output::{refuse_existing, write_new, write_new_bytes, Outputs};
pub use report::{experiment_files, run_all};
pub use runners::{mean_std, output_files, run, run_policy, run_trials, Section};

pub use ofc_costs::check_model;
