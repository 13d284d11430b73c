//! The double sphere lens model (Usenko, Demmel, Cremers, "The Double
//! Sphere Camera Model", 3DV 2018; Kalibr and Basalt `ds`): a point is
//! projected onto a unit sphere, then onto a second one shifted by `xi`
//! along the axis, then onto the image plane through a pinhole shifted by
//! `alpha / (1 - alpha)`. For `P = (x, y, z)`:
//!
//! ```text
//! d1 = |P|,   zeta = xi d1 + z,   d2 = sqrt(x^2 + y^2 + zeta^2)
//! m = alpha d2 + (1 - alpha) zeta
//! u = fx x / m + cx,   v = fy y / m + cy
//! ```
//!
//! Parameters `[fx, fy, cx, cy, xi, alpha]`, `alpha` in `[0, 1]`. A point
//! projects when `z > -w2 d1` (eq. 43 of the paper) with `w1 = alpha / (1 -
//! alpha)` for `alpha <= 0.5`, else `(1 - alpha) / alpha`, and `w2 = (w1 +
//! xi) / sqrt(2 w1 xi + xi^2 + 1)`. The inverse is closed form (eq. 47-50):
//! `r^2 = mx^2 + my^2` (`r^2 < 1 / (2 alpha - 1)` when `alpha > 0.5`),
//! `mz = (1 - alpha^2 r^2) / (alpha sqrt(1 - (2 alpha - 1) r^2) + 1 -
//! alpha)`, ray `= (mz xi + sqrt(mz^2 + (1 - xi^2) r^2)) / (mz^2 + r^2) (mx,
//! my, mz) - (0, 0, xi)`; accepted only if it re-projects within the
//! tolerance.

use nalgebra::{Matrix2x3, RowVector3, SMatrix, Vector2};

use super::closed_form;
use super::lens::{Lens, LensSpec, Projection};
use super::{CameraError, CameraModel, MAX_PARAMS};
use crate::geometry::Vec3;

/// The double sphere model (see the module docs).
pub(super) struct DoubleSphere;

/// `(xi, alpha)` of a camera, `None` outside the model's range: `alpha` in
/// `[0, 1]`, `xi` in `(-1, 1]` (the range the paper's valid region, eq. 43,
/// is derived for; beyond `xi = 1` the mapping folds inside it).
fn coefficients(cam: &CameraModel) -> Option<(f64, f64)> {
    let (xi, alpha) = (cam.params[4], cam.params[5]);
    ((0.0..=1.0).contains(&alpha) && xi > -1.0 && xi <= 1.0).then_some((xi, alpha))
}

/// `w2` of eq. 43: a ray projects when `z > -w2 |P|`.
fn w2(xi: f64, alpha: f64) -> f64 {
    let w1 = if alpha <= 0.5 {
        alpha / (1.0 - alpha)
    } else {
        (1.0 - alpha) / alpha
    };
    (w1 + xi) / (2.0 * w1 * xi + xi * xi + 1.0).sqrt()
}

/// The largest distorted normalised radius (`r^2 < 1 / (2 alpha - 1)`).
fn radius_limit(alpha: f64) -> f64 {
    if alpha > 0.5 {
        (1.0 / (2.0 * alpha - 1.0)).sqrt()
    } else {
        f64::INFINITY
    }
}

impl Lens for DoubleSphere {
    const SPEC: LensSpec = LensSpec {
        name: "double-sphere",
        cli_name: "double-sphere",
        cli_aliases: &["ds"],
        param_names: &["fx", "fy", "cx", "cy", "xi", "alpha"],
        hold_order: &[],
        starts: &[&[0.0, 0.0], &[-0.2, 0.6]],
        pinhole_start: true,
        regularisation: 0.0,
    };

    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64> {
        closed_form::normalized_to_distorted(cam, xn, Self::project_with_jacobians)
    }

