//! # ilqg
//!
//! A generic, control-limited iLQG / DDP solver (filled by the `ilqg` issue).
