//! The embedded catch controller (paper sec. 4): runs at 1 kHz on a
//! calibration bundle and the rig.
//!
//! Per step ([`CatchController::step`]):
//! 1. the stereo pair's centroids are undistorted with the bundle's lenses
//!    and triangulated ([`triangulation`]); the ball filter ([`kalman`])
//!    fuses them (position, velocity, gravity, optional drag), each with
//!    the covariance its centroid noise gives through the pair's geometry;
//! 2. once the filter converges, the catch point and time are where the
//!    predicted flight meets the rig's catch region, with the palm facing
//!    the ball; an allocation-free IK gives `q_catch` and a quintic joint
//!    trajectory runs there ([`catch_planner`], [`trajectory`]); with an
//!    unfrozen filter the plan is refreshed periodically;
//! 3. every hand camera that sees the ball adds two rows to the stacked
//!    image Jacobian, plus the orientation rows (eq. 1-14, [`servo`]); the
//!    damped least-squares step gives the corrected configuration, turned
//!    into an offset from the plan that holds through dropouts (eq. 15-16,
//!    [`offset`]);
//! 4. the command `q_plan(t) + offset` is clamped into the joint position
//!    limits and rate-limited to the joint velocity limits.
//!
//! Reading of eq. (10) (see the project's NOTES): `m_d` is the projection
//! of the estimate `x_hat(t_img)` with the arm at the uncorrected plan
//! `q_plan(t_img)`, `m_all` the measured centroids (undistorted) taken with
//! the arm at `q(t_img)`; both belong to the image time, so the latency
//! term `J_b dx` of eq. (10) is zero here: latency is absorbed by
//! evaluating the plan and the joint history at `t_img`, and the resulting
//! offset is applied now.
//!
//! The step allocates nothing, does no I/O and cannot panic: every buffer
//! is made in [`CatchController::new`], fixed-size types everywhere else;
//! non-finite, stale or inconsistent measurements are rejected and counted.
//!
//! Depends only on the bundle, kinematics, camera, geometry and rig.

pub mod catch_planner;
pub mod centroid;
pub mod kalman;
pub mod offset;
pub mod servo;
pub mod trajectory;
pub mod triangulation;

use nalgebra::{Matrix6xX, Point3, SVector, Vector2};

use crate::bundle::Bundle;
use crate::camera::CameraModel;
use crate::geometry::{Iso3, Vec3};
use crate::kinematics::Chain;
use crate::rig::{CameraKind, Rig};
use catch_planner::{CatchPoint, NormalIk, Region, find_catch};
use kalman::{BallFilter, FilterOptions};
use offset::{Offset, OffsetLimits};
use servo::{DampedLeastSquares, Pinhole, ServoCamera, camera_rows, orientation_jacobian};
use trajectory::{JointState, Quintic};
use triangulation::{Stereo, StereoCamera};

/// Largest number of arm joints the controller handles.
pub const MAX_DOF: usize = 8;
/// Length of the joint history (steps): measurements older than this many
/// steps cannot be used.
pub const HISTORY: usize = 512;

/// A joint vector (the first `dof` entries are used, the rest are 0).
pub type JointVec = SVector<f64, MAX_DOF>;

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
    /// A configuration value is out of range.
    #[error("controller configuration: {0}")]
    Config(String),
}

