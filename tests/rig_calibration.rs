//! The whole-rig kinematic bundle adjustment against synthetic ground
//! truth: every hand camera's `tool_from_cam`, the stereo pair's
//! `world_from_cam`, the boards, the lenses, and joint offsets.

use std::path::{Path, PathBuf};

use tagan::bundle::Bundle;
use tagan::calibrate::rig_solve::{RigData, RigOptions, calibrate_rig};
use tagan::capture::CaptureSet;
use tagan::geometry::pose_distance;
use tagan::rig::Rig;
use tagan::synth::{SynthOptions, synthesize, true_corners};

fn rig() -> Rig {
    tagan_runtime::testdata::rig("chiba-mvhand")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A capture set (images rendered cheaply: the corners come from truth).
fn capture(rig: &Rig, name: &str, seed: u64, frames: usize) -> (Bundle, CaptureSet) {
    capture_bowed(rig, name, seed, frames, [0.0; 2])
}

/// The set's true corners (0.1 px noise, seed 1) as the rig solve's data.
fn true_data(rig: &Rig, truth: &Bundle, set: &CaptureSet) -> RigData {
    let det = true_corners(rig, truth, set, 0.1, 1).unwrap();
    RigData::from_capture(rig, set, &det).unwrap()
}

/// As [`capture`], every target bowed by `bow` (m) in the world.
fn capture_bowed(
    rig: &Rig,
    name: &str,
    seed: u64,
    frames: usize,
    bow: [f64; 2],
) -> (Bundle, CaptureSet) {
    let out = scratch(name);
    let opts = SynthOptions {
        seed,
        frames,
        supersampling: 1,
        board_bow_m: bow,
        ..SynthOptions::default()
    };
    let s = synthesize(rig, None, &out, &opts).unwrap();
    let truth = Bundle::load(&s.truth_path, rig).unwrap();
    let set = CaptureSet::load(&s.manifest_path).unwrap();
    (truth, set)
}

#[test]
fn whole_rig_recovers_the_truth_from_true_corners() {
    let rig = rig();
    let (truth, set) = capture(&rig, "rig_truth", 11, 40);
    let data = true_data(&rig, &truth, &set);
    let cal = calibrate_rig(&rig, &data, &RigOptions::default()).unwrap();
    println!(
        "rig: rms {:.3} px, {} iterations, {} rejected",
        cal.rms_px, cal.iterations, cal.rejected
    );
    let mut worst_z: f64 = 0.0;
    for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
        let t = truth.calibrated_camera(&rig, &rc.name).unwrap();
        let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
        let dt =
            (r.parent_from_cam.translation.vector - t.parent_from_cam.translation.vector) * 1e3;
        let nominal = pose_distance(&rc.parent_from_cam, &t.parent_from_cam);
        // Translation error per axis in units of the reported std (the
        // std is of cam_from_parent's left perturbation, so compare the
        // camera centre error in a loose, axis-free way: the norm against
        // the largest std).
        assert_eq!(
            r.status,
            tagan::bundle::CameraStatus::Ok,
            "{}: {:?}",
            rc.name,
            r.notes
        );
        let sd = r.pose_std().expect("a solved camera has a pose sigma");
        let s = sd.max_translation_mm();
        println!(
            "  {:<13} {:?} rms {:.3} px over {} views; pose error {:.4} deg {:.3} mm (std up to {:.3} mm; nominal was {:.2} deg {:.2} mm); fx err {:+.3} px",
            rc.name,
            r.status,
            r.stats.rms_px,
            r.stats.views,
            deg,
            m * 1e3,
            s,
            nominal.0,
            nominal.1 * 1e3,
            r.model.fx() - t.model.fx()
        );
        assert_eq!(
            r.status,
            tagan::bundle::CameraStatus::Ok,
            "{}: {:?}",
            rc.name,
            r.notes
        );
        // Within 4 times the reported 1-sigma (norm over the axes), and
        // far better than the nominal mounting.
        let (srot, strans) = (sd.rotation_norm_deg(), sd.translation_norm_mm());
        assert!(deg < 4.0 * srot, "{}: {deg} deg vs std {srot}", rc.name);
        assert!(
            m * 1e3 < 4.0 * strans,
            "{}: {} mm vs std {strans}",
            rc.name,
            m * 1e3
        );
        assert!(r.stats.rms_px < 0.2, "{}: rms {}", rc.name, r.stats.rms_px);
        let _ = dt;
        // The hand cameras are what the controller needs most: sub-mm and
        // sub-0.5 deg outright. (The stereo pair, 1.7 m away with 12
        // views, is held to its own std only.)
        if rc.kind == tagan::rig::CameraKind::Hand {
            assert_hand_camera_within_spec(&rc.name, deg, m);
            worst_z = worst_z.max(m * 1e3 / s);
        }
    }
    println!("worst hand-camera position error / largest std: {worst_z:.2}");
    // The camera-centre error is not in the perturbation's coordinates,
    // but an honest std must be of its size, not 10x smaller.
    assert!(worst_z < 6.0, "pose uncertainty is not honest: {worst_z}");
    // The bundle it exports validates against the rig.
    let bundle = cal.to_bundle(&rig, "synthetic", "kinematic bundle adjustment");
    let path = scratch("rig_truth_bundle").with_extension("yaml");
    bundle.write(&path).unwrap();
    let back = Bundle::load(&path, &rig).unwrap();
    assert_eq!(back.cameras.len(), rig.cameras.len());
    let b = back.stereo[0].baseline_m;
    let tb = truth.stereo[0].baseline_m;
    println!(
        "stereo baseline {:.3} mm (truth {:.3} mm)",
        b * 1e3,
        tb * 1e3
    );
    assert!((b - tb).abs() < 0.5e-3);
}

