//! A report folder checked three ways (`ofc check-report`, `cargo xtask
//! reproduce-tables --check`): its structure (every section, file and finite
//! figure), the paper's claims as this project measures them, and its headline
//! numbers against a committed report within the tolerances of a rules file
//! (`configs/check.toml`).
//!
//! The structure is the same for a full and a reduced report (the test suite's
//! pipeline test runs the reduced one); the claims and the committed numbers
//! belong to the full report of the shipped configs.

mod outlook;

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::ExperimentError;

/// Headline numbers by section and key (`headline.json`).
pub type Headline = BTreeMap<String, BTreeMap<String, f64>>;

/// The sections every report of the shipped experiments has, by title prefix.
pub const SECTIONS: [&str; 16] = [
    "Table II",
    "Table III",
    "Table IV",
    "Fig. 6",
    "Fig. 5",
    "Fig. 4",
    "Fig. 7",
    "Sec. IV-C",
    "Minimum intervention",
    "Fig. 3",
    "Robustness beyond the paper",
    "MPC at rest",
    "Beyond reaching: via points",
    "Beyond reaching: a hit",
    "Beyond reaching: a throw",
    "Beyond reaching: around an obstacle",
];

/// Files every report of the shipped experiments writes (policy files of
/// rows every configuration keeps).
pub const FILES: [&str; 17] = [
    "table2.csv",
    "table3.csv",
    "table4.csv",
    "fig6.csv",
    "fig6_error.svg",
    "fig6_energy.svg",
    "fig5_gains.svg",
    "fig5_trajectories.svg",
    "fig4_barriers.svg",
    "fig7_contact.svg",
    "fig3_steepness.svg",
    "via_path.svg",
    "throw_path.svg",
    "obstacle_path.svg",
    "headline.json",
    "policies/table2-t_center.json",
    "policies/table4-t_down.json",
];

/// The largest joint-angle excess (rad) and joint-speed excess (rad/s) a plan
/// with hard limits may have (issue #13).
pub const HARD_LIMIT_SLACK: (f64, f64) = (1e-4, 1e-3);

/// One check and its outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// What was checked.
    pub check: String,
    /// Whether it held.
    pub passed: bool,
    /// The figures behind it.
    pub detail: String,
}

fn finding(check: impl Into<String>, passed: bool, detail: impl Into<String>) -> Finding {
    Finding {
        check: check.into(),
        passed,
        detail: detail.into(),
    }
}

/// A report folder as read back: `results.md` and `headline.json`.
#[derive(Clone, Debug)]
pub struct Report {
    /// The folder.
    pub dir: std::path::PathBuf,
    /// `results.md`.
    pub markdown: String,
    /// `headline.json`.
    pub headline: Headline,
}

/// Reads a `headline.json` (a non-finite figure is written as `null` and read
/// back as NaN).
pub fn read_headline(path: &Path) -> Result<Headline, ExperimentError> {
    let text = wam_model::read_text_file(path, 16 * 1024 * 1024)
        .map_err(|e| ExperimentError::io(path, e))?;
    let raw: BTreeMap<String, BTreeMap<String, Option<f64>>> = serde_json::from_str(&text)
        .map_err(|e| ExperimentError::Invalid {
            what: path.display().to_string(),
            message: format!("not a headline file: {e}"),
        })?;
    Ok(raw
        .into_iter()
        .map(|(s, m)| {
            let m = m
                .into_iter()
                .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
                .collect();
            (s, m)
        })
        .collect())
}

impl Report {
    /// Reads the report in `dir`.
    pub fn load(dir: &Path) -> Result<Self, ExperimentError> {
        let md_path = dir.join("results.md");
        let markdown = wam_model::read_text_file(&md_path, 64 * 1024 * 1024)
            .map_err(|e| ExperimentError::io(&md_path, e))?;
        let headline = read_headline(&dir.join("headline.json"))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            markdown,
            headline,
        })
    }

    /// A headline number, if the report has it.
    pub fn get(&self, section: &str, key: &str) -> Option<f64> {
        self.headline.get(section)?.get(key).copied()
    }

    /// The markdown of the section whose title starts with `title`, up to the
    /// next section.
    pub fn section_markdown(&self, title: &str) -> Option<&str> {
        let start = self.markdown.find(&format!("\n## {title}"))? + 1;
        let rest = &self.markdown[start..];
        let end = rest[3..].find("\n## ").map_or(rest.len(), |e| e + 4);
        Some(&rest[..end])
    }
}

