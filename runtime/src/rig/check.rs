//! `tagan rig check`: what loading a rig does not refuse but a user should
//! hear about (rates, image sizes), and whether its targets can be seen:
//! for every world target, a reachable arm pose showing the whole board to
//! each of its hand cameras; for every tool target, home or a reachable
//! pose showing it to each of its external cameras.

use nalgebra::{Point3, Translation3};
use serde::Serialize;

use super::{CameraKind, Rig, RigCamera, RigTarget};
use crate::board::{BoardSpec, Mount};
use crate::camera::CameraModel;
use crate::geometry::{Iso3, Vec3, look_rotation};
use crate::kinematics::IkOptions;

/// Rates above this (Hz) are warned about.
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Image sides outside this range (px) are warned about.
pub const SANE_SIDE_PX: std::ops::RangeInclusive<u32> = 16..=16384;
/// The tool stays at least this far (m) above a world board's plane.
pub const MIN_TOOL_HEIGHT_M: f64 = 0.08;

/// How a check came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Passed.
    Ok,
    /// Usable but suspicious.
    Warning,
    /// The rig cannot be calibrated as it stands.
    Error,
}

/// One line of a rig check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckLine {
    /// The outcome.
    pub severity: Severity,
    /// Which check (`rate`, `resolution`, `reach`, ...).
    pub check: &'static str,
    /// The camera, target or joint it is about (the rig's name if none).
    pub subject: String,
    /// What was found.
    pub message: String,
}

fn line(severity: Severity, check: &'static str, subject: &str, message: String) -> CheckLine {
    CheckLine {
        severity,
        check,
        subject: subject.to_string(),
        message,
    }
}

/// Pixels of all inner corners if the whole board is seen from its printed
/// side with every corner at least `margin` px inside the image.
pub fn sees_whole_board(
    model: &CameraModel,
    cam_from_board: &Iso3,
    board: &BoardSpec,
    margin: f64,
) -> Option<Vec<nalgebra::Vector2<f64>>> {
    // The printed side faces board -z: the camera centre must lie at z < 0.
    let cam_in_board = cam_from_board.inverse().translation.vector;
    if cam_in_board.z >= -1e-3 {
        return None;
    }
    // Check the outer squares' corners too, so the whole pattern is in view.
    let (cols, rows) = board.inner_corners();
    let s = board.square_m();
    let outer = [
        Vec3::new(-s, -s, 0.0),
        Vec3::new(cols as f64 * s, -s, 0.0),
        Vec3::new(-s, rows as f64 * s, 0.0),
        Vec3::new(cols as f64 * s, rows as f64 * s, 0.0),
    ];
    for p in outer {
        let pc = cam_from_board * Point3::from(p);
        let uv = model.project(&pc.coords)?;
        if !model.in_image(&uv, 0.0) {
            return None;
        }
    }
    board
        .corners()
        .iter()
        .map(|p| {
            let pc = cam_from_board * Point3::from(*p);
            let uv = model.project(&pc.coords)?;
            model.in_image(&uv, margin).then_some(uv)
        })
        .collect()
}

impl Rig {
    /// Every check, one line each (see the module doc). The checks that
    /// loading already enforces (links, pre-shape and home within the URDF
    /// limits) are reported `ok` for the record.
    pub fn check(&self) -> Vec<CheckLine> {
        let mut out = vec![
            line(
                Severity::Ok,
                "links",
                &self.name,
                format!(
                    "base, tool and {} camera link(s) exist in the URDF",
                    self.cameras.iter().filter(|c| c.link.is_some()).count()
                ),
            ),
            line(
                Severity::Ok,
                "limits",
                &self.name,
                format!(
                    "home joints and {} pre-shape joint(s) within the URDF limits",
                    self.hand_preshape.len()
                ),
            ),
        ];
        for c in &self.cameras {
            out.push(check_rate(c));
            out.push(check_resolution(c));
        }
        for t in &self.targets {
            for name in &t.cameras {
                let Some(c) = self.camera(name) else { continue };
                out.push(match (t.mount, c.kind) {
                    (Mount::World, CameraKind::Hand) => self.check_world_target(t, c),
                    (Mount::Tool, CameraKind::External) => self.check_tool_target(t, c),
                    _ => line(
                        Severity::Warning,
                        "reach",
                        &format!("{} / {}", t.name, c.name),
                        "a camera on the same body as its board: not checked".into(),
                    ),
                });
            }
        }
        out
    }

