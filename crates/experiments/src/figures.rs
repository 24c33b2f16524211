//! SVG figures (plotters, SVG backend only: no fonts or system libraries needed).

use plotters::prelude::*;

mod tool_path;
pub use tool_path::tool_path_panels;

/// One line of a chart.
#[derive(Debug)]
pub struct Series {
    /// Legend label ("" = no legend entry).
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Colour index.
    pub color: usize,
    /// Dashed (plans) or solid (executions).
    pub dashed: bool,
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[i % C.len()]
}

/// Small multiples: one line chart per panel, stacked, as an SVG document.
pub fn line_panels(title: &str, x_label: &str, panels: &[(String, Vec<Series>)]) -> String {
    let refs: Vec<_> = panels.iter().map(|(y, s)| (x_label, y, s)).collect();
    panels_svg(title, &refs)
}

/// [`line_panels`] with each panel's own x label: (x label, y label, series).
fn panels_svg(title: &str, panels: &[(&str, &String, &Vec<Series>)]) -> String {
    let mut svg = String::new();
    let height = 40 + 220 * panels.len() as u32;
    {
        let root = SVGBackend::with_string(&mut svg, (900, height)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let root = root.titled(title, ("sans-serif", 20)).unwrap_or(root);
        let areas = root.split_evenly((panels.len(), 1));
        for (area, &(x_label, y_label, series)) in areas.iter().zip(panels) {
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for s in series.iter() {
                for &(x, y) in &s.points {
                    if x.is_finite() && y.is_finite() {
                        x0 = x0.min(x);
                        x1 = x1.max(x);
                        y0 = y0.min(y);
                        y1 = y1.max(y);
                    }
                }
            }
            if x0 >= x1 {
                x1 = x0 + 1.0;
            }
            let pad = ((y1 - y0) * 0.05).max(1e-9);
            let Ok(mut chart) = ChartBuilder::on(area)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            else {
                continue;
            };
            let _ = chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label.as_str())
                .draw();
            let mut legend = false;
            for s in series {
                let color = palette(s.color);
                let style = ShapeStyle::from(&color).stroke_width(if s.dashed { 1 } else { 2 });
                let res = if s.dashed {
                    chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 6, 4, style))
                } else {
                    chart.draw_series(LineSeries::new(s.points.iter().copied(), style))
                };
                if let (Ok(r), false) = (res, s.label.is_empty()) {
                    r.label(s.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
                    legend = true;
                }
            }
            if legend {
                let _ = chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw();
            }
        }
        let _ = root.present();
    }
    svg
}

/// A bar chart with error bars: (label, mean, std) per bar.
pub fn bars(title: &str, y_label: &str, bars: &[(String, f64, f64)]) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (700, 400)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let ymax = bars.iter().map(|b| b.1 + b.2).fold(0.0, f64::max) * 1.15 + 1e-12;
        let n = bars.len();
        if let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n as f64, 0.0..ymax)
        {
            let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
            let _ = chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(4 * n + 1)
                .x_label_formatter(&|x| {
                    // one label under the middle of each bar
                    let i = x.floor();
                    if (x - i - 0.5).abs() < 1e-6 {
                        labels.get(i as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .y_desc(y_label)
                .draw();
            for (i, b) in bars.iter().enumerate() {
                let x = i as f64;
                let _ = chart.draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.15, 0.0), (x + 0.85, b.1)],
                    palette(i).filled(),
                )));
                let _ = chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x + 0.5, b.1 - b.2), (x + 0.5, b.1 + b.2)],
                    BLACK,
                )));
            }
        }
        let _ = root.present();
    }
    svg
}

