//! The tool path of a plan and of its executed trials in the x–y and x–z
//! projections, with what the task is for: via points (+), the target (×),
//! obstacles (circles) and, for a throw, the ballistic flights with the
//! landing point (×). Drawn by the report's "Beyond reaching" sections and
//! added to `ofc solve --plot` and `ofc simulate --plot` for such tasks.

use ofc_costs::{Task, ThrowError};
use plant_sim::Episode;

use super::Series;

/// Executed trials drawn (of many).
const DRAWN_TRIALS: usize = 5;

/// The x–y and x–z panels (y label, series) of the plan `x_nominal` (K + 1
/// states) and the first trials of `episodes`.
pub fn tool_path_panels(
    task: &Task,
    x_nominal: &[f64],
    episodes: &[Episode],
) -> Vec<(String, Vec<Series>)> {
    let n = task.nq();
    let knot = |k: usize| x_nominal.get(k * 2 * n..(k + 1) * 2 * n);
    let mut data = wam_model::Data::new(&task.model);
    let plan: Vec<[f64; 3]> = x_nominal
        .chunks_exact(2 * n)
        .map(|x| {
            wam_model::forward_kinematics(&task.model, &mut data, &x[..n]);
            data.tool_position()
        })
        .collect();
    // A throw's flights: the plan's, then the trials' from their release.
    let flights: Vec<(ThrowError, bool)> = match task.throw() {
        Some(th) => knot(th.knot)
            .and_then(|x| task.throw_error(x))
            .map(|e| (e, true))
            .into_iter()
            .chain(
                episodes
                    .iter()
                    .take(DRAWN_TRIALS)
                    .filter_map(|ep| task.throw_error(ep.state(ep.reach_start + th.knot)))
                    .map(|e| (e, false)),
            )
            .collect(),
        None => vec![],
    };
    [(1, "y [m]"), (2, "z [m]")]
        .into_iter()
        .map(|(axis, label)| {
            let mut series = vec![Series {
                label: "plan".into(),
                points: plan.iter().map(|p| (p[0], p[axis])).collect(),
                color: 0,
                dashed: true,
            }];
            for (i, ep) in episodes.iter().take(DRAWN_TRIALS).enumerate() {
                series.push(Series {
                    label: if i == 0 {
                        "plant".into()
                    } else {
                        String::new()
                    },
                    points: (ep.reach_start..=ep.reach_end)
                        .map(|t| (ep.tool[t][0], ep.tool[t][axis]))
                        .collect(),
                    color: 1,
                    dashed: false,
                });
            }
            for v in &task.via_points {
                series.extend(marker(v.position, axis, false, 2));
            }
            series.extend(marker(task.target_position, axis, true, 3));
            for o in task.collisions.iter().flat_map(|c| c.obstacles()) {
                series.push(Series {
                    label: String::new(),
                    points: (0..=48)
                        .map(|i| {
                            let a = std::f64::consts::TAU * i as f64 / 48.0;
                            (
                                o.center[0] + o.radius * a.cos(),
                                o.center[axis] + o.radius * a.sin(),
                            )
                        })
                        .collect(),
                    color: 2,
                    dashed: false,
                });
            }
            for (i, (e, planned)) in flights.iter().enumerate() {
                series.push(Series {
                    label: match i {
                        0 => "planned flight".into(),
                        1 => "plant flights".into(),
                        _ => String::new(),
                    },
                    points: flight(e, task.throw().map_or(0.0, |t| t.gravity))
                        .iter()
                        .map(|p| (p[0], p[axis]))
                        .collect(),
                    color: if *planned { 0 } else { 1 },
                    dashed: *planned,
                });
            }
            if let Some(th) = task.throw() {
                series.extend(marker(th.landing, axis, true, 2));
            }
            (label.to_string(), series)
        })
        .collect()
}

/// The ballistic flight from a release state to its landing (41 points;
/// none without a landing).
fn flight(e: &ThrowError, g: f64) -> Vec<[f64; 3]> {
    let Some(l) = e.landing else {
        return vec![];
    };
    let (p, v) = (e.release_position, e.release_velocity);
    (0..=40)
        .map(|i| {
            let t = l.time * i as f64 / 40.0;
            [
                p[0] + v[0] * t,
                p[1] + v[1] * t,
                p[2] + v[2] * t - 0.5 * g * t * t,
            ]
        })
        .collect()
}

/// A marker at `p` in the x–`axis` projection: + (or × if `diagonal`), two
/// strokes of colour `color`.
fn marker(p: [f64; 3], axis: usize, diagonal: bool, color: usize) -> [Series; 2] {
    let size = 0.015;
    let (x, y) = (p[0], p[axis]);
    let (a, b) = if diagonal {
        (
            vec![(x - size, y - size), (x + size, y + size)],
            vec![(x - size, y + size), (x + size, y - size)],
        )
    } else {
        (
            vec![(x - size, y), (x + size, y)],
            vec![(x, y - size), (x, y + size)],
        )
    };
    [a, b].map(|points| Series {
        label: String::new(),
        points,
        color,
        dashed: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(name: &str) -> Task {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tasks");
        Task::from_toml_file(dir.join(format!("{name}.toml"))).unwrap()
    }

    /// The panels of a plan held at x0, without trials.
    fn held(t: &Task) -> Vec<(String, Vec<Series>)> {
        tool_path_panels(t, &t.x0().repeat(t.steps + 1), &[])
    }

    #[test]
    fn the_path_shows_what_the_task_is_for() {
        let labels = |p: &[(String, Vec<Series>)]| -> Vec<String> {
            p[0].1.iter().map(|s| s.label.clone()).collect()
        };
        // Obstacles: one circle of 49 points per obstacle, in both panels.
        let p = held(&task("wam4_obstacle"));
        assert_eq!(p.len(), 2);
        for (_, series) in &p {
            assert_eq!(series.iter().filter(|s| s.points.len() == 49).count(), 1);
        }
        // A throw: the planned flight ends on the landing plane.
        let t = task("wam4_throw");
        let p = held(&t);
        assert!(labels(&p).contains(&"planned flight".to_string()));
        let flight = p[1].1.iter().find(|s| s.label == "planned flight").unwrap();
        let (_, z_end) = *flight.points.last().unwrap();
        assert!(
            (z_end - t.throw().unwrap().landing[2]).abs() < 1e-9,
            "{z_end}"
        );
        // A plain reach: its plan and the target only.
        let p = held(&task("wam4_center"));
        assert_eq!(
            p[0].1.len(),
            3,
            "plan and the two strokes of the target's ×"
        );
    }
}
