//! Detector tests: real sets against OpenCV's reference corners, synthetic
//! renders against exact truth, and bad inputs.

use super::*;
use std::path::PathBuf;

/// A file of a real image set (`SET/...`): vendored sets always, external
/// ones from `TAGAN_TEST_DATA` (`None`: the calling test skips, see
/// [`crate::testdata`]).
fn data(rel: &str) -> Option<PathBuf> {
    let (set, rest) = rel.split_once('/').expect("SET/FILE");
    Some(crate::testdata::image_set(set)?.join(rest))
}

fn pts(v: &serde_json::Value) -> Vec<Vector2<f64>> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| {
                    let p = p.as_array()?;
                    // OpenCV stores (N, 1, 2) or (N, 2).
                    let p = if p.len() == 1 { p[0].as_array()? } else { p };
                    Some(Vector2::new(p.first()?.as_f64()?, p.get(1)?.as_f64()?))
                })
                .collect()
        })
        .unwrap_or_default()
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Errors of `det` against `truth` under the board symmetry (identity or
/// reversal) that fits best; returns (errors, reversed).
fn match_orientation(det: &Detection, truth: &[Vector2<f64>]) -> (Vec<f64>, bool) {
    let n = truth.len();
    assert_eq!(det.corners.len(), n);
    let errs = |rev: bool| -> Vec<f64> {
        det.corners
            .iter()
            .enumerate()
            .map(|(k, c)| (c.px - truth[if rev { n - 1 - k } else { k }]).norm())
            .collect()
    };
    let (a, b) = (errs(false), errs(true));
    let (sa, sb): (f64, f64) = (a.iter().sum(), b.iter().sum());
    if sa <= sb { (a, false) } else { (b, true) }
}

struct SetFigures {
    found: usize,
    total: usize,
    median: f64,
    p95: f64,
    orientations: Vec<bool>,
}

fn run_set(
    folder: &str,
    set: &str,
    cols: usize,
    rows: usize,
    names: &[String],
) -> Option<SetFigures> {
    let refj = crate::testdata::opencv_reference(folder)?;
    let per = &refj[set]["per_image"];
    let dir = crate::testdata::image_set(folder)?;
    let paths: Vec<PathBuf> = names.iter().map(|n| dir.join(n)).collect();
    let board = BoardSpec::Checkerboard {
        cols,
        rows,
        square_m: 0.025,
    };
    let results = detect_files(&paths, &board, None, &DetectOptions::default());
    let mut errs = Vec::new();
    let mut found = 0;
    let mut orientations = Vec::new();
    for (name, r) in names.iter().zip(&results) {
        match &r.result {
            Ok(det) => {
                found += 1;
                assert_eq!(det.corners.len(), cols * rows, "{name}");
                let truth = pts(&per[name]["corners_subpix"]);
                if truth.len() == cols * rows {
                    let (e, rev) = match_orientation(det, &truth);
                    orientations.push(rev);
                    let mut ee = e.clone();
                    eprintln!(
                        "{name}: median {:.3} max {:.3} ({:?})",
                        quantile(&mut ee, 0.5),
                        quantile(&mut ee, 1.0),
                        det.origin
                    );
                    errs.extend(e);
                }
            }
            Err(e) => eprintln!("{name}: {e}"),
        }
    }
    let median = quantile(&mut errs, 0.5);
    let p95 = quantile(&mut errs, 0.95);
    Some(SetFigures {
        found,
        total: names.len(),
        median,
        p95,
        orientations,
    })
}

fn names(prefix: &str) -> Vec<String> {
    [1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14]
        .iter()
        .map(|i| format!("{prefix}{i:02}.jpg"))
        .collect()
}

#[test]
fn opencv_stereo_samples_all_found_and_close_to_cornersubpix() {
    for side in ["left", "right"] {
        let f = run_set("opencv_samples_stereo", side, 9, 6, &names(side))
            .expect("the OpenCV samples are vendored");
        eprintln!(
            "{side}: found {}/{}, vs OpenCV cornerSubPix median {:.3} px, p95 {:.3} px",
            f.found, f.total, f.median, f.p95
        );
        assert_eq!(f.found, 13, "{side}: boards found");
        assert!(f.median <= 0.15, "{side}: median {}", f.median);
        // 9x6 has odd parity: the colour rule fixes one origin for all views.
        assert!(
            f.orientations.iter().all(|&o| o == f.orientations[0]),
            "{side}: origin not consistent across views: {:?}",
            f.orientations
        );
    }
}

#[test]
fn fisheye_set_found_and_close_to_cornersubpix() {
    let names: Vec<String> = (1..=20).map(|i| format!("{i:03}.jpg")).collect();
    let Some(f) = run_set("fisheye_11x8_1280x960", "mono", 11, 8, &names) else {
        return;
    };
    eprintln!(
        "fisheye: found {}/{}, vs OpenCV cornerSubPix median {:.3} px, p95 {:.3} px",
        f.found, f.total, f.median, f.p95
    );
    assert!(f.found >= 18, "fisheye boards found {}", f.found);
    assert!(f.median <= 0.15, "fisheye median {}", f.median);
    assert!(f.orientations.iter().all(|&o| o == f.orientations[0]));
}

// ---------------------------------------------------------------- synthetic

use crate::camera::{CameraModel, LensModel};
use crate::geometry::{Iso3, Vec3, so3_exp};
use crate::synth::render::{Checkerboard, ImageFormation, RayMap, corner_truth, render_board};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod sigma;

struct View {
    img: GrayImage,
    truth: Vec<Vector2<f64>>,
}

/// How a synthetic view is lit and recorded: ranges the generator draws
/// from (seeded), on top of blur 0.5-1.5 px. `None` keeps the default
/// levels / no JPEG.
struct Light {
    /// Condition name in the suite's table.
    name: &'static str,
    /// Noise standard deviation, grey levels.
    noise: (f64, f64),
    /// [`ImageFormation::illumination_gradient`]: total swing of the
    /// board's levels along its diagonal (1.5: one corner at 0.25 of the mean
    /// light, the opposite one at 1.75).
    gradient: (f64, f64),
    /// [`ImageFormation::vignetting`] (falloff at the image corner).
    vignetting: (f64, f64),
    /// Black level and contrast (white - black), grey levels.
    levels: Option<((f64, f64), (f64, f64))>,
    /// JPEG quality range: the image is encoded and decoded in memory.
    jpeg: Option<(u8, u8)>,
}

/// The ordinary views: normal contrast, mild gradient and vignetting.
const NORMAL_LIGHT: Light = Light {
    name: "normal",
    noise: (1.0, 3.0),
    gradient: (0.0, 0.3),
    vignetting: (0.0, 0.3),
    levels: None,
    jpeg: None,
};

/// Low contrast (40-90 grey levels), strong gradient and vignetting.
const LOW_CONTRAST_UNEVEN: Light = Light {
    name: "low contrast + uneven",
    noise: (1.0, 3.0),
    gradient: (0.3, 0.6),
    vignetting: (0.3, 0.5),
    levels: Some(((70.0, 100.0), (40.0, 90.0))),
    jpeg: None,
};

/// One-sided light: a strong gradient (the dim corner of the board at
/// 0.2-0.4 of the mean light, the bright one clipping), vignetting.
const ONE_SIDED: Light = Light {
    name: "one-sided light",
    noise: (1.0, 3.0),
    gradient: (1.2, 1.6),
    vignetting: (0.2, 0.4),
    levels: Some(((15.0, 30.0), (100.0, 140.0))),
    jpeg: None,
};

/// Sensor noise 2-4 grey levels and JPEG artefacts (quality 70-85).
const NOISY_JPEG: Light = Light {
    name: "noise 2-4 + JPEG 70-85",
    noise: (2.0, 4.0),
    gradient: (0.0, 0.3),
    vignetting: (0.0, 0.3),
    levels: None,
    jpeg: Some((70, 85)),
};

/// Everything at once: low contrast, one-sided light, vignetting, noise
/// 2-4 grey levels, JPEG.
const HARD_LIGHT: Light = Light {
    name: "all combined",
    noise: (2.0, 4.0),
    gradient: (0.9, 1.3),
    vignetting: (0.3, 0.5),
    levels: Some(((40.0, 70.0), (50.0, 90.0))),
    jpeg: Some((70, 85)),
};

impl Light {
    /// Renders one view (the draws happen in a fixed order, so a light
    /// without `jpeg` reproduces the views it gave before JPEG existed).
    fn render(
        &self,
        board: &Checkerboard,
        pose: &Iso3,
        rays: &RayMap,
        rng: &mut ChaCha8Rng,
    ) -> GrayImage {
        let draw = |rng: &mut ChaCha8Rng, r: (f64, f64)| {
            if r.1 > r.0 {
                rng.random_range(r.0..r.1)
            } else {
                r.0
            }
        };
        let mut formation = ImageFormation {
            blur_sigma_px: rng.random_range(0.5..1.5),
            noise_sigma: draw(rng, self.noise),
            illumination_gradient: draw(rng, self.gradient),
            vignetting: draw(rng, self.vignetting),
            ..ImageFormation::default()
        };
        if let Some((black, contrast)) = self.levels {
            formation.black_level = draw(rng, black);
            formation.white_level = formation.black_level + draw(rng, contrast);
            // Historical draw order of the hard-light test.
            formation.illumination_gradient = draw(rng, self.gradient);
            formation.vignetting = draw(rng, self.vignetting);
        }
        let img = render_board(board, pose, rays, &formation, rng);
        match self.jpeg {
            Some((lo, hi)) => jpeg_round_trip(&img, rng.random_range(lo..=hi)),
            None => img,
        }
    }
}

/// Encodes `img` as JPEG at `quality` and decodes it again (in memory).
fn jpeg_round_trip(img: &GrayImage, quality: u8) -> GrayImage {
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality)
        .encode_image(img)
        .expect("JPEG encoding of a grey image");
    image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg)
        .expect("JPEG decoding of what was just encoded")
        .to_luma8()
}

