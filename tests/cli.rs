//! The `ofc` command: solve → policy file → simulate, and clear errors for bad
//! input without partial or overwritten output.

use std::path::Path;
use std::process::Command;

fn ofc() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ofc"));
    c.current_dir(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")));
    c
}

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("ofc-cli-{}-{name}", std::process::id()))
}

/// A shipped task (`configs/tasks/{base}.toml`), its URDF path made absolute,
/// edited by `edit`, in a temporary file.
fn task_copy(name: &str, base: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let task = tmp(name);
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");
    let text = std::fs::read_to_string(format!("{dir}/tasks/{base}.toml"))
        .unwrap()
        .replace("\"../wam", &format!("\"{dir}/wam"));
    std::fs::write(&task, edit(text)).unwrap();
    task
}

/// The shipped 4-DoF centre task at K = 160, edited by `edit`, in a temporary file.
fn short_task(name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    task_copy(name, "wam4_center", |t| {
        edit(t.replace("steps = 800", "steps = 160"))
    })
}

/// `ofc solve TASK -o POLICY --quiet` with `extra` arguments.
fn solve(task: &Path, policy: &Path, extra: &[&str]) -> std::process::Output {
    ofc()
        .args([
            "solve",
            task.to_str().unwrap(),
            "-o",
            policy.to_str().unwrap(),
            "--quiet",
        ])
        .args(extra)
        .output()
        .unwrap()
}

