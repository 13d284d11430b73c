//! All estimation: intrinsic, stereo and whole-rig calibration, with the
//! solver and the closed-form starts they use.
//!
//! The stages, in the order a calibration runs them:
//! 1. closed-form starts: homographies, Zhang's intrinsics and a focal
//!    sweep ([`init`]), planar board poses ([`pnp`]), hand-eye `AX = XB`
//!    ([`handeye`]);
//! 2. the problems, as [`solver::BlockProblem`]s: one or more cameras with a
//!    board pose per frame ([`problem`]), the whole rig through the arm's
//!    kinematics ([`kinematic`]);
//! 3. one robust two-pass fit for every problem ([`robust`]): a robust
//!    Levenberg-Marquardt pass ([`solver`]), rejection of corners beyond
//!    [`CalibOptions::outlier_sigma`] robust standard deviations (and of
//!    views left with too few corners), a plain least-squares pass whose
//!    normal equations give the covariance `sigma^2 (J'J)^-1`;
//! 4. what each problem reports: one camera ([`intrinsic`]: Zhang's closed
//!    form or a focal sweep for fisheye lenses, then the fit over
//!    intrinsics, distortion and every view's board pose), a stereo pair
//!    ([`stereo`]: one joint problem over both cameras and their relative
//!    pose), the whole rig ([`rig_solve`]);
//! 5. checks of a fit: diagnostics ([`diagnostics`]), held-out views and
//!    cross-validation ([`holdout`]).
//!
//! Setup, starts and diagnostics are separate, as in mrcal. The input every
//! stage shares (corners per view, [`observations`]), the options and the
//! error ([`error`]) are re-exported here.

pub mod diagnostics;
pub mod error;
pub mod handeye;
pub mod holdout;
pub mod init;
pub mod intrinsic;
pub mod kinematic;
pub mod lens_hold;
pub mod lens_select;
pub mod model_select;
pub mod observations;
pub mod pnp;
pub mod problem;
pub mod rig_solve;
pub mod robust;
pub mod solver;
pub mod stereo;
pub mod timing;

use crate::calibrate::solver::Loss;
use crate::camera::{CameraModel, LensModel};
use crate::geometry::{Iso3, so3_log};

pub use self::error::CalibError;
pub use self::holdout::{cross_validate, residuals_with_fixed_model};
pub use self::intrinsic::{
    CameraCalibration, CornerResidual, RejectedCorner, ViewResidual, calibrate_camera,
};
pub use self::observations::{CameraViews, CornerWeights, Detections, ViewCorners, Weigher};
pub use self::stereo::{StereoCalibration, calibrate_stereo, standalone_bundle, stereo_from_mono};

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
    /// How corners are weighed (every problem: one camera, a pair, the rig).
    pub corner_weights: CornerWeights,
    /// Solve the board's bow with the lens and poses (mrcal's two-parameter
    /// warp, see [`problem`]); `--board-warp auto` decides it by held-out
    /// prediction ([`lens_select::choose_board_warp`]).
    pub board_warp: bool,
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
            corner_weights: CornerWeights::default(),
            board_warp: false,
        }
    }
}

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
