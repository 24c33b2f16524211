//! The random-target suite (issue #13): seeded reachable targets on the WAM
//! 7-DoF and on arms we did not tune for (Franka Panda, UR5), from
//! `tests/fixtures/target_suite.json` (made by the script beside it from
//! PyPI's example-robot-data). Every target is solved with hard limits under
//! each of ilqg's bounds strategies and with the paper's soft barriers; the
//! rows say whether the plan converged inside the limits and how its
//! objective compares with the best plan inside the limits found by any of
//! them (and by Crocoddyl, when its results are given).

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use ofc_costs::{ReachResult, Task};
use serde::{Deserialize, Serialize};

use crate::console::num;
use crate::error::ExperimentError;

/// The suite file.
#[derive(Clone, Debug, Deserialize)]
pub struct Suite {
    /// The script that made it.
    pub source: String,
    /// Its random seed.
    pub seed: u64,
    /// Movement time T (s).
    pub duration: f64,
    /// The arms.
    pub robots: Vec<SuiteRobot>,
}

/// One arm of the suite.
#[derive(Clone, Debug, Deserialize)]
pub struct SuiteRobot {
    /// A short name.
    pub name: String,
    /// Its URDF, relative to the workspace root.
    pub urdf: PathBuf,
    /// The tool link.
    pub tip: String,
    /// Joints off the chain that Pinocchio locked (our loader freezes them).
    pub frozen: Vec<String>,
    /// The start posture.
    pub q0: Vec<f64>,
    /// Reflected rotor inertia (empty: none).
    pub armature: Vec<f64>,
    /// Pinocchio's tool position at q0 (m).
    pub start_tool_position: [f64; 3],
    /// The targets.
    pub targets: Vec<SuiteTarget>,
}

/// One target and a posture inside the limits that reaches it.
#[derive(Clone, Debug, Deserialize)]
pub struct SuiteTarget {
    /// Tool position (m), by Pinocchio at `witness_q`.
    pub position: [f64; 3],
    /// A posture inside the inner 80 % of every joint's range.
    pub witness_q: Vec<f64>,
}

/// The suite in `tests/fixtures/` of the workspace `root`.
pub fn load_suite(root: &Path) -> Result<Suite, ExperimentError> {
    let path = root.join("tests/fixtures/target_suite.json");
    let text = std::fs::read_to_string(&path).map_err(|e| ExperimentError::io(&path, e))?;
    serde_json::from_str(&text).map_err(|e| ExperimentError::Invalid {
        what: path.display().to_string(),
        message: e.to_string(),
    })
}

/// How a suite target is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
#[value(rename_all = "kebab-case")]
pub enum Variant {
    /// Hard limits with the task's defaults: ilqg's primal-dual solver,
    /// stopped on the KKT conditions, after a coarse stage at K/8 knots.
    Hard,
    /// Hard limits with ilqg's primal-dual solver at K knots only (`[solver]
    /// coarse_steps = 0`), the first subproblem screened from both bounds
    /// strategies at K: the hard solve before the coarse stage.
    SingleGrid,
    /// Hard limits with the augmented-Lagrangian outer loop, each inner
    /// problem to its cost-change rule, the first screened with both bounds
    /// strategies: the hard solve before the primal-dual one.
    OuterLoop,
    /// The paper's soft barriers (eq. 13–14), default settings.
    Paper,
}

impl Variant {
    /// Every variant, in table order.
    pub const ALL: [Variant; 4] = [
        Variant::Hard,
        Variant::SingleGrid,
        Variant::OuterLoop,
        Variant::Paper,
    ];

    fn label(self) -> &'static str {
        match self {
            Variant::Hard => "hard",
            Variant::SingleGrid => "hard, single grid",
            Variant::OuterLoop => "hard, outer loop",
            Variant::Paper => "paper barriers",
        }
    }
}

/// The task of target `index` of `robot`: the paper's weights, friction off
/// (the problem Crocoddyl's harness solves too), `steps` knots over the suite's
/// duration, solved as `variant` says.
pub fn suite_task(
    root: &Path,
    suite: &Suite,
    robot: &SuiteRobot,
    index: usize,
    steps: usize,
    variant: Variant,
) -> Result<Task, ExperimentError> {
    let target = &robot.targets[index];
    let armature = if robot.armature.is_empty() {
        String::new()
    } else {
        format!("armature = {:?}\n", robot.armature)
    };
    let mode = match variant {
        Variant::Paper => "paper",
        _ => "hard",
    };
    let text = format!(
        "[robot]\nurdf = {:?}\ntip = {:?}\nfriction = false\n{armature}\
         [start]\nq0 = {:?}\n[target]\nposition = {:?}\n\
         [horizon]\nduration = {}\nsteps = {steps}\n[limits]\nmode = \"{mode}\"\n",
        root.join(&robot.urdf).display().to_string(),
        robot.tip,
        robot.q0,
        target.position,
        suite.duration,
    );
    let task = Task::from_toml_str(&text, root)?;
    Ok(match variant {
        Variant::SingleGrid => task.variant(|c| c.solver.coarse_steps = Some(0))?,
        Variant::OuterLoop => task.variant(|c| {
            c.solver.coarse_steps = Some(0);
            c.solver.constrained = ofc_costs::ConstrainedSolverKind::OuterLoop;
            let s = c.settings_mut();
            s.stopping = ilqg::Stopping::CostChange;
            s.bounds_strategy = ilqg::BoundsStrategy::UnconstrainedFirst;
        })?,
        _ => task,
    })
}

