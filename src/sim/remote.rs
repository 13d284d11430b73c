//! The simulated world as separate processes on the real clock, talking
//! to a `tagan run` over UDP (issue 25): the same throws as [`super`]'s
//! in-process runs, but the controller is another process that only sees
//! datagrams ([`tagan_runtime::controller::wire`]).
//!
//! * the **robot** ([`robot`], `tagan sim robot`): the true arm tracking
//!   the controller's commands at 1 kHz ([`super::throw`]'s servo), its
//!   encoders sent as `JointState`s; it owns the throw: on a request it
//!   homes the arm (flagged `HOMING`: the controller starts again from the
//!   new pose), launches the ball, judges the catch when the ball reaches
//!   the palm and answers with the outcome;
//! * the **vision senders** ([`vision`], `tagan sim stereo`, `tagan sim
//!   hand`): each camera exposing on its own clock and phase, the ball
//!   imaged through the TRUE camera and measured by the controller's
//!   centroid ([`super::sensors`]), one `Centroid` per camera per frame
//!   sent at the frame's latency, stamped with its exposure time;
//! * the **coordinator** ([`coordinator`], `tagan catch --remote`): asks
//!   the robot for throw after throw and summarises the outcomes into the
//!   table `tagan catch` prints.
//!
//! Throw `i` is drawn from `(seed, i)` exactly as in-process
//! ([`super::throw::throw`]: launch, aim, flight time, the world's draw),
//! in every process on its own, so every process flies the same ball; the
//! noise after the draw (encoders, exposure jitter, latency, centroid
//! jitter, frame loss) comes from each process's own stream. Between the
//! processes of the world (not the controller) the robot sends a
//! [`SimMessage::World`] every millisecond: the throw, its launch time and
//! the true joints, which the hand cameras ride on. These are JSON
//! datagrams of the simulator's own, never seen by the controller.
//!
//! Every time is `CLOCK_MONOTONIC` ([`tagan_runtime::realtime::clock`]),
//! the controller's clock: the world's processes and the controller must
//! share a host or a disciplined clock (`docs/reference/wire.md`, time base).

pub mod coordinator;
pub mod robot;
pub mod vision;

use std::net::{SocketAddr, UdpSocket};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;

use super::sensors::World;
use super::throw::{DT, throw};
use super::world::WorldDraw;
use super::{SimOptions, TrialResult};

/// Sender ids on the wire (`docs/reference/wire.md`: one per process).
pub mod sender {
    /// The stereo vision sender.
    pub const STEREO: u32 = 2;
    /// The hand vision sender.
    pub const HAND: u32 = 3;
    /// The robot.
    pub const ROBOT: u32 = 10;
}

/// The simulator's own datagrams between its processes (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimMessage {
    /// A vision sender asks the robot for its [`SimMessage::World`]s.
    Subscribe,
    /// The coordinator asks the robot for throw `trial`.
    Throw {
        /// The throw's index (seeded with `(seed, trial)`).
        trial: usize,
    },
    /// The robot's answer once the throw is judged.
    Outcome(ThrowOutcome),
    /// The robot to its subscribers, every millisecond.
    World(WorldState),
    /// Stop (coordinator to robot, robot to its subscribers).
    Quit,
}

/// The world's state the vision senders need.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldState {
    /// The seed every process must share.
    pub seed: u64,
    /// The throw in flight, with its launch time (s, the shared clock).
    pub flight: Option<(usize, f64)>,
    /// When the joints below were the arm's (s).
    pub t: f64,
    /// The true joints in encoder space (the throw's offsets are added by
    /// whoever needs the true pose) and their velocities.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
}

/// One throw as the world saw it: what [`TrialResult`] can hold of a
/// controller seen only through its commands, and the commands' checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ThrowOutcome {
    /// The throw.
    pub trial: usize,
    /// Caught ([`super::CatchCriteria`]).
    pub success: bool,
    /// Ball centre to palm centre at the palm plane, or the closest
    /// approach (m).
    pub catch_error_m: f64,
    /// Palm normal error at the catch (deg; NaN if not reached).
    pub normal_error_deg: f64,
    /// The ball reached the palm plane near the palm.
    pub reached_palm: bool,
    /// Arrival at the palm minus the planned catch time the commands
    /// carried (s).
    pub arrival_error_s: Option<f64>,
    /// First command flagged CORRECTED (s after the launch).
    pub first_correction_s: Option<f64>,
    /// Last one before the catch.
    pub last_correction_s: Option<f64>,
    /// First command in phase CATCHING (s after the launch).
    pub converged_s: Option<f64>,
    /// Commands received during the throw.
    pub commands: u64,
    /// Commands with a non-finite number.
    pub non_finite_commands: u64,
    /// Commands outside the joint position or velocity limits.
    pub out_of_limit_commands: u64,
    /// Ticks without a fresh command (older than 20 ms) during the flight.
    pub stale_command_ticks: u64,
}

