//! Camera (lens) models: pinhole + Brown-Conrady distortion and the
//! Kannala-Brandt / equidistant fisheye model, both exactly as OpenCV
//! defines them.
//!
//! # Conventions
//!
//! * Camera frame: z forward along the optical axis, x right, y down (see
//!   [`crate::geometry`]).
//! * Pixels `(u, v)`: origin at the centre of the top-left pixel, u right,
//!   v down (OpenCV). The image covers `[-0.5, width - 0.5] x [-0.5, height - 0.5]`.
//! * Parameters are stored as `[fx, fy, cx, cy, distortion...]`, the
//!   distortion in OpenCV order: Brown-Conrady `k1, k2, p1, p2, k3`,
//!   Kannala-Brandt `k1, k2, k3, k4`. There is no skew.
//!
//! # Brown-Conrady (`cv::projectPoints`, 5 coefficients)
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
//! # Kannala-Brandt (`cv::fisheye`, 4 coefficients)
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
//! Using `atan2` extends OpenCV's formula (identical for `Z > 0`) to rays at
//! or beyond 90 degrees from the axis, which a "180 degree class" fisheye
//! images. A ray is valid when `theta < KB_MAX_THETA` (just below pi) and the
//! mapping `theta -> theta_d` is strictly increasing on `[0, theta]` (before
//! the polynomial folds back): outside that the model is not invertible and
//! [`CameraModel::project`] returns `None`.
//!
//! # Inversion
//!
//! [`CameraModel::unproject`] inverts the distortion by Newton's method with
//! the analytic Jacobian (2-D for Brown-Conrady, 1-D in `theta` for
//! Kannala-Brandt), with a bracketed fallback, and accepts the answer only if
//! it re-projects to within [`UNPROJECT_TOL_PX`] and lies in the region where
//! the radial mapping is still increasing (and, for Brown-Conrady, the
//! distortion Jacobian has a positive determinant). Anything else is
//! [`CameraError::UnprojectDidNotConverge`], never a wrong ray.

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;

use nalgebra::{Matrix2, Matrix2x3, SMatrix, Vector2};
use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;

/// Largest number of parameters of any lens model (`fx, fy, cx, cy` + 5).
pub const MAX_PARAMS: usize = 9;

/// Largest angle from the optical axis (rad) that a Kannala-Brandt model
/// accepts: just below pi, where the ray direction in the image degenerates.
pub const KB_MAX_THETA: f64 = PI - 1e-6;

/// Smallest depth `Z` (m) at which a Brown-Conrady (pinhole) model projects.
pub const BROWN_MIN_Z: f64 = 1e-9;

/// Re-projection tolerance (px) an unprojection must meet to be accepted
/// (plus `1e-14` times the distorted normalised radius, the rounding floor,
/// which only matters far outside any image).
pub const UNPROJECT_TOL_PX: f64 = 1e-11;

/// Which lens (distortion) model a camera uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LensModel {
    /// Pinhole with OpenCV's 5-coefficient Brown-Conrady distortion
    /// `k1, k2, p1, p2, k3` (serialised `"brown-conrady"`).
    BrownConrady,
    /// OpenCV's `cv::fisheye` equidistant model `k1..k4`
    /// (serialised `"kannala-brandt"`).
    KannalaBrandt,
}

const BROWN_PARAM_NAMES: [&str; 9] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];
const KB_PARAM_NAMES: [&str; 8] = ["fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"];

impl LensModel {
    /// Number of distortion coefficients (5 for Brown-Conrady, 4 for
    /// Kannala-Brandt).
    pub fn num_distortion(self) -> usize {
        match self {
            LensModel::BrownConrady => 5,
            LensModel::KannalaBrandt => 4,
        }
    }

    /// Number of parameters: `fx, fy, cx, cy` plus the distortion.
    pub fn num_params(self) -> usize {
        4 + self.num_distortion()
    }

    /// Names of the distortion coefficients in storage (OpenCV) order.
    pub fn distortion_names(self) -> &'static [&'static str] {
        &self.param_names()[4..]
    }

    /// Names of all parameters: `fx, fy, cx, cy`, then the distortion.
    pub fn param_names(self) -> &'static [&'static str] {
        match self {
            LensModel::BrownConrady => &BROWN_PARAM_NAMES,
            LensModel::KannalaBrandt => &KB_PARAM_NAMES,
        }
    }

    /// The file name of the model (`"brown-conrady"`, `"kannala-brandt"`).
    pub fn name(self) -> &'static str {
        match self {
            LensModel::BrownConrady => "brown-conrady",
            LensModel::KannalaBrandt => "kannala-brandt",
        }
    }
}

