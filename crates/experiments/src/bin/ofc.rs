//! `ofc`: optimal feedback control (iLQG) for URDF robot arms, from the command line.
//!
//! ```text
//! ofc solve TASK.toml -o policy.json [--plot plan.svg] [--force]
//! ofc simulate policy.json --task TASK.toml [--plant PLANT.toml] [--trials N] [--plot trials.svg] [--force]
//! ofc run EXPERIMENT.toml [--out DIR] [--trials N] [--force]
//! ofc run-all DIR [--out DIR] [--trials N] [--force]
//! ofc check-model ROBOT.urdf [--tip LINK] [--q0 ...] [--target name=x,y,z]
//! ```

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use experiments::{ExperimentError, PolicyFile};

#[derive(Parser)]
#[command(
    name = "ofc",
    version,
    about = "Optimal feedback control (iLQG) for URDF robot arms"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve one reaching task, print the iteration table and save the policy.
    Solve {
        /// The task file (TOML).
        task: PathBuf,
        /// Where to write the policy (ofc-policy/1 JSON).
        #[arg(short, long)]
        output: PathBuf,
        /// Also draw the plan (joint angles with their limits, velocities,
        /// torques, feedback gains) into this SVG file.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Overwrite existing output files.
        #[arg(long)]
        force: bool,
        /// Do not print the iteration table.
        #[arg(long)]
        quiet: bool,
    },
    /// Run a saved policy on the simulated plant and print error/energy statistics.
    Simulate {
        /// The policy file.
        policy: PathBuf,
        /// The task it was solved for (robot model, start, target, limits).
        #[arg(long)]
        task: PathBuf,
        /// Plant file (TOML); default: the default plant.
        #[arg(long)]
        plant: Option<PathBuf>,
        /// Number of seeded trials.
        #[arg(long, default_value_t = 10)]
        trials: usize,
        /// Seed of the first trial.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also draw the executed trials against the plan, joint by joint, into
        /// this SVG file.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Overwrite an existing plot file.
        #[arg(long)]
        force: bool,
    },
    /// Run one experiment and write its part of the report.
    Run {
        /// The experiment file.
        experiment: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Trials per row (default: the experiment's).
        #[arg(long)]
        trials: Option<usize>,
        /// Overwrite an existing report.
        #[arg(long)]
        force: bool,
    },
    /// Run every experiment of a directory and write results.md.
    RunAll {
        /// The directory of experiment files.
        dir: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "docs/results")]
        out: PathBuf,
        /// Trials per row (default: each experiment's).
        #[arg(long)]
        trials: Option<usize>,
        /// Overwrite an existing report.
        #[arg(long)]
        force: bool,
    },
    /// Solve the WAM reaching problems (Crocoddyl-comparable and the paper's) and print the timings.
    Bench {
        /// Also write the rows as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Overwrite an existing JSON file.
        #[arg(long)]
        force: bool,
        /// Crocoddyl's summary JSON (from ../shared/bench/run_all.sh): also report
        /// when our cost first reached FDDP's final cost.
        #[arg(long)]
        crocoddyl: Option<PathBuf>,
    },
    /// Load a URDF arm and print joints, limits, mass, tool position, g(q0) and diag M(q0).
    CheckModel {
        /// The robot's URDF file.
        urdf: PathBuf,
        /// The tip link (tool frame).
        #[arg(long, default_value = "tool")]
        tip: String,
        /// Joint configuration q0, comma-separated (rad); padded with zeros.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        q0: Vec<f64>,
        /// A target "name=x,y,z" (m) to report the tool's distance to; repeatable.
        #[arg(long = "target")]
        targets: Vec<String>,
    },
}

fn parse_target(s: &str) -> Result<(String, [f64; 3]), ExperimentError> {
    let bad = |m: String| ExperimentError::Invalid {
        what: format!("--target {s:?}"),
        message: m,
    };
    let (name, xyz) = s
        .split_once('=')
        .ok_or_else(|| bad("expected name=x,y,z".into()))?;
    let v: Vec<f64> = xyz
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| bad(e.to_string()))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad("expected three finite numbers".into()));
    }
    Ok((name.to_string(), [v[0], v[1], v[2]]))
}

