//! Configure tab: the rig and the controller settings edited in the window.
//!
//! Every change a widget asks for is applied to a copy of the draft and
//! validated as loading would validate it (the rig rebuilt through
//! [`Rig::with_spec`], the controller through [`check_config`]). A valid
//! change replaces the draft and the live rig, so the 3-D view, the Solve
//! and the Catch tabs use it at once, without saving; an invalid one turns
//! its field red with the message and leaves the draft as it was. Undo
//! steps back one change (a run of edits of one field is one change).
//! Save refuses while a field is red, keeps the previous file as `.bak`,
//! writes atomically and reads the files back to prove they load equal.

mod controller_form;
mod rig_form;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use eframe::egui;

use super::{BundleOrigin, Workbench};
use crate::bundle::Bundle;
use crate::controller::config::{check_against_bundle, check_config};
use crate::controller::file::CONTROLLER_FILE;
use crate::controller::{ControllerError, ControllerFile};
use crate::rig::{Rig, RigError, RigFile, RigOrigin};

/// Red of an invalid field and its message.
const INVALID: egui::Color32 = egui::Color32::from_rgb(220, 60, 60);

/// What Undo restores: the rig file and the controller settings.
#[derive(Debug, Clone)]
pub struct Draft {
    /// The rig file as edited (`None` before a rig is loaded).
    pub rig: Option<RigFile>,
    /// The controller settings as edited ([`Workbench::controller`]'s
    /// value; `None`: the Catch tab's scenario preset).
    pub controller: Option<ControllerFile>,
}

/// The Configure tab's state.
#[derive(Debug, Clone, Default)]
pub struct ConfigureState {
    /// The rig file as edited (the controller settings being edited are
    /// [`Workbench::controller`]).
    pub rig: Option<RigFile>,
    /// Earlier drafts, newest last.
    undo: Vec<Draft>,
    /// The field of the newest undo step (edits of one field merge).
    last_field: Option<String>,
    /// Fields whose text is not a valid value: field -> message.
    pub invalid: BTreeMap<String, String>,
    /// Text typed in numeric fields that are focused or invalid.
    text: BTreeMap<String, String>,
    /// Folder the rig is saved into.
    pub rig_dir_field: String,
    /// File the controller settings are saved to.
    pub controller_field: String,
    /// Outcome of the last save.
    pub message: Option<Result<String, String>>,
}

impl ConfigureState {
    /// Starts editing a newly loaded rig (the controller draft is kept).
    pub fn reset_rig(&mut self, rig: &Rig) {
        self.rig = rig.spec().ok();
        self.undo.clear();
        self.last_field = None;
        self.invalid.clear();
        self.text.clear();
        self.message = None;
        if let RigOrigin::Dir(d) = &rig.origin {
            self.rig_dir_field = d.display().to_string();
            self.controller_field = d.join(CONTROLLER_FILE).display().to_string();
        }
    }

    /// True when Undo has something to restore.
    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }
}

/// A change a widget asks for this frame.
pub(crate) enum Change {
    /// Edit the rig file.
    Rig(String, Box<dyn FnOnce(&mut RigFile)>),
    /// Edit the controller settings.
    Controller(String, Box<dyn FnOnce(&mut ControllerFile)>),
    /// The field's text is not a value at all.
    Unparsable(String, String),
}

/// What the form widgets read and write during one frame.
pub(crate) struct Form<'a> {
    invalid: &'a BTreeMap<String, String>,
    text: &'a mut BTreeMap<String, String>,
    /// Changes asked for, applied after the frame's widgets.
    pub changes: Vec<Change>,
}