    /// A joint vector that puts `world_from_tool` in reach, if any.
    fn reach(&self, world_from_tool: &Iso3) -> Option<Vec<f64>> {
        let opts = IkOptions {
            posture: Some(self.home_joints.clone()),
            restarts: 2,
            ..IkOptions::default()
        };
        self.arm
            .inverse(world_from_tool, &self.home_joints, &opts)
            .ok()
            .map(|s| s.q)
    }

    /// Some reachable pose shows world target `t` whole to hand camera `c`,
    /// the tool above the board's plane, from a distance between the
    /// closest at which the board fits the image and the one at which its
    /// squares are 7 px (the synthetic planner's range is 7-16 px).
    fn check_world_target(&self, t: &RigTarget, c: &RigCamera) -> CheckLine {
        let subject = format!("{} / {}", t.name, c.name);
        let board = &t.board;
        let centre = t.parent_from_board * Point3::from(board.centre());
        let viewer = t.parent_from_board.rotation * -Vec3::z();
        let (near, far) = view_distances(c, board);
        // From the middle of the range outwards.
        for k in [3, 2, 4, 1, 5, 0, 6] {
            let dist = near * (far / near).powf(f64::from(k) / 6.0);
            for dir in cap_directions(&viewer) {
                let eye = centre.coords + dir * dist;
                for r in 0..12 {
                    let roll = f64::from(r) * std::f64::consts::PI / 6.0;
                    let world_from_cam = Iso3::from_parts(
                        Translation3::from(eye),
                        look_rotation(&(centre.coords - eye), roll),
                    );
                    let world_from_tool = world_from_cam * c.parent_from_cam.inverse();
                    let height = (world_from_tool.translation.vector - centre.coords).dot(&viewer);
                    if height < MIN_TOOL_HEIGHT_M {
                        continue;
                    }
                    let Some(q) = self.reach(&world_from_tool) else {
                        continue;
                    };
                    let cam_from_board =
                        (self.arm.forward(&q) * c.parent_from_cam).inverse() * t.parent_from_board;
                    if sees_whole_board(&c.model, &cam_from_board, board, 3.0).is_some() {
                        let px = c.model.fx() * board.square_m() / dist;
                        return line(
                            Severity::Ok,
                            "reach",
                            &subject,
                            format!("seen whole from {dist:.2} m ({px:.0} px squares)"),
                        );
                    }
                }
            }
        }
        line(
            Severity::Error,
            "reach",
            &subject,
            format!(
                "no reachable pose shows the whole board `{}` to camera `{}` from {near:.2}-{far:.2} m with the tool {MIN_TOOL_HEIGHT_M} m above it: move the board (targets.pose) or the home joints",
                t.name, c.name
            ),
        )
    }

    /// External camera `c` sees tool target `t` at home, or at a reachable
    /// pose holding the board (at the home tool position or the catch
    /// region's centre) facing the camera.
    fn check_tool_target(&self, t: &RigTarget, c: &RigCamera) -> CheckLine {
        let subject = format!("{} / {}", t.name, c.name);
        let sees = |q: &[f64]| {
            let world_from_board = self.arm.forward(q) * t.parent_from_board;
            let cam_from_board = c.parent_from_cam.inverse() * world_from_board;
            sees_whole_board(&c.model, &cam_from_board, &t.board, 3.0).is_some()
        };
        if sees(&self.home_joints) {
            return line(Severity::Ok, "reach", &subject, "seen whole at home".into());
        }
        let home_tool = self.arm.forward(&self.home_joints).translation.vector;
        let mut places = vec![home_tool];
        if let Some(r) = &self.catch_region {
            places.insert(0, Vec3::from_fn(|k, _| 0.5 * (r.min_m[k] + r.max_m[k])));
        }
        let cam_at = c.parent_from_cam.translation.vector;
        for p in places {
            for dir in cap_directions(&(cam_at - p)) {
                for roll in [0.0, 0.3, -0.3, 0.6, -0.6] {
                    let rot = look_rotation(&(-dir), roll);
                    let world_from_board =
                        Iso3::from_parts(Translation3::from(p - rot * t.board.centre()), rot);
                    let Some(q) = self.reach(&(world_from_board * t.parent_from_board.inverse()))
                    else {
                        continue;
                    };
                    if sees(&q) {
                        return line(
                            Severity::Ok,
                            "reach",
                            &subject,
                            format!(
                                "seen whole with the board at ({:.2}, {:.2}, {:.2}) m",
                                p.x, p.y, p.z
                            ),
                        );
                    }
                }
            }
        }
        line(
            Severity::Error,
            "reach",
            &subject,
            format!(
                "no reachable pose shows the whole tool board `{}` to camera `{}`: aim the camera (world_pose) at the catch region or move the board",
                t.name, c.name
            ),
        )
    }
}

