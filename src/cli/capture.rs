//! `tagan capture` (feature `live`): calibration views from live camera
//! streams, kept when the board is still and adds coverage
//! (`tagan::live::session`); and `tagan vision`: the ball's centroid in a
//! camera's live frames sent to the controller (`docs/reference/wire.md`).

use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use tagan::controller::centroid::{Roi, centroid_bayer, centroid_gray};
use tagan::controller::wire::{CameraId, Centroid};
use tagan::live::keep::KeepOptions;
use tagan::live::session::{CaptureOptions, run_capture};
use tagan::live::source::{LiveSource, SourceSpec};
use tagan::rig::{CameraKind, Rig};

/// Arguments of `tagan capture`.
#[derive(clap::Args)]
pub struct CaptureArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// A rig camera and its GStreamer source, e.g. `thumb_tip=v4l2src
    /// device=/dev/video0` (tagan appends the conversion and the sink).
    #[arg(long = "camera", value_name = "NAME=SOURCE", required = true)]
    pub cameras: Vec<String>,
    /// Where the kept views go (`<camera>_<time_s>.png`, and joints.csv).
    #[arg(long)]
    pub out: PathBuf,
    /// The board must be still this long (ms).
    #[arg(long, default_value_t = 300.0)]
    pub still_ms: f64,
    /// Still: every corner within this many pixels.
    #[arg(long, default_value_t = 0.5)]
    pub still_px: f64,
    /// Stop after this many views per camera.
    #[arg(long)]
    pub max_views: Option<usize>,
    /// Stop after this long (s; default: Ctrl-C, or the streams' end).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Record the robot's JointState datagrams arriving here into
    /// joints.csv beside the images.
    #[arg(long)]
    pub joints_listen: Option<SocketAddr>,
    /// Pace file sources at their frame rate (live cameras pace
    /// themselves).
    #[arg(long)]
    pub pace: bool,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `NAME=SOURCE` into the camera's source spec (size and layout from the
/// rig).
pub fn source_spec(rig: &Rig, arg: &str, pace: bool) -> Result<SourceSpec> {
    let (name, fragment) = arg
        .split_once('=')
        .with_context(|| format!("--camera {arg:?}: give NAME=SOURCE"))?;
    let cam = rig
        .cameras
        .iter()
        .find(|c| c.name == name)
        .with_context(|| format!("--camera {name}: not a camera of rig {}", rig.name))?;
    Ok(SourceSpec::for_camera(cam, fragment, pace))
}

/// Runs the session with a status line per camera.
pub fn run(args: &CaptureArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let specs = args
        .cameras
        .iter()
        .map(|a| source_spec(&rig, a, args.pace))
        .collect::<Result<Vec<_>>>()?;
    // Manual capture: Enter keeps every camera's next view with the board.
    let keep_now = Arc::new(std::sync::atomic::AtomicU64::new(0));
    {
        let k = keep_now.clone();
        std::thread::spawn(move || {
            let mut line = String::new();
            while std::io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
                k.fetch_add(1, Ordering::Relaxed);
                line.clear();
            }
        });
    }
    let opts = CaptureOptions {
        keep: KeepOptions {
            still_s: args.still_ms * 1e-3,
            still_px: args.still_px,
            ..KeepOptions::default()
        },
        detect: Default::default(),
        duration_s: args.duration,
        max_views: args.max_views,
        joints_listen: args.joints_listen,
        keep_now: keep_now.clone(),
        nominal: rig
            .cameras
            .iter()
            .map(|c| (c.name.clone(), c.model))
            .collect(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    for s in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(s, stop.clone()).context("installing the stop signals")?;
    }
    let bars = MultiProgress::new();
    let lines: Vec<ProgressBar> = specs
        .iter()
        .map(|_| {
            let b = bars.add(ProgressBar::new_spinner());
            b.set_style(ProgressStyle::with_template("{msg}").expect("template"));
            b
        })
        .collect();
    let result = run_capture(&rig, &specs, &args.out, &opts, &stop, |st| {
        if args.json {
            return;
        }
        for (b, s) in lines.iter().zip(st) {
            b.set_message(format!(
                "{:<14} {:>3} views  X {:>3.0}% Y {:>3.0}% size {:>3.0}% skew {:>3.0}%  cells {:>3.0}%  {:>5.1} fps{}  {}{}",
                s.camera,
                s.kept,
                s.bars[0] * 100.0,
                s.bars[1] * 100.0,
                s.bars[2] * 100.0,
                s.bars[3] * 100.0,
                s.cells * 100.0,
                s.fps,
                s.lens_sigma
                    .get("fx")
                    .map_or(String::new(), |v| format!("  fx +-{v:.2} px")),
                s.advice,
                s.error.as_ref().map_or(String::new(), |e| format!("  FAILED: {e}"))
            ));
        }
    })?;
    for b in &lines {
        b.finish();
    }
    if args.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        for s in &result {
            println!(
                "{}: {} views kept of {} frames ({} with the board){}",
                s.camera,
                s.kept,
                s.frames,
                s.detected,
                if s.ended { ", stream ended" } else { "" }
            );
        }
        println!(
            "views in {} (tagan captures import --images {0} --joints FILE)",
            args.out.display()
        );
    }
    let failed: Vec<String> = result.iter().filter_map(|s| s.error.clone()).collect();
    if !failed.is_empty() {
        bail!("{}", failed.join("; "));
    }
    Ok(())
}

