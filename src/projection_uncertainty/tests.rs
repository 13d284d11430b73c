//! The analytic Jacobian against central differences, the linear
//! propagation against Monte Carlo, the grid, the default range and bad input.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::*;
use crate::bundle::uncertainty::Covariance;
use crate::camera::LensModel;
use crate::geometry::{iso_from_rotvec, so3_exp};

fn brown() -> CameraModel {
    CameraModel::new(
        LensModel::BrownConrady,
        1280,
        800,
        900.0,
        905.0,
        641.0,
        398.0,
        &[-0.28, 0.09, 4e-4, -3e-4, -0.012],
    )
    .unwrap()
}

fn fisheye() -> CameraModel {
    CameraModel::new(
        LensModel::KannalaBrandt,
        1024,
        768,
        380.0,
        381.0,
        510.0,
        385.0,
        &[0.02, -0.006, 0.001, -2e-4],
    )
    .unwrap()
}

fn pose() -> Iso3 {
    iso_from_rotvec(&Vec3::new(0.4, -1.1, 0.7), &Vec3::new(0.12, -0.05, 0.31))
}

/// A correlated covariance over the pose and `model`'s lens parameters,
/// with realistic sigmas (mm, deg, px, unitless).
fn uncertainty(model: &CameraModel, with_pose: bool, seed: u64) -> Uncertainty {
    let lens = model.lens.param_names();
    let mut names: Vec<String> = Vec::new();
    let mut sd: Vec<f64> = Vec::new();
    if with_pose {
        names.extend(POSE_PARAMS.iter().map(|s| s.to_string()));
        sd.extend([0.4, 0.5, 0.3, 0.04, 0.05, 0.03]);
    }
    for (k, n) in lens.iter().enumerate() {
        names.push(n.to_string());
        sd.push(match k {
            0 | 1 => 0.8,
            2 | 3 => 0.6,
            _ => 2e-3 / (k as f64 - 2.0),
        });
    }
    let n = names.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a: DMatrix<f64> = DMatrix::from_fn(n, n, |_, _| StandardNormal.sample(&mut rng));
    let c: DMatrix<f64> = &a * a.transpose() / n as f64 + DMatrix::identity(n, n) * 0.5;
    let cov = DMatrix::from_fn(n, n, |i, j| {
        c[(i, j)] / (c[(i, i)] * c[(j, j)]).sqrt() * sd[i] * sd[j]
    });
    Uncertainty::from_covariance(Covariance::from_matrix(names, &cov))
}

/// The pixel of `p_parent` with the parameters moved by `d` (the
/// covariance's order and units), the pose exactly as the module defines.
fn perturbed_pixel(
    model: &CameraModel,
    parent_from_cam: &Iso3,
    unc: &Uncertainty,
    p_parent: &Vec3,
    d: &DVector<f64>,
) -> Option<Vector2<f64>> {
    let mut params = model.param_slice().to_vec();
    let mut dt = Vec3::zeros();
    let mut phi = Vec3::zeros();
    for (k, name) in unc.covariance.params.iter().enumerate() {
        match POSE_PARAMS.iter().position(|p| p == name) {
            Some(i) if i < 3 => dt[i] = d[k] * 1e-3,
            Some(i) => phi[i - 3] = d[k].to_radians(),
            None => {
                let i = model.lens.param_names().iter().position(|p| p == name)?;
                params[i] += d[k];
            }
        }
    }
    let moved = Iso3::from_parts(
        (parent_from_cam.translation.vector + dt).into(),
        so3_exp(&phi) * parent_from_cam.rotation,
    );
    let p_cam = moved.inverse() * nalgebra::Point3::from(*p_parent);
    model.with_params(&params).project(&p_cam.coords)
}

fn pixels(model: &CameraModel) -> Vec<Vector2<f64>> {
    let (w, h) = (f64::from(model.width) - 1.0, f64::from(model.height) - 1.0);
    vec![
        Vector2::new(0.5 * w, 0.5 * h),
        Vector2::new(0.3 * w, 0.7 * h),
        Vector2::new(0.0, 0.0),
        Vector2::new(w, h),
    ]
}

