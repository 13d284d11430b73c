//! The Residuals tab's "Save figures": the selected camera's residual
//! field, per-view RMS bars and coverage map, and its projection
//! uncertainty map when the bundle has one, drawn by the same figures as
//! the validation report ([`crate::plot`], PNG + SVG, each written
//! atomically).

use std::path::{Path, PathBuf};

use super::residuals::ViewFit;
use super::uncertainty::MapCache;
use crate::plot::{
    CornerMark, CoverageGrid, CoverageMap, FieldCorner, Figure, HBarPanel, HBars, ResidualField,
    UncertaintyMapFigure, write_figure,
};
use crate::projection_uncertainty::CameraMap;
use crate::report::ReportScale;

/// What to draw: one rig camera's views as the window last computed them.
pub struct CameraFigures<'a> {
    /// Camera name (file stems and titles).
    pub name: &'a str,
    /// Image size, px.
    pub resolution: [u32; 2],
    /// Its views.
    pub views: &'a [&'a ViewFit],
    /// The window's map cache (drawn when it holds this camera's map).
    pub map: &'a MapCache,
}

/// Writes every figure of `f` into `dir` (created if missing); returns the
/// files written. A failure names the file; the figures already written
/// stay (each is whole).
pub fn save(f: &CameraFigures<'_>, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let path = |stem: &str| dir.join(format!("{}_{stem}.png", f.name));
    let mut out = Vec::new();
    let field = residual_field(f);
    out.extend(write(&path("residuals"), &field.as_figure(f))?);
    let bars = ViewBars::of(f);
    let panels = [bars.panel()];
    let fig = HBars {
        title: &bars.title,
        labels: &bars.labels,
        panels: &panels,
    };
    out.extend(write(&path("views"), &fig)?);
    let grid = coverage(f);
    let title = format!(
        "{}: coverage, {:.0} % of cells seen",
        f.name,
        100.0 * grid.covered_fraction()
    );
    let fig = CoverageMap {
        title: &title,
        grid: &grid,
    };
    out.extend(write(&path("coverage"), &fig)?);
    if let Some((bc, Ok(CameraMap::Map(m)))) = f.map
        && bc.name == f.name
    {
        let title = format!("{}: projection uncertainty", f.name);
        let fig = UncertaintyMapFigure {
            title: &title,
            map: &m.map,
            corner_noise_px: m.corner_noise_px,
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

/// The residual field's corners and scale (the camera's own: the window
/// shows one camera at a time).
struct Field {
    corners: Vec<FieldCorner>,
    scale: ReportScale,
    title: String,
}

fn residual_field(f: &CameraFigures<'_>) -> Field {
    let corners: Vec<FieldCorner> = f
        .views
        .iter()
        .flat_map(|v| &v.corners)
        .map(|c| match c.predicted {
            Some(p) => FieldCorner {
                pixel: c.observed,
                residual: [p[0] - c.observed[0], p[1] - c.observed[1]],
                mark: CornerMark::Inlier,
            },
            None => FieldCorner {
                pixel: c.observed,
                residual: [0.0, 0.0],
                mark: CornerMark::Lost,
            },
        })
        .collect();
    let scale = ReportScale::of_norms(
        corners
            .iter()
            .filter(|c| c.mark == CornerMark::Inlier)
            .map(|c| c.residual[0].hypot(c.residual[1]))
            .collect(),
    );
    let title = format!("{}: residuals, arrows x{:.0}", f.name, scale.magnify);
    Field {
        corners,
        scale,
        title,
    }
}

impl Field {
    fn as_figure<'a>(&'a self, f: &CameraFigures<'_>) -> ResidualField<'a> {
        ResidualField {
            title: &self.title,
            resolution: f.resolution,
            corners: &self.corners,
            magnify: self.scale.magnify,
            colour_max_px: self.scale.colour_max_px,
            outlier_px: None,
        }
    }
}

/// Per-view RMS bars labelled by frame.
struct ViewBars {
    title: String,
    labels: Vec<String>,
    values: Vec<Option<f64>>,
}

impl ViewBars {
    fn of(f: &CameraFigures<'_>) -> ViewBars {
        ViewBars {
            title: format!("{}: RMS per view", f.name),
            labels: f
                .views
                .iter()
                .map(|v| format!("frame {}", v.key.0))
                .collect(),
            values: f
                .views
                .iter()
                .map(|v| v.rms_px.is_finite().then_some(v.rms_px))
                .collect(),
        }
    }

    fn panel(&self) -> HBarPanel<'_> {
        HBarPanel {
            title: "RMS",
            unit: "px",
            values: &self.values,
            max: None,
            threshold: None,
        }
    }
}

fn coverage(f: &CameraFigures<'_>) -> CoverageGrid {
    let observed: Vec<Vec<[f64; 2]>> = f
        .views
        .iter()
        .map(|v| v.corners.iter().map(|c| c.observed).collect())
        .collect();
    CoverageGrid::of(f.resolution, observed.iter().map(Vec::as_slice))
}