/// Renders `n` fully visible views of a `cols x rows` board through `cam`,
/// squares `sq_px` px wide near the board centre, anywhere in the image (up
/// to 0.6 square from the border), any roll, tilt up to ~40 degrees, blur
/// sigma 0.5-1.5 px, noise 1-3 grey levels.
fn synth_views(
    cam: &CameraModel,
    cols: usize,
    rows: usize,
    sq_px: (f64, f64),
    n: usize,
    seed: u64,
    light: &Light,
) -> Vec<View> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let board = Checkerboard {
        cols,
        rows,
        square_m: 0.01,
        margin_squares: 0.5,
    };
    let rays = RayMap::new(cam.width, cam.height, 4, |u, v| {
        cam.unproject(&Vector2::new(u, v))
            .ok()
            .map(|d| [d.x, d.y, d.z])
    });
    let centre = Vec3::new(
        (cols as f64 - 1.0) * 0.005,
        (rows as f64 - 1.0) * 0.005,
        0.0,
    );
    let (w, h) = (cam.width as f64, cam.height as f64);
    let mut out = Vec::new();
    let mut attempts = 0;
    while out.len() < n && attempts < 20000 {
        attempts += 1;
        let s_px = rng.random_range(sq_px.0..sq_px.1);
        let dist = cam.fx() * board.square_m / s_px;
        let tilt = rng.random_range(0.0..0.7);
        let az: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let roll: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let q = so3_exp(&Vec3::new(tilt * az.cos(), tilt * az.sin(), 0.0))
            * so3_exp(&Vec3::new(0.0, 0.0, roll));
        let t = Vec3::new(0.0, 0.0, dist) - q * centre;
        let looking = Iso3::from_parts(nalgebra::Translation3::from(t), q);
        // Turn the line of sight so the board centre lands at a random pixel.
        let target = Vector2::new(rng.random_range(0.0..w), rng.random_range(0.0..h));
        let Ok(d) = cam.unproject(&target) else {
            continue;
        };
        let Some(r) = nalgebra::UnitQuaternion::rotation_between(&Vec3::z(), &d) else {
            continue;
        };
        let pose = Iso3::from_parts(nalgebra::Translation3::identity(), r) * looking;
        let truth = corner_truth(&board, &pose, |p| {
            cam.project(&Vec3::new(p[0], p[1], p[2]))
                .map(|v| [v.x, v.y])
        });
        let Some(truth): Option<Vec<Vector2<f64>>> = truth
            .iter()
            .map(|t| t.map(|t| Vector2::new(t[0], t[1])))
            .collect()
        else {
            continue;
        };
        // Fully visible, up to 0.6 of the local square from the border.
        let margin = 0.6 * s_px;
        if truth.iter().any(|p| {
            p.x < margin || p.y < margin || p.x > w - 1.0 - margin || p.y > h - 1.0 - margin
        }) {
            continue;
        }
        let img = light.render(&board, &pose, &rays, &mut rng);
        out.push(View { img, truth });
    }
    assert_eq!(out.len(), n, "could not place {n} views");
    out
}

