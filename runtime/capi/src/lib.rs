//! The C ABI of the catch controller: what a loop that is not Rust (a
//! ros2_control controller's `update`, libfranka's 1 kHz callback, an
//! S-function) calls to run [`CatchController`] on a tagan calibration.
//!
//! The header `include/tagan.h` is generated from this file by cbindgen
//! (`tests/header.rs` regenerates it and fails on any difference).
//!
//! Contract, for every function:
//! - every pointer is checked (NULL gives [`TaganStatus::NullPointer`]),
//!   every length and index against what the handle holds;
//! - no panic crosses the boundary: one caught in `tagan_step` poisons the
//!   handle, which then refuses every step with [`TaganStatus::Poisoned`]
//!   (free it and create another);
//! - `tagan_step` does not allocate (its message buffer and hand rows are
//!   allocated at create), and its outputs are finite and within the joint
//!   limits whatever its inputs;
//! - a handle is not thread-safe: use one from one thread at a time (two
//!   handles in two threads are independent). The centroid functions and
//!   [`tagan_last_error`] (thread-local) may be called from any thread.

use std::ffi::{CStr, CString, c_char};
use std::io::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use tagan_runtime::bundle::Bundle;
use tagan_runtime::controller::centroid::{self, Roi};
use tagan_runtime::controller::{
    CatchController, ControllerConfig, ControllerFile, HandMeasurement, MAX_DOF, Phase, StepInput,
    StereoMeasurement,
};
use tagan_runtime::rig::Rig;

/// The ABI's version: [`tagan_abi_version`] returns it; a host compiled
/// against another header should refuse to run.
pub const TAGAN_ABI_VERSION: u32 = 1;

/// Largest number of arm joints (the size of the command arrays).
pub const TAGAN_MAX_DOF: usize = 8;
const _: () = assert!(
    TAGAN_MAX_DOF == MAX_DOF,
    "the header's array size is the controller's"
);

/// Largest number of hand-camera rows one step takes.
pub const TAGAN_MAX_HAND_ROWS: usize = 64;

/// Bytes of a handle's last-error message (with its terminating NUL).
pub const TAGAN_MESSAGE_BYTES: usize = 256;

/// What a call did.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaganStatus {
    /// Done.
    Ok = 0,
    /// The step ran and its output is valid, but some inputs were refused
    /// (non-finite, stale, an unknown camera, inconsistent); the output's
    /// `rejected` counts them and the handle's message says which first.
    InputsRejected = 1,
    /// A pointer that must not be NULL was.
    NullPointer = -1,
    /// A length, count or index is wrong (the message says which).
    InvalidArgument = -2,
    /// A file could not be read, or text is not a valid rig, bundle or
    /// controller file, or they do not belong together (the message says
    /// which file and field).
    LoadFailed = -3,
    /// A panic was caught inside the library; this handle refuses further
    /// steps.
    Poisoned = -4,
    /// A string is not UTF-8.
    NotUtf8 = -5,
}

/// What the controller is doing.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaganPhase {
    /// No ball yet, or the last throw is over: holding the command.
    Waiting = 0,
    /// Tracking the ball until the filter converges.
    Tracking = 1,
    /// Running the catch trajectory, with visual servoing.
    Catching = 2,
}

/// One stereo frame's ball centroids (distorted pixels, OpenCV convention:
/// the centre of the top-left pixel is 0, 0).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaganStereo {
    /// Exposure time (s, the controller's clock).
    pub t_img: f64,
    /// Left camera centroid `u, v`.
    pub uv_left: [f64; 2],
    /// Right camera centroid `u, v`.
    pub uv_right: [f64; 2],
}

/// One hand camera's ball centroid.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaganHand {
    /// Index of the hand camera ([`tagan_hand_camera_name`]).
    pub camera: u32,
    /// Exposure time (s, the controller's clock).
    pub t_img: f64,
    /// Centroid `u, v` (distorted pixels).
    pub uv: [f64; 2],
}

