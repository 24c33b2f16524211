//! Bad task files get clear errors naming the key and the value.

use ofc_costs::{Task, TaskError};

fn configs() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

const BASE: &str = r#"
[robot]
urdf = "wam4.urdf"
[start]
q0 = [0.0, -0.89, 0.0, 2.0]
[target]
position = [0.55, 0.0, 0.25]
"#;

fn err(text: &str) -> String {
    match Task::from_toml_str(text, &configs()) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_base_task_is_valid() {
    let t = Task::from_toml_str(BASE, &configs()).unwrap();
    assert_eq!(t.steps, 800);
    assert!((t.dt - 0.002).abs() < 1e-15);
    assert_eq!(t.limits.qd_max, vec![2.39, 3.0, 3.0, 3.0]);
    assert_eq!(t.limits.u_max, vec![82.1, 109.5, 65.2, 31.2]);
    let g = t.gravity_compensation();
    assert!((g[1] - 8.15528).abs() < 1e-4);
}

#[test]
fn unknown_and_missing_keys_are_named() {
    let e = err(&format!("{BASE}\n[weights]\nw_q = 3.0\n"));
    assert!(e.contains("w_q"), "{e}");
    let e = err(&BASE.replace("[start]\nq0 = [0.0, -0.89, 0.0, 2.0]\n", ""));
    assert!(e.contains("start"), "{e}");
    let e = err(&format!("{BASE}\n[solver]\nintegrator = \"leapfrog\"\n"));
    assert!(e.contains("leapfrog"), "{e}");
    let e = err(&format!("{BASE}\n[solver.settings]\nmax_iter = 3\n"));
    assert!(e.contains("max_iter"), "{e}");
}

#[test]
fn bad_values_are_named() {
    let e = err(&format!("{BASE}\n[solver]\nsubsteps = 0\n"));
    assert!(e.contains("solver.substeps") && e.contains('0'), "{e}");
    let e = err(&BASE.replace("wam4.urdf", "no_such_arm.urdf"));
    assert!(e.contains("no_such_arm.urdf"), "{e}");
    let e = err(&BASE.replace("[0.55, 0.0, 0.25]", "[2.0, 0.0, 0.25]"));
    assert!(e.contains("beyond its reach"), "{e}");
    let e = err(&BASE.replace("q0 = [0.0, -0.89, 0.0, 2.0]", "q0 = [0.0, -0.89, 0.0, 3.5]"));
    assert!(e.contains("start.q0[3]") && e.contains("3.5"), "{e}");
    let e = err(&BASE.replace("q0 = [0.0, -0.89, 0.0, 2.0]", "q0 = [0.0, -0.89, 0.0]"));
    assert!(e.contains("start.q0") && e.contains("expected 4"), "{e}");
    let e = err(&format!(
        "{BASE}\n[limits]\nq_min = [-1.0, -1.0, -1.0, 2.5]\nq_max = [1.0, 1.0, 1.0, 2.5]\n"
    ));
    assert!(e.contains("q_min[3]"), "{e}");
    let e = err(&format!("{BASE}\n[horizon]\nduration = -1.0\n"));
    assert!(e.contains("horizon.duration"), "{e}");
    let e = err(&format!("{BASE}\n[weights]\nw_p = -5.0\n"));
    assert!(e.contains("weights.w_p") && e.contains("-5"), "{e}");
    let e = err(&format!("{BASE}\n[solver.settings]\nstep_factor = 2.0\n"));
    assert!(e.contains("solver.settings.step_factor"), "{e}");
    let e = err(&format!(
        "{BASE}\n[limits]\nu_max = [10.0, 0.0, 10.0, 10.0]\n"
    ));
    assert!(e.contains("u_max[1]"), "{e}");
    let bad_pose = BASE.replace(
        "position = [0.55, 0.0, 0.25]",
        "pose = [[1.0, 0.5, 0.0, 0.45], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.25], [0.0, 0.0, 0.0, 1.0]]",
    );
    let e = err(&bad_pose);
    assert!(e.contains("not a rotation"), "{e}");
    let both = BASE.replace("position = [0.55, 0.0, 0.25]", "position = [0.55, 0.0, 0.25]\npose = [[1.0, 0.0, 0.0, 0.45], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.25], [0.0, 0.0, 0.0, 1.0]]");
    assert!(err(&both).contains("not both"));
    let e = Task::from_toml_file("/nonexistent/task.toml").unwrap_err();
    assert!(matches!(e, TaskError::Io { .. }) && e.to_string().contains("/nonexistent/task.toml"));
}

/// `[[via]]`: every key checked, naming the entry.
#[test]
fn bad_via_points_are_named() {
    let via = |body: &str| format!("{BASE}\n[[via]]\n{body}\n");
    let ok = Task::from_toml_str(&via("t = 0.8\nposition = [0.3, 0.2, 0.5]"), &configs()).unwrap();
    assert_eq!(ok.via_points.len(), 1);
    assert_eq!(ok.via_points[0].knot, 400);
    assert_eq!(
        ok.via_points[0].weight, 50000.0,
        "the target's w_p by default"
    );
    assert_eq!(
        ok.via_points[0].tolerance, 0.01,
        "the target's tolerance by default"
    );
    for (body, key) in [
        ("t = 1.6\nposition = [0.3, 0.2, 0.5]", "via[0].t"),
        ("t = 0.0\nposition = [0.3, 0.2, 0.5]", "via[0].t"),
        ("t = nan\nposition = [0.3, 0.2, 0.5]", "via[0].t"),
        ("t = 0.0005\nposition = [0.3, 0.2, 0.5]", "via[0].t"),
        ("t = 0.8\nposition = [3.0, 0.2, 0.5]", "via[0].position"),
        ("t = 0.8\nposition = [0.3, inf, 0.5]", "via[0].position"),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\nweight = -1.0",
            "via[0].weight",
        ),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\ntolerance = 0.0",
            "via[0].tolerance",
        ),
        ("t = 0.8\nposition = [0.3, 0.2, 0.5]\nwhen = 3", "when"),
        ("position = [0.3, 0.2, 0.5]", "t"),
        ("t = 0.8", "via[0].position"),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\npose = [[1.0, 0.0, 0.0, 0.3], [0.0, 1.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]]",
            "via[0].pose",
        ),
        (
            "t = 0.8\npose = [[1.0, 0.1, 0.0, 0.3], [0.0, 1.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]]",
            "via[0].pose",
        ),
        (
            "t = 0.8\npose = [[1.0, 0.0, 0.0, 3.0], [0.0, 1.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]]",
            "via[0].pose",
        ),
        (
            "t = 0.8\npose = [[1.0, 0.0, 0.0, 0.3], [0.0, 1.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]]\norientation_weight = -1.0",
            "via[0].orientation_weight",
        ),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\norientation_weight = 10.0",
            "via[0].orientation_weight",
        ),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\nvelocity = [11.0, 0.0, 0.0]",
            "via[0].velocity",
        ),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\nvelocity = [nan, 0.0, 0.0]",
            "via[0].velocity",
        ),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\nvelocity = [1.0, 0.0, 0.0]\nvelocity_weight = -1.0",
            "via[0].velocity_weight",
        ),
        (
            "t = 0.8\nposition = [0.3, 0.2, 0.5]\nvelocity_weight = 10.0",
            "via[0].velocity_weight",
        ),
    ] {
        let e = err(&via(body));
        assert!(e.contains(key), "{body}: {e}");
    }
    let posed = via("t = 0.8\npose = [[1.0, 0.0, 0.0, 0.3], [0.0, 1.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]]");
    let posed = Task::from_toml_str(&posed, &configs()).unwrap();
    let v = &posed.via_points[0];
    assert_eq!(
        (v.position, v.orientation_weight),
        ([0.3, 0.2, 0.5], 5000.0)
    );
    assert!(v.rotation.is_some());
    let hit = via("t = 0.8\nposition = [0.3, 0.2, 0.5]\nvelocity = [1.0, 0.0, 0.0]");
    let hit = Task::from_toml_str(&hit, &configs()).unwrap();
    let v = &hit.via_points[0];
    assert_eq!(
        (v.velocity, v.velocity_weight),
        (Some([1.0, 0.0, 0.0]), 5000.0),
        "w_hit by default"
    );
    // Its tolerance is the target's velocity tolerance, checked for it too.
    let loose = via("t = 0.8\nposition = [0.3, 0.2, 0.5]\nvelocity = [1.0, 0.0, 0.0]").replacen(
        "[target]",
        "[target]\nvelocity_tolerance = 0.0",
        1,
    );
    let e = err(&loose);
    assert!(e.contains("target.velocity_tolerance"), "{e}");
    let two = format!(
        "{}\n[[via]]\nt = 0.4\nposition = [0.3, 0.2, 0.5]\n",
        via("t = 0.8\nposition = [0.3, 0.2, 0.5]")
    );
    let e = err(&two);
    assert!(e.contains("via[1].t") && e.contains("time order"), "{e}");
}