struct SynthFigures {
    /// RMS of the corners' own standard errors `sigma_px`.
    sigma_rms: f64,
    found: usize,
    views: usize,
    rms: f64,
    max: f64,
    gross: usize,
}

/// Detects every view; errors under the best board symmetry allowed
/// (`reversal_allowed` for even-parity boards, whose origin the colour
/// cannot fix; otherwise the order must match the truth exactly).
fn score(
    views: &[View],
    cols: usize,
    rows: usize,
    reversal_allowed: bool,
    opts: &DetectOptions,
) -> SynthFigures {
    let (mut found, mut ss, mut n, mut max, mut gross) = (0, 0.0, 0usize, 0.0f64, 0);
    let mut sig2 = 0.0;
    for v in views {
        let det = match detect_checkerboard(&v.img, cols, rows, opts) {
            Ok(det) => det,
            Err(e) => {
                eprintln!("  not found: {e}");
                continue;
            }
        };
        found += 1;
        let (e, rev) = match_orientation(&det, &v.truth);
        sig2 += det
            .corners
            .iter()
            .map(|c| c.sigma_px * c.sigma_px)
            .sum::<f64>();
        if !reversal_allowed {
            assert!(!rev, "origin chosen wrongly on an odd-parity board");
        }
        for e in e {
            ss += e * e;
            n += 1;
            max = max.max(e);
            if e > 0.5 {
                gross += 1;
            }
        }
    }
    SynthFigures {
        sigma_rms: (sig2 / n.max(1) as f64).sqrt(),
        found,
        views: views.len(),
        rms: (ss / n.max(1) as f64).sqrt(),
        max,
        gross,
    }
}

fn hand_camera(name: &str) -> CameraModel {
    let rig = crate::rig::Rig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/chiba-mvhand"
    )))
    .expect("rigs/chiba-mvhand must load");
    rig.camera(name)
        .unwrap_or_else(|| panic!("rig has no camera {name}"))
        .model
}

#[test]
fn synthetic_hand_cameras_tiny_squares() {
    let opts = DetectOptions::default();
    for (name, lens_seed) in [("thumb_tip", 11u64), ("thumb_pad", 12)] {
        let cam = hand_camera(name);
        assert_eq!((cam.width, cam.height), (320, 200));
        let views = synth_views(&cam, 7, 5, (6.0, 15.0), 40, lens_seed, &NORMAL_LIGHT);
        let f = score(&views, 7, 5, true, &opts);
        eprintln!(
            "{name} ({:?}) 7x5, 6-15 px squares: found {}/{}, RMS {:.4} px, max {:.3} px, gross {}, fit sigma RMS {:.4} px",
            cam.lens, f.found, f.views, f.rms, f.max, f.gross, f.sigma_rms
        );
        assert!(
            f.found * 100 >= 95 * f.views,
            "{name}: recall {}/{}",
            f.found,
            f.views
        );
        assert!(f.rms <= 0.05, "{name}: RMS {}", f.rms);
        assert_eq!(f.gross, 0, "{name}: gross errors");
    }
}

/// Beyond the conditions: contrast 40-90 grey levels, lighting
/// gradient 0.3-0.6 and vignetting 0.3-0.5 together, held to the issue's
/// bar (95 % found, 0.05 px RMS, no gross error) with the edge-model
/// refinement ([`DetectOptions::edge_model`], the default). Measured:
/// left_tip 24/24 at 0.044 px (max 0.164), palm_left 24/24 at 0.042 px (max
/// 0.151; straight edges: 0.045 / 0.042 px); the saddle
/// fit alone gives 0.111 / 0.100 px, with `light_ramp` 0.073 / 0.068 px,
/// at the Cramer-Rao bound of its 2-3 px window (0.083 / 0.073 px from the
/// noise-free renders); the bound at half the corner spacing, which the
/// edge model's window reaches, is 0.048 / 0.044 px (optimistic: every
/// other parameter known).
#[test]
fn synthetic_hand_cameras_low_contrast_uneven_light() {
    let opts = DetectOptions {
        edge_model: true,
        ..DetectOptions::default()
    };
    for (name, seed) in [("left_tip", 31u64), ("palm_left", 32)] {
        let cam = hand_camera(name);
        let views = synth_views(&cam, 7, 5, (6.0, 15.0), 24, seed, &LOW_CONTRAST_UNEVEN);
        let f = score(&views, 7, 5, true, &opts);
        eprintln!(
            "{name} low contrast: found {}/{}, RMS {:.4} px, max {:.3} px, gross {}",
            f.found, f.views, f.rms, f.max, f.gross
        );
        assert!(
            f.found * 100 >= 95 * f.views,
            "{name}: recall {}/{}",
            f.found,
            f.views
        );
        assert!(f.rms <= 0.05, "{name}: RMS {}", f.rms);
        assert_eq!(f.gross, 0, "{name}: gross errors");
    }
}

