//! Intrinsic and stereo calibration by nonlinear least squares.
//!
//! Problem setup ([`problem`]), closed-form starting points ([`init`]) and
//! diagnostics ([`diagnostics`]) are separate, as in mrcal; the solver is
//! [`crate::calibrate::solver`]. One camera: Zhang's closed form (or a focal sweep for
//! fisheye lenses), then Levenberg-Marquardt over intrinsics, distortion and
//! every view's board pose with a robust loss; corners beyond
//! [`CalibOptions::outlier_sigma`] robust standard deviations are rejected
//! and reported, and a final plain least-squares pass gives the covariance
//! `sigma^2 (J'J)^-1` from which the standard deviations come. A stereo
//! pair: one joint problem over both cameras and their relative pose.

pub mod diagnostics;
pub mod handeye;
pub mod init;
pub mod kinematic;
pub mod pnp;
pub mod problem;
pub mod rig_solve;
pub mod solver;

use std::collections::BTreeMap;

use nalgebra::{DMatrix, Vector2};
use serde::Serialize;

use crate::board::BoardSpec;
use crate::bundle::ResidualStats;
use crate::camera::{CameraError, CameraModel, LensModel, MAX_PARAMS};
use crate::geometry::{Iso3, Vec3, so3_log};
use crate::calibrate::solver::{LmOptions, Loss, SolverError, normal_equations, solve};

use self::init::ViewPoints;
use self::problem::{Observation, RigProblem, RigState};

/// Corners seen in one view (one image).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewCorners {
    /// Frame id shared by the cameras that saw the board at the same time
    /// (stereo pairs are matched on it).
    pub frame: usize,
    /// What to call the view in messages (the image path).
    pub label: String,
    /// Image size `(width, height)` the corners were found in.
    pub image_size: (u32, u32),
    /// `(corner id, pixel, weight)`.
    pub corners: Vec<(usize, Vector2<f64>, f64)>,
}

/// One camera's views.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraViews {
    /// Camera name.
    pub name: String,
    /// Its views.
    pub views: Vec<ViewCorners>,
}

/// What to solve and how.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibOptions {
    /// Lens model to fit.
    pub lens: LensModel,
    /// Lens parameters held at their initial value, by name (`k3`, ...).
    pub fixed: Vec<String>,
    /// Robust loss of the first pass.
    pub loss: Loss,
    /// Corners whose residual exceeds this many robust standard deviations
    /// (per axis) are rejected.
    pub outlier_sigma: f64,
    /// Views needed, at least.
    pub min_views: usize,
    /// Corners a view needs to be used.
    pub min_corners: usize,
    /// Solver iteration budget per pass.
    pub max_iterations: u64,
    /// Fail when the fitted radial distortion folds inside the image (a
    /// model that maps two rays to one pixel). Off only to study a fit.
    pub require_monotonic: bool,
    /// Start from this lens instead of the closed-form start (e.g. a
    /// factory calibration; with every parameter in `fixed` it is held and
    /// only the board poses are fitted).
    pub initial: Option<CameraModel>,
    /// A nominal lens (the rig's CAD value) to fall back on when the data
    /// cannot keep the distortion monotonic: the last resort of
    /// [`calibrate_camera`] is a fit whose distortion coefficients carry a
    /// Gaussian prior around these values (sigma [`PRIOR_SIGMA`]).
    pub prior: Option<CameraModel>,
}

/// Standard deviation of the distortion prior (dimensionless
/// coefficients).
pub const PRIOR_SIGMA: f64 = 0.02;

impl Default for CalibOptions {
    fn default() -> Self {
        Self {
            lens: LensModel::BrownConrady,
            fixed: Vec::new(),
            loss: Loss::Huber { delta: 1.0 },
            outlier_sigma: 5.0,
            min_views: 3,
            min_corners: 6,
            max_iterations: 300,
            require_monotonic: true,
            initial: None,
            prior: None,
        }
    }
}

