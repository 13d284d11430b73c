//! The rig in 3-D: where everything a picture of the rig shows sits in the
//! world at one set of joint angles, and a perspective view to draw it with.
//!
//! [`scene`] places the URDF links (forward kinematics at the arm's joint
//! angles and the rig's finger pre-shape), each camera's pose and frustum
//! from a bundle (hand cameras at [`tool_pose`] `* parent_from_cam`), and
//! each board's corner-grid outline. [`View`] is an orbit camera that
//! projects world points to canvas pixels (origin top left, y down); the
//! window's rig tab and the plotted reports both draw through it, so they
//! show the same picture.

use nalgebra::{Point3, Vector2};

use crate::board::Mount;
use crate::bundle::Bundle;
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig};

/// Focal length of a [`View`] as a multiple of the canvas's smaller side.
const FOCAL: f64 = 1.1;
/// Points nearer the eye than this (m, along the view axis) are not drawn.
const NEAR: f64 = 0.05;
/// Frustum depth drawn for a hand camera (m).
const HAND_DEPTH: f64 = 0.06;
/// Frustum depth drawn for an external camera (m).
const EXTERNAL_DEPTH: f64 = 0.35;
/// [`View::fit`]: the distance, in bounding-sphere radii over the tangent
/// of the half field of view.
const FIT_MARGIN: f64 = 1.6;
/// [`View::fit`]: the smallest bounding-sphere radius used (m), so a single
/// point is not looked at from inside the near plane.
const MIN_RADIUS: f64 = 0.05;

/// The world poses of everything drawn at one set of joint angles.
#[derive(Debug, Clone)]
pub struct Scene {
    /// URDF segments (parent link origin, child link origin), world.
    pub links: Vec<(Vec3, Vec3)>,
    /// Tool pose (`None`: the joint angles are outside the arm's limits).
    pub tool: Option<Iso3>,
    /// Per rig camera, in rig order: `world_from_cam` and the frustum's four
    /// far corners (world; `None`: not in the bundle, or a hand camera
    /// without a tool pose).
    pub cameras: Vec<Option<(Iso3, [Vec3; 4])>>,
    /// Per rig target, in rig order: the outline of its corner grid (world).
    pub boards: Vec<Option<[Vec3; 4]>>,
    /// Why something could not be placed.
    pub notes: Vec<String>,
}

impl Scene {
    /// Every placed point: both ends of each link, each camera's origin and
    /// frustum corners, each board's corners (for [`View::fit`]).
    pub fn points(&self) -> Vec<Vec3> {
        let links = self.links.iter().flat_map(|(a, b)| [*a, *b]);
        let cams = self
            .cameras
            .iter()
            .flatten()
            .flat_map(|(pose, far)| std::iter::once(pose.translation.vector).chain(*far));
        let boards = self.boards.iter().flatten().flat_map(|b| *b);
        links.chain(cams).chain(boards).collect()
    }
}

/// The arm's tool pose at `joints` plus the bundle's joint offsets, through
/// the bundle's arm (`None`: no joints, or outside the arm's limits).
pub fn tool_pose(rig: &Rig, bundle: &Bundle, joints: Option<&[f64]>) -> Option<Iso3> {
    let q = joints?;
    let offsets = bundle.joint_offsets.clone().unwrap_or_default();
    let qq: Vec<f64> = q
        .iter()
        .enumerate()
        .map(|(k, v)| v + offsets.get(k).copied().unwrap_or(0.0))
        .collect();
    bundle.arm(rig).forward_checked(&qq).ok()
}

/// Computes the scene of `rig` with `bundle` at arm joint angles `q`.
pub fn scene(rig: &Rig, bundle: &Bundle, q: &[f64]) -> Scene {
    let mut notes = Vec::new();
    let links = links(rig, q, &mut notes);
    let tool = tool_pose(rig, bundle, Some(q));
    if tool.is_none() {
        notes.push("the frame's joint angles are outside the arm's limits".into());
    }
    let cameras = rig
        .cameras
        .iter()
        .map(|rc| camera(rig, bundle, &rc.name, rc.kind, tool))
        .collect();
    Scene {
        links,
        tool,
        cameras,
        boards: boards(rig, bundle, tool),
        notes,
    }
}

/// The URDF segments at `q` and the finger pre-shape (the first three
/// failures noted).
fn links(rig: &Rig, q: &[f64], notes: &mut Vec<String>) -> Vec<(Vec3, Vec3)> {
    let values = rig.joint_values(q);
    let base = rig.arm.base_link();
    let mut links = Vec::new();
    for j in rig.robot.joints() {
        let a = rig.robot.relative_pose(base, &j.parent, &values);
        let b = rig.robot.relative_pose(base, &j.child, &values);
        match (a, b) {
            (Ok(a), Ok(b)) => links.push((a.translation.vector, b.translation.vector)),
            (Err(e), _) | (_, Err(e)) => {
                if notes.len() < 3 {
                    notes.push(format!("joint {}: {e}", j.name));
                }
            }
        }
    }
    links
}

