//! Tests of the closed-form hand-eye solvers and the point refinement,
//! on synthetic poses and the Franka real data.

use super::*;
use crate::geometry::{iso_from_rotvec, iso_from_row_major_4x4, pose_distance};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn truth_x() -> Iso3 {
    iso_from_rotvec(&Vec3::new(0.1, -0.2, 1.6), &Vec3::new(0.047, 0.009, -0.036))
}

fn truth_board() -> Iso3 {
    iso_from_rotvec(&Vec3::new(3.1, 0.05, 0.0), &Vec3::new(0.55, -0.1, 0.02))
}

/// Robot poses around a working point with rotations up to ~35 deg about
/// random axes.
fn robot_poses(n: usize, rng: &mut ChaCha8Rng) -> Vec<Iso3> {
    let centre = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
    (0..n)
        .map(|_| {
            let w = Vec3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
            );
            let t = Vec3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.05..0.05),
            );
            iso_from_rotvec(&Vec3::zeros(), &t) * centre * iso_from_rotvec(&w, &Vec3::zeros())
        })
        .collect()
}

fn cams_for(robot: &[Iso3], x: &Iso3, board: &Iso3) -> Vec<Iso3> {
    robot
        .iter()
        .map(|r| x.inverse() * r.inverse() * board)
        .collect()
}

/// Noise-free data: every method recovers X and base_from_board to 1e-9
/// (m and rad), for all-pairs and consecutive pairs.
#[test]
fn noise_free_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let robot = robot_poses(12, &mut rng);
    let cams = cams_for(&robot, &truth_x(), &truth_board());
    for pairs in [PairSelection::AllPairs, PairSelection::Consecutive] {
        let opts = HandEyeOptions {
            pairs,
            ..HandEyeOptions::default()
        };
        for method in HandEyeMethod::ALL {
            let sol = solve_eye_in_hand(&robot, &cams, method, &opts).unwrap();
            let (deg, m) = pose_distance(&sol.tool_from_cam, &truth_x());
            let (bdeg, bm) = pose_distance(&sol.base_from_board, &truth_board());
            println!(
                "{method} {pairs:?}: X {deg:.1e} deg {m:.1e} m; board {bdeg:.1e} deg {bm:.1e} m; {}",
                sol.pairs.summary()
            );
            assert!(
                m < 1e-9 && deg.to_radians() < 1e-9,
                "{method}: {m} m {deg} deg"
            );
            assert!(
                bm < 1e-9 && bdeg.to_radians() < 1e-9,
                "{method}: {bm} m {bdeg} deg"
            );
            assert!(sol.board_scatter.position_rms_m < 1e-9);
            assert!(sol.observability.warnings.is_empty());
        }
    }
}

/// The point refinement converges to the truth on noise-free data
/// from a start 3 deg and 1 cm off.
#[test]
fn point_refinement_recovers_the_truth_from_a_perturbed_start() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let robot = robot_poses(12, &mut rng);
    let cams = cams_for(&robot, &truth_x(), &truth_board());
    let mut start = solve_eye_in_hand(
        &robot,
        &cams,
        HandEyeMethod::ParkMartin,
        &HandEyeOptions::default(),
    )
    .unwrap();
    // Knock the start off by 3 deg / 1 cm.
    start.tool_from_cam *= iso_from_rotvec(&Vec3::new(0.05, 0.0, 0.0), &Vec3::new(0.01, 0.0, 0.0));
    let pts: Vec<Vec3> = (0..12)
        .map(|i| Vec3::new((i % 4) as f64 * 0.03, (i / 4) as f64 * 0.03, 0.0))
        .collect();
    let r = refine_eye_in_hand(&robot, &cams, &pts, &start).unwrap();
    let (deg, m) = pose_distance(&r.tool_from_cam, &truth_x());
    let (bdeg, bm) = pose_distance(&r.base_from_board, &truth_board());
    assert!(deg < 1e-7 && m < 1e-9, "{deg} deg {m} m");
    assert!(bdeg < 1e-7 && bm < 1e-9, "{bdeg} deg {bm} m");
    assert!(r.rms_m < 1e-9);
}

