//! The experiments: each turns a loaded [`Experiment`] into a report section
//! (markdown table, raw CSV, SVG figures, policy files), computed on every run.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::time::Instant;

use ofc_costs::{LimitKind, ReachResult, Task};
use plant_sim::{
    intervention_split, largest_velocity_gain, max_diagonal_gains, run_episode, Controller,
    Episode, MinJerk, MinJerkPd, OfcController, Plant, PlantConfig,
};
use wam_model::Data;

use crate::config::{Experiment, Kind, TaskRef};
use crate::figures::{bars, line_panels, trials_figure, Series};
use crate::policy_file::PolicyFile;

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
    eprintln!("  {msg}");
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
            let mut p = Plant::sample(&task.model, plant, seed + i as u64);
            let mut c = make();
            run_episode(
                &task.model,
                &mut p,
                c.as_mut(),
                &task.q0,
                task.steps,
                plant.dt,
                plant.hold_before,
                plant.hold_after,
            )
        })
        .collect()
}

fn check_rate(task: &Task, plant: &PlantConfig) -> PlantConfig {
    // The plant runs at the task's control rate.
    PlantConfig {
        dt: task.dt,
        ..plant.clone()
    }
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
    let t = Instant::now();
    let r = task.solve(&mut ());
    let s = t.elapsed().as_secs_f64();
    progress(&format!(
        "{label}: {:?} after {} iterations in {:.0} ms, plan error {:.2} mm",
        r.solution.status,
        r.solution.iterations,
        1e3 * s,
        r.error_mm
    ));
    (r, s)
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
                let d = (x[j] - r.policy.x_nominal[k][j]).abs();
                if d > worst.0 {
                    worst = (d, j);
                }
            }
        }
    }
    worst
}

fn policy_file(exp: &str, row: &str, task: &Task, r: &ReachResult) -> (String, String) {
    (
        format!("policies/{exp}-{row}.json"),
        PolicyFile::from_task(task, &r.policy).to_json(),
    )
}

