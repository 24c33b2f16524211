//! The minimum-intervention principle (Todorov & Jordan 2002) in numbers: how the
//! spread of the final posture across trials splits into task-relevant directions
//! (those that move the tool: the row space of the position Jacobian) and
//! task-irrelevant ones (its null space, the redundancy).

use wam_model::{Data, Model};

/// Variance of the final posture across trials, split by the Jacobian at the mean
/// final posture, and the spread of the tool.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InterventionSplit {
    /// Mean squared posture deviation in the task space (row space of Jₚ) (rad²).
    pub task_variance: f64,
    /// Mean squared posture deviation in the null space of Jₚ (rad²).
    pub null_variance: f64,
    /// Share of the posture variance in the null space, null / (task + null).
    pub null_share: f64,
    /// Mean squared tool deviation from the mean tool position (m²).
    pub tool_variance: f64,
}

/// The split of the final postures `q_finals` (trials × n) of `model`.
pub fn intervention_split(model: &Model, q_finals: &[Vec<f64>]) -> InterventionSplit {
    let n = model.nq();
    let m = q_finals.len();
    if m < 2 {
        return InterventionSplit::default();
    }
    let mean: Vec<f64> = (0..n)
        .map(|i| q_finals.iter().map(|q| q[i]).sum::<f64>() / m as f64)
        .collect();
    let mut data = Data::new(model);
    let mut jac = vec![0.0; 6 * n];
    wam_model::tool_jacobian(model, &mut data, &mean, &mut jac);
    // Orthonormal basis of the row space of Jₚ (3 × n) by Gram–Schmidt.
    let mut basis: Vec<Vec<f64>> = vec![];
    for r in 0..3 {
        let mut v: Vec<f64> = (0..n).map(|j| jac[6 * j + r]).collect();
        for b in &basis {
            let d: f64 = v.iter().zip(b).map(|(a, c)| a * c).sum();
            for j in 0..n {
                v[j] -= d * b[j];
            }
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-9 {
            basis.push(v.iter().map(|x| x / norm).collect());
        }
    }
    let (mut task, mut total, mut tool) = (0.0, 0.0, 0.0);
    let mut tools = vec![];
    for q in q_finals {
        let dq: Vec<f64> = (0..n).map(|i| q[i] - mean[i]).collect();
        let t: f64 = basis
            .iter()
            .map(|b| dq.iter().zip(b).map(|(a, c)| a * c).sum::<f64>().powi(2))
            .sum();
        task += t;
        total += dq.iter().map(|x| x * x).sum::<f64>();
        wam_model::forward_kinematics(model, &mut data, q);
        tools.push(data.tool_position());
    }
    let tm: Vec<f64> = (0..3)
        .map(|a| tools.iter().map(|p| p[a]).sum::<f64>() / m as f64)
        .collect();
    for p in &tools {
        tool += (0..3).map(|a| (p[a] - tm[a]).powi(2)).sum::<f64>();
    }
    let null = (total - task).max(0.0);
    InterventionSplit {
        task_variance: task / m as f64,
        null_variance: null / m as f64,
        null_share: if total > 0.0 { null / total } else { 0.0 },
        tool_variance: tool / m as f64,
    }
}
