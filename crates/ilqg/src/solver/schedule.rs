//! The regularisation schedule (Tassa, Erez & Todorov, IROS 2012).

use crate::settings::Settings;

/// Tassa et al. (IROS 2012): Δ ← max(Δ₀, Δ·Δ₀), μ ← max(μ_min, μ·Δ).
pub(super) fn increase(mu: &mut f64, delta: &mut f64, s: &Settings) {
    *delta = (*delta * s.mu_factor).max(s.mu_factor);
    *mu = (*mu * *delta).max(s.mu_min);
}

/// Δ ← min(1/Δ₀, Δ/Δ₀), μ ← μ·Δ, or 0 below μ_min.
pub(super) fn decrease(mu: &mut f64, delta: &mut f64, s: &Settings) {
    *delta = (*delta / s.mu_factor).min(1.0 / s.mu_factor);
    let m = *mu * *delta;
    *mu = if m > s.mu_min { m } else { 0.0 };
}
