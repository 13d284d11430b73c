//! The rig in 3-D where the bundle puts it: the whole workspace beside a
//! close-up of the hand, each camera a numbered frustum in its status
//! colour, drawn through [`crate::rig_scene::View`] (the window's rig tab
//! uses the same view).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::legend::{Marker, legend_row, text_line, title_line};
use super::style::{LABEL, TICK, text_width};
use super::{Figure, e2s};
use crate::geometry::Vec3;
use crate::rig_scene::{Scene, View};

/// A camera as the picture labels it.
#[derive(Debug, Clone)]
pub struct RigCamera {
    /// Its name (the key beside the panels).
    pub name: String,
    /// Its status colour.
    pub colour: RGBColor,
    /// A hand camera (drawn in the close-up too).
    pub hand: bool,
}

/// The picture: `scene` with `cameras` (in the scene's camera order).
pub struct RigPicture<'a> {
    /// Title.
    pub title: &'a str,
    /// What is drawn.
    pub scene: &'a Scene,
    /// How each scene camera is labelled.
    pub cameras: &'a [RigCamera],
    /// What the colours mean.
    pub legend: &'a [(Marker, String)],
}

const PANEL_W: u32 = 460;
const KEY_W: u32 = 250;
const TOP: u32 = 44;
const BOTTOM: u32 = 40;
const ROW: u32 = 20;
const LINK: RGBColor = RGBColor(40, 40, 40);
/// The boards' outline colour.
pub const BOARD: RGBColor = RGBColor(90, 110, 160);
/// Close-up: links with both ends this near the tool are drawn (m).
const HAND_RADIUS: f64 = 0.16;
/// Close-up: frusta drawn at this share of their workspace length, so the
/// fingers they sit on stay visible.
const CLOSE_UP_FRUSTUM: f64 = 0.1;
/// Panel margin around the fitted drawing (px): room for the numbers.
const MARGIN: f64 = 24.0;

impl Figure for RigPicture<'_> {
    fn size(&self) -> (u32, u32) {
        let key = self.cameras.len() as u32 * ROW + 2 * ROW;
        (2 * PANEL_W + KEY_W, TOP + key.max(440) + BOTTOM)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (w, h) = self.size();
        title_line(root, self.title, (10, 20), w - 20)?;
        let ph = h - TOP - BOTTOM;
        let workspace = root.clone().shrink((0, TOP), (PANEL_W, ph));
        self.panel(&workspace, "workspace", &self.scene.points(), false)?;
        let close = root.clone().shrink((PANEL_W, TOP), (PANEL_W, ph));
        self.panel(&close, "hand close-up", &self.hand_points(), true)?;
        self.key(&root.clone().shrink((2 * PANEL_W, TOP), (KEY_W, ph)))?;
        legend_row(root, self.legend, (10, (h - BOTTOM / 2) as i32))?;
        Ok(())
    }
}

