//! The simulated robot as its own process: the true arm at 1 kHz on the
//! real clock, tracking the newest command from the controller, its
//! encoders sent as `JointState`s, and the throws: homing, launch, the
//! catch judged when the ball reaches the palm ([`super`]).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};

use tagan_runtime::controller::wire::{self, Command, JointState, Joints, Message};
use tagan_runtime::realtime::clock;

use crate::controller::{JointVec, MAX_DOF, Phase};
use crate::geometry::Vec3;
use crate::rig::Rig;

use super::super::sensors::World;
use super::super::throw::{ArmServo, DT, judge_arrival, palm_check};
use super::super::{SimOptions, TrialResult};
use super::{RemoteError, SimMessage, ThrowOutcome, ThrowSetup, WorldState, bind, parse, sender};

/// The noise stream's salt of the robot.
const SALT: u64 = 1;
/// Largest datagram read.
const DATAGRAM_BYTES: usize = 2048;
/// The truth's joint offsets stand in for the bundle's in the limit check
/// of the commands (they differ by the calibration's error, well below
/// this; rad).
const OFFSET_TOLERANCE_RAD: f64 = 1e-3;

/// The robot's settings.
#[derive(Debug, Clone)]
pub struct RobotOptions {
    /// Commands and requests arrive here.
    pub listen: SocketAddr,
    /// Where the joint states go (none: to whoever sent the first
    /// command).
    pub controller: Option<SocketAddr>,
    /// Homing before a throw: the arm moved to the start pose by "another
    /// program", flagged `HOMING` (s).
    pub homing_s: f64,
    /// Then still, unflagged, before the launch (the controller starts
    /// from the new pose; s).
    pub armed_s: f64,
    /// A command older than this is stale (counted; s).
    pub command_timeout_s: f64,
    /// Fault: in every throw, no joint state is sent from this long after
    /// the launch to the throw's end (s).
    pub silent_after_s: Option<f64>,
}

impl RobotOptions {
    /// 0.2 s homing, 0.15 s armed, a 20 ms command timeout, no fault.
    pub fn new(listen: SocketAddr) -> RobotOptions {
        RobotOptions {
            listen,
            controller: None,
            homing_s: 0.2,
            armed_s: 0.15,
            command_timeout_s: 0.02,
            silent_after_s: None,
        }
    }
}

/// Where a throw is.
enum Stage {
    /// Between throws.
    Idle,
    /// Moved by another program until `until`.
    Homing { until: f64 },
    /// Still, the controller armed, until the launch.
    Armed,
    /// The ball flies.
    Flight,
}

/// The throw being run.
struct Run {
    trial: usize,
    setup: ThrowSetup,
    stage: Stage,
    t_launch: f64,
    prev_local: Option<Vec3>,
    closest: f64,
    result: TrialResult,
    outcome: ThrowOutcome,
    planned_catch: Option<f64>,
}

/// The newest command.
#[derive(Clone, Copy)]
struct Latest {
    q: JointVec,
    qd: JointVec,
    t_received: f64,
    seq: u64,
}

/// The robot process's state.
struct Robot<'a> {
    rig: &'a Rig,
    world: &'a World,
    opts: &'a SimOptions,
    ro: &'a RobotOptions,
    sock: UdpSocket,
    controller: Option<SocketAddr>,
    coordinator: Option<SocketAddr>,
    subscribers: Vec<SocketAddr>,
    servo: ArmServo,
    cmd: Option<Latest>,
    run: Option<Run>,
    t_arm: f64,
    seq: u64,
    encoders: Vec<f64>,
    idle_noise: rand_chacha::ChaCha8Rng,
}

/// Runs the robot until `stop` or a [`SimMessage::Quit`]; the throws
/// judged.
pub fn run_robot(
    rig: &Rig,
    world: &World,
    opts: &SimOptions,
    ro: &RobotOptions,
    sock: UdpSocket,
    stop: &AtomicBool,
) -> Result<usize, RemoteError> {
    let first = ThrowSetup::new(world, opts, 0, SALT);
    let servo = ArmServo::new(rig, opts, &first.draw);
    let n = servo.n;
    let mut r = Robot {
        rig,
        world,
        opts,
        ro,
        sock,
        controller: ro.controller,
        coordinator: None,
        subscribers: Vec::new(),
        servo,
        cmd: None,
        run: None,
        t_arm: clock::now_s(),
        seq: 0,
        encoders: vec![0.0; n],
        idle_noise: first.noise,
    };
    let mut judged = 0;
    let mut deadline = r.t_arm;
    while !stop.load(Ordering::Relaxed) {
        clock::sleep_until(deadline);
        let now = clock::now_s();
        if !r.drain(now) {
            break;
        }
        let before = r.t_arm;
        while r.t_arm + DT <= now {
            r.t_arm += DT;
            judged += r.step() as usize;
        }
        // One joint state per new arm state (a tick that woke early has
        // none: the same reading twice would be dropped as repeated).
        if r.t_arm > before {
            r.publish();
        }
        deadline += DT;
        if deadline < now - DT {
            deadline = now + DT;
        }
    }
    for s in &r.subscribers {
        super::send(&r.sock, *s, &SimMessage::Quit);
    }
    Ok(judged)
}

