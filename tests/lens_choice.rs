//! The lens model chosen by k-fold held-out prediction (`--model auto`,
//! `calibrate::lens_select`): on synthetic corners of each model's own
//! truth it picks that model's family; on real sets nobody here made it
//! picks Brown-Conrady for OpenCV's left samples and Kannala-Brandt for
//! the fisheye set, each the model that predicts the held-out views best.

use std::path::Path;

use nalgebra::{Translation3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use tagan::board::BoardSpec;
use tagan::calibrate::lens_select::{
    DEFAULT_FOLDS, SIMPLER_WITHIN, choose_board_warp, choose_lens,
};
use tagan::calibrate::{CalibOptions, CameraViews, ViewCorners, calibrate_camera};
use tagan::camera::{CameraModel, LensModel};
use tagan::detect::{Corner, DetectOptions, detect_files};
use tagan::geometry::Iso3;
use tagan::rig::Rig;
use tagan::synth::render::{
    Checkerboard, ImageFormation, RayMap, RenderOptions, render_board_with,
};
use tagan_runtime::testdata;

/// Every model `--model auto` weighs.
const CANDIDATES: &[LensModel] = LensModel::ALL;

/// The family of a model: OpenCV's pinhole-plus-polynomial models, or the
/// angle-based fisheye ones.
fn fisheye(m: LensModel) -> bool {
    matches!(
        m,
        LensModel::KannalaBrandt | LensModel::DoubleSphere | LensModel::Eucm
    )
}

/// The choice among every model over the default folds.
fn choose(board: &BoardSpec, cam: &CameraViews) -> tagan::calibrate::lens_select::LensChoice {
    choose_lens(
        board,
        cam,
        &CalibOptions::default(),
        CANDIDATES,
        DEFAULT_FOLDS,
    )
    .unwrap()
}

/// `n` views of a 8x5 board (20 mm) through `truth`, every corner inside
/// the image, with Gaussian corner noise `noise_px`.
fn synthetic_views(
    truth: &CameraModel,
    n: usize,
    noise_px: f64,
    seed: u64,
) -> (BoardSpec, CameraViews) {
    bowed_views(truth, n, noise_px, seed, [0.0; 2])
}

/// As [`synthetic_views`], the board bowed by `warp` (m, mrcal's sag at
/// the middle of each row and column; drawn here, not by the solver's
/// code).
fn bowed_views(
    truth: &CameraModel,
    n: usize,
    noise_px: f64,
    seed: u64,
    warp: [f64; 2],
) -> (BoardSpec, CameraViews) {
    let board = BoardSpec::Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (truth.width as f64, truth.height as f64);
    let mut views = Vec::new();
    let mut tries = 0;
    while views.len() < n && tries < 100_000 {
        tries += 1;
        let q = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.5..0.5),
        );
        let t = Vector3::new(
            rng.random_range(-0.12..0.0),
            rng.random_range(-0.08..0.0),
            rng.random_range(0.12..0.3),
        );
        let pose = Iso3::from_parts(Translation3::from(t), q);
        let mut corners = Vec::new();
        for id in 0..40 {
            let p = pose * bowed_corner(&board, id, warp);
            let Some(px) = truth.project(&p.coords) else {
                break;
            };
            if !(px.x > 2.0 && px.y > 2.0 && px.x < w - 3.0 && px.y < h - 3.0) {
                break;
            }
            let g = |rng: &mut ChaCha8Rng| {
                let (u1, u2): (f64, f64) =
                    (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
                (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            };
            corners.push((
                id,
                Vector2::new(px.x + noise_px * g(&mut rng), px.y + noise_px * g(&mut rng)),
                1.0,
            ));
        }
        if corners.len() == 40 {
            views.push(ViewCorners {
                frame: views.len(),
                label: format!("view {}", views.len()),
                image_size: (truth.width, truth.height),
                corners,
            });
        }
    }
    assert_eq!(views.len(), n, "could not place {n} views");
    (
        board,
        CameraViews {
            name: "camera".into(),
            views,
        },
    )
}

/// Truths of each family, 15 views with 0.05 px corner noise, 4 seeds
/// each: the choice among all five models picks the truth's family. The
/// bundled rig's pad lens decentred (p1 = 0.003, p2 = -0.002: tangential
/// terms no fisheye model has) and OpenCV's rational model choose an OpenCV
/// model; a wide Kannala-Brandt fisheye (rays past 90 degrees, which no
/// pinhole images), the double sphere and EUCM choose a fisheye model.
/// (Where both families image a lens alike, as the rig's fingertip lens,
/// the table says so and the simpler wins: that is the rule, not a family.)
#[test]
fn the_choice_picks_the_true_family_on_synthetic_corners() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let mut pad = rig
        .cameras
        .iter()
        .find(|c| c.name == "thumb_pad")
        .unwrap()
        .model;
    pad.params[6] = 0.003;
    pad.params[7] = -0.002;
    let wide_kb = CameraModel::new(
        LensModel::KannalaBrandt,
        848,
        800,
        286.0,
        286.2,
        421.3,
        399.1,
        &[0.02, -0.003, 0.0005, -0.00005],
    )
    .unwrap();
    let mut truths = vec![pad, wide_kb];
    truths.extend(new_model_truths());
    for truth in truths {
        let mut right = 0;
        for seed in 0..4 {
            let (board, cam) = synthetic_views(&truth, 15, 0.05, seed);
            let c = choose(&board, &cam);
            let fig: Vec<String> = c
                .candidates
                .iter()
                .map(|m| format!("{} {:.4}", m.model, m.kfold.median_rms_px))
                .collect();
            println!(
                "truth {}, seed {seed}: {fig:?} -> {}",
                truth.lens, c.chosen_name
            );
            if fisheye(c.chosen) == fisheye(truth.lens) {
                right += 1;
            }
        }
        assert_eq!(
            right, 4,
            "truth {}: the family in {right}/4 seeds",
            truth.lens
        );
    }
}

