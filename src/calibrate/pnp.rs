//! Pose of a planar board in a camera from its corner pixels (planar PnP),
//! for any [`CameraModel`] (Brown-Conrady or Kannala-Brandt).
//!
//! Pipeline ([`planar_pnp`]):
//! 1. unproject every pixel to a unit bearing with the lens model and take
//!    its normalised coordinates `(x/z, y/z)` (rays more than
//!    [`PnpOptions::max_init_angle_deg`] from the axis are left out of this
//!    step only: their normalised coordinates blow up);
//! 2. the board-plane-to-normalised-image homography by the normalised DLT
//!    (Hartley: both point sets centred and scaled to mean distance sqrt 2);
//! 3. its decomposition `H ~ [r1 r2 t]` to an initial pose, the rotation
//!    snapped onto SO(3) by [`closest_rotation`];
//! 4. Levenberg-Marquardt on the pixel reprojection error of ALL points over
//!    the 6-DOF pose, with the analytic [`CameraModel::project_with_jacobians`]
//!    and the left perturbation [`perturb_left`] (`delta = (rho, phi)`).
//!
//! The result is `cam_from_board` (see [`crate::geometry`]: board points
//! `(X, Y, 0)` in the board frame, camera optical frame), the RMS reprojection
//! error in px (per point, as OpenCV's per-view RMS), and the 6x6 covariance
//! of the left perturbation `(rho, phi)` at the solution.

use nalgebra::{DMatrix, Matrix2x6, Matrix3, Matrix6, Vector2, Vector3, Vector6};

use crate::camera::{CameraError, CameraModel};
use crate::geometry::{Iso3, Mat3, Vec3, closest_rotation, perturb_left, perturbation_jacobian};

/// Why a planar PnP failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PnpError {
    /// Fewer than 4 correspondences (a homography needs 4).
    #[error("planar PnP needs at least {min} corners, got {got}")]
    TooFewPoints {
        /// Points given (or usable).
        got: usize,
        /// The minimum.
        min: usize,
    },
    /// Board points and pixels differ in number.
    #[error("{points} board points but {pixels} pixels")]
    LengthMismatch {
        /// Number of board points.
        points: usize,
        /// Number of pixels.
        pixels: usize,
    },
    /// A board point or pixel is NaN or infinite.
    #[error("correspondence {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the correspondence.
        index: usize,
    },
    /// A board point is off the board plane `z = 0`.
    #[error("board point {index} is off the board plane (z = {z} m); planar PnP needs z = 0")]
    NotPlanar {
        /// Index of the point.
        index: usize,
        /// Its z (m).
        z: f64,
    },
    /// The corners do not fix a homography: collinear, coincident, or the
    /// board seen edge-on.
    #[error("degenerate corner configuration: {what}")]
    Degenerate {
        /// What is degenerate.
        what: String,
    },
    /// A pixel has no ray in the lens model.
    #[error("corner {index} at pixel ({u:.3}, {v:.3}) cannot be unprojected: {source}")]
    Unproject {
        /// Index of the corner.
        index: usize,
        /// Column.
        u: f64,
        /// Row.
        v: f64,
        /// The camera's reason.
        source: CameraError,
    },
    /// A corner does not project at the initial pose (behind the camera or
    /// outside the lens model's valid region).
    #[error(
        "corner {index} does not project at the initial pose (behind the camera or outside the lens model)"
    )]
    NotProjectable {
        /// Index of the corner.
        index: usize,
    },
    /// The refinement did not converge.
    #[error(
        "pose refinement did not converge in {iterations} iterations (RMS {rms_px:.4} px, last step {last_step:.3e})"
    )]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// RMS reprojection error at the last pose (px).
        rms_px: f64,
        /// Norm of the last accepted step.
        last_step: f64,
    },
}

/// Settings of [`planar_pnp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpOptions {
    /// Rays farther than this from the optical axis (deg) are not used for
    /// the homography initialisation (they are used in the refinement).
    pub max_init_angle_deg: f64,
    /// Iteration cap of the Levenberg-Marquardt refinement.
    pub max_iterations: usize,
    /// Convergence: the step `|(rho [m], phi [rad])|` below this.
    pub step_tolerance: f64,
}

