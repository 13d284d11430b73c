//! The whole-rig calibration: every camera's lens, every hand camera's
//! `tool_from_cam`, the external cameras' `world_from_cam`, the boards'
//! poses and optionally the joint offsets, in one kinematic bundle
//! adjustment ([`super::kinematic`]), and the bundle it exports.
//!
//! Start: each camera alone ([`super::calibrate_camera`]) gives its lens
//! and a board pose per view. Hand cameras then need `tool_from_cam`, the
//! world board `world_from_board`: the rig's nominal mounting (CAD) is the
//! start, the world board is the mean of what every hand view implies
//! through the kinematics; external cameras' `world_from_cam` is the mean
//! of what their views of the tool board imply. A closed-form hand-eye
//! solution (`crate::calibrate::handeye`) replaces the nominal when one is asked for.

use std::collections::{BTreeMap, BTreeSet};

use super::handeye::{
    HandEyeError, HandEyeMethod, HandEyeOptions, solve_eye_in_hand, solve_eye_to_hand,
};
use super::intrinsic::free_mask;
use super::kinematic::{KinObservation, KinState, KinUnknowns, KinematicProblem};
pub use super::lens_hold::LensHold;
pub use super::model_select::KinematicModel;
use super::robust::{Fit, robust_fit};
use super::timing::{STILL_RAD_S, ViewTiming};
use super::{
    CalibError, CalibOptions, CameraCalibration, CameraViews, Detections, ViewResidual,
    calibrate_camera, mean_pose,
};
use crate::board::Mount;
use crate::bundle::uncertainty::SolverIndices;
use crate::bundle::{Bundle, CameraStatus, ResidualStats, Uncertainty};
use crate::calibrate::solver::IterationObserver;
use crate::camera::{CameraModel, MAX_PARAMS};
use crate::geometry::{Iso3, PoseRecord};
use crate::kinematics::KinematicsError;
use crate::rig::{CameraKind, Rig};

/// Per-frame joint angles and per-camera views of a capture set.
#[derive(Debug, Clone)]
pub struct RigData {
    /// Joint angles per frame (`None`: the frame has no arm state and can
    /// only serve intrinsics).
    pub joints: Vec<Option<Vec<f64>>>,
    /// Per rig camera (rig order): its views (frame ids index `joints`).
    pub views: Vec<CameraViews>,
    /// Per rig camera: the rig target (index) it sees.
    pub target_of_camera: Vec<usize>,
    /// A moving arm: the joint trajectory and each view's image stamp
    /// (then a view's joints are the trajectory at its own stamp, see
    /// [`RigData::view_joints`]).
    pub timing: Option<ViewTiming>,
}

impl RigData {
    /// Assembles the solver's input from a capture set of `rig` and the
    /// corners found in its images. Capture cameras are matched to rig
    /// cameras by name, boards to rig targets by name (else the target that
    /// lists the camera).
    pub fn from_capture(
        rig: &Rig,
        set: &crate::capture::CaptureSet,
        detections: &Detections,
    ) -> Result<RigData, CalibError> {
        let mut views = Vec::with_capacity(rig.cameras.len());
        let mut target_of_camera = Vec::with_capacity(rig.cameras.len());
        for rc in &rig.cameras {
            let k = set.camera_index(&rc.name);
            let target = match k {
                Some(k) => {
                    let board = set.board_of(k);
                    rig.targets
                        .iter()
                        .position(|t| t.name == board.name)
                        .or_else(|| {
                            rig.targets
                                .iter()
                                .position(|t| t.cameras.contains(&rc.name))
                        })
                }
                None => rig
                    .targets
                    .iter()
                    .position(|t| t.cameras.contains(&rc.name)),
            }
            .ok_or_else(|| CalibError::NoTarget {
                camera: rc.name.clone(),
                rig: rig.name.clone(),
            })?;
            if let Some(k) = k
                && set.board_of(k).spec != rig.targets[target].board
            {
                return Err(CalibError::BoardMismatch {
                    camera: rc.name.clone(),
                    board: set.board_of(k).spec.describe(),
                    target: rig.targets[target].name.clone(),
                    target_board: rig.targets[target].board.describe(),
                });
            }
            target_of_camera.push(target);
            let v: Vec<super::ViewCorners> = match k {
                Some(k) => detections
                    .iter()
                    .filter(|((_, c), _)| *c == k)
                    .map(|(_, v)| v.clone())
                    .collect(),
                None => Vec::new(),
            };
            views.push(CameraViews {
                name: rc.name.clone(),
                views: v,
            });
        }
        let timing = ViewTiming::from_capture(rig, set)?;
        // A stamped frame's joints: the trajectory (in the arm's joint
        // order) at its stamp.
        let joints =
            set.frames
                .iter()
                .map(|f| {
                    let from_traj = timing.as_ref().zip(f.time_s).and_then(|(t, s)| {
                        t.trajectory.sample(s, set.max_gap_s).ok().map(|js| js.q)
                    });
                    from_traj.or_else(|| f.joints_for_solving().map(|q| q.to_vec()))
                })
                .collect();
        Ok(RigData {
            joints,
            views,
            target_of_camera,
            timing,
        })
    }

    /// The joints of camera `c`'s view in frame `f`: the trajectory at its
    /// image stamp when it has one, else the frame's.
    pub fn view_joints(&self, c: usize, f: usize) -> Option<Vec<f64>> {
        self.view_joints_offset(c, f, 0.0)
    }

    /// [`RigData::view_joints`] with camera `c`'s time offset `dt_s` (s,
    /// [`super::timing`]) applied to a stamped view.
    pub fn view_joints_offset(&self, c: usize, f: usize, dt_s: f64) -> Option<Vec<f64>> {
        match self.timing.as_ref().and_then(|t| t.joints_at(c, f, dt_s)) {
            Some(js) => Some(js.q),
            None => self.joints.get(f)?.clone(),
        }
    }
}

/// Options of the whole-rig solve.
#[derive(Debug, Clone)]
pub struct RigOptions {
    /// Per-camera calibration options (lens model from the rig).
    pub camera: CalibOptions,
    /// Solve the lenses in the joint problem too (else held at their
    /// per-camera values).
    pub refine_intrinsics: bool,
    /// Lens parameters held at the rig's nominal values (factory
    /// intrinsics, or values the user trusts).
    pub hold: LensHold,
    /// Closed-form hand-eye start (`None`: start from the rig's nominal
    /// mountings).
    pub hand_eye: Option<HandEyeMethod>,
    /// The arm's kinematic error model.
    pub kinematics: KinematicModel,
    /// Solve one time offset per camera between its image stamps and the
    /// joint trajectory (needs [`RigData::timing`]; see
    /// [`super::timing`]).
    pub time_offsets: bool,
    /// Each camera's lens model.
    pub lens: RigLens,
    /// Whether the targets' bow is solved.
    pub bow: RigBow,
}

