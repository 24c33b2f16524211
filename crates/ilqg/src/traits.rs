//! The capabilities a problem provides: discrete dynamics ([`Step`], and with
//! its linearisation [`Dynamics`]), or continuous ones ([`VectorField`], and
//! with its Jacobians [`ContinuousDynamics`]) behind an integrator, and a
//! [`Cost`].
//!
//! Layout: states are `&[f64]` of length `nx`, controls of length `nu`; matrices are
//! faer views with the documented shape. Every output must be overwritten
//! completely (callers do not zero them first).

use faer::MatMut;

/// Discrete-time dynamics `x_{k+1} = F_k(x_k, u_k)`, the step alone: all that
/// a rollout, a simulator or the finite-difference adapter
/// ([`crate::FiniteDiff`]) needs.
///
/// Implementations are immutable descriptions (`Sync`); whatever scratch space
/// they need lives in their [`Step::Workspace`], created once per thread.
pub trait Step: Sync {
    /// Scratch space for one thread.
    type Workspace: Send;
    /// State dimension nx.
    fn nx(&self) -> usize;
    /// Control dimension nu.
    fn nu(&self) -> usize;
    /// A fresh workspace.
    fn workspace(&self) -> Self::Workspace;
    /// Writes `x_next = F_k(x, u)`.
    fn step(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64], x_next: &mut [f64]);
}

/// Discrete-time dynamics with their linearisation: what the solver needs.
pub trait Dynamics: Step {
    /// Writes `x_next = F_k(x, u)`, `fx = ∂F/∂x` (nx × nx) and `fu = ∂F/∂u` (nx × nu).
    fn linearize(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    );
    /// The structure of the linearisation, if it has one. Default `None` (dense).
    fn second_order_structure(&self) -> Option<SecondOrderStructure> {
        None
    }
    /// With a [`SecondOrderStructure`]: writes `x_next` and `g` = G_k
    /// (n × (nx + nu)). The default calls [`Dynamics::linearize`] into the scratch
    /// matrices `fx`, `fu` and recovers G_k from their velocity rows; the Euler
    /// adapters write G_k directly. Only called when a structure is declared.
    #[allow(clippy::too_many_arguments)]
    fn linearize_second_order(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        mut g: MatMut<'_, f64>,
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        use faer::reborrow::{Reborrow, ReborrowMut};
        self.linearize(ws, k, x, u, x_next, fx.rb_mut(), fu.rb_mut());
        let c_v = self.second_order_structure().map_or(1.0, |s| s.c_v);
        structure_from_dense(fx.rb(), fu.rb(), c_v, g.rb_mut());
    }
}

/// G_k from the velocity rows of a dense `[f_x f_u]`: `(F_v − [0 I 0]) / c_v`.
pub(crate) fn structure_from_dense(
    fx: faer::MatRef<'_, f64>,
    fu: faer::MatRef<'_, f64>,
    c_v: f64,
    mut g: MatMut<'_, f64>,
) {
    let (nx, n) = (fx.nrows(), fx.nrows() / 2);
    for j in 0..nx {
        for i in 0..n {
            let id = if j == n + i { 1.0 } else { 0.0 };
            g[(i, j)] = (fx[(n + i, j)] - id) / c_v;
        }
    }
    for j in 0..fu.ncols() {
        for i in 0..n {
            g[(i, nx + j)] = fu[(n + i, j)] / c_v;
        }
    }
}

/// The shape of a second-order system's linearisation (x = (q, v), nx = 2n):
/// `[F_x F_u] = [S 0] + E G_k` with `S = [[I, h I], [0, I]]`, `E = [c_q I; c_v I]`
/// and a per-knot `G_k` (n × (nx + nu), the acceleration's Jacobian for the Euler
/// schemes). The solver then stores G_k only and forms `Zᵀ V' Z` in about 40 % of
/// the dense products. Explicit Euler: `h = c_v = dt, c_q = 0`; semi-implicit
/// and implicit Euler: `h = c_v = dt, c_q = dt²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SecondOrderStructure {
    /// Coupling of q' to v in S.
    pub h: f64,
    /// Scale of G_k in the position rows.
    pub c_q: f64,
    /// Scale of G_k in the velocity rows (non-zero).
    pub c_v: f64,
}

