//! The controller's settings, their validation, and the errors of building
//! a controller.
//!
//! [`check_config`] checks every numeric field (the filter's and the
//! offset limits' included) before anything is built, so the step never
//! meets a NaN limit or gain; an error names the field by its path
//! (`offset.max_total_rad`), the value and the rule it breaks. Each
//! number's rule is declared beside its field (`#[range(..)]`,
//! [`super::settings`]).

use super::kalman::FilterOptions;
use super::offset::OffsetLimits;
pub use super::settings::{Num, NumberField};
use super::settings::{Setting, settings};
use crate::bundle::{Bundle, CameraStatus};
use crate::rig::{CameraKind, Rig};

/// Errors building a controller (never raised by the step).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The rig does not define what the controller needs.
    #[error("rig {rig}: {message}")]
    Rig {
        /// Rig name.
        rig: String,
        /// What is missing.
        message: String,
    },
    /// The bundle lacks an external camera or has unusable data for it.
    #[error("bundle for rig {rig}: camera `{camera}`: {message}")]
    Bundle {
        /// Rig name.
        rig: String,
        /// The camera.
        camera: String,
        /// What is wrong.
        message: String,
    },
    /// The bundle's joint offsets do not fit the arm.
    #[error("bundle for rig {rig}: joint_offsets: {message}")]
    JointOffsets {
        /// Rig name.
        rig: String,
        /// What is wrong.
        message: String,
    },
    /// A configuration value is out of range.
    #[error("controller configuration: {field} = {value} is out of range (must be {rule})")]
    Config {
        /// The field's path in [`ControllerConfig`], e.g.
        /// `offset.max_total_rad`.
        field: &'static str,
        /// Its value (integers converted).
        value: f64,
        /// The rule it breaks, e.g. `finite and > 0`.
        rule: &'static str,
    },
    /// [`ControllerConfig::hand_cameras`] names a camera that is not one of
    /// the rig's hand cameras.
    #[error("controller configuration: hand_cameras: `{camera}` is not a hand camera of rig {rig}")]
    UnknownHandCamera {
        /// Rig name.
        rig: String,
        /// The name given.
        camera: String,
    },
    /// [`ControllerConfig::hand_cameras`] names a camera more than once.
    #[error("controller configuration: hand_cameras: `{camera}` is listed twice")]
    RepeatedHandCamera {
        /// The name given twice.
        camera: String,
        /// The index of its second mention in the list.
        index: usize,
    },
    /// [`ControllerConfig::hand_cameras`] is an empty list: no camera would
    /// serve while the servo is on.
    #[error("controller configuration: hand_cameras: {NO_HAND_CAMERAS}")]
    NoHandCameras,
    /// A selected hand camera the bundle lacks or could not solve.
    #[error("controller configuration: hand_cameras: `{camera}` {problem} (rig {rig})")]
    HandCameraNotUsable {
        /// Rig name.
        rig: String,
        /// The name given.
        camera: String,
        /// `is not in the bundle` or `is unsolved in the bundle`.
        problem: &'static str,
    },
}