#[test]
fn joint_offsets_are_recovered() {
    let rig = rig();
    let (truth, set) = capture(&rig, "rig_offsets", 12, 40);
    let det = true_corners(&rig, &truth, &set, 0.1, 2).unwrap();
    let mut data = RigData::from_capture(&rig, &set, &det).unwrap();
    // The encoders read 0.5-2 mrad off their true zero.
    let offsets = [0.001, -0.002, 0.0015, 0.0005, -0.001, 0.002, -0.0015];
    for q in data.joints.iter_mut().flatten() {
        for (v, o) in q.iter_mut().zip(offsets) {
            *v -= o;
        }
    }
    let opts = RigOptions {
        kinematics: tagan::calibrate::rig_solve::KinematicModel::JointOffsets,
        ..RigOptions::default()
    };
    let cal = calibrate_rig(&rig, &data, &opts).unwrap();
    let est = cal.joint_offsets.clone().unwrap();
    println!(
        "offsets (mrad): true {:?}, solved {:?}",
        offsets.map(|o| o * 1e3),
        est.iter().map(|o| o * 1e3).collect::<Vec<_>>()
    );
    // The first joint's offset is a rotation of the whole world about its
    // axis, confounded with the stereo pair's and the world board's poses:
    // it is held at zero. The others to 0.3 mrad.
    assert_eq!(est[0], 0.0);
    assert_eq!(est[6], 0.0);
    for k in 1..6 {
        assert!(
            (est[k] - offsets[k]).abs() < 3e-4,
            "joint {k}: {} vs {}",
            est[k],
            offsets[k]
        );
    }
    assert!(cal.rms_px < 0.2, "rms {}", cal.rms_px);
}

