//! Tests of the camera models shared by every lens: fixtures, agreement
//! with OpenCV's `calibrateCamera` on the reference data, and (in the
//! submodules) projection/Jacobian agreement and the model API. Per-model
//! round trips are next to their model.

use super::*;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod model;
mod projection;

pub(super) fn left_cam() -> CameraModel {
    crate::testdata::opencv_left_camera()
}

pub(super) fn hand_cam() -> CameraModel {
    CameraModel::new(
        LensModel::BrownConrady,
        320,
        200,
        200.0,
        200.0,
        159.5,
        99.5,
        &[-0.3, 0.0, 0.0, 0.0, 0.0],
    )
    .unwrap()
}

pub(super) fn kb_cam() -> CameraModel {
    CameraModel::new(
        LensModel::KannalaBrandt,
        1280,
        960,
        330.0,
        330.0,
        639.5,
        479.5,
        &[0.05, -0.01, 0.002, -0.0005],
    )
    .unwrap()
}

/// A wide fisheye whose valid region covers the whole frame (corners at
/// about 115 degrees off axis).
pub(super) fn kb_wide() -> CameraModel {
    CameraModel::new(
        LensModel::KannalaBrandt,
        848,
        800,
        286.0,
        286.2,
        421.3,
        399.1,
        &[0.02, -0.003, 0.0005, -0.00005],
    )
    .unwrap()
}

pub(super) fn rational_cam() -> CameraModel {
    crate::testdata::opencv_rational_lens()
}

pub(super) fn ds_cam() -> CameraModel {
    crate::testdata::closed_form_fisheye(LensModel::DoubleSphere, 1280, 1024, 400.0)
}

pub(super) fn eucm_cam() -> CameraModel {
    crate::testdata::closed_form_fisheye(LensModel::Eucm, 1280, 1024, 400.0)
}

/// Every model's fixtures.
pub(super) fn every_lens() -> [CameraModel; 7] {
    [
        left_cam(),
        hand_cam(),
        kb_cam(),
        kb_wide(),
        rational_cam(),
        ds_cam(),
        eucm_cam(),
    ]
}

/// Unprojects a dense grid and re-projects. Returns (max px error, number
/// of pixels that unprojected, number that errored).
pub(super) fn grid_round_trip(cam: &CameraModel, step: f64) -> (f64, usize, usize) {
    let mut max_err: f64 = 0.0;
    let (mut ok, mut bad) = (0, 0);
    let mut v = -0.5;
    while v <= cam.height as f64 - 0.5 {
        let mut u = -0.5;
        while u <= cam.width as f64 - 0.5 {
            let uv = Vector2::new(u, v);
            match cam.unproject(&uv) {
                Ok(b) => {
                    assert!((b.norm() - 1.0).abs() < 1e-14);
                    let back = cam
                        .project(&b)
                        .unwrap_or_else(|| panic!("{uv:?} unprojected but does not project"));
                    let err = (back - uv).norm();
                    // Also at another depth.
                    let back2 = cam.project(&(b * 3.7)).unwrap();
                    max_err = max_err.max(err).max((back2 - uv).norm());
                    ok += 1;
                }
                Err(e) => {
                    assert!(matches!(e, CameraError::UnprojectDidNotConverge { .. }));
                    bad += 1;
                }
            }
            u += step;
        }
        v += step;
    }
    (max_err, ok, bad)
}

/// A point in front whose pixel is valid: uniform over the image, or
/// (corner_bias) near an image corner, moving towards the centre until
/// the pixel is in the invertible region.
pub(super) fn random_valid_point(
    cam: &CameraModel,
    rng: &mut ChaCha8Rng,
    corner_bias: bool,
) -> Vec3 {
    for attempt in 0.. {
        let (w, h) = (cam.width as f64, cam.height as f64);
        let reach = 0.1 + 0.01 * attempt as f64;
        let uv = if corner_bias && reach < 1.0 {
            let cu = if rng.random::<bool>() { -0.5 } else { w - 0.5 };
            let cv = if rng.random::<bool>() { -0.5 } else { h - 0.5 };
            Vector2::new(
                cu + (w / 2.0 - cu) * rng.random::<f64>() * reach,
                cv + (h / 2.0 - cv) * rng.random::<f64>() * reach,
            )
        } else {
            Vector2::new(
                rng.random_range(-0.5..w - 0.5),
                rng.random_range(-0.5..h - 0.5),
            )
        };
        if let Ok(b) = cam.unproject(&uv) {
            return b * rng.random_range(0.05..20.0);
        }
        assert!(attempt < 100_000, "no valid pixel found");
    }
    unreachable!()
}

