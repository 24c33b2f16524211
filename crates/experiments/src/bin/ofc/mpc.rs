//! `ofc mpc`: a task re-planned while the arm moves, on the simulated plant,
//! beside its fixed policy on the same plants.

use std::path::PathBuf;

use experiments::console::{note, num, warn};
use experiments::{ExperimentError, Outputs};
use ofc_costs::Task;

use crate::say;
use experiments::measures::TaskMeasures;

/// `ofc mpc`.
#[derive(clap::Args)]
pub struct Args {
    /// The task file (TOML); its `[mpc]` table sets the re-planning.
    task: PathBuf,
    /// Plant file (TOML); default: the default plant.
    #[arg(long)]
    plant: Option<PathBuf>,
    /// Number of seeded trials (1 to 100 000).
    #[arg(long, default_value_t = 10)]
    trials: usize,
    /// Seed of the first trial.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Overrides `[mpc] knot_spacing` (control ticks between re-plan knots).
    #[arg(long)]
    knot_spacing: Option<usize>,
    /// Overrides `[mpc] iterations` (iLQG iterations per re-plan).
    #[arg(long)]
    iterations: Option<usize>,
    /// Overrides `[mpc] max_knots` (the most knots of one re-plan; more
    /// remaining: a coarser grid).
    #[arg(long)]
    max_knots: Option<usize>,
    /// Overrides `[mpc] coarse_correction` (true: the coarse grid's re-plans
    /// correct the fine plan; false: they replace it).
    #[arg(long)]
    coarse_correction: Option<bool>,
    /// Overrides `[mpc] hold_knots` (a receding hold after the reach: the
    /// window's knots; 0: gravity compensation).
    #[arg(long)]
    hold_knots: Option<usize>,
    /// Overrides `[mpc] line_search_steps` (step lengths a re-plan tries;
    /// default 1: the full step or none).
    #[arg(long)]
    line_search_steps: Option<usize>,
    /// Also write every trial's figures and the re-plan times as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overwrite an existing JSON file (a regular file only).
    #[arg(long)]
    force: bool,
}

#[derive(serde::Serialize)]
struct Trial {
    trial: usize,
    seed: u64,
    error_mm: f64,
    energy: f64,
    fixed_policy_error_mm: f64,
    /// At the end of the hold after the reach (mm).
    after_hold_error_mm: f64,
    fixed_policy_after_hold_error_mm: f64,
    /// The largest joint speed at the end of the reach (rad/s).
    speed_at_t: f64,
    /// The largest joint speed at the end of the hold, averaged over its last
    /// 20 ms (rad/s; `plant_sim::REST_WINDOW_S`).
    speed_after_hold: f64,
    /// What the task is for besides its target (via points, a hit, a throw,
    /// obstacles), under MPC.
    #[serde(flatten)]
    measures: TaskMeasures,
    /// The same for the fixed policy on the same plant.
    #[serde(skip_serializing_if = "TaskMeasures::is_empty")]
    fixed_policy: TaskMeasures,
}

