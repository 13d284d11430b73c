//! A simulated throw that reproduces the paper's catching experiment
//! (sec. 5), and Monte Carlo trials of it.
//!
//! The world: a ball launched by a thrower with spread, flying with gravity
//! and quadratic air drag; the external stereo pair imaging it at 500 Hz and
//! the hand cameras at 60 Hz, each with its field of view, latency, frame
//! drops and pixel noise. The world is imaged with the TRUE calibration
//! (a truth bundle, e.g. [`crate::synth::perturbed_truth`]); the controller
//! runs on the bundle it is given. The arm tracks the joint commands with
//! velocity and acceleration limits. The catch is judged when the ball
//! reaches the palm (crosses the tool's z = 0 plane near the palm centre):
//! success if the ball centre is within the tolerance (15 mm) of the palm
//! centre (the tool origin, the point the catch plan puts at the ball) and
//! the palm normal within 10 deg of the normal the catch rule asks for given
//! the ball's true velocity.
//!
//! Everything is seeded: trial `i` uses its own generator from `(seed, i)`,
//! so results do not depend on the number of threads.

pub mod imaging;
pub mod plot;

use nalgebra::{Point3, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::Serialize;

use crate::bundle::Bundle;
use crate::camera::CameraModel;
use crate::controller::catch_planner::{NormalIk, catch_normal};
use crate::controller::kalman::FlightModel;
use crate::controller::{
    CatchController, ControllerConfig, ControllerError, HandMeasurement, JointVec, MAX_DOF,
    StepInput, StepOutput, StereoMeasurement,
};
use crate::geometry::{Iso3, Vec3};
use crate::kinematics::Chain;
use crate::rig::{CameraKind, Rig};

/// Errors setting up a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The controller could not be built on the given bundle.
    #[error("controller: {0}")]
    Controller(#[from] ControllerError),
    /// The truth bundle lacks a camera of the rig or has bad data.
    #[error("truth bundle: {0}")]
    Truth(String),
    /// Bad options.
    #[error("simulation options: {0}")]
    Options(String),
    /// Writing a plot failed (names the file).
    #[error("plot: {0}")]
    Plot(String),
}

/// The thrower: launch point and aim point (both with Gaussian spread) and
/// flight time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thrower {
    /// Mean launch point (m, world).
    pub launch: Vec3,
    /// Per-axis standard deviation of the launch point (m).
    pub launch_std: Vec3,
    /// Mean aim point (m, world).
    pub aim: Vec3,
    /// Per-axis standard deviation of the aim point (m).
    pub aim_std: Vec3,
    /// Mean flight time to the aim point (s).
    pub flight_time_s: f64,
    /// Its standard deviation (s).
    pub flight_time_std_s: f64,
}

impl Default for Thrower {
    fn default() -> Self {
        Thrower {
            launch: Vec3::new(1.55, 0.0, 0.75),
            launch_std: Vec3::new(0.03, 0.03, 0.03),
            aim: Vec3::new(0.47, 0.0, 0.5),
            aim_std: Vec3::new(0.02, 0.04, 0.03),
            flight_time_s: 0.5,
            flight_time_std_s: 0.02,
        }
    }
}

/// The arm's joint servo: a PD tracker with acceleration and velocity
/// limits (the URDF's), integrated at the control rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    /// Position gain (1/s^2).
    pub kp: f64,
    /// Velocity gain (1/s).
    pub kd: f64,
    /// Acceleration limit (rad/s^2, every joint).
    pub accel_limit: f64,
}

impl Default for ArmModel {
    fn default() -> Self {
        ArmModel {
            kp: 2500.0,
            kd: 100.0,
            accel_limit: 60.0,
        }
    }
}