/// The inputs of one step.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct TaganStepInput {
    /// Now (s, the controller's clock; never decreasing).
    pub t: f64,
    /// Measured joint positions, `n_q` of them (must be the rig's arm dof).
    pub q: *const f64,
    /// Number of values at `q`.
    pub n_q: usize,
    /// A new stereo frame, or NULL.
    pub stereo: *const TaganStereo,
    /// Hand-camera rows that arrived, `n_hand` of them (NULL if 0).
    pub hand: *const TaganHand,
    /// Number of rows at `hand` (at most [`TAGAN_MAX_HAND_ROWS`]).
    pub n_hand: usize,
}

/// Measurements refused in one step, by reason.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TaganRejections {
    /// Non-finite numbers (also a non-finite joint reading or time).
    pub non_finite: u32,
    /// Too old, from the future, already used, or with no plan running.
    pub stale: u32,
    /// A camera the controller does not know or use.
    pub unknown_camera: u32,
    /// Geometry: behind the camera, no triangulation, an outlier.
    pub geometry: u32,
    /// A residual beyond the configured bound.
    pub inconsistent: u32,
}

/// The result of one step.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaganStepOutput {
    /// Joint position command (encoder space; the first `dof` entries are
    /// used, the rest 0): finite and within the joint limits.
    pub q_cmd: [f64; TAGAN_MAX_DOF],
    /// Joint velocity feed-forward (rad/s), finite, within the limits.
    pub qd_cmd: [f64; TAGAN_MAX_DOF],
    /// Number of arm joints.
    pub dof: u32,
    /// Phase after the step.
    pub phase: TaganPhase,
    /// Hand cameras whose rows entered a servo update this step.
    pub cameras_used: u32,
    /// Whether the servo offset was re-measured this step.
    pub corrected: bool,
    /// Refused measurements.
    pub rejected: TaganRejections,
}

/// A catch controller built on a rig and its calibration (opaque).
pub struct TaganController {
    rig: Rig,
    bundle: Bundle,
    cfg: ControllerConfig,
    ctl: CatchController,
    dof: usize,
    names: Vec<CString>,
    hand: Vec<HandMeasurement>,
    message: [u8; TAGAN_MESSAGE_BYTES],
    poisoned: bool,
}

thread_local! {
    static LAST_ERROR: std::cell::RefCell<CString> = std::cell::RefCell::new(CString::default());
}

/// Sets this thread's last error (create and centroid failures).
fn set_last_error(text: &str) {
    let c = CString::new(text.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = c);
}

/// Why the last failed create or centroid call on this thread failed (an
/// empty string if none did). Valid until the next call on this thread.
#[unsafe(no_mangle)]
pub extern "C" fn tagan_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// [`TAGAN_ABI_VERSION`].
#[unsafe(no_mangle)]
pub extern "C" fn tagan_abi_version() -> u32 {
    TAGAN_ABI_VERSION
}

/// A string argument, or the status and this thread's message saying why
/// not.
///
/// # Safety
/// `p` is NULL or a NUL-terminated string.
unsafe fn text<'a>(p: *const c_char, what: &str) -> Result<&'a str, TaganStatus> {
    if p.is_null() {
        set_last_error(&format!("{what} is NULL"));
        return Err(TaganStatus::NullPointer);
    }
    // SAFETY: non-NULL and NUL-terminated by the caller's contract.
    let c = unsafe { CStr::from_ptr(p) };
    c.to_str().map_err(|_| {
        set_last_error(&format!("{what} is not UTF-8"));
        TaganStatus::NotUtf8
    })
}

/// A string argument that may be NULL.
///
/// # Safety
/// As [`text`].
unsafe fn optional_text<'a>(p: *const c_char, what: &str) -> Result<Option<&'a str>, TaganStatus> {
    match p.is_null() {
        true => Ok(None),
        // SAFETY: as the caller's.
        false => unsafe { text(p, what) }.map(Some),
    }
}

fn load_failed(message: String) -> TaganStatus {
    set_last_error(&message);
    TaganStatus::LoadFailed
}

