//! The study: what each calibration buys.
//!
//! The same throws (one seed for every row) are caught with the controller
//! running on bundles composed from three sources, the external stereo pair
//! from one and the hand cameras from another ([`compose_bundle`]): the
//! world's truth (the best any calibration could do), the calibrated bundle,
//! and the rig's CAD values. Crossed with servoing on and off, a choice of
//! hand cameras and more hand-frame loss, that is [`StudyRow::table`]; the
//! four rows that tell the story are [`story_rows`].
//!
//! The stereo pair decides the plan (the Kalman filter's estimate of the
//! ball, paper sec. 4.1); the hand cameras decide the correction (the
//! servo's image Jacobians with the bundle's `T_tool_cam`, eq. 1-14). A
//! hand-camera calibration error shows only with the servo on.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{SimError, SimOptions, Spread2, Spread3, run_trials};
use crate::bundle::Bundle;
use crate::rig::{CameraKind, Rig};

/// Where a part of the controller's bundle comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The world's true calibration.
    Truth,
    /// The calibrated bundle.
    Calibrated,
    /// The rig's CAD values ([`Bundle::nominal`]).
    Cad,
}

impl Source {
    /// Every source, best first.
    pub const ALL: [Source; 3] = [Source::Truth, Source::Calibrated, Source::Cad];

    /// The JSON name (`truth`, `calibrated`, `cad`).
    pub fn name(self) -> &'static str {
        match self {
            Source::Truth => "truth",
            Source::Calibrated => "calibrated",
            Source::Cad => "cad",
        }
    }

    /// A short name for plot labels (`truth`, `cal`, `cad`).
    pub fn short(self) -> &'static str {
        match self {
            Source::Calibrated => "cal",
            s => s.name(),
        }
    }
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which hand cameras the servo uses, by the rig's names: fingertips
/// `*_tip`, finger pads `*_pad`, the palm `palm_*`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraSet {
    /// Every hand camera of the bundle.
    All,
    /// `*_tip`.
    Fingertips,
    /// `*_pad`.
    Pads,
    /// `palm_*`.
    Palm,
}

impl CameraSet {
    /// The JSON name (`all`, `fingertips`, `pads`, `palm`).
    pub fn name(self) -> &'static str {
        match self {
            CameraSet::All => "all",
            CameraSet::Fingertips => "fingertips",
            CameraSet::Pads => "pads",
            CameraSet::Palm => "palm",
        }
    }

    fn contains(self, camera: &str) -> bool {
        match self {
            CameraSet::All => true,
            CameraSet::Fingertips => camera.ends_with("_tip"),
            CameraSet::Pads => camera.ends_with("_pad"),
            CameraSet::Palm => camera.starts_with("palm_"),
        }
    }

    /// The controller's `hand_cameras` for the set: `None` for all, else
    /// the rig's hand cameras of the set (an error naming the rig and the
    /// set when it has none).
    pub fn select(self, rig: &Rig) -> Result<Option<Vec<String>>, SimError> {
        if self == CameraSet::All {
            return Ok(None);
        }
        let names: Vec<String> = rig
            .cameras_of(CameraKind::Hand)
            .filter(|c| self.contains(&c.name))
            .map(|c| c.name.clone())
            .collect();
        if names.is_empty() {
            return Err(SimError::Options(format!(
                "camera set `{}`: rig {} has no such hand camera",
                self.name(),
                rig.name
            )));
        }
        Ok(Some(names))
    }
}

impl std::fmt::Display for CameraSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One condition of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    /// Where the external (stereo) cameras come from.
    pub stereo: Source,
    /// Where the hand cameras (and the joint offsets) come from.
    pub hand: Source,
    /// Visual servoing on.
    pub servo: bool,
    /// The hand cameras the servo uses.
    pub cameras: CameraSet,
    /// Fraction of hand-camera frames lost.
    pub frame_loss: f64,
}

impl StudyRow {
    /// The hand-frame loss of the scenarios' world (5 %).
    pub fn default_frame_loss() -> f64 {
        super::world::WorldSpec::default().hand.drop
    }

    /// A row with every camera and the default frame loss.
    pub fn new(stereo: Source, hand: Source, servo: bool) -> StudyRow {
        StudyRow {
            stereo,
            hand,
            servo,
            cameras: CameraSet::All,
            frame_loss: Self::default_frame_loss(),
        }
    }

    /// The study's 22 rows with the scenarios' frame loss (see
    /// [`StudyRow::table_with_loss`]).
    pub fn table() -> Vec<StudyRow> {
        Self::table_with_loss(Self::default_frame_loss())
    }

