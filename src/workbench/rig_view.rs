//! Rig tab: the arm and hand drawn in 3-D (link origins joined along the
//! URDF tree, from forward kinematics at the selected frame's joint angles
//! and the rig's finger pre-shape), each camera's frustum at its pose in
//! the current bundle, the boards, and the stereo pair's baseline. Drag to
//! orbit, scroll to zoom, click a camera to select it.

use nalgebra::Point3;

use eframe::egui;

use super::Workbench;
use crate::bundle::Bundle;
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig};
use crate::rig_scene::{Scene, View, scene};

/// The window's orbit camera ([`View`] in `f32`, as egui keeps it): looks
/// at `target` from `dist` metres away at `yaw` (about world z) and `pitch`
/// (above the x-y plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    /// Rad.
    pub yaw: f32,
    /// Rad.
    pub pitch: f32,
    /// M.
    pub dist: f32,
    /// The point looked at (world).
    pub target: [f32; 3],
}

impl Default for Orbit {
    fn default() -> Self {
        let v = View::default();
        Self {
            yaw: v.yaw as f32,
            pitch: v.pitch as f32,
            dist: v.dist as f32,
            target: [v.target.x as f32, v.target.y as f32, v.target.z as f32],
        }
    }
}

impl Orbit {
    /// The library's view with this orbit's angles, distance and target.
    pub fn view(&self) -> View {
        View {
            yaw: self.yaw as f64,
            pitch: self.pitch as f64,
            dist: self.dist as f64,
            target: Vec3::new(
                self.target[0] as f64,
                self.target[1] as f64,
                self.target[2] as f64,
            ),
        }
    }

    /// Screen position of world point `p` in `rect` (`None` behind the eye).
    pub fn project(&self, rect: egui::Rect, p: &Vec3) -> Option<egui::Pos2> {
        let [x, y] = self
            .view()
            .project(p, rect.width() as f64, rect.height() as f64)?;
        Some(rect.min + egui::vec2(x as f32, y as f32))
    }
}

/// Joint angles shown: the frame's (capture set), else the rig's home.
pub fn frame_joints(wb: &Workbench, rig: &Rig) -> (Vec<f64>, String) {
    if let Some(set) = &wb.set
        && let Some(fr) = set.frames.get(wb.rig_frame)
        && let Some(q) = fr.joints_for_solving()
    {
        return (q.to_vec(), format!("frame {} joints", wb.rig_frame));
    }
    (rig.home_joints.clone(), "home joints".into())
}

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    let Some(rig) = wb.rig.clone() else {
        ui.label("Load a rig first.");
        return;
    };
    let q = controls(wb, ui, &rig);
    draw(wb, ui, &rig, &q);
}

/// The 3-D view alone at the shown joint angles (the Configure tab's
/// view of the rig being edited).
pub fn viewport(wb: &mut Workbench, ui: &mut egui::Ui, rig: &Rig) {
    let (q, which) = frame_joints(wb, rig);
    ui.horizontal(|ui| {
        ui.weak(format!("{which}; drag to orbit, scroll to zoom"));
        view_buttons(wb, ui);
    });
    draw(wb, ui, rig, &q);
}

/// Draws the scene of `rig` and the current bundle at `q` into the rest of
/// `ui`, with orbit and selection input.
fn draw(wb: &mut Workbench, ui: &mut egui::Ui, rig: &Rig, q: &[f64]) {
    let bundle = wb.bundle.clone().unwrap_or_else(|| Bundle::nominal(rig));
    let sc = scene(rig, &bundle, q);
    focus_and_notes(wb, ui, &sc);
    let (rect, resp) = ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
    orbit_input(wb, ui, &resp);
    let view = Canvas {
        orbit: wb.orbit,
        rect,
        p: ui.painter_at(rect),
    };
    view.floor();
    view.axes(&Iso3::identity(), 0.2);
    view.arm_and_boards(&sc);
    view.stereo_baseline(rig, &sc);
    let hits = view.cameras(wb, rig, &sc);
    select_clicked(wb, &resp, hits);
    view.selected_label(wb);
}