/// The closest distance (m) at which `board` fits in `c`'s image whatever
/// its roll, and the farthest at which its squares are still 7 px.
fn view_distances(c: &RigCamera, board: &BoardSpec) -> (f64, f64) {
    let (cols, rows) = board.inner_corners();
    let f = 0.5 * (c.model.fx() + c.model.fy());
    let side = f64::from(c.model.width.min(c.model.height));
    let extent = (cols.max(rows) as f64 + 1.5) * board.square_m();
    let near = f * extent / (0.9 * side);
    let far = (f * board.square_m() / 7.0).max(near * 1.01);
    (near, far)
}

/// Directions within 40 deg of `axis`: the axis, then rings at 20 and 40 deg.
fn cap_directions(axis: &Vec3) -> Vec<Vec3> {
    let a = axis.normalize();
    let base = look_rotation(&a, 0.0);
    let mut out = vec![a];
    for tilt in [20f64, 40.0] {
        for k in 0..8 {
            let phi = k as f64 * std::f64::consts::FRAC_PI_4;
            let local = Vec3::new(
                tilt.to_radians().sin() * phi.cos(),
                tilt.to_radians().sin() * phi.sin(),
                tilt.to_radians().cos(),
            );
            out.push(base * local);
        }
    }
    out
}

fn check_rate(c: &RigCamera) -> CheckLine {
    if c.rate_hz > MAX_RATE_HZ {
        line(
            Severity::Warning,
            "rate",
            &c.name,
            format!(
                "{} Hz is above {MAX_RATE_HZ} Hz: is that the frame rate?",
                c.rate_hz
            ),
        )
    } else {
        line(Severity::Ok, "rate", &c.name, format!("{} Hz", c.rate_hz))
    }
}

fn check_resolution(c: &RigCamera) -> CheckLine {
    let (w, h) = (c.model.width, c.model.height);
    if SANE_SIDE_PX.contains(&w) && SANE_SIDE_PX.contains(&h) {
        line(Severity::Ok, "resolution", &c.name, format!("{w}x{h}"))
    } else {
        line(
            Severity::Warning,
            "resolution",
            &c.name,
            format!(
                "{w}x{h}: a side outside {}..={} px",
                SANE_SIDE_PX.start(),
                SANE_SIDE_PX.end()
            ),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn worst(lines: &[CheckLine], subject: &str) -> Severity {
        lines
            .iter()
            .filter(|l| l.subject == subject)
            .map(|l| l.severity)
            .max_by_key(|s| *s as u8)
            .unwrap_or(Severity::Ok)
    }

    #[test]
    fn both_bundled_rigs_pass_and_each_fault_is_named() {
        for b in super::super::BUNDLED_RIGS {
            let rig = Rig::bundled(b).unwrap();
            let lines = rig.check();
            assert!(
                lines.iter().all(|l| l.severity == Severity::Ok),
                "{}: {lines:#?}",
                b.name
            );
            assert!(lines.iter().any(|l| l.check == "reach"), "{}", b.name);
        }
        let mut rig = Rig::bundled(&super::super::BUNDLED_RIGS[0]).unwrap();
        rig.cameras[0].rate_hz = 2e4;
        rig.cameras[1].model.width = 8;
        rig.targets[0].parent_from_board.translation.vector.x += 5.0;
        let lines = rig.check();
        assert_eq!(worst(&lines, &rig.cameras[0].name), Severity::Warning);
        assert_eq!(worst(&lines, &rig.cameras[1].name), Severity::Warning);
        let far = format!("{} / {}", rig.targets[0].name, rig.cameras[2].name);
        assert_eq!(worst(&lines, &far), Severity::Error, "{lines:#?}");
        assert_eq!(worst(&lines, &rig.cameras[3].name), Severity::Ok);
    }
}
