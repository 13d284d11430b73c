//! Keys shared by the figures: a vertical colour bar, and a legend row
//! of marker + text items; both in canvas pixels, sized to their area.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::e2s;
use super::style::{LABEL, TICK, ramp};

/// A vertical colour bar: the ramp from `t = 0` (bottom) to 1 (top), its
/// title written upwards on its left, tick labels on its right, and an
/// optional marked level (a red line and its label).
pub struct ColourBar {
    /// Title, e.g. "|residual| (px)".
    pub title: String,
    /// `(t, label)` ticks.
    pub ticks: Vec<(f64, String)>,
    /// `(t, label)` of a marked level.
    pub mark: Option<(f64, String)>,
}

/// Width a [`ColourBar`] needs, px.
pub const COLOUR_BAR_W: u32 = 120;

impl ColourBar {
    /// Draws into `area` (at least [`COLOUR_BAR_W`] wide), the bar spanning
    /// `top..bottom` px of the area.
    pub fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        top: i32,
        bottom: i32,
    ) -> Result<(), String> {
        let (x0, x1) = (30, 54);
        if bottom - top < 20 {
            return Ok(());
        }
        let y_of = |t: f64| bottom - (t.clamp(0.0, 1.0) * f64::from(bottom - top)).round() as i32;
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
        let upwards = ("sans-serif", LABEL)
            .into_font()
            .transform(FontTransform::Rotate270)
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        let title = fit_text(&self.title, (bottom - top).max(0) as u32, LABEL);
        area.draw(&Text::new(title, (12, (top + bottom) / 2), upwards))
            .map_err(e2s)?;
        let left = |colour: RGBColor| {
            ("sans-serif", TICK)
                .into_font()
                .color(&colour)
                .pos(Pos::new(HPos::Left, VPos::Center))
        };
        let room = area.dim_in_pixel().0.saturating_sub(x1 as u32 + 10);
        let mark_y = self.mark.as_ref().map(|(t, _)| y_of(*t));
        for (t, label) in &self.ticks {
            let y = y_of(*t);
            area.draw(&PathElement::new(vec![(x1, y), (x1 + 5, y)], BLACK))
                .map_err(e2s)?;
            if mark_y.is_none_or(|m| (m - y).abs() > 14) {
                area.draw(&Text::new(
                    fit_text(label, room, TICK),
                    (x1 + 8, y),
                    left(BLACK),
                ))
                .map_err(e2s)?;
            }
        }
        if let (Some((_, label)), Some(y)) = (&self.mark, mark_y) {
            area.draw(&PathElement::new(
                vec![(x0 - 4, y), (x1 + 5, y)],
                RED.stroke_width(3),
            ))
            .map_err(e2s)?;
            area.draw(&Text::new(
                fit_text(label, room, TICK),
                (x1 + 8, y),
                left(RED),
            ))
            .map_err(e2s)?;
        }
        Ok(())
    }
}

/// A legend item's marker.
#[derive(Debug, Clone, Copy)]
pub enum Marker {
    /// A filled dot.
    Dot(RGBColor),
    /// A cross.
    Cross(RGBColor),
    /// A hollow triangle.
    Triangle(RGBColor),
    /// A line segment.
    Line(RGBColor, u32),
    /// A dashed line segment.
    Dashed(RGBColor),
    /// A filled box.
    Swatch(RGBColor),
}

/// Draws `marker` centred at `(x, y)` (about 16 px wide).
pub fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    marker: Marker,
    (x, y): (i32, i32),
) -> Result<(), String> {
    match marker {
        Marker::Dot(c) => area.draw(&Circle::new((x, y), 3, c.filled())),
        Marker::Cross(c) => {
            area.draw(&PathElement::new(
                vec![(x - 4, y - 4), (x + 4, y + 4)],
                c.stroke_width(2),
            ))
            .map_err(e2s)?;
            area.draw(&PathElement::new(
                vec![(x - 4, y + 4), (x + 4, y - 4)],
                c.stroke_width(2),
            ))
        }
        Marker::Triangle(c) => area.draw(&PathElement::new(
            vec![(x, y - 5), (x + 5, y + 4), (x - 5, y + 4), (x, y - 5)],
            c.stroke_width(1),
        )),
        Marker::Line(c, w) => area.draw(&PathElement::new(
            vec![(x - 8, y), (x + 8, y)],
            c.stroke_width(w),
        )),
        Marker::Dashed(c) => {
            area.draw(&PathElement::new(
                vec![(x - 8, y), (x - 2, y)],
                c.stroke_width(2),
            ))
            .map_err(e2s)?;
            area.draw(&PathElement::new(
                vec![(x + 2, y), (x + 8, y)],
                c.stroke_width(2),
            ))
        }
        Marker::Swatch(c) => area.draw(&Rectangle::new(
            [(x - 7, y - 6), (x + 7, y + 6)],
            c.filled(),
        )),
    }
    .map_err(e2s)
}