/// The same hard conditions, held to the level the detector reaches now
/// with [`DetectOptions::light_ramp`]
/// (a regression guard of the saddle fit; the bar is met with the
/// edge model, the test above):
/// at least 23 of 24 boards per camera, RMS at most 0.085 px, no gross
/// error on the boards it does find.
#[test]
fn synthetic_hand_cameras_low_contrast_uneven_light_current_level() {
    let opts = DetectOptions {
        light_ramp: true,
        edge_model: false,
        ..DetectOptions::default()
    };
    for (name, seed) in [("left_tip", 31u64), ("palm_left", 32)] {
        let cam = hand_camera(name);
        let views = synth_views(&cam, 7, 5, (6.0, 15.0), 24, seed, &LOW_CONTRAST_UNEVEN);
        let f = score(&views, 7, 5, true, &opts);
        eprintln!(
            "{name} low contrast, current level: found {}/{}, RMS {:.4} px, max {:.3} px, gross {}",
            f.found, f.views, f.rms, f.max, f.gross
        );
        assert!(f.found >= 23, "{name}: recall {}/{}", f.found, f.views);
        assert!(f.rms <= 0.085, "{name}: RMS {}", f.rms);
        assert_eq!(f.gross, 0, "{name}: gross errors");
    }
}

/// The hard-light suite: per lighting condition, found rate and RMS
/// against the truth on a 320x200 hand camera (7x5, 6-15 px squares) and a
/// 640x480 camera (9x6, 15-40 px squares), 24 views each. Held to the level
/// reached with the illumination-ramp correction of the saddle fit (a
/// regression guard: at least `min_found` boards, RMS at most `max_rms`, no
/// gross error); the bar (95 %, 0.05 px) is printed, not asserted,
/// because recall under one-sided light and low contrast is still short.
/// The saddle fit alone (no ramp correction) is checked for recall; the
/// RMS bars apply with [`DetectOptions::light_ramp`]; the default detector
/// (the edge model) is held to the ramp-corrected saddle fit's RMS.
/// Measured (hand / 640x480), before -> after the ramp correction and the
/// local colour check of new lattice lines (found of 24, RMS px): normal
/// 24/24 0.024/0.020 -> 24/24 0.025/0.020; low contrast + uneven 20/22
/// 0.105/0.074 -> 23/24 0.072/0.064; one-sided 22/21 0.119/0.057 -> 22/24
/// 0.063/0.040; noise + JPEG 24/24 0.031/0.029 -> 24/24 0.034/0.029; all
/// combined 14/16 0.157/0.104 -> 19/24 0.109/0.093.
#[test]
fn synthetic_hard_light_suite() {
    let ramp = DetectOptions {
        light_ramp: true,
        edge_model: false,
        ..DetectOptions::default()
    };
    let plain = DetectOptions {
        edge_model: false,
        ..DetectOptions::default()
    };
    let edge = DetectOptions {
        edge_model: true,
        ..DetectOptions::default()
    };
    let wide = camera_640x480();
    let cams = [
        ("left_tip 7x5", hand_camera("left_tip"), 7, 5, (6.0, 15.0)),
        ("640x480 9x6", wide, 9, 6, (15.0, 40.0)),
    ];
    // (light, min_found of 24, max_rms px)
    let lights = [
        (&NORMAL_LIGHT, 24, 0.03),
        (&LOW_CONTRAST_UNEVEN, 22, 0.085),
        (&ONE_SIDED, 21, 0.075),
        (&NOISY_JPEG, 23, 0.045),
        (&HARD_LIGHT, 18, 0.125),
    ];
    let mut failures = Vec::new();
    for (k, (light, min_found, max_rms)) in lights.into_iter().enumerate() {
        for (j, (cname, cam, cols, rows, sq)) in cams.iter().enumerate() {
            let seed = 100 + 10 * k as u64 + j as u64;
            let views = synth_views(cam, *cols, *rows, *sq, 24, seed, light);
            // The saddle fit alone (light_ramp off): recall, and at most one
            // gross error (measured: one, in "all combined" at 640x480).
            let d = score(&views, *cols, *rows, cols + rows == 12, &plain);
            eprintln!(
                "hard-light suite | {:<24} | {cname:<13} | saddle: found {:>2}/{} | RMS {:.4} px | gross {}",
                light.name, d.found, d.views, d.rms, d.gross
            );
            if d.found < min_found || d.gross > 1 {
                failures.push(format!("saddle, {} / {cname}", light.name));
            }
            let f = score(&views, *cols, *rows, cols + rows == 12, &ramp);
            let bar = f.found * 100 >= 95 * f.views && f.rms <= 0.05 && f.gross == 0;
            eprintln!(
                "hard-light suite | {:<24} | {cname:<13} | light_ramp: found {:>2}/{} | RMS {:.4} px | max {:.3} px | gross {} | issue bar {}",
                light.name,
                f.found,
                f.views,
                f.rms,
                f.max,
                f.gross,
                if bar { "met" } else { "not met" }
            );
            if f.found < min_found || f.rms > max_rms || f.gross > 0 {
                failures.push(format!(
                    "{} / {cname}: {}/{} at {:.4} px, {} gross",
                    light.name, f.found, f.views, f.rms, f.gross
                ));
            }
            // The edge model (the default) on the same boards: never worse than the
            // ramp-corrected saddle fit by more than 5 % RMS, no gross error.
            let e = score(&views, *cols, *rows, cols + rows == 12, &edge);
            eprintln!(
                "hard-light suite | {:<24} | {cname:<13} | edge model (default): found {:>2}/{} | RMS {:.4} px | max {:.3} px | gross {}",
                light.name, e.found, e.views, e.rms, e.max, e.gross
            );
            if e.rms > 1.05 * f.rms || e.gross > 0 {
                failures.push(format!(
                    "edge model, {} / {cname}: {:.4} px (saddle {:.4}), {} gross",
                    light.name, e.rms, f.rms, e.gross
                ));
            }
        }
    }
    assert!(failures.is_empty(), "below the current level: {failures:?}");
}

