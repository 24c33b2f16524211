//! `import ofc`: the Python package of ofc-rs (PyO3), NumPy arrays in and out.
//!
//! The Rust crates do the work; this file only converts at the boundary (one
//! copy into a NumPy array per result field) and releases the GIL around
//! solves, simulations and re-plans. Every error of ours becomes `ofc.Error`,
//! a subclass of `ValueError`, with the same message as the `ofc` command.

use std::path::{Path, PathBuf};

mod batch;
mod mpc;
mod pickle;
mod policy;
use mpc::PyMpc;
use policy::{gains_array, u_array, x_array, PyPolicy};

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

create_exception!(
    ofc,
    Error,
    PyValueError,
    "An error of ofc: a bad task, model, policy or plant, with the message of the `ofc` command."
);

fn err(e: impl std::fmt::Display) -> PyErr {
    Error::new_err(e.to_string())
}

/// A vector of float64 from any array-like argument: a contiguous float64
/// array (no conversion), or a list, a tuple, a NumPy array of another real
/// dtype or a non-contiguous one (converted through `numpy.asarray`). Anything
/// else, another number of dimensions, or a value that is not finite is an
/// `ofc.Error` naming `name`.
pub(crate) fn vector(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let v = match obj.extract::<PyReadonlyArray1<'_, f64>>() {
        Ok(a) if a.as_slice().is_ok() => a.as_slice().expect("contiguous").to_vec(),
        _ => {
            let np = obj.py().import("numpy")?;
            let a = np
                .call_method1("asarray", (obj, "float64"))
                .map_err(|e| err(format!("{name}: not an array of numbers ({e})")))?;
            let ndim: usize = a.getattr("ndim")?.extract()?;
            if ndim != 1 {
                let shape = a.getattr("shape")?.str()?.to_string();
                return Err(err(format!(
                    "{name}: a 1-D array of numbers, got shape {shape}"
                )));
            }
            a.call_method0("tolist")?.extract()?
        }
    };
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(err(format!("{name}: contains {x}")));
    }
    Ok(v)
}

/// [`vector`] of exactly `len` entries.
pub(crate) fn vector_of(obj: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let v = vector(obj, name)?;
    if v.len() != len {
        return Err(err(format!(
            "{name}: expected {len} entries, got {}",
            v.len()
        )));
    }
    Ok(v)
}