/// Why a calibration failed.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// Not enough usable views.
    #[error("camera {camera}: {usable} usable views, need at least {needed}{}", reasons_suffix(.reasons))]
    TooFewViews {
        /// Camera.
        camera: String,
        /// Usable views.
        usable: usize,
        /// Needed.
        needed: usize,
        /// Why the others were not usable.
        reasons: Vec<String>,
    },
    /// Views of one camera come from images of different sizes.
    #[error("camera {camera}: view {view} is {got:?} px but earlier views are {expected:?} px")]
    ImageSize {
        /// Camera.
        camera: String,
        /// The odd view.
        view: String,
        /// Its size.
        got: (u32, u32),
        /// The size of the first view.
        expected: (u32, u32),
    },
    /// A corner id the board does not have (the wrong board size).
    #[error(
        "camera {camera}: view {view} has corner id {id} but the board ({board}) has {count} corners: wrong board size?"
    )]
    WrongBoard {
        /// Camera.
        camera: String,
        /// View.
        view: String,
        /// Offending id.
        id: usize,
        /// Board description.
        board: String,
        /// Corners on the board.
        count: usize,
    },
    /// No starting point was found.
    #[error("camera {camera}: no initial estimate: {why}")]
    Initialisation {
        /// Camera.
        camera: String,
        /// Why.
        why: String,
    },
    /// The solver failed.
    #[error("camera {camera}: {source}")]
    Solver {
        /// Camera(s).
        camera: String,
        /// Cause.
        source: SolverError,
    },
    /// The fitted distortion is not monotonic over the image.
    #[error(
        "camera {camera}: the fitted distortion is not usable: {source}; more views near the image corners, or a model with fewer coefficients, may fix it"
    )]
    NonMonotonic {
        /// Camera.
        camera: String,
        /// Cause.
        source: CameraError,
    },
    /// Two cameras never saw the board in the same frame.
    #[error(
        "cameras {left} and {right} never see the board in the same frame: their relative pose is not observable"
    )]
    NoOverlap {
        /// Left camera.
        left: String,
        /// Right camera.
        right: String,
    },
    /// The two cameras' views disagree about a fact they share.
    #[error("{0}")]
    Invalid(String),
}

fn reasons_suffix(r: &[String]) -> String {
    if r.is_empty() {
        String::new()
    } else {
        format!(" ({})", r.join("; "))
    }
}

/// Residuals of one view.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ViewResidual {
    /// View label (image).
    pub view: String,
    /// Frame id.
    pub frame: usize,
    /// RMS, px.
    pub rms_px: f64,
    /// Largest, px.
    pub max_px: f64,
    /// Corners used.
    pub points: usize,
}

/// A corner left out of the fit.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RejectedCorner {
    /// View label.
    pub view: String,
    /// Corner id.
    pub corner: usize,
    /// Its residual when rejected, px.
    pub residual_px: f64,
}

/// One corner's residual at the solution (for reports and pictures).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct CornerResidual {
    /// Index into the camera's views.
    pub view: usize,
    /// Corner id.
    pub corner: usize,
    /// Observed pixel.
    pub observed: [f64; 2],
    /// `predicted - observed`, px.
    pub residual: [f64; 2],
    /// Whether it was used (false: rejected outlier).
    pub inlier: bool,
}

/// A calibrated camera.
#[derive(Debug, Clone)]
pub struct CameraCalibration {
    /// Camera name.
    pub name: String,
    /// The fitted model.
    pub model: CameraModel,
    /// Residual statistics over the inliers.
    pub stats: ResidualStats,
    /// Per-view residuals (views in input order, unusable ones left out).
    pub per_view: Vec<ViewResidual>,
    /// Every corner's residual.
    pub corners: Vec<CornerResidual>,
    /// `cam_from_board` per used view (label, pose).
    pub board_poses: Vec<(String, Iso3)>,
    /// Standard deviations of the lens parameters, by name.
    pub std: BTreeMap<String, f64>,
    /// Covariance of the lens parameters (free ones, in `param_names`
    /// order; held ones have zero rows).
    pub covariance: DMatrix<f64>,
    /// Rejected corners.
    pub rejected: Vec<RejectedCorner>,
    /// Views that could not be used, and why.
    pub skipped: Vec<String>,
    /// Warnings about poorly observed parameters.
    pub warnings: Vec<String>,
    /// Lens parameters held at their start (by name), including those
    /// held automatically to keep the distortion monotonic.
    pub fixed: Vec<String>,
    /// Whether the distortion leans on the nominal lens (the prior).
    pub used_prior: bool,
    /// Solver iterations (all passes).
    pub iterations: u64,
    /// Final cost (`1/2 sum |r|^2`, px^2).
    pub final_cost: f64,
    /// Cost per accepted step of the final pass.
    pub cost_history: Vec<f64>,
}

