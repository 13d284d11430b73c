//! Catch tab: the simulated throw ([`crate::sim`]) with the current bundle
//! driving the controller and a truth bundle imaging the world: the ball's
//! estimate against the truth (the paper's Fig. 7), the palm's path with
//! and without the visual-servo correction (Fig. 8), and the Monte Carlo
//! success rate with and without servoing; and the study
//! ([`crate::sim::study`]): what each calibration buys, as a table.

use std::path::{Path, PathBuf};

use eframe::egui;
use egui_plot::{AxisHints, GridInput, GridMark, Legend, Line, LineStyle, Plot, PlotPoints};

use super::Workbench;
use super::jobs::{CatchInput, CatchOutput, Job, StudyOutput, spawn_catch, spawn_study};
use crate::bundle::Bundle;
use crate::plot::style::{TimeUnit, nice_ticks, step_label, time_label};
use crate::sim::study::StudyResult;
use crate::sim::{Scenario, SimOptions, TraceSample, find_truth};

/// The Catch tab's state.
#[derive(Clone)]
pub struct CatchState {
    /// The world's true calibration: typed, or filled in by the tab with
    /// the truth [`find_truth`] finds beside the loaded bundle or capture
    /// set.
    pub truth_field: String,
    /// The path the tab filled [`CatchState::truth_field`] with itself
    /// (`None`: it filled nothing); any other text in it was typed.
    pub truth_filled: Option<PathBuf>,
    /// Monte Carlo throws.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// The throw.
    pub scenario: Scenario,
    /// Running.
    pub running: bool,
    /// Last error.
    pub error: Option<String>,
    /// Last result.
    pub result: Option<std::sync::Arc<CatchOutput>>,
    /// Last study.
    pub study: Option<std::sync::Arc<StudyOutput>>,
}

impl Default for CatchState {
    fn default() -> Self {
        Self {
            truth_field: String::new(),
            truth_filled: None,
            trials: 200,
            seed: 1,
            scenario: Scenario::Paper,
            running: false,
            error: None,
            result: None,
            study: None,
        }
    }
}

impl CatchState {
    /// The truth path the user typed, if the field holds one (not empty,
    /// not what the tab filled in).
    pub fn typed_truth(&self) -> Option<PathBuf> {
        let field = self.truth_field.trim();
        let filled = self.truth_filled.as_deref().map(Path::to_path_buf);
        (!field.is_empty() && filled != Some(PathBuf::from(field))).then(|| PathBuf::from(field))
    }

    /// Fills the truth field with the truth found beside `bundle` or the
    /// capture set `capture_set` (or empties it when none is), unless the
    /// user typed one.
    pub fn fill_truth(&mut self, bundle: Option<&Path>, capture_set: Option<&Path>) {
        if self.typed_truth().is_some() {
            return;
        }
        self.truth_filled = find_truth(None, bundle, capture_set).map(|t| t.path);
        self.truth_field = self
            .truth_filled
            .as_ref()
            .map_or(String::new(), |p| p.display().to_string());
    }

    /// Takes a finished simulation.
    pub fn apply(&mut self, out: CatchOutput) {
        self.result = Some(std::sync::Arc::new(out));
        self.error = None;
    }

    /// Takes a finished study.
    pub fn apply_study(&mut self, out: StudyOutput) {
        self.study = Some(std::sync::Arc::new(out));
        self.error = None;
    }
}

/// Starts the simulation; false (with the reason shown) if it cannot.
pub fn start(wb: &mut Workbench, ctx: Option<egui::Context>) -> bool {
    launch(wb, ctx, "catch", spawn_catch)
}

/// Starts the study with the tab's throws, seed and scenario; false (with
/// the reason shown) if it cannot.
pub fn start_study(wb: &mut Workbench, ctx: Option<egui::Context>) -> bool {
    launch(wb, ctx, "study", spawn_study)
}

/// Starts `spawn` on the tab's input.
fn launch(
    wb: &mut Workbench,
    ctx: Option<egui::Context>,
    what: &str,
    spawn: fn(CatchInput, Option<egui::Context>) -> std::io::Result<Job>,
) -> bool {
    let Some(input) = input(wb) else {
        return false;
    };
    match spawn(input, ctx) {
        Ok(job) => {
            wb.job = Some(job);
            wb.catch.running = true;
            wb.catch.error = None;
            wb.solve.stage = format!("{what}: starting");
            true
        }
        Err(e) => {
            wb.catch.error = Some(format!("could not start the {what} thread: {e}"));
            false
        }
    }
}

/// What the tab says when it has no truth to image the world with.
const NO_TRUTH: &str = "give the world's true calibration (truth bundle): none beside the bundle (NAME.truth.yaml) or the capture set (truth.yaml)";

