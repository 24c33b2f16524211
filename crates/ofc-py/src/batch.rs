//! Many plans at once (issue #27): tasks and results that pickle compactly,
//! `ofc.solve_many` over any `concurrent.futures.Executor` (a local process
//! pool by default, or a Dask client's `get_executor()`), a failed solve
//! returned as an `ofc.Failure` beside the others, and `ofc.Library`, the
//! initialisation library of Sec. IV-C, built locally or on a cluster, saved
//! and loaded (`ofc-library/1`, docs/library-format.md).

use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};

use crate::{err, PyResult_, PyTask};

use crate::pickle::{_result_from_state, _task_from_state};
pub(crate) use crate::pickle::{reduce_result, reduce_task, ResultSummary};

/// One target of a local library build done, on standard error.
fn progress_line(k: usize, n: usize, t: [f64; 3], s: &ofc_costs::EntrySolve, elapsed: f64) {
    let what = match s {
        Ok((_, cost, its, secs)) => format!("cost {cost:.5}, {its} iterations, {secs:.2} s"),
        Err(why) => format!("skipped: {why}"),
    };
    let left = elapsed / k as f64 * (n - k) as f64;
    eprintln!(
        "[{k}/{n}] target ({:.3}, {:.3}, {:.3}): {what}; {left:.0} s left",
        t[0], t[1], t[2]
    );
}

/// A solve of a batch that gave no `Result`: the task was invalid, or its
/// worker raised or died. `status` is "Error" and `converged` False, as a
/// `Result`'s would be, so that a batch's outcomes read alike.
#[pyclass(name = "Failure", module = "ofc", frozen)]
struct PyFailure {
    /// The task's position in the batch.
    #[pyo3(get)]
    index: usize,
    /// What went wrong (the exception's type and message).
    #[pyo3(get)]
    message: String,
}

#[pymethods]
impl PyFailure {
    #[new]
    fn new(index: usize, message: String) -> Self {
        Self { index, message }
    }

    /// Always "Error".
    #[getter]
    fn status(&self) -> &'static str {
        "Error"
    }

    /// Always False.
    #[getter]
    fn converged(&self) -> bool {
        false
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let me = slf.get();
        (slf.get_type(), (me.index, me.message.clone())).into_pyobject(slf.py())
    }

    fn __repr__(&self) -> String {
        format!("Failure(index={}, message={:?})", self.index, self.message)
    }
}

/// What a worker runs: one task's solve, from its configured start.
#[pyfunction]
fn _solve_task(py: Python<'_>, task: &PyTask) -> PyResult<PyResult_> {
    task.solve(py, false, None, 8)
}

/// The batch's tasks: `ofc.Task`s, or dicts of a task file's contents
/// (validated here; an invalid one becomes a `Failure`).
fn batch_tasks(tasks: &Bound<'_, PyAny>) -> PyResult<Vec<Result<Py<PyTask>, String>>> {
    let py = tasks.py();
    tasks
        .try_iter()?
        .map(|t| {
            let t = t?;
            if let Ok(task) = t.cast::<PyTask>() {
                return Ok(Ok(task.clone().unbind()));
            }
            if let Ok(d) = t.cast::<PyDict>() {
                return Ok(PyTask::new(d, None)
                    .map(|task| Py::new(py, task).expect("a new object"))
                    .map_err(|e| describe(py, &e)));
            }
            Ok(Err(format!(
                "not a task: {} (an ofc.Task or a dict of a task file's contents)",
                t.get_type().name()?
            )))
        })
        .collect()
}

/// Solves many tasks on `executor` (anything with the
/// `concurrent.futures.Executor` interface: by default a process pool over
/// the local cores, or a Dask `distributed.Client(...).get_executor()`), and
/// returns their outcomes in input order: a `Result` per solve, an
/// `ofc.Failure` for a task that was invalid or whose worker raised or died
/// (the batch goes on). `progress=True` prints a count to standard error as
/// solves finish.
#[pyfunction]
#[pyo3(signature = (tasks, executor = None, progress = true))]
fn solve_many<'py>(
    py: Python<'py>,
    tasks: &Bound<'py, PyAny>,
    executor: Option<Bound<'py, PyAny>>,
    progress: bool,
) -> PyResult<Vec<Py<PyAny>>> {
    let tasks = batch_tasks(tasks)?;
    let n = tasks.len();
    if n == 0 {
        return Ok(vec![]);
    }
    let futures_mod = py.import("concurrent.futures")?;
    let own = executor.is_none();
    let executor = match executor {
        Some(e) => e,
        None => {
            let cores: usize = py
                .import("os")?
                .call_method0("cpu_count")?
                .extract::<Option<usize>>()?
                .unwrap_or(1);
            futures_mod
                .getattr("ProcessPoolExecutor")?
                .call1((cores.clamp(1, n),))?
        }
    };
    let outcome = run_batch(py, &futures_mod, &executor, tasks, progress);
    if own {
        let kwargs = PyDict::new(py);
        kwargs.set_item("cancel_futures", true)?;
        executor.call_method("shutdown", (), Some(&kwargs))?;
    }
    outcome
}

