//! A `wam-model` robot as an `ilqg` system: x = (q, q̇), u = joint torques,
//! ẋ = (q̇, FD(q, q̇, u)) with the forward dynamics of eq. 11 (friction of eq. 10
//! as configured in the model), discretised by the chosen integrator.

use std::sync::Arc;

use ilqg::faer::MatMut;
use ilqg::{
    ContinuousDynamics, ContinuousFiniteDiff, Discretized, Dynamics, FiniteDiffWorkspace,
    IntegratorWorkspace, Step, Substeps, SubstepsWorkspace, VectorField,
};
use serde::{Deserialize, Serialize};
use wam_model::{Data, ForwardDynamicsDerivatives, Model};

/// The continuous-time arm `ẋ = f(x, u) = (q̇, M⁻¹(u − C q̇ − g − b))` with the
/// analytic Jacobians of `wam-model`. Its velocity-implicit field (for
/// [`ilqg::ImplicitEuler`]) takes the friction of eq. 10 implicitly through its
/// `M ā + C q̇ + g + b(q̇ + h ā) = u` ([`wam_model::implicit_forward_dynamics`]).
#[derive(Clone, Debug)]
pub struct Arm {
    model: Arc<Model>,
}

impl Arm {
    /// The arm of `model`.
    pub fn new(model: Arc<Model>) -> Self {
        Self { model }
    }
    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// `xdot = (q̇, a)`, `fx`, `fu` from the derivatives in `ws.d`.
    fn write_jacobians(
        &self,
        ws: &ArmWorkspace,
        qd: &[f64],
        xdot: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        let n = self.model.nq();
        xdot[..n].copy_from_slice(qd);
        xdot[n..].copy_from_slice(&ws.d.qdd);
        for j in 0..n {
            for i in 0..n {
                fx[(i, j)] = 0.0;
                fx[(i, n + j)] = if i == j { 1.0 } else { 0.0 };
                fx[(n + i, j)] = ws.d.dqdd_dq[i + j * n];
                fx[(n + i, n + j)] = ws.d.dqdd_dqd[i + j * n];
                fu[(i, j)] = 0.0;
                fu[(n + i, j)] = ws.d.dqdd_du[i + j * n];
            }
        }
    }
}

/// Workspace of [`Arm`].
#[derive(Debug)]
pub struct ArmWorkspace {
    data: Data,
    d: ForwardDynamicsDerivatives,
    solves: SolveMemo,
}

/// The implicit accelerations ā of the latest calls, by their exact inputs
/// (x, u, h): the linearisation at the states of the accepted rollout finds
/// the rollout's solves here and skips its own Newton solve (the derivatives
/// are the same to the bit, `wam_model::implicit_derivatives_at_solution`).
/// Direct-mapped, a fixed number of slots, allocated once.
#[derive(Debug)]
struct SolveMemo {
    n: usize,
    /// Per slot: the key (x: 2n, u: n, h: 1) then ā (n).
    slots: Vec<f64>,
    /// Per slot: whether it holds an entry.
    used: Vec<bool>,
}

/// Slots of [`SolveMemo`]: well above the knots of the paper's horizon
/// (K = 800), so that most of a rollout's solves survive until the
/// linearisation.
const MEMO_SLOTS: usize = 1 << MEMO_BITS;
const MEMO_BITS: u32 = 12;

