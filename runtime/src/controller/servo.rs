//! Visual servoing from many hand cameras (paper sec. 4.2-4.3): the image
//! Jacobians of eq. (1)-(9), the orientation error of eq. (11)-(13) and the
//! damped least-squares law of eq. (10)/(14).
//!
//! Pixels here are *undistorted* (ideal pinhole) pixels `m = Abar x_c / z`
//! of the bundle's lens: measured centroids are undistorted with
//! [`crate::camera::CameraModel::undistort_pixel`] before they enter.
//! Everything is fixed-size and allocation-free.

use nalgebra::{Matrix2x3, Matrix2x6, Matrix6, Matrix6xX, Point3, SMatrix, SVector, Vector2};

use super::{JointVec, MAX_DOF};
use crate::camera::CameraModel;
use crate::geometry::{Iso3, Mat3, Vec3, skew};

/// Smallest depth (m) at which a point is considered in front of a camera.
pub const MIN_DEPTH_M: f64 = 1e-3;

/// A 2 x MAX_DOF block of Jacobian rows (unused columns are zero).
pub type Rows2 = SMatrix<f64, 2, MAX_DOF>;
/// A 3 x MAX_DOF block of Jacobian rows (unused columns are zero).
/// One row over the joints.
pub type Rows1 = SMatrix<f64, 1, MAX_DOF>;
/// Three rows over the joints.
pub type Rows3 = SMatrix<f64, 3, MAX_DOF>;

/// The pinhole part of a lens: `Abar = [fx 0 cx; 0 fy cy]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Focal length x (px).
    pub fx: f64,
    /// Focal length y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
}

impl Pinhole {
    /// The pinhole of a lens model.
    pub fn of(model: &CameraModel) -> Pinhole {
        Pinhole {
            fx: model.fx(),
            fy: model.fy(),
            cx: model.cx(),
            cy: model.cy(),
        }
    }

    /// Eq. (1): `m = Abar x_c / z`; `None` unless `z >= MIN_DEPTH_M` and
    /// finite.
    pub fn project(&self, x_c: &Vec3) -> Option<Vector2<f64>> {
        if !(x_c.iter().all(|v| v.is_finite()) && x_c.z >= MIN_DEPTH_M) {
            return None;
        }
        Some(Vector2::new(
            self.fx * x_c.x / x_c.z + self.cx,
            self.fy * x_c.y / x_c.z + self.cy,
        ))
    }

    /// `P = dm/dx_c = (Abar - m e3^T) / z` (2x3), the exact derivative of
    /// eq. (1) (the paper prints the abbreviated `Abar / z`).
    pub fn derivative(&self, x_c: &Vec3, m: &Vector2<f64>) -> Matrix2x3<f64> {
        let iz = 1.0 / x_c.z;
        Matrix2x3::new(
            self.fx * iz,
            0.0,
            (self.cx - m.x) * iz,
            0.0,
            self.fy * iz,
            (self.cy - m.y) * iz,
        )
    }
}

/// Eq. (3): `L_b = P R_c_w` (2x3), the image motion per world displacement
/// of the ball.
pub fn l_b(p: &Matrix2x3<f64>, cam_from_world_rot: &Mat3) -> Matrix2x3<f64> {
    p * cam_from_world_rot
}

/// Eq. (2): `L_m = P [ -I3 | [x_c]x ]` (2x6), the image motion per camera
/// twist `(v_c, w_c)` expressed in the camera frame.
pub fn l_m(p: &Matrix2x3<f64>, x_c: &Vec3) -> Matrix2x6<f64> {
    let mut out = Matrix2x6::zeros();
    out.fixed_view_mut::<2, 3>(0, 0).copy_from(&(-p));
    out.fixed_view_mut::<2, 3>(0, 3).copy_from(&(p * skew(x_c)));
    out
}

/// Eq. (4)/(8): `V_i`, the camera twist in its own frame from the tool
/// twist `(v_tool, w_tool)` in world coordinates (`v_tool` the velocity of
/// the tool origin), using the constant `tool_from_cam` of the bundle:
/// `V_i = [ R_c_w , -R_c_w [t_w_c - t_w_tool]x ; 0 , R_c_w ]`.
pub fn v_matrix(world_from_tool: &Iso3, tool_from_cam: &Iso3) -> Matrix6<f64> {
    let world_from_cam = world_from_tool * tool_from_cam;
    let r_c_w = world_from_cam
        .rotation
        .inverse()
        .to_rotation_matrix()
        .into_inner();
    let d = world_from_cam.translation.vector - world_from_tool.translation.vector;
    let mut v = Matrix6::zeros();
    v.fixed_view_mut::<3, 3>(0, 0).copy_from(&r_c_w);
    v.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-(r_c_w * skew(&d))));
    v.fixed_view_mut::<3, 3>(3, 3).copy_from(&r_c_w);
    v
}