/// `ofc solve TASK -o POLICY --quiet --force` with `extra` flags, which must
/// succeed; its stderr.
fn solve_warnings(task: &Path, policy: &Path, extra: &[&str]) -> String {
    let mut args = vec!["--force"];
    args.extend(extra);
    let out = solve(task, policy, &args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    err
}

#[test]
fn solve_then_simulate() {
    let task = short_task("task.toml", |t| t);
    let policy = tmp("policy.json");
    let plot = tmp("plan.svg");
    let _ = std::fs::remove_file(&policy);
    let _ = std::fs::remove_file(&plot);
    let out = solve(&task, &policy, &["--plot", plot.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("Converged"));
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("j4_elbow q [rad]") && svg.contains("<polyline")
    );
    // Existing output is not overwritten without --force: neither the policy
    // nor, when only the plot exists, the plot.
    let again = solve(&task, &policy, &[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let other = tmp("other.json");
    let again = solve(&task, &other, &["--plot", plot.to_str().unwrap()]);
    assert!(!other.exists());
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let sim = ofc()
        .args([
            "simulate",
            policy.to_str().unwrap(),
            "--task",
            task.to_str().unwrap(),
            "--trials",
            "3",
        ])
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    assert!(String::from_utf8_lossy(&sim.stdout).contains("3 trials: error"));
    let _ = std::fs::remove_file(&policy);
    let _ = std::fs::remove_file(&plot);
    let _ = std::fs::remove_file(&task);
}

/// A plan that ends far from its target because joint limits hold it back:
/// the advice names the joints at their limits, not the horizon or w_p
/// (issue #28: the Kinova target with two joints at their lower limits).
#[test]
fn a_plan_held_back_by_its_limits_names_them() {
    // Both of the WAM4's yaw axes kept within ±0.1 rad: the target 0.5 rad to
    // the side is out of reach inside the limits.
    let task = short_task("bound.toml", |t| {
        t.replace(
            "position = [0.55, 0.0, 0.25]",
            "position = [0.45, 0.3, 0.3]",
        )
        .replace(
            "mode = \"paper\"",
            "mode = \"hard\"\nq_min = [-0.1, -2.0, -0.1, -0.9]\nq_max = [0.1, 2.0, 0.1, 3.1]",
        )
    });
    let policy = tmp("bound.json");
    let _ = std::fs::remove_file(&policy);
    let out = solve(&task, &policy, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("j1_base_yaw at its upper limit 0.100 rad")
            && err.contains("j3_shoulder_twist at its upper limit 0.100 rad")
            && err.contains("these limits hold the tool back"),
        "{err}"
    );
    assert!(!err.contains("raise [weights] w_p"), "{err}");
    assert!(!policy.exists());
    let _ = std::fs::remove_file(&task);
}

#[test]
fn a_plan_that_leaves_a_limit_is_reported_by_joint() {
    // Velocity limits far below what a 0.32 s reach needs: the soft barriers
    // (eq. 14) cannot keep the plan inside them, and `solve` must say so. The
    // plan also ends far from its target: not written without --allow-far.
    let task = short_task("slow.toml", |t| {
        t.replace("duration = 1.6", "duration = 0.32").replace(
            "mode = \"paper\"",
            "mode = \"paper\"\nqd_max = [0.2, 0.2, 0.2, 0.2]",
        )
    });
    let policy = tmp("slow.json");
    let _ = std::fs::remove_file(&policy);
    let out = solve(&task, &policy, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("from the target, beyond [target] tolerance = 10.0 mm")
            && err.contains("--allow-far"),
        "{err}"
    );
    assert!(!policy.exists());
    let err = solve_warnings(&task, &policy, &["--allow-far"]);
    assert!(
        err.contains("warning: the plan leaves j2_shoulder_pitch's velocity limit ±0.200 rad/s by"),
        "{err}"
    );
    assert!(policy.exists());
    let _ = std::fs::remove_file(&policy);
    let _ = std::fs::remove_file(&task);
}

#[test]
fn a_solve_that_stops_early_writes_no_policy_without_force_partial() {
    let task = short_task("early.toml", |t| {
        t + "\n[solver.settings]\nmax_iterations = 2\n"
    });
    let policy = tmp("early.json");
    let _ = std::fs::remove_file(&policy);
    let out = solve(&task, &policy, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("the solve stopped without converging (IterationLimit after 2 iterations; model decrease")
            && err.contains("raise [solver.settings] max_iterations")
            && err.contains("--force-partial"),
        "{err}"
    );
    assert!(!policy.exists(), "nothing written");
    let err = solve_warnings(&task, &policy, &["--force-partial", "--allow-far"]);
    assert!(err.contains("IterationLimit"), "{err}");
    assert!(policy.exists(), "the last accepted iterate, asked for");
    let _ = std::fs::remove_file(&policy);
    let _ = std::fs::remove_file(&task);
}

#[test]
fn an_unstable_integration_of_the_wrist_friction_is_named() {
    // The paper's explicit step: unstable at rest on the wrist, with advice
    // that names allowed settings.
    let task = task_copy("wam7.toml", "wam7_center", |t| {
        t + "\n[solver]\nintegrator = \"euler\"\n[solver.settings]\nmax_iterations = 1\n"
    });
    let policy = tmp("wam7.json");
    let err = solve_warnings(&task, &policy, &["--force-partial", "--allow-far"]);
    assert!(
        err.contains("warning: 1 sub-step(s) of Euler at dt = 0.002 s are unstable at rest")
            && err.contains("j7_palm_twist 4.31")
            && err.contains("set [solver] integrator = \"implicit-euler\" (the default) or [solver] substeps = 3"),
        "{err}"
    );
    assert!(
        !err.contains("j4_elbow 0."),
        "only the stiff joints are named: {err}"
    );
    // The default, implicit in the friction, is stable: no warning.
    let task = task_copy("wam7-implicit.toml", "wam7_center", |t| {
        t + "\n[solver.settings]\nmax_iterations = 1\n"
    });
    let err = solve_warnings(&task, &policy, &["--force-partial", "--allow-far"]);
    assert!(!err.contains("unstable"), "{err}");
    let _ = std::fs::remove_file(&policy);
    let _ = std::fs::remove_file(&task);
    let _ = std::fs::remove_file(tmp("wam7.toml"));
}

#[test]
fn bad_input_is_a_clear_error_and_leaves_no_file() {
    let policy = tmp("never.json");
    let out = ofc()
        .args([
            "solve",
            "/nonexistent/task.toml",
            "-o",
            policy.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/task.toml"));
    assert!(!policy.exists());
    let bad = tmp("bad.toml");
    std::fs::write(&bad, "[robot]\nurdf = \"x.urdf\"\ncolour = 3\n").unwrap();
    let out = ofc()
        .args([
            "solve",
            bad.to_str().unwrap(),
            "-o",
            policy.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("colour"), "{err}");
    assert!(!policy.exists());
    let garbage = tmp("garbage.json");
    std::fs::write(&garbage, "{\"format\": \"ofc-policy/1\"}").unwrap();
    let out = ofc()
        .args([
            "simulate",
            garbage.to_str().unwrap(),
            "--task",
            "configs/tasks/wam4_center.toml",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("garbage.json"));
    let out = ofc()
        .args(["check-model", "configs/wam7.urdf", "--tip", "nope"])
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("nope"));
    // check-model shows the limits a task uses and warns of a q0 outside them,
    // with bounded digits.
    let out = ofc()
        .args(["check-model", "configs/wam4.urdf", "--q0=0,-0.89,0,3.5"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("qd_solve"), "{text}");
    assert!(
        text.contains("warning: q0[3] = 3.5000 is outside j4_elbow's limits"),
        "{text}"
    );
    assert!(
        text.contains("q0 = [0.000000, -0.890000, 0.000000, 3.500000]"),
        "{text}"
    );
    let _ = std::fs::remove_file(&bad);
    let _ = std::fs::remove_file(&garbage);
}

/// A report folder belongs to the report (README, "Outputs"): a second run
/// is refused without --force; with it, the previous report's files that the
/// new one does not write are removed, and a file of the user's is kept.
#[test]
fn a_report_folder_belongs_to_the_report() {
    let dir = tmp("report");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let task = task_copy("report-task.toml", "wam4_center", |t| t);
    let experiment = |name: &str| {
        let e = dir.join(format!("{name}.toml"));
        std::fs::write(
            &e,
            format!(
                "name = {name:?}\ntitle = \"{name}\"\nkind = \"reaching\"\ntrials = 1\n\
                 plant = \"{}/../../configs/plants/default.toml\"\n\n\
                 [[tasks]]\nname = \"t_center\"\nfile = {:?}\n",
                env!("CARGO_MANIFEST_DIR"),
                task.to_str().unwrap()
            ),
        )
        .unwrap();
        e
    };
    let out = dir.join("out");
    let run = |name: &str, force: bool| {
        let e = experiment(name);
        let mut c = ofc();
        c.args(["run", e.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        if force {
            c.arg("--force");
        }
        c.output().unwrap()
    };
    let r = run("alpha", false);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let alpha_csv = out.join("alpha.csv");
    assert!(alpha_csv.exists() && out.join("results.md").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let results = std::fs::read(out.join("results.md")).unwrap();

    let r = run("beta", false);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("results.md") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("results.md")).unwrap(), results);
    assert!(!out.join("beta.csv").exists());

    let r = run("beta", true);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(err.contains("removed 2 of the previous report"), "{err}");
    assert!(out.join("beta.csv").exists());
    assert!(
        !alpha_csv.exists(),
        "the previous report's own file is removed"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );

    // A symbolic link inside the folder is refused even with --force, and
    // nothing behind it is written or removed.
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(elsewhere.join("beta-t_center.json"), "mine").unwrap();
    std::fs::rename(out.join("policies"), dir.join("policies-real")).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("policies")).unwrap();
    let r = run("beta", true);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(
        std::fs::read_to_string(elsewhere.join("beta-t_center.json")).unwrap(),
        "mine"
    );
    std::fs::remove_file(out.join("policies")).unwrap();
    std::fs::rename(dir.join("policies-real"), out.join("policies")).unwrap();

    // A manifest that lists a file outside the folder is refused: its stale
    // entries would be deleted.
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "mine").unwrap();
    std::fs::write(
        out.join(".ofc-report.json"),
        r#"{"files": ["../victim.txt"]}"#,
    )
    .unwrap();
    let r = run("beta", true);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("manifest") && err.contains("victim"), "{err}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&task);
}

/// `ofc mpc`: the task re-planned on the plant, beside its fixed policy, with
/// the re-plan times.
#[test]
fn mpc_runs_a_task_and_reports_its_compute() {
    let task = short_task("mpc.toml", |t| t + "\n[mpc]\nknot_spacing = 2\n");
    let json = tmp("mpc.json");
    let _ = std::fs::remove_file(&json);
    let out = ofc()
        .args([
            "mpc",
            task.to_str().unwrap(),
            "--trials",
            "2",
            "--json",
            json.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{se}");
    assert!(
        so.contains("2 trials: error") && so.contains("the fixed policy on the same plants"),
        "{so}"
    );
    assert!(
        so.contains("re-plan p50") && so.contains("re-plans longer than the control period"),
        "{so}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["trials"].as_array().unwrap().len(), 2);
    // 160 ticks / 2 ticks per re-plan knot = 80 re-plans per trial in the
    // reach, and the receding hold's every 2nd of the 0.4 s hold's 40 ticks.
    assert_eq!(
        doc["timing"]["solve_s"].as_array().unwrap().len(),
        2 * (80 + 20)
    );
    assert!(so.contains("after the 0.40 s hold: error"), "{so}");
    let _ = std::fs::remove_file(&json);
    let _ = std::fs::remove_file(&task);
}

/// `ofc mpc` on a via-point task: the re-plans keep the via points, the
/// receding hold after the reach drops them (it once refused the hold's
/// window: "via[0].t = 0.4: must be inside the horizon"), and both MPC and
/// the fixed policy are measured at every point.
#[test]
fn mpc_measures_what_a_task_is_for() {
    let task = task_copy("mpc-via.toml", "wam4_via", |t| {
        t.replace("steps = 800", "steps = 160") + "\n[mpc]\nknot_spacing = 2\n"
    });
    let out = ofc()
        .args(["mpc", task.to_str().unwrap(), "--trials", "1"])
        .output()
        .unwrap();
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{se}");
    let (mpc, fixed) = so
        .split_once("the fixed policy on the same plants:\n")
        .unwrap_or_else(|| panic!("{so}"));
    for part in [mpc.split_once("under MPC:").map_or("", |p| p.1), fixed] {
        for i in 1..=3 {
            assert!(part.contains(&format!("via point {i} at ")), "{so}");
        }
    }
    let _ = std::fs::remove_file(&task);
}

#[test]
fn a_library_is_built_shown_merged_and_warm_starts_a_solve() {
    let task = short_task("lib-task.toml", |t| t);
    let (a, b, m) = (tmp("a.ofclib"), tmp("b.ofclib"), tmp("m.ofclib"));
    let build = |grid: &str, out: &Path, extra: &[&str]| {
        ofc()
            .args(["library", "build", task.to_str().unwrap(), "--grid", grid])
            .args(["--out", out.to_str().unwrap(), "--jobs", "2"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = build("0.5:0.6:2,0:0:1,0.25:0.25:1", &a, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("[2/2] target"), "progress per target: {err}");
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("2 entries of 2 targets (0 skipped)"),
        "{said}"
    );
    // Refused without --force, and the file is kept.
    let before = std::fs::read(&a).unwrap();
    let again = build("0.5:0.6:2,0:0:1,0.25:0.25:1", &a, &[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert_eq!(std::fs::read(&a).unwrap(), before);
    // A target out of reach is skipped and named.
    let out = build("0.55:0.55:1,0:0:1,0.3:3:2", &b, &[]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        said.contains("1 skipped") && said.contains("skipped (0.5500, 0.0000, 3.0000)"),
        "{said}"
    );
    let out = ofc()
        .args(["library", "merge", a.to_str().unwrap(), b.to_str().unwrap()])
        .args(["--out", m.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = ofc()
        .args(["library", "show", m.to_str().unwrap()])
        .output()
        .unwrap();
    let shown = String::from_utf8_lossy(&out.stdout);
    assert!(
        shown.contains("3 entries") && shown.contains("K = 160"),
        "{shown}"
    );
    // The warm start names its entry; a library of another horizon is refused.
    let policy = tmp("lib-policy.json");
    let err = solve_warnings(&task, &policy, &["--library", m.to_str().unwrap()]);
    assert!(err.contains("warm start: entry"), "{err}");
    let k200 = short_task("lib-k200.toml", |t| t.replace("steps = 160", "steps = 200"));
    let out = solve(
        &k200,
        &policy,
        &["--force", "--library", m.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("K = 160 in the library, 200 in the task"),
        "{err}"
    );
    // Not a library: a clear error.
    let out = solve(
        &task,
        &policy,
        &["--force", "--library", task.to_str().unwrap()],
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an ofc-library/1 file"));
    for p in [a, b, m, policy, task, k200] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn simulate_with_the_task_measures_via_points_and_hits() {
    for (base, says) in [
        ("wam4_via", "via point 3 at 1.200 s:"),
        ("wam4_hit", "hit: tool velocity at T"),
    ] {
        let task = task_copy(&format!("{base}.toml"), base, |t| {
            t.replace("steps = 800", "steps = 160")
        });
        let policy = tmp(&format!("{base}.json"));
        solve_warnings(&task, &policy, &[]);
        let json = tmp(&format!("{base}-trials.json"));
        let out = ofc()
            .args(["simulate", policy.to_str().unwrap(), "--task"])
            .args([task.to_str().unwrap(), "--trials", "2", "--force"])
            .args(["--json", json.to_str().unwrap()])
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(said.contains(says), "{said}");
        let trials: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let key = if base == "wam4_via" {
            "via_errors_mm"
        } else {
            "hit"
        };
        assert!(!trials[0][key].is_null(), "{trials}");
        for p in [task, policy, json] {
            let _ = std::fs::remove_file(p);
        }
    }
}
