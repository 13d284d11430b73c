//! Export tab: writes the current bundle atomically
//! ([`crate::bundle::Bundle::write`]), re-reads it to validate it, and
//! shows per camera how far it moved from the last exported bundle
//! ([`crate::diff::diff`]), in mm and deg against the combined 1-sigma.

use std::path::PathBuf;

use eframe::egui;

use super::Workbench;
use crate::bundle::Bundle;
use crate::diff::{BundleDiff, diff};

/// The Export tab's state.
#[derive(Debug, Clone, Default)]
pub struct ExportState {
    /// Where to write.
    pub path_field: String,
    /// The bundle last exported (this session, or found at the path).
    pub last: Option<(PathBuf, Bundle)>,
    /// The diff shown: the last export against the one before it.
    pub diff: Option<Result<BundleDiff, String>>,
    /// The path last checked for an earlier export.
    pub probed: Option<PathBuf>,
    /// The outcome of the last export.
    pub message: Option<Result<String, String>>,
}

/// Writes the current bundle to `path`; returns what to show.
pub fn export(wb: &mut Workbench, path: PathBuf) -> Result<String, String> {
    let rig = wb.rig.clone().ok_or("load a rig first")?;
    let b = wb.bundle.clone().ok_or("no bundle to export")?;
    // The previous export: from this session, else the file being replaced.
    let previous = match &wb.export.last {
        Some((_, b)) => Some(b.clone()),
        None => path
            .exists()
            .then(|| Bundle::load(&path, &rig).ok())
            .flatten(),
    };
    b.write(&path).map_err(|e| e.to_string())?;
    let back = Bundle::load(&path, &rig).map_err(|e| format!("re-reading the export: {e}"))?;
    wb.export.diff = previous.map(|p| diff(&p, &back).map_err(|e| e.to_string()));
    wb.export.last = Some((path.clone(), back));
    Ok(format!(
        "wrote {} ({} cameras; validated on reload)",
        path.display(),
        b.cameras.len()
    ))
}

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.heading("Export the bundle");
    ui.horizontal(|ui| {
        let l = ui.label("File");
        ui.add(egui::TextEdit::singleline(&mut wb.export.path_field).desired_width(420.0))
            .labelled_by(l.id);
        let can = wb.bundle.is_some() && !wb.export.path_field.trim().is_empty();
        if ui
            .add_enabled(can, egui::Button::new("Export bundle"))
            .clicked()
        {
            let p = PathBuf::from(wb.export.path_field.trim());
            let r = export(wb, p);
            wb.export.message = Some(r);
        }
    });
    // The file at the export path is the last export until one is made here.
    let field = PathBuf::from(wb.export.path_field.trim());
    if wb.export.last.is_none()
        && wb.export.probed.as_ref() != Some(&field)
        && let Some(rig) = wb.rig.clone()
    {
        wb.export.probed = Some(field.clone());
        if field.is_file() {
            match Bundle::load(&field, &rig) {
                Ok(b) => wb.export.last = Some((field, b)),
                Err(e) => {
                    wb.export.message = Some(Err(format!(
                        "the file there is not a bundle of this rig and will be replaced: {e}"
                    )))
                }
            }
        }
    }
    match &wb.export.message {
        Some(Ok(m)) => {
            ui.colored_label(egui::Color32::from_rgb(120, 200, 120), m.as_str());
        }
        Some(Err(e)) => {
            ui.colored_label(
                egui::Color32::from_rgb(240, 90, 90),
                format!("Export failed: {e}"),
            );
        }
        None => {}
    }
    // What would change: the current bundle against the last export.
    if let (Some((p, last)), Some(cur)) = (&wb.export.last, &wb.bundle) {
        ui.separator();
        ui.label(format!(
            "Current bundle against the last export ({})",
            p.display()
        ));
        diff_table(ui, "pending", &diff(last, cur).map_err(|e| e.to_string()));
    }
    if let Some(d) = &wb.export.diff {
        ui.separator();
        ui.label("Last export against the export before it");
        diff_table(ui, "exported", d);
    } else if matches!(wb.export.message, Some(Ok(_))) {
        ui.label("No earlier export to compare the last one with.");
    }
}

fn diff_table(ui: &mut egui::Ui, id: &str, d: &Result<BundleDiff, String>) {
    let d = match d {
        Ok(d) => d,
        Err(e) => {
            ui.colored_label(egui::Color32::from_rgb(240, 90, 90), e.as_str());
            return;
        }
    };
    egui::Grid::new(("diff", id)).striped(true).show(ui, |ui| {
        for h in [
            "camera",
            "moved mm",
            "1 sigma mm",
            "turned deg",
            "1 sigma deg",
            "projection p95 px",
            "Mahalanobis",
            "verdict",
        ] {
            ui.strong(h);
        }
        ui.end_row();
        for (name, c) in &d.cameras {
            ui.label(name.as_str());
            ui.label(format!("{:.3}", c.translation_mm));
            ui.label(
                c.translation_sigma_mm
                    .map(|s| format!("{s:.3}"))
                    .unwrap_or_else(|| "-".into()),
            );
            ui.label(format!("{:.3}", c.rotation_deg));
            ui.label(
                c.rotation_sigma_deg
                    .map(|s| format!("{s:.3}"))
                    .unwrap_or_else(|| "-".into()),
            );
            ui.label(format!("{:.2}", c.projection_diff_px_p95));
            ui.label(match (c.mahalanobis, c.mahalanobis_limit) {
                (Some(d), Some(l)) => format!("{d:.2} (limit {l:.2}, {} dof)", c.mahalanobis_dof),
                _ => "-".into(),
            });
            let has_sigma = c.mahalanobis.is_some() || c.projection_sigma_px_p95.is_some();
            if c.significant {
                ui.colored_label(
                    egui::Color32::from_rgb(240, 150, 60),
                    "moved (beyond 3 sigma, combined covariance)",
                );
            } else if has_sigma {
                ui.label("within 3 sigma (combined covariance)");
            } else {
                // diff() needs the std of both bundles to combine them.
                ui.weak("no uncertainty in one of the bundles");
            }
            ui.end_row();
        }
    });
    if !d.unmatched.is_empty() {
        ui.label(format!("only in one bundle: {}", d.unmatched.join(", ")));
    }
}
