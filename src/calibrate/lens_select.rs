//! The lens model chosen by held-out prediction (issue 29), as the
//! kinematic model is ([`super::model_select`]): every candidate is fitted
//! on k contiguous folds of the views ([`kfold_held_out`]: each held-out
//! view's board pose solved with the lens held), and the smallest median
//! held-out RMS over the folds wins, a model with fewer parameters winning
//! when it is within [`SIMPLER_WITHIN`] of it. The board's bow is judged
//! the same way ([`choose_board_warp`]): solved only where it predicts the
//! held-out views better.

use super::holdout::residuals_with_fixed_model;
use super::intrinsic::calibrate_camera;
use super::{CalibError, CalibOptions, CameraViews};
use crate::board::BoardSpec;
use crate::camera::LensModel;

/// A simpler model wins when its median held-out RMS is within this
/// fraction of the best one's.
pub const SIMPLER_WITHIN: f64 = 0.01;

/// Default number of folds.
pub const DEFAULT_FOLDS: usize = 5;

/// One fold: the views held out and their RMS.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Fold {
    /// Held-out view indices (a contiguous run).
    pub views: Vec<usize>,
    /// RMS over the held-out corners (px); `None` if the fit on the rest
    /// failed (with why).
    pub rms_px: Option<f64>,
    /// Corners held out.
    pub points: usize,
    /// Why the fit on the other views failed.
    pub error: Option<String>,
}

/// A model's k-fold held-out figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct KFold {
    /// The folds, in view order.
    pub folds: Vec<Fold>,
    /// Median of the folds' RMS (px; failed folds count as infinite).
    pub median_rms_px: f64,
    /// RMS over every held-out corner of the folds that fitted (px).
    pub rms_px: f64,
}

/// Fits `opts.lens` on all views but each of `k` contiguous folds in turn
/// (view `i` is in fold `i * k / n`) and measures the held-out views with
/// the lens held. `k` is clamped to `[2, views]`.
pub fn kfold_held_out(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
    k: usize,
) -> KFold {
    let n = cam.views.len();
    let k = k.clamp(2, n.max(2));
    let mut folds = Vec::with_capacity(k);
    let (mut sq, mut pts) = (0.0, 0usize);
    for f in 0..k {
        let held: Vec<usize> = (0..n).filter(|i| i * k / n.max(1) == f).collect();
        let train = CameraViews {
            name: cam.name.clone(),
            views: (0..n)
                .filter(|i| !held.contains(i))
                .map(|i| cam.views[i].clone())
                .collect(),
        };
        let test: Vec<_> = held.iter().map(|&i| cam.views[i].clone()).collect();
        match calibrate_camera(board, &train, opts) {
            Ok(cal) => {
                let warp = cal.board_warp.map_or([0.0; 2], |w| w.sag_m);
                let per_view = residuals_with_fixed_model(board, &cal.model, &warp, &test);
                let (s, p) = per_view.iter().fold((0.0, 0usize), |(s, p), v| {
                    (s + v.rms_px.powi(2) * v.points as f64, p + v.points)
                });
                sq += s;
                pts += p;
                folds.push(Fold {
                    views: held,
                    rms_px: (p > 0).then(|| (s / p as f64).sqrt()),
                    points: p,
                    error: None,
                });
            }
            Err(e) => folds.push(Fold {
                views: held,
                rms_px: None,
                points: 0,
                error: Some(e.to_string()),
            }),
        }
    }
    let mut r: Vec<f64> = folds
        .iter()
        .map(|f| f.rms_px.unwrap_or(f64::INFINITY))
        .collect();
    r.sort_by(f64::total_cmp);
    let median = if r.is_empty() {
        f64::INFINITY
    } else if r.len() % 2 == 1 {
        r[r.len() / 2]
    } else {
        0.5 * (r[r.len() / 2 - 1] + r[r.len() / 2])
    };
    KFold {
        folds,
        median_rms_px: median,
        rms_px: if pts > 0 {
            (sq / pts as f64).sqrt()
        } else {
            f64::INFINITY
        },
    }
}

/// One candidate's row of the choice.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// The model.
    pub model: &'static str,
    /// Its parameters.
    pub params: usize,
    /// Its k-fold figures.
    pub kfold: KFold,
}

/// The choice and its table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LensChoice {
    /// Every candidate, in the order given.
    pub candidates: Vec<Candidate>,
    /// The chosen model.
    #[serde(skip)]
    pub chosen: LensModel,
    /// Its name.
    pub chosen_name: &'static str,
    /// Why, in words.
    pub why: String,
    /// Folds used.
    pub folds: usize,
}

