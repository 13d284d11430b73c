//! The arm's kinematic error model, chosen by prediction.
//!
//! A rig calibration explains every corner through the arm's kinematics
//! ([`super::kinematic`]). Which errors of the arm it solves is a model
//! choice: a rigid URDF, or the URDF with encoder zero offsets. More
//! parameters always lower the training residual, so the choice is made on
//! views the fit has not seen: the frames are split into folds (one frame
//! each when there are at most [`SelectOptions::folds`] frames: leave one
//! frame out), each fold's frames are predicted by the model fitted to the
//! others (board pose, kinematics, `T_tool_cam`, lens: nothing re-fitted on
//! the held-out view), and the model with the smallest median held-out RMS
//! is chosen; a simpler model within [`SIMPLER_MARGIN`] of the best wins.
//!
//! Each fold's fit starts from the fit to all frames (it converges to the
//! fold's own optimum; starting there only saves iterations). A camera or
//! board left without views in a fold is held and not scored in it.

use std::collections::BTreeSet;

use rayon::prelude::*;

use super::CalibError;
use super::kinematic::{KinState, KinematicProblem};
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

/// How the model is chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectOptions {
    /// The models to fit, simplest first. One model: it is used, and
    /// scored when `folds > 0`.
    pub candidates: Vec<KinematicModel>,
    /// Folds of the cross-validation (frames are dealt round-robin; with
    /// at most this many frames, one frame per fold). 0: no
    /// cross-validation (only with one candidate).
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
    /// Folds scored.
    pub folds: usize,
    /// Folds whose fit failed (with the first reason).
    pub failed_folds: Vec<String>,
    /// Per rig camera.
    pub per_camera: Vec<CameraScore>,
    /// Why the fit to every frame failed, if it did.
    pub error: Option<String>,
}

/// How the model was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Choice {
    /// Smallest median held-out RMS (a simpler model within the margin
    /// wins).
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

/// The chosen model: the only candidate, else the smallest median held-out
/// RMS, a simpler model within [`SIMPLER_MARGIN`] of it winning.
fn choose(scores: &[ModelScore], candidates: usize) -> (KinematicModel, Choice) {
    if candidates == 1 {
        return (scores[0].model, Choice::Named);
    }
    let best = scores
        .iter()
        .filter_map(|s| s.held_out_median_px)
        .fold(f64::INFINITY, f64::min);
    let chosen = scores
        .iter()
        .find(|s| {
            s.held_out_median_px
                .is_some_and(|m| m <= best * (1.0 + SIMPLER_MARGIN))
        })
        .or_else(|| scores.iter().find(|s| s.train_rms_px.is_some()))
        .unwrap_or(&scores[0]);
    (chosen.model, Choice::ByPrediction)
}

/// One model's score: its training RMS and, with `folds > 0`, its
/// held-out prediction.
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
    let groups = fold_frames(&solved.fit.problem, folds);
    let results: Vec<Result<FoldResult, String>> = groups
        .par_iter()
        .map(|frames| held_out_fold(rig, opts, &solved.fit, frames))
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

/// The frames with observations, dealt round-robin into at most `folds`
/// folds.
fn fold_frames(problem: &KinematicProblem, folds: usize) -> Vec<BTreeSet<usize>> {
    let frames: BTreeSet<usize> = problem.observations.iter().map(|o| o.frame).collect();
    let k = folds.min(frames.len()).max(1);
    let mut out = vec![BTreeSet::new(); k];
    for (i, f) in frames.into_iter().enumerate() {
        out[i % k].insert(f);
    }
    out
}

/// One fold's held-out residuals: per camera, squared error sum and count.
struct FoldResult {
    per_camera: Vec<(f64, usize)>,
}

