//! The arm's kinematic error model, chosen by prediction.
//!
//! A rig calibration explains every corner through the arm's kinematics
//! ([`super::kinematic`]). Which errors of the arm it solves is a model
//! choice: a rigid URDF, the URDF with encoder zero offsets, or with link
//! lengths too. More parameters always lower the training residual, so the
//! choice is made on views the fit has not seen, by a cross-validation
//! built so that it cannot flatter:
//!
//! - **Contiguous folds.** The frames are cut, in capture order, into at
//!   most [`SelectOptions::folds`] contiguous blocks of near-equal size (one
//!   frame each when there are no more frames than folds). Neighbouring
//!   frames of a recording are nearly the same view: dealt round-robin they
//!   would sit in training and test at once and hide overfitting.
//! - **Nothing fitted on the held-out views.** Each fold's frames are
//!   predicted by the model fitted to the other frames alone: board poses,
//!   kinematics, `T_tool_cam`, lenses (with `refine_intrinsics` off the
//!   lenses stay at the cameras' own fits to every frame, alike for every
//!   model).
//! - **Enough training views, or not scored.** A camera or target with
//!   fewer than [`MIN_TRAINING_FRAMES`] frames among a fold's training
//!   frames is left out of that fold: its training corners are dropped, its
//!   unknowns held, its held-out corners not scored (repeated until every
//!   camera and target left has enough: a camera whose target is left out
//!   is left out too). Each skip is counted ([`ModelScore::skipped_cameras`],
//!   [`ModelScore::skipped_targets`], [`CameraScore::skipped`]).
//! - **A fresh start.** Each fold's fit starts where the fit to every frame
//!   started (`SolvedRig::start`: the closed-form hand-eye or the nominal
//!   mountings, the cameras' own lenses), never from that fit, which has
//!   seen the held-out frames. (The start is computed from every frame; it
//!   only picks the basin, and every unknown it holds goes unscored.)
//! - **A failed fold counts.** A fold a model fails to solve is a failure
//!   of that model ([`ModelScore::failed_folds`]). The choice considers only
//!   the models with the fewest failed folds: a model with a failed fold
//!   never wins over one without, however well its other folds predict.
//!   Among those, the smallest median held-out RMS wins, a simpler model
//!   within [`SIMPLER_MARGIN`] of it winning.

use std::collections::BTreeSet;

use rayon::prelude::*;

use super::CalibError;
use super::kinematic::{KinObservation, KinState, KinematicProblem};
use super::rig_solve::{RigCalibration, RigData, RigOptions, RigProgress, SolvedRig, solve_rig};
use super::robust::{Fit, robust_fit};
use crate::rig::Rig;

/// The kinematic error models a rig calibration can solve, simplest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KinematicModel {
    /// The URDF as it is.
    #[default]
    Rigid,
    /// The URDF with every joint's encoder zero offset (all but the first
    /// and the last, which world-fixed and tool-fixed poses absorb).
    JointOffsets,
    /// Joint offsets and every link's length error (the translation
    /// between consecutive joints lengthened along itself; all links but
    /// the base's, which world-fixed poses absorb).
    LinkLengths,
}

impl KinematicModel {
    /// Every model, simplest first.
    pub const ALL: [KinematicModel; 3] = [
        KinematicModel::Rigid,
        KinematicModel::JointOffsets,
        KinematicModel::LinkLengths,
    ];

    /// Its name at the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            KinematicModel::Rigid => "rigid",
            KinematicModel::JointOffsets => "joint-offsets",
            KinematicModel::LinkLengths => "link-lengths",
        }
    }

    /// Whether the joint zero offsets are solved.
    pub fn solves_joint_offsets(self) -> bool {
        self != KinematicModel::Rigid
    }

    /// Whether the link-length errors are solved.
    pub fn solves_link_lengths(self) -> bool {
        self == KinematicModel::LinkLengths
    }
}

impl std::str::FromStr for KinematicModel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        KinematicModel::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = KinematicModel::ALL.iter().map(|m| m.name()).collect();
                format!(
                    "unknown kinematic model `{s}` (models: {})",
                    names.join(", ")
                )
            })
    }
}

impl std::fmt::Display for KinematicModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A simpler model is chosen when its median held-out RMS is within this
/// fraction of the best model's.
pub const SIMPLER_MARGIN: f64 = 0.05;

/// Fewest training frames a camera or target needs in a fold to be scored
/// in it. A pose fitted to one or two views is nearly free to bend to them
/// (a hand-eye pose needs two motions, three views, to be determined at
/// all), so its held-out corners would measure that freedom, not the model.
pub const MIN_TRAINING_FRAMES: usize = 3;

