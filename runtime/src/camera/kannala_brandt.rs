//! The Kannala-Brandt / equidistant fisheye lens model (`cv::fisheye`, 4
//! coefficients), exactly as OpenCV defines it for `Z > 0`.
//!
//! With `rho = sqrt(X^2 + Y^2)` and `theta = atan2(rho, Z)` (the angle from the
//! optical axis; for `Z > 0` this is OpenCV's `atan(r)`, `r = rho / Z`):
//!
//! ```text
//! theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
//! x_d = theta_d X / rho,   y_d = theta_d Y / rho
//! u = fx x_d + cx,   v = fy y_d + cy
//! ```
//!
//! Parameters `[fx, fy, cx, cy, k1, k2, k3, k4]`. Using `atan2` extends
//! OpenCV's formula (identical for `Z > 0`) to rays at or beyond 90 degrees
//! from the axis, which a "180 degree class" fisheye images. A ray is valid
//! when `theta < KB_MAX_THETA` (just below pi) and the mapping `theta ->
//! theta_d` is strictly increasing on `[0, theta]` (before the polynomial
//! folds back): outside that the model is not invertible and
//! [`CameraModel::project`] returns `None`. Inversion: 1-D Newton in `theta`
//! with the analytic derivative, with a bracketed fallback.

use nalgebra::{Matrix2x3, SMatrix, Vector2};

use super::lens::{Lens, LensSpec, Projection};
use super::radial::{Radial, RadialWalk};
use super::{CameraError, CameraModel, MAX_PARAMS};
use crate::geometry::Vec3;

/// Largest angle from the optical axis (rad) that a Kannala-Brandt model
/// accepts: just below pi, where the ray direction in the image degenerates.
pub const KB_MAX_THETA: f64 = std::f64::consts::PI - 1e-6;

/// The Kannala-Brandt model (see the module docs).
pub(super) struct KannalaBrandt;

impl Lens for KannalaBrandt {
    const SPEC: LensSpec = LensSpec {
        name: "kannala-brandt",
        cli_name: "kannala-brandt",
        cli_aliases: &["kb", "fisheye"],
        param_names: &["fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"],
        hold_order: &["k4", "k3"],
        starts: &[&[0.0; 4]],
        pinhole_start: false,
        regularisation: 0.0,
    };

    /// `theta = atan(r)`, `(x_d, y_d) = theta_d / r * (x, y)` (identity at
    /// `r = 0`).
    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64> {
        let r = xn.norm();
        let theta = r.atan();
        let (td, _) = radial(cam).eval(theta);
        let scale = if r > 1e-12 { td / r } else { 1.0 };
        xn * scale
    }

    fn project_with_jacobians(cam: &CameraModel, p_cam: &Vec3) -> Option<Projection> {
        let (fx, fy, cx, cy) = (cam.fx(), cam.fy(), cam.cx(), cam.cy());
        let (xyz_x, xyz_y, z) = (p_cam.x, p_cam.y, p_cam.z);
        let mut jp = SMatrix::<f64, 2, MAX_PARAMS>::zeros();
        let rho2 = xyz_x * xyz_x + xyz_y * xyz_y;
        let rho = rho2.sqrt();
        let big_r2 = rho2 + z * z;
        if big_r2 <= 0.0 {
            return None;
        }
        let theta = rho.atan2(z);
        if !theta_valid(cam, theta) {
            return None;
        }
        let (td, dtd) = radial(cam).eval(theta);
        let big_r = big_r2.sqrt();
        let near_axis = rho <= 1e-12 * big_r;
        // a = theta / rho, psi = theta_d / rho (limits 1/z on the axis).
        let (a, psi) = if near_axis {
            (1.0 / z, 1.0 / z)
        } else {
            (theta / rho, td / rho)
        };
        let (xd, yd) = (psi * xyz_x, psi * xyz_y);
        let uv = Vector2::new(fx * xd + cx, fy * yd + cy);
        // d psi / dX = X * cc, cc = (theta_d' z / R^2 - psi) / rho^2.
        let cc = if near_axis {
            0.0
        } else {
            (dtd * z / big_r2 - psi) / rho2
        };
        let dz = -dtd / big_r2;
        let jpt = Matrix2x3::new(
            fx * (psi + xyz_x * xyz_x * cc),
            fx * xyz_x * xyz_y * cc,
            fx * xyz_x * dz,
            fy * xyz_x * xyz_y * cc,
            fy * (psi + xyz_y * xyz_y * cc),
            fy * xyz_y * dz,
        );
        jp[(0, 0)] = xd;
        jp[(1, 1)] = yd;
        jp[(0, 2)] = 1.0;
        jp[(1, 3)] = 1.0;
        let t2 = theta * theta;
        let mut tp = t2; // theta^(2i)
        for i in 0..4 {
            jp[(0, 4 + i)] = fx * xyz_x * a * tp;
            jp[(1, 4 + i)] = fy * xyz_y * a * tp;
            tp *= t2;
        }
        Some((uv, jpt, jp))
    }

    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        let c = radial(cam);
        let td = target.norm();
        if td == 0.0 {
            return Some(Vec3::new(0.0, 0.0, 1.0));
        }
        let theta = solve_theta(cam, &c, td)?;
        let (f, _) = c.eval(theta);
        if (f - td).abs() > tol || !theta_valid(cam, theta) {
            return None;
        }
        let (s, co) = theta.sin_cos();
        let dir = target / td;
        Some(Vec3::new(s * dir.x, s * dir.y, co))
    }

    /// `theta -> theta_d` increasing out to `needed` (below `KB_MAX_THETA`).
    fn one_to_one_to(cam: &CameraModel, needed: f64) -> Result<(), CameraError> {
        radial(cam).one_to_one_to(cam, needed, "theta", KB_MAX_THETA)
    }

    /// `theta` at the fold, `KB_MAX_THETA` if it does not fold.
    fn max_angle(cam: &CameraModel) -> f64 {
        radial(cam).fold(KB_MAX_THETA).unwrap_or(KB_MAX_THETA)
    }
}

