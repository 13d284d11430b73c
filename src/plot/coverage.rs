//! The picture of where in the image a camera saw corners: the
//! [`CoverageGrid`] (a judgement concept, computed in
//! [`crate::validation::coverage`]) drawn cell by cell.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::image_axes::{ImageMargins, image_border, image_chart};
use super::legend::{COLOUR_BAR_W, ColourBar, Marker, TITLE_H, legend_row, title_plot_key};
use super::style::{self, nice_ticks, ramp};
use super::{Figure, e2s};
use crate::validation::CoverageGrid;

/// The picture of a [`CoverageGrid`].
pub struct CoverageMap<'a> {
    /// Title.
    pub title: &'a str,
    /// The grid.
    pub grid: &'a CoverageGrid,
}

const KEY_H: u32 = 40;

impl CoverageMap<'_> {
    fn plot_size(&self) -> (u32, u32) {
        let (w, h) = (
            f64::from(self.grid.resolution[0].max(1)),
            f64::from(self.grid.resolution[1].max(1)),
        );
        let s = (560.0 / w).min(380.0 / h);
        ((w * s).round() as u32, (h * s).round() as u32)
    }
}

impl Figure for CoverageMap<'_> {
    fn size(&self) -> (u32, u32) {
        let (pw, ph) = self.plot_size();
        (pw + 64 + 24 + COLOUR_BAR_W, TITLE_H + ph + 46 + 24 + KEY_H)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (cw, _) = self.size();
        let (_, ph) = self.plot_size();
        let (upper, key) = title_plot_key(root, self.title, KEY_H)?;
        let (plot, bar) = upper.split_horizontally(cw - COLOUR_BAR_W);
        let g = self.grid;
        let top = g.views.iter().copied().max().unwrap_or(0).max(1) as f64;
        let (w, h) = (f64::from(g.resolution[0]), f64::from(g.resolution[1]));
        let margins = ImageMargins {
            all: 12,
            top: 12,
            right: 40,
            x_labels: 46,
            y_labels: 64,
        };
        let mut chart = image_chart(&plot, g.resolution, margins, false)?;
        let (du, dv) = (w / g.cols as f64, h / g.rows as f64);
        let cells = (0..g.rows).flat_map(|r| (0..g.cols).map(move |c| (c, r)));
        chart
            .draw_series(cells.map(|(c, r)| {
                let n = g.views[r * g.cols + c];
                let colour = if n == 0 {
                    style::MISSING
                } else {
                    ramp(n as f64 / top)
                };
                let (x0, y0) = (c as f64 * du - 0.5, r as f64 * dv - 0.5);
                Rectangle::new([(x0, y0), (x0 + du, y0 + dv)], colour.filled())
            }))
            .map_err(e2s)?;
        image_border(&mut chart, g.resolution)?;
        // Whole numbers of views only.
        let ticks = nice_ticks(0.0, top)
            .values
            .into_iter()
            .filter(|v| v.fract() == 0.0)
            .map(|v| (v / top, format!("{v:.0}")))
            .collect();
        let colour_bar = ColourBar {
            title: "views with corners".into(),
            ticks,
            mark: None,
        };
        colour_bar.draw(&bar, 12, 12 + ph as i32)?;
        let items = [(
            Marker::Swatch(style::MISSING),
            format!(
                "no corner: {:.0} % of cells, {:.0} % of the border ring",
                100.0 * (1.0 - g.covered_fraction()),
                100.0 * (1.0 - g.border_fraction())
            ),
        )];
        legend_row(&key, &items, (70, 18))?;
        Ok(())
    }
}