pub fn run(a: Args) -> Result<(), ExperimentError> {
    let mut outputs = Outputs::new();
    if let Some(j) = &a.json {
        outputs.add(j, "MPC JSON")?;
    }
    outputs.check(a.force)?;
    experiments::check_trials(a.trials)?;
    let t = Task::from_toml_file(&a.task)?;
    let settings = settings_of(&a, &t);
    let plant = experiments::read_plant(a.plant.as_deref())?.at_period(t.dt)?;
    plant.validate_for(t.nq())?;
    let r = t.solve(&mut ());
    if !r.issues.is_empty() {
        return Err(ExperimentError::Unfit {
            message: format!(
                "the offline plan is unfit to run ({}): `ofc solve` says more",
                r.issues[0]
            ),
        });
    }
    say!(
        "{}: offline plan {:?} after {} iterations, {} mm from the target; re-planning {}",
        a.task.display(),
        r.solution.status,
        r.solution.iterations,
        num(r.error_mm, 3),
        settings.describe(t.steps, t.dt)
    );
    let mut trials: Vec<Trial> = Vec::with_capacity(a.trials.min(1 << 16));
    let started = std::time::Instant::now();
    let mut last = std::time::Instant::now();
    let timing = experiments::mpc::mpc_trials(
        &t,
        &r.policy,
        &plant,
        a.trials,
        a.seed,
        &settings,
        &mut |i, ep| {
            trials.push(Trial {
                trial: i + 1,
                seed: a.seed.wrapping_add(i as u64),
                error_mm: ep.final_error_mm(t.target_position),
                energy: ep.energy(),
                fixed_policy_error_mm: f64::NAN,
                after_hold_error_mm: ep.end_error_mm(t.target_position),
                fixed_policy_after_hold_error_mm: f64::NAN,
                speed_at_t: ep.largest_joint_speed(ep.reach_end),
                speed_after_hold: ep.end_joint_speed(),
                measures: TaskMeasures::of(&t, ep),
                fixed_policy: TaskMeasures::default(),
            });
            if last.elapsed().as_secs_f64() > 2.0 {
                note(format_args!(
                    "  trial {}/{} ({:.0} s)",
                    i + 1,
                    a.trials,
                    started.elapsed().as_secs_f64()
                ));
                last = std::time::Instant::now();
            }
        },
    )?;
    let fixed = experiments::run_policy(&t, &plant, a.trials, a.seed, &r.policy);
    for (tr, ep) in trials.iter_mut().zip(&fixed) {
        tr.fixed_policy_error_mm = ep.final_error_mm(t.target_position);
        tr.fixed_policy_after_hold_error_mm = ep.end_error_mm(t.target_position);
        tr.fixed_policy = TaskMeasures::of(&t, ep);
    }
    let stat = |f: &dyn Fn(&Trial) -> f64| {
        experiments::mean_std(&trials.iter().map(f).collect::<Vec<_>>())
    };
    let (me, se) = stat(&|t| t.error_mm);
    let (mn, sn) = stat(&|t| t.energy);
    let (fe, fs) = stat(&|t| t.fixed_policy_error_mm);
    let (st, _) = stat(&|t| t.speed_at_t);
    say!(
        "{} trials: error {} ± {} mm, largest joint speed at T {} rad/s, energy {} ± {} N m (the fixed policy on the same plants: {} ± {} mm)",
        a.trials,
        num(me, 3),
        num(se, 3),
        num(st, 3),
        num(mn, 0),
        num(sn, 0),
        num(fe, 3),
        num(fs, 3)
    );
    if plant.hold_after > 0.0 {
        print_hold(&plant, &settings, &t, &stat)?;
    }
    if experiments::measures::has_measures(&t) {
        say!("under MPC:");
        crate::measures::print_summary(&t, trials.iter().map(|tr| &tr.measures))?;
        say!("the fixed policy on the same plants:");
        crate::measures::print_summary(&t, trials.iter().map(|tr| &tr.fixed_policy))?;
    }
    say!("{}", timing.summary());
    if timing.failed > 0 {
        warn(format_args!(
            "{} re-plans diverged and left the previous plan in force: use a smaller --knot-spacing",
            timing.failed
        ));
    }
    // Re-planning that does much worse than the plan it started from is a
    // re-plan grid too coarse for the task (or too few iterations), not a result.
    if me > 2.0 * fe + 1.0 {
        warn(format_args!(
            "MPC ended {} mm from the target, the fixed policy {} mm: re-plans {} are too coarse for this task; use a smaller --knot-spacing, a larger --max-knots or more --iterations",
            num(me, 1),
            num(fe, 1),
            settings.describe(t.steps, t.dt)
        ));
    }
    if let Some(j) = &a.json {
        let doc = serde_json::json!({ "trials": trials, "timing": timing });
        experiments::write_new(
            j,
            &serde_json::to_string_pretty(&doc).unwrap_or_default(),
            a.force,
        )?;
        say!("wrote {}", j.display());
    }
    Ok(())
}

/// The task's `[mpc]` with the command line's overrides.
fn settings_of(a: &Args, t: &Task) -> ofc_costs::MpcSettings {
    let mut settings = t.config.mpc.clone();
    if let Some(m) = a.knot_spacing {
        settings.knot_spacing = m;
    }
    if let Some(i) = a.iterations {
        settings.iterations = i;
    }
    if let Some(c) = a.max_knots {
        settings.max_knots = c;
    }
    if let Some(c) = a.coarse_correction {
        settings.coarse_correction = c;
    }
    if let Some(h) = a.hold_knots {
        settings.hold_knots = h;
    }
    if let Some(n) = a.line_search_steps {
        settings.line_search_steps = n;
    }
    settings
}

/// The mean and standard deviation of a trial figure.
type Stat<'a> = dyn Fn(&dyn Fn(&Trial) -> f64) -> (f64, f64) + 'a;

/// The errors at the end of the hold after the reach, MPC's (re-planned, or
/// gravity compensation without a receding hold) and the fixed policy's.
fn print_hold(
    plant: &plant_sim::PlantConfig,
    settings: &ofc_costs::MpcSettings,
    t: &Task,
    stat: &Stat<'_>,
) -> Result<(), ExperimentError> {
    let (ha, hs) = stat(&|t| t.after_hold_error_mm);
    let (fa, fs) = stat(&|t| t.fixed_policy_after_hold_error_mm);
    let (sa, _) = stat(&|t| t.speed_after_hold);
    say!(
        "after the {} s hold: error {} ± {} mm, largest joint speed {} rad/s ({}; the fixed policy, then gravity compensation: {} ± {} mm)",
        num(plant.hold_after, 2),
        num(ha, 3),
        num(hs, 3),
        num(sa, 3),
        if settings.hold_knots > 0 {
            format!(
                "re-planned to the target over a {} s window",
                num(settings.hold_window_s(t.dt), 2)
            )
        } else {
            "gravity compensation, --hold-knots 0".to_string()
        },
        num(fa, 3),
        num(fs, 3)
    );
    if settings.hold_knots > 0 && ha > fa + 1.0 {
        warn(format_args!(
            "the receding hold ended {} mm from the target, gravity compensation {} mm ({} knots per window)",
            num(ha, 1),
            num(fa, 1),
            settings.hold_knots
        ));
    }
    Ok(())
}
