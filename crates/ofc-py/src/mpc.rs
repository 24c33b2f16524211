//! `ofc.Mpc`: model-predictive OFC for a control loop of the user's own, over
//! the library's controller (`ofc_costs::MpcController`, its re-planner and
//! its `PlanSwitch` apart): `step` re-plans inside the call; `replan` on a
//! worker thread and `control` on the loop's run side by side, the GIL
//! released during every re-plan.

use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

use ilqg::AffinePolicy;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{err, PyPolicy, PyTask};

/// The re-planner and the buffer it writes a plan into.
struct Planner {
    mpc: ofc_costs::ReachMpc,
    spare: AffinePolicy,
}

/// The law the loop applies, the newest tick it was asked for, and what the
/// re-plans cost (kept here: reading them never waits for a re-plan).
struct Law {
    switch: ofc_costs::PlanSwitch,
    last_tick: usize,
    last_solve_s: f64,
    replans: usize,
}

/// Model-predictive OFC (issue #14): the reach re-planned from the measured
/// state while the arm moves, warm-started from the previous plan, for a
/// control loop of the user's own (MuJoCo, a real robot…).
///
/// `Mpc(task, plan, knot_spacing=None, iterations=None, max_knots=None,
/// hold_s=0.0)` (None: the task's `[mpc]`, whose defaults are 1, 1 and 80).
/// In one thread call `step(t, x)` each control tick with the time since the
/// reach started (s) and the measured state x = (q, q̇): on a re-plan tick
/// (every `knot_spacing` control steps, on the coarse grid while more than
/// `max_knots` knots remain; with `hold_s` > 0 every tick of the hold after
/// the reach) it re-plans first, with the GIL released, and returns
/// u = clamp(ū + L (x − x̄)) of the plan in force; a new plan applies from the
/// next tick. Beside the loop, call `replan(t, x)` on a worker thread with
/// the latest measurement and `control(t, x)` on the loop: a plan applies
/// from the tick after it is ready, and `control` never waits for a re-plan.
#[pyclass(name = "Mpc", module = "ofc", frozen)]
pub(crate) struct PyMpc {
    planner: Mutex<Planner>,
    law: Mutex<Law>,
    /// The plan before the reach (the offline plan and its hold).
    initial: AffinePolicy,
    dt: f64,
}

fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic inside a re-plan is a bug already reported; the plans stay
    // consistent (each write completes before `publish`).
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl PyMpc {
    fn tick(&self, t: f64, what: &str) -> PyResult<usize> {
        if !t.is_finite() {
            return Err(err(format!("Mpc.{what}: t = {t} must be finite")));
        }
        Ok((t / self.dt).round().max(0.0) as usize)
    }

    fn state(&self, x: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
        let n = self.initial.nu();
        crate::vector_of(x, &format!("Mpc.{what}: x (2n entries: q, then q̇)"), 2 * n)
    }

    /// Re-plans from `x` at `tick` into the planner's buffer and hands the
    /// plan to the law, applied from the tick after `tick` and after the
    /// newest one the loop has asked for. (GIL released by the caller.)
    fn replan_at(&self, tick: usize, x: &[f64]) -> bool {
        let mut p = locked(&self.planner);
        let Planner { mpc, spare, .. } = &mut *p;
        let start = Instant::now();
        let done = mpc.replan(tick, x, spare);
        let w = start.elapsed().as_secs_f64();
        if done {
            let mut law = locked(&self.law);
            law.last_solve_s = w;
            law.replans += 1;
            law.switch.next_mut().copy_from(&p.spare);
            let from = tick.max(law.last_tick) + 1;
            law.switch.publish(from);
        }
        done
    }

    fn control_at(&self, tick: usize, x: &[f64]) -> Vec<f64> {
        let mut law = locked(&self.law);
        law.last_tick = law.last_tick.max(tick);
        let mut u = vec![0.0; self.initial.nu()];
        law.switch.control(tick, x, &mut u);
        u
    }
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
        ofc_costs::check_against(&plan.pf, "Mpc: the plan", &task.task, "the task").map_err(err)?;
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
        // without `hold_s` there are none (past the reach the last knot's
        // law), and no hold is prepared.
        let hold_ticks = (hold_s / task.task.dt).round() as usize;
        let (t, offline) = (&task.task, &plan.pf.policy);
        let controller = py
            .detach(|| ofc_costs::MpcController::new(t, offline, settings, hold_ticks))
            .map_err(err)?;
        let initial = controller.plan().clone();
        let (mpc, switch) = controller.into_parts();
        Ok(Self {
            planner: Mutex::new(Planner {
                mpc,
                spare: initial.clone(),
            }),
            law: Mutex::new(Law {
                switch,
                last_tick: 0,
                last_solve_s: 0.0,
                replans: 0,
            }),
            initial,
            dt: task.task.dt,
        })
    }

    /// The torques for the measured state `x` at time `t` (s) since the reach
    /// started; on a re-plan tick (with no plan pending) it re-plans first,
    /// and that plan applies from the next tick. Past the end of the reach
    /// (and of `hold_s`) the last knot's law.
    fn step<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tick = self.tick(t, "step")?;
        let x = self.state(x, "step")?;
        let u = py.detach(|| {
            let pending = {
                let mut law = locked(&self.law);
                law.switch.advance(tick);
                law.switch.pending().is_some()
            };
            if !pending {
                self.replan_at(tick, &x);
            }
            self.control_at(tick, &x)
        });
        Ok(Array1::from(u).into_pyarray(py))
    }

    /// Re-plans from the state `x` measured at time `t` (s since the reach
    /// started), for a worker thread beside the loop: the GIL is released,
    /// and the plan applies from the tick after both `t`'s and the newest
    /// `control` call's. False when `t` is not a re-plan tick, the reach (and
    /// hold) is over, or the solve failed (the previous plan stays).
    fn replan(&self, py: Python<'_>, t: f64, x: &Bound<'_, PyAny>) -> PyResult<bool> {
        let tick = self.tick(t, "replan")?;
        let x = self.state(x, "replan")?;
        Ok(py.detach(|| self.replan_at(tick, &x)))
    }

    /// u = clamp(ū + L (x − x̄)) at time `t` of the newest plan due, without
    /// re-planning (never waits for a re-plan in progress).
    fn control<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let tick = self.tick(t, "control")?;
        let x = self.state(x, "control")?;
        let u = py.detach(|| self.control_at(tick, &x));
        Ok(Array1::from(u).into_pyarray(py))
    }

    /// The plan in force: `x` ((H+1) × 2n), `u` (H × n), `gains`
    /// (H × n × 2n) on the control grid from the reach's start, and
    /// `from_tick`, the tick from which it applies; `pending_from`, the tick
    /// a newer plan waits for (None: none).
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let law = locked(&self.law);
        let p = law.switch.plan();
        let d = PyDict::new(py);
        d.set_item("x", crate::policy::x_array(py, p))?;
        d.set_item("u", crate::policy::u_array(py, p))?;
        d.set_item("gains", crate::policy::gains_array(py, p))?;
        d.set_item("from_tick", law.switch.plan_from())?;
        d.set_item("pending_from", law.switch.pending().map(|(_, t)| t))?;
        Ok(d)
    }

    /// Back to the plan given at construction, for another reach.
    fn reset(&self, py: Python<'_>) {
        py.detach(|| {
            let mut p = locked(&self.planner);
            p.mpc.reset();
            p.spare.copy_from(&self.initial);
            let mut law = locked(&self.law);
            law.switch.reset(&self.initial);
            law.last_tick = 0;
            law.last_solve_s = 0.0;
            law.replans = 0;
        });
    }

    /// Seconds of the last re-plan.
    #[getter]
    fn last_solve_s(&self) -> f64 {
        locked(&self.law).last_solve_s
    }

    /// Re-plans since construction or `reset`.
    #[getter]
    fn replans(&self) -> usize {
        locked(&self.law).replans
    }
}