/// `[throw]`: a release strictly inside the horizon, a landing that some
/// flight from the arm's reach at most MAX_THROW_SPEED reaches, not with a hit,
/// and a weight and tolerance in range.
#[test]
fn bad_throws_are_named() {
    let throw = |body: &str| format!("{BASE}\n[throw]\n{body}\n");
    let ok = Task::from_toml_str(
        &throw("t_release = 1.0\nlanding = [1.5, 0.0, 0.0]"),
        &configs(),
    )
    .unwrap();
    let th = ok.throw().unwrap();
    assert_eq!(th.knot, 500);
    assert_eq!((th.weight, th.tolerance), (50000.0, 0.03));
    assert!((th.gravity - 9.81).abs() < 0.01, "{}", th.gravity);
    for (body, key) in [
        (
            "t_release = 1.6\nlanding = [1.5, 0.0, 0.0]",
            "throw.t_release",
        ),
        (
            "t_release = -0.1\nlanding = [1.5, 0.0, 0.0]",
            "throw.t_release",
        ),
        (
            "t_release = nan\nlanding = [1.5, 0.0, 0.0]",
            "throw.t_release",
        ),
        (
            "t_release = 1.0\nlanding = [1.5, nan, 0.0]",
            "throw.landing",
        ),
        // 30 m away, or 6 m above the arm: no flight at 10 m/s gets there.
        (
            "t_release = 1.0\nlanding = [30.0, 0.0, 0.0]",
            "throw.landing",
        ),
        (
            "t_release = 1.0\nlanding = [0.5, 0.0, 7.0]",
            "throw.landing",
        ),
        (
            "t_release = 1.0\nlanding = [1.5, 0.0, 0.0]\nweight = -1.0",
            "throw.weight",
        ),
        (
            "t_release = 1.0\nlanding = [1.5, 0.0, 0.0]\ntolerance = 0.0",
            "throw.tolerance",
        ),
        (
            "t_release = 1.0\nlanding = [1.5, 0.0, 0.0]\nspeed = 3",
            "speed",
        ),
        ("landing = [1.5, 0.0, 0.0]", "t_release"),
    ] {
        let e = err(&throw(body));
        assert!(e.contains(key), "{body}: {e}");
    }
    let both = throw("t_release = 1.0\nlanding = [1.5, 0.0, 0.0]").replace(
        "position = [0.55, 0.0, 0.25]",
        "position = [0.55, 0.0, 0.25]\nvelocity = [1.0, 0.0, 0.0]",
    );
    let e = err(&both);
    assert!(e.contains("throw") && e.contains("not both"), "{e}");
}

