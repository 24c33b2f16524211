//! The implicit-in-velocity Euler step ([`ImplicitEuler`]) on a stiff,
//! friction-dominated joint: stability where explicit Euler explodes, exact
//! linearisation, consistency with the explicit scheme as h → 0, and the runtime
//! [`Discretized`] agreeing with the static adapters to the bit.

mod common;

use common::Pendulum;
use ilqg::faer::{Mat, MatMut};
use ilqg::{
    ContinuousDynamics, Discretized, Dynamics, Euler, FiniteDiff, ImplicitEuler, Rk4, Scheme,
    SemiImplicitEuler, Step, VectorField,
};
use proptest::prelude::*;

/// One joint of inertia `inertia` with the arctan friction of Mitrovic et al.
/// (eq. 10) and a gravity load: `I a = u − m g l sin q − b(v)`,
/// `b(v) = b_c (2/π) arctan(s v) + B v`. Its velocity-implicit field takes the
/// friction through its secant slope `d(v) = b(v)/v`:
/// `(I + h d(v)) ā = u − m g l sin q − b(v)`.
#[derive(Clone, Debug)]
struct FrictionJoint {
    inertia: f64,
    coulomb: f64,
    viscous: f64,
    steepness: f64,
    mgl: f64,
}

impl FrictionJoint {
    /// h·b'(0)/I = `stiffness` at h = `dt`.
    fn with_stiffness(stiffness: f64, dt: f64) -> Self {
        let (coulomb, viscous, steepness) = (0.066, 0.004, 20.0);
        let slope = coulomb * std::f64::consts::FRAC_2_PI * steepness + viscous;
        Self {
            inertia: dt * slope / stiffness,
            coulomb,
            viscous,
            steepness,
            mgl: 0.0,
        }
    }
    fn friction(&self, v: f64) -> f64 {
        self.coulomb * std::f64::consts::FRAC_2_PI * (self.steepness * v).atan() + self.viscous * v
    }
    fn slope(&self, v: f64) -> f64 {
        let z = self.steepness * v;
        self.coulomb * std::f64::consts::FRAC_2_PI * self.steepness / (1.0 + z * z) + self.viscous
    }
    /// d(v) = b(v)/v and d'(v) (series near 0).
    fn secant(&self, v: f64) -> (f64, f64) {
        let s = self.steepness;
        let z = s * v;
        let (phi, dphi) = if z.abs() < 1e-3 {
            (1.0 - z * z / 3.0, -2.0 * z / 3.0)
        } else {
            (z.atan() / z, (z / (1.0 + z * z) - z.atan()) / (z * z))
        };
        let c = self.coulomb * std::f64::consts::FRAC_2_PI;
        (c * s * phi + self.viscous, c * s * s * dphi)
    }
    fn net_torque(&self, x: &[f64], u: &[f64]) -> f64 {
        u[0] - self.mgl * x[0].sin() - self.friction(x[1])
    }
}

impl VectorField for FrictionJoint {
    type Workspace = ();
    fn nx(&self) -> usize {
        2
    }
    fn nu(&self) -> usize {
        1
    }
    fn workspace(&self) {}
    fn is_second_order(&self) -> bool {
        true
    }
    fn derivative(&self, _: &mut (), x: &[f64], u: &[f64], xdot: &mut [f64]) {
        xdot[0] = x[1];
        xdot[1] = self.net_torque(x, u) / self.inertia;
    }
    fn implicit_derivative(&self, _: &mut (), h: f64, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let (d, _) = self.secant(x[1]);
        xdot[0] = x[1];
        xdot[1] = self.net_torque(x, u) / (self.inertia + h * d);
    }
}

impl ContinuousDynamics for FrictionJoint {
    fn jacobians(
        &self,
        ws: &mut (),
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: MatMut<'_, f64>,
        fu: MatMut<'_, f64>,
    ) {
        self.implicit_jacobians(ws, 0.0, x, u, xdot, fx, fu);
    }
    fn implicit_jacobians(
        &self,
        ws: &mut (),
        h: f64,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        mut fx: MatMut<'_, f64>,
        mut fu: MatMut<'_, f64>,
    ) {
        self.implicit_derivative(ws, h, x, u, xdot);
        let (d, dd) = self.secant(x[1]);
        let w = self.inertia + h * d;
        let a = xdot[1];
        fx[(0, 0)] = 0.0;
        fx[(0, 1)] = 1.0;
        fx[(1, 0)] = -self.mgl * x[0].cos() / w;
        fx[(1, 1)] = -(self.slope(x[1]) + h * dd * a) / w;
        fu[(0, 0)] = 0.0;
        fu[(1, 0)] = 1.0 / w;
    }
}

