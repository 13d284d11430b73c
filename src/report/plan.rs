//! The report's first stage: a section per rig camera, in rig order, with
//! what it is judged from and its verdict.

use crate::bundle::BundleCamera;
use crate::projection_uncertainty::CameraUncertainty;
use crate::validation::{CameraValidation, CoverageGrid};

use super::ReportInput;
use super::verdict::{CameraVerdict, Evidence, judge};

/// One camera's section.
pub struct Section<'a> {
    /// Camera name.
    pub name: &'a str,
    /// Its validation (`None`: no corner of it in the set).
    pub validation: Option<&'a CameraValidation>,
    /// Its bundle entry.
    pub bundle: Option<&'a BundleCamera>,
    /// The corner noise, px per axis: the calibration's RMS / sqrt 2.
    pub noise_sigma_px: Option<f64>,
    /// Where its corners fell in the set.
    pub coverage: Option<CoverageGrid>,
    /// Its projection uncertainty map.
    pub uncertainty: Option<&'a CameraUncertainty>,
    /// The verdict.
    pub verdict: CameraVerdict,
}

impl Section<'_> {
    /// Whether its residuals are those of a calibration (seen and solved).
    pub fn solved_and_seen(&self) -> bool {
        matches!(self.verdict, CameraVerdict::Ok | CameraVerdict::Warning(_))
    }
}

/// The sections of every rig camera.
pub fn plan<'a>(input: &ReportInput<'a>) -> Vec<Section<'a>> {
    input
        .rig
        .cameras
        .iter()
        .map(|rc| {
            let name = rc.name.as_str();
            let validation = input.validation.cameras.iter().find(|c| c.name == name);
            let bundle = input.bundle.cameras.iter().find(|b| b.name == name);
            let calibration_rms_px = bundle.and_then(|b| b.residuals.as_ref()).map(|r| r.rms_px);
            let noise_sigma_px = calibration_rms_px
                .filter(|r| {
                    *r > 0.0 && bundle.is_some_and(|b| b.status == crate::bundle::CameraStatus::Ok)
                })
                .map(|r| r / std::f64::consts::SQRT_2);
            let uncertainty = input.maps.iter().find(|m| m.camera == name);
            let coverage = validation.map(CameraValidation::coverage);
            let verdict = match (unsolved(bundle, validation), validation, &coverage) {
                (Some(why), _, _) => CameraVerdict::Unsolved(why),
                (None, Some(v), Some(cov)) => judge(&Evidence {
                    validation: v,
                    calibration_rms_px,
                    noise_sigma_px,
                    coverage: cov,
                    uncertainty,
                }),
                _ => CameraVerdict::NoViews,
            };
            Section {
                name,
                validation,
                bundle,
                noise_sigma_px,
                coverage,
                uncertainty,
                verdict,
            }
        })
        .collect()
}

/// Why a camera is unsolved, by its bundle entry (the validation's status
/// is a copy of it, read only without an entry); `None`: solved.
fn unsolved(
    bundle: Option<&BundleCamera>,
    validation: Option<&CameraValidation>,
) -> Option<String> {
    let (status, notes) = match (bundle, validation) {
        (Some(b), _) => (&b.status, &b.notes),
        (None, Some(v)) => (&v.status, &v.notes),
        (None, None) => return None,
    };
    (*status == crate::bundle::CameraStatus::Unsolved).then(|| {
        if notes.is_empty() {
            "no reason recorded".to_string()
        } else {
            notes.join("; ")
        }
    })
}