/// Controller settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// The ball filter.
    pub filter: FilterOptions,
    /// Stop fusing stereo measurements once the filter has converged
    /// (prediction only), as in the paper's experiment.
    pub freeze_filter_after_convergence: bool,
    /// Visual servoing from the hand cameras on or off.
    pub servo: bool,
    /// Hand cameras to use by name (`None`: all the bundle has).
    pub hand_cameras: Option<Vec<String>>,
    /// Palm normal: 1 faces the incoming ball, 0 points up (see
    /// [`catch_planner::catch_normal`]).
    pub face_ball: f64,
    /// Stereo measurements older than this (s) are stale.
    pub stereo_max_age_s: f64,
    /// Hand-camera measurements older than this (s) are stale.
    pub hand_max_age_s: f64,
    /// Largest stereo ray gap accepted (m).
    pub max_ray_gap_m: f64,
    /// Standard deviation of a stereo centroid (px, per axis): each
    /// triangulated position enters the filter with the covariance it
    /// implies (see [`triangulation::Stereo::covariance`]).
    pub stereo_centroid_std_px: f64,
    /// Weight of the orientation rows, in pixels per unit of `e` (eq. 14).
    pub orientation_weight_px: f64,
    /// Damping of eq. (10)/(14) in pixels per radian.
    pub damping_px_per_rad: f64,
    /// Largest joint step of one servo update (rad, per joint).
    pub max_servo_step_rad: f64,
    /// Pixel residuals larger than this mark a row inconsistent (rejected).
    pub max_residual_px: f64,
    /// Limits of the correction offset.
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
            max_ray_gap_m: 0.1,
            stereo_centroid_std_px: 0.2,
            orientation_weight_px: 200.0,
            damping_px_per_rad: 5.0,
            max_servo_step_rad: 0.05,
            max_residual_px: 120.0,
            offset: OffsetLimits::default(),
            replan_period_s: 0.02,
            replan_stop_s: 0.15,
            min_time_to_catch_s: 0.1,
            ik_iterations: 60,
            replan_ik_iterations: 6,
            ik_tolerance_m: 2e-3,
            horizon_s: 2.0,
        }
    }
}

/// One stereo frame's ball centroids (distorted pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoMeasurement {
    /// Exposure time (s, controller clock).
    pub t_img: f64,
    /// Left camera centroid.
    pub uv_left: [f64; 2],
    /// Right camera centroid.
    pub uv_right: [f64; 2],
}

/// One hand camera's ball centroid (distorted pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandMeasurement {
    /// Index into [`CatchController::hand_camera_names`] (the rig's hand
    /// cameras, in rig order).
    pub camera: usize,
    /// Exposure time (s, controller clock).
    pub t_img: f64,
    /// Centroid.
    pub uv: [f64; 2],
}

/// The inputs of one 1 kHz step.
#[derive(Debug, Clone, Copy)]
pub struct StepInput<'a> {
    /// Now (s).
    pub t: f64,
    /// Measured joint positions (`dof` values).
    pub q: &'a [f64],
    /// A new stereo frame, if one arrived.
    pub stereo: Option<StereoMeasurement>,
    /// Hand-camera frames that arrived.
    pub hand: &'a [HandMeasurement],
}

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No ball yet: holding the start pose.
    Waiting,
    /// Tracking the ball until the filter converges.
    Tracking,
    /// Running the catch trajectory (with servoing).
    Catching,
}

/// Counts of measurements rejected in one step, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Rejections {
    /// Non-finite numbers (also a non-finite joint measurement or time).
    pub non_finite: u32,
    /// Too old, from the future, or already used.
    pub stale: u32,
    /// A camera the controller does not know (not in the bundle, not
    /// selected, or out of range).
    pub unknown_camera: u32,
    /// Geometry: the ball behind the camera, no triangulation, a pixel
    /// that cannot be undistorted, a filter outlier.
    pub geometry: u32,
    /// A residual beyond [`ControllerConfig::max_residual_px`].
    pub inconsistent: u32,
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Joint position command (finite, within limits).
    pub q_cmd: JointVec,
    /// Joint velocity feed-forward (finite, within velocity limits).
    pub qd_cmd: JointVec,
    /// Phase after the step.
    pub phase: Phase,
    /// Hand cameras whose rows entered a servo update this step.
    pub cameras_used: u32,
    /// Whether the offset was re-measured this step.
    pub corrected: bool,
    /// Rejected measurements.
    pub rejected: Rejections,
}

#[derive(Debug, Clone, Copy)]
struct HandCam {
    model: CameraModel,
    servo: ServoCamera,
}

#[derive(Debug, Clone, Copy)]
struct HistoryEntry {
    t: f64,
    q: JointVec,
    q_plan: JointVec,
}

