//! The image plane as every image-sized figure draws it (residual field,
//! coverage, projection uncertainty): pixel axes `u` right and `v` down,
//! pixel centres at integers, and the image border.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::e2s;
use super::style::{self, LABEL, TICK};

/// A chart in image pixels.
pub type ImageChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Room around the image, canvas px.
#[derive(Debug, Clone, Copy)]
pub struct ImageMargins {
    /// Every side.
    pub all: u32,
    /// Top (a title drawn inside the area).
    pub top: u32,
    /// Right.
    pub right: u32,
    /// Below the image: `u` ticks and description.
    pub x_labels: u32,
    /// Left of the image: `v` ticks and description.
    pub y_labels: u32,
}

/// Axes for an image of `resolution` on `area`; `grid`: light pixel grid.
pub fn image_chart<'a, DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    resolution: [u32; 2],
    m: ImageMargins,
    grid: bool,
) -> Result<ImageChart<'a, DB>, String> {
    let (w, h) = (f64::from(resolution[0]), f64::from(resolution[1]));
    let mut chart = ChartBuilder::on(area)
        .margin(m.all)
        .margin_top(m.top)
        .margin_right(m.right)
        .x_label_area_size(m.x_labels)
        .y_label_area_size(m.y_labels)
        .build_cartesian_2d(-0.5..w - 0.5, h - 0.5..-0.5)
        .map_err(e2s)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("u (px)")
        .y_desc("v (px)")
        .label_style(("sans-serif", TICK))
        .axis_desc_style(("sans-serif", LABEL))
        .x_labels(6)
        .y_labels(5)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"));
    if grid {
        mesh.light_line_style(style::GRID)
            .bold_line_style(style::GRID);
    } else {
        mesh.disable_mesh();
    }
    mesh.draw().map_err(e2s)?;
    Ok(chart)
}

/// The image border, over what was drawn inside it.
pub fn image_border<DB: DrawingBackend>(
    chart: &mut ImageChart<'_, DB>,
    resolution: [u32; 2],
) -> Result<(), String> {
    let (w, h) = (f64::from(resolution[0]), f64::from(resolution[1]));
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(-0.5, -0.5), (w - 0.5, h - 0.5)],
            BLACK.stroke_width(2),
        )))
        .map_err(e2s)?;
    Ok(())
}
