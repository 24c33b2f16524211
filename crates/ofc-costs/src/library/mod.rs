//! An initialisation library (paper Sec. IV-C): earlier solutions keyed by task
//! (start posture and target), found again by nearest-neighbour search and used
//! as the initial control sequence of a new solve; kept on disk in the
//! `ofc-library/1` file ([`file`], docs/library-format.md).

use serde::{Deserialize, Serialize};

use crate::task::Task;

mod build;
mod file;
mod fingerprint;

pub use build::{build_library, retarget, solve_entry, BuildProgress, EntrySolve, LibraryBuild};
pub use file::{LibraryError, LIBRARY_FORMAT, MAX_LIBRARY_BYTES, MAX_LIBRARY_ENTRIES};
pub use fingerprint::LibraryFingerprint;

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
    /// The cost of the plan on its own task (J of the solve; with hard
    /// limits the cost without the constraints' terms).
    pub cost: f64,
    /// The iterations its solve took (0 when inserted without a solve).
    pub iterations: usize,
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
    /// What the entries fit: set by the first insert, and every later insert
    /// must match it.
    pub fingerprint: Option<LibraryFingerprint>,
}

/// A warm start found in a library: which entry, how far its key is from
/// the task's, and its controls (clamped into the task's torque limits).
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStart {
    /// The entry's index in [`InitLibrary::entries`].
    pub index: usize,
    /// The distance between the keys (rad, and m × `target_scale`).
    pub distance: f64,
    /// The cost of the controls' rollout on the new task.
    pub rollout_cost: f64,
    /// ū (K·n).
    pub u: Vec<f64>,
}

fn key(task: &Task) -> Vec<f64> {
    let mut k = task.q0.clone();
    k.extend_from_slice(&task.target_position);
    k
}

impl InitLibrary {
    /// An empty library for tasks like `task` (its fingerprint).
    pub fn for_task(task: &Task) -> Self {
        Self {
            fingerprint: Some(LibraryFingerprint::of(task)),
            ..Self::default()
        }
    }

    /// Stores the controls `u` (K·n) that solved `task`, with the cost of
    /// their rollout; returns the entry's index.
    pub fn insert(&mut self, task: &Task, u: &[f64]) -> Result<usize, LibraryError> {
        let cost = task
            .problem()
            .rollout(u, &mut vec![0.0; (task.steps + 1) * 2 * task.nq()]);
        self.insert_solved(task, u, cost, 0)
    }

    /// Stores the plan `r` of a solve of `task` ([`Self::insert_solved`]).
    pub fn insert_result(
        &mut self,
        task: &Task,
        r: &crate::ReachResult,
    ) -> Result<usize, LibraryError> {
        let s = &r.solution;
        self.insert_solved(task, s.u_nominal(), s.cost, s.iterations)
    }

    /// Stores the plan of a solve of `task`: its controls `u` (K·n), its
    /// cost and the iterations it took; returns the entry's index. A task
    /// the library does not fit ([`LibraryFingerprint::refusals`]), controls
    /// of the wrong length or a value that is not finite are refused.
    pub fn insert_solved(
        &mut self,
        task: &Task,
        u: &[f64],
        cost: f64,
        iterations: usize,
    ) -> Result<usize, LibraryError> {
        let fp = LibraryFingerprint::of(task);
        match &self.fingerprint {
            Some(own) => {
                let refusals = own.refusals(&fp);
                if !refusals.is_empty() {
                    return Err(LibraryError::Mismatch {
                        name: "the library".into(),
                        differences: refusals.join("; "),
                    });
                }
            }
            None => self.fingerprint = Some(fp),
        }
        if u.len() != task.steps * task.nq() {
            return Err(LibraryError::Format {
                name: "the library".into(),
                message: format!(
                    "an entry of {} controls, where K·n = {}",
                    u.len(),
                    task.steps * task.nq()
                ),
            });
        }
        if let Some(x) = u.iter().chain([&cost]).find(|x| !x.is_finite()) {
            return Err(LibraryError::Format {
                name: "the library".into(),
                message: format!("an entry with the value {x}"),
            });
        }
        self.entries.push(LibraryEntry {
            key: key(task),
            steps: task.steps,
            dt: task.dt,
            u: u.to_vec(),
            cost,
            iterations,
        });
        Ok(self.entries.len() - 1)
    }