/// A calibrated stereo pair.
#[derive(Debug, Clone)]
pub struct StereoCalibration {
    /// The left camera (as solved jointly, or held).
    pub left: CameraCalibration,
    /// The right camera.
    pub right: CameraCalibration,
    /// `T_left_right`.
    pub left_from_right: Iso3,
    /// Standard deviations of the relative pose: rotation (deg) and
    /// translation (mm) per axis, in the right camera's perturbation.
    pub pose_std: BTreeMap<String, f64>,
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

fn free_mask(lens: LensModel, fixed: &[String]) -> [bool; MAX_PARAMS] {
    let mut m = [false; MAX_PARAMS];
    for (k, name) in lens.param_names().iter().enumerate() {
        m[k] = !fixed.iter().any(|f| f == name);
    }
    m
}

/// Checks a camera's views and keeps the usable ones.
fn usable_views<'a>(
    board: &BoardSpec,
    cam: &'a CameraViews,
    opts: &CalibOptions,
) -> Result<(Vec<&'a ViewCorners>, Vec<String>), CalibError> {
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    let mut size: Option<(u32, u32)> = None;
    let n = board.num_corners();
    for v in &cam.views {
        if let Some(s) = size
            && s != v.image_size
        {
            return Err(CalibError::ImageSize {
                camera: cam.name.clone(),
                view: v.label.clone(),
                got: v.image_size,
                expected: s,
            });
        }
        size = Some(v.image_size);
        if let Some(&(id, _, _)) = v.corners.iter().find(|(id, _, _)| *id >= n) {
            return Err(CalibError::WrongBoard {
                camera: cam.name.clone(),
                view: v.label.clone(),
                id,
                board: board.describe(),
                count: n,
            });
        }
        if let Some(&(id, _, _)) = v
            .corners
            .iter()
            .find(|(_, p, w)| !p.x.is_finite() || !p.y.is_finite() || !w.is_finite() || *w <= 0.0)
        {
            skipped.push(format!("{}: corner {id} is not finite", v.label));
            continue;
        }
        if v.corners.len() < opts.min_corners {
            skipped.push(format!(
                "{}: {} corners (need {})",
                v.label,
                v.corners.len(),
                opts.min_corners
            ));
            continue;
        }
        out.push(v);
    }
    if out.len() < opts.min_views {
        return Err(CalibError::TooFewViews {
            camera: cam.name.clone(),
            usable: out.len(),
            needed: opts.min_views,
            reasons: skipped,
        });
    }
    Ok((out, skipped))
}

/// Calibrates one camera from its views of `board`.
///
/// When the fit folds inside the image (the radial polynomial turns back
/// where no corners constrain it) and `require_monotonic` is set, it is
/// repeated from the nominal lens (`prior`, if given), then with the
/// highest radial coefficients (`k3`, then `k2` for Brown-Conrady; `k4`,
/// then `k3` for Kannala-Brandt) held at zero in turn, then with a prior
/// around the nominal coefficients; the warning says which. Only if all
/// fail is it an error.
pub fn calibrate_camera(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
) -> Result<CameraCalibration, CalibError> {
    let plain = CalibOptions {
        prior: None,
        ..opts.clone()
    };
    let first = calibrate_camera_once(board, cam, &plain);
    let Err(CalibError::NonMonotonic { .. }) = &first else {
        return first;
    };
    // A fold is often a wrong basin: start again from the nominal lens.
    if let Some(nominal) = opts.prior
        && nominal.lens == opts.lens
        && opts.initial.is_none()
        && let Ok(mut cal) = calibrate_camera_once(
            board,
            cam,
            &CalibOptions {
                initial: Some(nominal),
                ..plain.clone()
            },
        )
    {
        cal.warnings.push(format!(
            "{}: the closed-form start led to a folding distortion; started again from the nominal lens",
            cam.name
        ));
        return Ok(cal);
    }
    let order: &[&str] = match opts.lens {
        LensModel::BrownConrady => &["k3", "k2"],
        LensModel::KannalaBrandt => &["k4", "k3"],
    };
    let mut reduced = plain.clone();
    for name in order {
        if reduced.fixed.iter().any(|f| f == name) {
            continue;
        }
        reduced.fixed.push(name.to_string());
        if let Ok(mut cal) = calibrate_camera_once(board, cam, &reduced) {
            cal.warnings.push(format!(
                "{}: held {} at 0: with them free the distortion folds inside the image (too few corners near the image corners to pin the high-order terms)",
                cam.name,
                reduced.fixed.join(", ")
            ));
            return Ok(cal);
        }
    }
    if let Some(nominal) = opts.prior
        && nominal.lens == opts.lens
    {
        let with_prior = CalibOptions {
            prior: Some(nominal),
            ..plain.clone()
        };
        if let Ok(mut cal) = calibrate_camera_once(board, cam, &with_prior) {
            cal.warnings.push(format!(
                "{}: the corners do not pin the distortion over the whole image (with it free, or k3/k2 held, it folds): fitted with a prior around the nominal lens's coefficients (sigma {PRIOR_SIGMA})",
                cam.name
            ));
            return Ok(cal);
        }
    }
    first
}

