//! Real eye-in-hand data nobody here made: the Franka Panda with a wrist
//! RealSense and a ChArUco board (`franka_handeye_charuco` in `TAGAN_TEST_DATA`),
//! calibrated end to end by tagan (its ChArUco detection, the Panda URDF,
//! the kinematic bundle adjustment), against OpenCV's `calibrateHandEye`.

mod common;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};
use serde_json::Value;

use tagan::calibrate::rig_solve::{RigData, RigOptions, calibrate_rig};
use tagan::capture::CaptureSet;
use tagan::detect::DetectOptions;
use tagan::geometry::{Iso3, Vec3};
use tagan::pipeline::detect_capture_set;
use tagan::rig::Rig;

/// The 12 recorded poses (external data: `None` skips the test).
fn data_dir() -> Option<PathBuf> {
    tagan_runtime::testdata::external(
        "franka_handeye_charuco/images_commit_0b9fe29/data/captured-data",
    )
}

fn opencv_pose(v: &Value) -> Iso3 {
    let r = &v["R_cam2gripper"];
    let m = Matrix3::from_fn(|i, j| r[i][j].as_f64().unwrap());
    let t = &v["t_cam2gripper"];
    let t = Vector3::new(
        t[0].as_f64().unwrap(),
        t[1].as_f64().unwrap(),
        t[2].as_f64().unwrap(),
    );
    Iso3::from_parts(
        nalgebra::Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m)),
    )
}

/// A capture manifest of the real poses `poses`, written as `tmp/name`.
fn write_manifest(dir: &Path, tmp: &Path, name: &str, poses: &[usize]) -> PathBuf {
    let mut yaml = format!(
        "board: {{type: charuco, squares_x: 5, squares_y: 7, square_m: 0.034, marker_m: 0.028, dictionary: DICT_6X6_250}}\nrig: {}\ncameras: [wrist]\nframes:\n",
        tagan_runtime::testdata::rig_dir("franka-panda").display()
    );
    for k in poses {
        let pose = dir.join(format!("pose_{k:02}"));
        let d: Value =
            serde_json::from_str(&std::fs::read_to_string(pose.join("data.json")).unwrap())
                .unwrap();
        let q: Vec<String> = d["joint_pose"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.to_string())
            .collect();
        yaml.push_str(&format!(
            "  - joints: [{}]\n    images: {{wrist: {}}}\n",
            q.join(", "),
            pose.join("image.png").display()
        ));
    }
    std::fs::create_dir_all(tmp).unwrap();
    let manifest = tmp.join(name);
    std::fs::write(&manifest, yaml).unwrap();
    manifest
}

fn tagan_json(args: &[&str]) -> Value {
    serde_json::from_str(&common::ok(args)).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    0.5 * (v[(n - 1) / 2] + v[n / 2])
}

/// The protocol through the command line, with no model flag:
/// calibrate on 11 of the 12 real poses, predict the 12th image's corners
/// from the bundle alone (`tagan validate`: board pose, kinematics,
/// `T_tool_cam`, lens; nothing re-fitted), RMS per fold. OpenCV's
/// `calibrateHandEye` reaches 3.9-4.2 px median on this protocol, tagan's
/// rigid model 5.6 px.
#[test]
fn franka_held_out_poses_are_predicted_through_the_cli() {
    let Some(dir) = data_dir() else {
        return;
    };
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("franka-loo");
    for (label, extra) in [
        ("free lens", &[][..]),
        ("factory lens held", &["--fix-lens", "all"][..]),
    ] {
        let (mut held_out, mut chosen, mut internal) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..12 {
            let train: Vec<usize> = (0..12).filter(|&i| i != k).collect();
            let m_train = write_manifest(&dir, &tmp, &format!("train{k}.yaml"), &train);
            let m_test = write_manifest(&dir, &tmp, &format!("test{k}.yaml"), &[k]);
            let bundle = tmp.join(format!("bundle{k}.yaml"));
            let mut args = vec![
                "calibrate",
                "--captures",
                m_train.to_str().unwrap(),
                "--json",
                "--out",
                bundle.to_str().unwrap(),
            ];
            args.extend_from_slice(extra);
            let cal = tagan_json(&args);
            let sel = &cal["kinematic_model"];
            chosen.push(sel["chosen"].as_str().unwrap().to_string());
            let used = sel["scores"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| s["model"] == sel["chosen"])
                .unwrap();
            internal.push(used["held_out_median_px"].as_f64().unwrap());
            let v = tagan_json(&[
                "validate",
                "--bundle",
                bundle.to_str().unwrap(),
                "--captures",
                m_test.to_str().unwrap(),
                "--json",
            ]);
            held_out.push(v["cameras"][0]["stats"]["rms_px"].as_f64().unwrap());
        }
        let (med, max) = (
            median(held_out.clone()),
            held_out.iter().copied().fold(0.0, f64::max),
        );
        println!(
            "franka leave-one-pose-out, {label}: held-out median {med:.3} px, max {max:.3} px; folds {held_out:.2?}; models chosen {chosen:?}; the calibrations' own cross-validation median {:.3} px",
            median(internal.clone())
        );
        assert!(med <= 1.5, "{label}: held-out median {med} px");
        // The rigid URDF does not explain these images: never chosen.
        assert!(chosen.iter().all(|c| c != "rigid"), "{chosen:?}");
    }
}