fn real_views(dir: &Path, ext: &str, prefix: &str, board: &BoardSpec) -> CameraViews {
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == ext)
                && p.file_name().unwrap().to_string_lossy().starts_with(prefix)
        })
        .collect();
    paths.sort();
    let views = detect_files(&paths, board, None, &DetectOptions::default())
        .into_iter()
        .enumerate()
        .filter_map(|(k, r)| {
            let det = r.result.ok()?;
            Some(ViewCorners {
                frame: k,
                label: r.path.display().to_string(),
                image_size: image::image_dimensions(&r.path).unwrap(),
                corners: det.corners.iter().map(Corner::observation).collect(),
            })
        })
        .collect();
    CameraViews {
        name: "camera".into(),
        views,
    }
}

/// OpenCV's left samples (13 views, vendored) and the fisheye set (19
/// usable views, `TAGAN_TEST_DATA`) both choose Brown-Conrady among the
/// five models (on the fisheye set its k3 free, judged over the field the
/// corners cover, predicts as well as any fisheye model: 0.0492 px against
/// Kannala-Brandt's 0.0499); each time the chosen model's median held-out
/// RMS is within the rule's margin of the best.
#[test]
fn real_sets_choose_the_model_that_predicts_them() {
    let sets = [
        (
            "opencv_samples_stereo",
            "jpg",
            "left",
            (9, 6, 0.025),
            LensModel::BrownConrady,
        ),
        (
            "fisheye_11x8_1280x960",
            "jpg",
            "",
            (11, 8, 0.03),
            LensModel::BrownConrady,
        ),
    ];
    for (set, ext, prefix, (cols, rows, sq), want) in sets {
        let Some(dir) = tagan_runtime::testdata::image_set(set) else {
            continue;
        };
        let board = BoardSpec::Checkerboard {
            cols,
            rows,
            square_m: sq,
        };
        let cam = real_views(&dir, ext, prefix, &board);
        let c = choose(&board, &cam);
        for m in &c.candidates {
            println!(
                "{set} ({} views): {} median {:.4} px, all held-out {:.4} px",
                cam.views.len(),
                m.model,
                m.kfold.median_rms_px,
                m.kfold.rms_px
            );
        }
        println!("  -> {}", c.why);
        assert_eq!(c.chosen, want, "{set}: {}", c.why);
        let chosen = c
            .candidates
            .iter()
            .find(|m| m.model == c.chosen_name)
            .unwrap();
        let best = c
            .candidates
            .iter()
            .map(|m| m.kfold.median_rms_px)
            .fold(f64::INFINITY, f64::min);
        assert!(
            chosen.kfold.median_rms_px <= best * (1.0 + SIMPLER_WITHIN),
            "{set}"
        );
    }
}

/// Truths of the models labs expect beside the bundled rig's: OpenCV's
/// rational model on a 640x480 lens, a double sphere and an EUCM fisheye
/// of 1280x1024 (values of the kind Kalibr and Basalt find).
fn new_model_truths() -> Vec<CameraModel> {
    vec![
        testdata::opencv_rational_lens(),
        testdata::closed_form_fisheye(LensModel::DoubleSphere, 1280, 1024, 400.0),
        testdata::closed_form_fisheye(LensModel::Eucm, 1280, 1024, 400.0),
    ]
}

