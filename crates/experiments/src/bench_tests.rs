//! The benchmark command's tests: the library table (the budgeted solve against the cold one) and reading Crocoddyl's summaries (bad ones named).

use super::*;

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("ofc-bench-{}-{name}", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

fn fake(target: &str, problem: &str, iterations: usize, ms: f64, cost: f64) -> BenchRow {
    BenchRow {
        robot: "wam7".into(),
        target: target.into(),
        problem: problem.into(),
        iterations,
        solve_ms: ms,
        ms_per_iter: ms / iterations as f64,
        final_cost: cost,
        error_mm: 2.5,
        linearize_ms_per_iter: 0.0,
        backward_ms_per_iter: 0.0,
        forward_ms_per_iter: 0.0,
        status: "Converged".into(),
        reference_cost: None,
        ms_to_reference: None,
        iterations_to_reference: None,
        trace: vec![],
    }
}

#[test]
fn library_table_compares_the_budgeted_solve_with_the_cold_one() {
    let rows = vec![
        fake("grid1", "paper, dense library: cold", 120, 1000.0, 200.0),
        fake("grid1", "paper, dense library: nearest", 40, 350.0, 200.1),
        fake("grid1", "paper, dense library: screened", 30, 300.0, 199.9),
        fake(
            "grid1",
            "paper, dense library: screened, 100 ms budget",
            11,
            104.0,
            201.0,
        ),
        // A cold row without its partners is left out.
        fake("grid2", "paper, dense library: cold", 90, 800.0, 150.0),
    ];
    let t = library_table(&rows);
    assert_eq!(t.lines().count(), 3, "{t}");
    assert!(t.contains("| wam7 | grid1 | 120 / 1000 / 200.000 | 40 / 350 / 200.100 | 30 / 300 / 199.900 | 11 / 104 / 201.000 | +0.50 % | 2.50 |"), "{t}");
    assert!(!t.contains("grid2"));
    assert_eq!(library_table(&rows[4..]), "");
}

#[test]
fn crocoddyl_summaries_are_read_and_bad_ones_named() {
    let ok = write(
        "ok.json",
        r#"[{"robot": "wam7", "solver": "fddp", "target_name": "center", "K": 800, "final_cost": 143.5},
            {"robot": "wam7", "solver": "boxfddp", "target_name": "center", "K": 800, "final_cost": 146.0},
            {"robot": "wam4", "solver": "fddp", "target_name": "left", "K": 160, "final_cost": 50.0}]"#,
    );
    let c = crocoddyl_costs(&ok).unwrap();
    assert_eq!(c, vec![("wam7".into(), "center".into(), 143.5)]);
    let not_list = write("obj.json", r#"{"robot": "wam7"}"#);
    let e = crocoddyl_costs(&not_list).unwrap_err().to_string();
    assert!(e.contains("obj.json") && e.contains("list"), "{e}");
    let none = write(
        "none.json",
        r#"[{"solver": "boxfddp", "K": 800, "final_cost": 1.0}]"#,
    );
    assert!(crocoddyl_costs(&none)
        .unwrap_err()
        .to_string()
        .contains("no FDDP run"));
    let nan = write(
        "nan.json",
        r#"[{"robot": "wam7", "solver": "fddp", "target_name": "left", "K": 800, "final_cost": null}]"#,
    );
    assert!(crocoddyl_costs(&nan)
        .unwrap_err()
        .to_string()
        .contains("final_cost"));
    let missing = std::env::temp_dir().join("ofc-bench-no-such-file.json");
    assert!(crocoddyl_costs(&missing)
        .unwrap_err()
        .to_string()
        .contains("no-such-file"));
    for p in [ok, not_list, none, nan] {
        let _ = std::fs::remove_file(p);
    }
}