/// One solve of the suite.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteRow {
    /// The arm.
    pub robot: String,
    /// The target's index.
    pub target: usize,
    /// How it was solved.
    pub variant: Variant,
    /// Whether the solve converged.
    pub converged: bool,
    /// Iterations (inner ones, for hard limits).
    pub iterations: usize,
    /// Outer iterations (hard limits).
    pub outer_iterations: usize,
    /// Iterations of the coarse stage (each on K/8 knots), 0 without one.
    pub coarse_iterations: usize,
    /// Wall time (s).
    pub time_s: f64,
    /// The objective J: the total cost without the barrier terms.
    pub objective: f64,
    /// Tool error at the end (mm).
    pub error_mm: f64,
    /// Largest excursion beyond an angle limit (rad).
    pub position_violation: f64,
    /// Largest excursion beyond a velocity limit (rad/s).
    pub velocity_violation: f64,
}

/// Angle limits hold to this (rad) for a plan to count as inside them.
pub const POSITION_TOLERANCE: f64 = 1e-4;
/// Velocity limits hold to this (rad/s).
pub const VELOCITY_TOLERANCE: f64 = 1e-3;

impl SuiteRow {
    /// Whether the plan is inside every limit (to the tolerances).
    pub fn inside_limits(&self) -> bool {
        self.position_violation <= POSITION_TOLERANCE
            && self.velocity_violation <= VELOCITY_TOLERANCE
    }

    fn from_result(
        robot: &str,
        target: usize,
        variant: Variant,
        r: &ReachResult,
        time_s: f64,
    ) -> Self {
        Self {
            robot: robot.to_string(),
            target,
            variant,
            converged: r.solution.status.is_converged(),
            iterations: r.solution.iterations,
            outer_iterations: r.solution.outer_iterations,
            coarse_iterations: r.coarse.map_or(0, |c| c.iterations),
            time_s,
            objective: r.cost.total - r.cost.position_barrier - r.cost.velocity_barrier,
            error_mm: r.error_mm,
            position_violation: r.max_position_violation,
            velocity_violation: r.max_velocity_violation,
        }
    }
}

