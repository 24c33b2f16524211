//! `ofc suite`: the random-target suite with hard limits (docs/performance.md,
//! "Random targets").

use std::path::{Path, PathBuf};

use experiments::console::{note, num};
use experiments::suite::{self, CrocoddylRow, Variant};
use experiments::{ExperimentError, Outputs};

use crate::say;

/// `ofc suite`.
#[derive(clap::Args)]
pub struct Args {
    /// Only these arms (comma-separated: wam7, panda, ur5).
    #[arg(long, value_delimiter = ',')]
    robots: Vec<String>,
    /// Only these target indices (comma-separated, from 0).
    #[arg(long, value_delimiter = ',')]
    targets: Vec<usize>,
    /// Only these ways of solving (comma-separated: hard, outer-loop, paper).
    #[arg(long, value_delimiter = ',')]
    variants: Vec<Variant>,
    /// Knots over the 1.6 s reach (800: 500 Hz).
    #[arg(long, default_value_t = 800)]
    steps: usize,
    /// Crocoddyl's results on the same problems (tools/crocoddyl_suite.py).
    #[arg(long)]
    crocoddyl: Option<PathBuf>,
    /// Also write every row as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overwrite an existing JSON file.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args) -> Result<(), ExperimentError> {
    let mut outputs = Outputs::new();
    if let Some(j) = &a.json {
        outputs.add(j, "suite JSON")?;
    }
    outputs.check(a.force)?;
    let croc: Vec<CrocoddylRow> = match &a.crocoddyl {
        None => vec![],
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| ExperimentError::Io {
                path: p.display().to_string(),
                message: e.to_string(),
            })?;
            serde_json::from_str(&text).map_err(|e| ExperimentError::Invalid {
                what: p.display().to_string(),
                message: e.to_string(),
            })?
        }
    };
    let root = Path::new(".");
    let s = suite::load_suite(root)?;
    for r in &a.robots {
        if !s.robots.iter().any(|x| &x.name == r) {
            return Err(ExperimentError::Invalid {
                what: "--robots".into(),
                message: format!(
                    "{r:?} is not in the suite ({})",
                    s.robots
                        .iter()
                        .map(|x| x.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    let robots: Vec<&str> = a.robots.iter().map(String::as_str).collect();
    let mut done = 0;
    let rows =
        suite::run_suite(
            root,
            &s,
            &robots,
            &a.targets,
            a.steps,
            if a.variants.is_empty() {
                &Variant::ALL
            } else {
                &a.variants
            },
            &mut |r| {
                done += 1;
                note(format_args!(
                "  {} target {} {:?}: {} in {} iterations, {} s, J {}, excursion {} rad / {} rad/s",
                r.robot,
                r.target,
                r.variant,
                if r.converged { "converged" } else { "NOT converged" },
                r.iterations,
                num(r.time_s, 2),
                num(r.objective, 3),
                num(r.position_violation, 4),
                num(r.velocity_violation, 4)
            ));
            },
        )?;
    experiments::console::say_text(&suite::suite_table(&rows, &croc))?;
    if let Some(j) = &a.json {
        experiments::write_new(
            j,
            &serde_json::to_string_pretty(&rows).unwrap_or_default(),
            a.force,
        )?;
        say!("wrote {}", j.display());
    }
    Ok(())
}
