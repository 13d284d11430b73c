//! Pictures a person would rather look at than read: residual vector
//! fields, per-view bar charts, and time series (the paper's Fig. 7 and 8).
//!
//! Drawn with plotters into an RGB buffer (the font is embedded: DejaVu
//! Sans Mono, `assets/fonts`), encoded as PNG with `image`, written
//! atomically.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::fsutil::write_atomic;

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("plotting {path}: {message}")]
    Draw {
        /// Output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Writing failed.
    #[error("writing {path}: {message}")]
    Write {
        /// Output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSansMono.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // A failure leaves text undrawn; the charts are still written.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws into a `w x h` RGB canvas with `draw` and writes it as PNG.
pub fn render_png(
    path: &Path,
    w: u32,
    h: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), PlotError> {
    register_font();
    let mut buf = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| PlotError::Draw {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        draw(&root).map_err(|message| PlotError::Draw {
            path: path.to_path_buf(),
            message,
        })?;
        root.present().map_err(|e| PlotError::Draw {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| PlotError::Draw {
        path: path.to_path_buf(),
        message: "canvas size mismatch".into(),
    })?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| PlotError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    write_atomic(path, &bytes).map_err(|e| PlotError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// A residual vector field over a camera's image: each corner an arrow
/// from where it was seen to where the model puts it, magnified by
/// `magnify` (the scale bar says by how much); colour by size.
pub fn residual_field(
    path: &Path,
    title: &str,
    resolution: [u32; 2],
    vectors: &[([f64; 2], [f64; 2])],
    magnify: f64,
) -> Result<(), PlotError> {
    let (w, h) = (resolution[0] as f64, resolution[1] as f64);
    let scale = (900.0 / w).min(600.0 / h).max(0.5);
    let (cw, ch) = ((w * scale) as u32 + 80, (h * scale) as u32 + 110);
    let max = vectors
        .iter()
        .map(|(_, r)| r[0].hypot(r[1]))
        .fold(0.0_f64, f64::max)
        .max(1e-9);
    render_png(path, cw, ch, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..w, h..0.0)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc("u (px)")
            .y_desc("v (px)")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e2s)?;
        for (p, r) in vectors {
            let n = r[0].hypot(r[1]) / max;
            let colour = RGBColor(
                (40.0 + 215.0 * n) as u8,
                (120.0 * (1.0 - n)) as u8,
                (200.0 * (1.0 - n)) as u8,
            );
            let q = (p[0] + r[0] * magnify, p[1] + r[1] * magnify);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(p[0], p[1]), q],
                    colour.stroke_width(1),
                )))
                .map_err(e2s)?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (p[0], p[1]),
                    2,
                    colour.filled(),
                )))
                .map_err(e2s)?;
        }
        // Scale bar: one pixel of residual.
        let y = h * 0.95;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(w * 0.05, y), (w * 0.05 + magnify, y)],
                BLACK.stroke_width(3),
            )))
            .map_err(e2s)?
            .label(format!("1 px residual (x{magnify:.0}); max {max:.2} px"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(e2s)?;
        Ok(())
    })
}

/// A bar per view (RMS residual, px), with a dashed line at `threshold`.
pub fn view_bars(
    path: &Path,
    title: &str,
    labels: &[String],
    values: &[f64],
    threshold: Option<f64>,
) -> Result<(), PlotError> {
    let n = values.len().max(1);
    let top = values
        .iter()
        .copied()
        .fold(0.0_f64, f64::max)
        .max(threshold.unwrap_or(0.0))
        * 1.15
        + 1e-6;
    let width = (60 + 22 * n as u32).clamp(420, 1600);
    render_png(path, width, 360, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..n as f64, 0.0..top)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n.min(25))
            .x_label_formatter(&|x| {
                let k = x.floor() as usize;
                labels.get(k).map(|l| short_label(l)).unwrap_or_default()
            })
            .y_desc("RMS (px)")
            .draw()
            .map_err(e2s)?;
        chart
            .draw_series(values.iter().enumerate().map(|(k, v)| {
                let over = threshold.is_some_and(|t| *v > t);
                let c = if over {
                    RGBColor(220, 60, 40)
                } else {
                    RGBColor(60, 120, 200)
                };
                Rectangle::new([(k as f64 + 0.1, 0.0), (k as f64 + 0.9, *v)], c.filled())
            }))
            .map_err(e2s)?;
        if let Some(t) = threshold {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, t), (n as f64, t)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(e2s)?;
        }
        Ok(())
    })
}

