//! A validation report on disk: per camera a residual vector field and a
//! per-view bar chart (PNG), and one HTML page that shows them all with the
//! figures beside them. Every file is written atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::bundle::CameraStatus;
use crate::fsutil::write_atomic;
use crate::plot::{PlotError, residual_field, uncertainty_map, view_bars};
use crate::projection_uncertainty::CameraUncertainty;
use crate::validation::{CameraValidation, ValidationReport};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A picture failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file or directory could not be written.
    #[error("writing {path}: {message}")]
    Write {
        /// Path.
        path: PathBuf,
        /// Cause.
        message: String,
    },
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The summary table's status cell: `unsolved` stands out.
fn status_cell(c: &CameraValidation) -> &'static str {
    match c.status {
        CameraStatus::Ok => "ok",
        CameraStatus::Unsolved => "<b style=\"color:#c00\">unsolved</b>",
    }
}

/// The line at the top of a camera's section: an unsolved camera's
/// residuals are those of its nominal (CAD) values, not a bad calibration.
fn verdict_line(c: &CameraValidation) -> String {
    match c.status {
        CameraStatus::Ok => String::new(),
        CameraStatus::Unsolved => format!(
            "<p style=\"color:#c00\"><b>unsolved</b>: the bundle holds this camera's nominal values, \
             so these residuals measure the CAD model, not a calibration. {}</p>",
            esc(&c.notes.join("; "))
        ),
    }
}

/// A camera's projection uncertainty section: the map, its figures and a
/// warning where it exceeds the corner noise; empty without a map.
fn uncertainty_section(
    dir: &Path,
    name: &str,
    maps: &[CameraUncertainty],
) -> Result<String, ReportError> {
    let Some(u) = maps.iter().find(|m| m.camera == name) else {
        return Ok(String::new());
    };
    let file = format!("{name}_uncertainty.png");
    uncertainty_map(
        &dir.join(&file),
        &format!("{name}: projection uncertainty"),
        &u.map,
        u.corner_noise_px,
    )?;
    let m = &u.map;
    let warning = match (u.corner_noise_px, u.fraction_over_noise()) {
        (Some(n), Some(f)) if f > 0.0 => format!(
            "<p style=\"color:#c00\">warning: above the corner noise ({n:.3} px, the residual RMS) over {:.1} % of the image (red contour).</p>",
            100.0 * f
        ),
        _ => String::new(),
    };
    Ok(format!(
        "<h3>Projection uncertainty</h3><p>A point held fixed in the parent frame at {:.2} m: \
         worst-direction 1-sigma median {:.3} px, worst {:.3} px at ({:.0}, {:.0}).</p>{warning}\
         <img src=\"{file}\" alt=\"projection uncertainty\">",
        m.range_m, m.median_px, m.worst_px, m.worst_at[0], m.worst_at[1]
    ))
}

/// Writes `dir/index.html` and the pictures for `report`, with the
/// projection uncertainty map of each camera that has one in `maps`;
/// returns the page.
pub fn write_report(
    dir: &Path,
    title: &str,
    report: &ValidationReport,
    maps: &[CameraUncertainty],
) -> Result<PathBuf, ReportError> {
    std::fs::create_dir_all(dir).map_err(|e| ReportError::Write {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut html = String::new();
    let _ = write!(
        html,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{t}</title>\
         <style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #ccc;padding:4px 8px;text-align:right}}th{{background:#eee}}\
         .cam{{margin-top:2em}}img{{max-width:100%;border:1px solid #ddd}}</style></head><body>\
         <h1>{t}</h1><h2>Summary</h2><table><tr><th>camera</th><th>status</th><th>RMS px</th><th>p95 px</th>\
         <th>max px</th><th>corners</th><th>views</th><th>closed loop median mm</th><th>max mm</th></tr>",
        t = esc(title)
    );
    for c in &report.cameras {
        let (cl_med, cl_max) = c
            .closed_loop
            .map_or(("-".to_string(), "-".to_string()), |d| {
                (format!("{:.3}", d.median_mm), format!("{:.3}", d.max_mm))
            });
        let _ = write!(
            html,
            "<tr><td style=\"text-align:left\"><a href=\"#{n}\">{n}</a></td><td>{}</td><td>{:.3}</td><td>{:.3}</td>\
             <td>{:.3}</td><td>{}</td><td>{}</td><td>{cl_med}</td><td>{cl_max}</td></tr>",
            status_cell(c),
            c.stats.rms_px,
            c.stats.p95_px,
            c.stats.max_px,
            c.stats.points,
            c.stats.views,
            n = esc(&c.name)
        );
    }
    html.push_str("</table>");
    if !report.stereo_closed_loop.is_empty() {
        html.push_str(
            "<h2>Stereo triangulation against the kinematics</h2><table><tr><th>pair</th>\
             <th>median mm</th><th>p95 mm</th><th>max mm</th><th>corners</th></tr>",
        );
        for (pair, d) in &report.stereo_closed_loop {
            let _ = write!(
                html,
                "<tr><td style=\"text-align:left\">{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td></tr>",
                esc(pair),
                d.median_mm,
                d.p95_mm,
                d.max_mm,
                d.points
            );
        }
        html.push_str("</table>");
    }
    for c in &report.cameras {
        let field = format!("{}_residuals.png", c.name);
        let bars = format!("{}_views.png", c.name);
        let max = c.stats.max_px.max(1e-6);
        // Magnify so that the largest residual is ~8 % of the image width.
        let magnify = (0.08 * f64::from(c.resolution[0]) / max)
            .clamp(1.0, 2000.0)
            .round();
        residual_field(
            &dir.join(&field),
            &format!("{}: residuals x{magnify:.0}", c.name),
            c.resolution,
            &c.vectors,
            magnify,
        )?;
        let labels: Vec<String> = c.per_view.iter().map(|v| v.view.clone()).collect();
        let values: Vec<f64> = c.per_view.iter().map(|v| v.rms_px).collect();
        view_bars(
            &dir.join(&bars),
            &format!("{}: RMS per view (dashed: 3 x camera RMS)", c.name),
            &labels,
            &values,
            Some(3.0 * c.stats.rms_px),
        )?;
        let _ = write!(
            html,
            "<div class=\"cam\" id=\"{n}\"><h2>{n}</h2>{}<p>RMS {:.3} px, p95 {:.3} px, max {:.3} px over {} corners in {} views.</p>\
             <img src=\"{field}\" alt=\"residual field\"><br><img src=\"{bars}\" alt=\"per-view RMS\">\
             <h3>Worst corners</h3><table><tr><th>view</th><th>corner</th><th>px</th></tr>",
            verdict_line(c),
            c.stats.rms_px,
            c.stats.p95_px,
            c.stats.max_px,
            c.stats.points,
            c.stats.views,
            n = esc(&c.name)
        );
        let unc = uncertainty_section(dir, &c.name, maps)?;
        for w in &c.worst {
            let _ = write!(
                html,
                "<tr><td style=\"text-align:left\">{}</td><td>{}</td><td>{:.3}</td></tr>",
                esc(&w.view),
                w.corner,
                w.residual_px
            );
        }
        html.push_str("</table>");
        html.push_str(&unc);
        html.push_str("</div>");
    }
    html.push_str("</body></html>\n");
    let page = dir.join("index.html");
    write_atomic(&page, html.as_bytes()).map_err(|e| ReportError::Write {
        path: page.clone(),
        message: e.to_string(),
    })?;
    Ok(page)
}
