//! The controller's settings, their validation, and the errors of building
//! a controller.
//!
//! [`check_config`] checks every numeric field (the filter's and the
//! offset limits' included) before anything is built, so the step never
//! meets a NaN limit or gain; an error names the field by its path
//! (`offset.max_total_rad`), the value and the rule it breaks.

use super::kalman::FilterOptions;
use super::offset::OffsetLimits;
use super::settings::settings;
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
        /// Hand cameras to use by name (`None`, `null` in a file: every hand
        /// camera the bundle has).
        pub hand_cameras: Option<Vec<String>>,
        /// Palm normal: 1 faces the incoming ball, 0 points up (see
        /// [`super::catch_planner::catch_normal`]).
        pub face_ball: f64,
        /// Stereo measurements older than this (s) are stale.
        pub stereo_max_age_s: f64,
        /// Hand-camera measurements older than this (s) are stale.
        pub hand_max_age_s: f64,
        /// Each hand camera's newest frame enters the stacked update while it
        /// is at most this much older than the newest frame of any camera (s):
        /// the cameras run on their own clocks, and only frames of several
        /// cameras together see the ball's depth.
        pub stack_window_s: f64,
        /// Largest stereo ray gap accepted (m).
        pub max_ray_gap_m: f64,
        /// Standard deviation of a stereo centroid (px, per axis): each
        /// triangulated position enters the filter with the covariance it
        /// implies (see [`super::triangulation::Stereo::covariance`]).
        pub stereo_centroid_std_px: f64,
        /// Weight of the orientation rows, in pixels per unit of `e` (eq. 14).
        pub orientation_weight_px: f64,
        /// Weight of a row holding the plan's turn about the palm normal (px
        /// per rad; 0 leaves it free as in eq. 11-14).
        pub yaw_weight_px: f64,
        /// Damping of eq. (10)/(14) in pixels per radian.
        pub damping_px_per_rad: f64,
        /// Largest joint step of one servo update (rad, per joint).
        pub max_servo_step_rad: f64,
        /// Pixel residuals larger than this mark a row inconsistent (rejected).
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
        pub replan_period_s: f64,
        /// No replanning closer than this to the catch (s).
        pub replan_stop_s: f64,
        /// No plan with less time than this to the catch (s).
        pub min_time_to_catch_s: f64,
        /// IK iterations of the first plan.
        pub ik_iterations: usize,
        /// IK iterations of a refresh (warm-started from the last `q_catch`;
        /// bounds the worst-case step time).
        pub replan_ik_iterations: usize,
        /// Accepted IK residual (m; the normal error in rad uses 10x this).
        pub ik_tolerance_m: f64,
        /// Prediction horizon for the catch point (s).
        pub horizon_s: f64,
        /// Largest joint acceleration a plan may ask for (rad/s^2, every
        /// joint); the velocity limits are the URDF's.
        pub max_joint_accel_rad_s2: f64,
        /// Back to waiting (ready for the next throw) this long after the
        /// planned catch time (s).
        pub settle_s: f64,
        /// While tracking, back to waiting when the stereo frames have
        /// contradicted the filter this long (s): none accepted since, and
        /// some rejected as outliers (a glitch that started the filter, or a
        /// new ball). A ball merely out of view is given up after
        /// [`super::kalman::MAX_GAP_S`] without a frame.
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

/// What a numeric field must satisfy.
#[derive(Debug, Clone, Copy)]
enum Rule {
    Finite,
    Positive,
    NonNegative,
    Unit,
    Iterations,
    Count,
}

impl Rule {
    fn holds(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Rule::Finite => true,
                Rule::Positive => v > 0.0,
                Rule::NonNegative => v >= 0.0,
                Rule::Unit => (0.0..=1.0).contains(&v),
                Rule::Iterations => (1.0..=MAX_IK_ITERATIONS as f64).contains(&v),
                Rule::Count => v >= 1.0,
            }
    }

    fn text(self) -> &'static str {
        match self {
            Rule::Finite => "finite",
            Rule::Positive => "finite and > 0",
            Rule::NonNegative => "finite and >= 0",
            Rule::Unit => "in [0, 1]",
            Rule::Iterations => "an integer in 1..=1000",
            Rule::Count => "an integer >= 1",
        }
    }
}

/// A numeric setting, by reference (what an editor changes).
pub enum Num<'a> {
    /// A real number.
    Real(&'a mut f64),
    /// A count.
    Count(&'a mut usize),
    /// A small count.
    Count32(&'a mut u32),
}

impl Num<'_> {
    /// The value (counts converted).
    pub fn get(&self) -> f64 {
        match self {
            Num::Real(v) => **v,
            Num::Count(v) => **v as f64,
            Num::Count32(v) => f64::from(**v),
        }
    }

    /// Sets the value; a count must be a whole number >= 0 that fits.
    pub fn set(self, x: f64) -> Result<(), String> {
        let whole = x.fract() == 0.0 && x >= 0.0;
        match self {
            Num::Real(v) => *v = x,
            Num::Count(v) if whole && x <= usize::MAX as f64 => *v = x as usize,
            Num::Count32(v) if whole && x <= f64::from(u32::MAX) => *v = x as u32,
            _ => return Err(format!("{x} is not a whole number >= 0")),
        }
        Ok(())
    }
}

/// One numeric setting: its path (`offset.max_total_rad`), value and rule.
pub struct NumberField<'a> {
    /// The field's path in [`ControllerConfig`].
    pub path: &'static str,
    /// Its value.
    pub value: Num<'a>,
    rule: Rule,
}