/// One panel of [`hbar_panels`]: a value per row.
pub struct HBarPanel<'a> {
    /// Panel title.
    pub title: &'a str,
    /// Unit of the values (axis and value text).
    pub unit: &'a str,
    /// One value per row; `None` draws no bar and writes `-`.
    pub values: &'a [Option<f64>],
    /// Axis maximum (e.g. 100 for percentages); `None`: from the data.
    pub max: Option<f64>,
}

const PANEL_COLOURS: [RGBColor; 3] = [
    RGBColor(60, 120, 200),
    RGBColor(220, 130, 40),
    RGBColor(60, 160, 90),
];

/// Horizontal bars, one row per label (the first at the top), in panels
/// side by side that share the rows (the labels on the first); each bar
/// has its value written at its end.
pub fn hbar_panels(
    path: &Path,
    title: &str,
    labels: &[String],
    panels: &[HBarPanel<'_>],
) -> Result<(), PlotError> {
    let n = labels.len().max(1);
    let label_w = 20 + 8 * labels.iter().map(|l| l.chars().count()).max().unwrap_or(4) as u32;
    let panel_w = 440u32;
    let width = label_w + panel_w * panels.len().max(1) as u32;
    let height = 110 + 24 * n as u32;
    let breaks: Vec<u32> = (1..panels.len() as u32)
        .map(|k| label_w + panel_w * k)
        .collect();
    render_png(path, width, height, |root| {
        let root = root.titled(title, ("sans-serif", 17)).map_err(e2s)?;
        let areas = root.split_by_breakpoints(&breaks, &[] as &[u32]);
        for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
            let names = if k == 0 { labels } else { &[] };
            let colour = PANEL_COLOURS[k % PANEL_COLOURS.len()];
            hbar_panel(
                area,
                names,
                n,
                panel,
                colour,
                if k == 0 { label_w } else { 10 },
            )?;
        }
        Ok(())
    })
}

/// One panel of [`hbar_panels`].
fn hbar_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    labels: &[String],
    n: usize,
    panel: &HBarPanel<'_>,
    colour: RGBColor,
    label_w: u32,
) -> Result<(), String> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let data_max = panel
        .values
        .iter()
        .flatten()
        .copied()
        .fold(0.0_f64, f64::max);
    let top = panel.max.unwrap_or(data_max * 1.15).max(1e-6);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} ({})", panel.title, panel.unit),
            ("sans-serif", 15),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(label_w)
        .build_cartesian_2d(0.0..top, (0..n - 1).into_segmented())
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n)
        .y_label_style(("sans-serif", 13))
        .y_label_formatter(&|v| match v {
            SegmentValue::CenterOf(j) if *j < n => {
                labels.get(n - 1 - j).cloned().unwrap_or_default()
            }
            _ => String::new(),
        })
        .x_labels(8)
        .x_desc(panel.unit)
        .light_line_style(RGBColor(245, 245, 245))
        .draw()
        .map_err(e2s)?;
    let row = |k: usize| n - 1 - k;
    chart
        .draw_series(panel.values.iter().enumerate().filter_map(|(k, v)| {
            let v = (*v)?.clamp(0.0, top);
            let mut r = Rectangle::new(
                [
                    (0.0, SegmentValue::Exact(row(k))),
                    (v, SegmentValue::Exact(row(k) + 1)),
                ],
                colour.filled(),
            );
            r.set_margin(3, 3, 0, 0);
            Some(r)
        }))
        .map_err(e2s)?;
    chart
        .draw_series(panel.values.iter().enumerate().map(|(k, v)| {
            let text = v.map_or("-".to_string(), |x| format!("{x:.1}"));
            let x = v.unwrap_or(0.0).clamp(0.0, top);
            // Inside the bar's end when the bar is long, after it otherwise.
            let inside = x > 0.8 * top;
            let (dx, hpos, c) = if inside {
                (-4, HPos::Right, WHITE)
            } else {
                (4, HPos::Left, BLACK)
            };
            let style = ("sans-serif", 12)
                .into_font()
                .color(&c)
                .pos(Pos::new(hpos, VPos::Center));
            EmptyElement::at((x, SegmentValue::CenterOf(row(k)))) + Text::new(text, (dx, 0), style)
        }))
        .map_err(e2s)?;
    Ok(())
}

fn short_label(l: &str) -> String {
    let base = l.rsplit('/').next().unwrap_or(l);
    let stem = base.split('.').next().unwrap_or(base);
    stem.chars().take(8).collect()
}

