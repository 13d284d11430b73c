//! The controller's UDP wire format (version 2): fixed-size little-endian
//! datagrams, one message each. The contract, with every field's byte
//! offset, the time base and what a receiver drops, is `docs/reference/wire.md`; a
//! test here reads that document's tables and compares every row with the
//! layout below, so the two cannot drift apart.
//!
//! Four kinds, each a `#[repr(C)]` struct of a [`Header`] and a body made
//! of byte-order types (alignment 1, so no implicit padding; holes are
//! explicit `reserved` fields, and zerocopy's `IntoBytes` derive proves at
//! compile time that there are none):
//!
//! | Kind | Struct | Size | From, to |
//! |---|---|---|---|
//! | 1 | [`Centroid`] | 72 | a vision PC, the controller |
//! | 2 | [`JointState`] | 168 | the arm, the controller |
//! | 3 | [`Command`] | 184 | the controller, the arm |
//! | 4 | [`Status`] | 144 | the controller, a monitor |
//!
//! [`parse`] checks a received datagram (length, magic, version, kind, exact
//! size) and returns the message by value; it allocates nothing and cannot
//! panic on any input. Sending: build a message with its `new` and send
//! `as_bytes()`.
//!
//! Time base: every time field is the **sender's** clock in seconds, and
//! all senders and the controller must share one clock (`CLOCK_MONOTONIC`
//! on one host; `CLOCK_REALTIME` disciplined by PTP (`ptp4l` + `phc2sys`)
//! or chrony across hosts). Exposure times are mid-exposure. See
//! `docs/reference/wire.md`, "Time base".
//!
//! Equality of messages (`==`) is bitwise: a NaN equals the same NaN.

use zerocopy::little_endian::{F64, U16, U32, U64};
use zerocopy::{FromBytes, Immutable, IntoBytes, KnownLayout, Unaligned};

use super::{MAX_DOF, Phase};

/// The first four bytes of every datagram.
pub const MAGIC: [u8; 4] = *b"TGWR";
/// The wire version this module reads and writes.
pub const VERSION: u16 = 2;
/// Size of [`Header`] (bytes).
pub const HEADER_SIZE: usize = 24;
/// Number of [`Status::counters`].
pub const STATUS_COUNTERS: usize = 10;
/// Size of [`Status::text`] (bytes).
pub const STATUS_TEXT: usize = 64;

/// The message kinds (the header's `kind` field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum Kind {
    /// [`Centroid`]: one camera's ball centroid in one frame.
    Centroid = 1,
    /// [`JointState`]: the arm's encoder readings.
    JointState = 2,
    /// [`Command`]: the controller's output of one step.
    Command = 3,
    /// [`Status`]: the controller's health.
    Status = 4,
}

impl Kind {
    /// The kind with wire code `code`, if any.
    pub fn from_code(code: u16) -> Option<Kind> {
        match code {
            1 => Some(Kind::Centroid),
            2 => Some(Kind::JointState),
            3 => Some(Kind::Command),
            4 => Some(Kind::Status),
            _ => None,
        }
    }

    /// The wire code (the header's `kind`).
    pub fn code(self) -> u16 {
        self as u16
    }

    /// The size of a datagram of this kind (bytes).
    pub fn size(self) -> usize {
        match self {
            Kind::Centroid => size_of::<Centroid>(),
            Kind::JointState => size_of::<JointState>(),
            Kind::Command => size_of::<Command>(),
            Kind::Status => size_of::<Status>(),
        }
    }
}