impl Default for PnpOptions {
    fn default() -> Self {
        Self {
            max_init_angle_deg: 80.0,
            max_iterations: 100,
            step_tolerance: 1e-12,
        }
    }
}

/// A solved board pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpSolution {
    /// The board's pose in the camera.
    pub cam_from_board: Iso3,
    /// The homography initialisation (before refinement).
    pub initial: Iso3,
    /// RMS reprojection error over the corners, `sqrt(sum |r_i|^2 / n)` (px;
    /// OpenCV's per-view RMS).
    pub rms_px: f64,
    /// Largest corner reprojection error (px).
    pub max_px: f64,
    /// Covariance of the left perturbation `(rho [m], phi [rad])` of
    /// `cam_from_board`: `s^2 (J^T J)^-1` with the residual variance
    /// `s^2 = sum |r|^2 / (2n - 6)` (px^2) estimated from this view.
    pub covariance: Matrix6<f64>,
    /// `(J^T J)^-1`: the covariance per px^2 of corner noise (scale it by a
    /// known detector variance instead of the residual estimate).
    pub covariance_per_px2: Matrix6<f64>,
    /// Refinement iterations used.
    pub iterations: usize,
}

/// Pose of a planar board from `n >= 4` corners: `board_points` in the board
/// frame (`z = 0`, m) and their `pixels`, for any lens model (see the module
/// docs for the steps).
pub fn planar_pnp(
    camera: &CameraModel,
    board_points: &[Vec3],
    pixels: &[Vector2<f64>],
    opts: &PnpOptions,
) -> Result<PnpSolution, PnpError> {
    check_input(board_points, pixels)?;
    let initial = homography_pose(camera, board_points, pixels, opts)?;
    refine_pose(camera, board_points, pixels, &initial, opts)
}

/// Validates lengths, finiteness and planarity.
fn check_input(board_points: &[Vec3], pixels: &[Vector2<f64>]) -> Result<(), PnpError> {
    if board_points.len() != pixels.len() {
        return Err(PnpError::LengthMismatch {
            points: board_points.len(),
            pixels: pixels.len(),
        });
    }
    if board_points.len() < 4 {
        return Err(PnpError::TooFewPoints {
            got: board_points.len(),
            min: 4,
        });
    }
    let scale = board_points
        .iter()
        .map(|p| p.x.abs().max(p.y.abs()))
        .fold(0.0, f64::max);
    for (index, (p, uv)) in board_points.iter().zip(pixels).enumerate() {
        if !(p.iter().all(|v| v.is_finite()) && uv.iter().all(|v| v.is_finite())) {
            return Err(PnpError::NonFinite { index });
        }
        // Why relative: board coordinates come from a spec in metres; 1e-9 of
        // the board's size is rounding, anything more is a different problem.
        if p.z.abs() > 1e-9 * scale.max(1e-3) {
            return Err(PnpError::NotPlanar { index, z: p.z });
        }
    }
    Ok(())
}

/// Centroid and isotropic scale (mean distance sqrt 2) of 2-D points, as the
/// 3x3 normalising transform; errors on coincident points.
fn normaliser(pts: &[Vector2<f64>], what: &str) -> Result<Matrix3<f64>, PnpError> {
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vector2::zeros(), |a, p| a + p) / n;
    let mean_d = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
    if mean_d.is_nan() || mean_d <= 1e-12 * (1.0 + c.norm()) {
        return Err(PnpError::Degenerate {
            what: format!("all {what} coincide"),
        });
    }
    let s = std::f64::consts::SQRT_2 / mean_d;
    Ok(Matrix3::new(
        s,
        0.0,
        -s * c.x,
        0.0,
        s,
        -s * c.y,
        0.0,
        0.0,
        1.0,
    ))
}

