//! Rigid-body geometry and the frame conventions used everywhere in tagan.
//!
//! # Conventions (written once, followed everywhere)
//!
//! * A pose is an [`Iso3`] named `a_from_b`: it maps coordinates expressed in
//!   frame `b` to coordinates expressed in frame `a`, `x_a = a_from_b * x_b`.
//!   It is the paper notes' `T_a_b` (the pose of frame b in frame a). So the
//!   notes' `T_tool_cam` is `tool_from_cam`, `T_w_tool(q)` is
//!   `world_from_tool(q)`, and poses compose left to right:
//!   `world_from_cam = world_from_tool * tool_from_cam`.
//! * Frames: `world` (the robot base), `tool` (fixed to the palm, z along the
//!   palm normal, pointing out of the palm), `cam` (one per camera), `board`
//!   (a calibration target).
//! * Camera frames follow the optical convention: z forward along the optical
//!   axis, x right, y down in the image.
//! * Board frames: origin at the first inner corner, x along the board's
//!   columns (corner index `c`), y along its rows (corner index `r`), z into
//!   the board (so a camera looking at the printed side sees z pointing away
//!   from it). Inner corner `(r, c)` sits at `(c * square, r * square, 0)`.
//! * Pixels: `(u, v)` with the origin at the centre of the top-left pixel,
//!   u to the right, v down (OpenCV's convention).
//! * Rotations are stored as unit quaternions; serialised as
//!   `[x, y, z, w]` (ROS order) under a key that says so.
//! * Twists are `(v, w)`: linear part first, angular part second.
//! * Small pose perturbations are applied on the left:
//!   `a_from_b <- exp(delta) * a_from_b`, `delta = (rho, phi)` with the
//!   rotation vector `phi` and the translation increment `rho`, i.e.
//!   `R <- Exp(phi) R`, `t <- Exp(phi) t + rho` ... see [`perturb_left`].

use nalgebra::{
    Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};
use serde::{Deserialize, Serialize};

/// A rigid transform `a_from_b` (see the module docs).
pub type Iso3 = Isometry3<f64>;
/// A 3-vector.
pub type Vec3 = Vector3<f64>;
/// A 3x3 matrix.
pub type Mat3 = Matrix3<f64>;

/// The skew-symmetric (cross-product) matrix `[v]x`, so `[v]x w = v x w`.
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// SO(3) exponential of a rotation vector (axis times angle, rad).
pub fn so3_exp(phi: &Vec3) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*phi)
}

/// SO(3) logarithm: the rotation vector (axis times angle in [0, pi]).
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vec3 {
    q.scaled_axis()
}

/// Rotation angle of a rotation, in radians, in [0, pi].
pub fn rotation_angle(q: &UnitQuaternion<f64>) -> f64 {
    q.angle()
}

/// Builds a pose from a rotation vector (rad) and a translation (m).
pub fn iso_from_rotvec(rotvec: &Vec3, t: &Vec3) -> Iso3 {
    Iso3::from_parts(Translation3::from(*t), so3_exp(rotvec))
}

/// Applies a left perturbation `delta = (rho, phi)`:
/// `R' = Exp(phi) R`, `t' = Exp(phi) t + rho`.
///
/// This is `exp(delta) * pose` with the "decoupled" SE(3) retraction (the
/// translation part is not coupled to the rotation through the SE(3) V
/// matrix). Its derivative at `delta = 0` acting on a point `x_b` is
/// `d(a_from_b * x_b)/d delta = [ I | -[a_from_b * x_b]x ]`.
pub fn perturb_left(pose: &Iso3, delta: &Vector6<f64>) -> Iso3 {
    let rho = Vec3::new(delta[0], delta[1], delta[2]);
    let phi = Vec3::new(delta[3], delta[4], delta[5]);
    let dq = so3_exp(&phi);
    let rotation = dq * pose.rotation;
    let translation = dq * pose.translation.vector + rho;
    Iso3::from_parts(Translation3::from(translation), rotation)
}

/// `d(a_from_b * x_b) / d delta` at `delta = 0` for [`perturb_left`]:
/// `[ I | -[p]x ]` with `p = a_from_b * x_b`.
pub fn perturbation_jacobian(p: &Vec3) -> nalgebra::Matrix3x6<f64> {
    let mut j = nalgebra::Matrix3x6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(p)));
    j
}

/// Rotation angle (deg) and translation distance (m) between two poses of
/// the same frame: `a^-1 * b`.
pub fn pose_distance(a: &Iso3, b: &Iso3) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        d.rotation.angle().to_degrees(),
        (a.translation.vector - b.translation.vector).norm(),
    )
}

/// Re-orthonormalises a nearly-rotation matrix (e.g. a float-rounded
/// recorded pose) onto SO(3) by the closest rotation in the Frobenius norm.
pub fn closest_rotation(m: &Mat3) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (
        svd.u.unwrap_or_else(Mat3::identity),
        svd.v_t.unwrap_or_else(Mat3::identity),
    );
    let mut d = Mat3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Rotation3::from_matrix_unchecked(u * d * v_t)
}

