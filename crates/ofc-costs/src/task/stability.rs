//! How stiff the friction is for one integrator step: the stability of the
//! task's discretisation at rest (docs/ofc-costs.md).

use wam_model::Data;

use super::Task;

impl Task {
    /// How stiff the friction of each joint is for one integrator sub-step:
    /// `h · b'_i(0) · (M(q0)⁻¹)_ii` with `h = dt / substeps` and `b'(0)` the
    /// slope of eq. 10 at rest (Coulomb × 2s/π + viscous). At rest, which the
    /// soft start and stop make every plan pass through, velocity errors of
    /// joint i decay by the factor `1 − h λ_i` per explicit Euler step: at 2 or
    /// more the discrete model oscillates and grows where the arm stops, and the
    /// optimal feedback gains compensate with positive velocity feedback that
    /// destabilises the real arm. Zero without friction.
    pub fn friction_stiffness(&self) -> Vec<f64> {
        let h = self.dt / self.config.solver.substeps as f64;
        self.friction_rates().iter().map(|rate| h * rate).collect()
    }

    /// λ_i = b'_i(0) · (M(q0)⁻¹)_ii (1/s), the rate at which the friction of
    /// eq. 10 stops joint i at rest.
    fn friction_rates(&self) -> Vec<f64> {
        let n = self.nq();
        let mut slope = vec![0.0; n];
        wam_model::friction_derivative(&self.model, &vec![0.0; n], &mut slope);
        let mut data = Data::new(&self.model);
        let mut m = vec![0.0; n * n];
        wam_model::mass_matrix(&self.model, &mut data, &self.q0, &mut m);
        let mut inv = vec![0.0; n * n];
        if wam_model::linalg::cholesky_in_place(&mut m, n).is_err() {
            return vec![f64::INFINITY; n];
        }
        wam_model::linalg::cholesky_inverse(&m, n, &mut inv);
        (0..n).map(|i| slope[i] * inv[i + i * n]).collect()
    }

    /// The fewest integrator sub-steps per knot for which every joint's
    /// [`Task::friction_stiffness`] is inside the integrator's stability limit
    /// on a damped mode ([`Task::stability_limit`]), whatever `substeps` is
    /// configured: 1 when one step of dt is already stable.
    pub fn stable_substeps(&self) -> usize {
        let worst = self
            .friction_rates()
            .iter()
            .fold(0.0, |a: f64, &r| a.max(r));
        ((self.dt * worst / self.stability_limit()).floor() as usize).saturating_add(1)
    }

    /// The largest h·λ on a damped mode for which the task's integrator
    /// decays: 2 for both explicit Euler schemes, 2.785 for RK4, ∞ for the
    /// implicit Euler step, which takes the friction implicitly
    /// ([`ilqg::Scheme::stability_limit`]).
    pub fn stability_limit(&self) -> f64 {
        self.config.solver.integrator.stability_limit()
    }
}
