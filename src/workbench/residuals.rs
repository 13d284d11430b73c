//! Residuals tab: per-view RMS bars of the selected camera (click a bar to
//! open the view; drag the threshold line to exclude the views above it
//! from the next solve), the per-camera table, and the residual heat map
//! and board coverage over the image area.
//!
//! Residuals are the current bundle's alone, as in
//! [`crate::validation`]: every detected corner predicted through the
//! lens, `T_parent_cam`, the target pose and the arm's forward kinematics
//! at the frame's joints (with the bundle's joint offsets); nothing is
//! rejected, so an outlier the solver set aside shows here.

use nalgebra::{Point3, Vector2};

use eframe::egui;
use egui_plot::{Bar, BarChart, HLine, Plot, PlotPoint, PlotTransform};

use super::{Tab, ViewKey, Workbench};
use crate::board::Mount;
use crate::bundle::{Bundle, CameraStatus, PoseStd};
use crate::calibrate::Detections;
use crate::calibrate::diagnostics::percentile;
use crate::calibrate::rig_solve::RigData;
use crate::camera::CameraModel;
use crate::capture::CaptureSet;
use crate::geometry::Iso3;
use crate::rig::{CameraKind, Rig};
use crate::rig_scene::tool_pose;
use crate::validation::CoverageGrid;

/// One corner: where it was found and where the bundle puts it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerFit {
    /// Corner id.
    pub id: usize,
    /// Detected pixel.
    pub observed: [f64; 2],
    /// Predicted pixel (`None`: behind the camera or no joint angles).
    pub predicted: Option<[f64; 2]>,
}

/// One view's residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFit {
    /// `(frame, capture-set camera)`.
    pub key: ViewKey,
    /// Rig camera index.
    pub camera: usize,
    /// Corners.
    pub corners: Vec<CornerFit>,
    /// RMS over the predicted corners, px.
    pub rms_px: f64,
    /// Largest, px.
    pub max_px: f64,
}

/// One camera's summary over all its views.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraFit {
    /// RMS, px.
    pub rms_px: f64,
    /// 95th percentile, px.
    pub p95_px: f64,
    /// Largest, px.
    pub max_px: f64,
    /// Predicted corners.
    pub points: usize,
    /// Views.
    pub views: usize,
}

/// The residuals of a bundle on a capture set's corners.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResidualSet {
    /// Per view (sorted by camera, then frame).
    pub views: Vec<ViewFit>,
    /// Per rig camera.
    pub cameras: Vec<CameraFit>,
}

impl ResidualSet {
    /// The views of rig camera `c`.
    pub fn of_camera(&self, c: usize) -> impl Iterator<Item = &ViewFit> {
        self.views.iter().filter(move |v| v.camera == c)
    }

    /// The view `key`.
    pub fn view(&self, key: ViewKey) -> Option<&ViewFit> {
        self.views.iter().find(|v| v.key == key)
    }
}

/// `cam_from_board` of rig camera `c` at a frame's tool pose, from the
/// bundle's camera pose and target pose.
pub fn cam_from_board(
    kind: CameraKind,
    mount: Mount,
    parent_from_cam: &Iso3,
    mount_from_board: &Iso3,
    world_from_tool: Option<&Iso3>,
) -> Option<Iso3> {
    let parent_from_mount = match (kind, mount) {
        (CameraKind::Hand, Mount::Tool) | (CameraKind::External, Mount::World) => Iso3::identity(),
        (CameraKind::External, Mount::Tool) => *world_from_tool?,
        (CameraKind::Hand, Mount::World) => world_from_tool?.inverse(),
    };
    Some(parent_from_cam.inverse() * parent_from_mount * mount_from_board)
}