/// The structure of a report of the shipped experiments, full or reduced:
/// every section and file, the machine and commit lines, every headline
/// figure finite, the plans with hard limits inside them (at least
/// `min_hard_figures` such figures), each row with a start spread inside its
/// own spread, and a written policy that reads back and validates.
pub fn structure(report: &Report, min_hard_figures: usize) -> Vec<Finding> {
    let mut out = vec![];
    for title in SECTIONS {
        out.push(finding(
            format!("section \"{title}\""),
            report.markdown.contains(&format!("\n## {title}")),
            "in results.md",
        ));
    }
    out.push(finding(
        "machine and commit lines",
        report.markdown.contains("machine:") && report.markdown.contains("commit:"),
        "in results.md",
    ));
    for f in FILES {
        let len = std::fs::metadata(report.dir.join(f)).map_or(0, |m| m.len());
        out.push(finding(
            format!("file {f}"),
            len > 100,
            format!("{len} bytes"),
        ));
    }
    let svg = std::fs::read_to_string(report.dir.join("fig5_gains.svg")).unwrap_or_default();
    out.push(finding(
        "fig5_gains.svg is an SVG with lines",
        svg.starts_with("<svg") && svg.contains("<polyline"),
        format!("{} bytes", svg.len()),
    ));
    let not_finite: Vec<String> = report
        .headline
        .iter()
        .flat_map(|(s, m)| {
            m.iter()
                .filter(|(_, v)| !v.is_finite())
                .map(move |(k, v)| format!("{s}.{k} = {v}"))
        })
        .collect();
    out.push(finding(
        "every headline figure is finite",
        not_finite.is_empty() && !report.headline.is_empty(),
        if not_finite.is_empty() {
            format!("{} sections", report.headline.len())
        } else {
            not_finite.join(", ")
        },
    ));
    out.extend(hard_limits(report, min_hard_figures));
    out.extend(spreads(report));
    let policy = report.dir.join("policies/table2-t_center.json");
    out.push(match crate::PolicyFile::read(&policy) {
        Ok(p) => {
            let l = p.policy();
            let ok = p.meta.format == crate::POLICY_FORMAT
                && l.horizon() > 0
                && l.nu() == 4
                && l.nx() == 8;
            finding(
                "policies/table2-t_center.json reads back (4 joints, K + 1 states)",
                ok,
                format!(
                    "{}: {} states, {} gains of {} × {}",
                    p.meta.format,
                    l.horizon() + 1,
                    l.horizon(),
                    l.nu(),
                    l.nx()
                ),
            )
        }
        Err(e) => finding(
            "policies/table2-t_center.json reads back",
            false,
            e.to_string(),
        ),
    });
    out
}

/// Every plan with hard limits inside them: the hard-limit rows of Tables
/// III–IV and the hard plan of Fig. 4 (its condition 3).
fn hard_limits(report: &Report, min_figures: usize) -> Vec<Finding> {
    let (pos_slack, vel_slack) = HARD_LIMIT_SLACK;
    let mut out = vec![];
    let mut count = 0;
    for (s, m) in &report.headline {
        for (k, v) in m {
            let is_hard = k.contains("hard limits") || (s == "fig4" && k.contains(".3."));
            if !is_hard {
                continue;
            }
            let bound =
                if k.ends_with("plan_position_violation_rad") || k.ends_with(".plan_violation") {
                    pos_slack
                } else if k.ends_with("plan_velocity_violation_rad_s")
                    || k.ends_with(".plan_velocity_violation")
                {
                    vel_slack
                } else {
                    continue;
                };
            count += 1;
            if v.is_nan() || *v > bound {
                out.push(finding(
                    format!("{s}.{k} inside its hard limit"),
                    false,
                    format!("{v} > {bound}"),
                ));
            }
        }
    }
    out.push(finding(
        "plans with hard limits stay inside them",
        count >= min_figures && out.is_empty(),
        format!("{count} figures (at least {min_figures}), angles to {pos_slack} rad, speeds to {vel_slack} rad/s"),
    ));
    out
}

