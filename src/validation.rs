//! Validation of a bundle on a capture set it was not solved from:
//! reprojection residuals per camera, per view and the worst corners, and
//! closed-loop figures in millimetres through the arm's kinematics.
//!
//! Nothing is re-fitted: every corner is predicted from the bundle alone
//! (lenses, `T_parent_cam`, the targets' poses and the joint offsets), so
//! a camera that moved, a lens that changed or a board that was bumped
//! shows up as residuals.
//!
//! Closed loops (3-D, mm):
//! * hand cameras: the board pose from each hand view alone (PnP with the
//!   bundle's lens), carried into the world through `T(q) T_tool_cam`,
//!   against the bundle's `world_from_board`;
//! * the stereo pair: every corner both cameras see, triangulated with the
//!   bundle's lenses and poses, against where the kinematics puts it
//!   (`T(q) tool_from_board P` for a tool-carried board).

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector2};
use serde::Serialize;

use crate::board::Mount;
use crate::bundle::{Bundle, CameraStatus, ResidualStats, Verdict};
use crate::calibrate::Detections;
use crate::calibrate::diagnostics::percentile;
use crate::calibrate::kinematic::{KinObservation, KinState, KinUnknowns, KinematicProblem};
use crate::calibrate::rig_solve::RigData;
use crate::camera::{CameraModel, MAX_PARAMS};
use crate::capture::CaptureSet;
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig};

/// Why validation could not run.
#[derive(Debug, thiserror::Error)]
pub enum ValidationError {
    /// The bundle does not describe this rig's cameras.
    #[error("bundle: {0}")]
    Bundle(#[from] crate::bundle::BundleError),
    /// The capture set does not fit the rig.
    #[error("capture set: {0}")]
    Capture(String),
}

/// A corner with a large residual.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct WorstCorner {
    /// Image.
    pub view: String,
    /// Corner id.
    pub corner: usize,
    /// Residual norm, px.
    pub residual_px: f64,
}

/// Residuals of one view.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ViewValidation {
    /// Image.
    pub view: String,
    /// Frame index.
    pub frame: usize,
    /// RMS, px.
    pub rms_px: f64,
    /// Max, px.
    pub max_px: f64,
    /// Corners.
    pub points: usize,
}

/// Distances, mm.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Distances {
    /// Median.
    pub median_mm: f64,
    /// 95th percentile.
    pub p95_mm: f64,
    /// Largest.
    pub max_mm: f64,
    /// Points.
    pub points: usize,
}

impl Distances {
    fn of(mut d: Vec<f64>) -> Option<Distances> {
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        Some(Distances {
            median_mm: percentile(&d, 0.5),
            p95_mm: percentile(&d, 0.95),
            max_mm: d[d.len() - 1],
            points: d.len(),
        })
    }
}

/// One camera's validation.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CameraValidation {
    /// Camera.
    pub name: String,
    /// Residual statistics (all corners: nothing is rejected here).
    pub stats: ResidualStats,
    /// Per view.
    pub per_view: Vec<ViewValidation>,
    /// The worst corners (at most 10).
    pub worst: Vec<WorstCorner>,
    /// Closed loop through the kinematics, mm (hand cameras).
    pub closed_loop: Option<Distances>,
    /// The bundle's status of the camera: `unsolved` means the residuals
    /// are those of its nominal values, not of a calibration.
    pub status: CameraStatus,
    /// The bundle's notes on the camera (why unsolved, warnings).
    pub notes: Vec<String>,
    /// `(observed pixel, residual)` of every corner, for pictures.
    #[serde(skip)]
    pub vectors: Vec<([f64; 2], [f64; 2])>,
    /// Image size.
    #[serde(skip)]
    pub resolution: [u32; 2],
}

/// A bundle's validation on a capture set.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ValidationReport {
    /// Per camera with views in the set.
    pub cameras: Vec<CameraValidation>,
    /// Stereo triangulation against the kinematics, mm, per pair
    /// (`left+right`).
    pub stereo_closed_loop: BTreeMap<String, Distances>,
}

impl ValidationReport {
    /// Whether `bundle` is usable on this set: none of its cameras
    /// unsolved (seen in the set or not), none above `max_rms_px` on these
    /// (held-out) corners.
    pub fn verdict(&self, bundle: &Bundle, max_rms_px: Option<f64>) -> Verdict {
        Verdict::judge(
            bundle.cameras.iter().map(|b| {
                let seen = self.cameras.iter().find(|c| c.name == b.name);
                (
                    b.name.as_str(),
                    &b.status,
                    b.notes.as_slice(),
                    seen.map(|c| c.stats.rms_px),
                )
            }),
            max_rms_px,
        )
    }
}