/// Every numeric setting of the configuration, the filter's and the
/// offset limits' included (destructured: a new field does not compile
/// until it is listed here with its rule; the rest are not numbers).
pub fn numbers_mut(c: &mut ControllerConfig) -> Vec<NumberField<'_>> {
    use Num::{Count, Count32, Real};
    use Rule::{Finite, Iterations, NonNegative, Positive, Unit};
    let ControllerConfig {
        filter,
        freeze_filter_after_convergence: _,
        servo: _,
        hand_cameras: _,
        latency_dx: _,
        offset,
        face_ball,
        stereo_max_age_s,
        hand_max_age_s,
        stack_window_s,
        max_ray_gap_m,
        stereo_centroid_std_px,
        orientation_weight_px,
        yaw_weight_px,
        damping_px_per_rad,
        max_servo_step_rad,
        max_residual_px,
        replan_period_s,
        replan_stop_s,
        min_time_to_catch_s,
        ik_iterations,
        replan_ik_iterations,
        ik_tolerance_m,
        horizon_s,
        max_joint_accel_rad_s2,
        settle_s,
        ball_lost_s,
    } = c;
    let FilterOptions {
        model,
        measurement_std_m,
        accel_noise,
        initial_velocity_std,
        gate_chi2,
        convergence_time_s,
        convergence_min_updates,
        convergence_velocity_std,
    } = filter;
    let OffsetLimits {
        max_step_rad,
        max_total_rad,
        max_rate_rad_s,
        extrapolate_s,
    } = offset;
    let [gx, gy, gz] = model.gravity.as_mut().each_mut();
    let f = |path, value, rule| NumberField { path, value, rule };
    vec![
        f("filter.model.gravity[0]", Real(gx), Finite),
        f("filter.model.gravity[1]", Real(gy), Finite),
        f("filter.model.gravity[2]", Real(gz), Finite),
        f(
            "filter.model.drag_per_m",
            Real(&mut model.drag_per_m),
            NonNegative,
        ),
        f(
            "filter.measurement_std_m",
            Real(measurement_std_m),
            Positive,
        ),
        f("filter.accel_noise", Real(accel_noise), NonNegative),
        f(
            "filter.initial_velocity_std",
            Real(initial_velocity_std),
            Positive,
        ),
        f("filter.gate_chi2", Real(gate_chi2), Positive),
        f(
            "filter.convergence_time_s",
            Real(convergence_time_s),
            NonNegative,
        ),
        f(
            "filter.convergence_min_updates",
            Count32(convergence_min_updates),
            Rule::Count,
        ),
        f(
            "filter.convergence_velocity_std",
            Real(convergence_velocity_std),
            Positive,
        ),
        f("offset.max_step_rad", Real(max_step_rad), Positive),
        f("offset.max_total_rad", Real(max_total_rad), Positive),
        f("offset.max_rate_rad_s", Real(max_rate_rad_s), Positive),
        f("offset.extrapolate_s", Real(extrapolate_s), NonNegative),
        f("face_ball", Real(face_ball), Unit),
        f("stereo_max_age_s", Real(stereo_max_age_s), Positive),
        f("hand_max_age_s", Real(hand_max_age_s), Positive),
        f("stack_window_s", Real(stack_window_s), Positive),
        f("max_ray_gap_m", Real(max_ray_gap_m), Positive),
        f(
            "stereo_centroid_std_px",
            Real(stereo_centroid_std_px),
            Positive,
        ),
        f(
            "orientation_weight_px",
            Real(orientation_weight_px),
            NonNegative,
        ),
        f("yaw_weight_px", Real(yaw_weight_px), NonNegative),
        f("damping_px_per_rad", Real(damping_px_per_rad), Positive),
        f("max_servo_step_rad", Real(max_servo_step_rad), Positive),
        f("max_residual_px", Real(max_residual_px), Positive),
        f("replan_period_s", Real(replan_period_s), Positive),
        f("replan_stop_s", Real(replan_stop_s), NonNegative),
        f(
            "min_time_to_catch_s",
            Real(min_time_to_catch_s),
            NonNegative,
        ),
        f("ik_iterations", Count(ik_iterations), Iterations),
        f(
            "replan_ik_iterations",
            Count(replan_ik_iterations),
            Iterations,
        ),
        f("ik_tolerance_m", Real(ik_tolerance_m), Positive),
        f("horizon_s", Real(horizon_s), Positive),
        f(
            "max_joint_accel_rad_s2",
            Real(max_joint_accel_rad_s2),
            Positive,
        ),
        f("settle_s", Real(settle_s), NonNegative),
        f("ball_lost_s", Real(ball_lost_s), Positive),
    ]
}

/// Checks the configuration: every numeric field finite and in range (the
/// error names the first field that is not), the selected hand cameras the
/// rig's.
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
/// first field that is not, by its path). Needs no rig: what a settings
/// file can be checked for on its own.
pub fn check_values(cfg: &ControllerConfig) -> Result<(), ControllerError> {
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
