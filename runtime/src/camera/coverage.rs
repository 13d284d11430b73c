//! Which part of the image a lens images one to one: the check that the
//! radial mapping is increasing out to the farthest image corner, and the
//! field of view. Generic over the lens models (radial coefficients, cap and
//! fold angle come from each model).

use nalgebra::Vector2;

use super::radial::{RadialWalk, radial_eval, radial_fold, radial_increasing_up_to, radial_walk};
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
        let variable = self.lens.spec().radial_variable;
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
                    self.lens.fold_angle(fold)
                }
            }
        };
        let hfov = half(-0.5, cy) + half(w, cy);
        let vfov = half(cx, -0.5) + half(cx, h);
        (hfov.to_degrees(), vfov.to_degrees())
    }
}