/// A 640x480 camera with the OpenCV samples' lens (left camera).
fn camera_640x480() -> CameraModel {
    CameraModel::new(
        LensModel::BrownConrady,
        640,
        480,
        536.0,
        536.0,
        342.4,
        235.5,
        &[-0.265, -0.047, 0.0018, -0.0003, 0.252],
    )
    .expect("camera")
}

#[test]
fn synthetic_640x480_odd_parity_origin_by_colour() {
    let cam = camera_640x480();
    let views = synth_views(&cam, 9, 6, (15.0, 40.0), 20, 21, &NORMAL_LIGHT);
    let f = score(&views, 9, 6, false, &DetectOptions::default());
    eprintln!(
        "640x480 9x6: found {}/{}, RMS {:.4} px, max {:.3} px, gross {}",
        f.found, f.views, f.rms, f.max, f.gross
    );
    assert!(f.found * 100 >= 95 * f.views);
    assert!(f.rms <= 0.05, "RMS {}", f.rms);
    assert_eq!(f.gross, 0);
}

#[test]
fn charuco_franka_ids_and_corners_match_opencv() {
    let Some(refj) = crate::testdata::opencv_reference("franka_handeye_charuco") else {
        return;
    };
    let dets = refj["B_commit0b9fe29_images"]["detections"]
        .as_array()
        .cloned()
        .expect("reference holds the Franka ChArUco detections");
    let board = BoardSpec::Charuco {
        squares_x: 5,
        squares_y: 7,
        square_m: 0.034,
        marker_m: 0.028,
        dictionary: "DICT_6X6_250".into(),
    };
    let paths: Vec<PathBuf> = dets
        .iter()
        .map(|d| {
            let pose = d["pose"].as_str().expect("pose name");
            data(&format!(
                "franka_handeye_charuco/images_commit_0b9fe29/data/captured-data/{pose}/image.png"
            ))
            .expect("the reference is external, so are the images")
        })
        .collect();
    let results = detect_files(&paths, &board, None, &DetectOptions::default());
    let (mut ours, mut theirs, mut common) = (0, 0, 0);
    let mut errs = Vec::new();
    for (d, r) in dets.iter().zip(&results) {
        let ids: Vec<usize> = d["charuco_ids"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_u64().map(|v| v as usize))
                    .collect()
            })
            .unwrap_or_default();
        let corners = pts(&d["charuco_corners"]);
        theirs += ids.len();
        let det = match &r.result {
            Ok(det) => det,
            Err(e) => {
                eprintln!("{}: {e}", r.path.display());
                continue;
            }
        };
        ours += det.corners.len();
        let mut e_img = Vec::new();
        for (id, p) in ids.iter().zip(&corners) {
            if let Some(c) = det.corner(*id) {
                common += 1;
                e_img.push((c.px - p).norm());
            }
        }
        let mut e2 = e_img.clone();
        eprintln!(
            "{}: {} corners ({} markers), OpenCV {}, common {}, median {:.3} max {:.3}",
            d["pose"],
            det.corners.len(),
            det.markers.len(),
            ids.len(),
            e_img.len(),
            quantile(&mut e2, 0.5),
            quantile(&mut e2, 1.0)
        );
        errs.extend(e_img);
    }
    let median = quantile(&mut errs, 0.5);
    let p95 = quantile(&mut errs, 0.95);
    let max = quantile(&mut errs, 1.0);
    eprintln!(
        "charuco: ours {ours}, OpenCV {theirs}, common ids {common}, median {median:.3} px, p95 {p95:.3}, max {max:.3}"
    );
    assert!(
        ours >= theirs,
        "fewer ChArUco corners than OpenCV: {ours} < {theirs}"
    );
    assert_eq!(
        common, theirs,
        "every OpenCV corner id must be found at the same place"
    );
    // A wrong id would sit a whole square (tens of px) away.
    assert!(max < 1.0, "largest difference {max} px");
    assert!(median <= 0.15, "median {median} px");
}

// ---------------------------------------------------------------- bad inputs

fn charuco_ok() -> BoardSpec {
    BoardSpec::Charuco {
        squares_x: 5,
        squares_y: 7,
        square_m: 0.034,
        marker_m: 0.028,
        dictionary: "DICT_6X6_250".into(),
    }
}

