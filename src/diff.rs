//! How far two bundles of the same rig differ, per camera, set against
//! their own uncertainty: the check to run after a fingertip took a hit.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;

use crate::bundle::uncertainty::{mahalanobis_squared, pose_change};
use crate::bundle::{Bundle, BundleCamera, POSE_PARAMS};
use crate::calibrate::diagnostics::projection_difference;
use crate::camera::CameraModel;
use crate::geometry::pose_distance;

/// One camera's difference.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CameraDiff {
    /// Rotation between the two `T_parent_cam`, deg.
    pub rotation_deg: f64,
    /// Distance between the two camera centres, mm.
    pub translation_mm: f64,
    /// Combined 1-sigma (both bundles' covariances added) of the rotation
    /// along the axis it turned about, deg; `null` without pose
    /// uncertainties.
    pub rotation_sigma_deg: Option<f64>,
    /// Combined 1-sigma of the translation along the direction it moved, mm.
    pub translation_sigma_mm: Option<f64>,
    /// Mahalanobis distance of the whole change (pose in the parent frame
    /// and the lens parameters both bundles have) under the sum of both
    /// bundles' covariances; `null` when either has no uncertainty.
    pub mahalanobis: Option<f64>,
    /// Its degrees of freedom (the rank of the combined covariance).
    pub mahalanobis_dof: usize,
    /// The distance beyond which the change is significant: the 99.73 %
    /// quantile of chi with `mahalanobis_dof` degrees of freedom (3 sigma
    /// in one dimension).
    pub mahalanobis_limit: Option<f64>,
    /// `fx`, `fy`, `cx`, `cy` of B minus A, px.
    pub intrinsics_px: BTreeMap<String, f64>,
    /// Projection difference over the image (the same ray through both
    /// lenses), 95th percentile, px.
    pub projection_diff_px_p95: f64,
    /// Its maximum, px.
    pub projection_diff_px_max: f64,
    /// The projection difference the two bundles' lens covariances
    /// predict, 95th percentile, px.
    pub projection_sigma_px_p95: Option<f64>,
    /// Significant: Mahalanobis distance beyond its limit, or projection
    /// difference beyond 3x its prediction.
    pub significant: bool,
}

/// The difference of two bundles.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BundleDiff {
    /// Rig name.
    pub rig: String,
    /// Per camera present in both.
    pub cameras: BTreeMap<String, CameraDiff>,
    /// Cameras only in one of them.
    pub unmatched: Vec<String>,
    /// What changed in the rig between A and B (one line each, from their
    /// fingerprints; empty when equal or when either bundle has none).
    pub rig_changes: Vec<String>,
}

/// Why two bundles cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum DiffError {
    /// Different rigs.
    #[error("the bundles are for different rigs: `{0}` and `{1}`")]
    DifferentRigs(String, String),
    /// A camera's numbers are unusable.
    #[error("camera {camera}: {message}")]
    Camera {
        /// Camera.
        camera: String,
        /// What is wrong.
        message: String,
    },
}