    /// The study's 22 rows: stereo x hand source x servo on/off with every
    /// hand camera and hand-frame loss `loss` (18), everything calibrated
    /// with the servo on the fingertips, pads or palm only (3), and
    /// everything calibrated with 30 % of the hand frames lost (1).
    pub fn table_with_loss(loss: f64) -> Vec<StudyRow> {
        let mut rows = Vec::with_capacity(22);
        for stereo in Source::ALL {
            for hand in Source::ALL {
                for servo in [true, false] {
                    rows.push(StudyRow {
                        frame_loss: loss,
                        ..StudyRow::new(stereo, hand, servo)
                    });
                }
            }
        }
        let cal = StudyRow {
            frame_loss: loss,
            ..StudyRow::new(Source::Calibrated, Source::Calibrated, true)
        };
        for cameras in [CameraSet::Fingertips, CameraSet::Pads, CameraSet::Palm] {
            rows.push(StudyRow { cameras, ..cal });
        }
        rows.push(StudyRow {
            frame_loss: 0.3,
            ..cal
        });
        rows
    }

    /// A short label, e.g. `S:cal H:cad servo`, `S:cal H:cal servo pads`,
    /// `S:cal H:cal servo loss 30%`.
    pub fn label(&self) -> String {
        let mut s = format!(
            "S:{} H:{} {}",
            self.stereo.short(),
            self.hand.short(),
            if self.servo { "servo" } else { "no servo" }
        );
        if self.cameras != CameraSet::All {
            s.push(' ');
            s.push_str(self.cameras.name());
        }
        if (self.frame_loss - Self::default_frame_loss()).abs() > 1e-12 {
            s.push_str(&format!(" loss {:.0}%", self.frame_loss * 100.0));
        }
        s
    }
}

/// What each of [`story_rows`] is, in its order.
pub const STORY_NAMES: [&str; 4] = [
    "everything calibrated + servo",
    "hand cameras at CAD + servo",
    "everything calibrated, no servo",
    "everything CAD + servo",
];

/// The four rows that tell the story: everything calibrated (servo on);
/// the hand cameras at their CAD values (stereo calibrated, servo on); no
/// servo (everything calibrated); everything CAD (servo on).
pub fn story_rows() -> [StudyRow; 4] {
    use Source::{Cad, Calibrated};
    [
        StudyRow::new(Calibrated, Calibrated, true),
        StudyRow::new(Calibrated, Cad, true),
        StudyRow::new(Calibrated, Calibrated, false),
        StudyRow::new(Cad, Cad, true),
    ]
}

/// One row's outcome (serialised flat: the row's fields, then the figures
/// of its [`super::CatchReport`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyResult {
    /// The condition.
    #[serde(flatten)]
    pub row: StudyRow,
    /// Fraction caught.
    pub success_rate: f64,
    /// Ball centre to palm centre when the ball reaches the palm (mm).
    pub catch_error_mm: Spread3,
    /// The filter's estimate minus the truth at the catch (mm).
    pub estimate_error_mm: Spread3,
    /// The servo's displacement of the hand at the catch (mm).
    pub correction_mm: Spread2,
    /// |arrival at the palm - planned catch time| (ms).
    pub arrival_error_ms: Spread3,
}

/// The study's outcome (`tagan catch --study --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyReport {
    /// Throws per row.
    pub trials: usize,
    /// The seed of every row (the same throws).
    pub seed: u64,
    /// One result per row, in row order.
    pub rows: Vec<StudyResult>,
}

/// The controller's bundle of a study row: the external cameras from
/// `stereo`, the hand cameras and the joint offsets from `hand` (`Cad` is
/// [`Bundle::nominal`]), the stereo pairs recomputed. Cameras are copied
/// whole (lens, pose, status, residuals).
pub fn compose_bundle(
    rig: &Rig,
    truth: &Bundle,
    calibrated: &Bundle,
    stereo: Source,
    hand: Source,
) -> Bundle {
    let cad = Bundle::nominal(rig);
    let pick = |s: Source| match s {
        Source::Truth => truth,
        Source::Calibrated => calibrated,
        Source::Cad => &cad,
    };
    let (ext, hand_src) = (pick(stereo), pick(hand));
    let mut out = hand_src.clone();
    for c in &mut out.cameras {
        let external = rig
            .camera(&c.name)
            .is_some_and(|rc| rc.kind == CameraKind::External);
        if external && let Some(e) = ext.camera(&c.name) {
            *c = e.clone();
        }
    }
    out.refresh_stereo(rig);
    out.provenance.notes = Some(format!("study: stereo pair {stereo}, hand cameras {hand}"));
    out
}