/// The rig, the truth, the current bundle and the tab's options; `None`
/// (with the reason shown) if something is missing.
fn input(wb: &mut Workbench) -> Option<CatchInput> {
    if wb.job.is_some() {
        wb.catch.error = Some("a job is already running".into());
        return None;
    }
    let (Some(rig), Some(bundle)) = (wb.rig.clone(), wb.bundle.clone()) else {
        wb.catch.error = Some("load a rig (and a bundle or solve) first".into());
        return None;
    };
    let Some(found) = wb.catch_truth() else {
        wb.catch.error = Some(NO_TRUTH.into());
        return None;
    };
    let truth = match Bundle::load(&found.path, &rig) {
        Ok(t) => t,
        Err(e) => {
            wb.catch.error = Some(format!("{found}: {e}"));
            return None;
        }
    };
    let options = SimOptions {
        trials: wb.catch.trials.max(1),
        seed: wb.catch.seed,
        controller: super::configure::effective_controller(wb).config,
        ..SimOptions::scenario(wb.catch.scenario)
    };
    Some(CatchInput {
        rig,
        truth,
        bundle,
        options,
    })
}

fn xz(s: &[TraceSample], f: impl Fn(&TraceSample) -> Option<[f64; 2]>) -> PlotPoints<'static> {
    s.iter().filter_map(f).collect()
}

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.heading("Simulated catch with the current bundle");
    controls(wb, ui);
    status(wb, ui);
    egui::ScrollArea::vertical().show(ui, |ui| results(wb, ui));
}

/// The study table and the simulation's figures, whichever there are.
fn results(wb: &Workbench, ui: &mut egui::Ui) {
    if let Some(s) = wb.catch.study.clone() {
        study_table(ui, &s);
    }
    let Some(r) = wb.catch.result.clone() else {
        ui.label("No simulation yet.");
        return;
    };
    summary(ui, &r);
    // Wide enough for four labelled time ticks.
    let w = (ui.available_width() / 2.0 - 10.0).max(320.0);
    ui.horizontal(|ui| {
        fig7_ball(ui, &r, w);
        fig7_error(ui, &r, w);
    });
    ui.horizontal(|ui| {
        fig8_palm(ui, &r, w);
        fig8_correction(ui, &r, w);
    });
}

/// The truth bundle, throws and seed fields and the Run button.
fn controls(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        let l = ui.label("Truth bundle (the world)");
        ui.add(egui::TextEdit::singleline(&mut wb.catch.truth_field).desired_width(380.0))
            .labelled_by(l.id);
        let l = ui.label("throws");
        ui.add(egui::DragValue::new(&mut wb.catch.trials).range(1..=2000))
            .labelled_by(l.id);
        let l = ui.label("seed");
        ui.add(egui::DragValue::new(&mut wb.catch.seed))
            .labelled_by(l.id);
        egui::ComboBox::from_label("scenario")
            .selected_text(scenario_name(wb.catch.scenario))
            .show_ui(ui, |ui| {
                for s in [Scenario::Paper, Scenario::Easy] {
                    ui.selectable_value(&mut wb.catch.scenario, s, scenario_name(s));
                }
            });
        let can = wb.job.is_none() && wb.rig.is_some() && wb.bundle.is_some();
        if ui
            .add_enabled(can, egui::Button::new("Run catch"))
            .clicked()
        {
            let ctx = ui.ctx().clone();
            start(wb, Some(ctx));
        }
        if ui
            .add_enabled(can, egui::Button::new("Study"))
            .on_hover_text("the same throws with the stereo pair and the hand cameras each from the truth, this bundle or the CAD values, servo on and off, fewer hand cameras, more frame loss")
            .clicked()
        {
            let ctx = ui.ctx().clone();
            start_study(wb, Some(ctx));
        }
    });
    match wb.catch_truth() {
        Some(t) => ui.label(t.to_string()),
        None => ui.label(NO_TRUTH),
    };
}

fn scenario_name(s: Scenario) -> &'static str {
    match s {
        Scenario::Paper => "paper",
        Scenario::Easy => "easy",
    }
}

/// The study: one grid row per condition, the columns of `tagan catch
/// --study`.
fn study_table(ui: &mut egui::Ui, s: &StudyOutput) {
    ui.label(format!(
        "Study: what each calibration buys ({} throws per row, seed {}, {:.1} s); calibrated = the current bundle",
        s.report.trials, s.report.seed, s.seconds
    ));
    egui::Grid::new("study_table")
        .striped(true)
        .num_columns(STUDY_COLUMNS.len())
        .show(ui, |ui| {
            for h in STUDY_COLUMNS {
                ui.strong(h);
            }
            ui.end_row();
            for r in &s.report.rows {
                for cell in study_cells(r) {
                    ui.label(cell);
                }
                ui.end_row();
            }
        });
    ui.separator();
}

