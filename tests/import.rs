//! `tagan captures import` on a ROS 2 bag written here from a synthetic
//! session: the imported set calibrates to the same rig as the synthetic
//! set's own manifest; a bag of a moving arm (each camera stamping its
//! images with its own time offset, joint states at their own rate) keeps
//! each image's stamp and gives the offsets back from the rig solve; bad
//! bags are refused with one line naming the topic or field, and nothing is
//! written.

mod common;

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use tagan::bundle::{Bundle, CameraStatus};
use tagan::calibrate::rig_solve::{RigCalibration, RigData, RigOptions, calibrate_rig};
use tagan::capture::trajectory::JointTrajectory;
use tagan::capture::{CaptureFrame, CaptureSet};
use tagan::detect::DetectOptions;
use tagan::geometry::pose_distance;
use tagan::rig::{CameraKind, Rig};
use tagan::synth::{SynthOptions, synthesize};

use common::bag::{Msg, arm_at, frame_stamps, write_bag};
use common::cdr::Cdr;
use common::{scratch, tagan};

/// How a camera's images go on the bag.
#[derive(Clone, Copy, PartialEq)]
enum Form {
    Mono,
    Rgb,
    Bgr,
    Bayer,
    Png,
    Float,
}

fn image_msg(t: f64, img: &image::GrayImage, form: Form) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(t);
    if form == Form::Png {
        let mut png = std::io::Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png).unwrap();
        c.string("png").bytes(png.get_ref());
        return c.0;
    }
    let (enc, ch) = match form {
        Form::Mono => ("mono8", 1),
        Form::Bayer => ("bayer_rggb8", 1),
        Form::Rgb => ("rgb8", 3),
        Form::Bgr => ("bgr8", 3),
        _ => ("32FC1", 4),
    };
    let data: Vec<u8> = img
        .as_raw()
        .iter()
        .flat_map(|&v| std::iter::repeat_n(v, ch))
        .collect();
    c.u32(img.height()).u32(img.width()).string(enc).u8(0);
    c.u32(img.width() * ch as u32).bytes(&data);
    c.0
}

fn joint_msg(t: f64, names: &[String], q: &[f64]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(t);
    joint_body(c, names, q)
}

/// A joint state whose header stamp is `sec`, `nanosec` as on the wire.
fn joint_msg_stamped(sec: u32, nanosec: u32, names: &[String], q: &[f64]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.stamp(sec, nanosec);
    joint_body(c, names, q)
}

/// A joint state's fields after its header.
fn joint_body(mut c: Cdr, names: &[String], q: &[f64]) -> Vec<u8> {
    c.u32(names.len() as u32);
    for n in names {
        c.string(n);
    }
    c.u32(q.len() as u32);
    for v in q {
        c.f64(*v);
    }
    c.u32(0).u32(0); // velocity, effort
    c.0
}

const JOINTS_TOPIC: &str = "/joint_states";

/// The image topic of a camera.
fn topic_of(camera: &str) -> String {
    format!("/{camera}/image")
}

/// Sampling instants every `period_s` from `start` on while at most `end`,
/// each moved by up to `jitter_s` (uniform) and clamped to `[start, end]`.
fn sample_times(
    start: f64,
    end: f64,
    period_s: f64,
    jitter_s: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let n = ((end - start) / period_s).floor() as usize + 1;
    (0..n)
        .map(|i| {
            (start + i as f64 * period_s + rng.random_range(-jitter_s..jitter_s)).clamp(start, end)
        })
        .collect()
}

/// Joint states stamped `times`, the rig's arm at `q_at(t)` (rig joint
/// order), names shuffled with a gripper joint the rig lacks.
fn joint_messages(rig: &Rig, times: &[f64], q_at: impl Fn(f64) -> Vec<f64>) -> Vec<Msg> {
    let rig_names = rig.arm.joint_names();
    let order = [3usize, 0, 6, 2, 5, 1, 4];
    let mut names: Vec<String> = order.iter().map(|&i| rig_names[i].clone()).collect();
    names.insert(2, "gripper_finger".into());
    times
        .iter()
        .map(|&t| {
            let qa = q_at(t);
            let mut v: Vec<f64> = order.iter().map(|&j| qa[j]).collect();
            v.insert(2, 0.01);
            (
                t,
                JOINTS_TOPIC.to_string(),
                "sensor_msgs/msg/JointState",
                joint_msg(t, &names, &v),
            )
        })
        .collect()
}

/// How each camera's images go on the bag: every encoding the importer
/// reads is used by some camera.
fn form_of(cam: &str) -> Form {
    match cam {
        "stereo_left" | "stereo_right" => Form::Bayer,
        "thumb_tip" => Form::Png,
        "left_tip" => Form::Rgb,
        "right_tip" => Form::Bgr,
        _ => Form::Mono,
    }
}

/// Camera `cam`'s image file logged at `log_t`, its header stamped
/// `header_t`.
fn image_entry(cam: &str, log_t: f64, header_t: f64, file: &Path) -> Msg {
    let img = image::open(file).unwrap().to_luma8();
    let form = form_of(cam);
    (
        log_t,
        topic_of(cam),
        schema(form),
        image_msg(header_t, &img, form),
    )
}

