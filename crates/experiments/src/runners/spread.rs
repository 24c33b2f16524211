//! Tables III–IV's spread: each row solved again from starts that differ from
//! its own at rounding level (`[reaching] perturbed_starts`), each run on the
//! plant, and the range of its figures.

use super::*;

/// One solve of a row and its plant trials.
pub(super) struct Draw {
    iterations: usize,
    cost: f64,
    plan_error_mm: f64,
    plant_error_mm: f64,
    excursion: f64,
}

impl Draw {
    /// The solve `r`, its trials' final errors (mm) and the largest
    /// |q − q̄| of its trials.
    pub(super) fn of(r: &ReachResult, errors_mm: &[f64], excursion: f64) -> Self {
        Self {
            iterations: r.solution.iterations,
            cost: r.solution.cost,
            plan_error_mm: r.error_mm,
            plant_error_mm: mean_std(errors_mm).0,
            excursion,
        }
    }
}

/// The controls `guess` moved by ε·s·ξ each, ξ uniform in [−1, 1) from
/// `seed`, s the largest |control| of the guess (1 N m for a guess of zeros):
/// at rounding level for every control, including those the guess sets to 0.
fn perturbed(guess: &[f64], eps: f64, seed: u64) -> Vec<f64> {
    let largest = guess.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = eps * if largest > 0.0 { largest } else { 1.0 };
    let mut rng = plant_sim::Rng::new(seed);
    guess
        .iter()
        .map(|v| v + scale * (2.0 * rng.uniform() - 1.0))
        .collect()
}

/// The smallest and largest of each figure over a row's starts.
pub(super) struct Spread {
    row: String,
    iterations: (usize, usize),
    cost: (f64, f64),
    plan_error_mm: (f64, f64),
    plant_error_mm: (f64, f64),
    excursion: (f64, f64),
}

/// `[reaching] perturbed_starts` more solves of a row, from its initial guess
/// [`perturbed`] by ε, with `first` (the row's own solve); the ranges go into
/// the headline as `<row>.spread.*`.
pub(super) fn measure(
    exp: &Experiment,
    row: &str,
    task: &Task,
    plant: &PlantConfig,
    trials: usize,
    first: Draw,
    sec: &mut Section,
) -> Spread {
    let rc = &exp.config.reaching;
    let mut draws = vec![first];
    for d in 1..=rc.perturbed_starts {
        // The guess of the task the solve starts from (with a coarse stage,
        // the coarse task's), perturbed.
        let start = |t: &Task| perturbed(&t.initial_guess(), rc.perturbation, d as u64);
        let (r, _) = solve_start(task, &start, &format!("{row}, perturbed start {d}"));
        let eps = run_policy(task, plant, trials, exp.config.seed, &r.policy);
        let excursion = largest_excursion(task, &r, &eps).0;
        draws.push(Draw::of(&r, &final_errors_mm(task, &eps), excursion));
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
    let s = Spread {
        row: row.to_string(),
        iterations: (lo as usize, hi as usize),
        cost: range(&|d| d.cost),
        plan_error_mm: range(&|d| d.plan_error_mm),
        plant_error_mm: range(&|d| d.plant_error_mm),
        excursion: range(&|d| d.excursion),
    };
    for (key, v) in [
        ("iterations_min", lo),
        ("iterations_max", hi),
        ("plant_error_mm_min", s.plant_error_mm.0),
        ("plant_error_mm_max", s.plant_error_mm.1),
    ] {
        sec.headline.insert(format!("{row}.spread.{key}"), v);
    }
    s
}

/// The spread table (empty without perturbed starts).
pub(super) fn table(exp: &Experiment, trials: usize, spreads: &[Spread]) -> String {
    let mut md = String::new();
    if !spreads.is_empty() {
        let rc = &exp.config.reaching;
        let _ = writeln!(
            md,
            "\nThe same rows from {} starts: the initial guess, and {} copies with every control moved by ε·s·ξ (ε = {:e}, s the largest control of the guess, ξ uniform in [−1, 1), one seed per start), each run on the plant for {trials} trials like the row. What varies here is rounding, not the problem:\n",
            rc.perturbed_starts + 1,
            rc.perturbed_starts,
            rc.perturbation
        );
        let _ = writeln!(md, "| target | ILQG iterations | cost: largest − smallest | plan error [mm] | error on the plant [mm], mean of the trials | largest \\|q − q̄\\| on the plant [rad] |");
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        for s in spreads {
            let _ = writeln!(
                md,
                "| {} | {} – {} | {:.4} ({:.1e} of it) | {:.2} – {:.2} | {:.2} – {:.2} | {:.3} – {:.3} |",
                s.row,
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
    md
}

#[cfg(test)]
mod tests {
    use super::perturbed;

    #[test]
    fn every_control_moves_at_rounding_level_even_where_the_guess_is_zero() {
        let guess = [0.0, 10.0, -2.0, 0.0];
        let u = perturbed(&guess, 1e-12, 3);
        for (a, b) in u.iter().zip(&guess) {
            assert!(a != b, "{a} unchanged");
            assert!((a - b).abs() <= 1e-12 * 10.0, "{a} vs {b}");
        }
        assert_eq!(u, perturbed(&guess, 1e-12, 3), "one seed, one start");
        assert_ne!(u, perturbed(&guess, 1e-12, 4));
        let zeros = perturbed(&[0.0; 3], 1e-12, 1);
        assert!(zeros.iter().all(|v| *v != 0.0 && v.abs() <= 1e-12));
    }
}
