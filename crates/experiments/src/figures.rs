//! SVG figures (plotters, SVG backend only: no fonts or system libraries needed).

use plotters::prelude::*;

/// One line of a chart.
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
    let mut svg = String::new();
    let height = 40 + 220 * panels.len() as u32;
    {
        let root = SVGBackend::with_string(&mut svg, (900, height)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let root = root.titled(title, ("sans-serif", 20)).unwrap_or(root);
        let areas = root.split_evenly((panels.len(), 1));
        for (area, (y_label, series)) in areas.iter().zip(panels) {
            let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for s in series {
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