/// The frame slider, the joint-angle source and the view buttons; returns
/// the joint angles shown.
fn controls(wb: &mut Workbench, ui: &mut egui::Ui, rig: &Rig) -> Vec<f64> {
    let nframes = wb.set.as_ref().map_or(0, |s| s.frames.len());
    let (q, which) = frame_joints(wb, rig);
    ui.horizontal(|ui| {
        if nframes > 0 {
            let l = ui.label("frame");
            ui.add(egui::Slider::new(&mut wb.rig_frame, 0..=nframes - 1))
                .labelled_by(l.id);
        }
        ui.label(format!(
            "{which}; drag to orbit, scroll to zoom, click a camera to select it"
        ));
        view_buttons(wb, ui);
    });
    q
}

/// "Overview" and "Focus on hand".
fn view_buttons(wb: &mut Workbench, ui: &mut egui::Ui) {
    if ui.button("Overview").clicked() {
        wb.orbit = Orbit::default();
    }
    if ui.button("Focus on hand").clicked() {
        wb.focus_hand = true;
    }
}

/// Moves the orbit onto the tool if asked, and lists what could not be drawn.
fn focus_and_notes(wb: &mut Workbench, ui: &mut egui::Ui, sc: &Scene) {
    if std::mem::take(&mut wb.focus_hand)
        && let Some(t) = &sc.tool
    {
        let p = t.translation.vector;
        wb.orbit.target = [p.x as f32, p.y as f32, p.z as f32];
        wb.orbit.dist = 0.7;
    }
    for n in &sc.notes {
        ui.colored_label(egui::Color32::from_rgb(240, 170, 60), n.as_str());
    }
}

/// Drag orbits, scroll zooms.
fn orbit_input(wb: &mut Workbench, ui: &egui::Ui, resp: &egui::Response) {
    if resp.dragged() {
        let d = resp.drag_delta();
        wb.orbit.yaw -= d.x * 0.01;
        wb.orbit.pitch = (wb.orbit.pitch + d.y * 0.01).clamp(-1.5, 1.5);
    }
    if resp.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            wb.orbit.dist = (wb.orbit.dist * (1.0 - scroll * 0.002)).clamp(0.3, 20.0);
        }
    }
}

