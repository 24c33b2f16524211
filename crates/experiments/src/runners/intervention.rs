//! The minimum-intervention principle: where the trial-to-trial spread goes, OFC against PD.

use super::*;

pub(super) fn intervention(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let mjc = &exp.config.min_jerk;
    let mut md = String::from(
        "| task | controller | posture variance, task space [rad²] | null space [rad²] | null-space share | tool variance [mm²] |\n|---|---|---|---|---|---|\n",
    );
    for (tr, task) in &exp.tasks {
        let (r, _) = solve(task, &tr.name);
        let n = task.nq();
        let plant = check_rate(task, &exp.plant);
        let runs: Vec<(&str, Vec<Episode>)> = vec![
            (
                "ILQG",
                run_policy(task, &plant, trials, exp.config.seed, &r.policy),
            ),
            (
                "FF+PD (2000, 40)",
                run_trials(task, &plant, trials, exp.config.seed, c_star(task, &r, mjc)),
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