/// A Python value (dict, list, str, int, float, bool) as a TOML value.
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::map::Map::new();
        for (k, item) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| err(format!("{key}: keys must be strings")))?;
            let path = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            t.insert(k, to_toml(&item, &path)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = vec![];
        for (i, item) in v.try_iter()?.enumerate() {
            a.push(to_toml(&item?, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(a));
    }
    // NumPy arrays and scalars: through their list / float form.
    if v.hasattr("tolist")? {
        return to_toml(&v.call_method0("tolist")?, key);
    }
    Err(err(format!(
        "{key}: {} is not a TOML value (dict, list, str, int, float or bool)",
        v.get_type().name()?
    )))
}

/// A reaching task: robot, start, target, horizon, weights, limits and solver
/// choices, validated exactly as `ofc solve` validates a task file.
///
/// `Task(config, base_dir=None)` takes the task file's contents as a dict
/// (relative paths, e.g. the URDF, resolve against `base_dir`, default the
/// current directory); `Task.from_toml(path)` reads a task file.
#[pyclass(name = "Task", module = "ofc", frozen)]
pub(crate) struct PyTask {
    pub(crate) task: ofc_costs::Task,
}

#[pymethods]
impl PyTask {
    #[new]
    #[pyo3(signature = (config, base_dir = None))]
    fn new(config: &Bound<'_, PyDict>, base_dir: Option<PathBuf>) -> PyResult<Self> {
        let value = to_toml(config.as_any(), "")?;
        let text = toml::to_string(&value).map_err(err)?;
        let dir = base_dir.unwrap_or_else(|| PathBuf::from("."));
        let task = ofc_costs::Task::from_toml_str(&text, &dir).map_err(err)?;
        Ok(Self { task })
    }

    /// Reads and validates a task file (paths inside are relative to it).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        let task = ofc_costs::Task::from_toml_file(&path).map_err(err)?;
        Ok(Self { task })
    }

    /// Joints n (the state has 2n entries: q, then q̇).
    #[getter]
    fn dof(&self) -> usize {
        self.task.nq()
    }

    /// Control steps K.
    #[getter]
    fn steps(&self) -> usize {
        self.task.steps
    }

    /// The control period dt = T/K (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.task.dt
    }

    /// The start posture q0 (rad).
    #[getter]
    fn q0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.task.q0.clone()).into_pyarray(py)
    }

    /// The initial state x0 = (q0, 0).
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.task.x0()).into_pyarray(py)
    }

    /// The target position of the tool (m, base frame).
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.task.target_position.to_vec()).into_pyarray(py)
    }

    /// The joint names, in state order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.task.model.joint_names()
    }

    /// Solves the task (iLQG; with `[limits] mode = "hard"` the
    /// augmented-Lagrangian solver) from its configured initial guess, with
    /// the GIL released. `verbose=True` prints the iteration table to
    /// standard error, as `ofc solve` does. Returns a `Result`.
    ///
    /// `library=` an `ofc.Library` warm-starts the solve from the entry of
    /// its `candidates` nearest whose rollout costs least here (the result's
    /// `warm_start` names it); a library built for another arm, horizon or
    /// time step is an `ofc.Error` naming the difference.
    #[pyo3(signature = (verbose = false, library = None, candidates = 8))]
    fn solve(
        &self,
        py: Python<'_>,
        verbose: bool,
        library: Option<&batch::PyLibrary>,
        candidates: usize,
    ) -> PyResult<PyResult_> {
        let task = &self.task;
        let (guess, warm_start) = match library {
            Some(lib) => {
                let w = lib.warm_start(task, candidates)?;
                (Some(w.u), Some(w.index))
            }
            // A cold start: with the task's coarse stage, if it has one.
            None => (None, None),
        };
        let (r, stats) = py.detach(|| {
            if verbose {
                let mut both = (ilqg::Recorder::default(), ilqg::TablePrinter::stderr());
                let r = task.solve_with(guess.as_deref(), &mut both);
                (r, both.0.iterations)
            } else {
                let mut rec = ilqg::Recorder::default();
                let r = task.solve_with(guess.as_deref(), &mut rec);
                (r, rec.iterations)
            }
        });
        Ok(PyResult_::new(task, &r, stats, warm_start))
    }

    /// This task with its target moved to `target` (m; a pose target keeps
    /// its orientation), validated again.
    fn with_target(&self, target: &Bound<'_, PyAny>) -> PyResult<Self> {
        let t = vector_of(target, "with_target: target", 3)?;
        let task = ofc_costs::retarget(&self.task, [t[0], t[1], t[2]]).map_err(err)?;
        Ok(Self { task })
    }

    /// Pickles as its configuration and the URDF's text: a worker process
    /// rebuilds it without reading the URDF from disk.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        batch::reduce_task(py, &self.task)
    }

    fn __repr__(&self) -> String {
        format!(
            "Task(dof={}, steps={}, dt={}, target={:?})",
            self.task.nq(),
            self.task.steps,
            self.task.dt,
            self.task.target_position
        )
    }
}

/// The result of `Task.solve()`: the nominal trajectory, the time-varying
/// feedback gains of u = ū + L (x − x̄) (paper eq. 7-8), how the solve ended,
/// and the policy to run.
#[pyclass(name = "Result", module = "ofc", frozen)]
pub(crate) struct PyResult_ {
    pub(crate) summary: batch::ResultSummary,
    pub(crate) policy: ofc_policy::PolicyFile,
}

