//! A live capture session (`tagan capture`): one thread per camera pulls
//! the newest frame of its source, detects the camera's target board,
//! asks its [`Keeper`] whether to keep the view, and writes each kept view
//! as `<camera>_<time_s>.png` (atomically) into a folder that `tagan
//! captures import --images` reads as it is. Joint states may be recorded
//! beside the images from the robot's `JointState` datagrams
//! (`docs/reference/wire.md`) into `joints.csv` (rewritten atomically after every kept
//! view). A camera whose stream ends or fails stops alone, saying why;
//! what it wrote stays.

use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use image::GrayImage;
use tagan_runtime::controller::wire::{self, Message};
use tagan_runtime::realtime::clock;

use crate::board::BoardSpec;
use crate::capture::bayer::demosaic_to_gray;
use crate::detect::{DetectOptions, detect_board};
use crate::rig::Rig;

use super::keep::{KeepOptions, Keeper, Verdict};
use super::source::{LiveSource, SourceSpec};

/// The session's settings.
#[derive(Debug, Clone)]
pub struct CaptureOptions {
    /// When to keep a view.
    pub keep: KeepOptions,
    /// Corner detection.
    pub detect: DetectOptions,
    /// Stop after this long (s).
    pub duration_s: Option<f64>,
    /// A camera stops keeping after this many views.
    pub max_views: Option<usize>,
    /// Record the robot's joint states arriving here.
    pub joints_listen: Option<SocketAddr>,
    /// Each camera's nominal lens (the rig's): the start of the lens
    /// calibrated from the kept views; a camera not here gets none.
    pub nominal: BTreeMap<String, crate::camera::CameraModel>,
    /// Manual capture: requests counted; each camera keeps its next frame
    /// with the full board after every new request, whatever the keep
    /// rule.
    pub keep_now: Arc<AtomicU64>,
}

/// One camera's state, for a status line or the window.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CameraStatus {
    /// The camera.
    pub camera: String,
    /// Frames pulled.
    pub frames: u64,
    /// Frames with the full board.
    pub detected: u64,
    /// Views kept (written).
    pub kept: usize,
    /// ROS's bars: X, Y, size, skew.
    pub bars: [f64; 4],
    /// Fraction of the coverage grid reached.
    pub cells: f64,
    /// What to do next.
    pub advice: String,
    /// The last frame's verdict.
    pub last: String,
    /// Frame rate pulled (Hz).
    pub fps: f64,
    /// From a frame's buffer time to the end of its detection (s, last).
    pub delay_s: f64,
    /// The stream ended (EOS).
    pub ended: bool,
    /// Why the camera stopped, if it failed.
    pub error: Option<String>,
    /// The files written, in order.
    pub files: Vec<PathBuf>,
    /// The corners of every kept view (row by row, px), in file order.
    pub corners: Vec<Vec<[f64; 2]>>,
    /// The grid's coverage after each kept view.
    pub coverage: Vec<f64>,
    /// The coverage grid (columns, rows) and its reached cells.
    pub grid: ((usize, usize), Vec<bool>),
    /// The lens calibrated from the views kept so far (from 3 views): its
    /// parameters' 1-sigma by name, and the reprojection RMS (px).
    pub lens_sigma: BTreeMap<String, f64>,
    /// The RMS of that calibration (px).
    pub lens_rms_px: Option<f64>,
    /// The newest frame and its corners, for a window.
    #[serde(skip)]
    pub preview: Option<Arc<Preview>>,
}

/// A camera's newest frame for display.
#[derive(Debug, Clone)]
pub struct Preview {
    /// The grey image (demosaiced for a Bayer camera).
    pub image: GrayImage,
    /// The full board's corners, if found.
    pub corners: Option<Vec<[f64; 2]>>,
}

/// Why a session could not start.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The output folder.
    #[error("output folder {path}: {source}")]
    Out {
        /// The folder.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A camera not in the rig, or without a target board.
    #[error("camera `{0}`")]
    Camera(String),
    /// The joint-state socket.
    #[error("joint states on {addr}: {source}")]
    Joints {
        /// The address.
        addr: SocketAddr,
        /// The error.
        source: std::io::Error,
    },
}

