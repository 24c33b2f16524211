//! Beyond the paper (issue #14): how each controller holds up on plants
//! further from the model — the fixed OFC policy, the policy of iLQG with its
//! stochastic terms (control-dependent noise), the task re-planned while the
//! arm moves (MPC, with an honest clock), and minimum jerk with
//! inverse-dynamics feedforward + PD (Fig. 6's c*).

use super::*;

/// One controller's trials on one plant: errors, energies, and (MPC) timing.
struct Cell {
    err: Vec<f64>,
    energy: Vec<f64>,
}

impl Cell {
    fn of(task: &Task, eps: &[Episode]) -> Self {
        Self {
            err: final_errors_mm(task, eps),
            energy: eps.iter().map(Episode::energy).collect(),
        }
    }
}

pub(super) fn robustness(exp: &Experiment, trials: usize) -> Section {
    let mut sec = Section::default();
    let rc = &exp.config.robustness;
    let seed = exp.config.seed;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Error [mm] and energy [N·m] over {trials} trials per cell. Stochastic terms: σ = {} on every joint's torque \
         (the plant's mass and friction errors as a relative torque error), solved from the fixed policy's plan \
         with the noise weights settled (`ilqg::NoiseWeights::Settled`). MPC: re-planned {}, \
         each plan applied from the tick after its measured compute time.\n",
        rc.control_noise,
        rc.mpc.describe(exp.tasks[0].1.steps, exp.tasks[0].1.dt),
    );
    let _ = write!(md, "| target | controller |");
    for (label, _) in &exp.plants {
        let _ = write!(md, " {label}: error | energy |");
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "|---|---|{}", "---|---|".repeat(exp.plants.len()));
    let mut timing_lines = vec![];
    let mut hold_lines: Vec<String> = vec![];
    let mut rounding = vec![];
    for (tr, task) in &exp.tasks {
        let n = task.nq();
        let (r, _) = solve(task, &tr.name);
        let noisy = variant(task, |c| {
            c.noise = Some(ofc_costs::NoiseConfig {
                control_dependent: vec![rc.control_noise; n],
                additive: None,
                start: ofc_costs::NoiseStart::Plan,
            });
        });
        // From the deterministic plan: the noise terms refine it (from gravity
        // compensation the solve ends in other near-equal optima, some of them
        // far worse on the plant; docs/performance.md).
        let (rs, _) = solve_from(
            &noisy,
            Some(r.solution.u_nominal()),
            &format!("{} (stochastic terms, from the plan)", tr.name),
        );
        let exp_name = &exp.config.name;
        sec.files.push(policy_file(
            exp_name,
            &format!("{}-fixed", tr.name),
            task,
            &r,
        ));
        sec.files.push(policy_file(
            exp_name,
            &format!("{}-stochastic", tr.name),
            &noisy,
            &rs,
        ));
        let mjc = &exp.config.min_jerk;
        let mut rows: Vec<(&str, Vec<Cell>)> = vec![
            ("OFC, fixed policy", vec![]),
            ("OFC, stochastic terms", vec![]),
            ("MPC", vec![]),
            ("(c*) FF+PD", vec![]),
        ];
        let mut mpc_timing = ofc_costs::MpcStats::default();
        for (label, cfg) in &exp.plants {
            let plant = cfg.at_period(task.dt).expect("checked when loaded");
            let fixed = run_policy(task, &plant, trials, seed, &r.policy);
            let stoch = run_policy(task, &plant, trials, seed, &rs.policy);
            let at = (label.as_str(), &plant, fixed.as_slice());
            let (mpc_cell, hold_line, timing) =
                mpc_cell(exp, (&tr.name, task), &r, at, trials, &mut sec);
            hold_lines.extend(hold_line);
            if let Some(t) = timing {
                mpc_timing.extend(&t);
            }
            let ffpd = run_trials(task, &plant, trials, seed, c_star(task, &r, mjc));
            for (row, cell) in rows.iter_mut().zip([
                Cell::of(task, &fixed),
                Cell::of(task, &stoch),
                mpc_cell,
                Cell::of(task, &ffpd),
            ]) {
                sec.headline.insert(
                    format!("{}.{}.{}.error_mm", tr.name, slug(row.0), slug(label)),
                    mean_std(&cell.err).0,
                );
                row.1.push(cell);
            }
        }
        for (label, cells) in &rows {
            let _ = write!(md, "| {} | {label} |", tr.name);
            for c in cells {
                let _ = write!(md, " {} | {} |", pm(&c.err, 2), pm(&c.energy, 0));
            }
            let _ = writeln!(md);
        }
        sec.headline.insert(
            format!("{}.mpc_p99_ms", tr.name),
            1e3 * mpc_timing.quantile(0.99),
        );
        timing_lines.push(format!("{}: {}", tr.name, mpc_timing.summary()));
        // Rounding sensitivity (issue #14): the same solve with the backward
        // pass's other product order, on the second plant (the heavier one).
        if n >= 7 && exp.plants.len() >= 2 {
            let line =
                rounding_sensitivity(exp, (&tr.name, task), &noisy, (&r, &rs), trials, &mut sec);
            rounding.push(line);
        }
    }
    let _ = writeln!(
        md,
        "\nMPC compute, single thread, measured on this run (re-plans of the hold included): {}.",
        timing_lines.join("; ")
    );
    if !hold_lines.is_empty() {
        let hold_s = exp.plants.first().map_or(0.0, |(_, c)| c.hold_after);
        let _ = writeln!(
            md,
            "\nAfter the {hold_s} s hold that follows the reach (mean error at its end): MPC keeps \
             re-planning a {} s window to the target (the receding hold, `[mpc] hold_knots`), the \
             fixed policy hands over to the model's gravity compensation: {}.",
            rc.mpc.hold_window_s(exp.tasks[0].1.dt),
            hold_lines.join("; ")
        );
    }
    if !rounding.is_empty() {
        let _ = writeln!(
            md,
            "\nRounding sensitivity: the same task solved with the backward pass's other product order \
             (`structured_products`), error on the plant before → after: {}.",
            rounding.join("; ")
        );
    }
    sec.markdown = md;
    sec
}

