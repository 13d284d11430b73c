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
//!    trajectory runs there, if it respects the joint velocity and
//!    acceleration limits ([`catch_planner`], [`trajectory`]; a refused
//!    plan leaves its reason in [`CatchController::last_plan_failure`]);
//!    with an unfrozen filter the plan is refreshed periodically. After
//!    the catch (plus [`ControllerConfig::settle_s`]), or when the tracked
//!    ball is lost ([`ControllerConfig::ball_lost_s`]), the controller
//!    returns to waiting for the next throw, holding its command;
//! 3. every hand camera's newest frame (within
//!    [`ControllerConfig::stack_window_s`] of the newest of all) adds two
//!    rows to the stacked image Jacobian, plus the orientation rows (eq.
//!    1-14, [`servo`]) and a row holding the turn about the palm normal
//!    ([`ControllerConfig::yaw_weight_px`]); the damped least-squares step
//!    gives the corrected configuration, turned into an offset from the
//!    plan that holds through dropouts (eq. 15-16, [`offset`]);
//! 4. the command `q_plan(t) + offset` is clamped into the joint position
//!    limits and rate-limited to the joint velocity limits.
//!
//! Reading of eq. (10) (see the project's NOTES, section 3): `m_d` is
//! where each camera would see the ball if the PLAN were right, the
//! projection of `x_plan(t_img)` (the flight the running plan was built
//! on: the filter's position and velocity when the plan was made,
//! propagated with the flight model to the exposure time) with the arm at
//! the uncorrected plan `q_plan(t_img)`; `m_all` is the measured centroids
//! (undistorted), taken with the arm at `q(t_img)`. The joint history keeps,
//! per step, the plan's configuration and its flight, so an image exposed
//! before the latest replan is compared with the plan that was running
//! when it was taken. The hand cameras run on their own clocks: each frame
//! is linearised at its own exposure (its `q`, plan and plan flight) and
//! asks for the offset `o*` with `J_i (o* - o_i) = r_i`, `o_i` the offset
//! the arm had then, so the frames of several cameras, taken a few
//! milliseconds apart, are solved together and see the ball's depth (one
//! camera's two rows do not). The Jacobians are linearised at the best
//! current estimate: `x_hat(t_img)` from a live filter; with the filter
//! frozen, the plan's flight moved by the hand's correction (the ball the
//! servo has been tracking), since the frozen estimate drifts from the
//! ball by tens of millimetres. The correction `dq` then moves
//! the hand by the plan's error `x(t_img) - x_plan(t_img)` (with the filter
//! frozen `x_plan = x_hat`; with a live filter, projecting the current
//! estimate instead would cancel the correction against every update of
//! the estimate). The latency term `J_b dx` of eq. (10) is optional
//! ([`ControllerConfig::latency_dx`]): `dx` is the growth of that error
//! between the exposure and now by the current estimate,
//! `(x_hat(t) - x_hat(t_img)) - (x_plan(t) - x_plan(t_img))`. The offset
//! from the plan is applied now.
//!
//! Joint space: the step takes encoder readings and returns encoder
//! commands; inside, everything (kinematics, limits, plan, offset) is in
//! the model's joint angles `q_model = q_encoder + joint_offsets` (the
//! bundle's, zero without them).
//!
//! The step allocates nothing, does no I/O and cannot panic: every buffer
//! is made in [`CatchController::new`], fixed-size types everywhere else;
//! non-finite, stale or inconsistent measurements are rejected and counted.
//!
//! Depends only on the bundle, kinematics, camera, geometry and rig.

pub mod catch_planner;
pub mod centroid;
pub mod config;
pub mod file;
pub mod kalman;
mod keylines;
pub mod offset;
mod phases;
pub mod servo;
pub mod settings;
pub mod trajectory;
pub mod triangulation;
mod vision;
pub mod wire;

use nalgebra::{Matrix6xX, SVector};

use crate::bundle::Bundle;
use crate::camera::CameraModel;
use crate::geometry::{Iso3, Vec3};
use crate::kinematics::Chain;
use crate::rig::{CameraKind, Rig};
pub use catch_planner::PlanFailure;
use catch_planner::{CatchPoint, NormalIk, Region};
pub use config::{ControllerConfig, ControllerError};
pub use file::{ControllerFile, ControllerFileError, ControllerPreset};
use kalman::{BallFilter, FlightModel};
use offset::Offset;
use servo::{DampedLeastSquares, Pinhole, ServoCamera};
use trajectory::{JointState, Quintic};
use triangulation::{Stereo, StereoCamera};

