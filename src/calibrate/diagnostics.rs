//! What a calibration is worth: residual statistics, warnings about poorly
//! observed parameters (naming the missing data), the uncertainty of a
//! projection, held-out residuals and the cross-validation of two
//! independent calibrations.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, Vector2};
use serde::Serialize;

use super::{CornerResidual, ViewResidual};
use crate::bundle::ResidualStats;
use crate::camera::CameraModel;
use crate::geometry::Iso3;

pub use crate::bundle::percentile;

/// Residual statistics over the inliers, and per view.
pub fn residual_stats(
    corners: &[CornerResidual],
    labels: &[String],
    frames: &[usize],
) -> (ResidualStats, Vec<ViewResidual>) {
    let mut norms: Vec<f64> = Vec::new();
    let mut per: BTreeMap<usize, (f64, f64, usize)> = BTreeMap::new();
    for c in corners.iter().filter(|c| c.inlier) {
        let n = Vector2::new(c.residual[0], c.residual[1]).norm();
        norms.push(n);
        let e = per.entry(c.view).or_insert((0.0, 0.0, 0));
        e.0 += n * n;
        e.1 = e.1.max(n);
        e.2 += 1;
    }
    let stats = ResidualStats::from_norms(&norms, per.len());
    let per_view = per
        .iter()
        .map(|(&v, &(sq, max, n))| ViewResidual {
            view: labels.get(v).cloned().unwrap_or_default(),
            frame: frames.get(v).copied().unwrap_or(v),
            rms_px: (sq / n.max(1) as f64).sqrt(),
            max_px: max,
            points: n,
        })
        .collect();
    (stats, per_view)
}

/// Angle (deg) between a board's normal and the camera's optical axis.
pub fn tilt_deg(cam_from_board: &Iso3) -> f64 {
    let n = cam_from_board.rotation * nalgebra::Vector3::z();
    n.z.abs().clamp(0.0, 1.0).acos().to_degrees()
}

/// Names of the 3x3 image regions, row-major.
const REGIONS: [&str; 9] = [
    "top-left",
    "top",
    "top-right",
    "left",
    "centre",
    "right",
    "bottom-left",
    "bottom",
    "bottom-right",
];

/// Which of the 3x3 image regions hold at least one corner.
pub fn coverage(model: &CameraModel, corners: &[CornerResidual]) -> [usize; 9] {
    let mut count = [0usize; 9];
    let (w, h) = (model.width as f64, model.height as f64);
    for c in corners.iter().filter(|c| c.inlier) {
        let gx = ((c.observed[0] + 0.5) / w * 3.0).floor().clamp(0.0, 2.0) as usize;
        let gy = ((c.observed[1] + 0.5) / h * 3.0).floor().clamp(0.0, 2.0) as usize;
        count[gy * 3 + gx] += 1;
    }
    count
}

/// Warnings about parameters the data does not pin down, each naming the
/// missing data.
pub fn observability_warnings(
    name: &str,
    model: &CameraModel,
    std: &BTreeMap<String, f64>,
    poses: &[(String, Iso3)],
    corners: &[CornerResidual],
) -> Vec<String> {
    let mut w = Vec::new();
    if poses.len() < 6 {
        w.push(format!(
            "{name}: only {} views; 10-20 views at varied tilts and positions give stable intrinsics",
            poses.len()
        ));
    }
    let max_tilt = poses.iter().map(|(_, p)| tilt_deg(p)).fold(0.0, f64::max);
    if max_tilt < 15.0 {
        w.push(format!(
            "{name}: every view is within {max_tilt:.0} deg of fronto-parallel, so the focal length is poorly observed (it trades against the board distance); add views tilted 30-45 deg"
        ));
    }
    for (p, value) in [("fx", model.fx()), ("fy", model.fy())] {
        if let Some(s) = std.get(p)
            && *s > 0.01 * value
        {
            w.push(format!(
                "{name}: {p} = {value:.1} +- {s:.1} px (over 1 %): add views tilted about both board axes"
            ));
        }
    }
    let cov = coverage(model, corners);
    let empty: Vec<&str> = cov
        .iter()
        .zip(REGIONS)
        .filter(|(n, _)| **n == 0)
        .map(|(_, r)| r)
        .collect();
    if !empty.is_empty() {
        w.push(format!(
            "{name}: no corners in the {} region(s) of the image: the distortion fit there is an extrapolation; add views with the board there",
            empty.join(", ")
        ));
    }
    w
}