/// Everything about one simulated experiment but the bundles.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Number of throws.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// The controller's settings (servo on/off, frozen filter ...).
    pub controller: ControllerConfig,
    /// The thrower.
    pub thrower: Thrower,
    /// True drag coefficient of the ball (1/m).
    pub drag_per_m: f64,
    /// Stereo frame rate (Hz).
    pub stereo_rate_hz: f64,
    /// Stereo latency (s): exposure to arrival at the controller.
    pub stereo_latency_s: f64,
    /// Stereo centroid noise (px, per axis).
    pub stereo_noise_px: f64,
    /// Probability that a stereo frame is lost.
    pub stereo_drop: f64,
    /// Hand-camera frame rate (Hz).
    pub hand_rate_hz: f64,
    /// Hand-camera latency (s).
    pub hand_latency_s: f64,
    /// Hand-camera centroid noise (px, per axis).
    pub hand_noise_px: f64,
    /// Probability that a hand-camera frame is lost (each camera apart).
    pub hand_drop: f64,
    /// A ball closer than this to the image border (px) is not measured.
    pub margin_px: f64,
    /// The arm.
    pub arm: ArmModel,
    /// Success: ball centre within this of the palm centre (m).
    pub tolerance_m: f64,
    /// ... and the palm normal within this (deg).
    pub tolerance_deg: f64,
    /// Simulated time after launch (s).
    pub duration_s: f64,
    /// The arm's joints at the launch (`None`: the ready pose, see
    /// [`ready_pose`]).
    pub start_joints: Option<Vec<f64>>,
}

impl Default for SimOptions {
    fn default() -> Self {
        let mut controller = ControllerConfig::default();
        // The filter knows the ball's drag (set it to 0 for the paper's
        // gravity-only estimate).
        controller.filter.model.drag_per_m = 0.02;
        SimOptions {
            trials: 200,
            seed: 1,
            controller,
            thrower: Thrower::default(),
            drag_per_m: 0.02,
            stereo_rate_hz: 500.0,
            stereo_latency_s: 0.002,
            stereo_noise_px: 0.2,
            stereo_drop: 0.01,
            hand_rate_hz: 60.0,
            hand_latency_s: 0.02,
            hand_noise_px: 0.3,
            hand_drop: 0.05,
            margin_px: 3.0,
            arm: ArmModel::default(),
            tolerance_m: 0.015,
            tolerance_deg: 10.0,
            duration_s: 1.2,
            start_joints: None,
        }
    }
}

/// Median and extremes of a figure over trials (`null` without data).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread3 {
    /// Median.
    pub median: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// Median and maximum of a figure over trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread2 {
    /// Median.
    pub median: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// The `tagan catch --json` report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CatchReport {
    /// Number of throws.
    pub trials: usize,
    /// Fraction caught.
    pub success_rate: f64,
    /// Ball centre to palm centre when the ball reaches the palm (mm).
    pub catch_error_mm: Spread3,
    /// How far the servo moved the hand from the uncorrected catch pose
    /// at the catch (mm).
    pub correction_mm: Spread2,
    /// Time of the first servo correction after the launch (s).
    pub first_correction_s: Spread2,
}

/// One throw's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialResult {
    /// Caught.
    pub success: bool,
    /// Ball centre to palm centre at the palm plane, or the closest
    /// approach if it never got there (m).
    pub catch_error_m: f64,
    /// Palm normal error at the catch (deg).
    pub normal_error_deg: f64,
    /// Whether the ball reached the palm plane near the palm.
    pub reached_palm: bool,
    /// Time of the catch (s after launch).
    pub t_catch: Option<f64>,
    /// Hand displacement by the correction at the catch (m).
    pub correction_m: Option<f64>,
    /// First servo correction (s after launch).
    pub first_correction_s: Option<f64>,
    /// Filter convergence, i.e. first plan (s after launch).
    pub converged_s: Option<f64>,
    /// Estimate minus truth of the ball position at the catch (m, world).
    pub estimate_error_at_catch: Option<Vec3>,
    /// Stereo frames delivered with the ball in both images.
    pub stereo_frames: u32,
    /// Hand-camera frames delivered.
    pub hand_frames: u32,
}