/// One line of a time-series plot.
pub struct Series<'a> {
    /// Legend.
    pub label: &'a str,
    /// Points `(t, value)`.
    pub points: &'a [(f64, f64)],
    /// Colour.
    pub colour: RGBColor,
    /// Dashed.
    pub dashed: bool,
}

/// Lines over a common x axis (e.g. the paper's Fig. 7 and 8).
pub fn lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> Result<(), PlotError> {
    let all = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in all {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = (y1 - y0).abs().max(1e-9) * 0.08;
    let (y0, y1) = (y0 - pad, y1 + pad);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    render_png(path, 800, 450, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e2s)?;
        for s in series {
            let style = s.colour.stroke_width(2);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            let c = s.colour;
            if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                    .map_err(e2s)?
                    .label(s.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(e2s)?
                    .label(s.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(e2s)?;
        Ok(())
    })
}

/// A colour for `t` in `[0, 1]` on a viridis-like ramp (dark blue, teal,
/// green, yellow).
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A drawing area in pixel coordinates.
type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// The logarithmic colour scale of [`uncertainty_map`]:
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

/// A tick value with just the decimals it needs (`0.05`, `0.2`, `5`, `20`).
fn tick_label(v: f64) -> String {
    let decimals = (-v.log10() - 1e-9).ceil().max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// `v` to two significant digits (`0.029`, `0.26`, `12`).
fn two_digits(v: f64) -> String {
    let decimals = (1.0 - v.abs().max(1e-12).log10().floor()).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// A projection uncertainty map as an image-shaped heat map (worst-direction
/// sigma per grid cell) on a logarithmic colour scale, with the image
/// border, a colour bar labelled "projection sigma (px, log scale)" with
/// 1-2-5 ticks, the range in the title, and, when `corner_noise_px` is
/// given, the level drawn as a red contour line (cell edges between cells
/// above and at-or-below it), marked on the colour bar and explained in a
/// legend line under the plot.
pub fn uncertainty_map(
    path: &Path,
    title: &str,
    map: &crate::projection_uncertainty::UncertaintyMap,
    corner_noise_px: Option<f64>,
) -> Result<(), PlotError> {
    let (w, h) = (f64::from(map.resolution[0]), f64::from(map.resolution[1]));
    let scale = (900.0 / w).min(600.0 / h).max(0.2);
    let (iw, ch) = ((w * scale) as u32 + 95, (h * scale) as u32 + 110);
    let (bar_w, legend_h) = (170, if corner_noise_px.is_some() { 28 } else { 0 });
    let colours = LogScale::of(&map.sigma_px, corner_noise_px);
    let title = format!("{title} (range {:.2} m)", map.range_m);
    render_png(path, iw + bar_w, ch + legend_h, |root| {
        let (top, bottom) = root.split_vertically(ch);
        let (left, right) = top.split_horizontally(iw);
        heat_map(&left, &title, map, colours, corner_noise_px)?;
        colour_bar(&right, colours, corner_noise_px)?;
        match corner_noise_px {
            Some(n) => noise_legend(&bottom, n, iw + bar_w),
            None => Ok(()),
        }
    })
}

/// The heat map of [`uncertainty_map`] with the noise contour and border.
fn heat_map(
    area: &Area<'_>,
    title: &str,
    map: &crate::projection_uncertainty::UncertaintyMap,
    colours: LogScale,
    noise_px: Option<f64>,
) -> Result<(), String> {
    let (w, h) = (f64::from(map.resolution[0]), f64::from(map.resolution[1]));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..w - 0.5, h - 0.5..-0.5)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("u (px)")
        .y_desc("v (px)")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()
        .map_err(e2s)?;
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
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(-0.5, -0.5), (w - 0.5, h - 0.5)],
            BLACK.stroke_width(2),
        )))
        .map_err(e2s)?;
    Ok(())
}

