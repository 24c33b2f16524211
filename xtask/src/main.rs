//! Project tasks:
//!
//! - `cargo xtask reproduce-tables [--out DIR] [--trials N] [--force]`: the model
//!   check of both WAMs, then every experiment of `configs/experiments/`, writing
//!   `DIR/results.md`, raw CSVs, SVG figures and policy files. The default DIR,
//!   `docs/results/`, is this command's own report and is rewritten every run; a
//!   DIR of your own that already holds a report is overwritten only with `--force`.
//!
//! - `cargo xtask reproduce-tables --check`: the same run into
//!   `target/reproduce-check/` (never `docs/results/`), then `ofc check-report`:
//!   the report's structure, the paper's claims as measured, and every headline
//!   number against the committed `docs/results/headline.json` within the
//!   tolerances of `configs/check.toml`. It names each difference and fails if
//!   there is one (`.ci/run` calls it after the test suite).
//!
//! - `cargo xtask bench [--json FILE] [--crocoddyl SUMMARY.json] [--force]`: solve
//!   times of the WAM problems, and with Crocoddyl's summary when our cost reached
//!   FDDP's (see docs/performance.md). An existing FILE is overwritten only with
//!   `--force`.
//!
//! xtask depends on no crate of this workspace: it drives the `ofc` binary of the
//! `experiments` crate through cargo (release build), so it builds in seconds.
//!
//! The workspace is found at run time, from the current directory (as cargo
//! finds it), never from the path the xtask binary was compiled in: with one
//! `CARGO_TARGET_DIR` shared by several checkouts, cargo may run a binary built
//! in another checkout. Relative paths given on the command line are taken
//! relative to the current directory.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

/// One line to standard output; a closed pipe (`| head`) ends the command
/// quietly instead of panicking as `println!` does.
fn say(line: &str) -> Result<(), String> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}") {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(String::new()),
        Err(e) => Err(format!("cannot write to standard output: {e}")),
    }
}

const USAGE: &str = "usage: cargo xtask reproduce-tables [--out DIR] [--trials N] [--force]\n       cargo xtask reproduce-tables --check\n       cargo xtask bench [--json FILE] [--crocoddyl SUMMARY.json] [--force]";

/// Where `reproduce-tables` writes by default: its own, committed report.
const DEFAULT_OUT: &str = "docs/results";

/// Where `reproduce-tables --check` writes the report it checks (rewritten by
/// every check; inside the build directory, never committed).
const CHECK_OUT: &str = "target/reproduce-check";

/// The workspace root: the nearest directory at or above `start` whose
/// `Cargo.toml` declares `[workspace]` (cargo's own rule for finding it).
fn workspace_root(start: &Path) -> Result<PathBuf, String> {
    for dir in start.ancestors() {
        let manifest = dir.join("Cargo.toml");
        if let Ok(text) = std::fs::read_to_string(&manifest) {
            if text.lines().any(|l| l.trim() == "[workspace]") {
                return Ok(dir.to_path_buf());
            }
        }
    }
    Err(format!(
        "no Cargo.toml with [workspace] at or above {}: run cargo xtask inside the checkout",
        start.display()
    ))
}

/// A path from the command line, relative to the current directory, made
/// absolute (the `ofc` binary runs in the workspace root).
fn absolute(cwd: &Path, p: &str) -> String {
    cwd.join(p).display().to_string()
}

/// Runs the `ofc` binary (release build) with `args` in the workspace `root`.
fn ofc(root: &Path, args: &[&str]) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(root)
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
    } else if status.code() == Some(141) {
        // Standard output closed: end as quietly as ofc did.
        Err(String::new())
    } else {
        Err(format!("ofc {} failed ({status})", args.join(" ")))
    }
}

fn reproduce_tables(
    root: &Path,
    out: &str,
    trials: Option<&str>,
    force: bool,
) -> Result<(), String> {
    // The paper's start posture and targets (Sec. IV-A).
    let targets = [
        "--target=left=0.55,0.3,0.25",
        "--target=center=0.55,0.0,0.25",
        "--target=right=0.55,-0.3,0.25",
    ];
    for urdf in ["configs/wam4.urdf", "configs/wam7.urdf"] {
        say(&format!("== model check: {urdf}"))?;
        let mut args = vec!["check-model", urdf, "--tip", "tool", "--q0=0,-0.89,0,2.0"];
        args.extend(targets);
        ofc(root, &args)?;
        say("")?;
    }
    let mut args = vec!["run-all", "configs/experiments", "--out", out];
    if force {
        args.push("--force");
    }
    if let Some(t) = trials {
        args.extend(["--trials", t]);
    }
    ofc(root, &args)?;
    say(&format!("report: {out}/results.md"))?;
    Ok(())
}

/// `reproduce-tables --check`: the full run into [`CHECK_OUT`], then the
/// report checked against the committed one.
fn check_tables(root: &Path) -> Result<(), String> {
    let out = root.join(CHECK_OUT).display().to_string();
    reproduce_tables(root, &out, None, true)?;
    say("")?;
    say(&format!(
        "== {out} against {DEFAULT_OUT}/headline.json (tolerances: configs/check.toml)"
    ))?;
    ofc(
        root,
        &[
            "check-report",
            &out,
            "--committed",
            &format!("{DEFAULT_OUT}/headline.json"),
            "--tolerances",
            "configs/check.toml",
        ],
    )
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = std::env::current_dir()
        .map_err(|e| format!("cannot read the current directory: {e}"))
        .and_then(|cwd| workspace_root(&cwd).map(|root| (cwd, root)))
        .and_then(|(cwd, root)| dispatch(&args, &cwd, &root));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is_empty() => ExitCode::from(141),
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(args: &[String], cwd: &Path, root: &Path) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("reproduce-tables") => {
            let (mut out, mut trials, mut force, mut bad) = (None, None, false, None);
            let mut check = false;
            let mut rest = args[1..].iter();
            while let Some(a) = rest.next() {
                match a.as_str() {
                    "--out" => match rest.next() {
                        Some(v) => out = Some(absolute(cwd, v)),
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
                    "--check" => check = true,
                    other => bad = Some(format!("unknown argument {other:?}")),
                }
            }
            if check && (out.is_some() || trials.is_some() || force) {
                bad = Some(
                    "--check runs the shipped configs as committed: it takes no --out, --trials or --force"
                        .to_string(),
                );
            }
            if check {
                return match bad {
                    Some(b) => Err(format!("{b}\n{USAGE}")),
                    None => check_tables(root),
                };
            }
            // The default directory holds this command's own report: rewriting
            // it is the job. A directory the user names is theirs.
            let force = force || out.is_none();
            let out = out.unwrap_or_else(|| root.join(DEFAULT_OUT).display().to_string());
            match bad {
                Some(b) => Err(format!("{b}\n{USAGE}")),
                None => reproduce_tables(root, &out, trials.as_deref(), force),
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
                        Some(f) => args2.extend([a.clone(), absolute(cwd, f)]),
                        None => bad = Some(format!("{a} needs a file")),
                    },
                    other => bad = Some(format!("unknown argument {other:?}")),
                }
            }
            match bad {
                Some(b) => Err(format!("{b}\n{USAGE}")),
                None => ofc(root, &args2.iter().map(String::as_str).collect::<Vec<_>>()),
            }
        }
        _ => Err(USAGE.to_string()),
    }
}
