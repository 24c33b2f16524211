//! What an initialisation library's entries fit: the arm model, the horizon
//! and the time step they were solved on, as hashes and values a file can
//! carry and a reader can compare, naming each difference.

use serde::{Deserialize, Serialize};

use crate::task::Task;

/// FNV-1a, 64 bits: a stable hash of bytes (not cryptographic; it tells
/// models apart and catches a damaged file, which is all it is asked to do).
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// What a library was built for. A warm start fits a task on the same arm
/// model, horizon K and time step dt (`model`, `joint_names`, `steps`, `dt`:
/// any difference is refused); the rest of the task (weights, limits, solver)
/// only changes which plan is optimal, so a difference there (`task`) is
/// reported but allowed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LibraryFingerprint {
    /// FNV-1a 64 of the URDF's text (hex).
    pub urdf: String,
    /// FNV-1a 64 of the task's `[robot]` table without its path: base, tip,
    /// friction, steepness, viscous, Coulomb, armature (hex).
    pub robot: String,
    /// The joints, in state order.
    pub joint_names: Vec<String>,
    /// K.
    pub steps: usize,
    /// dt (s).
    pub dt: f64,
    /// FNV-1a 64 of the rest of the task without its start and target:
    /// weights, limits, solver, noise, via points (hex).
    pub task: String,
}

fn hex(h: u64) -> String {
    format!("{h:016x}")
}

impl LibraryFingerprint {
    /// The fingerprint of `task`.
    pub fn of(task: &Task) -> Self {
        let mut robot = task.config.robot.clone();
        robot.urdf = Default::default();
        let mut rest = task.config.clone();
        rest.robot = robot.clone();
        rest.start.q0.clear();
        rest.target.position = None;
        rest.target.pose = None;
        Self {
            urdf: hex(fnv1a64(task.urdf_xml.as_bytes())),
            robot: hex(fnv1a64(toml_text(&robot).as_bytes())),
            joint_names: task.model.joint_names(),
            steps: task.steps,
            dt: task.dt,
            task: hex(fnv1a64(toml_text(&rest).as_bytes())),
        }
    }

    /// The differences that make a warm start from `self` unfit for a task
    /// of fingerprint `task` (empty: it fits), each a sentence naming both
    /// values.
    pub fn refusals(&self, task: &Self) -> Vec<String> {
        let mut d = vec![];
        if self.urdf != task.urdf {
            d.push(format!(
                "another URDF (text hash {} in the library, {} in the task)",
                self.urdf, task.urdf
            ));
        }
        if self.joint_names != task.joint_names {
            d.push(format!(
                "other joints ({:?} in the library, {:?} in the task)",
                self.joint_names, task.joint_names
            ));
        }
        if self.robot != task.robot {
            d.push(format!(
                "another [robot] table: base, tip, friction or armature (hash {} in the library, {} in the task)",
                self.robot, task.robot
            ));
        }
        if self.steps != task.steps {
            d.push(format!(
                "another horizon: K = {} in the library, {} in the task",
                self.steps, task.steps
            ));
        }
        if (self.dt - task.dt).abs() > 1e-12 * task.dt.abs().max(1.0) {
            d.push(format!(
                "another time step: dt = {} s in the library, {} s in the task",
                self.dt, task.dt
            ));
        }
        d
    }

    /// Whether the rest of the task (weights, limits, solver) differs: the
    /// entries then warm-start a problem they were not solved for.
    pub fn other_costs(&self, task: &Self) -> bool {
        self.task != task.task
    }
}

/// A serde value's TOML text (empty if it has none).
fn toml_text<T: Serialize>(v: &T) -> String {
    toml::to_string(v).unwrap_or_default()
}