/// Camera `name`'s `world_from_cam` and frustum far corners.
fn camera(
    rig: &Rig,
    bundle: &Bundle,
    name: &str,
    kind: CameraKind,
    tool: Option<Iso3>,
) -> Option<(Iso3, [Vec3; 4])> {
    let cc = bundle.calibrated_camera(rig, name).ok()?;
    let world_from_cam = match kind {
        CameraKind::Hand => tool.map(|t| t * cc.parent_from_cam),
        CameraKind::External => Some(cc.parent_from_cam),
    }?;
    let depth = if kind == CameraKind::Hand {
        HAND_DEPTH
    } else {
        EXTERNAL_DEPTH
    };
    let (w, h) = (cc.model.width as f64 - 1.0, cc.model.height as f64 - 1.0);
    let corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(u, v)| {
        let ray = cc
            .model
            .unproject(&Vector2::new(u, v))
            .unwrap_or_else(|_| Vec3::z());
        // Scale to the depth plane z = depth (a ray past 90 deg: unit length).
        if ray.z > 0.1 {
            ray * (depth / ray.z)
        } else {
            ray * depth
        }
    });
    Some((
        world_from_cam,
        corners.map(|c| (world_from_cam * Point3::from(c)).coords),
    ))
}

/// Each target's corner-grid outline (a tool-mounted one needs the tool).
fn boards(rig: &Rig, bundle: &Bundle, tool: Option<Iso3>) -> Vec<Option<[Vec3; 4]>> {
    let targets = bundle.target_poses(rig);
    rig.targets
        .iter()
        .zip(&targets)
        .map(|(t, pose)| {
            let world_from_board = match t.mount {
                Mount::World => Some(*pose),
                Mount::Tool => tool.map(|tl| tl * pose),
            }?;
            let (c, r) = t.board.inner_corners();
            let s = t.board.square_m();
            let (x1, y1) = ((c.max(1) - 1) as f64 * s, (r.max(1) - 1) as f64 * s);
            Some(
                [(0.0, 0.0), (x1, 0.0), (x1, y1), (0.0, y1)]
                    .map(|(x, y)| (world_from_board * Point3::new(x, y, 0.0)).coords),
            )
        })
        .collect()
}

/// An orbit camera: looks at `target` from `dist` metres away, at `yaw`
/// about world z and `pitch` above the x-y plane; focal length 1.1 times
/// the canvas's smaller side, principal point at the canvas centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Rad, about world z (0: the eye on the +x side of the target).
    pub yaw: f64,
    /// Rad, above the x-y plane.
    pub pitch: f64,
    /// Eye to target (m).
    pub dist: f64,
    /// The point looked at (world, m).
    pub target: Vec3,
}

impl Default for View {
    /// The window's overview of the bundled rigs.
    fn default() -> Self {
        Self {
            yaw: -1.6,
            pitch: 0.55,
            dist: 2.6,
            target: Vec3::new(0.1, -0.55, 0.65),
        }
    }
}

impl View {
    /// The eye's position (world).
    pub fn eye(&self) -> Vec3 {
        self.target + self.back() * self.dist
    }

    /// Unit vector from the target towards the eye.
    fn back(&self) -> Vec3 {
        let (cy, sy) = (self.yaw.cos(), self.yaw.sin());
        let (cp, sp) = (self.pitch.cos(), self.pitch.sin());
        Vec3::new(cp * cy, cp * sy, sp)
    }

    /// Canvas pixel of world point `p` on a `width` x `height` canvas
    /// (origin top left, y down; `None`: behind or too near the eye).
    pub fn project(&self, p: &Vec3, width: f64, height: f64) -> Option<[f64; 2]> {
        let fwd = -self.back();
        let right = fwd.cross(&Vec3::z()).normalize();
        let up = right.cross(&fwd);
        let d = p - self.eye();
        let z = d.dot(&fwd);
        if z < NEAR {
            return None;
        }
        let f = height.min(width) * FOCAL;
        Some([
            width * 0.5 + f * d.dot(&right) / z,
            height * 0.5 - f * d.dot(&up) / z,
        ])
    }

