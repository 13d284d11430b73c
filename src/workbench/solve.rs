//! Solve tab: detection and the whole-rig calibration
//! ([`crate::calibrate::rig_solve::calibrate_rig`]) in a background thread,
//! with the stage progress, the solver's cost per accepted step (after the
//! solve: `calibrate_rig` has no progress callback) and the per-camera
//! outcome; errors show here, in place.

use std::sync::Arc;

use eframe::egui;
use egui_plot::{Line, Plot, PlotPoints};

use super::jobs::{SolveInput, SolveOutput, spawn_solve};
use super::{BundleOrigin, Workbench};
use crate::bundle::CameraStatus;
use crate::calibrate::lens_select::DEFAULT_FOLDS;
use crate::calibrate::model_select::{ModelSelection, SelectOptions};
use crate::calibrate::rig_solve::{KinematicModel, RigBow, RigCalibration, RigLens, RigOptions};
use crate::camera::LensModel;

/// The Solve tab's state.
#[derive(Debug, Clone)]
pub struct SolveState {
    /// A solve runs.
    pub running: bool,
    /// Stage text.
    pub stage: String,
    /// Progress in [0, 1].
    pub fraction: f32,
    /// The last error, shown in place.
    pub error: Option<String>,
    /// Summary of the last successful solve.
    pub summary: Option<String>,
    /// Re-detect corners even if the set was detected before.
    pub redetect: bool,
    /// Refine the lenses in the joint problem.
    pub refine_intrinsics: bool,
    /// The kinematic model (`None`: chosen by held-out prediction).
    pub kinematics: Option<KinematicModel>,
    /// Each camera's lens model: the rig's, one named, or chosen per
    /// camera by held-out prediction.
    pub lens: RigLens,
    /// Whether the targets' bow is solved.
    pub bow: RigBow,
    /// The last solve's model table.
    pub selection: Option<ModelSelection>,
    /// When the running solve started.
    pub started: Option<std::time::Instant>,
    /// Solves finished.
    pub solves: usize,
    /// The running (or last) joint solves' cost per step: `(model, pass,
    /// step, cost)`.
    pub live_costs: Vec<(KinematicModel, u8, u64, f64)>,
}

impl Default for SolveState {
    fn default() -> Self {
        Self {
            running: false,
            stage: "idle".into(),
            fraction: 0.0,
            error: None,
            summary: None,
            redetect: false,
            refine_intrinsics: true,
            kinematics: None,
            lens: RigLens::Rig,
            bow: RigBow::Chosen(DEFAULT_FOLDS),
            selection: None,
            started: None,
            solves: 0,
            live_costs: Vec::new(),
        }
    }
}

/// Starts a solve; false (with the reason in the tab) if it cannot.
pub fn start(wb: &mut Workbench, ctx: Option<egui::Context>) -> bool {
    if wb.job.is_some() {
        wb.solve.error = Some("a job is already running".into());
        return false;
    }
    let (Some(rig), Some(set)) = (wb.rig.clone(), wb.set.clone()) else {
        wb.solve.error = Some("load a rig and a capture set first".into());
        return false;
    };
    let options = RigOptions {
        refine_intrinsics: wb.solve.refine_intrinsics,
        lens: wb.solve.lens,
        bow: wb.solve.bow,
        ..RigOptions::default()
    };
    let select = match wb.solve.kinematics {
        Some(m) => SelectOptions {
            candidates: vec![m],
            folds: 0,
        },
        None => SelectOptions::default(),
    };
    let input = SolveInput {
        rig,
        set,
        corners: if wb.solve.redetect {
            None
        } else {
            wb.corners.clone()
        },
        excluded: wb.excluded.keys().copied().collect(),
        options,
        select,
    };
    match spawn_solve(input, ctx) {
        Ok(job) => {
            wb.job = Some(job);
            wb.solve.running = true;
            wb.solve.error = None;
            wb.solve.stage = "starting".into();
            wb.solve.fraction = 0.0;
            wb.solve.started = Some(std::time::Instant::now());
            wb.solve.live_costs.clear();
            true
        }
        Err(e) => {
            wb.solve.error = Some(format!("could not start the solver thread: {e}"));
            false
        }
    }
}