fn calibrate_camera_once(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
) -> Result<CameraCalibration, CalibError> {
    let (views, mut skipped) = usable_views(board, cam, opts)?;
    let (width, height) = views[0].image_size;
    let pts: Vec<(Vec<Vec3>, Vec<Vector2<f64>>)> = views
        .iter()
        .map(|v| {
            (
                v.corners
                    .iter()
                    .map(|(id, _, _)| board.corner(*id))
                    .collect(),
                v.corners.iter().map(|(_, p, _)| *p).collect(),
            )
        })
        .collect();
    let vp: Vec<ViewPoints<'_>> = pts
        .iter()
        .map(|(b, p)| ViewPoints {
            board: b,
            pixels: p,
        })
        .collect();
    let camera0 = match opts.initial {
        Some(m) if m.lens == opts.lens && (m.width, m.height) == (width, height) => m,
        Some(m) => {
            return Err(CalibError::Initialisation {
                camera: cam.name.clone(),
                why: format!(
                    "the given lens is {} {}x{}, the views are {} {width}x{height}",
                    m.lens.name(),
                    m.width,
                    m.height,
                    opts.lens.name()
                ),
            });
        }
        None => {
            init::initial_camera(opts.lens, width, height, &vp)
                .ok_or_else(|| CalibError::Initialisation {
                    camera: cam.name.clone(),
                    why: "no homography-based start fits the corners (degenerate views?)".into(),
                })?
                .0
        }
    };
    // Board poses from the starting camera; a view without one is skipped.
    let mut used: Vec<&ViewCorners> = Vec::new();
    let mut poses = Vec::new();
    for (v, (b, p)) in views.iter().zip(&pts) {
        match init::board_pose(&camera0, b, p) {
            Some(pose) => {
                used.push(v);
                poses.push(pose);
            }
            None => skipped.push(format!("{}: no initial board pose", v.label)),
        }
    }
    if used.len() < opts.min_views {
        return Err(CalibError::TooFewViews {
            camera: cam.name.clone(),
            usable: used.len(),
            needed: opts.min_views,
            reasons: skipped,
        });
    }
    let mut obs = Vec::new();
    for (f, v) in used.iter().enumerate() {
        for &(id, px, w) in &v.corners {
            obs.push(Observation {
                camera: 0,
                frame: f,
                corner: id,
                pixel: px,
                weight: w,
            });
        }
    }
    let free = vec![free_mask(opts.lens, &opts.fixed)];
    let mut problem = RigProblem::new(board.corners(), obs, &[camera0], free, used.len(), false);
    if let Some(nominal) = opts.prior {
        let mut sig = [0.0; MAX_PARAMS];
        for v in sig.iter_mut().skip(4).take(opts.lens.num_distortion()) {
            *v = PRIOR_SIGMA;
        }
        problem.priors = vec![Some((nominal, sig))];
    }
    let state = RigState {
        cameras: vec![camera0],
        cam_from_ref: vec![Iso3::identity()],
        ref_from_board: poses,
    };
    let labels: Vec<String> = used.iter().map(|v| v.label.clone()).collect();
    let frames: Vec<usize> = used.iter().map(|v| v.frame).collect();
    let fit = robust_fit(problem, state, opts, &cam.name)?;
    let cal = summarise_camera(&cam.name, &fit, 0, &labels, &frames, skipped, opts)?;
    Ok(cal)
}

