//! Camera time offsets on a moving arm: a synthetic session whose arm
//! passes through every pose at speed, each camera stamping its images
//! with its own true offset, calibrated with and without solving the
//! offsets, against the static session of the same seed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tagan::bundle::{Bundle, CameraStatus};
use tagan::calibrate::rig_solve::{RigCalibration, RigData, RigOptions, calibrate_rig};
use tagan::capture::CaptureSet;
use tagan::geometry::pose_distance;
use tagan::rig::{CameraKind, Rig};
use tagan::synth::{SynthOptions, synthesize, true_corners};

fn rig() -> Rig {
    tagan_runtime::testdata::rig("chiba-mvhand")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// True offsets (ms) per camera: 5-20 ms on six cameras, one negative,
/// the rest 0.
fn offsets_ms() -> BTreeMap<String, f64> {
    [
        ("thumb_tip", 5.0),
        ("left_tip", 10.0),
        ("right_tip", 15.0),
        ("palm_left", 20.0),
        ("palm_right", -8.0),
        ("stereo_left", 12.0),
    ]
    .into_iter()
    .map(|(c, ms)| (c.to_string(), ms))
    .collect()
}

/// A capture set (cheap images: the corners come from truth, 0.1 px noise)
/// and its data.
fn session(rig: &Rig, name: &str, speed: f64) -> (Bundle, CaptureSet, RigData) {
    let out = scratch(name);
    let opts = SynthOptions {
        seed: 21,
        frames: 36,
        supersampling: 1,
        arm_speed_rad_s: speed,
        time_offsets_s: if speed > 0.0 {
            offsets_ms()
                .into_iter()
                .map(|(c, ms)| (c, ms * 1e-3))
                .collect()
        } else {
            BTreeMap::new()
        },
        ..SynthOptions::default()
    };
    let s = synthesize(rig, None, &out, &opts).unwrap();
    let truth = Bundle::load(&s.truth_path, rig).unwrap();
    let set = CaptureSet::load(&s.manifest_path).unwrap();
    let det = true_corners(rig, &truth, &set, 0.1, 5).unwrap();
    let data = RigData::from_capture(rig, &set, &det).unwrap();
    (truth, set, data)
}

/// A 4-frame hand-camera session on a moving arm, in `scratch(name)`.
fn short_moving_session(rig: &Rig, name: &str, seed: u64) -> (PathBuf, tagan::synth::SynthSummary) {
    let out = scratch(name);
    let opts = SynthOptions {
        seed,
        frames: 4,
        supersampling: 1,
        stereo_fraction: 0.0,
        arm_speed_rad_s: 0.3,
        ..SynthOptions::default()
    };
    let s = synthesize(rig, None, &out, &opts).unwrap();
    (out, s)
}

/// Worst hand-camera pose error (deg, mm) against the truth.
fn hand_errors(rig: &Rig, truth: &Bundle, cal: &RigCalibration) -> (f64, f64) {
    let (mut deg, mut mm) = (0.0f64, 0.0f64);
    for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
        if rc.kind != CameraKind::Hand {
            continue;
        }
        assert_eq!(r.status, CameraStatus::Ok, "{}: {:?}", rc.name, r.notes);
        let t = truth.calibrated_camera(rig, &rc.name).unwrap();
        let (d, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
        deg = deg.max(d);
        mm = mm.max(m * 1e3);
    }
    (deg, mm)
}

fn solve(rig: &Rig, data: &RigData, time_offsets: bool) -> (RigCalibration, f64) {
    let t0 = Instant::now();
    let opts = RigOptions {
        time_offsets,
        ..RigOptions::default()
    };
    let cal = calibrate_rig(rig, data, &opts).unwrap();
    (cal, t0.elapsed().as_secs_f64())
}

#[test]
fn moving_arm_offsets_are_recovered_and_the_poses_match_the_static_session() {
    let rig = rig();
    let (truth_s, _, static_data) = session(&rig, "timeoff_static", 0.0);
    let (truth, set, data) = session(&rig, "timeoff_moving", 0.4);
    assert!(set.trajectory.is_some() && data.timing.is_some());
    assert!(static_data.timing.is_none());
    // Same instance and poses: the static session is the reference.
    assert_eq!(truth.cameras[0].lens, truth_s.cameras[0].lens);

    let (cal_s, secs_s) = solve(&rig, &static_data, false);
    let (cal, secs) = solve(&rig, &data, true);
    let (cal_n, secs_n) = solve(&rig, &data, false);
    let err_s = hand_errors(&rig, &truth_s, &cal_s);
    let err = hand_errors(&rig, &truth, &cal);
    let err_n = hand_errors(&rig, &truth, &cal_n);

    println!("camera         true ms  solved ms  std ms");
    let want = offsets_ms();
    for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
        let true_ms = want.get(&rc.name).copied().unwrap_or(0.0);
        let got = r.time_offset_s.expect("time offsets were asked for") * 1e3;
        let sd = r
            .time_offset_std_s
            .expect("a moving camera's offset is solved")
            * 1e3;
        let t = truth.cameras.iter().find(|c| c.name == rc.name).unwrap();
        assert_eq!(t.time_offset_s.map(|v| v * 1e3), Some(true_ms));
        println!("{:<13} {true_ms:>8.3} {got:>10.3} {sd:>7.3}", rc.name);
        assert!(
            (got - true_ms).abs() < 0.5,
            "{}: {got} ms vs {true_ms} ms",
            rc.name
        );
    }
    println!(
        "worst hand-camera error: static {:.4} deg {:.3} mm ({secs_s:.1} s); moving with offsets {:.4} deg {:.3} mm ({secs:.1} s); without {:.4} deg {:.3} mm ({secs_n:.1} s); rms {:.3} / {:.3} / {:.3} px",
        err_s.0, err_s.1, err.0, err.1, err_n.0, err_n.1, cal_s.rms_px, cal.rms_px, cal_n.rms_px
    );
    assert!(err.0 < 0.5 && err.1 < 1.5, "moving: {err:?}");
    assert!(
        err.0 <= err_s.0 * 1.5 + 0.01 && err.1 <= err_s.1 * 1.5 + 0.05,
        "moving {err:?} vs static {err_s:?}"
    );
    // Without the offsets the moving session is clearly worse: the
    // residuals and the poses.
    assert!(
        cal_n.rms_px > 3.0 * cal.rms_px,
        "rms {} vs {}",
        cal_n.rms_px,
        cal.rms_px
    );
    assert!(
        err_n.0 > 2.0 * err.0 || err_n.1 > 2.0 * err.1,
        "without offsets {err_n:?} vs with {err:?}"
    );
    assert!(cal.rms_px < 0.2, "rms {}", cal.rms_px);

    // The bundle carries the offsets and reads back.
    let bundle = cal.to_bundle(&rig, "synthetic", "kinematic bundle adjustment");
    let path = scratch("timeoff_bundle").with_extension("yaml");
    bundle.write(&path).unwrap();
    let back = Bundle::load(&path, &rig).unwrap();
    let c = back.cameras.iter().find(|c| c.name == "palm_left").unwrap();
    assert!((c.time_offset_s.unwrap() - 0.020).abs() < 5e-4);
    assert!(
        c.uncertainty
            .as_ref()
            .is_some_and(|u| u.time_offset_s.is_some())
    );
}