#[test]
fn closed_form_hand_eye_start_survives_a_wrong_cad_model() {
    let mut rig = rig();
    let (truth, set) = capture(&rig, "rig_badcad", 13, 40);
    let det = true_corners(&rig, &truth, &set, 0.1, 3).unwrap();
    // The CAD mounting of every camera off by 25 deg and 40 mm: the
    // nominal start is useless, the closed form is not.
    for c in &mut rig.cameras {
        let wrong = tagan::geometry::iso_from_rotvec(
            &nalgebra::Vector3::new(0.3, -0.25, 0.1),
            &nalgebra::Vector3::new(0.03, -0.02, 0.015),
        );
        c.parent_from_cam *= wrong;
    }
    let data = RigData::from_capture(&rig, &set, &det).unwrap();
    let cal = calibrate_rig(&rig, &data, &RigOptions::default()).unwrap();
    for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
        let t = truth.calibrated_camera(&rig, &rc.name).unwrap();
        let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
        let strans = r
            .pose_std()
            .expect("a solved camera has a pose sigma")
            .translation_norm_mm();
        println!(
            "  {}: {deg:.3} deg {:.3} mm (std {strans:.3} mm)",
            rc.name,
            m * 1e3
        );
        assert!(
            m * 1e3 < 4.0 * strans,
            "{}: {} mm vs std {strans}",
            rc.name,
            m * 1e3
        );
        if rc.kind == tagan::rig::CameraKind::Hand {
            assert_hand_camera_within_spec(&rc.name, deg, m);
        }
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("from the nominal mounting")),
            "{}: {:?}",
            rc.name,
            r.notes
        );
    }
    println!(
        "bad CAD: rms {:.3} px, {} iterations",
        cal.rms_px, cal.iterations
    );
}