/// The catch controller. Build with [`CatchController::new`], then call
/// [`CatchController::step`] every millisecond.
#[derive(Debug, Clone)]
pub struct CatchController {
    cfg: ControllerConfig,
    arm: Chain,
    dof: usize,
    lower: JointVec,
    upper: JointVec,
    vmax: JointVec,
    region: Region,
    stereo: Stereo,
    hand_names: Vec<String>,
    hand: Vec<Option<HandCam>>,
    filter: BallFilter,
    frozen: bool,
    phase: Phase,
    traj: Quintic,
    catch: Option<CatchPoint>,
    q_catch: JointVec,
    t_plan: f64,
    ik: NormalIk,
    jac: Matrix6xX<f64>,
    dls: DampedLeastSquares,
    offset: Offset,
    history: Vec<HistoryEntry>,
    head: usize,
    filled: usize,
    started: bool,
    t_last: f64,
    q_cmd: JointVec,
    last_stereo_t: f64,
    last_hand_t: f64,
    first_correction_t: Option<f64>,
    t_converged: Option<f64>,
}

fn joint_vec(v: &[f64], fill: f64) -> JointVec {
    JointVec::from_fn(|i, _| v.get(i).copied().unwrap_or(fill))
}

/// A rig that lacks what the controller needs.
fn rig_err(rig: &Rig, message: String) -> ControllerError {
    ControllerError::Rig {
        rig: rig.name.clone(),
        message,
    }
}

/// The arm's number of joints, 1..=[`MAX_DOF`].
fn arm_dof(rig: &Rig) -> Result<usize, ControllerError> {
    let dof = rig.arm.dof();
    if dof == 0 || dof > MAX_DOF {
        return Err(rig_err(
            rig,
            format!("the arm has {dof} joints; the controller handles 1..={MAX_DOF}"),
        ));
    }
    Ok(dof)
}

/// The rig's catch region.
fn catch_region(rig: &Rig) -> Result<Region, ControllerError> {
    rig.catch_region
        .map(|r| Region {
            min: Vec3::from(r.min_m),
            max: Vec3::from(r.max_m),
        })
        .ok_or_else(|| rig_err(rig, "no catch_region".into()))
}

/// The first two external cameras of the rig, with the bundle's lenses and
/// world poses.
fn stereo_pair(
    rig: &Rig,
    bundle: &Bundle,
) -> Result<(StereoCamera, StereoCamera), ControllerError> {
    let ext: Vec<_> = rig.cameras_of(CameraKind::External).collect();
    if ext.len() < 2 {
        return Err(rig_err(
            rig,
            format!("needs two external cameras, has {}", ext.len()),
        ));
    }
    let mut pair = [None, None];
    for (slot, c) in pair.iter_mut().zip(&ext) {
        let cc = bundle
            .calibrated_camera(rig, &c.name)
            .map_err(|e| ControllerError::Bundle {
                rig: rig.name.clone(),
                camera: c.name.clone(),
                message: e.to_string(),
            })?;
        *slot = Some(StereoCamera {
            model: cc.model,
            world_from_cam: cc.parent_from_cam,
        });
    }
    let [Some(left), Some(right)] = pair else {
        return Err(rig_err(rig, "stereo pair incomplete".into()));
    };
    Ok((left, right))
}

/// The configuration: selected hand cameras are the rig's, gains, ages,
/// horizon and ray gap in range.
fn check_config(rig: &Rig, cfg: &ControllerConfig) -> Result<(), ControllerError> {
    if let Some(sel) = &cfg.hand_cameras {
        for name in sel {
            if !rig.cameras_of(CameraKind::Hand).any(|c| &c.name == name) {
                return Err(ControllerError::Config(format!(
                    "hand camera `{name}` is not a hand camera of rig {}",
                    rig.name
                )));
            }
        }
    }
    let check = |name: &str, v: f64, ok: bool| {
        if v.is_finite() && ok {
            Ok(())
        } else {
            Err(ControllerError::Config(format!(
                "{name} = {v} is out of range"
            )))
        }
    };
    check(
        "damping_px_per_rad",
        cfg.damping_px_per_rad,
        cfg.damping_px_per_rad > 0.0,
    )?;
    check(
        "orientation_weight_px",
        cfg.orientation_weight_px,
        cfg.orientation_weight_px >= 0.0,
    )?;
    check(
        "max_servo_step_rad",
        cfg.max_servo_step_rad,
        cfg.max_servo_step_rad > 0.0,
    )?;
    check(
        "hand_max_age_s",
        cfg.hand_max_age_s,
        cfg.hand_max_age_s > 0.0,
    )?;
    check(
        "stereo_max_age_s",
        cfg.stereo_max_age_s,
        cfg.stereo_max_age_s > 0.0,
    )?;
    check("horizon_s", cfg.horizon_s, cfg.horizon_s > 0.0)?;
    check("max_ray_gap_m", cfg.max_ray_gap_m, cfg.max_ray_gap_m > 0.0)?;
    check(
        "stereo_centroid_std_px",
        cfg.stereo_centroid_std_px,
        cfg.stereo_centroid_std_px > 0.0,
    )
}