#[test]
fn bad_images_give_errors_and_the_batch_goes_on() {
    let dir = std::env::temp_dir().join(format!("tagan-detect-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let good = data("opencv_samples_stereo/left01.jpg").expect("vendored");
    // Truncated PNG: a real PNG cut in half.
    let img = crate::capture::load_gray(&good, None).expect("left01 loads");
    let png = dir.join("full.png");
    img.save(&png).expect("write png");
    let bytes = std::fs::read(&png).expect("read png");
    let truncated = dir.join("truncated.png");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).expect("write");
    let garbage = dir.join("garbage.jpg");
    std::fs::write(&garbage, b"this is not an image at all \x00\x01\x02").expect("write");
    let blank = dir.join("blank.png");
    GrayImage::from_pixel(320, 200, image::Luma([128]))
        .save(&blank)
        .expect("write");
    let tiny = dir.join("tiny.png");
    GrayImage::from_pixel(3, 2, image::Luma([0]))
        .save(&tiny)
        .expect("write");
    let missing = dir.join("does-not-exist.png");
    let paths = vec![
        good.clone(),
        truncated.clone(),
        garbage.clone(),
        blank.clone(),
        tiny.clone(),
        missing.clone(),
        png.clone(),
    ];
    let board = BoardSpec::Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.025,
    };
    let res = detect_files(&paths, &board, None, &DetectOptions::default());
    assert_eq!(res.len(), paths.len());
    assert!(
        res[0].result.is_ok() && res[6].result.is_ok(),
        "good images still detected"
    );
    for k in [1, 2, 5] {
        assert!(
            res[k].is_read_error(),
            "{}: {:?}",
            paths[k].display(),
            res[k].result
        );
    }
    assert!(
        matches!(res[3].result, Err(DetectError::NotFound { .. })),
        "{:?}",
        res[3].result
    );
    assert!(
        matches!(res[4].result, Err(DetectError::TooSmall { .. })),
        "{:?}",
        res[4].result
    );
    // Wrong expected size on a real image: an error, not a wrong grid.
    let img = crate::capture::load_gray(&good, None).expect("loads");
    assert!(detect_checkerboard(&img, 10, 6, &DetectOptions::default()).is_err());
    assert!(detect_checkerboard(&img, 9, 7, &DetectOptions::default()).is_err());
    assert!(detect_checkerboard(&img, 1, 6, &DetectOptions::default()).is_err());
    // Unknown dictionary, a raw Bayer request on a colour image.
    let charuco = BoardSpec::Charuco {
        squares_x: 5,
        squares_y: 7,
        square_m: 0.034,
        marker_m: 0.028,
        dictionary: "DICT_4X4_50".into(),
    };
    assert!(matches!(
        detect_board(&img, &charuco, &DetectOptions::default()),
        Err(DetectError::Dictionary(_))
    ));
    // A colour image declared Bayer (external set: checked when present).
    if let Some(fe) = data("fisheye_11x8_1280x960/001.jpg") {
        let r = detect_files(
            &[fe],
            &board,
            Some(BayerPattern::Rggb),
            &DetectOptions::default(),
        );
        assert!(r[0].is_read_error());
    }
    // Unusable options: an error naming the field, no panic.
    let o = DetectOptions {
        min_window: f64::NAN,
        ..DetectOptions::default()
    };
    let e = detect_checkerboard(&img, 9, 6, &o).unwrap_err();
    assert!(e.to_string().contains("min_window"), "{e}");
    let o = DetectOptions {
        smooth_sigma: 1e12,
        ..DetectOptions::default()
    };
    assert!(matches!(
        detect_board(&img, &charuco_ok(), &o),
        Err(DetectError::Options(_))
    ));
    // Random noise images: no panic, no board.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..3 {
        let noise = GrayImage::from_fn(160, 120, |_, _| image::Luma([rng.random::<u8>()]));
        assert!(detect_checkerboard(&noise, 9, 6, &DetectOptions::default()).is_err());
    }
    // The JSON records say what happened.
    let recs: Vec<DetectionRecord> = res.iter().map(|r| r.record()).collect();
    let json = serde_json::to_value(&recs).expect("serialises");
    assert_eq!(json[0]["found"], true);
    assert_eq!(json[0]["corners"].as_array().map(|a| a.len()), Some(54));
    assert!(json[0]["error"].is_null());
    assert!(
        json[0].get("ids").is_none(),
        "chessboard records have exactly the issue's keys"
    );
    assert_eq!(json[1]["found"], false);
    assert!(
        json[1]["error"]
            .as_str()
            .is_some_and(|m| m.contains("truncated.png"))
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn overlay_marks_origin_and_rows() {
    let img = crate::capture::load_gray(
        &data("opencv_samples_stereo/left01.jpg").expect("vendored"),
        None,
    )
    .expect("loads");
    let det = detect_checkerboard(&img, 9, 6, &DetectOptions::default()).expect("found");
    let ov = draw_overlay(&img, &det);
    assert_eq!(ov.dimensions(), img.dimensions());
    let c0 = det.corners[0].px;
    // The origin circle (radius 6) is green.
    let p = ov
        .get_pixel((c0.x + 6.0).round() as u32, c0.y.round() as u32)
        .0;
    assert_eq!(p, [0, 255, 0]);
    // Somewhere on the segment between corners 0 and 1: the row-0 colour (red).
    let m = (det.corners[0].px * 0.3 + det.corners[1].px * 0.7).map(|v| v.round() as u32);
    let q = ov.get_pixel(m.x, m.y).0;
    let near_red = (0..=2).any(|d| {
        let r = ov.get_pixel(m.x, m.y + d - 1).0;
        r[0] == 255 && r[2] == 0
    });
    assert!(
        near_red || (q[0] == 255 && q[2] == 0),
        "row 0 polyline missing: {q:?}"
    );
}

#[test]
fn charuco_partial_view_keeps_ids() {
    let Some(p) =
        data("franka_handeye_charuco/images_commit_0b9fe29/data/captured-data/pose_00/image.png")
    else {
        return;
    };
    let img = crate::capture::load_gray(&p, None).expect("loads");
    let opts = DetectOptions::default();
    let full = detect_charuco(&img, 5, 7, 28.0 / 34.0, "DICT_6X6_250", &opts).expect("full view");
    assert_eq!(full.corners.len(), 24);
    // Keep only the part of the image left of the board's middle: a partial view.
    let xs: Vec<f64> = full.corners.iter().map(|c| c.px.x).collect();
    let mid = (xs.iter().cloned().fold(f64::INFINITY, f64::min)
        + xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
        / 2.0;
    let cut = mid as u32;
    let part = image::imageops::crop_imm(&img, 0, 0, cut, img.height()).to_image();
    let det =
        detect_charuco(&part, 5, 7, 28.0 / 34.0, "DICT_6X6_250", &opts).expect("partial view");
    eprintln!(
        "partial view: {} of 24 corners, markers {:?}",
        det.corners.len(),
        det.markers
    );
    assert!(det.corners.len() >= 6 && det.corners.len() < 24);
    for c in &det.corners {
        let f = full.corner(c.id).expect("id of the full view");
        assert!(
            (f.px - c.px).norm() < 0.3,
            "corner {} moved {} px",
            c.id,
            (f.px - c.px).norm()
        );
    }
}

#[test]
fn charuco_franka_board_pose_matches_stored_t_cam_target() {
    use crate::calibrate::pnp::{PnpOptions, planar_pnp};
    use crate::geometry::{iso_from_rotvec, pose_distance};
    let square = 0.034;
    let (mut dt, mut dr) = (Vec::new(), Vec::new());
    let Some(poses) = data("franka_handeye_charuco/images_commit_0b9fe29/data/captured-data")
    else {
        return;
    };
    for k in 0..12 {
        let dir = poses.join(format!("pose_{k:02}"));
        let text = std::fs::read_to_string(dir.join("data.json")).expect("data.json");
        let j: serde_json::Value = serde_json::from_str(&text).expect("data.json parses");
        let num = |v: &serde_json::Value| v.as_f64().or_else(|| v.get(0).and_then(|x| x.as_f64()));
        let kk = &j["camera_intrinsics"];
        let dist: Vec<f64> = j["dist_coeffs"]
            .as_array()
            .expect("dist")
            .iter()
            .filter_map(num)
            .collect();
        let cam = CameraModel::new(
            LensModel::BrownConrady,
            1280,
            720,
            num(&kk[0][0]).expect("fx"),
            num(&kk[1][1]).expect("fy"),
            num(&kk[0][2]).expect("cx"),
            num(&kk[1][2]).expect("cy"),
            &dist,
        )
        .expect("camera");
        let v3 = |key: &str| -> Vec3 {
            let a: Vec<f64> = j[key]
                .as_array()
                .expect(key)
                .iter()
                .filter_map(num)
                .collect();
            Vec3::new(a[0], a[1], a[2])
        };
        let stored = iso_from_rotvec(&v3("T_cam_target_rvec"), &v3("T_cam_target_tvec"));
        let img = crate::capture::load_gray(&dir.join("image.png"), None).expect("image");
        let det = detect_charuco(
            &img,
            5,
            7,
            28.0 / 34.0,
            "DICT_6X6_250",
            &DetectOptions::default(),
        )
        .expect("board");
        // OpenCV's ChArUco frame: origin at the board's outer corner, so inner
        // corner (r, c) is at ((c + 1) s, (r + 1) s, 0).
        let pts: Vec<Vec3> = det
            .corners
            .iter()
            .map(|c| {
                Vec3::new(
                    (c.id % 4 + 1) as f64 * square,
                    (c.id / 4 + 1) as f64 * square,
                    0.0,
                )
            })
            .collect();
        let px: Vec<Vector2<f64>> = det.corners.iter().map(|c| c.px).collect();
        let sol = planar_pnp(&cam, &pts, &px, &PnpOptions::default()).expect("pnp");
        // pose_distance gives (rotation angle in deg, translation distance in m).
        let (r_deg, t_m) = pose_distance(&sol.cam_from_board, &stored);
        eprintln!(
            "pose_{k:02}: {} corners, reprojection RMS {:.3} px, vs stored T_cam_target {:.3} mm {:.4} deg",
            pts.len(),
            sol.rms_px,
            t_m * 1e3,
            r_deg
        );
        dt.push(t_m * 1e3);
        dr.push(r_deg);
    }
    let (mt, mr) = (quantile(&mut dt, 1.0), quantile(&mut dr, 1.0));
    eprintln!(
        "charuco pose vs stored: median {:.2} mm / {:.3} deg, max {mt:.2} mm / {mr:.3} deg",
        quantile(&mut dt, 0.5),
        quantile(&mut dr, 0.5)
    );
    assert!(
        mt < 2.0 && mr < 0.2,
        "board pose far from OpenCV's: {mt} mm, {mr} deg"
    );
}

#[test]
fn raw_bayer_images_are_demosaiced_in_the_batch() {
    let cam = hand_camera("stereo_left");
    let board = Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.01,
        margin_squares: 0.5,
    };
    let rays = RayMap::new(cam.width, cam.height, 4, |u, v| {
        cam.unproject(&Vector2::new(u, v))
            .ok()
            .map(|d| [d.x, d.y, d.z])
    });
    let centre = Vec3::new(0.04, 0.025, 0.0);
    let q = so3_exp(&Vec3::new(0.3, -0.2, 0.4));
    let pose = Iso3::from_parts(
        nalgebra::Translation3::from(Vec3::new(0.0, 0.0, 0.45) - q * centre),
        q,
    );
    let formation = ImageFormation {
        blur_sigma_px: 0.8,
        noise_sigma: 2.0,
        bayer: Some(BayerPattern::Rggb),
        channel_gains: [0.9, 1.0, 0.8],
        ..ImageFormation::default()
    };
    let raw = render_board(
        &board,
        &pose,
        &rays,
        &formation,
        &mut ChaCha8Rng::seed_from_u64(9),
    );
    let path = std::env::temp_dir().join(format!("tagan-detect-bayer-{}.png", std::process::id()));
    raw.save(&path).expect("write raw");
    let spec = BoardSpec::Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.01,
    };
    let res = detect_files(
        std::slice::from_ref(&path),
        &spec,
        Some(BayerPattern::Rggb),
        &DetectOptions::default(),
    );
    let _ = std::fs::remove_file(&path);
    let det = res[0]
        .result
        .as_ref()
        .expect("board found in the demosaiced raw image");
    let truth: Vec<Vector2<f64>> = corner_truth(&board, &pose, |p| {
        cam.project(&Vec3::new(p[0], p[1], p[2]))
            .map(|v| [v.x, v.y])
    })
    .into_iter()
    .map(|t| {
        t.map(|t| Vector2::new(t[0], t[1]))
            .expect("all corners visible")
    })
    .collect();
    let (mut e, rev) = match_orientation(det, &truth);
    assert!(!rev, "9x6: origin fixed by the square colour");
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    eprintln!(
        "bayer rggb 512x512: RMS {rms:.4} px, max {:.3} px",
        quantile(&mut e, 1.0)
    );
    assert!(rms < 0.05, "RMS {rms}");
}