/// Standard deviation (px, the root of the trace of the 2x2 covariance) of
/// the projection of the ray through `uv`, from the lens parameters'
/// covariance. `None` outside the lens's domain.
pub fn projection_sigma(
    model: &CameraModel,
    covariance: &DMatrix<f64>,
    uv: &Vector2<f64>,
) -> Option<f64> {
    let ray = model.unproject(uv).ok()?;
    let (_, _, jp) = model.project_with_jacobians(&ray)?;
    let n = model.lens.num_params().min(covariance.nrows());
    let mut tr = 0.0;
    for row in 0..2 {
        for a in 0..n {
            for b in 0..n {
                tr += jp[(row, a)] * covariance[(a, b)] * jp[(row, b)];
            }
        }
    }
    Some(tr.max(0.0).sqrt())
}

/// How far two calibrations of one camera disagree over the image.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ProjectionDiff {
    /// Median of `|B(A^-1(uv)) - uv|` over a grid of pixels, px.
    pub median_px: f64,
    /// 95th percentile, px.
    pub p95_px: f64,
    /// Largest, px.
    pub max_px: f64,
    /// Median of the predicted 1-sigma difference
    /// `sqrt(sigma_A^2 + sigma_B^2)`, px.
    pub predicted_median_px: f64,
    /// 95th percentile of the predicted difference.
    pub predicted_p95_px: f64,
    /// Grid points compared.
    pub points: usize,
}

/// Projection difference between two models of one camera over a
/// `grid x grid` lattice of pixels inside `margin` of the border: each
/// pixel is unprojected with `a` and projected with `b` (no rotation
/// between them is fitted, so a shift of the principal point counts).
/// With covariances, the predicted difference is computed beside it.
pub fn projection_difference(
    a: &CameraModel,
    b: &CameraModel,
    cov: Option<(&DMatrix<f64>, &DMatrix<f64>)>,
    grid: usize,
    margin: f64,
) -> ProjectionDiff {
    let mut d = Vec::new();
    let mut pred = Vec::new();
    let (w, h) = (a.width as f64 - 1.0, a.height as f64 - 1.0);
    for gy in 0..grid {
        for gx in 0..grid {
            let u = margin + (w - 2.0 * margin) * gx as f64 / (grid.max(2) - 1) as f64;
            let v = margin + (h - 2.0 * margin) * gy as f64 / (grid.max(2) - 1) as f64;
            let uv = Vector2::new(u, v);
            let Ok(ray) = a.unproject(&uv) else { continue };
            let Some(q) = b.project(&ray) else { continue };
            d.push((q - uv).norm());
            if let Some((ca, cb)) = cov
                && let (Some(sa), Some(sb)) =
                    (projection_sigma(a, ca, &uv), projection_sigma(b, cb, &q))
            {
                pred.push((sa * sa + sb * sb).sqrt());
            }
        }
    }
    d.sort_by(f64::total_cmp);
    pred.sort_by(f64::total_cmp);
    ProjectionDiff {
        median_px: percentile(&d, 0.5),
        p95_px: percentile(&d, 0.95),
        max_px: d.last().copied().unwrap_or(0.0),
        predicted_median_px: percentile(&pred, 0.5),
        predicted_p95_px: percentile(&pred, 0.95),
        points: d.len(),
    }
}

/// Cross-validation: two halves calibrated apart.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CrossValidation {
    /// RMS of each half, px.
    pub rms_px: [f64; 2],
    /// Focal lengths of each half.
    pub fx: [f64; 2],
    /// Their projection difference against the predicted one.
    pub difference: ProjectionDiff,
}
