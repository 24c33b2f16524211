//! A `wam-model` robot as an `ilqg` system: x = (q, q̇), u = joint torques,
//! ẋ = (q̇, FD(q, q̇, u)) with the forward dynamics of eq. 11 (friction of eq. 10
//! as configured in the model), discretised by the chosen integrator.

use std::sync::Arc;

use ilqg::faer::MatMut;
use ilqg::{
    ContinuousDynamics, ContinuousFiniteDiff, Dynamics, Euler, FiniteDiffWorkspace,
    IntegratorWorkspace, Rk4, SemiImplicitEuler, Substeps, SubstepsWorkspace,
};
use serde::{Deserialize, Serialize};
use wam_model::{Data, ForwardDynamicsDerivatives, Model};

/// The continuous-time arm `ẋ = f(x, u) = (q̇, M⁻¹(u − C q̇ − g − b))` with the
/// analytic Jacobians of `wam-model`.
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
}

/// Workspace of [`Arm`].
pub struct ArmWorkspace {
    data: Data,
    d: ForwardDynamicsDerivatives,
}

impl ContinuousDynamics for Arm {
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
    fn jacobians(
        &self,
        ws: &mut ArmWorkspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        let n = self.model.nq();
        let (q, qd) = x.split_at(n);
        wam_model::forward_dynamics_derivatives(&self.model, &mut ws.data, q, qd, u, &mut ws.d);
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

/// Time discretisation of the arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Explicit Euler, the paper's choice (eq. 4).
    Euler,
    /// Semi-implicit Euler, Crocoddyl's (for side-by-side comparisons).
    SemiImplicitEuler,
    /// Fourth-order Runge–Kutta.
    Rk4,
}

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
/// integrator, with analytic or finite-difference Jacobians, taking one or more
/// integrator sub-steps per knot ([`Substeps`]; one is the paper's eq. 4).
#[derive(Clone, Debug)]
pub enum ArmDynamics {
    /// Explicit Euler, analytic.
    Euler(Substeps<Euler<Arm>>),
    /// Semi-implicit Euler, analytic.
    SemiImplicitEuler(Substeps<SemiImplicitEuler<Arm>>),
    /// RK4, analytic.
    Rk4(Substeps<Rk4<Arm>>),
    /// Explicit Euler, finite differences.
    EulerFd(Substeps<Euler<ContinuousFiniteDiff<Arm>>>),
    /// Semi-implicit Euler, finite differences.
    SemiImplicitEulerFd(Substeps<SemiImplicitEuler<ContinuousFiniteDiff<Arm>>>),
    /// RK4, finite differences.
    Rk4Fd(Substeps<Rk4<ContinuousFiniteDiff<Arm>>>),
}

/// Workspace of [`ArmDynamics`].
pub enum ArmDynamicsWorkspace {
    /// For the analytic variants.
    Analytic(SubstepsWorkspace<IntegratorWorkspace<ArmWorkspace>>),
    /// For the finite-difference variants.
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
        match (integrator, derivatives) {
            (Integrator::Euler, Derivatives::Analytic) => Self::Euler(Substeps {
                inner: Euler { system, dt: h },
                substeps,
            }),
            (Integrator::SemiImplicitEuler, Derivatives::Analytic) => {
                Self::SemiImplicitEuler(Substeps {
                    inner: SemiImplicitEuler { system, dt: h },
                    substeps,
                })
            }
            (Integrator::Rk4, Derivatives::Analytic) => Self::Rk4(Substeps {
                inner: Rk4 { system, dt: h },
                substeps,
            }),
            (Integrator::Euler, Derivatives::FiniteDifference) => Self::EulerFd(Substeps {
                inner: Euler {
                    system: ContinuousFiniteDiff::new(system),
                    dt: h,
                },
                substeps,
            }),
            (Integrator::SemiImplicitEuler, Derivatives::FiniteDifference) => {
                Self::SemiImplicitEulerFd(Substeps {
                    inner: SemiImplicitEuler {
                        system: ContinuousFiniteDiff::new(system),
                        dt: h,
                    },
                    substeps,
                })
            }
            (Integrator::Rk4, Derivatives::FiniteDifference) => Self::Rk4Fd(Substeps {
                inner: Rk4 {
                    system: ContinuousFiniteDiff::new(system),
                    dt: h,
                },
                substeps,
            }),
        }
    }

