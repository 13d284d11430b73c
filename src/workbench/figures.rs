//! The Residuals tab's "Save figures": the selected camera's residual
//! field, residual histogram, per-view RMS bars and coverage map, and its
//! projection uncertainty map when the bundle has one, drawn by the
//! validation report's figures ([`crate::plot`], PNG + SVG, each written
//! atomically) with the report's outlier and per-view limits. The
//! residual field is on the camera's own scale (the window shows one
//! camera at a time) and views are labelled by frame, as the tab's bars.

use std::path::{Path, PathBuf};

use super::residuals::ViewFit;
use super::uncertainty::MapCache;
use crate::plot::{
    CornerMark, CoverageMap, FieldCorner, Figure, ResidualField, ResidualHistogram,
    UncertaintyMapFigure, ViewRmsBars, write_figure,
};
use crate::projection_uncertainty::CameraMap;
use crate::report::ReportScale;
use crate::report::verdict::{OUTLIER_SIGMAS, WORST_VIEW_RATIO};
use crate::validation::CoverageGrid;

/// What to draw: one rig camera's views as the window last computed them.
pub struct CameraFigures<'a> {
    /// Camera name (file stems and titles).
    pub name: &'a str,
    /// Image size, px.
    pub resolution: [u32; 2],
    /// Its views.
    pub views: &'a [&'a ViewFit],
    /// The corner noise, px per axis (the bundle's residual RMS / sqrt 2),
    /// if the bundle states one: the histogram's expected law and the
    /// outlier limit.
    pub noise_sigma_px: Option<f64>,
    /// The window's map cache (drawn when it holds this camera's map).
    pub map: &'a MapCache,
}

/// Writes every figure of `f` into `dir` (created if missing); returns the
/// files written. A failure names the file; the figures already written
/// stay (each is whole).
pub fn save(f: &CameraFigures<'_>, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let path = |stem: &str| dir.join(format!("{}_{stem}.png", f.name));
    let corners = field_corners(f);
    let mut out = Vec::new();
    out.extend(residual_field(f, &corners, &path("residuals"))?);
    out.extend(histogram(f, &corners, &path("histogram"))?);
    out.extend(view_bars(f, &path("views"))?);
    out.extend(coverage(f, &path("coverage"))?);
    if let Some((bc, Ok(CameraMap::Map(m)))) = f.map
        && bc.name == f.name
    {
        let title = format!("{}: projection uncertainty", f.name);
        let fig = UncertaintyMapFigure {
            title: &title,
            map: &m.map,
            residual_rms_px: m.residual_rms_px,
        };
        out.extend(write(&path("uncertainty"), &fig)?);
    }
    Ok(out)
}

fn write(path: &Path, fig: &impl Figure) -> Result<[PathBuf; 2], String> {
    write_figure(path, fig)
        .map(|w| [w.png, w.svg])
        .map_err(|e| e.to_string())
}

/// The outlier limit, px: [`OUTLIER_SIGMAS`] of the corner noise.
fn outlier_px(f: &CameraFigures<'_>) -> Option<f64> {
    f.noise_sigma_px.map(|n| OUTLIER_SIGMAS * n)
}

/// Every corner with its residual (predicted - observed) and mark.
fn field_corners(f: &CameraFigures<'_>) -> Vec<FieldCorner> {
    let limit = outlier_px(f);
    let corners = f.views.iter().flat_map(|v| &v.corners);
    corners
        .map(|c| {
            let residual = c.predicted.map_or([f64::NAN; 2], |p| {
                [p[0] - c.observed[0], p[1] - c.observed[1]]
            });
            let n = residual[0].hypot(residual[1]);
            let mark = if !n.is_finite() {
                CornerMark::Lost
            } else if limit.is_some_and(|t| n > t) {
                CornerMark::Outlier
            } else {
                CornerMark::Inlier
            };
            FieldCorner {
                pixel: c.observed,
                residual,
                mark,
            }
        })
        .collect()
}

fn norms(corners: &[FieldCorner]) -> Vec<f64> {
    corners
        .iter()
        .filter(|c| c.mark != CornerMark::Lost)
        .map(|c| c.residual[0].hypot(c.residual[1]))
        .collect()
}

fn residual_field(
    f: &CameraFigures<'_>,
    corners: &[FieldCorner],
    path: &Path,
) -> Result<[PathBuf; 2], String> {
    let scale = ReportScale::of_norms(norms(corners));
    let title = format!("{}: residuals, arrows x{:.0}", f.name, scale.magnify);
    let fig = ResidualField {
        title: &title,
        resolution: f.resolution,
        corners,
        magnify: scale.magnify,
        colour_max_px: scale.colour_max_px,
        outlier_px: outlier_px(f),
    };
    write(path, &fig)
}

fn histogram(
    f: &CameraFigures<'_>,
    corners: &[FieldCorner],
    path: &Path,
) -> Result<[PathBuf; 2], String> {
    let title = format!("{}: residual lengths", f.name);
    let norms = norms(corners);
    let fig = ResidualHistogram {
        title: &title,
        norms_px: &norms,
        noise_sigma_px: f.noise_sigma_px,
    };
    write(path, &fig)
}

/// Per-view RMS bars labelled by frame, with the report's worst-view limit.
fn view_bars(f: &CameraFigures<'_>, path: &Path) -> Result<[PathBuf; 2], String> {
    let labels: Vec<String> = f
        .views
        .iter()
        .map(|v| format!("frame {}", v.key.0))
        .collect();
    let values: Vec<Option<f64>> = f
        .views
        .iter()
        .map(|v| v.rms_px.is_finite().then_some(v.rms_px))
        .collect();
    let all = norms(&field_corners(f));
    let rms = (all.iter().map(|n| n * n).sum::<f64>() / all.len().max(1) as f64).sqrt();
    let title = format!("{}: RMS per view", f.name);
    let fig = ViewRmsBars {
        title: &title,
        labels: &labels,
        rms_px: &values,
        camera_rms_px: rms,
        ratio: WORST_VIEW_RATIO,
    };
    write(path, &fig)
}

fn coverage(f: &CameraFigures<'_>, path: &Path) -> Result<[PathBuf; 2], String> {
    let observed: Vec<Vec<[f64; 2]>> = f
        .views
        .iter()
        .map(|v| v.corners.iter().map(|c| c.observed).collect())
        .collect();
    let grid = CoverageGrid::of(f.resolution, observed.iter().map(Vec::as_slice));
    let title = format!(
        "{}: coverage, {:.0} % of cells seen",
        f.name,
        100.0 * grid.covered_fraction()
    );
    let fig = CoverageMap {
        title: &title,
        grid: &grid,
    };
    write(path, &fig)
}
