//! Lines over a common x axis (the paper's Fig. 7 and 8), the legend in a
//! row under the plot so it never covers data. Both axes are ticked by
//! [`style::nice_ticks`]; a time axis ([`AxisKind::Seconds`]) labels each
//! tick with its unit.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::legend::{Marker, TITLE_H, fit_text, legend_row, title_plot_key};
use super::style::{self, LABEL, TICK, TimeUnit, nice_ticks, step_label, time_label};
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

/// What an axis's values are, for its tick labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    /// Plain numbers (the description gives the unit).
    Plain,
    /// Seconds: each label carries its unit (`200 ms`, `1.5 s`).
    Seconds,
}

/// A line plot.
pub struct Lines<'a> {
    /// Title.
    pub title: &'a str,
    /// X axis description.
    pub x_label: &'a str,
    /// What the x values are.
    pub x_kind: AxisKind,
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

/// A linear axis ticked at [`nice_ticks`]' values, not at plotters' own
/// (which would be a second tick rule).
struct Ticked {
    /// The axis's linear mapping.
    linear: RangedCoordf64,
    /// Where its ticks and grid lines are.
    ticks: Vec<f64>,
}

impl Ticked {
    fn new(range: Range<f64>, ticks: &style::Ticks) -> Self {
        Ticked {
            linear: range.into(),
            ticks: ticks.values.clone(),
        }
    }
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.linear.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, _hint: Hint) -> Vec<f64> {
        self.ticks.clone()
    }

    fn range(&self) -> Range<f64> {
        self.linear.range()
    }
}

impl Figure for Lines<'_> {
    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (plot, key) = title_plot_key(root, self.title, KEY_H)?;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let (xt, yt) = (nice_ticks(x0, x1), nice_ticks(y0, y1));
        let unit = TimeUnit::of_span(x0, x1);
        let x_label = |v: &f64| match self.x_kind {
            AxisKind::Plain => step_label(*v, xt.step),
            AxisKind::Seconds => time_label(*v, xt.step, unit),
        };
        let mut chart = ChartBuilder::on(&plot)
            .margin(12)
            .margin_right(40)
            .x_label_area_size(46)
            .y_label_area_size(76)
            .build_cartesian_2d(Ticked::new(x0..x1, &xt), Ticked::new(y0..y1, &yt))
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc(fit_text(self.x_label, W - 160, LABEL))
            .y_desc(fit_text(self.y_label, H - TITLE_H - KEY_H - 80, LABEL))
            .x_label_formatter(&x_label)
            .y_label_formatter(&|v| step_label(*v, yt.step))
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", LABEL))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::extents::{Element, extents};

    /// The x-axis tick labels a figure draws, left to right: the texts
    /// ending in ` ms` or ` s` on the lowest row of such texts.
    fn time_tick_labels(fig: &Lines<'_>) -> Vec<String> {
        let mut ticks: Vec<(i32, i32, String)> = extents(fig)
            .unwrap()
            .into_iter()
            .filter_map(|d| match d.element {
                Element::Text(t) if t.ends_with(" ms") || t.ends_with(" s") => {
                    Some((d.min.1, d.min.0, t))
                }
                _ => None,
            })
            .collect();
        ticks.sort_by_key(|(_, x, _)| *x);
        ticks.into_iter().map(|(_, _, t)| t).collect()
    }

    #[test]
    fn a_catch_figures_time_axis_has_increasing_labels_with_units() {
        let pts: Vec<(f64, f64)> = (0..=600)
            .map(|k| (k as f64 * 1e-3, (k as f64).sin()))
            .collect();
        let series = [Series {
            label: "x",
            points: &pts,
            colour: style::BLUE,
            dashed: false,
        }];
        let fig = Lines {
            title: "Estimate - true ball position",
            x_label: "time",
            x_kind: AxisKind::Seconds,
            y_label: "mm",
            series: &series,
        };
        let labels = time_tick_labels(&fig);
        let mut distinct = labels.clone();
        distinct.dedup();
        assert!(distinct.len() >= 4, "{labels:?}");
        let ms: Vec<f64> = labels
            .iter()
            .map(|l| l.trim_end_matches(" ms").parse().unwrap())
            .collect();
        assert!(ms.windows(2).all(|w| w[1] > w[0]), "{labels:?}");
        assert_eq!(ms.first(), Some(&0.0));
        assert_eq!(ms.last(), Some(&600.0));
    }
}
