//! Captures tab: a frames x cameras grid (found, failed with the
//! detector's reason, excluded with the user's reason, no image), and the
//! open view: the image with the detected corners (green circles), the
//! bundle's reprojected corners (red crosses) and the residual vectors
//! magnified (orange, with the scale drawn).

use eframe::egui;

use super::{ViewKey, Workbench};

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    let Some(set) = wb.set.clone() else {
        ui.label("Load a capture set first.");
        return;
    };
    egui::Panel::left("capture_grid")
        .default_size(400.0)
        .show(ui, |ui| {
            ui.label(
                "Frames x cameras: ok = board found, X = no board (hover: why), ex = excluded, . = not detected yet",
            );
            egui::ScrollArea::both().show(ui, |ui| {
                egui::Grid::new("frames_x_cameras")
                    .min_col_width(22.0)
                    .spacing([4.0, 2.0])
                    .show(ui, |ui| {
                    ui.label("frame");
                    let short = short_names(&set.cameras.iter().map(|c| c.name.as_str()).collect::<Vec<_>>());
                    for (c, s) in set.cameras.iter().zip(short) {
                        ui.label(s).on_hover_text(c.name.as_str());
                    }
                    ui.end_row();
                    for (f, fr) in set.frames.iter().enumerate() {
                        ui.label(f.to_string());
                        for k in 0..set.cameras.len() {
                            if !fr.images.contains_key(&k) {
                                ui.label("");
                                continue;
                            }
                            let key = (f, k);
                            let (sym, col, why) = cell(wb, key);
                            let open = wb.open_view == Some(key);
                            let r = ui
                                .selectable_label(open, egui::RichText::new(sym).color(col))
                                .on_hover_text(why);
                            if r.clicked() {
                                wb.open_view = Some(key);
                                if let Some(rc) = wb.rig_index_of(k) {
                                    wb.selected_camera = Some(rc);
                                }
                            }
                        }
                        ui.end_row();
                    }
                });
            });
        });
    egui::CentralPanel::default_margins().show(ui, |ui| view(wb, ui));
}

/// Column headers: the initials of a name's `_`-separated parts
/// (`thumb_tip` -> `tt`), or the column number where two would clash.
fn short_names(names: &[&str]) -> Vec<String> {
    let initials: Vec<String> = names
        .iter()
        .map(|n| n.split('_').filter_map(|p| p.chars().next()).collect())
        .collect();
    let unique = initials
        .iter()
        .enumerate()
        .all(|(i, a)| initials.iter().skip(i + 1).all(|b| a != b));
    if unique {
        initials
    } else {
        (0..names.len()).map(|i| i.to_string()).collect()
    }
}

fn cell(wb: &Workbench, key: ViewKey) -> (&'static str, egui::Color32, String) {
    if let Some(why) = wb.failures.get(&key) {
        return (
            "X",
            egui::Color32::from_rgb(230, 70, 70),
            format!("no board: {why}"),
        );
    }
    if let Some(why) = wb.excluded.get(&key) {
        return (
            "ex",
            egui::Color32::from_rgb(230, 160, 60),
            format!("excluded: {why}"),
        );
    }
    let found = wb.corners.as_ref().and_then(|c| c.detections.get(&key));
    match found {
        Some(v) => {
            let rms = wb
                .residuals
                .as_ref()
                .and_then(|r| r.view(key))
                .map(|v| format!(", RMS {:.2} px", v.rms_px))
                .unwrap_or_default();
            (
                "ok",
                egui::Color32::from_rgb(90, 200, 110),
                format!("{} corners{rms}", v.corners.len()),
            )
        }
        None => (
            ".",
            egui::Color32::GRAY,
            "not detected yet (run a solve)".into(),
        ),
    }
}

/// The open view: its header, the magnification, the image with its
/// overlays, the residual scale and the legend.
fn view(wb: &mut Workbench, ui: &mut egui::Ui) {
    let Some(key) = wb.open_view else {
        ui.label("Click a cell of the grid (or a residual bar) to open a view.");
        return;
    };
    let Some(set) = wb.set.clone() else { return };
    let (f, k) = key;
    let Some(path) = set.frames.get(f).and_then(|fr| fr.images.get(&k)).cloned() else {
        ui.label("That view has no image.");
        return;
    };
    view_header(wb, ui, &set, key, &path);
    let fit = wb.residuals.as_ref().and_then(|r| r.view(key)).cloned();
    magnification(wb, ui);
    let detected = wb
        .corners
        .as_ref()
        .and_then(|c| c.detections.get(&key))
        .cloned();
    if let Some(v) = &fit {
        ui.label(format!(
            "{} corners, RMS {:.3} px, max {:.3} px (current bundle)",
            v.corners.len(),
            v.rms_px,
            v.max_px
        ));
    }
    let tex = match texture(wb, ui, &set, k, &path) {
        Ok(t) => t,
        Err(e) => {
            ui.colored_label(egui::Color32::from_rgb(240, 90, 90), e);
            return;
        }
    };
    let [iw, ih] = tex.size();
    let avail = ui.available_size() - egui::vec2(0.0, 30.0);
    let s = (avail.x / iw as f32).min(avail.y / ih as f32).max(0.1);
    let size = egui::vec2(iw as f32 * s, ih as f32 * s);
    // Auto: the view's largest residual drawn 40 screen px long.
    if wb.auto_magnify
        && let Some(v) = &fit
        && v.max_px > 0.0
    {
        wb.magnify = (40.0 / (v.max_px as f32 * s)).clamp(1.0, 5000.0);
    }
    let (rect, _) = ui.allocate_exact_size(size, egui::Sense::hover());
    let p = ui.painter_at(rect);
    p.image(
        tex.id(),
        rect,
        egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
        egui::Color32::WHITE,
    );
    corners(&p, rect, s, wb.magnify, fit.as_ref(), detected.as_ref());
    scale_bar(&p, rect, s, wb.magnify);
    ui.label(format!(
        "green o: detected, red x: reprojected with the current bundle, orange: residual (observed - reprojected) x{:.0}; the bar is the scale",
        wb.magnify
    ));
}