/// The synthetic session as a bag; returns the number of images meant to
/// be dropped (moving arm, damaged PNG).
fn session_bag(rig: &Rig, set: &CaptureSet, path: &Path) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (stamps, q) = frame_stamps(set);
    let (start, end) = (stamps[0] - 1.0, stamps[stamps.len() - 1] + 1.0);
    let times = sample_times(start, end, 0.01, 1e-3, &mut rng);
    let mut msgs = joint_messages(rig, &times, |t| arm_at(t, &stamps, &q));
    for (k, f) in set.frames.iter().enumerate() {
        for (&c, p) in &f.images {
            let cam = &set.cameras[c].name;
            let t = stamps[k] + rng.random_range(-0.2e-3..0.2e-3);
            // The palm cameras' driver leaves the header stamp at zero: the
            // bag's log time stands in.
            let header_t = if cam.starts_with("palm") { 0.0 } else { t };
            msgs.push(image_entry(cam, t, header_t, p));
        }
    }
    // Two images while the arm moves, one damaged PNG.
    let blank = image::GrayImage::new(320, 200);
    for k in [2, 5] {
        let t = stamps[k] + 0.5;
        msgs.push((
            t,
            topic_of("thumb_pad"),
            schema(Form::Mono),
            image_msg(t, &blank, Form::Mono),
        ));
    }
    let mut bad = Cdr::new();
    bad.header(stamps[3] + 0.01)
        .string("png")
        .bytes(b"\x89PNG\r\n\x1a\nnot really");
    msgs.push((
        stamps[3] + 0.01,
        topic_of("thumb_tip"),
        schema(Form::Png),
        bad.0,
    ));
    write_bag(path, msgs);
    3
}

fn schema(form: Form) -> &'static str {
    if form == Form::Png {
        "sensor_msgs/msg/CompressedImage"
    } else {
        "sensor_msgs/msg/Image"
    }
}

/// `dir/map.yaml`: the joint-state topic and every camera of `set` on its
/// topic.
fn write_topic_map(dir: &Path, set: &CaptureSet) -> PathBuf {
    let map = dir.join("map.yaml");
    let mut yaml = format!("joints: {JOINTS_TOPIC}\ncameras:\n");
    for c in &set.cameras {
        yaml += &format!("  {}: {}\n", topic_of(&c.name), c.name);
    }
    std::fs::write(&map, yaml).unwrap();
    map
}

/// `tagan captures import BAG --map MAP --rig chiba-mvhand --out OUT
/// EXTRA..`, its stdout and how long it took (s); fails the test when the
/// import does.
fn import_bag(bag: &Path, map: &Path, out: &Path, extra: &[&str]) -> (String, f64) {
    let mut args = vec![
        "captures",
        "import",
        bag.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
        "--rig",
        "chiba-mvhand",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let start = Instant::now();
    let run = tagan(&args);
    let secs = start.elapsed().as_secs_f64();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    (String::from_utf8_lossy(&run.stdout).into_owned(), secs)
}

/// The rig calibrated from `set` with its detected corners.
fn calibrate(rig: &Rig, set: &CaptureSet, opts: &RigOptions) -> RigCalibration {
    let corners = tagan::pipeline::detect_capture_set(set, &DetectOptions::default());
    let data = RigData::from_capture(rig, set, &corners.detections).unwrap();
    calibrate_rig(rig, &data, opts).unwrap()
}

#[test]
fn a_bag_of_a_session_calibrates_like_its_manifest() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_session");
    let opts = SynthOptions {
        seed: 5,
        frames: 18,
        supersampling: 1,
        ..SynthOptions::default()
    };
    let s = synthesize(&rig, None, &dir.join("synth"), &opts).unwrap();
    let synth = CaptureSet::load(&s.manifest_path).unwrap();
    let bag = dir.join("session.mcap");
    let to_drop = session_bag(&rig, &synth, &bag);
    let map = write_topic_map(&dir, &synth);
    let out = dir.join("imported");
    let (stdout, secs) = import_bag(&bag, &map, &out, &[]);
    println!(
        "import in {secs:.2} s ({} bytes of bag):\n{stdout}",
        std::fs::metadata(&bag).unwrap().len()
    );
    assert_eq!(stdout.matches("  dropped ").count(), to_drop, "{stdout}");
    assert!(
        stdout.contains("rad/s") && stdout.contains("does not decode"),
        "{stdout}"
    );
    assert!(
        stdout.contains("/palm_left/image") && stdout.contains("log time"),
        "{stdout}"
    );
    assert!(stdout.contains("gripper_finger"), "{stdout}");

    let imported = CaptureSet::load(&out.join("captures.yaml")).unwrap();
    assert_eq!(imported.frames.len(), synth.frames.len());
    for (a, b) in imported.frames.iter().zip(&synth.frames) {
        let (qa, qb) = (a.joints_for_solving().unwrap(), b.joints.as_ref().unwrap());
        let dq = qa
            .iter()
            .zip(qb)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(dq < 1e-12, "joints off by {dq} rad");
        assert_eq!(a.images.len(), b.images.len());
    }
    let stereo = imported.camera_index("stereo_left").unwrap();
    assert!(imported.cameras[stereo].bayer.is_some());

    let truth = Bundle::load(&s.truth_path, &rig).unwrap();
    let t0 = Instant::now();
    let opts = RigOptions::default();
    let (ci, cs) = (
        calibrate(&rig, &imported, &opts),
        calibrate(&rig, &synth, &opts),
    );
    println!(
        "two calibrations in {:.1} s; rms {:.4} vs {:.4} px",
        t0.elapsed().as_secs_f64(),
        ci.rms_px,
        cs.rms_px
    );
    assert!((ci.rms_px - cs.rms_px).abs() <= 0.01 * cs.rms_px);
    for (a, b) in ci.cameras.iter().zip(&cs.cameras) {
        let (deg, m) = pose_distance(&a.parent_from_cam, &b.parent_from_cam);
        let t = truth.calibrated_camera(&rig, &a.name).unwrap();
        let (tdeg, tm) = pose_distance(&t.parent_from_cam, &a.parent_from_cam);
        let dp = a
            .model
            .param_slice()
            .iter()
            .zip(b.model.param_slice())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        println!(
            "  {:<13} import vs manifest {deg:.5} deg {:.5} mm, lens {dp:.2e}; vs truth {tdeg:.3} deg {:.3} mm",
            a.name,
            m * 1e3,
            tm * 1e3
        );
        assert_eq!(a.status, b.status, "{}", a.name);
        assert!(deg < 0.005 && m < 0.05e-3 && dp < 1e-3, "{}", a.name);
        assert!(tdeg < 1.0 && tm < 5e-3, "{} far from the truth", a.name);
    }
}