/// Eye-to-hand: camera in the world, board on the tool; exact on
/// noise-free data.
#[test]
fn eye_to_hand_noise_free_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let robot = robot_poses(10, &mut rng);
    let base_from_cam = iso_from_rotvec(&Vec3::new(2.0, 0.3, -0.4), &Vec3::new(1.2, 0.3, 0.8));
    let tool_from_board = iso_from_rotvec(&Vec3::new(0.0, 0.1, 0.7), &Vec3::new(0.01, -0.02, 0.12));
    let cams: Vec<Iso3> = robot
        .iter()
        .map(|r| base_from_cam.inverse() * r * tool_from_board)
        .collect();
    for method in HandEyeMethod::ALL {
        let sol = solve_eye_to_hand(&robot, &cams, method, &HandEyeOptions::default()).unwrap();
        let (deg, m) = pose_distance(&sol.base_from_cam, &base_from_cam);
        let (bdeg, bm) = pose_distance(&sol.tool_from_board, &tool_from_board);
        assert!(
            m < 1e-9 && deg.to_radians() < 1e-9,
            "{method}: {m} m {deg} deg"
        );
        assert!(
            bm < 1e-9 && bdeg.to_radians() < 1e-9,
            "{method}: {bm} m {bdeg} deg"
        );
        assert_eq!(sol.observability.frame, "base");
    }
}

/// Noisy data (15 views; PnP-like camera noise 0.1 deg / 0.5 mm per axis,
/// robot noise 0.01 deg / 0.05 mm), 40 seeded trials: the RMS error of X
/// stays below 3 sigma_view / sqrt(views) for every method, sigma_view
/// being one view's total camera noise (sqrt 3 x 0.1 deg, sqrt 3 x 0.5
/// mm): 0.134 deg and 0.67 mm. (A closed form is not an efficient
/// estimator; the bundle adjustment refines it.)
#[test]
fn noisy_within_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n_rot = Normal::new(0.0, 0.1f64.to_radians()).unwrap();
    let n_t = Normal::new(0.0, 0.5e-3).unwrap();
    let r_rot = Normal::new(0.0, 0.01f64.to_radians()).unwrap();
    let r_t = Normal::new(0.0, 0.05e-3).unwrap();
    let mut sums = [(0.0, 0.0, 0.0); 3];
    let trials = 40;
    for _ in 0..trials {
        let robot = robot_poses(15, &mut rng);
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        let jitter = |p: &Iso3, nr: &Normal<f64>, nt: &Normal<f64>, rng: &mut ChaCha8Rng| {
            let w = Vec3::new(nr.sample(rng), nr.sample(rng), nr.sample(rng));
            let t = Vec3::new(nt.sample(rng), nt.sample(rng), nt.sample(rng));
            iso_from_rotvec(&w, &t) * p
        };
        let noisy_cams: Vec<Iso3> = cams
            .iter()
            .map(|c| jitter(c, &n_rot, &n_t, &mut rng))
            .collect();
        let noisy_robot: Vec<Iso3> = robot
            .iter()
            .map(|r| jitter(r, &r_rot, &r_t, &mut rng))
            .collect();
        for (k, method) in HandEyeMethod::ALL.iter().enumerate() {
            let sol = solve_eye_in_hand(
                &noisy_robot,
                &noisy_cams,
                *method,
                &HandEyeOptions::default(),
            )
            .unwrap();
            let (deg, m) = pose_distance(&sol.tool_from_cam, &truth_x());
            sums[k].0 += deg * deg;
            sums[k].1 += m * m;
            sums[k].2 += sol.board_scatter.position_rms_m;
        }
    }
    for (k, method) in HandEyeMethod::ALL.iter().enumerate() {
        let deg = (sums[k].0 / trials as f64).sqrt();
        let mm = (sums[k].1 / trials as f64).sqrt() * 1e3;
        println!(
            "{method}: RMS X error {deg:.4} deg, {mm:.3} mm; mean board scatter {:.3} mm",
            sums[k].2 / trials as f64 * 1e3
        );
    }
    for (k, method) in HandEyeMethod::ALL.iter().enumerate() {
        let deg = (sums[k].0 / trials as f64).sqrt();
        let mm = (sums[k].1 / trials as f64).sqrt() * 1e3;
        let views = 15f64.sqrt();
        let (deg_bound, mm_bound) = (
            3.0 * 3f64.sqrt() * 0.1 / views,
            3.0 * 3f64.sqrt() * 0.5 / views,
        );
        assert!(
            deg < deg_bound && mm < mm_bound,
            "{method}: {deg} deg {mm} mm"
        );
    }
}

