//! # wam-model
//!
//! Rigid-body dynamics of a serial robot arm loaded from URDF: forward
//! kinematics, the tool Jacobian, inverse dynamics (RNEA), the mass matrix
//! (CRBA), forward dynamics (Cholesky of M, or the articulated-body algorithm)
//! with the smooth friction of Mitrovic et al. (ICRA 2010, eq. 10), and the
//! **analytic** derivatives of forward dynamics.
//!
//! The equations of motion are the paper's eq. 9:
//! `τ = M(q) q̈ + C(q, q̇) q̇ + b(q̇) + g(q)`, with
//! `b(q̇) = b_c · (2/π) · arctan(s · q̇) + B · q̇` (eq. 10) and, since the robot is
//! commanded in torque (u = τ), forward dynamics `q̈ = M⁻¹ (u − C q̇ − g − b)` (eq. 11).
//!
//! A [`Model`] is immutable (`Send + Sync`); every algorithm takes it with a
//! reusable [`Data`] workspace and writes into caller-provided slices, so nothing
//! allocates in a control or optimisation loop. Matrices are column-major.
//! Units are SI; angles in rad. The base frame is the URDF base link's frame.
//!
//! ```
//! use wam_model::{Data, Model};
//!
//! let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/wam4.urdf");
//! let model = Model::from_urdf_file(urdf, None, "tool")?;
//! let mut data = Data::new(&model);
//! let q0 = [0.0, -0.89, 0.0, 2.0];
//!
//! // Gravity compensation, the paper's initial torque sequence u_init = g(q0).
//! let mut g = [0.0; 4];
//! wam_model::gravity(&model, &mut data, &q0, &mut g);
//! assert!((g[1] - 8.155).abs() < 1e-3);
//!
//! // Holding still under gravity compensation: q̈ = 0.
//! let mut qdd = [1.0; 4];
//! wam_model::forward_dynamics(&model, &mut data, &q0, &[0.0; 4], &g, &mut qdd);
//! assert!(qdd.iter().all(|a| a.abs() < 1e-12));
//!
//! // Analytic derivatives of q̈ = f(q, q̇, u).
//! let mut d = wam_model::ForwardDynamicsDerivatives::new(&model);
//! wam_model::forward_dynamics_derivatives(&model, &mut data, &q0, &[0.1; 4], &g, &mut d);
//! # Ok::<(), wam_model::ModelError>(())
//! ```
//!
//! Algorithms are written in the world frame (Carpentier & Mansard, RSS 2018),
//! where a serial chain needs no frame change between bodies; see
//! [`rnea_derivatives`] for the derivative formulas.

mod algorithms;
mod data;
mod error;
mod implicit;
pub mod linalg;
mod model;
pub mod spatial;
mod text_file;
mod urdf;

pub use algorithms::{
    aba, forward_dynamics, forward_dynamics_derivatives, forward_kinematics, friction_derivative,
    friction_torque, gravity, jacobian_from_kinematics, kinetic_energy, link_point,
    link_point_jacobian, mass_matrix, nonlinear_effects, potential_energy, rnea, rnea_derivatives,
    tool_jacobian, ForwardDynamicsDerivatives,
};
pub use data::Data;
pub use error::ModelError;
pub use implicit::{
    implicit_derivatives_at_solution, implicit_forward_dynamics,
    implicit_forward_dynamics_derivatives,
};
pub use model::{
    ChainLink, Friction, Joint, JointKind, Model, Placement, PAPER_STEEPNESS, STANDARD_GRAVITY,
};
pub use text_file::{read_text_file, MAX_URDF_BYTES};
pub use urdf::{MAX_CHAIN_JOINTS, MAX_URDF_JOINTS, MAX_XML_DEPTH};