/// Runs every row of [`StudyRow::table_with_loss`] (the loss of `base`)
/// with `base`'s throws, seed and scenario; see [`run_rows`].
pub fn run_study(
    rig: &Rig,
    truth: &Bundle,
    calibrated: &Bundle,
    base: &SimOptions,
) -> Result<StudyReport, SimError> {
    let rows = StudyRow::table_with_loss(base.world.hand.drop);
    run_rows(rig, truth, calibrated, base, &rows, &mut |_, _| {})
}

/// Runs `rows`, each with `base` but the row's servo, hand cameras and
/// hand-frame loss, all with `base.seed` (the same throws);
/// `progress(done, total)` is called before each row.
pub fn run_rows(
    rig: &Rig,
    truth: &Bundle,
    calibrated: &Bundle,
    base: &SimOptions,
    rows: &[StudyRow],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<StudyReport, SimError> {
    let mut out = Vec::with_capacity(rows.len());
    for (k, row) in rows.iter().enumerate() {
        progress(k, rows.len());
        let bundle = compose_bundle(rig, truth, calibrated, row.stereo, row.hand);
        let mut opts = base.clone();
        opts.controller.servo = row.servo;
        opts.controller.hand_cameras = row.cameras.select(rig)?;
        opts.world.hand.drop = row.frame_loss;
        let r = run_trials(rig, truth, &bundle, &opts)?;
        out.push(StudyResult {
            row: *row,
            success_rate: r.success_rate,
            catch_error_mm: r.catch_error_mm,
            estimate_error_mm: r.estimate_error_mm,
            correction_mm: r.correction_mm,
            arrival_error_ms: r.arrival_error_ms,
        });
    }
    Ok(StudyReport {
        trials: base.trials,
        seed: base.seed,
        rows: out,
    })
}

/// Writes the study's bar chart to `path` (PNG, written atomically): per
/// row, the success rate (left panel) and the catch error median (right).
pub fn write_study_plot(report: &StudyReport, path: &Path) -> Result<PathBuf, SimError> {
    let labels: Vec<String> = report.rows.iter().map(|r| r.row.label()).collect();
    let success: Vec<Option<f64>> = report
        .rows
        .iter()
        .map(|r| Some(r.success_rate * 100.0))
        .collect();
    let error: Vec<Option<f64>> = report
        .rows
        .iter()
        .map(|r| r.catch_error_mm.median)
        .collect();
    let title = format!(
        "What each calibration buys ({} throws per row, seed {}; S = stereo pair, H = hand cameras)",
        report.trials, report.seed
    );
    let panels = [
        crate::plot::HBarPanel {
            title: "success rate",
            unit: "%",
            values: &success,
            max: Some(100.0),
            threshold: None,
        },
        crate::plot::HBarPanel {
            title: "catch error median",
            unit: "mm",
            values: &error,
            max: None,
            threshold: None,
        },
    ];
    let bars = crate::plot::HBars {
        title: &title,
        labels: &labels,
        panels: &panels,
    };
    crate::plot::write_figure(path, &bars).map_err(|e| SimError::Plot(e.to_string()))?;
    Ok(path.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Scenario;

    fn rig() -> Rig {
        let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/rigs/chiba-mvhand"));
        match Rig::load(path) {
            Ok(r) => r,
            Err(e) => panic!("the default rig is missing or broken: {e}"),
        }
    }

    #[test]
    fn composed_bundles_take_each_camera_from_its_source() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 3);
        let calibrated = crate::synth::perturbed_truth(&rig, 4);
        let cad = Bundle::nominal(&rig);
        let of = |s: Source| match s {
            Source::Truth => &truth,
            Source::Calibrated => &calibrated,
            Source::Cad => &cad,
        };
        for stereo in Source::ALL {
            for hand in Source::ALL {
                let b = compose_bundle(&rig, &truth, &calibrated, stereo, hand);
                assert_eq!(b.cameras.len(), rig.cameras.len());
                for (c, rc) in b.cameras.iter().zip(&rig.cameras) {
                    let from = if rc.kind == CameraKind::External {
                        stereo
                    } else {
                        hand
                    };
                    assert_eq!(Some(c), of(from).camera(&rc.name), "{stereo} {hand}");
                }
                assert_eq!(b.joint_offsets, of(hand).joint_offsets);
                // The stereo pair is the stereo source's.
                let mut want = of(stereo).clone();
                want.refresh_stereo(&rig);
                assert_eq!(b.stereo, want.stereo);
                assert!(!b.stereo.is_empty());
            }
        }
        // The sources differ, so a wrong pick would have shown.
        assert_ne!(truth.cameras[0], calibrated.cameras[0]);
        assert_ne!(truth.cameras[0], cad.cameras[0]);
    }

    #[test]
    fn the_table_has_22_distinct_rows_and_the_story_is_in_it() {
        let t = StudyRow::table();
        assert_eq!(t.len(), 22);
        let labels: std::collections::BTreeSet<String> = t.iter().map(|r| r.label()).collect();
        assert_eq!(labels.len(), 22, "{labels:?}");
        for r in story_rows() {
            assert!(t.contains(&r), "{r:?}");
        }
        // The names say what the rows are.
        let [all, hand_cad, no_servo, cad] = story_rows();
        assert!(STORY_NAMES[0].contains("calibrated") && all.servo && all.hand == all.stereo);
        assert!(STORY_NAMES[1].contains("hand") && hand_cad.hand == Source::Cad);
        assert_eq!(hand_cad.stereo, Source::Calibrated);
        assert!(STORY_NAMES[2].contains("no servo") && !no_servo.servo);
        assert!(
            STORY_NAMES[3].contains("CAD") && cad.stereo == Source::Cad && cad.hand == Source::Cad
        );
        assert_eq!(t.iter().filter(|r| r.cameras == CameraSet::All).count(), 19);
        assert_eq!(t.iter().filter(|r| r.frame_loss == 0.3).count(), 1);
        assert!(labels.contains("S:cal H:cad servo"));
        assert!(labels.contains("S:cal H:cal servo loss 30%"));
    }

    #[test]
    fn camera_sets_follow_the_rig_names_and_an_empty_set_is_an_error() {
        let rig = rig();
        let tips = CameraSet::Fingertips.select(&rig).unwrap().unwrap();
        assert_eq!(tips, ["thumb_tip", "left_tip", "right_tip"]);
        let palm = CameraSet::Palm.select(&rig).unwrap().unwrap();
        assert_eq!(palm, ["palm_left", "palm_right"]);
        assert_eq!(CameraSet::All.select(&rig).unwrap(), None);
        let panda = Rig::load(&crate::testdata::rig_dir("franka-panda")).unwrap();
        let e = CameraSet::Pads.select(&panda).unwrap_err().to_string();
        assert!(e.contains("pads") && e.contains(&panda.name), "{e}");
    }

    #[test]
    fn study_json_has_exactly_the_documented_keys() {
        let rig = rig();
        let truth = crate::synth::perturbed_truth(&rig, 2);
        let calibrated = crate::synth::perturbed_truth(&rig, 5);
        let base = SimOptions {
            trials: 3,
            seed: 11,
            ..SimOptions::scenario(Scenario::Easy)
        };
        let rep = run_study(&rig, &truth, &calibrated, &base).unwrap();
        assert_eq!(rep.rows.len(), 22);
        let v = serde_json::to_value(&rep).unwrap();
        let keys = |v: &serde_json::Value| {
            let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
            k.sort();
            k
        };
        assert_eq!(keys(&v), ["rows", "seed", "trials"]);
        let rows = v["rows"].as_array().unwrap();
        for r in rows {
            assert_eq!(
                keys(r),
                [
                    "arrival_error_ms",
                    "cameras",
                    "catch_error_mm",
                    "correction_mm",
                    "estimate_error_mm",
                    "frame_loss",
                    "hand",
                    "servo",
                    "stereo",
                    "success_rate"
                ]
            );
            assert_eq!(keys(&r["catch_error_mm"]), ["max", "median", "p95"]);
        }
        assert_eq!(rows[21]["frame_loss"], 0.3);
        assert_eq!(rows[21]["stereo"], "calibrated");
        assert_eq!(rows[4]["hand"], "cad");
        assert_eq!(rows[18]["cameras"], "fingertips");
        // No servo, no correction; the same seed, the same throws: a row
        // with the truth everywhere sees what run_trials sees.
        assert_eq!(rows[1]["servo"], false);
        assert!(rows[1]["correction_mm"]["median"].is_null());
        let mut o = base.clone();
        o.controller.servo = true;
        let direct = run_trials(&rig, &truth, &truth, &o).unwrap();
        assert_eq!(rep.rows[0].catch_error_mm, direct.catch_error_mm);

        let path = std::env::temp_dir().join(format!("tagan-study-{}.png", std::process::id()));
        let written = write_study_plot(&rep, &path).unwrap();
        let img = image::open(&written).unwrap().to_rgb8();
        let dark = img.pixels().filter(|p| p.0.iter().all(|c| *c < 80)).count();
        let blue = img.pixels().filter(|p| p.0 == [60, 120, 200]).count();
        assert!(dark > 500 && blue > 500, "dark {dark}, bar {blue} pixels");
        let _ = std::fs::remove_file(&path);
    }
}
