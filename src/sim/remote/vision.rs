//! A simulated vision PC as its own process: the stereo pair or the hand
//! cameras, each exposing on its own clock and phase while a throw flies,
//! the ball imaged through the TRUE camera and measured by the
//! controller's centroid ([`super::super::sensors::TrueCamera::measure`]),
//! one `Centroid` per camera per frame sent to the controller at the
//! frame's latency, stamped with its exposure time; the network's faults
//! on the way if asked ([`FaultySender`]).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Point3;
use rand::Rng;
use tagan_runtime::controller::wire::{CameraId, Centroid};
use tagan_runtime::realtime::clock;
use tagan_runtime::realtime::faults::{FaultCounts, Faults, FaultySender};

use crate::controller::JointVec;
use crate::rig::Rig;

use super::super::SimOptions;
use super::super::imaging::BallImager;
use super::super::sensors::World;
use super::super::throw::{arrival, exposure};
use super::super::world::CameraLink;
use super::{RemoteError, SimMessage, ThrowSetup, WorldState, parse, sender};

/// Which cameras a sender runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VisionRole {
    /// The external stereo pair (one trigger: left and right share each
    /// exposure).
    Stereo,
    /// The hand cameras.
    Hand,
}

impl VisionRole {
    fn salt(self) -> u64 {
        match self {
            VisionRole::Stereo => 2,
            VisionRole::Hand => 3,
        }
    }

    fn sender(self) -> u32 {
        match self {
            VisionRole::Stereo => sender::STEREO,
            VisionRole::Hand => sender::HAND,
        }
    }
}

/// A vision sender's settings.
#[derive(Debug, Clone)]
pub struct VisionOptions {
    /// The cameras.
    pub role: VisionRole,
    /// The robot (the world's state comes from it).
    pub world: SocketAddr,
    /// The controller (`tagan run --listen`).
    pub controller: SocketAddr,
    /// Faults on the centroids' way.
    pub faults: Faults,
}

/// What a vision sender did.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct VisionReport {
    /// Throws seen.
    pub throws: u64,
    /// Frames exposed (one per camera per exposure).
    pub frames: u64,
    /// Frames with the ball found.
    pub found: u64,
    /// Frames lost by the world (its frame loss), not sent.
    pub lost: u64,
    /// The network's faults.
    pub faults: FaultCounts,
}

/// A camera's measurement of a frame: the centroid and the blob's area,
/// or nothing found.
type Blob = Option<([f64; 2], f64)>;

/// One camera's next frame.
struct Next {
    /// Its stamp, s after the launch.
    stamp: f64,
    /// Its true exposure (start, length), s after the launch.
    exposure: (f64, f64),
}

/// A frame measured, waiting for its latency.
struct Pending {
    at: f64,
    msg: Centroid,
}

/// The throw being imaged.
struct Imaging {
    trial: usize,
    t_launch: f64,
    setup: ThrowSetup,
    next: Vec<Next>,
}

/// The sender's state.
struct Sender<'a> {
    rig: &'a Rig,
    world: &'a World,
    opts: &'a SimOptions,
    vo: &'a VisionOptions,
    sock: UdpSocket,
    faulty: FaultySender,
    imager: BallImager,
    state: Option<WorldState>,
    imaging: Option<Imaging>,
    pending: Vec<Pending>,
    seq: u64,
    report: VisionReport,
}

/// Runs until `stop`, a [`SimMessage::Quit`] from the robot, or
/// `idle_limit_s` without a word from it.
pub fn run_vision(
    rig: &Rig,
    world: &World,
    opts: &SimOptions,
    vo: &VisionOptions,
    sock: UdpSocket,
    stop: &AtomicBool,
    idle_limit_s: f64,
) -> Result<VisionReport, RemoteError> {
    vo.faults.check().map_err(RemoteError::Peer)?;
    let seed = opts.seed ^ (vo.role.salt() << 32) ^ std::process::id() as u64;
    let mut s = Sender {
        rig,
        world,
        opts,
        vo,
        sock,
        faulty: FaultySender::new(vo.faults, seed),
        imager: BallImager::new(),
        state: None,
        imaging: None,
        pending: Vec::new(),
        seq: 0,
        report: VisionReport::default(),
    };
    let mut heard = clock::now_s();
    let mut asked = f64::NEG_INFINITY;
    while !stop.load(Ordering::Relaxed) {
        let now = clock::now_s();
        // Subscribe until the robot speaks, and again now and then (it
        // may have restarted).
        if now - asked > 0.5 {
            super::send(&s.sock, vo.world, &SimMessage::Subscribe);
            asked = now;
        }
        match s.drain() {
            Some(true) => heard = now,
            Some(false) => {}
            None => break,
        }
        if now - heard > idle_limit_s {
            return Err(RemoteError::Peer(format!(
                "no word from the robot at {} for {idle_limit_s} s",
                vo.world
            )));
        }
        s.follow_throw();
        s.expose(now);
        s.deliver(now);
        clock::sleep_until(s.next_wake(now));
    }
    s.report.faults = s.faulty.counts();
    Ok(s.report)
}

