//! Point, pixel and ray agreement of every lens model, and the analytic
//! Jacobians against finite differences.

use super::*;
use crate::camera::opencv_plane::Plane;

#[test]
fn point_pixel_ray_agreement() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for cam in every_lens() {
        let mut max_ang: f64 = 0.0;
        let mut n = 0;
        while n < 3000 {
            let p = Vec3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-0.5..3.0),
            );
            let Some(uv) = cam.project(&p) else { continue };
            // Pixels absurdly far outside the image (beyond 10 image
            // widths) are not this test's business.
            if (uv - Vector2::new(cam.cx(), cam.cy())).norm() > 10.0 * cam.width as f64 {
                continue;
            }
            // The OpenCV models project points beyond their fold too (as
            // OpenCV does), where two rays share a pixel; those are not
            // images the inverse can return. One to one: the radial mapping
            // increasing and the distortion Jacobian's determinant positive
            // all along the ray's radial line from the axis.
            let rational = cam.lens == LensModel::OpencvRational;
            if matches!(
                cam.lens,
                LensModel::BrownConrady | LensModel::OpencvRational
            ) {
                let plane = Plane::of(&cam, rational);
                let xn = Vector2::new(p.x / p.z, p.y / p.z);
                let folded = (1..=200).any(|i| {
                    let x = xn * (i as f64 / 200.0);
                    plane.distort(x.x, x.y).1.determinant() <= 0.0
                });
                if folded || !plane.radial().increasing_up_to(xn.norm()) {
                    continue;
                }
            }
            let b = cam
                .unproject(&uv)
                .unwrap_or_else(|e| panic!("{p:?} -> {uv:?}: {e}"));
            let ang = b.cross(&(p / p.norm())).norm().asin();
            max_ang = max_ang.max(ang);
            n += 1;
        }
        eprintln!("{:?} max ray angle error {max_ang:.2e} rad", cam.lens);
        assert!(max_ang < 1e-12, "{max_ang}");
    }
}

#[test]
fn jacobians_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst_p: f64 = 0.0;
    let mut worst_k: f64 = 0.0;
    let mut worst_k_at = String::new();
    for cam in every_lens() {
        let np = cam.lens.num_params();
        let mut points: Vec<Vec3> = (0..400)
            .map(|i| random_valid_point(&cam, &mut rng, i % 2 == 0))
            .collect();
        // On and next to the optical axis.
        points.push(Vec3::new(0.0, 0.0, 1.3));
        points.push(Vec3::new(1e-13, -2e-13, 0.7));
        points.push(Vec3::new(1e-5, 3e-6, 0.9));
        for p in &points {
            let (uv, jp, jk) = cam.project_with_jacobians(p).unwrap();
            assert_eq!(uv, cam.project(p).unwrap());
            for col in np..MAX_PARAMS {
                assert_eq!(jk.column(col).norm(), 0.0);
            }
            let h = 1e-5 * p.norm();
            for k in 0..3 {
                let mut dp = Vec3::zeros();
                dp[k] = h;
                let (Some(a), Some(b)) = (cam.project(&(p + dp)), cam.project(&(p - dp))) else {
                    continue;
                };
                let fd = (a - b) / (2.0 * h);
                let an = jp.column(k).into_owned();
                let scale = jp.norm();
                let rel = (fd - an).norm() / scale;
                worst_p = worst_p.max(rel);
                assert!(
                    rel < 1e-6,
                    "{:?} d/dp{k} at {p:?}: fd {fd} an {an}",
                    cam.lens
                );
            }
            for k in 0..np {
                let pk = cam.params[k];
                // The pixel is linear in every parameter except through
                // the validity check, so a large step has no truncation
                // error and little rounding noise.
                let h = 1e-4 * pk.abs().max(1.0);
                let mut plus = cam.params;
                plus[k] += h;
                let mut minus = cam.params;
                minus[k] -= h;
                let (Some(a), Some(b)) = (
                    cam.with_params(&plus).project(p),
                    cam.with_params(&minus).project(p),
                ) else {
                    continue;
                };
                let fd = (a - b) / (2.0 * h);
                let an = jk.column(k).into_owned();
                let rel = (fd - an).norm() / an.norm().max(1e-3);
                if rel > worst_k {
                    worst_k = rel;
                    worst_k_at = format!("{} d/d{} at {p:?}", cam.lens, cam.lens.param_names()[k]);
                }
                assert!(
                    rel < 1e-6,
                    "{:?} d/d{} at {p:?}: fd {fd} an {an}",
                    cam.lens,
                    cam.lens.param_names()[k]
                );
            }
        }
    }
    eprintln!(
        "FD: worst relative error d/dp {worst_p:.2e}, d/dparams {worst_k:.2e} ({worst_k_at})"
    );
}

#[test]
fn behind_and_degenerate_points() {
    for cam in [
        left_cam(),
        kb_cam(),
        kb_wide(),
        rational_cam(),
        ds_cam(),
        eucm_cam(),
    ] {
        assert!(cam.project(&Vec3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.project(&Vec3::new(0.0, 0.0, 0.0)).is_none());
        assert!(cam.project(&Vec3::new(f64::NAN, 0.0, 1.0)).is_none());
        assert!(
            cam.project_with_jacobians(&Vec3::new(0.0, 0.0, -1.0))
                .is_none()
        );
    }
    let cam = left_cam();
    assert!(cam.project(&Vec3::new(0.1, 0.1, -1.0)).is_none());
    assert!(cam.project(&Vec3::new(0.1, 0.1, 1e-10)).is_none());
    // KB at 100 degrees: beyond the fold of kb_cam (about 120 deg is
    // still valid), valid for the wide lens; at 179.9 deg neither.
    let a = 100f64.to_radians();
    assert!(
        kb_cam()
            .project(&Vec3::new(a.sin(), 0.0, a.cos()))
            .is_some()
    );
    let a = 150f64.to_radians();
    assert!(
        kb_cam()
            .project(&Vec3::new(a.sin(), 0.0, a.cos()))
            .is_none()
    );
    let a = 179.9f64.to_radians();
    assert!(
        kb_wide()
            .project(&Vec3::new(a.sin(), 0.0, a.cos()))
            .is_none()
    );
}

#[test]
fn undistort_and_normalized_agree_with_project() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for cam in [
        left_cam(),
        hand_cam(),
        kb_cam(),
        rational_cam(),
        ds_cam(),
        eucm_cam(),
    ] {
        for _ in 0..500 {
            let p = random_valid_point(&cam, &mut rng, false);
            if p.z <= 0.05 * p.norm() {
                continue;
            }
            let uv = cam.project(&p).unwrap();
            let xn = Vector2::new(p.x / p.z, p.y / p.z);
            let d = cam.normalized_to_distorted(&xn);
            let uv2 = Vector2::new(cam.fx() * d.x + cam.cx(), cam.fy() * d.y + cam.cy());
            assert!((uv - uv2).norm() < 1e-9, "{uv} vs {uv2}");
            let ideal = cam.undistort_pixel(&uv).unwrap();
            let want = Vector2::new(cam.fx() * xn.x + cam.cx(), cam.fy() * xn.y + cam.cy());
            assert!(
                (ideal - want).norm() < 1e-8 * (1.0 + xn.norm()),
                "{ideal} vs {want}"
            );
        }
    }
}