impl RigPicture<'_> {
    /// The close-up's points: the hand cameras' (frusta shortened as
    /// drawn there) and the links near the tool.
    fn hand_points(&self) -> Vec<Vec3> {
        let mut pts: Vec<Vec3> = self
            .hand_cameras()
            .flat_map(|(_, (pose, far))| {
                let o = pose.translation.vector;
                std::iter::once(o).chain(far.map(|f| o + (f - o) * CLOSE_UP_FRUSTUM))
            })
            .collect();
        if let Some(t) = self.scene.tool {
            pts.push(t.translation.vector);
        }
        pts.extend(self.near_links().flat_map(|(a, b)| [a, b]));
        pts
    }

    fn hand_cameras(
        &self,
    ) -> impl Iterator<Item = (usize, (crate::geometry::Iso3, [Vec3; 4]))> + '_ {
        self.scene
            .cameras
            .iter()
            .enumerate()
            .filter(|(k, _)| self.cameras.get(*k).is_some_and(|c| c.hand))
            .filter_map(|(k, c)| c.map(|c| (k, c)))
    }

    fn near_links(&self) -> impl Iterator<Item = (Vec3, Vec3)> + '_ {
        let tool = self.scene.tool.map(|t| t.translation.vector);
        self.scene.links.iter().copied().filter(move |(a, b)| {
            tool.is_some_and(|t| (a - t).norm() < HAND_RADIUS && (b - t).norm() < HAND_RADIUS)
        })
    }

    /// One panel: links, boards and frusta seen from a view fitted to `fit`.
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        name: &str,
        fit: &[Vec3],
        hand_only: bool,
    ) -> Result<(), String> {
        let (w, h) = area.dim_in_pixel();
        area.draw(&Rectangle::new(
            [(0, 0), (w as i32 - 1, h as i32 - 1)],
            LINK.stroke_width(1),
        ))
        .map_err(e2s)?;
        text_line(area, name, (8, 14), LABEL, BLACK)?;
        if fit.is_empty() {
            return text_line(area, "nothing placed", (8, 40), TICK, BLACK);
        }
        let pen = Pen {
            area,
            canvas: Canvas::fit(fit, f64::from(w), f64::from(h)),
        };
        let links: Vec<(Vec3, Vec3)> = if hand_only {
            self.near_links().collect()
        } else {
            self.scene.links.clone()
        };
        for (a, b) in &links {
            pen.segment(a, b, LINK.stroke_width(2))?;
        }
        if !hand_only {
            for b in self.scene.boards.iter().flatten() {
                for k in 0..4 {
                    pen.segment(&b[k], &b[(k + 1) % 4], BOARD.stroke_width(2))?;
                }
            }
        }
        let frustum = if hand_only { CLOSE_UP_FRUSTUM } else { 1.0 };
        for (k, cam) in self.scene.cameras.iter().enumerate() {
            if let (Some((pose, far)), Some(label)) = (cam, self.cameras.get(k))
                && (label.hand || !hand_only)
            {
                let o = pose.translation.vector;
                let far = far.map(|f| o + (f - o) * frustum);
                pen.camera(&o, &far, &(k + 1).to_string(), label.colour)?;
            }
        }
        Ok(())
    }

    /// The key: number and name of each camera in its colour.
    fn key<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (w, _) = area.dim_in_pixel();
        text_line(area, "cameras", (12, 14), LABEL, BLACK)?;
        let chars = (w as usize).saturating_sub(20) / text_width(1, TICK).max(1) as usize;
        for (k, c) in self.cameras.iter().enumerate() {
            let placed = self.scene.cameras.get(k).is_some_and(Option::is_some);
            let mut text = format!(
                "{} {}{}",
                k + 1,
                c.name,
                if placed { "" } else { " (not placed)" }
            );
            if text.chars().count() > chars {
                text = text
                    .chars()
                    .take(chars.saturating_sub(1))
                    .collect::<String>()
                    + "~";
            }
            text_line(
                area,
                &text,
                (12, (2 * ROW + k as u32 * ROW) as i32),
                TICK,
                c.colour,
            )?;
        }
        Ok(())
    }
}

/// Draws world geometry on one panel through its fitted [`Canvas`].
struct Pen<'a, DB: DrawingBackend> {
    area: &'a DrawingArea<DB, Shift>,
    canvas: Canvas,
}

impl<DB: DrawingBackend> Pen<'_, DB> {
    /// The segment `a`-`b` (nothing if either end is behind the eye).
    fn segment(&self, a: &Vec3, b: &Vec3, style: ShapeStyle) -> Result<(), String> {
        match (self.canvas.at(a), self.canvas.at(b)) {
            (Some(a), Some(b)) => self
                .area
                .draw(&PathElement::new(vec![a, b], style))
                .map_err(e2s),
            _ => Ok(()),
        }
    }

    /// A frustum from `o` to its far corners, numbered `text` just beyond
    /// the far face along its axis, where neighbouring cameras' numbers part.
    fn camera(
        &self,
        o: &Vec3,
        far: &[Vec3; 4],
        text: &str,
        colour: RGBColor,
    ) -> Result<(), String> {
        let style = colour.stroke_width(2);
        for c in 0..4 {
            self.segment(o, &far[c], style)?;
            self.segment(&far[c], &far[(c + 1) % 4], style)?;
        }
        let centre = far.iter().sum::<Vec3>() / 4.0;
        let (Some(a), Some(b)) = (self.canvas.at(o), self.canvas.at(&centre)) else {
            return Ok(());
        };
        let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
        let n = dx.hypot(dy).max(1.0);
        let (x, y) = (
            b.0 + (14.0 * dx / n) as i32,
            b.1 + (14.0 * dy / n) as i32 + 5,
        );
        let (w, h) = self.area.dim_in_pixel();
        let tw = text_width(text.len(), LABEL) as i32;
        let tx = (x - tw / 2).clamp(2, w as i32 - 2 - tw);
        let ty = y.clamp(24, h as i32 - 10);
        text_line(self.area, text, (tx, ty), LABEL, colour)
    }
}

