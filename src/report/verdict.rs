//! The line at the top of a camera's section: `ok`, `warning` with every
//! reason, `unsolved` (the bundle holds its nominal values), or `no views`
//! (the set has no corner of it). Each reason names the figure that
//! tripped it and the limit.

use crate::plot::CoverageGrid;
use crate::projection_uncertainty::CameraUncertainty;
use crate::validation::CameraValidation;

/// A held-out RMS this many times the calibration's own is a warning:
/// the model predicts new views worse than the corners it was fitted to.
pub const HELD_OUT_RATIO: f64 = 2.0;
/// A view whose RMS is this many times the camera's is a warning.
pub const WORST_VIEW_RATIO: f64 = 3.0;
/// Outliers (beyond [`OUTLIER_SIGMAS`] of the corner noise) on more than
/// this share of the corners are a warning (the noise predicts 0.1 %).
pub const OUTLIER_SHARE: f64 = 0.01;
/// A corner is an outlier beyond this many sigmas of the corner noise:
/// the 99.9 % point of the Rayleigh law, `sqrt(-2 ln 0.001)`.
pub const OUTLIER_SIGMAS: f64 = 3.717;
/// Fewer views than this are a warning.
pub const MIN_VIEWS: usize = 5;
/// The set's corners on less than this share of the image's border ring
/// are a warning: the model is not checked where distortion is largest.
pub const MIN_BORDER_COVERAGE: f64 = 0.5;
/// Projection uncertainty above the corner noise over more than this
/// share of the image is a warning.
pub const MAX_UNCERTAIN_SHARE: f64 = 0.25;

/// A camera's verdict.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraVerdict {
    /// Nothing to say.
    Ok,
    /// Usable, with these reasons to look closer.
    Warning(Vec<String>),
    /// Not solved: the residuals measure the nominal (CAD) values.
    Unsolved(String),
    /// The set has no corner of this camera.
    NoViews,
}

impl CameraVerdict {
    /// The status word (`ok`, `warning`, `unsolved`, `no views`).
    pub fn word(&self) -> &'static str {
        match self {
            CameraVerdict::Ok => "ok",
            CameraVerdict::Warning(_) => "warning",
            CameraVerdict::Unsolved(_) => "unsolved",
            CameraVerdict::NoViews => "no views",
        }
    }
}

/// What a verdict is judged from.
pub struct Evidence<'a> {
    /// The camera's validation on the set.
    pub validation: &'a CameraValidation,
    /// The calibration's own residual RMS, px.
    pub calibration_rms_px: Option<f64>,
    /// The corner noise, px per axis.
    pub noise_sigma_px: Option<f64>,
    /// Where its corners fell.
    pub coverage: &'a CoverageGrid,
    /// Its projection uncertainty map.
    pub uncertainty: Option<&'a CameraUncertainty>,
}

/// Judges one solved camera seen in the set: every check that trips gives
/// its reason.
pub fn judge(e: &Evidence<'_>) -> CameraVerdict {
    let checks: [fn(&Evidence<'_>) -> Option<String>; 7] = [
        held_out_ratio,
        worst_view,
        outliers,
        unprojected,
        few_views,
        border_coverage,
        uncertain_share,
    ];
    let reasons: Vec<String> = checks.iter().filter_map(|check| check(e)).collect();
    if reasons.is_empty() {
        CameraVerdict::Ok
    } else {
        CameraVerdict::Warning(reasons)
    }
}

/// The held-out RMS against the calibration's own.
fn held_out_ratio(e: &Evidence<'_>) -> Option<String> {
    let rms = e.validation.stats.rms_px;
    let cal = e.calibration_rms_px.filter(|c| *c > 0.0)?;
    (rms > HELD_OUT_RATIO * cal).then(|| {
        format!(
            "RMS {rms:.3} px on this set is {:.1}x the calibration's {cal:.3} px (limit {HELD_OUT_RATIO}x)",
            rms / cal
        )
    })
}

/// The worst view against the camera's RMS (the per-view bars).
fn worst_view(e: &Evidence<'_>) -> Option<String> {
    let v = e.validation;
    let rms = v.stats.rms_px;
    let w = v
        .per_view
        .iter()
        .max_by(|a, b| a.rms_px.total_cmp(&b.rms_px))?;
    (rms > 0.0 && w.rms_px > WORST_VIEW_RATIO * rms).then(|| {
        format!(
            "view {} at {:.3} px is {:.1}x the camera's RMS (limit {WORST_VIEW_RATIO}x; per-view bars)",
            w.view,
            w.rms_px,
            w.rms_px / rms
        )
    })
}

/// Projected corners beyond [`OUTLIER_SIGMAS`] of the corner noise (the
/// residual field's crosses); unprojected ones are counted apart.
fn outliers(e: &Evidence<'_>) -> Option<String> {
    let limit = OUTLIER_SIGMAS * e.noise_sigma_px?;
    let projected = e.validation.vectors.iter().filter(|c| c.projected);
    let (n, all) = projected.fold((0, 0), |(n, all), c| {
        let out = c.residual[0].hypot(c.residual[1]) > limit;
        (n + usize::from(out), all + 1)
    });
    let share = n as f64 / all.max(1) as f64;
    (share > OUTLIER_SHARE).then(|| {
        format!(
            "{n} corners ({:.1} %) beyond {limit:.3} px, 3.7 sigma of the corner noise (limit {:.0} %; crosses in the residual field)",
            100.0 * share,
            100.0 * OUTLIER_SHARE
        )
    })
}

/// Corners the bundle cannot project (any is a warning).
fn unprojected(e: &Evidence<'_>) -> Option<String> {
    let lost = e.validation.vectors.iter().filter(|c| !c.projected).count();
    (lost > 0).then(|| {
        format!("{lost} corners could not be projected by the bundle (limit 0; triangles in the residual field)")
    })
}

/// Too few views to judge.
fn few_views(e: &Evidence<'_>) -> Option<String> {
    let views = e.validation.stats.views;
    (views < MIN_VIEWS).then(|| {
        format!("only {views} views in this set (at least {MIN_VIEWS} to judge the camera)")
    })
}

/// The set's corners on the image's border ring (the coverage map).
fn border_coverage(e: &Evidence<'_>) -> Option<String> {
    let ring = e.coverage.border_fraction();
    (ring < MIN_BORDER_COVERAGE).then(|| {
        format!(
            "this set's corners reach {:.0} % of the image's border cells (at least {:.0} %; coverage map): the model is not checked near the border, where distortion is largest",
            100.0 * ring,
            100.0 * MIN_BORDER_COVERAGE
        )
    })
}

/// Projection uncertainty above the calibration's residual RMS (the map).
fn uncertain_share(e: &Evidence<'_>) -> Option<String> {
    let f = e.uncertainty?.fraction_over_noise()?;
    (f > MAX_UNCERTAIN_SHARE).then(|| {
        format!(
            "projection uncertainty above the calibration's residual RMS over {:.0} % of the image (limit {:.0} %; uncertainty map)",
            100.0 * f,
            100.0 * MAX_UNCERTAIN_SHARE
        )
    })
}