/// The study table's header.
pub(crate) const STUDY_COLUMNS: [&str; 10] = [
    "stereo",
    "hand",
    "servo",
    "cameras",
    "hand frame loss",
    "success",
    "catch error median (mm)",
    "catch error p95 (mm)",
    "estimate error median (mm)",
    "correction median (mm)",
];

/// One row of the study table, as shown.
pub(crate) fn study_cells(r: &StudyResult) -> [String; 10] {
    let mm = |v: Option<f64>| v.map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into());
    let w = &r.row;
    [
        w.stereo.name().into(),
        w.hand.name().into(),
        if w.servo { "on" } else { "off" }.into(),
        w.cameras.name().into(),
        format!("{:.0} %", w.frame_loss * 100.0),
        format!("{:.1} %", r.success_rate * 100.0),
        mm(r.catch_error_mm.median),
        mm(r.catch_error_mm.p95),
        mm(r.estimate_error_mm.median),
        mm(r.correction_mm.median),
    ]
}

/// The spinner while running, and the last error.
fn status(wb: &Workbench, ui: &mut egui::Ui) {
    if wb.catch.running {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(wb.solve.stage.clone());
        });
    }
    if let Some(e) = &wb.catch.error {
        ui.colored_label(
            egui::Color32::from_rgb(240, 90, 90),
            format!("Catch failed: {e}"),
        );
    }
}

/// The success rates and the catch error, one line.
fn summary(ui: &mut egui::Ui, r: &CatchOutput) {
    let mm = |v: Option<f64>| v.map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into());
    ui.label(format!(
        "Success rate: {:.1} % with servoing, {:.1} % without ({} throws each, {:.1} s); catch error median {} mm, p95 {} mm (servo on)",
        r.report.success_rate * 100.0,
        r.report_no_servo.success_rate * 100.0,
        r.report.trials,
        r.seconds,
        mm(r.report.catch_error_mm.median),
        mm(r.report.catch_error_mm.p95),
    ));
}

/// Fig. 7: the ball's true and estimated paths, side view.
fn fig7_ball(ui: &mut egui::Ui, r: &CatchOutput, w: f32) {
    ui.vertical(|ui| {
        ui.label("Fig. 7: ball, true vs estimate (side view x-z, m)");
        side_view("fig7", w).data_aspect(1.0).show(ui, |pu| {
            pu.line(Line::new(
                "true",
                xz(&r.with_servo, |t| Some([t.ball.x, t.ball.z])),
            ));
            pu.line(
                Line::new(
                    "estimate",
                    xz(&r.with_servo, |t| t.estimate.map(|e| [e.x, e.z])),
                )
                .style(LineStyle::dashed_loose()),
            );
        });
    });
}

/// The grid marks of a time axis (s) over its visible span: the ticks
/// of [`nice_ticks`], the rule of the SVG figures (egui_plot's own is
/// decimal only, and shows the lone `0` when a second is narrower than
/// about 600 px).
pub fn time_marks(input: GridInput) -> Vec<GridMark> {
    value_marks(input)
}

/// The grid marks of any axis over its visible span: [`nice_ticks`]'s
/// 1-2-5 steps, 4-8 of them.
pub fn value_marks(input: GridInput) -> Vec<GridMark> {
    let t = nice_ticks(input.bounds.0, input.bounds.1);
    t.values
        .iter()
        .map(|&value| GridMark {
            value,
            step_size: t.step,
        })
        .collect()
}

/// The tick label of a time mark (`200 ms`, `1.5 s`) on an axis showing
/// `range` seconds.
pub fn time_mark_label(mark: GridMark, range: &std::ops::RangeInclusive<f64>) -> String {
    let unit = TimeUnit::of_span(*range.start(), *range.end());
    time_label(mark.value, mark.step_size, unit)
}

/// A time axis: labels with their unit, shown from 40 px apart (the
/// default 60 px hides them on half-width figures).
fn time_axis() -> AxisHints<'static> {
    AxisHints::new_x()
        .label("time")
        .formatter(time_mark_label)
        .label_spacing(40.0..=50.0)
}

/// The label of a value mark with as many decimals as its step needs
/// (`0.36`, `0.38`; egui_plot's own formatter printed `0.5` twice).
pub fn value_mark_label(mark: GridMark, _range: &std::ops::RangeInclusive<f64>) -> String {
    step_label(mark.value, mark.step_size)
}

/// A side view's axes (x and z, m): x labelled from 40 px apart as the
/// time axes are, z from 20 px (the equal-aspect view is short in z).
fn side_view_axes() -> (AxisHints<'static>, AxisHints<'static>) {
    (
        AxisHints::new_x()
            .label("x (m)")
            .formatter(value_mark_label)
            .label_spacing(40.0..=50.0),
        AxisHints::new_y()
            .label("z (m)")
            .formatter(value_mark_label)
            .label_spacing(20.0..=30.0),
    )
}

