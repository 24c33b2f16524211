//! Experiment files (`configs/experiments/*.toml`), strictly parsed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::ExperimentError;

/// What an experiment measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Tables II and III: ILQG reaches on the plant, error and energy.
    Reaching,
    /// Table IV: reaches with orientation targets.
    Orientation,
    /// Fig. 6: minimum-jerk conditions (a)–(d) against ILQG.
    MinJerk,
    /// Fig. 5: the plan, the executed trials and the feedback gains.
    Gains,
    /// Fig. 4: with and without the barrier terms.
    Barriers,
    /// Fig. 7: contact with an obstacle on the path.
    Compliance,
    /// Sec. IV-C: iterations and time; coarse to fine; finite differences.
    Computation,
    /// The minimum-intervention principle, OFC vs PD.
    Intervention,
    /// Fig. 3: the friction steepness s under the explicit and the implicit step.
    Steepness,
    /// Robustness beyond the paper: the fixed policy, the stochastic terms,
    /// MPC and FF+PD on plants further from the model.
    Robustness,
    /// MPC at rest: the reach's end and a receding hold after it on a plant
    /// heavier than the model (its `[robustness]` plants and MPC settings).
    Rest,
    /// Beyond reaching (Sec. V's outlook): via-point tasks, the distance at
    /// each point on the plan and on the plant, and the tool path.
    Via,
    /// Beyond reaching: hitting, the tool velocity at T on the plan and on
    /// the plant.
    Hit,
    /// Beyond reaching: throwing, the ballistic landing from the release state
    /// on the plan and on the plant.
    Throw,
    /// Beyond reaching: a reach around obstacles, the clearance on the plan
    /// and on the plant.
    Obstacle,
}

/// One task of an experiment, with the paper's figures for it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskRef {
    /// Row label (e.g. "t_center").
    pub name: String,
    /// The task file, relative to the experiment file.
    pub file: PathBuf,
    /// The paper's values for this row (labelled reference values, not computed).
    #[serde(default)]
    pub paper: BTreeMap<String, f64>,
    /// Overrides the task's `[solver] substeps` for this row (the same task
    /// integrated in more steps per knot, docs/ofc-costs.md).
    #[serde(default)]
    pub substeps: Option<usize>,
    /// Overrides the task's `[solver] integrator` for this row (e.g. the
    /// paper's explicit `"euler"` beside the default implicit step). Its solver
    /// settings are the task defaults for that integrator unless the task file
    /// gives a `[solver.settings]` table.
    #[serde(default)]
    pub integrator: Option<ofc_costs::Integrator>,
    /// Overrides the task's `[limits] mode` for this row (`"hard"` beside the
    /// paper's barriers).
    #[serde(default)]
    pub limits: Option<ofc_costs::LimitsMode>,
}

/// `[min_jerk]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MinJerkConfig {
    /// Factory P (paper: 2000).
    pub factory_p: f64,
    /// Factory D (paper: 500).
    pub factory_d: f64,
    /// D of the sampled-stable high-gain variant (docs/plant-sim.md).
    pub stable_d: f64,
}

impl Default for MinJerkConfig {
    fn default() -> Self {
        Self {
            factory_p: 2000.0,
            factory_d: 500.0,
            stable_d: 40.0,
        }
    }
}

/// `[compliance]`: the balloon, placed half way along the two routes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComplianceConfig {
    /// Extra radius beyond half the distance between the routes at T/2 (m).
    pub margin: f64,
    /// Contact stiffness (N/m).
    pub stiffness: f64,
    /// Contact damping (N s/m).
    pub damping: f64,
}

impl Default for ComplianceConfig {
    fn default() -> Self {
        Self {
            margin: 0.03,
            stiffness: 2000.0,
            damping: 20.0,
        }
    }
}

/// `[reaching]`: the spread of a row of Tables II–IV under starts that differ
/// at rounding level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReachingConfig {
    /// Solves of each row from its initial guess with every control moved by
    /// ε·s·ξ (s the largest |control| of the guess, ξ uniform in [−1, 1), a
    /// fixed seed per start), each run on the plant like the row: how much of
    /// a row's iterations, cost and plant error is the problem's and how much
    /// the draw of rounding. 0 (default): none; at most 20.
    pub perturbed_starts: usize,
    /// ε, relative to the largest control. Default 1e-12 (a few thousand
    /// units in the last place: what another but equally accurate arithmetic
    /// changes). In (0, 1e-3].
    pub perturbation: f64,
}

impl Default for ReachingConfig {
    fn default() -> Self {
        Self {
            perturbed_starts: 0,
            perturbation: 1e-12,
        }
    }
}

/// `[computation]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComputationConfig {
    /// Coarse steps for coarse-to-fine (paper: 160 at dt = 0.01).
    pub coarse_steps: usize,
    /// Iteration cap of the finite-difference solves (they are slow by design).
    pub fd_max_iterations: usize,
    /// Cold solves per integrator for the time per iteration of the default
    /// (implicit) step against the paper's explicit one, taken in turns; the
    /// table shows the fastest (wall times on a shared machine vary by
    /// ±15 %). At least 1.
    pub iteration_repeats: usize,
}