    fn project_with_jacobians(cam: &CameraModel, p: &Vec3) -> Option<Projection> {
        let (xi, alpha) = coefficients(cam)?;
        let (fx, fy) = (cam.fx(), cam.fy());
        let d1 = p.norm();
        if d1.is_nan() || d1 <= 0.0 || p.z <= -w2(xi, alpha) * d1 {
            return None;
        }
        let zeta = xi * d1 + p.z;
        let d2 = (p.x * p.x + p.y * p.y + zeta * zeta).sqrt();
        let m = alpha * d2 + (1.0 - alpha) * zeta;
        if m.is_nan() || m <= 0.0 {
            return None;
        }
        let (mx, my) = (p.x / m, p.y / m);
        let uv = Vector2::new(fx * mx + cam.cx(), fy * my + cam.cy());
        // Chain rule through zeta, d2 and m.
        let dd1 = p.transpose() / d1;
        let dzeta = dd1 * xi + RowVector3::new(0.0, 0.0, 1.0);
        let dd2 = (RowVector3::new(p.x, p.y, 0.0) + dzeta * zeta) / d2;
        let dm = dd2 * alpha + dzeta * (1.0 - alpha);
        let mut jpt = Matrix2x3::zeros();
        jpt.set_row(0, &((RowVector3::new(1.0, 0.0, 0.0) - dm * mx) * (fx / m)));
        jpt.set_row(1, &((RowVector3::new(0.0, 1.0, 0.0) - dm * my) * (fy / m)));
        let dm_dxi = alpha * zeta * d1 / d2 + (1.0 - alpha) * d1;
        let dm_dalpha = d2 - zeta;
        let mut jp = SMatrix::<f64, 2, MAX_PARAMS>::zeros();
        jp[(0, 0)] = mx;
        jp[(1, 1)] = my;
        jp[(0, 2)] = 1.0;
        jp[(1, 3)] = 1.0;
        for (col, dm_dq) in [(4, dm_dxi), (5, dm_dalpha)] {
            jp[(0, col)] = -fx * mx * dm_dq / m;
            jp[(1, col)] = -fy * my * dm_dq / m;
        }
        Some((uv, jpt, jp))
    }

    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        let (xi, alpha) = coefficients(cam)?;
        let r2 = target.norm_squared();
        let k = 1.0 - (2.0 * alpha - 1.0) * r2;
        if k.is_nan() || k < 0.0 {
            return None;
        }
        let mz = (1.0 - alpha * alpha * r2) / (alpha * k.sqrt() + 1.0 - alpha);
        let disc = mz * mz + (1.0 - xi * xi) * r2;
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let s = (mz * xi + disc.sqrt()) / (mz * mz + r2);
        let ray = Vec3::new(s * target.x, s * target.y, s * mz - xi);
        closed_form::accept(cam, ray, target, tol, Self::project_with_jacobians)
    }

    /// Every radius below `1 / sqrt(2 alpha - 1)` (any for `alpha <= 0.5`)
    /// is the image of one ray in the valid region.
    fn one_to_one_to(cam: &CameraModel, needed: f64) -> Result<(), CameraError> {
        closed_form::one_to_one_to(cam, needed, coefficients(cam).map(|(_, a)| radius_limit(a)))
    }

    fn out_of_range(cam: &CameraModel) -> Option<(&'static str, f64, &'static str)> {
        let (xi, alpha) = (cam.params[4], cam.params[5]);
        if !(xi > -1.0 && xi <= 1.0) {
            return Some(("xi", xi, "(-1, 1]"));
        }
        (!(0.0..=1.0).contains(&alpha)).then_some(("alpha", alpha, "[0, 1]"))
    }

    /// `acos(-w2)`: the edge of the valid region (pi when `w2 >= 1`).
    fn max_angle(cam: &CameraModel) -> f64 {
        coefficients(cam).map_or(0.0, |(xi, a)| (-w2(xi, a)).clamp(-1.0, 1.0).acos())
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{ds_cam, grid_round_trip};
    use super::*;

    #[test]
    fn round_trip_double_sphere() {
        let cam = ds_cam();
        let (err, ok, bad) = grid_round_trip(&cam, 2.0);
        let (h, v) = cam.field_of_view_deg();
        eprintln!(
            "double sphere: max round-trip {err:.3e} px over {ok} px ({bad} refused), fov {h:.1} x {v:.1} deg"
        );
        assert_eq!(bad, 0);
        assert!(err < 1e-10, "{err}");
        cam.radial_distortion_is_monotonic().unwrap();
        assert!(h > 140.0, "{h}");
    }

    #[test]
    fn pixels_past_the_limit_are_refused() {
        // alpha 0.8: r_d < 1 / sqrt(0.6) = 1.291 on the normalised plane.
        let cam = CameraModel::new(
            crate::camera::LensModel::DoubleSphere,
            1000,
            1000,
            100.0,
            100.0,
            499.5,
            499.5,
            &[-0.1, 0.8],
        )
        .unwrap();
        let limit = radius_limit(0.8);
        assert!(
            cam.unproject(&Vector2::new(499.5 + 100.0 * limit * 0.999, 499.5))
                .is_ok()
        );
        assert!(
            cam.unproject(&Vector2::new(499.5 + 100.0 * limit * 1.001, 499.5))
                .is_err()
        );
        let e = cam.radial_distortion_is_monotonic().unwrap_err();
        assert!(matches!(e, CameraError::DistortionFolds { .. }), "{e}");
    }
}
