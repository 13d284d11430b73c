//! The enhanced (extended) unified camera model, EUCM (Khomutenko,
//! Garcia, Martinet, "An Enhanced Unified Camera Model", RA-L 2016; Kalibr
//! and Basalt `eucm`): the unified model with its sphere replaced by an
//! ellipsoid of shape `beta`. For `P = (x, y, z)`:
//!
//! ```text
//! d = sqrt(beta (x^2 + y^2) + z^2)
//! m = alpha d + (1 - alpha) z
//! u = fx x / m + cx,   v = fy y / m + cy
//! ```
//!
//! Parameters `[fx, fy, cx, cy, alpha, beta]`, `alpha` in `[0, 1]`, `beta >
//! 0`. A point projects when `z > -w d` with `w = alpha / (1 - alpha)` for
//! `alpha <= 0.5`, else `(1 - alpha) / alpha`. The inverse is closed form:
//! `r^2 = mx^2 + my^2` (`r^2 < 1 / (beta (2 alpha - 1))` when `alpha > 0.5`),
//! `mz = (1 - beta alpha^2 r^2) / (alpha sqrt(1 - (2 alpha - 1) beta r^2) +
//! 1 - alpha)`, ray along `(mx, my, mz)`; accepted only if it re-projects
//! within the tolerance.

use nalgebra::{Matrix2x3, RowVector3, SMatrix, Vector2};

use super::closed_form;
use super::lens::{Lens, LensSpec, Projection};
use super::{CameraError, CameraModel, MAX_PARAMS};
use crate::geometry::Vec3;

/// The EUCM model (see the module docs).
pub(super) struct Eucm;

/// `(alpha, beta)` of a camera, `None` outside the model's range.
fn coefficients(cam: &CameraModel) -> Option<(f64, f64)> {
    let (alpha, beta) = (cam.params[4], cam.params[5]);
    ((0.0..=1.0).contains(&alpha) && beta > 0.0).then_some((alpha, beta))
}

/// `w`: a ray projects when `z > -w d`.
fn w(alpha: f64) -> f64 {
    if alpha <= 0.5 {
        alpha / (1.0 - alpha)
    } else {
        (1.0 - alpha) / alpha
    }
}

/// The largest distorted normalised radius.
fn radius_limit(alpha: f64, beta: f64) -> f64 {
    if alpha > 0.5 {
        (1.0 / (beta * (2.0 * alpha - 1.0))).sqrt()
    } else {
        f64::INFINITY
    }
}

impl Lens for Eucm {
    const SPEC: LensSpec = LensSpec {
        name: "eucm",
        cli_name: "eucm",
        cli_aliases: &["extended-unified"],
        param_names: &["fx", "fy", "cx", "cy", "alpha", "beta"],
        hold_order: &[],
        starts: &[&[0.0, 1.0], &[0.6, 1.1]],
        pinhole_start: true,
        regularisation: 0.0,
    };

    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64> {
        closed_form::normalized_to_distorted(cam, xn, Self::project_with_jacobians)
    }

