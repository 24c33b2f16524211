//! `ofc`: optimal feedback control for robot arms, from the command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
    /// Load a URDF arm and print joints, limits, mass, tool position, g(q0) and diag M(q0).
    CheckModel {
        /// The robot's URDF file.
        urdf: std::path::PathBuf,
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

fn parse_target(s: &str) -> Result<(String, [f64; 3]), String> {
    let (name, xyz) = s
        .split_once('=')
        .ok_or_else(|| format!("--target {s:?}: expected name=x,y,z"))?;
    let v: Vec<f64> = xyz
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--target {s:?}: {e}"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("--target {s:?}: expected three finite numbers"));
    }
    Ok((name.to_string(), [v[0], v[1], v[2]]))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::CheckModel {
            urdf,
            tip,
            q0,
            targets,
        } => {
            let parsed: Result<Vec<_>, _> = targets.iter().map(|t| parse_target(t)).collect();
            let parsed = match parsed {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let refs: Vec<(&str, [f64; 3])> =
                parsed.iter().map(|(n, t)| (n.as_str(), *t)).collect();
            match experiments::check_model(&urdf, &tip, &q0, &refs) {
                Ok(report) => {
                    print!("{report}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
