//! The rig half of the Configure tab: the hand pre-shape and home joints
//! (sliders inside the URDF limits), every camera (rate, resolution, lens
//! model and nominal values, Bayer pattern, nominal mounting) and every
//! target (board, mount, pose). Each widget asks for a change of the rig
//! file; [`super::apply`] validates it.

use eframe::egui;
use nalgebra::UnitQuaternion;

use super::{Form, grid};
use crate::board::{BoardSpec, Mount};
use crate::camera::LensModel;
use crate::capture::bayer::BayerPattern;
use crate::geometry::{PoseRecord, Vec3};
use crate::rig::{Rig, RigCameraFile, RigFile, RigTargetFile};

/// Draws the rig's sections.
pub fn ui(ui: &mut egui::Ui, form: &mut Form<'_>, spec: &RigFile, rig: &Rig) {
    ui.heading(format!("Rig {}", spec.name));
    egui::CollapsingHeader::new("Hand pre-shape")
        .default_open(true)
        .show(ui, |ui| {
            grid(ui, "preshape", |ui| preshape(ui, form, spec, rig))
        });
    egui::CollapsingHeader::new("Home joints")
        .show(ui, |ui| grid(ui, "home", |ui| home(ui, form, spec, rig)));
    egui::CollapsingHeader::new("Cameras")
        .default_open(true)
        .show(ui, |ui| {
            for (i, c) in spec.cameras.iter().enumerate() {
                egui::CollapsingHeader::new(format!("camera {}", c.name))
                    .id_salt(("configure_camera", i))
                    .show(ui, |ui| {
                        grid(ui, ("camera", i), |ui| camera(ui, form, i, c))
                    });
            }
        });
    egui::CollapsingHeader::new("Targets").show(ui, |ui| {
        for (i, t) in spec.targets.iter().enumerate() {
            egui::CollapsingHeader::new(format!("target {}", t.name))
                .id_salt(("configure_target", i))
                .show(ui, |ui| {
                    grid(ui, ("target", i), |ui| target(ui, form, i, t))
                });
        }
    });
}

/// One slider per pre-shape joint, inside its URDF limits.
fn preshape(ui: &mut egui::Ui, form: &mut Form<'_>, spec: &RigFile, rig: &Rig) {
    if spec.hand_preshape.is_empty() {
        ui.weak("no finger joints between the tool and the hand cameras");
    }
    for (joint, value) in &spec.hand_preshape {
        let (lo, hi) = rig
            .robot
            .joint(joint)
            .map_or((-std::f64::consts::PI, std::f64::consts::PI), |j| {
                (j.lower, j.upper)
            });
        let mut v = *value;
        let field = format!("hand_preshape.{joint}");
        if slider(ui, joint, &mut v, lo, hi) {
            let j = joint.clone();
            form.rig(field.clone(), move |s| {
                s.hand_preshape.insert(j, v);
            });
        }
        form.message_of(ui, &field);
    }
}

/// One slider per arm joint, inside the arm's limits.
fn home(ui: &mut egui::Ui, form: &mut Form<'_>, spec: &RigFile, rig: &Rig) {
    let (lo, hi) = (rig.arm.lower_limits(), rig.arm.upper_limits());
    for (k, joint) in spec.arm_joints.iter().enumerate() {
        let Some(&value) = spec.home_joints.get(k) else {
            continue;
        };
        let mut v = value;
        let field = format!("home_joints[{k}]");
        if slider(ui, &format!("home {joint}"), &mut v, lo[k], hi[k]) {
            form.rig(field.clone(), move |s| s.home_joints[k] = v);
        }
        form.message_of(ui, &field);
    }
}

/// A labelled slider in rad (degrees shown beside), a grid row; true if
/// moved.
fn slider(ui: &mut egui::Ui, label: &str, v: &mut f64, lo: f64, hi: f64) -> bool {
    let l = ui.label(label);
    let moved = ui
        .horizontal(|ui| {
            let r = ui
                .add(egui::Slider::new(v, lo..=hi).suffix(" rad"))
                .labelled_by(l.id);
            ui.weak(format!("{:.1} deg", v.to_degrees()));
            r.changed()
        })
        .inner;
    ui.end_row();
    moved
}