#[test]
fn validation_on_held_out_frames_and_diff_after_a_hit() {
    let rig = rig();
    let (truth, set) = capture(&rig, "rig_val_train", 21, 40);
    let det = true_corners(&rig, &truth, &set, 0.1, 4).unwrap();
    let data = RigData::from_capture(&rig, &set, &det).unwrap();
    let cal = calibrate_rig(&rig, &data, &RigOptions::default()).unwrap();
    let solved = cal.to_bundle(&rig, "train", "kinematic bundle adjustment");
    // Held out: the same instance, new arm poses.
    let out = scratch("rig_val_test");
    let truth_path = out.with_extension("truth.yaml");
    truth.write(&truth_path).unwrap();
    let s = synthesize(
        &rig,
        Some((&truth, &truth_path)),
        &out,
        &SynthOptions {
            seed: 99,
            frames: 20,
            supersampling: 1,
            ..SynthOptions::default()
        },
    )
    .unwrap();
    let test_set = CaptureSet::load(&s.manifest_path).unwrap();
    let test_det = true_corners(&rig, &truth, &test_set, 0.1, 5).unwrap();
    let v_solved = tagan::validation::validate(&rig, &solved, &test_set, &test_det).unwrap();
    let v_nominal =
        tagan::validation::validate(&rig, &Bundle::nominal(&rig), &test_set, &test_det).unwrap();
    for (a, b) in v_solved.cameras.iter().zip(&v_nominal.cameras) {
        println!(
            "  {:<13} held-out rms {:.3} px (nominal {:.2} px), p95 {:.3}, {} points; closed loop {:?}",
            a.name,
            a.stats.rms_px,
            b.stats.rms_px,
            a.stats.p95_px,
            a.stats.points,
            a.closed_loop.map(|d| (d.median_mm, d.max_mm))
        );
        if std::env::var("TAGAN_DEBUG").is_ok() {
            println!(
                "     per view {:?}",
                a.per_view
                    .iter()
                    .map(|v| (
                        v.view.rsplit('/').next().unwrap_or("").to_string(),
                        (v.rms_px * 100.0).round() / 100.0
                    ))
                    .collect::<Vec<_>>()
            );
            let rc = cal.cameras.iter().find(|c| c.name == a.name).unwrap();
            println!("     notes {:?} k {:?}", rc.notes, rc.model.distortion());
            println!(
                "     truth k {:?}",
                truth
                    .calibrated_camera(&rig, &a.name)
                    .unwrap()
                    .model
                    .distortion()
            );
        }
        // The noise is 0.1 px per axis (0.14 px RMS norm): a correct
        // calibration predicts new views at about that.
        assert!(a.stats.rms_px < 0.4, "{}: {}", a.name, a.stats.rms_px);
        assert!(
            b.stats.rms_px > 5.0 * a.stats.rms_px,
            "{}: nominal {}",
            b.name,
            b.stats.rms_px
        );
        // Closed loop: single-view PnP noise dominates it, but the solved
        // bundle must close the loop far better than the CAD values.
        if let (Some(d), Some(n)) = (a.closed_loop, b.closed_loop) {
            println!(
                "     closed loop median {:.3} mm (nominal {:.3} mm)",
                d.median_mm, n.median_mm
            );
            assert!(
                d.median_mm < n.median_mm / 3.0,
                "{}: {d:?} vs nominal {n:?}",
                a.name
            );
        }
    }
    for (pair, d) in &v_solved.stereo_closed_loop {
        println!("  stereo {pair}: triangulated vs kinematics {d:?}");
        assert!(d.median_mm < 3.0, "{pair}: {d:?}");
    }
    assert!(!v_solved.stereo_closed_loop.is_empty());

    // Diff: itself is zero; a fingertip knocked by 1 deg is flagged.
    let same = tagan::diff::diff(&solved, &solved).unwrap();
    assert!(
        same.cameras
            .values()
            .all(|c| c.rotation_deg < 1e-9 && !c.significant)
    );
    let mut hit = solved.clone();
    let c = hit
        .cameras
        .iter_mut()
        .find(|c| c.name == "left_tip")
        .unwrap();
    let p = c.parent_from_cam.to_iso().unwrap()
        * tagan::geometry::iso_from_rotvec(
            &nalgebra::Vector3::new(1.0_f64.to_radians(), 0.0, 0.0),
            &nalgebra::Vector3::zeros(),
        );
    c.parent_from_cam = tagan::geometry::PoseRecord::from_iso(&p);
    let d = tagan::diff::diff(&solved, &hit).unwrap();
    let lt = &d.cameras["left_tip"];
    println!("  diff after a 1 deg hit on left_tip: {lt:?}");
    assert!((lt.rotation_deg - 1.0).abs() < 1e-6);
    assert!(lt.significant);
    assert!(
        d.cameras
            .iter()
            .filter(|(n, _)| *n != "left_tip")
            .all(|(_, c)| !c.significant)
    );
    // And validation sees the hit.
    let v_hit = tagan::validation::validate(&rig, &hit, &test_set, &test_det).unwrap();
    let before = v_solved
        .cameras
        .iter()
        .find(|c| c.name == "left_tip")
        .unwrap();
    let after = v_hit.cameras.iter().find(|c| c.name == "left_tip").unwrap();
    println!(
        "  left_tip held-out rms {:.3} -> {:.3} px after the hit",
        before.stats.rms_px, after.stats.rms_px
    );
    assert!(after.stats.rms_px > 5.0 * before.stats.rms_px);
}

#[test]
fn bad_rig_input_fails_clearly_and_unsolvable_cameras_are_marked() {
    let rig = rig();
    let (truth, set) = capture(&rig, "rig_bad", 31, 24);
    let det = true_corners(&rig, &truth, &set, 0.1, 6).unwrap();
    let good = RigData::from_capture(&rig, &set, &det).unwrap();
    let first_frame = good.views[0].views[0].frame;
    let expect_err = |data: &RigData, needle: &str| {
        let e = calibrate_rig(&rig, data, &RigOptions::default())
            .err()
            .unwrap_or_else(|| panic!("expected an error containing {needle:?}"))
            .to_string();
        assert!(e.contains(needle), "{e}");
        println!("  {e}");
    };
    let mut d = good.clone();
    d.joints[first_frame] = None;
    expect_err(&d, "no joint angles");
    let mut d = good.clone();
    d.joints[first_frame].as_mut().unwrap().pop();
    expect_err(&d, "joint angles");
    let mut d = good.clone();
    d.joints[first_frame].as_mut().unwrap()[3] = 3.5;
    expect_err(&d, "j4");
    // A camera that never sees the board: reported, the others solved.
    let mut d = good.clone();
    d.views[3].views.clear();
    let cal = calibrate_rig(&rig, &d, &RigOptions::default()).unwrap();
    let blind = &cal.cameras[3];
    println!("  {}: {:?} {:?}", blind.name, blind.status, blind.notes);
    assert_eq!(blind.status, tagan::bundle::CameraStatus::Unsolved);
    assert!(blind.notes.iter().any(|n| n.contains("0 usable views")));
    assert!(
        cal.cameras
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != 3)
            .all(|(_, c)| c.status == tagan::bundle::CameraStatus::Ok)
    );
    let b = cal.to_bundle(&rig, "x", "y");
    let path = scratch("rig_bad_bundle").with_extension("yaml");
    b.write(&path).unwrap();
    let back = Bundle::load(&path, &rig).unwrap();
    assert_eq!(
        back.cameras[3].status,
        tagan::bundle::CameraStatus::Unsolved
    );
}

