//! Building an initialisation library (paper Sec. IV-C) from a task and a set
//! of targets (`ofc_costs::build_library`, in parallel on the local cores)
//! with a progress line per target, and the target sets `ofc library build`
//! takes: a grid or a file.

use std::path::Path;

use ofc_costs::{Task, MAX_LIBRARY_ENTRIES};

use crate::console::{note, num};
use crate::ExperimentError;

/// The largest target file `--targets` reads (bytes).
pub const MAX_TARGETS_BYTES: u64 = 64 << 20;

pub use ofc_costs::{retarget, solve_entry, EntrySolve, LibraryBuild};

/// [`ofc_costs::build_library`] with `jobs` threads (0: one per core),
/// printing one line per target to standard error unless `quiet`.
pub fn build_library(
    task: &Task,
    targets: &[[f64; 3]],
    jobs: usize,
    quiet: bool,
) -> Result<LibraryBuild, ExperimentError> {
    let progress = |k: usize, n: usize, target: [f64; 3], s: &EntrySolve, elapsed: f64| {
        if quiet {
            return;
        }
        let p = target.map(|v| num(v, 3));
        let what = match s {
            Ok((_, cost, its, secs)) => format!(
                "cost {}, {its} iterations, {} s",
                num(*cost, 5),
                num(*secs, 2)
            ),
            Err(why) => format!("skipped: {why}"),
        };
        let left = elapsed / k as f64 * (n - k) as f64;
        note(format_args!(
            "[{k}/{n}] target ({}, {}, {}): {what}; {} s left",
            p[0],
            p[1],
            p[2],
            num(left, 0)
        ));
    };
    Ok(ofc_costs::build_library(task, targets, jobs, &progress)?)
}

/// The targets of `--grid X0:X1:N,Y0:Y1:N,Z0:Z1:N` (m): N evenly spaced
/// values from X0 to X1 on each axis (N = 1: X0), x slowest.
pub fn parse_grid(text: &str) -> Result<Vec<[f64; 3]>, ExperimentError> {
    let bad = |message: String| ExperimentError::Invalid {
        what: format!("--grid {text}"),
        message,
    };
    let axes: Vec<&str> = text.split(',').collect();
    if axes.len() != 3 {
        return Err(bad(format!(
            "{} axes; expected X0:X1:N,Y0:Y1:N,Z0:Z1:N",
            axes.len()
        )));
    }
    let mut values: Vec<Vec<f64>> = vec![];
    for axis in axes {
        let parts: Vec<&str> = axis.split(':').collect();
        let [a, b, n] = parts[..] else {
            return Err(bad(format!("{axis:?} is not FROM:TO:COUNT")));
        };
        let num = |s: &str| -> Result<f64, ExperimentError> {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("{s:?} is not a finite number (m)")))
        };
        let (a, b) = (num(a)?, num(b)?);
        let n: usize = n
            .trim()
            .parse()
            .ok()
            .filter(|&n| (1..=MAX_LIBRARY_ENTRIES).contains(&n))
            .ok_or_else(|| bad(format!("count {n:?} is not 1 to {MAX_LIBRARY_ENTRIES}")))?;
        values.push(
            (0..n)
                .map(|i| {
                    if n == 1 {
                        a
                    } else {
                        a + (b - a) * i as f64 / (n - 1) as f64
                    }
                })
                .collect(),
        );
    }
    let total = values.iter().map(Vec::len).product::<usize>();
    if total > MAX_LIBRARY_ENTRIES {
        return Err(bad(format!(
            "{total} targets (at most {MAX_LIBRARY_ENTRIES})"
        )));
    }
    let mut out = Vec::with_capacity(total);
    for &x in &values[0] {
        for &y in &values[1] {
            for &z in &values[2] {
                out.push([x, y, z]);
            }
        }
    }
    Ok(out)
}

/// The targets of a file: one `x, y, z` (m) per line, commas or spaces
/// between, `#` starting a comment.
pub fn read_targets(path: &Path) -> Result<Vec<[f64; 3]>, ExperimentError> {
    let text = wam_model::read_text_file(path, MAX_TARGETS_BYTES)
        .map_err(|e| ExperimentError::io(path, e))?;
    let mut out = vec![];
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let bad = |message: String| ExperimentError::Io {
            path: format!("{}:{}", path.display(), i + 1),
            message,
        };
        let v: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        let xyz: Vec<f64> = v
            .iter()
            .map(|s| s.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| {
                bad(format!(
                    "{line:?} holds a value that is not a finite number"
                ))
            })?;
        let [x, y, z] = xyz[..] else {
            return Err(bad(format!(
                "{line:?} has {} values; expected x, y, z (m)",
                xyz.len()
            )));
        };
        out.push([x, y, z]);
        if out.len() > MAX_LIBRARY_ENTRIES {
            return Err(bad(format!("more than {MAX_LIBRARY_ENTRIES} targets")));
        }
    }
    if out.is_empty() {
        return Err(ExperimentError::Io {
            path: path.display().to_string(),
            message: "no targets (one x, y, z per line)".into(),
        });
    }
    Ok(out)
}