/// How the model is chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectOptions {
    /// The models to fit, simplest first. One model: it is used, and
    /// scored when `folds > 0`.
    pub candidates: Vec<KinematicModel>,
    /// Folds of the cross-validation (contiguous blocks of frames in
    /// capture order; with at most this many frames, one frame per fold).
    /// 0: no cross-validation (only with one candidate).
    pub folds: usize,
}

impl Default for SelectOptions {
    fn default() -> Self {
        Self {
            candidates: KinematicModel::ALL.to_vec(),
            folds: 12,
        }
    }
}

/// One camera's held-out prediction under one model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CameraScore {
    /// Camera name.
    pub camera: String,
    /// Folds in which it was predicted.
    pub folds: usize,
    /// Folds with its corners held out in which it was not scored: it (or
    /// its target) had fewer than [`MIN_TRAINING_FRAMES`] training frames.
    pub skipped: usize,
    /// Median over those folds of its held-out RMS, px.
    pub median_px: Option<f64>,
    /// Largest, px.
    pub max_px: Option<f64>,
}

/// One model's fit and its held-out prediction.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelScore {
    /// The model.
    pub model: KinematicModel,
    /// RMS of the fit to every frame, px (`None`: the fit failed).
    pub train_rms_px: Option<f64>,
    /// Median over folds of the fold's held-out RMS (every camera's
    /// corners in its frames), px.
    pub held_out_median_px: Option<f64>,
    /// Largest fold RMS, px.
    pub held_out_max_px: Option<f64>,
    /// Folds scored (at least one held-out corner predicted).
    pub folds: usize,
    /// Folds whose fit failed, each its reason: failures of this model,
    /// which never wins over a model with fewer.
    pub failed_folds: Vec<String>,
    /// Over the folds: cameras with held-out corners left unscored, having
    /// (or their target having) fewer than [`MIN_TRAINING_FRAMES`] training
    /// frames.
    pub skipped_cameras: usize,
    /// Over the folds: targets with held-out corners left unscored, having
    /// fewer than [`MIN_TRAINING_FRAMES`] training frames.
    pub skipped_targets: usize,
    /// Per rig camera.
    pub per_camera: Vec<CameraScore>,
    /// Why the fit to every frame failed, if it did.
    pub error: Option<String>,
}

/// How the model was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Choice {
    /// Fewest failed folds, then smallest median held-out RMS (a simpler
    /// model within the margin wins).
    ByPrediction,
    /// Named by the user.
    Named,
}

/// The table of models and the one chosen.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelSelection {
    /// Every model fitted.
    pub scores: Vec<ModelScore>,
    /// The model the calibration reports.
    pub chosen: KinematicModel,
    /// How it was chosen.
    pub choice: Choice,
    /// Folds of the cross-validation.
    pub folds: usize,
}

/// Calibrates the rig with each candidate model, scores each by held-out
/// prediction and returns the chosen model's calibration with the table.
pub fn calibrate_rig_selecting(
    rig: &Rig,
    data: &RigData,
    opts: &RigOptions,
    select: &SelectOptions,
    progress: std::sync::Arc<dyn Fn(RigProgress) + Send + Sync>,
) -> Result<(RigCalibration, ModelSelection), CalibError> {
    let mut fits: Vec<(RigOptions, Result<SolvedRig, CalibError>)> = Vec::new();
    for &model in &select.candidates {
        let o = RigOptions {
            kinematics: model,
            ..opts.clone()
        };
        let solved = solve_rig(rig, data, &o, &progress);
        fits.push((o, solved));
    }
    let scores: Vec<ModelScore> = fits
        .iter()
        .map(|(o, solved)| score_model(rig, o, solved.as_ref(), select.folds))
        .collect();
    let (chosen, choice) = choose(&scores, select.candidates.len());
    let k = select
        .candidates
        .iter()
        .position(|m| *m == chosen)
        .unwrap_or(0);
    let (o, solved) = fits.swap_remove(k);
    let cal = solved?.summarise(rig, data, &o);
    Ok((
        cal,
        ModelSelection {
            scores,
            chosen,
            choice,
            folds: select.folds,
        },
    ))
}