/// Ratio of the smaller to the larger principal spread of 2-D points (0 for
/// collinear points, 1 for an isotropic cloud).
fn spread_ratio(pts: &[Vector2<f64>]) -> f64 {
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vector2::zeros(), |a, p| a + p) / n;
    let mut cov = nalgebra::Matrix2::zeros();
    for p in pts {
        let d = p - c;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigenvalues();
    let (lo, hi) = (eig[0].min(eig[1]), eig[0].max(eig[1]));
    if hi <= 0.0 {
        0.0
    } else {
        (lo.max(0.0) / hi).sqrt()
    }
}

/// The planar homography `dst ~ H (src, 1)` by the normalised DLT
/// (Hartley: both point sets centred and scaled to mean distance sqrt 2;
/// the null vector from the SVD of the DLT matrix itself, not from the
/// eigenvectors of `A'A`, whose condition number is its square). `H` is
/// returned unscaled. Errors on fewer than 4 points, collinear or
/// coincident points, or points that do not fix `H`.
pub fn homography(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> Result<Matrix3<f64>, PnpError> {
    if src.len() != dst.len() {
        return Err(PnpError::LengthMismatch {
            points: src.len(),
            pixels: dst.len(),
        });
    }
    if src.len() < 4 {
        return Err(PnpError::TooFewPoints {
            got: src.len(),
            min: 4,
        });
    }
    // Why both checks: collinear board corners make the DLT rank-deficient;
    // collinear image points mean the board is seen edge-on.
    const MIN_SPREAD: f64 = 1e-6;
    if spread_ratio(src) < MIN_SPREAD {
        return Err(PnpError::Degenerate {
            what: "the board corners are collinear".into(),
        });
    }
    if spread_ratio(dst) < MIN_SPREAD {
        return Err(PnpError::Degenerate {
            what: "the image corners are collinear (board seen edge-on)".into(),
        });
    }
    let ts = normaliser(src, "board corners")?;
    let td = normaliser(dst, "image corners")?;
    // The DLT rows; padded to at least 9 rows so the SVD has the full V.
    let rows = (2 * src.len()).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (k, (s, d)) in src.iter().zip(dst).enumerate() {
        let p = ts * Vector3::new(s.x, s.y, 1.0);
        let q = td * Vector3::new(d.x, d.y, 1.0);
        let (x, y) = (q.x / q.z, q.y / q.z);
        for c in 0..3 {
            a[(2 * k, 3 + c)] = -p[c];
            a[(2 * k, 6 + c)] = y * p[c];
            a[(2 * k + 1, c)] = p[c];
            a[(2 * k + 1, 6 + c)] = -x * p[c];
        }
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t.ok_or_else(|| PnpError::Degenerate {
        what: "the homography SVD failed".into(),
    })?;
    let sv = &svd.singular_values;
    // nalgebra sorts singular values in decreasing order.
    let (imin, _) = sv.argmin();
    let mut sorted: Vec<f64> = sv.iter().copied().collect();
    sorted.sort_by(f64::total_cmp);
    if sorted.len() < 2 || sorted[1] <= 1e-10 * sorted[sorted.len() - 1] {
        return Err(PnpError::Degenerate {
            what: "the corners do not determine a homography (fewer than 4 in general position)"
                .into(),
        });
    }
    let h = v_t.row(imin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let td_inv = td.try_inverse().ok_or_else(|| PnpError::Degenerate {
        what: "image normalisation is singular".into(),
    })?;
    let hm = td_inv * hn * ts;
    Ok(hm)
}

/// Initial pose from the board-to-normalised-image homography (steps 1-3 of
/// the module docs).
pub fn homography_pose(
    camera: &CameraModel,
    board_points: &[Vec3],
    pixels: &[Vector2<f64>],
    opts: &PnpOptions,
) -> Result<Iso3, PnpError> {
    check_input(board_points, pixels)?;
    let min_z = opts.max_init_angle_deg.to_radians().cos();
    let mut src = Vec::with_capacity(pixels.len());
    let mut dst = Vec::with_capacity(pixels.len());
    for (index, (p, uv)) in board_points.iter().zip(pixels).enumerate() {
        let b = camera.unproject(uv).map_err(|source| PnpError::Unproject {
            index,
            u: uv.x,
            v: uv.y,
            source,
        })?;
        if b.z > min_z {
            src.push(Vector2::new(p.x, p.y));
            dst.push(Vector2::new(b.x / b.z, b.y / b.z));
        }
    }
    if src.len() < 4 {
        return Err(PnpError::TooFewPoints {
            got: src.len(),
            min: 4,
        });
    }
    let hm = homography(&src, &dst)?;
    // H ~ [r1 r2 t]: the sign that puts the corners in front of the camera.
    let mean_depth: f64 = src
        .iter()
        .map(|s| (hm * Vector3::new(s.x, s.y, 1.0)).z)
        .sum();
    let (h1, h2, h3) = (
        hm.column(0).into_owned(),
        hm.column(1).into_owned(),
        hm.column(2).into_owned(),
    );
    let norm = 0.5 * (h1.norm() + h2.norm());
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(PnpError::Degenerate {
            what: "the homography has a zero rotation part".into(),
        });
    }
    let sign = if mean_depth < 0.0 { -1.0 } else { 1.0 };
    let s = sign / norm;
    let (r1, r2, t) = (h1 * s, h2 * s, h3 * s);
    let r3 = r1.cross(&r2);
    let m = Mat3::from_columns(&[r1, r2, r3]);
    let rot = closest_rotation(&m);
    Ok(Iso3::from_parts(
        nalgebra::Translation3::from(t),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

/// Sum of squared pixel residuals and the max residual at `pose`, or the
/// index of a corner that does not project.
fn cost_at(
    camera: &CameraModel,
    board_points: &[Vec3],
    pixels: &[Vector2<f64>],
    pose: &Iso3,
) -> Result<(f64, f64), usize> {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for (index, (p, uv)) in board_points.iter().zip(pixels).enumerate() {
        let pc = pose * nalgebra::Point3::from(*p);
        let proj = camera.project(&pc.coords).ok_or(index)?;
        let r2 = (proj - uv).norm_squared();
        sum += r2;
        max = max.max(r2);
    }
    Ok((sum, max.sqrt()))
}

/// `J^T J` and `J^T r` of the pixel residuals w.r.t. the left perturbation.
fn normal_equations(
    camera: &CameraModel,
    board_points: &[Vec3],
    pixels: &[Vector2<f64>],
    pose: &Iso3,
) -> Result<(Matrix6<f64>, Vector6<f64>), usize> {
    let mut jtj = Matrix6::zeros();
    let mut jtr = Vector6::zeros();
    for (index, (p, uv)) in board_points.iter().zip(pixels).enumerate() {
        let pc = (pose * nalgebra::Point3::from(*p)).coords;
        let (proj, jp, _) = camera.project_with_jacobians(&pc).ok_or(index)?;
        // d p_cam / d delta = [I | -[p_cam]x] (geometry::perturb_left).
        let jd: Matrix2x6<f64> = jp * perturbation_jacobian(&pc);
        let r = proj - uv;
        jtj += jd.transpose() * jd;
        jtr += jd.transpose() * r;
    }
    Ok((jtj, jtr))
}

/// Levenberg-Marquardt refinement of `initial` (`cam_from_board`) on the
/// pixel reprojection error of all corners (step 4 of the module docs).
pub fn refine_pose(
    camera: &CameraModel,
    board_points: &[Vec3],
    pixels: &[Vector2<f64>],
    initial: &Iso3,
    opts: &PnpOptions,
) -> Result<PnpSolution, PnpError> {
    check_input(board_points, pixels)?;
    let n = board_points.len();
    let mut pose = *initial;
    let (mut cost, _) = cost_at(camera, board_points, pixels, &pose)
        .map_err(|index| PnpError::NotProjectable { index })?;
    let mut lambda = 1e-4;
    let mut iterations = 0;
    let mut last_step = f64::INFINITY;
    let mut converged = false;
    while iterations < opts.max_iterations {
        iterations += 1;
        let (jtj, jtr) = normal_equations(camera, board_points, pixels, &pose)
            .map_err(|index| PnpError::NotProjectable { index })?;
        let mut accepted = false;
        // Why the inner loop: raise the damping until the cost drops; if even
        // a vanishing step cannot lower it, the pose is at the minimum.
        while lambda < 1e12 {
            let mut a = jtj;
            for k in 0..6 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = -chol.solve(&jtr);
            let cand = perturb_left(&pose, &delta);
            match cost_at(camera, board_points, pixels, &cand) {
                Ok((c, _)) if c <= cost => {
                    let step = delta.norm();
                    let tiny_gain = cost - c <= 1e-15 * cost.max(1e-300);
                    pose = cand;
                    cost = c;
                    last_step = step;
                    lambda = (lambda * 0.1).max(1e-12);
                    accepted = true;
                    if step < opts.step_tolerance || (tiny_gain && step < 1e-8) {
                        converged = true;
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !accepted || converged {
            converged = true;
            break;
        }
    }
    let rms_px = (cost / n as f64).sqrt();
    if !converged {
        return Err(PnpError::NotConverged {
            iterations,
            rms_px,
            last_step,
        });
    }
    let (jtj, _) = normal_equations(camera, board_points, pixels, &pose)
        .map_err(|index| PnpError::NotProjectable { index })?;
    let covariance_per_px2 = jtj.try_inverse().ok_or_else(|| PnpError::Degenerate {
        what: "the pose is not determined by the corners (singular information matrix)".into(),
    })?;
    let dof = (2 * n).saturating_sub(6).max(1) as f64;
    let (_, max_px) = cost_at(camera, board_points, pixels, &pose)
        .map_err(|index| PnpError::NotProjectable { index })?;
    Ok(PnpSolution {
        cam_from_board: pose,
        initial: *initial,
        rms_px,
        max_px,
        covariance: covariance_per_px2 * (cost / dof),
        covariance_per_px2,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::LensModel;
    use crate::geometry::{iso_from_rotvec, pose_distance};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn brown() -> CameraModel {
        crate::testdata::opencv_left_camera()
    }

    fn fisheye() -> CameraModel {
        CameraModel::new(
            LensModel::KannalaBrandt,
            320,
            200,
            95.0,
            95.5,
            161.0,
            99.0,
            &[0.02, -0.01, 0.003, -0.0005],
        )
        .unwrap()
    }

    fn board(cols: usize, rows: usize, sq: f64) -> Vec<Vec3> {
        (0..rows * cols)
            .map(|i| Vec3::new((i % cols) as f64 * sq, (i / cols) as f64 * sq, 0.0))
            .collect()
    }

    /// `cam_from_board` with the board's centre `centre` at `at` (camera
    /// frame) and the board rotated by `rotvec` about its centre.
    fn view(rotvec: [f64; 3], centre: Vec3, at: [f64; 3]) -> Iso3 {
        let r = iso_from_rotvec(&Vec3::from(rotvec), &Vec3::from(at));
        r * iso_from_rotvec(&Vec3::zeros(), &-centre)
    }

    fn project_all(cam: &CameraModel, pose: &Iso3, pts: &[Vec3]) -> Vec<Vector2<f64>> {
        pts.iter()
            .map(|p| {
                cam.project(&(pose * nalgebra::Point3::from(*p)).coords)
                    .unwrap()
            })
            .collect()
    }

    /// Noise-free corners: the solution is the truth to 1e-9 m / 1e-9 rad,
    /// for both lens models, including a strongly oblique fisheye view with
    /// corners beyond 60 deg off-axis.
    #[test]
    fn noise_free_exact_both_lenses() {
        let cases = [
            (
                brown(),
                board(9, 6, 0.025),
                iso_from_rotvec(&Vec3::new(0.3, -0.4, 0.1), &Vec3::new(-0.1, -0.06, 0.45)),
            ),
            (
                fisheye(),
                board(7, 5, 0.02),
                view(
                    [-0.5, 0.7, 0.4],
                    Vec3::new(0.06, 0.04, 0.0),
                    [0.01, -0.01, 0.08],
                ),
            ),
            (
                // Oblique and off-axis: corners up to ~70 deg from the axis.
                fisheye(),
                board(7, 5, 0.02),
                view(
                    [0.9, 0.2, 2.5],
                    Vec3::new(0.06, 0.04, 0.0),
                    [0.06, 0.02, 0.05],
                ),
            ),
        ];
        for (k, (cam, pts, truth)) in cases.iter().enumerate() {
            let px = project_all(cam, truth, pts);
            let max_angle = pts
                .iter()
                .map(|p| {
                    let c = (truth * nalgebra::Point3::from(*p)).coords;
                    c.x.hypot(c.y).atan2(c.z).to_degrees()
                })
                .fold(0.0, f64::max);
            let sol = planar_pnp(cam, pts, &px, &PnpOptions::default()).unwrap();
            let (deg, m) = pose_distance(&sol.cam_from_board, truth);
            let (deg0, m0) = pose_distance(&sol.initial, truth);
            println!(
                "case {k} ({}, corners up to {max_angle:.1} deg off-axis): init {deg0:.2e} deg {m0:.2e} m; final {deg:.2e} deg {m:.2e} m, rms {:.2e} px, {} it",
                cam.lens, sol.rms_px, sol.iterations
            );
            assert!(m < 1e-9, "case {k}: translation error {m} m");
            assert!(
                deg.to_radians() < 1e-9,
                "case {k}: rotation error {deg} deg"
            );
            assert!(sol.rms_px < 1e-9);
            // The homography start is exact too (the bearings are exact).
            assert!(m0 < 1e-6 && deg0 < 1e-4, "case {k}: init {m0} m {deg0} deg");
        }
    }

    /// With Gaussian corner noise sigma = 0.3 px, the errors agree with the
    /// returned covariance: the mean squared Mahalanobis error over 300 trials
    /// is chi-square(6)-like (mean 6; accepted 5..7, the 300-trial standard
    /// error is ~0.2), and the residual-based sigma estimate is unbiased.
    #[test]
    fn noisy_errors_match_covariance() {
        let sigma = 0.3;
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, sigma).unwrap();
        for (cam, pts, truth) in [
            (
                brown(),
                board(9, 6, 0.025),
                iso_from_rotvec(&Vec3::new(0.3, -0.4, 0.1), &Vec3::new(-0.1, -0.06, 0.45)),
            ),
            (
                fisheye(),
                board(7, 5, 0.02),
                view(
                    [-0.5, 0.7, 0.4],
                    Vec3::new(0.06, 0.04, 0.0),
                    [0.01, -0.01, 0.08],
                ),
            ),
        ] {
            let clean = project_all(&cam, &truth, &pts);
            let trials = 300;
            let (mut maha, mut s2, mut worst_mm) = (0.0, 0.0, 0.0f64);
            for _ in 0..trials {
                let px: Vec<_> = clean
                    .iter()
                    .map(|p| p + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)))
                    .collect();
                let sol = planar_pnp(&cam, &pts, &px, &PnpOptions::default()).unwrap();
                // Error as the left perturbation taking the truth to the estimate.
                let d = sol.cam_from_board * truth.inverse();
                let phi = d.rotation.scaled_axis();
                let rho =
                    sol.cam_from_board.translation.vector - d.rotation * truth.translation.vector;
                let e = Vector6::new(rho.x, rho.y, rho.z, phi.x, phi.y, phi.z);
                let cov = sol.covariance_per_px2 * sigma * sigma;
                maha += (e.transpose() * cov.try_inverse().unwrap() * e)[0];
                s2 += sol.rms_px * sol.rms_px * pts.len() as f64 / (2 * pts.len() - 6) as f64;
                worst_mm = worst_mm.max(rho.norm() * 1e3);
            }
            let mean_maha = maha / trials as f64;
            let sigma_hat = (s2 / trials as f64).sqrt();
            println!(
                "{}: mean Mahalanobis^2 {mean_maha:.3} (expect 6), sigma_hat {sigma_hat:.4} px (true {sigma}), worst |rho| {worst_mm:.3} mm",
                cam.lens
            );
            assert!((5.0..7.0).contains(&mean_maha), "{mean_maha}");
            assert!((sigma_hat / sigma - 1.0).abs() < 0.05, "{sigma_hat}");
        }
    }

    /// From a start 15 deg and 5 cm off, the refinement alone reaches the
    /// truth (noise-free) for both lenses.
    #[test]
    fn refinement_from_a_poor_start() {
        for (cam, pts, truth) in [
            (
                brown(),
                board(9, 6, 0.025),
                iso_from_rotvec(&Vec3::new(0.3, -0.4, 0.1), &Vec3::new(-0.1, -0.06, 0.45)),
            ),
            (
                fisheye(),
                board(7, 5, 0.02),
                view(
                    [-0.5, 0.7, 0.4],
                    Vec3::new(0.06, 0.04, 0.0),
                    [0.01, -0.01, 0.08],
                ),
            ),
        ] {
            let px = project_all(&cam, &truth, &pts);
            let start = perturb_left(&truth, &Vector6::new(0.03, -0.02, 0.03, 0.2, -0.1, 0.12));
            let sol = refine_pose(&cam, &pts, &px, &start, &PnpOptions::default()).unwrap();
            let (deg, m) = pose_distance(&sol.cam_from_board, &truth);
            println!(
                "{}: from a poor start: {deg:.2e} deg {m:.2e} m in {} it",
                cam.lens, sol.iterations
            );
            assert!(m < 1e-9 && deg.to_radians() < 1e-9, "{m} m {deg} deg");
        }
    }

    #[test]
    fn bad_input_errors() {
        let cam = brown();
        let pts = board(9, 6, 0.025);
        let truth = iso_from_rotvec(&Vec3::new(0.1, 0.2, 0.0), &Vec3::new(-0.1, -0.06, 0.5));
        let px = project_all(&cam, &truth, &pts);
        let o = PnpOptions::default();
        assert_eq!(
            planar_pnp(&cam, &pts[..3], &px[..3], &o),
            Err(PnpError::TooFewPoints { got: 3, min: 4 })
        );
        assert!(matches!(
            planar_pnp(&cam, &pts[..5], &px[..4], &o),
            Err(PnpError::LengthMismatch { .. })
        ));
        // One board row: collinear.
        assert!(matches!(
            planar_pnp(&cam, &pts[..9], &px[..9], &o),
            Err(PnpError::Degenerate { .. })
        ));
        let mut bad = px.clone();
        bad[3].x = f64::NAN;
        assert_eq!(
            planar_pnp(&cam, &pts, &bad, &o),
            Err(PnpError::NonFinite { index: 3 })
        );
        let mut off = pts.clone();
        off[5].z = 0.01;
        assert!(matches!(
            planar_pnp(&cam, &off, &px, &o),
            Err(PnpError::NotPlanar { index: 5, .. })
        ));
        // Four coincident corners.
        let same = vec![px[0]; 4];
        assert!(matches!(
            planar_pnp(&cam, &pts[..4], &same, &o),
            Err(PnpError::Degenerate { .. })
        ));
        // An iteration cap of 1 with a far-off start cannot converge.
        let capped = PnpOptions {
            max_iterations: 1,
            ..o
        };
        let start = iso_from_rotvec(&Vec3::new(0.3, 0.0, 0.0), &Vec3::new(0.0, 0.0, 0.8));
        assert!(matches!(
            refine_pose(&cam, &pts, &px, &start, &capped),
            Err(PnpError::NotConverged { .. })
        ));
    }

    fn f(v: &serde_json::Value) -> f64 {
        v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
    }

    /// OpenCV's stereo sample (left camera, 13 views): with OpenCV's
    /// calibrateCamera intrinsics and its cornerSubPix corners, the PnP poses
    /// reproduce OpenCV's per-view rvecs/tvecs (which minimise the same
    /// reprojection error) and per-view RMS.
    #[test]
    fn opencv_stereo_sample_poses() {
        let r = crate::testdata::opencv_reference("opencv_samples_stereo")
            .expect("the OpenCV samples' figures are vendored");
        for side in ["left", "right"] {
            let set = &r[side];
            let cal = &set["calibration"]["default_5coef"];
            let k = &cal["K"];
            let dist: Vec<f64> = cal["dist"].as_array().unwrap().iter().map(f).collect();
            let size = &set["image_size"];
            let cam = CameraModel::new(
                LensModel::BrownConrady,
                f(&size[0]) as u32,
                f(&size[1]) as u32,
                f(&k[0][0]),
                f(&k[1][1]),
                f(&k[0][2]),
                f(&k[1][2]),
                &dist,
            )
            .unwrap();
            let cols = f(&set["pattern_inner"][0]) as usize;
            let rows = f(&set["pattern_inner"][1]) as usize;
            let pts = board(cols, rows, f(&set["square"]));
            let views = set["views_used"].as_array().unwrap();
            let (mut worst_mm, mut worst_deg, mut worst_rms) = (0.0f64, 0.0f64, 0.0f64);
            for (v, name) in views.iter().enumerate() {
                let name = name.as_str().unwrap();
                let px: Vec<Vector2<f64>> = set["per_image"][name]["corners_subpix"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| Vector2::new(f(&c[0]), f(&c[1])))
                    .collect();
                let sol = planar_pnp(&cam, &pts, &px, &PnpOptions::default()).unwrap();
                let rv = &cal["rvecs"][v];
                let tv = &cal["tvecs"][v];
                let cv = iso_from_rotvec(
                    &Vec3::new(f(&rv[0]), f(&rv[1]), f(&rv[2])),
                    &Vec3::new(f(&tv[0]), f(&tv[1]), f(&tv[2])),
                );
                let (deg, m) = pose_distance(&sol.cam_from_board, &cv);
                let cv_rms = f(&cal["per_view_rms"][v]);
                let sd = sol.covariance.diagonal().map(|x| x.sqrt());
                println!(
                    "{name}: vs OpenCV {:.2e} mm {:.2e} deg; rms {:.5} px (OpenCV {cv_rms:.5}); 1-sigma {:.3} mm {:.4} deg; {} it",
                    m * 1e3,
                    deg,
                    sol.rms_px,
                    sd.fixed_rows::<3>(0).norm() * 1e3,
                    sd.fixed_rows::<3>(3).norm().to_degrees(),
                    sol.iterations
                );
                worst_mm = worst_mm.max(m * 1e3);
                worst_deg = worst_deg.max(deg);
                worst_rms = worst_rms.max((sol.rms_px - cv_rms).abs());
            }
            println!(
                "{side}: worst vs OpenCV {worst_mm:.2e} mm, {worst_deg:.2e} deg, |rms diff| {worst_rms:.2e} px"
            );
            // OpenCV stops at its own tolerance: agreement to 0.1 um and 1e-5 deg.
            assert!(worst_mm < 1e-4, "{side}: {worst_mm} mm");
            assert!(worst_deg < 1e-5, "{side}: {worst_deg} deg");
            assert!(worst_rms < 1e-5, "{side}: {worst_rms} px");
        }
    }

    /// The analytic normal equations agree with central differences of the
    /// residuals under the left perturbation.
    #[test]
    fn jacobian_matches_finite_differences() {
        let cam = fisheye();
        let pts = board(7, 5, 0.02);
        let pose = view(
            [0.9, 0.2, 2.5],
            Vec3::new(0.06, 0.04, 0.0),
            [0.06, 0.02, 0.05],
        );
        let px = vec![Vector2::new(100.0, 80.0); pts.len()];
        let (_, jtr) = normal_equations(&cam, &pts, &px, &pose).unwrap();
        // J^T r = 0.5 d(cost)/d delta.
        let h = 1e-7;
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            let (cp, _) = cost_at(&cam, &pts, &px, &perturb_left(&pose, &d)).unwrap();
            d[k] = -h;
            let (cm, _) = cost_at(&cam, &pts, &px, &perturb_left(&pose, &d)).unwrap();
            let fd = (cp - cm) / (4.0 * h);
            assert!(
                (fd - jtr[k]).abs() < 1e-5 * (1.0 + jtr[k].abs()),
                "{k}: {fd} vs {}",
                jtr[k]
            );
        }
    }
}
