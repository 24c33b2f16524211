//! Table IV: reaches to targets with an end-effector orientation.

use super::*;

pub(super) fn orientation(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let mut md = String::new();
    let mut csv =
        String::from("experiment,row,trial,seed,error_mm,energy_Nm,yaw_rad,pitch_rad,roll_rad\n");
    let mut spreads = vec![];
    let mut kkt_rows = vec![];
    for (tr, task) in &exp.tasks {
        let (r, solve_s) = solve(task, &tr.name);
        let plant = check_rate(task, &exp.plant);
        let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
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
        let (excursion, ej) = largest_excursion(task, &r, &eps);
        let (gain, gj) = largest_velocity_gain(&r.policy);
        let joint = |j: usize| task.model.joints[j].name.as_str();
        let _ = writeln!(
            md,
            "**{}** (ILQG: {} in {:.0} ms, {:.2} ms each at K; plan: position error {:.2} mm, yaw/pitch/roll error {:.4} / {:.4} / {:.4} rad, largest L_D(i,i) {gain:+.2} N m s/rad (`{}`); largest |q − q̄| on the plant {excursion:.3} rad (`{}`); joint limits: {})\n",
            tr.name, iterations_text(&r), 1e3 * solve_s, ms_per_iteration(&r, solve_s), r.error_mm, plan_ypr[0].abs(), plan_ypr[1].abs(), plan_ypr[2].abs(),
            joint(gj), joint(ej),
            plan_limits(task, &r)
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
        sec.headline.insert(
            format!("{}.iterations", tr.name),
            r.solution.iterations as f64,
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
        if exp.config.reaching.perturbed_starts > 0 {
            let first = spread::Draw::of(&r, &err, excursion);
            spreads.push(spread::measure(
                exp, &tr.name, task, &plant, trials, first, &mut sec,
            ));
        }
        if kkt_rule::applies(task) {
            kkt_rows.push(kkt_rule::measure(
                exp,
                &tr.name,
                task,
                &plant,
                trials,
                (&r, solve_s),
                &mut sec,
            ));
        }
    }
    sec.files.push((csv_name(name), csv));
    md.push_str(&spread::table(exp, trials, &spreads));
    md.push_str(&kkt_rule::table(&kkt_rows, trials));
    md.push('\n');
    let _ = writeln!(md, "Raw trials: [`{name}.csv`]({name}.csv).");
    sec.markdown = md;
    sec
}