impl Form<'_> {
    /// A labelled numeric text field for `field`, showing `value` (a row
    /// of the section's [`grid`]); returns the typed value when the text
    /// changed and parses. An invalid field is drawn red with its message
    /// on the next row.
    pub fn number(
        &mut self,
        ui: &mut egui::Ui,
        field: &str,
        label: &str,
        doc: &str,
        value: f64,
    ) -> Option<f64> {
        let bad = self.invalid.get(field).cloned();
        let mut text = self
            .text
            .get(field)
            .cloned()
            .unwrap_or_else(|| format_number(value));
        let mut out = None;
        let mut l = ui.label(label);
        if !doc.is_empty() {
            l = l.on_hover_text(doc);
        }
        let mut edit = egui::TextEdit::singleline(&mut text).desired_width(110.0);
        if bad.is_some() {
            edit = edit.text_color(INVALID);
        }
        let resp = ui.add(edit).labelled_by(l.id);
        ui.end_row();
        if resp.changed() {
            self.text.insert(field.to_string(), text.clone());
            match text.trim().parse::<f64>() {
                Ok(v) => out = Some(v),
                Err(_) => self.changes.push(Change::Unparsable(
                    field.to_string(),
                    format!("`{}` is not a number", text.trim()),
                )),
            }
        } else if !resp.has_focus() && bad.is_none() {
            self.text.remove(field);
        }
        self.message_of(ui, field);
        out
    }

    /// Asks for a rig edit of `field`.
    pub fn rig(&mut self, field: String, f: impl FnOnce(&mut RigFile) + 'static) {
        self.changes.push(Change::Rig(field, Box::new(f)));
    }

    /// Asks for a controller edit of `field`.
    pub fn controller(&mut self, field: String, f: impl FnOnce(&mut ControllerFile) + 'static) {
        self.changes.push(Change::Controller(field, Box::new(f)));
    }

    /// The message of an invalid field, as a row of the section's grid
    /// (for widgets other than [`Form::number`]).
    pub fn message_of(&self, ui: &mut egui::Ui, field: &str) {
        if let Some(msg) = self.invalid.get(field) {
            ui.label("");
            ui.colored_label(INVALID, format!("{field}: {msg}"));
            ui.end_row();
        }
    }
}

/// One section of a form: a grid of rows `label | value` (the form's
/// widgets each add their row).
pub(crate) fn grid(
    ui: &mut egui::Ui,
    id: impl std::hash::Hash + std::fmt::Debug,
    body: impl FnOnce(&mut egui::Ui),
) {
    egui::Grid::new(id)
        .num_columns(2)
        .spacing([14.0, 4.0])
        .show(ui, body);
}

/// A number as a field shows it: short, and exact when it is typed back.
fn format_number(v: f64) -> String {
    let short = format!("{v:.6}");
    let short = short.trim_end_matches('0').trim_end_matches('.');
    if short.parse::<f64>() == Ok(v) {
        short.to_string()
    } else {
        format!("{v}")
    }
}

/// The controller settings the Catch tab uses: the loaded or edited ones,
/// else its scenario's preset.
pub fn effective_controller(wb: &Workbench) -> ControllerFile {
    wb.controller.clone().unwrap_or_else(|| {
        let preset = wb.catch.scenario.preset();
        let name = wb.configure.controller_field.trim();
        ControllerFile::new(name, preset, preset.config())
    })
}

/// Draws the tab: the toolbar, the rig and controller forms on the left,
/// the 3-D rig view on the right; then applies the frame's changes.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    let Some(rig) = wb.rig.clone() else {
        ui.label("Load a rig first.");
        return;
    };
    if wb.configure.rig.is_none() {
        wb.configure.reset_rig(&rig);
    }
    toolbar(wb, ui);
    let controller = effective_controller(wb);
    let mut st = std::mem::take(&mut wb.configure);
    let mut form = Form {
        invalid: &st.invalid,
        text: &mut st.text,
        changes: Vec::new(),
    };
    let width = (ui.available_width() * 0.45).max(360.0);
    ui.horizontal_top(|ui| {
        ui.vertical(|ui| {
            ui.set_width(width);
            egui::ScrollArea::vertical()
                .id_salt("configure_form")
                .show(ui, |ui| {
                    if let Some(spec) = &st.rig {
                        rig_form::ui(ui, &mut form, spec, &rig);
                    }
                    ui.separator();
                    controller_form::ui(ui, &mut form, &controller, &rig);
                });
        });
        ui.vertical(|ui| super::rig_view::viewport(wb, ui, &rig));
    });
    let changes = form.changes;
    wb.configure = st;
    for c in changes {
        apply(wb, c);
    }
}

