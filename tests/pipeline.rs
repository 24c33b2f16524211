//! The whole pipeline on a reduced copy of the shipped configs: every
//! experiment's code path and the report's structure, in under a minute.
//!
//! The reduced copy keeps every experiment and each kind of row (default,
//! explicit Euler, hard limits, a start spread), with 2 trials per row and
//! K = 200 knots instead of 800 (dt = 8 ms, the plants' period with it). Its
//! numbers are not the report's: the golden numbers and the paper's claims of
//! the full report are checked in release by `cargo xtask reproduce-tables
//! --check` (`.ci/run`), through the same `experiments::check` as here.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Knots of the reduced tasks (the shipped ones have 800 over 1.6 s).
const STEPS: i64 = 200;

/// The rows each reduced experiment keeps (`None`: all of them).
fn kept_rows(experiment: &str) -> Option<&'static [&'static str]> {
    Some(match experiment {
        "table2" => &["t_center"],
        "table3" => &[
            "t_center",
            "t_center, explicit Euler",
            "t_center, hard limits",
        ],
        "table4" => &["t_down", "t_front, explicit Euler", "t_down, hard limits"],
        "computation" => &["wam4_center"],
        "robustness" => &["wam4 t_center", "wam7 t_right"],
        "rest" => &["wam7 t_center"],
        _ => return None,
    })
}

fn read_table(path: &Path) -> Table {
    std::fs::read_to_string(path).unwrap().parse().unwrap()
}

fn write_table(path: &Path, t: &Table) {
    std::fs::write(path, toml::to_string(t).unwrap()).unwrap();
}

fn set(t: &mut Table, section: &str, key: &str, v: Value) {
    let s = t.get_mut(section).and_then(Value::as_table_mut).unwrap();
    assert!(
        s.contains_key(key),
        "[{section}] {key} is in the shipped file"
    );
    s.insert(key.into(), v);
}

/// A copy of `configs/` in `dir`, reduced (module docs).
fn reduced_configs(dir: &Path) -> PathBuf {
    let configs = dir.join("configs");
    copy_dir(&root().join("configs"), &configs);
    // The shipped examples (the report's Panda rows) load their URDFs from
    // the test fixtures, beside configs/.
    copy_dir(
        &root().join("tests/fixtures/robots"),
        &dir.join("tests/fixtures/robots"),
    );
    for sub in ["tasks", "bench", "examples"] {
        for f in toml_files(&configs.join(sub)) {
            let mut t = read_table(&f);
            if t.contains_key("horizon") {
                // The reduced knot spacing, 1.6 s / STEPS, on every horizon.
                let duration = t["horizon"].get("duration").and_then(Value::as_float);
                let steps = duration.map_or(STEPS, |d| (STEPS as f64 * d / 1.6).round() as i64);
                set(&mut t, "horizon", "steps", Value::Integer(steps));
            } else if t.contains_key("robot") {
                // A task on the default horizon (1.6 s, 800 steps).
                let mut h = Table::new();
                h.insert("steps".into(), Value::Integer(STEPS));
                t.insert("horizon".into(), Value::Table(h));
            }
            write_table(&f, &t);
        }
    }
    let dt = 1.6 / STEPS as f64;
    for f in toml_files(&configs.join("plants")) {
        let mut t = read_table(&f);
        if t.contains_key("dt") {
            t.insert("dt".into(), Value::Float(dt));
        }
        write_table(&f, &t);
    }
    for f in toml_files(&configs.join("experiments")) {
        let mut t = read_table(&f);
        let name = t["name"].as_str().unwrap().to_string();
        t.insert("trials".into(), Value::Integer(2));
        if let Some(keep) = kept_rows(&name) {
            let rows = t.get_mut("tasks").and_then(Value::as_array_mut).unwrap();
            rows.retain(|r| keep.contains(&r["name"].as_str().unwrap()));
            assert_eq!(rows.len(), keep.len(), "{name}: every kept row exists");
        }
        match name.as_str() {
            // The spread's code path on one experiment, with one extra start.
            "table3" => set(&mut t, "reaching", "perturbed_starts", Value::Integer(1)),
            "table4" => set(&mut t, "reaching", "perturbed_starts", Value::Integer(0)),
            "fig3" => set(
                &mut t,
                "steepness",
                "values",
                Value::Array(vec![Value::Float(20.0), Value::Float(200.0)]),
            ),
            "computation" => {
                set(&mut t, "computation", "coarse_steps", Value::Integer(40));
                set(
                    &mut t,
                    "computation",
                    "fd_max_iterations",
                    Value::Integer(3),
                );
                set(
                    &mut t,
                    "computation",
                    "iteration_repeats",
                    Value::Integer(1),
                );
            }
            _ => {}
        }
        write_table(&f, &t);
    }
    configs
}

fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

#[test]
fn reduced_pipeline_writes_a_complete_sane_report() {
    let tmp = std::env::temp_dir().join(format!("ofc-pipeline-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let configs = reduced_configs(&tmp);
    let out = tmp.join("report");
    let files = experiments::experiment_files(&configs.join("experiments")).unwrap();
    assert_eq!(
        files.len(),
        16,
        "one experiment file per table/figure, robustness, MPC at rest, via points, a hit, a throw and an obstacle"
    );
    experiments::run_all(&files, &out, None, false).unwrap();
    let report = experiments::check::Report::load(&out).unwrap();
    // Hard rows kept: Table III 1, Table IV 1, Fig. 4's hard plans 3; angle and speed each.
    let findings = experiments::check::structure(&report, 2 * (1 + 1 + 3));
    let failed: Vec<_> = findings.iter().filter(|f| !f.passed).collect();
    assert!(failed.is_empty(), "{failed:#?}");
    assert!(
        findings
            .iter()
            .any(|f| f.check.contains("inside its start spread")),
        "the spread's code path ran"
    );
    // A check that cannot fail is no check: a broken report is caught.
    std::fs::remove_file(out.join("fig7_contact.svg")).unwrap();
    let findings = experiments::check::structure(&report, 2 * (1 + 1 + 3));
    assert!(findings
        .iter()
        .any(|f| !f.passed && f.check == "file fig7_contact.svg"));
    let _ = std::fs::remove_dir_all(&tmp);
}
