//! Building an initialisation library (paper Sec. IV-C) from a task and a set
//! of targets, solved in parallel on the local cores (rayon), and the target
//! sets `ofc library build` takes: a grid or a file.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use ofc_costs::{InitLibrary, Task, MAX_LIBRARY_ENTRIES};
use rayon::prelude::*;

use crate::console::{note, num};
use crate::ExperimentError;

/// The largest target file `--targets` reads (bytes).
pub const MAX_TARGETS_BYTES: u64 = 64 << 20;

/// A library build's outcome.
#[derive(Debug)]
pub struct LibraryBuild {
    /// The entries, in the order of the targets (skipped ones left out).
    pub library: InitLibrary,
    /// The targets with no entry, with the reason (out of reach, not
    /// converged, far from its target, outside its limits…).
    pub skipped: Vec<([f64; 3], String)>,
    /// Wall time (s).
    pub seconds: f64,
    /// The solves' own time, summed (s).
    pub solve_seconds: f64,
}

/// What one target's solve gives: its plan's controls, cost and iterations,
/// or why it gives none.
pub type EntrySolve = Result<(Vec<f64>, f64, usize, f64), String>;

/// `task` with its target moved to `target` (a pose target keeps its
/// orientation).
pub fn retarget(task: &Task, target: [f64; 3]) -> Result<Task, ExperimentError> {
    Ok(task.variant(|c| match &mut c.target.pose {
        Some(pose) => (0..3).for_each(|i| pose[i][3] = target[i]),
        None => c.target.position = Some(target),
    })?)
}

/// Solves `task` at `target` cold, for a library entry: the plan's controls,
/// cost, iterations and solve time, or why it is not kept (a target the
/// task refuses, or a plan with a [`ofc_costs::PlanIssue`]).
pub fn solve_entry(task: &Task, target: [f64; 3]) -> EntrySolve {
    let t = retarget(task, target).map_err(|e| e.to_string())?;
    let r = t.solve(&mut ());
    if let Some(issue) = r.issues.first() {
        return Err(issue.to_string());
    }
    Ok((
        r.solution.u_nominal().to_vec(),
        r.solution.cost,
        r.solution.iterations,
        r.solution.timings.total_s,
    ))
}

/// Solves `task` at every target with `jobs` threads (0: one per core),
/// printing one line per target to standard error unless `quiet`. The
/// library is the same for any `jobs`: each solve is deterministic and the
/// entries keep the targets' order.
pub fn build_library(
    task: &Task,
    targets: &[[f64; 3]],
    jobs: usize,
    quiet: bool,
) -> Result<LibraryBuild, ExperimentError> {
    if targets.len() > MAX_LIBRARY_ENTRIES {
        return Err(ExperimentError::Invalid {
            what: "library targets".into(),
            message: format!("{} targets (at most {MAX_LIBRARY_ENTRIES})", targets.len()),
        });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| ExperimentError::Invalid {
            what: "--jobs".into(),
            message: e.to_string(),
        })?;
    let t0 = std::time::Instant::now();
    let done = AtomicUsize::new(0);
    let n = targets.len();
    let solved: Vec<EntrySolve> = pool.install(|| {
        targets
            .par_iter()
            .map(|&target| {
                let s = solve_entry(task, target);
                let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                if !quiet {
                    let p = target.map(|v| num(v, 3));
                    let what = match &s {
                        Ok((_, cost, its, secs)) => format!(
                            "cost {}, {its} iterations, {} s",
                            num(*cost, 5),
                            num(*secs, 2)
                        ),
                        Err(why) => format!("skipped: {why}"),
                    };
                    let elapsed = t0.elapsed().as_secs_f64();
                    let left = elapsed / k as f64 * (n - k) as f64;
                    note(format_args!(
                        "[{k}/{n}] target ({}, {}, {}): {what}; {} s left",
                        p[0],
                        p[1],
                        p[2],
                        num(left, 0)
                    ));
                }
                s
            })
            .collect()
    });
    let mut library = InitLibrary::for_task(task);
    let (mut skipped, mut solve_seconds) = (vec![], 0.0);
    for (&target, s) in targets.iter().zip(solved) {
        match s {
            Ok((u, cost, its, secs)) => {
                solve_seconds += secs;
                library.insert_solved(&retarget(task, target)?, &u, cost, its)?;
            }
            Err(why) => skipped.push((target, why)),
        }
    }
    Ok(LibraryBuild {
        library,
        skipped,
        seconds: t0.elapsed().as_secs_f64(),
        solve_seconds,
    })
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