impl Default for ComputationConfig {
    fn default() -> Self {
        Self {
            coarse_steps: 160,
            fd_max_iterations: 40,
            iteration_repeats: 3,
        }
    }
}

/// `[steepness]`: Fig. 3's friction steepnesses and integrators.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteepnessConfig {
    /// The arctan steepnesses s (s/rad). Default 20, 50, 200 (the paper's
    /// Fig. 3 shows 20 and 200).
    pub values: Vec<f64>,
    /// The integrators. Default the paper's explicit Euler and the implicit step.
    pub integrators: Vec<ofc_costs::Integrator>,
}

impl Default for SteepnessConfig {
    fn default() -> Self {
        Self {
            values: vec![20.0, 50.0, 200.0],
            integrators: vec![
                ofc_costs::Integrator::Euler,
                ofc_costs::Integrator::ImplicitEuler,
            ],
        }
    }
}

/// An experiment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Short name (file stem of outputs), e.g. "table2".
    pub name: String,
    /// Section title in the report.
    pub title: String,
    /// What it measures.
    pub kind: Kind,
    /// The tasks (rows).
    pub tasks: Vec<TaskRef>,
    /// Plant TOML, relative to the experiment file (default: the default plant).
    #[serde(default)]
    pub plant: Option<PathBuf>,
    /// Trials per row. Default 10.
    #[serde(default = "default_trials")]
    pub trials: usize,
    /// Seed of trial 1 (trial i uses seed + i − 1). Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Notes printed under the table (where and why we differ).
    #[serde(default)]
    pub notes: Vec<String>,
    /// Paper values of the experiment as a whole (e.g. Fig. 6's energy ratio).
    #[serde(default)]
    pub paper: BTreeMap<String, f64>,
    /// Fig. 6 settings.
    #[serde(default)]
    pub min_jerk: MinJerkConfig,
    /// Fig. 7 settings.
    #[serde(default)]
    pub compliance: ComplianceConfig,
    /// Tables II–IV settings.
    #[serde(default)]
    pub reaching: ReachingConfig,
    /// Sec. IV-C settings.
    #[serde(default)]
    pub computation: ComputationConfig,
    /// Fig. 3 settings.
    #[serde(default)]
    pub steepness: SteepnessConfig,
    /// Robustness settings.
    #[serde(default)]
    pub robustness: RobustnessConfig,
}

/// `[robustness]`: the plants and the two levers beyond the paper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustnessConfig {
    /// The plants (columns), by label and file relative to the experiment.
    pub plants: Vec<PlantRef>,
    /// σ of the control-dependent noise of the stochastic-terms row, the same
    /// for every joint (relative torque error). Default 0.1.
    pub control_noise: f64,
    /// The re-planning of the MPC row.
    pub mpc: ofc_costs::MpcSettings,
}

impl Default for RobustnessConfig {
    fn default() -> Self {
        Self {
            plants: vec![],
            control_noise: 0.1,
            mpc: ofc_costs::MpcSettings::default(),
        }
    }
}

/// A plant of the robustness table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantRef {
    /// Column label.
    pub name: String,
    /// The plant file, relative to the experiment file.
    pub file: PathBuf,
}

fn default_trials() -> usize {
    10
}
fn default_seed() -> u64 {
    1
}

/// A loaded experiment: its config, where it lives, tasks and plant resolved.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// The config.
    pub config: ExperimentConfig,
    /// The file.
    pub path: PathBuf,
    /// The tasks, validated.
    pub tasks: Vec<(TaskRef, ofc_costs::Task)>,
    /// The plant.
    pub plant: plant_sim::PlantConfig,
    /// The robustness experiment's plants, loaded.
    pub plants: Vec<(String, plant_sim::PlantConfig)>,
}

pub use plant_sim::MAX_TRIALS;

/// A command's `--trials N`: between 1 and [`MAX_TRIALS`].
pub fn check_trials(n: usize) -> Result<(), ExperimentError> {
    if (1..=MAX_TRIALS).contains(&n) {
        Ok(())
    } else {
        Err(ExperimentError::Invalid {
            what: "--trials".into(),
            message: format!("{n} must be between 1 and {MAX_TRIALS}"),
        })
    }
}

/// A command's `--plant FILE`, read and validated; the default plant without
/// one.
pub fn read_plant(path: Option<&Path>) -> Result<plant_sim::PlantConfig, ExperimentError> {
    let Some(f) = path else {
        return Ok(plant_sim::PlantConfig::default());
    };
    let c: plant_sim::PlantConfig = ofc_costs::read_toml(f)?;
    c.validate()?;
    Ok(c)
}

