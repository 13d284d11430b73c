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

/// Judges one solved camera seen in the set.
pub fn judge(e: &Evidence<'_>) -> CameraVerdict {
    let v = e.validation;
    let mut reasons = Vec::new();
    let rms = v.stats.rms_px;
    if let Some(cal) = e.calibration_rms_px.filter(|c| *c > 0.0)
        && rms > HELD_OUT_RATIO * cal
    {
        reasons.push(format!(
            "RMS {rms:.3} px on this set is {:.1}x the calibration's {cal:.3} px (limit {HELD_OUT_RATIO}x)",
            rms / cal
        ));
    }
    if let Some(w) = v
        .per_view
        .iter()
        .max_by(|a, b| a.rms_px.total_cmp(&b.rms_px))
        && rms > 0.0
        && w.rms_px > WORST_VIEW_RATIO * rms
    {
        reasons.push(format!(
            "view {} at {:.3} px is {:.1}x the camera's RMS (limit {WORST_VIEW_RATIO}x)",
            w.view,
            w.rms_px,
            w.rms_px / rms
        ));
    }
    if let Some(s) = e.noise_sigma_px {
        let limit = OUTLIER_SIGMAS * s;
        let n = v
            .vectors
            .iter()
            .filter(|c| c.residual[0].hypot(c.residual[1]) > limit)
            .count();
        let share = n as f64 / v.vectors.len().max(1) as f64;
        if share > OUTLIER_SHARE {
            reasons.push(format!(
                "{n} corners ({:.1} %) beyond {limit:.3} px, 3.7 sigma of the corner noise (limit {:.0} %)",
                100.0 * share,
                100.0 * OUTLIER_SHARE
            ));
        }
    }
    let lost = v.vectors.iter().filter(|c| !c.projected).count();
    if lost > 0 {
        reasons.push(format!(
            "{lost} corners could not be projected by the bundle"
        ));
    }
    if v.stats.views < MIN_VIEWS {
        reasons.push(format!(
            "only {} views in this set (at least {MIN_VIEWS} to judge the camera)",
            v.stats.views
        ));
    }
    let ring = e.coverage.border_fraction();
    if ring < MIN_BORDER_COVERAGE {
        reasons.push(format!(
            "this set's corners reach {:.0} % of the image's border cells (at least {:.0} %): the model is not checked near the border, where distortion is largest",
            100.0 * ring,
            100.0 * MIN_BORDER_COVERAGE
        ));
    }
    if let Some(f) = e.uncertainty.and_then(|u| u.fraction_over_noise())
        && f > MAX_UNCERTAIN_SHARE
    {
        reasons.push(format!(
            "projection uncertainty above the corner noise over {:.0} % of the image (limit {:.0} %)",
            100.0 * f,
            100.0 * MAX_UNCERTAIN_SHARE
        ));
    }
    if reasons.is_empty() {
        CameraVerdict::Ok
    } else {
        CameraVerdict::Warning(reasons)
    }
}