/// True camera time offsets of the moving session, ms (5-20 ms on five
/// cameras, a stereo one among them; the rest 0).
fn moving_offsets_ms() -> BTreeMap<String, f64> {
    [
        ("thumb_tip", 5.0),
        ("left_tip", 8.0),
        ("right_tip", 15.0),
        ("palm_left", 20.0),
        ("stereo_left", 12.0),
    ]
    .into_iter()
    .map(|(c, ms)| (c.to_string(), ms))
    .collect()
}

/// The recording at `t` (inside it) by cubic Hermite interpolation, the
/// tangents from the neighbouring samples: nearer the smooth motion the
/// session sampled than the chords between its samples.
fn smooth_at(traj: &JointTrajectory, t: f64) -> Vec<f64> {
    let (ts, qs) = (traj.times_s(), traj.positions());
    let n = ts.len();
    let i = ts.partition_point(|s| *s <= t).clamp(1, n - 1) - 1;
    let tangent = |k: usize, j: usize| {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        (qs[b][j] - qs[a][j]) / (ts[b] - ts[a])
    };
    let h = ts[i + 1] - ts[i];
    let s = (t - ts[i]) / h;
    let (s2, s3) = (s * s, s * s * s);
    (0..qs[i].len())
        .map(|j| {
            (2.0 * s3 - 3.0 * s2 + 1.0) * qs[i][j]
                + (s3 - 2.0 * s2 + s) * h * tangent(i, j)
                + (-2.0 * s3 + 3.0 * s2) * qs[i + 1][j]
                + (s3 - s2) * h * tangent(i + 1, j)
        })
        .collect()
}

/// A moving session as a bag: every image on its camera's topic, its
/// header stamped with the session's stamp for that camera (logged 2 ms
/// later); the joint states resampled from the session's recording at
/// 200 Hz, the sampling instants jittered by +-0.5 ms and each message
/// stamped with its instant.
fn moving_bag(rig: &Rig, set: &CaptureSet, path: &Path) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let traj = set.trajectory.as_ref().expect("a moving session");
    let (first, last) = traj.span_s();
    let times = sample_times(first, last, 0.005, 0.5e-3, &mut rng);
    let mut msgs = joint_messages(rig, &times, |t| smooth_at(traj, t));
    for f in &set.frames {
        for (&c, p) in &f.images {
            let t = f.image_time_s(c).expect("a stamped image");
            msgs.push(image_entry(&set.cameras[c].name, t + 2e-3, t, p));
        }
    }
    write_bag(path, msgs);
}

/// Each camera's image stamp per frame, by camera name.
fn stamps_by_name(set: &CaptureSet, f: &CaptureFrame) -> BTreeMap<String, f64> {
    f.images
        .keys()
        .map(|&c| (set.cameras[c].name.clone(), f.image_time_s(c).unwrap()))
        .collect()
}

/// The imported frames are the session's, with the same cameras, each
/// image keeping its own stamp and the frame stamped with its earliest;
/// returns how many images carry a stamp of their own.
fn assert_same_stamps(synth: &CaptureSet, imported: &CaptureSet) -> usize {
    let mut own_stamps = 0;
    assert_eq!(imported.frames.len(), synth.frames.len());
    for (k, (a, b)) in imported.frames.iter().zip(&synth.frames).enumerate() {
        let (ta, tb) = (stamps_by_name(imported, a), stamps_by_name(synth, b));
        assert_eq!(
            ta.keys().collect::<Vec<_>>(),
            tb.keys().collect::<Vec<_>>(),
            "frame {k}"
        );
        for (cam, t) in &ta {
            assert!(
                (t - tb[cam]).abs() < 1e-8,
                "frame {k} {cam}: {t} s vs {} s",
                tb[cam]
            );
        }
        let earliest = tb.values().copied().fold(f64::INFINITY, f64::min);
        let own = tb.values().filter(|t| (*t - earliest).abs() > 1e-6).count();
        assert!((a.time_s.unwrap() - earliest).abs() < 1e-8, "frame {k}");
        assert_eq!(
            a.image_times_s.len(),
            own,
            "frame {k}: {:?}",
            a.image_times_s
        );
        own_stamps += own;
    }
    own_stamps
}

/// The imported joint recording is the session's resampled: its stamps
/// the sampling instants (the bag's 200 Hz, not the session's 250 Hz),
/// each row the session's recording there, the joints by name in rig order.
/// Returns the worst difference, rad.
fn joints_difference(synth: &CaptureSet, imported: &CaptureSet) -> f64 {
    let (ta, tb) = (
        imported.trajectory.as_ref().unwrap(),
        synth.trajectory.as_ref().unwrap(),
    );
    assert_eq!(ta.names(), tb.names());
    let (first, last) = tb.span_s();
    let rate = (ta.times_s().len() - 1) as f64 / (last - first);
    assert!((rate - 200.0).abs() < 1.0, "{rate} Hz");
    let mut worst = 0.0f64;
    for (t, row) in ta.times_s().iter().zip(ta.positions()) {
        let q = smooth_at(tb, *t);
        for (x, y) in row.iter().zip(&q) {
            worst = worst.max((x - y).abs());
        }
    }
    worst
}

