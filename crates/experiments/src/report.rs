//! The report: `results.md` with every section, raw CSVs, SVG figures and policy
//! files, plus the machine and commit it ran on.

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::config::Experiment;
use crate::error::ExperimentError;
use crate::output::{manifest_text, read_manifest, refuse_links_below, write_new, Outputs};
use crate::runners::{output_files, run, Section};

/// The experiment files of a directory, sorted by their leading number, then name.
pub fn experiment_files(dir: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| ExperimentError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    // By the number the name starts with ("10_x" after "9_y"), then by name.
    let key = |p: &PathBuf| {
        let stem = p
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let digits: String = stem.chars().take_while(|c| c.is_ascii_digit()).collect();
        (digits.parse::<u64>().unwrap_or(u64::MAX), stem)
    };
    v.sort_by_key(key);
    if v.is_empty() {
        return Err(ExperimentError::Invalid {
            what: dir.display().to_string(),
            message: "no experiment files (*.toml)".into(),
        });
    }
    Ok(v)
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!(
        "{cpu}, {cores} cores, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}

fn commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "--short", "HEAD"]) {
        Some(c) => {
            let dirty = run(&[
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                "crates",
                "configs",
                "xtask",
                "Cargo.toml",
                "Cargo.lock",
            ])
            .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{c} (with uncommitted changes)")
            } else {
                c
            }
        }
        None => "unknown (not a git checkout)".into(),
    }
}

/// Loads and runs the given experiment files and writes the report into `out`.
/// Returns the sections.
///
/// The folder belongs to the report (README, "Outputs"): every file this run
/// writes is known and checked before any work; without `force` none may exist
/// yet; with it, the previous report's files (listed in its manifest,
/// [`crate::output::MANIFEST`]) are replaced, and those this run does not write
/// again are removed. Files the command did not write are never touched.
pub fn run_all(
    files: &[PathBuf],
    out: &Path,
    trials: Option<usize>,
    force: bool,
) -> Result<Vec<Section>, ExperimentError> {
    let start = Instant::now();
    if let Some(t) = trials {
        crate::config::check_trials(t)?;
    }
    // Load everything first: a bad file fails before any work or output.
    let exps: Vec<Experiment> = files
        .iter()
        .map(|f| Experiment::load(f))
        .collect::<Result<_, _>>()?;
    // Every output, named before any work.
    let mut planned: Vec<String> = vec![
        "results.md".into(),
        "headline.json".into(),
        crate::output::MANIFEST.into(),
    ];
    let mut names = std::collections::BTreeSet::new();
    for e in &exps {
        if !names.insert(e.config.name.clone()) {
            return Err(ExperimentError::Invalid {
                what: e.path.display().to_string(),
                message: format!(
                    "name {:?} is used by two experiments of this run",
                    e.config.name
                ),
            });
        }
        planned.extend(output_files(e));
    }
    let mut outputs = Outputs::new();
    for rel in &planned {
        refuse_links_below(out, rel)?;
        outputs.add(&out.join(rel), rel)?;
    }
    outputs.check(force)?;
    let previous = read_manifest(out)?;
    for rel in &previous {
        refuse_links_below(out, rel)?;
    }
    let stale: Vec<&String> = previous.iter().filter(|f| !planned.contains(f)).collect();

    let sections: Vec<Section> = exps.iter().map(|e| run(e, trials)).collect();
    for s in &sections {
        for (rel, _) in &s.files {
            if !planned.contains(rel) {
                return Err(ExperimentError::Invalid {
                    what: format!("experiment {}", s.name),
                    message: format!("wrote {rel}, which it did not declare (a bug)"),
                });
            }
        }
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Results: Mitrovic et al., ICRA 2010, regenerated\n");
    let _ = writeln!(
        md,
        "Written by `cargo xtask reproduce-tables` from `configs/experiments/`; every figure below is computed on this run \
         (the paper's values are labelled reference values from the configs).\n"
    );
    let _ = writeln!(md, "- machine: {}", machine());
    let _ = writeln!(md, "- commit: {}", commit());
    let _ = writeln!(
        md,
        "- trials per row: {}",
        trials.map_or("as configured (10)".to_string(), |t| t.to_string())
    );
    let _ = writeln!(
        md,
        "- total wall time: {:.1} s\n",
        start.elapsed().as_secs_f64()
    );
    let _ = writeln!(md, "The robot is `plant-sim`'s simulated WAM (perturbed friction, stiction, mass errors, sensor and torque noise; \
        see docs/plant-sim.md), not the real arm; the planning model includes the WAM's reflected rotor inertia (docs/ofc-costs.md).\n");
    let _ = writeln!(md, "| experiment | wall time [s] |\n|---|---|");
    for s in &sections {
        let _ = writeln!(
            md,
            "| [{}](#{}) | {:.1} |",
            s.title,
            anchor(&s.title),
            s.wall_s
        );
    }
    for s in &sections {
        let _ = writeln!(md, "\n## {}\n\n{}", s.title, s.markdown);
    }
    for s in &sections {
        for (rel, text) in &s.files {
            write_new(&out.join(rel), text, force)?;
        }
    }
    let mut summary = serde_json::Map::new();
    for s in &sections {
        summary.insert(
            s.name.clone(),
            serde_json::to_value(&s.headline).unwrap_or_default(),
        );
    }
    write_new(
        &out.join("headline.json"),
        &serde_json::to_string_pretty(&summary).unwrap_or_default(),
        force,
    )?;
    let results_md = out.join("results.md");
    write_new(&results_md, &md, force)?;
    let written: Vec<String> = planned
        .iter()
        .filter(|f| f.as_str() != crate::output::MANIFEST)
        .filter(|f| out.join(f).exists())
        .cloned()
        .collect();
    write_new(
        &out.join(crate::output::MANIFEST),
        &manifest_text(&written),
        force,
    )?;
    // The previous report's files that this one does not write again.
    let mut removed = 0;
    for rel in stale {
        let p = out.join(rel);
        if std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_file())
            && std::fs::remove_file(&p).is_ok()
        {
            removed += 1;
        }
    }
    crate::console::note(format_args!(
        "wrote {} ({} files{}; {:.1} s)",
        results_md.display(),
        written.len(),
        if removed > 0 {
            format!(", removed {removed} of the previous report")
        } else {
            String::new()
        },
        start.elapsed().as_secs_f64()
    ));
    Ok(sections)
}

fn anchor(title: &str) -> String {
    title
        .to_lowercase()
        .chars()
        .filter_map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                Some(c)
            } else if c == ' ' {
                Some('-')
            } else {
                None
            }
        })
        .collect()
}