    /// The knot period (s): the sub-step times the number of sub-steps.
    pub fn dt(&self) -> f64 {
        let (h, m) = match self {
            Self::Euler(d) => (d.inner.dt, d.substeps),
            Self::SemiImplicitEuler(d) => (d.inner.dt, d.substeps),
            Self::Rk4(d) => (d.inner.dt, d.substeps),
            Self::EulerFd(d) => (d.inner.dt, d.substeps),
            Self::SemiImplicitEulerFd(d) => (d.inner.dt, d.substeps),
            Self::Rk4Fd(d) => (d.inner.dt, d.substeps),
        };
        h * m as f64
    }

    /// The robot model.
    pub fn model(&self) -> &Model {
        match self {
            Self::Euler(d) => d.inner.system.model(),
            Self::SemiImplicitEuler(d) => d.inner.system.model(),
            Self::Rk4(d) => d.inner.system.model(),
            Self::EulerFd(d) => d.inner.system.inner.model(),
            Self::SemiImplicitEulerFd(d) => d.inner.system.inner.model(),
            Self::Rk4Fd(d) => d.inner.system.inner.model(),
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $ws:ident, |$d:ident, $w:ident| $body:expr) => {
        match ($self, $ws) {
            (ArmDynamics::Euler($d), ArmDynamicsWorkspace::Analytic($w)) => $body,
            (ArmDynamics::SemiImplicitEuler($d), ArmDynamicsWorkspace::Analytic($w)) => $body,
            (ArmDynamics::Rk4($d), ArmDynamicsWorkspace::Analytic($w)) => $body,
            (ArmDynamics::EulerFd($d), ArmDynamicsWorkspace::FiniteDifference($w)) => $body,
            (ArmDynamics::SemiImplicitEulerFd($d), ArmDynamicsWorkspace::FiniteDifference($w)) => {
                $body
            }
            (ArmDynamics::Rk4Fd($d), ArmDynamicsWorkspace::FiniteDifference($w)) => $body,
            _ => unreachable!("workspace created by a different ArmDynamics variant"),
        }
    };
}

impl Dynamics for ArmDynamics {
    type Workspace = ArmDynamicsWorkspace;
    fn nx(&self) -> usize {
        2 * self.model().nq()
    }
    fn nu(&self) -> usize {
        self.model().nq()
    }
    fn workspace(&self) -> ArmDynamicsWorkspace {
        match self {
            Self::Euler(d) => ArmDynamicsWorkspace::Analytic(d.workspace()),
            Self::SemiImplicitEuler(d) => ArmDynamicsWorkspace::Analytic(d.workspace()),
            Self::Rk4(d) => ArmDynamicsWorkspace::Analytic(d.workspace()),
            Self::EulerFd(d) => ArmDynamicsWorkspace::FiniteDifference(d.workspace()),
            Self::SemiImplicitEulerFd(d) => ArmDynamicsWorkspace::FiniteDifference(d.workspace()),
            Self::Rk4Fd(d) => ArmDynamicsWorkspace::FiniteDifference(d.workspace()),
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
            Self::Euler(d) => d.second_order_structure(),
            Self::SemiImplicitEuler(d) => d.second_order_structure(),
            Self::Rk4(d) => d.second_order_structure(),
            Self::EulerFd(d) => d.second_order_structure(),
            Self::SemiImplicitEulerFd(d) => d.second_order_structure(),
            Self::Rk4Fd(d) => d.second_order_structure(),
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
