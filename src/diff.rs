//! How far two bundles of the same rig differ, per camera, set against
//! their own uncertainty: the check to run after a fingertip took a hit.

use std::collections::BTreeMap;

use nalgebra::DMatrix;
use serde::Serialize;

use crate::bundle::{Bundle, BundleCamera, PoseStd};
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
    /// Combined 1-sigma of the rotation (root sum of squares of both
    /// bundles' per-axis std), deg; `null` without std.
    pub rotation_sigma_deg: Option<f64>,
    /// Combined 1-sigma of the translation, mm.
    pub translation_sigma_mm: Option<f64>,
    /// `fx`, `fy`, `cx`, `cy` of B minus A, px.
    pub intrinsics_px: BTreeMap<String, f64>,
    /// Projection difference over the image (the same ray through both
    /// lenses), 95th percentile, px.
    pub projection_diff_px_p95: f64,
    /// Its maximum, px.
    pub projection_diff_px_max: f64,
    /// The projection difference the two bundles' intrinsics std predict
    /// (diagonal covariance), 95th percentile, px.
    pub projection_sigma_px_p95: Option<f64>,
    /// Moved more than 3 sigma (pose or projection).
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

/// Root sum of squares of both bundles' sigmas of one pose part
/// (`part` picks translation or rotation), `None` unless both have them.
fn combined(a: &BundleCamera, b: &BundleCamera, part: fn(&PoseStd) -> [f64; 3]) -> Option<f64> {
    let (x, y) = (part(&a.pose_std()?), part(&b.pose_std()?));
    Some(x.iter().chain(&y).map(|v| v * v).sum::<f64>().sqrt())
}

fn diag_cov(model: &CameraModel, c: &BundleCamera) -> Option<DMatrix<f64>> {
    let names = model.lens.param_names();
    let mut m = DMatrix::zeros(names.len(), names.len());
    for (k, n) in names.iter().enumerate() {
        let s = c.std.get(*n)?;
        m[(k, k)] = s * s;
    }
    Some(m)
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
        let covs = diag_cov(&ma, ca).zip(diag_cov(&mb, cb));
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
        let rotation_sigma_deg = combined(ca, cb, |p| p.rotation_deg);
        let translation_sigma_mm = combined(ca, cb, |p| p.translation_mm);
        let projection_sigma_px_p95 = covs.is_some().then_some(proj.predicted_p95_px);
        let significant = rotation_sigma_deg.is_some_and(|s| rotation_deg > 3.0 * s)
            || translation_sigma_mm.is_some_and(|s| translation_mm > 3.0 * s)
            || projection_sigma_px_p95.is_some_and(|s| proj.p95_px > 3.0 * s);
        cameras.insert(
            ca.name.clone(),
            CameraDiff {
                rotation_deg,
                translation_mm,
                rotation_sigma_deg,
                translation_sigma_mm,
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
