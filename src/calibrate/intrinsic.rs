//! One camera: its usable views, the closed-form start, the robust fit over
//! intrinsics, distortion and every view's board pose, and the fallbacks
//! when the fitted distortion folds inside the image; what the fit reports
//! ([`CameraCalibration`]).

use std::collections::BTreeMap;

use nalgebra::{DMatrix, Vector2};
use serde::Serialize;

use super::init::{self, ViewPoints};
use super::problem::{Observation, RigProblem, RigState};
use super::robust::{Fit, robust_fit};
use super::{CalibError, CalibOptions, CameraViews, PRIOR_SIGMA, ViewCorners, diagnostics};
use crate::board::BoardSpec;
use crate::bundle::ResidualStats;
use crate::camera::{CameraModel, LensModel, MAX_PARAMS};
use crate::geometry::{Iso3, Vec3};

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
    /// The board's bow, when it was solved.
    pub board_warp: Option<BoardWarp>,
    /// How its lens model was chosen, when by held-out prediction (set by
    /// the caller that chose it).
    pub lens_choice: Option<crate::bundle::LensChoiceRecord>,
}

pub use crate::bundle::BoardWarp;

/// Which lens parameters are solved: all of `lens` but those in `fixed`.
pub(super) fn free_mask(lens: LensModel, fixed: &[String]) -> [bool; MAX_PARAMS] {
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
    let order = opts.lens.hold_order();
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
    let camera0 = starting_camera(cam, opts, (width, height), &vp)?;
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
    let weigher = opts.corner_weights.weigher(used.iter().copied());
    for (f, v) in used.iter().enumerate() {
        for &(id, px, w) in &v.corners {
            obs.push(Observation {
                camera: 0,
                frame: f,
                corner: id,
                pixel: px,
                weight: weigher.weight(w),
            });
        }
    }
    let free = vec![free_mask(opts.lens, &opts.fixed)];
    let mut problem = RigProblem::new(board.corners(), obs, &[camera0], free, used.len(), false);
    if opts.board_warp {
        problem.solve_board_warp();
    }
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
        board_warp: [0.0; 2],
    };
    let labels: Vec<String> = used.iter().map(|v| v.label.clone()).collect();
    let frames: Vec<usize> = used.iter().map(|v| v.frame).collect();
    let fit = robust_fit(problem, state, opts, &cam.name, None)?;
    let cal = summarise_camera(&cam.name, &fit, 0, &labels, &frames, skipped, opts)?;
    Ok(cal)
}

/// The camera the fit starts from: the given lens (`opts.initial`), else
/// the closed-form start of [`init::initial_camera`].
fn starting_camera(
    cam: &CameraViews,
    opts: &CalibOptions,
    (width, height): (u32, u32),
    vp: &[ViewPoints<'_>],
) -> Result<CameraModel, CalibError> {
    match opts.initial {
        Some(m) if m.lens == opts.lens && (m.width, m.height) == (width, height) => Ok(m),
        Some(m) => Err(CalibError::Initialisation {
            camera: cam.name.clone(),
            why: format!(
                "the given lens is {} {}x{}, the views are {} {width}x{height}",
                m.lens.name(),
                m.width,
                m.height,
                opts.lens.name()
            ),
        }),
        None => init::initial_camera(opts.lens, width, height, vp)
            .map(|(camera, _)| camera)
            .ok_or_else(|| CalibError::Initialisation {
                camera: cam.name.clone(),
                why: "no homography-based start fits the corners (degenerate views?)".into(),
            }),
    }
}

/// The fitted bow and its standard deviations, if the fit solved it.
fn board_warp_of(fit: &Fit<RigProblem>) -> Option<BoardWarp> {
    let i0 = fit.problem.warp_param_index()?;
    let sd = |k: usize| fit.covariance[(i0 + k, i0 + k)].max(0.0).sqrt();
    Some(BoardWarp {
        sag_m: fit.state.board_warp,
        std_m: [sd(0), sd(1)],
    })
}

/// Standard deviations (by name) and covariance of camera `c`'s lens
/// parameters in a fit (held parameters have none, and zero rows).
fn lens_std(
    fit: &Fit<RigProblem>,
    c: usize,
    model: &CameraModel,
) -> (BTreeMap<String, f64>, DMatrix<f64>) {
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
    (std, cov)
}

/// Camera `c`'s corner residuals at the solution, and its rejected corners.
fn corner_residuals(
    fit: &Fit<RigProblem>,
    c: usize,
    labels: &[String],
) -> (Vec<CornerResidual>, Vec<RejectedCorner>) {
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
    (corners, rejected)
}

/// The fold check of a fitted lens (issue 29's k3 guard): a lens that folds
/// inside the field its corners cover maps two of the rays it was fitted
/// on to one pixel, a fault (an error when `require_monotonic`); one that
/// folds only beyond them, out at the image corners no view reached, is a
/// warning: it predicts the views as they are, and the held-out table
/// judges whether the freedom that folds it pays.
fn fold_check(
    name: &str,
    model: &CameraModel,
    corners: &[CornerResidual],
    opts: &CalibOptions,
) -> Result<Option<String>, CalibError> {
    let seen: Vec<Vector2<f64>> = corners
        .iter()
        .map(|c| Vector2::new(c.observed[0], c.observed[1]))
        .collect();
    if let Err(source) = model.one_to_one_over(&seen) {
        if opts.require_monotonic {
            return Err(CalibError::NonMonotonic {
                camera: name.to_string(),
                source,
            });
        }
        return Ok(Some(format!("{name}: {source}")));
    }
    Ok(model.radial_distortion_is_monotonic().err().map(|e| {
        format!(
            "{name}: one to one over the field its corners cover, but beyond them it folds ({e}): pixels out there unproject to no ray"
        )
    }))
}

/// Residuals, standard deviations and warnings of camera `c` of a fit.
pub(super) fn summarise_camera(
    name: &str,
    fit: &Fit<RigProblem>,
    c: usize,
    labels: &[String],
    frames: &[usize],
    skipped: Vec<String>,
    opts: &CalibOptions,
) -> Result<CameraCalibration, CalibError> {
    let model = fit.state.cameras[c];
    let (corners, rejected) = corner_residuals(fit, c, labels);
    let extra_warning = fold_check(name, &model, &corners, opts)?;
    let (std, cov) = lens_std(fit, c, &model);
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
        board_warp: board_warp_of(fit),
        lens_choice: None,
    })
}