/// Writes 320x200 hand-camera renders (7x5 board, 6-15 px squares; 24
/// views per lighting condition and camera) with their true corners to
/// `$TAGAN_RENDER_OUT/<light>_<camera>/` (`NN.png`, `truth.json`), for
/// `examples/detect_folder.rs` to count detection's CPU over:
/// `TAGAN_RENDER_OUT=DIR cargo test --release --lib write_renders -- --ignored`.
#[test]
#[ignore = "writes files; run by hand"]
fn write_renders() {
    let out = PathBuf::from(std::env::var("TAGAN_RENDER_OUT").expect("TAGAN_RENDER_OUT"));
    let lights = [
        ("normal", &NORMAL_LIGHT),
        ("one_sided", &ONE_SIDED),
        ("low_contrast", &LOW_CONTRAST_UNEVEN),
    ];
    for (k, (lname, light)) in lights.into_iter().enumerate() {
        for (j, cname) in ["left_tip", "thumb_pad"].into_iter().enumerate() {
            let cam = hand_camera(cname);
            let views = synth_views(
                &cam,
                7,
                5,
                (6.0, 15.0),
                24,
                500 + 10 * k as u64 + j as u64,
                light,
            );
            let dir = out.join(format!("{lname}_{cname}"));
            std::fs::create_dir_all(&dir).expect("render folder");
            let mut truth = serde_json::Map::new();
            for (n, v) in views.iter().enumerate() {
                let name = format!("{n:02}.png");
                v.img.save(dir.join(&name)).expect("render PNG");
                let t: Vec<[f64; 2]> = v.truth.iter().map(|p| [p.x, p.y]).collect();
                truth.insert(name, serde_json::json!(t));
            }
            std::fs::write(
                dir.join("truth.json"),
                serde_json::Value::Object(truth).to_string(),
            )
            .expect("truth.json");
        }
    }
}