/// `[[obstacle]]` and `[collision]`: finite centres and radii in range,
/// spheres on chain links, and neither the start's spheres nor the target
/// inside an obstacle's margin.
#[test]
fn bad_obstacles_are_named() {
    let with = |body: &str| format!("{BASE}\n{body}\n");
    let ok = Task::from_toml_str(
        &with("[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.08"),
        &configs(),
    )
    .unwrap();
    let col = ok.collisions.as_ref().unwrap();
    assert_eq!(col.obstacles().len(), 1);
    assert!(col.spheres().len() > 5, "{:?}", col.spheres());
    assert_eq!(col.spheres().last().unwrap().link, "tool");
    for (body, key) in [
        ("[[obstacle]]\ncenter = [0.25, nan, 0.42]\nradius = 0.08", "obstacle[0].center"),
        ("[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.0", "obstacle[0].radius"),
        ("[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = -1.0", "obstacle[0].radius"),
        // Around the target.
        ("[[obstacle]]\ncenter = [0.55, 0.0, 0.3]\nradius = 0.1", "obstacle[0].center"),
        // Over the arm at q0 (the elbow).
        ("[[obstacle]]\ncenter = [0.0, 0.0, 0.6]\nradius = 0.1", "obstacle[0]"),
        ("[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.08\nsize = 1", "size"),
        (
            "[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.08\n[collision]\nmargin = -0.1",
            "collision.margin",
        ),
        (
            "[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.08\n[collision]\ndefault_radius = 0.0",
            "collision.default_radius",
        ),
        (
            "[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.08\n[[collision.sphere]]\nlink = \"wheel\"\nradius = 0.05",
            "collision.sphere[0].link",
        ),
        (
            "[[obstacle]]\ncenter = [0.25, 0.0, 0.42]\nradius = 0.08\n[[collision.sphere]]\nlink = \"tool\"\nradius = nan",
            "collision.sphere[0].radius",
        ),
    ] {
        let e = err(&with(body));
        assert!(e.contains(key), "{body}: {e}");
    }
    let e = err(&with(
        "[[obstacle]]\ncenter = [0.0, 0.0, 0.6]\nradius = 0.1",
    ));
    assert!(e.contains("at the start q0") && e.contains("margin"), "{e}");
}