/// The controller on `rig` and `bundle` with `settings` (a controller file's
/// text and its name, or the defaults), into `*out`.
fn build(
    rig: Rig,
    bundle: Bundle,
    settings: Option<(&str, &str)>,
    out: *mut *mut TaganController,
) -> TaganStatus {
    let cfg = match settings {
        None => ControllerConfig::default(),
        Some((yaml, name)) => match ControllerFile::from_yaml_str(yaml, name) {
            Ok(f) => match f.check(&rig, Some(&bundle)) {
                Ok(()) => f.config,
                Err(e) => return load_failed(e.to_string()),
            },
            Err(e) => return load_failed(e.to_string()),
        },
    };
    let ctl = match CatchController::new(&rig, &bundle, cfg.clone()) {
        Ok(c) => c,
        Err(e) => {
            return load_failed(format!(
                "the controller cannot run on this rig and bundle: {e}"
            ));
        }
    };
    let names = ctl
        .hand_camera_names()
        .iter()
        .map(|n| CString::new(n.as_str()).unwrap_or_default())
        .collect();
    let dof = bundle.arm(&rig).dof();
    let handle = TaganController {
        rig,
        bundle,
        cfg,
        ctl,
        dof,
        names,
        hand: Vec::with_capacity(TAGAN_MAX_HAND_ROWS),
        message: [0; TAGAN_MESSAGE_BYTES],
        poisoned: false,
    };
    // SAFETY: `out` was checked non-NULL by the callers.
    unsafe { *out = Box::into_raw(Box::new(handle)) };
    TaganStatus::Ok
}

/// Runs `f` with panics caught (a create or centroid call: no handle to
/// poison).
fn guarded(f: impl FnOnce() -> TaganStatus) -> TaganStatus {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| {
        set_last_error("internal error (a panic was caught)");
        TaganStatus::Poisoned
    })
}

/// Creates a controller from a rig folder (`rig.yaml` and its URDF; or the
/// name of a rig built into tagan), a bundle file, and optionally a
/// `controller.yaml` (NULL: the defaults). On success `*out` is the handle
/// (free it with [`tagan_free`]); on failure `*out` is NULL and
/// [`tagan_last_error`] says why, naming the file and field.
///
/// # Safety
/// The strings are NULL or NUL-terminated; `out` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_create(
    rig_dir: *const c_char,
    bundle_file: *const c_char,
    controller_file: *const c_char,
    out: *mut *mut TaganController,
) -> TaganStatus {
    guarded(|| {
        if out.is_null() {
            set_last_error("out is NULL");
            return TaganStatus::NullPointer;
        }
        // SAFETY: checked non-NULL.
        unsafe { *out = std::ptr::null_mut() };
        // SAFETY: the caller's contract.
        let (rig_dir, bundle_file, controller_file) = match unsafe {
            (
                text(rig_dir, "rig_dir"),
                text(bundle_file, "bundle_file"),
                optional_text(controller_file, "controller_file"),
            )
        } {
            (Ok(r), Ok(b), Ok(c)) => (r, b, c),
            (Err(s), _, _) | (_, Err(s), _) | (_, _, Err(s)) => return s,
        };
        let rig = match Rig::load(Path::new(rig_dir)) {
            Ok(r) => r,
            Err(e) => return load_failed(e.to_string()),
        };
        let bundle = match Bundle::load(Path::new(bundle_file), &rig) {
            Ok(b) => b,
            Err(e) => return load_failed(e.to_string()),
        };
        let settings = match controller_file.map(std::fs::read_to_string) {
            None => None,
            Some(Ok(t)) => Some(t),
            Some(Err(e)) => return load_failed(format!("{}: {e}", controller_file.unwrap_or(""))),
        };
        let name = controller_file.unwrap_or("controller.yaml");
        build(rig, bundle, settings.as_deref().map(|t| (t, name)), out)
    })
}

