//! What a task is for besides its target, measured on one executed trial:
//! each via point's distance (and velocity) at its knot, a hit's tool velocity at T, a
//! throw's landing from the release state, and the smallest obstacle
//! clearance over the reach (`ofc simulate --task`, `ofc mpc`, the report's
//! "Beyond reaching" sections).

use ofc_costs::Task;
use plant_sim::Episode;

/// One trial's task measures (empty for a plain reach).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TaskMeasures {
    /// |r(q_k) − r_via| at each via point's knot (mm).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub via_errors_mm: Vec<f64>,
    /// The angle of R_viaᵀ R(q_k) at each via point given as a pose (rad;
    /// `None` for a position).
    #[serde(skip_serializing_if = "none_per_via")]
    pub via_orientation_errors_rad: Vec<Option<f64>>,
    /// The tool velocity at each via point given a velocity, and its error
    /// (`None` for the others).
    #[serde(skip_serializing_if = "none_per_via")]
    pub via_hits: Vec<Option<ofc_costs::HitError>>,
    /// A hit's tool velocity at T and its error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hit: Option<ofc_costs::HitError>,
    /// A throw's release state and where the object lands from it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub throw: Option<ofc_costs::ThrowError>,
    /// The smallest clearance over the trial's reach (its tick counted from
    /// the reach's start).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clearance: Option<ofc_costs::Clearance>,
}

impl TaskMeasures {
    /// Whether nothing was measured (a plain reach, or not measured yet).
    pub fn is_empty(&self) -> bool {
        self.via_errors_mm.is_empty()
            && self.hit.is_none()
            && self.throw.is_none()
            && self.clearance.is_none()
    }

    /// The hit: at T (`[target] velocity`), else at the first via point given
    /// a velocity.
    pub fn the_hit(&self) -> Option<ofc_costs::HitError> {
        self.hit
            .or_else(|| self.via_hits.iter().flatten().next().copied())
    }

    /// The measures of `task` on the executed trial `ep` (its reach from
    /// `reach_start` to `reach_end`, the task's knots 0..=K).
    pub fn of(task: &Task, ep: &Episode) -> Self {
        let n = task.nq();
        let at = |k: usize| ep.state(ep.reach_start + k);
        Self {
            via_errors_mm: task.via_errors_mm(|k| &at(k)[..n]),
            via_orientation_errors_rad: task.via_orientation_errors_rad(|k| &at(k)[..n]),
            via_hits: task.via_hit_errors(at),
            hit: task.hit_error(ep.state(ep.reach_end)),
            throw: task.throw().and_then(|th| task.throw_error(at(th.knot))),
            clearance: task.clearance(|k| &at(k)[..n], 0..=ep.reach_end - ep.reach_start),
        }
    }
}

/// No via point has the measure (a pose's angle, a velocity's error): the
/// JSON then leaves the key out.
pub fn none_per_via<V, T: AsRef<[Option<V>]>>(e: &T) -> bool {
    e.as_ref().iter().all(Option::is_none)
}

/// Whether `task` asks for a tool velocity: at T or at a via point.
pub fn hits(task: &Task) -> bool {
    task.config.target.velocity.is_some() || task.via_points.iter().any(|v| v.velocity.is_some())
}

/// Whether `task` has anything to measure besides its target.
pub fn has_measures(task: &Task) -> bool {
    !task.via_points.is_empty() || hits(task) || task.throw().is_some() || task.collisions.is_some()
}