/// Validates `bundle` on the corners found in `set`.
pub fn validate(
    rig: &Rig,
    bundle: &Bundle,
    set: &CaptureSet,
    detections: &Detections,
) -> Result<ValidationReport, ValidationError> {
    let data = RigData::from_capture(rig, set, detections)
        .map_err(|e| ValidationError::Capture(e.to_string()))?;
    let mut models = Vec::new();
    let mut parent_from_cam = Vec::new();
    for c in &rig.cameras {
        let cc = bundle.calibrated_camera(rig, &c.name)?;
        models.push(cc.model);
        parent_from_cam.push(cc.parent_from_cam);
    }
    let targets: Vec<Iso3> = rig
        .targets
        .iter()
        .map(|t| {
            bundle
                .targets
                .iter()
                .find(|b| b.name == t.name)
                .and_then(|b| b.parent_from_board.to_iso().ok())
                .unwrap_or(t.parent_from_board)
        })
        .collect();
    let offsets = bundle
        .joint_offsets
        .clone()
        .unwrap_or_else(|| vec![0.0; rig.arm.dof()]);
    let frame_pose = |f: usize| -> Option<Iso3> {
        let q = data.joints.get(f)?.as_ref()?;
        let qq: Vec<f64> = q.iter().zip(&offsets).map(|(a, b)| a + b).collect();
        Some(rig.arm.forward(&qq))
    };
    let mut obs = Vec::new();
    for (c, views) in data.views.iter().enumerate() {
        for v in &views.views {
            if frame_pose(v.frame).is_none() {
                continue;
            }
            for &(id, px, w) in &v.corners {
                obs.push(KinObservation {
                    camera: c,
                    frame: v.frame,
                    board: data.target_of_camera[c],
                    corner: id,
                    pixel: px,
                    weight: w,
                });
            }
        }
    }
    let problem = KinematicProblem::new(
        rig.arm.clone(),
        data.joints
            .iter()
            .map(|q| q.clone().unwrap_or_else(|| vec![0.0; rig.arm.dof()]))
            .collect(),
        rig.cameras.iter().map(|c| c.kind).collect(),
        rig.targets
            .iter()
            .map(|t| (t.board.corners(), t.mount))
            .collect(),
        obs,
        &models,
        &KinUnknowns {
            lens: vec![[false; MAX_PARAMS]; rig.cameras.len()],
            pose: vec![false; rig.cameras.len()],
            board: vec![false; rig.targets.len()],
            joint_offsets: vec![false; rig.arm.dof()],
        },
    );
    let state = KinState {
        cameras: models.clone(),
        cam_from_parent: parent_from_cam.iter().map(|p| p.inverse()).collect(),
        mount_from_board: targets.clone(),
        joint_offsets: offsets.clone(),
    };
    let mut cameras = Vec::new();
    for (c, rc) in rig.cameras.iter().enumerate() {
        let mut norms = Vec::new();
        let mut vectors = Vec::new();
        let mut per_view: BTreeMap<usize, (f64, f64, usize)> = BTreeMap::new();
        let mut worst = Vec::new();
        let label_of: BTreeMap<usize, &str> = data.views[c]
            .views
            .iter()
            .map(|v| (v.frame, v.label.as_str()))
            .collect();
        for o in problem.observations.iter().filter(|o| o.camera == c) {
            // A corner the bundle cannot project at all counts as lost, at
            // the size of the image diagonal.
            let r = problem
                .predict(&state, o)
                .map(|p| p - o.pixel)
                .unwrap_or_else(|| {
                    Vector2::new(f64::from(rc.model.width), f64::from(rc.model.height))
                });
            let n = r.norm();
            norms.push(n);
            vectors.push(([o.pixel.x, o.pixel.y], [r.x, r.y]));
            let e = per_view.entry(o.frame).or_insert((0.0, 0.0, 0));
            e.0 += n * n;
            e.1 = e.1.max(n);
            e.2 += 1;
            worst.push(WorstCorner {
                view: label_of.get(&o.frame).copied().unwrap_or("").to_string(),
                corner: o.corner,
                residual_px: n,
            });
        }
        if norms.is_empty() {
            continue;
        }
        worst.sort_by(|a, b| b.residual_px.total_cmp(&a.residual_px));
        worst.truncate(10);
        let mut sorted = norms.clone();
        sorted.sort_by(f64::total_cmp);
        let stats = ResidualStats {
            rms_px: (sorted.iter().map(|n| n * n).sum::<f64>() / sorted.len() as f64).sqrt(),
            p95_px: percentile(&sorted, 0.95),
            max_px: sorted[sorted.len() - 1],
            points: sorted.len(),
            views: per_view.len(),
        };
        let per_view = per_view
            .iter()
            .map(|(&f, &(sq, max, n))| ViewValidation {
                view: label_of.get(&f).copied().unwrap_or("").to_string(),
                frame: f,
                rms_px: (sq / n.max(1) as f64).sqrt(),
                max_px: max,
                points: n,
            })
            .collect();
        // Closed loop for hand cameras on a world board.
        let t = data.target_of_camera[c];
        let closed_loop = if rc.kind == CameraKind::Hand && rig.targets[t].mount == Mount::World {
            let mut d = Vec::new();
            for v in &data.views[c].views {
                let Some(tq) = frame_pose(v.frame) else {
                    continue;
                };
                let pts: Vec<Vec3> = v
                    .corners
                    .iter()
                    .map(|(id, _, _)| rig.targets[t].board.corner(*id))
                    .collect();
                let px: Vec<Vector2<f64>> = v.corners.iter().map(|(_, p, _)| *p).collect();
                let Ok(sol) = crate::calibrate::pnp::planar_pnp(
                    &models[c],
                    &pts,
                    &px,
                    &crate::calibrate::pnp::PnpOptions::default(),
                ) else {
                    continue;
                };
                let world_from_board_view = tq * parent_from_cam[c] * sol.cam_from_board;
                for p in &pts {
                    let a = world_from_board_view * Point3::from(*p);
                    let b = targets[t] * Point3::from(*p);
                    d.push((a - b).norm() * 1e3);
                }
            }
            Distances::of(d)
        } else {
            None
        };
        let bc = bundle.cameras.iter().find(|b| b.name == rc.name);
        cameras.push(CameraValidation {
            name: rc.name.clone(),
            stats,
            per_view,
            worst,
            closed_loop,
            status: bc.map(|b| b.status.clone()).unwrap_or_default(),
            notes: bc.map(|b| b.notes.clone()).unwrap_or_default(),
            vectors,
            resolution: [rc.model.width, rc.model.height],
        });
    }
    // Stereo closed loop.
    let mut stereo_closed_loop = BTreeMap::new();
    for pair in &bundle.stereo {
        let (Some(l), Some(r)) = (
            rig.cameras.iter().position(|c| c.name == pair.left),
            rig.cameras.iter().position(|c| c.name == pair.right),
        ) else {
            continue;
        };
        let t = data.target_of_camera[l];
        if data.target_of_camera[r] != t {
            continue;
        }
        let mut d = Vec::new();
        for vl in &data.views[l].views {
            let Some(vr) = data.views[r].views.iter().find(|v| v.frame == vl.frame) else {
                continue;
            };
            let Some(tq) = frame_pose(vl.frame) else {
                continue;
            };
            let world_from_board = match rig.targets[t].mount {
                Mount::Tool => tq * targets[t],
                Mount::World => targets[t],
            };
            for (id, pl, _) in &vl.corners {
                let Some((_, pr, _)) = vr.corners.iter().find(|(i, _, _)| i == id) else {
                    continue;
                };
                let Some(x) = triangulate(
                    (&models[l], &parent_from_cam[l], pl),
                    (&models[r], &parent_from_cam[r], pr),
                ) else {
                    continue;
                };
                let truth = world_from_board * Point3::from(rig.targets[t].board.corner(*id));
                d.push((x - truth.coords).norm() * 1e3);
            }
        }
        if let Some(dist) = Distances::of(d) {
            stereo_closed_loop.insert(format!("{}+{}", pair.left, pair.right), dist);
        }
    }
    Ok(ValidationReport {
        cameras,
        stereo_closed_loop,
    })
}

/// Midpoint of the shortest segment between the two viewing rays of a
/// corner (world frame). `None` for parallel rays or pixels outside a
/// lens's domain.
pub fn triangulate(
    a: (&CameraModel, &Iso3, &Vector2<f64>),
    b: (&CameraModel, &Iso3, &Vector2<f64>),
) -> Option<Vec3> {
    let ray = |(m, world_from_cam, uv): (&CameraModel, &Iso3, &Vector2<f64>)| {
        let d = m.unproject(uv).ok()?;
        Some((
            world_from_cam.translation.vector,
            world_from_cam.rotation * d,
        ))
    };
    let (o1, d1) = ray(a)?;
    let (o2, d2) = ray(b)?;
    let w = o1 - o2;
    let (aa, bb, cc) = (d1.dot(&d1), d1.dot(&d2), d2.dot(&d2));
    let (dd, ee) = (d1.dot(&w), d2.dot(&w));
    let den = aa * cc - bb * bb;
    if den.abs() < 1e-12 {
        return None;
    }
    let s = (bb * ee - cc * dd) / den;
    let u = (aa * ee - bb * dd) / den;
    Some(((o1 + d1 * s) + (o2 + d2 * u)) * 0.5)
}