/// Residuals of `bundle` on `detections` of `set`.
pub fn compute(
    rig: &Rig,
    bundle: &Bundle,
    set: &CaptureSet,
    detections: &Detections,
) -> Result<ResidualSet, String> {
    let data = RigData::from_capture(rig, set, detections).map_err(|e| e.to_string())?;
    let mut models: Vec<(CameraModel, Iso3)> = Vec::new();
    for c in &rig.cameras {
        let cc = bundle
            .calibrated_camera(rig, &c.name)
            .map_err(|e| e.to_string())?;
        models.push((cc.model, cc.parent_from_cam));
    }
    let targets = bundle.target_poses(rig);
    let mut out = ResidualSet::default();
    for (c, views) in data.views.iter().enumerate() {
        // `from_capture` gives one entry per rig camera and valid target
        // indices; a mismatch leaves the camera out rather than panicking.
        let (Some(rc), Some((model, parent_from_cam)), Some(&t)) = (
            rig.cameras.get(c),
            models.get(c),
            data.target_of_camera.get(c),
        ) else {
            out.cameras.push(CameraFit::default());
            continue;
        };
        let (Some(target), Some(mount_from_board)) = (rig.targets.get(t), targets.get(t)) else {
            out.cameras.push(CameraFit::default());
            continue;
        };
        let board = target.board.corners();
        let Some(k) = set.camera_index(&rc.name) else {
            out.cameras.push(CameraFit::default());
            continue;
        };
        let mut norms = Vec::new();
        let mut nviews = 0;
        let dt = bundle
            .camera(&rc.name)
            .and_then(|b| b.time_offset_s)
            .unwrap_or(0.0);
        for v in &views.views {
            let q = data.view_joints_offset(c, v.frame, dt);
            let tool = tool_pose(rig, bundle, q.as_deref());
            let cb = cam_from_board(
                rc.kind,
                target.mount,
                parent_from_cam,
                mount_from_board,
                tool.as_ref(),
            );
            let mut corners = Vec::with_capacity(v.corners.len());
            let mut sq = 0.0;
            let mut n = 0usize;
            let mut max = 0.0_f64;
            for &(id, px, _) in &v.corners {
                let predicted = cb.as_ref().and_then(|cb| {
                    let p = board.get(id)?;
                    let uv: Vector2<f64> = model.project(&(cb * Point3::from(*p)).coords)?;
                    Some([uv.x, uv.y])
                });
                if let Some(p) = predicted {
                    let e = ((p[0] - px.x).powi(2) + (p[1] - px.y).powi(2)).sqrt();
                    sq += e * e;
                    n += 1;
                    max = max.max(e);
                    norms.push(e);
                }
                corners.push(CornerFit {
                    id,
                    observed: [px.x, px.y],
                    predicted,
                });
            }
            if n > 0 {
                nviews += 1;
            }
            out.views.push(ViewFit {
                key: (v.frame, k),
                camera: c,
                corners,
                rms_px: if n > 0 {
                    (sq / n as f64).sqrt()
                } else {
                    f64::NAN
                },
                max_px: max,
            });
        }
        norms.sort_by(f64::total_cmp);
        out.cameras.push(CameraFit {
            rms_px: (norms.iter().map(|e| e * e).sum::<f64>() / norms.len().max(1) as f64).sqrt(),
            p95_px: percentile(&norms, 0.95),
            max_px: norms.last().copied().unwrap_or(0.0),
            points: norms.len(),
            views: nviews,
        });
    }
    out.views.sort_by_key(|v| (v.camera, v.key.0));
    Ok(out)
}

/// The bar chart as drawn: where each bar is (for clicks and tests).
#[derive(Debug, Clone)]
pub struct BarLayout {
    /// Plot to screen transform.
    pub transform: PlotTransform,
    /// `(x, height, view)` per bar.
    pub bars: Vec<(f64, f64, ViewKey)>,
    /// The camera charted.
    pub camera: usize,
}

