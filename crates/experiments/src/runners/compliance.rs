//! Fig. 7: contact with a compliant obstacle on the path.

use super::*;

pub(super) fn compliance(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let (tr, task) = first_task(exp);
    let (r, _) = solve(task, &tr.name);
    let n = task.nq();
    let kk = task.steps;
    let qf = r.policy.x(kk)[..n].to_vec();
    let mj = MinJerk {
        q0: task.q0.clone(),
        qf,
        duration: task.dt * kk as f64,
        dt: task.dt,
    };
    let mut data = Data::new(&task.model);
    wam_model::forward_kinematics(&task.model, &mut data, &r.policy.x(kk / 2)[..n]);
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
        let err: Vec<f64> = final_errors_mm(task, &eps);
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
        figure_name(name, "contact"),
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
        "\nPeak force of high-gain PD / ILQG: **{ratio:.1}×**.\n\n![contact]({})",
        figure_name(name, "contact")
    );
    sec.files.push(policy_file(name, &tr.name, task, &r));
    sec.markdown = md;
    sec
}
