//! The residual vector field of one camera over its image (mrcal's
//! residual picture): an arrow per corner from where it was seen towards
//! where the model puts it, magnified by a factor the report chooses once
//! for every camera, coloured by its length with a colour bar, the image
//! border drawn, outliers and corners the model cannot project marked
//! apart, and a scale bar in the key under the plot.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::image_axes::{ImageMargins, image_border, image_chart};
use super::legend::{
    COLOUR_BAR_W, ColourBar, Marker, TITLE_H, legend_row, text_line, title_plot_key,
};
use super::style::{self, LABEL, WARN, nice_floor, nice_ticks, ramp, step_label, tick_label};
use super::{Figure, e2s};

/// How a corner is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CornerMark {
    /// Within what the corner noise explains: an arrow.
    Inlier,
    /// Beyond it: an arrow and a cross.
    Outlier,
    /// The model cannot project it: a triangle, no arrow.
    Lost,
}

/// One corner of a [`ResidualField`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldCorner {
    /// Where it was seen, image px.
    pub pixel: [f64; 2],
    /// Predicted minus seen, px.
    pub residual: [f64; 2],
    /// How it is drawn.
    pub mark: CornerMark,
}

/// A residual vector field.
pub struct ResidualField<'a> {
    /// Title (the camera's name and what it shows).
    pub title: &'a str,
    /// Image size.
    pub resolution: [u32; 2],
    /// The corners.
    pub corners: &'a [FieldCorner],
    /// Canvas px drawn per px of residual (the same on every plot of a
    /// report, so that panels compare).
    pub magnify: f64,
    /// The colour bar's top, px of residual.
    pub colour_max_px: f64,
    /// The outlier threshold, px (named in the key).
    pub outlier_px: Option<f64>,
}

/// Plot area: the image scaled to fit this box, px.
const PLOT_MAX: (f64, f64) = (760.0, 500.0);
const Y_LABELS: u32 = 64;
const X_LABELS: u32 = 46;
const KEY_H: u32 = 64;
const MARGIN: u32 = 12;

impl ResidualField<'_> {
    /// Image px to canvas px.
    fn scale(&self) -> f64 {
        let (w, h) = (
            f64::from(self.resolution[0].max(1)),
            f64::from(self.resolution[1].max(1)),
        );
        (PLOT_MAX.0 / w).min(PLOT_MAX.1 / h)
    }

    fn plot_size(&self) -> (u32, u32) {
        let s = self.scale();
        (
            (f64::from(self.resolution[0].max(1)) * s).round() as u32,
            (f64::from(self.resolution[1].max(1)) * s).round() as u32,
        )
    }

    /// The scale bar's length in residual px: a 1-2-5 value drawn at most
    /// 160 canvas px long.
    pub fn scale_bar_px(&self) -> f64 {
        nice_floor(160.0 / self.magnify.max(1e-9))
    }

    /// A corner's mark as drawn: a residual that is not finite is drawn as
    /// not projected (no arrow to draw).
    fn mark_of(c: &FieldCorner) -> CornerMark {
        if c.residual.iter().all(|r| r.is_finite()) {
            c.mark
        } else {
            CornerMark::Lost
        }
    }

    /// The arrow's tip in image px, cut at the image border; whether it
    /// was cut.
    fn tip(&self, c: &FieldCorner) -> ([f64; 2], bool) {
        let k = self.magnify / self.scale();
        let (w, h) = (
            f64::from(self.resolution[0]) - 0.5,
            f64::from(self.resolution[1]) - 0.5,
        );
        let [x, y] = c.pixel;
        let [dx, dy] = [c.residual[0] * k, c.residual[1] * k];
        // The largest f in [0, 1] keeping p + f d inside [-0.5, w] x [-0.5, h].
        let mut f: f64 = 1.0;
        for (p, d, hi) in [(x, dx, w), (y, dy, h)] {
            if p + d > hi {
                f = f.min((hi - p) / d);
            }
            if p + d < -0.5 {
                f = f.min((-0.5 - p) / d);
            }
        }
        let f = f.clamp(0.0, 1.0);
        ([x + f * dx, y + f * dy], f < 1.0)
    }
}

impl Figure for ResidualField<'_> {
    fn size(&self) -> (u32, u32) {
        let (pw, ph) = self.plot_size();
        (
            pw + Y_LABELS + 2 * MARGIN + COLOUR_BAR_W,
            TITLE_H + ph + X_LABELS + 2 * MARGIN + KEY_H,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (cw, _) = self.size();
        let (_, ph) = self.plot_size();
        let (upper, key) = title_plot_key(root, self.title, KEY_H)?;
        let (plot, bar) = upper.split_horizontally(cw - COLOUR_BAR_W);
        let cut = self.draw_plot(&plot)?;
        let colour_bar = ColourBar {
            title: "|residual| (px)".into(),
            ticks: linear_ticks(self.colour_max_px),
            mark: None,
        };
        colour_bar.draw(&bar, MARGIN as i32, (MARGIN + ph) as i32)?;
        self.draw_key(&key, cut)
    }
}

