//! Rig tab: the arm and hand drawn in 3-D (link origins joined along the
//! URDF tree, from forward kinematics at the selected frame's joint angles
//! and the rig's finger pre-shape), each camera's frustum at its pose in
//! the current bundle, the boards, and the stereo pair's baseline. Drag to
//! orbit, scroll to zoom, click a camera to select it.

use nalgebra::{Point3, Vector2};

use eframe::egui;

use super::Workbench;
use super::residuals::frame_tool_pose;
use crate::board::Mount;
use crate::bundle::Bundle;
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig};

/// The orbit camera: looks at `target` from `dist` metres away at `yaw`
/// (about world z) and `pitch` (above the x-y plane).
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
        Self {
            yaw: -1.6,
            pitch: 0.55,
            dist: 2.6,
            target: [0.1, -0.55, 0.65],
        }
    }
}

impl Orbit {
    /// Screen position of world point `p` in `rect` (`None` behind the eye).
    pub fn project(&self, rect: egui::Rect, p: &Vec3) -> Option<egui::Pos2> {
        let (cy, sy) = (self.yaw.cos() as f64, self.yaw.sin() as f64);
        let (cp, sp) = (self.pitch.cos() as f64, self.pitch.sin() as f64);
        let t = Vec3::new(
            self.target[0] as f64,
            self.target[1] as f64,
            self.target[2] as f64,
        );
        let back = Vec3::new(cp * cy, cp * sy, sp);
        let eye = t + back * self.dist as f64;
        let fwd = -back;
        let right = fwd.cross(&Vec3::z()).normalize();
        let up = right.cross(&fwd);
        let d = p - eye;
        let z = d.dot(&fwd);
        if z < 0.05 {
            return None;
        }
        let f = rect.height().min(rect.width()) as f64 * 1.1;
        Some(egui::pos2(
            rect.center().x + (f * d.dot(&right) / z) as f32,
            rect.center().y - (f * d.dot(&up) / z) as f32,
        ))
    }
}

/// The world poses of everything drawn at one frame.
pub struct Scene {
    /// URDF segments (parent link origin, child link origin).
    pub links: Vec<(Vec3, Vec3)>,
    /// Tool pose.
    pub tool: Option<Iso3>,
    /// Per rig camera: `world_from_cam` and the frustum's far corners.
    pub cameras: Vec<Option<(Iso3, [Vec3; 4])>>,
    /// Per target: the outline of its corner grid (world).
    pub boards: Vec<Option<[Vec3; 4]>>,
    /// Why something could not be drawn.
    pub notes: Vec<String>,
}

/// Computes the scene of `rig` with `bundle` at joint angles `q`.
pub fn scene(rig: &Rig, bundle: &Bundle, q: &[f64]) -> Scene {
    let mut notes = Vec::new();
    let mut values: Vec<(&str, f64)> = rig
        .arm
        .joint_names()
        .iter()
        .map(String::as_str)
        .zip(q.iter().copied())
        .collect();
    values.extend(rig.hand_preshape.iter().map(|(k, v)| (k.as_str(), *v)));
    let base = rig.arm.base_link();
    let mut links = Vec::new();
    for j in rig.robot.joints() {
        let a = rig.robot.relative_pose(base, &j.parent, &values);
        let b = rig.robot.relative_pose(base, &j.child, &values);
        match (a, b) {
            (Ok(a), Ok(b)) => links.push((a.translation.vector, b.translation.vector)),
            (Err(e), _) | (_, Err(e)) => {
                if notes.len() < 3 {
                    notes.push(format!("joint {}: {e}", j.name));
                }
            }
        }
    }
    let tool = frame_tool_pose(rig, bundle, Some(q));
    if tool.is_none() {
        notes.push("the frame's joint angles are outside the arm's limits".into());
    }
    let mut cameras = Vec::new();
    for rc in &rig.cameras {
        let Ok(cc) = bundle.calibrated_camera(rig, &rc.name) else {
            cameras.push(None);
            continue;
        };
        let world_from_cam = match rc.kind {
            CameraKind::Hand => tool.map(|t| t * cc.parent_from_cam),
            CameraKind::External => Some(cc.parent_from_cam),
        };
        let depth = if rc.kind == CameraKind::Hand {
            0.06
        } else {
            0.35
        };
        let (w, h) = (cc.model.width as f64 - 1.0, cc.model.height as f64 - 1.0);
        let corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(u, v)| {
            let ray = cc
                .model
                .unproject(&Vector2::new(u, v))
                .unwrap_or_else(|_| Vec3::z());
            // Scale to the depth plane z = depth (a ray past 90 deg: unit length).
            if ray.z > 0.1 {
                ray * (depth / ray.z)
            } else {
                ray * depth
            }
        });
        cameras.push(world_from_cam.map(|wc| (wc, corners.map(|c| (wc * Point3::from(c)).coords))));
    }
    let targets = bundle.target_poses(rig);
    let boards = rig
        .targets
        .iter()
        .zip(&targets)
        .map(|(t, pose)| {
            let world_from_board = match t.mount {
                Mount::World => Some(*pose),
                Mount::Tool => tool.map(|tl| tl * pose),
            }?;
            let (c, r) = t.board.inner_corners();
            let s = t.board.square_m();
            let (x1, y1) = ((c.max(1) - 1) as f64 * s, (r.max(1) - 1) as f64 * s);
            Some(
                [(0.0, 0.0), (x1, 0.0), (x1, y1), (0.0, y1)]
                    .map(|(x, y)| (world_from_board * Point3::new(x, y, 0.0)).coords),
            )
        })
        .collect();
    Scene {
        links,
        tool,
        cameras,
        boards,
        notes,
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
    let view = View {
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
struct View {
    orbit: Orbit,
    rect: egui::Rect,
    p: egui::Painter,
}

impl View {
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