fn check_jacobian(model: &CameraModel) {
    let pfc = pose();
    let unc = uncertainty(model, true, 3);
    for uv in pixels(model) {
        let j = pixel_jacobian(model, &pfc, &unc, &uv, 0.4).expect("pixel projects");
        let p = parent_point(model, &pfc, &uv, 0.4).unwrap();
        for k in 0..j.ncols() {
            let sd = unc.covariance.to_matrix()[(k, k)].sqrt();
            let h = 1e-4 * sd;
            let mut d = DVector::zeros(j.ncols());
            d[k] = h;
            let plus = perturbed_pixel(model, &pfc, &unc, &p, &d).unwrap();
            let minus = perturbed_pixel(model, &pfc, &unc, &p, &(-d)).unwrap();
            let fd = (plus - minus) / (2.0 * h);
            let an = j.column(k).into_owned();
            // Relative, but to at least the derivative at which one sigma
            // moves the pixel 1e-3 px (a column that is zero at the image
            // centre, `k1` there, is compared at that scale).
            let rel = (fd - an).norm() / an.norm().max(1e-3 / sd);
            assert!(
                rel < 1e-6,
                "{:?} at {uv:?}, {}: analytic {an:?} vs differences {fd:?} (rel {rel:e})",
                model.lens,
                unc.covariance.params[k]
            );
        }
    }
}

#[test]
fn analytic_jacobian_matches_central_differences_brown_conrady() {
    check_jacobian(&brown());
}

#[test]
fn analytic_jacobian_matches_central_differences_kannala_brandt() {
    check_jacobian(&fisheye());
}

/// The sample covariance of 2000 draws of the parameters against `J Sigma J^T`.
fn check_monte_carlo(model: &CameraModel, seed: u64) {
    let pfc = pose();
    let unc = uncertainty(model, true, seed);
    let sigma = unc.covariance.to_matrix();
    let l = sigma.clone().cholesky().expect("positive definite").l();
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
    let draws: Vec<DVector<f64>> = (0..2000)
        .map(|_| {
            let z: DVector<f64> =
                DVector::from_fn(sigma.nrows(), |_, _| StandardNormal.sample(&mut rng));
            &l * z
        })
        .collect();
    for uv in pixels(model) {
        let predicted = pixel_covariance(model, &pfc, &unc, &uv, 0.4).unwrap();
        let p = parent_point(model, &pfc, &uv, 0.4).unwrap();
        let us: Vec<Vector2<f64>> = draws
            .iter()
            .map(|d| perturbed_pixel(model, &pfc, &unc, &p, d).unwrap())
            .collect();
        let mean = us.iter().sum::<Vector2<f64>>() / us.len() as f64;
        let sample = us
            .iter()
            .map(|u| (u - mean) * (u - mean).transpose())
            .sum::<Matrix2<f64>>()
            / (us.len() - 1) as f64;
        let rel = (sample - predicted).norm() / predicted.norm();
        let worst = (worst_sigma(&sample) / worst_sigma(&predicted) - 1.0).abs();
        assert!(
            rel < 0.1 && worst < 0.1,
            "{:?} at {uv:?}: sample {sample:?} vs J Sigma J^T {predicted:?} (rel {rel:.3}, worst sigma {worst:.3})",
            model.lens
        );
    }
}

#[test]
fn linear_propagation_matches_monte_carlo() {
    check_monte_carlo(&brown(), 11);
    check_monte_carlo(&fisheye(), 12);
}

#[test]
fn the_grid_covers_the_image_corner_to_corner() {
    let model = brown();
    let unc = uncertainty(&model, true, 5);
    let map = projection_uncertainty("cam", &model, &pose(), &unc, 0.4, 10.0).unwrap();
    assert_eq!(map.cols, 129);
    assert_eq!(map.rows, 81);
    assert_eq!(map.pixel(0, 0), [0.0, 0.0]);
    assert_eq!(map.pixel(map.cols - 1, map.rows - 1), [1279.0, 799.0]);
    assert!(map.sigma_px.iter().all(|s| s.is_finite() && *s > 0.0));
    let corner = Vector2::new(1279.0, 799.0);
    let c = pixel_covariance(&model, &pose(), &unc, &corner, 0.4).unwrap();
    let last = map.sigma_px.len() - 1;
    assert!((map.sigma_px[last] - worst_sigma(&c)).abs() < 1e-12);
    assert_eq!(map.covariance[last], Some(c));
    assert!(map.median_px > 0.0 && map.median_px <= map.worst_px);
    let max = map.sigma_px.iter().copied().fold(0.0, f64::max);
    assert_eq!(map.worst_px, max);
    assert_eq!(map.fraction_over(map.worst_px), 0.0);
    assert!(map.fraction_over(map.median_px) <= 0.5 + 1e-9);
}

