//! The selected camera's projection uncertainty in the window: the map of
//! [`crate::projection_uncertainty`] from the loaded bundle's covariance,
//! at the camera's default range, as a heat map on a log scale with the
//! corner-noise level drawn as a contour.

use eframe::egui;

use crate::bundle::BundleCamera;
use crate::projection_uncertainty::{CameraMap, CameraUncertainty, camera_map};
use crate::rig::Rig;

use super::Workbench;
use super::residuals::ramp;

/// The last map computed, with the bundle camera it was computed from (a
/// map costs a few ms: it is recomputed only when that camera changes).
pub type MapCache = Option<(BundleCamera, Result<CameraMap, String>)>;

/// The map of `camera` in the loaded bundle, from the cache if current.
fn current_map(wb: &mut Workbench, rig: &Rig, camera: &str) -> Option<Result<CameraMap, String>> {
    let bundle = wb.bundle.as_ref()?;
    let bc = bundle.camera(camera)?;
    if let Some((key, map)) = &wb.uncertainty_map
        && key == bc
    {
        return Some(map.clone());
    }
    let map = camera_map(bundle, rig, camera, None).map_err(|e| e.to_string());
    wb.uncertainty_map = Some((bc.clone(), map.clone()));
    Some(map)
}

/// The panel: figures, a warning where sigma exceeds the corner noise,
/// and the heat map.
pub fn panel(wb: &mut Workbench, ui: &mut egui::Ui, rig: &Rig, camera: &str) {
    ui.heading(format!("{camera}: projection uncertainty"));
    match current_map(wb, rig, camera) {
        None => {
            ui.label("Load a bundle to see its projection uncertainty.");
        }
        Some(Err(e)) => {
            ui.colored_label(egui::Color32::from_rgb(240, 90, 90), e);
        }
        Some(Ok(CameraMap::Unsolved)) => {
            ui.label("unsolved: the bundle keeps nominal values and has no uncertainty for it");
        }
        Some(Ok(CameraMap::NoUncertainty)) => {
            ui.label("the bundle has no uncertainty for this camera");
        }
        Some(Ok(CameraMap::Map(m))) => figures_and_map(ui, &m),
    }
}

fn figures_and_map(ui: &mut egui::Ui, m: &CameraUncertainty) {
    let map = &m.map;
    ui.label(format!(
        "1-sigma of the pixel of a point fixed in the parent frame at {:.2} m, worst direction: median {:.3} px, worst {:.3} px at ({:.0}, {:.0})",
        map.range_m, map.median_px, map.worst_px, map.worst_at[0], map.worst_at[1]
    ));
    if let (Some(noise), Some(frac)) = (m.residual_rms_px, m.fraction_over_rms())
        && frac > 0.0
    {
        ui.colored_label(
            egui::Color32::from_rgb(240, 150, 60),
            format!(
                "warning: above the residual RMS ({noise:.3} px) over {:.1} % of the image (outside the red line): add views with the board there",
                100.0 * frac
            ),
        );
    }
    let (lo, hi) = log_range(&map.sigma_px);
    ui.label(format!(
        "colour: log scale, dark = {lo:.3} px, yellow = {hi:.3} px"
    ));
    heat_map(ui, m, lo, hi);
}

/// The colour scale's ends: the worst sigma and the smallest finite one,
/// at least a thousandth of the worst.
fn log_range(sigma: &[f64]) -> (f64, f64) {
    let finite = sigma.iter().copied().filter(|s| s.is_finite() && *s > 0.0);
    let hi = finite.clone().fold(0.0_f64, f64::max).max(1e-12);
    let lo = finite.fold(f64::INFINITY, f64::min).max(hi * 1e-3).min(hi);
    (lo, hi)
}

/// The grid as coloured cells, and the contour where sigma crosses the
/// corner noise.
fn heat_map(ui: &mut egui::Ui, m: &CameraUncertainty, lo: f64, hi: f64) {
    let map = &m.map;
    let [w, h] = map.resolution;
    let size = egui::vec2(480.0, 480.0 * h as f32 / w.max(1) as f32);
    let (rect, _) = ui.allocate_exact_size(size, egui::Sense::hover());
    let p = ui.painter_at(rect);
    p.rect_filled(rect, 0.0, egui::Color32::from_gray(20));
    let (cw, ch) = (
        rect.width() / map.cols.max(1) as f32,
        rect.height() / map.rows.max(1) as f32,
    );
    let cell = |c: usize, r: usize| {
        egui::Rect::from_min_size(
            rect.min + egui::vec2(c as f32 * cw, r as f32 * ch),
            egui::vec2(cw, ch),
        )
    };
    let span = (hi / lo).log10().max(1e-9);
    for r in 0..map.rows {
        for c in 0..map.cols {
            let s = map.sigma_px[r * map.cols + c];
            if s.is_finite() && s > 0.0 {
                let t = ((s.max(lo) / lo).log10() / span) as f32;
                p.rect_filled(cell(c, r), 0.0, ramp(t));
            }
        }
    }
    if let Some(noise) = m.residual_rms_px {
        let over = |c: usize, r: usize| map.sigma_px[r * map.cols + c] > noise;
        let stroke = egui::Stroke::new(2.0, egui::Color32::from_rgb(255, 60, 60));
        for r in 0..map.rows {
            for c in 0..map.cols {
                let b = cell(c, r);
                if c + 1 < map.cols && over(c, r) != over(c + 1, r) {
                    p.line_segment([b.right_top(), b.right_bottom()], stroke);
                }
                if r + 1 < map.rows && over(c, r) != over(c, r + 1) {
                    p.line_segment([b.left_bottom(), b.right_bottom()], stroke);
                }
            }
        }
    }
    p.rect_stroke(
        rect,
        0.0,
        egui::Stroke::new(1.0, egui::Color32::GRAY),
        egui::StrokeKind::Inside,
    );
}