impl fmt::Display for LensModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What is wrong with a camera model or with a request made of it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A parameter is NaN or infinite.
    #[error("camera parameter {name} is not finite (got {value})")]
    NonFinite {
        /// Parameter name (`fx`, `k1`, ...).
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A focal length is zero or negative.
    #[error("focal length {name} must be > 0 px (got {value})")]
    NonPositiveFocal {
        /// `fx` or `fy`.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The image has zero width or height.
    #[error("image size must be positive (got width {width}, height {height})")]
    EmptyImage {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// The distortion vector has the wrong length for the model.
    #[error(
        "the {lens} model takes {expected} distortion coefficients ({names}) but {got} were given"
    )]
    WrongDistortionLength {
        /// The lens model.
        lens: LensModel,
        /// How many it takes.
        expected: usize,
        /// How many were given.
        got: usize,
        /// Their names, comma separated.
        names: String,
    },
    /// The pixel coordinates are NaN or infinite.
    #[error("pixel ({u}, {v}) is not finite")]
    NonFinitePixel {
        /// Column.
        u: f64,
        /// Row.
        v: f64,
    },
    /// No valid ray images at this pixel (it lies outside the region where
    /// the distortion is invertible), or the iteration did not reach
    /// [`UNPROJECT_TOL_PX`].
    #[error(
        "unprojection did not converge at pixel ({u}, {v}): no ray in the invertible region of the lens model maps there"
    )]
    UnprojectDidNotConverge {
        /// Column.
        u: f64,
        /// Row.
        v: f64,
    },
    /// The ray through this pixel is at or beyond 90 degrees from the axis,
    /// so it has no ideal pinhole pixel.
    #[error("pixel ({u}, {v}) sees a ray at or beyond 90 degrees: it has no pinhole image")]
    NoPinholeImage {
        /// Column.
        u: f64,
        /// Row.
        v: f64,
    },
    /// The radial mapping stops increasing before the farthest image corner.
    #[error(
        "the {lens} radial distortion folds: {variable} -> {variable}_d stops increasing at {variable} = {fold:.6} (reaching {variable}_d = {max_distorted:.6}), short of the farthest image corner at {variable}_d = {needed:.6} (k = {coefficients:?})"
    )]
    DistortionFolds {
        /// The lens model.
        lens: LensModel,
        /// `r` (Brown-Conrady, normalised plane) or `theta` (Kannala-Brandt, rad).
        variable: &'static str,
        /// Where the mapping stops increasing.
        fold: f64,
        /// The largest distorted radius it reaches.
        max_distorted: f64,
        /// The distorted radius of the farthest image corner.
        needed: f64,
        /// The radial coefficients (k1, k2, k3[, k4]).
        coefficients: Vec<f64>,
    },
}

/// A camera: lens model, image size and parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// The lens model.
    pub lens: LensModel,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// `fx, fy, cx, cy`, then the distortion (OpenCV order); entries past
    /// `lens.num_params()` are 0.
    pub params: [f64; MAX_PARAMS],
}

/// The lens part of a camera as written in files (YAML/JSON); the distortion
/// is in OpenCV order (`k1, k2, p1, p2, k3` or `k1, k2, k3, k4`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LensRecord {
    /// The lens model.
    pub model: LensModel,
    /// Focal length along x (px).
    pub fx: f64,
    /// Focal length along y (px).
    pub fy: f64,
    /// Principal point column (px).
    pub cx: f64,
    /// Principal point row (px).
    pub cy: f64,
    /// Distortion coefficients, OpenCV order.
    pub distortion: Vec<f64>,
}

// ---------------------------------------------------------------------------
// Radial polynomial helpers: f(t) = t (1 + c1 t^2 + c2 t^4 + ...), with
// derivative g(t) = 1 + 3 c1 t^2 + 5 c2 t^4 + ...; t = r (Brown) or theta (KB).
// ---------------------------------------------------------------------------

/// `(f(t), f'(t))` for the radial polynomial with coefficients `c`.
fn radial_eval(c: &[f64], t: f64) -> (f64, f64) {
    let s = t * t;
    let mut poly = 0.0;
    let mut dpoly = 0.0;
    for (i, &ci) in c.iter().enumerate().rev() {
        let n = (2 * i + 3) as f64;
        poly = poly * s + ci;
        dpoly = dpoly * s + n * ci;
    }
    (t * (1.0 + s * poly), 1.0 + s * dpoly)
}

/// Coefficients (ascending powers of `s = t^2`) of `g(s) = f'(t)`:
/// `1 + 3 c1 s + 5 c2 s^2 + 7 c3 s^3 + 9 c4 s^4`.
fn deriv_poly(c: &[f64]) -> [f64; 5] {
    let mut a = [0.0; 5];
    a[0] = 1.0;
    for (i, &ci) in c.iter().enumerate().take(4) {
        a[i + 1] = (2 * i + 3) as f64 * ci;
    }
    a
}

/// Horner evaluation of `p[0] + p[1] x + ... + p[deg] x^deg`.
fn poly_eval(p: &[f64; 5], deg: usize, x: f64) -> f64 {
    let mut acc = 0.0;
    for k in (0..=deg).rev() {
        acc = acc * x + p[k];
    }
    acc
}

/// The real roots of the polynomial `p` (degree <= 4) in `[lo, hi]`, in
/// increasing order, written to `out`; returns how many. Exact isolation:
/// between consecutive roots of the derivative the polynomial is monotonic,
/// so each sign change is bisected. No allocation (recursion depth <= 4).
fn poly_roots_in(p: &[f64; 5], deg: usize, lo: f64, hi: f64, out: &mut [f64; 4]) -> usize {
    let mut d = deg.min(4);
    while d > 0 && p[d] == 0.0 {
        d -= 1;
    }
    if d == 0 || lo.is_nan() || hi.is_nan() || lo > hi {
        return 0;
    }
    if d == 1 {
        let r = -p[0] / p[1];
        if r >= lo && r <= hi {
            out[0] = r;
            return 1;
        }
        return 0;
    }
    let mut dp = [0.0; 5];
    for k in 1..=d {
        dp[k - 1] = k as f64 * p[k];
    }
    let mut crit = [0.0; 4];
    let nc = poly_roots_in(&dp, d - 1, lo, hi, &mut crit);
    let mut knots = [0.0; 6];
    knots[0] = lo;
    knots[1..=nc].copy_from_slice(&crit[..nc]);
    knots[nc + 1] = hi;
    let mut n = 0;
    for w in 0..=nc {
        let (mut a, mut b) = (knots[w], knots[w + 1]);
        let (fa, fb) = (poly_eval(p, d, a), poly_eval(p, d, b));
        let root = if fa == 0.0 {
            Some(a)
        } else if fa * fb < 0.0 {
            let neg_at_a = fa < 0.0;
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                if (poly_eval(p, d, m) < 0.0) == neg_at_a {
                    a = m;
                } else {
                    b = m;
                }
            }
            Some(0.5 * (a + b))
        } else if w == nc && fb == 0.0 {
            Some(b)
        } else {
            None
        };
        if let Some(r) = root
            && (n == 0 || r > out[n - 1])
            && n < 4
        {
            out[n] = r;
            n += 1;
        }
    }
    n
}