#[test]
fn without_a_pose_block_the_range_does_not_matter_and_with_one_it_does() {
    let model = fisheye();
    let lens_only = uncertainty(&model, false, 6);
    let uv = Vector2::new(100.0, 650.0);
    let near = pixel_covariance(&model, &pose(), &lens_only, &uv, 0.2).unwrap();
    let far = pixel_covariance(&model, &pose(), &lens_only, &uv, 5.0).unwrap();
    assert!(
        (near - far).norm() < 1e-9 * near.norm(),
        "{near:?} vs {far:?}"
    );
    // The pose alone: the translation's effect shrinks as 1/r, the
    // rotation's does not (here ~0.8 px vs ~0.3 px at 0.2 m).
    let full = uncertainty(&model, true, 6);
    let pose_only = Uncertainty::from_covariance(Covariance::from_matrix(
        POSE_PARAMS.iter().map(|s| s.to_string()).collect(),
        &full.covariance.sub(&POSE_PARAMS).unwrap(),
    ));
    let near = pixel_covariance(&model, &pose(), &pose_only, &uv, 0.2).unwrap();
    let far = pixel_covariance(&model, &pose(), &pose_only, &uv, 5.0).unwrap();
    let (n, f) = (worst_sigma(&near), worst_sigma(&far));
    assert!(n > 1.5 * f, "near {n} vs far {f}");
}

#[test]
fn worst_sigma_is_the_largest_eigenvalue() {
    let c = Matrix2::new(4.0, 1.5, 1.5, 1.0);
    let top = c.symmetric_eigen().eigenvalues.max();
    assert!((worst_sigma(&c) - top.sqrt()).abs() < 1e-12);
}

#[test]
fn bad_range_step_or_uncertainty_is_a_clear_error() {
    let model = brown();
    let unc = uncertainty(&model, true, 7);
    for r in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
        let e = projection_uncertainty("left_cam", &model, &pose(), &unc, r, 10.0).unwrap_err();
        assert!(matches!(e, ProjUncError::BadRange { .. }), "{e}");
        assert!(e.to_string().contains("left_cam"), "{e}");
    }
    for s in [f64::NAN, 0.0, 0.5] {
        let e = projection_uncertainty("left_cam", &model, &pose(), &unc, 1.0, s).unwrap_err();
        assert!(matches!(e, ProjUncError::BadStep { .. }), "{e}");
    }
    let wrong = uncertainty(&fisheye(), true, 7);
    let e = projection_uncertainty("left_cam", &model, &pose(), &wrong, 1.0, 10.0).unwrap_err();
    assert!(
        matches!(e, ProjUncError::BadUncertainty { .. }) && e.to_string().contains("left_cam"),
        "{e}"
    );
    assert!(pixel_covariance(&model, &pose(), &wrong, &Vector2::new(1.0, 1.0), 1.0).is_none());
}

#[test]
fn default_ranges() {
    let world_from_cam = iso_from_rotvec(&Vec3::zeros(), &Vec3::new(0.0, -1.0, 1.0));
    let region = CatchRegion {
        min_m: [-0.1, 0.9, 0.9],
        max_m: [0.1, 1.1, 1.1],
    };
    assert_eq!(
        default_range_m(CameraKind::Hand, &world_from_cam, Some(&region)),
        HAND_BOARD_DIST_M
    );
    let d = default_range_m(CameraKind::External, &world_from_cam, Some(&region));
    assert!((d - 2.0).abs() < 1e-12, "{d}");
    assert_eq!(
        default_range_m(CameraKind::External, &world_from_cam, None),
        EXTERNAL_RANGE_M
    );
}