/// As [`tagan_create`], from the files' texts (a host that ships them in
/// its own package): the rig's `rig.yaml` and URDF, the bundle, and
/// optionally the controller file (NULL: the defaults). Errors name the
/// texts as `<memory>/rig.yaml`, `<memory>/bundle.yaml`, ...
///
/// # Safety
/// As [`tagan_create`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_create_from_strings(
    rig_yaml: *const c_char,
    urdf: *const c_char,
    bundle_yaml: *const c_char,
    controller_yaml: *const c_char,
    out: *mut *mut TaganController,
) -> TaganStatus {
    guarded(|| {
        if out.is_null() {
            set_last_error("out is NULL");
            return TaganStatus::NullPointer;
        }
        // SAFETY: checked non-NULL.
        unsafe { *out = std::ptr::null_mut() };
        // SAFETY: the caller's contract.
        let texts = unsafe {
            (
                text(rig_yaml, "rig_yaml"),
                text(urdf, "urdf"),
                text(bundle_yaml, "bundle_yaml"),
                optional_text(controller_yaml, "controller_yaml"),
            )
        };
        let (rig_yaml, urdf, bundle_yaml, controller_yaml) = match texts {
            (Ok(r), Ok(u), Ok(b), Ok(c)) => (r, u, b, c),
            (Err(s), ..) | (_, Err(s), ..) | (_, _, Err(s), _) | (.., Err(s)) => return s,
        };
        let rig = match Rig::from_strs(rig_yaml, urdf, "memory") {
            Ok(r) => r,
            Err(e) => return load_failed(e.to_string()),
        };
        let path = Path::new("<memory>/bundle.yaml");
        let bundle = match Bundle::from_yaml(bundle_yaml, path).and_then(|b| {
            b.validate(&rig, path)?;
            Ok(b)
        }) {
            Ok(b) => b,
            Err(e) => return load_failed(e.to_string()),
        };
        let settings = controller_yaml.map(|t| (t, "<memory>/controller.yaml"));
        build(rig, bundle, settings, out)
    })
}

/// Frees a handle (NULL is ignored).
///
/// # Safety
/// `h` is NULL or a handle from a create call, not yet freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_free(h: *mut TaganController) {
    if !h.is_null() {
        // SAFETY: created by Box::into_raw in `build`, freed once.
        drop(unsafe { Box::from_raw(h) });
    }
}

/// Number of arm joints (0 for NULL).
///
/// # Safety
/// `h` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_dof(h: *const TaganController) -> u32 {
    // SAFETY: the caller's contract.
    unsafe { h.as_ref() }.map_or(0, |h| h.dof as u32)
}

/// Number of hand cameras (the index space of [`TaganHand::camera`]; 0 for
/// NULL).
///
/// # Safety
/// `h` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_hand_camera_count(h: *const TaganController) -> u32 {
    // SAFETY: the caller's contract.
    unsafe { h.as_ref() }.map_or(0, |h| h.names.len() as u32)
}

/// The name of hand camera `i` (as in the rig), or NULL for NULL or an
/// index out of range. Valid while the handle lives.
///
/// # Safety
/// `h` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_hand_camera_name(
    h: *const TaganController,
    i: u32,
) -> *const c_char {
    // SAFETY: the caller's contract.
    let Some(h) = (unsafe { h.as_ref() }) else {
        return std::ptr::null();
    };
    h.names
        .get(i as usize)
        .map_or(std::ptr::null(), |n| n.as_ptr())
}

/// Whether hand camera `i` is in the bundle and selected (false for NULL
/// or out of range).
///
/// # Safety
/// `h` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_hand_camera_available(h: *const TaganController, i: u32) -> bool {
    // SAFETY: the caller's contract.
    unsafe { h.as_ref() }.is_some_and(|h| h.ctl.hand_camera_available(i as usize))
}

/// The handle's last message (why its last call did not return
/// [`TaganStatus::Ok`]; empty if it did), or an empty string for NULL.
/// Valid until the next call on the handle.
///
/// # Safety
/// `h` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_message(h: *const TaganController) -> *const c_char {
    // SAFETY: the caller's contract.
    match unsafe { h.as_ref() } {
        Some(h) => h.message.as_ptr().cast(),
        None => c"".as_ptr(),
    }
}

impl TaganController {
    /// Writes the message (cut to the buffer, NUL-terminated) without
    /// allocating.
    fn say(&mut self, args: std::fmt::Arguments) {
        let last = TAGAN_MESSAGE_BYTES - 1;
        let mut cur = std::io::Cursor::new(&mut self.message[..last]);
        let _ = cur.write_fmt(args);
        let end = cur.position() as usize;
        self.message[end] = 0;
    }

