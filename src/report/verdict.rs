//! The line at the top of a camera's section: `ok`, `warning` with every
//! reason, `unsolved` (the bundle holds its nominal values), or `no views`
//! (the set has no corner of it). Each reason names the figure that
//! tripped it and the limit.

use crate::projection_uncertainty::CameraUncertainty;
use crate::validation::{CameraValidation, CoverageGrid};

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
/// Projection uncertainty above the residual RMS over more than this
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

/// Which of the four verdicts a camera has, without its reasons: what
/// code compares and counts (the words are only for display).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VerdictKind {
    /// [`CameraVerdict::Ok`].
    Ok,
    /// [`CameraVerdict::Warning`].
    Warning,
    /// [`CameraVerdict::Unsolved`].
    Unsolved,
    /// [`CameraVerdict::NoViews`].
    NoViews,
}

impl VerdictKind {
    /// Every kind, in the order the report counts them.
    pub const ALL: [VerdictKind; 4] = [
        VerdictKind::Ok,
        VerdictKind::Warning,
        VerdictKind::Unsolved,
        VerdictKind::NoViews,
    ];

    /// The status word (`ok`, `warning`, `unsolved`, `no views`).
    pub fn word(self) -> &'static str {
        match self {
            VerdictKind::Ok => "ok",
            VerdictKind::Warning => "warning",
            VerdictKind::Unsolved => "unsolved",
            VerdictKind::NoViews => "no views",
        }
    }
}

impl CameraVerdict {
    /// Its kind, without the reasons.
    pub fn kind(&self) -> VerdictKind {
        match self {
            CameraVerdict::Ok => VerdictKind::Ok,
            CameraVerdict::Warning(_) => VerdictKind::Warning,
            CameraVerdict::Unsolved(_) => VerdictKind::Unsolved,
            CameraVerdict::NoViews => VerdictKind::NoViews,
        }
    }

