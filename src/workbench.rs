//! The workbench window (`tagan gui`): every camera, every residual and the
//! catch, in one egui/eframe window.
//!
//! One file per tab under `workbench/`: [`rig_view`] (the arm, the hand
//! cameras' frusta, the boards and the stereo pair in a 3-D orbit view),
//! [`captures`] (frames x cameras, the image with detected and reprojected
//! corners), [`residuals`] (per-view RMS bars with a draggable exclusion
//! threshold, the per-camera table, heat map and coverage), [`solve`]
//! (detection and the whole-rig calibration in a background thread),
//! [`export`] (atomic bundle write, diff against the last export) and
//! [`catch`] (the simulated throw, the paper's Fig. 7 and 8, Monte Carlo
//! success rate).
//!
//! State rules: loading a file either succeeds and replaces what it
//! replaces, or fails, shows why at the top of the window and changes
//! nothing else; a solve replaces the calibration, the bundle and the
//! residuals but never the open tab, the selected camera or the open view.
//!
//! [`Workbench`] is an [`eframe::App`] and also builds without a window
//! ([`Workbench::new`] + [`Workbench::ui`]), which the headless tests use.

pub mod capture;
pub mod captures;
pub mod catch;
pub mod configure;
pub mod export;
pub mod figures;
pub mod jobs;
pub mod residuals;
pub mod rig_view;
pub mod solve;
#[cfg(test)]
mod tests;
pub mod uncertainty;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use eframe::egui;

use crate::bundle::{Bundle, BundleError};
use crate::calibrate::rig_solve::RigCalibration;
use crate::capture::{CaptureError, CaptureSet};
use crate::controller::{ControllerFile, ControllerFileError};
use crate::pipeline::CornerSet;
use crate::rig::{Rig, RigError};

use self::jobs::{Job, JobMsg};
use self::residuals::ResidualSet;