/// The fitted view's projection stretched so that the drawing's bounding
/// box fills the panel inside [`MARGIN`] (the view's own fit is a bounding
/// sphere, which leaves most of a flat rig's panel empty).
struct Canvas {
    view: View,
    scale: f64,
    offset: [f64; 2],
}

impl Canvas {
    fn fit(points: &[Vec3], w: f64, h: f64) -> Canvas {
        let view = View::fit(points);
        let top = 40.0; // below the panel's name
        let projected: Vec<[f64; 2]> = points
            .iter()
            .filter_map(|p| view.project(p, 1.0, 1.0))
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &projected {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        let (iw, ih) = (w - 2.0 * MARGIN, h - top - MARGIN);
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let scale = if projected.is_empty() {
            1.0
        } else {
            (iw / span[0]).min(ih / span[1])
        };
        // Centre the box in the room left for it.
        let offset = [
            MARGIN + 0.5 * (iw - scale * span[0]) - scale * lo[0],
            top + 0.5 * (ih - scale * span[1]) - scale * lo[1],
        ];
        Canvas {
            view,
            scale: if scale.is_finite() { scale } else { 1.0 },
            offset: if scale.is_finite() { offset } else { [0.0; 2] },
        }
    }

    fn at(&self, p: &Vec3) -> Option<(i32, i32)> {
        // The view projects onto a unit canvas; only ratios matter here.
        let [x, y] = self.view.project(p, 1.0, 1.0)?;
        let (x, y) = (
            self.offset[0] + self.scale * x,
            self.offset[1] + self.scale * y,
        );
        (x.is_finite() && y.is_finite()).then_some((x as i32, y as i32))
    }
}

/// A legend marker for a status colour.
pub fn swatch(colour: RGBColor) -> Marker {
    Marker::Line(colour, 3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::Bundle;
    use crate::rig::CameraKind;
    use crate::rig_scene::scene;

    #[test]
    fn the_bundled_rig_stays_on_the_canvas_with_every_camera_keyed() {
        let rig = crate::testdata::rig("chiba-mvhand");
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calibrations/chiba-mvhand.yaml");
        let bundle = Bundle::load(&path, &rig).unwrap();
        let sc = scene(&rig, &bundle, &rig.home_joints);
        let cameras: Vec<RigCamera> = rig
            .cameras
            .iter()
            .map(|c| RigCamera {
                name: format!("{}_with_a_name_far_too_long_for_the_key", c.name),
                colour: super::super::style::GREEN,
                hand: c.kind == CameraKind::Hand,
            })
            .collect();
        let legend = [(swatch(super::super::style::GREEN), "ok".to_string())];
        let fig = RigPicture {
            title: &"a title that is much longer than the canvas is wide ".repeat(4),
            scene: &sc,
            cameras: &cameras,
            legend: &legend,
        };
        let out = super::super::extents::outside(&fig).unwrap();
        assert!(out.is_empty(), "{out:?}");
        let drawn = super::super::extents::extents(&fig).unwrap();
        // Plotters clips each panel's drawing to the panel: a line that
        // reaches a panel's edge was cut there. Every link, board and
        // frustum line lies strictly inside its panel.
        let (_, h) = fig.size();
        let panels = [(0, PANEL_W), (PANEL_W, 2 * PANEL_W)];
        let (top, bottom) = (TOP as i32, (h - BOTTOM) as i32);
        let lines = drawn.iter().filter(|d| {
            d.element == super::super::extents::Element::Line && d.min.1 >= top && d.max.1 <= bottom
        });
        for d in lines {
            let inside = |&(a, b): &(u32, u32)| d.min.0 > a as i32 + 2 && d.max.0 < b as i32 - 2;
            assert!(
                panels.iter().any(inside) && d.min.1 > top + 2 && d.max.1 < bottom - 2,
                "a line cut at a panel edge: {d:?}"
            );
        }
        // Every camera's number is drawn twice (hand cameras) or once.
        for (k, c) in rig.cameras.iter().enumerate() {
            let n = drawn
                .iter()
                .filter(|d| matches!(&d.element, super::super::extents::Element::Text(t) if *t == (k + 1).to_string()))
                .count();
            let want = if c.kind == CameraKind::Hand { 2 } else { 1 };
            assert_eq!(n, want, "camera {}", c.name);
        }
    }
}