/// One recorded control step (for plots like the paper's Fig. 7-8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// Time (s).
    pub t: f64,
    /// True ball position.
    pub ball: Vec3,
    /// The controller's estimate (filter prediction), if any.
    pub estimate: Option<Vec3>,
    /// Tool position (actual).
    pub hand: Vec3,
    /// Tool position of the uncorrected plan.
    pub hand_plan: Vec3,
}

/// The ready pose the arm waits in: the palm centre at the thrower's mean
/// aim point, facing the mean throw (IK from the rig's home joints).
pub fn ready_pose(rig: &Rig, opts: &SimOptions) -> JointVec {
    let th = &opts.thrower;
    let model = FlightModel {
        gravity: opts.controller.filter.model.gravity,
        drag_per_m: opts.drag_per_m,
    };
    let v0 = aim_velocity(&model, &th.launch, &th.aim, th.flight_time_s);
    let (_, v) = model.propagate(&th.launch, &v0, th.flight_time_s);
    let z = catch_normal(&v, opts.controller.face_ball);
    let home = JointVec::from_fn(|i, _| rig.home_joints.get(i).copied().unwrap_or(0.0));
    let mut ik = NormalIk::new(&rig.arm);
    ik.solve(&rig.arm, &th.aim, &z, &home, 200).q
}

/// The true camera set the world is imaged with.
struct World {
    hand: Vec<(CameraModel, Iso3)>,
    stereo: [(CameraModel, Iso3); 2],
}

impl World {
    fn from_truth(rig: &Rig, truth: &Bundle) -> Result<World, SimError> {
        let get = |name: &str| {
            truth
                .calibrated_camera(rig, name)
                .map(|c| (c.model, c.parent_from_cam))
                .map_err(|e| SimError::Truth(e.to_string()))
        };
        let hand = rig
            .cameras_of(CameraKind::Hand)
            .map(|c| get(&c.name))
            .collect::<Result<Vec<_>, _>>()?;
        let ext: Vec<_> = rig.cameras_of(CameraKind::External).collect();
        let (Some(l), Some(r)) = (ext.first(), ext.get(1)) else {
            return Err(SimError::Truth("the rig has no stereo pair".into()));
        };
        Ok(World {
            hand,
            stereo: [get(&l.name)?, get(&r.name)?],
        })
    }
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn project(
    model: &CameraModel,
    parent_from_cam: &Iso3,
    p_parent: &Vec3,
    margin: f64,
) -> Option<Vector2<f64>> {
    let x_c = (parent_from_cam.inverse() * Point3::from(*p_parent)).coords;
    if x_c.z <= 0.02 {
        return None;
    }
    let uv = model.project(&x_c)?;
    model.in_image(&uv, margin).then_some(uv)
}

/// Percentile `p` (0..1) of a sorted slice by
/// [`crate::calibrate::diagnostics::percentile`] (nearest rank); `None`
/// without data.
fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    (!sorted.is_empty()).then(|| crate::calibrate::diagnostics::percentile(sorted, p))
}

/// Summarises trial results into the report.
pub fn summarize(results: &[TrialResult]) -> CatchReport {
    let n = results.len();
    let sorted = |it: &mut dyn Iterator<Item = f64>| {
        let mut v: Vec<f64> = it.filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let err = sorted(&mut results.iter().map(|r| r.catch_error_m * 1e3));
    let cor = sorted(
        &mut results
            .iter()
            .filter_map(|r| r.correction_m.map(|c| c * 1e3)),
    );
    let first = sorted(&mut results.iter().filter_map(|r| r.first_correction_s));
    CatchReport {
        trials: n,
        success_rate: if n == 0 {
            0.0
        } else {
            results.iter().filter(|r| r.success).count() as f64 / n as f64
        },
        catch_error_mm: Spread3 {
            median: percentile(&err, 0.5),
            p95: percentile(&err, 0.95),
            max: err.last().copied(),
        },
        correction_mm: Spread2 {
            median: percentile(&cor, 0.5),
            max: cor.last().copied(),
        },
        first_correction_s: Spread2 {
            median: percentile(&first, 0.5),
            max: first.last().copied(),
        },
    }
}

/// Runs `opts.trials` throws in parallel: the world imaged with `truth`,
/// the controller on `bundle`.
pub fn run_trials(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
) -> Result<CatchReport, SimError> {
    run_trials_detailed(rig, truth, bundle, opts).map(|(r, _)| r)
}

/// [`run_trials`] with every trial's result.
pub fn run_trials_detailed(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
) -> Result<(CatchReport, Vec<TrialResult>), SimError> {
    let world = World::from_truth(rig, truth)?;
    // Fail early (and once) on a bundle the controller cannot use.
    CatchController::new(rig, bundle, opts.controller.clone())?;
    check_options(opts)?;
    let results: Vec<TrialResult> = (0..opts.trials)
        .into_par_iter()
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(i as u64 + 1);
            simulate(rig, &world, bundle, opts, &mut rng, None)
        })
        .collect::<Result<_, _>>()?;
    Ok((summarize(&results), results))
}

