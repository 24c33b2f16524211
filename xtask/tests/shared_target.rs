//! The xtask finds its workspace at run time: two checkouts that share one
//! `CARGO_TARGET_DIR` each run their own `ofc` and write only into their own
//! tree (issue: the root was the path the xtask binary was compiled in).
//!
//! The checkouts are two small stand-in workspaces whose `experiments` crate has
//! an `ofc` binary that records where it ran, so the test builds in seconds; the
//! xtask under test is this crate's binary, compiled in the real checkout.

use std::path::{Path, PathBuf};
use std::process::Command;

const FAKE_OFC: &str = r#"
fn main() {
    // Record the directory cargo ran this binary in, beside each output.
    let here = std::env::current_dir().unwrap().display().to_string();
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).map(|i| args[i + 1].clone());
    if let Some(out) = value("--out") {
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(format!("{out}/results.md"), &here).unwrap();
    }
    if let Some(json) = value("--json") {
        std::fs::write(json, &here).unwrap();
    }
}
"#;

fn stand_in_workspace(dir: &Path) {
    std::fs::create_dir_all(dir.join("experiments/src")).unwrap();
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(
        dir.join("Cargo.toml"),
        "[workspace]\nresolver = \"2\"\nmembers = [\"experiments\"]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("experiments/Cargo.toml"),
        "[package]\nname = \"experiments\"\nversion = \"0.1.0\"\nedition = \"2021\"\n\n\
         [[bin]]\nname = \"ofc\"\npath = \"src/ofc.rs\"\n",
    )
    .unwrap();
    std::fs::write(dir.join("experiments/src/ofc.rs"), FAKE_OFC).unwrap();
}

/// A `cargo` for the xtask that runs only inside `base` and fails at once
/// elsewhere: a regression would otherwise build and run the real checkout.
fn guarded_cargo(base: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let real = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let base = base.canonicalize().unwrap();
    let script = base.join("cargo-guard.sh");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\ncase \"$(pwd -P)\" in\n  {}/*) exec \"{real}\" \"$@\" ;;\n  \
             *) echo \"cargo run outside the stand-in checkouts: $(pwd -P)\" >&2; exit 3 ;;\nesac\n",
            base.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    script
}

/// Runs the xtask with `args` from `cwd` with the shared target directory.
fn xtask(cwd: &Path, cargo: &Path, target: &Path, args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .current_dir(cwd)
        .env("CARGO", cargo)
        .env("CARGO_TARGET_DIR", target)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "xtask {args:?} in {}: {}",
        cwd.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn two_checkouts_sharing_a_target_directory_each_write_into_their_own_tree() {
    let base = std::env::temp_dir().join(format!("xtask-shared-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (a, b, target) = (base.join("a"), base.join("b"), base.join("target"));
    stand_in_workspace(&a);
    stand_in_workspace(&b);
    let cargo = guarded_cargo(&base);
    let outputs = |ws: &Path| {
        [
            ws.join("sub/report"),
            ws.join("sub/bench.json"),
            ws.join("docs"),
        ]
    };
    // Either order, twice: each run builds into the same target directory.
    for (ws, other) in [(&a, &b), (&b, &a), (&a, &b)] {
        for p in outputs(ws).iter().chain(&outputs(other)) {
            let _ = std::fs::remove_dir_all(p);
            let _ = std::fs::remove_file(p);
        }
        let sub = ws.join("sub");
        xtask(
            &sub,
            &cargo,
            &target,
            &["reproduce-tables", "--out", "report"],
        );
        xtask(&sub, &cargo, &target, &["bench", "--json", "bench.json"]);
        xtask(&sub, &cargo, &target, &["reproduce-tables"]);
        // The binary ran in `ws`; relative paths are the caller's (sub/); the
        // default report is this checkout's docs/results.
        let ran_in = ws.canonicalize().unwrap();
        for f in [
            sub.join("report/results.md"),
            sub.join("bench.json"),
            ws.join("docs/results/results.md"),
        ] {
            assert_eq!(Path::new(&read(f)).canonicalize().unwrap(), ran_in);
        }
        for p in outputs(other) {
            assert!(
                !p.exists(),
                "{} written by a run in another checkout",
                p.display()
            );
        }
    }
    let _ = std::fs::remove_dir_all(&base);
}