/// Why the workbench could not start or load something.
#[derive(Debug, thiserror::Error)]
pub enum WorkbenchError {
    /// The rig could not be loaded.
    #[error("rig: {0}")]
    Rig(#[from] RigError),
    /// The capture set could not be loaded or does not fit the rig.
    #[error("{0}")]
    Capture(#[from] CaptureError),
    /// The bundle could not be loaded or does not fit the rig.
    #[error("{0}")]
    Bundle(#[from] BundleError),
    /// The controller's settings file could not be loaded.
    #[error("{0}")]
    Controller(#[from] ControllerFileError),
    /// A file needs a rig loaded first.
    #[error("load a rig before {0}")]
    NoRig(String),
    /// The window could not be opened (no display, no OpenGL).
    #[error("window: {0}")]
    Window(String),
}

/// The tabs of the window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Tab {
    /// The 3-D rig view.
    Rig,
    /// Frames x cameras browser.
    Captures,
    /// Residual charts and tables.
    Residuals,
    /// Detection and calibration.
    Solve,
    /// Bundle export and diff.
    Export,
    /// The simulated catch.
    Catch,
    /// The rig and the controller settings, edited.
    Configure,
    /// Calibration views from live cameras.
    Capture,
}

impl Tab {
    /// All tabs in display order.
    pub const ALL: [Tab; 8] = [
        Tab::Rig,
        Tab::Capture,
        Tab::Captures,
        Tab::Residuals,
        Tab::Solve,
        Tab::Export,
        Tab::Catch,
        Tab::Configure,
    ];

    /// The tab's title.
    pub fn title(self) -> &'static str {
        match self {
            Tab::Rig => "Rig",
            Tab::Captures => "Captures",
            Tab::Residuals => "Residuals",
            Tab::Solve => "Solve",
            Tab::Export => "Export",
            Tab::Catch => "Catch",
            Tab::Configure => "Configure",
            Tab::Capture => "Capture",
        }
    }
}

/// Where the current bundle came from.
#[derive(Debug, Clone, PartialEq)]
pub enum BundleOrigin {
    /// The rig's nominal (CAD) values.
    Nominal,
    /// Loaded from a file.
    File(PathBuf),
    /// The last solve.
    Solved,
}

/// A view of the capture set: `(frame, capture-set camera index)`.
pub type ViewKey = (usize, usize);

/// The workbench: all the window's state.
pub struct Workbench {
    pub(crate) rig: Option<Arc<Rig>>,
    pub(crate) rig_path: Option<PathBuf>,
    pub(crate) set: Option<Arc<CaptureSet>>,
    pub(crate) corners: Option<Arc<CornerSet>>,
    /// Failed views with the detector's reason.
    pub(crate) failures: BTreeMap<ViewKey, String>,
    pub(crate) calibration: Option<Arc<RigCalibration>>,
    pub(crate) bundle: Option<Bundle>,
    pub(crate) bundle_origin: BundleOrigin,
    pub(crate) residuals: Option<ResidualSet>,
    /// Views left out of the next solve, with the reason.
    pub(crate) excluded: BTreeMap<ViewKey, String>,
    /// Per rig camera: the exclusion threshold on a view's RMS, px.
    pub(crate) thresholds: BTreeMap<usize, f64>,
    pub(crate) tab: Tab,
    /// Selected rig camera.
    pub(crate) selected_camera: Option<usize>,
    /// Frame shown in the rig view.
    pub(crate) rig_frame: usize,
    /// View open in the captures browser.
    pub(crate) open_view: Option<ViewKey>,
    pub(crate) orbit: rig_view::Orbit,
    /// Centre the rig view on the hand at the next frame.
    pub(crate) focus_hand: bool,
    pub(crate) magnify: f32,
    /// Pick the magnification from the open view's largest residual.
    pub(crate) auto_magnify: bool,
    pub(crate) job: Option<Job>,
    pub(crate) solve: solve::SolveState,
    pub(crate) export: export::ExportState,
    pub(crate) catch: catch::CatchState,
    pub(crate) configure: configure::ConfigureState,
    pub(crate) capture: capture::CaptureState,
    /// The controller's settings the Catch tab runs with (`None`: the
    /// tab's scenario preset): loaded from `--controller` or the rig
    /// folder's `controller.yaml`, or edited.
    pub(crate) controller: Option<ControllerFile>,
    /// Load errors, newest last, shown at the top until dismissed.
    pub(crate) errors: Vec<String>,
    pub(crate) rig_field: String,
    pub(crate) captures_field: String,
    pub(crate) bundle_field: String,
    pub(crate) textures: HashMap<PathBuf, Result<egui::TextureHandle, String>>,
    /// The residual bar chart as last drawn (for hit tests and tests).
    pub(crate) bars: Option<residuals::BarLayout>,
    /// The rig view's cameras as last drawn: `(rig camera, screen point)`.
    pub(crate) rig_hits: Vec<(usize, egui::Pos2)>,
    /// The selected camera's projection-uncertainty map, as last computed.
    pub(crate) uncertainty_map: uncertainty::MapCache,
    /// Where the Residuals tab saves the selected camera's figures.
    pub(crate) figures_field: String,
    /// The outcome of the last "Save figures".
    pub(crate) figures_message: Option<Result<String, String>>,
}

impl Workbench {
    /// A workbench with the given files loaded (each failure is shown in the
    /// window; nothing here panics or exits). No window is needed.
    pub fn new(rig: Option<PathBuf>, captures: Option<PathBuf>, bundle: Option<PathBuf>) -> Self {
        let mut wb = Workbench {
            rig: None,
            rig_path: None,
            set: None,
            corners: None,
            failures: BTreeMap::new(),
            calibration: None,
            bundle: None,
            bundle_origin: BundleOrigin::Nominal,
            residuals: None,
            excluded: BTreeMap::new(),
            thresholds: BTreeMap::new(),
            tab: Tab::Rig,
            selected_camera: None,
            rig_frame: 0,
            open_view: None,
            orbit: rig_view::Orbit::default(),
            focus_hand: false,
            magnify: 50.0,
            auto_magnify: true,
            job: None,
            solve: solve::SolveState::default(),
            export: export::ExportState::default(),
            capture: capture::CaptureState::default(),
            catch: catch::CatchState::default(),
            configure: configure::ConfigureState::default(),
            controller: None,
            errors: Vec::new(),
            rig_field: String::new(),
            captures_field: String::new(),
            bundle_field: String::new(),
            textures: HashMap::new(),
            bars: None,
            rig_hits: Vec::new(),
            uncertainty_map: None,
            figures_field: "tagan-figures".into(),
            figures_message: None,
        };
        if let Some(p) = rig {
            wb.rig_field = p.display().to_string();
            let r = wb_try(wb.load_rig(&p));
            wb.report(r);
        }
        if let Some(p) = captures {
            wb.captures_field = p.display().to_string();
            let r = wb_try(wb.load_captures(&p));
            wb.report(r);
        }
        if let Some(p) = bundle {
            wb.bundle_field = p.display().to_string();
            let r = wb_try(wb.load_bundle(&p));
            wb.report(r);
        }
        wb
    }

    fn report(&mut self, r: Option<String>) {
        if let Some(e) = r {
            self.errors.push(e);
        }
    }

    /// Loads a rig (a directory with `rig.yaml`), and the `controller.yaml`
    /// beside it if there is one. On success the bundle becomes the rig's
    /// nominal one and the capture set is dropped if it was not made for
    /// this rig's cameras; on failure nothing changes.
    pub fn load_rig(&mut self, path: &Path) -> Result<(), WorkbenchError> {
        let rig = Rig::load(path)?;
        self.rig_path = Some(path.to_path_buf());
        self.bundle = Some(Bundle::nominal(&rig));
        self.bundle_origin = BundleOrigin::Nominal;
        self.calibration = None;
        self.selected_camera = self
            .selected_camera
            .filter(|c| *c < rig.cameras.len())
            .or((!rig.cameras.is_empty()).then_some(0));
        self.configure.reset_rig(&rig);
        let beside = ControllerFile::beside(&rig);
        self.rig = Some(Arc::new(rig));
        self.refresh_residuals();
        self.controller = None;
        if let Some(p) = beside {
            let r = wb_try(self.load_controller(&p));
            self.report(r);
        }
        Ok(())
    }

    /// Loads the controller's settings file (checked against the rig and
    /// the bundle when loaded); on failure nothing changes.
    pub fn load_controller(&mut self, path: &Path) -> Result<(), WorkbenchError> {
        let file = ControllerFile::load(path)?;
        if let Some(rig) = &self.rig {
            file.check(rig, self.bundle.as_ref())?;
        }
        self.configure.controller_field = path.display().to_string();
        self.controller = Some(file);
        Ok(())
    }

    /// Loads a capture-set manifest. On failure nothing changes; on
    /// success the corners, residuals and exclusions of the previous set
    /// are dropped (they belong to other images).
    pub fn load_captures(&mut self, path: &Path) -> Result<(), WorkbenchError> {
        let set = CaptureSet::load(path)?;
        if let Some(rig) = &self.rig
            && !set.cameras.iter().any(|c| rig.camera(&c.name).is_some())
        {
            return Err(WorkbenchError::Capture(CaptureError::Invalid {
                path: path.to_path_buf(),
                field: "cameras".into(),
                message: format!("none of its cameras is a camera of rig `{}`", rig.name),
            }));
        }
        self.set = Some(Arc::new(set));
        self.corners = None;
        self.failures.clear();
        self.residuals = None;
        self.excluded.clear();
        self.open_view = None;
        self.rig_frame = 0;
        self.textures.clear();
        self.fill_catch_truth();
        if self.export.path_field.is_empty()
            && let (Some(rig), Some(dir)) = (&self.rig, path.parent())
        {
            self.export.path_field = dir
                .join(format!("{}.bundle.yaml", rig.name))
                .display()
                .to_string();
        }
        Ok(())
    }

    /// Loads a bundle for the current rig (validated against it). On
    /// failure nothing changes.
    pub fn load_bundle(&mut self, path: &Path) -> Result<(), WorkbenchError> {
        let rig = self
            .rig
            .clone()
            .ok_or_else(|| WorkbenchError::NoRig(format!("loading bundle {}", path.display())))?;
        let b = Bundle::load(path, &rig)?;
        self.bundle = Some(b);
        self.bundle_origin = BundleOrigin::File(path.to_path_buf());
        self.calibration = None;
        self.refresh_residuals();
        self.fill_catch_truth();
        Ok(())
    }

    /// The file of the current bundle, if it was loaded from one.
    fn bundle_path(&self) -> Option<&Path> {
        match &self.bundle_origin {
            BundleOrigin::File(p) => Some(p),
            BundleOrigin::Nominal | BundleOrigin::Solved => None,
        }
    }

    /// The manifest of the loaded capture set.
    fn captures_path(&self) -> Option<&Path> {
        self.set.as_deref().map(|s| s.path.as_path())
    }

    /// Fills the Catch tab's truth with the one found beside the loaded
    /// bundle or capture set, unless a truth was typed.
    fn fill_catch_truth(&mut self) {
        let bundle = self.bundle_path().map(Path::to_path_buf);
        let captures = self.captures_path().map(Path::to_path_buf);
        self.catch
            .fill_truth(bundle.as_deref(), captures.as_deref());
    }

    /// The truth the Catch tab runs with, and how it was had: the typed
    /// path, else the one [`crate::sim::find_truth`] finds beside the
    /// loaded bundle or capture set (the rule `tagan catch` follows).
    pub fn catch_truth(&self) -> Option<crate::sim::TruthFile> {
        crate::sim::find_truth(
            self.catch.typed_truth().as_deref(),
            self.bundle_path(),
            self.captures_path(),
        )
    }

    /// Recomputes the residuals of the current bundle on the current
    /// corners (cheap: a projection per corner).
    pub(crate) fn refresh_residuals(&mut self) {
        self.residuals = match (&self.rig, &self.set, &self.corners, &self.bundle) {
            (Some(rig), Some(set), Some(c), Some(b)) => {
                match residuals::compute(rig, b, set, &c.detections) {
                    Ok(r) => Some(r),
                    Err(e) => {
                        self.errors.push(format!("residuals: {e}"));
                        None
                    }
                }
            }
            _ => None,
        };
    }

    /// Starts detection + calibration in the background (see
    /// [`solve`]); returns false (and says why in the Solve tab) if it
    /// cannot start.
    pub fn start_solve(&mut self, ctx: Option<egui::Context>) -> bool {
        solve::start(self, ctx)
    }

    /// Starts the simulated catch with the current bundle in the
    /// background (see [`catch`]); false (with the reason in the Catch
    /// tab) if it cannot.
    pub fn start_catch(&mut self, ctx: Option<egui::Context>) -> bool {
        catch::start(self, ctx)
    }

    /// Starts the study (what each calibration buys) with the current
    /// bundle as the calibrated one in the background (see [`catch`]);
    /// false (with the reason in the Catch tab) if it cannot.
    pub fn start_study(&mut self, ctx: Option<egui::Context>) -> bool {
        catch::start_study(self, ctx)
    }

    /// Opens view `(frame, camera name)` in the captures browser and
    /// selects its camera; false if the capture set has no such view.
    pub fn open_view(&mut self, frame: usize, camera: &str) -> bool {
        let Some(k) = self.set.as_ref().and_then(|s| s.camera_index(camera)) else {
            return false;
        };
        let has = self
            .set
            .as_ref()
            .and_then(|s| s.frames.get(frame))
            .is_some_and(|f| f.images.contains_key(&k));
        if has {
            self.open_view = Some((frame, k));
            self.select_camera(camera);
        }
        has
    }

    /// Opens the view of camera `camera` with the largest residual RMS
    /// under the current bundle; false without residuals for it.
    pub fn open_worst_view(&mut self, camera: &str) -> bool {
        let Some(c) = self
            .rig
            .as_ref()
            .and_then(|r| r.cameras.iter().position(|x| x.name == camera))
        else {
            return false;
        };
        let worst = self.residuals.as_ref().and_then(|r| {
            r.of_camera(c)
                .filter(|v| v.rms_px.is_finite())
                .max_by(|a, b| a.rms_px.total_cmp(&b.rms_px))
                .map(|v| v.key)
        });
        match worst {
            Some(k) => {
                self.open_view = Some(k);
                self.selected_camera = Some(c);
                true
            }
            None => false,
        }
    }

    /// Centres the rig view on the hand (as its "Focus on hand" button).
    pub fn focus_hand(&mut self) {
        self.focus_hand = true;
    }

    /// Sets the Export tab's file.
    pub fn set_export_path(&mut self, path: &Path) {
        self.export.path_field = path.display().to_string();
    }

    /// Writes the current bundle to `path` atomically, as the Export
    /// button does (the outcome also shows in the Export tab).
    pub fn export_bundle(&mut self, path: &Path) -> Result<String, String> {
        self.set_export_path(path);
        let r = export::export(self, path.to_path_buf());
        self.export.message = Some(r.clone());
        r
    }

    /// True while a background job runs.
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Opens a tab.
    pub fn set_tab(&mut self, tab: Tab) {
        self.tab = tab;
    }

    /// The open tab.
    pub fn tab(&self) -> Tab {
        self.tab
    }

    /// The selected rig camera's name.
    pub fn selected_camera_name(&self) -> Option<&str> {
        let rig = self.rig.as_ref()?;
        Some(rig.cameras.get(self.selected_camera?)?.name.as_str())
    }

    /// The current bundle (nominal, loaded or solved).
    pub fn bundle(&self) -> Option<&Bundle> {
        self.bundle.as_ref()
    }

    /// Selects a rig camera by name (false if there is none of that name).
    pub fn select_camera(&mut self, name: &str) -> bool {
        let Some(i) = self
            .rig
            .as_ref()
            .and_then(|r| r.cameras.iter().position(|c| c.name == name))
        else {
            return false;
        };
        self.selected_camera = Some(i);
        true
    }

    /// The rig camera index of a capture-set camera.
    pub(crate) fn rig_index_of(&self, set_cam: usize) -> Option<usize> {
        let name = &self.set.as_ref()?.cameras.get(set_cam)?.name;
        self.rig
            .as_ref()?
            .cameras
            .iter()
            .position(|c| &c.name == name)
    }

    /// Applies what the background job sent.
    fn poll_job(&mut self) {
        let Some(job) = &self.job else { return };
        let mut msgs = Vec::new();
        let mut finished = false;
        loop {
            match job.rx.try_recv() {
                Ok(m) => msgs.push(m),
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    finished = true;
                    break;
                }
            }
        }
        for m in msgs {
            match m {
                JobMsg::Finished => finished = true,
                m => self.apply(m),
            }
        }
        if finished {
            if let Some(job) = self.job.take()
                && let Some(h) = job.handle
                && h.join().is_err()
            {
                let msg = "the background job panicked (a bug: please report it)".to_string();
                self.solve.error = Some(msg.clone());
                self.catch.error = Some(msg);
            }
            self.solve.running = false;
            self.catch.running = false;
        }
    }

    fn apply(&mut self, m: JobMsg) {
        match m {
            JobMsg::Stage { text, fraction } => {
                self.solve.stage = text;
                self.solve.fraction = fraction;
            }
            JobMsg::Cost {
                model,
                pass,
                iteration,
                cost,
            } => {
                if self.solve.live_costs.is_empty() || pass > 0 {
                    self.solve.stage = format!(
                        "solving: kinematic bundle adjustment, model {model}, pass {pass}, step {iteration}, cost {cost:.4e}"
                    );
                    self.solve.fraction = if pass == 1 { 0.88 } else { 0.95 };
                }
                self.solve.live_costs.push((model, pass, iteration, cost));
            }
            JobMsg::Detected(c) => {
                self.failures = jobs::failure_map(self.set.as_deref(), &c);
                self.corners = Some(Arc::new(c));
                self.refresh_residuals();
            }
            JobMsg::Solved(out) => solve::apply(self, *out),
            JobMsg::SolveFailed(e) => {
                self.solve.error = Some(e);
                self.solve.stage = "failed".into();
            }
            JobMsg::Catch(out) => self.catch.apply(*out),
            JobMsg::CatchFailed(e) => self.catch.error = Some(e),
            JobMsg::Study(out) => self.catch.apply_study(*out),
            JobMsg::Finished => {}
        }
    }

    /// Draws the whole window into `ui` (the root `Ui` of a frame).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.poll_job();
        if self.job.is_some() {
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(100));
        }
        egui::Panel::top("wb_top").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("wb_status").show(ui, |ui| self.status_bar(ui));
        egui::Panel::left("wb_cameras")
            .default_size(170.0)
            .show(ui, |ui| self.camera_list(ui));
        egui::CentralPanel::default_margins().show(ui, |ui| match self.tab {
            Tab::Rig => rig_view::ui(self, ui),
            Tab::Captures => captures::ui(self, ui),
            Tab::Residuals => residuals::ui(self, ui),
            Tab::Solve => solve::ui(self, ui),
            Tab::Export => export::ui(self, ui),
            Tab::Catch => catch::ui(self, ui),
            Tab::Configure => configure::ui(self, ui),
            Tab::Capture => capture::ui(self, ui),
        });
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        // Loading while a job runs would pair its result with other files.
        let idle = self.job.is_none();
        ui.horizontal(|ui| {
            let l = ui.label("Rig dir");
            ui.add(egui::TextEdit::singleline(&mut self.rig_field).desired_width(200.0))
                .labelled_by(l.id);
            if ui
                .add_enabled(idle, egui::Button::new("Load rig"))
                .on_disabled_hover_text("wait for the running job")
                .clicked()
            {
                let p = PathBuf::from(self.rig_field.trim());
                let r = wb_try(self.load_rig(&p));
                self.report(r);
            }
            let l = ui.label("Captures file");
            ui.add(egui::TextEdit::singleline(&mut self.captures_field).desired_width(240.0))
                .labelled_by(l.id);
            if ui
                .add_enabled(idle, egui::Button::new("Load captures"))
                .on_disabled_hover_text("wait for the running job")
                .clicked()
            {
                let p = PathBuf::from(self.captures_field.trim());
                let r = wb_try(self.load_captures(&p));
                self.report(r);
            }
            let l = ui.label("Bundle file");
            ui.add(egui::TextEdit::singleline(&mut self.bundle_field).desired_width(240.0))
                .labelled_by(l.id);
            if ui
                .add_enabled(idle, egui::Button::new("Load bundle"))
                .on_disabled_hover_text("wait for the running job")
                .clicked()
            {
                let p = PathBuf::from(self.bundle_field.trim());
                let r = wb_try(self.load_bundle(&p));
                self.report(r);
            }
        });
        if !self.errors.is_empty() {
            let mut dismiss = false;
            egui::Frame::new()
                .fill(egui::Color32::from_rgb(90, 20, 20))
                .inner_margin(6.0)
                .show(ui, |ui| {
                    for e in self.errors.iter().rev().take(3) {
                        ui.colored_label(egui::Color32::WHITE, format!("Error: {e}"));
                    }
                    dismiss = ui.button("Dismiss").clicked();
                });
            if dismiss {
                self.errors.clear();
            }
        }
        ui.horizontal(|ui| {
            for t in Tab::ALL {
                ui.selectable_value(&mut self.tab, t, t.title());
            }
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            match &self.rig {
                Some(r) => ui.label(format!(
                    "rig {}: {} cameras, {}-DOF arm",
                    r.name,
                    r.cameras.len(),
                    r.arm.dof()
                )),
                None => ui.label("no rig loaded"),
            };
            ui.separator();
            match &self.set {
                Some(s) => ui.label(format!(
                    "captures {}: {} frames, {} cameras",
                    s.path.display(),
                    s.frames.len(),
                    s.cameras.len()
                )),
                None => ui.label("no capture set"),
            };
            ui.separator();
            ui.label(match &self.bundle_origin {
                _ if self.bundle.is_none() => "no bundle".to_string(),
                BundleOrigin::Nominal => "bundle: nominal (CAD)".to_string(),
                BundleOrigin::File(p) => format!("bundle: {}", p.display()),
                BundleOrigin::Solved => "bundle: solved".to_string(),
            });
            if self.job.is_some() {
                ui.separator();
                ui.spinner();
                ui.label(self.solve.stage.clone());
            }
        });
    }

    fn camera_list(&mut self, ui: &mut egui::Ui) {
        ui.heading("Cameras");
        let Some(rig) = self.rig.clone() else {
            ui.label("no rig");
            return;
        };
        for (i, c) in rig.cameras.iter().enumerate() {
            let status = self
                .residuals
                .as_ref()
                .and_then(|r| r.cameras.get(i))
                .map(|s| {
                    if s.points > 0 {
                        format!("{:.2} px", s.rms_px)
                    } else {
                        "-".into()
                    }
                })
                .unwrap_or_default();
            let unsolved = self
                .bundle
                .as_ref()
                .and_then(|b| b.camera(&c.name))
                .is_some_and(|bc| bc.status == crate::bundle::CameraStatus::Unsolved);
            ui.horizontal(|ui| {
                if ui
                    .selectable_label(self.selected_camera == Some(i), c.name.as_str())
                    .clicked()
                {
                    self.selected_camera = Some(i);
                }
                if unsolved {
                    ui.colored_label(egui::Color32::from_rgb(230, 120, 60), "unsolved");
                } else {
                    ui.weak(status);
                }
            });
        }
    }
}

