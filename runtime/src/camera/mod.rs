//! Camera (lens) models, one file per model, each implementing the lens
//! trait in `lens.rs`: pinhole + Brown-Conrady distortion
//! ([`brown_conrady`]), OpenCV's rational 8-coefficient model
//! ([`rational`]; both share `opencv_plane.rs`), the Kannala-Brandt /
//! equidistant fisheye model ([`kannala_brandt`]), each exactly as OpenCV
//! defines it, and the double sphere ([`double_sphere`]) and enhanced
//! unified ([`eucm`]) models as Kalibr and Basalt define them.
//!
//! # Conventions
//!
//! * Camera frame: z forward along the optical axis, x right, y down (see
//!   [`crate::geometry`]).
//! * Pixels `(u, v)`: origin at the centre of the top-left pixel, u right,
//!   v down (OpenCV). The image covers `[-0.5, width - 0.5] x [-0.5, height - 0.5]`.
//! * Parameters are stored as `[fx, fy, cx, cy, distortion...]`, the
//!   distortion in OpenCV order: Brown-Conrady `k1, k2, p1, p2, k3`,
//!   rational `k1, k2, p1, p2, k3, k4, k5, k6`, Kannala-Brandt `k1, k2, k3,
//!   k4`; double sphere `xi, alpha`; EUCM `alpha, beta`. There is no skew.
//!
//! The projection equations of each model are in its file.
//!
//! # Inversion
//!
//! [`CameraModel::unproject`] inverts the distortion by Newton's method with
//! the analytic Jacobian (2-D for the OpenCV models, 1-D in `theta` for
//! Kannala-Brandt), with a bracketed fallback, or in closed form (double
//! sphere, EUCM), and accepts the answer only if it re-projects to within
//! [`UNPROJECT_TOL_PX`] and lies in the region where the model is one to one
//! (the radial mapping still increasing and, for the OpenCV models, the
//! distortion Jacobian with a positive determinant; the valid projection
//! region of the closed-form ones). Anything else is
//! [`CameraError::UnprojectDidNotConverge`], never a wrong ray.
//!
//! # Adding a lens model
//!
//! One new file with a unit struct implementing the lens trait (names,
//! distortion, Jacobians, inversion) and one line in the `lens_models!` list
//! below. `MAX_PARAMS`, the name tables, parsing and the CLI values follow.

use nalgebra::{Matrix2x3, SMatrix, Vector2};
use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;

pub mod bayer;
pub mod brown_conrady;
mod closed_form;
mod coverage;
pub mod double_sphere;
pub mod eucm;
pub mod kannala_brandt;
mod lens;
mod opencv_plane;
mod radial;
pub mod rational;
#[cfg(test)]
mod tests;

use brown_conrady::BrownConrady;
use double_sphere::DoubleSphere;
use eucm::Eucm;
use kannala_brandt::KannalaBrandt;
use lens::lens_models;
use rational::OpencvRational;

pub use brown_conrady::BROWN_MIN_Z;
pub use kannala_brandt::KB_MAX_THETA;
pub use lens::UnknownLensModel;

lens_models! {
    /// Which lens model a camera uses. Parse it with `str::parse` (file name,
    /// CLI name or alias) or as a `clap::ValueEnum` (`brown5`, alias
    /// `brown-conrady`, `brown`; `kannala-brandt`, alias `kb`, `fisheye`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub enum LensModel {
        /// Pinhole with OpenCV's 5-coefficient Brown-Conrady distortion
        /// `k1, k2, p1, p2, k3` (serialised `"brown-conrady"`).
        BrownConrady => BrownConrady,
        /// OpenCV's `cv::fisheye` equidistant model `k1..k4`
        /// (serialised `"kannala-brandt"`).
        KannalaBrandt => KannalaBrandt,
        /// OpenCV's rational model `k1, k2, p1, p2, k3, k4, k5, k6` (ROS
        /// `rational_polynomial`, mrcal `OPENCV8`; serialised
        /// `"opencv-rational"`).
        #[serde(rename = "opencv-rational")]
        OpencvRational => OpencvRational,
        /// The double sphere model `xi, alpha` (Usenko et al. 2018; Kalibr
        /// `ds`; serialised `"double-sphere"`).
        DoubleSphere => DoubleSphere,
        /// The enhanced unified model `alpha, beta` (Khomutenko et al. 2016;
        /// Kalibr `eucm`; serialised `"eucm"`).
        Eucm => Eucm,
    }
}

/// Largest number of parameters of any lens model (`fx, fy, cx, cy` + 8).
pub const MAX_PARAMS: usize = lens::max_num_params(LensModel::ALL);

/// Re-projection tolerance (px) an unprojection must meet to be accepted
/// (plus `1e-14` times the distorted normalised radius, the rounding floor,
/// which only matters far outside any image).
pub const UNPROJECT_TOL_PX: f64 = 1e-11;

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
    /// A coefficient is outside its model's range.
    #[error("the {lens} coefficient {name} must be in {range} (got {value})")]
    OutOfRange {
        /// The lens model.
        lens: LensModel,
        /// The coefficient (`alpha`, `xi`, `beta`).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// Its range, in words.
        range: &'static str,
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

impl LensRecord {
    /// Every parameter by the model's name for it (`fx`, `fy`, `cx`, `cy`,
    /// then the distortion names), in the model's order.
    pub fn values(&self) -> std::collections::BTreeMap<&'static str, f64> {
        let head = [self.fx, self.fy, self.cx, self.cy];
        self.model
            .param_names()
            .iter()
            .copied()
            .zip(head.iter().chain(&self.distortion).copied())
            .collect()
    }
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
        if let Some((name, value, range)) = self.lens.out_of_range(self) {
            return Err(CameraError::OutOfRange {
                lens: self.lens,
                name,
                value,
                range,
            });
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

    /// The distortion on the normalised plane: `(x/z, y/z) -> (x_d, y_d)`
    /// with `(u, v) = (fx x_d + cx, fy y_d + cy)`. Brown-Conrady: the
    /// polynomial in [`brown_conrady`]. Kannala-Brandt: `theta = atan(r)`,
    /// `(x_d, y_d) = theta_d / r * (x, y)` (identity at `r = 0`).
    pub fn normalized_to_distorted(&self, xn: &Vector2<f64>) -> Vector2<f64> {
        self.lens.normalized_to_distorted(self, xn)
    }

    /// Projects a point in the camera frame to a pixel.
    ///
    /// `None` if the point is not finite, or (Brown-Conrady) `z <= 1e-9`, or
    /// (Kannala-Brandt) its angle from the axis `theta >= KB_MAX_THETA` or
    /// beyond the first fold of `theta -> theta_d` (see [`kannala_brandt`]).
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
        self.lens.project_with_jacobians(self, p_cam)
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
        let target = Vector2::new((u - self.cx()) / self.fx(), (v - self.cy()) / self.fy());
        let fmax = self.fx().max(self.fy());
        // Absolute in px, relaxed to the rounding floor far out of the image.
        let tol = UNPROJECT_TOL_PX / fmax + 1e-14 * target.norm();
        self.lens
            .unproject(self, &target, tol)
            .ok_or(CameraError::UnprojectDidNotConverge { u, v })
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