impl BarLayout {
    /// The screen position of the middle of the bar of `view`.
    pub fn screen_pos(&self, view: ViewKey) -> Option<egui::Pos2> {
        let (x, h, _) = self.bars.iter().find(|b| b.2 == view)?;
        Some(
            self.transform
                .position_from_point(&PlotPoint::new(*x, h * 0.5)),
        )
    }
}

/// Marks the views of camera `c` whose RMS exceeds `threshold` as
/// excluded (and un-marks those the threshold excluded before and no
/// longer does). Manual exclusions are kept.
pub fn apply_threshold(wb: &mut Workbench, c: usize, threshold: f64) {
    let Some(res) = &wb.residuals else { return };
    let tag = "above the threshold";
    let keys: Vec<(ViewKey, f64)> = res.of_camera(c).map(|v| (v.key, v.rms_px)).collect();
    for (key, rms) in keys {
        let by_threshold = wb.excluded.get(&key).is_some_and(|r| r.contains(tag));
        if rms.is_finite() && rms > threshold {
            wb.excluded.insert(
                key,
                format!("RMS {rms:.2} px is {tag} of {threshold:.2} px"),
            );
        } else if by_threshold {
            wb.excluded.remove(&key);
        }
    }
    wb.thresholds.insert(c, threshold);
}

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    let Some(rig) = wb.rig.clone() else {
        ui.label("Load a rig first.");
        return;
    };
    let c = wb
        .selected_camera
        .unwrap_or(0)
        .min(rig.cameras.len().saturating_sub(1));
    let Some(rc) = rig.cameras.get(c) else { return };
    let Some(res) = wb.residuals.clone() else {
        ui.label("No residuals yet: load a capture set and run a solve (Solve tab), or load a bundle after detection.");
        ui.separator();
        super::uncertainty::panel(wb, ui, &rig, &rc.name);
        return;
    };
    egui::ScrollArea::vertical().show(ui, |ui| {
        ui.heading(format!("Residuals of {} (per view RMS, px)", rc.name));
        let views: Vec<&ViewFit> = res.of_camera(c).collect();
        let max_rms = views
            .iter()
            .map(|v| v.rms_px)
            .filter(|r| r.is_finite())
            .fold(0.0_f64, f64::max);
        let threshold = threshold_controls(wb, ui, c, &views, max_rms);
        bar_plot(wb, ui, c, &views, max_rms, threshold);

        ui.separator();
        ui.heading("Per camera");
        summary_table(wb, ui, &rig, &res);
        ui.separator();
        ui.heading(format!("{}: residual heat map and coverage", rc.name));
        heat_and_coverage(ui, rc.model.width, rc.model.height, &views);
        ui.separator();
        super::uncertainty::panel(wb, ui, &rig, &rc.name);
        ui.separator();
        save_figures_row(wb, ui, &rc.name, [rc.model.width, rc.model.height], &views);
    });
}

/// The folder field and "Save figures" button: the camera's pictures as
/// the report draws them ([`super::figures::save`]).
fn save_figures_row(
    wb: &mut Workbench,
    ui: &mut egui::Ui,
    name: &str,
    resolution: [u32; 2],
    views: &[&ViewFit],
) {
    ui.horizontal(|ui| {
        let l = ui.label("Figures folder");
        ui.add(egui::TextEdit::singleline(&mut wb.figures_field).desired_width(320.0))
            .labelled_by(l.id);
        let can = !views.is_empty() && !wb.figures_field.trim().is_empty();
        if ui
            .add_enabled(can, egui::Button::new("Save figures (PNG + SVG)"))
            .clicked()
        {
            let noise_sigma_px = wb
                .bundle
                .as_ref()
                .and_then(|b| b.camera(name))
                .filter(|c| c.status == crate::bundle::CameraStatus::Ok)
                .and_then(|c| c.residuals.as_ref())
                .map(|r| r.rms_px / std::f64::consts::SQRT_2);
            let f = super::figures::CameraFigures {
                name,
                resolution,
                views,
                noise_sigma_px,
                map: &wb.uncertainty_map,
            };
            let dir = std::path::PathBuf::from(wb.figures_field.trim());
            wb.figures_message = Some(
                super::figures::save(&f, &dir)
                    .map(|files| format!("wrote {} files into {}", files.len(), dir.display())),
            );
        }
    });
    match &wb.figures_message {
        Some(Ok(m)) => {
            ui.label(m);
        }
        Some(Err(e)) => {
            ui.colored_label(egui::Color32::RED, e);
        }
        None => {}
    }
}