/// `Err` as the message to show.
fn wb_try(r: Result<(), WorkbenchError>) -> Option<String> {
    r.err().map(|e| e.to_string())
}

impl eframe::App for Workbench {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        Workbench::ui(self, ui);
    }
}

/// Opens the window on `wb` and runs until it is closed.
pub fn run_workbench(wb: Workbench) -> Result<(), WorkbenchError> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1400.0, 900.0])
            .with_title("tagan workbench"),
        ..Default::default()
    };
    eframe::run_native(
        "tagan workbench",
        options,
        Box::new(move |_cc| Ok(Box::new(wb))),
    )
    .map_err(|e| WorkbenchError::Window(e.to_string()))
}

impl Workbench {
    /// What the window has loaded, one line each (rig, capture set, bundle,
    /// controller settings), for `tagan gui --check`.
    pub fn loaded_summary(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(r) = &self.rig {
            v.push(format!("rig {} ({} cameras)", r.name, r.cameras.len()));
        }
        if let Some(s) = &self.set {
            v.push(format!("capture set: {} frames", s.frames.len()));
        }
        v.push(match &self.bundle_origin {
            BundleOrigin::Nominal => "bundle: the rig's nominal values".to_string(),
            BundleOrigin::File(p) => format!("bundle: {}", p.display()),
            BundleOrigin::Solved => "bundle: solved".to_string(),
        });
        if self.controller.is_some() {
            v.push("controller settings: loaded".to_string());
        }
        v
    }