/// One explicit step of dt on a light joint with a steep friction slope is
/// unstable at rest: the model oscillates where the arm stops, and the plan's
/// feedback gains push that joint instead of damping it. The advice names only
/// settings that are allowed: the implicit step (the default), and sub-steps
/// when at most [`ofc_costs::MAX_SUBSTEPS`] of them suffice.
fn warn_unstable_integration(t: &ofc_costs::Task) {
    let needed = t.stable_substeps();
    if needed <= t.config.solver.substeps {
        return;
    }
    let stiff: Vec<String> = t
        .friction_stiffness()
        .iter()
        .enumerate()
        .filter(|(_, s)| **s >= t.stability_limit())
        .map(|(j, s)| format!("{} {s:.2}", t.model.joints[j].name))
        .collect();
    let or_substeps = if needed <= ofc_costs::MAX_SUBSTEPS {
        format!(" or [solver] substeps = {needed}")
    } else {
        String::new()
    };
    eprintln!(
        "warning: {} sub-step(s) of {:?} at dt = {} s are unstable at rest for the friction of {} \
         (h·b'(0)/M at or above {}: the discrete model oscillates where the arm stops and the feedback \
         gains there push instead of damp); set [solver] integrator = \"implicit-euler\" (the default){or_substeps} \
         (docs/ofc-costs.md)",
        t.config.solver.substeps,
        t.config.solver.integrator,
        t.dt,
        stiff.join(", "),
        t.stability_limit()
    );
}

/// A solve that did not converge still leaves a usable plan (its last accepted
/// iterate), except when it diverged: then no policy is written.
fn not_converged(solution: &ilqg::Solution) -> Result<(), ExperimentError> {
    use ilqg::Status;
    let why = match solution.status {
        Status::Converged => return Ok(()),
        Status::NonFinite => {
            return Err(ExperimentError::Invalid {
                what: "solve".into(),
                message: format!(
                "diverged: the dynamics or the cost became NaN or infinite after {} iterations; \
                     no policy written (try more [horizon] steps, i.e. a smaller dt)",
                solution.iterations
            ),
            })
        }
        Status::IterationLimit => "it reached [solver.settings] max_iterations",
        Status::TimeLimit => "it reached [solver.settings] time_limit_s",
        Status::RegularizationLimit => "Q_uu stayed indefinite up to [solver.settings] mu_max",
        Status::LineSearchFailed => "no step length decreased the cost any more",
        Status::StoppedByObserver => "it was stopped",
    };
    eprintln!(
        "warning: the solve did not converge ({:?}: {why}); the policy is its last accepted iterate",
        solution.status
    );
    Ok(())
}