/// Why [`parse`] dropped a datagram (checked in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Shorter than the header.
    #[error("a datagram of {got} bytes is shorter than the {HEADER_SIZE}-byte header")]
    TooShort {
        /// The datagram's length.
        got: usize,
    },
    /// The first four bytes are not [`MAGIC`].
    #[error("bad magic {got:02x?} (want \"TGWR\")")]
    BadMagic {
        /// The first four bytes.
        got: [u8; 4],
    },
    /// A wire version other than [`VERSION`].
    #[error("wire version {got} (this receiver reads version {VERSION})")]
    BadVersion {
        /// The header's version.
        got: u16,
    },
    /// A kind code that is none of [`Kind`].
    #[error("unknown message kind {got}")]
    UnknownKind {
        /// The header's kind.
        got: u16,
    },
    /// Not exactly the size of its kind (shorter or longer).
    #[error("a {kind:?} datagram of {got} bytes (a {kind:?} is {want} bytes)")]
    WrongSize {
        /// The header's kind.
        kind: Kind,
        /// The datagram's length.
        got: usize,
        /// The size of that kind.
        want: usize,
    },
}

/// The common header, bytes 0 to 23 of every datagram.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, FromBytes, IntoBytes, KnownLayout, Immutable, Unaligned,
)]
#[repr(C)]
pub struct Header {
    /// [`MAGIC`].
    pub magic: [u8; 4],
    /// [`VERSION`].
    pub version: U16,
    /// [`Kind::code`].
    pub kind: U16,
    /// Id of the sending process.
    pub sender: U32,
    /// 0.
    pub reserved: U32,
    /// Sequence number, per sender: 0 for its first datagram, +1 for each.
    pub seq: U64,
}

impl Header {
    /// A version-[`VERSION`] header.
    pub fn new(kind: Kind, sender: u32, seq: u64) -> Header {
        Header {
            magic: MAGIC,
            version: U16::new(VERSION),
            kind: U16::new(kind.code()),
            sender: U32::new(sender),
            reserved: U32::ZERO,
            seq: U64::new(seq),
        }
    }

    /// The sender's id.
    pub fn sender(&self) -> u32 {
        self.sender.get()
    }

    /// The sequence number.
    pub fn seq(&self) -> u64 {
        self.seq.get()
    }
}

/// Which camera a [`Centroid`] is from, by the rig's cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CameraId {
    /// The stereo pair's left camera: the rig's first `external` camera.
    StereoLeft,
    /// The stereo pair's right camera: the rig's second `external` camera.
    StereoRight,
    /// A hand camera: its index among the rig's `hand` cameras in file
    /// order ([`super::CatchController::hand_camera_names`],
    /// [`super::HandMeasurement::camera`]).
    Hand(u32),
}

/// Kind 1, 72 bytes: one camera's ball centroid in one frame (sent also
/// when no ball was found, then without [`Centroid::FOUND`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, FromBytes, IntoBytes, KnownLayout, Immutable, Unaligned,
)]
#[repr(C)]
pub struct Centroid {
    /// Kind 1.
    pub header: Header,
    /// [`Centroid::STEREO`] or [`Centroid::HAND`].
    pub source: U32,
    /// Stereo: 0 left, 1 right; hand: the hand camera's index.
    pub camera: U32,
    /// Mid-exposure time (s, the shared clock).
    pub t_img: F64,
    /// Centroid column (px, OpenCV convention, distorted).
    pub u: F64,
    /// Centroid row (px, OpenCV convention, distorted).
    pub v: F64,
    /// Blob area (px^2).
    pub area: F64,
    /// [`Centroid::FOUND`], [`Centroid::AT_BORDER`], [`Centroid::MULTIPLE`].
    pub flags: U32,
    /// 0.
    pub reserved: U32,
}

impl Centroid {
    /// `source`: the external stereo pair.
    pub const STEREO: u32 = 0;
    /// `source`: the hand cameras.
    pub const HAND: u32 = 1;
    /// Flag bit 0: a ball was found (`u`, `v`, `area` are valid).
    pub const FOUND: u32 = 1 << 0;
    /// Flag bit 1: the blob touches the image border.
    pub const AT_BORDER: u32 = 1 << 1;
    /// Flag bit 2: more than one candidate blob (this is the chosen one).
    pub const MULTIPLE: u32 = 1 << 2;

