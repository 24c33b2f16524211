//! Bad input to `ofc`, case by case (issue #15): each case sets up a folder,
//! runs one command in it and checks
//! - the exit status (1 an error, 2 a usage error, 3 a plan unfit to run);
//! - that the message names the offending key, value or path;
//! - that nothing panicked;
//! - that no file in the case's folder (or beside it) was created, changed or
//!   removed: every file is hashed before and after.
//!
//! The xtask's own argument errors are tested in `xtask/tests/bad_inputs.rs`;
//! `reproduce-tables` hands everything else to `ofc run-all`, tested here.

use std::collections::BTreeMap;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// Held by each test that runs commands, so that their children do not
/// compete for the 2 cores with each other's (the cases are quick; running
/// them one at a time keeps the table's timing out of the picture).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn configs() -> String {
    format!("{ROOT}/configs")
}

/// The shipped 4-DoF centre task at K = 160 with absolute paths, edited.
fn task_text(edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(format!("{}/tasks/wam4_center.toml", configs()))
        .unwrap()
        .replace("\"../wam", &format!("\"{}/wam", configs()))
        .replace("steps = 800", "steps = 160");
    edit(text)
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

fn write_task(dir: &Path, edit: impl Fn(String) -> String) {
    write(dir, "task.toml", &task_text(edit));
}

/// A policy solved once for the unedited short task, shared by the cases.
fn policy_json() -> &'static str {
    static POLICY: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    POLICY.get_or_init(|| {
        let dir = fresh("shared-policy");
        write_task(&dir, |t| t);
        let out = Command::new(env!("CARGO_BIN_EXE_ofc"))
            .current_dir(&dir)
            .args(["solve", "task.toml", "-o", "-", "--quiet"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    })
}

/// The shared policy with `edit` applied to its JSON.
fn write_policy(dir: &Path, name: &str, edit: impl Fn(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_str(policy_json()).unwrap();
    edit(&mut v);
    write(dir, name, &serde_json::to_string(&v).unwrap());
}

/// A small experiment file (name `name`) over the shipped centre task.
fn write_experiment(dir: &Path, file: &str, name: &str) {
    write(
        dir,
        file,
        &format!(
            "name = {name:?}\ntitle = \"t\"\nkind = \"reaching\"\nplant = \"{c}/plants/default.toml\"\n\
             trials = 1\n\n[[tasks]]\nname = \"t_center\"\nfile = \"{c}/tasks/wam4_center.toml\"\n",
            c = configs()
        ),
    );
}

/// The small experiment of [`write_experiment`] with `from` replaced by `to`.
fn write_experiment_with(dir: &Path, from: &str, to: &str) {
    write_experiment(dir, "e.toml", "small");
    let t = std::fs::read_to_string(dir.join("e.toml")).unwrap();
    write(dir, "e.toml", &t.replacen(from, to, 1));
}

/// A URDF whose link b has two parent joints: a closed loop, neither a chain
/// nor a tree (a tree loads: branches off the chain are frozen).
const LOOP_URDF: &str = r#"<robot name="loop">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="ja" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="jb" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="jc" type="revolute"><parent link="base"/><child link="b"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"#;

/// Two joints whose only mass is a point on the second's lever: at
/// q2 = π/2 the point sits on the first joint's axis, which then moves nothing
/// (M singular), while at q = 0, where the loader checks M, it is regular.
const SINGULAR_AT_Q0_URDF: &str = r#"<robot name="singular">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"><inertial><origin xyz="0 0.3 0"/><mass value="1"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0.3 0"/></joint>
</robot>"#;

fn fresh(name: &str) -> PathBuf {
    let base = std::env::temp_dir().join(format!("ofc-bad-inputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let dir = base.join("work");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every entry under `dir`: its kind and, for regular files, a hash of its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            let t = meta.file_type();
            let what = if t.is_symlink() {
                format!("link to {}", std::fs::read_link(&p).unwrap().display())
            } else if t.is_dir() {
                stack.push(p.clone());
                "dir".into()
            } else if t.is_file() {
                let mut h = std::collections::hash_map::DefaultHasher::new();
                std::fs::read(&p).unwrap().hash(&mut h);
                format!("file {:x} ({} bytes)", h.finish(), meta.len())
            } else {
                "special".into()
            };
            out.insert(p, what);
        }
    }
    out
}

struct Case {
    name: &'static str,
    setup: fn(&Path),
    /// Arguments; `{dir}` is the case's folder (also the working directory).
    args: &'static [&'static str],
    code: i32,
    /// Each must appear in standard error.
    says: &'static [&'static str],
}

fn no_setup(_: &Path) {}

fn cases() -> Vec<Case> {
    let solve = &["solve", "task.toml", "-o", "p.json", "--quiet"];
    let mut v = vec![
        // Task files.
        Case {
            name: "unknown task key",
            setup: |d| {
                write_task(d, |t| {
                    t.replace("friction = true", "friction = true\ncolour = 3")
                })
            },
            args: solve,
            code: 1,
            says: &["colour", "task.toml"],
        },
        Case {
            name: "missing task key",
            setup: |d| {
                write_task(d, |t| {
                    let at = t.find("urdf = ").unwrap();
                    let end = at + t[at..].find('\n').unwrap();
                    format!("{}{}", &t[..at], &t[end..])
                })
            },
            args: solve,
            code: 1,
            says: &["urdf"],
        },
        Case {
            name: "steps near i64::MAX",
            setup: |d| {
                write_task(d, |t| {
                    t.replace("steps = 160", "steps = 9223372036854775807")
                })
            },
            args: solve,
            code: 1,
            says: &["steps", "20000"],
        },
        Case {
            name: "steps beyond 64 bits",
            setup: |d| {
                write_task(d, |t| {
                    t.replace("steps = 160", "steps = 18446744073709551616")
                })
            },
            args: solve,
            code: 1,
            says: &["steps"],
        },
        Case {
            name: "steps as a float",
            setup: |d| write_task(d, |t| t.replace("steps = 160", "steps = 1e7")),
            args: solve,
            code: 1,
            says: &["steps"],
        },
        Case {
            name: "NaN weight",
            setup: |d| write_task(d, |t| t.replace("w_e = 1.0", "w_e = nan")),
            args: solve,
            code: 1,
            says: &["w_e", "NaN"],
        },
        Case {
            name: "huge weight",
            setup: |d| write_task(d, |t| t.replace("w_e = 1.0", "w_e = 1e300")),
            args: solve,
            code: 1,
            says: &["w_e", "1e300"],
        },
        Case {
            name: "1 ns horizon",
            setup: |d| write_task(d, |t| t.replace("duration = 1.6", "duration = 1e-9")),
            args: solve,
            code: 1,
            says: &["duration"],
        },
        Case {
            name: "negative horizon",
            setup: |d| write_task(d, |t| t.replace("duration = 1.6", "duration = -1.6")),
            args: solve,
            code: 1,
            says: &["duration", "-1.6"],
        },
        Case {
            name: "infinite target",
            setup: |d| {
                write_task(d, |t| {
                    t.replace(
                        "position = [0.55, 0.0, 0.25]",
                        "position = [inf, 0.0, 0.25]",
                    )
                })
            },
            args: solve,
            code: 1,
            says: &["position", "inf"],
        },
        Case {
            name: "target out of reach",
            setup: |d| {
                write_task(d, |t| {
                    t.replace(
                        "position = [0.55, 0.0, 0.25]",
                        "position = [3.0, 0.0, 0.25]",
                    )
                })
            },
            args: solve,
            code: 1,
            says: &["position", "reach"],
        },
        Case {
            name: "q0 of the wrong length",
            setup: |d| {
                write_task(d, |t| {
                    t.replace("q0 = [0.0, -0.89, 0.0, 2.0]", "q0 = [0.0, -0.89]")
                })
            },
            args: solve,
            code: 1,
            says: &["q0", "4"],
        },
        Case {
            name: "negative armature",
            setup: |d| write_task(d, |t| t.replace("armature = [0.205190", "armature = [-0.2")),
            args: solve,
            code: 1,
            says: &["armature", "-0.2"],
        },
        Case {
            name: "unknown integrator",
            setup: |d| write_task(d, |t| t + "\n[solver]\nintegrator = \"banana\"\n"),
            args: solve,
            code: 1,
            says: &["banana", "implicit-euler"],
        },
        Case {
            name: "zero sub-steps",
            setup: |d| write_task(d, |t| t + "\n[solver]\nsubsteps = 0\n"),
            args: solve,
            code: 1,
            says: &["substeps", "0"],
        },
        Case {
            name: "huge iteration limit",
            setup: |d| {
                write_task(d, |t| {
                    t + "\n[solver.settings]\nmax_iterations = 4000000000\n"
                })
            },
            args: solve,
            code: 1,
            says: &["max_iterations", "4000000000"],
        },
        Case {
            name: "a policy given as the task",
            setup: |d| write_policy(d, "task.toml", |_| {}),
            args: solve,
            code: 1,
            says: &["task.toml", "JSON"],
        },
        Case {
            name: "an endless task file",
            setup: no_setup,
            args: &["solve", "/dev/zero", "-o", "p.json"],
            code: 1,
            says: &["/dev/zero"],
        },
        Case {
            name: "a directory as the task",
            setup: no_setup,
            args: &["solve", "{dir}", "-o", "p.json"],
            code: 1,
            says: &["work"],
        },
        Case {
            name: "torque limits that cannot hold the arm",
            setup: |d| {
                write_task(d, |t| {
                    t.replace(
                        "mode = \"paper\"",
                        "mode = \"paper\"\nu_max = [0.001, 0.001, 0.001, 0.001]",
                    ) + "\n[solver.settings]\nmax_iterations = 5\n"
                })
            },
            args: solve,
            code: 3,
            says: &["gravity", "j2_shoulder_pitch"],
        },
        Case {
            name: "a target the arm ends far from",
            setup: |d| {
                write_task(d, |t| {
                    t.replace(
                        "position = [0.55, 0.0, 0.25]",
                        "position = [0.02, 0.0, 0.1]",
                    )
                })
            },
            args: solve,
            code: 3,
            says: &["from the target", "--allow-far"],
        },
        Case {
            name: "an orientation target for 4 joints",
            setup: |d| {
                write_task(d, |t| {
                    t.replace(
                        "position = [0.55, 0.0, 0.25]",
                        "pose = [[0.0, 0.0, 1.0, 0.45], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.25], [0.0, 0.0, 0.0, 1.0]]",
                    )
                })
            },
            args: solve,
            code: 3,
            says: &["orientation", "4 joints"],
        },
        Case {
            name: "a mass matrix singular at q0 only",
            setup: |d| {
                write(d, "arm.urdf", SINGULAR_AT_Q0_URDF);
                write(
                    d,
                    "task.toml",
                    "[robot]\nurdf = \"arm.urdf\"\nfriction = false\n[start]\nq0 = [0.0, 1.5707963267948966]\n\
                     [target]\nposition = [0.0, 0.3, 0.0]\n[horizon]\nduration = 1.0\nsteps = 100\n",
                );
            },
            args: solve,
            code: 3,
            says: &["mass matrix is singular at knot 0", "--allow-far"],
        },
        Case {
            name: "a start outside the hard limits' margin",
            setup: |d| {
                write_task(d, |t| {
                    t.replace("mode = \"paper\"", "mode = \"hard\"\nmargin = 0.2")
                        .replace("q0 = [0.0, -0.89, 0.0, 2.0]", "q0 = [0.0, -1.9, 0.0, 2.0]")
                })
            },
            args: solve,
            code: 1,
            says: &["start.q0[1]", "-1.9", "hard limits", "limits.margin"],
        },
        Case {
            name: "a target no posture inside the hard limits reaches",
            setup: |d| {
                // The elbow may not bend beyond 1 rad: the centre target needs 1.7.
                write_task(d, |t| {
                    t.replace(
                        "mode = \"paper\"",
                        "mode = \"hard\"\nq_min = [-2.6, -2.0, -2.8, -0.9]\nq_max = [2.6, 2.0, 2.8, 2.1]",
                    )
                    .replace("q0 = [0.0, -0.89, 0.0, 2.0]", "q0 = [0.0, -0.89, 0.0, 1.0]")
                    .replace("q_max = [2.6, 2.0, 2.8, 2.1]", "q_max = [2.6, 2.0, 2.8, 1.0]")
                })
            },
            args: solve,
            code: 3,
            says: &["from the target", "--allow-far"],
        },
        // URDF files.
        Case {
            name: "a URDF with a closed loop",
            setup: |d| write(d, "arm.urdf", LOOP_URDF),
            args: &["check-model", "arm.urdf", "--tip", "b"],
            code: 1,
            says: &["arm.urdf", "\"b\"", "jb", "jc"],
        },
        Case {
            name: "a URDF with a NaN mass",
            setup: |d| {
                let u = std::fs::read_to_string(format!("{}/wam4.urdf", configs())).unwrap();
                let at = u.find("<mass value=\"").unwrap() + 13;
                let end = at + u[at..].find('"').unwrap();
                write(d, "arm.urdf", &format!("{}NaN{}", &u[..at], &u[end..]));
            },
            args: &["check-model", "arm.urdf"],
            code: 1,
            says: &["mass", "NaN"],
        },
        Case {
            name: "a URDF that is not XML",
            setup: |d| write(d, "arm.urdf", "robot: wam\n"),
            args: &["check-model", "arm.urdf"],
            code: 1,
            says: &["arm.urdf"],
        },
        Case {
            name: "an endless URDF",
            setup: no_setup,
            args: &["check-model", "/dev/zero"],
            code: 1,
            says: &["/dev/zero"],
        },
        Case {
            name: "an unknown tip link",
            setup: no_setup,
            args: &["check-model", "{root}/configs/wam7.urdf", "--tip", "nope"],
            code: 1,
            says: &["nope"],
        },
        Case {
            name: "a NaN joint angle",
            setup: no_setup,
            args: &["check-model", "{root}/configs/wam7.urdf", "--q0=0,nan"],
            code: 1,
            says: &["q0", "NaN"],
        },
        // Outputs of solve and simulate.
        Case {
            name: "an existing policy without --force",
            setup: |d| {
                write_task(d, |t| t);
                write(d, "p.json", "mine");
            },
            args: solve,
            code: 1,
            says: &["p.json", "--force"],
        },
        Case {
            name: "an existing plot without --force",
            setup: |d| {
                write_task(d, |t| t);
                write(d, "plan.svg", "mine");
            },
            args: &["solve", "task.toml", "-o", "p.json", "--plot", "plan.svg"],
            code: 1,
            says: &["plan.svg", "--force"],
        },
        Case {
            name: "policy and plot at one path",
            setup: |d| write_task(d, |t| t),
            args: &["solve", "task.toml", "-o", "x", "--plot", "./x", "--force"],
            code: 1,
            says: &["x", "different paths"],
        },
        Case {
            name: "a symbolic link as the policy, with --force",
            setup: |d| {
                write_task(d, |t| t);
                write(d, "mine.json", "mine");
                std::os::unix::fs::symlink(d.join("mine.json"), d.join("p.json")).unwrap();
            },
            args: &["solve", "task.toml", "-o", "p.json", "--force"],
            code: 1,
            says: &["p.json", "symbolic link"],
        },
        Case {
            name: "a FIFO as the policy, with --force",
            setup: |d| {
                write_task(d, |t| t);
                let ok = Command::new("mkfifo")
                    .arg(d.join("p.json"))
                    .status()
                    .unwrap();
                assert!(ok.success());
            },
            args: &["solve", "task.toml", "-o", "p.json", "--force"],
            code: 1,
            says: &["p.json", "FIFO"],
        },
        Case {
            name: "a directory as the policy, with --force",
            setup: |d| {
                write_task(d, |t| t);
                std::fs::create_dir(d.join("p.json")).unwrap();
            },
            args: &["solve", "task.toml", "-o", "p.json", "--force"],
            code: 1,
            says: &["p.json", "directory"],
        },
        Case {
            name: "a device as the policy, with --force",
            setup: |d| write_task(d, |t| t),
            args: &["solve", "task.toml", "-o", "/dev/null", "--force"],
            code: 1,
            says: &["/dev/null", "device", "-o -"],
        },
        Case {
            name: "a policy inside a file",
            setup: |d| {
                write_task(d, |t| t);
                write(d, "mine.txt", "mine");
            },
            args: &["solve", "task.toml", "-o", "mine.txt/p.json", "--force"],
            code: 1,
            says: &["mine.txt"],
        },
        Case {
            name: "simulate's plot and JSON at one path",
            setup: |d| write_policy(d, "p.json", |_| {}),
            args: &["simulate", "p.json", "--plot", "x", "--json", "x"],
            code: 1,
            says: &["x", "different paths"],
        },
        Case {
            name: "zero trials",
            setup: |d| write_policy(d, "p.json", |_| {}),
            args: &["simulate", "p.json", "--trials", "0"],
            code: 1,
            says: &["--trials", "100000"],
        },
        Case {
            name: "trials near u64::MAX",
            setup: |d| write_policy(d, "p.json", |_| {}),
            args: &["simulate", "p.json", "--trials", "18446744073709551615"],
            code: 1,
            says: &["--trials", "18446744073709551615"],
        },
        Case {
            name: "trials beyond 64 bits",
            setup: |d| write_policy(d, "p.json", |_| {}),
            args: &["simulate", "p.json", "--trials", "18446744073709551616"],
            code: 2,
            says: &["--trials", "18446744073709551616"],
        },
        // Policy files.
        Case {
            name: "a policy that is not JSON",
            setup: |d| write(d, "p.json", "format = 'ofc-policy/2'"),
            args: &["simulate", "p.json"],
            code: 1,
            says: &["p.json"],
        },
        Case {
            name: "a policy with only a format",
            setup: |d| write(d, "p.json", "{\"format\": \"ofc-policy/2\"}"),
            args: &["simulate", "p.json"],
            code: 1,
            says: &["p.json", "missing field"],
        },
        Case {
            name: "a policy of an unknown format",
            setup: |d| write_policy(d, "p.json", |v| v["format"] = "ofc-policy/9".into()),
            args: &["simulate", "p.json"],
            code: 1,
            says: &["ofc-policy/9"],
        },
        Case {
            name: "a policy with an unknown integrator",
            setup: |d| write_policy(d, "p.json", |v| v["integrator"] = "banana".into()),
            args: &["simulate", "p.json"],
            code: 1,
            says: &["banana"],
        },
        Case {
            name: "a policy with zero sub-steps",
            setup: |d| write_policy(d, "p.json", |v| v["substeps"] = 0.into()),
            args: &["simulate", "p.json"],
            code: 1,
            says: &["substeps", "0"],
        },
        Case {
            name: "a policy with an infinite gain",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                let t = std::fs::read_to_string(d.join("p.json")).unwrap();
                let at = t.find("\"feedback_gains\":[").unwrap() + 18;
                let t = format!("{}1e999,{}", &t[..at], &t[at..]);
                write(d, "p.json", &t);
            },
            args: &["simulate", "p.json"],
            code: 1,
            says: &["p.json", "number out of range"],
        },
        Case {
            name: "a policy with a missing gain",
            setup: |d| {
                write_policy(d, "p.json", |v| {
                    v["feedback_gains"].as_array_mut().unwrap().pop();
                })
            },
            args: &["simulate", "p.json"],
            code: 1,
            says: &["feedback_gains", "160"],
        },
        Case {
            name: "a policy for another target",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write_task(d, |t| {
                    t.replace(
                        "position = [0.55, 0.0, 0.25]",
                        "position = [0.55, 0.3, 0.25]",
                    )
                });
            },
            args: &["simulate", "p.json", "--task", "task.toml"],
            code: 1,
            says: &["target", "0.3"],
        },
        Case {
            name: "a policy from another start",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write_task(d, |t| t.replace("q0 = [0.0, -0.89", "q0 = [0.1, -0.89"));
            },
            args: &["simulate", "p.json", "--task", "task.toml"],
            code: 1,
            says: &["q0"],
        },
        Case {
            name: "a policy for other joint names",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                let u = std::fs::read_to_string(format!("{}/wam4.urdf", configs())).unwrap();
                write(d, "arm.urdf", &u.replace("j4_elbow", "elbow"));
                write_task(d, |t| {
                    t.replace(&format!("{}/wam4.urdf", configs()), "arm.urdf")
                });
            },
            args: &["simulate", "p.json", "--task", "task.toml"],
            code: 1,
            says: &["elbow"],
        },
        Case {
            name: "a policy planned on another URDF (a heavier link)",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                let u = std::fs::read_to_string(format!("{}/wam4.urdf", configs())).unwrap();
                write(d, "arm.urdf", &u.replacen("10.7677", "12.0", 1));
                write_task(d, |t| {
                    t.replace(&format!("{}/wam4.urdf", configs()), "arm.urdf")
                });
            },
            args: &["simulate", "p.json", "--task", "task.toml"],
            code: 1,
            says: &["the URDF differs", "first different at line"],
        },
        Case {
            name: "a policy with other torque limits",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write_task(d, |t| {
                    t.replace("[limits]", "[limits]\nu_max = [50.0, 50.0, 50.0, 50.0]")
                });
            },
            args: &["simulate", "p.json", "--task", "task.toml"],
            code: 1,
            says: &["torque limits differs"],
        },
        Case {
            name: "a policy for another tip",
            setup: |d| {
                write_policy(d, "p.json", |v| v["tip_link"] = "wrist".into());
                write_task(d, |t| t);
            },
            args: &["simulate", "p.json", "--task", "task.toml"],
            code: 1,
            says: &["tip link"],
        },
        Case {
            name: "an endless policy",
            setup: no_setup,
            args: &["simulate", "/dev/zero"],
            code: 1,
            says: &["/dev/zero"],
        },
        // Plant files.
        Case {
            name: "a plant at another period",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write(d, "plant.toml", "dt = 0.001\n");
            },
            args: &["simulate", "p.json", "--plant", "plant.toml"],
            code: 1,
            says: &["dt", "0.001", "0.01 s"],
        },
        Case {
            name: "an endless plant hold",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write(d, "plant.toml", "hold_after = 1e9\n");
            },
            args: &["simulate", "p.json", "--plant", "plant.toml"],
            code: 1,
            says: &["hold_after", "60"],
        },
        Case {
            name: "an unknown plant key",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write(d, "plant.toml", "gravity_factor = 1.1\n");
            },
            args: &["simulate", "p.json", "--plant", "plant.toml"],
            code: 1,
            says: &["gravity_factor"],
        },
        Case {
            name: "zero plant sub-steps",
            setup: |d| {
                write_policy(d, "p.json", |_| {});
                write(d, "plant.toml", "substeps = 0\n");
            },
            args: &["simulate", "p.json", "--plant", "plant.toml"],
            code: 1,
            says: &["substeps", "0"],
        },
        // Re-planning.
        Case {
            name: "MPC knots that do not divide the horizon",
            setup: |d| write_task(d, |t| t + "\n[mpc]\nknot_spacing = 7\n"),
            args: &["mpc", "task.toml", "--trials", "1"],
            code: 1,
            says: &["mpc.knot_spacing", "7", "160"],
        },
        Case {
            name: "an MPC with zero iterations",
            setup: |d| write_task(d, |t| t),
            args: &["mpc", "task.toml", "--iterations", "0"],
            code: 1,
            says: &["mpc.iterations", "0"],
        },
        Case {
            name: "a line search of millions of step lengths",
            setup: |d| {
                write_task(d, |t| {
                    t + "\n[solver.settings]\nstep_factor = 0.999999\nmin_step = 1e-300\n"
                })
            },
            args: &["solve", "task.toml", "-o", "p.json"],
            code: 1,
            says: &["min_step", "1e-300", "at most 100"],
        },
        Case {
            name: "an MPC line search of more steps than the solver's range",
            setup: |d| write_task(d, |t| t + "\n[mpc]\nline_search_steps = 12\n"),
            args: &["mpc", "task.toml", "--trials", "1"],
            code: 1,
            says: &["mpc.line_search_steps", "12", "11"],
        },
        Case {
            name: "a disturbance observer gain above one per tick",
            setup: |d| write_task(d, |t| t + "\n[mpc]\ndisturbance_gain = 2.0\n"),
            args: &["mpc", "task.toml", "--trials", "1"],
            code: 1,
            says: &["mpc.disturbance_gain", "2", "between 0 and 1"],
        },
        Case {
            name: "a negative hold posture weight",
            setup: |d| write_task(d, |t| t + "\n[mpc]\nhold_posture_weight = -1.0\n"),
            args: &["mpc", "task.toml", "--trials", "1"],
            code: 1,
            says: &["mpc.hold_posture_weight", "-1", "between 0 and 1e9"],
        },
        Case {
            name: "a push on too few joints",
            setup: |d| {
                write_task(d, |t| t);
                write(
                    d,
                    "plant.toml",
                    "dt = 0.01\n[push]\nat_s = 0.5\njoint_torque = [1.0, 2.0]\n",
                );
            },
            args: &["mpc", "task.toml", "--plant", "plant.toml"],
            code: 1,
            says: &["push.joint_torque", "4 joints"],
        },
        // Reports: ofc run / run-all (and so cargo xtask reproduce-tables).
        Case {
            name: "an experiment name that leaves --out",
            setup: |d| write_experiment(d, "e.toml", "../escape"),
            args: &["run", "e.toml", "--out", "out", "--force"],
            code: 1,
            says: &["name", "../escape"],
        },
        Case {
            name: "an existing report without --force",
            setup: |d| {
                write_experiment(d, "e.toml", "small");
                std::fs::create_dir(d.join("out")).unwrap();
                write(&d.join("out"), "results.md", "mine");
            },
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["results.md", "--force"],
        },
        Case {
            name: "a report's other file without --force",
            setup: |d| {
                write_experiment(d, "e.toml", "small");
                std::fs::create_dir(d.join("out")).unwrap();
                write(&d.join("out"), "headline.json", "mine");
            },
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["headline.json", "--force"],
        },
        Case {
            name: "a report file that is a symbolic link, with --force",
            setup: |d| {
                write_experiment(d, "e.toml", "small");
                std::fs::create_dir(d.join("out")).unwrap();
                write(d, "mine.md", "mine");
                std::os::unix::fs::symlink(d.join("mine.md"), d.join("out/results.md")).unwrap();
            },
            args: &["run", "e.toml", "--out", "out", "--force"],
            code: 1,
            says: &["results.md", "symbolic link"],
        },
        Case {
            name: "a report with zero trials",
            setup: |d| write_experiment(d, "e.toml", "small"),
            args: &["run", "e.toml", "--out", "out", "--trials", "0"],
            code: 1,
            says: &["--trials", "0"],
        },
        Case {
            name: "a report with trials near u64::MAX",
            setup: |d| write_experiment(d, "e.toml", "small"),
            args: &[
                "run",
                "e.toml",
                "--out",
                "out",
                "--trials",
                "18446744073709551615",
            ],
            code: 1,
            says: &["--trials", "100000"],
        },
        Case {
            name: "two experiments of one name",
            setup: |d| {
                std::fs::create_dir(d.join("exps")).unwrap();
                write_experiment(&d.join("exps"), "a.toml", "same");
                write_experiment(&d.join("exps"), "b.toml", "same");
            },
            args: &["run-all", "exps", "--out", "out"],
            code: 1,
            says: &["same", "two experiments"],
        },
        Case {
            name: "an experiment with an unknown key",
            setup: |d| write_experiment_with(d, "name = ", "colour = 1\nname = "),
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["colour", "e.toml"],
        },
        Case {
            name: "an experiment with a million trials",
            setup: |d| write_experiment_with(d, "trials = 1", "trials = 1000000"),
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["trials", "100000"],
        },
        Case {
            name: "an experiment with a zero start perturbation",
            setup: |d| {
                write_experiment_with(
                    d,
                    "trials = 1\n",
                    "trials = 1\n[reaching]\nperturbed_starts = 2\nperturbation = 0.0\n",
                )
            },
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["reaching.perturbation", "0", "(0, 1e-3]"],
        },
        Case {
            name: "an experiment with too many perturbed starts",
            setup: |d| {
                write_experiment_with(
                    d,
                    "trials = 1\n",
                    "trials = 1\n[reaching]\nperturbed_starts = 21\n",
                )
            },
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["reaching.perturbed_starts", "21"],
        },
        Case {
            name: "a throw experiment over a plain reach",
            setup: |d| write_experiment_with(d, "kind = \"reaching\"", "kind = \"throw\""),
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["kind = \"throw\"", "[throw]", "t_center", "tasks.file"],
        },
        Case {
            name: "an obstacle experiment over a plain reach",
            setup: |d| write_experiment_with(d, "kind = \"reaching\"", "kind = \"obstacle\""),
            args: &["run", "e.toml", "--out", "out"],
            code: 1,
            says: &["kind = \"obstacle\"", "[[obstacle]]", "t_center"],
        },
        // Usage.
        Case {
            name: "an unknown command",
            setup: no_setup,
            args: &["solv", "task.toml"],
            code: 2,
            says: &["solv"],
        },
        Case {
            name: "a missing output flag",
            setup: |d| write_task(d, |t| t),
            args: &["solve", "task.toml"],
            code: 2,
            says: &["--output"],
        },
    ];
    v.retain(|c| {
        std::env::var("BAD_INPUT_CASE").map_or(true, |only| c.name.contains(only.as_str()))
    });
    v
}