/// Whether the rig solve solves the targets' bow (mrcal's two-parameter
/// warp, per target): in each camera's own fit, then jointly for every
/// target a camera's fit solved it for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RigBow {
    /// Flat targets.
    #[default]
    Flat,
    /// Solved for every target.
    Solved,
    /// Solved where a camera's k-fold held-out prediction says it helps
    /// ([`super::lens_select::choose_board_warp`]), with this many folds.
    Chosen(usize),
}

/// Which lens model each camera of a rig solve fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RigLens {
    /// The rig's model of each camera.
    #[default]
    Rig,
    /// This model for every camera (a camera with held parameters keeps
    /// the rig's).
    Named(crate::camera::LensModel),
    /// Chosen per camera by k-fold held-out prediction on its own views,
    /// with this many folds ([`super::lens_select::choose_lens`]).
    Chosen(usize),
}

impl Default for RigOptions {
    fn default() -> Self {
        Self {
            camera: CalibOptions::default(),
            refine_intrinsics: true,
            hold: LensHold::default(),
            hand_eye: Some(HandEyeMethod::ParkMartin),
            kinematics: KinematicModel::Rigid,
            time_offsets: false,
            lens: RigLens::Rig,
            bow: RigBow::Flat,
        }
    }
}

/// One camera's outcome.
#[derive(Debug, Clone)]
pub struct RigCameraResult {
    /// Name.
    pub name: String,
    /// Solved or not.
    pub status: CameraStatus,
    /// Lens.
    pub model: CameraModel,
    /// `tool_from_cam` or `world_from_cam`.
    pub parent_from_cam: Iso3,
    /// Residuals in the joint problem (its inliers).
    pub stats: ResidualStats,
    /// Per view: residuals in the joint problem (its inliers).
    pub per_view: Vec<ViewResidual>,
    /// This camera's corners rejected as outliers in the joint problem.
    pub rejected: usize,
    /// The uncertainty of `parent_from_cam` (parent frame) and the lens,
    /// with their covariance, when solved.
    pub uncertainty: Option<Uncertainty>,
    /// Why unsolved, and warnings.
    pub notes: Vec<String>,
    /// The camera's own calibration (intrinsics stage), if it ran.
    pub intrinsic: Option<CameraCalibration>,
    /// Its time offset (s, [`super::timing`]) when time offsets were
    /// asked for: solved, or 0 when held.
    pub time_offset_s: Option<f64>,
    /// The time offset's standard deviation (s), when solved.
    pub time_offset_std_s: Option<f64>,
}

impl RigCameraResult {
    /// The 1-sigma of `parent_from_cam` in the parent frame, when solved.
    pub fn pose_std(&self) -> Option<crate::bundle::PoseStd> {
        self.uncertainty.as_ref()?.pose_std()
    }

    /// The 1-sigma of lens parameter `name`, when solved.
    pub fn lens_std(&self, name: &str) -> Option<f64> {
        self.uncertainty.as_ref()?.lens_std(name)
    }
}

/// The whole rig's outcome.
#[derive(Debug, Clone)]
pub struct RigCalibration {
    /// Per rig camera.
    pub cameras: Vec<RigCameraResult>,
    /// Per rig target: `parent_from_board`, if solved.
    pub targets: Vec<Option<Iso3>>,
    /// Per rig target: its bow, when solved.
    pub board_warps: Vec<Option<crate::bundle::BoardWarp>>,
    /// Joint offsets, if solved.
    pub joint_offsets: Option<Vec<f64>>,
    /// Link-length errors per joint (m), if solved.
    pub link_errors: Option<Vec<f64>>,
    /// Notes on the kinematic model.
    pub notes: Vec<String>,
    /// Corners rejected as outliers in the joint problem.
    pub rejected: usize,
    /// Iterations of the joint problem.
    pub iterations: u64,
    /// Its final cost.
    pub final_cost: f64,
    /// Its cost per accepted step.
    pub cost_history: Vec<f64>,
    /// RMS over every camera, px.
    pub rms_px: f64,
}

/// Spread of the tool's rotation axes between a camera's views: the
/// smallest singular value of the angle-weighted relative rotation axes
/// over the largest. Near 0: all motion about one axis.
fn rotation_axis_spread(
    rotations: &[nalgebra::UnitQuaternion<f64>],
) -> (f64, nalgebra::Vector3<f64>) {
    let mut m = nalgebra::Matrix3::zeros();
    for i in 0..rotations.len() {
        for j in i + 1..rotations.len() {
            let rel = rotations[i].inverse() * rotations[j];
            let v = crate::geometry::so3_log(&rel);
            m += v * v.transpose();
        }
    }
    let eig = nalgebra::SymmetricEigen::new(m);
    let mut idx: Vec<usize> = (0..3).collect();
    idx.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
    let big = eig.eigenvalues[idx[2]].max(1e-300);
    let small = eig.eigenvalues[idx[0]].max(0.0);
    let dominant = eig.eigenvectors.column(idx[2]).into_owned();
    ((small / big).sqrt(), dominant)
}

/// The note for a hand camera whose views rotate the tool about one axis
/// only (`world_from_tool` rotations `rots`): the axis is that of the
/// relative rotations `tool_i_from_tool_j`, so it is written in the tool
/// frame (in the world it turns with the tool).
fn single_axis_note(camera: &str, rots: &[nalgebra::UnitQuaternion<f64>]) -> Option<String> {
    let (spread, axis) = rotation_axis_spread(rots);
    (rots.len() >= 2 && spread < 0.1).then(|| {
        format!(
            "{camera}: the tool rotates about one axis only between its views (about ({:.2}, {:.2}, {:.2}) in the tool frame): its pose along that axis is poorly constrained; add views rotated about another axis",
            axis.x, axis.y, axis.z
        )
    })
}

/// How far recorded joint angles may lie outside the URDF's limits (rad):
/// the encoders' zero offsets, which this calibration can solve, are of
/// this order.
pub const JOINT_LIMIT_TOLERANCE_RAD: f64 = 0.01;

/// Recorded angles: [`crate::kinematics::Chain::check_joints`] with the
/// limits widened by [`JOINT_LIMIT_TOLERANCE_RAD`] (angles that far out are
/// checked as if at the limit).
fn check_recorded_joints(rig: &Rig, q: &[f64]) -> Result<(), KinematicsError> {
    let (lo, hi, tol) = (
        rig.arm.lower_limits(),
        rig.arm.upper_limits(),
        JOINT_LIMIT_TOLERANCE_RAD,
    );
    let at_limits: Vec<f64> = q
        .iter()
        .zip(lo.iter().zip(hi))
        .map(|(&v, (&l, &h))| {
            if v >= l - tol && v <= h + tol {
                v.clamp(l, h)
            } else {
                v
            }
        })
        .chain(q.iter().skip(lo.len()).copied())
        .collect();
    rig.arm.check_joints(&at_limits)
}