    /// Refuses a task the entries do not fit, naming each difference
    /// (`name` names the library in the message); `Ok(true)` when it fits
    /// but was built for other weights, limits or solver settings.
    pub fn check_fits(&self, task: &Task, name: &str) -> Result<bool, LibraryError> {
        let Some(own) = &self.fingerprint else {
            return Ok(false);
        };
        let fp = LibraryFingerprint::of(task);
        let refusals = own.refusals(&fp);
        if refusals.is_empty() {
            Ok(own.other_costs(&fp))
        } else {
            Err(LibraryError::Mismatch {
                name: name.into(),
                differences: refusals.join("; "),
            })
        }
    }

    /// Adds the entries of `other` (a library built elsewhere, for the
    /// same tasks: [`LibraryFingerprint::refusals`] must find nothing).
    pub fn merge(&mut self, other: InitLibrary) -> Result<(), LibraryError> {
        match (&self.fingerprint, &other.fingerprint) {
            (Some(a), Some(b)) => {
                let refusals = a.refusals(b);
                if !refusals.is_empty() {
                    return Err(LibraryError::Mismatch {
                        name: "the merged library".into(),
                        differences: refusals.join("; "),
                    });
                }
            }
            (None, Some(_)) => self.fingerprint = other.fingerprint.clone(),
            _ => {}
        }
        self.entries.extend(other.entries);
        Ok(())
    }

    /// The nearest stored solution with the same K, dt and joint count, and its distance.
    pub fn nearest(&self, task: &Task) -> Option<(&LibraryEntry, f64)> {
        self.k_nearest(task, 1).into_iter().next()
    }

    /// The `k` nearest stored solutions with the same K, dt and joint count, with
    /// their distances, nearest first.
    pub fn k_nearest(&self, task: &Task, k: usize) -> Vec<(&LibraryEntry, f64)> {
        self.k_nearest_indices(task, k)
            .into_iter()
            .map(|(i, d)| (&self.entries[i], d))
            .collect()
    }

    fn k_nearest_indices(&self, task: &Task, k: usize) -> Vec<(usize, f64)> {
        let key = key(task);
        let n = task.nq();
        let s = if self.target_scale > 0.0 {
            self.target_scale
        } else {
            1.0
        };
        let mut found: Vec<(usize, f64)> = self
            .entries
            .iter()
            .enumerate()
            .filter(|(_, e)| {
                e.steps == task.steps && (e.dt - task.dt).abs() < 1e-12 && e.key.len() == key.len()
            })
            .map(|(i, e)| {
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
                (i, d.sqrt())
            })
            .collect();
        found.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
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
        self.screened(task, candidates).map(|w| w.u)
    }

    /// [`Self::screened_warm_start`], with the entry it chose.
    pub fn screened(&self, task: &Task, candidates: usize) -> Option<WarmStart> {
        let problem = task.problem();
        let mut x = vec![0.0; (problem.horizon() + 1) * problem.nx()];
        let mut best: Option<WarmStart> = None;
        for (index, distance) in self.k_nearest_indices(task, candidates.max(1)) {
            let mut u = self.entries[index].u.clone();
            if let Some(b) = problem.bounds() {
                u.chunks_mut(problem.nu()).for_each(|uk| b.clamp(uk));
            }
            let j = problem.rollout(&u, &mut x);
            if j.is_finite() && best.as_ref().is_none_or(|w| j < w.rollout_cost) {
                best = Some(WarmStart {
                    index,
                    distance,
                    rollout_cost: j,
                    u,
                });
            }
        }
        best
    }
}