    /// A centroid datagram.
    pub fn new(
        sender: u32,
        seq: u64,
        camera: CameraId,
        t_img: f64,
        uv: [f64; 2],
        area: f64,
        flags: u32,
    ) -> Centroid {
        let (source, index) = match camera {
            CameraId::StereoLeft => (Centroid::STEREO, 0),
            CameraId::StereoRight => (Centroid::STEREO, 1),
            CameraId::Hand(i) => (Centroid::HAND, i),
        };
        Centroid {
            header: Header::new(Kind::Centroid, sender, seq),
            source: U32::new(source),
            camera: U32::new(index),
            t_img: F64::new(t_img),
            u: F64::new(uv[0]),
            v: F64::new(uv[1]),
            area: F64::new(area),
            flags: U32::new(flags),
            reserved: U32::ZERO,
        }
    }

    /// The camera, or `None` for an unknown source or a stereo index
    /// other than 0 or 1.
    pub fn camera(&self) -> Option<CameraId> {
        match (self.source.get(), self.camera.get()) {
            (Centroid::STEREO, 0) => Some(CameraId::StereoLeft),
            (Centroid::STEREO, 1) => Some(CameraId::StereoRight),
            (Centroid::HAND, i) => Some(CameraId::Hand(i)),
            _ => None,
        }
    }

    /// Mid-exposure time (s).
    pub fn t_img(&self) -> f64 {
        self.t_img.get()
    }

    /// The centroid `[u, v]` (px).
    pub fn uv(&self) -> [f64; 2] {
        [self.u.get(), self.v.get()]
    }

    /// Whether [`Centroid::FOUND`] is set.
    pub fn found(&self) -> bool {
        self.flags.get() & Centroid::FOUND != 0
    }

    /// The datagram's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        IntoBytes::as_bytes(self)
    }
}

/// Joint positions and velocities as plain numbers: the first `dof`
/// entries are used, the rest are 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Joints {
    /// Joints used (0 to [`MAX_DOF`] on the wire; the receiver checks).
    pub dof: u32,
    /// Positions (rad, or m for a prismatic joint).
    pub q: [f64; MAX_DOF],
    /// Velocities (rad/s, m/s).
    pub qd: [f64; MAX_DOF],
}

impl Joints {
    /// The joints of `q` and `qd` (padded with 0), or `None` when their
    /// lengths differ or exceed [`MAX_DOF`].
    pub fn from_slices(q: &[f64], qd: &[f64]) -> Option<Joints> {
        if q.len() != qd.len() || q.len() > MAX_DOF {
            return None;
        }
        let mut j = Joints {
            dof: q.len() as u32,
            ..Joints::default()
        };
        j.q[..q.len()].copy_from_slice(q);
        j.qd[..qd.len()].copy_from_slice(qd);
        Some(j)
    }

    fn wire(&self) -> ([F64; MAX_DOF], [F64; MAX_DOF]) {
        (self.q.map(F64::new), self.qd.map(F64::new))
    }
}

/// Kind 2, 168 bytes: the arm's joints as the encoders read them.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, FromBytes, IntoBytes, KnownLayout, Immutable, Unaligned,
)]
#[repr(C)]
pub struct JointState {
    /// Kind 2.
    pub header: Header,
    /// When the encoders were read (s, the shared clock).
    pub t: F64,
    /// Joints used.
    pub dof: U32,
    /// [`JointState::HOMING`].
    pub flags: U32,
    /// Positions (rad or m; entries from `dof` on are 0).
    pub q: [F64; MAX_DOF],
    /// Velocities (rad/s or m/s; entries from `dof` on are 0).
    pub qd: [F64; MAX_DOF],
}

impl JointState {
    /// Flag bit 0: another program moves the arm (homing, a teach
    /// pendant): the controller holds nothing and starts again from where
    /// the arm is once the flag clears.
    pub const HOMING: u32 = 1 << 0;

