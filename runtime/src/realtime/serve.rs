//! The catch controller on the real clock: datagrams in ([`wire`]:
//! centroids from the vision senders, joint states from the robot),
//! one [`CatchController::step`] per tick at an absolute deadline, one
//! command out. What `tagan run` runs.
//!
//! Each tick: sleep to the deadline ([`clock::sleep_until`]), drain every
//! waiting datagram (each checked: a bad one is dropped and counted by
//! reason), pair the stereo pair's left and right centroids by exposure
//! time, step the controller with the newest joint state, send the
//! command. Robot state older than [`ServeOptions::robot_timeout_s`] (or
//! none yet): the controller is not stepped and the last command is sent
//! again with phase Waiting (the arm holds), said once. No allocation in
//! the loop after [`Server::new`].

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::controller::wire::{self, CameraId, Command, Joints, Message, WireError};
use crate::controller::{
    CatchController, HandMeasurement, MAX_DOF, Phase, StepInput, StereoMeasurement,
};

use zerocopy::little_endian::{F64, U32};

use super::clock;
use super::stats::{Histogram, Summary};

/// Most hand-camera rows one tick passes to the controller.
const MAX_HAND_ROWS: usize = 64;
/// Largest datagram read (every kind is smaller).
const DATAGRAM_BYTES: usize = 2048;
/// Most distinct senders tracked for sequence numbers (and for the age
/// of their data).
const MAX_SENDERS: usize = 16;
/// A sender silent this long is forgotten (its next datagram starts it
/// again, as `docs/reference/wire.md` says; s).
const FORGET_S: f64 = 1.0;
/// A sequence number this far below the sender's last is a restart whose
/// first datagrams were lost (a reordered or duplicated datagram is never
/// this late: 0.5 s at 2 kHz).
const RESTART_GAP: u64 = 1000;
/// Left and right centroids pair when their exposure times agree to this (s).
const PAIR_TOLERANCE_S: f64 = 1e-6;

/// The loop's settings.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Where the vision and robot datagrams arrive.
    pub listen: SocketAddr,
    /// Where the commands go (none: computed and counted, not sent).
    pub robot: Option<SocketAddr>,
    /// Ticks per second.
    pub rate_hz: f64,
    /// Stop after this long (s); none: until `stop`.
    pub duration_s: Option<f64>,
    /// Robot state older than this holds the arm (s; libfranka stops after
    /// 20 missed 1 kHz packets).
    pub robot_timeout_s: f64,
    /// A datagram stamped this far ahead of the loop's clock is refused
    /// (s).
    pub future_tolerance_s: f64,
    /// The sender id of the commands.
    pub sender: u32,
}

impl ServeOptions {
    /// 1 kHz, a 20 ms robot timeout, 5 ms of future tolerance.
    pub fn new(listen: SocketAddr) -> ServeOptions {
        ServeOptions {
            listen,
            robot: None,
            rate_hz: 1000.0,
            duration_s: None,
            robot_timeout_s: 0.02,
            future_tolerance_s: 0.005,
            sender: 1,
        }
    }
}

/// Datagrams dropped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Dropped {
    /// Not a datagram of this wire format (too short, bad magic, unknown
    /// kind, wrong size).
    pub malformed: u64,
    /// Another version of the wire format.
    pub bad_version: u64,
    /// A sequence number not above the sender's last.
    pub repeated: u64,
    /// Stamped ahead of the loop's clock.
    pub future: u64,
    /// A camera the controller does not know, or a joint count that is not
    /// the arm's.
    pub unknown: u64,
    /// Non-finite numbers.
    pub non_finite: u64,
    /// A kind the loop does not take (commands, status), or no ball found.
    pub ignored: u64,
    /// More rows in one tick than the loop takes, or more senders.
    pub overflow: u64,
}

/// What the loop measured of itself.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct LoopReport {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that started later than one period after their deadline.
    pub deadline_misses: u64,
    /// Time between tick starts (s).
    pub period: Summary,
    /// Tick start after its deadline (s).
    pub lateness: Summary,
    /// The controller's step (s).
    pub step: Summary,
    /// Datagrams read.
    pub received: u64,
    /// Datagrams used.
    pub accepted: u64,
    /// Dropped, by reason.
    pub dropped: Dropped,
    /// Ticks held for want of fresh robot state.
    pub held_ticks: u64,
    /// Age of the joint state when used (s).
    pub robot_age: Summary,
    /// Age of the stereo pair the step used (exposure to the tick's
    /// start, s; a pair overtaken in the same tick is not used).
    pub stereo_age: Summary,
    /// Age of a hand camera's centroid (s).
    pub hand_age: Summary,
    /// Exposure of a stereo frame to the sending of the first command
    /// computed with it (s).
    pub stereo_latency: Summary,
    /// Exposure of a hand frame to the first command computed with it (s).
    pub hand_latency: Summary,
    /// Every sender heard from: its datagrams and the age of its data when
    /// used.
    pub senders: Vec<SenderReport>,
    /// Measurements the controller refused, by reason (its counts summed
    /// over the steps).
    pub rejected: RejectedReport,
    /// Ticks the arm was moved by another program (`JointState::HOMING`).
    pub homing_ticks: u64,
    /// Commands sent.
    pub commands_sent: u64,
    /// Ticks in each phase: waiting, tracking, catching.
    pub phase_ticks: [u64; 3],
}