    fn project_with_jacobians(cam: &CameraModel, p: &Vec3) -> Option<Projection> {
        let (alpha, beta) = coefficients(cam)?;
        let (fx, fy) = (cam.fx(), cam.fy());
        let rho2 = p.x * p.x + p.y * p.y;
        let d = (beta * rho2 + p.z * p.z).sqrt();
        if d.is_nan() || d <= 0.0 || p.z <= -w(alpha) * d {
            return None;
        }
        let m = alpha * d + (1.0 - alpha) * p.z;
        if m.is_nan() || m <= 0.0 {
            return None;
        }
        let (mx, my) = (p.x / m, p.y / m);
        let uv = Vector2::new(fx * mx + cam.cx(), fy * my + cam.cy());
        let dd = RowVector3::new(beta * p.x, beta * p.y, p.z) / d;
        let dm = dd * alpha + RowVector3::new(0.0, 0.0, 1.0 - alpha);
        let mut jpt = Matrix2x3::zeros();
        jpt.set_row(0, &((RowVector3::new(1.0, 0.0, 0.0) - dm * mx) * (fx / m)));
        jpt.set_row(1, &((RowVector3::new(0.0, 1.0, 0.0) - dm * my) * (fy / m)));
        let dm_dalpha = d - p.z;
        let dm_dbeta = alpha * rho2 / (2.0 * d);
        let mut jp = SMatrix::<f64, 2, MAX_PARAMS>::zeros();
        jp[(0, 0)] = mx;
        jp[(1, 1)] = my;
        jp[(0, 2)] = 1.0;
        jp[(1, 3)] = 1.0;
        for (col, dm_dq) in [(4, dm_dalpha), (5, dm_dbeta)] {
            jp[(0, col)] = -fx * mx * dm_dq / m;
            jp[(1, col)] = -fy * my * dm_dq / m;
        }
        Some((uv, jpt, jp))
    }

    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        let (alpha, beta) = coefficients(cam)?;
        let r2 = target.norm_squared();
        let k = 1.0 - (2.0 * alpha - 1.0) * beta * r2;
        if k.is_nan() || k < 0.0 {
            return None;
        }
        let mz = (1.0 - beta * alpha * alpha * r2) / (alpha * k.sqrt() + 1.0 - alpha);
        let ray = Vec3::new(target.x, target.y, mz);
        closed_form::accept(cam, ray, target, tol, Self::project_with_jacobians)
    }

    /// Every radius below `1 / sqrt(beta (2 alpha - 1))` (any for `alpha <=
    /// 0.5`) is the image of one ray in the valid region.
    fn one_to_one_to(cam: &CameraModel, needed: f64) -> Result<(), CameraError> {
        closed_form::one_to_one_to(
            cam,
            needed,
            coefficients(cam).map(|(a, b)| radius_limit(a, b)),
        )
    }

    fn out_of_range(cam: &CameraModel) -> Option<(&'static str, f64, &'static str)> {
        let (alpha, beta) = (cam.params[4], cam.params[5]);
        if !(0.0..=1.0).contains(&alpha) {
            return Some(("alpha", alpha, "[0, 1]"));
        }
        (beta.is_nan() || beta <= 0.0).then_some(("beta", beta, "(0, inf)"))
    }

    /// The edge of the valid region, `z = -w d` on the unit sphere:
    /// `cos^2 theta = w^2 beta / (1 - w^2 + w^2 beta)` on the far side (pi
    /// when no such angle exists).
    fn max_angle(cam: &CameraModel) -> f64 {
        let Some((alpha, beta)) = coefficients(cam) else {
            return 0.0;
        };
        let w2 = w(alpha).powi(2);
        let c2 = w2 * beta / (1.0 - w2 + w2 * beta);
        if (0.0..1.0).contains(&c2) {
            (-c2.sqrt()).acos()
        } else {
            std::f64::consts::PI
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{eucm_cam, grid_round_trip};
    use super::*;

    #[test]
    fn round_trip_eucm() {
        let cam = eucm_cam();
        let (err, ok, bad) = grid_round_trip(&cam, 2.0);
        let (h, v) = cam.field_of_view_deg();
        eprintln!(
            "eucm: max round-trip {err:.3e} px over {ok} px ({bad} refused), fov {h:.1} x {v:.1} deg"
        );
        assert_eq!(bad, 0);
        assert!(err < 1e-10, "{err}");
        cam.radial_distortion_is_monotonic().unwrap();
    }

    #[test]
    fn the_unified_model_is_eucm_with_beta_one() {
        // beta = 1: the unified (Mei) model, z / (alpha |P| + (1 - alpha) z)
        // on the axis plane.
        let cam = CameraModel::new(
            crate::camera::LensModel::Eucm,
            640,
            480,
            300.0,
            300.0,
            319.5,
            239.5,
            &[0.6, 1.0],
        )
        .unwrap();
        let p = Vec3::new(0.3, -0.2, 0.5);
        let m = 0.6 * p.norm() + 0.4 * p.z;
        let uv = cam.project(&p).unwrap();
        assert!((uv.x - (300.0 * p.x / m + 319.5)).abs() < 1e-12);
        assert!((uv.y - (300.0 * p.y / m + 239.5)).abs() < 1e-12);
        let e = cam.radial_distortion_is_monotonic();
        assert!(e.is_ok(), "{e:?}");
    }
}