/// One throw with seed `(opts.seed, trial)`, recording every step.
pub fn trace_trial(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
    trial: usize,
) -> Result<(TrialResult, Vec<TraceSample>), SimError> {
    let world = World::from_truth(rig, truth)?;
    check_options(opts)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    rng.set_stream(trial as u64 + 1);
    let mut trace = Vec::new();
    let r = simulate(rig, &world, bundle, opts, &mut rng, Some(&mut trace))?;
    Ok((r, trace))
}

/// `--plot DIR`: throw `trial` twice with the same seed, with and without
/// servoing, and writes the Fig. 7/8 plots of [`plot::write_plots`].
pub fn plot_trial(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
    trial: usize,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, SimError> {
    let mut on = opts.clone();
    on.controller.servo = true;
    let mut off = opts.clone();
    off.controller.servo = false;
    let (_, with) = trace_trial(rig, truth, bundle, &on, trial)?;
    let (_, without) = trace_trial(rig, truth, bundle, &off, trial)?;
    plot::write_plots(dir, &with, &without)
}

fn check_options(opts: &SimOptions) -> Result<(), SimError> {
    let pos = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(SimError::Options(format!(
                "{name} must be positive, got {v}"
            )))
        }
    };
    pos("stereo_rate_hz", opts.stereo_rate_hz)?;
    pos("hand_rate_hz", opts.hand_rate_hz)?;
    pos("duration_s", opts.duration_s)?;
    pos("tolerance_m", opts.tolerance_m)?;
    for (n, p) in [
        ("stereo_drop", opts.stereo_drop),
        ("hand_drop", opts.hand_drop),
    ] {
        if !(0.0..=1.0).contains(&p) {
            return Err(SimError::Options(format!("{n} must be in [0, 1], got {p}")));
        }
    }
    Ok(())
}

/// The launch velocity that reaches `aim` from `launch` in `t` under the
/// true flight model (a few shooting corrections).
fn aim_velocity(model: &FlightModel, launch: &Vec3, aim: &Vec3, t: f64) -> Vec3 {
    let mut v = (aim - launch - model.gravity * (0.5 * t * t)) / t;
    for _ in 0..6 {
        let (p, _) = model.propagate(launch, &v, t);
        v += (aim - p) / t;
    }
    v
}

struct Pending<T> {
    at: f64,
    item: T,
}