/// `theta -> theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`.
fn radial(cam: &CameraModel) -> Radial {
    Radial::polynomial(&cam.params[4..8])
}

/// Whether a Kannala-Brandt ray at angle `theta` is valid: `theta <
/// KB_MAX_THETA` and `theta -> theta_d` strictly increasing on `[0, theta]`.
fn theta_valid(cam: &CameraModel, theta: f64) -> bool {
    theta < KB_MAX_THETA && radial(cam).increasing_up_to(theta)
}

/// Solves `theta_d(theta) = td` in the increasing region: Newton from
/// `theta = td`, then a bracketed walk if that fails.
fn solve_theta(cam: &CameraModel, c: &Radial, td: f64) -> Option<f64> {
    let mut theta = td.min(KB_MAX_THETA);
    let mut ok = false;
    for _ in 0..40 {
        let (f, g) = c.eval(theta);
        if !(g > 0.0 && f.is_finite()) {
            break;
        }
        let step = (f - td) / g;
        let next = theta - step;
        if !(next > 0.0 && next < KB_MAX_THETA) {
            break;
        }
        theta = next;
        if step.abs() <= 1e-16 * theta.max(1e-300) {
            ok = true;
            break;
        }
        if step.abs() <= 1e-13 * theta {
            // One more step for full precision, then accept.
            let (f, g) = c.eval(theta);
            theta -= (f - td) / g;
            ok = true;
            break;
        }
    }
    if ok && theta > 0.0 && theta_valid(cam, theta) {
        return Some(theta);
    }
    match c.walk(td, KB_MAX_THETA) {
        RadialWalk::Reached(t) => Some(t),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{grid_round_trip, kb_cam, kb_wide};
    use super::*;

    #[test]
    fn round_trip_kannala_brandt() {
        let cam = kb_cam();
        let RadialWalk::Folds {
            fold,
            max_distorted,
        } = radial(&cam).walk(10.0, KB_MAX_THETA)
        else {
            panic!("this lens folds")
        };
        let (err, ok, bad) = grid_round_trip(&cam, 4.0);
        eprintln!(
            "kb f=330: max round-trip {err:.3e} px over {ok} px ({bad} refused, fold at theta {fold:.4} rad, {:.1} px)",
            max_distorted * 330.0
        );
        assert!(err < 1e-10, "{err}");
        assert!(ok > 10 * bad);
        // Inside the image circle every pixel unprojects, outside none does.
        for k in 0..2000 {
            let a = k as f64 * 0.01;
            for frac in [0.5, 0.9, 0.999, 1.001, 1.2] {
                let uv = Vector2::new(
                    639.5 + 330.0 * max_distorted * frac * a.cos(),
                    479.5 + 330.0 * max_distorted * frac * a.sin(),
                );
                let res = cam.unproject(&uv);
                assert_eq!(res.is_ok(), frac < 1.0, "{uv:?} frac {frac}");
            }
        }
        // The full-frame 190-degree-class lens: every pixel round trips.
        let wide = kb_wide();
        let (err, ok, bad) = grid_round_trip(&wide, 2.0);
        let (h, v) = wide.field_of_view_deg();
        eprintln!(
            "kb wide: max round-trip {err:.3e} px over {ok} px ({bad} refused), fov {h:.1} x {v:.1} deg"
        );
        assert_eq!(bad, 0);
        assert!(err < 1e-10, "{err}");
        assert!(h > 150.0, "{h}");
        wide.radial_distortion_is_monotonic().unwrap();
    }
}