/// Takes a finished solve into the workbench (tab, selection and open view
/// are left alone).
pub fn apply(wb: &mut Workbench, out: SolveOutput) {
    let cal = &out.calibration;
    let solved = cal
        .cameras
        .iter()
        .filter(|c| c.status == CameraStatus::Ok)
        .count();
    wb.solve.summary = Some(format!(
        "Solved: {solved}/{} cameras calibrated, RMS {:.3} px over all cameras, {} iterations, final cost {:.4e}, {} outlier corners; {} views used, {} excluded; detection {:.1} s, calibration {:.1} s",
        cal.cameras.len(),
        cal.rms_px,
        cal.iterations,
        cal.final_cost,
        cal.rejected,
        out.used_views,
        out.excluded_views,
        out.detect_s,
        out.solve_s
    ));
    wb.solve.stage = "done".into();
    wb.solve.fraction = 1.0;
    wb.solve.solves += 1;
    wb.solve.selection = Some(out.selection);
    wb.bundle = Some(out.bundle);
    wb.bundle_origin = BundleOrigin::Solved;
    wb.calibration = Some(Arc::new(out.calibration));
    wb.refresh_residuals();
}

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.heading("Detection and calibration");
    options(wb, ui);
    run_row(wb, ui);
    progress(wb, ui);
    outcome(wb, ui);
    let Some(cal) = wb.calibration.clone() else {
        return;
    };
    ui.separator();
    ui.label(
        "Cost per accepted step, log10: each camera's own solve (stage 1) and the joint problem (its robust pass, then the plain pass after outlier rejection).",
    );
    if !wb.solve.live_costs.is_empty() {
        ui.label("The joint problem's cost per solver step, as it ran:");
        live_cost_plot(ui, &wb.solve.live_costs);
    }
    if let Some(sel) = &wb.solve.selection {
        model_table(ui, sel);
    }
    cost_history(ui, &cal);
    camera_table(ui, &cal);
    if let Some(rig) = &wb.rig {
        bow_lines(ui, rig, &cal);
    }
}

/// The solve's option checkboxes.
fn options(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.checkbox(&mut wb.solve.redetect, "detect corners again");
        ui.checkbox(
            &mut wb.solve.refine_intrinsics,
            "refine lenses in the joint problem",
        );
        let name = |m: Option<KinematicModel>| {
            m.map_or("chosen by held-out prediction".to_string(), |m| {
                m.name().to_string()
            })
        };
        egui::ComboBox::from_label("kinematic model")
            .selected_text(name(wb.solve.kinematics))
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut wb.solve.kinematics, None, name(None));
                for m in KinematicModel::ALL {
                    ui.selectable_value(&mut wb.solve.kinematics, Some(m), name(Some(m)));
                }
            });
    });
    ui.horizontal(|ui| {
        let lens_name = |l: RigLens| match l {
            RigLens::Rig => "the rig's".to_string(),
            RigLens::Named(m) => m.cli_name().to_string(),
            RigLens::Chosen(_) => "chosen by held-out prediction".to_string(),
        };
        egui::ComboBox::from_label("lens model")
            .selected_text(lens_name(wb.solve.lens))
            .show_ui(ui, |ui| {
                let chosen = RigLens::Chosen(DEFAULT_FOLDS);
                for l in [RigLens::Rig, chosen]
                    .into_iter()
                    .chain(LensModel::ALL.iter().map(|m| RigLens::Named(*m)))
                {
                    ui.selectable_value(&mut wb.solve.lens, l, lens_name(l));
                }
            });
        let bow_name = |b: RigBow| match b {
            RigBow::Flat => "flat",
            RigBow::Solved => "solved",
            RigBow::Chosen(_) => "solved where held-out prediction says so",
        };
        egui::ComboBox::from_label("board bow")
            .selected_text(bow_name(wb.solve.bow))
            .show_ui(ui, |ui| {
                for b in [RigBow::Flat, RigBow::Solved, RigBow::Chosen(DEFAULT_FOLDS)] {
                    ui.selectable_value(&mut wb.solve.bow, b, bow_name(b));
                }
            });
    });
}

/// The kinematic models fitted and their held-out prediction.
fn model_table(ui: &mut egui::Ui, sel: &ModelSelection) {
    if sel.folds == 0 {
        ui.label(format!("kinematic model: {} (named)", sel.chosen));
        return;
    }
    ui.label(format!(
        "Kinematic model by prediction: each of {} folds of frames predicted by the model fitted to the others (RMS px).",
        sel.folds
    ));
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    egui::Grid::new("model_table").striped(true).show(ui, |ui| {
        for h in [
            "model",
            "train",
            "held-out median",
            "max",
            "failed folds",
            "skipped cam/target",
            "",
        ] {
            ui.strong(h);
        }
        ui.end_row();
        for m in &sel.scores {
            ui.label(m.model.name());
            ui.label(f(m.train_rms_px));
            ui.label(f(m.held_out_median_px));
            ui.label(f(m.held_out_max_px));
            ui.label(m.failed_folds.len().to_string());
            ui.label(format!("{}/{}", m.skipped_cameras, m.skipped_targets));
            ui.label(if m.model == sel.chosen { "used" } else { "" });
            ui.end_row();
        }
    });
}

/// The Run button and the count of excluded views.
fn run_row(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        let can = wb.job.is_none() && wb.rig.is_some() && wb.set.is_some();
        if ui
            .add_enabled(can, egui::Button::new("Run detection + calibration"))
            .clicked()
        {
            let ctx = ui.ctx().clone();
            start(wb, Some(ctx));
        }
        if !wb.excluded.is_empty() {
            ui.label(format!(
                "{} views excluded (Residuals tab / Captures tab)",
                wb.excluded.len()
            ));
        }
    });
}

/// The progress bar and live cost plot while a solve runs.
fn progress(wb: &Workbench, ui: &mut egui::Ui) {
    if wb.solve.running {
        let el = wb
            .solve
            .started
            .map(|t| t.elapsed().as_secs_f64())
            .unwrap_or(0.0);
        ui.add(
            egui::ProgressBar::new(wb.solve.fraction)
                .show_percentage()
                .text(format!("{} ({el:.1} s)", wb.solve.stage)),
        );
        live_cost_plot(ui, &wb.solve.live_costs);
    }
}