/// One throw: the world imaged with the true cameras, the controller on
/// `bundle`, the arm tracking its commands at 1 kHz, until the ball reaches
/// the palm, falls or the time is up.
fn simulate(
    rig: &Rig,
    world: &World,
    bundle: &Bundle,
    opts: &SimOptions,
    rng: &mut ChaCha8Rng,
    mut trace: Option<&mut Vec<TraceSample>>,
) -> Result<TrialResult, SimError> {
    let mut ctl = CatchController::new(rig, bundle, opts.controller.clone())?;
    let arm = &rig.arm;
    let truth_model = FlightModel {
        gravity: opts.controller.filter.model.gravity,
        drag_per_m: opts.drag_per_m,
    };
    let (mut ball, mut ball_v) = throw(&truth_model, &opts.thrower, rng);
    let dt = 1e-3;
    let steps = (opts.duration_s / dt).round() as usize;
    let mut servo = ArmServo::new(rig, opts);
    let n = servo.n;
    let mut cameras = Cameras::new(world, opts, dt);
    let mut prev_local: Option<Vec3> = None;
    let mut closest = f64::INFINITY;
    let mut result = TrialResult::unjudged();
    for k in 0..=steps {
        let t = k as f64 * dt;
        let qs = servo.joints();
        let world_from_tool = arm.forward(qs);
        // Cameras expose now; frames arrive after their latency.
        cameras.expose(k, t, &world_from_tool, &ball, rng);
        let stereo = cameras.deliver(t);
        let out = ctl.step(&StepInput {
            t,
            q: qs,
            stereo,
            hand: &cameras.hand_batch,
        });
        if let Some(tr) = trace.as_deref_mut() {
            tr.push(trace_sample(&ctl, arm, n, t, &ball, &world_from_tool));
        }
        // Judge the catch: the ball crossing the palm plane near the palm.
        let local = (world_from_tool.inverse() * Point3::from(ball)).coords;
        closest = closest.min(local.norm());
        if let Some(lateral) = palm_crossing(prev_local, &local) {
            let at = Crossing {
                t,
                lateral,
                world_from_tool: &world_from_tool,
                ball: &ball,
                ball_v: &ball_v,
            };
            judge_catch(&ctl, arm, n, &at, opts, &mut result);
            break;
        }
        prev_local = Some(local);
        servo.track(&out, &opts.arm, dt);
        (ball, ball_v) = truth_model.step(&ball, &ball_v, dt);
        if ball.z < -0.2 {
            break;
        }
    }
    if !result.reached_palm {
        result.catch_error_m = closest;
    }
    result.first_correction_s = ctl.first_correction_time();
    result.converged_s = ctl.convergence_time();
    result.stereo_frames = cameras.stereo_frames;
    result.hand_frames = cameras.hand_frames;
    Ok(result)
}

impl TrialResult {
    /// A throw not judged yet: no catch, infinitely far.
    fn unjudged() -> TrialResult {
        TrialResult {
            success: false,
            catch_error_m: f64::INFINITY,
            normal_error_deg: f64::NAN,
            reached_palm: false,
            t_catch: None,
            correction_m: None,
            first_correction_s: None,
            converged_s: None,
            estimate_error_at_catch: None,
            stereo_frames: 0,
            hand_frames: 0,
        }
    }
}

/// The thrower's throw: launch point, aim point and flight time drawn with
/// their spread (in that order); the launch point and velocity.
fn throw(truth_model: &FlightModel, th: &Thrower, rng: &mut ChaCha8Rng) -> (Vec3, Vec3) {
    let jitter = |m: &Vec3, s: &Vec3, rng: &mut ChaCha8Rng| {
        Vec3::new(
            m.x + s.x * gauss(rng),
            m.y + s.y * gauss(rng),
            m.z + s.z * gauss(rng),
        )
    };
    let launch = jitter(&th.launch, &th.launch_std, rng);
    let aim = jitter(&th.aim, &th.aim_std, rng);
    let t_flight = (th.flight_time_s + th.flight_time_std_s * gauss(rng)).max(0.2);
    let ball_v = aim_velocity(truth_model, &launch, &aim, t_flight);
    (launch, ball_v)
}

/// The arm's joints, tracking the commands (PD with acceleration and
/// velocity limits, stopped at the position limits).
struct ArmServo {
    /// Joints simulated (the arm's, at most [`MAX_DOF`]).
    n: usize,
    q: JointVec,
    qd: JointVec,
    lower: JointVec,
    upper: JointVec,
    vmax: JointVec,
}

