//! Tables II and III: ILQG reaches on the plant, error and energy per target.

use super::*;

pub(super) fn reaching(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let _ = writeln!(md, "| target | error [mm] ours | error [mm] paper | energy [N·m] ours | energy [N·m] paper | ILQG iterations ours | paper | solve time [ms] | ms / iteration | plan: limit excursion [rad / rad/s] | plan error [mm] | largest \\|q − q̄\\| on the plant [rad] | largest L_D(i,i) [N m s/rad] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = CSV_HEADER.to_string();
    let mut limits = vec![];
    let mut spread = vec![];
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
            "| {} | {} | {} | {} | {} | {} | {} | {:.0} | {:.2} | {} / {} | {:.2} | {excursion:.3} (`{}`) | {gain:+.2} (`{}`) |",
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
            1e3 * solve_s / r.solution.iterations.max(1) as f64,
            crate::console::num(r.max_position_violation, 3),
            crate::console::num(r.max_velocity_violation, 3),
            r.error_mm,
            joint(ej),
            joint(gj)
        );
        sec.headline
            .insert(format!("{}.largest_excursion_rad", tr.name), excursion);
        sec.headline.insert(
            format!("{}.plan_position_violation_rad", tr.name),
            r.max_position_violation,
        );
        sec.headline.insert(
            format!("{}.plan_velocity_violation_rad_s", tr.name),
            r.max_velocity_violation,
        );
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
        if exp.config.reaching.perturbed_starts > 0 {
            let first = Draw {
                iterations: r.solution.iterations,
                cost: r.solution.cost,
                plan_error_mm: r.error_mm,
                plant_error_mm: me,
                excursion,
            };
            let s = start_spread(exp, &tr.name, task, &plant, trials, first);
            for (key, v) in [
                ("iterations_min", s.iterations.0 as f64),
                ("iterations_max", s.iterations.1 as f64),
                ("plant_error_mm_min", s.plant_error_mm.0),
                ("plant_error_mm_max", s.plant_error_mm.1),
            ] {
                sec.headline.insert(format!("{}.spread.{key}", tr.name), v);
            }
            spread.push((tr.name.clone(), s));
        }
    }
    sec.files.push((csv_name(name), csv));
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
        "\nJoint limits along the plans (soft barriers, eq. 14, except the rows 'hard limits'): {}.",
        limits.join("; ")
    );
    if !spread.is_empty() {
        let rc = &exp.config.reaching;
        let _ = writeln!(
            md,
            "\nThe same rows from {} starts: the initial guess, and {} copies with every control multiplied by 1 + ε·ξ (ε = {:e}, ξ uniform in [−1, 1), one seed per start), each run on the plant for {trials} trials like the row. What varies here is rounding, not the problem:\n",
            rc.perturbed_starts + 1,
            rc.perturbed_starts,
            rc.perturbation
        );
        let _ = writeln!(md, "| target | ILQG iterations | cost: largest − smallest | plan error [mm] | error on the plant [mm], mean of the trials | largest \\|q − q̄\\| on the plant [rad] |");
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        for (row, s) in &spread {
            let _ = writeln!(
                md,
                "| {row} | {} – {} | {:.4} ({:.1e} of it) | {:.2} – {:.2} | {:.2} – {:.2} | {:.3} – {:.3} |",
                s.iterations.0,
                s.iterations.1,
                s.cost.1 - s.cost.0,
                (s.cost.1 - s.cost.0) / s.cost.0,
                s.plan_error_mm.0,
                s.plan_error_mm.1,
                s.plant_error_mm.0,
                s.plant_error_mm.1,
                s.excursion.0,
                s.excursion.1
            );
        }
    }
    let _ = writeln!(md, "\nRaw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}

/// One solve of a row and its plant trials.
struct Draw {
    iterations: usize,
    cost: f64,
    plan_error_mm: f64,
    plant_error_mm: f64,
    excursion: f64,
}

/// The smallest and largest of each figure over a row's starts.
struct Spread {
    iterations: (usize, usize),
    cost: (f64, f64),
    plan_error_mm: (f64, f64),
    plant_error_mm: (f64, f64),
    excursion: (f64, f64),
}

/// `[reaching] perturbed_starts` more solves of a row, from its initial guess
/// with each control multiplied by 1 + ε·ξ, with `first` (the row's own solve).
fn start_spread(
    exp: &Experiment,
    row: &str,
    task: &Task,
    plant: &PlantConfig,
    trials: usize,
    first: Draw,
) -> Spread {
    let rc = &exp.config.reaching;
    let guess = task.initial_guess();
    let mut draws = vec![first];
    for d in 1..=rc.perturbed_starts {
        let mut rng = plant_sim::Rng::new(d as u64);
        let u: Vec<f64> = guess
            .iter()
            .map(|v| v * (1.0 + rc.perturbation * (2.0 * rng.uniform() - 1.0)))
            .collect();
        let (r, _) = solve_from(task, Some(&u), &format!("{row}, perturbed start {d}"));
        let eps = run_trials(task, plant, trials, exp.config.seed, || {
            Box::new(OfcController { policy: &r.policy })
        });
        let err: Vec<f64> = eps
            .iter()
            .map(|e| e.final_error_mm(task.target_position))
            .collect();
        draws.push(Draw {
            iterations: r.solution.iterations,
            cost: r.solution.cost,
            plan_error_mm: r.error_mm,
            plant_error_mm: mean_std(&err).0,
            excursion: largest_excursion(task, &r, &eps).0,
        });
    }
    let range = |f: &dyn Fn(&Draw) -> f64| {
        draws
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (lo, hi) = range(&|d| d.iterations as f64);
    Spread {
        iterations: (lo as usize, hi as usize),
        cost: range(&|d| d.cost),
        plan_error_mm: range(&|d| d.plan_error_mm),
        plant_error_mm: range(&|d| d.plant_error_mm),
        excursion: range(&|d| d.excursion),
    }
}
