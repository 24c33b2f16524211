//! `ofc bench`, `ofc check-model` and `ofc check-report`.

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

/// `ofc check-report`: every finding that failed in full, then a count.
pub fn check_report(dir: &Path, against: Option<(&Path, &Path)>) -> Result<(), ExperimentError> {
    use experiments::check;
    let report = check::Report::load(dir)?;
    // Tables III–IV's hard rows (3 + 2) and Fig. 4's hard plans (3), angle and speed each.
    let mut findings = check::structure(&report, 2 * (3 + 2 + 3));
    findings.extend(check::claims(&report));
    if let Some((committed, rules)) = against {
        let committed = check::read_headline(committed)?;
        let rules = check::Tolerances::read(rules)?;
        findings.extend(check::against(&report.headline, &committed, &rules));
    }
    let failed: Vec<&check::Finding> = findings.iter().filter(|f| !f.passed).collect();
    for f in &failed {
        say!("FAILED {}: {}", f.check, f.detail);
    }
    say!(
        "{}: {} of {} checks passed",
        dir.display(),
        findings.len() - failed.len(),
        findings.len()
    );
    if failed.is_empty() {
        Ok(())
    } else {
        Err(ExperimentError::Invalid {
            what: dir.display().to_string(),
            message: format!("{} check(s) failed (listed above)", failed.len()),
        })
    }
}