/// Progress of [`calibrate_rig_with_progress`].
#[derive(Debug, Clone, PartialEq)]
pub enum RigProgress {
    /// Calibrating camera `index` of `count` on its own.
    Camera {
        /// Its name.
        name: String,
        /// Index.
        index: usize,
        /// Cameras.
        count: usize,
    },
    /// The joint problem: `pass` 1 is robust, 2 the final plain pass.
    Iteration {
        /// The kinematic model being fitted.
        model: KinematicModel,
        /// Pass.
        pass: u8,
        /// Trial step.
        iteration: u64,
        /// Cost after it (px^2).
        cost: f64,
    },
}

/// Calibrates the whole rig.
pub fn calibrate_rig(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
) -> Result<RigCalibration, CalibError> {
    calibrate_rig_with_progress(rig, data, opts, std::sync::Arc::new(|_| {}))
}

/// [`calibrate_rig`], reporting each stage and the joint problem's cost per
/// iteration to `progress` (called on the solving thread).
pub fn calibrate_rig_with_progress(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    progress: std::sync::Arc<dyn Fn(RigProgress) + Send + Sync>,
) -> Result<RigCalibration, CalibError> {
    let solved = solve_rig(rig, data, opts, &progress)?;
    Ok(solved.summarise(rig, data, opts))
}

/// Stages 1-4 of a rig calibration: what [`SolvedRig::summarise`] reports
/// and what cross-validation ([`super::model_select`]) refits.
pub(crate) struct SolvedRig {
    /// Per camera: its own calibration (stage 1), if it could be solved.
    pub intrinsic: Vec<Option<CameraCalibration>>,
    /// Per camera: notes of stages 1-2.
    pub notes: Vec<Vec<String>>,
    /// Notes on the kinematic model (parameters held as not separable).
    pub kinematics_notes: Vec<String>,
    /// The joint problem's fit.
    pub fit: Fit<KinematicProblem>,
    /// Where that fit started (closed-form hand-eye or nominal mountings,
    /// the cameras' own lenses): cross-validation's folds start here too.
    pub start: KinState,
}

/// Runs stages 1-4.
pub(crate) fn solve_rig(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    progress: &std::sync::Arc<dyn Fn(RigProgress) + Send + Sync>,
) -> Result<SolvedRig, CalibError> {
    opts.hold.check(rig)?;
    if opts.time_offsets && data.timing.is_none() {
        return Err(CalibError::NoTiming {
            rig: rig.name.clone(),
        });
    }
    check_inputs(rig, data)?;
    let (intrinsic, mut notes) = solve_cameras_alone(rig, data, opts, progress.as_ref());
    let starts = hand_eye_starts(rig, data, opts, &intrinsic, &mut notes);
    let time_solve = time_offset_unknowns(rig, data, opts, &intrinsic, &mut notes);
    let (mut problem, state) = build_problem(rig, data, opts, &intrinsic, &starts)?;
    if let Some(t) = &data.timing {
        problem = problem.with_timing(t.clone(), &time_solve);
    }
    let mut kinematics_notes = Vec::new();
    let problem = hold_inseparable_links(rig, problem, &state, &mut kinematics_notes);
    let start = state.clone();
    let fit = solve_jointly(rig, opts, problem, state, progress)?;
    Ok(SolvedRig {
        intrinsic,
        notes,
        kinematics_notes,
        fit,
        start,
    })
}

/// Link-length errors the views cannot tell apart from the other unknowns
/// ([`KinematicProblem::separable`] at the start) are held at the URDF's
/// lengths, with a note naming the joints.
fn hold_inseparable_links(
    rig: &Rig,
    problem: KinematicProblem,
    state: &KinState,
    notes: &mut Vec<String>,
) -> KinematicProblem {
    let links: Vec<(usize, usize)> = (0..rig.arm.dof())
        .filter_map(|k| problem.link_param_index(k).map(|i| (k, i)))
        .collect();
    if links.is_empty() {
        return problem;
    }
    let index: Vec<usize> = links.iter().map(|l| l.1).collect();
    let keep = problem.separable(state, &index);
    let mut u = problem.unknowns().clone();
    let mut held = Vec::new();
    for ((k, _), ok) in links.iter().zip(&keep) {
        if !ok {
            u.links[*k] = false;
            held.push(rig.arm.joint_names()[*k].as_str());
        }
    }
    if held.is_empty() {
        return problem;
    }
    notes.push(format!(
        "the link lengths before joint(s) {} cannot be told apart from the other unknowns on these views: held at the URDF's",
        held.join(", ")
    ));
    problem.with_unknowns(&u)
}

impl SolvedRig {
    /// Stage 5: the results per camera and target.
    pub fn summarise(&self, rig: &Rig, data: &RigData, opts: &RigOptions) -> RigCalibration {
        let mut cal = summarise(rig, data, opts, &self.intrinsic, &self.notes, &self.fit);
        cal.notes = self.kinematics_notes.clone();
        cal
    }
}

/// The data fits the rig: one entry per rig camera, and valid joint angles
/// for every frame a view comes from (the solve ties the views together
/// through them).
fn check_inputs(rig: &Rig, data: &RigData) -> Result<(), CalibError> {
    let nc = rig.cameras.len();
    if data.views.len() != nc || data.target_of_camera.len() != nc {
        return Err(CalibError::CameraCountMismatch {
            rig: rig.name.clone(),
            rig_cameras: nc,
            data_cameras: data.views.len(),
        });
    }
    for (c, views) in data.views.iter().enumerate() {
        for v in &views.views {
            let Some(q) = data.view_joints(c, v.frame) else {
                return Err(CalibError::MissingJoints {
                    frame: v.frame,
                    label: v.label.clone(),
                    camera: rig.cameras[c].name.clone(),
                });
            };
            check_recorded_joints(rig, &q).map_err(|source| CalibError::BadJoints {
                frame: v.frame,
                label: v.label.clone(),
                source: Box::new(source),
            })?;
        }
    }
    Ok(())
}

