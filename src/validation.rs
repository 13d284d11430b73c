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

pub mod coverage;

pub use coverage::CoverageGrid;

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
use crate::rig::{CameraKind, Rig, RigCamera};

/// Why validation could not run.
#[derive(Debug, thiserror::Error)]
pub enum ValidationError {
    /// The bundle does not describe this rig's cameras.
    #[error("bundle: {0}")]
    Bundle(#[from] crate::bundle::BundleError),
    /// The capture set does not fit the rig.
    #[error("capture set: {0}")]
    Capture(String),
    /// A camera of the set sees a target the bundle has no pose for.
    #[error(
        "the bundle has no pose for target `{target}`, which camera `{camera}` sees in this set: the calibration had no view of it; calibrate with views of it, or validate on views of the targets the bundle has"
    )]
    MissingTarget {
        /// The target.
        target: String,
        /// A camera of the set that sees it.
        camera: String,
    },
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

/// One corner's residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerVector {
    /// Frame index of its view.
    pub frame: usize,
    /// Where it was seen, px.
    pub pixel: [f64; 2],
    /// Predicted minus seen, px (the image diagonal when not projected).
    pub residual: [f64; 2],
    /// Whether the bundle could project it at all.
    pub projected: bool,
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
    /// Every corner's residual, for pictures.
    #[serde(skip)]
    pub vectors: Vec<CornerVector>,
    /// Image size.
    #[serde(skip)]
    pub resolution: [u32; 2],
}

impl CameraValidation {
    /// The coverage grid of its corners, view by view (each view counted
    /// once per cell).
    pub fn coverage(&self) -> CoverageGrid {
        let mut by_view: BTreeMap<usize, Vec<[f64; 2]>> = BTreeMap::new();
        for c in &self.vectors {
            by_view.entry(c.frame).or_default().push(c.pixel);
        }
        CoverageGrid::of(self.resolution, by_view.values().map(Vec::as_slice))
    }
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
    let setup = Setup::new(rig, bundle, set, detections)?;
    let problem = setup.problem();
    let state = setup.state();
    let cameras = (0..rig.cameras.len())
        .filter_map(|c| camera_validation(&setup, bundle, &problem, &state, c))
        .collect();
    Ok(ValidationReport {
        cameras,
        stereo_closed_loop: stereo_closed_loops(&setup, bundle),
    })
}

/// What validation predicts from: the capture set's corners and joints,
/// and the bundle's values (lenses, poses, targets and joint offsets).
struct Setup<'a> {
    rig: &'a Rig,
    data: RigData,
    models: Vec<CameraModel>,
    parent_from_cam: Vec<Iso3>,
    /// The targets' `parent_from_board` (the bundle's for every target the
    /// set's cameras see).
    targets: Vec<Iso3>,
    /// Per rig target: the bundle's bow (flat where it has none).
    warps: Vec<[f64; 2]>,
    offsets: Vec<f64>,
    /// Per camera: the bundle's time offset (s; 0 where it has none).
    time_offsets: Vec<f64>,
    /// The arm with the bundle's link-length errors.
    arm: crate::kinematics::Chain,
}

/// Every target's pose: the bundle's, required for the targets a camera of
/// the set sees (never the rig's nominal pose in their place); the rig's
/// for the others, which nothing here projects.
fn needed_targets(
    rig: &Rig,
    bundle: &Bundle,
    data: &RigData,
) -> Result<Vec<Iso3>, ValidationError> {
    let poses = bundle.target_poses(rig);
    for (c, views) in data.views.iter().enumerate() {
        let t = &rig.targets[data.target_of_camera[c]];
        if !views.views.is_empty() && bundle.target_pose(&t.name).is_none() {
            return Err(ValidationError::MissingTarget {
                target: t.name.clone(),
                camera: rig.cameras[c].name.clone(),
            });
        }
    }
    Ok(poses)
}

