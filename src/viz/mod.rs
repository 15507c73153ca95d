//! Drawing, above the worlds and the policies: learning curves ([`curves`]), sweep and study
//! panels, flown trajectories ([`trajectories`], with the one recorder that flies a policy
//! through any world) and self-contained HTML replays of evaluation episodes ([`replay`]). Worlds know nothing of plotting; every function here returns an error
//! that names the file it could not write.

pub mod curves;
pub mod replay;
pub mod trajectories;

pub use curves::{draw_panels, draw_panels_sized, learning_curves, Line, Panel};

use anyhow::Result;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Colours of successive lines.
pub(crate) const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The legend box every plot uses: upper left, white, framed.
pub(crate) fn draw_legend<'a, 'b>(
    chart: &mut ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<()>
where
    'b: 'a,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}
