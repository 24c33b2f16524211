//! Fig. 4: plans with and without the joint-limit barriers.

use super::*;

/// The limit settings each task is solved with (no barriers, the paper's,
/// stiff, hard limits).
pub(super) const VARIANTS: usize = 4;

pub(super) fn barriers(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::from(
        "| task | barriers | plan: max joint-limit violation [rad] | trials: max violation [rad] | plan error [mm] | iterations |\n|---|---|---|---|---|---|\n",
    );
    let mut panels = vec![];
    for (tr, task) in &exp.tasks {
        let variants: [(&str, Task); VARIANTS] = [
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
                    c.settings_mut().bounds_strategy = ilqg::BoundsStrategy::BoxQp;
                }),
            ),
            (
                "hard limits (mode = \"hard\", no barriers)",
                variant(task, |c| c.limits.mode = ofc_costs::LimitsMode::Hard),
            ),
        ];
        let plant = check_rate(task, &exp.plant);
        for (vi, (label, t)) in variants.iter().enumerate() {
            let (r, _) = solve(t, &format!("{} / {label}", tr.name));
            let eps = run_policy(t, &plant, trials, exp.config.seed, &r.policy);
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
            sec.headline.insert(
                format!("{}.{vi}.plan_velocity_violation", tr.name),
                r.max_velocity_violation,
            );
            if vi < 2 {
                // The joint that leaves its limits most, plan vs its limits.
                let n = t.nq();
                let worst = (0..n)
                    .max_by(|&a, &b| {
                        let v = |j: usize| {
                            (0..=t.steps)
                                .map(|k| {
                                    (r.policy.x(k)[j] - t.limits.q_max[j])
                                        .max(t.limits.q_min[j] - r.policy.x(k)[j])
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
                            points: (0..=kk).map(|k| (k as f64, r.policy.x(k)[worst])).collect(),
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
    let fig = figure_name(name, "barriers");
    let _ = writeln!(md, "\n![barriers]({fig})");
    sec.files.push((
        fig,
        line_panels(
            "Fig. 4: joint trajectories with and without the barrier terms",
            "time step k",
            &panels,
        ),
    ));
    sec.markdown = md;
    sec
}