/// The plan of a solved task, for `ofc solve --plot`: one panel per joint with
/// q̄(t) and its angle limits (dashed), then all joints' velocities with the
/// velocity limits, the nominal torques ū(t), and the diagonal feedback gains
/// −L(i,i) on position (eq. 7–8).
pub fn plan_figure(task: &ofc_costs::Task, result: &ofc_costs::ReachResult) -> String {
    let n = task.nq();
    let s = &result.solution;
    let kk = s.horizon();
    let l = &task.limits;
    let t = |k: usize| k as f64 * task.dt;
    let flat = |value: f64, color: usize| Series {
        label: String::new(),
        points: vec![(0.0, value), (t(kk), value)],
        color,
        dashed: true,
    };
    let name = |j: usize| task.model.joints[j].name.clone();
    let mut panels = vec![];
    for j in 0..n {
        panels.push((
            format!("{} q [rad]", name(j)),
            vec![
                Series {
                    label: "plan".into(),
                    points: (0..=kk).map(|k| (t(k), s.x(k)[j])).collect(),
                    color: j,
                    dashed: false,
                },
                Series {
                    label: "limits".into(),
                    ..flat(l.q_min[j], 7)
                },
                flat(l.q_max[j], 7),
            ],
        ));
    }
    let per_joint = |f: &dyn Fn(usize, usize) -> f64, upto: usize| -> Vec<Series> {
        (0..n)
            .map(|j| Series {
                label: name(j),
                points: (0..upto).map(|k| (t(k), f(k, j))).collect(),
                color: j,
                dashed: false,
            })
            .collect()
    };
    let qd_max = l.qd_max.iter().cloned().fold(0.0, f64::max);
    let mut velocities = per_joint(&|k, j| s.x(k)[n + j], kk + 1);
    velocities.extend([flat(qd_max, 7), flat(-qd_max, 7)]);
    panels.push(("qd [rad/s]".into(), velocities));
    panels.push(("nominal u [N m]".into(), per_joint(&|k, j| s.u(k)[j], kk)));
    panels.push((
        "−L(i,i) [N m/rad]".into(),
        per_joint(&|k, j| -s.feedback_gain(k)[(j, j)], kk),
    ));
    let title = format!(
        "Plan: {:?} after {} iterations, cost {:.4}, tool error {:.2} mm",
        s.status, s.iterations, result.cost.total, result.error_mm
    );
    with_tool_path(&title, panels, task, result.policy.x_nominal(), &[])
}

/// `panels` over t [s], followed for a task with via points, a hit, a throw
/// or obstacles by its tool path over x [m] ([`tool_path_panels`]).
fn with_tool_path(
    title: &str,
    panels: Vec<(String, Vec<Series>)>,
    task: &ofc_costs::Task,
    x_nominal: &[f64],
    episodes: &[plant_sim::Episode],
) -> String {
    let path = if crate::measures::has_measures(task) {
        tool_path_panels(task, x_nominal, episodes)
    } else {
        vec![]
    };
    let all: Vec<_> = (panels.iter().map(|(y, s)| ("t [s]", y, s)))
        .chain(path.iter().map(|(y, s)| ("x [m]", y, s)))
        .collect();
    panels_svg(title, &all)
}

/// Executed trials against their plan, for Fig. 5 and `ofc simulate --plot`:
/// one panel per joint, the plan's q̄(t) dashed and each trial's q(t) over the
/// reach solid.
/// For a task with via points, a hit, a throw or obstacles, the tool path
/// follows ([`tool_path_panels`]).
pub fn trials_figure(
    title: &str,
    task: &ofc_costs::Task,
    policy: &ilqg::AffinePolicy,
    episodes: &[plant_sim::Episode],
) -> String {
    let panels = trial_panels(&task.model, task.dt, policy, episodes);
    with_tool_path(title, panels, task, policy.x_nominal(), episodes)
}

/// [`trials_figure`] for a model and control period (a policy without a task).
pub fn trials_figure_for(
    title: &str,
    model: &wam_model::Model,
    dt: f64,
    policy: &ilqg::AffinePolicy,
    episodes: &[plant_sim::Episode],
) -> String {
    line_panels(title, "t [s]", &trial_panels(model, dt, policy, episodes))
}

/// The panels of [`trials_figure_for`].
fn trial_panels(
    model: &wam_model::Model,
    dt: f64,
    policy: &ilqg::AffinePolicy,
    episodes: &[plant_sim::Episode],
) -> Vec<(String, Vec<Series>)> {
    let kk = policy.horizon();
    let t = |k: usize| k as f64 * dt;
    (0..model.nq())
        .map(|j| {
            let mut series = vec![Series {
                label: "ILQG plan".into(),
                points: (0..=kk).map(|k| (t(k), policy.x(k)[j])).collect(),
                color: 0,
                dashed: true,
            }];
            for (i, ep) in episodes.iter().enumerate() {
                series.push(Series {
                    label: if i == 0 {
                        "executed trials".into()
                    } else {
                        String::new()
                    },
                    points: (0..=kk)
                        .map(|k| (t(k), ep.state(ep.reach_start + k)[j]))
                        .collect(),
                    color: 1,
                    dashed: false,
                });
            }
            (format!("{} q [rad]", model.joints[j].name), series)
        })
        .collect()
}
