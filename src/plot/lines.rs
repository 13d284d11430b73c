//! Lines over a common x axis (the paper's Fig. 7 and 8), the legend in a
//! row under the plot so it never covers data.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::legend::{Marker, TITLE_H, fit_text, legend_row, title_plot_key};
use super::style::{self, LABEL, TICK};
use super::{Figure, e2s};

/// One line of a [`Lines`] plot.
pub struct Series<'a> {
    /// Legend.
    pub label: &'a str,
    /// Points `(x, y)`; non-finite ones are skipped.
    pub points: &'a [(f64, f64)],
    /// Colour.
    pub colour: RGBColor,
    /// Dashed.
    pub dashed: bool,
}

/// A line plot.
pub struct Lines<'a> {
    /// Title.
    pub title: &'a str,
    /// X axis description.
    pub x_label: &'a str,
    /// Y axis description.
    pub y_label: &'a str,
    /// The lines.
    pub series: &'a [Series<'a>],
}

const W: u32 = 860;
const H: u32 = 500;
const KEY_H: u32 = 40;

impl Lines<'_> {
    /// The data's box with 8 % padding in y (a unit box without data).
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in self.series.iter().flat_map(|s| s.points.iter()) {
            if x.is_finite() && y.is_finite() {
                (x0, x1, y0, y1) = (x0.min(*x), x1.max(*x), y0.min(*y), y1.max(*y));
            }
        }
        if !(x0.is_finite() && y0.is_finite()) {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = (y1 - y0).abs().max(1e-9) * 0.08;
        let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
        ((x0, x1), (y0 - pad, y1 + pad))
    }
}

impl Figure for Lines<'_> {
    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (plot, key) = title_plot_key(root, self.title, KEY_H)?;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let mut chart = ChartBuilder::on(&plot)
            .margin(12)
            .margin_right(40)
            .x_label_area_size(46)
            .y_label_area_size(76)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc(fit_text(self.x_label, W - 160, LABEL))
            .y_desc(fit_text(self.y_label, H - TITLE_H - KEY_H - 80, LABEL))
            .x_label_formatter(&|v| style::axis_label(*v))
            .y_label_formatter(&|v| style::axis_label(*v))
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", LABEL))
            .x_labels(8)
            .y_labels(6)
            .light_line_style(style::GRID)
            .bold_line_style(style::GRID)
            .draw()
            .map_err(e2s)?;
        for s in self.series {
            let line = s.colour.stroke_width(2);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 5, line))
                    .map_err(e2s)?;
            } else {
                chart.draw_series(LineSeries::new(pts, line)).map_err(e2s)?;
            }
        }
        let items: Vec<(Marker, String)> = self
            .series
            .iter()
            .map(|s| {
                let m = if s.dashed {
                    Marker::Dashed(s.colour)
                } else {
                    Marker::Line(s.colour, 2)
                };
                (m, s.label.to_string())
            })
            .collect();
        legend_row(&key, &items, (88, 18))?;
        Ok(())
    }
}
