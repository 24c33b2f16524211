//! # plant-sim
//!
//! The 500 Hz simulated robot that differs from the planning model, the OFC
//! feedback law u = ū + L(x − x̄) (paper eq. 7–8) and the minimum-jerk + PD
//! baselines (eq. 16–17).
//!
//! Not yet implemented: this crate is filled by the `plant-sim` issue.