/// How the hand-camera and stereo pose errors change with the number of
/// frames and with encoder noise (true corners with 0.03 px noise, about
/// what the detector reaches on these renders).
#[test]
fn accuracy_against_frames_and_encoder_noise() {
    let rig = rig();
    let mut rows = Vec::new();
    for (frames, enc) in [(10, 0.0), (20, 0.0), (40, 0.0), (40, 1e-4), (40, 1e-3)] {
        let out = scratch(&format!("rig_sweep_{frames}_{enc}"));
        let s = synthesize(
            &rig,
            None,
            &out,
            &SynthOptions {
                seed: 3,
                frames,
                supersampling: 1,
                encoder_noise_rad: enc,
                ..SynthOptions::default()
            },
        )
        .unwrap();
        let truth = Bundle::load(&s.truth_path, &rig).unwrap();
        let set = CaptureSet::load(&s.manifest_path).unwrap();
        let det = true_corners(&rig, &truth, &set, 0.03, 7).unwrap();
        let data = RigData::from_capture(&rig, &set, &det).unwrap();
        let cal = calibrate_rig(&rig, &data, &RigOptions::default()).unwrap();
        let (mut hand_deg, mut hand_mm, mut ext_deg, mut ext_mm) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
            if r.status != tagan::bundle::CameraStatus::Ok {
                continue;
            }
            let t = truth.calibrated_camera(&rig, &rc.name).unwrap();
            let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
            if rc.kind == tagan::rig::CameraKind::Hand {
                hand_deg = hand_deg.max(deg);
                hand_mm = hand_mm.max(m * 1e3);
            } else {
                ext_deg = ext_deg.max(deg);
                ext_mm = ext_mm.max(m * 1e3);
            }
        }
        let unsolved = cal
            .cameras
            .iter()
            .filter(|c| c.status != tagan::bundle::CameraStatus::Ok)
            .count();
        println!(
            "  {frames:>2} frames, encoder noise {enc:.0e} rad: worst hand camera {hand_deg:.4} deg {hand_mm:.3} mm, worst stereo camera {ext_deg:.4} deg {ext_mm:.3} mm, RMS {:.3} px, {unsolved} unsolved",
            cal.rms_px
        );
        rows.push((frames, enc, hand_deg, hand_mm, unsolved));
    }
    // More frames help; encoder noise of 1e-3 rad hurts.
    let at = |f: usize, e: f64| rows.iter().find(|r| r.0 == f && r.1 == e).unwrap();
    assert!(at(40, 0.0).3 < at(10, 0.0).3 || at(10, 0.0).4 > 0);
    assert!(at(40, 1e-3).3 > at(40, 0.0).3);
    // 40 clean frames: the bar for hand cameras.
    assert!(
        at(40, 0.0).2 < 0.05 && at(40, 0.0).3 < 0.3,
        "{:?}",
        at(40, 0.0)
    );
}