/// The board camera `name` calibrates on (its first target).
fn board_of(rig: &Rig, name: &str) -> Result<BoardSpec, CaptureError> {
    rig.targets
        .iter()
        .find(|t| t.cameras.iter().any(|c| c == name))
        .or_else(|| rig.targets.first())
        .map(|t| t.board.clone())
        .ok_or_else(|| CaptureError::Camera(format!("{name}: the rig has no target board")))
}

/// Checks that `out` exists (made if not) and takes a file.
fn check_out(out: &Path) -> Result<(), CaptureError> {
    let err = |source| CaptureError::Out {
        path: out.to_path_buf(),
        source,
    };
    std::fs::create_dir_all(out).map_err(err)?;
    crate::fsutil::write_atomic(&out.join(".tagan-capture-probe"), b"").map_err(err)?;
    std::fs::remove_file(out.join(".tagan-capture-probe")).map_err(err)
}

/// Runs the session until `stop`, the duration, every camera ended or
/// failed, or every camera has its views; `on_status` hears the cameras
/// about four times a second.
pub fn run_capture(
    rig: &Rig,
    specs: &[SourceSpec],
    out: &Path,
    opts: &CaptureOptions,
    stop: &AtomicBool,
    mut on_status: impl FnMut(&[CameraStatus]),
) -> Result<Vec<CameraStatus>, CaptureError> {
    check_out(out)?;
    let boards = specs
        .iter()
        .map(|s| {
            rig.cameras
                .iter()
                .find(|c| c.name == s.camera)
                .ok_or_else(|| {
                    CaptureError::Camera(format!("{}: not in rig {}", s.camera, rig.name))
                })
                .and_then(|c| Ok((board_of(rig, &c.name)?, c.bayer)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let joints = match opts.joints_listen {
        Some(addr) => Some(JointRecorder::start(addr, rig, out)?),
        None => None,
    };
    let status: Vec<Arc<Mutex<CameraStatus>>> = specs
        .iter()
        .map(|s| {
            Arc::new(Mutex::new(CameraStatus {
                camera: s.camera.clone(),
                ..CameraStatus::default()
            }))
        })
        .collect();
    let done = Arc::new(AtomicBool::new(false));
    let start = clock::now_s();
    std::thread::scope(|scope| {
        for ((spec, (board, bayer)), st) in specs.iter().zip(&boards).zip(&status) {
            let (done, joints) = (done.clone(), joints.as_ref());
            scope.spawn(move || {
                let r = camera_loop(spec, board, *bayer, out, opts, st, &done, joints);
                if let (Err(e), Ok(mut s)) = (r, st.lock()) {
                    s.error = Some(e);
                }
            });
        }
        loop {
            std::thread::sleep(Duration::from_millis(250));
            let now: Vec<CameraStatus> = status
                .iter()
                .filter_map(|s| s.lock().ok().map(|s| s.clone()))
                .collect();
            on_status(&now);
            let over = opts.duration_s.is_some_and(|d| clock::now_s() - start > d);
            let all_done = now.iter().all(|s| {
                s.ended || s.error.is_some() || opts.max_views.is_some_and(|m| s.kept >= m)
            });
            if stop.load(Ordering::Relaxed) || over || all_done {
                done.store(true, Ordering::Relaxed);
                break;
            }
        }
    });
    if let Some(j) = joints {
        j.finish();
    }
    Ok(status
        .iter()
        .filter_map(|s| s.lock().ok().map(|s| s.clone()))
        .collect())
}

/// One camera: frames in, views kept and written, until done or failed.
#[allow(clippy::too_many_arguments)]
fn camera_loop(
    spec: &SourceSpec,
    board: &BoardSpec,
    bayer: Option<crate::capture::bayer::BayerPattern>,
    out: &Path,
    opts: &CaptureOptions,
    status: &Mutex<CameraStatus>,
    done: &AtomicBool,
    joints: Option<&JointRecorder>,
) -> Result<(), String> {
    let mut src = LiveSource::open(spec).map_err(|e| e.to_string())?;
    let (cols, rows) = board.inner_corners();
    let lens = lens_calibration(spec, board, opts);
    let mut keeper = Keeper::new(opts.keep, cols, rows, spec.width, spec.height);
    let (mut first_t, mut frames) = (f64::NAN, 0u64);
    // Manual requests served (the count at the start: none pending).
    let mut served = opts.keep_now.load(Ordering::Relaxed);
    while !done.load(Ordering::Relaxed) {
        let Some(frame) = src.next_frame(0.1).map_err(|e| e.to_string())? else {
            if src.ended() {
                if let Ok(mut s) = status.lock() {
                    s.ended = true;
                }
                return Ok(());
            }
            continue;
        };
        frames += 1;
        if first_t.is_nan() {
            first_t = frame.t_s;
        }
        let raw = GrayImage::from_raw(frame.width, frame.height, frame.data)
            .ok_or_else(|| format!("camera `{}`: a frame of the wrong length", spec.camera))?;
        let gray = match bayer {
            Some(p) => demosaic_to_gray(&raw, p),
            None => raw.clone(),
        };
        let det = detect_board(&gray, board, &opts.detect).ok();
        let corners: Option<Vec<[f64; 2]>> = det
            .as_ref()
            .filter(|d| d.corners.len() == cols * rows)
            .map(|d| d.corners.iter().map(|c| [c.px.x, c.px.y]).collect());
        let full = opts.max_views.is_some_and(|m| keeper.kept().len() >= m);
        let asked = opts.keep_now.load(Ordering::Relaxed);
        let manual = (asked > served)
            .then(|| keeper.keep_now(corners.as_deref()))
            .flatten();
        if manual.is_some() {
            served = asked;
        }
        let verdict = match manual {
            Some(v) => v,
            None if full => Verdict::Redundant,
            None => keeper.offer(frame.t_s, corners.as_deref()),
        };
        let mut written = None;
        if let Verdict::Keep { .. } = verdict {
            let path = out.join(format!("{}_{:.6}.png", spec.camera, frame.t_s));
            write_png(&path, &raw).map_err(|e| {
                format!("camera `{}`: writing {}: {e}", spec.camera, path.display())
            })?;
            if let Some(j) = joints {
                j.write();
            }
            written = Some(path);
        }
        let Ok(mut s) = status.lock() else {
            return Ok(());
        };
        s.frames = frames;
        s.detected += corners.is_some() as u64;
        s.delay_s = clock::now_s() - frame.t_s;
        if frame.t_s > first_t {
            s.fps = (frames - 1) as f64 / (frame.t_s - first_t);
        }
        s.last = format!("{verdict:?}");
        if let Some(p) = written {
            s.files.push(p);
            s.corners.push(corners.clone().unwrap_or_default());
            s.coverage.push(keeper.cell_coverage());
            let kept = s.corners.clone();
            drop(s);
            let fit = lens.as_ref().and_then(|l| l.solve(&kept));
            let Ok(again) = status.lock() else {
                return Ok(());
            };
            s = again;
            if let Some((sigma, rms)) = fit {
                s.lens_sigma = sigma;
                s.lens_rms_px = Some(rms);
            }
        }
        let (dims, cells) = keeper.grid();
        s.grid = (dims, cells.to_vec());
        s.preview = Some(Arc::new(Preview {
            image: gray,
            corners,
        }));
        s.kept = keeper.kept().len();
        s.bars = keeper.bars();
        s.cells = keeper.cell_coverage();
        s.advice = keeper.advice();
    }
    Ok(())
}

/// The lens of a camera calibrated from its kept views.
struct LensFit {
    board: BoardSpec,
    opts: crate::calibrate::CalibOptions,
    size: (u32, u32),
    camera: String,
}

/// How the session calibrates the camera's lens (the rig's model as the
/// start); `None` when the camera is not in the rig.
fn lens_calibration(
    spec: &SourceSpec,
    board: &BoardSpec,
    opts: &CaptureOptions,
) -> Option<LensFit> {
    let nominal = opts.nominal.get(&spec.camera).copied()?;
    Some(LensFit {
        board: board.clone(),
        opts: crate::calibrate::CalibOptions {
            lens: nominal.lens,
            initial: Some(nominal),
            prior: Some(nominal),
            ..Default::default()
        },
        size: (spec.width, spec.height),
        camera: spec.camera.clone(),
    })
}

impl LensFit {
    /// The lens from these views (from 3): sigmas by name and the RMS.
    fn solve(&self, kept: &[Vec<[f64; 2]>]) -> Option<(BTreeMap<String, f64>, f64)> {
        if kept.len() < 3 {
            return None;
        }
        let views = kept
            .iter()
            .enumerate()
            .map(|(k, c)| crate::calibrate::ViewCorners {
                frame: k,
                label: format!("{} view {k}", self.camera),
                image_size: self.size,
                corners: c
                    .iter()
                    .enumerate()
                    .map(|(id, p)| (id, nalgebra::Vector2::new(p[0], p[1]), 1.0))
                    .collect(),
            })
            .collect();
        let cam = crate::calibrate::CameraViews {
            name: self.camera.clone(),
            views,
        };
        let cal =
            crate::calibrate::intrinsic::calibrate_camera(&self.board, &cam, &self.opts).ok()?;
        Some((cal.std, cal.stats.rms_px))
    }
}

/// A PNG, written atomically.
fn write_png(path: &Path, img: &GrayImage) -> std::io::Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(std::io::Error::other)?;
    crate::fsutil::write_atomic(path, &bytes)
}

/// Joint samples: time (s) and positions, shared with the receiving
/// thread.
type JointRows = Arc<Mutex<Vec<(f64, Vec<f64>)>>>;

/// The robot's joint states, recorded by a thread into `joints.csv`.
struct JointRecorder {
    rows: JointRows,
    header: String,
    path: PathBuf,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl JointRecorder {
    fn start(addr: SocketAddr, rig: &Rig, out: &Path) -> Result<JointRecorder, CaptureError> {
        let sock = UdpSocket::bind(addr).map_err(|source| CaptureError::Joints { addr, source })?;
        sock.set_read_timeout(Some(Duration::from_millis(50)))
            .map_err(|source| CaptureError::Joints { addr, source })?;
        let names = rig.arm.joint_names().to_vec();
        let header = std::iter::once("time_s".to_string())
            .chain(names.iter().cloned())
            .collect::<Vec<_>>()
            .join(",");
        let (rows, stop) = (
            Arc::new(Mutex::new(Vec::new())),
            Arc::new(AtomicBool::new(false)),
        );
        let (r, s, dof) = (rows.clone(), stop.clone(), names.len());
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            while !s.load(Ordering::Relaxed) {
                let Ok(n) = sock.recv(&mut buf) else { continue };
                if let Ok(Message::JointState(j)) = wire::parse(&buf[..n]) {
                    let q = j.joints();
                    if q.dof as usize == dof
                        && let Ok(mut v) = r.lock()
                    {
                        v.push((j.t(), q.q[..dof].to_vec()));
                    }
                }
            }
        });
        Ok(JointRecorder {
            rows,
            header,
            path: out.join("joints.csv"),
            stop,
            thread: Some(thread),
        })
    }

    /// Rewrites `joints.csv` with every sample so far (atomically).
    fn write(&self) {
        let Ok(rows) = self.rows.lock() else { return };
        let mut text = self.header.clone();
        text.push('\n');
        for (t, q) in rows.iter() {
            text.push_str(&format!("{t:.6}"));
            for v in q {
                text.push_str(&format!(",{v}"));
            }
            text.push('\n');
        }
        if let Err(e) = crate::fsutil::write_atomic(&self.path, text.as_bytes()) {
            eprintln!("tagan capture: writing {}: {e}", self.path.display());
        }
    }

    fn finish(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.write();
    }
}
