//! The task parser on mutated copies of the shipped task files (issue #15): it
//! never panics, a task it accepts holds only finite numbers, and a file in
//! which a number was made non-finite is refused.

#[path = "../../../tests/support/mutate.rs"]
mod mutate;

use std::path::{Path, PathBuf};

use mutate::{apply, mutation, no_panic, non_finite_numbers};
use ofc_costs::Task;
use proptest::prelude::*;

fn tasks_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tasks")
}

/// The shipped task files, in name order.
fn seeds() -> Vec<String> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(tasks_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect()
}

fn find_non_finite(v: &toml::Value, at: &str) -> Option<String> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Some(format!("{at} = {f}")),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, x)| find_non_finite(x, &format!("{at}[{i}]"))),
        toml::Value::Table(t) => t
            .iter()
            .find_map(|(k, x)| find_non_finite(x, &format!("{at}.{k}"))),
        _ => None,
    }
}

/// Every number of an accepted task is finite: its configuration, its start,
/// target and period, and its model's parameters (limits may be ±∞, never NaN).
fn all_finite(t: &Task) -> Result<(), String> {
    let config = toml::Value::try_from(&t.config).map_err(|e| e.to_string())?;
    if let Some(bad) = find_non_finite(&config, "task") {
        return Err(bad);
    }
    let finite = |what: &str, v: &[f64]| match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{what} holds {x}")),
        None => Ok(()),
    };
    finite("x0", &t.x0())?;
    finite("target", &t.target_position)?;
    finite("dt", &[t.dt])?;
    finite("armature", &t.model.armature)?;
    finite("viscous", &t.model.friction.viscous)?;
    finite("coulomb", &t.model.friction.coulomb)?;
    finite("steepness", &[t.model.friction.steepness])?;
    finite("gravity compensation", &t.gravity_compensation())?;
    if let Some(r) = &t.target_rotation {
        finite("target rotation", r.as_flattened())?;
    }
    for (what, v) in [
        ("q_min", &t.limits.q_min),
        ("q_max", &t.limits.q_max),
        ("qd_max", &t.limits.qd_max),
    ] {
        if v.iter().any(|x| x.is_nan()) {
            return Err(format!("{what} holds NaN"));
        }
    }
    Ok(())
}

fn parse(text: &str) -> Result<Result<Task, ofc_costs::TaskError>, String> {
    no_panic(|| Task::from_toml_str(text, &tasks_dir()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn mutated_tasks_never_panic_and_hold_only_finite_numbers(
        s in 0..seeds().len(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        let text = apply(&seeds()[s], &ms, true, true);
        let parsed = parse(&text);
        prop_assert!(parsed.is_ok(), "panicked: {:?} on {ms:?}", parsed.err());
        if let Ok(Ok(t)) = parsed {
            prop_assert!(all_finite(&t).is_ok(), "{:?} after {ms:?}", all_finite(&t));
        }
    }

    #[test]
    fn a_non_finite_number_is_refused(
        s in 0..seeds().len(),
        ms in non_finite_numbers(),
    ) {
        // Every number outside comments and strings is a value the task reads.
        let text = apply(&seeds()[s], &ms, true, true);
        let parsed = parse(&text);
        prop_assert!(parsed.is_ok(), "panicked on {ms:?}");
        prop_assert!(parsed.unwrap().is_err(), "accepted {ms:?}");
    }
}

#[test]
fn the_seeds_parse_unmutated() {
    for text in seeds() {
        all_finite(&Task::from_toml_str(&text, &tasks_dir()).unwrap()).unwrap();
    }
}
