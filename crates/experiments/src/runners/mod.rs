//! The experiments: each turns a loaded [`Experiment`] into a report section
//! (markdown table, raw CSV, SVG figures, policy files), computed on every run.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::time::Instant;

use ofc_costs::{LimitKind, ReachResult, Task};
use plant_sim::{
    intervention_split, largest_velocity_gain, max_diagonal_gains, Controller, Episode, MinJerk,
    MinJerkPd, OfcController, PlantConfig,
};
use wam_model::Data;

use crate::config::{Experiment, Kind, TaskRef};
use crate::figures::{bars, line_panels, trials_figure, Series};
use crate::output::slug;

mod barriers;
mod compliance;
mod computation;
mod gains;
mod hit;
mod intervention;
mod kkt_rule;
mod min_jerk;
mod obstacle;
mod orientation;
mod outlook;
mod reaching;
mod rest;
mod robustness;
mod spread;
mod steepness;
mod throw;
mod via;

/// One experiment's part of the report.
#[derive(Clone, Debug, Default)]
pub struct Section {
    /// Experiment name.
    pub name: String,
    /// Title.
    pub title: String,
    /// Markdown (tables and notes).
    pub markdown: String,
    /// Files to write, relative to the output directory, with their contents.
    pub files: Vec<(String, String)>,
    /// Headline figures (for regression tests and the summary).
    pub headline: BTreeMap<String, f64>,
    /// Wall time (s).
    pub wall_s: f64,
}

/// Mean and sample standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n;
    let s = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, s)
}

fn pm(v: &[f64], digits: usize) -> String {
    let (m, s) = mean_std(v);
    format!("{m:.digits$} ± {s:.digits$}")
}

fn paper_pm(p: &BTreeMap<String, f64>, key: &str, digits: usize) -> String {
    match (p.get(key), p.get(&format!("{key}_std"))) {
        (Some(m), Some(s)) => format!("{m:.digits$} ± {s:.digits$}"),
        (Some(m), None) => format!("{m:.digits$}"),
        _ => "–".into(),
    }
}

fn progress(msg: &str) {
    crate::console::note(format_args!("  {msg}"));
}

/// Runs `trials` episodes of `task` on plants drawn from `plant` with seeds
/// seed, seed+1, …, each under a fresh controller from `make`.
pub fn run_trials<'a>(
    task: &Task,
    plant: &PlantConfig,
    trials: usize,
    seed: u64,
    mut make: impl FnMut() -> Box<dyn Controller + 'a>,
) -> Vec<Episode> {
    (0..trials)
        .map(|i| {
            let seed = seed.wrapping_add(i as u64);
            plant_sim::run_trial(
                &task.model,
                plant,
                seed,
                make().as_mut(),
                &task.q0,
                task.steps,
            )
        })
        .collect()
}

/// [`run_trials`] under the feedback law u = ū + L(x − x̄) of `policy` (eq. 7–8).
pub fn run_policy(
    task: &Task,
    plant: &PlantConfig,
    trials: usize,
    seed: u64,
    policy: &ilqg::AffinePolicy,
) -> Vec<Episode> {
    run_trials(task, plant, trials, seed, || {
        Box::new(OfcController { policy })
    })
}

/// Each episode's final tool error |r(q_K) − r_tar| (mm).
fn final_errors_mm(task: &Task, eps: &[Episode]) -> Vec<f64> {
    eps.iter()
        .map(|e| e.final_error_mm(task.target_position))
        .collect()
}

/// Fig. 6's (c*) for `task`: the minimum-jerk reference from q0 to the final
/// posture of the plan `r` over the task's duration, with the planning
/// model's inverse-dynamics feedforward and the sampled-stable PD gains of
/// `[min_jerk]` (eq. 16–17): a fresh controller for each trial.
fn c_star<'a>(
    task: &'a Task,
    r: &ReachResult,
    c: &'a crate::config::MinJerkConfig,
) -> impl FnMut() -> Box<dyn Controller + 'a> {
    let n = task.nq();
    let mj = MinJerk {
        q0: task.q0.clone(),
        qf: r.policy.x(task.steps)[..n].to_vec(),
        duration: task.dt * task.steps as f64,
        dt: task.dt,
    };
    move || {
        Box::new(MinJerkPd::feedforward_pd(
            mj.clone(),
            vec![c.factory_p; n],
            vec![c.stable_d; n],
            task.limits.u_max.clone(),
            task.model.clone(),
        ))
    }
}

/// The plant at the task's control rate (checked when the experiment loaded).
fn check_rate(task: &Task, plant: &PlantConfig) -> PlantConfig {
    plant
        .at_period(task.dt)
        .expect("the experiment's plant period was checked against its tasks at load")
}