impl<'a> Setup<'a> {
    /// Reads the capture's data and takes every value from the bundle (a
    /// target the set's cameras see must be in it).
    fn new(
        rig: &'a Rig,
        bundle: &Bundle,
        set: &CaptureSet,
        detections: &Detections,
    ) -> Result<Setup<'a>, ValidationError> {
        let data = RigData::from_capture(rig, set, detections)
            .map_err(|e| ValidationError::Capture(e.to_string()))?;
        let mut models = Vec::new();
        let mut parent_from_cam = Vec::new();
        for c in &rig.cameras {
            let cc = bundle.calibrated_camera(rig, &c.name)?;
            models.push(cc.model);
            parent_from_cam.push(cc.parent_from_cam);
        }
        let targets = needed_targets(rig, bundle, &data)?;
        let warps = rig
            .targets
            .iter()
            .map(|t| bundle.target_warp(&t.name).map_or([0.0; 2], |w| w.sag_m))
            .collect();
        let offsets = bundle
            .joint_offsets
            .clone()
            .unwrap_or_else(|| vec![0.0; rig.arm.dof()]);
        let time_offsets = rig
            .cameras
            .iter()
            .map(|c| {
                bundle
                    .cameras
                    .iter()
                    .find(|b| b.name == c.name)
                    .and_then(|b| b.time_offset_s)
                    .unwrap_or(0.0)
            })
            .collect();
        Ok(Setup {
            rig,
            data,
            models,
            parent_from_cam,
            targets,
            warps,
            offsets,
            time_offsets,
            arm: bundle.arm(rig),
        })
    }

    /// `world_from_tool` at camera `c`'s view in frame `f` with the
    /// bundle's joint offsets (and, for a stamped view of a moving arm, its
    /// time offset; `None`: the frame has no arm state).
    fn view_pose(&self, c: usize, f: usize) -> Option<Iso3> {
        let dt = self.time_offsets.get(c).copied().unwrap_or(0.0);
        let q = match self
            .data
            .timing
            .as_ref()
            .and_then(|t| t.joints_at(c, f, dt))
        {
            Some(js) => js.q,
            None => self.data.joints.get(f)?.clone()?,
        };
        let qq: Vec<f64> = q.iter().zip(&self.offsets).map(|(a, b)| a + b).collect();
        Some(self.arm.forward(&qq))
    }

    /// The kinematic problem of every corner in a frame with arm state,
    /// nothing unknown (it only predicts).
    fn problem(&self) -> KinematicProblem {
        let rig = self.rig;
        let data = &self.data;
        let mut obs = Vec::new();
        for (c, views) in data.views.iter().enumerate() {
            for v in &views.views {
                if self.view_pose(c, v.frame).is_none() {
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
            self.arm.clone(),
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
            &self.models,
            &KinUnknowns {
                lens: vec![[false; MAX_PARAMS]; rig.cameras.len()],
                pose: vec![false; rig.cameras.len()],
                board: vec![false; rig.targets.len()],
                joint_offsets: vec![false; rig.arm.dof()],
                links: vec![false; rig.arm.dof()],
            },
        );
        match &data.timing {
            Some(t) => problem.with_timing(t.clone(), &[]),
            None => problem,
        }
    }

    /// The bundle's values as the kinematic problem's state.
    fn state(&self) -> KinState {
        KinState {
            cameras: self.models.clone(),
            cam_from_parent: self.parent_from_cam.iter().map(|p| p.inverse()).collect(),
            mount_from_board: self.targets.clone(),
            joint_offsets: self.offsets.clone(),
            time_offsets: self.time_offsets.clone(),
            link_errors: Vec::new(),
            board_warps: self.warps.clone(),
        }
    }
}

/// Camera `c`'s validation (`None`: no corner of it in the set).
fn camera_validation(
    setup: &Setup<'_>,
    bundle: &Bundle,
    problem: &KinematicProblem,
    state: &KinState,
    c: usize,
) -> Option<CameraValidation> {
    let rc = &setup.rig.cameras[c];
    let label_of: BTreeMap<usize, &str> = setup.data.views[c]
        .views
        .iter()
        .map(|v| (v.frame, v.label.as_str()))
        .collect();
    let res = camera_residuals(problem, state, c, rc, &label_of);
    if res.norms.is_empty() {
        return None;
    }
    let mut worst = res.worst;
    worst.sort_by(|a, b| b.residual_px.total_cmp(&a.residual_px));
    worst.truncate(10);
    let stats = ResidualStats::from_norms(&res.norms, res.per_view.len());
    let per_view = res
        .per_view
        .iter()
        .map(|(&f, &(sq, max, n))| ViewValidation {
            view: label_of.get(&f).copied().unwrap_or("").to_string(),
            frame: f,
            rms_px: (sq / n.max(1) as f64).sqrt(),
            max_px: max,
            points: n,
        })
        .collect();
    let bc = bundle.cameras.iter().find(|b| b.name == rc.name);
    Some(CameraValidation {
        name: rc.name.clone(),
        stats,
        per_view,
        worst,
        closed_loop: hand_closed_loop(setup, c),
        status: bc.map(|b| b.status.clone()).unwrap_or_default(),
        notes: bc.map(|b| b.notes.clone()).unwrap_or_default(),
        vectors: res.vectors,
        resolution: [rc.model.width, rc.model.height],
    })
}

/// One camera's residuals, corner by corner.
struct CameraResiduals {
    /// Residual norms, px, in observation order.
    norms: Vec<f64>,
    /// Every corner's residual.
    vectors: Vec<CornerVector>,
    /// Per frame: sum of squared norms, largest norm, corners.
    per_view: BTreeMap<usize, (f64, f64, usize)>,
    /// Every corner (unsorted).
    worst: Vec<WorstCorner>,
}

/// Predicts every corner of camera `c` (rig camera `rc`) from the bundle
/// and measures it against the observed pixel.
fn camera_residuals(
    problem: &KinematicProblem,
    state: &KinState,
    c: usize,
    rc: &RigCamera,
    label_of: &BTreeMap<usize, &str>,
) -> CameraResiduals {
    let mut res = CameraResiduals {
        norms: Vec::new(),
        vectors: Vec::new(),
        per_view: BTreeMap::new(),
        worst: Vec::new(),
    };
    for o in problem.observations.iter().filter(|o| o.camera == c) {
        // A corner the bundle cannot project at all counts as lost, at
        // the size of the image diagonal.
        let predicted = problem.predict(state, o);
        let r = predicted
            .map(|p| p - o.pixel)
            .unwrap_or_else(|| Vector2::new(f64::from(rc.model.width), f64::from(rc.model.height)));
        let n = r.norm();
        res.norms.push(n);
        res.vectors.push(CornerVector {
            frame: o.frame,
            pixel: [o.pixel.x, o.pixel.y],
            residual: [r.x, r.y],
            projected: predicted.is_some(),
        });
        let e = res.per_view.entry(o.frame).or_insert((0.0, 0.0, 0));
        e.0 += n * n;
        e.1 = e.1.max(n);
        e.2 += 1;
        res.worst.push(WorstCorner {
            view: label_of.get(&o.frame).copied().unwrap_or("").to_string(),
            corner: o.corner,
            residual_px: n,
        });
    }
    res
}

/// Closed loop of a hand camera on a world board (`None` for other
/// cameras): the board from each view alone (PnP), carried into the world
/// through the kinematics, against the bundle's board pose.
fn hand_closed_loop(setup: &Setup<'_>, c: usize) -> Option<Distances> {
    let (rig, data) = (setup.rig, &setup.data);
    let t = data.target_of_camera[c];
    if !(rig.cameras[c].kind == CameraKind::Hand && rig.targets[t].mount == Mount::World) {
        return None;
    }
    let mut d = Vec::new();
    for v in &data.views[c].views {
        let Some(tq) = setup.view_pose(c, v.frame) else {
            continue;
        };
        let pts: Vec<Vec3> = v
            .corners
            .iter()
            .map(|(id, _, _)| rig.targets[t].board.corner(*id))
            .collect();
        let px: Vec<Vector2<f64>> = v.corners.iter().map(|(_, p, _)| *p).collect();
        let Ok(sol) = crate::calibrate::pnp::planar_pnp(
            &setup.models[c],
            &pts,
            &px,
            &crate::calibrate::pnp::PnpOptions::default(),
        ) else {
            continue;
        };
        let world_from_board_view = tq * setup.parent_from_cam[c] * sol.cam_from_board;
        for p in &pts {
            let a = world_from_board_view * Point3::from(*p);
            let b = setup.targets[t] * Point3::from(*p);
            d.push((a - b).norm() * 1e3);
        }
    }
    Distances::of(d)
}

/// Stereo closed loop of every bundle pair whose cameras see the same
/// target, keyed `left+right`.
fn stereo_closed_loops(setup: &Setup<'_>, bundle: &Bundle) -> BTreeMap<String, Distances> {
    let (rig, data) = (setup.rig, &setup.data);
    let mut stereo_closed_loop = BTreeMap::new();
    for pair in &bundle.stereo {
        let (Some(l), Some(r)) = (
            rig.cameras.iter().position(|c| c.name == pair.left),
            rig.cameras.iter().position(|c| c.name == pair.right),
        ) else {
            continue;
        };
        if data.target_of_camera[r] != data.target_of_camera[l] {
            continue;
        }
        if let Some(dist) = Distances::of(stereo_distances(setup, l, r)) {
            stereo_closed_loop.insert(format!("{}+{}", pair.left, pair.right), dist);
        }
    }
    stereo_closed_loop
}

/// Every corner cameras `l` and `r` see in the same frame, triangulated,
/// against where the kinematics puts it (mm).
fn stereo_distances(setup: &Setup<'_>, l: usize, r: usize) -> Vec<f64> {
    let (rig, data) = (setup.rig, &setup.data);
    let t = data.target_of_camera[l];
    let (models, parent_from_cam) = (&setup.models, &setup.parent_from_cam);
    let mut d = Vec::new();
    for vl in &data.views[l].views {
        let Some(vr) = data.views[r].views.iter().find(|v| v.frame == vl.frame) else {
            continue;
        };
        let Some(tq) = setup.view_pose(l, vl.frame) else {
            continue;
        };
        let world_from_board = match rig.targets[t].mount {
            Mount::Tool => tq * setup.targets[t],
            Mount::World => setup.targets[t],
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
    d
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
