//! Project tasks:
//!
//! - `cargo xtask reproduce-tables [--out DIR] [--trials N] [--force]`: the model
//!   check of both WAMs, then every experiment of `configs/experiments/`, writing
//!   `DIR/results.md`, raw CSVs, SVG figures and policy files. The default DIR,
//!   `docs/results/`, is this command's own report and is rewritten every run; a
//!   DIR of your own that already holds a report is overwritten only with `--force`.
//!
//! - `cargo xtask bench [--json FILE] [--crocoddyl SUMMARY.json] [--force]`: solve
//!   times of the WAM problems, and with Crocoddyl's summary when our cost reached
//!   FDDP's (see docs/performance.md). An existing FILE is overwritten only with
//!   `--force`.
//!
//! xtask depends on no crate of this workspace: it drives the `ofc` binary of the
//! `experiments` crate through cargo (release build), so it builds in seconds.

use std::process::{Command, ExitCode};

const USAGE: &str = "usage: cargo xtask reproduce-tables [--out DIR] [--trials N] [--force]\n       cargo xtask bench [--json FILE] [--crocoddyl SUMMARY.json] [--force]";

/// Where `reproduce-tables` writes by default: its own, committed report.
const DEFAULT_OUT: &str = "docs/results";

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

/// Runs the `ofc` binary (release build) with `args` from the workspace root.
fn ofc(args: &[&str]) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(root())
        .args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "experiments",
            "--bin",
            "ofc",
            "--",
        ])
        .args(args)
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("ofc {} failed ({status})", args.join(" ")))
    }
}

fn reproduce_tables(out: &str, trials: Option<&str>, force: bool) -> Result<(), String> {
    // The paper's start posture and targets (Sec. IV-A).
    let targets = [
        "--target=left=0.55,0.3,0.25",
        "--target=center=0.55,0.0,0.25",
        "--target=right=0.55,-0.3,0.25",
    ];
    for urdf in ["configs/wam4.urdf", "configs/wam7.urdf"] {
        println!("== model check: {urdf}");
        let mut args = vec!["check-model", urdf, "--tip", "tool", "--q0=0,-0.89,0,2.0"];
        args.extend(targets);
        ofc(&args)?;
        println!();
    }
    let mut args = vec!["run-all", "configs/experiments", "--out", out];
    if force {
        args.push("--force");
    }
    if let Some(t) = trials {
        args.extend(["--trials", t]);
    }
    ofc(&args)?;
    println!("report: {out}/results.md");
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("reproduce-tables") => {
            let (mut out, mut trials, mut force, mut bad) = (None, None, false, None);
            let mut rest = args[1..].iter();
            while let Some(a) = rest.next() {
                match a.as_str() {
                    "--out" => match rest.next() {
                        Some(v) => out = Some(v.clone()),
                        None => bad = Some("--out needs a directory".to_string()),
                    },
                    "--trials" => match rest.next() {
                        Some(v) if v.parse::<usize>().is_ok_and(|n| n > 0) => {
                            trials = Some(v.clone())
                        }
                        other => {
                            bad = Some(format!("--trials needs a positive number, got {other:?}"))
                        }
                    },
                    "--force" => force = true,
                    other => bad = Some(format!("unknown argument {other:?}")),
                }
            }
            // The default directory holds this command's own report: rewriting
            // it is the job. A directory the user names is theirs.
            let force = force || out.is_none();
            let out = out.unwrap_or_else(|| DEFAULT_OUT.to_string());
            match bad {
                Some(b) => Err(format!("{b}\n{USAGE}")),
                None => reproduce_tables(&out, trials.as_deref(), force),
            }
        }
        Some("bench") => {
            let mut args2 = vec!["bench".to_string()];
            let mut rest = args[1..].iter();
            let mut bad = None;
            while let Some(a) = rest.next() {
                match a.as_str() {
                    "--force" => args2.push("--force".to_string()),
                    "--json" | "--crocoddyl" => match rest.next() {
                        Some(f) => args2.extend([a.clone(), f.clone()]),
                        None => bad = Some(format!("{a} needs a file")),
                    },
                    other => bad = Some(format!("unknown argument {other:?}")),
                }
            }
            match bad {
                Some(b) => Err(format!("{b}\n{USAGE}")),
                None => ofc(&args2.iter().map(String::as_str).collect::<Vec<_>>()),
            }
        }
        _ => Err(USAGE.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