impl ArmServo {
    /// At rest in the start joints (the ready pose if none are given).
    fn new(rig: &Rig, opts: &SimOptions) -> ArmServo {
        let arm = &rig.arm;
        let n = arm.dof().min(MAX_DOF);
        let q = match &opts.start_joints {
            Some(v) => JointVec::from_fn(|i, _| v.get(i).copied().unwrap_or(0.0)),
            None => ready_pose(rig, opts),
        };
        let lower = JointVec::from_fn(|i, _| arm.lower_limits().get(i).copied().unwrap_or(0.0));
        let upper = JointVec::from_fn(|i, _| arm.upper_limits().get(i).copied().unwrap_or(0.0));
        let vmax = JointVec::from_fn(|i, _| {
            arm.velocity_limits()
                .get(i)
                .copied()
                .filter(|v| v.is_finite())
                .unwrap_or(if i < n { 3.0 } else { 0.0 })
        });
        ArmServo {
            n,
            q,
            qd: JointVec::zeros(),
            lower,
            upper,
            vmax,
        }
    }

    /// The joint positions now.
    fn joints(&self) -> &[f64] {
        self.q.as_slice().get(..self.n).unwrap_or(&[])
    }

    /// One step `dt` towards the controller's command.
    fn track(&mut self, out: &StepOutput, model: &ArmModel, dt: f64) {
        let (q, qd) = (&mut self.q, &mut self.qd);
        for i in 0..self.n {
            let a = (model.kp * (out.q_cmd[i] - q[i]) + model.kd * (out.qd_cmd[i] - qd[i]))
                .clamp(-model.accel_limit, model.accel_limit);
            qd[i] = (qd[i] + a * dt).clamp(-self.vmax[i], self.vmax[i]);
            q[i] += qd[i] * dt;
            if q[i] < self.lower[i] || q[i] > self.upper[i] {
                q[i] = q[i].clamp(self.lower[i], self.upper[i]);
                qd[i] = 0.0;
            }
        }
    }
}

/// The cameras of a throw: exposures at their rates (with drops and pixel
/// noise), frames queued until their latency has passed.
struct Cameras<'a> {
    world: &'a World,
    opts: &'a SimOptions,
    dt: f64,
    /// Control steps between stereo exposures.
    stereo_period: usize,
    hand_period_s: f64,
    next_hand: f64,
    stereo_queue: Vec<Pending<StereoMeasurement>>,
    hand_queue: Vec<Pending<HandMeasurement>>,
    /// The hand frames delivered this step.
    hand_batch: Vec<HandMeasurement>,
    stereo_frames: u32,
    hand_frames: u32,
}

impl<'a> Cameras<'a> {
    fn new(world: &'a World, opts: &'a SimOptions, dt: f64) -> Cameras<'a> {
        Cameras {
            world,
            opts,
            dt,
            stereo_period: (1.0 / (opts.stereo_rate_hz * dt)).round().max(1.0) as usize,
            hand_period_s: 1.0 / opts.hand_rate_hz,
            next_hand: 0.0,
            stereo_queue: Vec::new(),
            hand_queue: Vec::new(),
            hand_batch: Vec::with_capacity(world.hand.len()),
            stereo_frames: 0,
            hand_frames: 0,
        }
    }

    /// Step `k` (time `t`): the cameras due now image the ball (stereo
    /// first, then each hand camera).
    fn expose(
        &mut self,
        k: usize,
        t: f64,
        world_from_tool: &Iso3,
        ball: &Vec3,
        rng: &mut ChaCha8Rng,
    ) {
        let opts = self.opts;
        if k.is_multiple_of(self.stereo_period) {
            let [(ml, pl), (mr, pr)] = &self.world.stereo;
            if let (Some(a), Some(b)) = (
                project(ml, pl, ball, opts.margin_px),
                project(mr, pr, ball, opts.margin_px),
            ) && !rng.random_bool(opts.stereo_drop)
            {
                let s = opts.stereo_noise_px;
                self.stereo_queue.push(Pending {
                    at: t + opts.stereo_latency_s,
                    item: StereoMeasurement {
                        t_img: t,
                        uv_left: [a.x + s * gauss(rng), a.y + s * gauss(rng)],
                        uv_right: [b.x + s * gauss(rng), b.y + s * gauss(rng)],
                    },
                });
            }
        }
        if t + 0.5 * self.dt >= self.next_hand {
            self.next_hand += self.hand_period_s;
            let ball_tool = (world_from_tool.inverse() * Point3::from(*ball)).coords;
            for (i, (m, tool_from_cam)) in self.world.hand.iter().enumerate() {
                if let Some(uv) = project(m, tool_from_cam, &ball_tool, opts.margin_px)
                    && !rng.random_bool(opts.hand_drop)
                {
                    let s = opts.hand_noise_px;
                    self.hand_queue.push(Pending {
                        at: t + opts.hand_latency_s,
                        item: HandMeasurement {
                            camera: i,
                            t_img: t,
                            uv: [uv.x + s * gauss(rng), uv.y + s * gauss(rng)],
                        },
                    });
                }
            }
        }
    }

    /// Delivers what has arrived by `t`: the newest stereo frame only
    /// (returned), every hand frame (into `hand_batch`).
    fn deliver(&mut self, t: f64) -> Option<StereoMeasurement> {
        let mut stereo = None;
        self.stereo_queue.retain(|p| {
            if p.at <= t + 1e-9 {
                stereo = Some(p.item);
                false
            } else {
                true
            }
        });
        if stereo.is_some() {
            self.stereo_frames += 1;
        }
        self.hand_batch.clear();
        let batch = &mut self.hand_batch;
        self.hand_queue.retain(|p| {
            if p.at <= t + 1e-9 {
                batch.push(p.item);
                false
            } else {
                true
            }
        });
        self.hand_frames += self.hand_batch.len() as u32;
        stereo
    }
}

