//! Horizontal bars, one row per label (written whole on the left, the
//! first row at the top), in panels side by side that share the rows:
//! per-view RMS of a camera, and the catch study's table.

use plotters::coord::Shift;
use plotters::coord::ranged1d::SegmentedCoord;
use plotters::coord::types::{RangedCoordf64, RangedCoordusize};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::legend::{TITLE_H, title_plot_key};
use super::style::{self, LABEL, TICK, text_width};
use super::{Figure, e2s};

/// One panel of [`HBars`]: a value per row.
pub struct HBarPanel<'a> {
    /// Panel title.
    pub title: &'a str,
    /// Unit of the values (axis and value text).
    pub unit: &'a str,
    /// One value per row; `None` draws no bar and writes `-`.
    pub values: &'a [Option<f64>],
    /// Axis maximum (e.g. 100 for percentages); `None`: from the data.
    pub max: Option<f64>,
    /// A dashed line at this value; bars beyond it are drawn in red.
    pub threshold: Option<(f64, &'a str)>,
}

/// Bars in panels sharing their rows.
pub struct HBars<'a> {
    /// Title.
    pub title: &'a str,
    /// Row labels.
    pub labels: &'a [String],
    /// The panels.
    pub panels: &'a [HBarPanel<'a>],
}

/// A camera's RMS per view, with the worst-view limit (`ratio` times the
/// camera's RMS) as the dashed line: the report's and the window's.
pub struct ViewRmsBars<'a> {
    /// Title.
    pub title: &'a str,
    /// One label per view.
    pub labels: &'a [String],
    /// Each view's RMS, px.
    pub rms_px: &'a [Option<f64>],
    /// The camera's RMS over all its views, px.
    pub camera_rms_px: f64,
    /// The limit's factor.
    pub ratio: f64,
}

impl ViewRmsBars<'_> {
    /// The bars as [`HBars`], handed to `f`.
    fn with<R>(&self, f: impl FnOnce(&HBars<'_>) -> R) -> R {
        let limit = self.ratio * self.camera_rms_px;
        let key = format!("{} x the camera's RMS ({limit:.3} px)", self.ratio);
        let panels = [HBarPanel {
            title: "RMS",
            unit: "px",
            values: self.rms_px,
            max: None,
            threshold: (limit > 0.0 && limit.is_finite()).then_some((limit, key.as_str())),
        }];
        f(&HBars {
            title: self.title,
            labels: self.labels,
            panels: &panels,
        })
    }
}

impl Figure for ViewRmsBars<'_> {
    fn size(&self) -> (u32, u32) {
        self.with(|b| b.size())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        self.with(|b| b.draw(root))
    }
}

const PANEL_W: u32 = 440;
const ROW_H: u32 = 26;
const COLOURS: [RGBColor; 3] = [style::BLUE, style::ORANGE, style::GREEN];

impl HBars<'_> {
    fn label_w(&self) -> u32 {
        let chars = self
            .labels
            .iter()
            .map(|l| l.chars().count())
            .max()
            .unwrap_or(4);
        24 + text_width(chars, TICK)
    }

    fn key_h(&self) -> u32 {
        if self.panels.iter().any(|p| p.threshold.is_some()) {
            30
        } else {
            0
        }
    }
}

impl Figure for HBars<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.labels.len().max(1) as u32;
        (
            self.label_w() + PANEL_W * self.panels.len().max(1) as u32 + 10,
            TITLE_H + 40 + 56 + ROW_H * n + self.key_h(),
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (rest, key) = title_plot_key(root, self.title, self.key_h())?;
        let label_w = self.label_w();
        let breaks: Vec<u32> = (1..self.panels.len() as u32)
            .map(|k| label_w + PANEL_W * k)
            .collect();
        let areas = rest.split_by_breakpoints(&breaks, &[] as &[u32]);
        let n = self.labels.len().max(1);
        for (k, (panel, area)) in self.panels.iter().zip(&areas).enumerate() {
            let names = if k == 0 { self.labels } else { &[] };
            let y_area = if k == 0 { label_w } else { 10 };
            draw_panel(area, names, n, panel, COLOURS[k % COLOURS.len()], y_area)?;
        }
        if let Some(text) = self.panels.iter().find_map(|p| p.threshold.map(|(_, t)| t)) {
            super::legend::legend_row(
                &key,
                &[(super::legend::Marker::Dashed(BLACK), text.to_string())],
                (label_w as i32, 12),
            )?;
        }
        Ok(())
    }
}