settings! {
    /// The catch controller's settings; the filter's and the correction
    /// offset's are sections of their own.
    #[derive(Debug, Clone, PartialEq)]
    pub struct ControllerConfig / ControllerConfigPatch [
        /// The preset the other fields are laid over (`default` if not given).
        pub preset: Option<super::file::ControllerPreset>,
    ] {
        /// The ball filter.
        pub filter: FilterOptions,
        /// Stop fusing stereo measurements once the filter has converged
        /// (prediction only), as in the paper's experiment.
        pub freeze_filter_after_convergence: bool,
        /// Visual servoing from the hand cameras on or off.
        pub servo: bool,
        /// Hand cameras to use by name, each once (`None`, `null` in a file:
        /// every hand camera the bundle has, also over a preset's list). Not
        /// empty: for no hand camera, `servo: false`.
        pub hand_cameras: Option<Vec<String>>,
        /// Palm normal: 1 faces the incoming ball, 0 points up (see
        /// [`super::catch_planner::catch_normal`]).
        #[range(Unit)]
        pub face_ball: f64,
        /// Stereo measurements older than this (s) are stale.
        #[range(Positive)]
        pub stereo_max_age_s: f64,
        /// Hand-camera measurements older than this (s) are stale.
        #[range(Positive)]
        pub hand_max_age_s: f64,
        /// Each hand camera's newest frame enters the stacked update while it
        /// is at most this much older than the newest frame of any camera (s):
        /// the cameras run on their own clocks, and only frames of several
        /// cameras together see the ball's depth.
        #[range(Positive)]
        pub stack_window_s: f64,
        /// Largest stereo ray gap accepted (m).
        #[range(Positive)]
        pub max_ray_gap_m: f64,
        /// Standard deviation of a stereo centroid (px, per axis): each
        /// triangulated position enters the filter with the covariance it
        /// implies (see [`super::triangulation::Stereo::covariance`]).
        #[range(Positive)]
        pub stereo_centroid_std_px: f64,
        /// Weight of the orientation rows, in pixels per unit of `e` (eq. 14).
        #[range(NonNegative)]
        pub orientation_weight_px: f64,
        /// Weight of a row holding the plan's turn about the palm normal (px
        /// per rad; 0 leaves it free as in eq. 11-14).
        #[range(NonNegative)]
        pub yaw_weight_px: f64,
        /// Damping of eq. (10)/(14) in pixels per radian.
        #[range(Positive)]
        pub damping_px_per_rad: f64,
        /// Largest joint step of one servo update (rad, per joint).
        #[range(Positive)]
        pub max_servo_step_rad: f64,
        /// Pixel residuals larger than this mark a row inconsistent (rejected).
        #[range(Positive)]
        pub max_residual_px: f64,
        /// The latency term `J_b dx` of eq. (10): `dx` is how much more the
        /// current estimate says the ball moves between the exposure and now
        /// than the plan's flight does (the growth of the plan's error over the
        /// latency). Off: `dx = 0`. On by default: in the simulator it lowers
        /// the median catch error with a live filter (0.71 -> 0.59 mm over 60
        /// throws; with a frozen filter `dx` is 0).
        pub latency_dx: bool,
        /// Limits of the correction offset. By default the offset's trend is
        /// extrapolated 30 ms past the newest image (about the hand cameras'
        /// 20 ms latency plus half their 60 Hz frame period): in the simulator
        /// it lowers the median catch error with a live filter (0.71 -> 0.55
        /// mm) and a frozen one (0.52 -> 0.48 mm).
        pub offset: OffsetLimits,
        /// Replanning period with an unfrozen filter (s).
        #[range(Positive)]
        pub replan_period_s: f64,
        /// No replanning closer than this to the catch (s).
        #[range(NonNegative)]
        pub replan_stop_s: f64,
        /// No plan with less time than this to the catch (s).
        #[range(NonNegative)]
        pub min_time_to_catch_s: f64,
        /// IK iterations of the first plan.
        #[range(Iterations)]
        pub ik_iterations: usize,
        /// IK iterations of a refresh (warm-started from the last `q_catch`;
        /// bounds the worst-case step time).
        #[range(Iterations)]
        pub replan_ik_iterations: usize,
        /// Accepted IK residual (m; the normal error in rad uses 10x this).
        #[range(Positive)]
        pub ik_tolerance_m: f64,
        /// Prediction horizon for the catch point (s).
        #[range(Positive)]
        pub horizon_s: f64,
        /// Largest joint acceleration a plan may ask for (rad/s^2, every
        /// joint); the velocity limits are the URDF's.
        #[range(Positive)]
        pub max_joint_accel_rad_s2: f64,
        /// Back to waiting (ready for the next throw) this long after the
        /// planned catch time (s).
        #[range(NonNegative)]
        pub settle_s: f64,
        /// While tracking, back to waiting when the stereo frames have
        /// contradicted the filter this long (s): none accepted since, and
        /// some rejected as outliers (a glitch that started the filter, or a
        /// new ball). A ball merely out of view is given up after
        /// [`super::kalman::MAX_GAP_S`] without a frame.
        #[range(Positive)]
        pub ball_lost_s: f64,
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            filter: FilterOptions::default(),
            freeze_filter_after_convergence: false,
            servo: true,
            hand_cameras: None,
            face_ball: 1.0,
            stereo_max_age_s: 0.02,
            hand_max_age_s: 0.1,
            stack_window_s: 0.012,
            max_ray_gap_m: 0.1,
            stereo_centroid_std_px: 0.2,
            orientation_weight_px: 200.0,
            yaw_weight_px: 1000.0,
            damping_px_per_rad: 5.0,
            max_servo_step_rad: 0.2,
            max_residual_px: 120.0,
            latency_dx: true,
            offset: OffsetLimits {
                extrapolate_s: 0.03,
                ..OffsetLimits::default()
            },
            replan_period_s: 0.02,
            replan_stop_s: 0.15,
            min_time_to_catch_s: 0.1,
            ik_iterations: 60,
            replan_ik_iterations: 6,
            ik_tolerance_m: 2e-3,
            horizon_s: 2.0,
            max_joint_accel_rad_s2: 60.0,
            settle_s: 0.3,
            ball_lost_s: 0.1,
        }
    }
}