    /// A joint-state datagram (no flags).
    pub fn new(sender: u32, seq: u64, t: f64, joints: &Joints) -> JointState {
        let (q, qd) = joints.wire();
        JointState {
            header: Header::new(Kind::JointState, sender, seq),
            t: F64::new(t),
            dof: U32::new(joints.dof),
            flags: U32::ZERO,
            q,
            qd,
        }
    }

    /// With these flags.
    pub fn with_flags(mut self, flags: u32) -> JointState {
        self.flags = U32::new(flags);
        self
    }

    /// Whether [`JointState::HOMING`] is set.
    pub fn homing(&self) -> bool {
        self.flags.get() & JointState::HOMING != 0
    }

    /// Time (s).
    pub fn t(&self) -> f64 {
        self.t.get()
    }

    /// The joints as plain numbers.
    pub fn joints(&self) -> Joints {
        Joints {
            dof: self.dof.get(),
            q: self.q.map(F64::get),
            qd: self.qd.map(F64::get),
        }
    }

    /// The datagram's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        IntoBytes::as_bytes(self)
    }
}

/// Kind 3, 184 bytes: the controller's output of one step (encoder
/// space).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, FromBytes, IntoBytes, KnownLayout, Immutable, Unaligned,
)]
#[repr(C)]
pub struct Command {
    /// Kind 3.
    pub header: Header,
    /// The step time the command is for (s, the shared clock).
    pub t: F64,
    /// Joints used.
    pub dof: U32,
    /// [`Command::WAITING`], [`Command::TRACKING`] or [`Command::CATCHING`].
    pub phase: U32,
    /// Joint position command (rad or m).
    pub q_cmd: [F64; MAX_DOF],
    /// Joint velocity feed-forward (rad/s or m/s).
    pub qd_cmd: [F64; MAX_DOF],
    /// The plan being run: 0 none yet, +1 for every new or refreshed plan.
    pub plan_id: U32,
    /// [`Command::CORRECTED`], [`Command::REJECTED`],
    /// [`Command::PLAN_REFUSED`].
    pub flags: U32,
    /// The planned catch time while catching (s, the shared clock: when
    /// the fingers close), else 0.
    pub t_catch: F64,
}

impl Command {
    /// `phase`: [`Phase::Waiting`].
    pub const WAITING: u32 = 0;
    /// `phase`: [`Phase::Tracking`].
    pub const TRACKING: u32 = 1;
    /// `phase`: [`Phase::Catching`].
    pub const CATCHING: u32 = 2;
    /// Flag bit 0: the servo offset was re-measured this step.
    pub const CORRECTED: u32 = 1 << 0;
    /// Flag bit 1: a measurement was rejected this step.
    pub const REJECTED: u32 = 1 << 1;
    /// Flag bit 2: the last planning attempt was refused.
    pub const PLAN_REFUSED: u32 = 1 << 2;

    /// A command datagram (`joints.q` the position command, `joints.qd`
    /// the velocity feed-forward).
    pub fn new(
        sender: u32,
        seq: u64,
        t: f64,
        joints: &Joints,
        phase: Phase,
        plan_id: u32,
        flags: u32,
    ) -> Command {
        let (q_cmd, qd_cmd) = joints.wire();
        Command {
            header: Header::new(Kind::Command, sender, seq),
            t: F64::new(t),
            dof: U32::new(joints.dof),
            phase: U32::new(Command::phase_code(phase)),
            q_cmd,
            qd_cmd,
            plan_id: U32::new(plan_id),
            flags: U32::new(flags),
            t_catch: F64::ZERO,
        }
    }

    /// With the planned catch time (s).
    pub fn with_catch_time(mut self, t_catch: f64) -> Command {
        self.t_catch = F64::new(t_catch);
        self
    }

    /// The planned catch time, `None` outside the catching phase.
    pub fn catch_time(&self) -> Option<f64> {
        let t = self.t_catch.get();
        (self.phase() == Some(Phase::Catching) && t.is_finite() && t != 0.0).then_some(t)
    }