/// The tool pose of the controller's uncorrected plan at `t`.
fn plan_pose(ctl: &CatchController, arm: &Chain, n: usize, t: f64) -> Iso3 {
    let plan = ctl.plan_at(t).q;
    arm.forward(plan.as_slice().get(..n).unwrap_or(&[]))
}

/// The trace of step `t`.
fn trace_sample(
    ctl: &CatchController,
    arm: &Chain,
    n: usize,
    t: f64,
    ball: &Vec3,
    world_from_tool: &Iso3,
) -> TraceSample {
    let estimate = ctl
        .filter()
        .is_initialised()
        .then(|| ctl.filter().predict_at(t).0);
    TraceSample {
        t,
        ball: *ball,
        estimate,
        hand: world_from_tool.translation.vector,
        hand_plan: plan_pose(ctl, arm, n, t).translation.vector,
    }
}

/// Whether the ball (tool frame, the step before and now) crossed the
/// palm plane `z = 0` near the palm: its distance from the palm centre
/// there.
fn palm_crossing(prev_local: Option<Vec3>, local: &Vec3) -> Option<f64> {
    let prev = prev_local?;
    if !(prev.z > 0.0 && local.z <= 0.0) {
        return None;
    }
    let f = prev.z / (prev.z - local.z);
    let at = prev + (local - prev) * f;
    let lateral = (at.x * at.x + at.y * at.y).sqrt();
    (lateral < 0.3).then_some(lateral)
}

/// The moment the ball crosses the palm plane near the palm.
struct Crossing<'a> {
    t: f64,
    /// Ball centre to palm centre in the palm plane (m).
    lateral: f64,
    world_from_tool: &'a Iso3,
    ball: &'a Vec3,
    ball_v: &'a Vec3,
}

