//! The pinhole + Brown-Conrady lens model (`cv::projectPoints`, 5
//! coefficients), exactly as OpenCV defines it.
//!
//! For `P = (X, Y, Z)` with `Z > 1e-9`: `x = X/Z`, `y = Y/Z`, `r^2 = x^2 + y^2`,
//!
//! ```text
//! radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
//! x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
//! u = fx x_d + cx,   v = fy y_d + cy
//! ```
//!
//! Parameters `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`. Inversion: 2-D Newton
//! with the analytic Jacobian and backtracking, started from the inverse of
//! the radial part alone; accepted only if it re-projects to within the
//! tolerance, the distortion Jacobian has a positive determinant and the
//! radial mapping `r -> r_d` is increasing out to the solution.

use nalgebra::{Matrix2, Matrix2x3, SMatrix, Vector2};

use super::lens::{Lens, LensSpec, Projection};
use super::radial::{RadialWalk, radial_eval, radial_increasing_up_to, radial_walk};
use super::{CameraModel, MAX_PARAMS};
use crate::geometry::Vec3;

/// Smallest depth `Z` (m) at which a Brown-Conrady (pinhole) model projects.
pub const BROWN_MIN_Z: f64 = 1e-9;

/// The Brown-Conrady model (see the module docs).
pub(super) struct BrownConrady;

impl Lens for BrownConrady {
    const SPEC: LensSpec = LensSpec {
        name: "brown-conrady",
        cli_name: "brown5",
        cli_aliases: &["brown-conrady", "brown"],
        param_names: &["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"],
        hold_order: &["k3", "k2"],
        radial_variable: "r",
        radial_cap: f64::INFINITY,
    };

    /// `[k1, k2, k3]` (the unused last entry 0).
    fn radial_coeffs(cam: &CameraModel) -> ([f64; 4], usize) {
        let p = &cam.params;
        ([p[4], p[5], p[8], 0.0], 3)
    }

    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64> {
        distort(&cam.params, xn.x, xn.y).0
    }

    fn project_with_jacobians(cam: &CameraModel, p_cam: &Vec3) -> Option<Projection> {
        let (fx, fy, cx, cy) = (cam.fx(), cam.fy(), cam.cx(), cam.cy());
        let (xyz_x, xyz_y, z) = (p_cam.x, p_cam.y, p_cam.z);
        let mut jp = SMatrix::<f64, 2, MAX_PARAMS>::zeros();
        if z <= BROWN_MIN_Z {
            return None;
        }
        let iz = 1.0 / z;
        let (x, y) = (xyz_x * iz, xyz_y * iz);
        let (d, jd) = distort(&cam.params, x, y);
        let uv = Vector2::new(fx * d.x + cx, fy * d.y + cy);
        // d(x, y)/dP
        let jn = Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
        let mut jpt = jd * jn;
        jpt.row_mut(0).scale_mut(fx);
        jpt.row_mut(1).scale_mut(fy);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        jp[(0, 0)] = d.x;
        jp[(1, 1)] = d.y;
        jp[(0, 2)] = 1.0;
        jp[(1, 3)] = 1.0;
        // k1, k2, p1, p2, k3
        jp[(0, 4)] = fx * x * r2;
        jp[(1, 4)] = fy * y * r2;
        jp[(0, 5)] = fx * x * r4;
        jp[(1, 5)] = fy * y * r4;
        jp[(0, 6)] = fx * 2.0 * x * y;
        jp[(1, 6)] = fy * (r2 + 2.0 * y * y);
        jp[(0, 7)] = fx * (r2 + 2.0 * x * x);
        jp[(1, 7)] = fy * 2.0 * x * y;
        jp[(0, 8)] = fx * x * r4 * r2;
        jp[(1, 8)] = fy * y * r4 * r2;
        Some((uv, jpt, jp))
    }

    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        let (c, n) = Self::radial_coeffs(cam);
        let xn = solve(&cam.params, &c[..n], target, tol)?;
        let b = Vec3::new(xn.x, xn.y, 1.0);
        Some(b / b.norm())
    }

    /// `atan(r)` at the fold, 90 degrees if it does not fold.
    fn fold_angle(fold: Option<f64>) -> f64 {
        match fold {
            Some(r) => r.atan(),
            None => std::f64::consts::FRAC_PI_2,
        }
    }
}

/// Brown-Conrady distortion on the normalised plane and its 2x2 Jacobian.
fn distort(p: &[f64; MAX_PARAMS], x: f64, y: f64) -> (Vector2<f64>, Matrix2<f64>) {
    let (k1, k2, p1, p2, k3) = (p[4], p[5], p[6], p[7], p[8]);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    let dr = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3); // d radial / d r2
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    let dxx = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
    let dxy = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
    let dyx = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
    let dyy = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
    (Vector2::new(xd, yd), Matrix2::new(dxx, dxy, dyx, dyy))
}

