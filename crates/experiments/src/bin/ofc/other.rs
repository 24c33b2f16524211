//! `ofc bench` and `ofc check-model`.

use std::path::{Path, PathBuf};

use experiments::{ExperimentError, Outputs};

use crate::say;

pub fn bench(
    json: Option<PathBuf>,
    force: bool,
    crocoddyl: Option<PathBuf>,
) -> Result<(), ExperimentError> {
    let mut outputs = Outputs::new();
    if let Some(j) = &json {
        outputs.add(j, "bench JSON")?;
    }
    outputs.check(force)?;
    let reference = match &crocoddyl {
        Some(p) => Some(experiments::crocoddyl_costs(p)?),
        None => None,
    };
    let rows = experiments::run_bench(Path::new("."), reference.as_deref())?;
    for table in [
        experiments::bench_table(&rows),
        experiments::reference_table(&rows),
        experiments::library_table(&rows),
    ] {
        experiments::console::say_text(&table)?;
    }
    if let Some(j) = json {
        experiments::write_new(
            &j,
            &serde_json::to_string_pretty(&rows).unwrap_or_default(),
            force,
        )?;
        say!("wrote {}", j.display());
    }
    Ok(())
}

fn parse_target(s: &str) -> Result<(String, [f64; 3]), ExperimentError> {
    let bad = |m: String| ExperimentError::Invalid {
        what: format!("--target {s:?}"),
        message: m,
    };
    let (name, xyz) = s
        .split_once('=')
        .ok_or_else(|| bad("expected name=x,y,z".into()))?;
    let v: Vec<f64> = xyz
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| bad(e.to_string()))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad("expected three finite numbers".into()));
    }
    Ok((name.to_string(), [v[0], v[1], v[2]]))
}

pub fn check_model(
    urdf: PathBuf,
    tip: String,
    q0: Vec<f64>,
    targets: Vec<String>,
) -> Result<(), ExperimentError> {
    if let Some(v) = q0.iter().find(|v| !v.is_finite()) {
        return Err(ExperimentError::Invalid {
            what: "--q0".into(),
            message: format!("contains {v}"),
        });
    }
    let parsed: Vec<(String, [f64; 3])> = targets
        .iter()
        .map(|t| parse_target(t))
        .collect::<Result<_, _>>()?;
    let refs: Vec<(&str, [f64; 3])> = parsed.iter().map(|(n, t)| (n.as_str(), *t)).collect();
    let report = experiments::check_model(&urdf, &tip, &q0, &refs).map_err(|e| {
        ExperimentError::Invalid {
            what: urdf.display().to_string(),
            message: e.to_string(),
        }
    })?;
    experiments::console::say_text(&report)
}