/// A bar chart: value right, one row per label, top row first.
type BarChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<RangedCoordf64, SegmentedCoord<RangedCoordusize>>>;

/// One panel of [`HBars`].
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    labels: &[String],
    n: usize,
    panel: &HBarPanel<'_>,
    colour: RGBColor,
    label_w: u32,
) -> Result<(), String> {
    let data_max = panel
        .values
        .iter()
        .flatten()
        .copied()
        .fold(0.0_f64, f64::max);
    let thr = panel.threshold.map_or(0.0, |t| t.0);
    let top = panel.max.unwrap_or(data_max.max(thr) * 1.15).max(1e-6);
    let mut chart = bar_axes(area, labels, n, panel, label_w, top)?;
    draw_bars(&mut chart, n, panel, colour, top)?;
    if let Some((t, _)) = panel.threshold.filter(|t| t.0 <= top) {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(t, SegmentValue::Exact(0)), (t, SegmentValue::Exact(n))],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(e2s)?;
    }
    Ok(())
}

/// The panel's caption, value axis up to `top` and row labels.
fn bar_axes<'a, DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    labels: &[String],
    n: usize,
    panel: &HBarPanel<'_>,
    label_w: u32,
    top: f64,
) -> Result<BarChart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} ({})", panel.title, panel.unit),
            ("sans-serif", LABEL),
        )
        .margin(8)
        .x_label_area_size(48)
        .y_label_area_size(label_w)
        .build_cartesian_2d(0.0..top, (0..n - 1).into_segmented())
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n)
        .label_style(("sans-serif", TICK))
        .axis_desc_style(("sans-serif", LABEL))
        .y_label_formatter(&|v| match v {
            SegmentValue::CenterOf(j) if *j < n => {
                labels.get(n - 1 - j).cloned().unwrap_or_default()
            }
            _ => String::new(),
        })
        .x_labels(6)
        .x_label_formatter(&|v| style::axis_label(*v))
        .x_desc(panel.unit)
        .light_line_style(RGBColor(245, 245, 245))
        .bold_line_style(style::GRID)
        .draw()
        .map_err(e2s)?;
    Ok(chart)
}

/// The bars (above the threshold in the warning colour) and their values.
fn draw_bars<DB: DrawingBackend>(
    chart: &mut BarChart<'_, DB>,
    n: usize,
    panel: &HBarPanel<'_>,
    colour: RGBColor,
    top: f64,
) -> Result<(), String> {
    let row = |k: usize| n - 1 - k;
    chart
        .draw_series(panel.values.iter().enumerate().filter_map(|(k, v)| {
            let v = (*v)?.clamp(0.0, top);
            let c = if panel.threshold.is_some_and(|t| v > t.0) {
                style::WARN
            } else {
                colour
            };
            let mut r = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(row(k))),
                    (v, SegmentValue::Exact(row(k) + 1)),
                ],
                c.filled(),
            );
            r.set_margin(3, 3, 0, 0);
            Some(r)
        }))
        .map_err(e2s)?;
    chart
        .draw_series(panel.values.iter().enumerate().map(|(k, v)| {
            let text = v.map_or("-".to_string(), style::two_digits);
            let x = v.unwrap_or(0.0).clamp(0.0, top);
            // Inside the bar's end when the bar is long, after it otherwise.
            let inside = x > 0.75 * top;
            let (dx, hpos, c) = if inside {
                (-4, HPos::Right, WHITE)
            } else {
                (4, HPos::Left, BLACK)
            };
            let style = ("sans-serif", TICK)
                .into_font()
                .color(&c)
                .pos(Pos::new(hpos, VPos::Center));
            EmptyElement::at((x, SegmentValue::CenterOf(row(k)))) + Text::new(text, (dx, 0), style)
        }))
        .map_err(e2s)?;
    Ok(())
}