/// The rig's hand cameras in rig order: their names, and each one's lens
/// and `tool_from_cam` if the bundle has it and it is selected.
fn hand_cameras(
    rig: &Rig,
    bundle: &Bundle,
    cfg: &ControllerConfig,
) -> (Vec<String>, Vec<Option<HandCam>>) {
    let mut hand_names = Vec::new();
    let mut hand = Vec::new();
    for c in rig.cameras_of(CameraKind::Hand) {
        hand_names.push(c.name.clone());
        let selected = cfg
            .hand_cameras
            .as_ref()
            .is_none_or(|s| s.iter().any(|n| n == &c.name));
        let cam = if selected {
            bundle
                .calibrated_camera(rig, &c.name)
                .ok()
                .map(|cc| HandCam {
                    model: cc.model,
                    servo: ServoCamera {
                        pinhole: Pinhole::of(&cc.model),
                        tool_from_cam: cc.parent_from_cam,
                    },
                })
        } else {
            None
        };
        hand.push(cam);
    }
    (hand_names, hand)
}

/// Lower and upper position limits and velocity limits of the first `dof`
/// joints (a missing or unusable velocity limit is 1 rad/s; unused entries
/// 0).
fn joint_limits(arm: &Chain, dof: usize) -> (JointVec, JointVec, JointVec) {
    let lower = joint_vec(arm.lower_limits(), 0.0);
    let upper = joint_vec(arm.upper_limits(), 0.0);
    let vmax = JointVec::from_fn(|i, _| {
        arm.velocity_limits()
            .get(i)
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0)
            .unwrap_or(if i < dof { 1.0 } else { 0.0 })
    });
    (lower, upper, vmax)
}

impl CatchController {
    /// Builds the controller for `rig` on the calibration `bundle`.
    ///
    /// The bundle must have both external cameras; hand cameras it lacks
    /// (or that are not selected) are unavailable and their measurements
    /// rejected. Allocates every buffer the step uses.
    pub fn new(
        rig: &Rig,
        bundle: &Bundle,
        cfg: ControllerConfig,
    ) -> Result<CatchController, ControllerError> {
        let dof = arm_dof(rig)?;
        let region = catch_region(rig)?;
        let (left, right) = stereo_pair(rig, bundle)?;
        check_config(rig, &cfg)?;
        let (max_gap, centroid_std_px) = (cfg.max_ray_gap_m, cfg.stereo_centroid_std_px);
        let (hand_names, hand) = hand_cameras(rig, bundle, &cfg);
        let (lower, upper, vmax) = joint_limits(&rig.arm, dof);
        let mut home = joint_vec(&rig.home_joints, 0.0);
        for i in 0..MAX_DOF {
            home[i] = home[i].clamp(lower[i], upper[i]);
        }
        let entry = HistoryEntry {
            t: f64::NEG_INFINITY,
            q: home,
            q_plan: home,
        };
        Ok(CatchController {
            filter: BallFilter::new(cfg.filter),
            offset: Offset::new(dof, cfg.offset),
            cfg,
            ik: NormalIk::new(&rig.arm),
            jac: Matrix6xX::zeros(dof),
            arm: rig.arm.clone(),
            dof,
            lower,
            upper,
            vmax,
            region,
            stereo: Stereo {
                left,
                right,
                max_gap_m: max_gap,
                centroid_std_px,
            },
            hand_names,
            hand,
            frozen: false,
            phase: Phase::Waiting,
            traj: Quintic::hold(0.0, &home),
            catch: None,
            q_catch: home,
            t_plan: f64::NEG_INFINITY,
            dls: DampedLeastSquares::new(dof),
            history: vec![entry; HISTORY],
            head: 0,
            filled: 0,
            started: false,
            t_last: 0.0,
            q_cmd: home,
            last_stereo_t: f64::NEG_INFINITY,
            last_hand_t: f64::NEG_INFINITY,
            first_correction_t: None,
            t_converged: None,
        })
    }