impl Experiment {
    /// Reads and validates an experiment file and everything it names.
    pub fn load(path: &Path) -> Result<Self, ExperimentError> {
        let config: ExperimentConfig = ofc_costs::read_toml(path)?;
        let bad = |key: &str, message: String| ExperimentError::Invalid {
            what: format!("{}: {key}", path.display()),
            message,
        };
        if !crate::output::is_file_name_safe(&config.name) {
            return Err(bad(
                "name",
                format!(
                    "{:?} must be a file name: letters, digits, '-', '_' or '.', not first (it names the experiment's outputs)",
                    config.name
                ),
            ));
        }
        if config.tasks.is_empty() {
            return Err(bad("tasks", "at least one task is needed".into()));
        }
        if !(1..=MAX_TRIALS).contains(&config.trials) {
            return Err(bad(
                "trials",
                format!("{} must be between 1 and {MAX_TRIALS}", config.trials),
            ));
        }
        let cc = &config.computation;
        if !(1..=20).contains(&cc.iteration_repeats) {
            return Err(bad(
                "computation.iteration_repeats",
                format!("{} must be between 1 and 20", cc.iteration_repeats),
            ));
        }
        let rc = &config.reaching;
        if rc.perturbed_starts > 20 {
            return Err(bad(
                "reaching.perturbed_starts",
                format!("{} must be between 0 and 20", rc.perturbed_starts),
            ));
        }
        if !(rc.perturbation > 0.0 && rc.perturbation <= 1e-3) {
            return Err(bad(
                "reaching.perturbation",
                format!("{} must be in (0, 1e-3]", rc.perturbation),
            ));
        }
        let mut rows = std::collections::BTreeMap::new();
        for t in &config.tasks {
            if let Some(other) = rows.insert(crate::output::slug(&t.name), &t.name) {
                return Err(bad(
                    "tasks.name",
                    format!(
                        "{:?} and {other:?} name the same output files: give the rows distinct names",
                        t.name
                    ),
                ));
            }
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut tasks = vec![];
        for t in &config.tasks {
            let mut task = ofc_costs::Task::from_toml_file(dir.join(&t.file))?;
            if let Some(m) = t.substeps {
                task = task.variant(|c| c.solver.substeps = m)?;
            }
            if let Some(i) = t.integrator {
                task = task.variant(|c| c.solver.integrator = i)?;
            }
            if let Some(m) = t.limits {
                task = task.variant(|c| c.limits.mode = m)?;
            }
            tasks.push((t.clone(), task));
        }
        let plant = match &config.plant {
            None => plant_sim::PlantConfig::default(),
            Some(p) => {
                let pp = dir.join(p);
                let c: plant_sim::PlantConfig = ofc_costs::read_toml(&pp)?;
                c.validate()?;
                c
            }
        };
        for (t, task) in &tasks {
            plant.at_period(task.dt).map_err(|e| {
                bad(
                    "plant",
                    format!("{e} (task {:?} has dt = {} s)", t.name, task.dt),
                )
            })?;
        }
        let mut plants = vec![];
        for p in &config.robustness.plants {
            let c: plant_sim::PlantConfig = ofc_costs::read_toml(&dir.join(&p.file))?;
            c.validate()?;
            for (t, task) in &tasks {
                c.at_period(task.dt)
                    .and_then(|c| c.validate_for(task.nq()))
                    .map_err(|e| {
                        bad(
                            "robustness.plants",
                            format!("{}: {e} (task {:?})", p.file.display(), t.name),
                        )
                    })?;
            }
            plants.push((p.name.clone(), c));
        }
        // A beyond-reaching kind measures what its tasks are for: each must
        // have it (a task without it is an error here, not a runner's panic).
        let needs = match config.kind {
            Kind::Via => Some(("[[via]] points", "via")),
            Kind::Hit => Some(("a [target] velocity or a [[via]] velocity", "hit")),
            Kind::Throw => Some(("a [throw]", "throw")),
            Kind::Obstacle => Some(("[[obstacle]] spheres", "obstacle")),
            _ => None,
        };
        if let Some((what, kind)) = needs {
            for (t, task) in &tasks {
                let has = match config.kind {
                    Kind::Via => !task.via_points.is_empty(),
                    Kind::Hit => crate::measures::hits(task),
                    Kind::Throw => task.throw().is_some(),
                    _ => task.collisions.is_some(),
                };
                if !has {
                    return Err(bad(
                        "tasks.file",
                        format!(
                            "{}: kind = {kind:?} needs tasks with {what}, and task {:?} has none",
                            t.file.display(),
                            t.name
                        ),
                    ));
                }
            }
        }
        if matches!(config.kind, Kind::Robustness | Kind::Rest) && plants.is_empty() {
            return Err(bad(
                "robustness.plants",
                "at least one plant is needed".into(),
            ));
        }
        Ok(Self {
            config,
            path: path.to_path_buf(),
            tasks,
            plant,
            plants,
        })
    }
}