/// A camera's rate, resolution, lens, Bayer pattern and mounting.
fn camera(ui: &mut egui::Ui, form: &mut Form<'_>, i: usize, c: &RigCameraFile) {
    let at = |f: &str| format!("cameras[{i}] ({}).{f}", c.name);
    let name = c.name.clone();
    if let Some(v) = form.number(
        ui,
        &at("rate_hz"),
        &format!("{name} rate (Hz)"),
        "",
        c.rate_hz,
    ) {
        form.rig(at("rate_hz"), move |s| s.cameras[i].rate_hz = v);
    }
    for (k, axis) in ["width", "height"].into_iter().enumerate() {
        let field = at(&format!("resolution[{k}]"));
        let value = f64::from(c.resolution[k]);
        let typed = form.number(ui, &field, &format!("{name} {axis} (px)"), "", value);
        if let Some(n) = typed.and_then(|v| whole(form, &field, v)) {
            match u32::try_from(n) {
                Ok(n) => form.rig(field, move |s| s.cameras[i].resolution[k] = n),
                Err(_) => form.changes.push(super::Change::Unparsable(
                    field,
                    format!("{n} px is too many"),
                )),
            }
        }
    }
    lens(ui, form, i, c);
    bayer(ui, form, i, c);
    match (&c.link, &c.tool_pose, &c.world_pose) {
        (Some(link), _, _) => {
            ui.label(format!("{name} mount"));
            ui.weak(format!("URDF link `{link}` (edit the URDF to move it)"));
            ui.end_row();
        }
        (_, Some(p), _) => pose(ui, form, &at("tool_pose"), &name, p, move |s, p| {
            s.cameras[i].tool_pose = Some(p)
        }),
        (_, _, Some(p)) => pose(ui, form, &at("world_pose"), &name, p, move |s, p| {
            s.cameras[i].world_pose = Some(p)
        }),
        _ => {}
    }
}

/// `v` as a whole number >= 0, or the field marked invalid.
fn whole(form: &mut Form<'_>, field: &str, v: f64) -> Option<usize> {
    if v.fract() == 0.0 && (0.0..=1e9).contains(&v) {
        return Some(v as usize);
    }
    form.changes.push(super::Change::Unparsable(
        field.to_string(),
        format!("{v} is not a whole number >= 0"),
    ));
    None
}

/// The lens model (a new model's distortion starts at zero) and its values.
fn lens(ui: &mut egui::Ui, form: &mut Form<'_>, i: usize, c: &RigCameraFile) {
    let field = format!("cameras[{i}] ({}).lens", c.name);
    let mut model = c.lens.model;
    ui.label(format!("{} lens model", c.name));
    egui::ComboBox::from_id_salt(("lens model", i))
        .selected_text(model.name())
        .show_ui(ui, |ui| {
            for m in LensModel::ALL {
                ui.selectable_value(&mut model, *m, m.name());
            }
        });
    ui.end_row();
    if model != c.lens.model {
        form.rig(field.clone(), move |s| {
            let l = &mut s.cameras[i].lens;
            l.model = model;
            l.distortion = vec![0.0; model.num_distortion()];
        });
    }
    let names = c.lens.model.param_names();
    let values = [c.lens.fx, c.lens.fy, c.lens.cx, c.lens.cy]
        .into_iter()
        .chain(c.lens.distortion.iter().copied());
    for (k, (pname, value)) in names.iter().zip(values).enumerate() {
        let f = format!("{field}.{pname}");
        if let Some(v) = form.number(ui, &f, &format!("{} {pname}", c.name), "", value) {
            form.rig(f, move |s| set_lens_param(&mut s.cameras[i].lens, k, v));
        }
    }
    form.message_of(ui, &field);
}

/// Sets parameter `k` of a lens (`fx, fy, cx, cy`, then the distortion).
fn set_lens_param(l: &mut crate::camera::LensRecord, k: usize, v: f64) {
    match k {
        0 => l.fx = v,
        1 => l.fy = v,
        2 => l.cx = v,
        3 => l.cy = v,
        _ => {
            if let Some(d) = l.distortion.get_mut(k - 4) {
                *d = v;
            }
        }
    }
}

/// The Bayer pattern (none for a mono or colour-processed sensor).
fn bayer(ui: &mut egui::Ui, form: &mut Form<'_>, i: usize, c: &RigCameraFile) {
    let name =
        |b: Option<BayerPattern>| b.map_or("none".to_string(), |p| format!("{p:?}").to_lowercase());
    let mut b = c.bayer;
    ui.label(format!("{} Bayer", c.name));
    egui::ComboBox::from_id_salt(("bayer", i))
        .selected_text(name(b))
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut b, None, "none");
            for p in BayerPattern::ALL {
                ui.selectable_value(&mut b, Some(p), name(Some(p)));
            }
        });
    ui.end_row();
    if b != c.bayer {
        form.rig(format!("cameras[{i}] ({}).bayer", c.name), move |s| {
            s.cameras[i].bayer = b
        });
    }
}