impl PyResult_ {
    /// The result of a solve of `task`, with the entry of a library it
    /// started from, if any.
    pub(crate) fn new(
        task: &ofc_costs::Task,
        r: &ofc_costs::ReachResult,
        stats: Vec<ilqg::IterStats>,
        warm_start: Option<usize>,
    ) -> Self {
        let s = &r.solution;
        Self {
            summary: batch::ResultSummary {
                cost: s.cost,
                status: format!("{:?}", s.status),
                converged: s.status.is_converged(),
                iterations: s.iterations,
                solve_s: s.timings.total_s,
                error_mm: r.error_mm,
                limit_violation: (r.max_position_violation, r.max_velocity_violation),
                issues: r.issues.iter().map(|i| i.to_string()).collect(),
                warm_start,
                stats,
                via_errors_mm: r.via_errors_mm.clone(),
                via_orientation_errors_rad: r.via_orientation_errors_rad.clone(),
                landing_error_mm: r.throw.map(|t| t.error_mm),
                clearance_mm: r.clearance.map(|c| c.smallest_mm),
                coarse: r.coarse,
            },
            policy: ofc_costs::policy_file(task, &r.policy),
        }
    }
}

#[pymethods]
impl PyResult_ {
    /// The library entry the solve started from (`solve(library=…)`), or None.
    #[getter]
    fn warm_start(&self) -> Option<usize> {
        self.summary.warm_start
    }