/// The chosen model: the only candidate; else, among the models with the
/// fewest failed folds (a failed fold counts against its model), the
/// smallest median held-out RMS, a simpler model within [`SIMPLER_MARGIN`]
/// of it winning; with no model scored, the first whose full fit solved.
fn choose(scores: &[ModelScore], candidates: usize) -> (KinematicModel, Choice) {
    if candidates == 1 {
        return (scores[0].model, Choice::Named);
    }
    let eligible = fewest_failures(scores);
    let best = eligible
        .iter()
        .filter_map(|s| s.held_out_median_px)
        .fold(f64::INFINITY, f64::min);
    let chosen = eligible
        .into_iter()
        .find(|s| {
            s.held_out_median_px
                .is_some_and(|m| m <= best * (1.0 + SIMPLER_MARGIN))
        })
        .or_else(|| scores.iter().find(|s| s.train_rms_px.is_some()))
        .unwrap_or(&scores[0]);
    (chosen.model, Choice::ByPrediction)
}

/// The scored models with the fewest failed folds, in their order.
fn fewest_failures(scores: &[ModelScore]) -> Vec<&ModelScore> {
    let scored = || scores.iter().filter(|s| s.held_out_median_px.is_some());
    let fewest = scored().map(|s| s.failed_folds.len()).min();
    scored()
        .filter(|s| Some(s.failed_folds.len()) == fewest)
        .collect()
}

/// One model's score: its training RMS and, with `folds > 0`, its
/// held-out prediction, each fold fitted from the full fit's start.
fn score_model(
    rig: &Rig,
    opts: &RigOptions,
    solved: Result<&SolvedRig, &CalibError>,
    folds: usize,
) -> ModelScore {
    let mut score = ModelScore {
        model: opts.kinematics,
        train_rms_px: None,
        held_out_median_px: None,
        held_out_max_px: None,
        folds: 0,
        failed_folds: Vec::new(),
        skipped_cameras: 0,
        skipped_targets: 0,
        per_camera: Vec::new(),
        error: None,
    };
    let solved = match solved {
        Ok(s) => s,
        Err(e) => {
            score.error = Some(e.to_string());
            return score;
        }
    };
    score.train_rms_px = Some(train_rms(&solved.fit));
    if folds == 0 {
        return score;
    }
    let problem = &solved.fit.problem;
    let results: Vec<Result<FoldResult, String>> = fold_frames(problem, folds)
        .par_iter()
        .map(|frames| held_out_fold(opts, problem, &solved.start, frames))
        .collect();
    fill_scores(rig, &mut score, results);
    score
}

/// RMS of the active observations at the fit, px.
fn train_rms(fit: &Fit<KinematicProblem>) -> f64 {
    let p = &fit.problem;
    let (mut sq, mut n) = (0.0, 0usize);
    for (o, a) in p.observations.iter().zip(&p.active) {
        if let (true, Some(uv)) = (*a, p.predict(&fit.state, o)) {
            sq += (uv - o.pixel).norm_squared();
            n += 1;
        }
    }
    (sq / n.max(1) as f64).sqrt()
}

/// The frames with observations, in capture order, cut into at most
/// `folds` contiguous blocks whose sizes differ by at most one.
fn fold_frames(problem: &KinematicProblem, folds: usize) -> Vec<BTreeSet<usize>> {
    let frames: Vec<usize> = problem
        .observations
        .iter()
        .map(|o| o.frame)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let (n, k) = (frames.len(), folds.min(frames.len()).max(1));
    (0..k)
        .map(|i| frames[i * n / k..(i + 1) * n / k].iter().copied().collect())
        .collect()
}

/// The cameras and targets a fold trains and scores.
#[derive(Debug, Clone, PartialEq)]
struct Admitted {
    cameras: Vec<bool>,
    targets: Vec<bool>,
}

impl Admitted {
    /// Whether `o` is trained on (outside the fold) or scored (inside).
    fn takes(&self, o: &KinObservation) -> bool {
        self.cameras.get(o.camera).copied().unwrap_or(false)
            && self.targets.get(o.board).copied().unwrap_or(false)
    }
}

/// The cameras and targets with at least [`MIN_TRAINING_FRAMES`] training
/// frames (frames outside `held_out`) among the observations of admitted
/// cameras and targets, narrowed until it holds for every one left.
fn admitted(problem: &KinematicProblem, held_out: &BTreeSet<usize>) -> Admitted {
    let mut a = Admitted {
        cameras: vec![true; problem.kinds.len()],
        targets: vec![true; problem.boards.len()],
    };
    loop {
        let mut cams = vec![BTreeSet::new(); a.cameras.len()];
        let mut tgts = vec![BTreeSet::new(); a.targets.len()];
        for o in &problem.observations {
            if !held_out.contains(&o.frame) && a.takes(o) {
                cams[o.camera].insert(o.frame);
                tgts[o.board].insert(o.frame);
            }
        }
        let enough = |f: &BTreeSet<usize>| f.len() >= MIN_TRAINING_FRAMES;
        let next = Admitted {
            cameras: cams.iter().map(enough).collect(),
            targets: tgts.iter().map(enough).collect(),
        };
        if next == a {
            return a;
        }
        a = next;
    }
}