/// Largest number of arm joints the controller handles.
pub const MAX_DOF: usize = 8;
/// Length of the joint history (steps): measurements older than this many
/// steps cannot be used.
pub const HISTORY: usize = 512;

/// A joint vector (the first `dof` entries are used, the rest are 0).
pub type JointVec = SVector<f64, MAX_DOF>;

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
    /// Measured joint positions, as the encoders read them (`dof`
    /// values).
    pub q: &'a [f64],
    /// A new stereo frame, if one arrived.
    pub stereo: Option<StereoMeasurement>,
    /// Hand-camera frames that arrived.
    pub hand: &'a [HandMeasurement],
}

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// No ball yet (or the last throw is over): holding the command.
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
    /// Too old, from the future, already used, or exposed when no plan
    /// was running.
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
    /// Joint position command in encoder space (finite; within the joint
    /// position limits, which bound the model angles `q_cmd + offset`, see
    /// [`CatchController::joint_offsets`]).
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

/// The ball flight a plan was built on: the filter's position and velocity
/// at time `t` (the `x_plan` of eq. 10, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanBasis {
    /// Time of the state (s).
    pub t: f64,
    /// Ball position (m, world).
    pub p: Vec3,
    /// Ball velocity (m/s, world).
    pub v: Vec3,
    /// Which plan (counts the plans made).
    pub plan: u32,
}

impl PlanBasis {
    /// The planned flight at `t` (position, velocity) by `model`.
    pub fn at(&self, model: &FlightModel, t: f64) -> (Vec3, Vec3) {
        model.propagate(&self.p, &self.v, t - self.t)
    }
}

#[derive(Debug, Clone, Copy)]
struct HandCam {
    model: CameraModel,
    servo: ServoCamera,
}

/// One step of the joint history (model joint angles).
#[derive(Debug, Clone, Copy)]
struct HistoryEntry {
    t: f64,
    /// Measured joints.
    q: JointVec,
    /// The uncorrected plan.
    q_plan: JointVec,
    /// The running plan's flight, advanced to `t` (`None`: no plan).
    basis: Option<PlanBasis>,
    /// The filter's estimate (position, velocity) at `t` (zero before it
    /// has a ball).
    estimate: (Vec3, Vec3),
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
    /// `q_model - q_encoder` (zero past `dof`).
    enc_offset: JointVec,
    region: Region,
    stereo: Stereo,
    hand_names: Vec<String>,
    hand: Vec<Option<HandCam>>,
    filter: BallFilter,
    frozen: bool,
    phase: Phase,
    traj: Quintic,
    catch: Option<CatchPoint>,
    /// The running plan's flight, advanced to the last step's time.
    basis: Option<PlanBasis>,
    q_catch: JointVec,
    t_plan: f64,
    last_failure: Option<PlanFailure>,
    ik: NormalIk,
    jac: Matrix6xX<f64>,
    dls: DampedLeastSquares,
    offset: Offset,
    history: Vec<HistoryEntry>,
    head: usize,
    filled: usize,
    started: bool,
    t_last: f64,
    /// The last command (model angles).
    q_cmd: JointVec,
    /// The last command (encoder space), as returned.
    q_out: JointVec,
    last_stereo_t: f64,
    /// Exposure time of the last stereo frame the filter accepted.
    last_ball_t: f64,
    /// ... and of the last it rejected as an outlier.
    last_outlier_t: f64,
    last_hand_t: f64,
    /// Each hand camera's newest accepted frame (rig hand order).
    latest: Vec<Option<HandMeasurement>>,
    first_correction_t: Option<f64>,
    t_converged: Option<f64>,
}