/// `[target] velocity` (a hit): finite, at most MAX_HIT_SPEED, a positive
/// tolerance, and `w_hit` in the weights' range.
#[test]
fn bad_hits_are_named() {
    let hit = |extra: &str| {
        BASE.replace(
            "position = [0.55, 0.0, 0.25]\n",
            &format!("position = [0.55, 0.0, 0.25]\n{extra}\n"),
        )
    };
    Task::from_toml_str(&hit("velocity = [1.0, 0.0, 0.0]"), &configs()).unwrap();
    for (extra, key) in [
        ("velocity = [nan, 0.0, 0.0]", "target.velocity"),
        ("velocity = [20.0, 0.0, 0.0]", "target.velocity"),
        ("velocity = [1.0, 0.0]", "velocity"),
        (
            "velocity = [1.0, 0.0, 0.0]\nvelocity_tolerance = -1.0",
            "target.velocity_tolerance",
        ),
    ] {
        let e = err(&hit(extra));
        assert!(e.contains(key), "{extra}: {e}");
    }
    let e = err(&format!(
        "{}\n[weights]\nw_hit = -2.0\n",
        hit("velocity = [1.0, 0.0, 0.0]")
    ));
    assert!(e.contains("weights.w_hit"), "{e}");
}

#[test]
fn a_coarse_stage_is_checked_and_defaults_to_hard_reaches_only() {
    let e = err(&format!("{BASE}\n[solver]\ncoarse_steps = 20\n"));
    assert!(e.contains("solver.coarse_steps") && e.contains("20"), "{e}");
    let e = err(&format!("{BASE}\n[solver]\ncoarse_steps = 800\n"));
    assert!(
        e.contains("solver.coarse_steps") && e.contains("799"),
        "{e}"
    );
    let via = "[[via]]\nt = 0.8\nposition = [0.4, 0.0, 0.4]\n";
    // 5 ms after the start: knot 2 at K = 800, knot 0 of a grid of 100.
    let early = "[[via]]\nt = 0.005\nposition = [0.4, 0.0, 0.4]\n";
    let e = err(&format!("{BASE}\n[solver]\ncoarse_steps = 100\n{early}"));
    assert!(
        e.contains("solver.coarse_steps") && e.contains("via"),
        "{e}"
    );
    let steps = |text: &str| {
        Task::from_toml_str(text, &configs())
            .unwrap()
            .config
            .coarse_steps()
    };
    // Hard limits are the default mode: K/8 at K = 800.
    assert_eq!(steps(BASE), Some(100));
    assert_eq!(
        steps(&format!("{BASE}\n[limits]\nmode = \"paper\"\n")),
        None
    );
    assert_eq!(steps(&format!("{BASE}\n[horizon]\nsteps = 200\n")), None);
    assert_eq!(steps(&format!("{BASE}\n{via}")), Some(100));
    assert_eq!(steps(&format!("{BASE}\n{early}")), None);
    assert_eq!(
        steps(&format!("{BASE}\n[solver]\ncoarse_steps = 0\n")),
        None
    );
    assert_eq!(
        steps(&format!(
            "{BASE}\n[limits]\nmode = \"paper\"\n[solver]\ncoarse_steps = 200\n"
        )),
        Some(200)
    );
}