/// Solves targets `targets` (indices; all when empty) of every robot whose
/// name is in `robots` (all when empty) with `variants`, at `steps` knots;
/// `progress` hears each row.
pub fn run_suite(
    root: &Path,
    suite: &Suite,
    robots: &[&str],
    targets: &[usize],
    steps: usize,
    variants: &[Variant],
    progress: &mut dyn FnMut(&SuiteRow),
) -> Result<Vec<SuiteRow>, ExperimentError> {
    let mut rows = vec![];
    for robot in &suite.robots {
        if !robots.is_empty() && !robots.contains(&robot.name.as_str()) {
            continue;
        }
        for index in 0..robot.targets.len() {
            if !targets.is_empty() && !targets.contains(&index) {
                continue;
            }
            for &variant in variants {
                let task = suite_task(root, suite, robot, index, steps, variant)?;
                let start = Instant::now();
                let r = task.solve(&mut ());
                let row = SuiteRow::from_result(
                    &robot.name,
                    index,
                    variant,
                    &r,
                    start.elapsed().as_secs_f64(),
                );
                progress(&row);
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

/// A Crocoddyl result on a suite target (from `tools/crocoddyl_suite.py`).
#[derive(Clone, Debug, Deserialize)]
pub struct CrocoddylRow {
    /// The arm.
    pub robot: String,
    /// The target's index.
    pub target: usize,
    /// `fddp` or `boxfddp` (tools/crocoddyl_suite.py, soft barriers), or
    /// `csqp` (mim-solvers' CSQP with hard limits, tools/csqp_suite.py).
    pub solver: String,
    /// Its objective (cost without the barrier terms, paper formula).
    pub objective: f64,
    /// Iterations.
    pub iterations: usize,
    /// Whether it met its stopping rule.
    pub converged: bool,
    /// Largest angle-limit excursion (rad).
    pub position_violation: f64,
    /// Largest velocity-limit excursion (rad/s).
    pub velocity_violation: f64,
    /// Solve time (s).
    pub time_s: f64,
}

/// The best objective among the plans inside the limits of one target, and
/// who found it.
fn best_inside(rows: &[&SuiteRow], croc: &[&CrocoddylRow]) -> Option<(f64, String)> {
    let ours = rows
        .iter()
        .filter(|r| r.converged && r.inside_limits())
        .map(|r| (r.objective, r.variant.label().to_string()));
    let theirs = croc
        .iter()
        .filter(|c| {
            c.position_violation <= POSITION_TOLERANCE && c.velocity_violation <= VELOCITY_TOLERANCE
        })
        .map(|c| (c.objective, format!("Crocoddyl {}", c.solver)));
    ours.chain(theirs).min_by(|a, b| a.0.total_cmp(&b.0))
}

/// How far the default hard solve of each target is from the best plan
/// inside the limits (relative), and whether it converged inside them.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteVerdict {
    /// The arm.
    pub robot: String,
    /// The target.
    pub target: usize,
    /// Converged, inside the limits.
    pub ok: bool,
    /// (objective − best) / best.
    pub gap: f64,
    /// Who found the best.
    pub best_by: String,
}

/// The verdict on every target that has a [`Variant::Hard`] row.
pub fn verdicts(rows: &[SuiteRow], croc: &[CrocoddylRow]) -> Vec<SuiteVerdict> {
    let mut out = vec![];
    for hard in rows.iter().filter(|r| r.variant == Variant::Hard) {
        let same: Vec<&SuiteRow> = rows
            .iter()
            .filter(|r| r.robot == hard.robot && r.target == hard.target)
            .collect();
        let theirs: Vec<&CrocoddylRow> = croc
            .iter()
            .filter(|c| c.robot == hard.robot && c.target == hard.target)
            .collect();
        let (best, best_by) = best_inside(&same, &theirs).unwrap_or((f64::NAN, "none".into()));
        out.push(SuiteVerdict {
            robot: hard.robot.clone(),
            target: hard.target,
            ok: hard.converged && hard.inside_limits(),
            gap: (hard.objective - best) / best.abs(),
            best_by,
        });
    }
    out
}

/// The suite as a markdown table, one row per target, and a summary line.
pub fn suite_table(rows: &[SuiteRow], croc: &[CrocoddylRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| robot | target | hard: iterations (updates) + coarse | time [s] | J | single grid: iterations, time [s], J | outer loop: iterations, time [s], J | paper barriers: J, angle / velocity excursion [rad, rad/s] | Crocoddyl (FDDP, or CSQP with hard limits): J, excursion, iterations, time [s] | hard vs best inside limits |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let verdict = verdicts(rows, croc);
    for v in &verdict {
        let get = |variant| {
            rows.iter()
                .find(|r| r.robot == v.robot && r.target == v.target && r.variant == variant)
        };
        let hard = get(Variant::Hard).expect("verdicts come from hard rows");
        let brief = |variant| {
            get(variant)
                .map(|r: &SuiteRow| {
                    format!(
                        "{}, {}, {}{}",
                        r.iterations,
                        num(r.time_s, 2),
                        num(r.objective, 3),
                        if r.converged && r.inside_limits() {
                            ""
                        } else {
                            " (not inside)"
                        }
                    )
                })
                .unwrap_or_else(|| "–".into())
        };
        let single = brief(Variant::SingleGrid);
        let outer = brief(Variant::OuterLoop);
        let paper = get(Variant::Paper)
            .map(|r| {
                format!(
                    "{}, {} / {}",
                    num(r.objective, 3),
                    num(r.position_violation, 3),
                    num(r.velocity_violation, 3)
                )
            })
            .unwrap_or_else(|| "–".into());
        let fddp = croc
            .iter()
            .find(|c| {
                c.robot == v.robot
                    && c.target == v.target
                    && matches!(c.solver.as_str(), "fddp" | "csqp")
            })
            .map(|c| {
                format!(
                    "{} {}{}, {} / {}, {}, {}",
                    c.solver,
                    num(c.objective, 3),
                    if c.converged { "" } else { " (not converged)" },
                    num(c.position_violation, 3),
                    num(c.velocity_violation, 3),
                    c.iterations,
                    num(c.time_s, 2)
                )
            })
            .unwrap_or_else(|| "–".into());
        let _ = writeln!(
            s,
            "| {} | {} | {}{} ({}) + {} | {} | {} | {} | {} | {} | {} | {} ({}) |",
            v.robot,
            v.target,
            if hard.converged {
                ""
            } else {
                "not converged, "
            },
            hard.iterations,
            hard.outer_iterations,
            hard.coarse_iterations,
            num(hard.time_s, 2),
            num(hard.objective, 3),
            single,
            outer,
            paper,
            fddp,
            if v.gap.abs() < 5e-5 {
                "best".to_string()
            } else {
                format!("{:+.2} %", 100.0 * v.gap)
            },
            v.best_by
        );
    }
    let n = verdict.len();
    let inside = verdict.iter().filter(|v| v.ok).count();
    let within = verdict.iter().filter(|v| v.gap <= 0.01).count();
    let _ = writeln!(
        s,
        "\n{inside} of {n} hard-limit solves converged inside the limits (angles to {POSITION_TOLERANCE} rad, velocities to {VELOCITY_TOLERANCE} rad/s); \
         {within} of {n} within 1 % of the best plan inside the limits."
    );
    s
}