impl SolveMemo {
    fn new(n: usize) -> Self {
        Self {
            n,
            slots: vec![0.0; MEMO_SLOTS * (4 * n + 1)],
            used: vec![false; MEMO_SLOTS],
        }
    }
    /// Entries per slot: the key (3n + 1) and ā (n).
    fn stride(&self) -> usize {
        4 * self.n + 1
    }
    fn slot(x: &[f64], u: &[f64], h: f64) -> usize {
        // The inputs' bits folded by rotate-and-xor (one cycle each, unlike a
        // chain of multiplications), then spread by one Fibonacci
        // multiplication; the slot is the top bits. The key is compared
        // exactly, so a collision costs a solve, never a wrong ā.
        let mut acc: u64 = h.to_bits();
        for v in x.iter().chain(u) {
            acc = acc.rotate_left(7) ^ v.to_bits();
        }
        (acc.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - MEMO_BITS)) as usize
    }
    fn store(&mut self, x: &[f64], u: &[f64], h: f64, a: &[f64]) {
        let (i, w, n) = (Self::slot(x, u, h), self.stride(), self.n);
        let s = &mut self.slots[i * w..(i + 1) * w];
        s[..2 * n].copy_from_slice(x);
        s[2 * n..3 * n].copy_from_slice(u);
        s[3 * n] = h;
        s[3 * n + 1..].copy_from_slice(a);
        self.used[i] = true;
    }
    /// ā stored for exactly these inputs (bit for bit), if any.
    fn find(&self, x: &[f64], u: &[f64], h: f64) -> Option<&[f64]> {
        let (i, w, n) = (Self::slot(x, u, h), self.stride(), self.n);
        let s = &self.slots[i * w..(i + 1) * w];
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
        (self.used[i]
            && same(&s[..2 * n], x)
            && same(&s[2 * n..3 * n], u)
            && s[3 * n].to_bits() == h.to_bits())
        .then(|| &s[3 * n + 1..])
    }
}

impl VectorField for Arm {
    type Workspace = ArmWorkspace;
    fn nx(&self) -> usize {
        2 * self.model.nq()
    }
    fn nu(&self) -> usize {
        self.model.nq()
    }
    fn workspace(&self) -> ArmWorkspace {
        ArmWorkspace {
            data: Data::new(&self.model),
            d: ForwardDynamicsDerivatives::new(&self.model),
            solves: SolveMemo::new(self.model.nq()),
        }
    }
    fn is_second_order(&self) -> bool {
        true
    }
    fn derivative(&self, ws: &mut ArmWorkspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        xdot[..n].copy_from_slice(qd);
        wam_model::aba(&self.model, &mut ws.data, q, qd, u, &mut xdot[n..]);
    }
    fn implicit_derivative(
        &self,
        ws: &mut ArmWorkspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
    ) {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        xdot[..n].copy_from_slice(qd);
        wam_model::implicit_forward_dynamics(
            &self.model,
            &mut ws.data,
            q,
            qd,
            u,
            h,
            &mut xdot[n..],
        );
        ws.solves.store(x, u, h, &xdot[n..]);
    }
}

impl ContinuousDynamics for Arm {
    fn jacobians(
        &self,
        ws: &mut ArmWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        wam_model::forward_dynamics_derivatives(&self.model, &mut ws.data, q, qd, u, &mut ws.d);
        self.write_jacobians(ws, qd, xdot, fx, fu);
    }
    fn implicit_jacobians(
        &self,
        ws: &mut ArmWorkspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        let ArmWorkspace { data, d, solves } = ws;
        match solves.find(x, u, h) {
            Some(a) => {
                wam_model::implicit_derivatives_at_solution(&self.model, data, q, qd, u, h, a, d)
            }
            None => {
                wam_model::implicit_forward_dynamics_derivatives(&self.model, data, q, qd, u, h, d)
            }
        }
        self.write_jacobians(ws, qd, xdot, fx, fu);
    }
}

/// Time discretisation of the arm: `ilqg`'s [`ilqg::Scheme`] (`"euler"`,
/// `"semi-implicit-euler"`, `"rk4"`, `"implicit-euler"` in task files).
pub type Integrator = ilqg::Scheme;

/// Where the linearisation comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Derivatives {
    /// Analytic derivatives of `wam-model` (default).
    Analytic,
    /// Central finite differences of the forward dynamics (the paper's choice).
    FiniteDifference,
}

/// The discrete arm dynamics used by the solver: an [`Arm`] behind the chosen
/// integrator ([`ilqg::Discretized`]), with analytic or finite-difference
/// Jacobians, taking one or more integrator sub-steps per knot ([`Substeps`];
/// one is the paper's eq. 4).
#[derive(Clone, Debug)]
pub enum ArmDynamics {
    /// Analytic derivatives.
    Analytic(Substeps<Discretized<Arm>>),
    /// Central finite differences of the (implicit) vector field.
    FiniteDifference(Substeps<Discretized<ContinuousFiniteDiff<Arm>>>),
}