    /// Pickles compactly: the scalars and the policy's header as JSON, x̄, ū
    /// and L as raw little-endian float64.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        batch::reduce_result(py, self)
    }

    /// x̄: (K+1) × 2n, rows (q, q̇).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        x_array(py, &self.policy.policy)
    }

    /// ū: K × n (N m).
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        u_array(py, &self.policy.policy)
    }

    /// L: K × n × 2n.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        gains_array(py, &self.policy.policy)
    }

    /// The final cost J.
    #[getter]
    fn cost(&self) -> f64 {
        self.summary.cost
    }

    /// How the solve ended: "Converged", "IterationLimit", "TimeLimit",
    /// "LineSearchFailed", "Diverged", "ConstraintViolation"…
    #[getter]
    fn status(&self) -> String {
        self.summary.status.clone()
    }

    /// Whether the solve converged.
    #[getter]
    fn converged(&self) -> bool {
        self.summary.converged
    }

    /// Iterations (backward passes) performed.
    #[getter]
    fn iterations(&self) -> usize {
        self.summary.iterations
    }

    /// The solve's own wall time (s), as `ofc solve` reports it.
    #[getter]
    fn solve_s(&self) -> f64 {
        self.summary.solve_s
    }

    /// |r(q̄_K) − r_target| of the plan (mm).
    #[getter]
    fn error_mm(&self) -> f64 {
        self.summary.error_mm
    }

    /// |r(q̄_k) − r_via| at each `[[via]]` point's knot (mm).
    #[getter]
    fn via_errors_mm(&self) -> Vec<f64> {
        self.summary.via_errors_mm.clone()
    }

    /// The angle of R_viaᵀ R(q̄_k) at each `[[via]]` point's knot (rad), None
    /// for a point given as a position (a `pose` gives an orientation).
    #[getter]
    fn via_orientation_errors_rad(&self) -> Vec<Option<f64>> {
        self.summary.via_orientation_errors_rad.clone()
    }

    /// For a `[throw]`: how far the planned flight lands from `landing` (mm;
    /// inf if it never comes down to the landing plane), else None.
    #[getter]
    fn landing_error_mm(&self) -> Option<f64> {
        self.summary.landing_error_mm
    }

    /// With `[[obstacle]]`s: the smallest clearance between the arm's
    /// collision spheres and the obstacles along x̄ (mm), else None.
    #[getter]
    fn clearance_mm(&self) -> Option<f64> {
        self.summary.clearance_mm
    }

    /// The coarse first stage of a cold solve (`[solver] coarse_steps`, on by
    /// default for hard limits), else None: a dict with `steps` (K_c),
    /// `iterations` (at K_c, not counted in `iterations`), `time_s` (counted
    /// in `solve_s`) and `converged`.
    #[getter]
    fn coarse<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = self.summary.coarse else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("steps", c.steps)?;
        d.set_item("iterations", c.iterations)?;
        d.set_item("time_s", c.time_s)?;
        d.set_item("converged", c.converged)?;
        Ok(Some(d))
    }

    /// The largest joint-angle (rad) and velocity (rad/s) limit violation along x̄.
    #[getter]
    fn limit_violation(&self) -> (f64, f64) {
        self.summary.limit_violation
    }

    /// What makes this plan unfit to run (empty when nothing does).
    #[getter]
    fn issues(&self) -> Vec<String> {
        self.summary.issues.clone()
    }

    /// Per iteration: a dict with iteration, cost, expected_reduction,
    /// actual_reduction, step, line_search_trials, mu, feedforward_norm,
    /// accepted, the seconds of linearize, backward and forward, and the KKT
    /// residuals of the nominal it started from (stationarity,
    /// stationarity_scale, feasibility, complementarity; None where not
    /// computed).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.summary
            .stats
            .iter()
            .map(|s| {
                let d = PyDict::new(py);
                d.set_item("iteration", s.iteration)?;
                d.set_item("cost", s.cost)?;
                d.set_item("expected_reduction", s.expected_reduction)?;
                d.set_item("actual_reduction", s.actual_reduction)?;
                d.set_item("step", s.step)?;
                d.set_item("line_search_trials", s.line_search_trials)?;
                d.set_item("mu", s.mu)?;
                d.set_item("feedforward_norm", s.feedforward_norm)?;
                d.set_item("accepted", s.accepted)?;
                d.set_item("linearize_s", s.linearize_s)?;
                d.set_item("backward_s", s.backward_s)?;
                d.set_item("forward_s", s.forward_s)?;
                d.set_item("stationarity", s.kkt.map(|k| k.stationarity))?;
                d.set_item("stationarity_scale", s.kkt.map(|k| k.scale))?;
                d.set_item("feasibility", s.kkt.map(|k| k.feasibility))?;
                d.set_item("complementarity", s.kkt.map(|k| k.complementarity))?;
                Ok(d)
            })
            .collect()
    }

    /// The policy file of this plan (`ofc-policy/2`), as `ofc solve -o` writes it.
    #[getter]
    fn policy(&self) -> PyPolicy {
        PyPolicy::new(self.policy.clone())
    }

    fn __repr__(&self) -> String {
        format!(
            "Result(status={}, iterations={}, cost={}, error_mm={:.3})",
            self.summary.status, self.summary.iterations, self.summary.cost, self.summary.error_mm
        )
    }
}

/// A plant configuration: None (the default plant), a path to a plant TOML
/// file, or a dict of its keys.
fn plant_config(plant: Option<&Bound<'_, PyAny>>) -> PyResult<plant_sim::PlantConfig> {
    let Some(p) = plant else {
        return Ok(plant_sim::PlantConfig::default());
    };
    let c: plant_sim::PlantConfig = if let Ok(d) = p.cast::<PyDict>() {
        let text = toml::to_string(&to_toml(d.as_any(), "plant")?).map_err(err)?;
        ofc_costs::parse_toml(&text, "<plant dict>").map_err(err)?
    } else {
        let path: PathBuf = p
            .extract()
            .map_err(|_| err("plant: a path to a plant TOML file, a dict, or None"))?;
        ofc_costs::read_toml(&path).map_err(err)?
    };
    c.validate().map_err(err)?;
    Ok(c)
}

/// The most trials `simulate` runs in one call (as `ofc simulate --trials`).
const MAX_TRIALS: usize = plant_sim::MAX_TRIALS;

