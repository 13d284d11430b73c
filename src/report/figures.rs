//! The report's pictures: per camera the residual field, histogram,
//! per-view bars, coverage and uncertainty maps, and the rig in 3-D; all
//! through [`crate::plot::write_figure`] (PNG and SVG).

use std::path::Path;

use plotters::style::RGBColor;

use crate::plot::{
    CornerMark, CoverageMap, FieldCorner, ResidualField, ResidualHistogram, RigCamera, RigPicture,
    UncertaintyMapFigure, ViewRmsBars,
    legend::Marker,
    style,
    style::{nice_ceil, nice_floor},
    swatch, write_figure,
};
use crate::rig::CameraKind;
use crate::rig_scene::scene;
use crate::validation::CameraValidation;

use super::plan::Section;
use super::verdict::{OUTLIER_SIGMAS, VerdictKind, WORST_VIEW_RATIO};
use super::{ReportError, ReportInput};

/// A picture on the page.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// The PNG's file name.
    pub png: String,
    /// The SVG's file name.
    pub svg: String,
    /// What it shows.
    pub alt: String,
}

/// The residual field's scale, the same for every camera of a report so
/// that panels compare: arrows are `magnify` canvas px per px of residual
/// (a 1-2-5 value drawing the pooled 95th percentile of the solved cameras
/// about 40 px long) and the colour bar ends at `colour_max_px` (their
/// 99th percentile, rounded up to 1-2-5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReportScale {
    /// Canvas px per px of residual.
    pub magnify: f64,
    /// The colour bar's top, px.
    pub colour_max_px: f64,
}

/// The drawn length of a typical (95th percentile) residual, canvas px.
const TYPICAL_ARROW_PX: f64 = 40.0;

impl ReportScale {
    /// The scale of the residual norms `norms` (any order).
    pub fn of_norms(mut norms: Vec<f64>) -> ReportScale {
        norms.retain(|n| n.is_finite());
        norms.sort_by(f64::total_cmp);
        let at = |q: f64| {
            norms
                .get(((norms.len().max(1) - 1) as f64 * q).round() as usize)
                .copied()
                .unwrap_or(1.0)
                .max(1e-6)
        };
        ReportScale {
            magnify: nice_floor(TYPICAL_ARROW_PX / at(0.95)).clamp(1.0, 1e5),
            colour_max_px: nice_ceil(at(0.99)),
        }
    }

    /// The report's scale: from the solved cameras seen in the set (every
    /// seen camera if none is solved).
    pub fn of(sections: &[Section<'_>]) -> ReportScale {
        let pooled = |keep: &dyn Fn(&Section<'_>) -> bool| -> Vec<f64> {
            sections
                .iter()
                .filter(|s| keep(s))
                .filter_map(|s| s.validation)
                .flat_map(projected_norms)
                .collect()
        };
        let solved = pooled(&|s| s.solved_and_seen());
        ReportScale::of_norms(if solved.is_empty() {
            pooled(&|_| true)
        } else {
            solved
        })
    }
}

/// The lengths of the corners the bundle could project.
fn projected_norms(v: &CameraValidation) -> impl Iterator<Item = f64> + '_ {
    v.vectors
        .iter()
        .filter(|c| c.projected)
        .map(|c| c.residual[0].hypot(c.residual[1]))
}

/// Writes `fig` as `dir/{stem}.png` and `.svg`.
fn picture(
    dir: &Path,
    stem: &str,
    alt: &str,
    fig: &impl crate::plot::Figure,
) -> Result<Picture, ReportError> {
    let files = write_figure(&dir.join(format!("{stem}.png")), fig)?;
    let name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    Ok(Picture {
        png: name(&files.png),
        svg: name(&files.svg),
        alt: alt.to_string(),
    })
}

/// Every picture of camera section `s` (none without views).
pub fn camera_figures(
    dir: &Path,
    s: &Section<'_>,
    scale: &ReportScale,
) -> Result<Vec<Picture>, ReportError> {
    let mut out = Vec::new();
    if let Some(v) = s.validation {
        out.push(residual_field(dir, s, v, scale)?);
        out.push(histogram(dir, s, v)?);
        out.push(view_bars(dir, s, v)?);
    }
    if let Some(g) = &s.coverage {
        let title = format!(
            "{}: coverage, {:.0} % of cells seen",
            s.name,
            100.0 * g.covered_fraction()
        );
        out.push(picture(
            dir,
            &format!("{}_coverage", s.name),
            "coverage map",
            &CoverageMap {
                title: &title,
                grid: g,
            },
        )?);
    }
    if let Some(u) = s.uncertainty {
        let title = format!("{}: projection uncertainty", s.name);
        let fig = UncertaintyMapFigure {
            title: &title,
            map: &u.map,
            residual_rms_px: u.residual_rms_px,
        };
        out.push(picture(
            dir,
            &format!("{}_uncertainty", s.name),
            "projection uncertainty map",
            &fig,
        )?);
    }
    Ok(out)
}

fn residual_field(
    dir: &Path,
    s: &Section<'_>,
    v: &CameraValidation,
    scale: &ReportScale,
) -> Result<Picture, ReportError> {
    // An unsolved camera's residuals are too large for the report's
    // scale: its own, said in its title.
    let (scale, own) = if s.solved_and_seen() {
        (*scale, "")
    } else {
        (
            ReportScale::of_norms(projected_norms(v).collect()),
            ", own scale",
        )
    };
    let outlier_px = s.noise_sigma_px.map(|n| OUTLIER_SIGMAS * n);
    let corners: Vec<FieldCorner> = v
        .vectors
        .iter()
        .map(|c| FieldCorner {
            pixel: c.pixel,
            residual: c.residual,
            mark: if !c.projected {
                CornerMark::Lost
            } else if outlier_px.is_some_and(|t| c.residual[0].hypot(c.residual[1]) > t) {
                CornerMark::Outlier
            } else {
                CornerMark::Inlier
            },
        })
        .collect();
    let title = format!("{}: residuals, arrows x{:.0}{own}", s.name, scale.magnify);
    let fig = ResidualField {
        title: &title,
        resolution: v.resolution,
        corners: &corners,
        magnify: scale.magnify,
        colour_max_px: scale.colour_max_px,
        outlier_px,
    };
    picture(
        dir,
        &format!("{}_residuals", s.name),
        "residual vector field",
        &fig,
    )
}

