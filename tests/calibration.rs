//! Intrinsic and stereo calibration against OpenCV on real data nobody here
//! made (OpenCV's samples, vendored in `tests/data`; the fisheye set from
//! `TAGAN_TEST_DATA`), and against synthetic ground truth.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde_json::Value;

use tagan::board::BoardSpec;
use tagan::calibrate::diagnostics::projection_sigma;
use tagan::calibrate::solver::Loss;
use tagan::calibrate::{
    CalibError, CalibOptions, CameraViews, ViewCorners, calibrate_camera, calibrate_stereo,
    cross_validate, stereo_from_mono,
};
use tagan::camera::{CameraModel, LensModel};
use tagan::geometry::{Iso3, Vec3, iso_from_rotvec};

/// OpenCV's corners of one camera of a set, as views.
fn opencv_views(set: &Value, name: &str) -> CameraViews {
    let size = &set["image_size"];
    let (w, h) = (
        size[0].as_u64().unwrap() as u32,
        size[1].as_u64().unwrap() as u32,
    );
    let mut views = Vec::new();
    for (k, file) in set["views_used"].as_array().unwrap().iter().enumerate() {
        let file = file.as_str().unwrap();
        let corners = set["per_image"][file]["corners_subpix"].as_array().unwrap();
        // Frame id: the image number, so left07/right07 pair up.
        let digits: String = file.chars().filter(|c| c.is_ascii_digit()).collect();
        views.push(ViewCorners {
            frame: digits.parse().unwrap_or(k),
            label: file.to_string(),
            image_size: (w, h),
            corners: corners
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    (
                        i,
                        Vector2::new(c[0].as_f64().unwrap(), c[1].as_f64().unwrap()),
                        1.0,
                    )
                })
                .collect(),
        });
    }
    CameraViews {
        name: name.into(),
        views,
    }
}

fn board_of(set: &Value) -> BoardSpec {
    BoardSpec::Checkerboard {
        cols: set["pattern_inner"][0].as_u64().unwrap() as usize,
        rows: set["pattern_inner"][1].as_u64().unwrap() as usize,
        square_m: set["square"].as_f64().unwrap(),
    }
}

/// OpenCV's objective exactly: plain least squares, no rejection.
fn opencv_like(lens: LensModel) -> CalibOptions {
    CalibOptions {
        lens,
        loss: Loss::Squared,
        outlier_sigma: f64::INFINITY,
        ..CalibOptions::default()
    }
}

#[test]
fn opencv_stereo_samples_match_opencv_on_its_corners() {
    let Some(r) = tagan_runtime::testdata::opencv_reference("opencv_samples_stereo") else {
        return;
    };
    for side in ["left", "right"] {
        let set = &r[side];
        let cv = &set["calibration"]["default_5coef"];
        let views = opencv_views(set, side);
        let cal = calibrate_camera(
            &board_of(set),
            &views,
            &opencv_like(LensModel::BrownConrady),
        )
        .expect("calibrates");
        let cv_rms = cv["rms"].as_f64().unwrap();
        println!(
            "{side}: tagan rms {:.6} px (OpenCV {cv_rms:.6}), fx {:.3} fy {:.3} cx {:.3} cy {:.3}, std fx {:.3}, {} iterations",
            cal.stats.rms_px,
            cal.model.fx(),
            cal.model.fy(),
            cal.model.cx(),
            cal.model.cy(),
            cal.std["fx"],
            cal.iterations
        );
        assert!(
            cal.stats.rms_px <= cv_rms + 1e-6,
            "{side}: rms {} worse than OpenCV's {cv_rms}",
            cal.stats.rms_px
        );
        let k = &cv["K"];
        let cv_std = &cv["std_dev_intrinsics"];
        for (name, ours, theirs) in [
            ("fx", cal.model.fx(), k[0][0].as_f64().unwrap()),
            ("fy", cal.model.fy(), k[1][1].as_f64().unwrap()),
            ("cx", cal.model.cx(), k[0][2].as_f64().unwrap()),
            ("cy", cal.model.cy(), k[1][2].as_f64().unwrap()),
        ] {
            let s = cv_std[name].as_f64().unwrap();
            assert!(
                (ours - theirs).abs() <= s,
                "{side} {name}: {ours} vs OpenCV {theirs} (std {s})"
            );
            // Our standard deviations come from the same model of the
            // noise: they must agree with OpenCV's to a few percent.
            let ours_s = cal.std[name];
            assert!(
                (ours_s / s - 1.0).abs() < 0.05,
                "{side} std {name}: {ours_s} vs OpenCV {s}"
            );
        }
        // Per-view RMS as OpenCV's.
        let pv = cv["per_view_rms"].as_array().unwrap();
        for (ours, theirs) in cal.per_view.iter().zip(pv) {
            let t = theirs.as_f64().unwrap();
            assert!(
                (ours.rms_px - t).abs() < 2e-3,
                "{}: {} vs {t}",
                ours.view,
                ours.rms_px
            );
        }
    }
}