const DT: f64 = 0.002;

/// Velocities of `steps` steps from rest-with-a-kick, no torque.
fn coast<D: Step>(d: &D, v0: f64, steps: usize) -> Vec<f64> {
    let mut ws = d.workspace();
    let (mut x, mut xn) = (vec![0.0, v0], vec![0.0; 2]);
    let mut v = vec![v0];
    for k in 0..steps {
        d.step(&mut ws, k, &x, &[0.0], &mut xn);
        std::mem::swap(&mut x, &mut xn);
        v.push(x[1]);
    }
    v
}

#[test]
fn a_stiff_friction_joint_decays_monotonically_under_the_implicit_step_and_explodes_under_euler() {
    let joint = FrictionJoint::with_stiffness(1000.0, DT);
    let implicit = ImplicitEuler {
        system: joint.clone(),
        dt: DT,
    };
    let explicit = Euler {
        system: joint.clone(),
        dt: DT,
    };
    // At rest without torque it stays at rest.
    assert!(coast(&implicit, 0.0, 100).iter().all(|v| *v == 0.0));
    // From a small kick, from the steep part of the arctan and from high speed:
    // |v| never grows and never changes sign.
    for v0 in [1e-6, 0.1 / joint.steepness, 2.0 / joint.steepness, 3.0] {
        let v = coast(&implicit, v0, 200);
        for w in v.windows(2) {
            assert!(
                w[1].abs() <= w[0].abs() && w[1] * v0 >= 0.0,
                "v0 = {v0}: {} then {}",
                w[0],
                w[1]
            );
        }
        assert!(
            v[200].abs() < 1e-6 * v0.abs().max(1.0),
            "v0 = {v0}: {}",
            v[200]
        );
    }
    // Explicit Euler multiplies a small velocity by 1 − h·b'(0)/I = −999 per step.
    let v = coast(&explicit, 1e-9, 3);
    assert!((v[1] / v[0] + 999.0).abs() < 1.0, "{v:?}");
    assert!(v[3].abs() > 1e5 * v[0].abs(), "{v:?}");
}

/// [f_x f_u] of a step by its `linearize`.
fn jacobian<D: Dynamics>(d: &D, x: &[f64], u: &[f64]) -> (Mat<f64>, Mat<f64>, Vec<f64>) {
    let mut ws = d.workspace();
    let (mut fx, mut fu) = (Mat::zeros(d.nx(), d.nx()), Mat::zeros(d.nx(), d.nu()));
    let mut xn = vec![0.0; d.nx()];
    d.linearize(&mut ws, 0, x, u, &mut xn, fx.as_mut(), fu.as_mut());
    (fx, fu, xn)
}