#[test]
fn every_bad_input_is_a_clear_error_that_changes_no_file() {
    let _serial = one_at_a_time();
    let mut failures = vec![];
    for (i, case) in cases().into_iter().enumerate() {
        let dir = fresh(&format!("case{i}"));
        let base = dir.parent().unwrap().to_path_buf();
        (case.setup)(&dir);
        let before = snapshot(&base);
        let args: Vec<String> = case
            .args
            .iter()
            .map(|a| {
                a.replace("{dir}", dir.to_str().unwrap())
                    .replace("{root}", ROOT)
            })
            .collect();
        let out = Command::new(env!("CARGO_BIN_EXE_ofc"))
            .current_dir(&dir)
            .args(&args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let after = snapshot(&base);
        let mut wrong = vec![];
        if out.status.code() != Some(case.code) {
            wrong.push(format!(
                "exit {:?}, expected {}",
                out.status.code(),
                case.code
            ));
        }
        if err.contains("panicked") {
            wrong.push("panicked".into());
        }
        for s in case.says {
            if !err.contains(s) {
                wrong.push(format!("does not say {s:?}"));
            }
        }
        if before != after {
            let changed: Vec<_> = before
                .keys()
                .chain(after.keys())
                .filter(|k| before.get(*k) != after.get(*k))
                .collect();
            wrong.push(format!("files changed: {changed:?}"));
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{} (ofc {}): {}\n  stderr: {}",
                case.name,
                args.join(" "),
                wrong.join("; "),
                err.trim().replace('\n', "\n          ")
            ));
        } else {
            let _ = std::fs::remove_dir_all(&base);
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// A command whose standard output is closed (piped into `head`, which has
/// exited) ends quietly with the conventional status 141, without a panic.
/// The pipe's read end is closed before the command starts, so that the
/// command's first write meets the closed pipe however it is scheduled.
#[test]
fn a_closed_standard_output_ends_quietly() {
    let _serial = one_at_a_time();
    let dir = fresh("pipe");
    write_task(&dir, |t| t);
    for args in [
        vec!["solve", "task.toml", "-o", "-"],
        vec!["solve", "task.toml", "-o", "p.json"],
        vec!["check-model", "{root}/configs/wam7.urdf"],
    ] {
        let _ = std::fs::remove_file(dir.join("p.json"));
        let args: Vec<String> = args.iter().map(|a| a.replace("{root}", ROOT)).collect();
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = Command::new(env!("CARGO_BIN_EXE_ofc"))
            .current_dir(&dir)
            .args(&args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(141), "ofc {args:?}: {err}");
        assert!(!err.contains("panicked"), "ofc {args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

/// docs/limits.md lists every maximum with its constant: the row naming a
/// constant must show the constant's value.
#[test]
fn documented_limits_are_the_code_s() {
    let doc = std::fs::read_to_string(format!("{ROOT}/docs/limits.md")).unwrap();
    let row = |constant: &str| {
        doc.lines()
            .find(|l| l.starts_with('|') && l.contains(&format!("`{constant}`")))
            .unwrap_or_else(|| panic!("docs/limits.md has no row for {constant}"))
            .to_string()
    };
    let checks: &[(&str, String)] = &[
        (
            "ofc_costs::MAX_CONFIG_BYTES",
            ofc_costs::MAX_CONFIG_BYTES.to_string(),
        ),
        (
            "wam_model::MAX_URDF_BYTES",
            wam_model::MAX_URDF_BYTES.to_string(),
        ),
        (
            "ofc_policy::MAX_FILE_BYTES",
            ofc_policy::MAX_FILE_BYTES.to_string(),
        ),
        ("ofc_costs::MAX_STEPS", ofc_costs::MAX_STEPS.to_string()),
        (
            "ofc_costs::MAX_HIT_SPEED",
            format!("{} m/s", ofc_costs::MAX_HIT_SPEED),
        ),
        (
            "ofc_costs::MAX_VIA_POINTS",
            ofc_costs::MAX_VIA_POINTS.to_string(),
        ),
        (
            "ofc_costs::MAX_THROW_SPEED",
            format!("{} m/s", ofc_costs::MAX_THROW_SPEED),
        ),
        (
            "ofc_costs::MAX_OBSTACLES",
            ofc_costs::MAX_OBSTACLES.to_string(),
        ),
        (
            "ofc_costs::MAX_COLLISION_SPHERES",
            ofc_costs::MAX_COLLISION_SPHERES.to_string(),
        ),
        (
            "ofc_policy::DT_RANGE",
            format!(
                "{:e} s to {} s",
                ofc_policy::DT_RANGE.0,
                ofc_policy::DT_RANGE.1
            )
            .replace("e-5", "e-05"),
        ),
        (
            "wam_model::MAX_URDF_JOINTS",
            wam_model::MAX_URDF_JOINTS.to_string(),
        ),
        (
            "wam_model::MAX_CHAIN_JOINTS",
            wam_model::MAX_CHAIN_JOINTS.to_string(),
        ),
        (
            "wam_model::MAX_XML_DEPTH",
            format!("{} levels", wam_model::MAX_XML_DEPTH),
        ),
        (
            "ofc_costs::DT_RANGE",
            format!(
                "{:e} s to {} s",
                ofc_costs::DT_RANGE.0,
                ofc_costs::DT_RANGE.1
            )
            .replace("e-5", "e-05"),
        ),
        (
            "ofc_costs::MAX_WEIGHT",
            format!("{:e}", ofc_costs::MAX_WEIGHT),
        ),
        (
            "ofc_costs::MAX_SUBSTEPS",
            ofc_costs::MAX_SUBSTEPS.to_string(),
        ),
        (
            "ofc_costs::MAX_LINE_SEARCH_STEPS",
            ofc_costs::MAX_LINE_SEARCH_STEPS.to_string(),
        ),
        (
            "ofc_policy::MAX_SUBSTEPS",
            ofc_policy::MAX_SUBSTEPS.to_string(),
        ),
        ("ilqg::MAX_ITERATIONS", ilqg::MAX_ITERATIONS.to_string()),
        (
            "ilqg::MAX_LINE_SEARCH_TRIALS",
            ilqg::MAX_LINE_SEARCH_TRIALS.to_string(),
        ),
        (
            "plant_sim::MAX_PLANT_SUBSTEPS",
            plant_sim::MAX_PLANT_SUBSTEPS.to_string(),
        ),
        (
            "plant_sim::MAX_HOLD_S",
            format!("{} s", plant_sim::MAX_HOLD_S),
        ),
        (
            "experiments::MAX_TRIALS",
            experiments::MAX_TRIALS.to_string(),
        ),
        (
            "ofc_costs::MAX_LIBRARY_BYTES",
            ofc_costs::MAX_LIBRARY_BYTES.to_string(),
        ),
        (
            "ofc_costs::MAX_LIBRARY_ENTRIES",
            ofc_costs::MAX_LIBRARY_ENTRIES.to_string(),
        ),
        (
            "experiments::library::MAX_TARGETS_BYTES",
            experiments::library::MAX_TARGETS_BYTES.to_string(),
        ),
    ];
    for (constant, value) in checks {
        let r = row(constant);
        assert!(
            r.contains(value.as_str()),
            "docs/limits.md's row for {constant} does not show {value}: {r}"
        );
    }
}