    /// The wire code of a phase.
    pub fn phase_code(phase: Phase) -> u32 {
        match phase {
            Phase::Waiting => Command::WAITING,
            Phase::Tracking => Command::TRACKING,
            Phase::Catching => Command::CATCHING,
        }
    }

    /// The phase, or `None` for an unknown code.
    pub fn phase(&self) -> Option<Phase> {
        match self.phase.get() {
            Command::WAITING => Some(Phase::Waiting),
            Command::TRACKING => Some(Phase::Tracking),
            Command::CATCHING => Some(Phase::Catching),
            _ => None,
        }
    }

    /// Time (s).
    pub fn t(&self) -> f64 {
        self.t.get()
    }

    /// The command as plain numbers (`q` = `q_cmd`, `qd` = `qd_cmd`).
    pub fn joints(&self) -> Joints {
        Joints {
            dof: self.dof.get(),
            q: self.q_cmd.map(F64::get),
            qd: self.qd_cmd.map(F64::get),
        }
    }

    /// The datagram's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        IntoBytes::as_bytes(self)
    }
}

/// Kind 4, 144 bytes: the controller's health.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, FromBytes, IntoBytes, KnownLayout, Immutable, Unaligned,
)]
#[repr(C)]
pub struct Status {
    /// Kind 4.
    pub header: Header,
    /// When the status was sent (s, the shared clock).
    pub t: F64,
    /// [`Status::RUNNING`], [`Status::STARTING`], [`Status::DEGRADED`] or
    /// [`Status::FAULT`].
    pub state: U32,
    /// 0.
    pub reserved: U32,
    /// Counts since the controller started (indices [`Status::ACCEPTED`]
    /// to [`Status::OVERRUNS`]; each wraps).
    pub counters: [U32; STATUS_COUNTERS],
    /// A short message: UTF-8, NUL-padded.
    pub text: [u8; STATUS_TEXT],
}

impl Status {
    /// `state`: stepping at 1 kHz on fresh joint states.
    pub const RUNNING: u32 = 0;
    /// `state`: up, no joint state received yet.
    pub const STARTING: u32 = 1;
    /// `state`: stepping, but an input is late or missing.
    pub const DEGRADED: u32 = 2;
    /// `state`: stopped, no commands are sent.
    pub const FAULT: u32 = 3;
    /// Counter: datagrams parsed and used.
    pub const ACCEPTED: usize = 0;
    /// Counter: datagrams dropped as malformed ([`parse`] refused them, or
    /// a field is out of its range).
    pub const MALFORMED: usize = 1;
    /// Counter: datagrams dropped for a sequence number not above the
    /// sender's last.
    pub const OUT_OF_ORDER: usize = 2;
    /// Counter: datagrams missing by the senders' sequence gaps.
    pub const LOST: usize = 3;
    /// Counter: measurements rejected, non-finite.
    pub const NON_FINITE: usize = 4;
    /// Counter: measurements rejected, stale.
    pub const STALE: usize = 5;
    /// Counter: measurements rejected, unknown camera.
    pub const UNKNOWN_CAMERA: usize = 6;
    /// Counter: measurements rejected, geometry.
    pub const GEOMETRY: usize = 7;
    /// Counter: measurements rejected, inconsistent.
    pub const INCONSISTENT: usize = 8;
    /// Counter: steps that missed their deadline.
    pub const OVERRUNS: usize = 9;

    /// A status datagram; `text` is cut at a character boundary to fit
    /// [`STATUS_TEXT`] bytes.
    pub fn new(
        sender: u32,
        seq: u64,
        t: f64,
        state: u32,
        counters: [u32; STATUS_COUNTERS],
        text: &str,
    ) -> Status {
        let mut n = text.len().min(STATUS_TEXT);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        let mut buf = [0u8; STATUS_TEXT];
        buf[..n].copy_from_slice(&text.as_bytes()[..n]);
        Status {
            header: Header::new(Kind::Status, sender, seq),
            t: F64::new(t),
            state: U32::new(state),
            reserved: U32::ZERO,
            counters: counters.map(U32::new),
            text: buf,
        }
    }