/// Camera `c`'s exclusion threshold field, the exclusion count and the
/// Clear button; returns the threshold drawn.
fn threshold_controls(
    wb: &mut Workbench,
    ui: &mut egui::Ui,
    c: usize,
    views: &[&ViewFit],
    max_rms: f64,
) -> f64 {
    let mut threshold =
        wb.thresholds
            .get(&c)
            .copied()
            .unwrap_or(if max_rms > 0.0 { max_rms * 1.1 } else { 1.0 });
    ui.horizontal(|ui| {
        let l = ui.label("Exclusion threshold (px):");
        let r = ui
            .add(
                egui::DragValue::new(&mut threshold)
                    .speed(0.01)
                    .range(0.0..=1e4),
            )
            .labelled_by(l.id);
        if r.changed() {
            apply_threshold(wb, c, threshold);
        }
        let n_ex = views.iter().filter(|v| wb.excluded.contains_key(&v.key)).count();
        ui.label(format!(
            "{n_ex} of {} views excluded from the next solve (drag the red line; click a bar to open the view)",
            views.len()
        ));
        if ui.button("Clear exclusions").clicked() {
            let keys: Vec<ViewKey> = views.iter().map(|v| v.key).collect();
            for k in keys {
                wb.excluded.remove(&k);
            }
            wb.thresholds.remove(&c);
        }
    });
    threshold
}

/// One bar per view of camera `c` (red: excluded, yellow: open) and the
/// threshold line: dragging moves the threshold, a click opens the view.
fn bar_plot(
    wb: &mut Workbench,
    ui: &mut egui::Ui,
    c: usize,
    views: &[&ViewFit],
    max_rms: f64,
    threshold: f64,
) {
    let bars: Vec<Bar> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let colour = if wb.excluded.contains_key(&v.key) {
                egui::Color32::from_rgb(200, 60, 60)
            } else if wb.open_view == Some(v.key) {
                egui::Color32::from_rgb(240, 200, 60)
            } else {
                egui::Color32::from_rgb(80, 140, 220)
            };
            Bar::new(i as f64, if v.rms_px.is_finite() { v.rms_px } else { 0.0 })
                .width(0.8)
                .fill(colour)
                .name(format!("frame {}", v.key.0))
        })
        .collect();
    let layout: Vec<(f64, f64, ViewKey)> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            (
                i as f64,
                if v.rms_px.is_finite() { v.rms_px } else { 0.0 },
                v.key,
            )
        })
        .collect();
    let nbars = layout.len();
    let ymax = (max_rms * 1.25).max(1e-3);
    let resp = Plot::new(("residual_bars", c))
        .height(240.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .allow_double_click_reset(false)
        .x_axis_label("view (bar label: frame)")
        .y_axis_label("RMS px")
        .show(ui, |pu| {
            // Fixed bounds: a dragged threshold must not rescale the
            // axis under the pointer.
            pu.set_plot_bounds_x(-0.6..=(nbars as f64 - 0.4).max(0.6));
            pu.set_plot_bounds_y(0.0..=ymax);
            pu.bar_chart(BarChart::new("RMS per view", bars));
            pu.hline(
                HLine::new("threshold", threshold)
                    .color(egui::Color32::from_rgb(230, 40, 40))
                    .width(2.0),
            );
            pu.pointer_coordinate()
        });
    bar_input(wb, resp, layout, c, max_rms);
}

