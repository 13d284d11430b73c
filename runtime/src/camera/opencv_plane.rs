//! OpenCV's distortion on the normalised plane (`cv::projectPoints`), shared
//! by its 5-coefficient model ([`super::brown_conrady`], `k4 = k5 = k6 = 0`)
//! and its rational 8-coefficient model ([`super::rational`]): for `x =
//! X/Z`, `y = Y/Z`, `s = r^2 = x^2 + y^2`,
//!
//! ```text
//! radial = (1 + k1 s + k2 s^2 + k3 s^3) / (1 + k4 s + k5 s^2 + k6 s^3)
//! x_d = x radial + 2 p1 x y + p2 (s + 2 x^2)
//! y_d = y radial + p1 (s + 2 y^2) + 2 p2 x y
//! u = fx x_d + cx,   v = fy y_d + cy
//! ```
//!
//! Parameters `[fx, fy, cx, cy, k1, k2, p1, p2, k3, (k4, k5, k6)]`, OpenCV's
//! order. The projection with its Jacobians and the inversion (2-D Newton
//! with the analytic Jacobian and backtracking, started from the inverse of
//! the radial part alone; accepted only if it re-projects to within the
//! tolerance, the distortion Jacobian has a positive determinant and the
//! radial mapping `r -> r_d` is increasing out to the solution) are written
//! once here.

use nalgebra::{Matrix2, Matrix2x3, SMatrix, Vector2};

use super::lens::Projection;
use super::radial::{Radial, RadialWalk};
use super::{CameraModel, MAX_PARAMS};
use crate::geometry::Vec3;

/// Smallest depth `Z` (m) at which a pinhole (OpenCV) model projects.
pub const BROWN_MIN_Z: f64 = 1e-9;

/// The coefficients of one camera: `k1..k6`, `p1`, `p2`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plane {
    k: [f64; 6],
    p1: f64,
    p2: f64,
    /// Whether `k4..k6` are parameters (rational) or absent (5-coefficient).
    rational: bool,
}

impl Plane {
    /// The coefficients of `cam` (its storage: `k1 k2 p1 p2 k3 [k4 k5 k6]`).
    pub fn of(cam: &CameraModel, rational: bool) -> Self {
        let p = &cam.params;
        let tail = if rational {
            [p[9], p[10], p[11]]
        } else {
            [0.0; 3]
        };
        Self {
            k: [p[4], p[5], p[8], tail[0], tail[1], tail[2]],
            p1: p[6],
            p2: p[7],
            rational,
        }
    }

    /// The radial mapping `r -> r radial(r^2)`.
    pub fn radial(&self) -> Radial {
        let k = &self.k;
        Radial::rational([k[0], k[1], k[2]], [k[3], k[4], k[5]])
    }

    /// `(N, D)` of the radial factor at `s`, and their `s`-derivatives.
    fn nd(&self, s: f64) -> (f64, f64, f64, f64) {
        let k = &self.k;
        let n = 1.0 + s * (k[0] + s * (k[1] + s * k[2]));
        let dn = k[0] + s * (2.0 * k[1] + 3.0 * s * k[2]);
        let d = 1.0 + s * (k[3] + s * (k[4] + s * k[5]));
        let dd = k[3] + s * (2.0 * k[4] + 3.0 * s * k[5]);
        (n, dn, d, dd)
    }

    /// The distortion on the normalised plane and its 2x2 Jacobian.
    pub fn distort(&self, x: f64, y: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let (p1, p2) = (self.p1, self.p2);
        let s = x * x + y * y;
        let (n, dn, d, dd) = self.nd(s);
        let radial = n / d;
        let dr = (dn * d - n * dd) / (d * d); // d radial / d s
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (s + 2.0 * x * x);
        let yd = y * radial + p1 * (s + 2.0 * y * y) + 2.0 * p2 * x * y;
        let dxx = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
        let dxy = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
        let dyy = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
        (Vector2::new(xd, yd), Matrix2::new(dxx, dxy, dxy, dyy))
    }