    /// The step behind [`tagan_step`], inputs checked.
    fn step(&mut self, input: &TaganStepInput, q: &[f64], hand: &[TaganHand]) -> TaganStepOutput {
        #[cfg(test)]
        if tests::PANIC_IN_STEP.with(std::cell::Cell::get) {
            panic!("a panic inside the step (the test's)");
        }
        self.hand.clear();
        self.hand.extend(hand.iter().map(|r| HandMeasurement {
            camera: r.camera as usize,
            t_img: r.t_img,
            uv: r.uv,
        }));
        // SAFETY: checked by the caller (NULL or one readable struct).
        let stereo = unsafe { input.stereo.as_ref() }.map(|s| StereoMeasurement {
            t_img: s.t_img,
            uv_left: s.uv_left,
            uv_right: s.uv_right,
        });
        let out = self.ctl.step(&StepInput {
            t: input.t,
            q,
            stereo,
            hand: &self.hand,
        });
        let r = out.rejected;
        TaganStepOutput {
            q_cmd: out.q_cmd.into(),
            qd_cmd: out.qd_cmd.into(),
            dof: self.dof as u32,
            phase: match out.phase {
                Phase::Waiting => TaganPhase::Waiting,
                Phase::Tracking => TaganPhase::Tracking,
                Phase::Catching => TaganPhase::Catching,
            },
            cameras_used: out.cameras_used,
            corrected: out.corrected,
            rejected: TaganRejections {
                non_finite: r.non_finite,
                stale: r.stale,
                unknown_camera: r.unknown_camera,
                geometry: r.geometry,
                inconsistent: r.inconsistent,
            },
        }
    }
}

/// One control step: reads `*input`, writes `*output`. Returns
/// [`TaganStatus::Ok`], or [`TaganStatus::InputsRejected`] when the step
/// ran but refused some measurements (the output is valid either way:
/// finite, within the joint limits; a refused joint reading or time holds
/// the last command). Any negative status leaves `*output` untouched. No
/// allocation, no I/O.
///
/// # Safety
/// `h` is NULL or a live handle; `input` and `output` are NULL or point to
/// one struct each; `input.q` holds `n_q` doubles and `input.hand`
/// `n_hand` rows (either may be NULL when its count is 0).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_step(
    h: *mut TaganController,
    input: *const TaganStepInput,
    output: *mut TaganStepOutput,
) -> TaganStatus {
    // SAFETY: the caller's contract.
    let Some(h) = (unsafe { h.as_mut() }) else {
        return TaganStatus::NullPointer;
    };
    if h.poisoned {
        h.say(format_args!(
            "this handle caught a panic in an earlier step and refuses to step: free it and create another"
        ));
        return TaganStatus::Poisoned;
    }
    // SAFETY: the caller's contract.
    let (Some(input), false) = (unsafe { input.as_ref() }, output.is_null()) else {
        h.say(format_args!("input or output is NULL"));
        return TaganStatus::NullPointer;
    };
    if input.n_q != h.dof {
        let (n_q, dof) = (input.n_q, h.dof);
        h.say(format_args!("n_q is {n_q}, the rig's arm has {dof} joints"));
        return TaganStatus::InvalidArgument;
    }
    if input.q.is_null() {
        h.say(format_args!("q is NULL"));
        return TaganStatus::NullPointer;
    }
    if input.n_hand > TAGAN_MAX_HAND_ROWS {
        let n = input.n_hand;
        h.say(format_args!(
            "n_hand is {n}, at most {TAGAN_MAX_HAND_ROWS} rows a step"
        ));
        return TaganStatus::InvalidArgument;
    }
    if input.n_hand > 0 && input.hand.is_null() {
        let n = input.n_hand;
        h.say(format_args!("hand is NULL with n_hand {n}"));
        return TaganStatus::NullPointer;
    }
    // SAFETY: non-NULL, with these lengths by the caller's contract.
    let q = unsafe { std::slice::from_raw_parts(input.q, input.n_q) };
    let hand: &[TaganHand] = match input.n_hand {
        0 => &[],
        // SAFETY: as above.
        n => unsafe { std::slice::from_raw_parts(input.hand, n) },
    };
    match catch_unwind(AssertUnwindSafe(|| h.step(input, q, hand))) {
        Ok(out) => {
            // SAFETY: checked non-NULL.
            unsafe { *output = out };
            report_rejections(h, &out.rejected)
        }
        Err(_) => {
            h.poisoned = true;
            h.say(format_args!(
                "internal error: a panic was caught in the step; this handle refuses further steps"
            ));
            TaganStatus::Poisoned
        }
    }
}