/// Stage 1: each camera alone (its lens and a board pose per view). A
/// camera that cannot be calibrated is `None`, with the reason in its notes.
fn solve_cameras_alone(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    progress: &(dyn Fn(RigProgress) + Send + Sync),
) -> (Vec<Option<CameraCalibration>>, Vec<Vec<String>>) {
    let nc = rig.cameras.len();
    let mut intrinsic: Vec<Option<CameraCalibration>> = Vec::with_capacity(nc);
    let mut notes: Vec<Vec<String>> = vec![Vec::new(); nc];
    for (c, rc) in rig.cameras.iter().enumerate() {
        progress(RigProgress::Camera {
            name: rc.name.clone(),
            index: c,
            count: nc,
        });
        let target = &rig.targets[data.target_of_camera[c]];
        let held = opts.hold.held_params(rc);
        let (lens, lens_choice) = match opts.lens {
            RigLens::Chosen(k) if held.is_empty() => {
                chosen_lens(rc, &target.board, &data.views[c], opts, k, &mut notes[c])
            }
            RigLens::Named(m) if held.is_empty() => (m, None),
            _ => (rc.model.lens, None),
        };
        let mut cam_opts = CalibOptions {
            lens,
            board_warp: opts.bow == RigBow::Solved,
            ..opts.camera.clone()
        };
        if let RigBow::Chosen(k) = opts.bow {
            let w =
                super::lens_select::choose_board_warp(&target.board, &data.views[c], &cam_opts, k);
            notes[c].push(format!("{}: {}", rc.name, w.why));
            cam_opts.board_warp = w.chosen;
        }
        // The CAD lens is the last resort when the data cannot keep the
        // distortion monotonic (see calibrate_camera).
        cam_opts.prior = (lens == rc.model.lens).then_some(rc.model);
        if !held.is_empty() {
            // Held parameters keep the rig's values: start from its lens.
            cam_opts.initial = Some(rc.model);
            cam_opts.fixed.extend(held);
        }
        match calibrate_camera(&target.board, &data.views[c], &cam_opts) {
            Ok(mut cal) => {
                cal.lens_choice = lens_choice;
                notes[c].extend(cal.warnings.iter().cloned());
                intrinsic.push(Some(cal));
            }
            Err(e) => {
                // First: the verdict's reason for an unsolved camera is its
                // first note.
                notes[c].insert(0, format!("not solved: {e}"));
                intrinsic.push(None);
            }
        }
    }
    (intrinsic, notes)
}

/// Camera `rc`'s lens model by k-fold held-out prediction on its own views
/// (the rig's model when no fold fits); the table goes to its notes.
fn chosen_lens(
    rc: &crate::rig::RigCamera,
    board: &crate::board::BoardSpec,
    views: &super::CameraViews,
    opts: &RigOptions,
    folds: usize,
    notes: &mut Vec<String>,
) -> (
    crate::camera::LensModel,
    Option<crate::bundle::LensChoiceRecord>,
) {
    let cam_opts = CalibOptions {
        lens: rc.model.lens,
        prior: Some(rc.model),
        ..opts.camera.clone()
    };
    match super::lens_select::choose_lens(
        board,
        views,
        &cam_opts,
        crate::camera::LensModel::ALL,
        folds,
    ) {
        Ok(choice) => {
            // The rig's model is the lab's stated lens: another model must
            // predict better by more than the margin to replace it (the
            // table's simpler-model rule alone traded fingertip-class
            // accuracy of the pose for fewer parameters on mild lenses).
            let best = choice
                .candidates
                .iter()
                .map(|m| m.kfold.median_rms_px)
                .fold(f64::INFINITY, f64::min);
            let rig_row = choice
                .candidates
                .iter()
                .find(|m| m.model == rc.model.lens.name());
            let keep_rig = rig_row.is_some_and(|r| {
                r.kfold.median_rms_px <= best * (1.0 + super::lens_select::SIMPLER_WITHIN)
            });
            let (chosen, why) = if keep_rig {
                (
                    rc.model.lens,
                    format!(
                        "the rig's {} kept: within {:.0} % of the best",
                        rc.model.lens,
                        100.0 * super::lens_select::SIMPLER_WITHIN
                    ),
                )
            } else {
                (choice.chosen, choice.why.clone())
            };
            let table: Vec<String> = choice
                .candidates
                .iter()
                .map(|m| format!("{} {:.4}", m.model, m.kfold.median_rms_px))
                .collect();
            notes.push(format!(
                "{}: lens model by held-out prediction (median px over {} folds: {}): {}",
                rc.name,
                choice.folds,
                table.join(", "),
                why
            ));
            let mut record = choice.record();
            (record.chosen, record.why) = (chosen, why);
            (chosen, Some(record))
        }
        Err(e) => {
            notes.push(format!(
                "{}: no lens model could be chosen ({e}): the rig's {} kept",
                rc.name, rc.model.lens
            ));
            (rc.model.lens, None)
        }
    }
}

/// `world_from_tool` at camera `c`'s view in frame `f`, if it has valid
/// joint angles.
fn view_pose(rig: &Rig, data: &RigData, c: usize, f: usize) -> Option<Iso3> {
    let q = data.view_joints(c, f)?;
    check_recorded_joints(rig, &q).ok()?;
    Some(rig.arm.forward(&q))
}

/// Per camera: whether its time offset is solved (time offsets asked for,
/// the camera calibrated, and the arm moving in one of its views; a
/// camera whose every view is still gets a note and keeps 0).
fn time_offset_unknowns(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    intrinsic: &[Option<CameraCalibration>],
    notes: &mut [Vec<String>],
) -> Vec<bool> {
    let Some(timing) = data.timing.as_ref().filter(|_| opts.time_offsets) else {
        return vec![false; rig.cameras.len()];
    };
    (0..rig.cameras.len())
        .map(|c| {
            if intrinsic[c].is_none() {
                return false;
            }
            let frames = data.views[c].views.iter().map(|v| v.frame);
            let moving = timing.max_speed(c, frames) > STILL_RAD_S;
            if !moving {
                notes[c].push(format!(
                    "{}: the arm stands still in every view of this camera: its time offset is not observable and is held at 0",
                    rig.cameras[c].name
                ));
            }
            moving
        })
        .collect()
}

/// Starting poses of the joint problem.
struct Starts {
    /// Per camera: `parent_from_cam`.
    cam: Vec<Iso3>,
    /// Per target: `mount_from_board`.
    target: Vec<Iso3>,
    /// Per target: whether any view says where it is (else it is held).
    target_seen: Vec<bool>,
}