#[test]
fn a_bag_of_a_moving_arm_gives_back_the_camera_time_offsets() {
    let t_all = Instant::now();
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_moving");
    let want = moving_offsets_ms();
    let opts = SynthOptions {
        seed: 21,
        frames: 30,
        supersampling: 1,
        arm_speed_rad_s: 0.4,
        time_offsets_s: want.iter().map(|(c, ms)| (c.clone(), ms * 1e-3)).collect(),
        ..SynthOptions::default()
    };
    let s = synthesize(&rig, None, &dir.join("synth"), &opts).unwrap();
    let synth = CaptureSet::load(&s.manifest_path).unwrap();
    let bag = dir.join("moving.mcap");
    moving_bag(&rig, &synth, &bag);
    let map = write_topic_map(&dir, &synth);
    let out = dir.join("imported");
    // One exposure's stamps spread over 20 ms: a 30 ms window groups them.
    let extra = ["--max-speed", "inf", "--sync-ms", "30"];
    let (stdout, secs) = import_bag(&bag, &map, &out, &extra);
    println!("import in {secs:.2} s:\n{stdout}");
    assert!(
        stdout
            .lines()
            .any(|l| l.trim_start().starts_with("0 dropped")),
        "{stdout}"
    );
    let imported = CaptureSet::load(&out.join("captures.yaml")).unwrap();
    let own = assert_same_stamps(&synth, &imported);
    let multi = imported
        .frames
        .iter()
        .filter(|f| f.images.len() > 1)
        .count();
    println!("{own} images keep a stamp of their own; {multi} frames of several cameras");
    assert!(
        own >= multi / 2,
        "{own} own stamps in {multi} frames of several cameras"
    );
    let dq = joints_difference(&synth, &imported);
    println!("imported joints vs the session's recording: {dq:.2e} rad");
    // The header stamps are whole ns: 0.5 ns at a few rad/s.
    assert!(dq < 1e-8, "{dq} rad");

    let t0 = Instant::now();
    let ropts = RigOptions {
        time_offsets: true,
        ..RigOptions::default()
    };
    let cal = calibrate(&rig, &imported, &ropts);
    // The session's own manifest (joints at 250 Hz) for reference: what
    // the 200 Hz resampling of the joints costs.
    let cal_m = calibrate(&rig, &synth, &ropts);
    println!(
        "two detections + calibrations in {:.1} s, rms {:.4} px (manifest {:.4} px)",
        t0.elapsed().as_secs_f64(),
        cal.rms_px,
        cal_m.rms_px
    );
    let truth = Bundle::load(&s.truth_path, &rig).unwrap();
    println!("camera         true ms  solved ms  std ms  manifest ms  err deg   err mm");
    for ((r, rc), m) in cal.cameras.iter().zip(&rig.cameras).zip(&cal_m.cameras) {
        assert_eq!(r.name, rc.name);
        assert_eq!(r.status, CameraStatus::Ok, "{}: {:?}", r.name, r.notes);
        let true_ms = want.get(&r.name).copied().unwrap_or(0.0);
        let got = r.time_offset_s.expect("time offsets were asked for") * 1e3;
        let sd = r.time_offset_std_s.expect("the arm moves at every view") * 1e3;
        let t = truth.calibrated_camera(&rig, &r.name).unwrap();
        let manifest_ms = m.time_offset_s.unwrap() * 1e3;
        let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
        println!(
            "{:<13} {true_ms:>8.3} {got:>10.3} {sd:>7.3} {manifest_ms:>12.3} {deg:>8.4} {:>8.4}",
            r.name,
            m * 1e3
        );
        assert!(
            (got - true_ms).abs() < 0.5,
            "{}: {got} ms vs {true_ms} ms",
            r.name
        );
        if rc.kind == CameraKind::Hand {
            assert!(
                deg < 0.5 && m < 1.5e-3,
                "{}: {deg} deg {} mm",
                r.name,
                m * 1e3
            );
        }
    }
    assert!(
        cal.rms_px < 0.2 && cal_m.rms_px < 0.2,
        "rms {} / {}",
        cal.rms_px,
        cal_m.rms_px
    );
    println!("whole test {:.1} s", t_all.elapsed().as_secs_f64());
}

/// What is wrong with a small bag.
#[derive(Clone, Copy, PartialEq)]
enum Fault {
    None,
    MissingJoint,
    Backwards,
    Float,
    /// Joint state 3 has a position more than names.
    ExtraPosition,
    /// Joint state 0 stamped `sec = u32::MAX` (-1 s as the int32 it is).
    NegativeSec,
    /// Joint state 2 stamped 8 s + 1.02e9 ns (its true time, not a valid
    /// `Time`).
    BigNanosec,
    /// Joint states 7 and 100 and image 1 with a zero header stamp, the
    /// rest stamped.
    MixedStamps,
}

/// Joint state `i` of a small bag at `t`, with the fault's quirk.
fn small_joint_msg(fault: Fault, i: usize, t: f64, names: &[String], q: &[f64]) -> Vec<u8> {
    match (fault, i) {
        (Fault::ExtraPosition, 3) => joint_msg(t, names, &[q, &[0.5]].concat()),
        (Fault::NegativeSec, 0) => joint_msg_stamped(u32::MAX, 0, names, q),
        (Fault::BigNanosec, 2) => joint_msg_stamped(8, 1_020_000_000, names, q),
        (Fault::MixedStamps, 7 | 100) => joint_msg_stamped(0, 0, names, q),
        _ => joint_msg(t, names, q),
    }
}