/// Whether `f' > 0` on the whole of `[0, t]` (the radial mapping is strictly
/// increasing there): a quick sufficient bound, else the exact minimum of
/// `g(s)` over `[0, t^2]` (endpoints and the roots of `g'`).
fn radial_increasing_up_to(c: &[f64], t: f64) -> bool {
    if !t.is_finite() {
        return false;
    }
    let s_max = t * t;
    let a = deriv_poly(c);
    // Quick sufficient test: the negative terms alone cannot reach -1.
    let mut neg = 0.0;
    let mut sp = 1.0;
    for &ai in &a[1..] {
        sp *= s_max;
        if ai < 0.0 {
            neg += ai * sp;
        }
    }
    if 1.0 + neg > 0.0 {
        return true;
    }
    if poly_eval(&a, 4, s_max) <= 0.0 {
        return false;
    }
    let mut da = [0.0; 5];
    for k in 1..5 {
        da[k - 1] = k as f64 * a[k];
    }
    let mut crit = [0.0; 4];
    let nc = poly_roots_in(&da, 3, 0.0, s_max, &mut crit);
    crit[..nc].iter().all(|&s| poly_eval(&a, 4, s) > 0.0)
}

/// The first `t > 0` where `f'(t) = 0` (the fold), if any below `cap`.
fn radial_fold(c: &[f64], cap: f64) -> Option<f64> {
    let a = deriv_poly(c);
    let s_hi = if cap.is_finite() {
        cap * cap
    } else {
        // Cauchy's bound on the roots of g.
        let mut d = 4;
        while d > 0 && a[d] == 0.0 {
            d -= 1;
        }
        if d == 0 {
            return None;
        }
        1.0 + a[..d].iter().fold(0.0f64, |m, &x| m.max((x / a[d]).abs()))
    };
    let mut roots = [0.0; 4];
    let n = poly_roots_in(&a, 4, 0.0, s_hi, &mut roots);
    roots[..n]
        .iter()
        .find(|&&s| s > 0.0)
        .map(|&s| s.sqrt())
        .filter(|&t| t < cap)
}

/// Outcome of inverting the radial mapping.
enum RadialWalk {
    /// `f(t) = target` at this `t`, with `f' > 0` on `[0, t)`.
    Reached(f64),
    /// `f'` drops to zero at `fold` first; `f(fold) = max_distorted`.
    Folds { fold: f64, max_distorted: f64 },
    /// `t` would have to pass `cap`.
    Capped,
}

/// Solves `f(t) = target` for `t` in the increasing region `[0, fold)`
/// (safeguarded Newton in a bracket), or says where the mapping folds.
fn radial_walk(c: &[f64], target: f64, cap: f64) -> RadialWalk {
    if target.is_nan() || target <= 0.0 {
        return RadialWalk::Reached(0.0);
    }
    let fold = radial_fold(c, cap);
    let hi = match fold {
        Some(tf) => {
            let max_distorted = radial_eval(c, tf).0;
            if max_distorted < target {
                return RadialWalk::Folds {
                    fold: tf,
                    max_distorted,
                };
            }
            tf
        }
        None if cap.is_finite() => {
            if radial_eval(c, cap).0 < target {
                return RadialWalk::Capped;
            }
            cap
        }
        None => {
            // Increasing without bound: grow the bracket.
            let mut hi = target.max(1e-300);
            let mut k = 0;
            while radial_eval(c, hi).0 < target {
                hi *= 2.0;
                k += 1;
                if k > 2000 || !hi.is_finite() {
                    return RadialWalk::Capped;
                }
            }
            hi
        }
    };
    RadialWalk::Reached(bisect_radial(c, target, 0.0, hi))
}

/// Solves `f(t) = target` on `[lo, hi]` where `f` is increasing,
/// `f(lo) <= target <= f(hi)`: safeguarded Newton.
fn bisect_radial(c: &[f64], target: f64, mut lo: f64, mut hi: f64) -> f64 {
    let mut t = 0.5 * (lo + hi);
    for _ in 0..200 {
        let (f, g) = radial_eval(c, t);
        let r = f - target;
        if r == 0.0 {
            return t;
        }
        if r < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let newton = t - r / g;
        let next = if g > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - t).abs() <= 1e-17 * t.abs().max(1e-300) || hi - lo <= f64::EPSILON * hi {
            return next;
        }
        t = next;
    }
    t
}

