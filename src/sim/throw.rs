//! One simulated throw: the world at 1 kHz (the ball's true flight, the
//! true arm tracking the controller's commands, every camera exposing on
//! its own clock), the controller stepping on what arrives, and the catch
//! judged when the ball reaches the palm.

use nalgebra::Point3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::bundle::Bundle;
use crate::controller::catch_planner::catch_normal;
use crate::controller::{
    CatchController, HandMeasurement, JointVec, MAX_DOF, StepInput, StepOutput, StereoMeasurement,
};
use crate::geometry::{Iso3, Vec3};
use crate::kinematics::Chain;
use crate::rig::Rig;

use super::imaging::BallImager;
use super::scenario::{aim_velocity, start_joints};
use super::sensors::World;
use super::world::{CameraLink, TrueFlight, WorldDraw};
use super::{SimError, SimOptions, TraceSample, TrialResult, gauss};

/// The control period (s).
pub const DT: f64 = 1e-3;

/// One throw: the world imaged with the true cameras, the controller on
/// `bundle`, until the ball reaches the palm, falls or the time is up.
pub(super) fn simulate(
    rig: &Rig,
    world: &World,
    bundle: &Bundle,
    opts: &SimOptions,
    rng: &mut ChaCha8Rng,
    mut trace: Option<&mut Vec<TraceSample>>,
) -> Result<TrialResult, SimError> {
    let mut ctl = CatchController::new(rig, bundle, opts.controller.clone())?;
    let arm = &rig.arm;
    let (mut ball, mut ball_v, draw) = throw(world, opts, rng);
    let flight = draw.flight;
    let steps = (opts.duration_s / DT).round() as usize;
    let mut servo = ArmServo::new(rig, opts, &draw);
    let n = servo.n;
    let mut cameras = Cameras::new(world, opts, &draw);
    let mut prev_local: Option<Vec3> = None;
    let mut closest = f64::INFINITY;
    let mut result = TrialResult::unjudged();
    let mut encoders = vec![0.0; n];
    for k in 0..=steps {
        let t = k as f64 * DT;
        let world_from_tool = servo.world_from_tool(arm, 0.0);
        cameras.expose(t, &servo, arm, &flight, (&ball, &ball_v), rng);
        let stereo = cameras.deliver(t);
        servo.read_encoders(&opts.world.arm, rng, &mut encoders);
        let out = ctl.step(&StepInput {
            t,
            q: &encoders,
            stereo,
            hand: &cameras.hand_batch,
        });
        if out.corrected {
            result.last_correction_s = Some(t);
        }
        if result.plan_failure.is_none() {
            result.plan_failure = ctl.last_plan_failure();
        }
        if let Some(tr) = trace.as_deref_mut() {
            tr.push(trace_sample(
                &ctl,
                arm,
                &draw,
                n,
                t,
                &ball,
                &world_from_tool,
            ));
        }
        let (local, crossing) = palm_check(prev_local, t, &world_from_tool, &ball, &ball_v);
        closest = closest.min(local.norm());
        if let Some(at) = crossing {
            judge_catch(&ctl, arm, &draw, n, &at, opts, &mut result);
            break;
        }
        prev_local = Some(local);
        servo.track(&out, &opts.arm, DT);
        (ball, ball_v) = flight.step(&ball, &ball_v, DT);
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

/// The thrower's throw and the world it flies in: launch point, aim point,
/// flight time (drawn in that order), then the world's draw; the launch
/// point and velocity.
pub(super) fn throw(
    world: &World,
    opts: &SimOptions,
    rng: &mut ChaCha8Rng,
) -> (Vec3, Vec3, WorldDraw) {
    let th = &opts.thrower;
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
    let dir = aim - launch;
    let draw = opts
        .world
        .draw(&dir, &world.joint_offsets, &world.periods_s, rng);
    let v0 = aim_velocity(&draw.flight, &launch, &aim, t_flight);
    (launch, v0, draw)
}

/// The true arm: joints in encoder space tracking the commands (PD with
/// acceleration and velocity limits, stopped at the position limits); the
/// true joints are the encoders plus the true offsets.
pub(super) struct ArmServo {
    /// Joints simulated (the arm's, at most [`MAX_DOF`]).
    pub(super) n: usize,
    q: JointVec,
    qd: JointVec,
    offsets: JointVec,
    lower: JointVec,
    upper: JointVec,
    vmax: JointVec,
}

impl ArmServo {
    /// The joints (encoder space) and their velocities.
    pub(super) fn state(&self) -> (&JointVec, &JointVec) {
        (&self.q, &self.qd)
    }

    /// The true joint offsets (true = encoder + offset).
    pub(super) fn offsets(&self) -> &JointVec {
        &self.offsets
    }

    /// At rest in the start joints.
    pub(super) fn new(rig: &Rig, opts: &SimOptions, draw: &WorldDraw) -> ArmServo {
        let arm = &rig.arm;
        let n = arm.dof().min(MAX_DOF);
        let face = opts.controller.face_ball;
        let q = start_joints(rig, &opts.start, &opts.thrower, &opts.world, face);
        let lim = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
        let vmax = JointVec::from_fn(|i, _| {
            let v = lim(arm.velocity_limits(), i);
            if v.is_finite() && v > 0.0 {
                v
            } else if i < n {
                3.0
            } else {
                0.0
            }
        });
        ArmServo {
            n,
            q,
            qd: JointVec::zeros(),
            offsets: draw.joint_offsets,
            lower: JointVec::from_fn(|i, _| lim(arm.lower_limits(), i)),
            upper: JointVec::from_fn(|i, _| lim(arm.upper_limits(), i)),
            vmax,
        }
    }

    /// The true tool pose `ahead` seconds from now (joints extrapolated
    /// with their velocity).
    pub(super) fn world_from_tool(&self, arm: &Chain, ahead: f64) -> Iso3 {
        let q = self.q + self.qd * ahead + self.offsets;
        arm.forward(q.as_slice().get(..self.n).unwrap_or(&[]))
    }

    /// The encoder readings with their noise.
    pub(super) fn read_encoders(
        &self,
        truth: &super::world::ArmTruth,
        rng: &mut ChaCha8Rng,
        out: &mut [f64],
    ) {
        for (i, v) in out.iter_mut().enumerate() {
            *v = self.q[i] + truth.encoder_noise_rad * gauss(rng);
        }
    }

    /// One step `dt` towards the controller's command.
    fn track(&mut self, out: &StepOutput, model: &super::ArmModel, dt: f64) {
        self.track_command(&out.q_cmd, &out.qd_cmd, model, dt);
    }

    /// One step `dt` towards a position command and velocity feed-forward
    /// (encoder space).
    pub(super) fn track_command(
        &mut self,
        q_cmd: &JointVec,
        qd_cmd: &JointVec,
        model: &super::ArmModel,
        dt: f64,
    ) {
        let (q, qd) = (&mut self.q, &mut self.qd);
        for i in 0..self.n {
            let a = (model.kp * (q_cmd[i] - q[i]) + model.kd * (qd_cmd[i] - qd[i]))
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

struct Pending<T> {
    at: f64,
    item: T,
}

/// The cameras of a throw: each exposes on its own clock (rate, phase,
/// exposure jitter), its frames queued until their latency has passed.
struct Cameras<'a> {
    world: &'a World,
    opts: &'a SimOptions,
    /// Next exposure stamp of each hand camera (rig hand order), and of
    /// the (synchronised) stereo pair.
    next_hand: Vec<f64>,
    next_stereo: f64,
    stereo_queue: Vec<Pending<StereoMeasurement>>,
    hand_queue: Vec<Pending<HandMeasurement>>,
    /// The hand frames delivered this step.
    hand_batch: Vec<HandMeasurement>,
    imager: BallImager,
    stereo_frames: u32,
    hand_frames: u32,
}

/// The true exposure of a frame stamped `stamp`: its start (with jitter)
/// and its length.
pub(super) fn exposure(link: &CameraLink, stamp: f64, rng: &mut ChaCha8Rng) -> (f64, f64) {
    (stamp + link.exposure_jitter_s * gauss(rng), link.exposure_s)
}

/// When a frame stamped `stamp` reaches the controller.
pub(super) fn arrival(link: &CameraLink, stamp: f64, rng: &mut ChaCha8Rng) -> f64 {
    stamp + (link.latency_s + link.latency_jitter_s * gauss(rng)).max(2e-4)
}

impl<'a> Cameras<'a> {
    fn new(world: &'a World, opts: &'a SimOptions, draw: &WorldDraw) -> Cameras<'a> {
        let nh = world.hand.len();
        Cameras {
            world,
            opts,
            next_hand: (0..nh).map(|i| draw.phase_s[i]).collect(),
            next_stereo: draw.phase_s.get(nh).copied().unwrap_or(0.0),
            stereo_queue: Vec::new(),
            hand_queue: Vec::new(),
            hand_batch: Vec::with_capacity(nh),
            imager: BallImager::new(),
            stereo_frames: 0,
            hand_frames: 0,
        }
    }

    /// Every camera whose exposure is stamped in `[t, t + DT)` images the
    /// ball (stereo first, then each hand camera); `ball` is the true
    /// state at `t`.
    fn expose(
        &mut self,
        t: f64,
        arm_now: &ArmServo,
        arm: &Chain,
        flight: &TrueFlight,
        ball: (&Vec3, &Vec3),
        rng: &mut ChaCha8Rng,
    ) {
        let at = |dt: f64| flight.propagate(ball.0, ball.1, dt).0;
        while self.next_stereo < t + DT {
            let stamp = self.next_stereo;
            self.next_stereo += self.world.stereo_period_s;
            self.expose_stereo(stamp, t, &at, rng);
        }
        for i in 0..self.next_hand.len() {
            while self.next_hand[i] < t + DT {
                let stamp = self.next_hand[i];
                self.next_hand[i] += self.world.hand[i].period_s;
                self.expose_hand(i, stamp, t, arm_now, arm, &at, rng);
            }
        }
    }

    fn expose_stereo(
        &mut self,
        stamp: f64,
        t: f64,
        at: &dyn Fn(f64) -> Vec3,
        rng: &mut ChaCha8Rng,
    ) {
        let link = &self.opts.world.stereo;
        let (start, len) = exposure(link, stamp, rng);
        let (p0, p1) = (at(start - t), at(start + len - t));
        let [l, r] = &self.world.stereo;
        let (look, jitter) = (&self.world.look, self.opts.world.centroid_jitter_px);
        let ml = l.measure(&mut self.imager, look, (&p0, &p1), &[], jitter, rng);
        let mr = r.measure(&mut self.imager, look, (&p0, &p1), &[], jitter, rng);
        if let (Some(a), Some(b)) = (ml, mr)
            && !rng.random_bool(link.drop)
        {
            self.stereo_queue.push(Pending {
                at: arrival(link, stamp, rng),
                item: StereoMeasurement {
                    t_img: stamp,
                    uv_left: a,
                    uv_right: b,
                },
            });
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn expose_hand(
        &mut self,
        i: usize,
        stamp: f64,
        t: f64,
        arm_now: &ArmServo,
        arm: &Chain,
        at: &dyn Fn(f64) -> Vec3,
        rng: &mut ChaCha8Rng,
    ) {
        let link = &self.opts.world.hand;
        let (start, len) = exposure(link, stamp, rng);
        let mid = start + 0.5 * len - t;
        let tool_from_world = arm_now.world_from_tool(arm, mid).inverse();
        let p0 = (tool_from_world * Point3::from(at(start - t))).coords;
        let p1 = (tool_from_world * Point3::from(at(start + len - t))).coords;
        let cam = &self.world.hand[i];
        let (look, jitter) = (&self.world.look, self.opts.world.centroid_jitter_px);
        let fingers = &self.world.fingers;
        if let Some(uv) = cam.measure(&mut self.imager, look, (&p0, &p1), fingers, jitter, rng)
            && !rng.random_bool(link.drop)
        {
            self.hand_queue.push(Pending {
                at: arrival(link, stamp, rng),
                item: HandMeasurement {
                    camera: i,
                    t_img: stamp,
                    uv,
                },
            });
        }
    }

    /// Delivers what has arrived by `t`: the newest stereo frame only
    /// (returned), every hand frame (into `hand_batch`).
    fn deliver(&mut self, t: f64) -> Option<StereoMeasurement> {
        let mut stereo: Option<StereoMeasurement> = None;
        self.stereo_queue.retain(|p| {
            if p.at <= t + 1e-9 {
                if stereo.is_none_or(|s| s.t_img < p.item.t_img) {
                    stereo = Some(p.item);
                }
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

/// The tool pose of the controller's uncorrected plan at `t` (the plan's
/// joints are encoder values: the true arm adds its offsets).
fn plan_pose(ctl: &CatchController, arm: &Chain, draw: &WorldDraw, n: usize, t: f64) -> Iso3 {
    let plan = ctl.plan_at(t).q + draw.joint_offsets;
    arm.forward(plan.as_slice().get(..n).unwrap_or(&[]))
}

/// The trace of step `t`.
fn trace_sample(
    ctl: &CatchController,
    arm: &Chain,
    draw: &WorldDraw,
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
        hand_plan: plan_pose(ctl, arm, draw, n, t).translation.vector,
    }
}

/// Whether the ball (tool frame, the step before and now) crossed the
/// palm plane `z = 0` near the palm: the fraction of the step at which it
/// did, and its distance from the palm centre there.
fn palm_crossing(prev_local: Option<Vec3>, local: &Vec3) -> Option<(f64, f64)> {
    let prev = prev_local?;
    if !(prev.z > 0.0 && local.z <= 0.0) {
        return None;
    }
    let f = prev.z / (prev.z - local.z);
    let at = prev + (local - prev) * f;
    let lateral = (at.x * at.x + at.y * at.y).sqrt();
    (lateral < 0.3).then_some((f, lateral))
}

/// The ball in the tool frame at step `t`, and the crossing if it reached
/// the palm since the step before (`prev_local`).
pub(super) fn palm_check<'a>(
    prev_local: Option<Vec3>,
    t: f64,
    world_from_tool: &'a Iso3,
    ball: &'a Vec3,
    ball_v: &'a Vec3,
) -> (Vec3, Option<Crossing<'a>>) {
    let local = (world_from_tool.inverse() * Point3::from(*ball)).coords;
    let crossing = palm_crossing(prev_local, &local).map(|(f, lateral)| Crossing {
        t: t - DT + f * DT,
        lateral,
        world_from_tool,
        ball,
        ball_v,
    });
    (local, crossing)
}

/// The moment the ball crosses the palm plane near the palm.
pub(super) struct Crossing<'a> {
    pub(super) t: f64,
    /// Ball centre to palm centre in the palm plane (m).
    pub(super) lateral: f64,
    pub(super) world_from_tool: &'a Iso3,
    pub(super) ball: &'a Vec3,
    pub(super) ball_v: &'a Vec3,
}

/// What the world sees of the catch at `at` (the controller's planned
/// catch time `planned_t`): position, arrival time and palm normal errors,
/// and success.
pub(super) fn judge_arrival(
    at: &Crossing<'_>,
    planned_t: Option<f64>,
    opts: &SimOptions,
    result: &mut TrialResult,
) {
    let c = &opts.criteria;
    let z_tool = at.world_from_tool.rotation * Vec3::z();
    let want = catch_normal(at.ball_v, opts.controller.face_ball);
    let angle = z_tool.dot(&want).clamp(-1.0, 1.0).acos().to_degrees();
    result.reached_palm = true;
    result.catch_error_m = at.lateral;
    result.normal_error_deg = angle;
    result.t_catch = Some(at.t);
    result.arrival_error_s = planned_t.map(|t| at.t - t);
    let on_time = result
        .arrival_error_s
        .is_some_and(|e| e.abs() <= c.closing_window_s);
    result.success = at.lateral <= c.tolerance_m && angle <= c.tolerance_deg && on_time;
}

/// Judges the catch at `at` into `result`: position, arrival time and
/// normal errors, success, the filter's error and the servo's correction.
fn judge_catch(
    ctl: &CatchController,
    arm: &Chain,
    draw: &WorldDraw,
    n: usize,
    at: &Crossing<'_>,
    opts: &SimOptions,
    result: &mut TrialResult,
) {
    judge_arrival(at, ctl.catch_point().map(|cp| cp.t), opts, result);
    if ctl.filter().is_initialised() {
        result.estimate_error_at_catch = Some(ctl.filter().predict_at(at.t).0 - at.ball);
    }
    if ctl.offset().updates() > 0 {
        let p_plan = plan_pose(ctl, arm, draw, n, at.t);
        result.correction_m =
            Some((p_plan.translation.vector - at.world_from_tool.translation.vector).norm());
    }
}
