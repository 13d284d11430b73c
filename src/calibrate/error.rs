//! Why a calibration failed: the one error of the intrinsic, stereo and
//! whole-rig problems.

use crate::calibrate::solver::SolverError;
use crate::camera::CameraError;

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