    /// Projects a finite point with analytic Jacobians (`None` for `Z <=
    /// BROWN_MIN_Z` or on the pole of the rational factor).
    pub fn project(&self, cam: &CameraModel, p_cam: &Vec3) -> Option<Projection> {
        let (fx, fy, cx, cy) = (cam.fx(), cam.fy(), cam.cx(), cam.cy());
        if p_cam.z <= BROWN_MIN_Z {
            return None;
        }
        let iz = 1.0 / p_cam.z;
        let (x, y) = (p_cam.x * iz, p_cam.y * iz);
        let s = x * x + y * y;
        let (n, _, d, _) = self.nd(s);
        // At or beyond a pole of the rational factor the image is mirrored
        // through the principal point: no projection.
        if d.is_nan() || d <= 1e-12 {
            return None;
        }
        let (dist, jd) = self.distort(x, y);
        let uv = Vector2::new(fx * dist.x + cx, fy * dist.y + cy);
        let jn = Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
        let mut jpt = jd * jn;
        jpt.row_mut(0).scale_mut(fx);
        jpt.row_mut(1).scale_mut(fy);
        let mut jp = SMatrix::<f64, 2, MAX_PARAMS>::zeros();
        jp[(0, 0)] = dist.x;
        jp[(1, 1)] = dist.y;
        jp[(0, 2)] = 1.0;
        jp[(1, 3)] = 1.0;
        // k1, k2, k3 (columns 4, 5, 8): x s^i / D; k4..k6 (9..11): -x N s^i / D^2.
        let mut si = s;
        for (i, col) in [4, 5, 8].into_iter().enumerate() {
            jp[(0, col)] = fx * x * si / d;
            jp[(1, col)] = fy * y * si / d;
            if self.rational {
                jp[(0, 9 + i)] = -fx * x * n * si / (d * d);
                jp[(1, 9 + i)] = -fy * y * n * si / (d * d);
            }
            si *= s;
        }
        jp[(0, 6)] = fx * 2.0 * x * y;
        jp[(1, 6)] = fy * (s + 2.0 * y * y);
        jp[(0, 7)] = fx * (s + 2.0 * x * x);
        jp[(1, 7)] = fy * 2.0 * x * y;
        Some((uv, jpt, jp))
    }

    /// The unit bearing whose distorted normalised point is `target`.
    pub fn unproject(&self, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        let xn = self.solve(target, tol)?;
        let b = Vec3::new(xn.x, xn.y, 1.0);
        Some(b / b.norm())
    }

    /// The initial guess of [`Plane::solve`]: invert the radial part alone
    /// (cheap Newton from `r_d`, else the bracketed walk), `target` if both
    /// fail.
    fn radial_guess(&self, radial: &Radial, target: &Vector2<f64>) -> Vector2<f64> {
        let rd = target.norm();
        if rd == 0.0 {
            return *target;
        }
        let mut r = rd;
        let mut good = false;
        for _ in 0..30 {
            let (f, g) = radial.eval(r);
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
        if good && radial.increasing_up_to(r) {
            target * (r / rd)
        } else if let RadialWalk::Reached(r) = radial.walk(rd, f64::INFINITY) {
            target * (r / rd)
        } else {
            *target
        }
    }

    /// Solves the distortion for the undistorted normalised point: 2-D
    /// Newton with backtracking, started from the radial-only inverse;
    /// accepted only with residual <= `tol`, a positive Jacobian determinant
    /// and the radial mapping increasing out to the solution.
    fn solve(&self, target: &Vector2<f64>, tol: f64) -> Option<Vector2<f64>> {
        let radial = self.radial();
        let mut x = self.radial_guess(&radial, target);
        let (d0, mut j) = self.distort(x.x, x.y);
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
                let (dc, jc) = self.distort(cand.x, cand.y);
                let rc = dc - target;
                let rn = rc.norm();
                if rn.is_finite() && rn < res_norm {
                    (x, j, res, res_norm, improved) = (cand, jc, rc, rn, true);
                    break;
                }
                lambda *= 0.5;
            }
            if !improved {
                break; // at the rounding floor (or stuck): judged below
            }
        }
        let ok = res_norm <= tol
            && j.determinant() > 0.0
            && x.x.is_finite()
            && x.y.is_finite()
            && radial.increasing_up_to(x.norm());
        ok.then_some(x)
    }
}