/// Continuous-time dynamics `ẋ = f(x, u)`, the vector field alone; turned into
/// a discrete [`Step`] by an integrator adapter ([`crate::Euler`],
/// [`crate::SemiImplicitEuler`], [`crate::Rk4`], [`crate::ImplicitEuler`],
/// or at run time [`crate::Discretized`]).
pub trait VectorField: Sync {
    /// Scratch space for one thread.
    type Workspace: Send;
    /// State dimension nx.
    fn nx(&self) -> usize;
    /// Control dimension nu.
    fn nu(&self) -> usize;
    /// A fresh workspace.
    fn workspace(&self) -> Self::Workspace;
    /// Writes `xdot = f(x, u)`.
    fn derivative(&self, ws: &mut Self::Workspace, x: &[f64], u: &[f64], xdot: &mut [f64]);
    /// True if `x = (q, v)` with `nx = 2 nq` and `ẋ = (v, a(x, u))` exactly: the
    /// Euler adapters then declare a [`SecondOrderStructure`]. Default false.
    fn is_second_order(&self) -> bool {
        false
    }
    /// For a second-order system: the *velocity-implicit* field of one step of
    /// length `h`, `xdot = (v, ā_h(x, u))`, where ā_h is the acceleration with
    /// the system's stiff velocity-dependent forces taken implicitly over the
    /// step. [`crate::ImplicitEuler`] then steps `v' = v + h ā_h`,
    /// `q' = q + h v'`.
    ///
    /// A mechanical system `M(q) v̇ = τ(x, u) − D(x) v` with a damping matrix D
    /// writes `(M + h D) ā_h = τ − D v`, so that `M (v' − v) = h (τ − D v')`:
    /// the damping is integrated implicitly and cannot destabilise the step
    /// however stiff it is. `ā_0` must be the continuous acceleration `a`.
    /// Default: nothing taken implicitly, `ā_h = a` ([`Self::derivative`]), so
    /// that [`crate::ImplicitEuler`] is the semi-implicit Euler step.
    fn implicit_derivative(
        &self,
        ws: &mut Self::Workspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
    ) {
        let _ = h;
        self.derivative(ws, x, u, xdot);
    }
}

/// Continuous-time dynamics with their Jacobians: what the integrators need to
/// linearise their steps.
pub trait ContinuousDynamics: VectorField {
    /// Writes `xdot = f(x, u)`, `fx = ∂f/∂x` (nx × nx) and `fu = ∂f/∂u` (nx × nu).
    fn jacobians(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    );
    /// [`VectorField::implicit_derivative`] and its Jacobians `fx`, `fu` (at
    /// fixed h). Must be consistent with it; the default, like it, takes
    /// nothing implicitly ([`Self::jacobians`]).
    #[allow(clippy::too_many_arguments)]
    fn implicit_jacobians(
        &self,
        ws: &mut Self::Workspace,
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        let _ = h;
        self.jacobians(ws, x, u, xdot, fx, fu);
    }
}

/// Output views of a running cost's derivatives at knot k (true first and second
/// derivatives, no ½ factors): `lx` (nx), `lu` (nu), `lxx` (nx × nx), `luu`
/// (nu × nu), `lux = ∂²ℓ/∂u∂x` (nu × nx).
#[derive(Debug)]
pub struct StageDerivatives<'a> {
    /// ∂ℓ/∂x.
    pub lx: &'a mut [f64],
    /// ∂ℓ/∂u.
    pub lu: &'a mut [f64],
    /// ∂²ℓ/∂x².
    pub lxx: MatMut<'a, f64>,
    /// ∂²ℓ/∂u².
    pub luu: MatMut<'a, f64>,
    /// ∂²ℓ/∂u∂x.
    pub lux: MatMut<'a, f64>,
}

/// The objective `J = Σ_{k=0}^{K−1} ℓ_k(x_k, u_k) + ℓ_K(x_K)`.
///
/// The running cost is the *discrete* stage cost: a continuous-time integrand
/// is multiplied by dt by the caller (ofc-costs does it once, in one place).
/// Gauss–Newton Hessians are fine (and usual); they must be symmetric.
pub trait Cost: Sync {
    /// Scratch space for one thread.
    type Workspace: Send;
    /// A fresh workspace.
    fn workspace(&self) -> Self::Workspace;
    /// ℓ_k(x, u).
    fn running(&self, ws: &mut Self::Workspace, k: usize, x: &[f64], u: &[f64]) -> f64;
    /// ℓ_k(x, u) and its derivatives (all outputs overwritten).
    fn running_derivatives(
        &self,
        ws: &mut Self::Workspace,
        k: usize,
        x: &[f64],
        u: &[f64],
        d: StageDerivatives<'_>,
    ) -> f64;
    /// ℓ_K(x).
    fn terminal(&self, ws: &mut Self::Workspace, x: &[f64]) -> f64;
    /// ℓ_K(x), `lx` (nx) and `lxx` (nx × nx) (overwritten).
    fn terminal_derivatives(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        lx: &mut [f64],
        lxx: MatMut<'_, f64>,
    ) -> f64;
    /// Whether every ℓ_k and ℓ_K is ≥ 0 everywhere. Then a trial rollout's partial
    /// sum only grows, and the line search abandons a trial as soon as that sum
    /// shows it will be rejected (the accepted steps, and so the solve, are the
    /// same). Default false; say true only if it holds for every input.
    fn is_nonnegative(&self) -> bool {
        false
    }
}