fn csv_trials(name: &str, row: &str, episodes: &[Episode], task: &Task, seed: u64) -> String {
    let mut s = String::new();
    for (i, ep) in episodes.iter().enumerate() {
        let (vq, vqd) =
            ep.limit_violations(&task.limits.q_min, &task.limits.q_max, &task.limits.qd_max);
        let _ = writeln!(
            s,
            "{name},{row},{},{},{:.6},{:.3},{:.6},{:.4},{:.6},{:.6}",
            i + 1,
            seed + i as u64,
            ep.final_error_mm(task.target_position),
            ep.energy(),
            ep.final_velocity(),
            ep.peak_torque(),
            vq,
            vqd
        );
    }
    s
}

const CSV_HEADER: &str = "experiment,row,trial,seed,error_mm,energy_Nm,final_speed_rad_s,peak_torque_Nm,max_q_violation_rad,max_qd_violation_rad_s\n";

fn solve(task: &Task, label: &str) -> (ReachResult, f64) {
    solve_from(task, None, label)
}

/// [`solve`] from the controls `guess` (K·n) instead of the task's initial guess.
fn solve_from(task: &Task, guess: Option<&[f64]>, label: &str) -> (ReachResult, f64) {
    let t = Instant::now();
    let r = match guess {
        None => task.solve(&mut ()),
        Some(u) => task
            .solve_from(u, &mut ())
            .expect("controls of the task's own shape"),
    };
    report_solve(label, r, t)
}

/// [`solve`] (cold, with the task's coarse stage) from `start(task)` for the
/// task it starts ([`Task::solve_from_start`]).
fn solve_start(task: &Task, start: &dyn Fn(&Task) -> Vec<f64>, label: &str) -> (ReachResult, f64) {
    let t = Instant::now();
    let r = task.solve_from_start(start, &mut ());
    report_solve(label, r, t)
}

/// Prints a solve's progress line; the result and its wall time since `t`.
fn report_solve(label: &str, r: ReachResult, t: Instant) -> (ReachResult, f64) {
    let s = t.elapsed().as_secs_f64();
    progress(&format!(
        "{label}: {:?} after {} in {:.0} ms, plan error {:.2} mm",
        r.solution.status,
        iterations_text(&r),
        1e3 * s,
        r.error_mm
    ));
    (r, s)
}

/// A table's iteration cell: "N", or with a coarse stage "N (+ M at K = K_c)".
pub(crate) fn iteration_cell(r: &ReachResult) -> String {
    match r.coarse {
        Some(c) => format!(
            "{} (+ {} at K = {})",
            r.solution.iterations, c.iterations, c.steps
        ),
        None => r.solution.iterations.to_string(),
    }
}

/// The solve's time per iteration at K (ms): `solve_s` without a coarse
/// stage's time, over the iterations at K.
pub(crate) fn ms_per_iteration(r: &ReachResult, solve_s: f64) -> f64 {
    let fine_s = solve_s - r.coarse.map_or(0.0, |c| c.time_s);
    1e3 * fine_s / r.solution.iterations.max(1) as f64
}

/// "N iterations", with a coarse stage's "(after M at K = K_c)".
pub(crate) fn iterations_text(r: &ReachResult) -> String {
    match r.coarse {
        Some(c) => format!(
            "{} iterations (after {} at K = {})",
            r.solution.iterations, c.iterations, c.steps
        ),
        None => format!("{} iterations", r.solution.iterations),
    }
}

/// Where a plan leaves the joint limits (soft barriers, eq. 14), computed from
/// the plan: each joint past its angle limit, and the largest velocity excess.
fn plan_limits(task: &Task, r: &ReachResult) -> String {
    let name = |j: usize| task.model.joints[j].name.as_str();
    let mut parts: Vec<String> = r
        .limit_violations
        .iter()
        .filter(|v| v.kind == LimitKind::Position)
        .map(|v| {
            format!(
                "`{}` {:.3} rad past its angle limit at t = {:.2} s",
                name(v.joint),
                v.excess,
                v.knot as f64 * task.dt
            )
        })
        .collect();
    let fastest = r
        .limit_violations
        .iter()
        .filter(|v| v.kind == LimitKind::Velocity)
        .max_by(|a, b| a.excess.total_cmp(&b.excess));
    if let Some(v) = fastest {
        parts.push(format!(
            "velocity up to {:.3} rad/s past its limit (`{}`)",
            v.excess,
            name(v.joint)
        ));
    }
    if parts.is_empty() {
        "inside all limits".into()
    } else {
        parts.join(", ")
    }
}

/// The largest |q_j − q̄_j| over the reach of all trials, and its joint.
fn largest_excursion(task: &Task, r: &ReachResult, eps: &[Episode]) -> (f64, usize) {
    let mut worst = (0.0, 0);
    for ep in eps {
        for k in 0..=task.steps {
            let x = ep.state(ep.reach_start + k);
            for j in 0..task.nq() {
                let d = (x[j] - r.policy.x(k)[j]).abs();
                if d > worst.0 {
                    worst = (d, j);
                }
            }
        }
    }
    worst
}