/// The outcome of [`robust_fit`].
struct Fit {
    problem: RigProblem,
    state: RigState,
    covariance: DMatrix<f64>,
    rejected: Vec<(usize, f64)>,
    iterations: u64,
    final_cost: f64,
    cost_history: Vec<f64>,
}

/// Robust pass, outlier rejection, then a plain least-squares pass whose
/// normal equations give the covariance.
fn robust_fit(
    problem: RigProblem,
    state: RigState,
    opts: &CalibOptions,
    who: &str,
) -> Result<Fit, CalibError> {
    let err = |source| CalibError::Solver {
        camera: who.to_string(),
        source,
    };
    let lm = LmOptions {
        max_iterations: opts.max_iterations,
        loss: opts.loss,
        ..LmOptions::default()
    };
    let (first, mut problem) = solve(problem, state, &lm).map_err(err)?;
    let mut iterations = first.iterations;
    // Robust per-axis sigma from the median residual norm (Rayleigh:
    // median = sigma sqrt(2 ln 2)).
    let norms: Vec<f64> = problem
        .observations
        .iter()
        .map(|o| {
            problem
                .predict(&first.state, o)
                .map_or(f64::INFINITY, |p| (p - o.pixel).norm())
        })
        .collect();
    let mut sorted = norms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let sigma = median / (2.0 * std::f64::consts::LN_2).sqrt();
    // Never reject below 0.5 px: a near-perfect fit must not lose corners
    // to numerical noise.
    let threshold = (opts.outlier_sigma * sigma).max(0.5);
    let mut rejected = Vec::new();
    for (i, n) in norms.iter().enumerate() {
        if *n > threshold {
            problem.active[i] = false;
            rejected.push((i, *n));
        }
    }
    // A view left with too few inliers to fix its pose is dropped whole
    // (its remaining corners are rejected too, and reported).
    let mut inliers: BTreeMap<usize, usize> = BTreeMap::new();
    for (o, a) in problem.observations.iter().zip(&problem.active) {
        *inliers.entry(o.frame).or_default() += usize::from(*a);
    }
    for (i, (o, active)) in problem
        .observations
        .iter()
        .zip(problem.active.iter_mut())
        .enumerate()
    {
        if *active && inliers.get(&o.frame).copied().unwrap_or(0) < opts.min_corners {
            *active = false;
            rejected.push((i, norms[i]));
        }
    }
    let plain = LmOptions {
        max_iterations: opts.max_iterations,
        loss: Loss::Squared,
        ..LmOptions::default()
    };
    let (second, problem) = solve(problem, first.state, &plain).map_err(err)?;
    iterations += second.iterations;
    let ne = normal_equations(&problem, &second.state, Loss::Squared).map_err(err)?;
    let covariance = ne.global_covariance().map_err(err)?;
    Ok(Fit {
        problem,
        state: second.state,
        covariance,
        rejected,
        iterations,
        final_cost: second.final_cost,
        cost_history: second.cost_history,
    })
}