/// Ok, or the rejections as a status and message.
fn report_rejections(h: &mut TaganController, r: &TaganRejections) -> TaganStatus {
    let total = r.non_finite + r.stale + r.unknown_camera + r.geometry + r.inconsistent;
    if total == 0 {
        h.message[0] = 0;
        return TaganStatus::Ok;
    }
    h.say(format_args!(
        "refused: {} non-finite, {} stale, {} unknown camera, {} geometry, {} inconsistent",
        r.non_finite, r.stale, r.unknown_camera, r.geometry, r.inconsistent
    ));
    TaganStatus::InputsRejected
}

/// Resets the controller for the next throw: the state it had when
/// created (filter, plan, offset, history), the same rig, bundle and
/// settings. Allocates (not a real-time call). A poisoned handle stays
/// poisoned.
///
/// # Safety
/// `h` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_reset(h: *mut TaganController) -> TaganStatus {
    // SAFETY: the caller's contract.
    let Some(h) = (unsafe { h.as_mut() }) else {
        return TaganStatus::NullPointer;
    };
    if h.poisoned {
        return TaganStatus::Poisoned;
    }
    match CatchController::new(&h.rig, &h.bundle, h.cfg.clone()) {
        Ok(c) => {
            h.ctl = c;
            h.message[0] = 0;
            TaganStatus::Ok
        }
        Err(e) => {
            h.say(format_args!("{e}"));
            TaganStatus::LoadFailed
        }
    }
}

/// A region of interest of an image (clipped to the image).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct TaganRoi {
    /// Left column.
    pub x0: u32,
    /// Top row.
    pub y0: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

/// A ball centroid measured in an image.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct TaganCentroid {
    /// `u, v` (OpenCV convention).
    pub uv: [f64; 2],
    /// Pixels (grey) or 2x2 cells (Bayer) above the threshold.
    pub count: u32,
    /// Sum of the weights.
    pub mass: f64,
}

/// An 8-bit image: `width x height` bytes, row-major, `len` of them at
/// `data` (grey, or a raw Bayer mosaic).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct TaganImage {
    /// The pixels.
    pub data: *const u8,
    /// Bytes at `data` (at least `width * height`).
    pub len: usize,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
}

/// Which image a centroid is measured in.
enum Mosaic {
    Grey(u8),
    Bayer(u16),
}

/// The centroid behind both functions.
///
/// # Safety
/// As theirs.
unsafe fn centroid_of(
    img: *const TaganImage,
    roi: *const TaganRoi,
    mosaic: Mosaic,
    min_count: u32,
    out: *mut TaganCentroid,
) -> TaganStatus {
    guarded(|| {
        // SAFETY: the caller's contract.
        let (Some(img), Some(roi)) = (unsafe { img.as_ref() }, unsafe { roi.as_ref() }) else {
            set_last_error("image or roi is NULL");
            return TaganStatus::NullPointer;
        };
        if img.data.is_null() || out.is_null() {
            set_last_error("image data or out is NULL");
            return TaganStatus::NullPointer;
        }
        // SAFETY: non-NULL, `len` bytes by the caller's contract.
        let bytes = unsafe { std::slice::from_raw_parts(img.data, img.len) };
        let roi = Roi {
            x0: roi.x0,
            y0: roi.y0,
            w: roi.w,
            h: roi.h,
        };
        let (w, h) = (img.width, img.height);
        let found = match mosaic {
            Mosaic::Grey(t) => centroid::centroid_gray(bytes, w, h, &roi, t, min_count),
            Mosaic::Bayer(t) => centroid::centroid_bayer(bytes, w, h, &roi, t, min_count),
        };
        match found {
            Ok(c) => {
                // SAFETY: checked non-NULL.
                unsafe {
                    *out = TaganCentroid {
                        uv: [c.uv.x, c.uv.y],
                        count: c.count,
                        mass: c.mass,
                    }
                };
                TaganStatus::Ok
            }
            Err(e) => {
                set_last_error(&e.to_string());
                TaganStatus::InvalidArgument
            }
        }
    })
}