/// Rotations all about the tool's z axis (a turntable-like motion): the
/// named degeneracy, with the axis.
#[test]
fn rotations_about_one_axis_are_named() {
    let base = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
    let robot: Vec<Iso3> = (0..8)
        .map(|k| {
            let t = Vec3::new(0.02 * k as f64, -0.01 * k as f64, 0.0);
            iso_from_rotvec(&Vec3::zeros(), &t)
                * base
                * iso_from_rotvec(&Vec3::new(0.0, 0.0, 0.25 * k as f64), &Vec3::zeros())
        })
        .collect();
    let cams = cams_for(&robot, &truth_x(), &truth_board());
    let err = solve_eye_in_hand(
        &robot,
        &cams,
        HandEyeMethod::ParkMartin,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    match err {
        HandEyeError::AllRotationsAboutOneAxis { axis, frame, .. } => {
            assert!(axis[2].abs() > 0.999, "{axis:?}");
            assert_eq!(frame, "tool");
        }
        other => panic!("wrong error {other:?}"),
    }
    assert!(msg.contains("all rotations about one axis"));
}

/// Axes confined to the tool's x-y plane: solvable, with a warning that
/// names the missing rotation about z.
#[test]
fn planar_axes_warn_about_the_missing_rotation() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let base = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
    let robot: Vec<Iso3> = (0..8)
        .map(|_| {
            let w = Vec3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                0.0,
            );
            base * iso_from_rotvec(&w, &Vec3::new(0.0, 0.0, rng.random_range(-0.05..0.05)))
        })
        .collect();
    let cams = cams_for(&robot, &truth_x(), &truth_board());
    let sol = solve_eye_in_hand(
        &robot,
        &cams,
        HandEyeMethod::TsaiLenz,
        &HandEyeOptions::default(),
    )
    .unwrap();
    println!(
        "spread {:?}; {:?}",
        sol.observability.axis_spread, sol.observability.warnings
    );
    // Relative rotations of x-y rotations are not exactly in the plane,
    // but nearly: the weakest axis is the tool z.
    assert!(sol.observability.weakest_axis.z.abs() > 0.95);
    assert!(
        sol.observability
            .warnings
            .iter()
            .any(|w| w.contains("no rotation about the tool axis")),
        "{:?}",
        sol.observability.warnings
    );
    // Still solvable (the axes are not parallel).
    let (deg, m) = pose_distance(&sol.tool_from_cam, &truth_x());
    assert!(m < 1e-9 && deg < 1e-7);
}

