//! A stereo pair: each camera alone, then one joint problem over both
//! cameras' intrinsics, their relative pose and the board pose of every
//! frame either camera saw; and the bundle of cameras calibrated without a
//! rig.

use std::collections::BTreeMap;

use super::intrinsic::{CameraCalibration, calibrate_camera, free_mask, summarise_camera};
use super::problem::{Observation, RigProblem, RigState};
use super::robust::{Fit, robust_fit};
use super::{CalibError, CalibOptions, CameraViews, ViewCorners, Weigher, mean_pose};
use crate::board::BoardSpec;
use crate::bundle::Uncertainty;
use crate::bundle::uncertainty::SolverIndices;
use crate::camera::MAX_PARAMS;
use crate::geometry::Iso3;

/// A calibrated stereo pair.
#[derive(Debug, Clone)]
pub struct StereoCalibration {
    /// The left camera (as solved jointly, or held).
    pub left: CameraCalibration,
    /// The right camera.
    pub right: CameraCalibration,
    /// `T_left_right`.
    pub left_from_right: Iso3,
    /// The right camera's uncertainty in the left camera's frame: of
    /// `left_from_right` (mm, deg, about the left camera's axes) and of its
    /// lens, with their correlations.
    pub right_uncertainty: Uncertainty,
    /// RMS over both cameras, px.
    pub rms_px: f64,
    /// Frames seen by both.
    pub common_frames: usize,
    /// Solver iterations.
    pub iterations: u64,
}

impl StereoCalibration {
    /// Distance between the optical centres, metres.
    pub fn baseline_m(&self) -> f64 {
        self.left_from_right.translation.vector.norm()
    }
}

/// Calibrates a stereo pair: each camera alone first, then one joint
/// problem over both cameras' intrinsics (unless `hold_intrinsics`), their
/// relative pose and the board pose of every frame either camera saw.
pub fn calibrate_stereo(
    board: &BoardSpec,
    left: &CameraViews,
    right: &CameraViews,
    opts: &CalibOptions,
    hold_intrinsics: bool,
) -> Result<StereoCalibration, CalibError> {
    let lf: std::collections::BTreeSet<usize> = left.views.iter().map(|v| v.frame).collect();
    if !right.views.iter().any(|v| lf.contains(&v.frame)) {
        return Err(CalibError::NoOverlap {
            left: left.name.clone(),
            right: right.name.clone(),
        });
    }
    let lcal = calibrate_camera(board, left, opts)?;
    let rcal = calibrate_camera(board, right, opts)?;
    stereo_from_mono(board, left, right, &lcal, &rcal, opts, hold_intrinsics)
}

/// The joint stereo problem, started from two mono calibrations.
pub fn stereo_from_mono(
    board: &BoardSpec,
    left: &CameraViews,
    right: &CameraViews,
    lcal: &CameraCalibration,
    rcal: &CameraCalibration,
    opts: &CalibOptions,
    hold_intrinsics: bool,
) -> Result<StereoCalibration, CalibError> {
    let pair = format!("{}+{}", left.name, right.name);
    let frames = pair_frames(left, right, lcal, rcal);
    // Relative pose right_from_left from the common frames: chordal mean
    // of rotations, mean of translations.
    let rels: Vec<Iso3> = frames
        .values()
        .filter_map(|[l, r]| Some(r.as_ref()?.1 * l.as_ref()?.1.inverse()))
        .collect();
    if rels.is_empty() {
        return Err(CalibError::NoOverlap {
            left: left.name.clone(),
            right: right.name.clone(),
        });
    }
    let right_from_left = mean_pose(&rels);
    let weighers = [left, right].map(|c| opts.corner_weights.weigher(&c.views));
    let joint = pair_observations(&frames, &right_from_left, &weighers);
    // Each camera frees what its own fit freed (its own lens model; terms
    // held there to keep it one to one stay held).
    let masks = [lcal, rcal].map(|c| {
        if hold_intrinsics {
            [false; MAX_PARAMS]
        } else {
            free_mask(c.model.lens, &c.fixed)
        }
    });
    let cams = [lcal.model, rcal.model];
    let mut problem = RigProblem::new(
        board.corners(),
        joint.observations,
        &cams,
        masks.to_vec(),
        joint.blocks.len(),
        true,
    );
    let state = RigState {
        cameras: cams.to_vec(),
        cam_from_ref: vec![Iso3::identity(), right_from_left],
        ref_from_board: joint.blocks,
        // The one board both saw: flat unless its bow is solved, then
        // started from the mean of the two cameras' own fits.
        board_warp: if opts.board_warp {
            let [l, r] = [lcal, rcal].map(|c| c.board_warp.map_or([0.0; 2], |w| w.sag_m));
            [0.5 * (l[0] + r[0]), 0.5 * (l[1] + r[1])]
        } else {
            [0.0; 2]
        },
    };
    if opts.board_warp {
        problem.solve_board_warp();
    }
    let fit = robust_fit(problem, state, opts, &pair, None)?;
    // Per-camera summaries over the joint fit: views are the frames that
    // camera saw.
    let per_cam =
        |c: usize, name: &str, base: &CameraCalibration| -> Result<CameraCalibration, CalibError> {
            let mut s = summarise_camera(
                name,
                &fit,
                c,
                &joint.labels[c],
                &joint.frame_ids,
                base.skipped.clone(),
                opts,
            )?;
            if hold_intrinsics {
                s.std = base.std.clone();
                s.covariance = base.covariance.clone();
            }
            Ok(s)
        };
    let lout = per_cam(0, &left.name, lcal)?;
    let rout = per_cam(1, &right.name, rcal)?;
    let right_uncertainty = right_uncertainty(&fit, &rout);
    let all: Vec<f64> = lout
        .corners
        .iter()
        .chain(&rout.corners)
        .filter(|c| c.inlier)
        .map(|c| c.residual[0].powi(2) + c.residual[1].powi(2))
        .collect();
    let rms = (all.iter().sum::<f64>() / all.len().max(1) as f64).sqrt();
    Ok(StereoCalibration {
        left: lout,
        right: rout,
        left_from_right: fit.state.cam_from_ref[1].inverse(),
        right_uncertainty,
        rms_px: rms,
        common_frames: rels.len(),
        iterations: fit.iterations,
    })
}