    /// Time (s).
    pub fn t(&self) -> f64 {
        self.t.get()
    }

    /// The counters.
    pub fn counters(&self) -> [u32; STATUS_COUNTERS] {
        self.counters.map(U32::get)
    }

    /// The text up to its first NUL (or all 64 bytes), cut before the
    /// first byte that is not valid UTF-8.
    pub fn text(&self) -> &str {
        let end = self
            .text
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(STATUS_TEXT);
        let bytes = &self.text[..end];
        match core::str::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or(""),
        }
    }

    /// The datagram's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        IntoBytes::as_bytes(self)
    }
}

const _: () = {
    assert!(size_of::<Header>() == HEADER_SIZE);
    assert!(size_of::<Centroid>() == 72);
    assert!(size_of::<JointState>() == 168);
    assert!(size_of::<Command>() == 184);
    assert!(size_of::<Status>() == 144);
};

/// A parsed datagram, by value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// Kind 1.
    Centroid(Centroid),
    /// Kind 2.
    JointState(JointState),
    /// Kind 3.
    Command(Command),
    /// Kind 4.
    Status(Status),
}

impl Message {
    /// Its kind.
    pub fn kind(&self) -> Kind {
        match self {
            Message::Centroid(_) => Kind::Centroid,
            Message::JointState(_) => Kind::JointState,
            Message::Command(_) => Kind::Command,
            Message::Status(_) => Kind::Status,
        }
    }

    /// Its header.
    pub fn header(&self) -> &Header {
        match self {
            Message::Centroid(m) => &m.header,
            Message::JointState(m) => &m.header,
            Message::Command(m) => &m.header,
            Message::Status(m) => &m.header,
        }
    }

    /// The datagram's bytes.
    pub fn as_bytes(&self) -> &[u8] {
        match self {
            Message::Centroid(m) => m.as_bytes(),
            Message::JointState(m) => m.as_bytes(),
            Message::Command(m) => m.as_bytes(),
            Message::Status(m) => m.as_bytes(),
        }
    }
}

/// Reads one received datagram: checks, in order, the length against the
/// header, the magic, the version, the kind and the exact size of that
/// kind (see [`WireError`]); the message by value. Allocates nothing,
/// never panics.
pub fn parse(bytes: &[u8]) -> Result<Message, WireError> {
    let Ok((header, _)) = Header::ref_from_prefix(bytes) else {
        return Err(WireError::TooShort { got: bytes.len() });
    };
    if header.magic != MAGIC {
        return Err(WireError::BadMagic { got: header.magic });
    }
    if header.version.get() != VERSION {
        return Err(WireError::BadVersion {
            got: header.version.get(),
        });
    }
    let code = header.kind.get();
    let Some(kind) = Kind::from_code(code) else {
        return Err(WireError::UnknownKind { got: code });
    };
    let wrong = WireError::WrongSize {
        kind,
        got: bytes.len(),
        want: kind.size(),
    };
    if bytes.len() != kind.size() {
        return Err(wrong);
    }
    // The sizes match, so the reads cannot fail; their errors map to the
    // size error all the same rather than to a panic.
    let message = match kind {
        Kind::Centroid => Centroid::read_from_bytes(bytes).ok().map(Message::Centroid),
        Kind::JointState => JointState::read_from_bytes(bytes)
            .ok()
            .map(Message::JointState),
        Kind::Command => Command::read_from_bytes(bytes).ok().map(Message::Command),
        Kind::Status => Status::read_from_bytes(bytes).ok().map(Message::Status),
    };
    message.ok_or(wrong)
}

#[cfg(test)]
mod tests;
