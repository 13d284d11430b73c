//! Bouguet's stereo rectification, as OpenCV's `cv::stereoRectify` computes
//! its rotations (`R1, R2`) and projections (`P1, P2`, `Q`).
//!
//! With OpenCV's `R, T` (`x_right = R x_left + T`, [`super::ExportPair`]):
//!
//! ```text
//! r_r = exp(-log(R) / 2)                  half of the relative rotation, undone
//! t   = r_r T
//! u   = sign(t_i) e_i,  i = x if |t_x| > |t_y| (horizontal pair), else y
//! w_R = exp(acos(|t_i| / |t|) (t x u) / |t x u|)   turns t onto the axis u
//! R1  = w_R r_r^T,   R2 = w_R r_r,   t' = R2 T   (t' = (t'_i along e_i only))
//! ```
//!
//! `R1` maps left-camera coordinates to the rectified frame, `R2` likewise
//! for the right camera; the two rectified frames share their orientation
//! and differ by `t'` along `e_i` only, so a world point has one row (one
//! column for a vertical pair) in both rectified images. The new camera
//! matrix is shared (`CALIB_ZERO_DISPARITY`): `f' = min(f_y left, f_y right)`
//! (`f_x` for a vertical pair; OpenCV shrinks it further for barrel
//! distortion, and scales by `alpha`: neither is done here) and the
//! principal point `c'` puts the two cameras' principal rays, averaged, at
//! the average image centre. `P1 = [K' | 0]`, `P2 = [K' | K' t']`, i.e.
//! `P2[0][3] = f' t'_x = -f' baseline` for a right camera to the right (the
//! ROS `Tx` convention), and
//! `Q = [1 0 0 -c'_x; 0 1 0 -c'_y; 0 0 0 f'; 0 0 -1/t'_i 0]`.
//!
//! [`rectify_pairs`] rectifies every exported pair once for the formats
//! that write them (OpenCV, ROS), refusing a pair whose right camera does
//! not lie along `+x` of the left (`+y`, below, for a vertical pair): its
//! `Tx = f' t'_x` would be positive and `stereo_image_proc`'s disparities
//! negative ([`ExportError::StereoOrder`]).

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3};

use super::{ExportError, ExportInput, ExportPair};
use crate::camera::CameraModel;
use crate::geometry::{Iso3, so3_exp, so3_log};

/// A stereo rectification: `rect_from_left`, `rect_from_right`, the two
/// projection matrices and the disparity-to-depth matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Rectification {
    /// `R1`: left camera to rectified coordinates.
    pub r_left: Matrix3<f64>,
    /// `R2`: right camera to rectified coordinates.
    pub r_right: Matrix3<f64>,
    /// `P1 = [K' | 0]`.
    pub p_left: Matrix3x4<f64>,
    /// `P2 = [K' | K' t']`.
    pub p_right: Matrix3x4<f64>,
    /// OpenCV's `Q` (disparity to depth).
    pub q: Matrix4<f64>,
    /// Whether the pair is horizontal (rows shared) or vertical (columns).
    pub horizontal: bool,
}

