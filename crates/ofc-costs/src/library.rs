//! An initialisation library (paper Sec. IV-C): earlier solutions keyed by task
//! (start posture and target), found again by nearest-neighbour search and used
//! as the initial control sequence of a new solve.

use serde::{Deserialize, Serialize};

use crate::task::Task;

/// One stored solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LibraryEntry {
    /// The key: q0 followed by the target position (rad, m).
    pub key: Vec<f64>,
    /// Steps K and time step dt of the stored controls.
    pub steps: usize,
    /// Time step (s).
    pub dt: f64,
    /// ū, K rows of n (knot-major, flattened).
    pub u: Vec<f64>,
}

/// Stored solutions, searched by the distance between keys (q0 in rad and the
/// target in m, weighted by `target_scale` per metre).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InitLibrary {
    /// The entries.
    pub entries: Vec<LibraryEntry>,
    /// Weight of one metre of target distance against one radian of q0. Default 1
    /// (0 is replaced by 1).
    pub target_scale: f64,
}

fn key(task: &Task) -> Vec<f64> {
    let mut k = task.q0.clone();
    k.extend_from_slice(&task.target_position);
    k
}

impl InitLibrary {
    /// Stores the controls `u` (K·n) that solved `task`.
    pub fn insert(&mut self, task: &Task, u: &[f64]) {
        self.entries.push(LibraryEntry {
            key: key(task),
            steps: task.steps,
            dt: task.dt,
            u: u.to_vec(),
        });
    }

    /// The nearest stored solution with the same K, dt and joint count, and its distance.
    pub fn nearest(&self, task: &Task) -> Option<(&LibraryEntry, f64)> {
        self.k_nearest(task, 1).into_iter().next()
    }

    /// The `k` nearest stored solutions with the same K, dt and joint count, with
    /// their distances, nearest first.
    pub fn k_nearest(&self, task: &Task, k: usize) -> Vec<(&LibraryEntry, f64)> {
        let key = key(task);
        let n = task.nq();
        let s = if self.target_scale > 0.0 {
            self.target_scale
        } else {
            1.0
        };
        let mut found: Vec<(&LibraryEntry, f64)> = self
            .entries
            .iter()
            .filter(|e| {
                e.steps == task.steps && (e.dt - task.dt).abs() < 1e-12 && e.key.len() == key.len()
            })
            .map(|e| {
                let d: f64 = e
                    .key
                    .iter()
                    .zip(&key)
                    .enumerate()
                    .map(|(i, (a, b))| {
                        if i < n {
                            (a - b).powi(2)
                        } else {
                            (s * (a - b)).powi(2)
                        }
                    })
                    .sum();
                (e, d.sqrt())
            })
            .collect();
        found.sort_by(|a, b| a.1.total_cmp(&b.1));
        found.truncate(k);
        found
    }

    /// The initial control sequence for `task`: the nearest entry's controls, or
    /// `None` if the library has none that fits.
    pub fn warm_start(&self, task: &Task) -> Option<Vec<f64>> {
        self.nearest(task).map(|(e, _)| e.u.clone())
    }

    /// The initial control sequence for `task` screened by cost: of the
    /// `candidates` nearest entries, the one whose rollout (controls clamped into
    /// the task's torque limits) costs least on `task`; `None` if none fits. One
    /// rollout per candidate (about 0.7 ms for the 7-DoF arm at K = 800). A
    /// neighbour can sit in a much worse local minimum than the new task's (on the
    /// 4-DoF arm some targets 3 cm apart differ by 2× in cost), and the nearest
    /// one then leads the solve there; the rollout cost sees that.
    pub fn screened_warm_start(&self, task: &Task, candidates: usize) -> Option<Vec<f64>> {
        let problem = task.problem();
        let mut x = vec![0.0; (problem.horizon() + 1) * problem.nx()];
        let mut best: Option<(f64, Vec<f64>)> = None;
        for (e, _) in self.k_nearest(task, candidates.max(1)) {
            let mut u = e.u.clone();
            if let Some(b) = problem.bounds() {
                u.chunks_mut(problem.nu()).for_each(|uk| b.clamp(uk));
            }
            let j = problem.rollout(&u, &mut x);
            if j.is_finite() && best.as_ref().is_none_or(|(jb, _)| j < *jb) {
                best = Some((j, u));
            }
        }
        best.map(|(_, u)| u)
    }
}
