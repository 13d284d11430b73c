//! Triangulation of the ball from the external stereo pair's centroids
//! (paper sec. 4.1): each centroid is undistorted into a bearing with the
//! bundle's lens model, and the ball is the midpoint of the shortest segment
//! between the two rays. Each position carries its first-order covariance
//! for the centroid noise, which the ball filter uses as the measurement
//! noise: a wide pair a few metres away sees depth along its rays several
//! times worse than across them.

use nalgebra::{Point3, Vector2};

use crate::camera::CameraModel;
use crate::geometry::{Iso3, Mat3, Vec3};

/// One external camera as the controller knows it (from the bundle).
#[derive(Debug, Clone, Copy)]
pub struct StereoCamera {
    /// Lens.
    pub model: CameraModel,
    /// `world_from_cam`.
    pub world_from_cam: Iso3,
}

/// Why a stereo pair of centroids gave no position.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TriangulationFailure {
    /// A centroid is not finite.
    NonFinite,
    /// A centroid cannot be unprojected with the bundle's lens.
    Unproject,
    /// The rays are (nearly) parallel.
    Parallel,
    /// The closest point lies behind a camera.
    BehindCamera,
    /// The rays miss each other by more than the allowed gap.
    RaysMiss,
}

/// A triangulated ball position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangulated {
    /// World position (m).
    pub p: Vec3,
    /// Distance between the two rays at their closest approach (m).
    pub gap_m: f64,
    /// Covariance of `p` (m^2, world) for centroids with
    /// [`Stereo::centroid_std_px`] of noise per pixel axis
    /// ([`Stereo::covariance`]).
    pub cov_m2: Mat3,
}

/// The stereo pair.
#[derive(Debug, Clone, Copy)]
pub struct Stereo {
    /// Left camera.
    pub left: StereoCamera,
    /// Right camera.
    pub right: StereoCamera,
    /// Largest accepted ray gap (m).
    pub max_gap_m: f64,
    /// Standard deviation of a centroid (px, per axis), for
    /// [`Triangulated::cov_m2`].
    pub centroid_std_px: f64,
}

impl Stereo {
    /// Triangulates from the measured (distorted) centroids of both cameras.
    pub fn triangulate(
        &self,
        uv_left: &Vector2<f64>,
        uv_right: &Vector2<f64>,
    ) -> Result<Triangulated, TriangulationFailure> {
        if !(uv_left.iter().chain(uv_right.iter()).all(|v| v.is_finite())) {
            return Err(TriangulationFailure::NonFinite);
        }
        let bl = self
            .left
            .model
            .unproject(uv_left)
            .map_err(|_| TriangulationFailure::Unproject)?;
        let br = self
            .right
            .model
            .unproject(uv_right)
            .map_err(|_| TriangulationFailure::Unproject)?;
        let (o1, d1) = (
            self.left.world_from_cam.translation.vector,
            self.left.world_from_cam.rotation * bl,
        );
        let (o2, d2) = (
            self.right.world_from_cam.translation.vector,
            self.right.world_from_cam.rotation * br,
        );
        // Minimise |o1 + s d1 - o2 - t d2| over (s, t); d1, d2 are unit.
        let w = o1 - o2;
        let b = d1.dot(&d2);
        let (d, e) = (d1.dot(&w), d2.dot(&w));
        let den = 1.0 - b * b;
        if !(den.is_finite() && den > 1e-10) {
            return Err(TriangulationFailure::Parallel);
        }
        let s = (b * e - d) / den;
        let t = (e - b * d) / den;
        if !(s > 0.0 && t > 0.0) {
            return Err(TriangulationFailure::BehindCamera);
        }
        let p1 = o1 + d1 * s;
        let p2 = o2 + d2 * t;
        let gap = (p1 - p2).norm();
        if !(gap.is_finite() && gap <= self.max_gap_m) {
            return Err(TriangulationFailure::RaysMiss);
        }
        let p = (p1 + p2) * 0.5;
        let cov_m2 = self.covariance(&p).ok_or(TriangulationFailure::Parallel)?;
        Ok(Triangulated {
            p,
            gap_m: gap,
            cov_m2,
        })
    }