/// Rectifies the pair (see the module docs). Errors if the two optical
/// centres coincide.
pub fn stereo_rectify(
    left: &CameraModel,
    right: &CameraModel,
    right_from_left: &Iso3,
) -> Result<Rectification, String> {
    let t_lr = right_from_left.translation.vector;
    if t_lr.norm().is_nan() || t_lr.norm() <= 1e-9 {
        return Err(format!(
            "the optical centres coincide (|T| = {:e} m): no rectification",
            t_lr.norm()
        ));
    }
    let half = so3_exp(&(-0.5 * so3_log(&right_from_left.rotation)));
    let r_r = half.to_rotation_matrix().into_inner();
    let t = r_r * t_lr;
    let horizontal = t.x.abs() > t.y.abs();
    let i = if horizontal { 0 } else { 1 };
    let mut u = Vector3::zeros();
    u[i] = if t[i] > 0.0 { 1.0 } else { -1.0 };
    let w = t.cross(&u);
    let w_r = if w.norm() > 0.0 {
        let angle = (t[i].abs() / t.norm()).clamp(-1.0, 1.0).acos();
        so3_exp(&(w * (angle / w.norm())))
            .to_rotation_matrix()
            .into_inner()
    } else {
        Matrix3::identity()
    };
    let r_left = w_r * r_r.transpose();
    let r_right = w_r * r_r;
    let t_rect = r_right * t_lr;
    let f = if horizontal {
        left.fy().min(right.fy())
    } else {
        left.fx().min(right.fx())
    };
    let c = shared_principal_point(left, right, &r_left, &r_right, f);
    let k = Matrix3::new(f, 0.0, c.0, 0.0, f, c.1, 0.0, 0.0, 1.0);
    let mut p_left = Matrix3x4::zeros();
    p_left.fixed_view_mut::<3, 3>(0, 0).copy_from(&k);
    let mut p_right = p_left;
    p_right[(i, 3)] = f * t_rect[i];
    let mut q = Matrix4::zeros();
    q[(0, 0)] = 1.0;
    q[(1, 1)] = 1.0;
    q[(0, 3)] = -c.0;
    q[(1, 3)] = -c.1;
    q[(2, 3)] = f;
    q[(3, 2)] = -1.0 / t_rect[i];
    Ok(Rectification {
        r_left,
        r_right,
        p_left,
        p_right,
        q,
        horizontal,
    })
}

/// The rectification of every pair of `input`, in [`ExportInput::pairs`]
/// order, each checked to be in left-to-right order (see the module docs).
pub fn rectify_pairs(input: &ExportInput) -> Result<Vec<Rectification>, ExportError> {
    input.pairs.iter().map(|p| rectify_pair(input, p)).collect()
}

/// One pair's rectification, its order checked.
fn rectify_pair(input: &ExportInput, p: &ExportPair) -> Result<Rectification, ExportError> {
    let (l, r) = (&input.cameras[p.left], &input.cameras[p.right]);
    let rect = stereo_rectify(&l.model, &r.model, &p.right_from_left).map_err(|message| {
        ExportError::Rectify {
            left: l.name.clone(),
            right: r.name.clone(),
            message,
        }
    })?;
    let (axis, p2_name, side) = if rect.horizontal {
        (0, "Tx", "to the left of")
    } else {
        (1, "Ty", "above")
    };
    // P2[i][3] = f' t'_i with t' the left camera's centre in the right
    // rectified frame: negative when the right camera lies along +axis.
    let p2_value = rect.p_right[(axis, 3)];
    if p2_value >= 0.0 {
        return Err(ExportError::StereoOrder {
            left: l.name.clone(),
            right: r.name.clone(),
            side,
            distance_m: p2_value / rect.p_right[(axis, axis)],
            p2_name,
            p2_value,
        });
    }
    Ok(rect)
}

/// The principal point shared by both rectified images: the average image
/// centre minus the average rectified image (focal `f`, principal point 0)
/// of the two principal rays.
fn shared_principal_point(
    left: &CameraModel,
    right: &CameraModel,
    r_left: &Matrix3<f64>,
    r_right: &Matrix3<f64>,
    f: f64,
) -> (f64, f64) {
    let mut sum = (0.0, 0.0);
    for (cam, r) in [(left, r_left), (right, r_right)] {
        let ray = r * Vector3::z();
        let centre = (
            (cam.width as f64 - 1.0) / 2.0,
            (cam.height as f64 - 1.0) / 2.0,
        );
        sum.0 += centre.0 - f * ray.x / ray.z;
        sum.1 += centre.1 - f * ray.y / ray.z;
    }
    (sum.0 / 2.0, sum.1 / 2.0)
}