/// Runs `policy` on the simulated plant (hold, reach, hold; 500 Hz by
/// default) for `trials` seeded trials, with the GIL released, as
/// `ofc simulate` does. `plant` is None (the default plant), a path to a plant
/// TOML file or a dict of its keys. Returns one dict per trial: seed,
/// error_mm, energy, and t (S), x (S × 2n), u (S × n) for the S samples of
/// the episode, the reach from sample `reach_start` to `reach_end`.
#[pyfunction]
#[pyo3(signature = (policy, plant = None, trials = 1, seed = 1))]
fn simulate<'py>(
    py: Python<'py>,
    policy: &PyPolicy,
    plant: Option<&Bound<'py, PyAny>>,
    trials: usize,
    seed: u64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    if !(1..=MAX_TRIALS).contains(&trials) {
        return Err(err(format!(
            "trials: {trials} must be between 1 and {MAX_TRIALS}"
        )));
    }
    let pf = &policy.pf;
    let model = ofc_costs::planning_model(pf, "<policy>").map_err(err)?;
    let plant = plant_config(plant)?.at_period(pf.meta.dt).map_err(err)?;
    plant.validate_for(pf.meta.joint_names.len()).map_err(err)?;
    let affine = &policy.pf.policy;
    let q0 = pf.q0().to_vec();
    let episodes = py.detach(|| {
        (0..trials)
            .map(|i| {
                let s = seed.wrapping_add(i as u64);
                let c = &mut plant_sim::OfcController { policy: affine };
                (
                    s,
                    plant_sim::run_trial(&model, &plant, s, c, &q0, pf.horizon()),
                )
            })
            .collect::<Vec<_>>()
    });
    episodes
        .into_iter()
        .map(|(s, ep)| episode_dict(py, s, &ep, pf.meta.target_position))
        .collect()
}

fn episode_dict<'py>(
    py: Python<'py>,
    seed: u64,
    ep: &plant_sim::Episode,
    target: [f64; 3],
) -> PyResult<Bound<'py, PyDict>> {
    let n = ep.n;
    let samples = ep.x.len() / (2 * n);
    let d = PyDict::new(py);
    d.set_item("seed", seed)?;
    d.set_item("error_mm", ep.final_error_mm(target))?;
    d.set_item("energy", ep.energy())?;
    d.set_item("reach_start", ep.reach_start)?;
    d.set_item("reach_end", ep.reach_end)?;
    let t: Vec<f64> = (0..samples).map(|s| s as f64 * ep.dt).collect();
    d.set_item("t", Array1::from(t).into_pyarray(py))?;
    d.set_item(
        "x",
        Array2::from_shape_vec((samples, 2 * n), ep.x.clone())
            .map_err(err)?
            .into_pyarray(py),
    )?;
    let su = ep.u_applied.len() / n;
    d.set_item(
        "u",
        Array2::from_shape_vec((su, n), ep.u_applied.clone())
            .map_err(err)?
            .into_pyarray(py),
    )?;
    Ok(d)
}

/// The model check of a URDF arm, as `ofc check-model` prints it: joints,
/// limits, masses, the tool's reach, and whether the chain loads.
#[pyfunction]
#[pyo3(signature = (urdf, tip = "tool", q0 = None))]
fn check_model(urdf: PathBuf, tip: &str, q0: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
    let q0 = match q0 {
        Some(q) => vector(q, "check_model: q0")?,
        None => vec![],
    };
    ofc_costs::check_model(Path::new(&urdf), tip, &q0, &[]).map_err(err)
}

/// Optimal feedback control (iLQG) for robot arms, after Mitrovic et al.,
/// ICRA 2010: `Task`, `Result`, `Policy`, `simulate`, `Mpc`, `check_model`.
#[pymodule]
fn ofc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add_class::<PyTask>()?;
    m.add_class::<PyResult_>()?;
    m.add_class::<PyPolicy>()?;
    m.add_class::<PyMpc>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(check_model, m)?)?;
    batch::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