/// Each new model fitted to corners of its own truth (15 views, 0.1 px
/// noise) over 20 seeds: `fx` within 2 sigma of the truth in at least 17
/// (a 95 % interval misses 1 in 20; 17 of 20 fails by chance 1.6 % of the
/// time, and the seeds are fixed).
#[test]
fn each_new_model_is_recovered_from_its_own_truth() {
    for truth in new_model_truths() {
        let mut inside = 0;
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let (board, cam) = synthetic_views(&truth, 15, 0.1, 100 + seed);
            let opts = CalibOptions {
                lens: truth.lens,
                ..CalibOptions::default()
            };
            let cal = calibrate_camera(&board, &cam, &opts).unwrap();
            let z = (cal.model.fx() - truth.fx()) / cal.std["fx"];
            worst = worst.max(z.abs());
            if z.abs() <= 2.0 {
                inside += 1;
            }
        }
        println!(
            "{}: fx within 2 sigma in {inside}/20 seeds (worst {worst:.2} sigma)",
            truth.lens
        );
        assert!(inside >= 17, "{}: {inside}/20", truth.lens);
    }
}

/// A board bowed by (0.3, -0.5) mm (a 14 x 8 cm board), 15 views with 0.1
/// px noise through OpenCV's left lens, 20 seeds: the bow solved with the
/// lens is within 2 sigma of the truth in at least 17 seeds per axis, and
/// the held-out choice solves it; on the same board flat it does not.
#[test]
fn a_bowed_board_is_recovered_and_chosen_by_held_out_prediction() {
    let truth = tagan_runtime::testdata::opencv_left_camera();
    let warp = [0.3e-3, -0.5e-3];
    let mut inside = [0, 0];
    let mut worst: f64 = 0.0;
    for seed in 0..20 {
        let (board, cam) = bowed_views(&truth, 15, 0.1, 200 + seed, warp);
        let opts = CalibOptions {
            board_warp: true,
            ..CalibOptions::default()
        };
        let cal = calibrate_camera(&board, &cam, &opts).unwrap();
        let w = cal.board_warp.expect("the bow was solved");
        for k in 0..2 {
            let z = (w.sag_m[k] - warp[k]) / w.std_m[k];
            worst = worst.max(z.abs());
            if z.abs() <= 2.0 {
                inside[k] += 1;
            }
        }
    }
    println!("bow within 2 sigma: {inside:?} of 20 seeds (worst {worst:.2} sigma)");
    // The bow and its sigma travel in the bundle.
    let (board, cam) = bowed_views(&truth, 15, 0.1, 200, warp);
    let opts = CalibOptions {
        board_warp: true,
        ..CalibOptions::default()
    };
    let cal = calibrate_camera(&board, &cam, &opts).unwrap();
    let bundle =
        tagan::calibrate::standalone_bundle("bowed", std::slice::from_ref(&cal), &[], "synthetic");
    let text = bundle.to_yaml().unwrap();
    let back = tagan::bundle::Bundle::from_yaml(&text, Path::new("bowed.yaml")).unwrap();
    assert_eq!(back.cameras[0].board_warp, cal.board_warp);
    assert!(text.contains("board_warp"));
    assert!(inside.iter().all(|&n| n >= 17), "{inside:?}");
    for (bow, want) in [(warp, true), ([0.0; 2], false)] {
        for seed in 0..3 {
            let (board, cam) = bowed_views(&truth, 15, 0.1, 300 + seed, bow);
            let c = choose_board_warp(&board, &cam, &CalibOptions::default(), DEFAULT_FOLDS);
            println!("bow {bow:?} seed {seed}: {}", c.why);
            assert_eq!(c.chosen, want, "bow {bow:?} seed {seed}: {}", c.why);
        }
    }
}

