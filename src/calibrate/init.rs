//! Closed-form starting points: homographies, Zhang's intrinsics, board
//! poses from homographies, and a focal-length sweep for lenses where
//! Zhang's pinhole assumption is too far off (fisheye).

use nalgebra::{DMatrix, Matrix3, SymmetricEigen, Vector2};

use crate::camera::{CameraModel, LensModel};
use crate::geometry::{Iso3, Vec3};

/// A planar homography `x ~ H (X, Y, 1)`, scaled to `H[2][2] = 1`: the
/// normalised DLT of [`crate::calibrate::pnp::homography`]. `None` for
/// fewer than 4 points or a degenerate (e.g. collinear) configuration.
pub fn homography(plane: &[Vector2<f64>], image: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    let hm = crate::calibrate::pnp::homography(plane, image).ok()?;
    let s = hm[(2, 2)];
    let out = if s.abs() > 1e-12 { hm / s } else { hm };
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// Pinhole intrinsics `(fx, fy, cx, cy)` from three or more homographies
/// (Zhang 2000, with zero skew imposed as one more equation). `None` when
/// the views do not determine them (e.g. all fronto-parallel or parallel
/// to each other).
pub fn zhang_intrinsics(homographies: &[Matrix3<f64>]) -> Option<[f64; 4]> {
    if homographies.len() < 2 {
        return None;
    }
    let v = |h: &Matrix3<f64>, i: usize, j: usize| {
        let hi = h.column(i);
        let hj = h.column(j);
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    let rows = 2 * homographies.len() + 1;
    let mut a = DMatrix::<f64>::zeros(rows, 6);
    for (k, h) in homographies.iter().enumerate() {
        // Scale each homography so that the equations are comparable.
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let v12 = v(&h, 0, 1);
        let v11 = v(&h, 0, 0);
        let v22 = v(&h, 1, 1);
        for c in 0..6 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0, weighted like one view.
    a[(rows - 1, 1)] = 1.0;
    let ata = a.transpose() * &a;
    let eig = SymmetricEigen::new(ata);
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    let b = eig.eigenvectors.column(k);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den.abs() < 1e-300 || b11.abs() < 1e-300 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if alpha2.is_nan() || beta2.is_nan() || alpha2 <= 0.0 || beta2 <= 0.0 {
        return None;
    }
    let alpha = alpha2.sqrt();
    let beta = beta2.sqrt();
    let gamma = -b12 * alpha2 * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha2 / lambda;
    let out = [alpha, beta, u0, v0];
    out.iter().all(|x| x.is_finite()).then_some(out)
}

/// Board pose from observed corners through a known lens: the pixels are
/// unprojected and a homography in normalised coordinates is decomposed
/// ([`crate::calibrate::pnp::homography_pose`]). `None` when the corners do not fix a
/// pose (too few, collinear, behind the camera).
pub fn board_pose(
    camera: &CameraModel,
    board_points: &[Vec3],
    pixels: &[Vector2<f64>],
) -> Option<Iso3> {
    crate::calibrate::pnp::homography_pose(
        camera,
        board_points,
        pixels,
        &crate::calibrate::pnp::PnpOptions::default(),
    )
    .ok()
}

/// A view's corners: board points and pixels, matched by index.
pub struct ViewPoints<'a> {
    /// Board-frame points, metres.
    pub board: &'a [Vec3],
    /// Observed pixels.
    pub pixels: &'a [Vector2<f64>],
}

/// RMS reprojection error (px) of `camera` on views whose poses come from
/// [`board_pose`]; `None` if any view fails.
pub fn rms_with_homography_poses(camera: &CameraModel, views: &[ViewPoints<'_>]) -> Option<f64> {
    let mut sq = 0.0;
    let mut n = 0usize;
    for v in views {
        let pose = board_pose(camera, v.board, v.pixels)?;
        for (p, uv) in v.board.iter().zip(v.pixels) {
            let q = camera.project(&(pose * nalgebra::Point3::from(*p)).coords)?;
            sq += (q - uv).norm_squared();
            n += 1;
        }
    }
    (n > 0).then(|| (sq / n as f64).sqrt())
}

/// A starting camera for `lens`: Zhang's closed form on pixel homographies
/// (models whose first start is the pinhole), and a sweep of focal lengths
/// with the principal point at the image centre from each of the model's
/// distortion starts ([`LensModel::starts`]); the candidate with the lowest
/// reprojection error (poses from homographies) wins. Returns the camera
/// and its RMS.
pub fn initial_camera(
    lens: LensModel,
    width: u32,
    height: u32,
    views: &[ViewPoints<'_>],
) -> Option<(CameraModel, f64)> {
    let cx = (width as f64 - 1.0) / 2.0;
    let cy = (height as f64 - 1.0) / 2.0;
    let mut candidates: Vec<CameraModel> = Vec::new();
    if lens.pinhole_start() {
        let hs: Vec<Matrix3<f64>> = views
            .iter()
            .filter_map(|v| {
                let plane: Vec<Vector2<f64>> =
                    v.board.iter().map(|p| Vector2::new(p.x, p.y)).collect();
                homography(&plane, v.pixels)
            })
            .collect();
        if hs.len() >= 3
            && let Some([fx, fy, u0, v0]) = zhang_intrinsics(&hs)
            && let Ok(c) = CameraModel::new(lens, width, height, fx, fy, u0, v0, lens.starts()[0])
        {
            candidates.push(c);
        }
    }
    let diag = (width as f64).hypot(height as f64);
    for start in lens.starts() {
        for k in 0..32 {
            let f = diag * 0.1 * (40.0_f64).powf(k as f64 / 31.0);
            if let Ok(c) = CameraModel::new(lens, width, height, f, f, cx, cy, start) {
                candidates.push(c);
            }
        }
    }
    // Rank the candidates on a few views spread over the set: the start
    // only has to be in the basin; the solver does the rest.
    let step = views.len().div_ceil(6).max(1);
    let probe: Vec<ViewPoints<'_>> = views
        .iter()
        .step_by(step)
        .map(|v| ViewPoints {
            board: v.board,
            pixels: v.pixels,
        })
        .collect();
    candidates
        .into_iter()
        .filter_map(|c| rms_with_homography_poses(&c, &probe).map(|r| (c, r)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::iso_from_rotvec;

    fn grid() -> Vec<Vec3> {
        (0..54)
            .map(|i| Vec3::new((i % 9) as f64 * 0.025, (i / 9) as f64 * 0.025, 0.0))
            .collect()
    }

    fn views_for(cam: &CameraModel) -> Vec<(Iso3, Vec<Vector2<f64>>)> {
        let poses = [
            ([0.3, -0.2, 0.05], [-0.1, -0.06, 0.5]),
            ([-0.25, 0.3, 0.1], [-0.12, -0.05, 0.45]),
            ([0.1, 0.4, -0.2], [-0.08, -0.07, 0.55]),
            ([-0.4, -0.1, 0.3], [-0.1, -0.02, 0.6]),
        ];
        poses
            .iter()
            .map(|(r, t)| {
                let pose = iso_from_rotvec(&Vec3::from(*r), &Vec3::from(*t));
                let px = grid()
                    .iter()
                    .map(|p| {
                        cam.project(&(pose * nalgebra::Point3::from(*p)).coords)
                            .unwrap()
                    })
                    .collect();
                (pose, px)
            })
            .collect()
    }

    #[test]
    fn zhang_and_homography_poses_are_exact_without_distortion() {
        let cam = CameraModel::new(
            LensModel::BrownConrady,
            640,
            480,
            530.0,
            525.0,
            330.0,
            242.0,
            &[0.0; 5],
        )
        .unwrap();
        let views = views_for(&cam);
        let board = grid();
        let hs: Vec<_> = views
            .iter()
            .map(|(_, px)| {
                let plane: Vec<_> = board.iter().map(|p| Vector2::new(p.x, p.y)).collect();
                homography(&plane, px).unwrap()
            })
            .collect();
        let k = zhang_intrinsics(&hs).unwrap();
        for (a, b) in k.iter().zip([530.0, 525.0, 330.0, 242.0]) {
            assert!((a - b).abs() < 1e-6, "{k:?}");
        }
        for (pose, px) in &views {
            let est = board_pose(&cam, &board, px).unwrap();
            let (deg, m) = crate::geometry::pose_distance(pose, &est);
            assert!(deg < 1e-7 && m < 1e-9, "{deg} deg {m} m");
        }
    }

    #[test]
    fn degenerate_points_give_none() {
        let line: Vec<_> = (0..6).map(|i| Vector2::new(i as f64, 0.0)).collect();
        assert!(homography(&line, &line).is_none());
        assert!(homography(&line[..3], &line[..3]).is_none());
        assert!(zhang_intrinsics(&[Matrix3::identity()]).is_none());
    }

    #[test]
    fn focal_sweep_finds_a_fisheye() {
        let cam = CameraModel::new(
            LensModel::KannalaBrandt,
            320,
            200,
            170.0,
            170.0,
            161.0,
            98.0,
            &[0.02, -0.006, 0.001, -0.0002],
        )
        .unwrap();
        let views = views_for(&cam);
        let board = grid();
        let vp: Vec<_> = views
            .iter()
            .map(|(_, px)| ViewPoints {
                board: &board,
                pixels: px,
            })
            .collect();
        let (c, rms) = initial_camera(LensModel::KannalaBrandt, 320, 200, &vp).unwrap();
        assert!((c.fx() / 170.0 - 1.0).abs() < 0.15, "fx {}", c.fx());
        assert!(rms < 5.0, "rms {rms}");
    }
}
