//! Fig. 5: the ILQG plan, the executed trials and the feedback gains.

use super::*;

pub(super) fn gains(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let name = &exp.config.name;
    let (tr, task) = first_task(exp);
    let (r, _) = solve(task, &tr.name);
    let plant = check_rate(task, &exp.plant);
    let eps = run_policy(task, &plant, trials, exp.config.seed, &r.policy);
    let n = task.nq();
    let kk = task.steps;
    let l = &r.policy;
    sec.files.push((
        figure_name(name, "trajectories"),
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
                    points: (0..kk).map(|k| (k as f64, -l.gain(k)[(j, j)])).collect(),
                    color: 2,
                    dashed: false,
                },
                Series {
                    label: "−L_D(i,i) [N m s/rad]".into(),
                    points: (0..kk)
                        .map(|k| (k as f64, -l.gain(k)[(j, n + j)]))
                        .collect(),
                    color: 3,
                    dashed: false,
                },
            ],
        ));
    }
    sec.files.push((
        figure_name(name, "gains"),
        line_panels("Fig. 5: feedback gains over time", "time step k", &panels),
    ));
    // The paper's observations, in numbers.
    let (pmax, dmax) = max_diagonal_gains(&r.policy);
    let diag_mean = |range: std::ops::Range<usize>| {
        let m = range.len() as f64;
        range
            .map(|k| (0..n).map(|j| l.gain(k)[(j, j)].abs()).sum::<f64>() / n as f64)
            .sum::<f64>()
            / m
    };
    let early = diag_mean(0..(kk * 5 / 8));
    let late = diag_mean((kk * 7 / 8)..kk);
    let (mut dsum, mut osum, mut c13, mut other) = (0.0, 0.0, 0.0, 0.0);
    let mut n_other = 0.0;
    for k in 0..l.horizon() {
        let lk = l.gain(k);
        for i in 0..n {
            for j in 0..n {
                let v = lk[(i, j)].abs();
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
        "\n![trajectories]({})\n\n![gains]({})",
        figure_name(name, "trajectories"),
        figure_name(name, "gains")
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