    /// The rig's hand cameras in rig order (the index space of
    /// [`HandMeasurement::camera`]).
    pub fn hand_camera_names(&self) -> &[String] {
        &self.hand_names
    }

    /// Whether hand camera `i` is usable (in the bundle and selected).
    pub fn hand_camera_available(&self, i: usize) -> bool {
        self.hand.get(i).is_some_and(|c| c.is_some())
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The ball filter.
    pub fn filter(&self) -> &BallFilter {
        &self.filter
    }

    /// The planned catch point, once planned.
    pub fn catch_point(&self) -> Option<&CatchPoint> {
        self.catch.as_ref()
    }

    /// The uncorrected catch configuration `q_catch` of the current plan.
    pub fn q_catch(&self) -> &JointVec {
        &self.q_catch
    }

    /// The correction offset (eq. 15-16).
    pub fn offset(&self) -> &Offset {
        &self.offset
    }

    /// Time of the first servo correction.
    pub fn first_correction_time(&self) -> Option<f64> {
        self.first_correction_t
    }

    /// Time the filter converged (the first plan).
    pub fn convergence_time(&self) -> Option<f64> {
        self.t_converged
    }

    /// The uncorrected plan at `t`.
    pub fn plan_at(&self, t: f64) -> JointState {
        self.traj.eval(t)
    }

    /// The last command.
    pub fn last_command(&self) -> &JointVec {
        &self.q_cmd
    }

    fn output(&self, qd: JointVec, rejected: Rejections, used: u32, corrected: bool) -> StepOutput {
        StepOutput {
            q_cmd: self.q_cmd,
            qd_cmd: qd,
            phase: self.phase,
            cameras_used: used,
            corrected,
            rejected,
        }
    }

    /// One control step at time `input.t` (see the module docs). Never
    /// allocates, never panics; the command is finite, within the joint
    /// position limits, and moves at most `velocity_limit * dt` from the
    /// previous one.
    pub fn step(&mut self, input: &StepInput) -> StepOutput {
        let mut rej = Rejections::default();
        let t = input.t;
        if !t.is_finite() || (self.started && t < self.t_last) {
            rej.non_finite += 1;
            return self.output(JointVec::zeros(), rej, 0, false);
        }
        let dt = if self.started { t - self.t_last } else { 0.0 };
        if !self.started {
            self.traj = Quintic::hold(t, &self.q_cmd);
        }
        let q_ok =
            input.q.len() >= self.dof && input.q.iter().take(self.dof).all(|v| v.is_finite());
        let q_meas = if q_ok {
            joint_vec(input.q.get(..self.dof).unwrap_or(&[]), 0.0)
        } else {
            rej.non_finite += 1;
            self.q_cmd
        };
        if !self.started {
            // Start from where the arm is (within limits).
            if q_ok {
                self.q_cmd = self.clamp_position(&q_meas);
                self.traj = Quintic::hold(t, &self.q_cmd);
            }
            self.started = true;
        }
        self.t_last = t;

        // 1. Stereo -> filter.
        if let Some(s) = input.stereo {
            self.stereo_update(t, &s, &mut rej);
        }
        if self.frozen {
            self.filter.predict(t);
        }

        // 2. Planning.
        self.advance_phase(t, &q_meas);
        let plan = self.traj.eval(t);
        self.push_history(t, &q_meas, &plan.q);

        // 3. Servo.
        let mut used = 0;
        let mut corrected = false;
        if self.cfg.servo && self.phase == Phase::Catching && !input.hand.is_empty() {
            (used, corrected) = self.servo_update(t, input.hand, &mut rej);
        } else {
            for h in input.hand {
                if self.hand.get(h.camera).is_none_or(|c| c.is_none()) {
                    rej.unknown_camera += 1;
                }
            }
        }
        self.offset.advance(t, dt);

        // 4. Command: plan + offset, then the safety limits.
        let (q_new, qd) = self.limit_command(&plan, dt);
        self.q_cmd = self.clamp_position(&q_new);
        self.output(qd, rej, used, corrected)
    }

    /// Step 2: waiting -> tracking once the filter has a ball, tracking ->
    /// catching at the first plan after convergence (freezing the filter if
    /// so configured), periodic replanning while catching.
    fn advance_phase(&mut self, t: f64, q_meas: &JointVec) {
        match self.phase {
            Phase::Waiting => {
                if self.filter.is_initialised() {
                    self.phase = Phase::Tracking;
                }
            }
            Phase::Tracking => {
                if self.filter.converged() && t - self.t_plan >= 0.01 && self.plan(t, q_meas) {
                    self.phase = Phase::Catching;
                    self.t_converged = Some(t);
                    if self.cfg.freeze_filter_after_convergence {
                        self.frozen = true;
                    }
                }
            }
            Phase::Catching => {
                let before_catch = self.catch.is_some_and(|c| t < c.t - self.cfg.replan_stop_s);
                if !self.frozen && before_catch && t - self.t_plan >= self.cfg.replan_period_s {
                    self.plan(t, q_meas);
                }
            }
        }
    }

    /// Step 4: the plan plus the offset within the position limits, moving
    /// at most `velocity_limit * dt` from the last command, and the
    /// velocity feed-forward within the velocity limits (unused joints 0).
    /// Returns the command before its final position clamp, and the
    /// feed-forward.
    fn limit_command(&self, plan: &JointState, dt: f64) -> (JointVec, JointVec) {
        let want = self.offset.correct(&plan.q);
        let mut q_new = self.clamp_position(&want);
        let mut qd = plan.qd;
        for i in 0..MAX_DOF {
            let step = if dt > 0.0 { self.vmax[i] * dt } else { 0.0 };
            let d = q_new[i] - self.q_cmd[i];
            if !d.is_finite() {
                q_new[i] = self.q_cmd[i];
            } else {
                q_new[i] = self.q_cmd[i] + d.clamp(-step, step);
            }
            qd[i] = if qd[i].is_finite() {
                qd[i].clamp(-self.vmax[i], self.vmax[i])
            } else {
                0.0
            };
            if i >= self.dof {
                q_new[i] = 0.0;
                qd[i] = 0.0;
            }
        }
        (q_new, qd)
    }

    fn clamp_position(&self, q: &JointVec) -> JointVec {
        JointVec::from_fn(|i, _| {
            let v = if q[i].is_finite() {
                q[i]
            } else {
                self.q_cmd[i]
            };
            v.clamp(self.lower[i], self.upper[i])
        })
    }

    fn stereo_update(&mut self, t: f64, s: &StereoMeasurement, rej: &mut Rejections) {
        let all = [
            s.t_img,
            s.uv_left[0],
            s.uv_left[1],
            s.uv_right[0],
            s.uv_right[1],
        ];
        if !all.iter().all(|v| v.is_finite()) {
            rej.non_finite += 1;
            return;
        }
        let age = t - s.t_img;
        if !(age >= 0.0 && age <= self.cfg.stereo_max_age_s) || s.t_img <= self.last_stereo_t {
            rej.stale += 1;
            return;
        }
        self.last_stereo_t = s.t_img;
        if self.frozen {
            return;
        }
        let uv_l = Vector2::new(s.uv_left[0], s.uv_left[1]);
        let uv_r = Vector2::new(s.uv_right[0], s.uv_right[1]);
        match self.stereo.triangulate(&uv_l, &uv_r) {
            Ok(tri) => match self.filter.update(s.t_img, &tri.p, &tri.cov_m2) {
                Ok(()) => {}
                Err(kalman::Rejection::Stale) => rej.stale += 1,
                Err(kalman::Rejection::NonFinite) => rej.non_finite += 1,
                Err(kalman::Rejection::Outlier) => rej.geometry += 1,
            },
            Err(_) => rej.geometry += 1,
        }
    }

    /// Plans (or refreshes) the catch: point, IK, quintic. Returns success.
    fn plan(&mut self, t: f64, q_meas: &JointVec) -> bool {
        self.t_plan = t;
        let (p, v) = self.filter.predict_at(t);
        let Some(cp) = find_catch(
            &self.cfg.filter.model,
            t,
            &p,
            &v,
            &self.region,
            self.cfg.horizon_s,
            1e-3,
            self.cfg.face_ball,
        ) else {
            return false;
        };
        if cp.t - t < self.cfg.min_time_to_catch_s {
            return false;
        }
        let (seed, iterations) = if self.catch.is_some() {
            (self.q_catch, self.cfg.replan_ik_iterations)
        } else {
            (*q_meas, self.cfg.ik_iterations)
        };
        let sol = self.ik.solve(&self.arm, &cp.p, &cp.z, &seed, iterations);
        if !(sol.position_error_m <= self.cfg.ik_tolerance_m
            && sol.normal_error_rad <= 10.0 * self.cfg.ik_tolerance_m)
        {
            return false;
        }
        let start = if self.catch.is_some() {
            self.traj.eval(t)
        } else {
            JointState {
                q: self.q_cmd,
                qd: JointVec::zeros(),
                qdd: JointVec::zeros(),
            }
        };
        self.traj = Quintic::new(t, cp.t - t, &start, &sol.q);
        self.q_catch = sol.q;
        self.catch = Some(cp);
        true
    }

    fn push_history(&mut self, t: f64, q: &JointVec, q_plan: &JointVec) {
        self.head = (self.head + 1) % HISTORY;
        if let Some(e) = self.history.get_mut(self.head) {
            *e = HistoryEntry {
                t,
                q: *q,
                q_plan: *q_plan,
            };
        }
        self.filled = (self.filled + 1).min(HISTORY);
    }

    /// The joint measurement and plan nearest to `t` in the history.
    fn history_at(&self, t: f64) -> Option<(JointVec, JointVec)> {
        let mut best: Option<(f64, &HistoryEntry)> = None;
        for k in 0..self.filled {
            let idx = (self.head + HISTORY - k) % HISTORY;
            let e = self.history.get(idx)?;
            let d = (e.t - t).abs();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, e));
            }
            if e.t < t {
                break; // older entries are farther
            }
        }
        match best {
            Some((d, e)) if d <= 1.5e-3 => Some((e.q, e.q_plan)),
            _ => None,
        }
    }

    fn servo_update(
        &mut self,
        t: f64,
        hand: &[HandMeasurement],
        rej: &mut Rejections,
    ) -> (u32, bool) {
        // The newest usable image time: one stacked update per image.
        let t_img = self.newest_image_time(t, hand);
        let history = if t_img.is_finite() {
            self.history_at(t_img)
        } else {
            None
        };
        let Some((q_img, q_plan_img)) = history else {
            for h in hand {
                self.classify_reject(h, rej);
            }
            return (0, false);
        };
        let (x_hat, _) = self.filter.predict_at(t_img);
        let n = self.dof;
        let qs = q_img.as_slice().get(..n).unwrap_or(&[]);
        let world_from_tool = self.arm.jacobian_into(qs, &mut self.jac);
        let world_from_tool_plan = self
            .arm
            .forward(q_plan_img.as_slice().get(..n).unwrap_or(&[]));
        self.dls.clear();
        let mut used = 0;
        for h in hand {
            let frames = (&world_from_tool, &world_from_tool_plan);
            if self.add_camera_rows(h, t_img, frames, &x_hat, rej) {
                used += 1;
            }
        }
        if used == 0 {
            return (0, false);
        }
        self.last_hand_t = t_img;
        // Orientation rows (eq. 11-14): keep the plan's palm normal.
        let z_d = world_from_tool_plan.rotation * Vec3::z();
        let z = world_from_tool.rotation * Vec3::z();
        let e = servo::orientation_error(&z_d, &z);
        let je = orientation_jacobian(&z_d, &z, &self.jac);
        let w = self.cfg.orientation_weight_px;
        self.dls.add_rows(&je, &(-e), w * w);
        let Some(mut dq) = self.dls.solve(self.cfg.damping_px_per_rad) else {
            return (0, false);
        };
        let big = dq.amax();
        if big > self.cfg.max_servo_step_rad {
            dq *= self.cfg.max_servo_step_rad / big;
        }
        let ok = self.offset.measure(t_img, &(q_img + dq), &q_plan_img);
        if ok && self.first_correction_t.is_none() {
            self.first_correction_t = Some(t);
        }
        (used, ok)
    }

    /// The newest exposure time among `hand` of a usable camera, fresh (not
    /// older than the age limit, newer than the last update) and finite
    /// (`-inf` if none).
    fn newest_image_time(&self, t: f64, hand: &[HandMeasurement]) -> f64 {
        let mut t_img = f64::NEG_INFINITY;
        for h in hand {
            let ok_cam = self.hand.get(h.camera).is_some_and(|c| c.is_some());
            let fresh = h.t_img.is_finite()
                && t - h.t_img >= 0.0
                && t - h.t_img <= self.cfg.hand_max_age_s
                && h.t_img > self.last_hand_t;
            if ok_cam && fresh && h.uv.iter().all(|v| v.is_finite()) {
                t_img = t_img.max(h.t_img);
            }
        }
        t_img
    }

    /// Adds the two image rows of measurement `h` (eq. 10) to the damped
    /// least squares: the Jacobian at the measured joints (`frames.0`,
    /// `world_from_tool` at `t_img`, with `self.jac`), the residual between
    /// the estimate projected at the plan (`frames.1`) and the undistorted
    /// centroid. `false` (counted in `rej`) if the measurement is rejected.
    fn add_camera_rows(
        &mut self,
        h: &HandMeasurement,
        t_img: f64,
        (world_from_tool, world_from_tool_plan): (&Iso3, &Iso3),
        x_hat: &Vec3,
        rej: &mut Rejections,
    ) -> bool {
        let cam = match self.hand.get(h.camera) {
            Some(Some(c)) => *c,
            _ => {
                rej.unknown_camera += 1;
                return false;
            }
        };
        if !(h.uv.iter().all(|v| v.is_finite()) && h.t_img.is_finite()) {
            rej.non_finite += 1;
            return false;
        }
        if (h.t_img - t_img).abs() > 1.5e-3 {
            rej.stale += 1;
            return false;
        }
        let Ok(m_all) = cam.model.undistort_pixel(&Vector2::new(h.uv[0], h.uv[1])) else {
            rej.geometry += 1;
            return false;
        };
        let Some(rows) = camera_rows(&cam.servo, world_from_tool, &self.jac, x_hat) else {
            rej.geometry += 1;
            return false;
        };
        let plan_cam = world_from_tool_plan * cam.servo.tool_from_cam;
        let x_c_plan = (plan_cam.inverse() * Point3::from(*x_hat)).coords;
        let Some(m_d) = cam.servo.pinhole.project(&x_c_plan) else {
            rej.geometry += 1;
            return false;
        };
        let r = m_d - m_all;
        if !(r.norm().is_finite() && r.norm() <= self.cfg.max_residual_px) {
            rej.inconsistent += 1;
            return false;
        }
        self.dls.add_rows(&rows.j_m, &r, 1.0)
    }

    fn classify_reject(&self, h: &HandMeasurement, rej: &mut Rejections) {
        if self.hand.get(h.camera).is_none_or(|c| c.is_none()) {
            rej.unknown_camera += 1;
        } else if !(h.uv.iter().all(|v| v.is_finite()) && h.t_img.is_finite()) {
            rej.non_finite += 1;
        } else {
            // Too old, from the future, already used, or no joint history.
            rej.stale += 1;
        }
    }
}

/// The world pose of the tool for a joint vector (convenience).
pub fn world_from_tool(arm: &Chain, q: &JointVec) -> Iso3 {
    arm.forward(q.as_slice().get(..arm.dof()).unwrap_or(&[]))
}

/// The default rig for tests.
#[cfg(test)]
pub(crate) fn test_rig() -> Rig {
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/chiba-mvhand"));
    match Rig::load(path) {
        Ok(r) => r,
        Err(e) => panic!("the default rig is missing or broken: {e}"),
    }
}

#[cfg(test)]
mod tests;