/// A pose as translation (mm) and roll, pitch, yaw (deg, the URDF's
/// fixed-axis x-y-z order); `set` writes the edited pose into the file.
fn pose(
    ui: &mut egui::Ui,
    form: &mut Form<'_>,
    field: &str,
    who: &str,
    p: &PoseRecord,
    set: impl Fn(&mut RigFile, PoseRecord) + Copy + 'static,
) {
    let values = pose_values(p);
    const NAMES: [&str; 6] = [
        "x (mm)",
        "y (mm)",
        "z (mm)",
        "roll (deg)",
        "pitch (deg)",
        "yaw (deg)",
    ];
    for (k, name) in NAMES.iter().enumerate() {
        let f = format!("{field}[{name}]");
        if let Some(v) = form.number(ui, &f, &format!("{who} {name}"), "", values[k]) {
            let mut next = values;
            next[k] = v;
            form.rig(f, move |s| set(s, pose_record(&next)));
        }
    }
}

/// `[x, y, z]` in mm and `[roll, pitch, yaw]` in degrees of a pose.
fn pose_values(p: &PoseRecord) -> [f64; 6] {
    let [qx, qy, qz, qw] = p.quaternion_xyzw;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz));
    let (r, pi, y) = q.euler_angles();
    let t = p.translation_m;
    [
        t[0] * 1e3,
        t[1] * 1e3,
        t[2] * 1e3,
        r.to_degrees(),
        pi.to_degrees(),
        y.to_degrees(),
    ]
}

/// The pose record of [`pose_values`].
fn pose_record(v: &[f64; 6]) -> PoseRecord {
    let q =
        UnitQuaternion::from_euler_angles(v[3].to_radians(), v[4].to_radians(), v[5].to_radians());
    let t = Vec3::new(v[0], v[1], v[2]) * 1e-3;
    PoseRecord::from_iso(&crate::geometry::Iso3::from_parts(t.into(), q))
}

/// A target's board, mount and nominal pose.
fn target(ui: &mut egui::Ui, form: &mut Form<'_>, i: usize, t: &RigTargetFile) {
    let at = |f: &str| format!("targets[{i}] ({}).{f}", t.name);
    let name = t.name.clone();
    if let BoardSpec::Checkerboard {
        cols,
        rows,
        square_m,
    } = t.board
    {
        let dims = [("cols", cols as f64), ("rows", rows as f64)];
        for (k, (what, value)) in dims.into_iter().enumerate() {
            let field = at(&format!("board.{what}"));
            let typed = form.number(ui, &field, &format!("{name} {what}"), "", value);
            if let Some(n) = typed.and_then(|v| whole(form, &field, v)) {
                form.rig(field, move |s| {
                    if let BoardSpec::Checkerboard { cols, rows, .. } = &mut s.targets[i].board {
                        *[cols, rows][k] = n;
                    }
                });
            }
        }
        let f = at("board.square_m");
        if let Some(v) = form.number(ui, &f, &format!("{name} square (mm)"), "", square_m * 1e3) {
            form.rig(f, move |s| {
                if let BoardSpec::Checkerboard { square_m, .. } = &mut s.targets[i].board {
                    *square_m = v * 1e-3;
                }
            });
        }
    } else {
        ui.label(format!("{name} board"));
        ui.weak(t.board.describe());
        ui.end_row();
    }
    let mut mount = t.mount;
    ui.label(format!("{name} mount"));
    egui::ComboBox::from_id_salt(("mount", i))
        .selected_text(format!("{mount:?}").to_lowercase())
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut mount, Mount::World, "world");
            ui.selectable_value(&mut mount, Mount::Tool, "tool");
        });
    ui.end_row();
    if mount != t.mount {
        form.rig(at("mount"), move |s| s.targets[i].mount = mount);
    }
    pose(ui, form, &at("pose"), &name, &t.pose, move |s, p| {
        s.targets[i].pose = p
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_fields_round_trip() {
        let v = [12.5, -3.0, 400.0, 10.0, -35.0, 170.0];
        let back = pose_values(&pose_record(&v));
        for k in 0..6 {
            assert!(
                (back[k] - v[k]).abs() < 1e-9,
                "{k}: {} vs {}",
                back[k],
                v[k]
            );
        }
    }
}