/// The ball's centroid in a grey image: the weighted mean of the pixels
/// above `threshold` inside `roi`, if at least `min_count` are. A buffer
/// too short, an empty ROI or too few pixels give
/// [`TaganStatus::InvalidArgument`] and [`tagan_last_error`] says which.
/// Thread-safe; no allocation on success.
///
/// # Safety
/// `img`, `roi` and `out` point to one struct each (NULL is refused), and
/// `img.data` holds `img.len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_centroid_gray(
    img: *const TaganImage,
    roi: *const TaganRoi,
    threshold: u8,
    min_count: u32,
    out: *mut TaganCentroid,
) -> TaganStatus {
    // SAFETY: the caller's contract, passed on.
    unsafe { centroid_of(img, roi, Mosaic::Grey(threshold), min_count, out) }
}

/// As [`tagan_centroid_gray`] on a raw Bayer mosaic (any 2x2 layout: each
/// 2x2 cell's sum, 0..=1020, against `threshold`, so the colour pattern
/// does not bias the centroid).
///
/// # Safety
/// As [`tagan_centroid_gray`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn tagan_centroid_bayer(
    raw: *const TaganImage,
    roi: *const TaganRoi,
    threshold: u16,
    min_count: u32,
    out: *mut TaganCentroid,
) -> TaganStatus {
    // SAFETY: the caller's contract, passed on.
    unsafe { centroid_of(raw, roi, Mosaic::Bayer(threshold), min_count, out) }
}

#[cfg(test)]
mod tests {
    use super::*;

    thread_local! {
        /// Makes the next steps on this thread panic inside the library.
        pub(super) static PANIC_IN_STEP: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    /// A panic inside the step does not cross the boundary: the step
    /// returns `Poisoned` with a message, the output is untouched, and the
    /// handle refuses every later step (and reset) even once the cause is
    /// gone; another handle is unaffected.
    #[test]
    fn a_panic_in_the_step_poisons_the_handle_and_never_crosses() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let rig = CString::new(root.join("rigs/chiba-mvhand").to_str().unwrap()).unwrap();
        let bundle = CString::new(
            root.join("calibrations/chiba-mvhand.yaml")
                .to_str()
                .unwrap(),
        )
        .unwrap();
        let (mut h, mut other) = (std::ptr::null_mut(), std::ptr::null_mut());
        // SAFETY: valid strings and out pointers.
        unsafe {
            assert_eq!(
                tagan_create(rig.as_ptr(), bundle.as_ptr(), std::ptr::null(), &mut h),
                TaganStatus::Ok
            );
            assert_eq!(
                tagan_create(rig.as_ptr(), bundle.as_ptr(), std::ptr::null(), &mut other),
                TaganStatus::Ok
            );
        }
        let q = [0.0; 7];
        let input = TaganStepInput {
            t: 0.0,
            q: q.as_ptr(),
            n_q: 7,
            stereo: std::ptr::null(),
            hand: std::ptr::null(),
            n_hand: 0,
        };
        let mut out = std::mem::MaybeUninit::<TaganStepOutput>::zeroed();
        let message = |h| {
            unsafe { CStr::from_ptr(tagan_message(h)) }
                .to_string_lossy()
                .into_owned()
        };
        PANIC_IN_STEP.with(|p| p.set(true));
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        // SAFETY: valid pointers.
        let s = unsafe { tagan_step(h, &input, out.as_mut_ptr()) };
        std::panic::set_hook(hook);
        PANIC_IN_STEP.with(|p| p.set(false));
        assert_eq!(s, TaganStatus::Poisoned);
        assert!(message(h).contains("panic was caught"), "{}", message(h));
        // SAFETY: valid pointers.
        unsafe {
            assert_eq!(
                tagan_step(h, &input, out.as_mut_ptr()),
                TaganStatus::Poisoned
            );
            assert!(message(h).contains("refuses to step"), "{}", message(h));
            assert_eq!(tagan_reset(h), TaganStatus::Poisoned);
            assert_eq!(tagan_step(other, &input, out.as_mut_ptr()), TaganStatus::Ok);
            tagan_free(h);
            tagan_free(other);
        }
    }
}
