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
use tagan::calibrate::lens_select::{DEFAULT_FOLDS, choose_lens};
use tagan::calibrate::{CalibOptions, CameraViews, ViewCorners};
use tagan::camera::{CameraModel, LensModel};
use tagan::detect::{Corner, DetectOptions, detect_files};
use tagan::geometry::Iso3;
use tagan::rig::Rig;

const CANDIDATES: [LensModel; 2] = [LensModel::BrownConrady, LensModel::KannalaBrandt];

/// The choice among the two models over the default folds.
fn choose(board: &BoardSpec, cam: &CameraViews) -> tagan::calibrate::lens_select::LensChoice {
    choose_lens(
        board,
        cam,
        &CalibOptions::default(),
        &CANDIDATES,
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
            let p = pose * nalgebra::Point3::from(board.corner(id));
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

/// The bundled rig's fingertip lens (Kannala-Brandt) and its pad lens
/// (barrel Brown-Conrady) decentred (p1 = 0.003, p2 = -0.002: tangential
/// terms Kannala-Brandt has not) as truths, 15 views with 0.05 px corner
/// noise: over 4 seeds each, the choice picks the truth's family. (The pad
/// lens without tangential terms both models predict alike, within 3 %,
/// and the rule takes the one with fewer parameters: checked below.)
#[test]
fn the_choice_picks_the_true_family_on_synthetic_corners() {
    let rig = Rig::load(Path::new("chiba-mvhand")).unwrap();
    let decentred = |mut m: CameraModel| {
        m.params[6] = 0.003;
        m.params[7] = -0.002;
        m
    };
    for (camera, want) in [
        ("thumb_tip", LensModel::KannalaBrandt),
        ("thumb_pad", LensModel::BrownConrady),
    ] {
        let model = rig.cameras.iter().find(|c| c.name == camera).unwrap().model;
        let truth = if want == LensModel::BrownConrady {
            decentred(model)
        } else {
            model
        };
        for seed in 0..4 {
            let (board, cam) = synthetic_views(&truth, 15, 0.05, seed);
            let c = choose(&board, &cam);
            let fig: Vec<String> = c
                .candidates
                .iter()
                .map(|m| format!("{} {:.4}", m.model, m.kfold.median_rms_px))
                .collect();
            println!(
                "{camera} truth {}, seed {seed}: {fig:?} -> {}",
                want.name(),
                c.chosen_name
            );
            assert_eq!(c.chosen, want, "{camera} seed {seed}: {}", c.why);
        }
    }
    let pad = rig
        .cameras
        .iter()
        .find(|c| c.name == "thumb_pad")
        .unwrap()
        .model;
    let (board, cam) = synthetic_views(&pad, 15, 0.05, 0);
    let c = choose(&board, &cam);
    let m: Vec<f64> = c.candidates.iter().map(|m| m.kfold.median_rms_px).collect();
    println!(
        "thumb_pad radial only: {m:?} -> {} ({})",
        c.chosen_name, c.why
    );
    assert!((m[0] / m[1] - 1.0).abs() < 0.03, "{m:?}");
    assert_eq!(
        c.chosen,
        LensModel::KannalaBrandt,
        "fewer parameters within 3 %"
    );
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

/// OpenCV's left samples (13 views, vendored) choose Brown-Conrady; the
/// fisheye set (19 usable views, `TAGAN_TEST_DATA`) chooses
/// Kannala-Brandt; each time the chosen model's held-out RMS over all
/// folds is the lowest of the two.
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
            LensModel::KannalaBrandt,
        ),
    ];
    for (set, ext, prefix, (cols, rows, sq), want) in sets {
        let Some(dir) = tagan::testdata::image_set(set) else {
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
        assert!(
            c.candidates
                .iter()
                .all(|m| chosen.kfold.rms_px <= m.kfold.rms_px),
            "{set}"
        );
    }
}