/// The limits are soft barriers (eq. 14): a converged plan may still leave
/// them, and the user should hear which joint, by how much and when.
fn warn_limit_violations(t: &ofc_costs::Task, violations: &[ofc_costs::LimitViolation]) {
    use ofc_costs::LimitKind;
    let l = &t.limits;
    for v in violations {
        let j = &t.model.joints[v.joint];
        let unit = if j.kind == wam_model::JointKind::Prismatic {
            "m"
        } else {
            "rad"
        };
        let (what, range, unit, key) = match v.kind {
            LimitKind::Position => (
                "position",
                format!("[{:.3}, {:.3}] {unit}", l.q_min[v.joint], l.q_max[v.joint]),
                unit.to_string(),
                "[weights] w_pb or [limits] position_margin",
            ),
            LimitKind::Velocity => (
                "velocity",
                format!("±{:.3} {unit}/s", l.qd_max[v.joint]),
                format!("{unit}/s"),
                "[weights] w_vb or [limits] velocity_margin",
            ),
        };
        eprintln!(
            "warning: the plan leaves {}'s {what} limit {range} by {:.4} {unit} at t = {:.3} s \
             (the limits are soft barriers, eq. 14; raise {key})",
            j.name,
            v.excess,
            v.knot as f64 * t.dt,
        );
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), ExperimentError> {
    match cli.command {
        Command::Solve {
            task,
            output,
            plot,
            force,
            quiet,
        } => {
            experiments::refuse_existing(
                std::iter::once(output.as_path()).chain(plot.as_deref()),
                force,
            )?;
            let t = ofc_costs::Task::from_toml_file(&task)?;
            warn_unstable_integration(&t);
            let r = if quiet {
                t.solve(&mut ())
            } else {
                t.solve(&mut ilqg::TablePrinter::stderr())
            };
            println!(
                "{}: {:?} after {} iterations in {:.0} ms; cost {:.6}; tool error {:.3} mm; max joint-limit violation {:.4} rad, {:.4} rad/s",
                task.display(),
                r.solution.status,
                r.solution.iterations,
                1e3 * r.solution.timings.total_s,
                r.cost.total,
                r.error_mm,
                r.max_position_violation,
                r.max_velocity_violation
            );
            not_converged(&r.solution)?;
            warn_limit_violations(&t, &r.limit_violations);
            experiments::write_new(
                &output,
                &PolicyFile::from_task(&t, &r.policy).to_json(),
                force,
            )?;
            println!("wrote {}", output.display());
            if let Some(plot) = plot {
                experiments::write_new(&plot, &experiments::figures::plan_figure(&t, &r), force)?;
                println!("wrote {}", plot.display());
            }
            Ok(())
        }
        Command::Simulate {
            policy,
            task,
            plant,
            trials,
            seed,
            plot,
            force,
        } => {
            experiments::refuse_existing(plot.as_deref(), force)?;
            if trials == 0 {
                return Err(ExperimentError::Invalid {
                    what: "--trials".into(),
                    message: "must be at least 1".into(),
                });
            }
            let pf = PolicyFile::read(&policy)?;
            let p = pf.policy()?;
            let t = ofc_costs::Task::from_toml_file(&task)?;
            if p.horizon() != t.steps || p.nu() != t.nq() || (pf.dt - t.dt).abs() > 1e-12 {
                return Err(ExperimentError::Invalid {
                    what: policy.display().to_string(),
                    message: format!(
                        "policy (K = {}, n = {}, dt = {}) does not fit task {} (K = {}, n = {}, dt = {})",
                        p.horizon(), p.nu(), pf.dt, task.display(), t.steps, t.nq(), t.dt
                    ),
                });
            }
            let cfg = match plant {
                None => plant_sim::PlantConfig::default(),
                Some(f) => {
                    let text = std::fs::read_to_string(&f).map_err(|e| ExperimentError::Io {
                        path: f.display().to_string(),
                        message: e.to_string(),
                    })?;
                    plant_sim::PlantConfig::from_toml_str(&text, &f.display().to_string())?
                }
            };
            let cfg = plant_sim::PlantConfig { dt: t.dt, ..cfg };
            let eps = experiments::run_trials(&t, &cfg, trials, seed, || {
                Box::new(plant_sim::OfcController { policy: &p })
            });
            let err: Vec<f64> = eps
                .iter()
                .map(|e| e.final_error_mm(t.target_position))
                .collect();
            let en: Vec<f64> = eps.iter().map(plant_sim::Episode::energy).collect();
            let (me, se) = experiments::mean_std(&err);
            let (mn, sn) = experiments::mean_std(&en);
            println!("{trials} trials: error {me:.3} ± {se:.3} mm, energy {mn:.0} ± {sn:.0} N m");
            if let Some(plot) = plot {
                let title = format!(
                    "{}: plan (dashed) and {trials} trials on the plant",
                    policy.display()
                );
                let svg = experiments::figures::trials_figure(&title, &t, &p, &eps);
                experiments::write_new(&plot, &svg, force)?;
                println!("wrote {}", plot.display());
            }
            Ok(())
        }
        Command::Run {
            experiment,
            out,
            trials,
            force,
        } => {
            experiments::run_all(&[experiment], &out, trials, force)?;
            Ok(())
        }
        Command::RunAll {
            dir,
            out,
            trials,
            force,
        } => {
            let files = experiments::experiment_files(&dir)?;
            experiments::run_all(&files, &out, trials, force)?;
            Ok(())
        }
        Command::Bench {
            json,
            force,
            crocoddyl,
        } => {
            experiments::refuse_existing(json.as_deref(), force)?;
            let reference = match &crocoddyl {
                Some(p) => Some(experiments::crocoddyl_costs(p)?),
                None => None,
            };
            let rows = experiments::run_bench(Path::new("."), reference.as_deref())?;
            print!("{}", experiments::bench_table(&rows));
            print!("{}", experiments::reference_table(&rows));
            print!("{}", experiments::library_table(&rows));
            if let Some(j) = json {
                experiments::write_new(
                    &j,
                    &serde_json::to_string_pretty(&rows).unwrap_or_default(),
                    true,
                )?;
                println!("wrote {}", j.display());
            }
            Ok(())
        }
        Command::CheckModel {
            urdf,
            tip,
            q0,
            targets,
        } => {
            let parsed: Vec<(String, [f64; 3])> = targets
                .iter()
                .map(|t| parse_target(t))
                .collect::<Result<_, _>>()?;
            let refs: Vec<(&str, [f64; 3])> =
                parsed.iter().map(|(n, t)| (n.as_str(), *t)).collect();
            let report = experiments::check_model(&urdf, &tip, &q0, &refs).map_err(|e| {
                ExperimentError::Invalid {
                    what: urdf.display().to_string(),
                    message: e.to_string(),
                }
            })?;
            print!("{report}");
            Ok(())
        }
    }
}