/// Refits without `frames` (from the full fit) and predicts their corners;
/// cameras the fold left without views are not predicted.
fn held_out_fold(
    rig: &Rig,
    opts: &RigOptions,
    full: &Fit<KinematicProblem>,
    frames: &BTreeSet<usize>,
) -> Result<FoldResult, String> {
    let train = full.problem.restricted(|o| !frames.contains(&o.frame));
    let held: Vec<bool> = (0..rig.cameras.len())
        .map(|c| train.unknowns().pose.get(c).copied().unwrap_or(false))
        .collect();
    let fit = robust_fit(train, full.state.clone(), &opts.camera, "fold", None)
        .map_err(|e| e.to_string())?;
    Ok(predict_frames(&full.problem, &fit.state, frames, &held))
}

/// Squared held-out errors per camera over every observation of `frames`
/// (rejected ones too: the fit to every frame must not pick them).
fn predict_frames(
    problem: &KinematicProblem,
    state: &KinState,
    frames: &BTreeSet<usize>,
    predicted: &[bool],
) -> FoldResult {
    let mut per_camera = vec![(0.0, 0usize); predicted.len()];
    for o in &problem.observations {
        if !frames.contains(&o.frame) || !predicted.get(o.camera).copied().unwrap_or(false) {
            continue;
        }
        let e2 = problem
            .predict(state, o)
            .map_or(f64::INFINITY, |uv| (uv - o.pixel).norm_squared());
        per_camera[o.camera].0 += e2;
        per_camera[o.camera].1 += 1;
    }
    FoldResult { per_camera }
}

/// Medians and maxima over folds, per camera and pooled.
fn fill_scores(rig: &Rig, score: &mut ModelScore, results: Vec<Result<FoldResult, String>>) {
    let mut pooled = Vec::new();
    let mut cams: Vec<Vec<f64>> = vec![Vec::new(); rig.cameras.len()];
    for r in results {
        match r {
            Ok(f) => {
                let (sq, n) = f
                    .per_camera
                    .iter()
                    .fold((0.0, 0), |(s, m), (a, b)| (s + a, m + b));
                if n > 0 {
                    pooled.push((sq / n as f64).sqrt());
                }
                for (c, (sq, n)) in f.per_camera.iter().enumerate() {
                    if *n > 0 {
                        cams[c].push((sq / *n as f64).sqrt());
                    }
                }
            }
            Err(e) => score.failed_folds.push(e),
        }
    }
    score.folds = pooled.len();
    score.held_out_median_px = median(&mut pooled);
    score.held_out_max_px = pooled.iter().copied().reduce(f64::max);
    score.per_camera = rig
        .cameras
        .iter()
        .zip(cams.iter_mut())
        .map(|(rc, v)| CameraScore {
            camera: rc.name.clone(),
            folds: v.len(),
            max_px: v.iter().copied().reduce(f64::max),
            median_px: median(v),
        })
        .collect();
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
mod tests {
    use super::*;

    fn score(model: KinematicModel, median: Option<f64>) -> ModelScore {
        ModelScore {
            model,
            train_rms_px: median,
            held_out_median_px: median,
            held_out_max_px: median,
            folds: 3,
            failed_folds: Vec::new(),
            per_camera: Vec::new(),
            error: None,
        }
    }

    #[test]
    fn the_simpler_model_wins_within_the_margin_only() {
        use KinematicModel::*;
        let pick = |a, b| choose(&[score(Rigid, a), score(JointOffsets, b)], 2).0;
        assert_eq!(pick(Some(1.04), Some(1.0)), Rigid);
        assert_eq!(pick(Some(1.06), Some(1.0)), JointOffsets);
        assert_eq!(pick(Some(5.6), Some(1.06)), JointOffsets);
        assert_eq!(pick(None, Some(2.0)), JointOffsets);
        assert_eq!(pick(Some(0.5), Some(2.0)), Rigid);
        assert_eq!(choose(&[score(JointOffsets, None)], 1).0, JointOffsets);
    }

    #[test]
    fn median_of_even_and_odd_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&mut []), None);
    }
}