impl ThrowOutcome {
    /// As a [`TrialResult`] (what the world cannot see is `None`).
    pub fn trial_result(&self) -> TrialResult {
        let mut r = TrialResult::unjudged();
        r.success = self.success;
        r.catch_error_m = self.catch_error_m;
        r.normal_error_deg = self.normal_error_deg;
        r.reached_palm = self.reached_palm;
        r.arrival_error_s = self.arrival_error_s;
        r.first_correction_s = self.first_correction_s;
        r.last_correction_s = self.last_correction_s;
        r.converged_s = self.converged_s;
        r
    }
}

/// Errors of the world's processes.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// A socket.
    #[error("{what}: {source}")]
    Socket {
        /// What was being done (names the address).
        what: String,
        /// The error.
        source: std::io::Error,
    },
    /// The simulation could not be set up.
    #[error(transparent)]
    Sim(#[from] super::SimError),
    /// A peer did not answer or answered nonsense.
    #[error("{0}")]
    Peer(String),
}

/// Binds a UDP socket, non-blocking.
pub fn bind_socket(addr: SocketAddr) -> Result<UdpSocket, RemoteError> {
    bind(addr)
}

/// Binds a UDP socket, non-blocking.
pub(crate) fn bind(addr: SocketAddr) -> Result<UdpSocket, RemoteError> {
    let s = UdpSocket::bind(addr).map_err(|source| RemoteError::Socket {
        what: format!("binding {addr}"),
        source,
    })?;
    s.set_nonblocking(true)
        .map_err(|source| RemoteError::Socket {
            what: format!("non-blocking {addr}"),
            source,
        })?;
    Ok(s)
}

/// Sends a [`SimMessage`] (errors ignored: UDP, a peer may be gone).
pub(crate) fn send(sock: &UdpSocket, to: SocketAddr, msg: &SimMessage) {
    if let Ok(b) = serde_json::to_vec(msg) {
        let _ = sock.send_to(&b, to);
    }
}

/// A [`SimMessage`] in a datagram, if it is one.
pub(crate) fn parse(bytes: &[u8]) -> Option<SimMessage> {
    if bytes.first() != Some(&b'{') && bytes.first() != Some(&b'"') {
        return None;
    }
    serde_json::from_slice(bytes).ok()
}

/// Throw `trial` as every process draws it: the ball's true states every
/// millisecond from the launch, the world's draw, and the process's own
/// noise stream (`salt` tells the processes apart).
pub(crate) struct ThrowSetup {
    /// Ball position and velocity at `k * DT` after the launch.
    pub ball: Vec<(Vec3, Vec3)>,
    /// The draw (flight, joint offsets, camera phases).
    pub draw: WorldDraw,
    /// This process's noise.
    pub noise: ChaCha8Rng,
}

impl ThrowSetup {
    /// Draws throw `trial` (the in-process generator: `(seed, trial)`).
    pub fn new(world: &World, opts: &SimOptions, trial: usize, salt: u64) -> ThrowSetup {
        let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
        rng.set_stream(trial as u64 + 1);
        let (p0, v0, draw) = throw(world, opts, &mut rng);
        let steps = (opts.duration_s / DT).ceil() as usize + 2;
        let mut ball = Vec::with_capacity(steps);
        let (mut p, mut v) = (p0, v0);
        for _ in 0..steps {
            ball.push((p, v));
            (p, v) = draw.flight.step(&p, &v, DT);
        }
        let mut noise = ChaCha8Rng::seed_from_u64(opts.seed ^ salt.wrapping_mul(0x9E37_79B9));
        noise.set_stream(trial as u64 + 1);
        ThrowSetup { ball, draw, noise }
    }

    /// The ball's true position and velocity `tau` seconds after the launch
    /// (from the sample before, by the true flight).
    pub fn ball_at(&self, tau: f64) -> (Vec3, Vec3) {
        let last = self.ball.len() - 1;
        let k = ((tau / DT).floor().max(0.0) as usize).min(last);
        let (p, v) = &self.ball[k];
        self.draw.flight.propagate(p, v, tau - k as f64 * DT)
    }
}
