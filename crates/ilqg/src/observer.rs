//! Per-iteration progress: a typed record handed to an observer that may stop
//! the solve; a table printer and a recorder ship with the crate.

use std::io::Write;

/// What happened in one iteration (one backward pass and its line search).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IterStats {
    /// Iteration number within the current start, from 1: a `best-of-both` solve
    /// numbers its second start from 1 again (`Solution::iterations` counts both).
    pub iteration: usize,
    /// Cost after the iteration (unchanged if the step was rejected).
    pub cost: f64,
    /// Cost reduction the local LQ model predicted for the step taken (or for α = 1
    /// if rejected).
    pub expected_reduction: f64,
    /// Actual cost reduction (0 if rejected).
    pub actual_reduction: f64,
    /// Accepted step length α (0 if rejected).
    pub step: f64,
    /// Forward passes (line-search trials) this iteration.
    pub line_search_trials: usize,
    /// Regularisation μ used in the backward pass.
    pub mu: f64,
    /// Size of the feedforward step, mean_k max_i |k_ki| / (1 + max_i |u_ki|).
    pub feedforward_norm: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Seconds spent linearising dynamics and cost (0 if reused).
    pub linearize_s: f64,
    /// Seconds in the backward pass (all attempts).
    pub backward_s: f64,
    /// Seconds in the forward passes.
    pub forward_s: f64,
    /// The first-order optimality residuals of the nominal this iteration
    /// started from (`None` where they were not computed).
    pub kkt: Option<KktResiduals>,
}

/// The first-order optimality (KKT) residuals of a nominal trajectory.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KktResiduals {
    /// Stationarity: max_k ‖u_k − clamp(u_k − ∇_{u_k} L)‖∞, the projected
    /// gradient of the Lagrangian (the objective without constraints) with
    /// respect to the controls, in the cost's units per control unit.
    pub stationarity: f64,
    /// The size of the gradient terms that cancel at stationarity,
    /// max_k max(‖ℓ_u,k‖∞, ‖f_u,kᵀ p_{k+1}‖∞): `stationarity / scale` is the
    /// relative residual the default stopping rule tests.
    pub scale: f64,
    /// Primal feasibility: the largest constraint violation max(0, c), in the
    /// constraints' units (0 without constraints).
    pub feasibility: f64,
    /// Complementarity: max_i |min(λ_i, −c_i)| over the constraints (0
    /// without constraints).
    pub complementarity: f64,
}

/// An observer's verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Go on.
    Continue,
    /// Stop now (status `StoppedByObserver`).
    Stop,
}

/// Receives every iteration's [`IterStats`].
pub trait Observer {
    /// Called after each iteration.
    fn observe(&mut self, stats: &IterStats) -> Control;
}

/// No observer.
impl Observer for () {
    fn observe(&mut self, _: &IterStats) -> Control {
        Control::Continue
    }
}

/// Two observers in turn (a recorder and a printer, say): both hear every
/// iteration, and the solve stops if either says so.
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn observe(&mut self, stats: &IterStats) -> Control {
        let (a, b) = (self.0.observe(stats), self.1.observe(stats));
        if a == Control::Stop || b == Control::Stop {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}

impl<F: FnMut(&IterStats) -> Control> Observer for F {
    fn observe(&mut self, stats: &IterStats) -> Control {
        self(stats)
    }
}

/// Prints one table row per iteration (to stderr by default).
#[derive(Debug)]
pub struct TablePrinter<W: Write> {
    out: W,
    header_done: bool,
}

impl TablePrinter<std::io::Stderr> {
    /// A printer to standard error.
    pub fn stderr() -> Self {
        Self::new(std::io::stderr())
    }
}

impl<W: Write> TablePrinter<W> {
    /// The columns, printed once above the table.
    pub const LEGEND: &'static str = "# iter: iteration; cost: J after it; expected / actual: the cost reduction the local \
model predicted for the step taken / that it achieved; step: the line search's α (0: rejected); ls: its \
trials; mu: the regularisation; |k|: the feedforward step, mean over knots of max |k|/(1 + max |u|); \
ms: the iteration's time; stat: the nominal's stationarity residual relative to its scale \
(KktResiduals); viol: its largest constraint violation";

    /// A printer to `out`.
    pub fn new(out: W) -> Self {
        Self {
            out,
            header_done: false,
        }
    }
}

impl<W: Write> Observer for TablePrinter<W> {
    fn observe(&mut self, s: &IterStats) -> Control {
        if !self.header_done {
            let _ = writeln!(self.out, "{}", TablePrinter::<W>::LEGEND);
            let _ = writeln!(
                self.out,
                "{:>5} {:>16} {:>11} {:>11} {:>8} {:>3} {:>9} {:>10} {:>8} {:>9} {:>9}",
                "iter",
                "cost",
                "expected",
                "actual",
                "step",
                "ls",
                "mu",
                "|k|",
                "ms",
                "stat",
                "viol"
            );
            self.header_done = true;
        }
        let (stat, viol) = match s.kkt {
            Some(r) => (
                format!("{:.2e}", r.stationarity / r.scale.max(f64::MIN_POSITIVE)),
                format!("{:.2e}", r.feasibility),
            ),
            None => ("–".into(), "–".into()),
        };
        let _ = writeln!(
            self.out,
            "{:>5} {:>16.10e} {:>11.3e} {:>11.3e} {:>8.4} {:>3} {:>9.2e} {:>10.3e} {:>8.2} {:>9} {:>9}",
            s.iteration,
            s.cost,
            s.expected_reduction,
            s.actual_reduction,
            s.step,
            s.line_search_trials,
            s.mu,
            s.feedforward_norm,
            1e3 * (s.linearize_s + s.backward_s + s.forward_s),
            stat,
            viol
        );
        Control::Continue
    }
}

/// Keeps every iteration's record.
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    /// The records, in order.
    pub iterations: Vec<IterStats>,
}

impl Observer for Recorder {
    fn observe(&mut self, s: &IterStats) -> Control {
        self.iterations.push(*s);
        Control::Continue
    }
}

/// When a solve first had a plan as good as its last, to tolerances
/// ([`Recorder::time_to_quality`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimeToQuality {
    /// The iteration after which it held (1-based, over the whole record).
    pub iterations: usize,
    /// The solver's seconds until then (linearisation, backward and forward
    /// passes of those iterations).
    pub seconds: f64,
}

impl Recorder {
    /// The first iteration after which the nominal's cost is within `rel`
    /// of the last recorded cost and its largest constraint violation within
    /// `feasibility` (the violation of the nominal an iteration leaves is the
    /// next record's [`KktResiduals::feasibility`]; `final_violation` that of
    /// the last), and the time spent until then. `None` if no iteration
    /// qualifies (an empty record, or a last plan outside `feasibility`).
    pub fn time_to_quality(
        &self,
        rel: f64,
        feasibility: f64,
        final_violation: f64,
    ) -> Option<TimeToQuality> {
        let last = self.iterations.last()?.cost;
        let mut seconds = 0.0;
        for (i, s) in self.iterations.iter().enumerate() {
            seconds += s.linearize_s + s.backward_s + s.forward_s;
            let violation = match self.iterations.get(i + 1) {
                Some(next) => next.kkt.map_or(0.0, |k| k.feasibility),
                None => final_violation,
            };
            if (s.cost - last).abs() <= rel * last.abs() && violation <= feasibility {
                return Some(TimeToQuality {
                    iterations: i + 1,
                    seconds,
                });
            }
        }
        None
    }
}
