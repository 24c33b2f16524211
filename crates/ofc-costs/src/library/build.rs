//! Building an initialisation library (paper Sec. IV-C) from a task and a set
//! of targets, solved in parallel on the local cores (rayon): each target's
//! plan is solved cold and kept if it has no issue. The library is the same
//! for any number of threads (each solve is deterministic, the entries keep
//! the targets' order).

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{InitLibrary, LibraryError, MAX_LIBRARY_ENTRIES};
use crate::task::{Task, TaskError};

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

/// What one target's solve gives: its plan's controls, cost, iterations and
/// solve time (s), or why it gives none.
pub type EntrySolve = Result<(Vec<f64>, f64, usize, f64), String>;

/// One target done: (targets done, of all, the target, its outcome, seconds
/// since the build started).
pub type BuildProgress<'a> = dyn Fn(usize, usize, [f64; 3], &EntrySolve, f64) + Sync + 'a;

/// `task` with its target moved to `target` (a pose target keeps its
/// orientation).
pub fn retarget(task: &Task, target: [f64; 3]) -> Result<Task, TaskError> {
    task.variant(|c| match &mut c.target.pose {
        Some(pose) => (0..3).for_each(|i| pose[i][3] = target[i]),
        None => c.target.position = Some(target),
    })
}

/// Solves `task` at `target` cold, for a library entry: the plan's controls,
/// cost, iterations and solve time, or why it is not kept (a target the
/// task refuses, or a plan with a [`crate::PlanIssue`]).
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
/// telling `progress` of each target as it ends (module docs).
pub fn build_library(
    task: &Task,
    targets: &[[f64; 3]],
    jobs: usize,
    progress: &BuildProgress<'_>,
) -> Result<LibraryBuild, LibraryError> {
    let refused = |message: String| LibraryError::Format {
        name: "library targets".into(),
        message,
    };
    if targets.len() > MAX_LIBRARY_ENTRIES {
        return Err(refused(format!(
            "{} targets (at most {MAX_LIBRARY_ENTRIES})",
            targets.len()
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| LibraryError::Format {
            name: "--jobs".into(),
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
                progress(k, n, target, &s, t0.elapsed().as_secs_f64());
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
                let t = retarget(task, target).map_err(|e| refused(e.to_string()))?;
                library.insert_solved(&t, &u, cost, its)?;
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