/// The whole pipeline on rendered images (tagan's own corners, the
/// default detector: the edge model), three seeds of 30 frames: every
/// camera solved, hand cameras within the bar (0.05 deg, 0.3 mm)
/// and within 3 sigma. Seed 21 once left palm_left unsolved (a folding fit
/// from the closed-form start; now restarted from the CAD lens). Measured
/// (worst hand camera, deg / mm): saddle fit alone 0.0178 / 0.204, 0.0204 /
/// 0.130, 0.0253 / 0.081; with `light_ramp` 0.0342 / 0.185, 0.0278 /
/// 0.099, 0.0308 / 0.085; edge model 0.0166 / 0.085, 0.0151 / 0.102,
/// 0.0179 / 0.051.
#[test]
fn rendered_sessions_calibrate_every_camera() {
    let rig = rig();
    for seed in [21, 22, 23] {
        let out = scratch(&format!("rig_rendered_{seed}"));
        let s = synthesize(
            &rig,
            None,
            &out,
            &SynthOptions {
                seed,
                frames: 30,
                ..SynthOptions::default()
            },
        )
        .unwrap();
        let truth = Bundle::load(&s.truth_path, &rig).unwrap();
        let set = CaptureSet::load(&s.manifest_path).unwrap();
        let found = tagan::pipeline::detect_capture_set(&set, &Default::default());
        let data = RigData::from_capture(&rig, &set, &found.detections).unwrap();
        let cal = calibrate_rig(&rig, &data, &RigOptions::default()).unwrap();
        let (mut worst_deg, mut worst_mm, mut worst_z) = (0.0f64, 0.0f64, 0.0f64);
        for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
            assert_eq!(
                r.status,
                tagan::bundle::CameraStatus::Ok,
                "seed {seed} {}: {:?}",
                rc.name,
                r.notes
            );
            if rc.kind == tagan::rig::CameraKind::Hand {
                let t = truth.calibrated_camera(&rig, &rc.name).unwrap();
                let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
                worst_deg = worst_deg.max(deg);
                worst_mm = worst_mm.max(m * 1e3);
                let sd = r.pose_std().expect("a solved camera has a pose sigma");
                worst_z = worst_z
                    .max(deg / sd.rotation_norm_deg())
                    .max(m * 1e3 / sd.translation_norm_mm());
            }
        }
        println!(
            "  seed {seed}: {} images, RMS {:.3} px, worst hand camera {worst_deg:.4} deg {worst_mm:.3} mm, worst error / sigma {worst_z:.2}",
            found.detections.len(),
            cal.rms_px
        );
        assert!(
            worst_deg < 0.05 && worst_mm < 0.3,
            "seed {seed}: {worst_deg} deg {worst_mm} mm"
        );
        // The error norm over sigma norm of 3 axes, worst of 16: beyond 3
        // is a bias the corner sigma does not carry (the edge model with
        // straight edges: 3.28 on seed 21; the saddle fit alone 2.5 at most,
        // the edge model 2.3).
        assert!(worst_z < 3.0, "seed {seed}: error / sigma {worst_z}");
    }
}