/// Largest IK iteration count accepted (bounds the planning step).
pub const MAX_IK_ITERATIONS: usize = 1000;

/// Every numeric setting of the configuration, the filter's and the
/// offset limits' included, in declaration order: each with its key path
/// and the `#[range(..)]` rule declared beside its field.
pub fn numbers_mut(c: &mut ControllerConfig) -> Vec<NumberField<'_>> {
    let mut out = Vec::new();
    c.numbers("", (), &mut out);
    out
}

/// Why an empty [`ControllerConfig::hand_cameras`] is refused, and what to
/// write instead.
pub const NO_HAND_CAMERAS: &str =
    "is empty (no hand camera would serve: write `servo: false` for none, null for every one)";

/// Checks the configuration: every numeric field finite and in range (the
/// error names the first field that is not), the hand camera list, the
/// selected hand cameras the rig's.
pub fn check_config(rig: &Rig, cfg: &ControllerConfig) -> Result<(), ControllerError> {
    if let Some(sel) = &cfg.hand_cameras
        && let Some(name) = sel
            .iter()
            .find(|n| !rig.cameras_of(CameraKind::Hand).any(|c| &c.name == *n))
    {
        return Err(ControllerError::UnknownHandCamera {
            rig: rig.name.clone(),
            camera: name.clone(),
        });
    }
    check_values(cfg)
}

/// Every numeric field's path and the rule its value must satisfy (e.g.
/// `offset.max_total_rad`, `finite and > 0`; the components of gravity as
/// `filter.model.gravity[0]` ...), for documentation and editors.
pub fn field_rules() -> Vec<(&'static str, &'static str)> {
    let mut c = ControllerConfig::default();
    numbers_mut(&mut c)
        .into_iter()
        .map(|n| (n.path, n.rule.text()))
        .collect()
}

/// Checks every numeric field: finite and in range (the error names the
/// first field that is not, by its path), and the hand camera list: not
/// empty, no name twice. Needs no rig: what a settings file can be
/// checked for on its own.
pub fn check_values(cfg: &ControllerConfig) -> Result<(), ControllerError> {
    check_hand_camera_list(cfg.hand_cameras.as_deref())?;
    let mut c = cfg.clone();
    for n in numbers_mut(&mut c) {
        let value = n.value.get();
        if !n.rule.holds(value) {
            return Err(ControllerError::Config {
                field: n.path,
                value,
                rule: n.rule.text(),
            });
        }
    }
    Ok(())
}

/// A hand camera list names each camera once and is not empty (`None`,
/// every camera, is fine).
fn check_hand_camera_list(list: Option<&[String]>) -> Result<(), ControllerError> {
    let Some(list) = list else { return Ok(()) };
    if list.is_empty() {
        return Err(ControllerError::NoHandCameras);
    }
    for (index, camera) in list.iter().enumerate() {
        if list[..index].contains(camera) {
            return Err(ControllerError::RepeatedHandCamera {
                camera: camera.clone(),
                index,
            });
        }
    }
    Ok(())
}

/// Checks the selected hand cameras against a bundle: each must be in it
/// and solved (a camera `unsolved` there carries only the rig's nominal
/// values). Without a selection the controller uses what the bundle has.
pub fn check_against_bundle(
    bundle: &Bundle,
    cfg: &ControllerConfig,
) -> Result<(), ControllerError> {
    for name in cfg.hand_cameras.iter().flatten() {
        let problem = match bundle.camera(name) {
            None => "is not in the bundle",
            Some(c) if c.status == CameraStatus::Unsolved => "is unsolved in the bundle",
            Some(_) => continue,
        };
        return Err(ControllerError::HandCameraNotUsable {
            rig: bundle.rig.name.clone(),
            camera: name.clone(),
            problem,
        });
    }
    Ok(())
}