/// The fixed policy, the stochastic terms and MPC on the second plant, solved
/// with the backward pass's other product order (`structured_products`): the
/// report line, the differences into the headline.
fn rounding_sensitivity(
    exp: &Experiment,
    (name, task): (&str, &Task),
    noisy: &Task,
    (r, rs): (&ReachResult, &ReachResult),
    trials: usize,
    sec: &mut Section,
) -> String {
    let (rc, seed) = (&exp.config.robustness, exp.config.seed);
    let (label, cfg) = &exp.plants[1];
    let plant = cfg.at_period(task.dt).expect("checked when loaded");
    let other = |t: &Task| variant(t, |c| c.settings_mut().structured_products = true);
    let (r2, _) = solve(&other(task), &format!("{} (other rounding)", name));
    let (rs2, _) = solve_from(
        &other(noisy),
        Some(r2.solution.u_nominal()),
        &format!("{} (stochastic, other rounding)", name),
    );
    let mean_err = |p: &ilqg::AffinePolicy| {
        mean_std(&Cell::of(task, &run_policy(task, &plant, trials, seed, p)).err).0
    };
    let mpc_err = |p: &ilqg::AffinePolicy| {
        let mut e = vec![];
        let _ = crate::mpc::mpc_trials(task, p, &plant, trials, seed, &rc.mpc, &mut |_, ep| {
            e.push(ep.final_error_mm(task.target_position));
        });
        mean_std(&e).0
    };
    let rows = [
        ("fixed policy", mean_err(&r.policy), mean_err(&r2.policy)),
        (
            "stochastic terms",
            mean_err(&rs.policy),
            mean_err(&rs2.policy),
        ),
        ("MPC", mpc_err(&r.policy), mpc_err(&r2.policy)),
    ];
    let cells: Vec<String> = rows
        .iter()
        .map(|(what, a, b)| format!("{what} {a:.2} → {b:.2} mm (Δ {:.2})", (a - b).abs()))
        .collect();
    for (what, a, b) in rows {
        sec.headline.insert(
            format!("{}.rounding_delta_mm.{}", name, slug(what)),
            (a - b).abs(),
        );
    }
    format!("{} on {label}: {}", name, cells.join("; "))
}

/// MPC's trials of one task on one plant: its cell, the line on the hold
/// after the reach (with `hold_knots`), and the re-plans' cost (`None` if
/// MPC could not run, with a warning).
fn mpc_cell(
    exp: &Experiment,
    (name, task): (&str, &Task),
    r: &ReachResult,
    (label, plant, fixed): (&str, &PlantConfig, &[Episode]),
    trials: usize,
    sec: &mut Section,
) -> (Cell, Option<String>, Option<ofc_costs::MpcStats>) {
    let (rc, seed) = (&exp.config.robustness, exp.config.seed);
    let mut mpc_eps = vec![];
    let mut mpc_hold = vec![];
    let timing = crate::mpc::mpc_trials(
        task,
        &r.policy,
        plant,
        trials,
        seed,
        &rc.mpc,
        &mut |_, ep| {
            mpc_eps.push(Cell::of(task, std::slice::from_ref(ep)));
            mpc_hold.push(ep.end_error_mm(task.target_position));
        },
    );
    let mut hold_line = None;
    if rc.mpc.hold_knots > 0 && !mpc_hold.is_empty() {
        let gravity: Vec<f64> = fixed
            .iter()
            .map(|ep| ep.end_error_mm(task.target_position))
            .collect();
        let (a, b) = (mean_std(&mpc_hold).0, mean_std(&gravity).0);
        sec.headline
            .insert(format!("{}.mpc_after_hold_mm.{}", name, slug(label)), a);
        hold_line = Some(format!(
            "{} on {label}: MPC {a:.2} mm, fixed policy then gravity compensation {b:.2} mm",
            name
        ));
    }
    match timing {
        Ok(t) => {
            let cell = Cell {
                err: mpc_eps.iter().flat_map(|c| c.err.clone()).collect(),
                energy: mpc_eps.iter().flat_map(|c| c.energy.clone()).collect(),
            };
            (cell, hold_line, Some(t))
        }
        Err(e) => {
            crate::console::warn(format_args!("{}: MPC on {label}: {e}", name));
            let cell = Cell {
                err: vec![f64::NAN],
                energy: vec![f64::NAN],
            };
            (cell, hold_line, None)
        }
    }
}