fn run_batch<'py>(
    py: Python<'py>,
    futures_mod: &Bound<'py, PyModule>,
    executor: &Bound<'py, PyAny>,
    tasks: Vec<Result<Py<PyTask>, String>>,
    progress: bool,
) -> PyResult<Vec<Py<PyAny>>> {
    let n = tasks.len();
    let solve = py.import("ofc")?.getattr("_solve_task")?;
    let mut submitted: Vec<Result<Bound<'py, PyAny>, String>> = vec![];
    for t in tasks {
        submitted.push(match t {
            Ok(task) => match executor.call_method1("submit", (&solve, task)) {
                Ok(f) => Ok(f),
                Err(e) => Err(describe(py, &e)),
            },
            Err(why) => Err(why),
        });
    }
    let pending: Vec<&Bound<'py, PyAny>> =
        submitted.iter().filter_map(|s| s.as_ref().ok()).collect();
    let stderr = py.import("sys")?.getattr("stderr")?;
    let mut failed = submitted.iter().filter(|s| s.is_err()).count();
    let mut done = failed;
    let show = |done: usize, failed: usize, end: &str| -> PyResult<()> {
        if progress {
            stderr.call_method1(
                "write",
                (format!(
                    "\rofc.solve_many: {done}/{n} done, {failed} failed{end}"
                ),),
            )?;
            stderr.call_method0("flush")?;
        }
        Ok(())
    };
    show(done, failed, "")?;
    if !pending.is_empty() {
        for f in futures_mod
            .getattr("as_completed")?
            .call1((pending.clone(),))?
            .try_iter()?
        {
            let f = f?;
            done += 1;
            if f.call_method0("exception")?.is_truthy()? {
                failed += 1;
            }
            show(done, failed, "")?;
        }
    }
    show(done, failed, "\n")?;
    let failure = PyModule::import(py, "ofc")?.getattr("Failure")?;
    submitted
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let message = match s {
                Ok(f) => match f.call_method0("result") {
                    Ok(r) => return Ok(r.unbind()),
                    Err(e) => describe(py, &e),
                },
                Err(why) => why,
            };
            Ok(failure.call1((i, message))?.unbind())
        })
        .collect()
}

/// "module.Type: message" of a Python exception ("Type: message" for a
/// built-in one).
fn describe(py: Python<'_>, e: &PyErr) -> String {
    let t = e.get_type(py);
    let name = t
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "Exception".into());
    let module = t.module().map(|m| m.to_string()).unwrap_or_default();
    if module.is_empty() || module == "builtins" {
        format!("{name}: {}", e.value(py))
    } else {
        format!("{module}.{name}: {}", e.value(py))
    }
}

/// An initialisation library (paper Sec. IV-C): plans of one task at many
/// targets, the nearest of which warm-starts a new solve
/// (`task.solve(library=lib)`). Built with `Library.build(task, targets,
/// executor=None)` (locally on every core, or on any executor such as a Dask
/// cluster's, with the same entries), saved with `save`, read with `load`,
/// and merged with `merge` (libraries of the same task, e.g. built on
/// several machines).
#[pyclass(name = "Library", module = "ofc", frozen)]
pub(crate) struct PyLibrary {
    lib: ofc_costs::InitLibrary,
    skipped: Vec<([f64; 3], String)>,
}

impl PyLibrary {
    /// The screened warm start for `task`, or an `ofc.Error` if the library
    /// does not fit it or no entry gives a finite rollout.
    pub(crate) fn warm_start(
        &self,
        task: &ofc_costs::Task,
        candidates: usize,
    ) -> PyResult<ofc_costs::WarmStart> {
        self.lib.check_fits(task, "the library").map_err(err)?;
        self.lib
            .screened(task, candidates)
            .ok_or_else(|| err("library: no entry gives a finite rollout cost on this task"))
    }
}

/// Targets as a list of [x, y, z]: a NumPy array (N × 3) or any sequence of
/// 3-sequences.
fn targets_of(targets: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 3]>> {
    targets
        .try_iter()
        .map_err(|_| err("targets: an N × 3 array, or a sequence of [x, y, z] (m)"))?
        .enumerate()
        .map(|(i, t)| {
            let v = crate::vector_of(&t?, &format!("targets[{i}]"), 3)?;
            Ok([v[0], v[1], v[2]])
        })
        .collect()
}

