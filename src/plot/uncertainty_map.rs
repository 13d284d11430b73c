//! A projection uncertainty map (mrcal's): the worst-direction sigma of
//! every grid cell as an image-shaped heat map on a logarithmic colour
//! scale, the image border, a colour bar with 1-2-5 ticks, and the corner
//! noise drawn as a red contour line (cells above it lie outside).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::image_axes::{ImageMargins, image_border, image_chart};
use super::legend::{COLOUR_BAR_W, ColourBar, title_line};
use super::style::{LABEL, TICK, ramp, tick_label, two_digits};
use super::{Figure, e2s};
use crate::projection_uncertainty::UncertaintyMap;

/// The logarithmic colour scale of [`UncertaintyMapFigure`]:
/// `t = (log10 s - log10 lo) / (log10 hi - log10 lo)`, clamped to `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LogScale {
    lo: f64,
    hi: f64,
}

impl LogScale {
    /// `hi` = the worst finite sigma (or the noise, if larger); `lo` = the
    /// larger of the 1st percentile of the finite sigmas and `worst / 1000`,
    /// lowered to show the noise level and to span at least one decade.
    fn of(sigma_px: &[f64], noise_px: Option<f64>) -> LogScale {
        let mut s: Vec<f64> = sigma_px
            .iter()
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        s.sort_by(f64::total_cmp);
        let worst = s.last().copied().unwrap_or(1e-9);
        let p1 = s[((s.len().max(1) - 1) as f64 * 0.01).round() as usize..]
            .first()
            .copied()
            .unwrap_or(worst);
        let noise = noise_px.filter(|n| n.is_finite() && *n > 0.0);
        let hi = worst.max(noise.unwrap_or(0.0)).max(1e-9);
        let mut lo = p1.max(worst / 1000.0);
        if let Some(n) = noise {
            lo = lo.min(n / 1.25);
        }
        LogScale {
            lo: lo.min(hi / 10.0),
            hi,
        }
    }

    /// Where `s` falls on the scale, `0..=1`.
    fn t(&self, s: f64) -> f64 {
        ((s.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())).clamp(0.0, 1.0)
    }

    /// The 1-2-5 decade ticks within `lo..=hi`.
    fn ticks(&self) -> Vec<f64> {
        let (a, b) = (
            self.lo.log10().floor() as i32,
            self.hi.log10().ceil() as i32,
        );
        (a..=b)
            .flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d)))
            .filter(|v| *v >= self.lo * (1.0 - 1e-9) && *v <= self.hi * (1.0 + 1e-9))
            .collect()
    }
}

/// A projection uncertainty map as an image-shaped heat map (worst-direction
/// sigma per grid cell) on a logarithmic colour scale, with the image
/// border, a colour bar labelled "projection sigma (px, log scale)" with
/// 1-2-5 ticks, the range in the title, and, when `residual_rms_px` is
/// given, the level drawn as a red contour line (cell edges between cells
/// above and at-or-below it), marked on the colour bar and explained in a
/// legend line under the plot.
pub struct UncertaintyMapFigure<'a> {
    /// Title (the range is appended).
    pub title: &'a str,
    /// The map.
    pub map: &'a UncertaintyMap,
    /// The contour level, px: the calibration's residual RMS (2-D), if
    /// known.
    pub residual_rms_px: Option<f64>,
}

impl UncertaintyMapFigure<'_> {
    fn image_area(&self) -> (u32, u32) {
        let (w, h) = (
            f64::from(self.map.resolution[0]),
            f64::from(self.map.resolution[1]),
        );
        let scale = (760.0 / w).min(500.0 / h).max(0.2);
        ((w * scale) as u32 + 95, (h * scale) as u32 + 110)
    }

    fn legend_h(&self) -> u32 {
        if self.residual_rms_px.is_some() {
            32
        } else {
            0
        }
    }
}

impl Figure for UncertaintyMapFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let (iw, ch) = self.image_area();
        (iw + COLOUR_BAR_W + 40, ch + self.legend_h())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (iw, ch) = self.image_area();
        let (w, _) = self.size();
        let colours = LogScale::of(&self.map.sigma_px, self.residual_rms_px);
        let title = format!("{} (range {:.2} m)", self.title, self.map.range_m);
        let (top, bottom) = root.split_vertically(ch);
        let (left, right) = top.split_horizontally(iw);
        heat_map(&left, &title, self.map, colours, self.residual_rms_px)?;
        let bar = ColourBar {
            title: "projection sigma (px, log)".into(),
            ticks: colours
                .ticks()
                .into_iter()
                .map(|v| (colours.t(v), tick_label(v)))
                .collect(),
            mark: self
                .residual_rms_px
                .map(|n| (colours.t(n), format!("RMS {}", two_digits(n)))),
        };
        bar.draw(&right, 52, ch as i32 - 56)?;
        match self.residual_rms_px {
            Some(n) => noise_legend(&bottom, n, w),
            None => Ok(()),
        }
    }
}