/// One hand camera as the servo knows it (from the bundle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCamera {
    /// The pinhole of the bundle's lens (the lens itself undistorts the
    /// measured centroids).
    pub pinhole: Pinhole,
    /// `tool_from_cam` from the bundle.
    pub tool_from_cam: Iso3,
}

/// One camera's block of the stacked image Jacobians, eq. (5)-(9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraRows {
    /// The (undistorted) projection `m` of the point.
    pub m: Vector2<f64>,
    /// `L_m V_i J_tool` (2 x dof; columns past dof zero).
    pub j_m: Rows2,
    /// `L_b` (2x3).
    pub j_b: Matrix2x3<f64>,
    /// Depth of the point in the camera (m).
    pub depth: f64,
}

/// The camera's rows of `J_m` and `J_b` at the arm pose `world_from_tool`
/// (with its geometric Jacobian `j_tool`, 6 x dof, rows `(v; w)` in world)
/// for the ball at `x_w`. `None` if the ball is behind the camera or a
/// number is not finite.
pub fn camera_rows(
    cam: &ServoCamera,
    world_from_tool: &Iso3,
    j_tool: &Matrix6xX<f64>,
    x_w: &Vec3,
) -> Option<CameraRows> {
    let world_from_cam = world_from_tool * cam.tool_from_cam;
    let x_c = (world_from_cam.inverse() * Point3::from(*x_w)).coords;
    let m = cam.pinhole.project(&x_c)?;
    let p = cam.pinhole.derivative(&x_c, &m);
    let r_c_w = world_from_cam
        .rotation
        .inverse()
        .to_rotation_matrix()
        .into_inner();
    let lv = l_m(&p, &x_c) * v_matrix(world_from_tool, &cam.tool_from_cam);
    let mut j_m = Rows2::zeros();
    for (k, col) in j_tool.column_iter().take(MAX_DOF).enumerate() {
        let c = lv * col;
        j_m[(0, k)] = c[0];
        j_m[(1, k)] = c[1];
    }
    let out = CameraRows {
        m,
        j_m,
        j_b: l_b(&p, &r_c_w),
        depth: x_c.z,
    };
    if out.j_m.iter().chain(out.j_b.iter()).all(|v| v.is_finite()) {
        Some(out)
    } else {
        None
    }
}

/// Eq. (11): `e = z_d x z` (tool z axes: desired, current).
pub fn orientation_error(z_desired: &Vec3, z: &Vec3) -> Vec3 {
    z_desired.cross(z)
}

/// Eq. (12): the score `E = -1/2 e^T e` (0 when aligned).
pub fn orientation_score(e: &Vec3) -> f64 {
    -0.5 * e.norm_squared()
}

/// Eq. (13): `J_e = de/dq = -[z_d]x [z]x J_w` (3 x dof), `J_w` the angular
/// rows of `j_tool`.
pub fn orientation_jacobian(z_desired: &Vec3, z: &Vec3, j_tool: &Matrix6xX<f64>) -> Rows3 {
    let a = -(skew(z_desired) * skew(z));
    let mut out = Rows3::zeros();
    for (k, col) in j_tool.column_iter().take(MAX_DOF).enumerate() {
        let w = Vec3::new(col[3], col[4], col[5]);
        let c = a * w;
        out[(0, k)] = c.x;
        out[(1, k)] = c.y;
        out[(2, k)] = c.z;
    }
    out
}

/// Accumulates the weighted normal equations of the stacked system of
/// eq. (14), `[J_m; J_e] dq = [m_d - m_all - J_b dx; -e]`, and solves the
/// damped least squares of eq. (10): `dq = (J^T W J + lambda^2 I)^-1 J^T W
/// r`, which equals `J^T (J J^T + lambda^2 W^-1)^-1 r` (the damped
/// pseudo-inverse) but is only dof x dof, whatever the number of cameras.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedLeastSquares {
    dof: usize,
    a: SMatrix<f64, MAX_DOF, MAX_DOF>,
    b: JointVec,
    rows: usize,
}

impl DampedLeastSquares {
    /// An empty system with `dof` unknowns (at most [`MAX_DOF`]).
    pub fn new(dof: usize) -> Self {
        DampedLeastSquares {
            dof: dof.min(MAX_DOF),
            a: SMatrix::zeros(),
            b: JointVec::zeros(),
            rows: 0,
        }
    }