/// The initial guess of [`solve`]: invert the radial part alone (cheap
/// Newton from `r_d`, else the bracketed walk), `target` if both fail.
fn radial_guess(c: &[f64], target: &Vector2<f64>) -> Vector2<f64> {
    let rd = target.norm();
    let mut x = *target;
    if rd > 0.0 {
        let mut r = rd;
        let mut good = false;
        for _ in 0..30 {
            let (f, g) = radial_eval(c, r);
            if !(g > 0.0 && f.is_finite()) {
                break;
            }
            let step = (f - rd) / g;
            r -= step;
            if r.is_nan() || r <= 0.0 {
                break;
            }
            if step.abs() <= 1e-12 * r {
                good = true;
                break;
            }
        }
        if good && radial_increasing_up_to(c, r) {
            x = target * (r / rd);
        } else if let RadialWalk::Reached(r) = radial_walk(c, rd, f64::INFINITY) {
            x = target * (r / rd);
        }
    }
    x
}

/// Solves the Brown-Conrady distortion for the undistorted normalised
/// point: 2-D Newton with backtracking, started from the radial-only
/// inverse; accepted only with residual <= `tol`, a positive Jacobian
/// determinant and the radial mapping increasing out to the solution.
fn solve(
    p: &[f64; MAX_PARAMS],
    c: &[f64],
    target: &Vector2<f64>,
    tol: f64,
) -> Option<Vector2<f64>> {
    let mut x = radial_guess(c, target);
    let (d0, mut j) = distort(p, x.x, x.y);
    let mut res = d0 - target;
    let mut res_norm = res.norm();
    for _ in 0..60 {
        if res_norm <= 0.05 * tol {
            break;
        }
        let det = j.determinant();
        if !det.is_finite() || det <= 0.0 {
            return None;
        }
        let inv = Matrix2::new(j[(1, 1)], -j[(0, 1)], -j[(1, 0)], j[(0, 0)]) / det;
        let step = inv * res;
        let mut lambda = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let cand = x - step * lambda;
            let (dc, jc) = distort(p, cand.x, cand.y);
            let rc = dc - target;
            let rn = rc.norm();
            if rn.is_finite() && rn < res_norm {
                x = cand;
                j = jc;
                res = rc;
                res_norm = rn;
                improved = true;
                break;
            }
            lambda *= 0.5;
        }
        if !improved {
            break; // at the rounding floor (or stuck): judged below
        }
    }
    let r = x.norm();
    if res_norm <= tol
        && j.determinant() > 0.0
        && x.x.is_finite()
        && x.y.is_finite()
        && radial_increasing_up_to(c, r)
    {
        Some(x)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{grid_round_trip, hand_cam, left_cam};
    use super::*;
    use crate::camera::{CameraError, LensModel};

    #[test]
    fn round_trip_brown_opencv_left() {
        let cam = left_cam();
        let (err, ok, bad) = grid_round_trip(&cam, 2.0);
        eprintln!("left: max round-trip {err:.3e} px over {ok} px ({bad} failed)");
        assert_eq!(bad, 0);
        assert!(err < 1e-10, "{err}");
        cam.radial_distortion_is_monotonic().unwrap();
    }

    #[test]
    fn round_trip_brown_hand_camera() {
        // f = 200, k1 = -0.3: r_d = r - 0.3 r^3 peaks at r = 1/sqrt(0.9),
        // r_d = 0.70273 (140.5 px): pixels farther out are the image of no
        // ray and must be refused.
        let cam = hand_cam();
        let rd_max = (1.0 / 0.9f64).sqrt() * (1.0 - 0.3 / 0.9);
        let (err, ok, bad) = grid_round_trip(&cam, 1.0);
        eprintln!("hand: max round-trip {err:.3e} px over {ok} px ({bad} refused)");
        assert!(err < 1e-10, "{err}");
        let mut v = -0.5;
        while v <= 199.5 {
            let mut u = -0.5;
            while u <= 319.5 {
                let rd = ((u - 159.5) / 200.0f64).hypot((v - 99.5) / 200.0);
                let res = cam.unproject(&Vector2::new(u, v));
                if rd < rd_max * (1.0 - 1e-3) {
                    assert!(res.is_ok(), "({u}, {v}) rd {rd} should unproject");
                } else if rd > rd_max * (1.0 + 1e-9) {
                    assert!(res.is_err(), "({u}, {v}) rd {rd} is beyond the fold");
                }
                u += 1.0;
            }
            v += 1.0;
        }
        // Its horizontal edges are beyond the fold: the check must say so.
        let e = cam.radial_distortion_is_monotonic().unwrap_err();
        match e {
            CameraError::DistortionFolds { fold, .. } => {
                assert!((fold - (1.0 / 0.9f64).sqrt()).abs() < 1e-6, "{fold}")
            }
            other => panic!("{other}"),
        }
        // A vertically-centred band with the same lens is fine.
        let narrow = CameraModel::new(
            LensModel::BrownConrady,
            200,
            140,
            200.0,
            200.0,
            99.5,
            69.5,
            &[-0.3, 0.0, 0.0, 0.0, 0.0],
        )
        .unwrap();
        narrow.radial_distortion_is_monotonic().unwrap();
        let (err, _, bad) = grid_round_trip(&narrow, 1.0);
        assert_eq!(bad, 0);
        assert!(err < 1e-10, "{err}");
    }
}
