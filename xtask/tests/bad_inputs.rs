//! The xtask's own bad arguments (issue #15): each is a clear error naming the
//! argument, exits 1 without a panic, runs no cargo (so no build and no
//! report) and changes no file. Everything the xtask passes on is checked by
//! `ofc run-all` and tested in `tests/bad_inputs.rs`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every file under `dir` with its contents.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
                out.insert(p, vec![]);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.insert(p, bytes);
            }
        }
    }
    out
}

#[test]
fn bad_arguments_are_named_and_run_nothing() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("xtask-bad-inputs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("docs/results")).unwrap();
    std::fs::write(dir.join("Cargo.toml"), "[workspace]\nmembers = []\n").unwrap();
    std::fs::write(dir.join("docs/results/results.md"), "a report").unwrap();
    // A cargo that must not run: it would build and write a report.
    let cargo = dir.join("no-cargo.sh");
    std::fs::write(&cargo, "#!/bin/sh\necho cargo ran >&2\nexit 99\n").unwrap();
    std::fs::set_permissions(&cargo, std::fs::Permissions::from_mode(0o755)).unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (&[], &["usage: cargo xtask reproduce-tables"]),
        (
            &["reproduce-table"],
            &["usage: cargo xtask reproduce-tables"],
        ),
        (&["reproduce-tables", "--colour"], &["\"--colour\""]),
        (&["reproduce-tables", "--out"], &["--out needs a directory"]),
        (&["reproduce-tables", "--trials"], &["--trials", "None"]),
        (
            &["reproduce-tables", "--trials", "0"],
            &["--trials", "\"0\""],
        ),
        (
            &["reproduce-tables", "--trials", "-3"],
            &["--trials", "\"-3\""],
        ),
        (
            &["reproduce-tables", "--trials", "18446744073709551616"],
            &["--trials", "18446744073709551616"],
        ),
        (
            &["reproduce-tables", "--trials", "1e3"],
            &["--trials", "\"1e3\""],
        ),
        (
            &["reproduce-tables", "--check", "--out", "x"],
            &["--check runs the shipped configs"],
        ),
        (
            &["reproduce-tables", "--trials", "2", "--check"],
            &["--check runs the shipped configs"],
        ),
        (&["bench", "--json"], &["--json needs a file"]),
        (&["bench", "--crocoddyl"], &["--crocoddyl needs a file"]),
        (&["bench", "--quick"], &["\"--quick\""]),
    ];
    let before = snapshot(&dir);
    for (args, says) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .current_dir(&dir)
            .env("CARGO", &cargo)
            .args(*args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "xtask {args:?}: {err}");
        assert!(!err.contains("panicked"), "xtask {args:?}: {err}");
        assert!(
            !err.contains("cargo ran"),
            "xtask {args:?} ran cargo: {err}"
        );
        for s in *says {
            assert!(err.contains(s), "xtask {args:?} does not say {s:?}: {err}");
        }
    }
    assert_eq!(snapshot(&dir), before, "no file changed");
    // Outside any workspace: a clear error, not a build of the wrong tree.
    let outside = std::env::temp_dir();
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .current_dir(&outside)
        .env("CARGO", &cargo)
        .arg("reproduce-tables")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    if !outside.ancestors().any(|d| d.join("Cargo.toml").exists()) {
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("no Cargo.toml with [workspace]"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
