//! `ofc`: optimal feedback control (iLQG) for URDF robot arms, from the command line.
//!
//! ```text
//! ofc solve TASK.toml -o policy.json [--library LIB] [--plot plan.svg] [--force] [--allow-far] [--force-partial]
//! ofc simulate policy.json [--task TASK.toml] [--plant PLANT.toml] [--trials N] [--plot trials.svg] [--json trials.json] [--force]
//! ofc mpc TASK.toml [--plant PLANT.toml] [--trials N] [--knot-spacing M] [--iterations I] [--max-knots C] [--hold-knots H] [--line-search-steps N] [--json FILE] [--force]
//! ofc library build TASK.toml (--grid X0:X1:N,Y0:Y1:N,Z0:Z1:N | --targets FILE) --out LIB [--jobs N] [--force]
//! ofc library show LIB | ofc library merge LIB... --out LIB [--force]
//! ofc run EXPERIMENT.toml [--out DIR] [--trials N] [--force]
//! ofc run-all DIR [--out DIR] [--trials N] [--force]
//! ofc bench [--json FILE] [--crocoddyl SUMMARY.json] [--force]
//! ofc suite [--robots wam7,panda,ur5] [--targets 0,1] [--steps K] [--crocoddyl FILE] [--json FILE] [--force]
//! ofc check-model ROBOT.urdf [--tip LINK] [--q0 ...] [--target name=x,y,z]
//! ofc check-report DIR [--committed HEADLINE.json --tolerances RULES.toml]
//! ```
//!
//! Exit status: 0 success; 1 an error (bad input, a file that may not be
//! written, a diverged solve); 2 a usage error; 3 a plan unfit to run (not
//! converged, or far from its target…) that was not written; 141 standard
//! output closed (piped into `head`). Every output path is checked before any
//! work (README, "Outputs").

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use experiments::ExperimentError;

mod library;
mod measures;
mod mpc;
mod other;
mod simulate;
mod solve;
mod suite;

/// `say!(...)`: one line to standard output; a closed pipe ends the command.
macro_rules! say {
    ($($arg:tt)*) => {
        experiments::console::say(format_args!($($arg)*))?
    };
}
pub(crate) use say;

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
    Solve(solve::Args),
    /// Run a saved policy on the simulated plant and print error and energy
    /// statistics.
    Simulate(simulate::Args),
    /// Re-plan a task while the arm moves (model-predictive OFC) on the
    /// simulated plant; prints errors, energy and the re-plan times.
    Mpc(mpc::Args),
    /// Build, show or merge initialisation libraries (warm starts for
    /// `ofc solve --library`).
    #[command(subcommand)]
    Library(library::Command),
    /// Run one experiment and write its report into a folder.
    Run {
        /// The experiment file.
        experiment: PathBuf,
        /// The report folder (it belongs to the report: README, "Outputs").
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Trials per row (default: the experiment's).
        #[arg(long)]
        trials: Option<usize>,
        /// Replace an existing report in the folder.
        #[arg(long)]
        force: bool,
    },
    /// Run every experiment of a directory and write results.md.
    RunAll {
        /// The directory of experiment files.
        dir: PathBuf,
        /// The report folder (it belongs to the report: README, "Outputs").
        #[arg(long, default_value = "docs/results")]
        out: PathBuf,
        /// Trials per row (default: each experiment's).
        #[arg(long)]
        trials: Option<usize>,
        /// Replace an existing report in the folder.
        #[arg(long)]
        force: bool,
    },
    /// Solve the WAM reaching problems (Crocoddyl-comparable and the paper's)
    /// and print the timings.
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
    /// Solve the random-target suite (WAM7, Panda, UR5) with hard limits and
    /// print how each plan compares with the best inside the limits.
    Suite(suite::Args),
    /// Check a report folder of the shipped experiments: its structure, the
    /// paper's claims as measured, and (with --committed) its headline numbers
    /// against a committed report within the tolerances of a rules file.
    CheckReport {
        /// The report folder (from `ofc run-all`).
        dir: PathBuf,
        /// The committed report's headline.json to compare with.
        #[arg(long, requires = "tolerances")]
        committed: Option<PathBuf>,
        /// The tolerance rules (configs/check.toml).
        #[arg(long, requires = "committed")]
        tolerances: Option<PathBuf>,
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

fn main() -> ExitCode {
    experiments::output::remove_temporaries_on_interrupt();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(ExperimentError::BrokenPipe) => ExitCode::from(experiments::EXIT_BROKEN_PIPE),
        Err(e) => {
            experiments::console::note(format_args!("error: {e}"));
            ExitCode::from(e.exit_status())
        }
    }
}

fn run(cli: Cli) -> Result<(), ExperimentError> {
    match cli.command {
        Command::Solve(args) => solve::solve(args),
        Command::Simulate(args) => simulate::simulate(args),
        Command::Suite(args) => suite::run(args),
        Command::Mpc(args) => mpc::run(args),
        Command::Library(c) => library::run(c),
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
        } => other::bench(json, force, crocoddyl),
        Command::CheckReport {
            dir,
            committed,
            tolerances,
        } => other::check_report(&dir, committed.as_deref().zip(tolerances.as_deref())),
        Command::CheckModel {
            urdf,
            tip,
            q0,
            targets,
        } => other::check_model(urdf, tip, q0, targets),
    }
}