/// The pixel rectangle of grid cell `(col, row)`: half a grid step either
/// side of its pixel, clipped to the image.
fn cell_rect(
    map: &crate::projection_uncertainty::UncertaintyMap,
    col: usize,
    row: usize,
) -> [(f64, f64); 2] {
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
fn noise_contour(
    map: &crate::projection_uncertainty::UncertaintyMap,
    noise_px: f64,
) -> Vec<[(f64, f64); 2]> {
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

/// The colour bar of [`uncertainty_map`] in pixel coordinates: the log
/// ramp, 1-2-5 ticks in px, the noise level as a red line.
fn colour_bar(area: &Area<'_>, colours: LogScale, noise_px: Option<f64>) -> Result<(), String> {
    let (_, ah) = area.dim_in_pixel();
    let (x0, x1, top, bottom) = (34, 58, 48, ah as i32 - 50);
    if bottom - top < 20 {
        return Ok(());
    }
    let y_of = |t: f64| bottom - (t * f64::from(bottom - top)).round() as i32;
    for y in top..bottom {
        let t = f64::from(bottom - y) / f64::from(bottom - top);
        area.draw(&Rectangle::new([(x0, y), (x1, y + 1)], ramp(t).filled()))
            .map_err(e2s)?;
    }
    area.draw(&Rectangle::new(
        [(x0, top), (x1, bottom)],
        BLACK.stroke_width(1),
    ))
    .map_err(e2s)?;
    let label = ("sans-serif", 14)
        .into_font()
        .transform(FontTransform::Rotate270)
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    area.draw(&Text::new(
        "projection sigma (px, log scale)",
        (14, (top + bottom) / 2),
        label,
    ))
    .map_err(e2s)?;
    let noise_y = noise_px.map(|n| y_of(colours.t(n)));
    let left = |size: u32, colour: RGBColor| {
        ("sans-serif", size)
            .into_font()
            .color(&colour)
            .pos(Pos::new(HPos::Left, VPos::Center))
    };
    for v in colours.ticks() {
        let y = y_of(colours.t(v));
        area.draw(&PathElement::new(vec![(x1, y), (x1 + 5, y)], BLACK))
            .map_err(e2s)?;
        if noise_y.is_none_or(|ny| (ny - y).abs() > 13) {
            area.draw(&Text::new(tick_label(v), (x1 + 8, y), left(13, BLACK)))
                .map_err(e2s)?;
        }
    }
    if let (Some(n), Some(y)) = (noise_px, noise_y) {
        area.draw(&PathElement::new(
            vec![(x0 - 4, y), (x1 + 5, y)],
            RED.stroke_width(3),
        ))
        .map_err(e2s)?;
        let text = format!("noise {}", two_digits(n));
        area.draw(&Text::new(text, (x1 + 8, y), left(12, RED)))
            .map_err(e2s)?;
    }
    Ok(())
}

/// The legend line under [`uncertainty_map`], font shrunk to fit `width`.
fn noise_legend(area: &Area<'_>, noise_px: f64, width: u32) -> Result<(), String> {
    let text = format!(
        "red line: sigma = corner noise {} px; outside it sigma exceeds the noise",
        two_digits(noise_px)
    );
    // DejaVu Sans Mono advances 0.6 em per character.
    let size = (f64::from(width.saturating_sub(50)) / (0.61 * text.len() as f64)).clamp(7.0, 14.0);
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
    fn pictures_are_written_and_are_not_blank() {
        let dir = std::env::temp_dir().join(format!("tagan-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let field = dir.join("field.png");
        let vectors: Vec<_> = (0..50)
            .map(|k| {
                (
                    [k as f64 * 6.0, 20.0 + k as f64 * 3.0],
                    [0.1 * (k as f64).sin(), 0.05],
                )
            })
            .collect();
        residual_field(&field, "thumb_tip residuals", [320, 200], &vectors, 50.0).unwrap();
        let bars = dir.join("bars.png");
        let labels: Vec<String> = (0..12).map(|k| format!("f{k:03}_cam.png")).collect();
        let values: Vec<f64> = (0..12).map(|k| 0.1 + 0.02 * k as f64).collect();
        view_bars(&bars, "per view", &labels, &values, Some(0.3)).unwrap();
        let line = dir.join("lines.png");
        let pts: Vec<(f64, f64)> = (0..100)
            .map(|k| (k as f64 * 0.01, (k as f64 * 0.1).sin()))
            .collect();
        lines(
            &line,
            "t",
            "s",
            "m",
            &[Series {
                label: "a",
                points: &pts,
                colour: RED,
                dashed: false,
            }],
        )
        .unwrap();
        for p in [field, bars, line] {
            let img = image::open(&p).unwrap().to_rgb8();
            // Not blank: a good share of the pixels is drawn on, including
            // dark text pixels.
            let drawn = img.pixels().filter(|px| px.0 != [255, 255, 255]).count();
            let dark = img
                .pixels()
                .filter(|px| px.0.iter().all(|c| *c < 80))
                .count();
            assert!(drawn > 2000, "{}: {drawn} drawn pixels", p.display());
            assert!(dark > 200, "{}: {dark} dark pixels (no text?)", p.display());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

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
