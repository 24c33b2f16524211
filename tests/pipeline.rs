//! The whole pipeline on the shipped configs, reduced to 2 trials per row: the
//! report's structure, sane figures, and golden headline numbers with tolerances.

use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

#[test]
fn reduced_pipeline_writes_a_complete_sane_report() {
    let out = std::env::temp_dir().join(format!("ofc-pipeline-{}", std::process::id()));
    let files = experiments::experiment_files(&root().join("configs/experiments")).unwrap();
    assert_eq!(
        files.len(),
        11,
        "one experiment file per table/figure, and robustness"
    );
    let sections = experiments::run_all(&files, &out, Some(2), true).unwrap();
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    for title in [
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
    ] {
        assert!(
            md.contains(&format!("## {title}")),
            "missing section {title}"
        );
    }
    assert!(md.contains("machine:") && md.contains("commit:"));
    // The paper's barrier weight lets the 7-DoF elbow past its limit; the report
    // says so from the plans (Table III), not from a typed note.
    let table3 = &md[md.find("## Table III").unwrap()..md.find("## Table IV").unwrap()];
    assert!(
        table3
            .contains("Joint limits along the plans (soft barriers, eq. 14, except the rows 'hard limits'): t_center: `j4_elbow`"),
        "{table3}"
    );
    for f in [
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
        "headline.json",
        "policies/table2-t_center.json",
        "policies/table4-t_down.json",
    ] {
        let p = out.join(f);
        assert!(p.exists(), "missing {f}");
        assert!(
            std::fs::metadata(&p).unwrap().len() > 100,
            "{f} is nearly empty"
        );
    }
    let svg = std::fs::read_to_string(out.join("fig5_gains.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("<polyline"));
    // Every headline figure is finite.
    for s in &sections {
        for (k, v) in &s.headline {
            assert!(v.is_finite(), "{}.{k} = {v}", s.name);
        }
    }
    let h = |sec: &str, key: &str| -> f64 {
        let s = sections.iter().find(|s| s.name == sec).unwrap();
        *s.headline
            .get(key)
            .unwrap_or_else(|| panic!("{sec}.{key} missing; has {:?}", s.headline.keys()))
    };
    // Sane bounds.
    for t in ["t_center", "t_left", "t_right"] {
        let e = h("table2", &format!("{t}.error_mm"));
        assert!(e > 0.0 && e < 15.0, "table2 {t}: {e} mm");
        let en = h("table2", &format!("{t}.energy"));
        assert!(en > 2000.0 && en < 20000.0, "table2 {t}: energy {en}");
        assert!(h("table3", &format!("{t}.error_mm")) < 50.0);
    }
    // Golden headline numbers (this commit's values; tolerances for platform
    // rounding and small algorithm changes — a real regression moves them more).
    let golden = [
        ("table2", "t_center.error_mm", 2.57, 0.25),
        ("table2", "t_center.energy", 5012.0, 0.05),
        ("table2", "t_left.energy", 6736.0, 0.05),
        ("table3", "t_center.energy", 8543.0, 0.05),
        ("fig6", "energy_ratio_c_stable", 1.46, 0.10),
        ("fig7", "pd_over_ilqg_force", 1.5, 0.15),
    ];
    for (sec, key, value, tol) in golden {
        let v = h(sec, key);
        assert!(
            (v - value).abs() <= tol * value,
            "{sec}.{key} = {v}, golden {value} ± {:.0} %",
            100.0 * tol
        );
    }
    // The paper's qualitative claims, as measured here.
    assert!(
        h("fig5", "max_position_gain") < 2000.0,
        "gains below the factory P"
    );
    assert!(
        h("fig5", "late_over_early") > 2.0,
        "gains rise towards the end"
    );
    assert!(h("fig5", "diagonal_dominance") > 1.0);
    assert!(
        h("fig7", "pd_over_ilqg_force") > 1.2,
        "high-gain PD pushes harder"
    );
    assert!(
        h("fig4", "wam4_center_no_friction.1.plan_violation")
            < 0.5 * h("fig4", "wam4_center_no_friction.0.plan_violation")
    );
    assert_eq!(h("fig4", "wam4_center_no_friction.2.plan_violation"), 0.0);
    // Every plan with hard limits stays inside them: angles to 1e-4 rad,
    // velocities to 1e-3 rad/s (issue #13).
    let mut hard = 0;
    for s in &sections {
        for (k, v) in &s.headline {
            let is_hard = k.contains("hard limits") || (s.name == "fig4" && k.contains(".3."));
            if !is_hard {
                continue;
            }
            if k.ends_with("plan_position_violation_rad") || k.ends_with(".plan_violation") {
                assert!(*v <= 1e-4, "{}.{k} = {v} rad", s.name);
                hard += 1;
            }
            if k.ends_with("plan_velocity_violation_rad_s")
                || k.ends_with(".plan_velocity_violation")
            {
                assert!(*v <= 1e-3, "{}.{k} = {v} rad/s", s.name);
                hard += 1;
            }
        }
    }
    assert!(
        hard >= 2 * (3 + 2 + 3),
        "hard-limit rows of Tables III, IV and Fig. 4: {hard}"
    );
    // Tables III and IV's spread over perturbed starts includes each row's own solve.
    assert!(table3.contains("The same rows from 5 starts"), "{table3}");
    for (sec, t) in [
        ("table3", "t_center"),
        ("table3", "t_left"),
        ("table3", "t_right"),
        ("table3", "t_right, hard limits"),
        ("table4", "t_down"),
        ("table4", "t_front, explicit Euler"),
    ] {
        for (own, range) in [("iterations", "iterations"), ("error_mm", "plant_error_mm")] {
            let v = h(sec, &format!("{t}.{own}"));
            let lo = h(sec, &format!("{t}.spread.{range}_min"));
            let hi = h(sec, &format!("{t}.spread.{range}_max"));
            assert!(lo <= v && v <= hi, "{sec} {t}: {own} {v} outside {lo}–{hi}");
        }
    }
    // Re-planning holds the 7-DoF reach on the heavier robot where the fixed
    // policy drifts (issue #14; 10-trial figures in docs/results).
    let mpc = h("robustness", "wam7 t_right.mpc.heavy.error_mm");
    let fixed = h("robustness", "wam7 t_right.ofc-fixed-policy.heavy.error_mm");
    assert!(mpc < 4.0 && mpc < fixed, "MPC {mpc} mm, fixed {fixed} mm");
    // A written policy reads back and validates.
    let p = experiments::PolicyFile::read(&out.join("policies/table2-t_center.json")).unwrap();
    assert_eq!(p.format, "ofc-policy/2");
    assert_eq!(p.x_nominal.len(), 801);
    assert_eq!(p.feedback_gains[0].len(), 4);
    assert_eq!(p.feedback_gains[0][0].len(), 8);
    let _ = std::fs::remove_dir_all(&out);
}
