//! Which part of the image a lens images one to one: the check that the
//! radial mapping is increasing out to the farthest image corner (or the
//! farthest observed pixel), and the field of view. Generic over the lens
//! models (each says how far it is one to one, and its widest angle).

use nalgebra::Vector2;

use super::{CameraError, CameraModel};

impl CameraModel {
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

    /// Checks that the lens images one to one over the whole image: along
    /// every radial line the mapping from rays to distorted radius
    /// (Brown-Conrady and OpenCV's rational model: `r -> r_d` on the
    /// normalised plane; Kannala-Brandt: `theta -> theta_d`; double sphere
    /// and EUCM: inside their valid projection region) is strictly
    /// increasing from 0 out to the radius of the farthest image corner, so
    /// every pixel is the image of exactly one ray near the axis. The error
    /// names where it folds (tangential terms are not part of this check).
    pub fn radial_distortion_is_monotonic(&self) -> Result<(), CameraError> {
        self.validate()?;
        self.lens.one_to_one_to(self, self.farthest_corner_radius())
    }

    /// As [`CameraModel::radial_distortion_is_monotonic`], out to the
    /// farthest of `pixels` from the principal point instead of the farthest
    /// image corner: whether the lens is one to one over the field a set of
    /// views covers.
    pub fn one_to_one_over(&self, pixels: &[Vector2<f64>]) -> Result<(), CameraError> {
        self.validate()?;
        let needed = pixels
            .iter()
            .map(|p| ((p.x - self.cx()) / self.fx()).hypot((p.y - self.cy()) / self.fy()))
            .fold(0.0, f64::max);
        self.lens.one_to_one_to(self, needed)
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
                Err(_) => self.lens.max_angle(self),
            }
        };
        let hfov = half(-0.5, cy) + half(w, cy);
        let vfov = half(cx, -0.5) + half(cx, h);
        (hfov.to_degrees(), vfov.to_degrees())
    }
}
