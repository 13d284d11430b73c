//! Why a calibration failed: the one error of the intrinsic, stereo and
//! whole-rig problems.

use crate::calibrate::solver::SolverError;
use crate::camera::CameraError;
use crate::kinematics::KinematicsError;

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
    /// The rig data has a different number of cameras than the rig.
    #[error("the data has {data_cameras} cameras, the rig {rig_cameras} ({rig})")]
    CameraCountMismatch {
        /// Rig name.
        rig: String,
        /// Cameras of the rig.
        rig_cameras: usize,
        /// Cameras in the data.
        data_cameras: usize,
    },
    /// A view's frame has no joint angles (a rig calibration needs them).
    #[error(
        "frame {frame} ({label}, camera {camera}): no joint angles; a rig calibration needs them for every frame (`joints` in the manifest)"
    )]
    MissingJoints {
        /// Frame id.
        frame: usize,
        /// The view (image).
        label: String,
        /// Camera.
        camera: String,
    },
    /// A view's frame has joint angles the arm cannot take.
    #[error("frame {frame} ({label}): joint angles: {source}")]
    BadJoints {
        /// Frame id.
        frame: usize,
        /// The view (image).
        label: String,
        /// What is wrong with them (boxed: the error stays small).
        source: Box<KinematicsError>,
    },
    /// No camera of the rig could be calibrated, or no view has joint
    /// angles: the joint problem has no observations.
    #[error("rig {rig}: no camera could be calibrated, or no view has joint angles")]
    NothingToSolve {
        /// Rig name.
        rig: String,
    },
    /// A lens hold (`--fix-lens`, `--fix`) names a camera or parameter the
    /// rig does not have.
    #[error("hold `{hold}`: {why}")]
    BadHold {
        /// The camera or parameter named.
        hold: String,
        /// What is wrong.
        why: String,
    },
    /// No target of the rig is named like a camera's board or lists it.
    #[error("camera {camera}: no target of rig {rig} is named like its board or lists it")]
    NoTarget {
        /// Camera.
        camera: String,
        /// Rig name.
        rig: String,
    },
    /// The joint trajectory has no column for one of the arm's joints.
    #[error(
        "joint trajectory {csv}: no column for the rig's joint `{joint}` (its columns: {columns})"
    )]
    TrajectoryJoint {
        /// The rig joint missing.
        joint: String,
        /// The trajectory's CSV file.
        csv: String,
        /// The columns it has.
        columns: String,
    },
    /// An image stamp the joint trajectory cannot give joints at.
    #[error("frame {frame}, camera {camera}: image stamp: {message}")]
    Stamp {
        /// Frame id.
        frame: usize,
        /// Camera.
        camera: String,
        /// Why (outside the recording, in a gap).
        message: String,
    },
    /// Time offsets asked for data without a trajectory or stamps.
    #[error(
        "rig {rig}: time offsets need a recorded joint trajectory and image stamps (`joint_trajectory:` and per-frame `time_s` in the manifest)"
    )]
    NoTiming {
        /// Rig name.
        rig: String,
    },
    /// A capture set's board is not the rig target it was matched to.
    #[error(
        "camera {camera}: the capture set's board ({board}) is not the rig's target `{target}` ({target_board})"
    )]
    BoardMismatch {
        /// Camera.
        camera: String,
        /// The capture set's board, described.
        board: String,
        /// The rig target's name.
        target: String,
        /// The rig target's board, described.
        target_board: String,
    },
}

fn reasons_suffix(r: &[String]) -> String {
    if r.is_empty() {
        String::new()
    } else {
        format!(" ({})", r.join("; "))
    }
}