/// Three still frames of `thumb_tip` (blank images) and joint states.
fn small_bag(rig: &Rig, path: &Path, fault: Fault) {
    let mut names: Vec<String> = rig.arm.joint_names().to_vec();
    if fault == Fault::MissingJoint {
        names[6] = "elbow".into();
    }
    let q = vec![0.1; names.len()];
    let mut msgs: Vec<(f64, String, &str, Vec<u8>)> = (0..400)
        .map(|i| {
            let mut t = 9.0 + i as f64 * 0.01;
            if fault == Fault::Backwards && i == 5 {
                t -= 0.02;
            }
            (
                t,
                JOINTS_TOPIC.into(),
                "sensor_msgs/msg/JointState",
                small_joint_msg(fault, i, t, &names, &q),
            )
        })
        .collect();
    let form = if fault == Fault::Float {
        Form::Float
    } else {
        Form::Mono
    };
    let blank = image::GrayImage::new(320, 200);
    for k in 0..3 {
        let t = 10.0 + k as f64;
        let header_t = if fault == Fault::MixedStamps && k == 1 {
            0.0
        } else {
            t
        };
        msgs.push((
            t,
            topic_of("thumb_tip"),
            "sensor_msgs/msg/Image",
            image_msg(header_t, &blank, form),
        ));
    }
    // Written in message order (the backwards stamp stays at index 5).
    let mut w = mcap::Writer::new(BufWriter::new(std::fs::File::create(path).unwrap())).unwrap();
    let js = w
        .add_schema("sensor_msgs/msg/JointState", "ros2msg", b"")
        .unwrap();
    let is = w
        .add_schema("sensor_msgs/msg/Image", "ros2msg", b"")
        .unwrap();
    let jc = w
        .add_channel(js, JOINTS_TOPIC, "cdr", &BTreeMap::new())
        .unwrap();
    let ic = w
        .add_channel(is, &topic_of("thumb_tip"), "cdr", &BTreeMap::new())
        .unwrap();
    for (k, (t, topic, _, data)) in msgs.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: if topic == JOINTS_TOPIC { jc } else { ic },
            sequence: k as u32,
            log_time: (t * 1e9) as u64,
            publish_time: (t * 1e9) as u64,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

fn import_small(bag: &Path, out: &Path, topic: &str, extra: &[&str]) -> Output {
    let map = format!("{topic}=thumb_tip");
    let mut args = vec![
        "captures",
        "import",
        bag.to_str().unwrap(),
        "--topic",
        &map,
        "--joints-topic",
        JOINTS_TOPIC,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    tagan(&args)
}

#[test]
fn bad_bags_are_refused_with_one_line_and_nothing_written() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_bad");
    let good = dir.join("good.mcap");
    small_bag(&rig, &good, Fault::None);
    let out = dir.join("ok");
    let run = import_small(&good, &out, &topic_of("thumb_tip"), &["--every", "2"]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("imported 2 frames") && stdout.contains("1 thinned"),
        "{stdout}"
    );
    assert_eq!(
        std::fs::read_dir(out.join("images/thumb_tip"))
            .unwrap()
            .count(),
        2
    );

    let cases = [
        (
            Fault::None,
            "/hand/missing",
            vec!["/hand/missing", "/thumb_tip/image", JOINTS_TOPIC],
        ),
        (Fault::MissingJoint, "", vec!["`j7`", "elbow"]),
        (
            Fault::Backwards,
            "",
            vec![JOINTS_TOPIC, "message 5", "backwards"],
        ),
        (Fault::Float, "", vec!["/thumb_tip/image", "32FC1"]),
    ];
    for (k, (fault, topic, words)) in cases.into_iter().enumerate() {
        let bag = dir.join(format!("bad{k}.mcap"));
        small_bag(&rig, &bag, fault);
        let out = dir.join(format!("out{k}"));
        let topic = if topic.is_empty() {
            topic_of("thumb_tip")
        } else {
            topic.to_string()
        };
        let run = import_small(&bag, &out, &topic, &[]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        println!("{stderr}");
        assert_eq!(run.status.code(), Some(1), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        for w in words {
            assert!(stderr.contains(w), "`{w}` not in {stderr}");
        }
        assert!(!out.exists(), "{} written", out.display());
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".import-"))
        .collect();
    assert!(left.is_empty(), "staging folders left: {left:?}");
}

#[test]
fn a_folder_of_stamped_images_imports_with_json_joint_states() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_folder");
    let opts = SynthOptions {
        seed: 9,
        frames: 8,
        supersampling: 1,
        ..SynthOptions::default()
    };
    let s = synthesize(&rig, None, &dir.join("synth"), &opts).unwrap();
    let synth = CaptureSet::load(&s.manifest_path).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let stamps: Vec<f64> = (0..synth.frames.len()).map(|k| 50.0 + k as f64).collect();
    let q: Vec<Vec<f64>> = synth
        .frames
        .iter()
        .map(|f| f.joints.clone().unwrap())
        .collect();
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    for (k, f) in synth.frames.iter().enumerate() {
        for (&c, p) in &f.images {
            let t = stamps[k] + rng.random_range(-0.2e-3..0.2e-3);
            let name = format!("{}_{t:.6}.png", synth.cameras[c].name);
            std::fs::copy(p, images.join(name)).unwrap();
        }
    }
    let names: Vec<String> = rig.arm.joint_names().iter().rev().cloned().collect();
    let dump: Vec<serde_json::Value> = (0..((stamps.len() + 1) * 100))
        .map(|i| {
            let t = stamps[0] - 0.5 + i as f64 * 0.01 + rng.random_range(-1e-3..1e-3);
            let qa: Vec<f64> = arm_at(t, &stamps, &q).into_iter().rev().collect();
            serde_json::json!({"time_s": t, "name": names, "position": qa})
        })
        .collect();
    let joints = dir.join("joints.json");
    std::fs::write(&joints, serde_json::to_string(&dump).unwrap()).unwrap();
    let out = dir.join("imported");
    let run = tagan(&[
        "captures",
        "import",
        "--images",
        images.to_str().unwrap(),
        "--joints",
        joints.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains(" 0 dropped"), "{stdout}");
    let imported = CaptureSet::load(&out.join("captures.yaml")).unwrap();
    assert_eq!(imported.frames.len(), synth.frames.len());
    for (a, b) in imported.frames.iter().zip(&synth.frames) {
        let (qa, qb) = (a.joints_for_solving().unwrap(), b.joints.as_ref().unwrap());
        assert!(qa.iter().zip(qb).all(|(x, y)| (x - y).abs() < 1e-12));
        assert_eq!(a.images.len(), b.images.len());
    }
    let c = imported.camera_index("stereo_right").unwrap();
    assert_eq!(
        imported.cameras[c].bayer,
        rig.camera("stereo_right").unwrap().bayer
    );
}

/// A 320x200 JPEG (thumb_tip's size) of a textured image: entropy-coded
/// data all the way down, so a cut-off half misses real content.
fn textured_jpeg() -> Vec<u8> {
    let img = image::GrayImage::from_fn(320, 200, |x, y| {
        image::Luma([(((x / 8 + y / 8) % 2) * 160 + (x + 2 * y) % 90) as u8])
    });
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
        .encode_image(&img)
        .unwrap();
    out
}

/// A still arm's joint states from 9 s to 13 s and `thumb_tip` images as
/// `CompressedImage` JPEG files at 10, 11, 12 s.
fn jpeg_bag(rig: &Rig, path: &Path, files: &[Vec<u8>]) {
    let names = rig.arm.joint_names().to_vec();
    let q = vec![0.1; names.len()];
    let times: Vec<f64> = (0..400).map(|i| 9.0 + i as f64 * 0.01).collect();
    let mut msgs = joint_messages_named(&times, &names, &q);
    for (k, file) in files.iter().enumerate() {
        let t = 10.0 + k as f64;
        let mut c = Cdr::new();
        c.header(t).string("jpeg").bytes(file);
        msgs.push((t, topic_of("thumb_tip"), schema(Form::Png), c.0));
    }
    write_bag(path, msgs);
}

/// Joint states of a still arm at `q`, stamped `times`.
fn joint_messages_named(times: &[f64], names: &[String], q: &[f64]) -> Vec<Msg> {
    times
        .iter()
        .map(|&t| {
            let data = joint_msg(t, names, q);
            (t, JOINTS_TOPIC.into(), "sensor_msgs/msg/JointState", data)
        })
        .collect()
}

#[test]
fn a_truncated_jpeg_is_dropped_and_named_not_padded_with_grey() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_truncated_jpeg");
    let jpg = textured_jpeg();
    let half = jpg[..jpg.len() / 2].to_vec();
    // The lenient decoder takes the half file as a whole picture.
    assert!(image::load_from_memory(&half).is_ok());
    let bag = dir.join("jpeg.mcap");
    jpeg_bag(&rig, &bag, &[jpg.clone(), half.clone(), jpg.clone()]);
    let out = dir.join("set");
    let run = import_small(&bag, &out, &topic_of("thumb_tip"), &[]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("imported 2 frames"), "{stdout}");
    assert!(stdout.contains(" 1 dropped"), "{stdout}");
    let line = stdout
        .lines()
        .find(|l| l.contains("dropped 11.0000 s"))
        .unwrap_or("");
    for w in [
        "/thumb_tip/image",
        "message 1",
        "jpg does not decode",
        "truncated",
    ] {
        assert!(line.contains(w), "`{w}` not in `{line}`");
    }

    // A folder import drops the same file, naming it.
    let images = dir.join("images");
    std::fs::create_dir_all(&images).unwrap();
    std::fs::write(images.join("thumb_tip_10.000.jpg"), &jpg).unwrap();
    std::fs::write(images.join("thumb_tip_11.000.jpg"), &half).unwrap();
    let names = rig.arm.joint_names();
    let mut csv = format!("time_s,{}\n", names.join(","));
    for i in 0..400 {
        csv += &format!(
            "{},{}\n",
            9.0 + i as f64 * 0.01,
            vec!["0.1"; names.len()].join(",")
        );
    }
    std::fs::write(dir.join("joints.csv"), csv).unwrap();
    let run = tagan(&[
        "captures",
        "import",
        "--images",
        images.to_str().unwrap(),
        "--joints",
        dir.join("joints.csv").to_str().unwrap(),
        "--out",
        dir.join("folder_set").to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("imported 1 frames") && stdout.contains(" 1 dropped"),
        "{stdout}"
    );
    assert!(
        stdout.contains("thumb_tip_11.000.jpg: jpg does not decode: truncated"),
        "{stdout}"
    );
}

#[test]
fn loading_refuses_truncated_images_naming_them_and_reads_whole_ones() {
    let dir = scratch("load_truncated");
    let jpg = textured_jpeg();
    let cut = dir.join("cut.jpg");
    std::fs::write(&cut, &jpg[..jpg.len() / 2]).unwrap();
    let e = tagan::capture::load_gray(&cut, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cut.jpg") && e.contains("truncated"), "{e}");
    // Cut inside the headers, or with its end marker missing only.
    for (name, bytes) in [
        ("head.jpg", &jpg[..300]),
        ("noend.jpg", &jpg[..jpg.len() - 2]),
    ] {
        std::fs::write(dir.join(name), bytes).unwrap();
        let e = tagan::capture::load_gray(&dir.join(name), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains("truncated"), "{e}");
    }
    // PNG: the decoder itself refuses a file cut short.
    let img = image::GrayImage::from_fn(64, 48, |x, y| image::Luma([(x * 3 + y * 5) as u8]));
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png).unwrap();
    let png = png.into_inner();
    std::fs::write(dir.join("cut.png"), &png[..png.len() * 2 / 3]).unwrap();
    let e = tagan::capture::load_gray(&dir.join("cut.png"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("cut.png"), "{e}");
    // Whole files load: the encoder's, and every real JPEG of the tests.
    std::fs::write(dir.join("whole.jpg"), &jpg).unwrap();
    assert_eq!(
        tagan::capture::load_gray(&dir.join("whole.jpg"), None)
            .unwrap()
            .dimensions(),
        (320, 200)
    );
    let real = common::root().join("tests/data/opencv_samples_stereo");
    for e in std::fs::read_dir(real).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "jpg") {
            tagan::capture::load_gray(&p, None).unwrap();
        }
    }
    // `tagan captures --decode` names the cut image and fails.
    let yaml = "board: {type: checkerboard, cols: 8, rows: 5, square_m: 0.02}\n\
                cameras: [c]\nframes:\n  - images: {c: whole.jpg}\n  - images: {c: cut.jpg}\n";
    std::fs::write(dir.join("captures.yaml"), yaml).unwrap();
    let run = tagan(&[
        "captures",
        dir.join("captures.yaml").to_str().unwrap(),
        "--decode",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("cut.jpg") && stderr.contains("truncated"),
        "{stderr}"
    );
    assert!(!stderr.contains("whole.jpg"), "{stderr}");
}

#[test]
fn topic_maps_that_contradict_themselves_are_refused() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_contradicting_maps");
    let bag = dir.join("two_topics.mcap");
    let names = rig.arm.joint_names().to_vec();
    let times: Vec<f64> = (0..500).map(|i| 9.0 + i as f64 * 0.01).collect();
    let mut msgs = joint_messages_named(&times, &names, &vec![0.1; names.len()]);
    // The same bag with a second image topic, both topics in it.
    for k in 0..2 {
        let t = 10.5 + k as f64;
        let mut c = Cdr::new();
        c.header(t).string("jpeg").bytes(&textured_jpeg());
        msgs.push((t, "/other/image".to_string(), schema(Form::Png), c.0));
    }
    let jpg = textured_jpeg();
    for k in 0..2 {
        let t = 10.0 + k as f64;
        let mut c = Cdr::new();
        c.header(t).string("jpeg").bytes(&jpg);
        msgs.push((t, topic_of("thumb_tip"), schema(Form::Png), c.0));
    }
    write_bag(&bag, msgs);
    let map = dir.join("map.yaml");
    std::fs::write(
        &map,
        format!("joints: {JOINTS_TOPIC}\ncameras:\n  /thumb_tip/image: thumb_tip\n"),
    )
    .unwrap();
    let dup = dir.join("dup.yaml");
    std::fs::write(
        &dup,
        format!("joints: {JOINTS_TOPIC}\ncameras:\n  /thumb_tip/image: thumb_tip\n  /thumb_tip/image: left_tip\n"),
    )
    .unwrap();
    let (b, m, d) = (
        bag.to_str().unwrap(),
        map.to_str().unwrap(),
        dup.to_str().unwrap(),
    );
    let cases: [(Vec<&str>, Vec<&str>); 4] = [
        // Two topics on one camera.
        (
            vec![
                "--topic",
                "/thumb_tip/image=thumb_tip",
                "--topic",
                "/other/image=thumb_tip",
                "--joints-topic",
                JOINTS_TOPIC,
            ],
            vec![
                "/thumb_tip/image",
                "/other/image",
                "both mapped to camera `thumb_tip`",
            ],
        ),
        // One topic mapped twice on the command line.
        (
            vec![
                "--topic",
                "/thumb_tip/image=thumb_tip",
                "--topic",
                "/thumb_tip/image=left_tip",
                "--joints-topic",
                JOINTS_TOPIC,
            ],
            vec![
                "--topic /thumb_tip/image=left_tip",
                "`thumb_tip`",
                "by --topic /thumb_tip/image=thumb_tip",
            ],
        ),
        // A --topic against the --map.
        (
            vec!["--map", m, "--topic", "/thumb_tip/image=left_tip"],
            vec!["--topic /thumb_tip/image=left_tip", "--map", "map.yaml"],
        ),
        // A map file naming a topic twice.
        (
            vec!["--map", d],
            vec![
                "dup.yaml",
                "line 4",
                "duplicate mapping key: /thumb_tip/image",
            ],
        ),
    ];
    for (k, (flags, words)) in cases.into_iter().enumerate() {
        let out = dir.join(format!("out{k}"));
        let mut args = vec!["captures", "import", b, "--out", out.to_str().unwrap()];
        args.extend(flags);
        let run = tagan(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        println!("{stderr}");
        assert_eq!(run.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        for w in words {
            assert!(stderr.contains(w), "`{w}` not in {stderr}");
        }
        assert!(!out.exists());
    }
}

#[test]
fn joint_state_quirks_are_refused_or_named() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_joint_quirks");
    let refused = [
        (
            Fault::ExtraPosition,
            vec!["`/joint_states` message 3", "8 positions for 7 names"],
        ),
        (
            Fault::NegativeSec,
            vec![
                "/joint_states message 0",
                "header.stamp.sec",
                "-1 s",
                "0xffffffff",
            ],
        ),
        (
            Fault::BigNanosec,
            vec![
                "/joint_states message 2",
                "header.stamp.nanosec",
                "1020000000",
            ],
        ),
    ];
    for (k, (fault, words)) in refused.into_iter().enumerate() {
        let bag = dir.join(format!("quirk{k}.mcap"));
        small_bag(&rig, &bag, fault);
        let out = dir.join(format!("out{k}"));
        let run = import_small(&bag, &out, &topic_of("thumb_tip"), &[]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        println!("{stderr}");
        assert_eq!(run.status.code(), Some(1), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        for w in words {
            assert!(stderr.contains(w), "`{w}` not in {stderr}");
        }
        assert!(!out.exists());
    }
    // Zero stamps among stamped ones: left out, not put on the log time.
    let bag = dir.join("mixed.mcap");
    small_bag(&rig, &bag, Fault::MixedStamps);
    let out = dir.join("mixed");
    let run = import_small(&bag, &out, &topic_of("thumb_tip"), &[]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("topic `/joint_states`: 2 of 400 messages have a zero header stamp among stamped ones (message 7, 100): left out"),
        "{stdout}"
    );
    assert!(
        stdout.contains("topic `/thumb_tip/image` message 1: a zero header stamp"),
        "{stdout}"
    );
    assert!(
        stdout.contains("imported 2 frames") && stdout.contains(" 1 dropped"),
        "{stdout}"
    );
    let set = CaptureSet::load(&out.join("captures.yaml")).unwrap();
    assert_eq!(set.trajectory.unwrap().times_s().len(), 398);
}

/// `n` JPEG images of `thumb_tip` 10 ms apart and the joint states: an
/// import of some seconds.
fn big_bag(rig: &Rig, path: &Path, n: usize) {
    let names = rig.arm.joint_names().to_vec();
    let q = vec![0.1; names.len()];
    let times: Vec<f64> = (0..n + 200).map(|i| 9.0 + i as f64 * 0.01).collect();
    let mut msgs = joint_messages_named(&times, &names, &q);
    let jpg = textured_jpeg();
    for k in 0..n {
        let t = 10.0 + k as f64 * 0.01;
        let mut c = Cdr::new();
        c.header(t).string("jpeg").bytes(&jpg);
        msgs.push((t, topic_of("thumb_tip"), schema(Form::Png), c.0));
    }
    write_bag(path, msgs);
}

/// Files in `dir` (0 if it is not there).
fn files_in(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| d.count())
}

/// The `.import-` folders in `dir`.
fn staging_folders(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".import-"))
        .collect()
}

/// A pid no process has (a child that ran and was reaped).
#[cfg(unix)]
fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

#[cfg(unix)]
#[test]
fn an_interrupted_import_removes_its_staging_folder_and_a_killed_ones_goes_next_run() {
    use std::process::{Command, Stdio};
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let dir = scratch("import_interrupted");
    let bag = dir.join("big.mcap");
    big_bag(&rig, &bag, 4000);
    let out = dir.join("set");
    let map = format!("{}=thumb_tip", topic_of("thumb_tip"));
    for (signal, code) in [
        (libc::SIGTERM, Some(143)),
        (libc::SIGINT, Some(130)),
        (libc::SIGKILL, None),
    ] {
        let child = Command::new(env!("CARGO_BIN_EXE_tagan"))
            .args(["captures", "import", bag.to_str().unwrap(), "--topic", &map])
            .args([
                "--joints-topic",
                JOINTS_TOPIC,
                "--out",
                out.to_str().unwrap(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let staging = dir.join(format!(".set.import-{}", child.id()));
        let start = Instant::now();
        while files_in(&staging.join("images/thumb_tip")) < 20 {
            assert!(start.elapsed().as_secs() < 60, "the import wrote no images");
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        let written = files_in(&staging.join("images/thumb_tip"));
        // SAFETY: a signal to our own child process.
        assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
        let run = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        println!(
            "signal {signal} after {written} images: {:?} {stderr}",
            run.status
        );
        assert!(!run.status.success());
        assert!(!out.exists(), "a set was written");
        match code {
            Some(code) => {
                assert_eq!(run.status.code(), Some(code), "{stderr}");
                assert!(!staging.exists(), "{} left", staging.display());
                assert!(
                    stderr.contains("interrupted") && stderr.contains(".set.import-"),
                    "{stderr}"
                );
            }
            // Nothing cleans up after SIGKILL: the next run must.
            None => assert!(staging.exists()),
        }
    }
    assert_eq!(staging_folders(&dir).len(), 1);
    // A killed run's folder is removed and named by the next import of the
    // same name; another live process's is left alone.
    let live = dir.join(format!(
        ".set.import-{}",
        std::os::unix::process::parent_id()
    ));
    std::fs::create_dir_all(&live).unwrap();
    let good = dir.join("good.mcap");
    small_bag(&rig, &good, Fault::None);
    let run = import_small(&good, &out, &topic_of("thumb_tip"), &[]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("note: removed") && stdout.contains("an import that was killed"),
        "{stdout}"
    );
    assert_eq!(
        staging_folders(&dir),
        vec![live.file_name().unwrap().to_string_lossy().into_owned()]
    );
    std::fs::remove_dir(&live).unwrap();
}

#[cfg(unix)]
#[test]
fn a_folder_write_removes_the_temporary_folder_a_killed_process_left() {
    let dir = scratch("stale_tmp");
    let out = dir.join("report");
    let stale = dir.join(format!(".report.tmp-{}", dead_pid()));
    std::fs::create_dir_all(stale.join("figures")).unwrap();
    std::fs::write(stale.join("figures/a.png"), b"half").unwrap();
    let live = dir.join(format!(
        ".report.tmp-{}",
        std::os::unix::process::parent_id()
    ));
    std::fs::create_dir_all(&live).unwrap();
    tagan::fsutil::write_dir_atomic(&out, false, |d| std::fs::write(d.join("index.html"), b"ok"))
        .unwrap();
    assert!(!stale.exists(), "{} left", stale.display());
    assert!(live.exists() && out.join("index.html").exists());
}