/// Small motions and near-half-turn motions are discarded and counted;
/// with nothing left the error says why.
#[test]
fn pair_selection_counts_and_errors() {
    let base = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
    // Four views 1 deg apart: every pair is below 5 deg.
    let tiny: Vec<Iso3> = (0..4)
        .map(|k| {
            base * iso_from_rotvec(
                &Vec3::new(0.0175 * k as f64 / 3.0, 0.01, 0.0),
                &Vec3::zeros(),
            )
        })
        .collect();
    let cams = cams_for(&tiny, &truth_x(), &truth_board());
    match solve_eye_in_hand(
        &tiny,
        &cams,
        HandEyeMethod::TsaiLenz,
        &HandEyeOptions::default(),
    ) {
        Err(HandEyeError::TooFewPairs { kept, summary }) => {
            println!("{summary}");
            assert_eq!(kept, 0);
            assert!(summary.contains("6 with rotation below the minimum"));
        }
        other => panic!("expected TooFewPairs, got {other:?}"),
    }
    // Add views at ~175 deg from the first about other axes.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut robot = robot_poses(6, &mut rng);
    robot.push(robot[0] * iso_from_rotvec(&Vec3::new(0.0, 3.054, 0.0), &Vec3::zeros()));
    let cams = cams_for(&robot, &truth_x(), &truth_board());
    let (pairs, report) = motion_pairs(&robot, &cams, &HandEyeOptions::default()).unwrap();
    println!("{}", report.summary());
    assert_eq!(report.considered, 21);
    assert!(report.count(PairRejection::NearHalfTurn) >= 1);
    assert!(
        report
            .rejected
            .iter()
            .any(|r| r.i == 0 && r.j == 6 && r.reason == PairRejection::NearHalfTurn)
    );
    assert_eq!(pairs.len() + report.rejected.len(), 21);
    // A corrupted camera pose (10 deg off) is caught by the angle check.
    let mut bad = cams_for(&robot, &truth_x(), &truth_board());
    bad[2] = iso_from_rotvec(&Vec3::new(0.0, 0.0, 0.1745), &Vec3::zeros()) * bad[2];
    let (_, report) = motion_pairs(&robot, &bad, &HandEyeOptions::default()).unwrap();
    assert!(
        report.count(PairRejection::AngleMismatch) >= 3,
        "{}",
        report.summary()
    );
}

#[test]
fn bad_input_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let robot = robot_poses(5, &mut rng);
    let cams = cams_for(&robot, &truth_x(), &truth_board());
    let o = HandEyeOptions::default();
    let m = HandEyeMethod::ParkMartin;
    assert_eq!(
        solve_eye_in_hand(&robot[..4], &cams, m, &o).unwrap_err(),
        HandEyeError::LengthMismatch {
            robot: 4,
            camera: 5
        }
    );
    assert_eq!(
        solve_eye_in_hand(&robot[..2], &cams[..2], m, &o).unwrap_err(),
        HandEyeError::TooFewViews { got: 2 }
    );
    let mut nan = cams.clone();
    nan[1].translation.vector.x = f64::NAN;
    assert_eq!(
        solve_eye_in_hand(&robot, &nan, m, &o).unwrap_err(),
        HandEyeError::NonFinite {
            which: "camera",
            index: 1
        }
    );
}

// ---------------- real data: Franka Panda + RealSense, ChArUco ----------

#[derive(serde::Deserialize)]
struct FrankaPose {
    #[serde(rename = "O_T_EE")]
    o_t_ee: Vec<f64>,
    #[serde(rename = "T_cam_target_rvec")]
    rvec: Vec<[f64; 1]>,
    #[serde(rename = "T_cam_target_tvec")]
    tvec: Vec<[f64; 1]>,
}