    /// The default view direction, aimed at the centre of `points`'
    /// bounding box from far enough that they all fill the canvas with a
    /// margin (the default view if there are none).
    pub fn fit(points: &[Vec3]) -> View {
        let Some(first) = points.first() else {
            return View::default();
        };
        let (lo, hi) = points
            .iter()
            .fold((*first, *first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
        let target = (lo + hi) * 0.5;
        let radius = points
            .iter()
            .map(|p| (p - target).norm())
            .fold(MIN_RADIUS, f64::max);
        // Half the smaller side over the focal length.
        let tan_half_fov = 0.5 / FOCAL;
        View {
            target,
            dist: FIT_MARGIN * radius / tan_half_fov,
            ..View::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chiba() -> (Rig, Bundle) {
        let rig = crate::testdata::rig("chiba-mvhand");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("calibrations")
            .join("chiba-mvhand.yaml");
        let bundle = Bundle::load(&path, &rig).expect("calibrations/chiba-mvhand.yaml loads");
        (rig, bundle)
    }

    #[test]
    fn the_target_projects_to_the_centre_and_right_is_right() {
        let v = View::default();
        let (w, h) = (640.0, 480.0);
        let c = v.project(&v.target, w, h).unwrap();
        assert!(
            (c[0] - 320.0).abs() < 1e-9 && (c[1] - 240.0).abs() < 1e-9,
            "{c:?}"
        );
        // The view's right vector, written out: forward x world z.
        let right = Vec3::new(-v.yaw.sin(), v.yaw.cos(), 0.0);
        let r = v.project(&(v.target + right), w, h).unwrap();
        assert!(r[0] > 320.0 + 1.0, "{r:?}");
        assert!((r[1] - 240.0).abs() < 1e-9, "{r:?}");
        // World up is up on the canvas (y down) at a positive pitch.
        let u = v.project(&(v.target + Vec3::z()), w, h).unwrap();
        assert!(u[1] < 240.0 - 1.0, "{u:?}");
        // Behind the eye, and beside it (in the eye's plane).
        let back = v.eye() - v.target;
        assert_eq!(v.project(&(v.eye() + back), w, h), None);
        assert_eq!(v.project(&(v.eye() + right), w, h), None);
    }

    #[test]
    fn the_bundled_rig_places_every_camera_on_its_parent() {
        let (rig, bundle) = chiba();
        let q = rig.home_joints.clone();
        let sc = scene(&rig, &bundle, &q);
        assert!(sc.notes.is_empty(), "{:?}", sc.notes);
        assert_eq!(sc.cameras.len(), rig.cameras.len());
        assert_eq!(sc.boards.len(), rig.targets.len());
        let tool = tool_pose(&rig, &bundle, Some(&q)).expect("home is within the limits");
        for (rc, cam) in rig.cameras.iter().zip(&sc.cameras) {
            let (pose, _) = cam.unwrap_or_else(|| panic!("camera {} not placed", rc.name));
            let cc = bundle.calibrated_camera(&rig, &rc.name).unwrap();
            let expected = match rc.kind {
                CameraKind::Hand => tool * cc.parent_from_cam,
                CameraKind::External => cc.parent_from_cam,
            };
            let err = (pose.translation.vector - expected.translation.vector).norm();
            assert!(err < 1e-12, "camera {}: {err}", rc.name);
        }
        assert!(rig.cameras.iter().any(|c| c.kind == CameraKind::Hand));
    }

    #[test]
    fn the_tool_pose_adds_the_joint_offsets() {
        let (rig, mut bundle) = chiba();
        let q = rig.home_joints.clone();
        let off: Vec<f64> = (0..q.len()).map(|k| 0.01 * (k + 1) as f64).collect();
        bundle.joint_offsets = Some(off.clone());
        let moved: Vec<f64> = q.iter().zip(&off).map(|(a, b)| a + b).collect();
        let expected = bundle.arm(&rig).forward_checked(&moved).unwrap();
        let got = tool_pose(&rig, &bundle, Some(&q)).unwrap();
        assert!((got.translation.vector - expected.translation.vector).norm() < 1e-12);
        let plain = bundle.arm(&rig).forward_checked(&q).unwrap();
        assert!((got.translation.vector - plain.translation.vector).norm() > 1e-4);
        assert_eq!(tool_pose(&rig, &bundle, None), None);
    }

    #[test]
    fn fit_puts_every_scene_point_on_the_canvas() {
        let (rig, bundle) = chiba();
        let sc = scene(&rig, &bundle, &rig.home_joints);
        let pts = sc.points();
        let ncam: usize = sc.cameras.iter().flatten().count();
        assert!(pts.len() >= 2 * sc.links.len() + 5 * ncam);
        for (w, h) in [(800.0, 500.0), (400.0, 900.0)] {
            let v = View::fit(&pts);
            for p in &pts {
                let [x, y] = v
                    .project(p, w, h)
                    .unwrap_or_else(|| panic!("{p:?} behind the eye"));
                assert!(
                    (0.0..=w).contains(&x) && (0.0..=h).contains(&y),
                    "{p:?} at {x}, {y}"
                );
            }
        }
        // The default view cuts some of a far-away scene off; fit does not.
        let far: Vec<Vec3> = pts.iter().map(|p| p * 10.0).collect();
        let v = View::fit(&far);
        assert!(far.iter().all(|p| {
            v.project(p, 800.0, 500.0)
                .is_some_and(|[x, y]| (0.0..=800.0).contains(&x) && (0.0..=500.0).contains(&y))
        }));
        assert!(far.iter().any(|p| {
            View::default()
                .project(p, 800.0, 500.0)
                .is_none_or(|[x, y]| !(0.0..=800.0).contains(&x) || !(0.0..=500.0).contains(&y))
        }));
    }
}