/// Selects the camera nearest a click (within 14 screen px).
fn select_clicked(wb: &mut Workbench, resp: &egui::Response, hits: Vec<(usize, egui::Pos2)>) {
    wb.rig_hits = hits.clone();
    if resp.clicked()
        && let Some(pos) = resp.interact_pointer_pos()
        && let Some((i, _)) = hits
            .iter()
            .map(|(i, s)| (*i, s.distance(pos)))
            .filter(|(_, d)| *d < 14.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    {
        wb.selected_camera = Some(i);
    }
}

/// The 3-D canvas: a painter, its rect and the orbit camera projecting into it.
struct Canvas {
    orbit: Orbit,
    rect: egui::Rect,
    p: egui::Painter,
}

impl Canvas {
    /// Screen position of a world point.
    fn pr(&self, v: &Vec3) -> Option<egui::Pos2> {
        self.orbit.project(self.rect, v)
    }

    /// A world segment, if both ends are in front of the eye.
    fn seg(&self, a: &Vec3, b: &Vec3, stroke: egui::Stroke) {
        if let (Some(a), Some(b)) = (self.pr(a), self.pr(b)) {
            self.p.line_segment([a, b], stroke);
        }
    }

    /// The background and the floor grid (z = 0), 0.25 m.
    fn floor(&self) {
        self.p
            .rect_filled(self.rect, 0.0, egui::Color32::from_gray(18));
        for i in -4..=12 {
            let x = i as f64 * 0.25;
            let g = egui::Stroke::new(0.5, egui::Color32::from_gray(50));
            self.seg(&Vec3::new(x, -1.0, 0.0), &Vec3::new(x, 1.0, 0.0), g);
            if i <= 4 {
                let y = i as f64 * 0.25;
                self.seg(&Vec3::new(-1.0, y, 0.0), &Vec3::new(3.0, y, 0.0), g);
            }
        }
    }

    /// The x, y, z axes (red, green, blue) of `pose`, `len` metres long.
    fn axes(&self, pose: &Iso3, len: f64) {
        let o = pose.translation.vector;
        for (k, col) in [
            egui::Color32::from_rgb(230, 60, 60),
            egui::Color32::from_rgb(60, 200, 60),
            egui::Color32::from_rgb(70, 110, 240),
        ]
        .into_iter()
        .enumerate()
        {
            let mut e = Vec3::zeros();
            e[k] = len;
            self.seg(
                &o,
                &(pose * Point3::from(e)).coords,
                egui::Stroke::new(2.0, col),
            );
        }
    }

    /// The URDF links, the tool's axes and the boards' outlines.
    fn arm_and_boards(&self, sc: &Scene) {
        for (a, b) in &sc.links {
            self.seg(a, b, egui::Stroke::new(3.0, egui::Color32::from_gray(190)));
        }
        if let Some(t) = &sc.tool {
            self.axes(t, 0.08);
        }
        for b in sc.boards.iter().flatten() {
            for i in 0..4 {
                self.seg(
                    &b[i],
                    &b[(i + 1) % 4],
                    egui::Stroke::new(2.0, egui::Color32::from_rgb(220, 220, 120)),
                );
            }
        }
    }

    /// Stereo pair: the baseline between the external cameras' centres.
    fn stereo_baseline(&self, rig: &Rig, sc: &Scene) {
        let ext = rig.camera_indices(CameraKind::External);
        for pair in ext.chunks(2) {
            if let [a, b] = pair
                && let (Some(Some((pa, _))), Some(Some((pb, _)))) =
                    (sc.cameras.get(*a), sc.cameras.get(*b))
            {
                let (ca, cb) = (pa.translation.vector, pb.translation.vector);
                self.seg(
                    &ca,
                    &cb,
                    egui::Stroke::new(1.5, egui::Color32::from_rgb(120, 200, 240)),
                );
                if let Some(m) = self.pr(&((ca + cb) * 0.5)) {
                    self.p.text(
                        m,
                        egui::Align2::CENTER_BOTTOM,
                        format!("stereo baseline {:.3} m", (ca - cb).norm()),
                        egui::FontId::proportional(12.0),
                        egui::Color32::from_rgb(120, 200, 240),
                    );
                }
            }
        }
    }

    /// Each camera's frustum and centre (named if external or selected);
    /// returns the centres' screen positions for picking.
    fn cameras(&self, wb: &Workbench, rig: &Rig, sc: &Scene) -> Vec<(usize, egui::Pos2)> {
        let mut hits = Vec::new();
        for (i, (rc, cam)) in rig.cameras.iter().zip(&sc.cameras).enumerate() {
            let Some((pose, far)) = cam else { continue };
            let sel = wb.selected_camera == Some(i);
            let col = if sel {
                egui::Color32::from_rgb(255, 220, 40)
            } else if rc.kind == CameraKind::Hand {
                // Dimmed: ten frusta on a hand overlap.
                egui::Color32::from_rgba_unmultiplied(80, 200, 220, 120)
            } else {
                egui::Color32::from_rgb(200, 120, 240)
            };
            let st = egui::Stroke::new(if sel { 2.5 } else { 1.0 }, col);
            let o = pose.translation.vector;
            for k in 0..4 {
                self.seg(&o, &far[k], st);
                self.seg(&far[k], &far[(k + 1) % 4], st);
            }
            if let Some(s) = self.pr(&o) {
                self.p.circle_filled(s, if sel { 5.0 } else { 3.0 }, col);
                if sel || rc.kind == CameraKind::External {
                    self.p.text(
                        s + egui::vec2(6.0, -6.0),
                        egui::Align2::LEFT_BOTTOM,
                        rc.name.as_str(),
                        egui::FontId::proportional(13.0),
                        col,
                    );
                }
                hits.push((i, s));
            }
        }
        hits
    }

    /// The selected camera's name, top left.
    fn selected_label(&self, wb: &Workbench) {
        if let Some(name) = wb.selected_camera_name() {
            self.p.text(
                self.rect.left_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                format!("selected: {name}"),
                egui::FontId::proportional(14.0),
                egui::Color32::WHITE,
            );
        }
    }
}