/// One sender's datagrams and the age of its data.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SenderReport {
    /// Its id (`Header::sender`).
    pub sender: u32,
    /// Datagrams accepted from it.
    pub accepted: u64,
    /// Dropped as repeated (duplicate or reordered sequence number).
    pub repeated: u64,
    /// Times it started again (sequence number 0, or back after a second
    /// of silence).
    pub restarts: u64,
    /// Age of its data when used (s): a joint state at each tick it was
    /// the newest, a centroid at the tick that took it.
    pub age: Summary,
}

/// The controller's refusals ([`crate::controller::Rejections`]) summed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RejectedReport {
    /// Non-finite numbers.
    pub non_finite: u64,
    /// Too old, from the future, already used.
    pub stale: u64,
    /// A camera the controller does not know.
    pub unknown_camera: u64,
    /// No triangulation, behind the camera, a filter outlier.
    pub geometry: u64,
    /// A residual beyond the limit.
    pub inconsistent: u64,
}

/// A sender's sequence state and its histogram.
struct Sender {
    id: u32,
    seq: u64,
    heard: f64,
    age: Histogram,
    report: SenderReport,
}

/// Why the loop could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The listening socket.
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        /// The address.
        addr: SocketAddr,
        /// The error.
        source: std::io::Error,
    },
    /// A setting out of range.
    #[error("{0}")]
    Options(String),
}

/// The loop's state, allocated once.
pub struct Server {
    ctl: CatchController,
    opts: ServeOptions,
    sock: UdpSocket,
    buf: Box<[u8; DATAGRAM_BYTES]>,
    dof: usize,
    q: [f64; MAX_DOF],
    qd: [f64; MAX_DOF],
    robot_t: f64,
    /// The sender (index in `senders`) of the joint state in use.
    robot_sender: usize,
    /// The joint state in use says another program moves the arm.
    homing: bool,
    pending: [Option<(f64, [f64; 2])>; 2],
    stereo: Option<StereoMeasurement>,
    hand: Vec<HandMeasurement>,
    senders: Vec<Sender>,
    n_senders: usize,
    last: Command,
    seq: u64,
    said_hold: bool,
    report: LoopReport,
    hist: Hists,
}

struct Hists {
    period: Histogram,
    lateness: Histogram,
    step: Histogram,
    robot_age: Histogram,
    stereo_age: Histogram,
    hand_age: Histogram,
    stereo_latency: Histogram,
    hand_latency: Histogram,
}