// ------------------------------------------------------------------
// Agreement with OpenCV's calibrateCamera on the reference data.
// ------------------------------------------------------------------

fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("expected an array, got {v}"))
        .iter()
        .map(|x| {
            x.as_f64()
                .unwrap_or_else(|| panic!("expected a number, got {x}"))
        })
        .collect()
}

/// Returns the largest relative and absolute difference of per-view RMS.
fn check_opencv_set(d: &serde_json::Value, set: &str, cam_key: &str) -> (f64, f64) {
    let m = &d[cam_key];
    let cal = &m["calibration"]["default_5coef"];
    let size = f64s(&m["image_size"]);
    let pattern = f64s(&m["pattern_inner"]);
    let nx = pattern[0] as usize;
    let square = m["square"].as_f64().unwrap();
    let k: Vec<Vec<f64>> = cal["K"].as_array().unwrap().iter().map(f64s).collect();
    assert_eq!(k[0][1], 0.0, "OpenCV K has skew");
    let dist = f64s(&cal["dist"]);
    let cam = CameraModel::new(
        LensModel::BrownConrady,
        size[0] as u32,
        size[1] as u32,
        k[0][0],
        k[1][1],
        k[0][2],
        k[1][2],
        &dist,
    )
    .unwrap();
    let views = m["views_used"].as_array().unwrap();
    let rvecs = cal["rvecs"].as_array().unwrap();
    let tvecs = cal["tvecs"].as_array().unwrap();
    let per_view = f64s(&cal["per_view_rms"]);
    assert_eq!(views.len(), rvecs.len());
    assert_eq!(views.len(), per_view.len());
    let (mut worst_rel, mut worst_abs): (f64, f64) = (0.0, 0.0);
    let (mut total_sq, mut total_n) = (0.0, 0usize);
    for (i, view) in views.iter().enumerate() {
        let name = view.as_str().unwrap();
        let corners = m["per_image"][name]["corners_subpix"].as_array().unwrap();
        let r = f64s(&rvecs[i]);
        let t = f64s(&tvecs[i]);
        let rot = Rotation3::from_scaled_axis(Vector3::new(r[0], r[1], r[2]));
        let t = Vec3::new(t[0], t[1], t[2]);
        let mut sq = 0.0;
        for (j, c) in corners.iter().enumerate() {
            let c = f64s(c);
            let board = Vec3::new((j % nx) as f64 * square, (j / nx) as f64 * square, 0.0);
            let p = rot * board + t;
            let uv = cam.project(&p).unwrap();
            sq += (uv - Vector2::new(c[0], c[1])).norm_squared();
        }
        total_sq += sq;
        total_n += corners.len();
        let rms = (sq / corners.len() as f64).sqrt();
        let diff = (rms - per_view[i]).abs();
        worst_abs = worst_abs.max(diff);
        worst_rel = worst_rel.max(diff / per_view[i]);
        assert!(
            diff <= 1e-4 * per_view[i].max(0.1),
            "{set}.{cam_key} {name}: our per-view RMS {rms} vs OpenCV {}",
            per_view[i]
        );
    }
    let rms = (total_sq / total_n as f64).sqrt();
    let cv_rms = cal["rms"].as_f64().unwrap();
    assert!((rms - cv_rms).abs() < 1e-4 * cv_rms, "{rms} vs {cv_rms}");
    eprintln!(
        "{set}.{cam_key}: per-view RMS max diff {worst_abs:.2e} px (rel {worst_rel:.2e}); overall {rms:.6} vs {cv_rms:.6}"
    );
    (worst_rel, worst_abs)
}

#[test]
fn agrees_with_opencv_projection() {
    let samples = crate::testdata::opencv_reference("opencv_samples_stereo")
        .expect("the OpenCV samples' figures are vendored");
    check_opencv_set(&samples, "opencv_samples_stereo", "left");
    check_opencv_set(&samples, "opencv_samples_stereo", "right");
    if let Some(fisheye) = crate::testdata::opencv_reference("fisheye_11x8_1280x960") {
        check_opencv_set(&fisheye, "fisheye_11x8_1280x960", "mono");
    }
}