/// On the real sets the bow is solved by default, and tagan's default
/// (model and bow by held-out prediction) predicts the held-out views at
/// or below mrcal 2.2 OPENCV8 with its board warp on the same corners and
/// folds (`tools/heldout/heldout.py`: 0.1502 px median on OpenCV's left
/// samples, 0.0474 px on the fisheye set; OpenCV's best, 0.1633 and 0.0491).
#[test]
fn real_sets_solve_the_bow_and_meet_mrcal() {
    let sets = [
        ("opencv_samples_stereo", "left", (9, 6, 0.025), 0.1502),
        ("fisheye_11x8_1280x960", "", (11, 8, 1.0), 0.0474),
    ];
    for (set, prefix, (cols, rows, sq), mrcal) in sets {
        let Some(dir) = tagan_runtime::testdata::image_set(set) else {
            continue;
        };
        let board = BoardSpec::Checkerboard {
            cols,
            rows,
            square_m: sq,
        };
        let cam = real_views(&dir, "jpg", prefix, &board);
        let lens = choose(&board, &cam);
        let opts = CalibOptions {
            lens: lens.chosen,
            ..CalibOptions::default()
        };
        let c = choose_board_warp(&board, &cam, &opts, DEFAULT_FOLDS);
        println!(
            "{set}: {} + bow: median {:.4} px, all {:.4} px (flat {:.4} / {:.4}; mrcal OPENCV8 + warp {mrcal})",
            lens.chosen_name,
            c.warped.median_rms_px,
            c.warped.rms_px,
            c.flat.median_rms_px,
            c.flat.rms_px
        );
        assert!(c.chosen, "{set}: {}", c.why);
        assert!(c.warped.median_rms_px <= mrcal + 5e-5, "{set}");
    }
}

/// Board poses whose 8x5 corners (20 mm, bowed by `warp`) all land inside
/// `truth`'s image with a margin (drawn as [`bowed_views`] draws them; that
/// one interleaves the corner noise in the same stream, so the corner-level
/// tests keep the views they were written on).
fn poses_in_view(
    truth: &CameraModel,
    n: usize,
    seed: u64,
    margin: f64,
    warp: [f64; 2],
) -> Vec<Iso3> {
    let board = BoardSpec::Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (truth.width as f64, truth.height as f64);
    let mut out = Vec::new();
    for _ in 0..100_000 {
        if out.len() == n {
            break;
        }
        let q = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.5..0.5),
        );
        let t = Vector3::new(
            rng.random_range(-0.12..0.0),
            rng.random_range(-0.08..0.0),
            rng.random_range(0.12..0.3),
        );
        let pose = Iso3::from_parts(Translation3::from(t), q);
        let inside = (0..40).all(|id| {
            truth
                .project(&(pose * bowed_corner(&board, id, warp)).coords)
                .is_some_and(|px| {
                    px.x > margin && px.y > margin && px.x < w - margin && px.y < h - margin
                })
        });
        if inside {
            out.push(pose);
        }
    }
    out
}

/// Rendered images (not projected corners): each new model's truth imaged
/// by the renderer through its own unprojection (blur 0.7 px, noise 1.5
/// grey levels), the corners found by tagan's detector, then fitted, over
/// 20 seeds of views: fx within 2 sigma of the truth in at least 17, and
/// the choice among all five models picks the truth's family (on the first
/// 3 seeds).
#[test]
fn each_new_model_is_recovered_from_renders_of_its_own_truth() {
    let truths = [
        testdata::opencv_rational_lens(),
        testdata::closed_form_fisheye(LensModel::DoubleSphere, 640, 512, 200.0),
        testdata::closed_form_fisheye(LensModel::Eucm, 640, 512, 200.0),
    ];
    let board = BoardSpec::Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
    };
    for truth in truths {
        let rays = rays_of(&truth);
        let mut inside = 0;
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(5 + seed);
            let poses = poses_in_view(&truth, 15, 21 + seed, 12.0, [0.0; 2]);
            let cam = rendered_views(&truth, &rays, &poses, &RenderOptions::default(), &mut rng);
            assert!(
                cam.views.len() >= 12,
                "{}: {} views detected",
                truth.lens,
                cam.views.len()
            );
            let opts = CalibOptions {
                lens: truth.lens,
                ..CalibOptions::default()
            };
            let cal = calibrate_camera(&board, &cam, &opts).unwrap();
            let z = (cal.model.fx() - truth.fx()) / cal.std["fx"];
            worst = worst.max(z.abs());
            if z.abs() <= 2.0 {
                inside += 1;
            }
            if seed < 3 {
                let c = choose(&board, &cam);
                println!(
                    "{} renders, seed {seed} ({} views): RMS {:.4} px, fx {z:+.2} sigma; choice {}",
                    truth.lens,
                    cam.views.len(),
                    cal.stats.rms_px,
                    c.why
                );
                assert_eq!(
                    fisheye(c.chosen),
                    fisheye(truth.lens),
                    "{}: {}",
                    truth.lens,
                    c.why
                );
            }
        }
        println!(
            "{} renders: fx within 2 sigma in {inside}/20 seeds (worst {worst:.2} sigma)",
            truth.lens
        );
        assert!(inside >= 17, "{}: {inside}/20", truth.lens);
    }
}

