//! SVG plots with plotters: learning curves of a run, and mean-with-band curves of sweeps.

use crate::metrics::MetricsRow;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One curve of a panel, with an optional shaded band (e.g. ± one standard deviation).
#[derive(Debug, Clone, Default)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// (x, low, high) of the band.
    pub band: Vec<(f64, f64, f64)>,
}

/// A titled panel of curves.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// The curves.
    pub lines: Vec<Line>,
}

/// Colours of successive lines.
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The legend box every plot uses: upper left, white, framed.
fn draw_legend<'a, 'b>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), String>
where
    'b: 'a,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| e.to_string())
}

fn draw_panel(area: &DrawingArea<SVGBackend, Shift>, panel: &Panel) -> Result<(), String> {
    let all_x = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.0));
    let (x0, x1) = all_x.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let all_y = panel.lines.iter().flat_map(|l| {
        l.points
            .iter()
            .map(|p| p.1)
            .chain(l.band.iter().flat_map(|b| [b.1, b.2]))
    });
    let (y0, y1) = all_y
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
    if !x0.is_finite() || !y0.is_finite() {
        return Ok(());
    }
    let pad = ((y1 - y0) * 0.05).max(1e-3 * y0.abs().max(y1.abs()).max(1.0));
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .x_labels(5)
        .y_labels(6)
        .x_label_formatter(&|x| {
            if x.abs() >= 1e6 {
                format!("{:.1}M", x / 1e6)
            } else if x.abs() >= 1e3 {
                format!("{:.0}k", x / 1e3)
            } else {
                format!("{x:.0}")
            }
        })
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, line) in panel.lines.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        if !line.band.is_empty() {
            let mut poly: Vec<(f64, f64)> = line.band.iter().map(|b| (b.0, b.2)).collect();
            poly.extend(line.band.iter().rev().map(|b| (b.0, b.1)));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    colour.mix(0.2).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        let series = chart
            .draw_series(LineSeries::new(
                line.points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        if !line.label.is_empty() {
            series
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
        }
    }
    if panel.lines.iter().any(|l| !l.label.is_empty()) {
        draw_legend(&mut chart)?;
    }
    Ok(())
}

/// Draws `panels` in a grid of `cols` columns to an SVG file.
pub fn draw_panels(path: &Path, title: &str, panels: &[Panel], cols: usize) -> Result<(), String> {
    let rows = panels.len().div_ceil(cols.max(1));
    let size = (420 * cols as u32, 300 * rows as u32 + 40);
    draw_panels_sized(path, title, panels, cols, size)
}

/// [`draw_panels`] on a canvas of `size` (width, height) pixels.
pub fn draw_panels_sized(
    path: &Path,
    title: &str,
    panels: &[Panel],
    cols: usize,
    size: (u32, u32),
) -> Result<(), String> {
    let rows = panels.len().div_ceil(cols.max(1));
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// The learning curves of one run (return, success, length, entropy, losses vs env steps).
pub fn learning_curves(path: &Path, title: &str, rows: &[MetricsRow]) -> Result<(), String> {
    let line = |label: &str, f: &dyn Fn(&MetricsRow) -> Option<f64>| Line {
        label: label.to_string(),
        points: rows
            .iter()
            .filter(|r| r.episodes > 0)
            .filter_map(|r| f(r).map(|y| (r.env_steps as f64, y)))
            .collect(),
        band: Vec::new(),
    };
    let panel = |title: &str, lines: Vec<Line>| Panel {
        title: title.to_string(),
        x_label: "env steps".to_string(),
        lines,
    };
    let mut panels = vec![
        panel(
            "mean return (last 100 episodes)",
            vec![line("", &|r| Some(r.mean_return as f64))],
        ),
        panel(
            "success rate",
            vec![
                line("training (stochastic)", &|r| Some(r.success_rate as f64)),
                line("held-out (deterministic)", &|r| {
                    r.eval_success_rate.map(|v| v as f64)
                }),
            ],
        ),
        panel(
            "episode length",
            vec![line("", &|r| Some(r.mean_length as f64))],
        ),
        panel("entropy", vec![line("", &|r| Some(r.stats.entropy as f64))]),
        panel(
            "policy loss",
            vec![line("", &|r| Some(r.stats.policy_loss as f64))],
        ),
        panel(
            "value loss",
            vec![line("", &|r| Some(r.stats.value_loss as f64))],
        ),
    ];
    if rows.iter().any(|r| r.mean_targets > 0.0) {
        panels.insert(
            2,
            panel(
                "targets per episode",
                vec![line("", &|r| Some(r.mean_targets as f64))],
            ),
        );
    }
    draw_panels(path, title, &panels, 3)
}

/// One flight to draw: positions (m) and whether it succeeded.
#[derive(Debug, Clone, Default)]
pub struct Flight {
    /// Legend label.
    pub label: String,
    /// Positions, m.
    pub points: Vec<[f32; 3]>,
    /// Drawn solid when true, dashed-looking (lighter) when false.
    pub success: bool,
    /// Targets this flight flew to, drawn as rings in its colour (empty for fixed-goal worlds).
    pub targets: Vec<[f32; 3]>,
}

/// An outline to draw in both views: its x–y and x–z polygons, m.
#[derive(Debug, Clone, Default)]
pub struct Outline {
    /// Polygon in the x–y plane.
    pub xy: Vec<(f64, f64)>,
    /// Polygon in the x–z plane.
    pub xz: Vec<(f64, f64)>,
}

/// Draws flights seen from above (x–y) and from the side (x–z), with obstacle outlines (grey),
/// start points (circles) and the target (a cross), to an SVG file.
pub fn trajectories(
    path: &Path,
    title: &str,
    flights: &[Flight],
    obstacles: &[Outline],
    targets: &[[f32; 3]],
) -> Result<(), String> {
    let root = SVGBackend::new(path, (1000, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let (left, right) = root.split_horizontally(500);
    for (area, (a, b), name) in [
        (&left, (0usize, 1usize), "top view (x–y)"),
        (&right, (0, 2), "side view (x–z)"),
    ] {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut grow = |u: f64, v: f64| {
            lo[0] = lo[0].min(u);
            lo[1] = lo[1].min(v);
            hi[0] = hi[0].max(u);
            hi[1] = hi[1].max(v);
        };
        for f in flights {
            for p in &f.points {
                grow(p[a] as f64, p[b] as f64);
            }
        }
        for o in obstacles {
            for &(u, v) in if b == 1 { &o.xy } else { &o.xz } {
                grow(u, v);
            }
        }
        for t in targets
            .iter()
            .chain(flights.iter().flat_map(|f| &f.targets))
        {
            grow(t[a] as f64, t[b] as f64);
        }
        // Equal scales on both axes: pad the shorter span.
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.5) * 1.1;
        let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let xr = (mid[0] - span / 2.0)..(mid[0] + span / 2.0);
        let yr = (mid[1] - span / 2.0)..(mid[1] + span / 2.0);
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(xr, yr)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc(if b == 1 { "y (m)" } else { "z (m)" })
            .draw()
            .map_err(|e| e.to_string())?;
        for o in obstacles {
            let poly = if b == 1 { o.xy.clone() } else { o.xz.clone() };
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    RGBColor(150, 150, 150).mix(0.6).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        for (i, f) in flights.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let style = if f.success {
                colour.stroke_width(2)
            } else {
                colour.mix(0.5).stroke_width(1)
            };
            let pts: Vec<(f64, f64)> = f
                .points
                .iter()
                .map(|p| (p[a] as f64, p[b] as f64))
                .collect();
            let series = chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .map_err(|e| e.to_string())?;
            if b == 1 && !f.label.is_empty() {
                series
                    .label(f.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            }
            if let Some(&p0) = pts.first() {
                chart
                    .draw_series(std::iter::once(Circle::new(p0, 4, colour.filled())))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(
                    f.targets.iter().map(|t| {
                        Circle::new((t[a] as f64, t[b] as f64), 6, colour.stroke_width(2))
                    }),
                )
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(
                targets
                    .iter()
                    .map(|t| Cross::new((t[a] as f64, t[b] as f64), 7, BLACK.stroke_width(2))),
            )
            .map_err(|e| e.to_string())?;
        if b == 1 && flights.iter().any(|f| !f.label.is_empty()) {
            draw_legend(&mut chart)?;
        }
    }
    root.present().map_err(|e| e.to_string())
}