impl CameraModel {
    /// Builds a camera, checking that every number is finite, `fx, fy > 0`,
    /// the image is non-empty and `distortion.len() == lens.num_distortion()`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        lens: LensModel,
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        distortion: &[f64],
    ) -> Result<Self, CameraError> {
        if distortion.len() != lens.num_distortion() {
            return Err(CameraError::WrongDistortionLength {
                lens,
                expected: lens.num_distortion(),
                got: distortion.len(),
                names: lens.distortion_names().join(", "),
            });
        }
        let mut params = [0.0; MAX_PARAMS];
        params[0] = fx;
        params[1] = fy;
        params[2] = cx;
        params[3] = cy;
        params[4..4 + distortion.len()].copy_from_slice(distortion);
        let cam = Self {
            lens,
            width,
            height,
            params,
        };
        cam.validate()?;
        Ok(cam)
    }

    /// Checks the invariants that [`CameraModel::new`] enforces (useful after
    /// [`CameraModel::with_params`] or on a struct built by hand).
    pub fn validate(&self) -> Result<(), CameraError> {
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::EmptyImage {
                width: self.width,
                height: self.height,
            });
        }
        for (name, &value) in self.lens.param_names().iter().zip(self.param_slice()) {
            if !value.is_finite() {
                return Err(CameraError::NonFinite { name, value });
            }
        }
        for (name, value) in [("fx", self.fx()), ("fy", self.fy())] {
            if value <= 0.0 {
                return Err(CameraError::NonPositiveFocal { name, value });
            }
        }
        Ok(())
    }

    /// Builds a camera from a file record and an image size (validated as in
    /// [`CameraModel::new`]).
    pub fn from_record(rec: &LensRecord, width: u32, height: u32) -> Result<Self, CameraError> {
        Self::new(
            rec.model,
            width,
            height,
            rec.fx,
            rec.fy,
            rec.cx,
            rec.cy,
            &rec.distortion,
        )
    }

    /// The file record of the lens (the image size is stored elsewhere).
    pub fn to_record(&self) -> LensRecord {
        LensRecord {
            model: self.lens,
            fx: self.fx(),
            fy: self.fy(),
            cx: self.cx(),
            cy: self.cy(),
            distortion: self.distortion().to_vec(),
        }
    }

    /// Focal length along x (px).
    pub fn fx(&self) -> f64 {
        self.params[0]
    }
    /// Focal length along y (px).
    pub fn fy(&self) -> f64 {
        self.params[1]
    }
    /// Principal point column (px).
    pub fn cx(&self) -> f64 {
        self.params[2]
    }
    /// Principal point row (px).
    pub fn cy(&self) -> f64 {
        self.params[3]
    }

    /// The distortion coefficients, OpenCV order.
    pub fn distortion(&self) -> &[f64] {
        &self.params[4..self.lens.num_params()]
    }

    /// The first `lens.num_params()` parameters.
    pub fn param_slice(&self) -> &[f64] {
        &self.params[..self.lens.num_params()]
    }

    /// A copy with the first `num_params` parameters taken from `p` (if `p`
    /// is shorter, the remaining ones are kept; extra entries are ignored).
    /// Not validated: call [`CameraModel::validate`] when `p` is untrusted.
    pub fn with_params(&self, p: &[f64]) -> Self {
        let mut out = *self;
        let n = self.lens.num_params().min(p.len());
        out.params[..n].copy_from_slice(&p[..n]);
        for v in out.params[self.lens.num_params()..].iter_mut() {
            *v = 0.0;
        }
        out
    }

    /// A copy with parameter `k` moved by `delta(k)` where that is `Some`
    /// (a solver's step on the free parameters). Not validated.
    pub fn stepped(&self, delta: impl Fn(usize) -> Option<f64>) -> Self {
        let mut out = *self;
        for k in 0..self.lens.num_params() {
            if let Some(d) = delta(k) {
                out.params[k] += d;
            }
        }
        out
    }

    /// The radial coefficients: Brown `[k1, k2, k3]`, KB `[k1, k2, k3, k4]`
    /// (fixed-size, the unused last entry 0 for Brown).
    fn radial_coeffs(&self) -> ([f64; 4], usize) {
        let p = &self.params;
        match self.lens {
            LensModel::BrownConrady => ([p[4], p[5], p[8], 0.0], 3),
            LensModel::KannalaBrandt => ([p[4], p[5], p[6], p[7]], 4),
        }
    }

    /// Largest radius the radial walk may reach (pi for KB, unbounded for
    /// Brown).
    fn radial_cap(&self) -> f64 {
        match self.lens {
            LensModel::BrownConrady => f64::INFINITY,
            LensModel::KannalaBrandt => KB_MAX_THETA,
        }
    }

    /// Brown-Conrady distortion on the normalised plane and its 2x2 Jacobian.
    fn brown_distort(&self, x: f64, y: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let p = &self.params;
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

    /// Whether a Kannala-Brandt ray at angle `theta` is valid: `theta <
    /// KB_MAX_THETA` and `theta -> theta_d` strictly increasing on `[0, theta]`.
    fn kb_theta_valid(&self, theta: f64) -> bool {
        let (c, n) = self.radial_coeffs();
        theta < KB_MAX_THETA && radial_increasing_up_to(&c[..n], theta)
    }

    /// The distortion on the normalised plane: `(x/z, y/z) -> (x_d, y_d)`
    /// with `(u, v) = (fx x_d + cx, fy y_d + cy)`. Brown-Conrady: the
    /// polynomial in the module docs. Kannala-Brandt: `theta = atan(r)`,
    /// `(x_d, y_d) = theta_d / r * (x, y)` (identity at `r = 0`).
    pub fn normalized_to_distorted(&self, xn: &Vector2<f64>) -> Vector2<f64> {
        match self.lens {
            LensModel::BrownConrady => self.brown_distort(xn.x, xn.y).0,
            LensModel::KannalaBrandt => {
                let r = xn.norm();
                let theta = r.atan();
                let (c, n) = self.radial_coeffs();
                let (td, _) = radial_eval(&c[..n], theta);
                let scale = if r > 1e-12 { td / r } else { 1.0 };
                xn * scale
            }
        }
    }

    /// Projects a point in the camera frame to a pixel.
    ///
    /// `None` if the point is not finite, or (Brown-Conrady) `z <= 1e-9`, or
    /// (Kannala-Brandt) its angle from the axis `theta >= KB_MAX_THETA` or
    /// beyond the first fold of `theta -> theta_d` (see the module docs).
    pub fn project(&self, p_cam: &Vec3) -> Option<Vector2<f64>> {
        self.project_with_jacobians(p_cam).map(|(uv, _, _)| uv)
    }

    /// Projects a point and returns `(pixel, d pixel / d p_cam, d pixel /
    /// d params)`; parameter columns past `num_params` are zero. Analytic;
    /// same validity as [`CameraModel::project`].
    #[allow(clippy::type_complexity)]
    pub fn project_with_jacobians(
        &self,
        p_cam: &Vec3,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>, SMatrix<f64, 2, MAX_PARAMS>)> {
        if !(p_cam.x.is_finite() && p_cam.y.is_finite() && p_cam.z.is_finite()) {
            return None;
        }
        let (fx, fy, cx, cy) = (self.fx(), self.fy(), self.cx(), self.cy());
        let (xyz_x, xyz_y, z) = (p_cam.x, p_cam.y, p_cam.z);
        let mut jp = SMatrix::<f64, 2, MAX_PARAMS>::zeros();
        match self.lens {
            LensModel::BrownConrady => {
                if z <= BROWN_MIN_Z {
                    return None;
                }
                let iz = 1.0 / z;
                let (x, y) = (xyz_x * iz, xyz_y * iz);
                let (d, jd) = self.brown_distort(x, y);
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
            LensModel::KannalaBrandt => {
                let rho2 = xyz_x * xyz_x + xyz_y * xyz_y;
                let rho = rho2.sqrt();
                let big_r2 = rho2 + z * z;
                if big_r2 <= 0.0 {
                    return None;
                }
                let theta = rho.atan2(z);
                if !self.kb_theta_valid(theta) {
                    return None;
                }
                let (c, n) = self.radial_coeffs();
                let (td, dtd) = radial_eval(&c[..n], theta);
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
        }
    }

    /// The unit-length bearing (camera frame) of the ray imaged at `uv`.
    ///
    /// Inverts the distortion (see the module docs) and fails with
    /// [`CameraError::UnprojectDidNotConverge`] when no valid ray maps to the
    /// pixel (beyond the fold of the radial mapping) or the solution does not
    /// re-project to within [`UNPROJECT_TOL_PX`]. Pixels outside the image
    /// are accepted as long as they are in the invertible region.
    pub fn unproject(&self, uv: &Vector2<f64>) -> Result<Vec3, CameraError> {
        let (u, v) = (uv.x, uv.y);
        if !(u.is_finite() && v.is_finite()) {
            return Err(CameraError::NonFinitePixel { u, v });
        }
        let fail = CameraError::UnprojectDidNotConverge { u, v };
        let target = Vector2::new((u - self.cx()) / self.fx(), (v - self.cy()) / self.fy());
        let fmax = self.fx().max(self.fy());
        // Absolute in px, relaxed to the rounding floor far out of the image.
        let tol = UNPROJECT_TOL_PX / fmax + 1e-14 * target.norm();
        let (c, n) = self.radial_coeffs();
        let c = &c[..n];
        match self.lens {
            LensModel::KannalaBrandt => {
                let td = target.norm();
                if td == 0.0 {
                    return Ok(Vec3::new(0.0, 0.0, 1.0));
                }
                let theta = self.kb_solve_theta(c, td).ok_or(fail.clone())?;
                let (f, _) = radial_eval(c, theta);
                if (f - td).abs() > tol || !self.kb_theta_valid(theta) {
                    return Err(fail);
                }
                let (s, co) = theta.sin_cos();
                let dir = target / td;
                Ok(Vec3::new(s * dir.x, s * dir.y, co))
            }
            LensModel::BrownConrady => {
                let xn = self.brown_solve(c, &target, tol).ok_or(fail)?;
                let b = Vec3::new(xn.x, xn.y, 1.0);
                Ok(b / b.norm())
            }
        }
    }

    /// Solves `theta_d(theta) = td` in the increasing region: Newton from
    /// `theta = td`, then a bracketed walk if that fails.
    fn kb_solve_theta(&self, c: &[f64], td: f64) -> Option<f64> {
        let mut theta = td.min(KB_MAX_THETA);
        let mut ok = false;
        for _ in 0..40 {
            let (f, g) = radial_eval(c, theta);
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
                let (f, g) = radial_eval(c, theta);
                theta -= (f - td) / g;
                ok = true;
                break;
            }
        }
        if ok && theta > 0.0 && self.kb_theta_valid(theta) {
            return Some(theta);
        }
        match radial_walk(c, td, KB_MAX_THETA) {
            RadialWalk::Reached(t) => Some(t),
            _ => None,
        }
    }

    /// Solves the Brown-Conrady distortion for the undistorted normalised
    /// point: 2-D Newton with backtracking, started from the radial-only
    /// inverse; accepted only with residual <= `tol`, a positive Jacobian
    /// determinant and the radial mapping increasing out to the solution.
    fn brown_solve(&self, c: &[f64], target: &Vector2<f64>, tol: f64) -> Option<Vector2<f64>> {
        let rd = target.norm();
        // Initial guess: invert the radial part alone (cheap Newton from rd).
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
        let (d0, mut j) = self.brown_distort(x.x, x.y);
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
                let (dc, jc) = self.brown_distort(cand.x, cand.y);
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

    /// The ideal pinhole pixel `K (x/z, y/z)` of the ray imaged at `uv`
    /// (undistortion). Fails where [`CameraModel::unproject`] does, or with
    /// [`CameraError::NoPinholeImage`] for rays at or beyond 90 degrees.
    pub fn undistort_pixel(&self, uv: &Vector2<f64>) -> Result<Vector2<f64>, CameraError> {
        let b = self.unproject(uv)?;
        if b.z <= BROWN_MIN_Z {
            return Err(CameraError::NoPinholeImage { u: uv.x, v: uv.y });
        }
        Ok(Vector2::new(
            self.fx() * b.x / b.z + self.cx(),
            self.fy() * b.y / b.z + self.cy(),
        ))
    }

    /// The distorted normalised radius of the image corner farthest from the
    /// principal point (corners of the pixel area, `(-0.5, -0.5)` etc.).
    fn farthest_corner_radius(&self) -> f64 {
        let (w, h) = (self.width as f64 - 0.5, self.height as f64 - 0.5);
        let mut best: f64 = 0.0;
        for (u, v) in [(-0.5, -0.5), (w, -0.5), (-0.5, h), (w, h)] {
            let x = (u - self.cx()) / self.fx();
            let y = (v - self.cy()) / self.fy();
            best = best.max(x.hypot(y));
        }
        best
    }

    /// Checks that the radial mapping (Brown-Conrady: `r -> r_d = r (1 + k1
    /// r^2 + k2 r^4 + k3 r^6)` on the normalised plane; Kannala-Brandt:
    /// `theta -> theta_d`) is strictly increasing from 0 out to the
    /// undistorted radius whose distorted radius is that of the farthest
    /// image corner, i.e. every pixel of the image is the image of exactly
    /// one ray near the axis. The error names the radius where it folds
    /// (tangential terms are not part of this check).
    pub fn radial_distortion_is_monotonic(&self) -> Result<(), CameraError> {
        self.validate()?;
        let needed = self.farthest_corner_radius();
        let (c, n) = self.radial_coeffs();
        let c = &c[..n];
        let variable = match self.lens {
            LensModel::BrownConrady => "r",
            LensModel::KannalaBrandt => "theta",
        };
        let folds = |fold: f64, max_distorted: f64| CameraError::DistortionFolds {
            lens: self.lens,
            variable,
            fold,
            max_distorted,
            needed,
            coefficients: c.to_vec(),
        };
        match radial_walk(c, needed, self.radial_cap()) {
            RadialWalk::Reached(t) => {
                if radial_increasing_up_to(c, t) {
                    Ok(())
                } else {
                    Err(folds(t, radial_eval(c, t).0))
                }
            }
            RadialWalk::Folds {
                fold,
                max_distorted,
            } => Err(folds(fold, max_distorted)),
            RadialWalk::Capped => {
                let cap = if self.radial_cap().is_finite() {
                    self.radial_cap()
                } else {
                    64.0 * needed
                };
                Err(folds(cap, radial_eval(c, cap).0))
            }
        }
    }

    /// Horizontal and vertical full field of view (degrees) through the
    /// principal point: the angles from the optical axis of the rays at the
    /// left and right image edges (`u = -0.5`, `u = width - 0.5`, `v = cy`)
    /// added, likewise top and bottom at `u = cx`. An edge pixel that cannot
    /// be unprojected (beyond the fold) contributes the largest angle the
    /// model images along the axis (r or theta at the fold).
    pub fn field_of_view_deg(&self) -> (f64, f64) {
        let (cx, cy) = (self.cx(), self.cy());
        let (w, h) = (self.width as f64 - 0.5, self.height as f64 - 0.5);
        let half = |u: f64, v: f64| -> f64 {
            match self.unproject(&Vector2::new(u, v)) {
                Ok(b) => b.z.clamp(-1.0, 1.0).acos(),
                Err(_) => {
                    let (c, n) = self.radial_coeffs();
                    let fold = radial_fold(&c[..n], self.radial_cap());
                    match (self.lens, fold) {
                        (LensModel::BrownConrady, Some(r)) => r.atan(),
                        (LensModel::BrownConrady, None) => FRAC_PI_2,
                        (LensModel::KannalaBrandt, Some(t)) => t,
                        (LensModel::KannalaBrandt, None) => KB_MAX_THETA,
                    }
                }
            }
        };
        let hfov = half(-0.5, cy) + half(w, cy);
        let vfov = half(cx, -0.5) + half(cx, h);
        (hfov.to_degrees(), vfov.to_degrees())
    }

    /// Whether `uv` lies inside the image shrunk by `margin_px`:
    /// `-0.5 + margin <= u <= width - 0.5 - margin`, likewise `v`.
    pub fn in_image(&self, uv: &Vector2<f64>, margin_px: f64) -> bool {
        let (w, h) = (self.width as f64, self.height as f64);
        uv.x >= -0.5 + margin_px
            && uv.x <= w - 0.5 - margin_px
            && uv.y >= -0.5 + margin_px
            && uv.y <= h - 0.5 - margin_px
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn left_cam() -> CameraModel {
        CameraModel::new(
            LensModel::BrownConrady,
            640,
            480,
            536.07,
            536.02,
            342.37,
            235.54,
            &[-0.2651, -0.0467, 0.0018, -0.0003, 0.2523],
        )
        .unwrap()
    }

    fn hand_cam() -> CameraModel {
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

    fn kb_cam() -> CameraModel {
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
    fn kb_wide() -> CameraModel {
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

    /// Unprojects a dense grid and re-projects. Returns (max px error, number
    /// of pixels that unprojected, number that errored).
    fn grid_round_trip(cam: &CameraModel, step: f64) -> (f64, usize, usize) {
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

    #[test]
    fn round_trip_kannala_brandt() {
        let cam = kb_cam();
        let (c, n) = cam.radial_coeffs();
        let RadialWalk::Folds {
            fold,
            max_distorted,
        } = radial_walk(&c[..n], 10.0, KB_MAX_THETA)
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

    /// A point in front whose pixel is valid: uniform over the image, or
    /// (corner_bias) near an image corner, moving towards the centre until
    /// the pixel is in the invertible region.
    fn random_valid_point(cam: &CameraModel, rng: &mut ChaCha8Rng, corner_bias: bool) -> Vec3 {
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

    #[test]
    fn point_pixel_ray_agreement() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for cam in [left_cam(), hand_cam(), kb_cam(), kb_wide()] {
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
                // Brown-Conrady projects points beyond its fold too (as
                // OpenCV does); those are not images the inverse can return.
                let (c, k) = cam.radial_coeffs();
                if cam.lens == LensModel::BrownConrady
                    && !radial_increasing_up_to(&c[..k], (p.x / p.z).hypot(p.y / p.z))
                {
                    continue;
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
        for cam in [left_cam(), hand_cam(), kb_cam(), kb_wide()] {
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
                    let (Some(a), Some(b)) = (cam.project(&(p + dp)), cam.project(&(p - dp)))
                    else {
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
                        worst_k_at =
                            format!("{} d/d{} at {p:?}", cam.lens, cam.lens.param_names()[k]);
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

    // ------------------------------------------------------------------
    // Agreement with OpenCV's calibrateCamera on the reference data.
    // ------------------------------------------------------------------

    fn reference_json() -> serde_json::Value {
        let candidates = [
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../shared/data/opencv-reference.json"
            ),
            "/work/shared/data/opencv-reference.json",
        ];
        for path in candidates {
            if let Ok(text) = std::fs::read_to_string(path) {
                return serde_json::from_str(&text)
                    .unwrap_or_else(|e| panic!("{path} is not valid JSON: {e}"));
            }
        }
        panic!(
            "OpenCV reference data is missing: looked for {candidates:?} (shared/data/opencv-reference.json)"
        )
    }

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
        let m = &d[set][cam_key];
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
        let d = reference_json();
        check_opencv_set(&d, "opencv_samples_stereo", "left");
        check_opencv_set(&d, "opencv_samples_stereo", "right");
        check_opencv_set(&d, "fisheye_11x8_1280x960", "mono");
    }

    // ------------------------------------------------------------------
    // Bad input.
    // ------------------------------------------------------------------

    #[test]
    fn new_rejects_bad_parameters() {
        let bc = LensModel::BrownConrady;
        let d5 = [0.0; 5];
        let e = CameraModel::new(bc, 640, 480, f64::NAN, 500.0, 320.0, 240.0, &d5).unwrap_err();
        assert!(
            matches!(e, CameraError::NonFinite { name: "fx", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("fx"));
        let e = CameraModel::new(bc, 640, 480, 500.0, -5.0, 320.0, 240.0, &d5).unwrap_err();
        assert!(
            matches!(e, CameraError::NonPositiveFocal { name: "fy", .. }),
            "{e}"
        );
        assert!(e.to_string().contains("fy"));
        let mut bad = d5;
        bad[3] = f64::INFINITY;
        let e = CameraModel::new(bc, 640, 480, 500.0, 500.0, 320.0, 240.0, &bad).unwrap_err();
        assert!(e.to_string().contains("p2"), "{e}");
        let e = CameraModel::new(bc, 640, 480, 500.0, 500.0, 320.0, 240.0, &[0.0; 4]).unwrap_err();
        assert!(
            matches!(
                e,
                CameraError::WrongDistortionLength {
                    expected: 5,
                    got: 4,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("brown-conrady"), "{e}");
        let e = CameraModel::new(
            LensModel::KannalaBrandt,
            640,
            480,
            500.0,
            500.0,
            320.0,
            240.0,
            &d5,
        )
        .unwrap_err();
        assert!(e.to_string().contains("k1, k2, k3, k4"), "{e}");
        let e = CameraModel::new(bc, 0, 480, 500.0, 500.0, 320.0, 240.0, &d5).unwrap_err();
        assert!(matches!(e, CameraError::EmptyImage { .. }));
        let e = CameraModel::new(bc, 640, 480, 500.0, 500.0, f64::NAN, 240.0, &d5).unwrap_err();
        assert!(e.to_string().contains("cx"), "{e}");
    }

    #[test]
    fn behind_and_degenerate_points() {
        for cam in [left_cam(), kb_cam(), kb_wide()] {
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
    fn unproject_refuses_pixels_outside_the_valid_region() {
        for (cam, uv) in [
            (hand_cam(), Vector2::new(1e4, -3e4)),
            (hand_cam(), Vector2::new(319.5, 99.5)),
            (kb_cam(), Vector2::new(-0.5, -0.5)),
            (kb_cam(), Vector2::new(1e6, 1e6)),
            (kb_wide(), Vector2::new(5e3, 0.0)),
        ] {
            let e = cam.unproject(&uv).unwrap_err();
            assert!(
                matches!(e, CameraError::UnprojectDidNotConverge { .. }),
                "{uv:?}: {e}"
            );
            assert!(cam.undistort_pixel(&uv).is_err());
        }
        let e = left_cam()
            .unproject(&Vector2::new(f64::NAN, 1.0))
            .unwrap_err();
        assert!(matches!(e, CameraError::NonFinitePixel { .. }));
        // A pixel that sees a ray beyond 90 degrees has no pinhole image.
        let wide = kb_wide();
        let e = wide.undistort_pixel(&Vector2::new(-0.5, -0.5)).unwrap_err();
        assert!(matches!(e, CameraError::NoPinholeImage { .. }), "{e}");
    }

    #[test]
    fn monotonicity_check() {
        left_cam().radial_distortion_is_monotonic().unwrap();
        let wide = CameraModel::new(
            LensModel::BrownConrady,
            1280,
            960,
            500.0,
            500.0,
            639.5,
            479.5,
            &[0.0, -2.0, 0.0, 0.0, 0.0],
        )
        .unwrap();
        // r_d = r (1 - 2 r^4): r_d' = 1 - 10 r^4 = 0 at r = 0.1^(1/4).
        let e = wide.radial_distortion_is_monotonic().unwrap_err();
        let CameraError::DistortionFolds { fold, .. } = e else {
            panic!("{e}")
        };
        assert!((fold - 0.1f64.powf(0.25)).abs() < 1e-9, "{fold}");
        assert!(e.to_string().contains("0.562341"), "{e}");
        // Same lens on a small sensor (corner radius 0.25) passes.
        let small = CameraModel::new(
            LensModel::BrownConrady,
            200,
            150,
            500.0,
            500.0,
            99.5,
            74.5,
            &[0.0, -2.0, 0.0, 0.0, 0.0],
        )
        .unwrap();
        small.radial_distortion_is_monotonic().unwrap();
        // The KB lens folds at about 2.1 rad, before its image corners.
        assert!(kb_cam().radial_distortion_is_monotonic().is_err());
        kb_wide().radial_distortion_is_monotonic().unwrap();
    }

    #[test]
    fn undistort_and_normalized_agree_with_project() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for cam in [left_cam(), hand_cam(), kb_cam()] {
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

    #[test]
    fn field_of_view_and_in_image() {
        let pin = CameraModel::new(
            LensModel::BrownConrady,
            640,
            480,
            400.0,
            400.0,
            319.5,
            239.5,
            &[0.0; 5],
        )
        .unwrap();
        let (h, v) = pin.field_of_view_deg();
        assert!(
            (h - 2.0 * (320.0f64 / 400.0).atan().to_degrees()).abs() < 1e-9,
            "{h}"
        );
        assert!(
            (v - 2.0 * (240.0f64 / 400.0).atan().to_degrees()).abs() < 1e-9,
            "{v}"
        );
        let (h, _) = left_cam().field_of_view_deg();
        assert!(
            h > 2.0 * (320.0f64 / 536.0).atan().to_degrees(),
            "barrel widens: {h}"
        );
        // The KB lens is clipped by its fold horizontally.
        let (h, v) = kb_cam().field_of_view_deg();
        assert!(h.is_finite() && v.is_finite() && h > 200.0, "{h} {v}");
        assert!(pin.in_image(&Vector2::new(-0.5, 479.5), 0.0));
        assert!(!pin.in_image(&Vector2::new(-0.6, 10.0), 0.0));
        assert!(!pin.in_image(&Vector2::new(2.0, 10.0), 3.0));
        assert!(pin.in_image(&Vector2::new(636.5, 10.0), 3.0));
        assert!(!pin.in_image(&Vector2::new(f64::NAN, 10.0), 0.0));
    }

    #[test]
    fn records_and_params() {
        let cam = left_cam();
        let rec = cam.to_record();
        let json = serde_json::to_string(&rec).unwrap();
        assert!(json.contains("\"model\":\"brown-conrady\""), "{json}");
        let back: LensRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(CameraModel::from_record(&back, 640, 480).unwrap(), cam);
        let kb: LensRecord = serde_json::from_str(
            r#"{"model":"kannala-brandt","fx":330,"fy":330,"cx":639.5,"cy":479.5,"distortion":[0.05,-0.01,0.002,-0.0005]}"#,
        )
        .unwrap();
        assert_eq!(CameraModel::from_record(&kb, 1280, 960).unwrap(), kb_cam());
        assert!(
            serde_json::from_str::<LensRecord>(
                r#"{"model":"kannala-brandt","fx":1,"fy":1,"cx":0,"cy":0,"distortion":[],"skew":0}"#
            )
            .is_err()
        );
        let short = LensRecord {
            distortion: vec![0.1],
            ..rec.clone()
        };
        assert!(CameraModel::from_record(&short, 640, 480).is_err());
        assert_eq!(LensModel::BrownConrady.param_names().len(), 9);
        assert_eq!(
            LensModel::KannalaBrandt.distortion_names(),
            &["k1", "k2", "k3", "k4"]
        );
        assert_eq!(LensModel::KannalaBrandt.num_params(), 8);
        let kbc = kb_cam();
        assert_eq!(kbc.params[8], 0.0);
        assert_eq!(kbc.param_slice().len(), 8);
        let p2 = kbc.with_params(&[1.0; 9]);
        assert_eq!(p2.params[8], 0.0);
        assert_eq!(p2.distortion(), &[1.0; 4]);
        assert_eq!(cam.distortion()[4], 0.2523);
    }
}