    /// Clears the accumulated rows.
    pub fn clear(&mut self) {
        self.a.fill(0.0);
        self.b.fill(0.0);
        self.rows = 0;
    }

    /// Number of rows added.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Adds `R` rows `J` (R x MAX_DOF) with residual `r` and weight `w` per
    /// row (non-finite input is ignored and returns false).
    pub fn add_rows<const R: usize>(
        &mut self,
        j: &SMatrix<f64, R, MAX_DOF>,
        r: &SVector<f64, R>,
        w: f64,
    ) -> bool {
        if !(w.is_finite() && w >= 0.0 && j.iter().chain(r.iter()).all(|v| v.is_finite())) {
            return false;
        }
        self.a += j.transpose() * j * w;
        self.b += j.transpose() * r * w;
        self.rows += R;
        true
    }

    /// Solves with damping `lambda` (in the rows' units per joint unit).
    /// `None` if the system is empty or not positive definite.
    pub fn solve(&self, lambda: f64) -> Option<JointVec> {
        if self.rows == 0 {
            return None;
        }
        let mut a = self.a;
        let l2 = if lambda.is_finite() {
            lambda * lambda
        } else {
            0.0
        };
        for i in 0..MAX_DOF {
            // Unused joints get a unit diagonal: their solution is 0.
            a[(i, i)] += if i < self.dof { l2 } else { 1.0 };
        }
        let chol = a.cholesky()?;
        let x = chol.solve(&self.b);
        if x.iter().all(|v| v.is_finite()) {
            Some(x)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::Bundle;
    use crate::controller::test_rig;
    use crate::rig::CameraKind;

    /// Central-difference check of `J_m`, `J_b` and `J_e` through forward
    /// kinematics, for every hand camera of the default rig.
    #[test]
    fn jacobians_match_finite_differences_for_every_camera() {
        let rig = test_rig();
        let bundle = Bundle::nominal(&rig);
        let arm = &rig.arm;
        let n = arm.dof();
        let q0: Vec<f64> = rig.home_joints.clone();
        let mut q = q0.clone();
        q[0] += 0.1;
        q[2] -= 0.2;
        let mut jac = Matrix6xX::zeros(n);
        let world_from_tool = arm.jacobian_into(&q, &mut jac);
        let mut checked = 0;
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for rc in rig.cameras_of(CameraKind::Hand) {
            let cc = bundle.calibrated_camera(&rig, &rc.name).unwrap();
            let cam = ServoCamera {
                pinhole: Pinhole::of(&cc.model),
                tool_from_cam: cc.parent_from_cam,
            };
            // A ball 0.4 m along the camera's axis, off-centre.
            let world_from_cam = world_from_tool * cam.tool_from_cam;
            let x_w = (world_from_cam * Point3::new(0.07, -0.05, 0.4)).coords;
            let rows = camera_rows(&cam, &world_from_tool, &jac, &x_w).unwrap();
            let m_at = |qq: &[f64], x: &Vec3| {
                let wc = arm.forward(qq) * cam.tool_from_cam;
                cam.pinhole
                    .project(&(wc.inverse() * Point3::from(*x)).coords)
                    .unwrap()
            };
            let h = 1e-6;
            let mut fd = Rows2::zeros();
            for k in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[k] += h;
                qm[k] -= h;
                let d = (m_at(&qp, &x_w) - m_at(&qm, &x_w)) / (2.0 * h);
                fd[(0, k)] = d.x;
                fd[(1, k)] = d.y;
            }
            let rel_m = (rows.j_m - fd).norm() / fd.norm();
            let mut fdb = Matrix2x3::zeros();
            for k in 0..3 {
                let (mut xp, mut xm) = (x_w, x_w);
                xp[k] += h;
                xm[k] -= h;
                fdb.set_column(k, &((m_at(&q, &xp) - m_at(&q, &xm)) / (2.0 * h)));
            }
            let rel_b = (rows.j_b - fdb).norm() / fdb.norm();
            assert!(rel_m < 1e-6, "{}: J_m relative error {rel_m}", rc.name);
            assert!(rel_b < 1e-6, "{}: J_b relative error {rel_b}", rc.name);
            // The paper's abbreviated P = Abar / z is measurably wrong here.
            let iz = 1.0 / rows.depth;
            let p_short =
                Matrix2x3::new(cam.pinhole.fx * iz, 0.0, 0.0, 0.0, cam.pinhole.fy * iz, 0.0);
            let r_c_w = world_from_cam
                .rotation
                .inverse()
                .to_rotation_matrix()
                .into_inner();
            let rel_short = (l_b(&p_short, &r_c_w) - fdb).norm() / fdb.norm();
            assert!(rel_short > 0.05, "{}: {rel_short}", rc.name);
            worst.0 = worst.0.max(rel_m);
            worst.1 = worst.1.max(rel_b);
            worst.2 = worst.2.max(rel_short);
            checked += 1;
        }
        // J_e against differences of e(q) = z_d x z(q).
        let z_d = Vec3::new(0.2, -0.3, 0.9).normalize();
        let z = world_from_tool.rotation * Vec3::z();
        let je = orientation_jacobian(&z_d, &z, &jac);
        let e_at = |qq: &[f64]| orientation_error(&z_d, &(arm.forward(qq).rotation * Vec3::z()));
        let mut fd = Rows3::zeros();
        let h = 1e-6;
        for k in 0..n {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[k] += h;
            qm[k] -= h;
            fd.set_column(k, &((e_at(&qp) - e_at(&qm)) / (2.0 * h)));
        }
        let rel_e = (je - fd).norm() / fd.norm();
        println!(
            "{checked} hand cameras: worst relative error J_m {:.1e}, J_b {:.1e}, J_e {rel_e:.1e}; \
             the paper's Abar/z form is off by up to {:.0} %",
            worst.0,
            worst.1,
            worst.2 * 100.0
        );
        assert_eq!(checked, 8);
        assert!(rel_e < 1e-6, "J_e relative error {rel_e}");
        assert!(orientation_score(&orientation_error(&z, &z)) == 0.0);
    }

    #[test]
    fn camera_rows_reject_a_ball_behind_the_camera() {
        let cam = ServoCamera {
            pinhole: Pinhole {
                fx: 200.0,
                fy: 200.0,
                cx: 160.0,
                cy: 100.0,
            },
            tool_from_cam: Iso3::identity(),
        };
        let jac = Matrix6xX::from_element(7, 0.1);
        let pose = Iso3::identity();
        assert!(camera_rows(&cam, &pose, &jac, &Vec3::new(0.0, 0.0, -0.5)).is_none());
        assert!(camera_rows(&cam, &pose, &jac, &Vec3::new(0.0, 0.0, 0.0)).is_none());
        assert!(camera_rows(&cam, &pose, &jac, &Vec3::new(f64::NAN, 0.0, 1.0)).is_none());
        assert!(camera_rows(&cam, &pose, &jac, &Vec3::new(0.0, 0.0, 0.5)).is_some());
    }

    #[test]
    fn damped_least_squares_matches_the_pseudo_inverse() {
        // A full-rank 4x3 system: small damping gives the least-squares
        // solution; a rank-deficient one stays bounded.
        let mut dls = DampedLeastSquares::new(3);
        let j1 = Rows2::from_fn(|r, c| if c < 3 { (1 + r + 2 * c) as f64 } else { 0.0 });
        let j2 = Rows2::from_fn(|r, c| {
            if c < 3 {
                ((r * 3 + c) % 4) as f64 - 1.0
            } else {
                0.0
            }
        });
        let r1 = nalgebra::Vector2::new(1.0, -2.0);
        let r2 = nalgebra::Vector2::new(0.5, 3.0);
        assert!(dls.add_rows(&j1, &r1, 1.0));
        assert!(dls.add_rows(&j2, &r2, 4.0));
        let x = dls.solve(1e-9).unwrap();
        let jd = nalgebra::DMatrix::from_fn(4, 3, |r, c| {
            if r < 2 {
                j1[(r, c)]
            } else {
                2.0 * j2[(r - 2, c)]
            }
        });
        let rd = nalgebra::DVector::from_vec(vec![1.0, -2.0, 1.0, 6.0]);
        let ls = jd.svd(true, true).solve(&rd, 1e-12).unwrap();
        for i in 0..3 {
            assert!((x[i] - ls[i]).abs() < 1e-6, "{x} vs {ls}");
        }
        assert!(x[3] == 0.0 && x[7] == 0.0);
        // NaN rows are refused and leave the system unchanged.
        let before = dls;
        assert!(!dls.add_rows(&j1, &nalgebra::Vector2::new(f64::NAN, 0.0), 1.0));
        assert_eq!(dls, before);
        // One camera (2 rows) for 7 joints: rank-deficient, damped stays finite.
        let mut one = DampedLeastSquares::new(7);
        one.add_rows(&Rows2::from_element(1.0), &r1, 1.0);
        let x = one.solve(1e-3).unwrap();
        assert!(x.iter().all(|v| v.is_finite()));
        assert!(DampedLeastSquares::new(7).solve(1.0).is_none());
    }
}
