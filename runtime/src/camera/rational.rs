//! OpenCV's rational 8-coefficient lens model (`cv::projectPoints` with
//! `CALIB_RATIONAL_MODEL`; ROS `rational_polynomial`; mrcal
//! `LENSMODEL_OPENCV8`), exactly as OpenCV defines it:
//!
//! ```text
//! radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
//! x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
//! u = fx x_d + cx,   v = fy y_d + cy
//! ```
//!
//! Parameters `[fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6]` (OpenCV's
//! order). Projection, Jacobians and inversion are those of
//! [`super::opencv_plane`]; the one-to-one region also ends at a pole of the
//! denominator.

use nalgebra::Vector2;

use super::lens::{Lens, LensSpec, Projection};
use super::opencv_plane::Plane;
use super::{CameraError, CameraModel};
use crate::geometry::Vec3;

/// OpenCV's rational model (see the module docs).
pub(super) struct OpencvRational;

impl Lens for OpencvRational {
    const SPEC: LensSpec = LensSpec {
        name: "opencv-rational",
        cli_name: "opencv8",
        cli_aliases: &["opencv-rational", "rational", "rational-polynomial"],
        param_names: &[
            "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
        ],
        hold_order: &["k6", "k5", "k4", "k3"],
        starts: &[&[0.0; 8]],
        pinhole_start: true,
        regularisation: 1.0,
    };

    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64> {
        Plane::of(cam, true).distort(xn.x, xn.y).0
    }

    fn project_with_jacobians(cam: &CameraModel, p_cam: &Vec3) -> Option<Projection> {
        Plane::of(cam, true).project(cam, p_cam)
    }

    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        Plane::of(cam, true).unproject(target, tol)
    }

    /// `r -> r_d = r radial(r^2)` increasing (and no pole) out to `needed`.
    fn one_to_one_to(cam: &CameraModel, needed: f64) -> Result<(), CameraError> {
        Plane::of(cam, true)
            .radial()
            .one_to_one_to(cam, needed, "r", f64::INFINITY)
    }

    /// `atan(r)` at the fold or pole, 90 degrees if there is none.
    fn max_angle(cam: &CameraModel) -> f64 {
        match Plane::of(cam, true).radial().fold(f64::INFINITY) {
            Some(r) => r.atan(),
            None => std::f64::consts::FRAC_PI_2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{grid_round_trip, rational_cam};
    use super::*;
    use crate::camera::LensModel;

    #[test]
    fn round_trip_rational() {
        let cam = rational_cam();
        let (err, ok, bad) = grid_round_trip(&cam, 2.0);
        eprintln!("rational: max round-trip {err:.3e} px over {ok} px ({bad} failed)");
        assert_eq!(bad, 0);
        assert!(err < 1e-10, "{err}");
        cam.radial_distortion_is_monotonic().unwrap();
    }

    #[test]
    fn with_k4_to_k6_zero_it_is_brown_conrady() {
        let r = rational_cam();
        let mut tail = r.params;
        tail[9..12].fill(0.0);
        let zero_tail = r.with_params(&tail);
        let mut brown = CameraModel {
            lens: LensModel::BrownConrady,
            ..r
        };
        brown = brown.with_params(&r.params[..9]);
        brown.validate().unwrap();
        for p in [Vec3::new(0.1, -0.2, 1.0), Vec3::new(-0.4, 0.3, 0.8)] {
            assert_eq!(brown.project(&p), zero_tail.project(&p));
        }
    }
}