impl Sender<'_> {
    /// Reads the robot's messages: `Some(heard anything)`, `None` on Quit.
    fn drain(&mut self) -> Option<bool> {
        let mut buf = [0u8; 4096];
        let mut heard = false;
        while let Ok((n, _)) = self.sock.recv_from(&mut buf) {
            match parse(&buf[..n]) {
                Some(SimMessage::World(w)) if w.seed == self.opts.seed => {
                    self.state = Some(w);
                    heard = true;
                }
                Some(SimMessage::World(w)) => {
                    eprintln!(
                        "tagan sim: the robot runs seed {}, this sender {}: ignored",
                        w.seed, self.opts.seed
                    );
                }
                Some(SimMessage::Quit) => return None,
                _ => {}
            }
        }
        Some(heard)
    }

    /// Starts imaging a throw the robot launched (and stops after it).
    fn follow_throw(&mut self) {
        let flight = self.state.as_ref().and_then(|w| w.flight);
        match (flight, &self.imaging) {
            (Some((trial, _)), Some(i)) if i.trial == trial => {}
            (Some((trial, t_launch)), _) => {
                let mut setup = ThrowSetup::new(self.world, self.opts, trial, self.vo.role.salt());
                let mut next = self.first_frames(&mut setup);
                // Joining a throw in flight (a restart): from the next
                // frame on, not the ones already past.
                let tau = clock::now_s() - t_launch;
                let link = *self.link();
                for (cam, n) in next.iter_mut().enumerate() {
                    let period = self.period(cam);
                    if n.stamp < tau {
                        n.stamp += ((tau - n.stamp) / period).ceil() * period;
                        n.exposure = exposure(&link, n.stamp, &mut setup.noise);
                    }
                }
                self.imaging = Some(Imaging {
                    trial,
                    t_launch,
                    setup,
                    next,
                });
                self.report.throws += 1;
            }
            (None, _) => self.imaging = None,
        }
    }

    fn link(&self) -> &CameraLink {
        match self.vo.role {
            VisionRole::Stereo => &self.opts.world.stereo,
            VisionRole::Hand => &self.opts.world.hand,
        }
    }

    /// Each camera's first frame: its phase after the launch.
    fn first_frames(&self, setup: &mut ThrowSetup) -> Vec<Next> {
        let nh = self.world.hand.len();
        let phases: Vec<f64> = match self.vo.role {
            VisionRole::Stereo => vec![setup.draw.phase_s.get(nh).copied().unwrap_or(0.0)],
            VisionRole::Hand => setup.draw.phase_s[..nh].to_vec(),
        };
        let link = *self.link();
        phases
            .into_iter()
            .map(|stamp| Next {
                stamp,
                exposure: exposure(&link, stamp, &mut setup.noise),
            })
            .collect()
    }

    fn period(&self, cam: usize) -> f64 {
        match self.vo.role {
            VisionRole::Stereo => self.world.stereo_period_s,
            VisionRole::Hand => self.world.hand[cam].period_s,
        }
    }

    /// Every frame whose exposure has ended by `now` is measured and
    /// queued for its arrival time.
    fn expose(&mut self, now: f64) {
        let Some(mut im) = self.imaging.take() else {
            return;
        };
        let link = *self.link();
        for cam in 0..im.next.len() {
            loop {
                let n = &im.next[cam];
                let (start, len) = n.exposure;
                if im.t_launch + start + len > now || n.stamp > self.opts.duration_s {
                    break;
                }
                let stamp = n.stamp;
                self.frame(&mut im, cam, stamp, (start, len), &link);
                let next = stamp + self.period(cam);
                im.next[cam] = Next {
                    stamp: next,
                    exposure: exposure(&link, next, &mut im.setup.noise),
                };
            }
        }
        self.imaging = Some(im);
    }

    /// Measures camera `cam`'s frame `stamp` and queues its centroids.
    fn frame(
        &mut self,
        im: &mut Imaging,
        cam: usize,
        stamp: f64,
        (start, len): (f64, f64),
        link: &CameraLink,
    ) {
        let (p0, _) = im.setup.ball_at(start);
        let (p1, _) = im.setup.ball_at(start + len);
        let (look, jitter) = (&self.world.look, self.opts.world.centroid_jitter_px);
        let tool_from_world = match self.vo.role {
            VisionRole::Hand => match self.tool_from_world(im, start + 0.5 * len) {
                Some(t) => Some(t),
                None => return,
            },
            VisionRole::Stereo => None,
        };
        let rng = &mut im.setup.noise;
        let seen: Vec<(CameraId, Blob)> = match self.vo.role {
            VisionRole::Stereo => {
                let [l, r] = &self.world.stereo;
                let a = l.measure_blob(&mut self.imager, look, (&p0, &p1), &[], jitter, rng);
                let b = r.measure_blob(&mut self.imager, look, (&p0, &p1), &[], jitter, rng);
                vec![(CameraId::StereoLeft, a), (CameraId::StereoRight, b)]
            }
            VisionRole::Hand => {
                let tool_from_world =
                    tool_from_world.unwrap_or_else(crate::geometry::Iso3::identity);
                let p0 = (tool_from_world * Point3::from(p0)).coords;
                let p1 = (tool_from_world * Point3::from(p1)).coords;
                let fingers = &self.world.fingers;
                let c = &self.world.hand[cam];
                let m = c.measure_blob(&mut self.imager, look, (&p0, &p1), fingers, jitter, rng);
                vec![(CameraId::Hand(cam as u32), m)]
            }
        };
        self.report.frames += seen.len() as u64;
        if rng.random_bool(link.drop) {
            self.report.lost += seen.len() as u64;
            return;
        }
        let at = im.t_launch + arrival(link, stamp, rng);
        let t_img = im.t_launch + stamp;
        for (camera, uv) in seen {
            self.report.found += uv.is_some() as u64;
            let (uv, area, flags) = match uv {
                Some((uv, area)) => (uv, area, Centroid::FOUND),
                None => ([0.0; 2], 0.0, 0),
            };
            let msg = Centroid::new(self.vo.role.sender(), 0, camera, t_img, uv, area, flags);
            self.pending.push(Pending { at, msg });
        }
    }

    /// The true tool pose at `tau` after the launch, from the robot's newest
    /// state (extrapolated by its joint velocities) and this throw's true
    /// joint offsets, inverted.
    fn tool_from_world(&self, im: &Imaging, tau: f64) -> Option<crate::geometry::Iso3> {
        let w = self.state.as_ref()?;
        let ahead = im.t_launch + tau - w.t;
        let off = &im.setup.draw.joint_offsets;
        let q = JointVec::from_fn(|i, _| {
            w.q.get(i).copied().unwrap_or(0.0)
                + w.qd.get(i).copied().unwrap_or(0.0) * ahead
                + off[i]
        });
        let n = w.q.len().min(q.len());
        let world_from_tool = self.rig.arm.forward(&q.as_slice()[..n]);
        Some(world_from_tool.inverse())
    }

    /// Sends the frames whose latency has passed (in sequence order).
    fn deliver(&mut self, now: f64) {
        let mut k = 0;
        while k < self.pending.len() {
            if self.pending[k].at <= now {
                let mut p = self.pending.remove(k);
                p.msg.header = tagan_runtime::controller::wire::Header::new(
                    tagan_runtime::controller::wire::Kind::Centroid,
                    self.vo.role.sender(),
                    self.seq,
                );
                self.seq += 1;
                self.faulty
                    .send(&self.sock, self.vo.controller, p.msg.as_bytes(), now);
            } else {
                k += 1;
            }
        }
        self.faulty.flush(&self.sock, now);
    }

    /// The next thing to do: a frame's end of exposure, a delivery, a held
    /// datagram, or 1 ms (the robot's state).
    fn next_wake(&self, now: f64) -> f64 {
        let mut t = now + 1e-3;
        if let Some(im) = &self.imaging {
            for n in &im.next {
                t = t.min(im.t_launch + n.exposure.0 + n.exposure.1);
            }
        }
        for p in &self.pending {
            t = t.min(p.at);
        }
        if let Some(d) = self.faulty.next_due() {
            t = t.min(d);
        }
        t.max(now)
    }
}