/// Runs one experiment.
pub fn run(exp: &Experiment, trials: Option<usize>) -> Section {
    let start = Instant::now();
    let trials = trials.unwrap_or(exp.config.trials);
    eprintln!("== {} ({} trials)", exp.config.title, trials);
    let mut sec = match exp.config.kind {
        Kind::Reaching => reaching(exp, trials),
        Kind::Orientation => orientation(exp, trials),
        Kind::MinJerk => min_jerk(exp, trials),
        Kind::Gains => gains(exp, trials),
        Kind::Barriers => barriers(exp, trials),
        Kind::Compliance => compliance(exp, trials),
        Kind::Computation => computation(exp),
        Kind::Intervention => intervention(exp, trials),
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

fn reaching(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(md, "| target | error [mm] ours | error [mm] paper | energy [N·m] ours | energy [N·m] paper | ILQG iterations ours | paper | solve time [ms] | plan error [mm] | largest \\|q − q̄\\| on the plant [rad] | largest L_D(i,i) [N m s/rad] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = CSV_HEADER.to_string();
    let mut limits = vec![];
    for (tr, task) in &exp.tasks {
        let (r, solve_s) = solve(task, &tr.name);
        limits.push(format!("{}: {}", tr.name, plan_limits(task, &r)));
        let plant = check_rate(task, &exp.plant);
        let eps = run_trials(task, &plant, trials, exp.config.seed, || {
            Box::new(OfcController { policy: &r.policy })
        });
        let err: Vec<f64> = eps
            .iter()
            .map(|e| e.final_error_mm(task.target_position))
            .collect();
        let en: Vec<f64> = eps.iter().map(Episode::energy).collect();
        let (excursion, ej) = largest_excursion(task, &r, &eps);
        let (gain, gj) = largest_velocity_gain(&r.policy);
        let joint = |j: usize| task.model.joints[j].name.as_str();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.2} | {excursion:.3} (`{}`) | {gain:+.2} (`{}`) |",
            tr.name,
            pm(&err, 3),
            paper_pm(&tr.paper, "error_mm", 3),
            pm(&en, 0),
            paper_pm(&tr.paper, "energy", 0),
            r.solution.iterations,
            tr.paper
                .get("iterations")
                .map_or("–".into(), |v| format!("{v:.0}")),
            1e3 * solve_s,
            r.error_mm,
            joint(ej),
            joint(gj)
        );
        sec.headline
            .insert(format!("{}.largest_excursion_rad", tr.name), excursion);
        sec.headline
            .insert(format!("{}.largest_velocity_gain", tr.name), gain);
        csv.push_str(&csv_trials(name, &tr.name, &eps, task, exp.config.seed));
        let (me, _) = mean_std(&err);
        let (mn, _) = mean_std(&en);
        sec.headline.insert(format!("{}.error_mm", tr.name), me);
        sec.headline.insert(format!("{}.energy", tr.name), mn);
        sec.headline.insert(
            format!("{}.iterations", tr.name),
            r.solution.iterations as f64,
        );
        sec.files.push(policy_file(name, &tr.name, task, &r));
    }
    sec.files.push((format!("{name}.csv"), csv));
    // Computed comparison with the paper, row by row.
    let mut ratios = vec![];
    for (tr, _) in &exp.tasks {
        if let (Some(pe), Some(pn)) = (tr.paper.get("error_mm"), tr.paper.get("energy")) {
            let e = sec.headline[&format!("{}.error_mm", tr.name)];
            let n = sec.headline[&format!("{}.energy", tr.name)];
            ratios.push(format!(
                "{}: error {:.2}×, energy {:.2}×",
                tr.name,
                e / pe,
                n / pn
            ));
        }
    }
    if !ratios.is_empty() {
        let _ = writeln!(md, "\nOurs / paper: {}.", ratios.join("; "));
    }
    let _ = writeln!(
        md,
        "\nJoint limits along the plans (soft barriers, eq. 14): {}.",
        limits.join("; ")
    );
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}

fn orientation(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let mut csv =
        String::from("experiment,row,trial,seed,error_mm,energy_Nm,yaw_rad,pitch_rad,roll_rad\n");
    for (tr, task) in &exp.tasks {
        let (r, _) = solve(task, &tr.name);
        let plant = check_rate(task, &exp.plant);
        let eps = run_trials(task, &plant, trials, exp.config.seed, || {
            Box::new(OfcController { policy: &r.policy })
        });
        let n = task.nq();
        let rot_t = task
            .target_rotation
            .unwrap_or(wam_model::spatial::IDENTITY3);
        let mut data = Data::new(&task.model);
        let (mut err, mut en, mut ypr) = (vec![], vec![], [vec![], vec![], vec![]]);
        let mut pose_sum = [[0.0; 4]; 4];
        for (i, ep) in eps.iter().enumerate() {
            let q = &ep.state(ep.reach_end)[..n];
            wam_model::forward_kinematics(&task.model, &mut data, q);
            let (rr, p) = (data.tool_rotation(), data.tool_position());
            let e = ofc_costs::orientation::orientation_error_ypr(&rot_t, &rr);
            for a in 0..3 {
                ypr[a].push(e[a].abs());
                for b in 0..3 {
                    pose_sum[a][b] += rr[a][b] / eps.len() as f64;
                }
                pose_sum[a][3] += p[a] / eps.len() as f64;
            }
            err.push(ep.final_error_mm(task.target_position));
            en.push(ep.energy());
            let _ = writeln!(
                csv,
                "{name},{},{},{},{:.6},{:.3},{:.6},{:.6},{:.6}",
                tr.name,
                i + 1,
                exp.config.seed + i as u64,
                err[i],
                en[i],
                e[0],
                e[1],
                e[2]
            );
        }
        pose_sum[3][3] = 1.0;
        let plan_ypr = r.orientation_error_ypr.unwrap_or([f64::NAN; 3]);
        let _ = writeln!(
            md,
            "**{}** (ILQG: {} iterations; plan: position error {:.2} mm, yaw/pitch/roll error {:.4} / {:.4} / {:.4} rad; joint limits: {})\n",
            tr.name, r.solution.iterations, r.error_mm, plan_ypr[0].abs(), plan_ypr[1].abs(), plan_ypr[2].abs(),
            plan_limits(task, &r)
        );
        let _ = writeln!(md, "| measure | ours | paper |\n|---|---|---|");
        let _ = writeln!(
            md,
            "| Euclidean target error [mm] | {} | {} |",
            pm(&err, 3),
            paper_pm(&tr.paper, "error_mm", 3)
        );
        for (a, label) in ["yaw", "pitch", "roll"].iter().enumerate() {
            let _ = writeln!(
                md,
                "| {label} error [rad] | {} | {} |",
                pm(&ypr[a], 4),
                paper_pm(&tr.paper, label, 4)
            );
        }
        let _ = writeln!(
            md,
            "| energy [N·m] | {} | {} |",
            pm(&en, 0),
            paper_pm(&tr.paper, "energy", 0)
        );
        let _ = writeln!(
            md,
            "\nAchieved end pose r(q_K), mean of {} trials:\n\n```",
            eps.len()
        );
        for row in &pose_sum {
            let _ = writeln!(
                md,
                "  {:>8.4} {:>8.4} {:>8.4} {:>8.4}",
                row[0], row[1], row[2], row[3]
            );
        }
        let _ = writeln!(md, "```\n");
        sec.headline
            .insert(format!("{}.error_mm", tr.name), mean_std(&err).0);
        for (a, label) in ["yaw", "pitch", "roll"].iter().enumerate() {
            sec.headline
                .insert(format!("{}.{label}", tr.name), mean_std(&ypr[a]).0);
        }
        sec.headline
            .insert(format!("{}.energy", tr.name), mean_std(&en).0);
        sec.files.push(policy_file(name, &tr.name, task, &r));
    }
    sec.files.push((format!("{name}.csv"), csv));
    let _ = writeln!(md, "Raw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}

fn first_task(exp: &Experiment) -> (&TaskRef, &Task) {
    let (r, t) = &exp.tasks[0];
    (r, t)
}

fn min_jerk(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let (tr, task) = first_task(exp);
    let (r, _) = solve(task, &tr.name);
    let n = task.nq();
    let qf = r.policy.x_nominal[task.steps][..n].to_vec();
    let (pl, dl) = max_diagonal_gains(&r.policy);
    let mj = MinJerk {
        q0: task.q0.clone(),
        qf,
        duration: task.dt * task.steps as f64,
        dt: task.dt,
    };
    let c = &exp.config.min_jerk;
    let plant = check_rate(task, &exp.plant);
    let umax = task.limits.u_max.clone();
    let model = task.model.clone();
    // (label, None = ILQG, or Some((P, D, with inverse-dynamics feedforward)))
    type Condition = (String, Option<(f64, f64, bool)>);
    let conds: Vec<Condition> = vec![
        (
            format!("(a) PD P={}, D={}", c.factory_p, c.factory_d),
            Some((c.factory_p, c.factory_d, false)),
        ),
        (
            format!("(a*) PD P={}, D={}", c.factory_p, c.stable_d),
            Some((c.factory_p, c.stable_d, false)),
        ),
        (
            format!("(b) PD max diag L: P={pl:.1}, D={dl:.2}"),
            Some((pl, dl, false)),
        ),
        (
            format!("(c) FF+PD P={}, D={}", c.factory_p, c.factory_d),
            Some((c.factory_p, c.factory_d, true)),
        ),
        (
            format!("(c*) FF+PD P={}, D={}", c.factory_p, c.stable_d),
            Some((c.factory_p, c.stable_d, true)),
        ),
        ("(d) FF+PD max diag L".to_string(), Some((pl, dl, true))),
        ("ILQG (eq. 7-8)".into(), None),
    ];
    let mut md = String::from(
        "| condition | error [mm] | energy [N·m] | peak torque [N·m] |\n|---|---|---|---|\n",
    );
    let mut csv = CSV_HEADER.to_string();
    let (mut err_bars, mut en_bars) = (vec![], vec![]);
    let mut energies = BTreeMap::new();
    for (i, (label, cond)) in conds.iter().enumerate() {
        let eps = match cond {
            None => run_trials(task, &plant, trials, exp.config.seed, || {
                Box::new(OfcController { policy: &r.policy })
            }),
            Some((p, d, ff)) => run_trials(task, &plant, trials, exp.config.seed, || {
                let (pp, dd) = (vec![*p; n], vec![*d; n]);
                if *ff {
                    Box::new(MinJerkPd::feedforward_pd(
                        mj.clone(),
                        pp,
                        dd,
                        umax.clone(),
                        model.clone(),
                    ))
                } else {
                    Box::new(MinJerkPd::pd(mj.clone(), pp, dd, umax.clone()))
                }
            }),
        };
        let err: Vec<f64> = eps
            .iter()
            .map(|e| e.final_error_mm(task.target_position))
            .collect();
        let en: Vec<f64> = eps.iter().map(Episode::energy).collect();
        let pk: Vec<f64> = eps.iter().map(Episode::peak_torque).collect();
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {} |",
            pm(&err, 2),
            pm(&en, 0),
            pm(&pk, 1)
        );
        csv.push_str(&csv_trials(
            name,
            label.split(' ').next().unwrap_or("?"),
            &eps,
            task,
            exp.config.seed,
        ));
        let short = label.split(' ').next().unwrap_or("?").to_string();
        let (me, se) = mean_std(&err);
        let (mn, sn) = mean_std(&en);
        err_bars.push((short.clone(), me, se));
        en_bars.push((short.clone(), mn, sn));
        energies.insert(i, mn);
        sec.headline.insert(format!("{short}.error_mm"), me);
        sec.headline.insert(format!("{short}.energy"), mn);
        progress(&format!("{label}: error {me:.2} mm, energy {mn:.0} N m"));
    }
    let ilqg = energies[&6];
    let ratio_c = energies[&3] / ilqg;
    let ratio_cs = energies[&4] / ilqg;
    sec.headline.insert("energy_ratio_c".into(), ratio_c);
    sec.headline
        .insert("energy_ratio_c_stable".into(), ratio_cs);
    let _ = writeln!(
        md,
        "\nEnergy of (c) / ILQG: **{ratio_c:.2}** (with the sampled-stable D: {ratio_cs:.2}); paper: {}.",
        exp.config.paper.get("energy_ratio_c").map_or("–".into(), |v| format!("{v:.2}"))
    );
    let _ = writeln!(md, "\n![error](fig6_error.svg) ![energy](fig6_energy.svg)\n\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.files.push((
        "fig6_error.svg".into(),
        bars(
            "Fig. 6: final error, 10 trials (mean ± std)",
            "error [mm]",
            &err_bars,
        ),
    ));
    sec.files.push((
        "fig6_energy.svg".into(),
        bars(
            "Fig. 6: energy Σ|u| over the reach",
            "energy [N m]",
            &en_bars,
        ),
    ));
    sec.files.push((format!("{name}.csv"), csv));
    sec.files.push(policy_file(name, &tr.name, task, &r));
    sec.markdown = md;
    sec
}

fn gains(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let (tr, task) = first_task(exp);
    let (r, _) = solve(task, &tr.name);
    let plant = check_rate(task, &exp.plant);
    let eps = run_trials(task, &plant, trials, exp.config.seed, || {
        Box::new(OfcController { policy: &r.policy })
    });
    let n = task.nq();
    let kk = task.steps;
    let l = &r.policy.feedback_gains;
    sec.files.push((
        "fig5_trajectories.svg".into(),
        trials_figure(
            "Fig. 5: plan (dashed) and executed trials",
            task,
            &r.policy,
            &eps,
        ),
    ));
    let mut panels = vec![];
    for j in 0..n {
        panels.push((
            format!("joint {} gains", j + 1),
            vec![
                Series {
                    label: "−L_P(i,i) [N m/rad]".into(),
                    points: (0..kk).map(|k| (k as f64, -l[k][j][j])).collect(),
                    color: 2,
                    dashed: false,
                },
                Series {
                    label: "−L_D(i,i) [N m s/rad]".into(),
                    points: (0..kk).map(|k| (k as f64, -l[k][j][n + j])).collect(),
                    color: 3,
                    dashed: false,
                },
            ],
        ));
    }
    sec.files.push((
        "fig5_gains.svg".into(),
        line_panels("Fig. 5: feedback gains over time", "time step k", &panels),
    ));
    // The paper's observations, in numbers.
    let (pmax, dmax) = max_diagonal_gains(&r.policy);
    let diag_mean = |range: std::ops::Range<usize>| {
        let m = range.len() as f64;
        range
            .map(|k| (0..n).map(|j| l[k][j][j].abs()).sum::<f64>() / n as f64)
            .sum::<f64>()
            / m
    };
    let early = diag_mean(0..(kk * 5 / 8));
    let late = diag_mean((kk * 7 / 8)..kk);
    let (mut dsum, mut osum, mut c13, mut other) = (0.0, 0.0, 0.0, 0.0);
    let mut n_other = 0.0;
    for lk in l.iter() {
        for i in 0..n {
            for j in 0..n {
                let v = lk[i][j].abs();
                if i == j {
                    dsum += v;
                } else {
                    osum += v;
                    if (i, j) == (0, 2) || (i, j) == (2, 0) {
                        c13 += v;
                    } else {
                        other += v;
                        n_other += 1.0;
                    }
                }
            }
        }
    }
    let dominance = (dsum / n as f64) / (osum / (n * n - n) as f64);
    let coupling = if n >= 3 && n_other > 0.0 {
        (c13 / 2.0) / (other / n_other)
    } else {
        f64::NAN
    };
    let mut md = String::new();
    let _ = writeln!(md, "| observation (paper Sec. IV-A) | ours |\n|---|---|");
    let _ = writeln!(md, "| largest position gain max diag(−L_P) vs factory P = 2000 | {pmax:.1} N m/rad ({:.1} % of 2000) |", 100.0 * pmax / 2000.0);
    let _ = writeln!(md, "| largest velocity gain max diag(−L_D) vs factory D = 500 | {dmax:.2} N m s/rad ({:.1} % of 500) |", 100.0 * dmax / 500.0);
    let _ = writeln!(
        md,
        "| gains low until late: mean diag gain, last 1/8 / first 5/8 of the reach | {:.1}× |",
        late / early
    );
    let _ = writeln!(
        md,
        "| diagonal dominance of L_P: mean |diagonal| / mean |off-diagonal| | {dominance:.1}× |"
    );
    let _ = writeln!(md, "| joint 1–joint 3 coupling: mean |L_P(1,3)|, |L_P(3,1)| / mean of the other off-diagonals | {coupling:.1}× |");
    let _ = writeln!(
        md,
        "\n![trajectories](fig5_trajectories.svg)\n\n![gains](fig5_gains.svg)"
    );
    sec.headline.insert("max_position_gain".into(), pmax);
    sec.headline.insert("max_velocity_gain".into(), dmax);
    sec.headline.insert("late_over_early".into(), late / early);
    sec.headline.insert("diagonal_dominance".into(), dominance);
    sec.headline.insert("coupling_13".into(), coupling);
    sec.files.push(policy_file(name, &tr.name, task, &r));
    sec.markdown = md;
    sec
}

fn variant(task: &Task, f: impl FnOnce(&mut ofc_costs::TaskConfig)) -> Task {
    task.variant(f).expect("variant of a valid task")
}

fn barriers(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::from(
        "| task | barriers | plan: max joint-limit violation [rad] | trials: max violation [rad] | plan error [mm] | iterations |\n|---|---|---|---|---|---|\n",
    );
    let mut panels = vec![];
    for (tr, task) in &exp.tasks {
        let variants: [(&str, Task); 3] = [
            (
                "none (w_pb = w_vb = 0)",
                variant(task, |c| {
                    c.weights.w_pb = 0.0;
                    c.weights.w_vb = 0.0;
                }),
            ),
            ("paper (w_pb = 50, w_vb = 100)", task.clone()),
            (
                "w_pb = 5e4, 0.02 rad margin, box QP",
                variant(task, |c| {
                    c.weights.w_pb = 5e4;
                    c.limits.position_margin = 0.02;
                    // With the stiff barrier the unbounded first phase of
                    // unconstrained-first wanders into a poor local minimum on the
                    // friction model (docs/ofc-costs.md); the box QP from the start does not.
                    c.solver.settings_mut().bounds_strategy = ilqg::BoundsStrategy::BoxQp;
                }),
            ),
        ];
        let plant = check_rate(task, &exp.plant);
        for (vi, (label, t)) in variants.iter().enumerate() {
            let (r, _) = solve(t, &format!("{} / {label}", tr.name));
            let eps = run_trials(t, &plant, trials, exp.config.seed, || {
                Box::new(OfcController { policy: &r.policy })
            });
            let exec: f64 = eps
                .iter()
                .map(|e| {
                    e.limit_violations(&t.limits.q_min, &t.limits.q_max, &t.limits.qd_max)
                        .0
                })
                .fold(0.0, f64::max);
            let _ = writeln!(
                md,
                "| {} | {label} | {:.4} | {:.4} | {:.2} | {} |",
                tr.name, r.max_position_violation, exec, r.error_mm, r.solution.iterations
            );
            sec.headline.insert(
                format!("{}.{vi}.plan_violation", tr.name),
                r.max_position_violation,
            );
            if vi < 2 {
                // The joint that leaves its limits most, plan vs its limits.
                let n = t.nq();
                let worst = (0..n)
                    .max_by(|&a, &b| {
                        let v = |j: usize| {
                            (0..=t.steps)
                                .map(|k| {
                                    (r.policy.x_nominal[k][j] - t.limits.q_max[j])
                                        .max(t.limits.q_min[j] - r.policy.x_nominal[k][j])
                                })
                                .fold(f64::MIN, f64::max)
                        };
                        v(a).total_cmp(&v(b))
                    })
                    .unwrap_or(0);
                let kk = t.steps;
                panels.push((
                    format!(
                        "{} q{} [rad], {}",
                        tr.name,
                        worst + 1,
                        if vi == 0 {
                            "no barriers"
                        } else {
                            "paper barriers"
                        }
                    ),
                    vec![
                        Series {
                            label: "plan".into(),
                            points: (0..=kk)
                                .map(|k| (k as f64, r.policy.x_nominal[k][worst]))
                                .collect(),
                            color: 0,
                            dashed: false,
                        },
                        Series {
                            label: "limits".into(),
                            points: vec![
                                (0.0, t.limits.q_max[worst]),
                                (kk as f64, t.limits.q_max[worst]),
                            ],
                            color: 3,
                            dashed: true,
                        },
                        Series {
                            label: String::new(),
                            points: vec![
                                (0.0, t.limits.q_min[worst]),
                                (kk as f64, t.limits.q_min[worst]),
                            ],
                            color: 3,
                            dashed: true,
                        },
                    ],
                ));
            }
            sec.files
                .push(policy_file(name, &format!("{}-{vi}", tr.name), t, &r));
        }
    }
    let _ = writeln!(md, "\n![barriers](fig4_barriers.svg)");
    sec.files.push((
        "fig4_barriers.svg".into(),
        line_panels(
            "Fig. 4: joint trajectories with and without the barrier terms",
            "time step k",
            &panels,
        ),
    ));
    sec.markdown = md;
    sec
}

fn compliance(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let (tr, task) = first_task(exp);
    let (r, _) = solve(task, &tr.name);
    let n = task.nq();
    let kk = task.steps;
    let qf = r.policy.x_nominal[kk][..n].to_vec();
    let mj = MinJerk {
        q0: task.q0.clone(),
        qf,
        duration: task.dt * kk as f64,
        dt: task.dt,
    };
    let mut data = Data::new(&task.model);
    wam_model::forward_kinematics(&task.model, &mut data, &r.policy.x_nominal[kk / 2][..n]);
    let a = data.tool_position();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    mj.sample(0.5 * mj.duration, &mut q, &mut qd, &mut qdd);
    wam_model::forward_kinematics(&task.model, &mut data, &q);
    let b = data.tool_position();
    let center = [
        (a[0] + b[0]) / 2.0,
        (a[1] + b[1]) / 2.0,
        (a[2] + b[2]) / 2.0,
    ];
    let half = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() / 2.0;
    let c = &exp.config.compliance;
    let mjc = &exp.config.min_jerk;
    let plant = PlantConfig {
        obstacle: Some(plant_sim::Obstacle {
            center,
            radius: half + c.margin,
            stiffness: c.stiffness,
            damping: c.damping,
        }),
        ..check_rate(task, &exp.plant)
    };
    let umax = task.limits.u_max.clone();
    let model = task.model.clone();
    let rows = [
        "ILQG (eq. 7-8)".to_string(),
        format!("min jerk, PD P={}, D={}", mjc.factory_p, mjc.stable_d),
        format!("min jerk, FF+PD P={}, D={}", mjc.factory_p, mjc.stable_d),
    ];
    let mut md = format!(
        "A compliant sphere (radius {:.3} m, {} N/m, {} N s/m) half way along both routes.\n\n| controller | peak contact force [N] | peak penetration [mm] | error after contact [mm] |\n|---|---|---|---|\n",
        half + c.margin,
        c.stiffness,
        c.damping
    );
    let mut panels = vec![];
    for (i, label) in rows.iter().enumerate() {
        let eps = run_trials(
            task,
            &plant,
            trials,
            exp.config.seed,
            || -> Box<dyn Controller> {
                let (p, d) = (vec![mjc.factory_p; n], vec![mjc.stable_d; n]);
                match i {
                    0 => Box::new(OfcController { policy: &r.policy }),
                    1 => Box::new(MinJerkPd::pd(mj.clone(), p, d, umax.clone())),
                    _ => Box::new(MinJerkPd::feedforward_pd(
                        mj.clone(),
                        p,
                        d,
                        umax.clone(),
                        model.clone(),
                    )),
                }
            },
        );
        let f: Vec<f64> = eps.iter().map(|e| e.peak_contact().0).collect();
        let p: Vec<f64> = eps.iter().map(|e| 1e3 * e.peak_contact().1).collect();
        let err: Vec<f64> = eps
            .iter()
            .map(|e| e.final_error_mm(task.target_position))
            .collect();
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {} |",
            pm(&f, 1),
            pm(&p, 1),
            pm(&err, 1)
        );
        sec.headline
            .insert(format!("row{i}.peak_force"), mean_std(&f).0);
        let ep = &eps[0];
        panels.push((
            "contact force [N]".to_string(),
            Series {
                label: label.clone(),
                points: (ep.reach_start..ep.reach_end)
                    .map(|s| ((s - ep.reach_start) as f64, ep.contact_force[s]))
                    .collect(),
                color: i,
                dashed: false,
            },
        ));
    }
    let series: Vec<Series> = panels.into_iter().map(|(_, s)| s).collect();
    sec.files.push((
        "fig7_contact.svg".into(),
        line_panels(
            "Fig. 7: contact force against the balloon (trial 1)",
            "time step k",
            &[("force [N]".into(), series)],
        ),
    ));
    let ratio = sec.headline["row1.peak_force"] / sec.headline["row0.peak_force"];
    sec.headline.insert("pd_over_ilqg_force".into(), ratio);
    let _ = writeln!(
        md,
        "\nPeak force of high-gain PD / ILQG: **{ratio:.1}×**.\n\n![contact](fig7_contact.svg)"
    );
    sec.files.push(policy_file(name, &tr.name, task, &r));
    sec.markdown = md;
    sec
}