/// Residuals, standard deviations and warnings of camera `c` of a fit.
fn summarise_camera(
    name: &str,
    fit: &Fit,
    c: usize,
    labels: &[String],
    frames: &[usize],
    skipped: Vec<String>,
    opts: &CalibOptions,
) -> Result<CameraCalibration, CalibError> {
    let model = fit.state.cameras[c];
    let mut extra_warning = None;
    if let Err(source) = model.radial_distortion_is_monotonic() {
        if opts.require_monotonic {
            return Err(CalibError::NonMonotonic {
                camera: name.to_string(),
                source,
            });
        }
        extra_warning = Some(format!("{name}: {source}"));
    }
    let np = model.lens.num_params();
    let mut cov = DMatrix::zeros(np, np);
    let mut std = BTreeMap::new();
    for (a, pname) in model.lens.param_names().iter().enumerate() {
        if let Some(i) = fit.problem.lens_param_index(c, a) {
            std.insert(pname.to_string(), fit.covariance[(i, i)].max(0.0).sqrt());
            for b in 0..np {
                if let Some(j) = fit.problem.lens_param_index(c, b) {
                    cov[(a, b)] = fit.covariance[(i, j)];
                }
            }
        }
    }
    let mut corners = Vec::new();
    let mut rejected = Vec::new();
    let rejected_set: BTreeMap<usize, f64> = fit.rejected.iter().copied().collect();
    for (i, o) in fit.problem.observations.iter().enumerate() {
        if o.camera != c {
            continue;
        }
        let Some(p) = fit.problem.predict(&fit.state, o) else {
            continue;
        };
        let view = o.frame;
        let r = p - o.pixel;
        corners.push(CornerResidual {
            view,
            corner: o.corner,
            observed: [o.pixel.x, o.pixel.y],
            residual: [r.x, r.y],
            inlier: fit.problem.active[i],
        });
        if let Some(n) = rejected_set.get(&i) {
            rejected.push(RejectedCorner {
                view: labels.get(view).cloned().unwrap_or_default(),
                corner: o.corner,
                residual_px: *n,
            });
        }
    }
    let (stats, per_view) = diagnostics::residual_stats(&corners, labels, frames);
    // Board poses of the blocks this camera saw.
    let mut seen = vec![false; labels.len()];
    for c in &corners {
        if let Some(s) = seen.get_mut(c.view) {
            *s = true;
        }
    }
    let poses: Vec<(String, Iso3)> = labels
        .iter()
        .enumerate()
        .filter(|(k, _)| seen[*k])
        .map(|(k, l)| {
            (
                l.clone(),
                fit.state.cam_from_ref[c] * fit.state.ref_from_board[k],
            )
        })
        .collect();
    let mut warnings = diagnostics::observability_warnings(name, &model, &std, &poses, &corners);
    warnings.extend(extra_warning);
    Ok(CameraCalibration {
        name: name.to_string(),
        model,
        stats,
        per_view,
        corners,
        board_poses: poses,
        std,
        covariance: cov,
        rejected,
        skipped,
        warnings,
        fixed: opts.fixed.clone(),
        used_prior: opts.prior.is_some(),
        iterations: fit.iterations,
        final_cost: fit.final_cost,
        cost_history: fit.cost_history.clone(),
    })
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
    // Frames: every frame id with a solved pose in either camera.
    let mut frames: BTreeMap<usize, [SeenBy<'_>; 2]> = BTreeMap::new();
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
    let mut obs = Vec::new();
    let mut blocks = Vec::new();
    let mut labels: [Vec<String>; 2] = [Vec::new(), Vec::new()];
    let mut frame_ids = Vec::new();
    for (fid, [l, r]) in &frames {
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
                        weight: w,
                    });
                }
            }
        }
    }
    let mask = if hold_intrinsics {
        [false; MAX_PARAMS]
    } else {
        free_mask(opts.lens, &opts.fixed)
    };
    let cams = [lcal.model, rcal.model];
    let problem = RigProblem::new(
        board.corners(),
        obs,
        &cams,
        vec![mask; 2],
        blocks.len(),
        true,
    );
    let state = RigState {
        cameras: cams.to_vec(),
        cam_from_ref: vec![Iso3::identity(), right_from_left],
        ref_from_board: blocks,
    };
    let fit = robust_fit(problem, state, opts, &pair)?;
    // Per-camera summaries over the joint fit: views are the frames that
    // camera saw.
    let per_cam =
        |c: usize, name: &str, base: &CameraCalibration| -> Result<CameraCalibration, CalibError> {
            let mut s = summarise_camera(
                name,
                &fit,
                c,
                &labels[c],
                &frame_ids,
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
    let mut pose_std = BTreeMap::new();
    if let Some(i0) = fit.problem.pose_param_index(1) {
        let names = [
            "trans_x_mm",
            "trans_y_mm",
            "trans_z_mm",
            "rot_x_deg",
            "rot_y_deg",
            "rot_z_deg",
        ];
        for (k, n) in names.iter().enumerate() {
            let v = fit.covariance[(i0 + k, i0 + k)].max(0.0).sqrt();
            let scaled = if k < 3 { v * 1e3 } else { v.to_degrees() };
            pose_std.insert(n.to_string(), scaled);
        }
    }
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
        pose_std,
        rms_px: rms,
        common_frames: rels.len(),
        iterations: fit.iterations,
    })
}

/// A view of a frame by one camera of a pair, with its mono board pose.
type SeenBy<'a> = Option<(&'a ViewCorners, Iso3)>;

/// Mean of poses (chordal L2 mean of the rotations, mean of the
/// translations; see [`crate::calibrate::handeye::mean_pose`]).
pub fn mean_pose(poses: &[Iso3]) -> Iso3 {
    crate::calibrate::handeye::mean_pose(poses).0
}