/// One row of legend items from `x` at height `y`, each text cut to the
/// area's width (an item with no room left is not drawn); returns the x
/// after the last item.
pub fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[(Marker, String)],
    (x, y): (i32, i32),
) -> Result<i32, String> {
    let style = ("sans-serif", TICK)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let width = area.dim_in_pixel().0 as i32;
    let mut x = x;
    for (marker, text) in items {
        let room = width - 4 - (x + 22);
        if room < super::style::text_width(4, TICK) as i32 {
            break;
        }
        let text = fit_text(text, room as u32, TICK);
        draw_marker(area, *marker, (x + 8, y))?;
        let advance = 22 + super::style::text_width(text.chars().count(), TICK) as i32 + 18;
        area.draw(&Text::new(text, (x + 22, y), style.clone()))
            .map_err(e2s)?;
        x += advance;
    }
    Ok(x)
}

/// A text line at `(x, y)` (left, vertically centred).
pub fn text_line<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    (x, y): (i32, i32),
    size: u32,
    colour: RGBColor,
) -> Result<(), String> {
    let style = ("sans-serif", size)
        .into_font()
        .color(&colour)
        .pos(Pos::new(HPos::Left, VPos::Center));
    area.draw(&Text::new(text.to_string(), (x, y), style))
        .map_err(e2s)
}

/// The largest font size `<= size` (and `>= min`) at which `chars`
/// characters fit in `width` px.
pub fn fit_size(chars: usize, width: u32, size: u32, min: u32) -> u32 {
    let mut s = size;
    while s > min && super::style::text_width(chars, s) > width {
        s -= 1;
    }
    s
}

/// `text` cut with `...` to at most `width` px at `size` px (whole when
/// it fits).
pub fn fit_text(text: &str, width: u32, size: u32) -> String {
    let chars = text.chars().count();
    if super::style::text_width(chars, size) <= width {
        return text.to_string();
    }
    let fits = (0..chars)
        .rev()
        .find(|n| super::style::text_width(*n, size) <= width)
        .unwrap_or(0);
    text.chars()
        .take(fits.saturating_sub(3))
        .collect::<String>()
        + "..."
}

/// Height of the band a figure's title is drawn in, px.
pub const TITLE_H: u32 = 40;

/// Draws `title` in the band at the top of `root`; returns the rest split
/// into the plot and, below it, the key (`key_h` px).
#[allow(clippy::type_complexity)]
pub fn title_plot_key<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    key_h: u32,
) -> Result<(DrawingArea<DB, Shift>, DrawingArea<DB, Shift>), String> {
    let (w, h) = root.dim_in_pixel();
    title_line(
        root,
        title,
        (10, (TITLE_H / 2) as i32),
        w.saturating_sub(20),
    )?;
    let (_, rest) = root.split_vertically(TITLE_H);
    Ok(rest.split_vertically(h.saturating_sub(TITLE_H + key_h)))
}

/// A figure's title at `(x, y)` within `width` px: at [`super::style::TITLE`]
/// px, smaller down to [`super::style::LABEL`], then cut with `...` so it
/// never leaves the canvas.
pub fn title_line<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    (x, y): (i32, i32),
    width: u32,
) -> Result<(), String> {
    let size = fit_size(
        text.chars().count(),
        width,
        super::style::TITLE,
        super::style::LABEL,
    );
    text_line(area, &fit_text(text, width, size), (x, y), size, BLACK)
}
