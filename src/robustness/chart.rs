//! `robustness.svg`: success per condition as horizontal bars, one bar per source in each
//! condition's group, in the colours of the other plots (the legend sits right of 100%).

use super::report::Row;
use crate::viz::COLOURS;
use anyhow::{Context, Result};
use plotters::prelude::*;
use std::path::Path;

/// Draws the success rate of every row to `path`: conditions top to bottom in the rows' order,
/// sources side by side within each condition.
pub fn draw(path: &Path, title: &str, rows: &[Row]) -> Result<()> {
    draw_inner(path, title, rows).with_context(|| format!("{}: cannot draw", path.display()))
}

fn unique<'a>(items: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for i in items {
        if !out.contains(&i) {
            out.push(i);
        }
    }
    out
}

fn draw_inner(path: &Path, title: &str, rows: &[Row]) -> Result<()> {
    let conditions = unique(rows.iter().map(|r| r.condition.as_str()));
    let sources = unique(rows.iter().map(|r| r.source.as_str()));
    let n = conditions.len().max(1);
    let height = 110 + (n as u32) * (14 * sources.len().max(1) as u32 + 14);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let label_w = conditions.iter().map(|c| c.len()).max().unwrap_or(8) as u32 * 7 + 16;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(label_w)
            .build_cartesian_2d(0.0f64..130.0, -0.5f64..(n as f64 - 0.5))?;
        let names: Vec<String> = conditions.iter().map(|c| c.to_string()).collect();
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("success, % of held-out episodes")
            .x_labels(14)
            .x_label_formatter(&|x| {
                if *x <= 100.0 + 1e-9 && (x / 20.0 - (x / 20.0).round()).abs() < 1e-6 {
                    format!("{x:.0}")
                } else {
                    String::new()
                }
            })
            .y_labels(n)
            .y_label_formatter(&|y| {
                let k = y.round();
                if (y - k).abs() < 0.05 && k >= 0.0 && (k as usize) < n {
                    names[n - 1 - k as usize].clone()
                } else {
                    String::new()
                }
            })
            .draw()?;
        let band = 0.8 / sources.len().max(1) as f64;
        for (s, source) in sources.iter().enumerate() {
            let colour = COLOURS[s % COLOURS.len()];
            let bars = rows.iter().filter(|r| r.source == *source).filter_map(|r| {
                let c = conditions.iter().position(|c| *c == r.condition)?;
                let centre = (n - 1 - c) as f64;
                let top = centre + 0.4 - s as f64 * band;
                Some(Rectangle::new(
                    [(0.0, top - band), (100.0 * r.success_rate, top)],
                    colour.filled(),
                ))
            });
            chart
                .draw_series(bars)?
                .label(*source)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        root.present()?;
    }
    crate::fsio::write_atomic(path, svg)
}
