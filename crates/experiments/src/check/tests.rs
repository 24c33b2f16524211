//! The report checker's tests: the tolerance rules' globs, a difference beyond its tolerance named (timings ignored), missing, new and unruled keys, a row inside its committed spread.

use super::*;

#[test]
fn glob_matches_stars_anywhere() {
    assert!(glob("*", "a.b"));
    assert!(glob("*_ms", "computation.wam4.rollout_ms"));
    assert!(!glob("*_ms", "computation.wam4.rollout_ms2"));
    assert!(glob(
        "table3.*.iterations",
        "table3.t_left, hard limits.iterations"
    ));
    assert!(!glob("table3.*.iterations", "table4.t_left.iterations"));
    assert!(glob("a*b*c", "a-b-b-c"));
    assert!(!glob("a*b*c", "a-c"));
    assert!(glob("exact", "exact") && !glob("exact", "exact2"));
    assert!(!glob("ab*ba", "aba"));
}

fn headline(pairs: &[(&str, &str, f64)]) -> Headline {
    let mut h = Headline::new();
    for (s, k, v) in pairs {
        h.entry(s.to_string())
            .or_default()
            .insert(k.to_string(), *v);
    }
    h
}

fn rules(text: &str) -> Tolerances {
    toml::from_str(text).unwrap()
}

#[test]
fn a_difference_beyond_its_tolerance_is_named_and_timings_are_ignored() {
    let r = rules(
        r#"
        [[rule]]
        keys = "*_ms"
        why = "timing"
        ignore = true
        [[rule]]
        keys = "*"
        why = "default"
        rel = 0.01
        "#,
    );
    let committed = headline(&[("t", "a", 100.0), ("t", "b_ms", 5.0)]);
    let same = headline(&[("t", "a", 100.5), ("t", "b_ms", 50.0)]);
    let f = against(&same, &committed, &r);
    assert!(f.iter().all(|f| f.passed), "{f:?}");
    let off = headline(&[("t", "a", 102.0), ("t", "b_ms", 5.0)]);
    let f = against(&off, &committed, &r);
    let bad: Vec<_> = f.iter().filter(|f| !f.passed).collect();
    assert_eq!(bad.len(), 1, "{f:?}");
    assert_eq!(bad[0].check, "t.a");
    assert!(bad[0].detail.contains("102") && bad[0].detail.contains("default"));
}

#[test]
fn missing_new_and_unruled_keys_fail() {
    let r = rules(
        r#"
        [[rule]]
        keys = "t.*"
        why = "only t"
        rel = 0.0
        "#,
    );
    let committed = headline(&[("t", "a", 1.0), ("u", "z", 1.0)]);
    let run = headline(&[("t", "b", 1.0), ("u", "z", 1.0)]);
    let f = against(&run, &committed, &r);
    let bad: Vec<String> = f
        .iter()
        .filter(|f| !f.passed)
        .map(|f| f.check.clone())
        .collect();
    assert!(bad.contains(&"t.a".to_string()), "{bad:?}");
    assert!(bad.contains(&"t.b".to_string()), "{bad:?}");
    assert!(bad.contains(&"u.z".to_string()), "{bad:?}");
    // Nothing compared at all is a failure too.
    let f = against(&Headline::new(), &Headline::new(), &r);
    assert!(f.iter().any(|f| !f.passed));
}

#[test]
fn a_row_may_land_anywhere_in_its_committed_spread() {
    let r = rules(
        r#"
        [[rule]]
        keys = "*.iterations"
        why = "a draw"
        rel = 0.1
        within_spread = "iterations"
        [[rule]]
        keys = "*"
        why = "default"
        ignore = true
        "#,
    );
    let committed = headline(&[
        ("t", "row.iterations", 100.0),
        ("t", "row.spread.iterations_min", 80.0),
        ("t", "row.spread.iterations_max", 160.0),
    ]);
    for (got, ok) in [
        (100.0, true),
        (150.0, true),
        (175.0, true),
        (60.0, false),
        (200.0, false),
    ] {
        let run = headline(&[
            ("t", "row.iterations", got),
            ("t", "row.spread.iterations_min", 0.0),
            ("t", "row.spread.iterations_max", 0.0),
        ]);
        let f = against(&run, &committed, &r);
        assert_eq!(f.iter().all(|f| f.passed), ok, "{got}: {f:?}");
    }
}