/// Undo, Save, the save paths and the outcome of the last save.
fn toolbar(wb: &mut Workbench, ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        if ui
            .add_enabled(wb.configure.can_undo(), egui::Button::new("Undo"))
            .clicked()
        {
            undo(wb);
        }
        let l = ui.label("Rig folder");
        ui.add(egui::TextEdit::singleline(&mut wb.configure.rig_dir_field).desired_width(220.0))
            .labelled_by(l.id);
        let l = ui.label("Controller file");
        ui.add(egui::TextEdit::singleline(&mut wb.configure.controller_field).desired_width(220.0))
            .labelled_by(l.id);
        if ui
            .add_enabled(wb.job.is_none(), egui::Button::new("Save"))
            .on_disabled_hover_text("wait for the running job")
            .clicked()
        {
            wb.configure.message = Some(save(wb));
        }
    });
    if let (Some(b), Some(rig)) = (&wb.bundle, &wb.rig)
        && let Some(why) = b.rig_mismatch_with(rig)
    {
        ui.colored_label(
            egui::Color32::from_rgb(230, 150, 60),
            format!("the loaded bundle no longer fits the edited rig: {why}"),
        );
    }
    if !wb.configure.invalid.is_empty() {
        ui.colored_label(
            INVALID,
            format!(
                "{} field(s) in red keep their previous value; Save refuses until they are fixed",
                wb.configure.invalid.len()
            ),
        );
    }
    match &wb.configure.message {
        Some(Ok(m)) => {
            ui.label(m.as_str());
        }
        Some(Err(m)) => {
            ui.colored_label(INVALID, m.as_str());
        }
        None => {}
    }
}

/// The rig file and controller settings as they are now.
fn snapshot(wb: &Workbench) -> Draft {
    Draft {
        rig: wb.configure.rig.clone(),
        controller: wb.controller.clone(),
    }
}

/// Applies one change to a copy of the draft; keeps it if it validates.
pub(crate) fn apply(wb: &mut Workbench, change: Change) {
    let Some(rig) = wb.rig.clone() else { return };
    let mut next = snapshot(wb);
    let (field, outcome) = match change {
        Change::Unparsable(field, msg) => {
            wb.configure.invalid.insert(field, msg);
            return;
        }
        Change::Rig(field, f) => {
            let Some(spec) = next.rig.as_mut() else {
                return;
            };
            f(spec);
            let built = rig.with_spec(spec.clone()).map(Some).map_err(|e| match e {
                RigError::Invalid { message, .. } => message,
                e => e.to_string(),
            });
            (field, built)
        }
        Change::Controller(field, f) => {
            let mut c = effective_controller(wb);
            f(&mut c);
            let checked = check_config(&rig, &c.config)
                .and_then(|()| match &wb.bundle {
                    Some(b) => check_against_bundle(b, &c.config),
                    None => Ok(()),
                })
                .map_err(|e| match e {
                    ControllerError::Config { value, rule, .. } => {
                        format!("{value} is out of range (must be {rule})")
                    }
                    e => e.to_string(),
                });
            next.controller = Some(c);
            (field, checked.map(|()| None))
        }
    };
    match outcome {
        Ok(new_rig) => commit(wb, field, next, new_rig),
        Err(msg) => {
            wb.configure.invalid.insert(field, msg);
        }
    }
}

/// Makes `next` the draft (and `new_rig` the live rig, if the rig changed).
fn commit(wb: &mut Workbench, field: String, next: Draft, new_rig: Option<Rig>) {
    let st = &mut wb.configure;
    if st.last_field.as_deref() != Some(field.as_str()) {
        st.undo.push(Draft {
            rig: st.rig.clone(),
            controller: wb.controller.clone(),
        });
        st.last_field = Some(field.clone());
    }
    st.invalid.remove(&field);
    st.rig = next.rig;
    wb.controller = next.controller;
    st.message = None;
    if let Some(r) = new_rig {
        set_live_rig(wb, r);
    }
}

/// Restores the previous draft.
pub fn undo(wb: &mut Workbench) {
    let Some(prev) = wb.configure.undo.pop() else {
        return;
    };
    wb.configure.last_field = None;
    wb.configure.invalid.clear();
    wb.configure.text.clear();
    if let (Some(rig), Some(spec)) = (wb.rig.clone(), prev.rig.clone())
        && let Ok(r) = rig.with_spec(spec)
    {
        set_live_rig(wb, r);
    }
    wb.configure.rig = prev.rig;
    wb.controller = prev.controller;
}