/// The 99.73 % quantile of chi-square with `k` degrees of freedom, by
/// Wilson and Hilferty's cube-root approximation (within 1 % of the exact
/// value for k >= 1: 8.92 against 9.00 at k = 1, 18.2 against 18.2 at 6).
fn chi2_quantile_3sigma(k: usize) -> f64 {
    let k = k as f64;
    let z = 2.7822; // one-sided normal quantile at 0.9973
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The lens covariance of `c` in `model`'s parameter order (zero rows for
/// parameters without an uncertainty), `None` without any.
fn lens_cov(model: &CameraModel, c: &BundleCamera) -> Option<DMatrix<f64>> {
    let cov = &c.uncertainty.as_ref()?.covariance;
    let m = cov.to_matrix();
    let idx: Vec<Option<usize>> = model
        .lens
        .param_names()
        .iter()
        .map(|n| cov.index(n))
        .collect();
    idx.iter().any(Option::is_some).then(|| {
        DMatrix::from_fn(idx.len(), idx.len(), |i, j| match (idx[i], idx[j]) {
            (Some(a), Some(b)) => m[(a, b)],
            _ => 0.0,
        })
    })
}

/// The change from `a` to `b` judged against their summed covariances:
/// `(mahalanobis, dof, translation sigma along the move, rotation sigma
/// about the turn)`, over the parameters both uncertainties have.
fn judge_change(
    a: &BundleCamera,
    b: &BundleCamera,
    pose_change: &[f64; 6],
) -> Option<(f64, usize, Option<f64>, Option<f64>)> {
    let (ua, ub) = (a.uncertainty.as_ref()?, b.uncertainty.as_ref()?);
    let common: Vec<&str> = ua
        .covariance
        .params
        .iter()
        .map(String::as_str)
        .filter(|p| ub.covariance.index(p).is_some())
        .collect();
    let s = ua.covariance.sub(&common)? + ub.covariance.sub(&common)?;
    let lens_a = a.lens.values();
    let lens_b = b.lens.values();
    let d = DVector::from_iterator(
        common.len(),
        common
            .iter()
            .map(|p| match POSE_PARAMS.iter().position(|q| q == p) {
                Some(k) => pose_change[k],
                None => {
                    lens_b.get(*p).copied().unwrap_or(0.0) - lens_a.get(*p).copied().unwrap_or(0.0)
                }
            }),
    );
    let (d2, dof) = mahalanobis_squared(&d, &s);
    let along = |k0: usize| -> Option<f64> {
        common
            .first()
            .is_some_and(|p| *p == POSE_PARAMS[0])
            .then(|| {
                let v = Vector3::new(pose_change[k0], pose_change[k0 + 1], pose_change[k0 + 2]);
                let u = if v.norm() > 0.0 {
                    v.normalize()
                } else {
                    Vector3::x()
                };
                let block = s.fixed_view::<3, 3>(k0, k0).into_owned();
                (u.transpose() * block * u)[(0, 0)].max(0.0).sqrt()
            })
    };
    Some((d2.sqrt(), dof, along(0), along(3)))
}

/// Compares bundle `b` with bundle `a` (same rig).
pub fn diff(a: &Bundle, b: &Bundle) -> Result<BundleDiff, DiffError> {
    if a.rig.name != b.rig.name {
        return Err(DiffError::DifferentRigs(
            a.rig.name.clone(),
            b.rig.name.clone(),
        ));
    }
    let mut cameras = BTreeMap::new();
    let mut unmatched = Vec::new();
    for ca in &a.cameras {
        let Some(cb) = b.camera(&ca.name) else {
            unmatched.push(ca.name.clone());
            continue;
        };
        let err = |m: String| DiffError::Camera {
            camera: ca.name.clone(),
            message: m,
        };
        let ma = CameraModel::from_record(&ca.lens, ca.resolution[0], ca.resolution[1])
            .map_err(|e| err(e.to_string()))?;
        let mb = CameraModel::from_record(&cb.lens, cb.resolution[0], cb.resolution[1])
            .map_err(|e| err(e.to_string()))?;
        let pa = ca
            .parent_from_cam
            .to_iso()
            .map_err(|e| err(e.to_string()))?;
        let pb = cb
            .parent_from_cam
            .to_iso()
            .map_err(|e| err(e.to_string()))?;
        let (rotation_deg, _) = pose_distance(&pa, &pb);
        let translation_mm = (pa.translation.vector - pb.translation.vector).norm() * 1e3;
        let judged = judge_change(ca, cb, &pose_change(&pa, &pb));
        let covs = lens_cov(&ma, ca).zip(lens_cov(&mb, cb));
        let margin = 0.03 * f64::from(ma.width.min(ma.height));
        let proj = projection_difference(&ma, &mb, covs.as_ref().map(|(x, y)| (x, y)), 15, margin);
        let mut intrinsics_px = BTreeMap::new();
        for (n, x, y) in [
            ("fx", ma.fx(), mb.fx()),
            ("fy", ma.fy(), mb.fy()),
            ("cx", ma.cx(), mb.cx()),
            ("cy", ma.cy(), mb.cy()),
        ] {
            intrinsics_px.insert(n.to_string(), y - x);
        }
        let projection_sigma_px_p95 = covs.is_some().then_some(proj.predicted_p95_px);
        let (mahalanobis, mahalanobis_dof, translation_sigma_mm, rotation_sigma_deg) = match judged
        {
            Some((d, dof, t, r)) => (Some(d), dof, t, r),
            None => (None, 0, None, None),
        };
        let mahalanobis_limit =
            (mahalanobis_dof > 0).then(|| chi2_quantile_3sigma(mahalanobis_dof).sqrt());
        let significant = mahalanobis
            .zip(mahalanobis_limit)
            .is_some_and(|(d, l)| d > l)
            || projection_sigma_px_p95.is_some_and(|s| proj.p95_px > 3.0 * s);
        cameras.insert(
            ca.name.clone(),
            CameraDiff {
                rotation_deg,
                translation_mm,
                rotation_sigma_deg,
                translation_sigma_mm,
                mahalanobis,
                mahalanobis_dof,
                mahalanobis_limit,
                intrinsics_px,
                projection_diff_px_p95: proj.p95_px,
                projection_diff_px_max: proj.max_px,
                projection_sigma_px_p95,
                significant,
            },
        );
    }
    for cb in &b.cameras {
        if a.camera(&cb.name).is_none() {
            unmatched.push(cb.name.clone());
        }
    }
    let rig_changes = match (&a.rig.fingerprint, &b.rig.fingerprint) {
        (Some(fa), Some(fb)) => fa.diff(fb),
        _ => Vec::new(),
    };
    Ok(BundleDiff {
        rig: a.rig.name.clone(),
        cameras,
        unmatched,
        rig_changes,
    })
}