/// Rendered images of a bowed board (the renderer intersects each ray with
/// the bowed surface, `RenderOptions::board_bow_m`; corners by tagan's
/// detector) through OpenCV's left lens, 15 views per seed: the bow solved
/// with the lens lies within 2 sigma of the truth on each axis in at least
/// 5 of 6 seeds, and the held-out choice solves it every time.
#[test]
fn a_bowed_board_is_recovered_from_renders() {
    let truth = tagan_runtime::testdata::opencv_left_camera();
    let bow = [0.3e-3, -0.5e-3];
    let board = BoardSpec::Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
    };
    let options = RenderOptions {
        board_bow_m: bow,
        ..RenderOptions::default()
    };
    let rays = rays_of(&truth);
    let mut inside = [0, 0];
    for seed in 0..6 {
        let mut rng = ChaCha8Rng::seed_from_u64(40 + seed);
        let poses = poses_in_view(&truth, 15, 60 + seed, 12.0, bow);
        let cam = rendered_views(&truth, &rays, &poses, &options, &mut rng);
        let opts = CalibOptions {
            board_warp: true,
            ..CalibOptions::default()
        };
        let cal = calibrate_camera(&board, &cam, &opts).unwrap();
        let w = cal.board_warp.unwrap();
        let z = [0, 1].map(|k| (w.sag_m[k] - bow[k]) / w.std_m[k]);
        for k in 0..2 {
            if z[k].abs() <= 2.0 {
                inside[k] += 1;
            }
        }
        let c = choose_board_warp(&board, &cam, &CalibOptions::default(), DEFAULT_FOLDS);
        println!(
            "seed {seed} ({} views): bow ({:.4}, {:.4}) mm +- ({:.4}, {:.4}), z ({:+.2}, {:+.2}); {}",
            cam.views.len(),
            w.sag_m[0] * 1e3,
            w.sag_m[1] * 1e3,
            w.std_m[0] * 1e3,
            w.std_m[1] * 1e3,
            z[0],
            z[1],
            c.why
        );
        assert!(c.chosen, "seed {seed}: {}", c.why);
    }
    assert!(inside.iter().all(|&n| n >= 5), "{inside:?}");
}

/// Renders the 8x5 board (20 mm) at each of `poses` through `truth` (`rays`:
/// its own unprojection) with `options`, and detects each image's corners with
/// tagan's detector; views whose board is not found are left out.
fn rendered_views(
    truth: &CameraModel,
    rays: &RayMap,
    poses: &[Iso3],
    options: &RenderOptions,
    rng: &mut ChaCha8Rng,
) -> CameraViews {
    let spec = Checkerboard {
        cols: 8,
        rows: 5,
        square_m: 0.02,
        margin_squares: 0.5,
    };
    // Blur and noise of a real small camera.
    let formation = ImageFormation {
        blur_sigma_px: 0.7,
        noise_sigma: 1.5,
        ..ImageFormation::default()
    };
    let views = poses
        .iter()
        .enumerate()
        .filter_map(|(k, pose)| {
            let img = render_board_with(&spec, pose, rays, &formation, options, rng);
            let det =
                tagan::detect::detect_checkerboard(&img, 8, 5, &DetectOptions::default()).ok()?;
            Some(ViewCorners {
                frame: k,
                label: format!("render {k}"),
                image_size: (truth.width, truth.height),
                corners: det.corners.iter().map(Corner::observation).collect(),
            })
        })
        .collect();
    CameraViews {
        name: "camera".into(),
        views,
    }
}

/// The renderer's rays of `truth`: its own unprojection.
fn rays_of(truth: &CameraModel) -> RayMap {
    RayMap::new(truth.width, truth.height, 4, |u, v| {
        truth
            .unproject(&Vector2::new(u, v))
            .ok()
            .map(|d| [d.x, d.y, d.z])
    })
}

/// Corner `id` of the 8x5 board bowed by `warp` (m: the sag at the middle
/// of each row and column, drawn here apart from the solver's model).
fn bowed_corner(board: &BoardSpec, id: usize, warp: [f64; 2]) -> nalgebra::Point3<f64> {
    let (s, t) = ((id % 8) as f64 / 7.0, (id / 8) as f64 / 4.0);
    let bow = warp[0] * 4.0 * s * (1.0 - s) + warp[1] * 4.0 * t * (1.0 - t);
    nalgebra::Point3::from(board.corner(id) + Vector3::z() * bow)
}
