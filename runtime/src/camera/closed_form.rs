//! What the closed-form models (double sphere, EUCM) share: the distortion
//! on the normalised plane read off their projection, the acceptance of a
//! closed-form inverse (it must re-project within the tolerance), and the
//! one-to-one check against the model's radius limit.

use nalgebra::Vector2;

use super::lens::Projection;
use super::{CameraError, CameraModel, UNPROJECT_TOL_PX};
use crate::geometry::Vec3;

/// The distorted normalised point of `(x/z, y/z) = xn` by `project` (NaN
/// where it does not project).
pub(super) fn normalized_to_distorted(
    cam: &CameraModel,
    xn: &Vector2<f64>,
    project: fn(&CameraModel, &Vec3) -> Option<Projection>,
) -> Vector2<f64> {
    match project(cam, &Vec3::new(xn.x, xn.y, 1.0)) {
        Some((uv, _, _)) => distorted(cam, &uv),
        None => Vector2::new(f64::NAN, f64::NAN),
    }
}

/// The unit `ray` of a closed-form inverse, if it re-projects (by
/// `project`) to within `tol` of `target` on the distorted normalised plane.
pub(super) fn accept(
    cam: &CameraModel,
    ray: Vec3,
    target: &Vector2<f64>,
    tol: f64,
    project: fn(&CameraModel, &Vec3) -> Option<Projection>,
) -> Option<Vec3> {
    let ray = ray / ray.norm();
    if !ray.iter().all(|v| v.is_finite()) {
        return None;
    }
    let (uv, _, _) = project(cam, &ray)?;
    ((distorted(cam, &uv) - target).norm() <= tol).then_some(ray)
}

/// `((u - cx) / fx, (v - cy) / fy)`.
fn distorted(cam: &CameraModel, uv: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new((uv.x - cam.cx()) / cam.fx(), (uv.y - cam.cy()) / cam.fy())
}

/// The one-to-one check: `needed` below the model's radius `limit` and the
/// ray there found by the inverse; the error reports the angle of the
/// widest ray and the limit.
pub(super) fn one_to_one_to(
    cam: &CameraModel,
    needed: f64,
    limit: Option<f64>,
) -> Result<(), CameraError> {
    let fmax = cam.fx().max(cam.fy());
    let reached = limit.is_some_and(|l| needed < l)
        && cam
            .lens
            .unproject(cam, &Vector2::new(needed, 0.0), UNPROJECT_TOL_PX / fmax)
            .is_some();
    if reached {
        return Ok(());
    }
    Err(CameraError::DistortionFolds {
        lens: cam.lens,
        variable: "theta",
        fold: cam.lens.max_angle(cam),
        max_distorted: limit.unwrap_or(f64::NAN),
        needed,
        coefficients: cam.distortion().to_vec(),
    })
}