fn loaded(stiffness: f64) -> FrictionJoint {
    FrictionJoint {
        mgl: 0.02,
        ..FrictionJoint::with_stiffness(stiffness, DT)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The analytic linearisation of the implicit step equals central
    /// differences of the step, near rest (series branch of the secant) and at speed.
    #[test]
    fn the_implicit_step_is_linearised_exactly(
        q in -2.0..2.0f64,
        v in prop_oneof![-2.0..2.0f64, -1e-4..1e-4f64],
        u in -0.3..0.3f64,
        stiffness in 0.1..1000.0f64,
    ) {
        let joint = loaded(stiffness);
        let step = ImplicitEuler { system: joint, dt: DT };
        let (x, u) = ([q, v], [u]);
        let (ax, au, an) = jacobian(&step, &x, &u);
        let fd = FiniteDiff { inner: step.clone(), eps: 1e-7 };
        let (fx, fu, fn_) = jacobian(&fd, &x, &u);
        prop_assert_eq!(an, fn_);
        for (a, f) in [(ax.as_ref(), fx.as_ref()), (au.as_ref(), fu.as_ref())] {
            for j in 0..a.ncols() {
                for i in 0..a.nrows() {
                    let (a, f) = (a[(i, j)], f[(i, j)]);
                    prop_assert!((a - f).abs() <= 1e-6 * (1.0 + a.abs()), "({i}, {j}): {a} vs {f}");
                }
            }
        }
        // The structured linearisation is the dense one.
        let st = step.second_order_structure().unwrap();
        prop_assert_eq!((st.h, st.c_q, st.c_v), (DT, DT * DT, DT));
    }

    /// As h → 0 the implicit step's linearisation approaches the explicit
    /// one's: both are I + h f_x + O(h²), B = h f_u + O(h²).
    #[test]
    fn the_implicit_step_tends_to_explicit_euler_as_h_vanishes(
        q in -2.0..2.0f64,
        v in -1.0..1.0f64,
        u in -0.3..0.3f64,
    ) {
        let joint = loaded(4.0);
        let (x, u) = ([q, v], [u]);
        let mut last = f64::INFINITY;
        // h·λ ≪ 1 (λ = b'(0)/I = 2000 /s here), the asymptotic regime.
        for h in [1e-5, 1e-6, 1e-7] {
            let (ix, iu, _) = jacobian(&ImplicitEuler { system: joint.clone(), dt: h }, &x, &u);
            let (ex, eu, _) = jacobian(&Euler { system: joint.clone(), dt: h }, &x, &u);
            let mut diff = 0.0f64;
            for (a, b) in [(ix.as_ref(), ex.as_ref()), (iu.as_ref(), eu.as_ref())] {
                for j in 0..a.ncols() {
                    for i in 0..a.nrows() {
                        diff = diff.max((a[(i, j)] - b[(i, j)]).abs());
                    }
                }
            }
            // (F_impl − F_expl)/h = O(h): shrinks ten-fold with h.
            let rel = diff / h;
            prop_assert!(rel < 0.2 * last.max(1e-12) || rel < 1e-9, "h = {h}: {rel} after {last}");
            last = rel;
        }
    }
}

/// Each scheme behind `Discretized` steps and linearises exactly like its
/// static adapter, and a system that takes nothing implicitly makes the
/// implicit step the semi-implicit one.
#[test]
fn runtime_schemes_equal_the_static_adapters_to_the_bit() {
    let joint = loaded(30.0);
    let (x, u) = ([0.3, -0.05], [0.1]);
    let d = |scheme| Discretized {
        system: joint.clone(),
        scheme,
        dt: DT,
    };
    let pairs = [
        (
            jacobian(&d(Scheme::Euler), &x, &u),
            jacobian(
                &Euler {
                    system: joint.clone(),
                    dt: DT,
                },
                &x,
                &u,
            ),
        ),
        (
            jacobian(&d(Scheme::SemiImplicitEuler), &x, &u),
            jacobian(
                &SemiImplicitEuler {
                    system: joint.clone(),
                    dt: DT,
                },
                &x,
                &u,
            ),
        ),
        (
            jacobian(&d(Scheme::Rk4), &x, &u),
            jacobian(
                &Rk4 {
                    system: joint.clone(),
                    dt: DT,
                },
                &x,
                &u,
            ),
        ),
        (
            jacobian(&d(Scheme::ImplicitEuler), &x, &u),
            jacobian(
                &ImplicitEuler {
                    system: joint.clone(),
                    dt: DT,
                },
                &x,
                &u,
            ),
        ),
    ];
    for (a, b) in pairs {
        assert_eq!(a, b);
    }
    // The pendulum takes nothing implicitly (the trait's default).
    let (xp, up) = ([1.0, 0.5], [0.2]);
    assert_eq!(
        jacobian(
            &ImplicitEuler {
                system: Pendulum,
                dt: DT
            },
            &xp,
            &up
        ),
        jacobian(
            &SemiImplicitEuler {
                system: Pendulum,
                dt: DT
            },
            &xp,
            &up
        )
    );
    assert_eq!(Scheme::ImplicitEuler.stability_limit(), f64::INFINITY);
    assert_eq!(Scheme::Euler.stability_limit(), 2.0);
}