impl Server {
    /// Binds the listening socket (non-blocking) and allocates every buffer.
    pub fn new(ctl: CatchController, dof: usize, opts: ServeOptions) -> Result<Server, ServeError> {
        if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0 && opts.rate_hz <= 20_000.0) {
            return Err(ServeError::Options(format!(
                "rate_hz = {} (must be in (0, 20000])",
                opts.rate_hz
            )));
        }
        let listen = |source| ServeError::Listen {
            addr: opts.listen,
            source,
        };
        let sock = UdpSocket::bind(opts.listen).map_err(listen)?;
        sock.set_nonblocking(true).map_err(listen)?;
        let hold = Joints::from_slices(
            &ctl.last_command().as_slice()[..dof],
            &[0.0; MAX_DOF][..dof],
        )
        .unwrap_or_default();
        let last = Command::new(opts.sender, 0, 0.0, &hold, Phase::Waiting, 0, 0);
        Ok(Server {
            ctl,
            sock,
            buf: Box::new([0; DATAGRAM_BYTES]),
            dof,
            q: [0.0; MAX_DOF],
            qd: [0.0; MAX_DOF],
            robot_t: f64::NEG_INFINITY,
            robot_sender: 0,
            homing: false,
            pending: [None, None],
            stereo: None,
            hand: Vec::with_capacity(MAX_HAND_ROWS),
            senders: (0..MAX_SENDERS)
                .map(|_| Sender {
                    id: 0,
                    seq: 0,
                    heard: f64::NEG_INFINITY,
                    age: Histogram::new(0.05),
                    report: SenderReport::default(),
                })
                .collect(),
            n_senders: 0,
            last,
            seq: 0,
            said_hold: false,
            report: LoopReport {
                senders: Vec::with_capacity(MAX_SENDERS),
                ..LoopReport::default()
            },
            hist: Hists {
                period: Histogram::new(0.1),
                lateness: Histogram::new(0.1),
                step: Histogram::new(0.01),
                robot_age: Histogram::new(0.1),
                stereo_age: Histogram::new(0.2),
                hand_age: Histogram::new(0.2),
                stereo_latency: Histogram::new(0.2),
                hand_latency: Histogram::new(0.2),
            },
            opts,
        })
    }

    /// The address the loop listens on (the port, when it was 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.sock.local_addr()
    }

    /// Runs until `stop` is set or the duration is over; what it measured.
    pub fn run(mut self, stop: &AtomicBool) -> LoopReport {
        let period = 1.0 / self.opts.rate_hz;
        let start = clock::now_s();
        let end = self.opts.duration_s.map_or(f64::INFINITY, |d| start + d);
        let (mut deadline, mut last_start) = (start, f64::NAN);
        while !stop.load(Ordering::Relaxed) && deadline < end {
            clock::sleep_until(deadline);
            let now = clock::now_s();
            self.hist.lateness.add(now - deadline);
            if now - deadline > period {
                self.report.deadline_misses += 1;
            }
            if last_start.is_finite() {
                self.hist.period.add(now - last_start);
            }
            last_start = now;
            self.tick(now);
            deadline += period;
            // After a long stall, skip the missed ticks instead of bursting.
            if deadline < now - period {
                deadline = now + period;
            }
        }
        self.finish()
    }

    fn finish(mut self) -> LoopReport {
        let h = &self.hist;
        self.report.period = h.period.summary();
        self.report.lateness = h.lateness.summary();
        self.report.step = h.step.summary();
        self.report.robot_age = h.robot_age.summary();
        self.report.stereo_age = h.stereo_age.summary();
        self.report.hand_age = h.hand_age.summary();
        self.report.stereo_latency = h.stereo_latency.summary();
        self.report.hand_latency = h.hand_latency.summary();
        // Into the capacity reserved in `new`: no allocation here either.
        self.report.senders.clear();
        for s in &self.senders[..self.n_senders] {
            self.report.senders.push(SenderReport {
                sender: s.id,
                age: s.age.summary(),
                ..s.report.clone()
            });
        }
        self.report
    }

    /// One tick at `now`.
    fn tick(&mut self, now: f64) {
        self.report.ticks += 1;
        self.hand.clear();
        self.stereo = None;
        self.drain(now);
        let age = now - self.robot_t;
        // NaN (no state yet: -inf) holds too.
        if age.is_nan() || age > self.opts.robot_timeout_s {
            self.hold(now);
            return;
        }
        self.said_hold = false;
        self.hist.robot_age.add(age);
        self.senders[self.robot_sender].age.add(age);
        if self.homing {
            self.follow(now);
            return;
        }
        let t0 = clock::now_s();
        let out = self.ctl.step(&StepInput {
            t: now,
            q: &self.q[..self.dof],
            stereo: self.stereo,
            hand: &self.hand,
        });
        self.hist.step.add(clock::now_s() - t0);
        if let Some(s) = self.stereo {
            self.hist.stereo_age.add(now - s.t_img);
        }
        self.report.phase_ticks[Command::phase_code(out.phase) as usize] += 1;
        let joints = Joints {
            dof: self.dof as u32,
            q: out.q_cmd.into(),
            qd: out.qd_cmd.into(),
        };
        let mut flags = 0;
        if out.corrected {
            flags |= Command::CORRECTED;
        }
        if self.count_rejections(&out.rejected) {
            flags |= Command::REJECTED;
        }
        let plan = self.ctl.plan_basis().map_or(0, |b| b.plan);
        let t_catch = match (out.phase, self.ctl.catch_point()) {
            (Phase::Catching, Some(cp)) => cp.t,
            _ => 0.0,
        };
        self.seq += 1;
        self.last = Command::new(
            self.opts.sender,
            self.seq,
            now,
            &joints,
            out.phase,
            plan,
            flags,
        )
        .with_catch_time(t_catch);
        self.send();
        self.latencies();
    }

    /// Sums the step's refusals; whether there was any.
    fn count_rejections(&mut self, r: &crate::controller::Rejections) -> bool {
        let c = &mut self.report.rejected;
        c.non_finite += r.non_finite as u64;
        c.stale += r.stale as u64;
        c.unknown_camera += r.unknown_camera as u64;
        c.geometry += r.geometry as u64;
        c.inconsistent += r.inconsistent as u64;
        r.non_finite + r.stale + r.unknown_camera + r.geometry + r.inconsistent > 0
    }

    /// Exposure to the command just sent, for every frame this tick's
    /// step used (each frame is passed to one step only: this command is
    /// the first computed with it).
    fn latencies(&mut self) {
        let sent = clock::now_s();
        if let Some(s) = self.stereo {
            self.hist.stereo_latency.add(sent - s.t_img);
        }
        for h in &self.hand {
            self.hist.hand_latency.add(sent - h.t_img);
        }
    }

    /// Another program moves the arm: the measured joints echoed as the
    /// command (phase Waiting), the controller made to start again from
    /// where the arm is when the homing ends.
    fn follow(&mut self, now: f64) {
        self.report.homing_ticks += 1;
        self.report.phase_ticks[0] += 1;
        self.ctl.restart();
        let joints = Joints {
            dof: self.dof as u32,
            q: self.q,
            qd: self.qd,
        };
        self.seq += 1;
        self.last = Command::new(
            self.opts.sender,
            self.seq,
            now,
            &joints,
            Phase::Waiting,
            0,
            0,
        );
        self.send();
    }

    /// No fresh robot state: the last command again, phase Waiting.
    fn hold(&mut self, now: f64) {
        self.report.held_ticks += 1;
        self.report.phase_ticks[0] += 1;
        if !self.said_hold && self.robot_t.is_finite() {
            // Once per outage (stderr: the loop's only print).
            eprintln!(
                "tagan run: robot state {:.1} ms old (limit {:.1} ms): holding the last command",
                (now - self.robot_t) * 1e3,
                self.opts.robot_timeout_s * 1e3
            );
            self.said_hold = true;
        }
        self.seq += 1;
        self.last.header = wire::Header::new(wire::Kind::Command, self.opts.sender, self.seq);
        self.last.t = F64::new(now);
        self.last.phase = U32::new(Command::WAITING);
        self.last.t_catch = F64::new(0.0);
        self.send();
    }

    fn send(&mut self) {
        if let Some(robot) = self.opts.robot
            && self.sock.send_to(self.last.as_bytes(), robot).is_ok()
        {
            self.report.commands_sent += 1;
        }
    }

    /// Reads every waiting datagram.
    fn drain(&mut self, now: f64) {
        loop {
            let n = match self.sock.recv_from(&mut self.buf[..]) {
                Ok((n, _)) => n,
                Err(_) => return,
            };
            self.report.received += 1;
            let msg = wire::parse(&self.buf[..n]);
            match msg {
                Ok(m) => self.take(m, now),
                Err(WireError::BadVersion { .. }) => self.report.dropped.bad_version += 1,
                Err(_) => self.report.dropped.malformed += 1,
            }
        }
    }

    /// The index of `sender` if `seq` is new from it (above its last; 0 or
    /// after a second of silence: the sender started again), recording it.
    fn fresh(&mut self, sender: u32, seq: u64, now: f64) -> Option<usize> {
        let known = self.senders[..self.n_senders]
            .iter()
            .position(|s| s.id == sender);
        let k = match known {
            Some(k) => k,
            None if self.n_senders < MAX_SENDERS => {
                let k = self.n_senders;
                self.n_senders += 1;
                let s = &mut self.senders[k];
                (s.id, s.report.sender, s.heard) = (sender, sender, f64::NEG_INFINITY);
                k
            }
            None => {
                self.report.dropped.overflow += 1;
                return None;
            }
        };
        let s = &mut self.senders[k];
        let restart = s.heard.is_finite()
            && (seq == 0 || seq.saturating_add(RESTART_GAP) < s.seq || now - s.heard > FORGET_S);
        if s.heard.is_finite() && seq <= s.seq && !restart {
            s.report.repeated += 1;
            self.report.dropped.repeated += 1;
            return None;
        }
        s.report.restarts += restart as u64;
        s.report.accepted += 1;
        (s.seq, s.heard) = (seq, now);
        Some(k)
    }

    fn take(&mut self, msg: Message, now: f64) {
        match msg {
            Message::Centroid(c) => {
                let (t, uv) = (c.t_img(), c.uv());
                if !c.found() {
                    self.report.dropped.ignored += 1;
                } else if !(t.is_finite() && uv.iter().all(|v| v.is_finite())) {
                    self.report.dropped.non_finite += 1;
                } else if t > now + self.opts.future_tolerance_s {
                    self.report.dropped.future += 1;
                } else if let Some(k) = self.fresh(c.header.sender(), c.header.seq(), now) {
                    self.centroid(c.camera(), t, uv, now, k);
                }
            }
            Message::JointState(j) => self.joint_state(&j, now),
            Message::Command(_) | Message::Status(_) => self.report.dropped.ignored += 1,
        }
    }

    /// A joint state: the arm's, finite, not from the future, newer than
    /// the last.
    fn joint_state(&mut self, j: &wire::JointState, now: f64) {
        let (t, joints) = (j.t(), j.joints());
        let q = &joints.q[..(joints.dof as usize).min(MAX_DOF)];
        if joints.dof as usize != self.dof {
            self.report.dropped.unknown += 1;
        } else if !(t.is_finite() && q.iter().all(|v| v.is_finite())) {
            self.report.dropped.non_finite += 1;
        } else if t > now + self.opts.future_tolerance_s {
            self.report.dropped.future += 1;
        } else if t <= self.robot_t {
            self.report.dropped.repeated += 1;
        } else if let Some(k) = self.fresh(j.header.sender(), j.header.seq(), now) {
            self.q[..self.dof].copy_from_slice(q);
            self.qd = joints.qd.map(|v| if v.is_finite() { v } else { 0.0 });
            self.robot_t = t;
            self.robot_sender = k;
            self.homing = j.homing();
            self.report.accepted += 1;
        }
    }

    /// A fresh centroid: a hand row, or one side of a stereo pair.
    fn centroid(&mut self, camera: Option<CameraId>, t: f64, uv: [f64; 2], now: f64, k: usize) {
        self.senders[k].age.add(now - t);
        let side = match camera {
            Some(CameraId::Hand(i)) if (i as usize) < self.ctl.hand_camera_names().len() => {
                if self.hand.len() < MAX_HAND_ROWS {
                    self.hand.push(HandMeasurement {
                        camera: i as usize,
                        t_img: t,
                        uv,
                    });
                    self.report.accepted += 1;
                    self.hist.hand_age.add(now - t);
                } else {
                    self.report.dropped.overflow += 1;
                }
                return;
            }
            Some(CameraId::StereoLeft) => 0,
            Some(CameraId::StereoRight) => 1,
            _ => {
                self.report.dropped.unknown += 1;
                return;
            }
        };
        self.pending[side] = Some((t, uv));
        self.report.accepted += 1;
        if let (Some((tl, l)), Some((tr, r))) = (self.pending[0], self.pending[1])
            && (tl - tr).abs() <= PAIR_TOLERANCE_S
        {
            self.stereo = Some(StereoMeasurement {
                t_img: tl,
                uv_left: l,
                uv_right: r,
            });
            self.pending = [None, None];
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::bundle::Bundle;
    use crate::controller::ControllerConfig;
    use crate::controller::wire::JointState;
    use crate::realtime::faults::{Faults, FaultySender};
    use crate::rig::Rig;
    use crate::testdata::{Throw, rig_dir};

    const LOOPBACK: &str = "127.0.0.1:0";

    /// What the fake robot saw: the commands, in order.
    struct RobotLog {
        commands: Vec<(f64, [f64; MAX_DOF], u32)>,
    }

    /// A loop over loopback for `seconds`: the server at 1 kHz, a robot
    /// that follows the commands and sends its joint state at 1 kHz (until
    /// `robot_stops_at`, s after the start), a stereo sender at 500 Hz and
    /// the hand cameras at 60 Hz seeing a throw through the bundle's
    /// cameras, and `garbage` random datagrams a tick on the server's port.
    fn run_loop(seconds: f64, robot_stops_at: f64, garbage: usize) -> (LoopReport, RobotLog, Rig) {
        run_lossy(seconds, robot_stops_at, garbage, Faults::default())
    }

    fn run_lossy(
        seconds: f64,
        robot_stops_at: f64,
        garbage: usize,
        faults: Faults,
    ) -> (LoopReport, RobotLog, Rig) {
        let rig = Rig::load(&rig_dir("chiba-mvhand")).unwrap();
        let bundle = Bundle::nominal(&rig);
        let dof = rig.arm.dof();
        let ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
        let robot = UdpSocket::bind(LOOPBACK).unwrap();
        robot.set_nonblocking(true).unwrap();
        let mut opts = ServeOptions::new(LOOPBACK.parse().unwrap());
        opts.robot = Some(robot.local_addr().unwrap());
        opts.duration_s = Some(seconds);
        let server = Server::new(ctl, dof, opts).unwrap();
        let addr = server.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let t0 = clock::now_s();
        let q0 = Throw::ready(&rig);
        let arm = Arc::new(Mutex::new(q0));
        let done = Arc::new(AtomicBool::new(false));
        let robot_thread = {
            let (arm, done, rig_arm) = (arm.clone(), done.clone(), rig.arm.clone());
            std::thread::spawn(move || {
                let mut log = RobotLog {
                    commands: Vec::new(),
                };
                let (mut buf, mut seq) = ([0u8; 512], 0u64);
                let mut next = clock::now_s();
                while !done.load(Ordering::Relaxed) {
                    while let Ok(n) = robot.recv(&mut buf) {
                        if let Ok(Message::Command(c)) = wire::parse(&buf[..n]) {
                            let q: [f64; MAX_DOF] = std::array::from_fn(|i| c.q_cmd[i].get());
                            log.commands.push((c.t(), q, c.phase.get()));
                            let mut a = arm.lock().unwrap();
                            a.as_mut_slice()[..rig_arm.dof()].copy_from_slice(&q[..rig_arm.dof()]);
                        }
                    }
                    clock::sleep_until(next);
                    let now = clock::now_s();
                    if now - t0 < robot_stops_at {
                        let q = *arm.lock().unwrap();
                        let joints = Joints::from_slices(&q.as_slice()[..dof], &[0.0; 7]).unwrap();
                        seq += 1;
                        let js = JointState::new(7, seq, now, &joints);
                        let _ = robot.send_to(js.as_bytes(), addr);
                        next += 1e-3;
                    }
                }
                log
            })
        };
        let vision_thread = {
            let (arm, done, rig) = (arm.clone(), done.clone(), rig.clone());
            let throw = Throw::new(&rig, &bundle);
            std::thread::spawn(move || {
                let sock = UdpSocket::bind(LOOPBACK).unwrap();
                let mut lossy = FaultySender::new(faults, 0x9e37_79b9_7f4a_7c15);
                let (mut seq, mut k) = (0u64, 0u64);
                let mut rng = 12345u64;
                let start = t0 + 0.05;
                let mut hand = Vec::new();
                while !done.load(Ordering::Relaxed) {
                    let now = clock::now_s();
                    let tau = now - start;
                    k += 1;
                    if (0.0..0.6).contains(&tau) && k.is_multiple_of(2) {
                        if let Some(s) = throw.stereo(tau) {
                            for (side, uv) in [
                                (CameraId::StereoLeft, s.uv_left),
                                (CameraId::StereoRight, s.uv_right),
                            ] {
                                seq += 1;
                                let c = wire::Centroid::new(
                                    3,
                                    seq,
                                    side,
                                    now,
                                    uv,
                                    20.0,
                                    wire::Centroid::FOUND,
                                );
                                lossy.send(&sock, addr, c.as_bytes(), now);
                            }
                        }
                        if k.is_multiple_of(17) {
                            let q = *arm.lock().unwrap();
                            let wt = rig.arm.forward(&q.as_slice()[..rig.arm.dof()]);
                            hand.clear();
                            throw.hand(tau, &wt, &mut hand);
                            for h in &hand {
                                seq += 1;
                                let c = wire::Centroid::new(
                                    3,
                                    seq,
                                    CameraId::Hand(h.camera as u32),
                                    now,
                                    h.uv,
                                    9.0,
                                    wire::Centroid::FOUND,
                                );
                                lossy.send(&sock, addr, c.as_bytes(), now);
                            }
                        }
                    }
                    for _ in 0..garbage {
                        // xorshift: random lengths and bytes, some with the magic.
                        rng ^= rng << 13;
                        rng ^= rng >> 7;
                        rng ^= rng << 17;
                        let len = (rng % 200) as usize;
                        let mut bytes: Vec<u8> =
                            (0..len).map(|i| (rng >> (i % 56)) as u8).collect();
                        if len >= 4 && rng.is_multiple_of(3) {
                            bytes[..4].copy_from_slice(b"TGWR");
                        }
                        let _ = sock.send_to(&bytes, addr);
                    }
                    lossy.flush(&sock, now);
                    clock::sleep_until(now + 1e-3);
                }
            })
        };
        let report = server.run(&stop);
        done.store(true, Ordering::Relaxed);
        vision_thread.join().unwrap();
        let log = robot_thread.join().unwrap();
        (report, log, rig)
    }

    fn check_commands(log: &RobotLog, rig: &Rig) {
        let (lo, hi) = (rig.arm.lower_limits(), rig.arm.upper_limits());
        for (t, q, _) in &log.commands {
            for i in 0..rig.arm.dof() {
                assert!(
                    q[i].is_finite() && q[i] >= lo[i] - 1e-9 && q[i] <= hi[i] + 1e-9,
                    "t {t}: joint {i} = {}",
                    q[i]
                );
            }
        }
    }

    /// A throw over loopback at 1 kHz on the real clock: the loop ticks on
    /// time (on a loaded 2-core test machine: few misses), takes the
    /// datagrams and tracks the throw (alone it catches: 656 ticks of 1000
    /// catching; beside the other loopback tests it may not reach the
    /// catch, so only tracking is asserted), and every command the robot
    /// gets is finite and within the joint limits.
    #[test]
    fn a_throw_over_loopback_on_the_real_clock() {
        let (r, log, rig) = run_loop(1.0, f64::INFINITY, 0);
        println!(
            "loopback: {} ticks, {} misses, period p50 {:.1} p99 {:.1} max {:.1} us, step p50 {:.1} p99 {:.1} us, received {}, accepted {}, dropped {:?}, held {}, phases {:?}, stereo age p50 {:.2} ms, exposure to command p50 {:.2} ms",
            r.ticks,
            r.deadline_misses,
            r.period.p50_s * 1e6,
            r.period.p99_s * 1e6,
            r.period.max_s * 1e6,
            r.step.p50_s * 1e6,
            r.step.p99_s * 1e6,
            r.received,
            r.accepted,
            r.dropped,
            r.held_ticks,
            r.phase_ticks,
            r.stereo_age.p50_s * 1e3,
            r.stereo_latency.p50_s * 1e3
        );
        assert!((900..=1010).contains(&r.ticks), "{} ticks", r.ticks);
        // A frame's command leaves after the tick that took it started.
        assert!(r.stereo_latency.count > 100, "{:?}", r.stereo_latency);
        assert!(r.stereo_latency.p50_s >= r.stereo_age.p50_s);
        assert!(r.stereo_latency.p50_s < 0.01, "{:?}", r.stereo_latency);
        // Each sender is reported with the age of its data.
        let robot = r.senders.iter().find(|s| s.sender == 7).expect("robot");
        assert!(robot.accepted > 800 && robot.age.count > 800, "{robot:?}");
        assert!(robot.age.p50_s < 0.002, "{robot:?}");
        assert!(r.deadline_misses < 100, "{} misses", r.deadline_misses);
        assert!(
            r.phase_ticks[1] + r.phase_ticks[2] > 100,
            "{:?}",
            r.phase_ticks
        );
        assert!(
            r.accepted > 1000 && r.dropped == Dropped::default(),
            "{} {:?}",
            r.accepted,
            r.dropped
        );
        assert!(
            log.commands.len() as u64 >= r.commands_sent * 9 / 10,
            "{} of {}",
            log.commands.len(),
            r.commands_sent
        );
        check_commands(&log, &rig);
    }

    /// Faults on the wire: garbage datagrams every tick are dropped and
    /// counted; the robot falling silent holds the arm (the last command
    /// again, phase Waiting) and is said; no command is non-finite or out
    /// of limits.
    #[test]
    fn garbage_and_a_silent_robot_are_survived() {
        let (r, log, rig) = run_loop(0.8, 0.4, 10);
        println!(
            "faults: dropped {:?}, held {} ticks, received {}",
            r.dropped, r.held_ticks, r.received
        );
        assert!(
            r.dropped.malformed + r.dropped.bad_version > 1000,
            "{:?}",
            r.dropped
        );
        assert!(r.held_ticks > 200, "{} held ticks", r.held_ticks);
        let after: Vec<_> = log
            .commands
            .iter()
            .filter(|(t, _, _)| *t > log.commands[0].0 + 0.5)
            .collect();
        assert!(!after.is_empty() && after.iter().all(|(_, _, phase)| *phase == Command::WAITING));
        // Held: the same position every time.
        assert!(after.windows(2).all(|w| w[0].1 == w[1].1));
        check_commands(&log, &rig);
    }

    /// 30 % of the vision datagrams lost, then 5 % duplicated and 5 %
    /// reordered: the duplicates and the late ones are dropped as repeated
    /// (sequence numbers only rise), the throw is still tracked (measured
    /// alone: 141 ticks tracking and 652-654 catching, as clean; with the
    /// other loopback tests running beside it on 2 cores a run may track
    /// without reaching the catch, so that is not asserted), and every
    /// command is finite and within the limits.
    #[test]
    fn lost_duplicated_and_reordered_vision_datagrams_are_survived() {
        let lossy = Faults {
            drop: 0.3,
            ..Faults::default()
        };
        let (r, log, rig) = run_lossy(1.0, f64::INFINITY, 0, lossy);
        println!(
            "30 % lost: accepted {}, dropped {:?}, phases {:?}",
            r.accepted, r.dropped, r.phase_ticks
        );
        assert!(
            r.phase_ticks[1] + r.phase_ticks[2] > 100,
            "{:?}",
            r.phase_ticks
        );
        check_commands(&log, &rig);
        let shuffled = Faults {
            drop: 0.0,
            duplicate: 0.05,
            reorder: 0.05,
            delay_max_s: 0.005,
        };
        let (r, log, rig) = run_lossy(1.0, f64::INFINITY, 0, shuffled);
        println!(
            "5 % duplicated, 5 % reordered: accepted {}, dropped {:?}, phases {:?}",
            r.accepted, r.dropped, r.phase_ticks
        );
        assert!(r.dropped.repeated > 5, "{:?}", r.dropped);
        assert!(
            r.phase_ticks[1] + r.phase_ticks[2] > 100,
            "{:?}",
            r.phase_ticks
        );
        check_commands(&log, &rig);
    }

    /// `JointState::HOMING`: while flagged, nothing is stepped and the
    /// command echoes the measured joints (phase Waiting); once it clears
    /// the controller starts from where the arm is (without the flag it
    /// would hold its old command and pull the arm back). A sender whose
    /// sequence number goes back to 0 is taken as restarted; a datagram
    /// repeating its time is dropped.
    #[test]
    fn a_homing_arm_is_followed_and_a_restarted_sender_is_heard() {
        let rig = Rig::load(&rig_dir("chiba-mvhand")).unwrap();
        let bundle = Bundle::nominal(&rig);
        let dof = rig.arm.dof();
        let ctl = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
        let robot = UdpSocket::bind(LOOPBACK).unwrap();
        robot
            .set_read_timeout(Some(std::time::Duration::from_millis(500)))
            .unwrap();
        let mut opts = ServeOptions::new(LOOPBACK.parse().unwrap());
        opts.robot = Some(robot.local_addr().unwrap());
        let mut server = Server::new(ctl, dof, opts).unwrap();
        let to = server.local_addr().unwrap();
        let pose = |d: f64| -> Vec<f64> {
            (0..dof)
                .map(|i| {
                    rig.home_joints.get(i).copied().unwrap_or(0.0) + if i < 3 { d } else { 0.0 }
                })
                .collect()
        };
        let (q_a, q_b) = (pose(0.1), pose(-0.15));
        let zeros = vec![0.0; dof];
        // Sends a joint state, ticks once, returns the command sent.
        let mut step = |seq: u64, q: &[f64], flags: u32| -> Command {
            let j = Joints::from_slices(q, &zeros).unwrap();
            let js = JointState::new(10, seq, clock::now_s(), &j).with_flags(flags);
            robot.send_to(js.as_bytes(), to).unwrap();
            std::thread::sleep(std::time::Duration::from_millis(2));
            server.tick(clock::now_s());
            let mut buf = [0u8; 256];
            let n = robot.recv(&mut buf).expect("a command each tick");
            match wire::parse(&buf[..n]) {
                Ok(Message::Command(c)) => c,
                other => panic!("{other:?}"),
            }
        };
        let near = |c: &Command, q: &[f64]| {
            let got = c.joints();
            (0..dof).all(|i| (got.q[i] - q[i]).abs() < 1e-9)
        };
        let c = step(0, &q_a, 0);
        assert!(near(&c, &q_a), "the first step starts where the arm is");
        for k in 1..4 {
            let c = step(k, &q_b, JointState::HOMING);
            assert!(near(&c, &q_b), "homing: the command follows the arm");
            assert_eq!(c.phase(), Some(Phase::Waiting));
        }
        let c = step(4, &q_b, 0);
        assert!(
            near(&c, &q_b),
            "after homing: starts from the new pose, {:?}",
            c.joints().q
        );
        let c = step(5, &q_b, 0);
        assert!(near(&c, &q_b), "and holds it");
        // The robot restarts: sequence 0 again.
        step(0, &q_b, 0);
        // Far ahead, then restarted with its first datagrams lost: more
        // than RESTART_GAP below its last.
        step(5000, &q_b, 0);
        step(3, &q_b, 0);
        let r = server.finish();
        assert_eq!(r.homing_ticks, 3);
        let s = r.senders.iter().find(|s| s.sender == 10).unwrap();
        assert_eq!((s.accepted, s.restarts, s.repeated), (9, 2, 0), "{s:?}");
        assert_eq!(r.dropped.repeated, 0);
    }
}
