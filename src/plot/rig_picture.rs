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
const LINK: RGBColor = RGBColor(120, 120, 120);
const BOARD: RGBColor = RGBColor(90, 110, 160);
/// Close-up: links with both ends this near the tool are drawn (m).
const HAND_RADIUS: f64 = 0.3;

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
    /// The close-up's points: the hand cameras' and the links near the tool.
    fn hand_points(&self) -> Vec<Vec3> {
        let mut pts: Vec<Vec3> = self
            .hand_cameras()
            .flat_map(|(_, (pose, far))| std::iter::once(pose.translation.vector).chain(far))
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
        // The view is fitted inside a margin so labels stay on the panel.
        let (iw, ih) = (f64::from(w) - 40.0, f64::from(h) - 60.0);
        let view = View::fit(fit);
        let at = |p: &Vec3| {
            view.project(p, iw, ih)
                .map(|[x, y]| (x as i32 + 20, y as i32 + 40))
        };
        let segment = |a: &Vec3, b: &Vec3, style: ShapeStyle| -> Result<(), String> {
            match (at(a), at(b)) {
                (Some(a), Some(b)) => area.draw(&PathElement::new(vec![a, b], style)).map_err(e2s),
                _ => Ok(()),
            }
        };
        let links: Vec<(Vec3, Vec3)> = if hand_only {
            self.near_links().collect()
        } else {
            self.scene.links.clone()
        };
        for (a, b) in &links {
            segment(a, b, LINK.stroke_width(2))?;
        }
        if !hand_only {
            for b in self.scene.boards.iter().flatten() {
                for k in 0..4 {
                    segment(&b[k], &b[(k + 1) % 4], BOARD.stroke_width(2))?;
                }
            }
        }
        for (k, cam) in self.scene.cameras.iter().enumerate() {
            let Some((pose, far)) = cam else { continue };
            let Some(label) = self.cameras.get(k) else {
                continue;
            };
            if hand_only && !label.hand {
                continue;
            }
            let o = pose.translation.vector;
            let style = label.colour.stroke_width(2);
            for c in 0..4 {
                segment(&o, &far[c], style)?;
                segment(&far[c], &far[(c + 1) % 4], style)?;
            }
            if let Some((x, y)) = at(&o) {
                let text = (k + 1).to_string();
                let tx = (x + 4).clamp(2, w as i32 - 2 - text_width(text.len(), TICK) as i32);
                let ty = (y - 8).clamp(10, h as i32 - 10);
                text_line(area, &text, (tx, ty), TICK, label.colour)?;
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
