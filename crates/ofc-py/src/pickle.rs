//! Tasks and results that pickle compactly and exactly, for a batch's
//! workers: a task as its configuration and URDF text, a result as its
//! summary and policy metadata (JSON) and its law as raw float64.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};
use serde::{Deserialize, Serialize};

use crate::{err, PyResult_, PyTask};

/// What a `Result` reports besides its policy.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct ResultSummary {
    pub(crate) cost: f64,
    pub(crate) status: String,
    pub(crate) converged: bool,
    pub(crate) iterations: usize,
    pub(crate) solve_s: f64,
    pub(crate) error_mm: f64,
    pub(crate) limit_violation: (f64, f64),
    pub(crate) issues: Vec<String>,
    pub(crate) warm_start: Option<usize>,
    pub(crate) stats: Vec<ilqg::IterStats>,
    /// What the task is for besides its target: each via point's distance,
    /// a throw's landing error, the smallest obstacle clearance (mm).
    #[serde(default)]
    pub(crate) via_errors_mm: Vec<f64>,
    /// The angle of R_viaᵀ R(q̄_k) at each via point given as a pose (rad).
    #[serde(default)]
    pub(crate) via_orientation_errors_rad: Vec<Option<f64>>,
    #[serde(default)]
    pub(crate) landing_error_mm: Option<f64>,
    #[serde(default)]
    pub(crate) clearance_mm: Option<f64>,
    /// The coarse first stage of a cold solve (`[solver] coarse_steps`).
    #[serde(default)]
    pub(crate) coarse: Option<ofc_costs::CoarseStage>,
}

/// `Task.__reduce__`: its configuration (TOML), the URDF's path (for
/// messages) and the URDF's text.
pub(crate) fn reduce_task<'py>(
    py: Python<'py>,
    task: &ofc_costs::Task,
) -> PyResult<Bound<'py, PyTuple>> {
    let config = toml::to_string(&task.config).map_err(err)?;
    let f = py.import("ofc")?.getattr("_task_from_state")?;
    let args = (
        config,
        task.urdf_path.to_string_lossy().into_owned(),
        task.urdf_xml.to_string(),
    );
    (f, args).into_pyobject(py)
}

/// Unpickles a `Task` (validated again, as a task file is).
#[pyfunction]
pub(crate) fn _task_from_state(
    config: &str,
    urdf_path: PathBuf,
    urdf_xml: &str,
) -> PyResult<PyTask> {
    let config: ofc_costs::TaskConfig =
        ofc_costs::parse_toml(config, "<pickled task>").map_err(err)?;
    let task = ofc_costs::Task::from_parts(config, urdf_path, urdf_xml.into()).map_err(err)?;
    Ok(PyTask { task })
}

/// The pickled form of a `Result`: the summary and the policy file's
/// metadata and limits as JSON…
#[derive(Serialize, Deserialize)]
struct ResultHeader {
    summary: ResultSummary,
    meta: ofc_policy::PolicyMeta,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
}

/// `Result.__reduce__`: …and x̄, ū, L as little-endian float64 (a third of
/// their JSON size, and exact), in the law's own flat layout.
pub(crate) fn reduce_result<'py>(py: Python<'py>, r: &PyResult_) -> PyResult<Bound<'py, PyTuple>> {
    let p = &r.policy.policy;
    // ±∞ (no limit) as JSON: a large finite number would not be the same law.
    let finite = |v: &[f64]| v.iter().map(|x| x.clamp(f64::MIN, f64::MAX)).collect();
    let header = serde_json::to_string(&ResultHeader {
        summary: r.summary.clone(),
        meta: r.policy.meta.clone(),
        u_min: finite(p.u_min()),
        u_max: finite(p.u_max()),
    })
    .map_err(err)?;
    let values = p.x_nominal().iter().chain(p.u_nominal());
    let bytes: Vec<u8> = values
        .chain(p.feedback_gains())
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let f = py.import("ofc")?.getattr("_result_from_state")?;
    (f, (header, PyBytes::new(py, &bytes))).into_pyobject(py)
}

/// Unpickles a `Result` (its policy validated as a policy file is).
#[pyfunction]
pub(crate) fn _result_from_state(header: &str, arrays: &[u8]) -> PyResult<PyResult_> {
    let h: ResultHeader = serde_json::from_str(header).map_err(err)?;
    let n = h.meta.joint_names.len();
    let values: Vec<f64> = arrays
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    // 2n (K + 1) + K n + K n 2n values.
    let per_knot = 3 * n + 2 * n * n;
    let k = values.len().saturating_sub(2 * n) / per_knot.max(1);
    if n == 0 || !arrays.len().is_multiple_of(8) || 2 * n + k * per_knot != values.len() {
        return Err(err(format!(
            "a pickled Result: {} bytes of arrays do not fit {n} joints",
            arrays.len()
        )));
    }
    let (x, rest) = values.split_at(2 * n * (k + 1));
    let (u, l) = rest.split_at(k * n);
    let unbounded = |v: Vec<f64>, inf: f64| -> Vec<f64> {
        v.into_iter()
            .map(|x| {
                if x.abs() == f64::MAX {
                    inf.copysign(x)
                } else {
                    x
                }
            })
            .collect()
    };
    let policy = ilqg::AffinePolicy::from_flat(
        2 * n,
        n,
        x.to_vec(),
        u.to_vec(),
        l.to_vec(),
        unbounded(h.u_min, f64::INFINITY),
        unbounded(h.u_max, f64::INFINITY),
    )
    .map_err(err)?;
    let policy = ofc_policy::PolicyFile {
        meta: h.meta,
        policy,
    };
    policy.validate("<pickled Result>").map_err(err)?;
    Ok(PyResult_ {
        summary: h.summary,
        policy,
    })
}
