//! The predicted uncertainty of a hand session of given arm poses: a
//! render-free synthetic session of exactly those poses (the true board
//! corners through the true lenses of a perturbed instance, Gaussian
//! corner noise, every camera that sees the whole board), solved by the
//! whole-rig solver ([`crate::calibrate::rig_solve`]); its covariance
//! (`sigma^2 (J^T J)^-1`, `sigma^2` from the residuals) gives every hand
//! camera's 1-sigma.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::capture_plan::{PlanError, hand_session_rig};
use super::plan::visible_views;
use super::truth::projected_corners;
use super::{Instance, perturbed_truth};
use crate::board::Mount;
use crate::bundle::{Bundle, PoseStd};
use crate::calibrate::rig_solve::{RigCalibration, RigData, RigOptions, calibrate_rig};
use crate::calibrate::{CameraViews, ViewCorners};
use crate::rig::Rig;

/// Corner noise of the predicted session, px per axis (the detector's
/// typical sigma on sharp renders).
pub const NOMINAL_CORNER_NOISE_PX: f64 = 0.1;

/// One hand camera's predicted 1-sigma.
#[derive(Debug, Clone)]
pub struct CameraSigma {
    /// Camera name.
    pub name: String,
    /// Views of the camera in the session.
    pub views: usize,
    /// `cam_from_tool`'s sigma per axis (the solver's left perturbation,
    /// camera axes): `None` when the camera was not solved.
    pub pose: Option<PoseStd>,
    /// Lens parameters' sigmas (`fx`, `cx`, `k1`, ...).
    pub lens: BTreeMap<String, f64>,
}

impl CameraSigma {
    /// The 3-D 1-sigma of `tool_from_cam`'s translation, mm: the root of
    /// the covariance's trace (frame-independent: the RMS length of the
    /// translation error); infinite when unsolved.
    pub fn translation_mm(&self) -> f64 {
        self.pose
            .as_ref()
            .map_or(f64::INFINITY, |p| norm(&p.translation_mm))
    }

    /// The 3-D 1-sigma of its rotation, deg (as [`Self::translation_mm`]).
    pub fn rotation_deg(&self) -> f64 {
        self.pose
            .as_ref()
            .map_or(f64::INFINITY, |p| norm(&p.rotation_deg))
    }
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The predicted 1-sigma of every hand camera.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// Per hand camera, rig order.
    pub cameras: Vec<CameraSigma>,
    /// Corner noise the session was drawn with, px.
    pub corner_noise_px: f64,
    /// The solve's RMS reprojection error, px.
    pub rms_px: f64,
}

impl Prediction {
    /// The camera with the largest translation sigma.
    pub fn worst(&self) -> Option<&CameraSigma> {
        self.cameras
            .iter()
            .max_by(|a, b| a.translation_mm().total_cmp(&b.translation_mm()))
    }
}

/// A solved synthetic session: the truth, the solve, its prediction.
#[derive(Debug, Clone)]
pub struct SessionSolve {
    /// The hand-session rig the session was made for.
    pub rig: Rig,
    /// The true instance.
    pub truth: Bundle,
    /// The rig solver's result.
    pub calibration: RigCalibration,
    /// Its sigmas.
    pub prediction: Prediction,
}

/// The solver's input for a session of `poses` (joint vectors) of the
/// hand-session rig `hand`, seen through instance `inst`, with corner
/// noise `noise_px` drawn from `seed`.
fn session_data(
    hand: &Rig,
    inst: &Instance,
    poses: &[Vec<f64>],
    noise_px: f64,
    seed: u64,
) -> RigData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x006e_6f69_7365);
    let mut views: Vec<CameraViews> = hand
        .cameras
        .iter()
        .map(|c| CameraViews {
            name: c.name.clone(),
            views: Vec::new(),
        })
        .collect();
    let board = &hand.targets[0].board;
    for (f, q) in poses.iter().enumerate() {
        for (c, cam_from_board) in visible_views(hand, inst, 0, q, Mount::World) {
            let model = inst.cameras[c].0;
            let corners = projected_corners(
                &model,
                &cam_from_board,
                board,
                inst.bows[0],
                noise_px,
                &mut rng,
            );
            views[c].views.push(ViewCorners {
                frame: f,
                label: format!("pose {f} {}", hand.cameras[c].name),
                image_size: (model.width, model.height),
                corners,
            });
        }
    }
    RigData {
        joints: poses.iter().map(|q| Some(q.clone())).collect(),
        views,
        target_of_camera: vec![0; hand.cameras.len()],
        timing: None,
    }
}

/// Makes and solves the synthetic hand session of `poses` on `rig`: the
/// instance drawn from `truth_seed` ([`perturbed_truth`] of the
/// hand-session rig), the corner noise from `noise_seed`.
pub fn solve_session(
    rig: &Rig,
    poses: &[Vec<f64>],
    noise_px: f64,
    truth_seed: u64,
    noise_seed: u64,
) -> Result<SessionSolve, PlanError> {
    if !(noise_px.is_finite() && noise_px > 0.0) {
        return Err(PlanError::Options(format!(
            "corner noise {noise_px} px is not a positive, finite sigma"
        )));
    }
    let hand = hand_session_rig(rig)?;
    for (k, q) in poses.iter().enumerate() {
        hand.arm
            .check_joints(q)
            .map_err(|e| PlanError::Options(format!("pose {k}: {e}")))?;
    }
    let truth = perturbed_truth(&hand, truth_seed);
    let inst = Instance::from_bundle(&hand, &truth)?;
    let data = session_data(&hand, &inst, poses, noise_px, noise_seed);
    let calibration = calibrate_rig(&hand, &data, &RigOptions::default())?;
    let cameras = calibration
        .cameras
        .iter()
        .zip(&data.views)
        .map(|(r, v)| {
            let u = r.uncertainty.as_ref();
            let pose = u.and_then(|u| u.pose_std());
            let lens = u.map(|u| u.lens.clone()).unwrap_or_default();
            CameraSigma {
                name: r.name.clone(),
                views: v.views.len(),
                pose,
                lens,
            }
        })
        .collect();
    let prediction = Prediction {
        cameras,
        corner_noise_px: noise_px,
        rms_px: calibration.rms_px,
    };
    Ok(SessionSolve {
        rig: hand,
        truth,
        calibration,
        prediction,
    })
}

/// The predicted 1-sigma of a hand session of `poses` ([`solve_session`]
/// with one seed for the instance and the noise).
pub fn predict(
    rig: &Rig,
    poses: &[Vec<f64>],
    noise_px: f64,
    seed: u64,
) -> Result<Prediction, PlanError> {
    Ok(solve_session(rig, poses, noise_px, seed, seed)?.prediction)
}