/// The rig the other tabs use: a nominal bundle follows it; a loaded or
/// solved bundle is kept (the Export and Catch tabs check it against the
/// rig when they use it).
fn set_live_rig(wb: &mut Workbench, rig: Rig) {
    if wb.bundle_origin == BundleOrigin::Nominal {
        wb.bundle = Some(Bundle::nominal(&rig));
    }
    wb.rig = Some(Arc::new(rig));
    wb.refresh_residuals();
}

/// Saves the draft: refused while a field is invalid; each file's previous
/// version is kept as `.bak`; the files are read back and must load equal.
fn save(wb: &mut Workbench) -> Result<String, String> {
    if let Some((field, msg)) = wb.configure.invalid.iter().next() {
        let more = match wb.configure.invalid.len() - 1 {
            0 => String::new(),
            n => format!(" (and {n} more)"),
        };
        return Err(format!("not saved: {field}: {msg}{more}"));
    }
    let rig = wb.rig.clone().ok_or("load a rig first")?;
    let dir = PathBuf::from(wb.configure.rig_dir_field.trim());
    if dir.as_os_str().is_empty() {
        return Err(
            "not saved: give the folder to save the rig into (a bundled rig has none)".into(),
        );
    }
    let controller = wb.controller.clone();
    let file = PathBuf::from(wb.configure.controller_field.trim());
    if controller.is_some() && file.as_os_str().is_empty() {
        return Err("not saved: give the file to save the controller settings to".into());
    }
    let mut done = vec![save_rig(wb, &rig, &dir)?];
    if let Some(c) = controller {
        done.push(save_controller(wb, &c, &file)?);
    }
    Ok(format!("saved {}", done.join(", ")))
}

/// Writes `rig.yaml` (and the URDF, into a new folder) and reloads it.
fn save_rig(wb: &mut Workbench, rig: &Rig, dir: &Path) -> Result<String, String> {
    let file = dir.join("rig.yaml");
    keep_backup(&file)?;
    rig.write_to(dir)
        .map_err(|e| format!("not saved: writing the rig into {}: {e}", dir.display()))?;
    let back = Rig::load(dir).map_err(|e| format!("saved, but it does not load back: {e}"))?;
    let same =
        |a: &RigFile, b: &RigFile| serde_json::to_value(a).ok() == serde_json::to_value(b).ok();
    match (back.spec(), &wb.configure.rig) {
        (Ok(s), Some(d)) if same(&s, d) => {}
        _ => {
            return Err(format!(
                "saved {}, but it reads back different",
                file.display()
            ));
        }
    }
    wb.rig_path = Some(dir.to_path_buf());
    wb.rig_field = dir.display().to_string();
    set_live_rig(wb, back);
    Ok(file.display().to_string())
}

/// Writes the controller settings as a documented file and reloads it.
fn save_controller(wb: &mut Workbench, c: &ControllerFile, file: &Path) -> Result<String, String> {
    keep_backup(file)?;
    let text = c.config.to_documented_yaml(c.preset);
    crate::fsutil::write_atomic(file, text.as_bytes())
        .map_err(|e| format!("not saved: writing {}: {e}", file.display()))?;
    let back =
        ControllerFile::load(file).map_err(|e| format!("saved, but it does not load back: {e}"))?;
    if back.config != c.config || back.preset != c.preset {
        return Err(format!(
            "saved {}, but it reads back different",
            file.display()
        ));
    }
    wb.controller = Some(back);
    Ok(file.display().to_string())
}

/// Copies `file`, if it exists, to `file.bak`.
fn keep_backup(file: &Path) -> Result<(), String> {
    if !file.exists() {
        return Ok(());
    }
    let mut bak = file.as_os_str().to_owned();
    bak.push(".bak");
    std::fs::copy(file, &bak).map(|_| ()).map_err(|e| {
        format!(
            "not saved: keeping the previous {} as .bak: {e}",
            file.display()
        )
    })
}
