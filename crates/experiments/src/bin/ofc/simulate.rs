//! `ofc simulate`: a policy file on the simulated plant, trial by trial
//! (streamed: a million trials keep one episode at a time).

use std::path::PathBuf;
use std::time::Instant;

use experiments::console::{note, num, warn};
use experiments::{ExperimentError, Outputs, PolicyFile};
use plant_sim::{Episode, OfcController, Plant};

use crate::say;
use experiments::measures::TaskMeasures;

/// `ofc simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// The policy file (ofc-policy/2 carries its planning model; ofc-policy/1
    /// needs --task).
    policy: PathBuf,
    /// The task it was solved for: every field that must agree is checked
    /// (default: the policy's own planning model, start and target).
    #[arg(long)]
    task: Option<PathBuf>,
    /// Plant file (TOML); default: the default plant.
    #[arg(long)]
    plant: Option<PathBuf>,
    /// Number of seeded trials (1 to 100 000).
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also draw the executed trials (the first 20) against the plan, joint by
    /// joint (with `--task` of via points, a hit, a throw or obstacles, the
    /// tool path too), into this SVG file.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Also write every trial's figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overwrite existing output files (regular files only).
    #[arg(long)]
    force: bool,
}

/// Episodes kept for the figure.
const PLOTTED_TRIALS: usize = 20;

/// One trial's figures.
#[derive(serde::Serialize)]
struct Trial {
    trial: usize,
    seed: u64,
    error_mm: f64,
    energy: f64,
    final_speed: f64,
    largest_deviation: f64,
    /// How far the executed reach leaves a joint's position limits (rad).
    limit_excursion: f64,
    /// With `--task`: what the task is for besides its target.
    #[serde(flatten)]
    measures: TaskMeasures,
}

pub fn simulate(a: Args) -> Result<(), ExperimentError> {
    let mut outputs = Outputs::new();
    if let Some(p) = &a.plot {
        outputs.add(p, "plot")?;
    }
    if let Some(p) = &a.json {
        outputs.add(p, "trial figures")?;
    }
    outputs.check(a.force)?;
    experiments::check_trials(a.trials)?;
    let name = a.policy.display().to_string();
    let pf = PolicyFile::read(&a.policy)?;
    let policy = pf.policy();
    // The robot, start and target: the task's (checked against the policy), or
    // the policy's own.
    let (model, q0, target, task) = match &a.task {
        Some(path) => {
            let t = ofc_costs::Task::from_toml_file(path)?;
            experiments::check_against(&pf, &name, &t, &path.display().to_string())?;
            ((*t.model).clone(), t.q0.clone(), t.target_position, Some(t))
        }
        None => (
            experiments::planning_model(&pf, &name)?,
            pf.q0().to_vec(),
            pf.meta.target_position,
            None,
        ),
    };
    let plant = experiments::read_plant(a.plant.as_deref())?.at_period(pf.meta.dt)?;
    plant.validate_for(model.nq())?;
    let kk = pf.horizon();
    let started = Instant::now();
    let mut last_note = Instant::now();
    let (mut kept, mut trials) = (
        Vec::<Episode>::new(),
        Vec::with_capacity(a.trials.min(1 << 16)),
    );
    let mut deviation = (0.0f64, 0usize);
    // The largest excursion beyond a position limit: (rad, joint, trial, t).
    let mut excursion = (0.0f64, 0usize, 0usize, 0.0f64);
    for i in 0..a.trials {
        let seed = a.seed.wrapping_add(i as u64);
        let mut p = Plant::sample(&model, &plant, seed);
        let ep = plant_sim::run_episode(
            &model,
            &mut p,
            &mut OfcController { policy },
            &q0,
            plant.phases(kk),
        );
        if let Some(tick) = ep.first_non_finite() {
            return Err(ExperimentError::Invalid {
                what: format!("trial {} (seed {seed})", i + 1),
                message: format!(
                    "the plant's state became NaN or infinite at tick {tick} (t = {:.3} s of the episode): \
                     its integration diverged ({} sub-steps of {:?} per period); no statistics are printed. \
                     A plant file with integrator = \"implicit-euler\" or more substeps integrates it stably",
                    tick as f64 * plant.period(),
                    p.substeps(),
                    plant.integrator
                ),
            });
        }
        let (largest, beyond) = scan_deviations(
            &ep,
            policy,
            &model,
            i + 1,
            pf.meta.dt,
            &mut deviation,
            &mut excursion,
        );
        // What the task is for besides its target (the task's own measures,
        // on the executed trial).
        let measures = task
            .as_ref()
            .map_or_else(TaskMeasures::default, |t| TaskMeasures::of(t, &ep));
        trials.push(Trial {
            trial: i + 1,
            seed,
            error_mm: ep.final_error_mm(target),
            energy: ep.energy(),
            final_speed: ep.final_velocity(),
            largest_deviation: largest,
            limit_excursion: beyond,
            measures,
        });
        if kept.len() < PLOTTED_TRIALS && a.plot.is_some() {
            kept.push(ep);
        }
        if last_note.elapsed().as_secs_f64() > 2.0 {
            note(format_args!(
                "  trial {}/{} ({:.0} s)",
                i + 1,
                a.trials,
                started.elapsed().as_secs_f64()
            ));
            last_note = Instant::now();
        }
    }
    let err: Vec<f64> = trials.iter().map(|t| t.error_mm).collect();
    let en: Vec<f64> = trials.iter().map(|t| t.energy).collect();
    let (me, se) = experiments::mean_std(&err);
    let (mn, sn) = experiments::mean_std(&en);
    say!(
        "{} trials: error {} ± {} mm, energy {} ± {} N m; largest |q − q̄| {} rad ({})",
        a.trials,
        num(me, 3),
        num(se, 3),
        num(mn, 0),
        num(sn, 0),
        num(deviation.0, 3),
        model.joints[deviation.1].name
    );
    if let Some(t) = &task {
        crate::measures::print_summary(t, trials.iter().map(|tr| &tr.measures))?;
    }
    if excursion.0 > 0.0 {
        warn_excursion(&model, excursion);
    }
    if let Some(plot) = &a.plot {
        let title = format!(
            "{}: plan (dashed) and {} trials on the plant",
            a.policy.display(),
            kept.len()
        );
        let svg = match &task {
            Some(t) => experiments::figures::trials_figure(&title, t, policy, &kept),
            None => {
                experiments::figures::trials_figure_for(&title, &model, pf.meta.dt, policy, &kept)
            }
        };
        experiments::write_new(plot, &svg, a.force)?;
        say!("wrote {}", plot.display());
    }
    if let Some(json) = &a.json {
        let text = serde_json::to_string_pretty(&trials).unwrap_or_default();
        experiments::write_new(json, &text, a.force)?;
        say!("wrote {}", json.display());
    }
    Ok(())
}

