//! `ofc.Mpc`: model-predictive OFC for a control loop of the user's own, the
//! reach (and its receding hold) re-planned from the measured state, with the
//! GIL released during every re-plan.

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;

use crate::{err, PyPolicy, PyTask};

/// Model-predictive OFC (issue #14): the reach re-planned from the measured
/// state while the arm moves, warm-started from the previous plan, for a
/// control loop of the user's own (MuJoCo, a real robot…).
///
/// `Mpc(task, plan, knot_spacing=None, iterations=None, max_knots=None,
/// hold_s=0.0)` (None: the task's `[mpc]`, whose defaults are 1, 1 and 80);
/// each control tick call `step(t, x)` with the time since the reach started
/// (s) and the measured state x = (q, q̇): on a re-plan tick (every
/// `knot_spacing` control steps, on the coarse grid while more than
/// `max_knots` knots remain; with `hold_s` > 0 every tick of the hold after
/// the reach, the receding hold of `[mpc] hold_knots`) it re-plans first, inside the call, with the GIL released, and then
/// returns u = clamp(ū + L (x − x̄)) of the newest plan. Its compute time is
/// the caller's: `last_solve_s` says how long the last re-plan took.
#[pyclass(name = "Mpc", module = "ofc", unsendable)]
pub(crate) struct PyMpc {
    mpc: ofc_costs::ReachMpc,
    plan: ilqg::AffinePolicy,
    offline: ilqg::AffinePolicy,
    dt: f64,
    last_solve_s: f64,
    replans: usize,
}

#[pymethods]
impl PyMpc {
    #[new]
    #[pyo3(signature = (task, plan, knot_spacing = None, iterations = None, max_knots = None, hold_s = 0.0))]
    fn new(
        py: Python<'_>,
        task: &PyTask,
        plan: &PyPolicy,
        knot_spacing: Option<usize>,
        iterations: Option<usize>,
        max_knots: Option<usize>,
        hold_s: f64,
    ) -> PyResult<Self> {
        if !(hold_s.is_finite() && (0.0..=plant_sim::MAX_HOLD_S).contains(&hold_s)) {
            return Err(err(format!(
                "Mpc: hold_s = {hold_s} must be between 0 and {} s",
                plant_sim::MAX_HOLD_S
            )));
        }
        // The plan must be the task's: every field that defines the robot,
        // the start, the target and the grid (as `ofc simulate --task`).
        experiments::check_against(&plan.pf, "Mpc: the plan", &task.task, "the task")
            .map_err(err)?;
        let offline = plan.pf.policy.clone();
        let mut settings = task.task.config.mpc.clone();
        if let Some(m) = knot_spacing {
            settings.knot_spacing = m;
        }
        if let Some(i) = iterations {
            settings.iterations = i;
        }
        if let Some(c) = max_knots {
            settings.max_knots = c;
        }
        // The receding hold re-plans into the plan's ticks after the reach:
        // without `hold_s` there are none (`step` past the reach then applies
        // the last knot's law), and no hold is prepared.
        let hold_ticks = (hold_s / task.task.dt).round() as usize;
        if hold_ticks == 0 {
            settings.hold_knots = 0;
        }
        let t = &task.task;
        let off = &offline;
        let mpc = py
            .detach(|| ofc_costs::ReachMpc::new(t, off, settings))
            .map_err(err)?;
        let offline = ofc_costs::with_hold(&offline, hold_ticks);
        Ok(Self {
            mpc,
            plan: offline.clone(),
            offline,
            dt: task.task.dt,
            last_solve_s: 0.0,
            replans: 0,
        })
    }

    /// The torques for the measured state `x` at time `t` (s) since the reach
    /// started; re-plans first on a re-plan tick. Past the end of the reach
    /// (and of `hold_s`) it holds the last knot's law.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.plan.nu();
        if !t.is_finite() {
            return Err(err(format!("Mpc.step: t = {t} must be finite")));
        }
        let x = crate::vector_of(x, "Mpc.step: x (2n entries: q, then q̇)", 2 * n)?;
        let kk = self.plan.horizon();
        let k = ((t / self.dt).round().max(0.0) as usize).min(kk - 1);
        let (mpc, plan) = (&mut self.mpc, &mut self.plan);
        let (done, w) = py.detach(|| {
            let start = std::time::Instant::now();
            let done = mpc.replan(k, &x, plan);
            (done, start.elapsed().as_secs_f64())
        });
        if done {
            self.last_solve_s = w;
            self.replans += 1;
        }
        let mut u = vec![0.0; n];
        self.plan.control(k, &x, &mut u);
        Ok(Array1::from(u).into_pyarray(py))
    }

    /// Back to the plan given at construction, for another reach.
    fn reset(&mut self) {
        self.mpc.reset();
        self.plan = self.offline.clone();
        self.last_solve_s = 0.0;
        self.replans = 0;
    }

    /// Seconds of the last re-plan.
    #[getter]
    fn last_solve_s(&self) -> f64 {
        self.last_solve_s
    }

    /// Re-plans since construction or `reset`.
    #[getter]
    fn replans(&self) -> usize {
        self.replans
    }
}