/// The heat map of [`UncertaintyMapFigure`] with the noise contour and border.
fn heat_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    map: &UncertaintyMap,
    colours: LogScale,
    noise_px: Option<f64>,
) -> Result<(), String> {
    title_line(
        area,
        title,
        (10, 16),
        area.dim_in_pixel().0.saturating_sub(20),
    )?;
    let margins = ImageMargins {
        all: 10,
        top: 34,
        right: 24,
        x_labels: 40,
        y_labels: 60,
    };
    let mut chart = image_chart(area, map.resolution, margins, false)?;
    let cells = (0..map.rows).flat_map(|r| (0..map.cols).map(move |c| (c, r)));
    chart
        .draw_series(cells.map(|(c, r)| {
            let s = map.sigma_px[r * map.cols + c];
            let colour = if s.is_finite() {
                ramp(colours.t(s))
            } else {
                RGBColor(210, 210, 210)
            };
            Rectangle::new(cell_rect(map, c, r), colour.filled())
        }))
        .map_err(e2s)?;
    if let Some(n) = noise_px {
        let segments = noise_contour(map, n);
        // A white halo under the red line keeps it visible on every colour.
        for (colour, width) in [(WHITE, 4), (RED, 2)] {
            chart
                .draw_series(
                    segments
                        .iter()
                        .map(|s| PathElement::new(s.to_vec(), colour.stroke_width(width))),
                )
                .map_err(e2s)?;
        }
    }
    image_border(&mut chart, map.resolution)
}

/// The pixel rectangle of grid cell `(col, row)`: half a grid step either
/// side of its pixel, clipped to the image.
fn cell_rect(map: &UncertaintyMap, col: usize, row: usize) -> [(f64, f64); 2] {
    let (w, h) = (f64::from(map.resolution[0]), f64::from(map.resolution[1]));
    let (du, dv) = (
        0.5 * (w - 1.0) / (map.cols.max(2) - 1) as f64,
        0.5 * (h - 1.0) / (map.rows.max(2) - 1) as f64,
    );
    let [u, v] = map.pixel(col, row);
    [
        ((u - du).max(-0.5), (v - dv).max(-0.5)),
        ((u + du).min(w - 0.5), (v + dv).min(h - 0.5)),
    ]
}

/// The contour of the noise level: the cell edges (pixel segments) between
/// two finite neighbours of which exactly one has sigma above `noise_px`.
fn noise_contour(map: &UncertaintyMap, noise_px: f64) -> Vec<[(f64, f64); 2]> {
    let over = |c: usize, r: usize| {
        let s = map.sigma_px[r * map.cols + c];
        s.is_finite().then_some(s > noise_px)
    };
    let crosses = |a: Option<bool>, b: Option<bool>| matches!((a, b), (Some(x), Some(y)) if x != y);
    let mut segments = Vec::new();
    for r in 0..map.rows {
        for c in 0..map.cols {
            let [(x0, y0), (x1, y1)] = cell_rect(map, c, r);
            if c + 1 < map.cols && crosses(over(c, r), over(c + 1, r)) {
                segments.push([(x1, y0), (x1, y1)]);
            }
            if r + 1 < map.rows && crosses(over(c, r), over(c, r + 1)) {
                segments.push([(x0, y1), (x1, y1)]);
            }
        }
    }
    segments
}

/// The legend line under [`UncertaintyMapFigure`], font shrunk to fit `width`.
fn noise_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    noise_px: f64,
    width: u32,
) -> Result<(), String> {
    let text = format!(
        "red line: sigma = residual RMS {} px; outside it sigma is larger",
        two_digits(noise_px)
    );
    // DejaVu Sans Mono advances 0.6 em per character.
    let size = (f64::from(width.saturating_sub(50)) / (0.61 * text.len() as f64))
        .clamp(f64::from(TICK), f64::from(LABEL));
    area.draw(&PathElement::new(
        vec![(10, 12), (34, 12)],
        RED.stroke_width(2),
    ))
    .map_err(e2s)?;
    let style = ("sans-serif", size)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    area.draw(&Text::new(text, (42, 12), style)).map_err(e2s)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_scale_ticks_and_noise_contour() {
        // sigma = 0.01 px at the centre column rising to 1 px at the edges.
        let (cols, rows) = (11usize, 5usize);
        let sigma: Vec<f64> = (0..rows * cols)
            .map(|k| 10f64.powf(-2.0 + 2.0 * ((k % cols) as f64 - 5.0).abs() / 5.0))
            .collect();
        let s = LogScale::of(&sigma, Some(0.1));
        assert!(
            (s.hi - 1.0).abs() < 1e-12 && (s.lo - 0.01).abs() < 1e-12,
            "{s:?}"
        );
        assert!((s.t(0.1) - 0.5).abs() < 1e-12);
        let ticks: Vec<String> = s.ticks().into_iter().map(tick_label).collect();
        assert_eq!(ticks, ["0.01", "0.02", "0.05", "0.1", "0.2", "0.5", "1"]);
        let map = crate::projection_uncertainty::UncertaintyMap {
            range_m: 0.3,
            step_px: 10.0,
            cols,
            rows,
            resolution: [101, 41],
            covariance: vec![None; sigma.len()],
            sigma_px: sigma,
            median_px: 0.1,
            worst_px: 1.0,
            worst_at: [0.0, 0.0],
        };
        // Above 0.1 px: columns 0..=2 and 8..=10 (|c - 5| > 2.5); one
        // vertical edge per row on each side, nothing horizontal.
        let segs = noise_contour(&map, 0.1);
        assert_eq!(segs.len(), 2 * rows, "{segs:?}");
        for [(xa, ya), (xb, yb)] in &segs {
            assert_eq!(xa, xb);
            assert!((xa - 25.0).abs() < 1e-9 || (xa - 75.0).abs() < 1e-9, "{xa}");
            assert!((yb - ya - 10.0).abs() < 1e-9 || ya.min(*yb) < 0.0 || yb.max(*ya) > 40.0);
        }
    }
}