/// A drag on the bar plot moves camera `c`'s threshold, a click on a bar
/// opens its view; stores the chart as drawn ([`BarLayout`]).
fn bar_input(
    wb: &mut Workbench,
    resp: egui_plot::PlotResponse<Option<egui_plot::PlotPoint>>,
    layout: Vec<(f64, f64, ViewKey)>,
    c: usize,
    max_rms: f64,
) {
    let pointer = resp.inner;
    if resp.response.dragged()
        && let Some(p) = pointer
    {
        let t = p.y.max(0.0);
        apply_threshold(wb, c, t);
    } else if resp.response.clicked()
        && let Some(p) = pointer
        && let Some((_, h, key)) = layout.iter().find(|(x, _, _)| (p.x - x).abs() <= 0.4)
        && p.y >= 0.0
        && p.y <= h.max(max_rms * 0.05)
    {
        wb.open_view = Some(*key);
        wb.tab = Tab::Captures;
    }
    wb.bars = Some(BarLayout {
        transform: resp.transform,
        bars: layout,
        camera: c,
    });
}

/// A pose sigma's root sum of squares, or `-` without one.
fn fmt_std(std: Option<PoseStd>, norm: fn(&PoseStd) -> f64) -> String {
    std.map_or_else(|| "-".into(), |p| format!("{:.3}", norm(&p)))
}

fn summary_table(wb: &mut Workbench, ui: &mut egui::Ui, rig: &Rig, res: &ResidualSet) {
    egui::Grid::new("camera_summary")
        .striped(true)
        .num_columns(11)
        .show(ui, |ui| {
            for h in [
                "camera",
                "status",
                "views",
                "RMS px",
                "p95 px",
                "max px",
                "sigma fx px",
                "sigma rot deg",
                "sigma pos mm",
                "solve RMS (inliers)",
                "warnings",
            ] {
                ui.strong(h);
            }
            ui.end_row();
            for (i, rc) in rig.cameras.iter().enumerate() {
                let fit = res.cameras.get(i).copied().unwrap_or_default();
                let bc = wb.bundle.as_ref().and_then(|b| b.camera(&rc.name));
                let notes: Vec<String> = wb
                    .calibration
                    .as_ref()
                    .and_then(|c| c.cameras.get(i))
                    .map(|r| r.notes.clone())
                    .or_else(|| bc.map(|b| b.notes.clone()))
                    .unwrap_or_default();
                if ui
                    .selectable_label(wb.selected_camera == Some(i), rc.name.as_str())
                    .clicked()
                {
                    wb.selected_camera = Some(i);
                }
                match bc.map(|b| &b.status) {
                    Some(CameraStatus::Unsolved) => {
                        ui.colored_label(egui::Color32::from_rgb(230, 120, 60), "unsolved")
                    }
                    Some(CameraStatus::Ok) => ui.label("ok"),
                    None => ui.label("-"),
                };
                ui.label(fit.views.to_string());
                if fit.points > 0 {
                    ui.label(format!("{:.3}", fit.rms_px));
                    ui.label(format!("{:.3}", fit.p95_px));
                    ui.label(format!("{:.3}", fit.max_px));
                } else {
                    ui.label("-");
                    ui.label("-");
                    ui.label("-");
                }
                ui.label(
                    bc.and_then(|b| b.lens_std("fx"))
                        .map(|v| format!("{v:.3}"))
                        .unwrap_or_else(|| "-".into()),
                );
                let pose = bc.and_then(|b| b.pose_std());
                ui.label(fmt_std(pose, PoseStd::rotation_norm_deg));
                ui.label(fmt_std(pose, PoseStd::translation_norm_mm));
                ui.label(
                    bc.and_then(|b| b.residuals)
                        .map(|r| format!("{:.3}", r.rms_px))
                        .unwrap_or_else(|| "-".into()),
                );
                if notes.is_empty() {
                    ui.label("none");
                } else {
                    ui.colored_label(
                        egui::Color32::from_rgb(230, 180, 60),
                        format!("{} warning(s)", notes.len()),
                    )
                    .on_hover_text(notes.join("\n"));
                }
                ui.end_row();
            }
        });
}