/// A figure `w` wide of a side view (x-z, m), marks on both axes.
fn side_view(id: &str, w: f32) -> Plot<'static> {
    let (x_axis, z_axis) = side_view_axes();
    Plot::new(id)
        .width(w)
        .height(300.0)
        .legend(Legend::default())
        .x_grid_spacer(value_marks)
        .y_grid_spacer(value_marks)
        .custom_x_axes(vec![x_axis])
        .custom_y_axes(vec![z_axis])
}

/// A figure `w` wide of values over time (a time axis).
fn over_time(id: &str, w: f32) -> Plot<'static> {
    Plot::new(id)
        .width(w)
        .height(300.0)
        .legend(Legend::default())
        .x_grid_spacer(time_marks)
        .custom_x_axes(vec![time_axis()])
}

/// Fig. 7: the estimate's error per axis over time.
fn fig7_error(ui: &mut egui::Ui, r: &CatchOutput, w: f32) {
    ui.vertical(|ui| {
        ui.label("Fig. 7: estimate - true ball position (mm) over time");
        over_time("fig7err", w).show(ui, |pu| {
            for (name, k) in [("x", 0usize), ("y", 1), ("z", 2)] {
                pu.line(Line::new(
                    name,
                    xz(&r.with_servo, |t| {
                        t.estimate.map(|e| [t.t, (e - t.ball)[k] * 1e3])
                    }),
                ));
            }
        });
    });
}

/// Fig. 8: the palm's path with and without correction, and the ball at the catch.
fn fig8_palm(ui: &mut egui::Ui, r: &CatchOutput, w: f32) {
    ui.vertical(|ui| {
        ui.label("Fig. 8: palm centre with and without correction, and the ball where it reaches the palm (x-z, m)");
        side_view("fig8", w)
            .show(ui, |pu| {
                pu.line(Line::new(
                    "with correction",
                    xz(&r.with_servo, |t| Some([t.hand.x, t.hand.z])),
                ));
                pu.line(
                    Line::new(
                        "without correction",
                        xz(&r.without_servo, |t| Some([t.hand.x, t.hand.z])),
                    )
                    .style(LineStyle::dashed_loose()),
                );
                if let Some(b) = r.with_servo.last() {
                    pu.points(
                        egui_plot::Points::new("ball at the catch", vec![[b.ball.x, b.ball.z]])
                            .radius(5.0),
                    );
                }
            });
    });
}

/// Fig. 8: the size of the servo correction over time.
fn fig8_correction(ui: &mut egui::Ui, r: &CatchOutput, w: f32) {
    ui.vertical(|ui| {
        ui.label("Fig. 8: correction: hand minus uncorrected plan (mm) over time");
        over_time("fig8corr", w).show(ui, |pu| {
            pu.line(Line::new(
                "|hand - plan|",
                xz(&r.with_servo, |t| {
                    Some([t.t, (t.hand - t.hand_plan).norm() * 1e3])
                }),
            ));
        });
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_catch_figures_time_axis_over_0_6_s_has_increasing_labels_with_units() {
        // egui_plot asks for the marks of the visible span, a margin each side.
        let marks = time_marks(GridInput {
            bounds: (-0.03, 0.63),
            base_step_size: 1e-3,
        });
        let range = -0.03..=0.63;
        let labels: Vec<String> = marks.iter().map(|m| time_mark_label(*m, &range)).collect();
        assert!(labels.len() >= 4, "{labels:?}");
        let ms: Vec<f64> = labels
            .iter()
            .map(|l| l.strip_suffix(" ms").unwrap().parse().unwrap())
            .collect();
        assert!(ms.windows(2).all(|w| w[1] > w[0]), "{labels:?}");
        assert_eq!(labels, ["0 ms", "200 ms", "400 ms", "600 ms"]);
    }

    #[test]
    fn a_side_views_axis_over_one_centimetre_has_four_or_more_marks() {
        // The palm's path in Fig. 8 spans about a centimetre: egui_plot's
        // own spacer labelled one mark there.
        let marks = value_marks(GridInput {
            bounds: (0.395, 0.405),
            base_step_size: 1e-5,
        });
        assert!(marks.len() >= 4, "{marks:?}");
        assert!(marks.windows(2).all(|w| w[1].value > w[0].value));
        assert!(marks.iter().all(|m| (0.395..=0.405).contains(&m.value)));
        let labels: Vec<String> = marks
            .iter()
            .map(|m| value_mark_label(*m, &(0.395..=0.405)))
            .collect();
        let mut unique = labels.clone();
        unique.dedup();
        assert_eq!(unique, labels, "every mark its own label");
    }
}