fn computation(exp: &Experiment) -> Section {
    let mut sec = Section::default();
    let cc = &exp.config.computation;
    let mut md = String::from(
        "| task | method | iterations | time [ms] | ms / iteration | linearise ms / iteration | final cost |\n|---|---|---|---|---|---|---|\n",
    );
    let mut stiffness = vec![];
    for (tr, task) in &exp.tasks {
        let row = |md: &mut String, label: &str, r: &ReachResult| {
            let s = &r.solution;
            let it = s.iterations.max(1) as f64;
            let _ = writeln!(
                md,
                "| {} | {label} | {} | {:.0} | {:.2} | {:.3} | {:.4} |",
                tr.name,
                s.iterations,
                1e3 * s.timings.total_s,
                1e3 * s.timings.total_s / it,
                1e3 * s.timings.linearize_s / it,
                r.cost.total
            );
        };
        let (cold, _) = solve(task, &format!("{} cold", tr.name));
        row(
            &mut md,
            "from gravity compensation, dt = 0.002, analytic",
            &cold,
        );
        // Coarse to fine (Sec. IV-C): dt = T/coarse, resample, refine.
        let coarse_task = variant(task, |c| c.horizon.steps = cc.coarse_steps);
        let stiffest = |t: &Task| {
            let s = t.friction_stiffness();
            let j = (0..s.len())
                .max_by(|&a, &b| s[a].total_cmp(&s[b]))
                .unwrap_or(0);
            format!(
                "{:.2} at dt = {:.3} (`{}`; stable from {} sub-steps)",
                s.get(j).copied().unwrap_or(0.0),
                t.dt,
                t.model.joints[j].name,
                t.stable_substeps()
            )
        };
        stiffness.push(format!(
            "{}: {}, {}",
            tr.name,
            stiffest(task),
            stiffest(&coarse_task)
        ));
        let t0 = Instant::now();
        let (coarse, _) = solve(&coarse_task, &format!("{} coarse", tr.name));
        let mut guess = vec![0.0; task.steps * task.nq()];
        ilqg::resample_controls(
            coarse.solution.u_nominal(),
            task.nq(),
            coarse_task.dt,
            task.dt,
            task.steps,
            ilqg::Interpolation::ZeroOrderHold,
            &mut guess,
        );
        let problem = task.problem();
        let mut solver =
            ilqg::Solver::new(&problem, task.settings.clone()).expect("valid settings");
        let fine = solver
            .solve(&problem, &guess, &mut ())
            .expect("valid guess")
            .clone();
        let total = t0.elapsed().as_secs_f64();
        let fine = task.report(&problem, fine);
        row(
            &mut md,
            &format!(
                "coarse dt = {:.3}: {} iterations, then",
                coarse_task.dt, coarse.solution.iterations
            ),
            &coarse,
        );
        row(
            &mut md,
            "refinement at dt = 0.002 from the resampled coarse solution",
            &fine,
        );
        let _ = writeln!(
            md,
            "| {} | coarse to fine, total | {} | {:.0} | | | |",
            tr.name,
            coarse.solution.iterations + fine.solution.iterations,
            1e3 * total
        );
        sec.headline.insert(
            format!("{}.refinement_iterations", tr.name),
            fine.solution.iterations as f64,
        );
        sec.headline.insert(
            format!("{}.cold_iterations", tr.name),
            cold.solution.iterations as f64,
        );
        // Finite differences (the paper's choice) vs analytic derivatives, like for
        // like: the same capped number of iterations from the same start (the early
        // iterations need more line-search trials than the average of a whole
        // solve), and the linearisation of the same trajectory, the converged
        // analytic plan, best of LINEARISE_REPEATS.
        let capped = |d: ofc_costs::Derivatives| {
            variant(task, |c| {
                c.solver.derivatives = d;
                c.solver.settings_mut().max_iterations = cc.fd_max_iterations;
            })
        };
        let an_task = capped(ofc_costs::Derivatives::Analytic);
        let fd_task = capped(ofc_costs::Derivatives::FiniteDifference);
        let (an, _) = solve(&an_task, &format!("{} analytic, capped", tr.name));
        let (fd, _) = solve(&fd_task, &format!("{} finite differences", tr.name));
        for (label, r) in [("analytic", &an), ("finite differences", &fd)] {
            row(
                &mut md,
                &format!("{label} (capped at {} iterations)", cc.fd_max_iterations),
                r,
            );
        }
        let per_total =
            |r: &ReachResult| r.solution.timings.total_s / r.solution.iterations.max(1) as f64;
        let it_ratio = per_total(&fd) / per_total(&an);
        let lin_an = best_linearisation(&an_task, cold.solution.u_nominal());
        let lin_fd = best_linearisation(&fd_task, cold.solution.u_nominal());
        let lin_ratio = lin_fd / lin_an;
        sec.headline
            .insert(format!("{}.fd_linearize_speedup", tr.name), lin_ratio);
        sec.headline
            .insert(format!("{}.fd_iteration_speedup", tr.name), it_ratio);
        let _ = writeln!(
            md,
            "| {} | analytic vs finite differences (linearisation: {:.2} vs {:.2} ms, best of {LINEARISE_REPEATS} along the plan) | | | **{it_ratio:.1}× per iteration** | **{lin_ratio:.1}× per linearisation** | |",
            tr.name,
            1e3 * lin_an,
            1e3 * lin_fd
        );
    }
    let _ = writeln!(md, "\nPaper: refinement 2–4 iterations; analytic derivatives ≥ 10× faster; 2–5 s per 7-DoF solve (2008 laptop, finite differences).");
    let _ = writeln!(
        md,
        "\nLargest friction stiffness h·b'(0)·(M⁻¹)_ii of one explicit Euler step at rest (from 2 the step is unstable, docs/ofc-costs.md): {}.",
        stiffness.join("; ")
    );
    sec.markdown = md;
    sec
}