    /// The load errors the window would show, oldest first.
    pub fn load_errors(&self) -> &[String] {
        &self.errors
    }
}

/// `tagan gui`: opens the workbench window with the given files loaded
/// (each load error is shown in the window). The controller's settings
/// are `controller`, else the rig folder's `controller.yaml` if it has one.
pub fn run_gui(
    rig: Option<PathBuf>,
    captures: Option<PathBuf>,
    bundle: Option<PathBuf>,
    controller: Option<PathBuf>,
) -> Result<(), WorkbenchError> {
    run_workbench(workbench_for(rig, captures, bundle, controller))
}

/// The workbench `tagan gui` opens: the given files loaded, their errors
/// kept for the window (and for `tagan gui --check`).
pub fn workbench_for(
    rig: Option<PathBuf>,
    captures: Option<PathBuf>,
    bundle: Option<PathBuf>,
    controller: Option<PathBuf>,
) -> Workbench {
    let mut wb = Workbench::new(rig, captures, bundle);
    if let Some(p) = controller {
        let r = wb_try(wb.load_controller(&p));
        wb.report(r);
    }
    wb
}

/// [`run_gui`] opened on the Capture tab capturing from `sources`
/// (`(camera, GStreamer fragment)`) into `out` (feature `live`).
#[cfg(feature = "live")]
pub fn run_gui_capturing(
    rig: Option<PathBuf>,
    sources: Vec<(String, String)>,
    out: PathBuf,
) -> Result<(), WorkbenchError> {
    let mut wb = Workbench::new(rig, None, None);
    wb.start_capture(sources, out);
    run_workbench(wb)
}

#[cfg(feature = "live")]
impl Workbench {
    /// Opens the Capture tab and starts capturing from `sources` into
    /// `out` (what the tab's Start button does).
    pub fn start_capture(&mut self, sources: Vec<(String, String)>, out: PathBuf) {
        self.tab = Tab::Capture;
        self.capture.sources = sources;
        self.capture.out_field = out.display().to_string();
        if let Some(rig) = self.rig.clone() {
            self.capture.start(&rig);
        }
    }

    /// The Capture tab's cameras now (empty before a start).
    pub fn capture_status(&self) -> Vec<crate::live::session::CameraStatus> {
        self.capture
            .run
            .as_ref()
            .map(|r| r.status())
            .unwrap_or_default()
    }
}