fn histogram(dir: &Path, s: &Section<'_>, v: &CameraValidation) -> Result<Picture, ReportError> {
    let norms: Vec<f64> = projected_norms(v).collect();
    let title = format!("{}: residual lengths", s.name);
    let fig = ResidualHistogram {
        title: &title,
        norms_px: &norms,
        noise_sigma_px: s.noise_sigma_px,
    };
    picture(
        dir,
        &format!("{}_histogram", s.name),
        "residual histogram",
        &fig,
    )
}

fn view_bars(dir: &Path, s: &Section<'_>, v: &CameraValidation) -> Result<Picture, ReportError> {
    let labels = readable_labels(
        &v.per_view
            .iter()
            .map(|p| p.view.clone())
            .collect::<Vec<_>>(),
    );
    let values: Vec<Option<f64>> = v.per_view.iter().map(|p| Some(p.rms_px)).collect();
    let title = format!("{}: RMS per view", s.name);
    let fig = ViewRmsBars {
        title: &title,
        labels: &labels,
        rms_px: &values,
        camera_rms_px: v.stats.rms_px,
        ratio: WORST_VIEW_RATIO,
    };
    picture(dir, &format!("{}_views", s.name), "per-view RMS", &fig)
}

/// View labels without the folders and extension they all share, so that
/// what tells them apart stays (`f003/left_pad.png`, `f004/left_pad.png` ->
/// `f003/left_pad`, `f004/left_pad`: the file names alone would be equal).
pub fn readable_labels(labels: &[String]) -> Vec<String> {
    if labels.is_empty() {
        return Vec::new();
    }
    let parts: Vec<Vec<&str>> = labels.iter().map(|l| l.split('/').collect()).collect();
    let common = (0..)
        .take_while(|&k| {
            parts.iter().all(|p| p.len() > k + 1)
                && parts
                    .iter()
                    .all(|p| parts.first().is_some_and(|f| f[k] == p[k]))
        })
        .count();
    parts
        .iter()
        .map(|p| {
            let rest = p[common.min(p.len().saturating_sub(1))..].join("/");
            match rest.rsplit_once('.') {
                Some((stem, ext)) if !stem.is_empty() && ext.len() <= 4 => stem.to_string(),
                _ => rest,
            }
        })
        .map(|l| if l.is_empty() { "(unnamed)".into() } else { l })
        .collect()
}

/// The status colour of a verdict's kind (the rig picture and the page
/// agree).
pub fn verdict_colour(k: VerdictKind) -> RGBColor {
    match k {
        VerdictKind::Ok => style::GREEN,
        VerdictKind::Warning => style::ORANGE,
        VerdictKind::Unsolved => style::WARN,
        VerdictKind::NoViews => RGBColor(150, 150, 150),
    }
}

/// The rig in 3-D at the rig's home joint angles, every camera where the
/// bundle puts it in its status colour; `None` when nothing can be placed.
pub fn rig_picture(
    dir: &Path,
    input: &ReportInput<'_>,
    sections: &[Section<'_>],
) -> Result<Option<Picture>, ReportError> {
    let rig = input.rig;
    let sc = scene(rig, input.bundle, &rig.home_joints);
    if sc.points().is_empty() {
        return Ok(None);
    }
    let cameras: Vec<RigCamera> = rig
        .cameras
        .iter()
        .map(|rc| RigCamera {
            name: rc.name.clone(),
            colour: sections
                .iter()
                .find(|s| s.name == rc.name)
                .map_or(style::MISSING, |s| verdict_colour(s.verdict.kind())),
            hand: rc.kind == CameraKind::Hand,
        })
        .collect();
    let legend: Vec<(Marker, String)> = VerdictKind::ALL
        .iter()
        .map(|&k| (swatch(verdict_colour(k)), k.word().to_string()))
        .chain([(Marker::Line(crate::plot::BOARD, 2), "board".to_string())])
        .collect();
    let title = format!(
        "{}: the rig at its home pose, cameras where the bundle puts them",
        rig.name
    );
    let fig = RigPicture {
        title: &title,
        scene: &sc,
        cameras: &cameras,
        legend: &legend,
    };
    picture(dir, "rig", "the rig in 3-D", &fig).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_keep_what_tells_them_apart() {
        let l = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            readable_labels(&l(&["caps/f003/left_pad.png", "caps/f004/left_pad.png"])),
            ["f003/left_pad", "f004/left_pad"]
        );
        assert_eq!(readable_labels(&l(&["a.png", "b.png"])), ["a", "b"]);
        assert_eq!(readable_labels(&l(&["", "x"])), ["(unnamed)", "x"]);
        assert!(readable_labels(&[]).is_empty());
    }

    #[test]
    fn one_scale_draws_the_typical_residual_about_40_px() {
        let s = ReportScale::of_norms((1..=100).map(|k| f64::from(k) * 0.001).collect());
        // p95 = 0.095 px: 40 / 0.095 = 421 -> 200 (1-2-5 at or below).
        assert_eq!(s.magnify, 200.0);
        assert_eq!(s.colour_max_px, 0.1);
    }
}