/// Repeats of the linearisation timing in the computational-cost experiment.
const LINEARISE_REPEATS: usize = 20;

/// The shortest of [`LINEARISE_REPEATS`] linearisations (s) of `task`'s problem
/// along the plan `u` (one iteration from it: at a converged plan, the same).
fn best_linearisation(task: &Task, u: &[f64]) -> f64 {
    let problem = task.problem();
    let mut settings = task.settings.clone();
    settings.max_iterations = 1;
    let mut solver = ilqg::Solver::new(&problem, settings).expect("valid settings");
    solver.solve(&problem, u, &mut ()).expect("valid controls");
    (0..LINEARISE_REPEATS)
        .map(|_| {
            let t = Instant::now();
            let finite = solver.bench_linearize(&problem);
            assert!(finite, "the plan linearises to finite values");
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn intervention(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let mjc = &exp.config.min_jerk;
    let mut md = String::from(
        "| task | controller | posture variance, task space [rad²] | null space [rad²] | null-space share | tool variance [mm²] |\n|---|---|---|---|---|---|\n",
    );
    for (tr, task) in &exp.tasks {
        let (r, _) = solve(task, &tr.name);
        let n = task.nq();
        let kk = task.steps;
        let mj = MinJerk {
            q0: task.q0.clone(),
            qf: r.policy.x_nominal[kk][..n].to_vec(),
            duration: task.dt * kk as f64,
            dt: task.dt,
        };
        let plant = check_rate(task, &exp.plant);
        let umax = task.limits.u_max.clone();
        let model = task.model.clone();
        let runs: Vec<(&str, Vec<Episode>)> = vec![
            (
                "ILQG",
                run_trials(task, &plant, trials, exp.config.seed, || {
                    Box::new(OfcController { policy: &r.policy })
                }),
            ),
            (
                "FF+PD (2000, 40)",
                run_trials(task, &plant, trials, exp.config.seed, || {
                    Box::new(MinJerkPd::feedforward_pd(
                        mj.clone(),
                        vec![mjc.factory_p; n],
                        vec![mjc.stable_d; n],
                        umax.clone(),
                        model.clone(),
                    ))
                }),
            ),
        ];
        for (label, eps) in runs {
            let finals: Vec<Vec<f64>> = eps
                .iter()
                .map(|e| e.state(e.reach_end)[..n].to_vec())
                .collect();
            let s = intervention_split(&task.model, &finals);
            let _ = writeln!(
                md,
                "| {} | {label} | {:.3e} | {:.3e} | {:.2} | {:.3} |",
                tr.name,
                s.task_variance,
                s.null_variance,
                s.null_share,
                1e6 * s.tool_variance
            );
            sec.headline.insert(
                format!(
                    "{}.{}.null_share",
                    tr.name,
                    label.split(' ').next().unwrap_or("?")
                ),
                s.null_share,
            );
        }
    }
    sec.markdown = md;
    sec
}
