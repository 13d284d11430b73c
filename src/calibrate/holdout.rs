//! How well a calibration predicts views it was not fitted to: residuals
//! with the model held (the k-fold held-out views of
//! [`super::lens_select::kfold_held_out`] use them), and two halves of the
//! views calibrated apart.

use nalgebra::Vector2;

use super::init;
use super::intrinsic::{ViewResidual, calibrate_camera};
use super::problem::{Observation, RigProblem, RigState};
use super::{CalibError, CalibOptions, CameraViews, ViewCorners, diagnostics};
use crate::board::BoardSpec;
use crate::calibrate::solver::{LmOptions, solve};
use crate::camera::{CameraModel, MAX_PARAMS};
use crate::geometry::{Iso3, Vec3};

/// Fits only the board pose of each view with `model` and the board's bow
/// `warp` (as fitted, `[0, 0]` for a flat board) held; the residuals of
/// every view (views without a pose are left out).
pub fn residuals_with_fixed_model(
    board: &BoardSpec,
    model: &CameraModel,
    warp: &[f64; 2],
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
        // The detector's weights, relative within the view.
        let weigher = super::CornerWeights::FromDetector.weigher([v]);
        let obs = v
            .corners
            .iter()
            .map(|&(id, pixel, weight)| Observation {
                camera: 0,
                frame: 0,
                corner: id,
                pixel,
                weight: weigher.weight(weight),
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
            board_warp: *warp,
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