/// Workspace of [`ArmDynamics`].
#[derive(Debug)]
pub enum ArmDynamicsWorkspace {
    /// For [`ArmDynamics::Analytic`].
    Analytic(SubstepsWorkspace<IntegratorWorkspace<ArmWorkspace>>),
    /// For [`ArmDynamics::FiniteDifference`].
    FiniteDifference(SubstepsWorkspace<IntegratorWorkspace<FiniteDiffWorkspace<ArmWorkspace>>>),
}

impl ArmDynamics {
    /// The arm of `model` with knot period `dt`, integrated in `substeps`
    /// steps of `dt / substeps` per knot (≥ 1; 1 is the paper's single step).
    pub fn new(
        model: Arc<Model>,
        integrator: Integrator,
        derivatives: Derivatives,
        dt: f64,
        substeps: usize,
    ) -> Self {
        let system = Arm::new(model);
        let h = dt / substeps as f64; // exact for one sub-step
        match derivatives {
            Derivatives::Analytic => Self::Analytic(Substeps {
                inner: Discretized {
                    system,
                    scheme: integrator,
                    dt: h,
                },
                substeps,
            }),
            Derivatives::FiniteDifference => Self::FiniteDifference(Substeps {
                inner: Discretized {
                    system: ContinuousFiniteDiff::new(system),
                    scheme: integrator,
                    dt: h,
                },
                substeps,
            }),
        }
    }

    /// The knot period (s): the sub-step times the number of sub-steps.
    pub fn dt(&self) -> f64 {
        let (h, m) = match self {
            Self::Analytic(d) => (d.inner.dt, d.substeps),
            Self::FiniteDifference(d) => (d.inner.dt, d.substeps),
        };
        h * m as f64
    }

    /// The integrator.
    pub fn integrator(&self) -> Integrator {
        match self {
            Self::Analytic(d) => d.inner.scheme,
            Self::FiniteDifference(d) => d.inner.scheme,
        }
    }

    /// The robot model.
    pub fn model(&self) -> &Model {
        match self {
            Self::Analytic(d) => d.inner.system.model(),
            Self::FiniteDifference(d) => d.inner.system.inner.model(),
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $ws:ident, |$d:ident, $w:ident| $body:expr) => {
        match ($self, $ws) {
            (ArmDynamics::Analytic($d), ArmDynamicsWorkspace::Analytic($w)) => $body,
            (ArmDynamics::FiniteDifference($d), ArmDynamicsWorkspace::FiniteDifference($w)) => {
                $body
            }
            _ => unreachable!("workspace created by a different ArmDynamics variant"),
        }
    };
}

impl Step for ArmDynamics {
    type Workspace = ArmDynamicsWorkspace;
    fn nx(&self) -> usize {
        2 * self.model().nq()
    }
    fn nu(&self) -> usize {
        self.model().nq()
    }
    fn workspace(&self) -> ArmDynamicsWorkspace {
        match self {
            Self::Analytic(d) => ArmDynamicsWorkspace::Analytic(d.workspace()),
            Self::FiniteDifference(d) => ArmDynamicsWorkspace::FiniteDifference(d.workspace()),
        }
    }
    fn step(
        &self,
        ws: &mut ArmDynamicsWorkspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
    ) {
        dispatch!(self, ws, |d, w| d.step(w, k, x, u, x_next))
    }
}

impl Dynamics for ArmDynamics {
    fn linearize(
        &self,
        ws: &mut ArmDynamicsWorkspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        dispatch!(self, ws, |d, w| d.linearize(w, k, x, u, x_next, fx, fu))
    }
    fn second_order_structure(&self) -> Option<ilqg::SecondOrderStructure> {
        match self {
            Self::Analytic(d) => d.second_order_structure(),
            Self::FiniteDifference(d) => d.second_order_structure(),
        }
    }
    fn linearize_second_order(
        &self,
        ws: &mut ArmDynamicsWorkspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        g: MatMut<'_, f64>,
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        dispatch!(self, ws, |d, w| d
            .linearize_second_order(w, k, x, u, x_next, g, fx, fu))
    }
}
