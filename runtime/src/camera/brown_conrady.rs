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
//! Parameters `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`: OpenCV's rational
//! model with `k4 = k5 = k6 = 0`, whose projection, Jacobians and inversion
//! are written once in [`super::opencv_plane`].

use nalgebra::Vector2;

use super::lens::{Lens, LensSpec, Projection};
use super::opencv_plane::Plane;
use super::{CameraError, CameraModel};
use crate::geometry::Vec3;

pub use super::opencv_plane::BROWN_MIN_Z;

/// The Brown-Conrady model (see the module docs).
pub(super) struct BrownConrady;

impl Lens for BrownConrady {
    const SPEC: LensSpec = LensSpec {
        name: "brown-conrady",
        cli_name: "brown5",
        cli_aliases: &["brown-conrady", "brown"],
        param_names: &["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"],
        hold_order: &["k3", "k2"],
        starts: &[&[0.0; 5]],
        pinhole_start: true,
        regularisation: 0.0,
    };

    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64> {
        Plane::of(cam, false).distort(xn.x, xn.y).0
    }

    fn project_with_jacobians(cam: &CameraModel, p_cam: &Vec3) -> Option<Projection> {
        Plane::of(cam, false).project(cam, p_cam)
    }

    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3> {
        Plane::of(cam, false).unproject(target, tol)
    }

    /// `r -> r_d = r (1 + k1 r^2 + k2 r^4 + k3 r^6)` increasing out to `needed`.
    fn one_to_one_to(cam: &CameraModel, needed: f64) -> Result<(), CameraError> {
        Plane::of(cam, false)
            .radial()
            .one_to_one_to(cam, needed, "r", f64::INFINITY)
    }

    /// `atan(r)` at the fold, 90 degrees if it does not fold.
    fn max_angle(cam: &CameraModel) -> f64 {
        match Plane::of(cam, false).radial().fold(f64::INFINITY) {
            Some(r) => r.atan(),
            None => std::f64::consts::FRAC_PI_2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{grid_round_trip, hand_cam, left_cam};
    use super::*;
    use crate::camera::LensModel;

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
