//! Live cameras through GStreamer (`cargo test --features live`; `.ci/run`
//! installs Debian's GStreamer and Aravis packages). Rendered checkerboard
//! streams at 120 Hz through `multifilesrc`, a fake GigE Vision camera over
//! 127.0.0.1 through `aravissrc`, sources that fail, and the ball vision.

#![cfg(feature = "live")]

mod common;

use std::path::Path;
use std::sync::atomic::AtomicBool;

use image::GrayImage;
use nalgebra::{Translation3, UnitQuaternion, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use common::*;
use tagan::geometry::{Iso3, Vec3};
use tagan::live::keep::KeepOptions;
use tagan::live::session::{CaptureOptions, run_capture};
use tagan::live::source::{LiveSource, PixelLayout, SourceError, SourceSpec};
use tagan::rig::Rig;
use tagan::synth::render::{Checkerboard, ImageFormation, RayMap, corner_truth, render_board};

const CAMERA: &str = "thumb_pad";
const RATE: f64 = 120.0;

/// A board pose in the camera frame from (tilt x, tilt y, roll, distance,
/// centre pixel).
fn pose(rig: &Rig, tilt: [f64; 3], dist: f64, at: [f64; 2]) -> Iso3 {
    let cam = &rig.cameras.iter().find(|c| c.name == CAMERA).unwrap().model;
    let centre = Vec3::new(0.07, 0.04, 0.0);
    let q = UnitQuaternion::from_euler_angles(tilt[0], tilt[1], tilt[2]);
    let looking = Iso3::from_parts(
        Translation3::from(Vec3::new(0.0, 0.0, dist) - q * centre),
        q,
    );
    let d = cam.unproject(&Vector2::new(at[0], at[1])).unwrap();
    let r = UnitQuaternion::rotation_between(&Vec3::z(), &d).unwrap();
    Iso3::from_parts(Translation3::identity(), r) * looking
}

/// Interpolated between two poses.
fn between(a: &Iso3, b: &Iso3, f: f64) -> Iso3 {
    Iso3::from_parts(
        Translation3::from(a.translation.vector.lerp(&b.translation.vector, f)),
        a.rotation.slerp(&b.rotation, f),
    )
}

/// The rendered stream: for each still pose 0.4 s of frames (120 Hz, fresh
/// noise each), then 0.15 s moving to the next. PNG files `f_%05d.png`;
/// the still poses' true corners.
fn render_stream(rig: &Rig, dir: &Path, seed: u64) -> Vec<Vec<[f64; 2]>> {
    let cam = rig.cameras.iter().find(|c| c.name == CAMERA).unwrap().model;
    let board = Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
        margin_squares: 0.5,
    };
    let rays = RayMap::new(cam.width, cam.height, 4, |u, v| {
        cam.unproject(&Vector2::new(u, v))
            .ok()
            .map(|d| [d.x, d.y, d.z])
    });
    let formation = ImageFormation {
        blur_sigma_px: 0.7,
        noise_sigma: 1.5,
        ..ImageFormation::default()
    };
    let stills = [
        pose(rig, [0.0, 0.0, 0.0], 0.17, [160.0, 100.0]),
        pose(rig, [0.5, 0.0, 0.1], 0.16, [120.0, 80.0]),
        pose(rig, [-0.5, 0.2, -0.1], 0.16, [200.0, 110.0]),
        pose(rig, [0.1, 0.55, 0.2], 0.17, [150.0, 90.0]),
        pose(rig, [0.2, -0.55, -0.2], 0.17, [170.0, 110.0]),
        pose(rig, [0.35, 0.35, 0.4], 0.2, [110.0, 70.0]),
        pose(rig, [-0.35, -0.3, -0.3], 0.2, [210.0, 130.0]),
        pose(rig, [0.0, 0.4, 1.2], 0.19, [160.0, 100.0]),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut k = 0;
    let mut write = |p: &Iso3, rng: &mut ChaCha8Rng| {
        let img: GrayImage = render_board(&board, p, &rays, &formation, rng);
        img.save(dir.join(format!("f_{k:05}.png"))).unwrap();
        k += 1;
    };
    let mut truths = Vec::new();
    for (i, p) in stills.iter().enumerate() {
        let t = corner_truth(&board, p, |x| {
            cam.project(&Vec3::new(x[0], x[1], x[2]))
                .map(|v| [v.x, v.y])
        });
        let t: Vec<[f64; 2]> = t
            .into_iter()
            .map(|c| c.expect("every corner in view"))
            .collect();
        assert!(
            t.iter()
                .all(|c| c[0] > 4.0 && c[1] > 4.0 && c[0] < 315.0 && c[1] < 195.0),
            "pose {i} leaves the image"
        );
        truths.push(t);
        for _ in 0..(0.4 * RATE) as usize {
            write(p, &mut rng);
        }
        if let Some(next) = stills.get(i + 1) {
            let n = (0.15 * RATE) as usize;
            for j in 1..=n {
                write(&between(p, next, j as f64 / (n + 1) as f64), &mut rng);
            }
        }
    }
    truths
}

fn spec(fragment: String, pace: bool) -> SourceSpec {
    SourceSpec {
        camera: CAMERA.into(),
        fragment,
        layout: PixelLayout::Gray8,
        width: 320,
        height: 200,
        pace,
    }
}

/// The rendered stream at 120 Hz with a board that moves and pauses: a
/// view is kept in each pause and never while moving (every kept view's
/// corners match a still pose's truth), coverage rises, the stream's end
/// leaves a folder that imports as it is and calibrates the lens.
#[test]
fn a_rendered_stream_keeps_still_views_that_import_and_calibrate() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("live_stream");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let truths = render_stream(&rig, &frames, 28);
    let out = dir.join("views");
    let source = format!(
        "multifilesrc location={}/f_%05d.png index=0 caps=image/png,framerate=120/1 ! pngdec",
        frames.display()
    );
    // The robot's joint states arrive as datagrams (docs/reference/wire.md) at 100 Hz
    // on the process clock, recorded beside the images.
    let joints_addr = {
        let probe = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        probe.local_addr().unwrap()
    };
    let opts = CaptureOptions {
        keep: KeepOptions::default(),
        detect: Default::default(),
        duration_s: Some(30.0),
        max_views: None,
        joints_listen: Some(joints_addr),
        nominal: rig
            .cameras
            .iter()
            .map(|c| (c.name.clone(), c.model))
            .collect(),
        keep_now: Default::default(),
    };
    let sending = std::sync::Arc::new(AtomicBool::new(true));
    let robot = {
        let (sending, home) = (sending.clone(), rig.home_joints.clone());
        std::thread::spawn(move || {
            use tagan::controller::wire::{JointState, Joints};
            let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let j = Joints::from_slices(&home, &vec![0.0; home.len()]).unwrap();
            let mut seq = 0;
            while sending.load(std::sync::atomic::Ordering::Relaxed) {
                let t = tagan::realtime::clock::now_s();
                let _ = sock.send_to(JointState::new(10, seq, t, &j).as_bytes(), joints_addr);
                seq += 1;
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        })
    };
    let start = std::time::Instant::now();
    let st = run_capture(
        &rig,
        &[spec(source, true)],
        &out,
        &opts,
        &AtomicBool::new(false),
        |_| {},
    )
    .unwrap();
    sending.store(false, std::sync::atomic::Ordering::Relaxed);
    robot.join().unwrap();
    let s = &st[0];
    println!(
        "{} frames in {:.2} s ({:.1} fps), {} with the board, {} kept, coverage {:?}, delay {:.1} ms, error {:?}",
        s.frames,
        start.elapsed().as_secs_f64(),
        s.fps,
        s.detected,
        s.kept,
        s.coverage,
        s.delay_s * 1e3,
        s.error
    );
    assert!(s.error.is_none() && s.ended, "{s:?}");
    assert!((RATE * 0.8..RATE * 1.2).contains(&s.fps), "{} fps", s.fps);
    assert!(s.kept >= 6 && s.kept <= truths.len(), "{} kept", s.kept);
    // Every kept view is one of the pauses, each at most once.
    let mut used = vec![false; truths.len()];
    for (k, c) in s.corners.iter().enumerate() {
        let (best, rms) = truths
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let e: f64 = t
                    .iter()
                    .zip(c)
                    .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                    .sum();
                (i, (e / t.len() as f64).sqrt())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        println!("view {k}: pause {best}, corners {rms:.3} px RMS from the truth");
        assert!(rms < 0.1, "view {k} is not a pause ({rms} px)");
        assert!(!used[best], "pause {best} kept twice");
        used[best] = true;
    }
    assert!(s.coverage.windows(2).all(|w| w[1] >= w[0]) && s.coverage.last() > s.coverage.first());
    // The lens from the kept views, live: fx's 1-sigma.
    let fx_sigma = s
        .lens_sigma
        .get("fx")
        .copied()
        .expect("the lens from the kept views");
    println!(
        "live lens: fx sigma {fx_sigma:.3} px, RMS {:?} px",
        s.lens_rms_px
    );
    assert!(fx_sigma > 0.0 && fx_sigma < 2.0, "{fx_sigma}");
    let preview = s.preview.as_ref().expect("the newest frame");
    assert_eq!(preview.image.dimensions(), (320, 200));
    // The folder imports as it is, with the joint states recorded beside
    // the images, and calibrates the lens.
    let joints = out.join("joints.csv");
    let text = std::fs::read_to_string(&joints).unwrap();
    let header = format!("time_s,{}", rig.arm.joint_names().join(","));
    assert!(text.starts_with(&header), "{}", &text[..80.min(text.len())]);
    assert!(
        text.lines().count() > 300,
        "{} joint rows",
        text.lines().count()
    );
    let set = dir.join("set");
    let imp = tagan(&[
        "captures",
        "import",
        "--images",
        out.to_str().unwrap(),
        "--joints",
        joints.to_str().unwrap(),
        "--out",
        set.to_str().unwrap(),
    ]);
    assert!(
        imp.status.success(),
        "{}",
        String::from_utf8_lossy(&imp.stderr)
    );
    let images: Vec<String> = s.files.iter().map(|p| p.display().to_string()).collect();
    let mut args = vec![
        "calibrate",
        "camera",
        "--board",
        "8x5",
        "--square",
        "0.02",
        "--json",
    ];
    args.extend(images.iter().map(String::as_str));
    let cal = tagan(&args);
    assert!(
        cal.status.success(),
        "{}",
        String::from_utf8_lossy(&cal.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(stdout_of(&cal).trim()).unwrap();
    println!("calibrated from the kept views: {v}");
    let fx = find_number(&v, "fx").expect("fx in the summary");
    assert!((fx - 210.0).abs() < 1.0, "fx {fx} vs the true 210");
}

/// The first number under key `key` anywhere in a JSON value.
fn find_number(v: &serde_json::Value, key: &str) -> Option<f64> {
    match v {
        serde_json::Value::Object(m) => m
            .get(key)
            .and_then(|x| x.as_f64())
            .or_else(|| m.values().find_map(|x| find_number(x, key))),
        serde_json::Value::Array(a) => a.iter().find_map(|x| find_number(x, key)),
        _ => None,
    }
}

/// Sources that cannot work say which camera and which element: an
/// unknown element, a file that is not there, frames of the wrong size;
/// an output folder that cannot be made is refused before any frame,
/// naming it.
#[test]
fn failing_sources_name_the_camera_and_the_element() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("live_fail");
    let file = dir.join("a_file");
    std::fs::write(&file, b"x").unwrap();
    let opts = CaptureOptions {
        keep: KeepOptions::default(),
        detect: Default::default(),
        duration_s: Some(1.0),
        max_views: None,
        joints_listen: None,
        nominal: Default::default(),
        keep_now: Default::default(),
    };
    let bad_out = file.join("views");
    let src = spec("videotestsrc num-buffers=5".into(), false);
    let e = run_capture(
        &rig,
        &[src],
        &bad_out,
        &opts,
        &AtomicBool::new(false),
        |_| {},
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("a_file/views"), "{e}");
    let e = LiveSource::open(&spec("nosuchelement_xyz".into(), false))
        .err()
        .unwrap();
    assert!(
        matches!(e, SourceError::Parse { .. }) && e.to_string().contains(CAMERA),
        "{e}"
    );
    let e = LiveSource::open(&spec(
        "filesrc location=/nonexistent/f.png ! pngdec".into(),
        false,
    ))
    .err()
    .unwrap();
    let text = e.to_string();
    assert!(text.contains(CAMERA) && text.contains("filesrc"), "{text}");
    let mut s = LiveSource::open(&spec(
        "videotestsrc num-buffers=5 ! video/x-raw,width=64,height=48".into(),
        false,
    ))
    .unwrap();
    let e = s.next_frame(2.0).err().unwrap();
    let text = e.to_string();
    assert!(
        text.contains(CAMERA) && text.contains("64x48") && text.contains("320x200"),
        "{text}"
    );
}

/// A real GigE Vision conversation over 127.0.0.1: Aravis's fake camera
/// (`arv-fake-gv-camera-0.8 -i 127.0.0.1`) streamed through `aravissrc`:
/// frames at its rate with rising stamps, the pipeline stopped and
/// started again cleanly; the rate and the delay from buffer time to
/// arrival are measured.
#[test]
fn a_fake_gige_vision_camera_streams_over_loopback() {
    if !tool("arv-fake-gv-camera-0.8") {
        return;
    }
    let mut cam = std::process::Command::new("arv-fake-gv-camera-0.8")
        .args(["-i", "127.0.0.1"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    let spec = SourceSpec {
        camera: "left".into(),
        // The camera by its address: discovery would also answer on other
        // interfaces, and the stream must stay on loopback.
        fragment: "aravissrc camera-name=127.0.0.1".into(),
        // Its caps say bggr; the rig would have to say the same.
        layout: PixelLayout::Bayer(tagan::capture::bayer::BayerPattern::Bggr),
        width: 512,
        height: 512,
        pace: false,
    };
    // A camera the rig says is RGGB is refused, naming both layouts.
    let mut rggb = LiveSource::open(&SourceSpec {
        layout: PixelLayout::Bayer(tagan::capture::bayer::BayerPattern::Rggb),
        ..spec.clone()
    })
    .unwrap();
    let e = (0..20)
        .find_map(|_| rggb.next_frame(1.0).err())
        .expect("refused");
    assert!(
        e.to_string().contains("bggr") && e.to_string().contains("rggb"),
        "{e}"
    );
    drop(rggb);
    for run in 0..2 {
        let mut s = LiveSource::open(&spec).unwrap_or_else(|e| panic!("run {run}: {e}"));
        let mut stamps = Vec::new();
        let mut delays = Vec::new();
        let start = std::time::Instant::now();
        while stamps.len() < 15 && start.elapsed().as_secs() < 10 {
            if let Some(f) = s.next_frame(1.0).unwrap() {
                delays.push(tagan::realtime::clock::now_s() - f.t_s);
                stamps.push(f.t_s);
                assert_eq!(f.data.len(), 512 * 512);
            }
        }
        s.stop();
        assert!(stamps.len() >= 15, "run {run}: {} frames", stamps.len());
        assert!(stamps.windows(2).all(|w| w[1] > w[0]), "stamps rise");
        let rate = (stamps.len() - 1) as f64 / (stamps[stamps.len() - 1] - stamps[0]);
        delays.sort_by(f64::total_cmp);
        println!(
            "fake GigE camera, run {run}: {} frames at {rate:.1} Hz, buffer time to arrival median {:.2} ms, max {:.2} ms",
            stamps.len(),
            delays[delays.len() / 2] * 1e3,
            delays[delays.len() - 1] * 1e3
        );
        assert!(
            (20.0..30.0).contains(&rate),
            "{rate} Hz (the fake camera's 25)"
        );
        assert!(delays[delays.len() / 2] < 0.1, "{delays:?}");
    }
    let _ = cam.kill();
    let _ = cam.wait();
}

/// Whether a program is installed; a plain skip line if not, a failure
/// under `TAGAN_REQUIRE_TOOLS=1`.
fn tool(name: &str) -> bool {
    let found = std::process::Command::new("sh")
        .args(["-c", &format!("command -v {name}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        let required = std::env::var("TAGAN_REQUIRE_TOOLS").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "{name} is not installed and TAGAN_REQUIRE_TOOLS=1"
        );
        eprintln!("skipped: {name} is not installed");
    }
    found
}

/// Ball vision from a source: rendered ball frames (the simulator's
/// imager, pasted into full frames) streamed through `multifilesrc` into
/// `tagan vision` give the simulator's own centroids (to 1e-9 px) and
/// reach a controller's socket on 127.0.0.1 with their stamps, one frame
/// period apart.
#[test]
fn ball_frames_through_a_source_give_the_simulators_centroids() {
    use tagan::controller::wire::{self, CameraId, Message};
    use tagan::sim::imaging::{BallAppearance, BallCamera, BallImager};
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let cam = rig.cameras.iter().find(|c| c.name == CAMERA).unwrap();
    let hand_index = rig
        .cameras_of(tagan::rig::CameraKind::Hand)
        .position(|c| c.name == CAMERA)
        .unwrap() as u32;
    let ball_cam = BallCamera::new(cam.model, &Iso3::identity(), None);
    let look = BallAppearance::default();
    let dir = scratch("live_ball");
    let mut imager = BallImager::new();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut truth = Vec::new();
    for k in 0..20 {
        let f = k as f64 / 19.0;
        let p0 = Vec3::new(-0.05 + 0.1 * f, -0.03 + 0.06 * f, 0.25 - 0.05 * f);
        let p1 = p0 + Vec3::new(0.002, 0.001, -0.001);
        let m = imager
            .measure(&ball_cam, &look, &p0, &p1, &[], &mut rng)
            .expect("the ball in view");
        let (roi, pixels) = imager.last_image().unwrap();
        let mut full = GrayImage::new(cam.model.width, cam.model.height);
        for y in 0..roi.h {
            for x in 0..roi.w {
                full.put_pixel(
                    roi.x0 + x,
                    roi.y0 + y,
                    image::Luma([pixels[(y * roi.w + x) as usize]]),
                );
            }
        }
        full.save(dir.join(format!("b_{k:05}.png"))).unwrap();
        truth.push(m.uv);
    }
    let controller = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    controller
        .set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .unwrap();
    let to = controller.local_addr().unwrap().to_string();
    let source = format!(
        "{CAMERA}=multifilesrc location={}/b_%05d.png index=0 caps=image/png,framerate=120/1 ! pngdec",
        dir.display()
    );
    let out = tagan(&[
        "vision",
        "--camera",
        &source,
        "--to",
        &to,
        "--threshold",
        &look.threshold.to_string(),
        "--min-count",
        &look.min_count.to_string(),
        "--frames",
        "20",
        "--pace",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut got = Vec::new();
    let mut buf = [0u8; 256];
    while got.len() < 20 {
        let n = controller.recv(&mut buf).expect("a centroid datagram");
        match wire::parse(&buf[..n]) {
            Ok(Message::Centroid(c)) => got.push(c),
            other => panic!("{other:?}"),
        }
    }
    let mut worst = 0.0f64;
    for (c, t) in got.iter().zip(&truth) {
        assert!(c.found());
        assert_eq!(c.camera(), Some(CameraId::Hand(hand_index)));
        let uv = c.uv();
        worst = worst.max((uv[0] - t[0]).abs()).max((uv[1] - t[1]).abs());
    }
    let dt: Vec<f64> = got
        .windows(2)
        .map(|w| w[1].t_img() - w[0].t_img())
        .collect();
    println!(
        "ball vision: 20 centroids, worst {worst:.2e} px from the simulator's, stamps {:.4}..{:.4} ms apart",
        dt.iter().cloned().fold(f64::INFINITY, f64::min) * 1e3,
        dt.iter().cloned().fold(0.0, f64::max) * 1e3
    );
    assert!(worst < 1e-9, "{worst}");
    assert!(dt.iter().all(|d| (d - 1.0 / RATE).abs() < 1e-4), "{dt:?}");
}

/// Manual capture: with a keep rule that never fires (a 1000 s still
/// time), one request keeps exactly one view (the next with the whole
/// board), written like any other.
#[test]
fn a_manual_request_keeps_one_view() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("live_manual");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    render_stream(&rig, &frames, 5);
    let keep_now = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let opts = CaptureOptions {
        keep: KeepOptions {
            still_s: 1000.0,
            ..KeepOptions::default()
        },
        detect: Default::default(),
        duration_s: Some(30.0),
        max_views: None,
        joints_listen: None,
        nominal: Default::default(),
        keep_now: keep_now.clone(),
    };
    let source = format!(
        "multifilesrc location={}/f_%05d.png index=0 caps=image/png,framerate=120/1 ! pngdec",
        frames.display()
    );
    let asker = {
        let k = keep_now.clone();
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(1500));
            k.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
    };
    let st = run_capture(
        &rig,
        &[spec(source, true)],
        &dir.join("views"),
        &opts,
        &AtomicBool::new(false),
        |_| {},
    )
    .unwrap();
    asker.join().unwrap();
    assert_eq!(st[0].kept, 1, "{:?}", st[0].last);
    assert!(st[0].files[0].exists());
}