/// Stage 2: starting poses. Per camera, a closed-form hand-eye solution
/// (eye-in-hand for hand cameras on the world board, eye-to-hand for
/// external cameras on the tool board), else the rig's nominal mounting;
/// the targets from what the views imply; external cameras without a
/// closed form from what their views of the tool board imply.
fn hand_eye_starts(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    intrinsic: &[Option<CameraCalibration>],
    notes: &mut [Vec<String>],
) -> Starts {
    let mut cam: Vec<Iso3> = rig.cameras.iter().map(|c| c.parent_from_cam).collect();
    let mut target_samples: Vec<Vec<Iso3>> = vec![Vec::new(); rig.targets.len()];
    let mut closed_form = vec![false; rig.cameras.len()];
    for (c, rc) in rig.cameras.iter().enumerate() {
        let Some(cal) = &intrinsic[c] else { continue };
        let t = data.target_of_camera[c];
        let (tq, cb) = robot_and_board_poses(rig, data, c, cal);
        if let Some(method) = opts.hand_eye
            && let Some((x, board)) = closed_form_start(rig, c, t, method, &tq, &cb, &mut notes[c])
        {
            cam[c] = x;
            target_samples[t].push(board);
            closed_form[c] = true;
            continue;
        }
        // Nominal start: the boards from what each view implies.
        if rc.kind == CameraKind::Hand {
            let mount = rig.targets[t].mount;
            for (p, cam_from_board) in tq.iter().zip(&cb) {
                let parent_from_board = rc.parent_from_cam * cam_from_board;
                target_samples[t].push(match mount {
                    Mount::World => p * parent_from_board,
                    Mount::Tool => parent_from_board,
                });
            }
        }
    }
    let target: Vec<Iso3> = rig
        .targets
        .iter()
        .zip(&target_samples)
        .map(|(t, s)| {
            if s.is_empty() {
                t.parent_from_board
            } else {
                mean_pose(s)
            }
        })
        .collect();
    for (c, rc) in rig.cameras.iter().enumerate() {
        if closed_form[c] || rc.kind != CameraKind::External {
            continue;
        }
        if let Some(cal) = &intrinsic[c]
            && let Some(p) = external_start(rig, data, c, cal, &target)
        {
            cam[c] = p;
        }
    }
    Starts {
        cam,
        target,
        target_seen: target_samples.iter().map(|s| !s.is_empty()).collect(),
    }
}

/// Camera `c`'s views that have both a board pose and valid joint angles:
/// `world_from_tool` and `cam_from_board` per view.
fn robot_and_board_poses(
    rig: &Rig,
    data: &RigData,
    c: usize,
    cal: &CameraCalibration,
) -> (Vec<Iso3>, Vec<Iso3>) {
    let mut tq = Vec::new();
    let mut cb = Vec::new();
    for (label, cam_from_board) in &cal.board_poses {
        let Some(view) = data.views[c].views.iter().find(|v| &v.label == label) else {
            continue;
        };
        if let Some(p) = view_pose(rig, data, c, view.frame) {
            tq.push(p);
            cb.push(*cam_from_board);
        }
    }
    (tq, cb)
}

/// The closed-form hand-eye start of camera `c` on target `t`:
/// `(parent_from_cam, mount_from_board)`, or `None` (with a note) when it
/// fails.
fn closed_form_start(
    rig: &Rig,
    c: usize,
    t: usize,
    method: HandEyeMethod,
    tq: &[Iso3],
    cb: &[Iso3],
    notes: &mut Vec<String>,
) -> Option<(Iso3, Iso3)> {
    let rc = &rig.cameras[c];
    let he = HandEyeOptions::default();
    let solved = match (rc.kind, rig.targets[t].mount) {
        (CameraKind::Hand, Mount::World) => solve_eye_in_hand(tq, cb, method, &he).map(|s| {
            let w = s.observability.warnings;
            (s.tool_from_cam, s.base_from_board, s.board_scatter, w)
        }),
        (CameraKind::External, Mount::Tool) => solve_eye_to_hand(tq, cb, method, &he).map(|s| {
            let w = s.observability.warnings;
            (s.base_from_cam, s.tool_from_board, s.board_scatter, w)
        }),
        _ => Err(HandEyeError::TooFewViews { got: 0 }),
    };
    match solved {
        Ok((x, board, scatter, warnings)) => {
            let (deg, m) = crate::geometry::pose_distance(&rc.parent_from_cam, &x);
            let nominal = nominal_board_scatter(rc.kind, tq, cb, &rc.parent_from_cam);
            if (deg > 10.0 || m > 0.02) && nominal.1 < scatter.position_rms_m {
                // Few or nearly parallel views can make the closed form
                // wander (seen: 320 mm off on a palm camera with 7 views);
                // the nominal mounting that explains the views better is
                // the safer start.
                notes.push(format!(
                    "{}: the closed-form hand-eye start ({deg:.1} deg and {:.0} mm from the nominal mounting) scatters the board by {:.1} mm across the views, the nominal mounting by {:.1} mm: starting from the nominal mounting",
                    rc.name,
                    m * 1e3,
                    scatter.position_rms_m * 1e3,
                    nominal.1 * 1e3
                ));
                return Some((rc.parent_from_cam, nominal.0));
            }
            if deg > 10.0 || m > 0.02 {
                notes.push(format!(
                    "{}: the hand-eye start is {deg:.1} deg and {:.0} mm from the nominal mounting",
                    rc.name,
                    m * 1e3
                ));
            }
            notes.extend(warnings.into_iter().map(|w| format!("{}: {w}", rc.name)));
            Some((x, board))
        }
        Err(e) => {
            notes.push(format!(
                "{}: closed-form hand-eye failed ({e}); starting from the nominal mounting",
                rc.name
            ));
            None
        }
    }
}

/// The board's pose in its mount frame implied by the mounting `x`
/// (`parent_from_cam`) averaged over the views, and its position scatter
/// across the views (m).
fn nominal_board_scatter(kind: CameraKind, tq: &[Iso3], cb: &[Iso3], x: &Iso3) -> (Iso3, f64) {
    let robot: Vec<Iso3> = match kind {
        CameraKind::Hand => tq.to_vec(),
        CameraKind::External => tq.iter().map(Iso3::inverse).collect(),
    };
    let (board, scatter) = super::handeye::board_in_robot_frame(&robot, cb, x);
    (board, scatter.position_rms_m)
}

/// `world_from_cam` of external camera `c` without a closed form: the mean
/// of what its views imply given the targets' starts.
fn external_start(
    rig: &Rig,
    data: &RigData,
    c: usize,
    cal: &CameraCalibration,
    target_init: &[Iso3],
) -> Option<Iso3> {
    let t = data.target_of_camera[c];
    let mut samples = Vec::new();
    for (label, cam_from_board) in &cal.board_poses {
        let Some(view) = data.views[c].views.iter().find(|v| &v.label == label) else {
            continue;
        };
        let Some(tq) = view_pose(rig, data, c, view.frame) else {
            continue;
        };
        let world_from_board = match rig.targets[t].mount {
            Mount::Tool => tq * target_init[t],
            Mount::World => target_init[t],
        };
        samples.push(world_from_board * cam_from_board.inverse());
    }
    (!samples.is_empty()).then(|| mean_pose(&samples))
}

