//! `ofc library`: an initialisation library (paper Sec. IV-C) built from a
//! task over a grid or a list of targets on all local cores, shown, and
//! merged; `ofc solve --library` warm-starts from one.

use std::path::PathBuf;

use experiments::console::num;
use experiments::library::{build_library, parse_grid, read_targets};
use experiments::{ExperimentError, Outputs};
use ofc_costs::{InitLibrary, Task};

use crate::say;

/// `ofc library`.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Solve a task at every target of a grid or a file (cold, in parallel)
    /// and write the plans that reach their targets as a library file.
    Build {
        /// The task file: the arm, start, horizon, weights, limits, solver.
        task: PathBuf,
        /// Targets X0:X1:N,Y0:Y1:N,Z0:Z1:N (m), x slowest.
        #[arg(long, conflicts_with = "targets", required_unless_present = "targets")]
        grid: Option<String>,
        /// A file of targets, one "x, y, z" (m) per line, `#` comments.
        #[arg(long)]
        targets: Option<PathBuf>,
        /// The library file to write (ofc-library/1).
        #[arg(long)]
        out: PathBuf,
        /// Threads (default: one per core).
        #[arg(long, default_value_t = 0)]
        jobs: usize,
        /// Overwrite an existing library file.
        #[arg(long)]
        force: bool,
        /// Do not print a line per target.
        #[arg(long)]
        quiet: bool,
    },
    /// Print what a library holds and what it fits.
    Show {
        /// The library file.
        library: PathBuf,
    },
    /// Merge libraries built for the same task (e.g. on several machines).
    Merge {
        /// The libraries, in order.
        #[arg(required = true, num_args = 2..)]
        libraries: Vec<PathBuf>,
        /// The merged library file to write.
        #[arg(long)]
        out: PathBuf,
        /// Overwrite an existing file.
        #[arg(long)]
        force: bool,
    },
}

pub fn run(command: Command) -> Result<(), ExperimentError> {
    match command {
        Command::Build {
            task,
            grid,
            targets,
            out,
            jobs,
            force,
            quiet,
        } => {
            let mut outputs = Outputs::new();
            outputs.add(&out, "library")?;
            outputs.check(force)?;
            let t = Task::from_toml_file(&task)?;
            let targets = match (&grid, &targets) {
                (Some(g), _) => parse_grid(g)?,
                (None, Some(f)) => read_targets(f)?,
                (None, None) => unreachable!("clap requires one"),
            };
            let threads = if jobs == 0 {
                std::thread::available_parallelism().map_or(1, |n| n.get())
            } else {
                jobs
            };
            experiments::console::note(format_args!(
                "solving {} targets on {threads} threads",
                targets.len()
            ));
            let b = build_library(&t, &targets, threads, quiet)?;
            if b.library.entries.is_empty() {
                return Err(ExperimentError::Invalid {
                    what: "ofc library build".into(),
                    message: format!(
                        "none of the {} targets gave a plan (the first: {})",
                        targets.len(),
                        b.skipped.first().map_or("", |s| s.1.as_str())
                    ),
                });
            }
            let bytes = b.library.to_bytes()?;
            experiments::write_new_bytes(&out, &bytes, force)?;
            say!(
                "wrote {}: {} entries of {} targets ({} skipped), {} bytes ({} kB per entry); {} s wall on {threads} threads, {} s of solves",
                out.display(),
                b.library.entries.len(),
                targets.len(),
                b.skipped.len(),
                bytes.len(),
                num(bytes.len() as f64 / 1e3 / b.library.entries.len() as f64, 1),
                num(b.seconds, 1),
                num(b.solve_seconds, 1)
            );
            for (p, why) in &b.skipped {
                say!(
                    "skipped ({}, {}, {}): {why}",
                    num(p[0], 4),
                    num(p[1], 4),
                    num(p[2], 4)
                );
            }
            Ok(())
        }
        Command::Show { library } => {
            let lib = InitLibrary::read(&library)?;
            let fp = lib.fingerprint.as_ref().expect("a read library has one");
            say!("{}: {}", library.display(), ofc_costs::LIBRARY_FORMAT);
            say!(
                "  {} entries; joints {}; K = {}, dt = {} s",
                lib.entries.len(),
                fp.joint_names.join(", "),
                fp.steps,
                fp.dt
            );
            say!(
                "  URDF hash {}, [robot] hash {}, rest of the task {}",
                fp.urdf,
                fp.robot,
                fp.task
            );
            let n = fp.joint_names.len();
            if !lib.entries.is_empty() {
                let range = |i: usize| {
                    let v = lib.entries.iter().map(|e| e.key[n + i]);
                    let lo = v.clone().fold(f64::INFINITY, f64::min);
                    let hi = v.fold(f64::NEG_INFINITY, f64::max);
                    format!("{} to {}", num(lo, 3), num(hi, 3))
                };
                say!(
                    "  targets x {} m, y {} m, z {} m",
                    range(0),
                    range(1),
                    range(2)
                );
                let mut its: Vec<usize> = lib.entries.iter().map(|e| e.iterations).collect();
                its.sort_unstable();
                say!(
                    "  cold-solve iterations: median {}, range {} to {}",
                    its[its.len() / 2],
                    its[0],
                    its[its.len() - 1]
                );
            }
            Ok(())
        }
        Command::Merge {
            libraries,
            out,
            force,
        } => {
            let mut outputs = Outputs::new();
            outputs.add(&out, "library")?;
            outputs.check(force)?;
            let mut merged = InitLibrary::default();
            for path in &libraries {
                let lib = InitLibrary::read(path)?;
                merged.merge(lib).map_err(|e| ExperimentError::Invalid {
                    what: format!("ofc library merge {}", path.display()),
                    message: e.to_string(),
                })?;
            }
            let bytes = merged.to_bytes()?;
            experiments::write_new_bytes(&out, &bytes, force)?;
            say!(
                "wrote {}: {} entries from {} libraries",
                out.display(),
                merged.entries.len(),
                libraries.len()
            );
            Ok(())
        }
    }
}

/// The warm start of `ofc solve --library`: the screened nearest entry,
/// printed (to standard error), or an error if the library does not fit.
pub fn warm_start(
    path: &std::path::Path,
    task: &Task,
    candidates: usize,
) -> Result<Vec<f64>, ExperimentError> {
    let lib = InitLibrary::read(path)?;
    if lib.check_fits(task, &path.display().to_string())? {
        experiments::console::warn(format_args!(
            "{} was built for other weights, limits or solver settings: its plans warm-start a problem they were not solved for",
            path.display()
        ));
    }
    let w = lib
        .screened(task, candidates)
        .ok_or_else(|| ExperimentError::Invalid {
            what: format!("--library {}", path.display()),
            message: "no entry gives a finite rollout cost on this task".into(),
        })?;
    let e = &lib.entries[w.index];
    let n = task.nq();
    experiments::console::note(format_args!(
        "warm start: entry {} of {} (target ({}, {}, {}), key distance {}; its cold solve took {} iterations; rollout cost here {})",
        w.index,
        lib.entries.len(),
        num(e.key[n], 3),
        num(e.key[n + 1], 3),
        num(e.key[n + 2], 3),
        num(w.distance, 4),
        e.iterations,
        num(w.rollout_cost, 5)
    ));
    Ok(w.u)
}
