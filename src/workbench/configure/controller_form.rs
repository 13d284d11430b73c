//! The controller half of the Configure tab: the scenario preset, which
//! hand cameras serve, the switches and every numeric setting of
//! [`ControllerConfig`] by section. Each widget asks for a change;
//! [`super::apply`] validates it with [`crate::controller::check_config`].

use eframe::egui;

use super::Form;
use crate::controller::config::numbers_mut;
use crate::controller::{ControllerConfig, ControllerFile, ControllerPreset};
use crate::rig::{CameraKind, Rig};

/// The form's section of a numeric setting.
fn section(path: &str) -> &'static str {
    const SERVO: [&str; 7] = [
        "orientation_weight_px",
        "yaw_weight_px",
        "damping_px_per_rad",
        "max_servo_step_rad",
        "max_residual_px",
        "stack_window_s",
        "hand_max_age_s",
    ];
    const STEREO: [&str; 3] = [
        "stereo_max_age_s",
        "max_ray_gap_m",
        "stereo_centroid_std_px",
    ];
    if path.starts_with("filter.") || STEREO.contains(&path) {
        "Ball filter and stereo"
    } else if path.starts_with("offset.") {
        "Offset limits (eq. 15-16)"
    } else if SERVO.contains(&path) {
        "Servo (eq. 10-14)"
    } else {
        "Catch planning"
    }
}

/// Sets the numeric setting `path` (a path [`numbers_mut`] lists).
fn set_number(c: &mut ControllerConfig, path: &str, v: f64) -> Result<(), String> {
    numbers_mut(c)
        .into_iter()
        .find(|n| n.path == path)
        .map_or(Err(format!("no setting `{path}`")), |n| n.value.set(v))
}

/// Draws the controller's sections.
pub fn ui(ui: &mut egui::Ui, form: &mut Form<'_>, file: &ControllerFile, rig: &Rig) {
    ui.heading("Controller");
    preset(ui, form, file.preset);
    let c = &file.config;
    switches(ui, form, c);
    hand_cameras(ui, form, c, rig);
    let docs: std::collections::BTreeMap<String, String> = c.field_docs().into_iter().collect();
    let doc_of = |path: &str| docs.get(path.split('[').next().unwrap_or(path)).cloned();
    let mut shown = c.clone();
    let mut fields = numbers_mut(&mut shown);
    for sec in [
        "Servo (eq. 10-14)",
        "Ball filter and stereo",
        "Offset limits (eq. 15-16)",
        "Catch planning",
    ] {
        ui.separator();
        ui.strong(sec);
        super::grid(ui, sec, |ui| {
            for n in fields.iter_mut().filter(|n| section(n.path) == sec) {
                let doc = doc_of(n.path).unwrap_or_default();
                let Some(v) = form.number(ui, n.path, n.path, &doc, n.value.get()) else {
                    continue;
                };
                let mut probe = c.clone();
                match set_number(&mut probe, n.path, v) {
                    Ok(()) => form.controller(n.path.to_string(), move |f| f.config = probe),
                    Err(m) => form
                        .changes
                        .push(super::Change::Unparsable(n.path.into(), m)),
                }
            }
        });
    }
}

/// Replaces every setting by a preset's.
fn preset(ui: &mut egui::Ui, form: &mut Form<'_>, current: ControllerPreset) {
    ui.horizontal(|ui| {
        ui.label(format!("Preset: {current}; start again from"));
        for p in ControllerPreset::ALL {
            if ui.button(p.name()).on_hover_text(p.summary()).clicked() {
                form.controller("preset".into(), move |f| {
                    f.preset = p;
                    f.config = p.config();
                });
            }
        }
    });
}

/// The on/off settings.
fn switches(ui: &mut egui::Ui, form: &mut Form<'_>, c: &ControllerConfig) {
    type Flag = fn(&mut ControllerConfig) -> &mut bool;
    let flags: [(&str, Flag); 3] = [
        ("servo", |c| &mut c.servo),
        ("freeze_filter_after_convergence", |c| {
            &mut c.freeze_filter_after_convergence
        }),
        ("latency_dx", |c| &mut c.latency_dx),
    ];
    for (name, flag) in flags {
        let mut v = *flag(&mut c.clone());
        let doc = c.field_docs().into_iter().find(|(p, _)| p == name);
        let resp = ui.checkbox(&mut v, name);
        let resp = match doc {
            Some((_, d)) => resp.on_hover_text(d),
            None => resp,
        };
        if resp.changed() {
            form.controller(name.into(), move |f| *flag(&mut f.config) = v);
        }
    }
}

/// Which hand cameras serve (all of the bundle's when none is unticked).
fn hand_cameras(ui: &mut egui::Ui, form: &mut Form<'_>, c: &ControllerConfig, rig: &Rig) {
    let all: Vec<String> = rig
        .cameras_of(CameraKind::Hand)
        .map(|k| k.name.clone())
        .collect();
    let serving = |n: &str| {
        c.hand_cameras
            .as_ref()
            .is_none_or(|s| s.iter().any(|x| x == n))
    };
    ui.label("hand cameras that serve");
    ui.horizontal_wrapped(|ui| {
        for name in &all {
            let mut on = serving(name);
            if ui.checkbox(&mut on, name.as_str()).changed() {
                let mut sel: Vec<String> = all
                    .iter()
                    .filter(|n| if *n == name { on } else { serving(n) })
                    .cloned()
                    .collect();
                let every = sel.len() == all.len();
                if every {
                    sel.clear();
                }
                form.controller("hand_cameras".into(), move |f| {
                    f.config.hand_cameras = (!every).then_some(sel)
                });
            }
        }
    });
    form.message_of(ui, "hand_cameras");
}