/// The last error, the last summary and the corner detection's counts.
fn outcome(wb: &Workbench, ui: &mut egui::Ui) {
    if let Some(e) = &wb.solve.error {
        egui::Frame::new()
            .fill(egui::Color32::from_rgb(90, 20, 20))
            .inner_margin(6.0)
            .show(ui, |ui| {
                ui.colored_label(egui::Color32::WHITE, format!("Solve failed: {e}"));
            });
    }
    if let Some(s) = &wb.solve.summary {
        ui.label(s.clone());
    }
    if let Some(c) = &wb.corners {
        ui.label(format!(
            "Corners: boards found in {} images, {} without a usable board (see the Captures tab for the reasons)",
            c.detections.len(),
            c.failures.len()
        ));
    }
}

/// The cost per accepted step (log10) of each camera's own solve and of
/// the joint problem.
fn cost_history(ui: &mut egui::Ui, cal: &RigCalibration) {
    let joint = &cal.cost_history;
    ui.label(format!(
        "joint problem: {} iterations in all; final pass {} steps, cost {} -> {:.6e}",
        cal.iterations,
        joint.len().saturating_sub(1),
        joint
            .first()
            .map(|c| format!("{c:.6e}"))
            .unwrap_or_else(|| "-".into()),
        cal.final_cost
    ));
    Plot::new("cost_history")
        .height(220.0)
        .x_axis_label("step")
        .y_axis_label("log10 cost")
        .legend(egui_plot::Legend::default())
        .show(ui, |pu| {
            for r in &cal.cameras {
                let Some(i) = &r.intrinsic else { continue };
                let pts: PlotPoints = i
                    .cost_history
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0.0)
                    .map(|(k, c)| [k as f64, c.log10()])
                    .collect();
                pu.line(Line::new(r.name.clone(), pts));
            }
            let pts: PlotPoints = joint
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0.0)
                .map(|(k, c)| [k as f64, c.log10()])
                .collect();
            pu.line(Line::new("joint (both passes)", pts).width(3.0));
        });
}

/// Per camera: status, views, RMS and the first note (hover: all).
fn camera_table(ui: &mut egui::Ui, cal: &RigCalibration) {
    egui::Grid::new("solve_cams").striped(true).show(ui, |ui| {
        for h in ["camera", "status", "lens", "views", "RMS px", "notes"] {
            ui.strong(h);
        }
        ui.end_row();
        for r in &cal.cameras {
            ui.label(r.name.as_str());
            ui.label(match r.status {
                CameraStatus::Ok => "ok",
                CameraStatus::Unsolved => "unsolved",
            });
            // The lens model, with its held-out table when it was chosen.
            let choice = r
                .notes
                .iter()
                .find(|n| n.contains("lens model by held-out prediction"));
            let lens = ui.label(r.model.lens.name());
            if let Some(c) = choice {
                lens.on_hover_text(c.as_str());
            }
            ui.label(r.stats.views.to_string());
            ui.label(format!("{:.3}", r.stats.rms_px));
            ui.label(r.notes.first().cloned().unwrap_or_default())
                .on_hover_text(r.notes.join("\n"));
            ui.end_row();
        }
    });
}

/// Each target's solved bow, with its 1-sigma.
fn bow_lines(ui: &mut egui::Ui, rig: &crate::rig::Rig, cal: &RigCalibration) {
    for (t, w) in rig.targets.iter().zip(&cal.board_warps) {
        let Some(w) = w else { continue };
        ui.label(format!(
            "target {}: bow {:.3} +- {:.3} mm along the rows, {:.3} +- {:.3} mm along the columns",
            t.name,
            w.sag_m[0] * 1e3,
            w.std_m[0] * 1e3,
            w.sag_m[1] * 1e3,
            w.std_m[1] * 1e3
        ));
    }
}

/// The joint problem's cost per solver step (log10), live while it runs.
fn live_cost_plot(ui: &mut egui::Ui, costs: &[(KinematicModel, u8, u64, f64)]) {
    if costs.is_empty() {
        return;
    }
    let models: Vec<KinematicModel> = KinematicModel::ALL
        .into_iter()
        .filter(|m| costs.iter().any(|c| c.0 == *m))
        .collect();
    Plot::new("live_cost")
        .height(160.0)
        .x_axis_label("solver step")
        .y_axis_label("log10 cost")
        .legend(egui_plot::Legend::default())
        .show(ui, |pu| {
            for &model in &models {
                for pass in [1u8, 2] {
                    let pts: PlotPoints = costs
                        .iter()
                        .filter(|(m, p, _, c)| *m == model && *p == pass && *c > 0.0)
                        .map(|(_, _, k, c)| [*k as f64, c.log10()])
                        .collect();
                    let name = if pass == 1 { "robust" } else { "plain" };
                    pu.line(Line::new(format!("{model}, pass {pass} ({name})"), pts));
                }
            }
        });
}