/// Each row solved from perturbed starts lies inside its own spread (its own
/// solve is one of the starts).
fn spreads(report: &Report) -> Vec<Finding> {
    let mut out = vec![];
    for (s, m) in &report.headline {
        for (k, lo) in m {
            let Some(row) = k.strip_suffix(".spread.iterations_min") else {
                continue;
            };
            for (own, range) in [("iterations", "iterations"), ("error_mm", "plant_error_mm")] {
                let v = m.get(&format!("{row}.{own}")).copied().unwrap_or(f64::NAN);
                let lo = if range == "iterations" {
                    *lo
                } else {
                    m.get(&format!("{row}.spread.{range}_min"))
                        .copied()
                        .unwrap_or(f64::NAN)
                };
                let hi = m
                    .get(&format!("{row}.spread.{range}_max"))
                    .copied()
                    .unwrap_or(f64::NAN);
                out.push(finding(
                    format!("{s} {row}: {own} inside its start spread"),
                    lo <= v && v <= hi,
                    format!("{v} in {lo}–{hi}"),
                ));
            }
        }
    }
    out
}

/// The claims of the full report of the shipped configs: the paper's
/// qualitative findings as measured here, and the figures the README quotes.
pub fn claims(report: &Report) -> Vec<Finding> {
    let mut out = vec![];
    let h = |s: &str, k: &str| report.get(s, k).unwrap_or(f64::NAN);
    let mut claim =
        |what: &str, passed: bool, detail: String| out.push(finding(what, passed, detail));
    for t in ["t_center", "t_left", "t_right"] {
        let e = h("table2", &format!("{t}.error_mm"));
        claim(
            &format!("Table II {t}: error within 15 mm"),
            e > 0.0 && e < 15.0,
            format!("{e} mm"),
        );
        let en = h("table2", &format!("{t}.energy"));
        claim(
            &format!("Table II {t}: energy of the paper's order"),
            en > 2000.0 && en < 20000.0,
            format!("{en} N m"),
        );
        let e3 = h("table3", &format!("{t}.error_mm"));
        claim(
            &format!("Table III {t}: error within 50 mm"),
            e3 < 50.0,
            format!("{e3} mm"),
        );
    }
    let g = h("fig5", "max_position_gain");
    claim(
        "Fig. 5: gains below the factory P = 2000",
        g < 2000.0,
        format!("{g}"),
    );
    let r = h("fig5", "late_over_early");
    claim(
        "Fig. 5: gains rise towards the end",
        r > 2.0,
        format!("late/early {r}"),
    );
    let d = h("fig5", "diagonal_dominance");
    claim("Fig. 5: L diagonally dominant", d > 1.0, format!("{d}"));
    let f = h("fig7", "pd_over_ilqg_force");
    claim(
        "Fig. 7: high-gain PD pushes harder",
        f > 1.2,
        format!("PD/ILQG {f}"),
    );
    let (v0, v1, v2) = (
        h("fig4", "wam4_center_no_friction.0.plan_violation"),
        h("fig4", "wam4_center_no_friction.1.plan_violation"),
        h("fig4", "wam4_center_no_friction.2.plan_violation"),
    );
    claim(
        "Fig. 4: the paper's barriers halve the violation",
        v1 < 0.5 * v0,
        format!("{v1} against {v0} rad"),
    );
    claim(
        "Fig. 4: the barriers with a margin keep the arm inside",
        v2 == 0.0,
        format!("{v2} rad"),
    );
    let table3 = report.section_markdown("Table III").unwrap_or("");
    claim(
        "Table III: the paper's barriers let the elbow past its limit on t_center",
        table3.contains(
            "Joint limits along the plans (soft barriers, eq. 14, except the rows 'hard limits'): t_center: `j4_elbow`",
        ),
        "the computed limits line of Table III".into(),
    );
    claim(
        "Table III: the spread over 5 starts",
        table3.contains("The same rows from 5 starts"),
        "the spread table of Table III".into(),
    );
    let mpc = h("robustness", "wam7 t_right.mpc.heavy.error_mm");
    let fixed = h("robustness", "wam7 t_right.ofc-fixed-policy.heavy.error_mm");
    claim(
        "Robustness: MPC holds the WAM7 reach on the heavier plant",
        mpc < 4.0 && mpc < fixed,
        format!("MPC {mpc} mm, fixed policy {fixed} mm"),
    );
    let policy = report.dir.join("policies/table2-t_center.json");
    let knots = crate::PolicyFile::read(&policy).map_or(0, |p| p.horizon() + 1);
    claim(
        "Table II's policy has the paper's K = 800 knots",
        knots == 801,
        format!("{knots} states"),
    );
    out.extend(outlook::claims(report));
    out
}

