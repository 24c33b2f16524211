//! The policy file (`ofc-policy/1`, docs/policy-format.md): what one hands to a
//! real-time controller on the robot.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::ExperimentError;

/// Format tag of [`PolicyFile`].
pub const POLICY_FORMAT: &str = "ofc-policy/1";

/// An ILQG feedback policy with what is needed to run it on the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// Always "ofc-policy/1".
    pub format: String,
    /// Control period (s).
    pub dt: f64,
    /// Joint names, in state order.
    pub joint_names: Vec<String>,
    /// The URDF, as given in the task.
    pub urdf: String,
    /// The tool link.
    pub tip_link: String,
    /// Whether the planning model had friction (eq. 10).
    pub friction: bool,
    /// The planning integrator (`"euler"`, `"semi-implicit-euler"`, `"rk4"`,
    /// `"implicit-euler"`).
    pub integrator: ofc_costs::Integrator,
    /// Integrator steps per knot in the planning model (`[solver] substeps`);
    /// 1 when absent (files written before it existed).
    #[serde(default = "one")]
    pub substeps: usize,
    /// The task's target position (m).
    pub target_position: [f64; 3],
    /// The task's target rotation (rows), for pose targets.
    pub target_rotation: Option<[[f64; 3]; 3]>,
    /// x̄_k, K+1 rows of 2n values (q then q̇).
    pub x_nominal: Vec<Vec<f64>>,
    /// ū_k, K rows of n.
    pub u_nominal: Vec<Vec<f64>>,
    /// L_k, K matrices of n rows × 2n columns: u_k = ū_k + L_k (x − x̄_k).
    pub feedback_gains: Vec<Vec<Vec<f64>>>,
    /// Lower torque limits (null = none).
    pub u_min: Vec<Option<f64>>,
    /// Upper torque limits (null = none).
    pub u_max: Vec<Option<f64>>,
}

fn one() -> usize {
    1
}

impl PolicyFile {
    /// The policy of a solved task.
    pub fn from_task(task: &ofc_costs::Task, policy: &ilqg::AffinePolicy) -> Self {
        let opt = |v: &[f64]| v.iter().map(|x| x.is_finite().then_some(*x)).collect();
        Self {
            format: POLICY_FORMAT.into(),
            dt: task.dt,
            joint_names: task.model.joint_names(),
            urdf: task.config.robot.urdf.display().to_string(),
            tip_link: task.config.robot.tip.clone(),
            friction: task.config.robot.friction,
            integrator: task.config.solver.integrator,
            substeps: task.config.solver.substeps,
            target_position: task.target_position,
            target_rotation: task.target_rotation,
            x_nominal: policy.x_nominal.clone(),
            u_nominal: policy.u_nominal.clone(),
            feedback_gains: policy.feedback_gains.clone(),
            u_min: opt(&policy.u_min),
            u_max: opt(&policy.u_max),
        }
    }

    /// The `ilqg` policy it holds (validated).
    pub fn policy(&self) -> Result<ilqg::AffinePolicy, ExperimentError> {
        let p = ilqg::AffinePolicy {
            x_nominal: self.x_nominal.clone(),
            u_nominal: self.u_nominal.clone(),
            feedback_gains: self.feedback_gains.clone(),
            u_min: self
                .u_min
                .iter()
                .map(|v| v.unwrap_or(f64::NEG_INFINITY))
                .collect(),
            u_max: self
                .u_max
                .iter()
                .map(|v| v.unwrap_or(f64::INFINITY))
                .collect(),
        };
        p.validate().map_err(|e| ExperimentError::Invalid {
            what: "policy".into(),
            message: e.0,
        })?;
        if p.nu() != self.joint_names.len() || p.nx() != 2 * p.nu() {
            return Err(ExperimentError::Invalid {
                what: "policy".into(),
                message: format!(
                    "{} joint names but states of {} and controls of {} values",
                    self.joint_names.len(),
                    p.nx(),
                    p.nu()
                ),
            });
        }
        Ok(p)
    }

    /// Reads a policy file.
    pub fn read(path: &Path) -> Result<Self, ExperimentError> {
        let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
        let p: PolicyFile = serde_json::from_str(&text).map_err(|e| ExperimentError::Invalid {
            what: path.display().to_string(),
            message: e.to_string(),
        })?;
        if p.format != POLICY_FORMAT {
            return Err(ExperimentError::Invalid {
                what: path.display().to_string(),
                message: format!("format {:?}, expected {POLICY_FORMAT:?}", p.format),
            });
        }
        p.policy()?;
        Ok(p)
    }

    /// As JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("policy serialises")
    }
}