/// Colour ramp from dark blue (0) to yellow (1).
pub fn ramp(t: f32) -> egui::Color32 {
    let t = t.clamp(0.0, 1.0);
    let r = (255.0 * t.powf(0.8)) as u8;
    let g = (230.0 * t) as u8;
    let b = (160.0 * (1.0 - t) + 30.0) as u8;
    egui::Color32::from_rgb(r, g, b)
}

/// The mean |residual| and the views with corners per cell of the
/// report's coverage grid ([`CoverageGrid`]: one grid for both).
fn heat_and_coverage(ui: &mut egui::Ui, w: u32, h: u32, views: &[&ViewFit]) {
    let observed: Vec<Vec<[f64; 2]>> = views
        .iter()
        .map(|v| v.corners.iter().map(|c| c.observed).collect())
        .collect();
    let grid = CoverageGrid::of([w, h], observed.iter().map(Vec::as_slice));
    let (gx, gy) = (grid.cols, grid.rows);
    let mut sum = vec![0.0f64; gx * gy];
    let mut count = vec![0usize; gx * gy];
    for c in views.iter().flat_map(|v| &v.corners) {
        if let (Some(k), Some(p)) = (grid.cell_of(c.observed), c.predicted) {
            sum[k] += ((p[0] - c.observed[0]).powi(2) + (p[1] - c.observed[1]).powi(2)).sqrt();
            count[k] += 1;
        }
    }
    let mean = |k: usize| (count[k] > 0).then(|| sum[k] / count[k] as f64);
    let mean_max = (0..gx * gy).filter_map(mean).fold(0.0_f64, f64::max);
    let seen_max = grid.views.iter().copied().max().unwrap_or(0);
    let covered = grid.views.iter().filter(|s| **s > 0).count();
    ui.horizontal(|ui| {
        let size = egui::vec2(360.0, 360.0 * h as f32 / w.max(1) as f32);
        for (title, is_heat) in [
            ("mean |residual| per cell", true),
            ("views with corners per cell", false),
        ] {
            ui.vertical(|ui| {
                ui.label(if is_heat {
                    format!("{title} (yellow = {mean_max:.2} px)")
                } else {
                    format!(
                        "coverage: {title} ({covered}/{} cells seen, yellow = {seen_max})",
                        gx * gy
                    )
                });
                let (rect, _) = ui.allocate_exact_size(size, egui::Sense::hover());
                let p = ui.painter_at(rect);
                p.rect_filled(rect, 0.0, egui::Color32::from_gray(20));
                let cw = rect.width() / gx as f32;
                let ch = rect.height() / gy as f32;
                for y in 0..gy {
                    for x in 0..gx {
                        let k = y * gx + x;
                        let cell = egui::Rect::from_min_size(
                            rect.min + egui::vec2(x as f32 * cw, y as f32 * ch),
                            egui::vec2(cw - 1.0, ch - 1.0),
                        );
                        let colour = if is_heat {
                            mean(k).map(|m| ramp((m / mean_max.max(1e-9)) as f32))
                        } else {
                            (grid.views[k] > 0)
                                .then(|| ramp(grid.views[k] as f32 / seen_max.max(1) as f32))
                        };
                        if let Some(col) = colour {
                            p.rect_filled(cell, 0.0, col);
                        }
                    }
                }
                p.rect_stroke(
                    rect,
                    0.0,
                    egui::Stroke::new(1.0, egui::Color32::GRAY),
                    egui::StrokeKind::Inside,
                );
            });
        }
    });
}