/// Every frame id with a solved board pose in either camera, with the view
/// and the pose per camera.
fn pair_frames<'a>(
    left: &'a CameraViews,
    right: &'a CameraViews,
    lcal: &CameraCalibration,
    rcal: &CameraCalibration,
) -> BTreeMap<usize, [SeenBy<'a>; 2]> {
    let lpose: BTreeMap<&str, Iso3> = lcal
        .board_poses
        .iter()
        .map(|(l, p)| (l.as_str(), *p))
        .collect();
    let rpose: BTreeMap<&str, Iso3> = rcal
        .board_poses
        .iter()
        .map(|(l, p)| (l.as_str(), *p))
        .collect();
    let mut frames: BTreeMap<usize, [SeenBy<'a>; 2]> = BTreeMap::new();
    for v in &left.views {
        if let Some(p) = lpose.get(v.label.as_str()) {
            frames.entry(v.frame).or_default()[0] = Some((v, *p));
        }
    }
    for v in &right.views {
        if let Some(p) = rpose.get(v.label.as_str()) {
            frames.entry(v.frame).or_default()[1] = Some((v, *p));
        }
    }
    frames
}

/// The joint problem's data: one block (board pose in the left camera) per
/// frame, and every corner of both cameras.
struct PairObservations {
    observations: Vec<Observation>,
    /// `left_from_board` per frame (block).
    blocks: Vec<Iso3>,
    /// Per camera, per block: the view's label (empty if it did not see it).
    labels: [Vec<String>; 2],
    /// Frame id per block.
    frame_ids: Vec<usize>,
}

/// Blocks and observations of the pair's frames (corners weighed by their
/// camera's weigher); a frame only the right camera saw starts from its
/// pose through `right_from_left`.
fn pair_observations(
    frames: &BTreeMap<usize, [SeenBy<'_>; 2]>,
    right_from_left: &Iso3,
    weighers: &[Weigher; 2],
) -> PairObservations {
    let mut obs = Vec::new();
    let mut blocks = Vec::new();
    let mut labels: [Vec<String>; 2] = [Vec::new(), Vec::new()];
    let mut frame_ids = Vec::new();
    for (fid, [l, r]) in frames {
        let f = blocks.len();
        let pose = match (l, r) {
            (Some((_, p)), _) => *p,
            (None, Some((_, p))) => right_from_left.inverse() * p,
            (None, None) => continue,
        };
        blocks.push(pose);
        frame_ids.push(*fid);
        for (c, side) in [l, r].iter().enumerate() {
            labels[c].push(
                side.as_ref()
                    .map(|(v, _)| v.label.clone())
                    .unwrap_or_default(),
            );
        }
        for (c, side) in [(0usize, l), (1usize, r)] {
            if let Some((v, _)) = side {
                for &(id, px, w) in &v.corners {
                    obs.push(Observation {
                        camera: c,
                        frame: f,
                        corner: id,
                        pixel: px,
                        weight: weighers[c].weight(w),
                    });
                }
            }
        }
    }
    PairObservations {
        observations: obs,
        blocks,
        labels,
        frame_ids,
    }
}

/// The right camera's uncertainty in the left camera's frame
/// ([`Uncertainty::from_solver`]), from the joint fit; with intrinsics
/// held, its lens covariance is that of its own calibration (`right`),
/// uncorrelated with the pose.
fn right_uncertainty(fit: &Fit<RigProblem>, right: &CameraCalibration) -> Uncertainty {
    let names = right.model.lens.param_names();
    let pose = fit.problem.pose_param_index(1);
    let joint: Vec<(&str, usize)> = names
        .iter()
        .enumerate()
        .filter_map(|(k, n)| fit.problem.lens_param_index(1, k).map(|i| (*n, i)))
        .collect();
    let cam_from_left = &fit.state.cam_from_ref[1];
    if !joint.is_empty() || pose.is_none() {
        let at = SolverIndices { pose, lens: joint };
        return Uncertainty::from_solver(&fit.covariance, &at, cam_from_left);
    }
    // Held intrinsics: pose block from the fit, lens block from `right`.
    let own: Vec<usize> = (0..names.len())
        .filter(|&k| right.covariance.get((k, k)).is_some_and(|v| *v > 0.0))
        .collect();
    let n = 6 + own.len();
    let i0 = pose.unwrap_or(0);
    let m = nalgebra::DMatrix::from_fn(n, n, |i, j| match (i < 6, j < 6) {
        (true, true) => fit.covariance[(i0 + i, i0 + j)],
        (false, false) => right.covariance[(own[i - 6], own[j - 6])],
        _ => 0.0,
    });
    let at = SolverIndices {
        pose: Some(0),
        lens: own
            .iter()
            .enumerate()
            .map(|(r, &k)| (names[k], 6 + r))
            .collect(),
    };
    Uncertainty::from_solver(&m, &at, cam_from_left)
}

/// A camera's uncertainty of its own calibration: its lens only.
fn lens_uncertainty(c: &CameraCalibration) -> Option<Uncertainty> {
    let names = c.model.lens.param_names();
    let lens: Vec<(&str, usize)> = (0..names.len())
        .filter(|&k| c.covariance.get((k, k)).is_some_and(|v| *v > 0.0))
        .map(|k| (names[k], k))
        .collect();
    (!lens.is_empty()).then(|| {
        let at = SolverIndices { pose: None, lens };
        Uncertainty::from_solver(&c.covariance, &at, &Iso3::identity())
    })
}

/// A view of a frame by one camera of a pair, with its mono board pose.
type SeenBy<'a> = Option<(&'a ViewCorners, Iso3)>;

/// A bundle for cameras calibrated without a rig (plain image sets): every
/// camera in one `world` frame, the first camera of each stereo pair at its
/// origin and its partner at `T_left_right`, single cameras at the origin.
/// The rig is named `none:<name>` with no hash, so it cannot be mistaken
/// for a rig's bundle.
pub fn standalone_bundle(
    name: &str,
    cameras: &[CameraCalibration],
    stereo: &[StereoCalibration],
    capture_set: &str,
) -> crate::bundle::Bundle {
    use crate::bundle::{
        Bundle, BundleCamera, BundleRig, CameraStatus, Provenance, SCHEMA_VERSION, StereoPair,
    };
    use crate::geometry::PoseRecord;
    let mut pose: BTreeMap<&str, Iso3> = BTreeMap::new();
    for s in stereo {
        pose.entry(s.left.name.as_str())
            .or_insert_with(Iso3::identity);
        let l = pose[s.left.name.as_str()];
        pose.insert(s.right.name.as_str(), l * s.left_from_right);
    }
    let iterations: u64 = cameras.iter().map(|c| c.iterations).sum();
    Bundle {
        schema_version: SCHEMA_VERSION,
        rig: BundleRig {
            name: format!("none:{name}"),
            hash_sha256: String::new(),
            fingerprint: None,
        },
        provenance: Provenance {
            created_utc: crate::fsutil::utc_timestamp(),
            tool: format!("tagan {}", env!("CARGO_PKG_VERSION")),
            method: "calibrate (intrinsics and stereo, no rig)".into(),
            capture_set: Some(capture_set.to_string()),
            solver: Some("Levenberg-Marquardt (argmin Solver), Schur complement".into()),
            iterations: Some(u32::try_from(iterations).unwrap_or(u32::MAX)),
            final_cost: Some(cameras.iter().map(|c| c.final_cost).sum()),
            notes: None,
        },
        cameras: cameras
            .iter()
            .map(|c| BundleCamera {
                name: c.name.clone(),
                parent: "world".into(),
                resolution: [c.model.width, c.model.height],
                lens: c.model.to_record(),
                parent_from_cam: PoseRecord::from_iso(
                    &pose
                        .get(c.name.as_str())
                        .copied()
                        .unwrap_or_else(Iso3::identity),
                ),
                status: CameraStatus::Ok,
                notes: c.warnings.clone(),
                residuals: Some(c.stats),
                uncertainty: stereo
                    .iter()
                    .find(|s| s.right.name == c.name)
                    .map(|s| s.right_uncertainty.clone())
                    .or_else(|| lens_uncertainty(c)),
                legacy_std: BTreeMap::new(),
                time_offset_s: None,
                board_warp: c.board_warp,
                lens_choice: c.lens_choice.clone(),
            })
            .collect(),
        stereo: stereo
            .iter()
            .map(|s| StereoPair {
                left: s.left.name.clone(),
                right: s.right.name.clone(),
                left_from_right: PoseRecord::from_iso(&s.left_from_right),
                baseline_m: s.baseline_m(),
            })
            .collect(),
        targets: Vec::new(),
        joint_offsets: None,
        link_length_errors_m: None,
    }
}