/// Stage 3: the joint problem over the solved cameras' observations, and
/// its starting state.
fn build_problem(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    intrinsic: &[Option<CameraCalibration>],
    starts: &Starts,
) -> Result<(KinematicProblem, KinState), CalibError> {
    let obs = joint_observations(rig, data, intrinsic, opts.camera.corner_weights);
    if obs.is_empty() {
        return Err(CalibError::NothingToSolve {
            rig: rig.name.clone(),
        });
    }
    let models: Vec<CameraModel> = rig
        .cameras
        .iter()
        .zip(intrinsic)
        .map(|(rc, cal)| cal.as_ref().map_or(rc.model, |c| c.model))
        .collect();
    let unknowns = KinUnknowns {
        lens: lens_unknowns(rig, opts, intrinsic),
        pose: intrinsic.iter().map(|c| c.is_some()).collect(),
        board: starts.target_seen.clone(),
        // The first joint's offset is a rotation of the world-fixed board
        // and cameras about its axis, the last joint's a constant rotation
        // of the tool frame that the hand cameras' and the tool board's
        // poses absorb: neither is observable, both are held at zero.
        joint_offsets: (0..rig.arm.dof())
            .map(|k| opts.kinematics.solves_joint_offsets() && k > 0 && k + 1 < rig.arm.dof())
            .collect(),
        links: (0..rig.arm.dof())
            .map(|k| opts.kinematics.solves_link_lengths() && k > 0)
            .collect(),
    };
    let boards = rig
        .targets
        .iter()
        .map(|t| (t.board.corners(), t.mount))
        .collect();
    let joints: Vec<Vec<f64>> = data
        .joints
        .iter()
        .map(|q| q.clone().unwrap_or_else(|| vec![0.0; rig.arm.dof()]))
        .collect();
    // Each board's bow, where the cameras that saw it solved one: started
    // from the mean of theirs, solved jointly.
    let warps = board_warp_starts(rig, data, intrinsic);
    let problem = KinematicProblem::new(
        rig.arm.clone(),
        joints,
        rig.cameras.iter().map(|c| c.kind).collect(),
        boards,
        obs,
        &models,
        &unknowns,
    )
    .with_board_warps(&warps.iter().map(Option::is_some).collect::<Vec<_>>());
    let state = KinState {
        board_warps: warps.iter().map(|w| w.unwrap_or([0.0; 2])).collect(),
        cameras: models,
        cam_from_parent: starts.cam.iter().map(|p| p.inverse()).collect(),
        mount_from_board: starts.target.clone(),
        joint_offsets: vec![0.0; rig.arm.dof()],
        link_errors: vec![0.0; rig.arm.dof()],
        time_offsets: vec![0.0; rig.cameras.len()],
    };
    Ok((problem, state))
}

/// Per rig target: the mean bow of the stage-1 fits of the cameras that saw
/// it and solved one (`None`: flat, not solved).
fn board_warp_starts(
    rig: &Rig,
    data: &RigData,
    intrinsic: &[Option<CameraCalibration>],
) -> Vec<Option<[f64; 2]>> {
    (0..rig.targets.len())
        .map(|t| {
            let w: Vec<[f64; 2]> = intrinsic
                .iter()
                .enumerate()
                .filter(|(c, _)| data.target_of_camera[*c] == t)
                .filter_map(|(_, cal)| cal.as_ref()?.board_warp.map(|w| w.sag_m))
                .collect();
            (!w.is_empty()).then(|| {
                let n = w.len() as f64;
                [
                    w.iter().map(|v| v[0]).sum::<f64>() / n,
                    w.iter().map(|v| v[1]).sum::<f64>() / n,
                ]
            })
        })
        .collect()
}

/// The finite corners of the solved cameras' views that have joint angles,
/// weighed per camera by `weights`.
fn joint_observations(
    rig: &Rig,
    data: &RigData,
    intrinsic: &[Option<CameraCalibration>],
    weights: crate::calibrate::CornerWeights,
) -> Vec<KinObservation> {
    let mut obs = Vec::new();
    for (c, cal) in intrinsic.iter().enumerate() {
        if cal.is_none() {
            continue;
        }
        let weigher = weights.weigher(&data.views[c].views);
        for v in &data.views[c].views {
            if view_pose(rig, data, c, v.frame).is_none() {
                continue;
            }
            for &(id, px, w) in &v.corners {
                if !px.x.is_finite() || !px.y.is_finite() {
                    continue;
                }
                obs.push(KinObservation {
                    camera: c,
                    frame: v.frame,
                    board: data.target_of_camera[c],
                    corner: id,
                    pixel: px,
                    weight: weigher.weight(w),
                });
            }
        }
    }
    obs
}

/// The free lens parameters per camera: what each camera's own fit freed
/// (terms held there to keep the distortion monotonic stay held, and a
/// lens that needed the prior keeps its distortion); none when the lenses
/// are not refined.
fn lens_unknowns(
    rig: &Rig,
    opts: &RigOptions,
    intrinsic: &[Option<CameraCalibration>],
) -> Vec<[bool; MAX_PARAMS]> {
    rig.cameras
        .iter()
        .zip(intrinsic)
        .map(|(_, cal)| match cal {
            Some(cal) if opts.refine_intrinsics => {
                let lens = cal.model.lens;
                let mut fixed = cal.fixed.clone();
                if cal.used_prior {
                    fixed.extend(lens.distortion_names().iter().map(|n| n.to_string()));
                }
                free_mask(lens, &fixed)
            }
            _ => [false; MAX_PARAMS],
        })
        .collect()
}

/// Stage 4: the robust two-pass fit of the joint problem (outliers beyond
/// `outlier_sigma` robust sigmas of their own camera), reporting every
/// iteration.
fn solve_jointly(
    rig: &Rig,
    opts: &RigOptions,
    problem: KinematicProblem,
    state: KinState,
    progress: &std::sync::Arc<dyn Fn(RigProgress) + Send + Sync>,
) -> Result<Fit<KinematicProblem>, CalibError> {
    let observer = |pass: u8| -> IterationObserver {
        let p = progress.clone();
        let model = opts.kinematics;
        Box::new(move |iteration, cost| {
            p(RigProgress::Iteration {
                model,
                pass,
                iteration,
                cost,
            })
        })
    };
    robust_fit(
        problem,
        state,
        &opts.camera,
        &format!("rig {}", rig.name),
        Some(&observer),
    )
}