    /// The status word of its kind (`ok`, `warning`, `unsolved`,
    /// `no views`), for display.
    pub fn word(&self) -> &'static str {
        self.kind().word()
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
    let f = e.uncertainty?.fraction_over_rms()?;
    (f > MAX_UNCERTAIN_SHARE).then(|| {
        format!(
            "projection uncertainty above the calibration's residual RMS over {:.0} % of the image (limit {:.0} %; uncertainty map)",
            100.0 * f,
            100.0 * MAX_UNCERTAIN_SHARE
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::{CameraStatus, ResidualStats};
    use crate::projection_uncertainty::UncertaintyMap;
    use crate::validation::{CornerVector, ViewValidation};

    const RMS: f64 = 0.1;

    /// A camera that passes every check: 8 views of 100 corners at
    /// `RMS`, held out as well as fitted, the whole image covered, a
    /// projection sigma a tenth of the residual RMS.
    struct Case {
        validation: CameraValidation,
        calibration_rms_px: Option<f64>,
        coverage: CoverageGrid,
        uncertainty: CameraUncertainty,
    }

    impl Case {
        fn good() -> Self {
            let per_view = (0..8)
                .map(|f| ViewValidation {
                    view: format!("v{f}.png"),
                    frame: f,
                    rms_px: RMS,
                    max_px: 2.0 * RMS,
                    points: 100,
                })
                .collect();
            let vectors = (0..800)
                .map(|k| CornerVector {
                    frame: k / 100,
                    pixel: [(k % 100) as f64, 10.0],
                    residual: [RMS, 0.0],
                    projected: true,
                })
                .collect();
            let validation = CameraValidation {
                name: "left_tip".into(),
                stats: ResidualStats {
                    rms_px: RMS,
                    p95_px: RMS,
                    max_px: 2.0 * RMS,
                    points: 800,
                    views: 8,
                },
                per_view,
                worst: Vec::new(),
                closed_loop: None,
                status: CameraStatus::Ok,
                notes: Vec::new(),
                vectors,
                resolution: [320, 200],
            };
            let coverage = CoverageGrid {
                resolution: [320, 200],
                cols: 16,
                rows: 10,
                views: vec![1; 160],
            };
            let map = UncertaintyMap {
                range_m: 0.3,
                step_px: 10.0,
                cols: 10,
                rows: 10,
                resolution: [320, 200],
                sigma_px: vec![0.1 * RMS; 100],
                covariance: vec![None; 100],
                median_px: 0.1 * RMS,
                worst_px: 0.1 * RMS,
                worst_at: [0.0, 0.0],
            };
            let uncertainty = CameraUncertainty {
                camera: "left_tip".into(),
                map,
                residual_rms_px: Some(RMS),
            };
            Case {
                validation,
                calibration_rms_px: Some(RMS),
                coverage,
                uncertainty,
            }
        }

        fn verdict(&self) -> CameraVerdict {
            judge(&Evidence {
                validation: &self.validation,
                calibration_rms_px: self.calibration_rms_px,
                noise_sigma_px: self.calibration_rms_px.map(|r| r / 2f64.sqrt()),
                coverage: &self.coverage,
                uncertainty: Some(&self.uncertainty),
            })
        }

        /// The one reason of a warning verdict.
        fn only_reason(&self) -> String {
            match self.verdict() {
                CameraVerdict::Warning(r) if r.len() == 1 => r[0].clone(),
                v => panic!("expected one reason, got {v:?}"),
            }
        }
    }

    #[test]
    fn a_camera_within_every_limit_is_ok() {
        assert_eq!(Case::good().verdict(), CameraVerdict::Ok);
        assert_eq!(Case::good().verdict().kind(), VerdictKind::Ok);
        assert_eq!(Case::good().verdict().word(), "ok");
    }

    #[test]
    fn each_verdict_has_its_own_kind_and_word() {
        let verdicts = [
            CameraVerdict::Ok,
            CameraVerdict::Warning(vec!["why".into()]),
            CameraVerdict::Unsolved("why".into()),
            CameraVerdict::NoViews,
        ];
        let kinds: Vec<VerdictKind> = verdicts.iter().map(CameraVerdict::kind).collect();
        assert_eq!(kinds, VerdictKind::ALL);
        let words: Vec<&str> = verdicts.iter().map(CameraVerdict::word).collect();
        assert_eq!(words, ["ok", "warning", "unsolved", "no views"]);
    }

    #[test]
    fn a_held_out_rms_beyond_twice_the_calibrations_is_a_warning() {
        let mut c = Case::good();
        c.calibration_rms_px = Some(RMS / (HELD_OUT_RATIO * 0.99));
        assert_eq!(c.verdict(), CameraVerdict::Ok, "just inside the limit");
        c.calibration_rms_px = Some(RMS / (HELD_OUT_RATIO * 1.01));
        let r = c.only_reason();
        assert!(
            r.contains("on this set is 2.0x") && r.contains("limit 2x"),
            "{r}"
        );
    }

    #[test]
    fn a_view_beyond_three_times_the_cameras_rms_is_a_warning() {
        let mut c = Case::good();
        c.validation.per_view[5].rms_px = 2.9 * RMS;
        assert_eq!(c.verdict(), CameraVerdict::Ok);
        c.validation.per_view[5].rms_px = 3.2 * RMS;
        let r = c.only_reason();
        assert!(
            r.contains("view v5.png") && r.contains("per-view bars"),
            "{r}"
        );
    }

    #[test]
    fn more_than_one_percent_outliers_is_a_warning() {
        let mut c = Case::good();
        let limit = OUTLIER_SIGMAS * RMS / 2f64.sqrt();
        for v in &mut c.validation.vectors[..8] {
            v.residual = [1.01 * limit, 0.0];
        }
        assert_eq!(
            c.verdict(),
            CameraVerdict::Ok,
            "8 of 800 is 1 %: not beyond"
        );
        c.validation.vectors[8].residual = [0.0, 1.01 * limit];
        let r = c.only_reason();
        assert!(
            r.contains("9 corners (1.1 %)") && r.contains("residual field"),
            "{r}"
        );
    }

    #[test]
    fn an_unprojected_corner_is_a_warning_and_no_outlier() {
        let mut c = Case::good();
        for v in &mut c.validation.vectors[..20] {
            v.projected = false;
            v.residual = [377.0, 0.0];
        }
        let r = c.only_reason();
        assert!(r.starts_with("20 corners could not be projected"), "{r}");
    }

    #[test]
    fn fewer_than_five_views_is_a_warning() {
        let mut c = Case::good();
        c.validation.stats.views = MIN_VIEWS;
        assert_eq!(c.verdict(), CameraVerdict::Ok);
        c.validation.stats.views = MIN_VIEWS - 1;
        assert_eq!(
            c.only_reason(),
            "only 4 views in this set (at least 5 to judge the camera)"
        );
    }

    #[test]
    fn a_border_ring_under_half_covered_is_a_warning() {
        let mut c = Case::good();
        let ring: Vec<usize> = (0..160)
            .filter(|k| k % 16 == 0 || k / 16 == 0 || k % 16 == 15 || k / 16 == 9)
            .collect();
        for &k in &ring[..ring.len() / 2] {
            c.coverage.views[k] = 0;
        }
        assert_eq!(c.verdict(), CameraVerdict::Ok, "half the ring is enough");
        c.coverage.views[ring[ring.len() / 2]] = 0;
        let r = c.only_reason();
        assert!(
            r.contains("border cells") && r.contains("coverage map"),
            "{r}"
        );
    }

    #[test]
    fn uncertainty_above_the_residual_rms_over_a_quarter_is_a_warning() {
        let mut c = Case::good();
        for s in &mut c.uncertainty.map.sigma_px[..25] {
            *s = 1.5 * RMS;
        }
        assert_eq!(c.verdict(), CameraVerdict::Ok, "25 % is not beyond");
        c.uncertainty.map.sigma_px[25] = 1.5 * RMS;
        let r = c.only_reason();
        assert!(
            r.contains("over 26 %") && r.contains("uncertainty map"),
            "{r}"
        );
    }

    #[test]
    fn every_tripped_check_gives_its_reason() {
        let mut c = Case::good();
        c.validation.stats.views = 2;
        c.validation.vectors[0].projected = false;
        match c.verdict() {
            CameraVerdict::Warning(r) => assert_eq!(r.len(), 2, "{r:?}"),
            v => panic!("{v:?}"),
        }
    }
}
