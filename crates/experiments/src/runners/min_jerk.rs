//! Fig. 6: minimum-jerk trajectories tracked by PD and feedforward + PD (conditions (a)–(d)) against ILQG.

use super::*;

pub(super) fn min_jerk(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let (tr, task) = first_task(exp);
    let (r, _) = solve(task, &tr.name);
    let n = task.nq();
    let qf = r.policy.x(task.steps)[..n].to_vec();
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
            None => run_policy(task, &plant, trials, exp.config.seed, &r.policy),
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
        let err: Vec<f64> = final_errors_mm(task, &eps);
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
    let _ = writeln!(
        md,
        "\n![error]({}) ![energy]({})\n\nRaw trials: [`{name}.csv`]({name}.csv).",
        figure_name(name, "error"),
        figure_name(name, "energy")
    );
    sec.files.push((
        figure_name(name, "error"),
        bars(
            "Fig. 6: final error, 10 trials (mean ± std)",
            "error [mm]",
            &err_bars,
        ),
    ));
    sec.files.push((
        figure_name(name, "energy"),
        bars(
            "Fig. 6: energy Σ|u| over the reach",
            "energy [N m]",
            &en_bars,
        ),
    ));
    sec.files.push((csv_name(name), csv));
    sec.files.push(policy_file(name, &tr.name, task, &r));
    sec.markdown = md;
    sec
}
