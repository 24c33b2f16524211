//! # plant-sim
//!
//! The robot the controllers run on, when there is no WAM at hand: a plant at a
//! fixed control rate (500 Hz by default) whose physics deliberately differ from the
//! planning model — friction off by chosen factors, stiction the model ignores, link
//! mass and inertia errors, reflected rotor inertia, a payload — with quantised,
//! noisy sensors and noisy, saturating, optionally delayed actuators. Each trial
//! draws its perturbations from a seeded generator ([`Plant::sample`]).
//!
//! Controllers: the OFC law of the paper's eq. 7–8 ([`OfcController`]), its open
//! loop ([`OpenLoopController`]), and minimum-jerk tracking by PD (eq. 16) or
//! inverse-dynamics feedforward + PD (eq. 17) ([`MinJerkPd`]), behind one
//! trait ([`Controller`]; the re-planning controller, `ofc_costs::MpcController`,
//! runs on the plant through it too). An episode is
//! hold (gravity compensation at q0) – reach – hold (gravity compensation at the
//! final posture) ([`run_episode`]); [`Episode`] measures what the paper reports.
//!
//! ```
//! use plant_sim::{run_episode, MinJerk, MinJerkPd, Plant, PlantConfig};
//! use wam_model::Model;
//! let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/wam4.urdf");
//! let model = Model::from_urdf_file(urdf, None, "tool")?;
//! let cfg = PlantConfig::default();
//! let mut plant = Plant::sample(&model, &cfg, 7);
//! let q0 = vec![0.0, -0.89, 0.0, 2.0];
//! let traj = MinJerk { q0: q0.clone(), qf: vec![0.0, 0.43, 0.0, 1.96], duration: 1.6, dt: 0.002 };
//! let mut pd = MinJerkPd::pd(traj, vec![2000.0; 4], vec![500.0; 4], model.tau_max.clone());
//! let ep = run_episode(&model, &mut plant, &mut pd, &q0, cfg.phases(800));
//! assert!(ep.final_error_mm([0.55, 0.0, 0.25]) < 50.0);
//! # Ok::<(), wam_model::ModelError>(())
//! ```

mod config;
mod controllers;
mod episode;
mod intervention;
mod minjerk;
mod plant;
mod rng;

pub use config::{
    Obstacle, PlantConfig, PlantError, PlantIntegrator, MAX_HOLD_S, MAX_PLANT_SUBSTEPS,
};
pub use controllers::{
    largest_velocity_gain, max_diagonal_gains, Controller, MinJerkPd, OfcController,
    OpenLoopController,
};
pub use episode::{run_episode, run_trial, steps_in, Episode, Phases, MAX_TRIALS, REST_WINDOW_S};
pub use intervention::{intervention_split, InterventionSplit};
pub use minjerk::MinJerk;
pub use plant::Plant;
pub use rng::Rng;