/// The view's title and image path, why it failed or was excluded, and the
/// exclude checkbox.
fn view_header(
    wb: &mut Workbench,
    ui: &mut egui::Ui,
    set: &crate::capture::CaptureSet,
    key: ViewKey,
    path: &std::path::Path,
) {
    let (f, k) = key;
    let cam_name = set
        .cameras
        .get(k)
        .map(|c| c.name.clone())
        .unwrap_or_default();
    ui.heading(format!("frame {f}, camera {cam_name}"));
    ui.label(path.display().to_string());
    if let Some(why) = wb.failures.get(&key) {
        ui.colored_label(
            egui::Color32::from_rgb(240, 90, 90),
            format!("Failed: {why}"),
        );
    }
    let mut excluded = wb.excluded.contains_key(&key);
    if let Some(why) = wb.excluded.get(&key) {
        ui.colored_label(
            egui::Color32::from_rgb(240, 170, 60),
            format!("Excluded: {why}"),
        );
    }
    if ui
        .checkbox(&mut excluded, "exclude this view from the next solve")
        .changed()
    {
        if excluded {
            wb.excluded.insert(key, "excluded by hand".into());
        } else {
            wb.excluded.remove(&key);
        }
    }
}

/// The auto checkbox and the residual magnification slider.
fn magnification(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.checkbox(&mut wb.auto_magnify, "auto");
        let l = ui.label("residual magnification");
        ui.add(egui::Slider::new(&mut wb.magnify, 1.0..=5000.0).logarithmic(true))
            .labelled_by(l.id);
    });
}

/// The view's image as a texture, loaded once and cached by path.
fn texture(
    wb: &mut Workbench,
    ui: &egui::Ui,
    set: &crate::capture::CaptureSet,
    k: usize,
    path: &std::path::Path,
) -> Result<egui::TextureHandle, String> {
    wb.textures
        .entry(path.to_path_buf())
        .or_insert_with(|| {
            set.load_image(k, path)
                .map(|img| {
                    let ci = egui::ColorImage::from_gray(
                        [img.width() as usize, img.height() as usize],
                        img.as_raw(),
                    );
                    ui.ctx().load_texture(
                        path.display().to_string(),
                        ci,
                        egui::TextureOptions::NEAREST,
                    )
                })
                .map_err(|e| e.to_string())
        })
        .clone()
}

/// Detected corners (green circles), reprojected corners (red crosses) and
/// the residuals magnified `magnify` times (orange), on an image drawn at
/// scale `s` in `rect`.
fn corners(
    p: &egui::Painter,
    rect: egui::Rect,
    s: f32,
    magnify: f32,
    fit: Option<&super::residuals::ViewFit>,
    detected: Option<&crate::calibrate::ViewCorners>,
) {
    // Pixel centres: pixel (0, 0) covers [-0.5, 0.5]^2 (geometry.rs).
    let to_screen =
        |u: f64, v: f64| rect.min + egui::vec2((u as f32 + 0.5) * s, (v as f32 + 0.5) * s);
    let green = egui::Color32::from_rgb(60, 230, 90);
    let red = egui::Color32::from_rgb(240, 60, 60);
    let orange = egui::Color32::from_rgb(255, 160, 30);
    if let Some(v) = fit {
        for c in &v.corners {
            let o = to_screen(c.observed[0], c.observed[1]);
            p.circle_stroke(o, 3.0, egui::Stroke::new(1.2, green));
            if let Some(pr) = c.predicted {
                let q = to_screen(pr[0], pr[1]);
                let d = 3.0;
                p.line_segment([q - egui::vec2(d, d), q + egui::vec2(d, d)], (1.2, red));
                p.line_segment([q - egui::vec2(d, -d), q + egui::vec2(d, -d)], (1.2, red));
                // Residual = observed - predicted, drawn from the corner.
                let m = magnify as f64;
                let tip = to_screen(
                    c.observed[0] + m * (c.observed[0] - pr[0]),
                    c.observed[1] + m * (c.observed[1] - pr[1]),
                );
                p.line_segment([o, tip], (1.5, orange));
            }
        }
    } else if let Some(d) = detected {
        for (_, px, _) in &d.corners {
            p.circle_stroke(to_screen(px.x, px.y), 3.0, egui::Stroke::new(1.2, green));
        }
    }
}

/// Scale: a round residual length drawn 60-150 screen px long.
fn scale_bar(p: &egui::Painter, rect: egui::Rect, s: f32, magnify: f32) {
    let orange = egui::Color32::from_rgb(255, 160, 30);
    let per_px = magnify * s;
    let unit = [
        0.001f32, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0,
    ]
    .into_iter()
    .find(|u| u * per_px >= 60.0)
    .unwrap_or(10.0);
    let len = unit * per_px;
    let y = rect.bottom() - 12.0;
    let x0 = rect.left() + 10.0;
    p.line_segment([egui::pos2(x0, y), egui::pos2(x0 + len, y)], (3.0, orange));
    p.text(
        egui::pos2(x0, y - 4.0),
        egui::Align2::LEFT_BOTTOM,
        format!("{unit} px of residual (drawn x{:.0})", magnify),
        egui::FontId::proportional(13.0),
        orange,
    );
}