#[test]
fn robust_default_rejects_the_worst_corners_and_says_which() {
    let Some(r) = tagan_runtime::testdata::opencv_reference("opencv_samples_stereo") else {
        return;
    };
    let set = &r["left"];
    let views = opencv_views(set, "left");
    let cal = calibrate_camera(&board_of(set), &views, &CalibOptions::default()).unwrap();
    println!(
        "left robust: rms {:.4} px over {} corners, {} rejected: {:?}",
        cal.stats.rms_px,
        cal.stats.points,
        cal.rejected.len(),
        cal.rejected
    );
    // Every rejected corner is named with its view and is beyond the
    // threshold the inliers stay under.
    for rc in &cal.rejected {
        assert!(!rc.view.is_empty());
        assert!(rc.residual_px > cal.stats.max_px * 0.5);
    }
    assert_eq!(cal.stats.points + cal.rejected.len(), 13 * 54);
    assert!(cal.stats.rms_px <= 0.4087);
}

#[test]
fn stereo_baseline_matches_opencv() {
    let Some(r) = tagan_runtime::testdata::opencv_reference("opencv_samples_stereo") else {
        return;
    };
    let s = &r;
    let board = board_of(&s["left"]);
    let (l, rv) = (
        opencv_views(&s["left"], "left"),
        opencv_views(&s["right"], "right"),
    );
    let opts = opencv_like(LensModel::BrownConrady);
    // As OpenCV's reference: intrinsics fixed from the mono calibrations.
    let held = calibrate_stereo(&board, &l, &rv, &opts, true).unwrap();
    let cv = &s["stereo"]["fix_intrinsic_from_mono_paired_views"];
    let cv_t: Vec<f64> = cv["T"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let cv_baseline = (cv_t[0].powi(2) + cv_t[1].powi(2) + cv_t[2].powi(2)).sqrt();
    let right_from_left = held.left_from_right.inverse();
    let t = right_from_left.translation.vector;
    println!(
        "stereo (held intrinsics): rms {:.4} (OpenCV {:.4}), baseline {:.3} mm (OpenCV {:.3}), T {:?} mm, pose std {:?}",
        held.rms_px,
        cv["rms"].as_f64().unwrap(),
        held.baseline_m() * 1e3,
        cv_baseline * 1e3,
        (t * 1e3).as_slice(),
        held.right_uncertainty.pose_std()
    );
    assert!((held.baseline_m() - cv_baseline).abs() < 0.3e-3);
    assert!(held.rms_px <= cv["rms"].as_f64().unwrap() + 1e-4);
    assert_eq!(held.common_frames, 13);
    // The joint problem (intrinsics free) can only lower the cost.
    let lcal = calibrate_camera(&board, &l, &opts).unwrap();
    let rcal = calibrate_camera(&board, &rv, &opts).unwrap();
    let joint = stereo_from_mono(&board, &l, &rv, &lcal, &rcal, &opts, false).unwrap();
    let cvj = &s["stereo"]["use_intrinsic_guess_joint_refine"];
    println!(
        "stereo (joint): rms {:.4} (OpenCV joint {:.4}), baseline {:.3} mm",
        joint.rms_px,
        cvj["rms"].as_f64().unwrap(),
        joint.baseline_m() * 1e3
    );
    assert!(joint.rms_px <= held.rms_px + 1e-9);
    assert!(joint.rms_px <= cvj["rms"].as_f64().unwrap() + 1e-4);
    // The board's bow solved in both cameras' fits and jointly: it lowers
    // the pair's RMS (two more unknowns for 1404 corners) and leaves the
    // baseline where the flat board put it, to within its sigma.
    let bowed = CalibOptions {
        board_warp: true,
        ..opts.clone()
    };
    let lb = calibrate_camera(&board, &l, &bowed).unwrap();
    let rb = calibrate_camera(&board, &rv, &bowed).unwrap();
    let pair = stereo_from_mono(&board, &l, &rv, &lb, &rb, &bowed, false).unwrap();
    let w = [lb.board_warp.unwrap(), rb.board_warp.unwrap()];
    println!(
        "stereo (joint, bow solved): rms {:.4}, baseline {:.3} mm; bow left ({:.3}, {:.3}) mm, right ({:.3}, {:.3}) mm",
        pair.rms_px,
        pair.baseline_m() * 1e3,
        w[0].sag_m[0] * 1e3,
        w[0].sag_m[1] * 1e3,
        w[1].sag_m[0] * 1e3,
        w[1].sag_m[1] * 1e3
    );
    assert!(pair.rms_px < joint.rms_px);
    assert!((pair.baseline_m() - joint.baseline_m()).abs() < 0.5e-3);
}

#[test]
fn fisheye_set_fits_both_models() {
    let Some(r) = tagan_runtime::testdata::opencv_reference("fisheye_11x8_1280x960") else {
        return;
    };
    let set = &r["mono"];
    let board = board_of(set);
    let views = opencv_views(set, "fisheye");
    // OpenCV's own 5-coefficient fit of this lens folds before the image
    // corners, but beyond every corner the views saw: tagan keeps k3 free
    // (holding it at 0 costs held-out accuracy: tests/lens_choice.rs) and
    // says where it folds (issue 29's k3 guard, judged over the field the
    // corners cover)...
    let free = calibrate_camera(
        &board,
        &views,
        &CalibOptions {
            lens: LensModel::BrownConrady,
            ..CalibOptions::default()
        },
    )
    .map_err(|e| e.to_string())
    .unwrap();
    println!(
        "fisheye brown5 (default): rms {:.4} px, k3 {:.4}, warnings {:?}",
        free.stats.rms_px,
        free.model.distortion()[4],
        free.warnings
    );
    assert!(free.model.distortion()[4] != 0.0);
    assert!(
        free.warnings
            .iter()
            .any(|w| w.contains("beyond them it folds"))
    );
    let seen: Vec<Vector2<f64>> = free
        .corners
        .iter()
        .map(|c| Vector2::new(c.observed[0], c.observed[1]))
        .collect();
    free.model.one_to_one_over(&seen).unwrap();
    assert!(free.model.radial_distortion_is_monotonic().is_err());
    // ...and fits it when asked, to compare with OpenCV.
    let brown = calibrate_camera(
        &board,
        &views,
        &CalibOptions {
            require_monotonic: false,
            ..opencv_like(LensModel::BrownConrady)
        },
    )
    .unwrap();
    assert!(brown.warnings.iter().any(|w| w.contains("folds")));
    let kb = calibrate_camera(&board, &views, &opencv_like(LensModel::KannalaBrandt)).unwrap();
    let cv = set["calibration"]["default_5coef"]["rms"].as_f64().unwrap();
    println!(
        "fisheye: brown5 rms {:.4} px (OpenCV {cv:.4}), fx {:.2}; kannala-brandt rms {:.4} px, fx {:.2}, k {:?}",
        brown.stats.rms_px,
        brown.model.fx(),
        kb.stats.rms_px,
        kb.model.fx(),
        kb.model.distortion()
    );
    assert!(brown.stats.rms_px <= cv + 1e-6);
    assert!(kb.stats.rms_px < 0.2, "KB rms {}", kb.stats.rms_px);
}

/// A synthetic camera, board and views with known truth.
struct Synthetic {
    truth: CameraModel,
    board: BoardSpec,
    views: CameraViews,
}

fn synthetic(seed: u64, lens: LensModel, n_views: usize, noise_px: f64) -> Synthetic {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let truth = match lens {
        LensModel::BrownConrady => CameraModel::new(
            lens,
            320,
            200,
            212.0,
            211.0,
            161.5,
            98.0,
            &[-0.28, 0.09, 0.0005, -0.0004, -0.012],
        ),
        LensModel::KannalaBrandt => CameraModel::new(
            lens,
            320,
            200,
            171.0,
            170.0,
            158.0,
            101.0,
            &[0.02, -0.006, 0.001, -0.0002],
        ),
        other => panic!("no synthetic truth for {other} here (tests/lens_choice.rs has them)"),
    }
    .unwrap();
    let board = BoardSpec::Checkerboard {
        cols: 7,
        rows: 5,
        square_m: 0.02,
    };
    let noise = Normal::new(0.0, noise_px).unwrap();
    let uni = |rng: &mut ChaCha8Rng, a: f64, b: f64| a + (b - a) * rand::Rng::random::<f64>(rng);
    let mut views = Vec::new();
    let centre = board.centre();
    while views.len() < n_views {
        // Look at the board centre from a random direction within 50 deg,
        // 0.12-0.3 m away, the centre anywhere in the image.
        let dist = uni(&mut rng, 0.12, 0.3);
        let tilt = Vec3::new(
            uni(&mut rng, -0.8, 0.8),
            uni(&mut rng, -0.8, 0.8),
            uni(&mut rng, -3.1, 3.1),
        );
        let rot = iso_from_rotvec(&tilt, &Vec3::zeros());
        let u = uni(&mut rng, 40.0, 280.0);
        let v = uni(&mut rng, 30.0, 170.0);
        let Ok(ray) = truth.unproject(&Vector2::new(u, v)) else {
            continue;
        };
        let t = ray * dist - rot.rotation * centre;
        let pose = Iso3::from_parts(nalgebra::Translation3::from(t), rot.rotation);
        // Partial views count (as with a ChArUco board), so the image
        // corners get data.
        let mut corners = Vec::new();
        for id in 0..board.num_corners() {
            let p = pose * nalgebra::Point3::from(board.corner(id));
            if let Some(px) = truth.project(&p.coords)
                && truth.in_image(&px, 2.0)
            {
                corners.push((
                    id,
                    px + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                    1.0,
                ));
            }
        }
        if corners.len() >= 20 {
            views.push(ViewCorners {
                frame: views.len(),
                label: format!("view{:02}", views.len()),
                image_size: (320, 200),
                corners,
            });
        }
    }
    Synthetic {
        truth,
        board,
        views: CameraViews {
            name: "synthetic".into(),
            views,
        },
    }
}

/// Max projection difference (px) between two models over the region
/// where corners were seen.
fn distortion_error_px(a: &CameraModel, b: &CameraModel, views: &CameraViews) -> f64 {
    let mut worst: f64 = 0.0;
    for v in &views.views {
        for (_, px, _) in &v.corners {
            let ray = a.unproject(px).unwrap();
            let q = b.project(&ray).unwrap();
            worst = worst.max((q - px).norm());
        }
    }
    worst
}

/// Figures of 20 seeded calibrations of one synthetic camera.
struct SeedStats {
    /// (estimate - truth) / reported std of fx, fy, cx, cy, all seeds.
    z: Vec<f64>,
    /// Per seed: fraction of observed pixels whose projection error
    /// (true ray through the estimated model) is within 2 predicted sigma.
    within_predicted: Vec<f64>,
    /// Per seed: max projection error over the observed pixels, px.
    projection_max: Vec<f64>,
    /// Per seed: max error of the distortion alone (the estimated
    /// coefficients in the true pinhole), px.
    distortion_max: Vec<f64>,
}

fn run_seeds(lens: LensModel, views: usize, noise: f64) -> SeedStats {
    let mut out = SeedStats {
        z: Vec::new(),
        within_predicted: Vec::new(),
        projection_max: Vec::new(),
        distortion_max: Vec::new(),
    };
    for seed in 0..20 {
        let s = synthetic(seed, lens, views, noise);
        let cal = calibrate_camera(
            &s.board,
            &s.views,
            &CalibOptions {
                lens,
                ..CalibOptions::default()
            },
        )
        .unwrap();
        for (name, est, truth) in [
            ("fx", cal.model.fx(), s.truth.fx()),
            ("fy", cal.model.fy(), s.truth.fy()),
            ("cx", cal.model.cx(), s.truth.cx()),
            ("cy", cal.model.cy(), s.truth.cy()),
        ] {
            out.z.push((est - truth) / cal.std[name]);
        }
        let mut mixed = s.truth.param_slice().to_vec();
        mixed[4..].copy_from_slice(cal.model.distortion());
        let mixed = s.truth.with_params(&mixed);
        let (mut inside, mut n) = (0, 0);
        for v in &s.views.views {
            for (_, px, _) in &v.corners {
                let ray = s.truth.unproject(px).unwrap();
                let q = cal.model.project(&ray).unwrap();
                let sigma = projection_sigma(&cal.model, &cal.covariance, &q).unwrap();
                inside += usize::from((q - px).norm() <= 2.0 * sigma);
                n += 1;
            }
        }
        out.within_predicted.push(inside as f64 / n as f64);
        out.projection_max
            .push(distortion_error_px(&s.truth, &cal.model, &s.views));
        out.distortion_max
            .push(distortion_error_px(&s.truth, &mixed, &s.views));
    }
    out
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

#[test]
fn synthetic_uncertainty_is_honest_over_20_seeds() {
    for lens in [LensModel::BrownConrady, LensModel::KannalaBrandt] {
        let st = run_seeds(lens, 20, 0.2);
        let within2 = st.z.iter().filter(|v| v.abs() <= 2.0).count() as f64 / st.z.len() as f64;
        let rms_z = (st.z.iter().map(|v| v * v).sum::<f64>() / st.z.len() as f64).sqrt();
        println!(
            "{lens:?}, 20 views, 0.2 px noise: {:.0} % of fx/fy/cx/cy errors within 2 sigma, RMS z {rms_z:.2}; pixels within 2 predicted sigma: median {:.1} %; max projection error median {:.3} px; distortion-only max error median {:.3} px",
            100.0 * within2,
            100.0 * median(&st.within_predicted),
            median(&st.projection_max),
            median(&st.distortion_max)
        );
        // Honest Gaussian uncertainty: ~95 % within 2 sigma, RMS z ~1.
        assert!(within2 >= 0.88, "{lens:?}: only {within2} within 2 sigma");
        assert!((0.6..1.5).contains(&rms_z), "{lens:?}: RMS z {rms_z}");
        assert!(
            median(&st.within_predicted) >= 0.9,
            "{lens:?}: the predicted projection uncertainty is too small"
        );
    }
}

#[test]
fn synthetic_distortion_is_recovered_to_a_tenth_of_a_pixel() {
    // Corner noise of 0.05 px is what the saddle refinement reaches on
    // clean renders; 40 views is a normal capture.
    for lens in [LensModel::BrownConrady, LensModel::KannalaBrandt] {
        let st = run_seeds(lens, 40, 0.05);
        let mut d = st.distortion_max.clone();
        d.sort_by(f64::total_cmp);
        println!(
            "{lens:?}, 40 views, 0.05 px noise: distortion-only max error over the covered image: median {:.3} px, worst seed {:.3} px; whole-model projection error median {:.3} px",
            median(&d),
            d[d.len() - 1],
            median(&st.projection_max)
        );
        // The typical calibration (median seed) meets 0.1 px; the worst
        // seeds (sparse corner coverage) do not, and the note says so.
        assert!(
            median(&d) < 0.1,
            "{lens:?}: median seed {} px: {d:?}",
            median(&d)
        );
    }
}

#[test]
fn held_out_and_cross_validation_agree_with_the_noise() {
    let s = synthetic(7, LensModel::BrownConrady, 24, 0.2);
    let opts = CalibOptions::default();
    let h = tagan::calibrate::lens_select::kfold_held_out(&s.board, &s.views, &opts, 4);
    println!(
        "held out, 4 contiguous folds: median {:.3} px, all {:.3} px",
        h.median_rms_px, h.rms_px
    );
    assert_eq!(h.folds.len(), 4);
    assert!(
        h.folds
            .iter()
            .all(|f| f.views.len() == 6 && f.rms_px.is_some())
    );
    // Residual of a correct model on new views: about the noise (0.2 px per
    // axis, so ~0.28 px RMS norm), slightly above the training RMS.
    assert!(h.rms_px > 0.2 && h.rms_px < 0.36, "{}", h.rms_px);
    let cv = cross_validate(&s.board, &s.views, &opts).unwrap();
    println!("cross-validation: {:?}", cv);
    assert!(cv.difference.points > 100);
    // The disagreement of two halves is of the size their uncertainty
    // predicts (within a factor 3 either way).
    let ratio = cv.difference.median_px / cv.difference.predicted_median_px;
    assert!((0.33..3.0).contains(&ratio), "ratio {ratio}");
}

#[test]
fn bad_input_gives_clear_errors() {
    let s = synthetic(3, LensModel::BrownConrady, 5, 0.2);
    let opts = CalibOptions::default();
    // Two views.
    let two = CameraViews {
        name: "cam".into(),
        views: s.views.views[..2].to_vec(),
    };
    let e = calibrate_camera(&s.board, &two, &opts).unwrap_err();
    assert!(
        matches!(e, CalibError::TooFewViews { usable: 2, .. }),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("camera cam: 2 usable views, need at least 3"),
        "{e}"
    );
    // The wrong board size: ids beyond a smaller board.
    let small = BoardSpec::Checkerboard {
        cols: 5,
        rows: 4,
        square_m: 0.02,
    };
    let e = calibrate_camera(&small, &s.views, &opts).unwrap_err();
    assert!(
        e.to_string().contains("view00") && e.to_string().contains("wrong board size"),
        "{e}"
    );
    // Mixed image sizes.
    let mut mixed = s.views.clone();
    mixed.views[3].image_size = (640, 480);
    let e = calibrate_camera(&s.board, &mixed, &opts).unwrap_err();
    assert!(e.to_string().contains("view03 is (640, 480) px"), "{e}");
    // A pair that never overlaps.
    let a = synthetic(4, LensModel::BrownConrady, 6, 0.2);
    let mut b = synthetic(5, LensModel::BrownConrady, 6, 0.2);
    for v in &mut b.views.views {
        v.frame += 100;
    }
    b.views.name = "right".into();
    let e = calibrate_stereo(&a.board, &a.views, &b.views, &opts, false).unwrap_err();
    assert!(matches!(e, CalibError::NoOverlap { .. }), "{e}");
    // A view with a NaN corner is skipped, and named.
    let mut nan = s.views.clone();
    nan.views[1].corners[4].1.x = f64::NAN;
    let cal = calibrate_camera(&s.board, &nan, &opts).unwrap();
    assert!(
        cal.skipped
            .iter()
            .any(|m| m.contains("view01") && m.contains("not finite"))
    );
}

/// Views all facing the camera squarely leave the focal length trading
/// against distance: the calibration says so, and its reported fx sigma is
/// large; a handful of views and an uncovered image are named too.
#[test]
fn poorly_observed_parameters_are_named() {
    let truth = CameraModel::new(
        LensModel::BrownConrady,
        320,
        200,
        212.0,
        211.0,
        161.5,
        98.0,
        &[-0.28, 0.09, 0.0005, -0.0004, -0.012],
    )
    .unwrap();
    let board = BoardSpec::Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::new(0.0, 0.1).unwrap();
    let mut views = Vec::new();
    for k in 0..5 {
        // Fronto-parallel within ~3 deg, all near the image centre.
        let tilt = Vec3::new(0.05 * (k as f64 - 2.0) / 2.0, 0.03, 0.1 * k as f64);
        let pose = iso_from_rotvec(&tilt, &Vec3::new(-0.07, -0.04, 0.28 + 0.01 * k as f64));
        let corners = (0..board.num_corners())
            .filter_map(|id| {
                let p = pose * nalgebra::Point3::from(board.corner(id));
                let px = truth.project(&p.coords)?;
                truth.in_image(&px, 2.0).then(|| {
                    (
                        id,
                        px + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)),
                        1.0,
                    )
                })
            })
            .collect();
        views.push(ViewCorners {
            frame: k,
            label: format!("flat{k}"),
            image_size: (320, 200),
            corners,
        });
    }
    let cal = calibrate_camera(
        &board,
        &CameraViews {
            name: "flat".into(),
            views,
        },
        &CalibOptions::default(),
    )
    .map_err(|e| e.to_string())
    .unwrap();
    println!("warnings: {:#?}\nstd fx {:.2}", cal.warnings, cal.std["fx"]);
    let has = |s: &str| cal.warnings.iter().any(|w| w.contains(s));
    assert!(has("fronto-parallel"), "{:?}", cal.warnings);
    assert!(has("only 5 views"), "{:?}", cal.warnings);
    assert!(has("no corners in the"), "{:?}", cal.warnings);
    assert!(has("fx ="), "{:?}", cal.warnings);
}