#[test]
fn a_trajectory_without_a_rig_joint_is_refused_naming_it() {
    let rig = rig();
    let (out, s) = short_moving_session(&rig, "timeoff_names", 22);
    let truth = Bundle::load(&s.truth_path, &rig).unwrap();
    // Rename the first joint's column.
    let csv = out.join("joints.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let joint = rig.arm.joint_names()[0].clone();
    let renamed = text.replacen(&format!(",{joint},"), ",mystery_joint,", 1);
    assert_ne!(renamed, text);
    std::fs::write(&csv, renamed).unwrap();
    let set = CaptureSet::load(&s.manifest_path).unwrap();
    let det = true_corners(&rig, &truth, &set, 0.1, 1).unwrap();
    let e = RigData::from_capture(&rig, &set, &det)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("`{joint}`")) && e.contains("joints.csv"),
        "{e}"
    );
}

/// A trajectory whose columns are in another order than the rig's joints
/// (a JointState dump, say) loads to the same joints: matched by name.
#[test]
fn trajectory_columns_are_matched_to_the_rig_by_name() {
    let rig = rig();
    let (out, s) = short_moving_session(&rig, "timeoff_order", 23);
    let before = CaptureSet::load(&s.manifest_path).unwrap();
    let csv = out.join("joints.csv");
    let traj = tagan::capture::trajectory::JointTrajectory::read(&csv).unwrap();
    let mut names = traj.names().to_vec();
    names.reverse();
    std::fs::write(&csv, traj.select(&names).unwrap().to_csv()).unwrap();
    let after = CaptureSet::load(&s.manifest_path).unwrap();
    assert_eq!(
        after.trajectory.as_ref().unwrap().names(),
        rig.arm.joint_names()
    );
    for (a, b) in before.frames.iter().zip(&after.frames) {
        let (qa, qb) = (
            a.joints_measured.as_ref().unwrap(),
            b.joints_measured.as_ref().unwrap(),
        );
        assert!(
            qa.iter().zip(qb).all(|(x, y)| (x - y).abs() < 1e-12),
            "{qa:?} vs {qb:?}"
        );
    }
}