/// `v` padded with `fill` to [`MAX_DOF`]. (Matches, not `Option`
/// combinators, here and in [`joint_limits`]: optimised, those test a
/// None's uninitialised payload, which valgrind's memcheck reports from
/// the C ABI's create.)
fn joint_vec(v: &[f64], fill: f64) -> JointVec {
    JointVec::from_fn(|i, _| match v.get(i) {
        Some(x) => *x,
        None => fill,
    })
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
/// 0). Position limits must be ordered (`lower <= upper`, no NaN), or the
/// clamps of the step could panic.
fn joint_limits(rig: &Rig, dof: usize) -> Result<(JointVec, JointVec, JointVec), ControllerError> {
    let arm = &rig.arm;
    let lower = joint_vec(arm.lower_limits(), 0.0);
    let upper = joint_vec(arm.upper_limits(), 0.0);
    if let Some(i) =
        (0..dof).find(|&i| lower[i].is_nan() || upper[i].is_nan() || lower[i] > upper[i])
    {
        return Err(rig_err(
            rig,
            format!(
                "joint {i} has unusable position limits [{}, {}]",
                lower[i], upper[i]
            ),
        ));
    }
    let vmax = JointVec::from_fn(|i, _| match arm.velocity_limits().get(i) {
        Some(v) if v.is_finite() && *v > 0.0 => *v,
        _ if i < dof => 1.0,
        _ => 0.0,
    });
    Ok((lower, upper, vmax))
}

/// The bundle's joint encoder offsets (`q_model = q_encoder + offset`, the
/// convention of [`crate::calibrate::kinematic`]); zero without them.
fn encoder_offsets(rig: &Rig, bundle: &Bundle, dof: usize) -> Result<JointVec, ControllerError> {
    match &bundle.joint_offsets {
        None => Ok(JointVec::zeros()),
        Some(v) if v.len() == dof && v.iter().all(|x| x.is_finite()) => Ok(joint_vec(v, 0.0)),
        Some(v) => Err(ControllerError::JointOffsets {
            rig: rig.name.clone(),
            message: format!(
                "need {dof} finite values (one per arm joint), got {} ({v:?})",
                v.len()
            ),
        }),
    }
}

impl CatchController {
    /// Builds the controller for `rig` on the calibration `bundle`.
    ///
    /// The bundle must have both external cameras; hand cameras it lacks
    /// (or that are not selected) are unavailable and their measurements
    /// rejected. Its joint offsets, if any, must have one finite value per
    /// arm joint. Every numeric field of `cfg` is checked
    /// ([`config::check_config`]). Allocates every buffer the step uses.
    pub fn new(
        rig: &Rig,
        bundle: &Bundle,
        cfg: ControllerConfig,
    ) -> Result<CatchController, ControllerError> {
        let dof = arm_dof(rig)?;
        let region = catch_region(rig)?;
        let (left, right) = stereo_pair(rig, bundle)?;
        config::check_config(rig, &cfg)?;
        let enc_offset = encoder_offsets(rig, bundle, dof)?;
        let (lower, upper, vmax) = joint_limits(rig, dof)?;
        let (max_gap, centroid_std_px) = (cfg.max_ray_gap_m, cfg.stereo_centroid_std_px);
        let (hand_names, hand) = hand_cameras(rig, bundle, &cfg);
        let latest = vec![None; hand.len()];
        let home = JointVec::from_fn(|i, _| {
            let h = match rig.home_joints.get(i) {
                Some(v) if v.is_finite() => *v,
                _ => 0.0,
            };
            h.clamp(lower[i], upper[i])
        });
        let entry = HistoryEntry {
            t: f64::NEG_INFINITY,
            q: home,
            q_plan: home,
            basis: None,
            estimate: (Vec3::zeros(), Vec3::zeros()),
        };
        Ok(CatchController {
            filter: BallFilter::new(cfg.filter),
            offset: Offset::new(dof, cfg.offset),
            cfg,
            ik: NormalIk::new(&bundle.arm(rig)),
            jac: Matrix6xX::zeros(dof),
            arm: bundle.arm(rig),
            dof,
            lower,
            upper,
            vmax,
            enc_offset,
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
            basis: None,
            q_catch: home,
            t_plan: f64::NEG_INFINITY,
            last_failure: None,
            dls: DampedLeastSquares::new(dof),
            history: vec![entry; HISTORY],
            head: 0,
            filled: 0,
            started: false,
            t_last: 0.0,
            q_cmd: home,
            q_out: home - enc_offset,
            last_stereo_t: f64::NEG_INFINITY,
            last_ball_t: f64::NEG_INFINITY,
            last_outlier_t: f64::NEG_INFINITY,
            last_hand_t: f64::NEG_INFINITY,
            latest,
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

    /// The planned catch point of the running plan.
    pub fn catch_point(&self) -> Option<&CatchPoint> {
        self.catch.as_ref()
    }

    /// The flight the running plan was built on, advanced to the last
    /// step's time.
    pub fn plan_basis(&self) -> Option<&PlanBasis> {
        self.basis.as_ref()
    }

    /// Why the last planning attempt was refused (`None` once one
    /// succeeds, and before any).
    pub fn last_plan_failure(&self) -> Option<PlanFailure> {
        self.last_failure
    }

    /// The uncorrected catch configuration `q_catch` of the current plan
    /// (encoder space).
    pub fn q_catch(&self) -> JointVec {
        self.to_encoder(&self.q_catch)
    }

    /// The correction offset (eq. 15-16).
    pub fn offset(&self) -> &Offset {
        &self.offset
    }

    /// Time of the first servo correction of the latest throw.
    pub fn first_correction_time(&self) -> Option<f64> {
        self.first_correction_t
    }

    /// Time the filter converged (the first plan) in the latest throw.
    pub fn convergence_time(&self) -> Option<f64> {
        self.t_converged
    }

    /// The uncorrected plan at `t` (positions in encoder space).
    pub fn plan_at(&self, t: f64) -> JointState {
        let mut st = self.traj.eval(t);
        st.q = self.to_encoder(&st.q);
        st
    }

    /// The last command (encoder space).
    pub fn last_command(&self) -> &JointVec {
        &self.q_out
    }

    /// The bundle's joint encoder offsets: the model's joint angles are
    /// `q_encoder + offset` (zero past the arm's joints).
    pub fn joint_offsets(&self) -> &JointVec {
        &self.enc_offset
    }

    /// The tool pose the controller's model gives for encoder readings
    /// `q_encoder` (the joint offsets applied; missing values are 0).
    pub fn world_from_tool(&self, q_encoder: &[f64]) -> Iso3 {
        let q = self.to_model(q_encoder);
        self.arm
            .forward(q.as_slice().get(..self.dof).unwrap_or(&[]))
    }

    /// Encoder readings to model angles (the first `dof` values).
    fn to_model(&self, q_encoder: &[f64]) -> JointVec {
        JointVec::from_fn(|i, _| match q_encoder.get(i) {
            Some(v) if i < self.dof => v + self.enc_offset[i],
            _ => 0.0,
        })
    }

    /// Model angles to encoder space.
    fn to_encoder(&self, q_model: &JointVec) -> JointVec {
        q_model - self.enc_offset
    }

    fn output(&self, qd: JointVec, rejected: Rejections, used: u32, corrected: bool) -> StepOutput {
        StepOutput {
            q_cmd: self.q_out,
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
    /// previous one. A non-finite time, or one before the last step's, is
    /// refused (counted as non-finite) and repeats the last command.
    pub fn step(&mut self, input: &StepInput) -> StepOutput {
        let mut rej = Rejections::default();
        let t = input.t;
        if !t.is_finite() || (self.started && t < self.t_last) {
            rej.non_finite += 1;
            return self.output(JointVec::zeros(), rej, 0, false);
        }
        let dt = if self.started { t - self.t_last } else { 0.0 };
        let q_meas = self.measured_joints(input.q, &mut rej);
        if !self.started {
            self.start(t, q_meas.as_ref());
        }
        let q_meas = q_meas.unwrap_or(self.q_cmd);
        self.t_last = t;

        // 1. Stereo -> filter.
        if let Some(s) = input.stereo {
            self.stereo_update(t, &s, &mut rej);
        }

        // 2. Planning (and the end of a throw).
        self.advance_phase(t, &q_meas);
        if self.frozen {
            self.filter.predict(t);
        }
        self.advance_basis(t);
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
        self.q_out = self.to_encoder(&self.q_cmd);
        self.output(qd, rej, used, corrected)
    }

    /// The measured joints in model angles, `None` (counted) unless there
    /// are `dof` finite values.
    fn measured_joints(&self, q: &[f64], rej: &mut Rejections) -> Option<JointVec> {
        let ok = q.len() >= self.dof && q.iter().take(self.dof).all(|v| v.is_finite());
        if !ok {
            rej.non_finite += 1;
            return None;
        }
        Some(self.to_model(q))
    }

    /// The first step: start from where the arm is (within limits), or
    /// hold the home pose without a joint reading.
    fn start(&mut self, t: f64, q_meas: Option<&JointVec>) {
        if let Some(q) = q_meas {
            self.q_cmd = self.clamp_position(q);
            self.q_out = self.to_encoder(&self.q_cmd);
        }
        self.traj = Quintic::hold(t, &self.q_cmd);
        self.started = true;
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
            // vmax is finite and > 0, dt finite and >= 0: an ordered range.
            let step = if dt > 0.0 {
                (self.vmax[i] * dt).min(f64::MAX)
            } else {
                0.0
            };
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

    /// Into the position limits (ordered, checked in [`Self::new`]); a
    /// non-finite value keeps the last command.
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
}

/// The world pose of the tool for a joint vector (model angles; see
/// [`CatchController::world_from_tool`] for encoder readings).
pub fn world_from_tool(arm: &Chain, q: &JointVec) -> Iso3 {
    arm.forward(q.as_slice().get(..arm.dof()).unwrap_or(&[]))
}

/// The default rig for tests.
#[cfg(test)]
pub(crate) fn test_rig() -> Rig {
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../rigs/chiba-mvhand"));
    match Rig::load(path) {
        Ok(r) => r,
        Err(e) => panic!("the default rig is missing or broken: {e}"),
    }
}

#[cfg(test)]
mod tests;
