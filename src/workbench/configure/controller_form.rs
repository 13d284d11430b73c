//! The controller half of the Configure tab: the scenario preset, which
//! hand cameras serve, the switches and every numeric setting of
//! [`ControllerConfig`] by section. Each widget asks for a change;
//! [`super::apply`] validates it with [`crate::controller::check_config`].

use eframe::egui;

use super::Form;
use crate::controller::{ControllerConfig, ControllerFile, ControllerPreset};
use crate::rig::{CameraKind, Rig};

/// A numeric setting, by reference.
pub enum Num<'a> {
    /// A real number.
    Real(&'a mut f64),
    /// A count.
    Count(&'a mut usize),
    /// A small count.
    Count32(&'a mut u32),
}

impl Num<'_> {
    fn get(&self) -> f64 {
        match self {
            Num::Real(v) => **v,
            Num::Count(v) => **v as f64,
            Num::Count32(v) => f64::from(**v),
        }
    }

    /// Sets the value; a count must be a whole number >= 0.
    fn set(self, x: f64) -> Result<(), String> {
        let whole = x.fract() == 0.0 && x >= 0.0;
        match self {
            Num::Real(v) => *v = x,
            Num::Count(v) if whole && x <= usize::MAX as f64 => *v = x as usize,
            Num::Count32(v) if whole && x <= f64::from(u32::MAX) => *v = x as u32,
            _ => return Err(format!("{x} is not a whole number >= 0")),
        }
        Ok(())
    }
}

/// Every numeric setting with its section and field path (destructured:
/// a new field does not compile until it is listed here).
pub fn numbers(c: &mut ControllerConfig) -> Vec<(&'static str, &'static str, Num<'_>)> {
    use Num::{Count, Count32, Real};
    let ControllerConfig {
        filter,
        freeze_filter_after_convergence: _,
        servo: _,
        hand_cameras: _,
        latency_dx: _,
        offset,
        face_ball,
        stereo_max_age_s,
        hand_max_age_s,
        stack_window_s,
        max_ray_gap_m,
        stereo_centroid_std_px,
        orientation_weight_px,
        yaw_weight_px,
        damping_px_per_rad,
        max_servo_step_rad,
        max_residual_px,
        replan_period_s,
        replan_stop_s,
        min_time_to_catch_s,
        ik_iterations,
        replan_ik_iterations,
        ik_tolerance_m,
        horizon_s,
        max_joint_accel_rad_s2,
        settle_s,
        ball_lost_s,
    } = c;
    let [gx, gy, gz] = filter.model.gravity.as_mut().each_mut();
    const S: &str = "Servo (eq. 10-14)";
    const F: &str = "Ball filter and stereo";
    const O: &str = "Offset limits (eq. 15-16)";
    const P: &str = "Catch planning";
    vec![
        (S, "orientation_weight_px", Real(orientation_weight_px)),
        (S, "yaw_weight_px", Real(yaw_weight_px)),
        (S, "damping_px_per_rad", Real(damping_px_per_rad)),
        (S, "max_servo_step_rad", Real(max_servo_step_rad)),
        (S, "max_residual_px", Real(max_residual_px)),
        (S, "stack_window_s", Real(stack_window_s)),
        (S, "hand_max_age_s", Real(hand_max_age_s)),
        (F, "filter.model.gravity[0]", Real(gx)),
        (F, "filter.model.gravity[1]", Real(gy)),
        (F, "filter.model.gravity[2]", Real(gz)),
        (
            F,
            "filter.model.drag_per_m",
            Real(&mut filter.model.drag_per_m),
        ),
        (
            F,
            "filter.measurement_std_m",
            Real(&mut filter.measurement_std_m),
        ),
        (F, "filter.accel_noise", Real(&mut filter.accel_noise)),
        (
            F,
            "filter.initial_velocity_std",
            Real(&mut filter.initial_velocity_std),
        ),
        (F, "filter.gate_chi2", Real(&mut filter.gate_chi2)),
        (
            F,
            "filter.convergence_time_s",
            Real(&mut filter.convergence_time_s),
        ),
        (
            F,
            "filter.convergence_min_updates",
            Count32(&mut filter.convergence_min_updates),
        ),
        (
            F,
            "filter.convergence_velocity_std",
            Real(&mut filter.convergence_velocity_std),
        ),
        (F, "stereo_max_age_s", Real(stereo_max_age_s)),
        (F, "max_ray_gap_m", Real(max_ray_gap_m)),
        (F, "stereo_centroid_std_px", Real(stereo_centroid_std_px)),
        (O, "offset.max_step_rad", Real(&mut offset.max_step_rad)),
        (O, "offset.max_total_rad", Real(&mut offset.max_total_rad)),
        (O, "offset.max_rate_rad_s", Real(&mut offset.max_rate_rad_s)),
        (O, "offset.extrapolate_s", Real(&mut offset.extrapolate_s)),
        (P, "face_ball", Real(face_ball)),
        (P, "replan_period_s", Real(replan_period_s)),
        (P, "replan_stop_s", Real(replan_stop_s)),
        (P, "min_time_to_catch_s", Real(min_time_to_catch_s)),
        (P, "ik_iterations", Count(ik_iterations)),
        (P, "replan_ik_iterations", Count(replan_ik_iterations)),
        (P, "ik_tolerance_m", Real(ik_tolerance_m)),
        (P, "horizon_s", Real(horizon_s)),
        (P, "max_joint_accel_rad_s2", Real(max_joint_accel_rad_s2)),
        (P, "settle_s", Real(settle_s)),
        (P, "ball_lost_s", Real(ball_lost_s)),
    ]
}

/// Sets the numeric setting `path` (a path [`numbers`] lists).
fn set_number(c: &mut ControllerConfig, path: &str, v: f64) -> Result<(), String> {
    numbers(c)
        .into_iter()
        .find(|(_, p, _)| *p == path)
        .map_or(Err(format!("no setting `{path}`")), |(_, _, n)| n.set(v))
}

/// Draws the controller's sections.
pub fn ui(ui: &mut egui::Ui, form: &mut Form<'_>, file: &ControllerFile, rig: &Rig) {
    ui.heading("Controller");
    preset(ui, form, file.preset);
    let c = &file.config;
    switches(ui, form, c);
    hand_cameras(ui, form, c, rig);
    let mut shown = c.clone();
    let mut section = "";
    for (sec, path, n) in numbers(&mut shown) {
        if sec != section {
            ui.separator();
            ui.strong(sec);
            section = sec;
        }
        if let Some(v) = form.number(ui, path, path, n.get()) {
            let mut probe = c.clone();
            match set_number(&mut probe, path, v) {
                Ok(()) => form.controller(path.to_string(), move |f| f.config = probe),
                Err(m) => form.changes.push(super::Change::Unparsable(path.into(), m)),
            }
        }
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
        if ui.checkbox(&mut v, name).changed() {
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