/// The tolerance rules (`configs/check.toml`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// The rules, first match wins; a key no rule matches is an error.
    pub rule: Vec<Rule>,
}

/// How one class of headline keys is compared.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// `section.key` patterns, `*` matching any characters.
    pub keys: String,
    /// Why this tolerance (shown with a difference).
    pub why: String,
    /// Not compared (machine-dependent figures: timings).
    #[serde(default)]
    pub ignore: bool,
    /// Relative tolerance, of the committed value.
    #[serde(default)]
    pub rel: f64,
    /// Absolute tolerance.
    #[serde(default)]
    pub abs: f64,
    /// For a row with a start spread: also accepted anywhere inside the
    /// committed spread of this figure (`<row>.spread.<name>_min/_max`),
    /// widened by the tolerances. The row's own figure is one draw among the
    /// spread's: another machine's rounding may draw another.
    #[serde(default)]
    pub within_spread: Option<String>,
}

impl Tolerances {
    /// Reads and checks a rules file.
    pub fn read(path: &Path) -> Result<Self, ExperimentError> {
        let t: Self = ofc_costs::read_toml(path)?;
        for r in &t.rule {
            if !(r.rel.is_finite() && r.rel >= 0.0 && r.abs.is_finite() && r.abs >= 0.0) {
                return Err(ExperimentError::Invalid {
                    what: format!("{}: rule {:?}", path.display(), r.keys),
                    message: format!(
                        "rel = {} and abs = {} must be finite and >= 0",
                        r.rel, r.abs
                    ),
                });
            }
        }
        Ok(t)
    }

    fn rule(&self, key: &str) -> Option<&Rule> {
        self.rule.iter().find(|r| glob(&r.keys, key))
    }
}

/// Whether `text` matches `pattern`, `*` matching any run of characters.
pub fn glob(pattern: &str, text: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == text;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !text.starts_with(first) || text.len() < first.len() + last.len() || !text.ends_with(last) {
        return false;
    }
    let mut rest = &text[first.len()..text.len() - last.len()];
    for p in &parts[1..parts.len() - 1] {
        match rest.find(p) {
            Some(i) => rest = &rest[i + p.len()..],
            None => return false,
        }
    }
    true
}

/// Every committed headline number against the run's: each within its rule's
/// tolerance, none missing, none new.
pub fn against(run: &Headline, committed: &Headline, rules: &Tolerances) -> Vec<Finding> {
    let mut out = vec![];
    let mut compared = 0;
    for (s, m) in committed {
        for (k, &want) in m {
            let key = format!("{s}.{k}");
            let Some(rule) = rules.rule(&key) else {
                out.push(finding(
                    key,
                    false,
                    "no rule of the tolerances file matches this key".to_string(),
                ));
                continue;
            };
            let got = run.get(s).and_then(|r| r.get(k)).copied();
            let Some(got) = got else {
                out.push(finding(
                    key,
                    false,
                    format!("missing from the run (committed {want})"),
                ));
                continue;
            };
            if rule.ignore {
                continue;
            }
            compared += 1;
            let tol = rule.abs + rule.rel * want.abs();
            let mut ok = (got - want).abs() <= tol || (got.is_nan() && want.is_nan());
            let mut range = String::new();
            if let (false, Some(name)) = (ok, &rule.within_spread) {
                let row = k.rsplit_once('.').map_or("", |(r, _)| r);
                let lo = m.get(&format!("{row}.spread.{name}_min"));
                let hi = m.get(&format!("{row}.spread.{name}_max"));
                if let (Some(&lo), Some(&hi)) = (lo, hi) {
                    let widen = |v: f64| rule.abs + rule.rel * v.abs();
                    ok = got >= lo - widen(lo) && got <= hi + widen(hi);
                    range = format!(", committed spread {lo}–{hi}");
                }
            }
            if !ok {
                out.push(finding(
                    key,
                    false,
                    format!(
                        "{got} against the committed {want} (± {tol:.3e}{range}; rule \"{}\": {})",
                        rule.keys, rule.why
                    ),
                ));
            }
        }
    }
    for (s, m) in run {
        for k in m.keys() {
            if !committed.get(s).is_some_and(|c| c.contains_key(k)) {
                out.push(finding(
                    format!("{s}.{k}"),
                    false,
                    "new in the run, not in the committed report (regenerate docs/results)",
                ));
            }
        }
    }
    out.push(finding(
        "headline numbers against the committed report",
        compared > 0,
        format!("{compared} compared"),
    ));
    out
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
