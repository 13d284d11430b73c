//! The one robust two-pass fit every calibration problem uses (one camera,
//! a stereo pair, the whole rig): a robust Levenberg-Marquardt pass,
//! rejection of corners far beyond the robust residual spread and of views
//! left with too few corners, then a plain least-squares pass whose normal
//! equations give the covariance of the globals.

use std::collections::BTreeMap;

use nalgebra::DMatrix;

use super::{CalibError, CalibOptions};
use crate::calibrate::solver::{
    BlockProblem, IterationObserver, LmOptions, Loss, normal_equations, solve_observed,
};

/// A problem whose residuals are observed corners that can be rejected.
pub trait RobustProblem: BlockProblem {
    /// Number of observations (active or not).
    fn num_observations(&self) -> usize;
    /// Residual norm of observation `i` at `state`, px (infinite when it
    /// does not project).
    fn residual_norm(&self, state: &Self::State, i: usize) -> f64;
    /// Whether observation `i` is in the cost.
    fn is_active(&self, i: usize) -> bool;
    /// Takes observation `i` out of the cost.
    fn deactivate(&mut self, i: usize);
    /// The group whose median residual sets observation `i`'s rejection
    /// threshold.
    fn threshold_group(&self, i: usize) -> usize;
    /// The view observation `i` belongs to: a view left with fewer than
    /// [`CalibOptions::min_corners`] inliers is dropped whole.
    fn view_of(&self, i: usize) -> (usize, usize);
}

/// The outcome of [`robust_fit`].
pub struct Fit<P: BlockProblem> {
    /// The problem, with the rejected observations inactive.
    pub problem: P,
    /// The solution of the final (plain) pass.
    pub state: P::State,
    /// Covariance of the globals at the solution.
    pub covariance: DMatrix<f64>,
    /// Rejected observations: index and residual norm (px) when rejected.
    pub rejected: Vec<(usize, f64)>,
    /// Iterations of both passes.
    pub iterations: u64,
    /// Final cost.
    pub final_cost: f64,
    /// Cost per accepted step of the robust pass.
    pub robust_history: Vec<f64>,
    /// Cost per accepted step of the final pass.
    pub cost_history: Vec<f64>,
}

/// Makes the iteration observer of pass `1` (robust) or `2` (plain).
pub type PassObserver<'a> = &'a dyn Fn(u8) -> IterationObserver;

/// Robust pass, outlier rejection, then a plain least-squares pass whose
/// normal equations give the covariance. `who` names the camera(s) in
/// errors; `observer` (if any) sees every iteration of both passes.
pub fn robust_fit<P: RobustProblem>(
    problem: P,
    state: P::State,
    opts: &CalibOptions,
    who: &str,
    observer: Option<PassObserver<'_>>,
) -> Result<Fit<P>, CalibError> {
    let err = |source| CalibError::Solver {
        camera: who.to_string(),
        source,
    };
    let lm = LmOptions {
        max_iterations: opts.max_iterations,
        loss: opts.loss,
        ..LmOptions::default()
    };
    let (first, mut problem) =
        solve_observed(problem, state, &lm, observer.map(|o| o(1))).map_err(err)?;
    let rejected = reject_outliers(&mut problem, &first.state, opts);
    let plain = LmOptions {
        loss: Loss::Squared,
        ..lm
    };
    let (second, problem) =
        solve_observed(problem, first.state, &plain, observer.map(|o| o(2))).map_err(err)?;
    let ne = normal_equations(&problem, &second.state, Loss::Squared).map_err(err)?;
    let covariance = ne.global_covariance().map_err(err)?;
    Ok(Fit {
        problem,
        state: second.state,
        covariance,
        rejected,
        iterations: first.iterations + second.iterations,
        final_cost: second.final_cost,
        robust_history: first.cost_history,
        cost_history: second.cost_history,
    })
}

/// Deactivates the corners beyond [`CalibOptions::outlier_sigma`] robust
/// standard deviations of their threshold group, then every corner of a
/// view left with fewer than [`CalibOptions::min_corners`] inliers (it can
/// no longer fix its pose). Returns the rejected corners with their norms.
fn reject_outliers<P: RobustProblem>(
    problem: &mut P,
    state: &P::State,
    opts: &CalibOptions,
) -> Vec<(usize, f64)> {
    let n = problem.num_observations();
    let norms: Vec<f64> = (0..n).map(|i| problem.residual_norm(state, i)).collect();
    let mut groups: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for (i, v) in norms.iter().enumerate() {
        groups
            .entry(problem.threshold_group(i))
            .or_default()
            .push(*v);
    }
    let thresholds: BTreeMap<usize, f64> = groups
        .into_iter()
        .map(|(g, v)| (g, threshold(v, opts.outlier_sigma)))
        .collect();
    let mut rejected = Vec::new();
    for (i, v) in norms.iter().enumerate() {
        if *v > thresholds[&problem.threshold_group(i)] {
            problem.deactivate(i);
            rejected.push((i, *v));
        }
    }
    let mut inliers: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for i in 0..n {
        *inliers.entry(problem.view_of(i)).or_default() += usize::from(problem.is_active(i));
    }
    for (i, v) in norms.iter().enumerate() {
        if problem.is_active(i) && inliers[&problem.view_of(i)] < opts.min_corners {
            problem.deactivate(i);
            rejected.push((i, *v));
        }
    }
    rejected
}

/// `outlier_sigma` robust per-axis sigmas, from the median residual norm
/// (Rayleigh: median = sigma sqrt(2 ln 2)); never below 0.5 px, so that a
/// near-perfect fit does not lose corners to numerical noise.
fn threshold(mut norms: Vec<f64>, outlier_sigma: f64) -> f64 {
    norms.sort_by(f64::total_cmp);
    let median = norms.get(norms.len() / 2).copied().unwrap_or(0.0);
    let sigma = median / (2.0 * std::f64::consts::LN_2).sqrt();
    (outlier_sigma * sigma).max(0.5)
}