/// `(base_from_tool, cam_from_board)` of the 12 poses of one snapshot
/// (external data: `None` skips the calling test).
fn franka_poses(snapshot: &str) -> Option<(Vec<Iso3>, Vec<Iso3>)> {
    let dir = crate::testdata::external(&format!(
        "franka_handeye_charuco/{snapshot}/data/captured-data"
    ))?;
    let (mut robot, mut cams) = (Vec::new(), Vec::new());
    for k in 0..12 {
        let file = dir.join(format!("pose_{k:02}/data.json"));
        let path = file.display();
        let text = std::fs::read_to_string(&file)
            .unwrap_or_else(|e| panic!("missing real hand-eye data {path}: {e}"));
        let p: FrankaPose =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: bad data.json: {e}"));
        let m: [f64; 16] = p
            .o_t_ee
            .as_slice()
            .try_into()
            .unwrap_or_else(|_| panic!("{path}: O_T_EE must have 16 numbers"));
        robot.push(iso_from_row_major_4x4(&m));
        assert!(
            p.rvec.len() == 3 && p.tvec.len() == 3,
            "{path}: rvec/tvec must be 3x1"
        );
        cams.push(iso_from_rotvec(
            &Vec3::new(p.rvec[0][0], p.rvec[1][0], p.rvec[2][0]),
            &Vec3::new(p.tvec[0][0], p.tvec[1][0], p.tvec[2][0]),
        ));
    }
    Some((robot, cams))
}

fn opencv_x(entry: &serde_json::Value) -> Iso3 {
    let num = |v: &serde_json::Value| v.as_f64().expect("number in opencv-reference.json");
    let r = &entry["R_cam2gripper"];
    let t = &entry["t_cam2gripper"];
    let m = Mat3::from_fn(|i, j| num(&r[i][j]));
    Iso3::from_parts(
        nalgebra::Translation3::new(num(&t[0]), num(&t[1]), num(&t[2])),
        UnitQuaternion::from_rotation_matrix(&closest_rotation(&m)),
    )
}

/// The real Franka set, both snapshots: Tsai-Lenz, Park-Martin and
/// Daniilidis against OpenCV's calibrateHandEye (same stored poses), and
/// the target-in-base scatter against OpenCV's.
#[test]
fn franka_real_data_matches_opencv() {
    let Some(fr) = crate::testdata::opencv_reference("franka_handeye_charuco") else {
        return;
    };
    for (snapshot, key) in [
        ("poses_only_head", &fr["A_head_stored_target_poses"]),
        (
            "images_commit_0b9fe29",
            &fr["B_commit0b9fe29_images"]["handeye_from_stored_poses"],
        ),
    ] {
        let (robot, cams) = franka_poses(snapshot).expect("external data present");
        // OpenCV's own X through our scatter: the same figure as theirs.
        let cv_park = opencv_x(&key["PARK"]);
        let (_, s) = board_in_robot_frame(&robot, &cams, &cv_park);
        let cv_scatter = key["PARK"]["target_in_base_pos_rms_dev_m"]
            .as_f64()
            .unwrap();
        println!(
            "{snapshot}: OpenCV PARK X through our scatter {:.4} mm (OpenCV reports {:.4} mm)",
            s.position_rms_m * 1e3,
            cv_scatter * 1e3
        );
        assert!((s.position_rms_m - cv_scatter).abs() < 1e-6);
        let configs = [
            (
                "opencv-order",
                PairSelection::AllPairs,
                PairOrientation::JFromI,
            ),
            ("default", PairSelection::AllPairs, PairOrientation::Both),
            (
                "consecutive",
                PairSelection::Consecutive,
                PairOrientation::Both,
            ),
        ];
        for (label, pairs, orientation) in configs {
            let opts = HandEyeOptions {
                pairs,
                orientation,
                ..HandEyeOptions::default()
            };
            for (method, cv_name) in [
                (HandEyeMethod::TsaiLenz, "TSAI"),
                (HandEyeMethod::ParkMartin, "PARK"),
                (HandEyeMethod::Daniilidis, "DANIILIDIS"),
            ] {
                let sol = solve_eye_in_hand(&robot, &cams, method, &opts).unwrap();
                let cv = opencv_x(&key[cv_name]);
                let (deg, m) = pose_distance(&sol.tool_from_cam, &cv);
                let t = sol.tool_from_cam.translation.vector;
                let angle = sol.tool_from_cam.rotation.angle().to_degrees();
                let axis = sol
                    .tool_from_cam
                    .rotation
                    .axis()
                    .map(|a| a.into_inner())
                    .unwrap_or_default();
                let cv_sc = key[cv_name]["target_in_base_pos_rms_dev_m"]
                    .as_f64()
                    .unwrap();
                println!(
                    "{snapshot} {label} {method}: t = ({:.5}, {:.5}, {:.5}) m, {angle:.2} deg about ({:.3}, {:.3}, {:.3}); vs OpenCV {cv_name}: {:.3} mm {:.3} deg; board scatter {:.3} mm RMS (OpenCV {:.3}), rot max {:.2} deg; AX=XB mean {:.3} deg {:.2} mm; {}; spread {:.3?}; warnings {:?}",
                    t.x,
                    t.y,
                    t.z,
                    axis.x,
                    axis.y,
                    axis.z,
                    m * 1e3,
                    deg,
                    sol.board_scatter.position_rms_m * 1e3,
                    cv_sc * 1e3,
                    sol.board_scatter.rotation_max_deg,
                    sol.residual.rotation_mean_deg,
                    sol.residual.translation_mean_m * 1e3,
                    sol.pairs.summary(),
                    sol.observability.axis_spread,
                    sol.observability.warnings,
                );
                match label {
                    // OpenCV's own pair order: Park-Martin is the same
                    // algorithm, so the same numbers.
                    "opencv-order" if method != HandEyeMethod::TsaiLenz => {
                        assert!(
                            m < 5e-5 && deg < 1e-3,
                            "{snapshot} {method}: {m} m {deg} deg"
                        );
                    }
                    "default" => {
                        // The bound: within OpenCV's method
                        // spread (about 1.5 mm, 0.2 deg) of the same method.
                        assert!(
                            m < 1.5e-3 && deg < 0.25,
                            "{snapshot} {method}: {m} m {deg} deg"
                        );
                        assert!((angle - 92.0).abs() < 1.0, "{angle}");
                        assert!(sol.pairs.kept == 66 && sol.observability.warnings.is_empty());
                    }
                    _ => {}
                }
            }
        }
    }
}