/// Lens distortion bends the board's lines; an edge model with straight
/// edges read the bend as a shift towards the centre of curvature (mean
/// radial error by quarter of the image radius on left_tip, 40 normal-light
/// views: -0.004 / -0.009 / -0.014 / -0.022 px, where the saddle fit has
/// -0.002 / -0.003 / -0.006 / -0.009 px), a bias the corner sigma does not
/// carry. With the lines' curvature from the neighbouring corners
/// ([`super::board_lines`]) it has less bias than the saddle fit in every
/// quarter of both cameras' images but thumb_pad's outer one (measured:
/// left_tip -0.0001 / +0.0002 / -0.0011 / -0.0030, thumb_pad +0.0000 /
/// +0.0006 / -0.0007 / -0.0028 px, whose saddle fit has -0.0014 there;
/// RMS 0.0142 px against the saddle's 0.0231 / 0.0225). Without the
/// blur's shift of a curved edge (`kappa s^2 / 4`) the outer quarters
/// were -0.0027 / -0.0044 px on left_tip.
#[test]
fn edge_model_is_not_pulled_by_lens_curved_lines() {
    for name in ["left_tip", "thumb_pad"] {
        let cam = hand_camera(name);
        let views = synth_views(&cam, 7, 5, (6.0, 15.0), 40, 77, &NORMAL_LIGHT);
        let saddle = radial_error(&cam, &views, false);
        let edge = radial_error(&cam, &views, true);
        eprintln!("radial bias {name}: saddle {saddle:?}, edge model {edge:?}");
        assert!(
            edge.0 < 0.8 * saddle.0,
            "{name}: RMS {edge:?} vs {saddle:?}"
        );
        // The outer quarter holds few corners (24): its mean is noisier.
        for q in 0..3 {
            assert!(
                edge.1[q].abs() < saddle.1[q].abs().max(0.001) && edge.1[q].abs() < 0.003,
                "{name}, quarter {q}: {edge:?} vs {saddle:?}"
            );
        }
        assert!(edge.1[3].abs() < 0.006, "{name}: {edge:?}");
    }
}

/// RMS error against the truth, and the mean radial error (outwards
/// positive) by quarter of the distance from the image centre to its
/// corner, px.
fn radial_error(cam: &CameraModel, views: &[View], edge_model: bool) -> (f64, [f64; 4]) {
    let opts = DetectOptions {
        edge_model,
        ..DetectOptions::default()
    };
    let ctr = Vector2::new(cam.width as f64 - 1.0, cam.height as f64 - 1.0) / 2.0;
    let (mut ss, mut n) = (0.0, 0usize);
    let mut bins = [(0.0f64, 0usize); 4];
    for v in views {
        let det = detect_checkerboard(&v.img, 7, 5, &opts).expect("found");
        let (_, rev) = match_orientation(&det, &v.truth);
        let k = v.truth.len();
        for (i, c) in det.corners.iter().enumerate() {
            let t = v.truth[if rev { k - 1 - i } else { i }];
            let e = c.px - t;
            ss += e.norm_squared();
            n += 1;
            let rv = t - ctr;
            let q = ((rv.norm() / ctr.norm() * 4.0) as usize).min(3);
            bins[q].0 += e.dot(&rv) / rv.norm().max(1e-9);
            bins[q].1 += 1;
        }
    }
    let mean = bins.map(|(s, c)| s / c.max(1) as f64);
    ((ss / n.max(1) as f64).sqrt(), mean)
}