/// Binds the robot's socket (before [`run_robot`], so the caller can say
/// where it listens).
pub fn bind_robot(ro: &RobotOptions) -> Result<UdpSocket, RemoteError> {
    bind(ro.listen)
}

impl Robot<'_> {
    /// Reads every waiting datagram; `false` on Quit.
    fn drain(&mut self, now: f64) -> bool {
        let mut buf = [0u8; DATAGRAM_BYTES];
        while let Ok((n, from)) = self.sock.recv_from(&mut buf) {
            let bytes = &buf[..n];
            if let Ok(Message::Command(c)) = wire::parse(bytes) {
                self.command(&c, from, now);
                continue;
            }
            match parse(bytes) {
                Some(SimMessage::Subscribe) if !self.subscribers.contains(&from) => {
                    self.subscribers.push(from)
                }
                Some(SimMessage::Throw { trial }) => {
                    self.coordinator = Some(from);
                    self.start(trial);
                }
                Some(SimMessage::Quit) => return false,
                _ => {}
            }
        }
        true
    }

    /// A command: the newest by sequence number is tracked; in a throw it
    /// is checked (finite, within the limits) and its phase, flags and
    /// catch time are recorded.
    fn command(&mut self, c: &Command, from: SocketAddr, now: f64) {
        self.controller.get_or_insert(from);
        if self
            .cmd
            .is_some_and(|l| c.header.seq() <= l.seq && c.header.seq() != 0)
        {
            return;
        }
        let j = c.joints();
        let q = JointVec::from_fn(|i, _| j.q[i]);
        let qd = JointVec::from_fn(|i, _| j.qd[i]);
        let finite = q.iter().chain(qd.iter()).all(|v| v.is_finite());
        let within = finite && self.within_limits(&q, &qd);
        if let Some(run) = &mut self.run
            && matches!(run.stage, Stage::Flight)
        {
            let o = &mut run.outcome;
            o.commands += 1;
            o.non_finite_commands += !finite as u64;
            o.out_of_limit_commands += (finite && !within) as u64;
            let tau = c.t() - run.t_launch;
            if c.flags.get() & Command::CORRECTED != 0 {
                o.first_correction_s.get_or_insert(tau);
                o.last_correction_s = Some(tau);
            }
            if c.phase() == Some(Phase::Catching) {
                o.converged_s.get_or_insert(tau);
                run.planned_catch = c.catch_time().map(|t| t - run.t_launch);
            }
        }
        if finite {
            self.cmd = Some(Latest {
                q,
                qd,
                t_received: now,
                seq: c.header.seq(),
            });
        }
    }

    /// Within the arm's position limits (the command plus the true
    /// offsets, see [`OFFSET_TOLERANCE_RAD`]) and velocity limits.
    fn within_limits(&self, q: &JointVec, qd: &JointVec) -> bool {
        let arm = &self.rig.arm;
        let off = self.servo.offsets();
        (0..self.servo.n).all(|i| {
            let m = q[i] + off[i];
            let v = arm
                .velocity_limits()
                .get(i)
                .copied()
                .unwrap_or(f64::INFINITY);
            m >= arm.lower_limits()[i] - OFFSET_TOLERANCE_RAD
                && m <= arm.upper_limits()[i] + OFFSET_TOLERANCE_RAD
                && qd[i].abs() <= v + 1e-9
        })
    }

    /// Throw `trial`: drawn, the arm homed to its start pose.
    fn start(&mut self, trial: usize) {
        let setup = ThrowSetup::new(self.world, self.opts, trial, SALT);
        self.servo = ArmServo::new(self.rig, self.opts, &setup.draw);
        self.cmd = None;
        self.run = Some(Run {
            trial,
            setup,
            stage: Stage::Homing {
                until: self.t_arm + self.ro.homing_s,
            },
            t_launch: f64::INFINITY,
            prev_local: None,
            closest: f64::INFINITY,
            result: TrialResult::unjudged(),
            outcome: ThrowOutcome {
                trial,
                normal_error_deg: f64::NAN,
                ..ThrowOutcome::default()
            },
            planned_catch: None,
        });
    }

    /// One millisecond of the world at `t_arm`; whether a throw ended.
    fn step(&mut self) -> bool {
        let t = self.t_arm;
        let (flying, homing) = self.advance_stage(t);
        let ended = flying && self.fly(t);
        if ended {
            if let Some(run) = self.run.as_mut() {
                run.stage = Stage::Idle;
            }
            self.report();
        } else if !homing {
            self.track(t);
        }
        ended
    }

    /// Homing -> armed -> flight by the clock: (in flight, homing).
    fn advance_stage(&mut self, t: f64) -> (bool, bool) {
        let Some(run) = &mut self.run else {
            return (false, false);
        };
        match run.stage {
            Stage::Homing { until } if t >= until => {
                run.stage = Stage::Armed;
                // The launch on the arm's 1 ms grid.
                run.t_launch = t + (self.ro.armed_s / DT).round() * DT;
            }
            Stage::Armed if t >= run.t_launch - 1e-9 => run.stage = Stage::Flight,
            _ => {}
        }
        (
            matches!(run.stage, Stage::Flight),
            matches!(run.stage, Stage::Homing { .. }),
        )
    }

    /// The arm one step towards the newest command (none or stale: holds).
    fn track(&mut self, t: f64) {
        let (q, _) = self.servo.state();
        let hold = (*q, JointVec::zeros());
        let (q_cmd, qd_cmd) = match self.cmd {
            Some(c) if t - c.t_received <= self.ro.command_timeout_s => (c.q, c.qd),
            _ => {
                if let Some(run) = &mut self.run
                    && matches!(run.stage, Stage::Flight)
                {
                    run.outcome.stale_command_ticks += 1;
                }
                hold
            }
        };
        self.servo
            .track_command(&q_cmd, &qd_cmd, &self.opts.arm, DT);
    }

    /// The flight at `t`: the ball against the palm (as in-process: the
    /// tool pose before this step's motion); whether the throw ended.
    fn fly(&mut self, t: f64) -> bool {
        let arm = &self.rig.arm;
        let world_from_tool = self.servo.world_from_tool(arm, 0.0);
        let Some(run) = &mut self.run else {
            return false;
        };
        let tau = t - run.t_launch;
        let (ball, ball_v) = run.setup.ball_at(tau);
        let (local, crossing) = palm_check(run.prev_local, tau, &world_from_tool, &ball, &ball_v);
        run.closest = run.closest.min(local.norm());
        if let Some(at) = crossing {
            judge_arrival(&at, run.planned_catch, self.opts, &mut run.result);
            return true;
        }
        run.prev_local = Some(local);
        ball.z < -0.2 || tau > self.opts.duration_s
    }

    /// The judged throw to the coordinator.
    fn report(&mut self) {
        let Some(run) = &mut self.run else { return };
        let r = &run.result;
        let o = &mut run.outcome;
        o.success = r.success;
        o.reached_palm = r.reached_palm;
        o.catch_error_m = if r.reached_palm {
            r.catch_error_m
        } else {
            run.closest
        };
        o.normal_error_deg = r.normal_error_deg;
        o.arrival_error_s = r.arrival_error_s;
        if let Some(c) = self.coordinator {
            super::send(&self.sock, c, &SimMessage::Outcome(o.clone()));
        }
    }

    /// The joint state to the controller (unless silenced by the fault)
    /// and the world's state to the vision senders.
    fn publish(&mut self) {
        let t = self.t_arm;
        let (stage_homing, flight, silent) = match &self.run {
            Some(run) => (
                matches!(run.stage, Stage::Homing { .. }),
                matches!(run.stage, Stage::Armed | Stage::Flight)
                    .then_some((run.trial, run.t_launch)),
                matches!(run.stage, Stage::Flight)
                    && self
                        .ro
                        .silent_after_s
                        .is_some_and(|s| t - run.t_launch >= s),
            ),
            None => (false, None, false),
        };
        let noise = match &mut self.run {
            Some(run) => &mut run.setup.noise,
            None => &mut self.idle_noise,
        };
        self.servo
            .read_encoders(&self.opts.world.arm, noise, &mut self.encoders);
        if let Some(to) = self.controller
            && !silent
        {
            let (_, qd) = self.servo.state();
            let qd = &qd.as_slice()[..self.servo.n.min(MAX_DOF)];
            if let Some(j) = Joints::from_slices(&self.encoders, qd) {
                let flags = if stage_homing { JointState::HOMING } else { 0 };
                let js = JointState::new(sender::ROBOT, self.seq, t, &j).with_flags(flags);
                self.seq += 1;
                let _ = self.sock.send_to(js.as_bytes(), to);
            }
        }
        let (q, qd) = self.servo.state();
        let n = self.servo.n;
        let msg = SimMessage::World(WorldState {
            seed: self.opts.seed,
            flight,
            t,
            q: q.as_slice()[..n].to_vec(),
            qd: qd.as_slice()[..n].to_vec(),
        });
        for s in &self.subscribers {
            super::send(&self.sock, *s, &msg);
        }
    }
}