#[test]
fn franka_eye_in_hand_from_images_matches_opencv() {
    let rig = Rig::load(&tagan_runtime::testdata::rig_dir("franka-panda")).unwrap();
    let Some(dir) = data_dir() else {
        return;
    };
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("franka");
    let all: Vec<usize> = (0..12).collect();
    let manifest = write_manifest(&dir, &tmp, "captures.yaml", &all);
    let set = CaptureSet::load(&manifest).unwrap();
    let found = detect_capture_set(&set, &DetectOptions::default());
    assert!(found.failures.is_empty(), "{:?}", found.failures);
    let corners: usize = found.detections.values().map(|v| v.corners.len()).sum();
    println!(
        "franka: ChArUco corners in {} images: {corners}",
        found.detections.len()
    );
    assert_eq!(found.detections.len(), 12);

    let data = RigData::from_capture(&rig, &set, &found.detections).unwrap();
    let board = &rig.targets[0].board;
    let model = rig.cameras[0].model;
    // Per view: base_from_tool from the recorded joints through the URDF,
    // cam_from_board by PnP on tagan's corners with the factory lens.
    let mut base_from_tool = Vec::new();
    let mut cam_from_board = Vec::new();
    for v in &data.views[0].views {
        base_from_tool.push(rig.arm.forward(data.joints[v.frame].as_ref().unwrap()));
        let pts: Vec<Vec3> = v
            .corners
            .iter()
            .map(|(id, _, _)| board.corner(*id))
            .collect();
        let px: Vec<Vector2<f64>> = v.corners.iter().map(|(_, p, _)| *p).collect();
        let sol = tagan::calibrate::pnp::planar_pnp(
            &model,
            &pts,
            &px,
            &tagan::calibrate::pnp::PnpOptions::default(),
        )
        .unwrap();
        cam_from_board.push(sol.cam_from_board);
    }
    let r = tagan_runtime::testdata::opencv_reference("franka_handeye_charuco")
        .expect("the Franka images are here, so is the reference");
    let cv = &r["B_commit0b9fe29_images"]["handeye_from_our_detection"];
    let cv_poses: Vec<(&str, Iso3)> = ["PARK", "HORAUD", "DANIILIDIS"]
        .iter()
        .map(|m| (*m, opencv_pose(&cv[*m])))
        .collect();
    let (mut cv_spread_mm, mut cv_spread_deg) = (0.0f64, 0.0f64);
    for (_, p) in &cv_poses {
        for (_, q) in &cv_poses {
            let (d, m) = tagan::geometry::pose_distance(p, q);
            cv_spread_deg = cv_spread_deg.max(d);
            cv_spread_mm = cv_spread_mm.max(m * 1e3);
        }
    }
    println!(
        "franka: OpenCV Park/Horaud/Daniilidis spread {cv_spread_mm:.3} mm, {cv_spread_deg:.3} deg"
    );
    // tagan's closed forms on tagan's corners, against OpenCV's on OpenCV's.
    for m in tagan::calibrate::handeye::HandEyeMethod::ALL {
        let he = tagan::calibrate::handeye::solve_eye_in_hand(
            &base_from_tool,
            &cam_from_board,
            m,
            &Default::default(),
        )
        .unwrap();
        let x = he.tool_from_cam;
        let (deg, dist) = cv_poses
            .iter()
            .map(|(_, p)| tagan::geometry::pose_distance(p, &x))
            .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                (a.0.min(b.0), a.1.min(b.1))
            });
        println!(
            "  tagan {m:?}: t = {:?} m; nearest OpenCV result {:.3} mm, {deg:.3} deg; target-in-base scatter {:.3} mm RMS",
            x.translation.vector.as_slice(),
            dist * 1e3,
            he.board_scatter.position_rms_m * 1e3
        );
        assert!(
            dist * 1e3 < 1.5 && deg < 0.2,
            "{m:?}: {} mm {deg} deg from OpenCV",
            dist * 1e3
        );
        if m == tagan::calibrate::handeye::HandEyeMethod::ParkMartin {
            // Refined on the board points (robot-world hand-eye): the
            // corner-position disagreement across views, minimised.
            let pts = board.corners();
            let refined = tagan::calibrate::handeye::refine_eye_in_hand(
                &base_from_tool,
                &cam_from_board,
                &pts,
                &he,
            )
            .unwrap();
            let (_, scatter) = tagan::calibrate::handeye::board_in_robot_frame(
                &base_from_tool,
                &cam_from_board,
                &refined.tool_from_cam,
            );
            let (rdeg, rdist) = cv_poses
                .iter()
                .map(|(_, p)| tagan::geometry::pose_distance(p, &refined.tool_from_cam))
                .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                    (a.0.min(b.0), a.1.min(b.1))
                });
            println!(
                "  tagan Park + point refinement: t = {:?} m; corner RMS disagreement {:.3} mm; nearest OpenCV result {:.3} mm, {rdeg:.3} deg; target-in-base scatter {:.3} mm RMS ({} iterations)",
                refined.tool_from_cam.translation.vector.as_slice(),
                refined.rms_m * 1e3,
                rdist * 1e3,
                scatter.position_rms_m * 1e3,
                refined.iterations
            );
            // It minimises the disagreement, so the scatter can only drop.
            assert!(scatter.position_rms_m < he.board_scatter.position_rms_m);
        }
    }
    // The kinematic bundle adjustment on the pixels, factory lens held.
    for (name, offsets) in [("rigid kinematics", false), ("with joint offsets", true)] {
        let opts = RigOptions {
            hold: tagan::calibrate::rig_solve::LensHold::all_lenses(),
            kinematics: if offsets {
                tagan::calibrate::rig_solve::KinematicModel::JointOffsets
            } else {
                tagan::calibrate::rig_solve::KinematicModel::Rigid
            },
            ..RigOptions::default()
        };
        let cal = calibrate_rig(&rig, &data, &opts).unwrap();
        let x = cal.cameras[0].parent_from_cam;
        let (deg, dist) = tagan::geometry::pose_distance(&cv_poses[0].1, &x);
        let (_, scatter) =
            tagan::calibrate::handeye::board_in_robot_frame(&base_from_tool, &cam_from_board, &x);
        println!(
            "  bundle adjustment, {name}: RMS {:.3} px, t = {:?} m, {:.3} mm and {deg:.3} deg from OpenCV Park, target-in-base scatter {:.3} mm; offsets {:?}",
            cal.cameras[0].stats.rms_px,
            x.translation.vector.as_slice(),
            dist * 1e3,
            scatter.position_rms_m * 1e3,
            cal.joint_offsets
        );
        if offsets {
            // A rigid URDF does not explain these images (3.4 px RMS, see the
            // note); joint zero offsets bring the residual under 1 px.
            assert!(cal.cameras[0].stats.rms_px < 1.0);
        }
    }
}

/// Named, the rigid model is used, and the camera is warned about with the
/// figures: its joint-solve residual against its own fit's.
#[test]
fn franka_rigid_model_is_warned_about_with_the_figures() {
    let Some(dir) = data_dir() else {
        return;
    };
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("franka-rigid");
    let all: Vec<usize> = (0..12).collect();
    let m = write_manifest(&dir, &tmp, "captures.yaml", &all);
    let v = tagan_json(&[
        "calibrate",
        "--captures",
        m.to_str().unwrap(),
        "--kinematics",
        "rigid",
        "--json",
    ]);
    assert_eq!(v["kinematic_model"]["chosen"], "rigid");
    assert_eq!(v["kinematic_model"]["choice"], "named");
    let cam = &v["cameras"][0];
    let (rms, own) = (
        cam["rms_px"].as_f64().unwrap(),
        cam["own_fit"]["rms_px"].as_f64().unwrap(),
    );
    let notes = cam["notes"].to_string();
    println!("franka rigid: {rms:.3} px against its own fit's {own:.3} px");
    assert!(rms > 3.0 * own, "{rms} vs {own}");
    assert!(
        notes.contains("kinematic model leaves") && notes.contains(&format!("{rms:.2} px")),
        "{notes}"
    );
}