/// The whole initialisation on real data: OpenCV's ChArUco corners of the
/// 12 Franka images -> our planar PnP with the RealSense factory
/// intrinsics (compared with OpenCV's solvePnP poses of the same corners)
/// -> our hand-eye (compared with OpenCV's calibrateHandEye on its poses).
#[test]
fn franka_charuco_corners_pnp_then_handeye() {
    use crate::calibrate::pnp::{PnpOptions, planar_pnp};
    use crate::camera::{CameraModel, LensModel};
    let Some(fr) = crate::testdata::opencv_reference("franka_handeye_charuco") else {
        return;
    };
    let b = &fr["B_commit0b9fe29_images"];
    let num = |v: &serde_json::Value| v.as_f64().expect("number in opencv-reference.json");
    let k = &b["intrinsics_from_charuco"]["realsense_factory_K"];
    let dist: Vec<f64> = b["intrinsics_from_charuco"]["realsense_factory_dist"]
        .as_array()
        .expect("dist")
        .iter()
        .map(num)
        .collect();
    let cam = CameraModel::new(
        LensModel::BrownConrady,
        1280,
        720,
        num(&k[0][0]),
        num(&k[1][1]),
        num(&k[0][2]),
        num(&k[1][2]),
        &dist,
    )
    .expect("factory camera");
    // OpenCV's ChArUco corner id -> board point: ((x+1) s, (y+1) s, 0),
    // id = y (squares_x - 1) + x, squares_x = 5.
    let sq = num(&b["board"]["square_length"]);
    let sx = num(&b["board"]["board_size"][0]) as usize;
    let (robot, _) = franka_poses("images_commit_0b9fe29").expect("external data present");
    let mut cams = Vec::new();
    let (mut worst_mm, mut worst_deg, mut worst_rms) = (0.0f64, 0.0f64, 0.0f64);
    for det in b["detections"].as_array().expect("detections") {
        let ids = det["charuco_ids"].as_array().expect("ids");
        let corners = det["charuco_corners"].as_array().expect("corners");
        let pts: Vec<Vec3> = ids
            .iter()
            .map(|id| {
                let id = id.as_u64().expect("id") as usize;
                Vec3::new(
                    ((id % (sx - 1)) + 1) as f64 * sq,
                    ((id / (sx - 1)) + 1) as f64 * sq,
                    0.0,
                )
            })
            .collect();
        let px: Vec<nalgebra::Vector2<f64>> = corners
            .iter()
            .map(|c| nalgebra::Vector2::new(num(&c[0]), num(&c[1])))
            .collect();
        let sol = planar_pnp(&cam, &pts, &px, &PnpOptions::default()).expect("pnp");
        let (rv, tv) = (&det["rvec"], &det["tvec"]);
        let cv = iso_from_rotvec(
            &Vec3::new(num(&rv[0]), num(&rv[1]), num(&rv[2])),
            &Vec3::new(num(&tv[0]), num(&tv[1]), num(&tv[2])),
        );
        let (deg, m) = pose_distance(&sol.cam_from_board, &cv);
        worst_mm = worst_mm.max(m * 1e3);
        worst_deg = worst_deg.max(deg);
        // Signed: ours minus OpenCV's (ours must not be worse).
        worst_rms = worst_rms.max(sol.rms_px - num(&det["pnp_reproj_rms_px"]));
        println!(
            "{}: {:.2e} mm {:.2e} deg, rms {:.6} (OpenCV {:.6})",
            det["pose"],
            m * 1e3,
            deg,
            sol.rms_px,
            num(&det["pnp_reproj_rms_px"])
        );
        cams.push(sol.cam_from_board);
    }
    println!(
        "ChArUco PnP vs OpenCV solvePnP, 12 views: worst {worst_mm:.2e} mm, {worst_deg:.2e} deg, max (our rms - OpenCV rms) {worst_rms:.2e} px"
    );
    // OpenCV's corners and object points are float32 (1e-5 px rounding
    // at 1000 px) and its solver stops at its own tolerance: agreement to
    // 1 um, 1e-3 deg and 1e-5 px is the same minimum.
    assert!(worst_mm < 1e-3 && worst_deg < 1e-3 && worst_rms < 1e-5);
    let cv_he = &b["handeye_from_our_detection"];
    for (method, name) in [
        (HandEyeMethod::TsaiLenz, "TSAI"),
        (HandEyeMethod::ParkMartin, "PARK"),
        (HandEyeMethod::Daniilidis, "DANIILIDIS"),
    ] {
        let cv = opencv_x(&cv_he[name]);
        for orientation in [PairOrientation::JFromI, PairOrientation::Both] {
            let opts = HandEyeOptions {
                orientation,
                ..HandEyeOptions::default()
            };
            let sol = solve_eye_in_hand(&robot, &cams, method, &opts).expect("hand-eye");
            let (deg, m) = pose_distance(&sol.tool_from_cam, &cv);
            println!(
                "corners -> PnP -> {method} ({orientation:?}): vs OpenCV {name} {:.3} mm {:.3} deg; board scatter {:.3} mm (OpenCV {:.3})",
                m * 1e3,
                deg,
                sol.board_scatter.position_rms_m * 1e3,
                num(&cv_he[name]["target_in_base_pos_rms_dev_m"]) * 1e3
            );
            if orientation == PairOrientation::JFromI && method != HandEyeMethod::TsaiLenz {
                assert!(m < 5e-5 && deg < 1e-3, "{m} m {deg} deg");
            }
            assert!(m < 1.5e-3 && deg < 0.25, "{method}: {m} m {deg} deg");
        }
    }
}