/// One fold's held-out residuals: per camera, squared error sum and count;
/// the cameras and targets with held-out corners it left unscored.
struct FoldResult {
    per_camera: Vec<(f64, usize)>,
    skipped_cameras: Vec<bool>,
    skipped_targets: usize,
}

/// Fits the admitted cameras and targets to the frames outside `frames`,
/// from `start`, and predicts their corners in `frames`. A fit that fails
/// is the fold's failure.
fn held_out_fold(
    opts: &RigOptions,
    full: &KinematicProblem,
    start: &KinState,
    frames: &BTreeSet<usize>,
) -> Result<FoldResult, String> {
    let a = admitted(full, frames);
    if !a.cameras.contains(&true) {
        return Ok(predict_frames(full, start, frames, &a));
    }
    let train = full.restricted(|o| !frames.contains(&o.frame) && a.takes(o));
    let fit =
        robust_fit(train, start.clone(), &opts.camera, "fold", None).map_err(|e| e.to_string())?;
    Ok(predict_frames(full, &fit.state, frames, &a))
}

/// Squared held-out errors per camera over every admitted observation of
/// `frames` (rejected ones too: the fit to every frame must not pick
/// them), and the cameras and targets whose held-out corners were not.
fn predict_frames(
    problem: &KinematicProblem,
    state: &KinState,
    frames: &BTreeSet<usize>,
    a: &Admitted,
) -> FoldResult {
    let mut per_camera = vec![(0.0, 0usize); a.cameras.len()];
    let mut skipped_cameras = vec![false; a.cameras.len()];
    let mut skipped_targets = vec![false; a.targets.len()];
    for o in problem
        .observations
        .iter()
        .filter(|o| frames.contains(&o.frame))
    {
        if !a.takes(o) {
            skipped_cameras[o.camera] |= !a.cameras[o.camera];
            skipped_targets[o.board] |= !a.targets[o.board];
            continue;
        }
        let e2 = problem
            .predict(state, o)
            .map_or(f64::INFINITY, |uv| (uv - o.pixel).norm_squared());
        per_camera[o.camera].0 += e2;
        per_camera[o.camera].1 += 1;
    }
    FoldResult {
        per_camera,
        skipped_cameras,
        skipped_targets: skipped_targets.iter().filter(|s| **s).count(),
    }
}

/// Medians and maxima over the folds, per camera and pooled; failed folds
/// and skips counted.
fn fill_scores(rig: &Rig, score: &mut ModelScore, results: Vec<Result<FoldResult, String>>) {
    let mut pooled = Vec::new();
    let mut cams: Vec<Vec<f64>> = vec![Vec::new(); rig.cameras.len()];
    let mut skips = vec![0usize; rig.cameras.len()];
    for r in results {
        let f = match r {
            Ok(f) => f,
            Err(e) => {
                score.failed_folds.push(e);
                continue;
            }
        };
        let (sq, n) = f
            .per_camera
            .iter()
            .fold((0.0, 0), |(s, m), (a, b)| (s + a, m + b));
        if n > 0 {
            pooled.push((sq / n as f64).sqrt());
        }
        for (c, (sq, n)) in f.per_camera.iter().enumerate().filter(|(_, e)| e.1 > 0) {
            cams[c].push((sq / *n as f64).sqrt());
        }
        for (k, s) in skips.iter_mut().zip(&f.skipped_cameras) {
            *k += usize::from(*s);
        }
        score.skipped_targets += f.skipped_targets;
    }
    score.skipped_cameras = skips.iter().sum();
    score.folds = pooled.len();
    score.held_out_median_px = median(&mut pooled);
    score.held_out_max_px = pooled.iter().copied().reduce(f64::max);
    score.per_camera = per_camera_scores(rig, cams, &skips);
}

/// Each rig camera's median and largest fold RMS, and its skips.
fn per_camera_scores(rig: &Rig, mut cams: Vec<Vec<f64>>, skips: &[usize]) -> Vec<CameraScore> {
    rig.cameras
        .iter()
        .zip(cams.iter_mut())
        .zip(skips)
        .map(|((rc, v), s)| CameraScore {
            camera: rc.name.clone(),
            folds: v.len(),
            skipped: *s,
            max_px: v.iter().copied().reduce(f64::max),
            median_px: median(v),
        })
        .collect()
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

#[cfg(test)]
mod tests;