/// A row-major 4x4 homogeneous matrix to a pose, re-orthonormalising the
/// rotation block.
pub fn iso_from_row_major_4x4(m: &[f64; 16]) -> Iso3 {
    let r = Mat3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let rot = closest_rotation(&r);
    Iso3::from_parts(
        Translation3::new(m[3], m[7], m[11]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// A serialisable pose: unit quaternion `[x, y, z, w]` and translation in
/// metres. Used by the rig file and the calibration bundle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRecord {
    /// Unit quaternion, ROS order `[x, y, z, w]`.
    pub quaternion_xyzw: [f64; 4],
    /// Translation in metres.
    pub translation_m: [f64; 3],
}

/// Why a [`PoseRecord`] is not a valid pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A component is NaN or infinite.
    #[error("pose has a non-finite number")]
    NonFinite,
    /// The quaternion's norm is not 1 (within 1e-6).
    #[error("quaternion is not unit length (norm {0:.9})")]
    NonUnitQuaternion(f64),
}

impl PoseRecord {
    /// Records a pose (the quaternion normalised, `w >= 0`).
    pub fn from_iso(iso: &Iso3) -> Self {
        let q = iso.rotation.quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        let t = iso.translation.vector;
        Self {
            quaternion_xyzw: [s * q.i, s * q.j, s * q.k, s * q.w],
            translation_m: [t.x, t.y, t.z],
        }
    }

    /// The pose, after checking it is finite with a unit quaternion.
    pub fn to_iso(&self) -> Result<Iso3, PoseError> {
        let [x, y, z, w] = self.quaternion_xyzw;
        let all = [
            x,
            y,
            z,
            w,
            self.translation_m[0],
            self.translation_m[1],
            self.translation_m[2],
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(PoseError::NonFinite);
        }
        let norm = (x * x + y * y + z * z + w * w).sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(PoseError::NonUnitQuaternion(norm));
        }
        let q = UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z));
        let [tx, ty, tz] = self.translation_m;
        Ok(Iso3::from_parts(Translation3::new(tx, ty, tz), q))
    }
}

/// The 6x6 adjoint that maps a twist `(v, w)` expressed in frame `b` to the
/// same motion expressed in frame `a`, for the pose `a_from_b`:
/// `Ad = [R, [t]x R; 0, R]`.
pub fn adjoint(a_from_b: &Iso3) -> nalgebra::Matrix6<f64> {
    let r = a_from_b.rotation.to_rotation_matrix().into_inner();
    let t = a_from_b.translation.vector;
    let mut ad = nalgebra::Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(0, 3).copy_from(&(skew(&t) * r));
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    ad
}

/// Two unit vectors `(x, y)` that make `(x, y, z)` a right-handed
/// orthonormal basis around the unit vector `z` (`x` is perpendicular to
/// the world x axis, or to the world y axis when `z` is near the x axis).
pub fn basis_around(z: &Vec3) -> (Vec3, Vec3) {
    let hint = if z.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let x = hint.cross(z).normalize();
    let y = z.cross(&x);
    (x, y)
}

/// Rotation whose z axis points along `forward` with a roll about it.
pub fn look_rotation(forward: &Vec3, roll: f64) -> UnitQuaternion<f64> {
    let z = forward.normalize();
    let (x, y) = basis_around(&z);
    let m = Mat3::from_columns(&[x, y, z]);
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    r * UnitQuaternion::from_axis_angle(&Vec3::z_axis(), roll)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_record_round_trip() {
        let iso = iso_from_rotvec(&Vec3::new(0.3, -1.2, 2.0), &Vec3::new(0.1, -0.2, 0.3));
        let rec = PoseRecord::from_iso(&iso);
        let back = rec.to_iso().unwrap();
        let (deg, m) = pose_distance(&iso, &back);
        assert!(deg < 1e-9 && m < 1e-12);
    }

    #[test]
    fn pose_record_rejects_bad_quaternions() {
        let mut rec = PoseRecord::from_iso(&Iso3::identity());
        rec.quaternion_xyzw = [0.0, 0.0, 0.0, 0.9];
        assert!(matches!(rec.to_iso(), Err(PoseError::NonUnitQuaternion(_))));
        rec.quaternion_xyzw = [0.0, 0.0, 0.0, f64::NAN];
        assert_eq!(rec.to_iso(), Err(PoseError::NonFinite));
    }

    #[test]
    fn perturb_left_derivative_matches_finite_differences() {
        let pose = iso_from_rotvec(&Vec3::new(0.4, 0.1, -0.7), &Vec3::new(0.5, -0.1, 0.2));
        let x = Vec3::new(0.03, -0.2, 0.9);
        let y = pose * nalgebra::Point3::from(x);
        let analytic_rot = -skew(&y.coords);
        let h = 1e-6;
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            let yp = perturb_left(&pose, &d) * nalgebra::Point3::from(x);
            d[k] = -h;
            let ym = perturb_left(&pose, &d) * nalgebra::Point3::from(x);
            let fd = (yp.coords - ym.coords) / (2.0 * h);
            let an = if k < 3 {
                Vec3::from_fn(|i, _| if i == k { 1.0 } else { 0.0 })
            } else {
                analytic_rot.column(k - 3).into_owned()
            };
            assert!((fd - an).norm() < 1e-8, "column {k}: {fd} vs {an}");
        }
    }

    #[test]
    fn closest_rotation_fixes_rounding() {
        let r = so3_exp(&Vec3::new(0.2, 0.3, -0.1))
            .to_rotation_matrix()
            .into_inner();
        let noisy = r + Mat3::from_element(2e-5);
        let fixed = closest_rotation(&noisy).into_inner();
        assert!((fixed.transpose() * fixed - Mat3::identity()).norm() < 1e-12);
        assert!((fixed - r).norm() < 1e-4);
    }
}