    /// First-order covariance (m^2, world) of a position triangulated at `p`
    /// from both centroids, each with `centroid_std_px` of noise per axis:
    /// `(sum_i J_i^T J_i)^-1 sigma^2`, `J_i` the 2x3 Jacobian of camera `i`'s
    /// pixel with respect to the world point (its lens, distortion
    /// included). `None` if `p` does not project into both cameras or the
    /// rays are parallel.
    pub fn covariance(&self, p: &Vec3) -> Option<Mat3> {
        let mut info = Mat3::zeros();
        for c in [&self.left, &self.right] {
            let cam_from_world = c.world_from_cam.inverse();
            let p_cam = (cam_from_world * Point3::from(*p)).coords;
            let (_, d_uv_d_pcam, _) = c.model.project_with_jacobians(&p_cam)?;
            let j = d_uv_d_pcam * cam_from_world.rotation.to_rotation_matrix().matrix();
            info += j.transpose() * j;
        }
        let cov = info.try_inverse()? * self.centroid_std_px.powi(2);
        cov.iter().all(|v| v.is_finite()).then_some(cov)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{CameraKind, Rig};

    fn stereo_of(rig: &Rig) -> Stereo {
        let mut ext = rig.cameras_of(CameraKind::External).map(|c| StereoCamera {
            model: c.model,
            world_from_cam: c.parent_from_cam,
        });
        let left = ext.next().unwrap();
        let right = ext.next().unwrap();
        Stereo {
            left,
            right,
            max_gap_m: 0.01,
            centroid_std_px: 0.2,
        }
    }

    #[test]
    fn triangulates_exact_projections_of_the_default_rig() {
        let rig = crate::controller::test_rig();
        let st = stereo_of(&rig);
        let proj = |c: &StereoCamera, p: Vec3| {
            c.model
                .project(&(c.world_from_cam.inverse() * Point3::from(p)).coords)
                .unwrap()
        };
        let mut worst: f64 = 0.0;
        for p in [
            Vec3::new(0.5, 0.0, 0.5),
            Vec3::new(1.2, 0.1, 0.9),
            Vec3::new(0.4, -0.15, 0.4),
        ] {
            let tri = st
                .triangulate(&proj(&st.left, p), &proj(&st.right, p))
                .unwrap();
            worst = worst.max((tri.p - p).norm());
        }
        assert!(worst < 1e-9, "{worst}");
        assert_eq!(
            st.triangulate(&Vector2::new(f64::NAN, 1.0), &Vector2::new(1.0, 1.0)),
            Err(TriangulationFailure::NonFinite)
        );
        // Unrelated pixels: the rays miss, or meet behind a camera.
        assert!(matches!(
            st.triangulate(&Vector2::new(10.0, 10.0), &Vector2::new(500.0, 500.0)),
            Err(TriangulationFailure::RaysMiss | TriangulationFailure::BehindCamera)
        ));
        let (a, b) = (
            proj(&st.left, Vec3::new(0.5, 0.0, 0.5)),
            proj(&st.right, Vec3::new(0.5, 0.0, 0.5)),
        );
        assert_eq!(
            st.triangulate(&a, &(b + Vector2::new(0.0, 30.0)))
                .map(|t| t.p),
            Err(TriangulationFailure::RaysMiss)
        );
    }

    /// The reported covariance is that of positions triangulated from
    /// noisy centroids (Monte Carlo), near the pair and far from it.
    #[test]
    fn covariance_matches_noisy_triangulations() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let rig = crate::controller::test_rig();
        // 4 m away the noisy rays miss each other by a few mm.
        let st = Stereo {
            max_gap_m: 0.1,
            ..stereo_of(&rig)
        };
        let proj = |c: &StereoCamera, p: Vec3| {
            c.model
                .project(&(c.world_from_cam.inverse() * Point3::from(p)).coords)
                .unwrap()
        };
        let noise = Normal::new(0.0, st.centroid_std_px).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for p in [Vec3::new(0.47, 0.0, 0.5), Vec3::new(3.2, 0.3, 0.95)] {
            let (a, b) = (proj(&st.left, p), proj(&st.right, p));
            let cov = st.triangulate(&a, &b).unwrap().cov_m2;
            let n = 4000;
            let mut mc = Mat3::zeros();
            for _ in 0..n {
                let mut jitter = || Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng));
                let (na, nb) = (a + jitter(), b + jitter());
                let d = st.triangulate(&na, &nb).unwrap().p - p;
                mc += d * d.transpose() / n as f64;
            }
            // Compare along the principal axes of the reported covariance.
            let eig = cov.symmetric_eigen();
            for k in 0..3 {
                let axis = eig.eigenvectors.column(k);
                let (want, got) = (eig.eigenvalues[k], (axis.transpose() * mc * axis)[(0, 0)]);
                println!(
                    "{p:?}: axis {k}: std {:.3} mm, Monte Carlo {:.3} mm",
                    want.sqrt() * 1e3,
                    got.sqrt() * 1e3
                );
                assert!(
                    (got / want - 1.0).abs() < 0.1,
                    "{p:?} axis {k}: {got} vs {want}"
                );
            }
        }
    }
}