#[pymethods]
impl PyLibrary {
    /// Solves `task` at every target (cold) and keeps the plans that reach
    /// their targets without an issue. `executor=None` solves on every local
    /// core (threads); an executor (`concurrent.futures`, Dask's) solves
    /// through `solve_many`. Either way the entries are the same, in the
    /// targets' order; `skipped` lists the targets without one.
    #[staticmethod]
    #[pyo3(signature = (task, targets, executor = None, progress = true))]
    fn build(
        py: Python<'_>,
        task: &PyTask,
        targets: &Bound<'_, PyAny>,
        executor: Option<Bound<'_, PyAny>>,
        progress: bool,
    ) -> PyResult<Self> {
        let targets = targets_of(targets)?;
        let task = &task.task;
        let Some(executor) = executor else {
            let b = py
                .detach(|| {
                    ofc_costs::build_library(task, &targets, 0, &|k, n, target, s, t| {
                        if progress {
                            progress_line(k, n, target, s, t)
                        }
                    })
                })
                .map_err(err)?;
            return Ok(Self {
                lib: b.library,
                skipped: b.skipped,
            });
        };
        let mut lib = ofc_costs::InitLibrary::for_task(task);
        let mut skipped = vec![];
        let mut tasks = vec![];
        for &t in &targets {
            match ofc_costs::retarget(task, t) {
                Ok(task) => tasks.push(Some(task)),
                Err(e) => {
                    skipped.push((t, e.to_string()));
                    tasks.push(None);
                }
            }
        }
        let batch = pyo3::types::PyList::empty(py);
        for t in tasks.iter().flatten() {
            batch.append(Py::new(py, PyTask { task: t.clone() })?)?;
        }
        let outcomes = solve_many(py, batch.as_any(), Some(executor), progress)?;
        let mut outcomes = outcomes.into_iter();
        for (&target, t) in targets.iter().zip(&tasks) {
            let Some(t) = t else { continue };
            let o = outcomes
                .next()
                .expect("one outcome per task")
                .into_bound(py);
            let Ok(r) = o.cast::<PyResult_>() else {
                let message: String = o.getattr("message")?.extract()?;
                skipped.push((target, message));
                continue;
            };
            let r = r.get();
            if let Some(issue) = r.summary.issues.first() {
                skipped.push((target, issue.clone()));
                continue;
            }
            let u = r.policy.policy.u_nominal();
            lib.insert_solved(t, u, r.summary.cost, r.summary.iterations)
                .map_err(err)?;
        }
        Ok(Self { lib, skipped })
    }

    /// Reads a library file (`ofc-library/1`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let lib = ofc_costs::InitLibrary::read(&path).map_err(err)?;
        Ok(Self {
            lib,
            skipped: vec![],
        })
    }

    /// Writes the library file, atomically. An existing file is kept (an
    /// `ofc.Error`) unless `force=True`.
    #[pyo3(signature = (path, force = false))]
    fn save(&self, path: PathBuf, force: bool) -> PyResult<()> {
        let bytes = self.lib.to_bytes().map_err(err)?;
        ofc_policy::write::write_new(&path, &bytes, force)
            .map_err(|e| err(e.to_string().replace("--force", "force=True")))
    }

    /// The library file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &self.lib.to_bytes().map_err(err)?))
    }

    /// A library from a file's bytes.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        let lib = ofc_costs::InitLibrary::from_bytes(data, "<bytes>").map_err(err)?;
        Ok(Self {
            lib,
            skipped: vec![],
        })
    }

    /// This library with the entries of `other` after its own (the same
    /// arm, horizon and time step, or an `ofc.Error` naming the difference).
    fn merge(&self, other: &PyLibrary) -> PyResult<Self> {
        let mut lib = self.lib.clone();
        lib.merge(other.lib.clone()).map_err(err)?;
        Ok(Self {
            lib,
            skipped: vec![],
        })
    }

    /// The entries' targets, N × 3 (m).
    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self
            .lib
            .fingerprint
            .as_ref()
            .map_or(0, |f| f.joint_names.len());
        let flat: Vec<f64> = self
            .lib
            .entries
            .iter()
            .flat_map(|e| e.key[n..].iter().copied())
            .collect();
        Ok(Array2::from_shape_vec((self.lib.entries.len(), 3), flat)
            .map_err(err)?
            .into_pyarray(py))
    }

    /// The iterations each entry's cold solve took.
    #[getter]
    fn iterations(&self) -> Vec<usize> {
        self.lib.entries.iter().map(|e| e.iterations).collect()
    }

    /// The targets of the build without an entry, with the reason.
    #[getter]
    fn skipped(&self) -> Vec<([f64; 3], String)> {
        self.skipped.clone()
    }

    fn __len__(&self) -> usize {
        self.lib.entries.len()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyLibrary>()
            .is_ok_and(|o| o.get().lib == self.lib)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let f = py.import("ofc")?.getattr("_library_from_bytes")?;
        (f, (self.to_bytes(py)?,)).into_pyobject(py)
    }

    fn __repr__(&self) -> String {
        let (k, dt) = self
            .lib
            .fingerprint
            .as_ref()
            .map_or((0, 0.0), |f| (f.steps, f.dt));
        format!(
            "Library(entries={}, steps={k}, dt={dt})",
            self.lib.entries.len()
        )
    }
}

/// Unpickles a `Library`.
#[pyfunction]
fn _library_from_bytes(data: &[u8]) -> PyResult<PyLibrary> {
    PyLibrary::from_bytes(data)
}

/// Adds this file's classes and functions to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyFailure>()?;
    m.add_class::<PyLibrary>()?;
    m.add_function(wrap_pyfunction!(solve_many, m)?)?;
    m.add_function(wrap_pyfunction!(_solve_task, m)?)?;
    m.add_function(wrap_pyfunction!(_task_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(_result_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(_library_from_bytes, m)?)?;
    Ok(())
}