/// Rodrigues vector of a pose's rotation (rad).
pub fn rodrigues(pose: &Iso3) -> [f64; 3] {
    let r = so3_log(&pose.rotation);
    [r.x, r.y, r.z]
}

/// Fits only the board pose of each view with `model` held; the residuals
/// of every view (views without a pose are left out).
pub fn residuals_with_fixed_model(
    board: &BoardSpec,
    model: &CameraModel,
    views: &[ViewCorners],
) -> Vec<ViewResidual> {
    let mut out = Vec::new();
    for v in views {
        let pts: Vec<Vec3> = v
            .corners
            .iter()
            .map(|(id, _, _)| board.corner(*id))
            .collect();
        let px: Vec<Vector2<f64>> = v.corners.iter().map(|(_, p, _)| *p).collect();
        if v.corners
            .iter()
            .any(|(id, _, _)| *id >= board.num_corners())
        {
            continue;
        }
        let Some(pose) = init::board_pose(model, &pts, &px) else {
            continue;
        };
        let obs = v
            .corners
            .iter()
            .map(|&(id, pixel, weight)| Observation {
                camera: 0,
                frame: 0,
                corner: id,
                pixel,
                weight,
            })
            .collect();
        let problem = RigProblem::new(
            board.corners(),
            obs,
            &[*model],
            vec![[false; MAX_PARAMS]],
            1,
            false,
        );
        let state = RigState {
            cameras: vec![*model],
            cam_from_ref: vec![Iso3::identity()],
            ref_from_board: vec![pose],
        };
        let Ok((fit, problem)) = solve(problem, state, &LmOptions::default()) else {
            continue;
        };
        let mut sq = 0.0;
        let mut max: f64 = 0.0;
        let mut n = 0;
        for o in &problem.observations {
            if let Some(p) = problem.predict(&fit.state, o) {
                let e = (p - o.pixel).norm();
                sq += e * e;
                max = max.max(e);
                n += 1;
            }
        }
        out.push(ViewResidual {
            view: v.label.clone(),
            frame: v.frame,
            rms_px: (sq / n.max(1) as f64).sqrt(),
            max_px: max,
            points: n,
        });
    }
    out
}

/// Calibrates on all views but every `every`-th and reports the residuals
/// on those held out.
pub fn held_out(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
    every: usize,
) -> Result<diagnostics::HeldOut, CalibError> {
    let every = every.max(2);
    let (test, train): (Vec<_>, Vec<_>) = cam
        .views
        .iter()
        .cloned()
        .enumerate()
        .partition(|(i, _)| i % every == every - 1);
    let train = CameraViews {
        name: cam.name.clone(),
        views: train.into_iter().map(|(_, v)| v).collect(),
    };
    let test: Vec<ViewCorners> = test.into_iter().map(|(_, v)| v).collect();
    let cal = calibrate_camera(board, &train, opts)?;
    let per_view = residuals_with_fixed_model(board, &cal.model, &test);
    let (sq, n) = per_view.iter().fold((0.0, 0usize), |(s, n), v| {
        (s + v.rms_px.powi(2) * v.points as f64, n + v.points)
    });
    Ok(diagnostics::HeldOut {
        train_views: cal.stats.views,
        train_rms_px: cal.stats.rms_px,
        test_views: per_view.len(),
        test_rms_px: (sq / n.max(1) as f64).sqrt(),
        per_view,
    })
}

/// Calibrates the even and the odd views apart and compares the two models
/// over the image against their predicted uncertainty.
pub fn cross_validate(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
) -> Result<diagnostics::CrossValidation, CalibError> {
    let half = |parity: usize| CameraViews {
        name: format!("{} (half {})", cam.name, parity + 1),
        views: cam
            .views
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 2 == parity)
            .map(|(_, v)| v.clone())
            .collect(),
    };
    let a = calibrate_camera(board, &half(0), opts)?;
    let b = calibrate_camera(board, &half(1), opts)?;
    let margin = 0.05 * a.model.width.min(a.model.height) as f64;
    let difference = diagnostics::projection_difference(
        &a.model,
        &b.model,
        Some((&a.covariance, &b.covariance)),
        15,
        margin,
    );
    Ok(diagnostics::CrossValidation {
        rms_px: [a.stats.rms_px, b.stats.rms_px],
        fx: [a.model.fx(), b.model.fx()],
        difference,
    })
}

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
                std: c.std.clone(),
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
    }
}