/// Stage 5: the results per camera and target.
fn summarise(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    intrinsic: &[Option<CameraCalibration>],
    notes: &[Vec<String>],
    fit: &Fit<KinematicProblem>,
) -> RigCalibration {
    let nc = rig.cameras.len();
    let problem = &fit.problem;
    let mut norms: Vec<Vec<f64>> = vec![Vec::new(); nc];
    let mut views: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); nc];
    for (o, a) in problem.observations.iter().zip(&problem.active) {
        if !*a {
            continue;
        }
        if let Some(p) = problem.predict(&fit.state, o) {
            norms[o.camera].push((p - o.pixel).norm());
            views[o.camera].insert(o.frame);
        }
    }
    let mut cameras = Vec::with_capacity(nc);
    let mut all_sq = 0.0;
    let mut all_n = 0usize;
    for c in 0..nc {
        let mut n = norms[c].clone();
        n.sort_by(f64::total_cmp);
        all_sq += n.iter().map(|n| n * n).sum::<f64>();
        all_n += n.len();
        let seen = CameraSeen {
            norms: &n,
            views: &views[c],
        };
        let cal = intrinsic[c].as_ref();
        let mut r = camera_result(rig, data, c, cal, &notes[c], fit, &seen);
        r.per_view = per_view_residuals(data, c, fit);
        r.rejected = fit
            .rejected
            .iter()
            .filter(|(i, _)| problem.observations[*i].camera == c)
            .count();
        if let Some(w) = noise_floor_warning(&r, opts.kinematics) {
            r.notes.push(w);
        }
        if opts.time_offsets && r.status == CameraStatus::Ok {
            r.time_offset_s = Some(fit.state.time_offsets.get(c).copied().unwrap_or(0.0));
            r.time_offset_std_s = problem
                .time_offset_param_index(c)
                .map(|i| fit.covariance[(i, i)].max(0.0).sqrt());
        }
        cameras.push(r);
    }
    let targets = (0..rig.targets.len())
        .map(|b| {
            problem
                .board_param_index(b)
                .map(|_| fit.state.mount_from_board[b])
        })
        .collect();
    let board_warps = (0..rig.targets.len())
        .map(|b| {
            let i0 = problem.warp_param_index(b)?;
            let sd = |k: usize| fit.covariance[(i0 + k, i0 + k)].max(0.0).sqrt();
            Some(crate::bundle::BoardWarp {
                sag_m: fit.state.board_warps[b],
                std_m: [sd(0), sd(1)],
            })
        })
        .collect();
    RigCalibration {
        cameras,
        targets,
        board_warps,
        joint_offsets: opts
            .kinematics
            .solves_joint_offsets()
            .then(|| fit.state.joint_offsets.clone()),
        link_errors: opts
            .kinematics
            .solves_link_lengths()
            .then(|| fit.state.link_errors.clone()),
        notes: Vec::new(),
        rejected: fit.rejected.len(),
        iterations: fit.iterations,
        final_cost: fit.final_cost,
        // Both passes: the robust one from the start, then the plain one.
        cost_history: fit
            .robust_history
            .iter()
            .chain(&fit.cost_history)
            .copied()
            .collect(),
        rms_px: (all_sq / all_n.max(1) as f64).sqrt(),
    }
}

/// Camera `c`'s inlier residuals in the joint problem, per view.
fn per_view_residuals(data: &RigData, c: usize, fit: &Fit<KinematicProblem>) -> Vec<ViewResidual> {
    let p = &fit.problem;
    let mut by_frame: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for (o, a) in p.observations.iter().zip(&p.active) {
        if *a
            && o.camera == c
            && let Some(uv) = p.predict(&fit.state, o)
        {
            by_frame
                .entry(o.frame)
                .or_default()
                .push((uv - o.pixel).norm());
        }
    }
    by_frame
        .into_iter()
        .map(|(frame, n)| ViewResidual {
            view: data.views[c]
                .views
                .iter()
                .find(|v| v.frame == frame)
                .map_or_else(|| format!("frame {frame}"), |v| v.label.clone()),
            frame,
            rms_px: (n.iter().map(|e| e * e).sum::<f64>() / n.len() as f64).sqrt(),
            max_px: n.iter().copied().fold(0.0, f64::max),
            points: n.len(),
        })
        .collect()
}

/// The joint solve leaves a camera's residual this many times the one its
/// own fit (free board poses) reaches: the kinematics does not explain
/// its views.
pub const NOISE_FLOOR_RATIO: f64 = 3.0;

/// A warning, with the figures, when the kinematic model leaves a solved
/// camera's residual far above its corner noise (its own fit's RMS).
fn noise_floor_warning(r: &RigCameraResult, model: KinematicModel) -> Option<String> {
    let own = r.intrinsic.as_ref()?.stats.rms_px;
    let rms = r.stats.rms_px;
    (r.status == CameraStatus::Ok && rms > NOISE_FLOOR_RATIO * own && rms - own > 0.2).then(|| {
        format!(
            "{}: the `{model}` kinematic model leaves {rms:.2} px RMS, {:.0}x the {own:.2} px of the camera's own fit with free board poses: the arm's kinematics does not explain these views (another kinematic model, the URDF, or the joint angles' timing)",
            r.name,
            rms / own.max(1e-9)
        )
    })
}

/// What the joint solve saw of one camera: its inliers' residual norms
/// (sorted, px) and the frames they come from.
struct CameraSeen<'a> {
    norms: &'a [f64],
    views: &'a BTreeSet<usize>,
}

/// One camera's outcome of the joint solve (`cal`: its own calibration,
/// `None` if it could not be solved and keeps its nominal values).
fn camera_result(
    rig: &Rig,
    data: &RigData,
    c: usize,
    cal: Option<&CameraCalibration>,
    notes: &[String],
    fit: &Fit<KinematicProblem>,
    seen: &CameraSeen<'_>,
) -> RigCameraResult {
    let rc = &rig.cameras[c];
    let stats = ResidualStats::from_norms(seen.norms, seen.views.len());
    // A joint solve that drives a lens out of its valid range (seen: fx < 0
    // for palm_left on a 30-frame session) leaves the camera unsolved with
    // its nominal values: an invalid lens is never exported.
    let invalid = cal.and(fit.state.cameras[c].validate().err());
    let solved = cal.is_some() && invalid.is_none();
    let mut notes = notes.to_vec();
    if let Some(e) = invalid {
        notes.insert(
            0,
            format!("not solved: the joint solve left an invalid lens ({e}); nominal values kept"),
        );
    }
    let uncertainty = solved.then(|| camera_uncertainty(fit, c, &fit.state.cameras[c], cal));
    if solved {
        notes.extend(joint_solve_warnings(
            rig,
            data,
            c,
            fit,
            seen.views,
            uncertainty.as_ref(),
        ));
    }
    RigCameraResult {
        name: rc.name.clone(),
        status: if solved {
            CameraStatus::Ok
        } else {
            CameraStatus::Unsolved
        },
        model: if solved {
            fit.state.cameras[c]
        } else {
            rc.model
        },
        parent_from_cam: if solved {
            fit.state.cam_from_parent[c].inverse()
        } else {
            rc.parent_from_cam
        },
        stats,
        per_view: Vec::new(),
        rejected: 0,
        uncertainty,
        notes,
        intrinsic: cal.cloned(),
        time_offset_s: None,
        time_offset_std_s: None,
    }
}