/// Judges the catch at `at` into `result`: position and normal errors,
/// success, the filter's error and the servo's correction.
fn judge_catch(
    ctl: &CatchController,
    arm: &Chain,
    n: usize,
    at: &Crossing<'_>,
    opts: &SimOptions,
    result: &mut TrialResult,
) {
    let (t, lateral) = (at.t, at.lateral);
    let z_tool = at.world_from_tool.rotation * Vec3::z();
    let want = catch_normal(at.ball_v, opts.controller.face_ball);
    let angle = z_tool.dot(&want).clamp(-1.0, 1.0).acos().to_degrees();
    result.reached_palm = true;
    result.catch_error_m = lateral;
    result.normal_error_deg = angle;
    result.t_catch = Some(t);
    result.success = lateral <= opts.tolerance_m && angle <= opts.tolerance_deg;
    if ctl.filter().is_initialised() {
        result.estimate_error_at_catch = Some(ctl.filter().predict_at(t).0 - at.ball);
    }
    if ctl.offset().updates() > 0 {
        let p_plan = plan_pose(ctl, arm, n, t);
        result.correction_m =
            Some((p_plan.translation.vector - at.world_from_tool.translation.vector).norm());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/chiba-mvhand"));
        match Rig::load(path) {
            Ok(r) => r,
            Err(e) => panic!("the default rig is missing or broken: {e}"),
        }
    }

    fn opts(trials: usize, servo: bool, freeze: bool) -> SimOptions {
        let mut o = SimOptions {
            trials,
            seed: 7,
            ..SimOptions::default()
        };
        o.controller.servo = servo;
        o.controller.freeze_filter_after_convergence = freeze;
        o
    }

    #[test]
    fn truth_bundle_catches_at_least_as_well_as_the_nominal_one() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 1);
        let nominal = Bundle::nominal(&rig);
        let o = opts(60, true, false);
        let t = run_trials(&rig, &truth, &truth, &o).unwrap();
        let n = run_trials(&rig, &truth, &nominal, &o).unwrap();
        println!(
            "60 throws, servo on: truth bundle {:.0} % (median {:.1} mm), nominal bundle {:.0} % (median {:.1} mm)",
            t.success_rate * 100.0,
            t.catch_error_mm.median.unwrap_or(f64::NAN),
            n.success_rate * 100.0,
            n.catch_error_mm.median.unwrap_or(f64::NAN)
        );
        assert!(t.success_rate >= 0.98, "{t:?}");
        assert!(t.success_rate >= n.success_rate);
        assert!(t.catch_error_mm.median < n.catch_error_mm.median);
    }

    #[test]
    fn servo_corrects_a_frozen_estimate() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 1);
        let on = run_trials_detailed(&rig, &truth, &truth, &opts(40, true, true)).unwrap();
        let off = run_trials_detailed(&rig, &truth, &truth, &opts(40, false, true)).unwrap();
        let (a, b) = (
            on.0.catch_error_mm.median.unwrap(),
            off.0.catch_error_mm.median.unwrap(),
        );
        println!(
            "frozen filter, truth bundle: catch error median {a:.2} mm with servo, {b:.2} mm without"
        );
        assert!(a < 0.6 * b, "{a} vs {b}");
        assert!(on.0.correction_mm.median.is_some() && off.0.correction_mm.median.is_none());
        // Same seed, same throws (the two runs see the same estimate error).
        for (x, y) in on.1.iter().zip(&off.1) {
            assert_eq!(x.converged_s, y.converged_s);
        }
    }

    #[test]
    fn report_json_has_exactly_the_documented_keys_and_runs_are_reproducible() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 2);
        let o = opts(8, true, false);
        let a = run_trials(&rig, &truth, &truth, &o).unwrap();
        let b = run_trials(&rig, &truth, &truth, &o).unwrap();
        assert_eq!(a, b);
        let v = serde_json::to_value(&a).unwrap();
        let keys = |v: &serde_json::Value| {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        assert_eq!(
            keys(&v),
            [
                "catch_error_mm",
                "correction_mm",
                "first_correction_s",
                "success_rate",
                "trials"
            ]
        );
        assert_eq!(keys(&v["catch_error_mm"]), ["max", "median", "p95"]);
        assert_eq!(keys(&v["correction_mm"]), ["max", "median"]);
        assert_eq!(keys(&v["first_correction_s"]), ["max", "median"]);
        assert_eq!(v["trials"], 8);
        let bad = SimOptions {
            hand_drop: 1.5,
            ..o.clone()
        };
        assert!(matches!(
            run_trials(&rig, &truth, &truth, &bad),
            Err(SimError::Options(_))
        ));
    }
}