/// Trial `trial`'s largest |q − q̄| and largest excursion beyond a position
/// limit along the reach; the worst over all trials so far kept in
/// `deviation` (rad, joint) and `excursion` (rad, joint, trial, t).
fn scan_deviations(
    ep: &Episode,
    policy: &ilqg::AffinePolicy,
    model: &wam_model::Model,
    trial: usize,
    dt: f64,
    deviation: &mut (f64, usize),
    excursion: &mut (f64, usize, usize, f64),
) -> (f64, f64) {
    let n = model.nq();
    let (mut largest, mut beyond) = (0.0f64, 0.0f64);
    for k in 0..=policy.horizon() {
        let x = ep.state(ep.reach_start + k);
        for j in 0..n {
            let d = (x[j] - policy.x(k)[j]).abs();
            largest = largest.max(d);
            if d > deviation.0 {
                *deviation = (d, j);
            }
            let out = (model.q_min[j] - x[j]).max(x[j] - model.q_max[j]);
            beyond = beyond.max(out);
            if out > excursion.0 {
                *excursion = (out, j, trial, k as f64 * dt);
            }
        }
    }
    (largest, beyond)
}

/// The warning for a trial that left a position limit.
fn warn_excursion(m: &wam_model::Model, (d, j, trial, t): (f64, usize, usize, f64)) {
    warn(format_args!(
        "on the plant, {} leaves its position limit [{}, {}] rad by {} rad (trial {trial}, t = {} s into the reach): \
         the feedback law tracks the plan, not the limits; a plan that touches a limit needs room for the \
         plant's deviations ([limits] margin with mode = \"hard\", or stiffer barriers with mode = \"paper\")",
        m.joints[j].name,
        num(m.q_min[j], 3),
        num(m.q_max[j], 3),
        num(d, 4),
        num(t, 3)
    ));
}