/// Camera `c`'s uncertainty from the joint solve, in the parent frame
/// ([`Uncertainty::from_solver`]). Lens parameters the joint solve held
/// keep the covariance of the camera's own calibration (`cal`), taken as
/// uncorrelated with the joint solve's parameters.
fn camera_uncertainty(
    fit: &Fit<KinematicProblem>,
    c: usize,
    model: &CameraModel,
    cal: Option<&CameraCalibration>,
) -> Uncertainty {
    // Source of each row: the joint covariance's index, or the own
    // calibration's parameter index.
    enum Row {
        Joint(usize),
        Own(usize),
    }
    let mut rows: Vec<Row> = Vec::new();
    let pose = fit.problem.pose_param_index(c);
    if let Some(i0) = pose {
        rows.extend((i0..i0 + 6).map(Row::Joint));
    }
    let mut lens = Vec::new();
    for (k, pname) in model.lens.param_names().iter().enumerate() {
        let row = match (fit.problem.lens_param_index(c, k), cal) {
            (Some(i), _) => Row::Joint(i),
            (None, Some(cal)) if cal.covariance.get((k, k)).is_some_and(|v| *v > 0.0) => {
                Row::Own(k)
            }
            _ => continue,
        };
        lens.push((*pname, rows.len()));
        rows.push(row);
    }
    let own = cal.map(|cal| &cal.covariance);
    let m = nalgebra::DMatrix::from_fn(rows.len(), rows.len(), |i, j| match (&rows[i], &rows[j]) {
        (Row::Joint(a), Row::Joint(b)) => fit.covariance[(*a, *b)],
        (Row::Own(a), Row::Own(b)) => own.map_or(0.0, |m| m[(*a, *b)]),
        _ => 0.0,
    });
    let at = SolverIndices {
        pose: pose.map(|_| 0),
        lens,
    };
    Uncertainty::from_solver(&m, &at, &fit.state.cam_from_parent[c])
}

/// Warnings about a solved camera after the joint solve: a folding
/// distortion, and (hand cameras) a pose the views do not pin down.
fn joint_solve_warnings(
    rig: &Rig,
    data: &RigData,
    c: usize,
    fit: &Fit<KinematicProblem>,
    views: &BTreeSet<usize>,
    uncertainty: Option<&Uncertainty>,
) -> Vec<String> {
    let rc = &rig.cameras[c];
    let mut out = Vec::new();
    if let Err(e) = fit.state.cameras[c].radial_distortion_is_monotonic() {
        out.push(format!(
            "{}: after the joint solve the distortion folds inside the image ({e}); trust it only where corners were seen",
            rc.name
        ));
    }
    if rc.kind != CameraKind::Hand {
        return out;
    }
    // Observability of the pose: the tool's rotations between views.
    let rots: Vec<_> = views
        .iter()
        .filter_map(|&f| view_pose(rig, data, c, f).map(|t| t.rotation))
        .collect();
    out.extend(single_axis_note(&rc.name, &rots));
    let worst_t = uncertainty
        .and_then(Uncertainty::pose_std)
        .map_or(0.0, |p| p.max_translation_mm());
    if worst_t > 2.0 {
        out.push(format!(
            "{}: its position is uncertain to {worst_t:.1} mm (1 sigma): add views from more arm poses",
            rc.name
        ));
    }
    out
}

impl RigCalibration {
    /// The calibration bundle for `rig` (nominal values kept, and marked
    /// `unsolved`, for cameras that could not be solved).
    pub fn to_bundle(&self, rig: &Rig, capture_set: &str, method: &str) -> Bundle {
        let mut b = Bundle::nominal(rig);
        for (bc, r) in b.cameras.iter_mut().zip(&self.cameras) {
            bc.lens = r.model.to_record();
            bc.parent_from_cam = PoseRecord::from_iso(&r.parent_from_cam);
            bc.status = r.status.clone();
            bc.notes = r.notes.clone();
            bc.residuals = (r.stats.points > 0).then_some(r.stats);
            bc.uncertainty = r.uncertainty.clone().map(|mut u| {
                u.time_offset_s = r.time_offset_std_s;
                u
            });
            bc.time_offset_s = r.time_offset_s;
            // The table of the lens written: an unsolved camera keeps the
            // rig's lens, not the one its views chose.
            bc.lens_choice = r
                .intrinsic
                .as_ref()
                .and_then(|c| c.lens_choice.clone())
                .filter(|ch| ch.chosen == r.model.lens);
        }
        // Only the targets this calibration solved: a nominal pose in the
        // bundle would read as a calibrated one.
        let solved: Vec<bool> = self.targets.iter().map(Option::is_some).collect();
        for ((bt, t), w) in b
            .targets
            .iter_mut()
            .zip(&self.targets)
            .zip(&self.board_warps)
        {
            if let Some(p) = t {
                bt.parent_from_board = PoseRecord::from_iso(p);
            }
            bt.board_warp = *w;
        }
        let mut k = 0;
        b.targets.retain(|_| {
            k += 1;
            solved[k - 1]
        });
        b.joint_offsets = self.joint_offsets.clone();
        b.link_length_errors_m = self.link_errors.clone();
        b.refresh_stereo(rig);
        b.provenance.capture_set = Some(capture_set.to_string());
        b.provenance.method = method.to_string();
        b.provenance.solver =
            Some("Levenberg-Marquardt (argmin Solver), kinematic bundle adjustment".into());
        b.provenance.iterations = Some(u32::try_from(self.iterations).unwrap_or(u32::MAX));
        b.provenance.final_cost = Some(self.final_cost);
        b
    }
}

#[cfg(test)]
mod tests {
    use super::single_axis_note;
    use nalgebra::{UnitQuaternion, Vector3};

    /// Views that turn the tool about its own z only, with the tool tilted
    /// in the world: the note names the axis in the tool frame, (0, 0, 1),
    /// not the world's (where the axis is the tilted one).
    #[test]
    fn the_single_axis_note_names_the_axis_in_the_tool_frame() {
        let world_from_tilt = UnitQuaternion::from_euler_angles(0.9, -0.4, 0.3);
        let rots: Vec<_> = [0.0, 0.3, 0.7, 1.1]
            .iter()
            .map(|&a| world_from_tilt * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a))
            .collect();
        let note = single_axis_note("left_tip", &rots).expect("one axis: a note");
        assert!(note.contains("in the tool frame"), "{note}");
        let tool_z = [
            "(0.00, 0.00, 1.00)",
            "(-0.00, -0.00, -1.00)",
            "(0.00, 0.00, -1.00)",
        ];
        assert!(tool_z.iter().any(|z| note.contains(z)), "{note}");
        let spread: Vec<_> = rots
            .iter()
            .zip([0.0, 0.6, -0.5, 0.9])
            .map(|(r, b)| *r * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), b))
            .collect();
        assert_eq!(single_axis_note("left_tip", &spread), None);
    }
}
