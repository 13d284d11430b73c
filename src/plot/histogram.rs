//! The histogram of one camera's residual lengths against what the
//! estimated corner noise predicts: with Gaussian noise of `sigma` px per
//! axis the length follows a Rayleigh law, so the expected count in
//! `[a, b)` of `N` corners is `N (exp(-a^2 / 2 sigma^2) - exp(-b^2 / 2 sigma^2))`.
//! A model that fits puts the bars on the line; a heavy right tail is
//! what the noise does not explain.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::legend::{Marker, legend_row, title_plot_key};
use super::style::{self, LABEL, TICK, nice_ceil, two_digits};
use super::{Figure, e2s};

/// A residual histogram.
pub struct ResidualHistogram<'a> {
    /// Title.
    pub title: &'a str,
    /// Residual lengths, px.
    pub norms_px: &'a [f64],
    /// The corner noise, px per axis (`None`: no expected line).
    pub noise_sigma_px: Option<f64>,
}

const BINS: usize = 30;
const W: u32 = 860;
const H: u32 = 400;
const KEY_H: u32 = 56;

impl ResidualHistogram<'_> {
    /// The x axis' end, px: the 99th percentile of the lengths or four
    /// sigmas, whichever is larger, rounded up to 1-2-5.
    pub fn x_max(&self) -> f64 {
        let mut v: Vec<f64> = self
            .norms_px
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        let p99 = v
            .get(((v.len().max(1) - 1) as f64 * 0.99).round() as usize)
            .copied()
            .unwrap_or(1.0);
        nice_ceil(p99.max(4.0 * self.noise_sigma_px.unwrap_or(0.0)).max(1e-6))
    }

    /// Counts per bin and beyond the last.
    fn counts(&self, x_max: f64) -> (Vec<usize>, usize) {
        let mut counts = vec![0usize; BINS];
        let mut over = 0;
        for r in self.norms_px.iter().filter(|x| x.is_finite()) {
            let k = (r / x_max * BINS as f64).floor();
            if k >= BINS as f64 {
                over += 1;
            } else {
                counts[k.max(0.0) as usize] += 1;
            }
        }
        (counts, over)
    }

    /// The Rayleigh law's expected count per bin.
    fn expected(&self, x_max: f64, sigma: f64) -> Vec<f64> {
        let n = self.norms_px.iter().filter(|x| x.is_finite()).count() as f64;
        let cdf = |r: f64| 1.0 - (-r * r / (2.0 * sigma * sigma)).exp();
        let step = x_max / BINS as f64;
        (0..BINS)
            .map(|k| n * (cdf((k + 1) as f64 * step) - cdf(k as f64 * step)))
            .collect()
    }
}

impl Figure for ResidualHistogram<'_> {
    fn size(&self) -> (u32, u32) {
        (W, H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (plot, key) = title_plot_key(root, self.title, KEY_H)?;
        let x_max = self.x_max();
        let (counts, over) = self.counts(x_max);
        let expected = self
            .noise_sigma_px
            .filter(|s| *s > 0.0)
            .map(|s| self.expected(x_max, s));
        let top = counts
            .iter()
            .map(|c| *c as f64)
            .chain(expected.iter().flatten().copied())
            .fold(1.0_f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(&plot)
            .margin(12)
            .margin_right(40)
            .x_label_area_size(46)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..x_max, 0.0..top)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("|residual| (px)")
            .y_desc("corners")
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", LABEL))
            .x_labels(8)
            .y_labels(5)
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_label_formatter(&|v| style::axis_label(*v))
            .light_line_style(style::GRID)
            .bold_line_style(style::GRID)
            .draw()
            .map_err(e2s)?;
        let step = x_max / BINS as f64;
        chart
            .draw_series(counts.iter().enumerate().map(|(k, c)| {
                let x = k as f64 * step;
                let mut r = Rectangle::new([(x, 0.0), (x + step, *c as f64)], style::BLUE.filled());
                r.set_margin(0, 0, 1, 1);
                r
            }))
            .map_err(e2s)?;
        if let Some(e) = &expected {
            let pts = e
                .iter()
                .enumerate()
                .map(|(k, v)| ((k as f64 + 0.5) * step, *v));
            chart
                .draw_series(LineSeries::new(pts, style::ORANGE.stroke_width(3)))
                .map_err(e2s)?;
        }
        self.key(&key, over, x_max)
    }
}

impl ResidualHistogram<'_> {
    /// The legend: corners, the expected law, the corners past the axis.
    fn key<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        over: usize,
        x_max: f64,
    ) -> Result<(), String> {
        let n = self.norms_px.len();
        let mut items = vec![(Marker::Swatch(style::BLUE), format!("{n} corners"))];
        if let Some(s) = self.noise_sigma_px {
            items.push((
                Marker::Line(style::ORANGE, 3),
                format!("expected from corner noise {} px per axis", two_digits(s)),
            ));
        }
        if over > 0 {
            items.push((
                Marker::Swatch(style::WARN),
                format!("{over} beyond {} px", two_digits(x_max)),
            ));
        }
        legend_row(area, &items, (70, 24)).map(|_| ())
    }
}