/// Arguments of `tagan vision`.
#[derive(clap::Args)]
pub struct VisionArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// A rig camera and its GStreamer source (`NAME=SOURCE`).
    #[arg(long = "camera", value_name = "NAME=SOURCE")]
    pub camera: String,
    /// The controller (`tagan run --listen`).
    #[arg(long, default_value = "127.0.0.1:47000")]
    pub to: SocketAddr,
    /// Pixels above this are the ball.
    #[arg(long, default_value_t = 128)]
    pub threshold: u16,
    /// Fewest pixels of a ball.
    #[arg(long, default_value_t = 4)]
    pub min_count: u32,
    /// The sender id on the wire.
    #[arg(long, default_value_t = 20)]
    pub sender: u32,
    /// Half the exposure added to the buffer time: the stamp is
    /// mid-exposure (us).
    #[arg(long, default_value_t = 0.0)]
    pub exposure_us: f64,
    /// Pace file sources at their frame rate.
    #[arg(long)]
    pub pace: bool,
    /// Stop after this many frames.
    #[arg(long)]
    pub frames: Option<u64>,
}

/// The ball's centroid in every frame, one datagram each (not found:
/// flags clear), until the stream ends or Ctrl-C.
pub fn run_vision(args: &VisionArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let spec = source_spec(&rig, &args.camera, args.pace)?;
    let cam = rig
        .cameras
        .iter()
        .find(|c| c.name == spec.camera)
        .context("camera")?;
    let id = camera_id(&rig, &spec.camera)?;
    let stop = Arc::new(AtomicBool::new(false));
    for s in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(s, stop.clone()).context("installing the stop signals")?;
    }
    let sock = UdpSocket::bind(tagan::realtime::local_for(args.to))?;
    let mut src = LiveSource::open(&spec)?;
    let (mut seq, mut found) = (0u64, 0u64);
    while !stop.load(Ordering::Relaxed) && args.frames.is_none_or(|n| seq < n) {
        let Some(f) = src.next_frame(0.2)? else {
            if src.ended() {
                break;
            }
            continue;
        };
        let roi = Roi::full(f.width, f.height);
        let c = if cam.bayer.is_some() {
            centroid_bayer(
                &f.data,
                f.width,
                f.height,
                &roi,
                args.threshold,
                args.min_count,
            )
        } else {
            centroid_gray(
                &f.data,
                f.width,
                f.height,
                &roi,
                args.threshold.min(255) as u8,
                args.min_count,
            )
        };
        let t_img = f.t_s + args.exposure_us * 1e-6;
        let msg = match c {
            Ok(c) => {
                found += 1;
                let area = if cam.bayer.is_some() {
                    4 * c.count
                } else {
                    c.count
                };
                Centroid::new(
                    args.sender,
                    seq,
                    id,
                    t_img,
                    [c.uv.x, c.uv.y],
                    area as f64,
                    Centroid::FOUND,
                )
            }
            Err(_) => Centroid::new(args.sender, seq, id, t_img, [0.0; 2], 0.0, 0),
        };
        sock.send_to(msg.as_bytes(), args.to)?;
        seq += 1;
    }
    println!(
        "tagan vision: {seq} frames, ball found in {found}, sent to {}",
        args.to
    );
    Ok(())
}

/// The wire's camera id of a rig camera.
fn camera_id(rig: &Rig, name: &str) -> Result<CameraId> {
    let ext: Vec<&str> = rig
        .cameras_of(CameraKind::External)
        .map(|c| c.name.as_str())
        .collect();
    if ext.first() == Some(&name) {
        return Ok(CameraId::StereoLeft);
    }
    if ext.get(1) == Some(&name) {
        return Ok(CameraId::StereoRight);
    }
    rig.cameras_of(CameraKind::Hand)
        .position(|c| c.name == name)
        .map(|i| CameraId::Hand(i as u32))
        .with_context(|| format!("camera {name}: neither of the stereo pair nor a hand camera"))
}