impl LensChoice {
    /// The choice as the bundle keeps it.
    pub fn record(&self) -> crate::bundle::LensChoiceRecord {
        let finite = |v: f64| v.is_finite().then_some(v);
        crate::bundle::LensChoiceRecord {
            folds: self.folds,
            candidates: self
                .candidates
                .iter()
                .filter_map(|c| {
                    Some(crate::bundle::LensCandidateRecord {
                        model: LensModel::from_name(c.model)?,
                        params: c.params,
                        median_rms_px: finite(c.kfold.median_rms_px),
                        rms_px: finite(c.kfold.rms_px),
                    })
                })
                .collect(),
            chosen: self.chosen,
            why: self.why.clone(),
        }
    }
}

/// Chooses among `candidates` by k-fold held-out prediction.
pub fn choose_lens(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
    candidates: &[LensModel],
    k: usize,
) -> Result<LensChoice, CalibError> {
    let rows: Vec<(LensModel, KFold)> = candidates
        .iter()
        .map(|&m| {
            let o = CalibOptions {
                lens: m,
                initial: opts.initial.filter(|i| i.lens == m),
                prior: opts.prior.filter(|p| p.lens == m),
                ..opts.clone()
            };
            (m, kfold_held_out(board, cam, &o, k))
        })
        .collect();
    let table = |rows: &[(LensModel, KFold)]| -> Vec<Candidate> {
        rows.iter()
            .map(|(m, kf)| Candidate {
                model: m.name(),
                params: m.num_params(),
                kfold: kf.clone(),
            })
            .collect()
    };
    let Some(best) = rows
        .iter()
        .min_by(|a, b| a.1.median_rms_px.total_cmp(&b.1.median_rms_px))
        .filter(|r| r.1.median_rms_px.is_finite())
    else {
        // No fold fitted: the caller's model (else the first candidate) on
        // all views, or its error.
        let first = if candidates.contains(&opts.lens) {
            opts.lens
        } else {
            *candidates.first().unwrap_or(&opts.lens)
        };
        calibrate_camera(
            board,
            cam,
            &CalibOptions {
                lens: first,
                ..opts.clone()
            },
        )?;
        return Ok(LensChoice {
            folds: k,
            candidates: table(&rows),
            chosen: first,
            chosen_name: first.name(),
            why: format!(
                "no fold fitted any model ({} views): {} as given",
                cam.views.len(),
                first.name()
            ),
        });
    };
    let limit = best.1.median_rms_px * (1.0 + SIMPLER_WITHIN);
    let chosen = rows
        .iter()
        .filter(|r| r.1.median_rms_px <= limit)
        .min_by(|a, b| {
            (a.0.num_params(), a.1.median_rms_px)
                .partial_cmp(&(b.0.num_params(), b.1.median_rms_px))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(best);
    let why = if chosen.0 == best.0 {
        format!(
            "{}: the smallest median held-out RMS, {:.4} px",
            chosen.0.name(),
            chosen.1.median_rms_px
        )
    } else {
        format!(
            "{}: {:.4} px, within {:.0} % of {}'s {:.4} px with fewer parameters",
            chosen.0.name(),
            chosen.1.median_rms_px,
            SIMPLER_WITHIN * 100.0,
            best.0.name(),
            best.1.median_rms_px
        )
    };
    Ok(LensChoice {
        folds: rows.first().map_or(0, |r| r.1.folds.len()),
        candidates: table(&rows),
        chosen: chosen.0,
        chosen_name: chosen.0.name(),
        why,
    })
}

/// Whether to solve the board's bow, judged as the lens is: the k-fold
/// held-out figures with the board flat and with its bow solved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct WarpChoice {
    /// The board held flat.
    pub flat: KFold,
    /// The bow solved with the lens and poses (held at the training fit's
    /// value for each held-out view).
    pub warped: KFold,
    /// Whether the bow is solved.
    pub chosen: bool,
    /// Why, in words.
    pub why: String,
}

/// Solves the bow when it lowers the median held-out RMS by more than
/// [`SIMPLER_WITHIN`] (two more parameters must pay for themselves).
pub fn choose_board_warp(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
    k: usize,
) -> WarpChoice {
    let with = |board_warp| CalibOptions {
        board_warp,
        ..opts.clone()
    };
    let flat = kfold_held_out(board, cam, &with(false), k);
    let warped = kfold_held_out(board, cam, &with(true), k);
    let (f, w) = (flat.median_rms_px, warped.median_rms_px);
    let chosen = w.is_finite() && w < f * (1.0 - SIMPLER_WITHIN);
    let why = if !f.is_finite() {
        "board held flat: too few views for a held-out figure to judge its bow by".to_string()
    } else if chosen {
        format!(
            "board bow solved: median held-out {w:.4} px against {f:.4} px flat ({:.1} % lower)",
            100.0 * (1.0 - w / f)
        )
    } else {
        format!(
            "board held flat: with its bow solved the median held-out RMS is {w:.4} px against {f:.4} px (not {:.0} % lower)",
            100.0 * SIMPLER_WITHIN
        )
    };
    WarpChoice {
        flat,
        warped,
        chosen,
        why,
    }
}