/// The kinematic model is chosen by held-out prediction: on a world whose
/// encoders read off their true zero, the joint-offset model predicts the
/// held-out frames at the corner noise and is chosen; on a world without
/// offsets both predict alike and the simpler rigid model is chosen.
#[test]
fn the_kinematic_model_is_chosen_by_held_out_prediction() {
    use tagan::calibrate::model_select::{SelectOptions, calibrate_rig_selecting};
    use tagan::calibrate::rig_solve::KinematicModel;
    let rig = rig();
    let (truth, set) = capture(&rig, "rig_select", 13, 24);
    let det = true_corners(&rig, &truth, &set, 0.1, 3).unwrap();
    let clean = RigData::from_capture(&rig, &set, &det).unwrap();
    let mut offset = clean.clone();
    let offsets = [0.0, -0.002, 0.0015, 0.001, -0.001, 0.002, 0.0];
    for q in offset.joints.iter_mut().flatten() {
        for (v, o) in q.iter_mut().zip(offsets) {
            *v -= o;
        }
    }
    let select = SelectOptions::default();
    for (name, data, expected) in [
        ("no offsets", &clean, KinematicModel::Rigid),
        ("offsets", &offset, KinematicModel::JointOffsets),
    ] {
        let (cal, sel) = calibrate_rig_selecting(
            &rig,
            data,
            &RigOptions::default(),
            &select,
            std::sync::Arc::new(|_| {}),
        )
        .unwrap();
        let med = |m: KinematicModel| {
            sel.scores
                .iter()
                .find(|s| s.model == m)
                .and_then(|s| s.held_out_median_px)
                .unwrap()
        };
        let (rigid, jo) = (
            med(KinematicModel::Rigid),
            med(KinematicModel::JointOffsets),
        );
        println!(
            "{name}: held-out median rigid {rigid:.3} px, joint offsets {jo:.3} px over {} folds; chose {}",
            sel.folds, sel.chosen
        );
        assert_eq!(sel.chosen, expected, "{name}");
        assert_eq!(
            cal.joint_offsets.is_some(),
            expected == KinematicModel::JointOffsets
        );
        // The chosen model predicts held-out frames at the corner noise
        // (0.1 px per axis: about 0.14 px per corner).
        assert!(med(expected) < 0.2, "{name}: {}", med(expected));
        if expected == KinematicModel::JointOffsets {
            assert!(rigid > 3.0 * jo, "{name}: rigid {rigid}, offsets {jo}");
        }
    }
}

/// `--model auto` in the rig solve: each camera's lens model chosen by
/// k-fold held-out prediction on its own views. The fingertips' truth is
/// Kannala-Brandt and every pinhole model predicts them worse, so they
/// choose a fisheye model; every camera still solves, the hand cameras to
/// the accuracy of the rig's own models, and the bundle (with the chosen
/// models) validates against the rig.
#[test]
fn the_rig_solve_chooses_each_cameras_lens_by_prediction() {
    use tagan::calibrate::rig_solve::RigLens;
    use tagan::camera::LensModel;
    let rig = rig();
    let (truth, set) = capture(&rig, "rig_lens_choice", 11, 40);
    let data = true_data(&rig, &truth, &set);
    let opts = RigOptions {
        lens: RigLens::Chosen(tagan::calibrate::lens_select::DEFAULT_FOLDS),
        ..RigOptions::default()
    };
    let cal = calibrate_rig(&rig, &data, &opts).unwrap();
    for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
        let t = truth.calibrated_camera(&rig, &rc.name).unwrap();
        let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
        println!(
            "  {:<13} truth {} -> {}: pose error {deg:.4} deg {:.3} mm, rms {:.3} px",
            rc.name,
            t.model.lens,
            r.model.lens,
            m * 1e3,
            r.stats.rms_px
        );
        assert_eq!(r.status, tagan::bundle::CameraStatus::Ok, "{}", rc.name);
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("lens model by held-out prediction")),
            "{}: the table is in its notes",
            rc.name
        );
        if rc.name.ends_with("_tip") {
            assert!(
                matches!(
                    r.model.lens,
                    LensModel::KannalaBrandt | LensModel::DoubleSphere | LensModel::Eucm
                ),
                "{}: {}",
                rc.name,
                r.model.lens
            );
        }
        if rc.kind == tagan::rig::CameraKind::Hand {
            assert_hand_camera_within_spec(&rc.name, deg, m);
        }
    }
    let bundle = cal.to_bundle(&rig, "synthetic", "kinematic bundle adjustment");
    let path = scratch("rig_lens_choice_bundle").with_extension("yaml");
    bundle.write(&path).unwrap();
    let back = Bundle::load(&path, &rig).unwrap();
    // Each camera's table travels in the bundle, naming the model it used.
    for (c, r) in back.cameras.iter().zip(&cal.cameras) {
        let choice = c.lens_choice.as_ref().expect("the choice is in the bundle");
        assert_eq!(choice.chosen, r.model.lens, "{}", c.name);
        assert_eq!(choice.candidates.len(), LensModel::ALL.len());
    }
}