/// The colour bar's ticks over `0..=max` ([`nice_ticks`]), as
/// `(t, label)`.
fn linear_ticks(max: f64) -> Vec<(f64, String)> {
    let max = max.max(1e-9);
    let t = nice_ticks(0.0, max);
    t.values
        .iter()
        .map(|&v| {
            (
                v / max,
                if v == 0.0 {
                    "0".into()
                } else {
                    step_label(v, t.step)
                },
            )
        })
        .collect()
}

impl ResidualField<'_> {
    /// The image with its arrows; returns how many arrows were cut at the
    /// image border.
    fn draw_plot<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<usize, String> {
        let mut chart = image_chart(
            area,
            self.resolution,
            ImageMargins {
                all: MARGIN,
                top: MARGIN,
                right: MARGIN,
                x_labels: X_LABELS,
                y_labels: Y_LABELS,
            },
            true,
        )?;
        let mut cut = 0;
        // A corner whose pixel is not finite has nowhere to be drawn.
        let placed = self
            .corners
            .iter()
            .filter(|c| c.pixel.iter().all(|p| p.is_finite()));
        for c in placed.clone() {
            let n = c.residual[0].hypot(c.residual[1]);
            let colour = ramp(n / self.colour_max_px.max(1e-9));
            let p = (c.pixel[0], c.pixel[1]);
            if Self::mark_of(c) == CornerMark::Lost {
                continue;
            }
            let (q, was_cut) = self.tip(c);
            cut += usize::from(was_cut);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![p, (q[0], q[1])],
                    colour.stroke_width(2),
                )))
                .map_err(e2s)?;
            chart
                .draw_series(std::iter::once(Circle::new(p, 2, colour.filled())))
                .map_err(e2s)?;
        }
        // Marks above every arrow.
        for c in placed {
            let p = (c.pixel[0], c.pixel[1]);
            match Self::mark_of(c) {
                CornerMark::Inlier => {}
                CornerMark::Outlier => {
                    chart
                        .draw_series(std::iter::once(Cross::new(p, 4, WARN.stroke_width(2))))
                        .map_err(e2s)?;
                }
                CornerMark::Lost => {
                    chart
                        .draw_series(std::iter::once(TriangleMarker::new(
                            p,
                            5,
                            BLACK.stroke_width(1),
                        )))
                        .map_err(e2s)?;
                }
            }
        }
        image_border(&mut chart, self.resolution)?;
        Ok(cut)
    }

    /// The key under the plot: the scale bar and what each mark means.
    fn draw_key<DB: DrawingBackend>(
        &self,
        key: &DrawingArea<DB, Shift>,
        cut: usize,
    ) -> Result<(), String> {
        let x0 = (MARGIN + Y_LABELS) as i32;
        let bar_px = self.scale_bar_px();
        let len = (bar_px * self.magnify).round() as i32;
        let y = 16;
        key.draw(&PathElement::new(
            vec![(x0, y), (x0 + len, y)],
            BLACK.stroke_width(3),
        ))
        .map_err(e2s)?;
        for x in [x0, x0 + len] {
            key.draw(&PathElement::new(
                vec![(x, y - 6), (x, y + 6)],
                BLACK.stroke_width(2),
            ))
            .map_err(e2s)?;
        }
        text_line(
            key,
            &format!(
                "= {} px of residual (arrows x{:.0})",
                tick_label(bar_px),
                self.magnify
            ),
            (x0 + len + 10, y),
            LABEL,
            BLACK,
        )?;
        let n = |m: CornerMark| {
            self.corners
                .iter()
                .filter(|c| Self::mark_of(c) == m)
                .count()
        };
        let mut items = vec![(
            Marker::Dot(ramp(0.5)),
            format!("{} corners", self.corners.len()),
        )];
        if let Some(t) = self.outlier_px {
            items.push((
                Marker::Cross(WARN),
                format!("{} beyond {} px", n(CornerMark::Outlier), tick_label_any(t)),
            ));
        }
        if n(CornerMark::Lost) > 0 {
            items.push((
                Marker::Triangle(BLACK),
                format!("{} not projected", n(CornerMark::Lost)),
            ));
        }
        if cut > 0 {
            items.push((Marker::Line(BLACK, 1), format!("{cut} cut at the border")));
        }
        legend_row(key, &items, (x0 - 6, 44))?;
        Ok(())
    }
}

/// A threshold to two significant digits.
fn tick_label_any(v: f64) -> String {
    style::two_digits(v)
}
