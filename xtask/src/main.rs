//! Project tasks: `cargo xtask reproduce-tables [--out DIR]`.
//!
//! xtask depends on no crate of this workspace: it drives the `ofc` binary of the
//! `experiments` crate through cargo, so that it builds fast and stays a thin runner.

use std::process::{Command, ExitCode};

const USAGE: &str = "usage: cargo xtask reproduce-tables [--out DIR]";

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

fn reproduce_tables(_out: Option<&str>) -> Result<(), String> {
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
    println!("(the ILQG experiments of Tables II-IV arrive with the experiments issue)");
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("reproduce-tables") => {
            let mut out = None;
            let mut rest = args[1..].iter();
            let mut bad = None;
            while let Some(a) = rest.next() {
                match a.as_str() {
                    "--out" => out = rest.next().map(String::as_str),
                    other => bad = Some(other.to_string()),
                }
            }
            match bad {
                Some(b) => Err(format!("unknown argument {b:?}\n{USAGE}")),
                None => reproduce_tables(out),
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