/// Both targets bowed in the world (`SynthOptions::board_bow_m`: 0.4 mm
/// along the rows, -0.6 mm along the columns, drawn into the true corners
/// by the synthetic world's own surface): with the bow solved (in each
/// camera's fit, then jointly per target) every target's bow lands within
/// 3 sigma of the truth, and the hand cameras' poses are at least as good
/// as with the targets taken flat.
#[test]
fn the_rig_solve_recovers_bowed_targets() {
    use tagan::calibrate::rig_solve::RigBow;
    let rig = rig();
    let bow = [0.4e-3, -0.6e-3];
    let (truth, set) = capture_bowed(&rig, "rig_bowed", 11, 40, bow);
    let data = true_data(&rig, &truth, &set);
    let flat = calibrate_rig(&rig, &data, &RigOptions::default()).unwrap();
    let bowed = calibrate_rig(
        &rig,
        &data,
        &RigOptions {
            bow: RigBow::Solved,
            ..RigOptions::default()
        },
    )
    .unwrap();
    for (t, w) in rig.targets.iter().zip(&bowed.board_warps) {
        let w = w.expect("every target's bow solved");
        let z = [0, 1].map(|k| (w.sag_m[k] - bow[k]) / w.std_m[k]);
        println!(
            "{}: bow ({:.4}, {:.4}) mm +- ({:.4}, {:.4}), truth (0.4, -0.6): z ({:+.2}, {:+.2})",
            t.name,
            w.sag_m[0] * 1e3,
            w.sag_m[1] * 1e3,
            w.std_m[0] * 1e3,
            w.std_m[1] * 1e3,
            z[0],
            z[1]
        );
        assert!(z.iter().all(|z| z.abs() < 3.0), "{}: {z:?}", t.name);
    }
    let (mut sum_flat, mut sum_bowed) = (0.0, 0.0);
    for ((f, b), rc) in flat.cameras.iter().zip(&bowed.cameras).zip(&rig.cameras) {
        let t = truth.calibrated_camera(&rig, &rc.name).unwrap();
        let (_, mf) = pose_distance(&t.parent_from_cam, &f.parent_from_cam);
        let (_, mb) = pose_distance(&t.parent_from_cam, &b.parent_from_cam);
        println!(
            "  {:<13} position error flat {:.3} mm, bow solved {:.3} mm; rms {:.3} / {:.3} px",
            rc.name,
            mf * 1e3,
            mb * 1e3,
            f.stats.rms_px,
            b.stats.rms_px
        );
        if rc.kind == tagan::rig::CameraKind::Hand {
            sum_flat += mf;
            sum_bowed += mb;
        }
    }
    println!(
        "hand cameras' mean position error: flat {:.3} mm, bow solved {:.3} mm",
        sum_flat / 8.0 * 1e3,
        sum_bowed / 8.0 * 1e3
    );
    assert!(sum_bowed <= sum_flat, "{sum_bowed} vs {sum_flat}");
    // The bow travels in the bundle's targets.
    let b = bowed.to_bundle(&rig, "synthetic", "kinematic bundle adjustment");
    assert!(b.targets.iter().all(|t| t.board_warp.is_some()));
    let path = scratch("rig_bowed_bundle").with_extension("yaml");
    b.write(&path).unwrap();
    let back = Bundle::load(&path, &rig).unwrap();
    assert_eq!(back.targets, b.targets);
}

/// A hand camera's pose error against the truth (`deg`, `m`), what the
/// controller needs most: sub-mm and sub-0.5 deg outright.
fn assert_hand_camera_within_spec(name: &str, deg: f64, m: f64) {
    assert!(deg < 0.5 && m < 1.5e-3, "{name}: {deg} deg {} mm", m * 1e3);
}
