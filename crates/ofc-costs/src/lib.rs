//! # ofc-costs
//!
//! The paper's optimal-feedback-control problem for a robot arm (Mitrovic et al.,
//! ICRA 2010, eq. 3 and 12–15): cost terms (target position, orientation, final
//! velocity, energy, joint-angle and joint-velocity barriers, soft-start/stop) and
//! the adapter that turns a `wam-model` robot into an `ilqg` system.
//!
//! Not yet implemented: this crate is filled by the `ofc-costs` issue.