/// The policy file of a row, named by [`policy_name`].
fn policy_file(exp: &str, row: &str, task: &Task, r: &ReachResult) -> (String, String) {
    (
        policy_name(exp, row),
        ofc_costs::policy_file(task, &r.policy).to_json(),
    )
}

/// `policies/<experiment>-<row as a file name>.json`.
fn policy_name(exp: &str, row: &str) -> String {
    format!("policies/{exp}-{}.json", slug(row))
}

/// `<experiment>_<stem>.svg`.
fn figure_name(exp: &str, stem: &str) -> String {
    format!("{exp}_{stem}.svg")
}

/// `<experiment>.csv`, the raw trials.
fn csv_name(exp: &str) -> String {
    format!("{exp}.csv")
}

/// Every file `exp`'s section writes (relative to the report folder), known
/// before it runs: the report checks them all before any work.
pub fn output_files(exp: &Experiment) -> Vec<String> {
    let name = exp.config.name.as_str();
    let rows = || exp.tasks.iter().map(|(tr, _)| policy_name(name, &tr.name));
    let first = || rows().take(1);
    let figures = |stems: &[&str]| {
        stems
            .iter()
            .map(|s| figure_name(name, s))
            .collect::<Vec<_>>()
    };
    match exp.config.kind {
        Kind::Reaching | Kind::Orientation => {
            std::iter::once(csv_name(name)).chain(rows()).collect()
        }
        Kind::MinJerk => figures(&["error", "energy"])
            .into_iter()
            .chain([csv_name(name)])
            .chain(first())
            .collect(),
        Kind::Gains => figures(&["trajectories", "gains"])
            .into_iter()
            .chain(first())
            .collect(),
        Kind::Barriers => figures(&["barriers"])
            .into_iter()
            .chain(exp.tasks.iter().flat_map(|(tr, _)| {
                (0..barriers::VARIANTS)
                    .map(move |vi| policy_name(name, &format!("{}-{vi}", tr.name)))
            }))
            .collect(),
        Kind::Compliance => figures(&["contact"]).into_iter().chain(first()).collect(),
        Kind::Computation | Kind::Intervention | Kind::Rest => vec![],
        Kind::Steepness => figures(&["steepness"]),
        Kind::Hit => std::iter::once(csv_name(name)).chain(rows()).collect(),
        Kind::Via | Kind::Throw | Kind::Obstacle => figures(&["path"])
            .into_iter()
            .chain([csv_name(name)])
            .chain(rows())
            .collect(),
        Kind::Robustness => exp
            .tasks
            .iter()
            .flat_map(|(tr, _)| {
                ["fixed", "stochastic"].map(|v| policy_name(name, &format!("{}-{v}", tr.name)))
            })
            .collect(),
    }
}

/// Runs one experiment.
pub fn run(exp: &Experiment, trials: Option<usize>) -> Section {
    let start = Instant::now();
    let trials = trials.unwrap_or(exp.config.trials);
    crate::console::note(format_args!("== {} ({} trials)", exp.config.title, trials));
    let mut sec = match exp.config.kind {
        Kind::Reaching => reaching::reaching(exp, trials),
        Kind::Orientation => orientation::orientation(exp, trials),
        Kind::MinJerk => min_jerk::min_jerk(exp, trials),
        Kind::Gains => gains::gains(exp, trials),
        Kind::Barriers => barriers::barriers(exp, trials),
        Kind::Compliance => compliance::compliance(exp, trials),
        Kind::Computation => computation::computation(exp),
        Kind::Intervention => intervention::intervention(exp, trials),
        Kind::Steepness => steepness::steepness(exp, trials),
        Kind::Robustness => robustness::robustness(exp, trials),
        Kind::Rest => rest::rest(exp, trials),
        Kind::Via => via::via(exp, trials),
        Kind::Hit => hit::hit(exp, trials),
        Kind::Throw => throw::throw(exp, trials),
        Kind::Obstacle => obstacle::obstacle(exp, trials),
    };
    sec.name = exp.config.name.clone();
    sec.title = exp.config.title.clone();
    if !exp.config.notes.is_empty() {
        sec.markdown.push('\n');
        for n in &exp.config.notes {
            let _ = writeln!(sec.markdown, "- {n}");
        }
    }
    sec.wall_s = start.elapsed().as_secs_f64();
    let _ = writeln!(
        sec.markdown,
        "\n_Wall time of this experiment: {:.1} s._",
        sec.wall_s
    );
    sec
}

fn first_task(exp: &Experiment) -> (&TaskRef, &Task) {
    let (r, t) = &exp.tasks[0];
    (r, t)
}

fn variant(task: &Task, f: impl FnOnce(&mut ofc_costs::TaskConfig)) -> Task {
    task.variant(f).expect("variant of a valid task")
}
