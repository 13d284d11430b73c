//! The robust two-pass fit: a robust Levenberg-Marquardt pass, outlier
//! rejection, then a plain least-squares pass whose normal equations give
//! the covariance.

use std::collections::BTreeMap;

use nalgebra::DMatrix;

use super::problem::{RigProblem, RigState};
use super::{CalibError, CalibOptions};
use crate::calibrate::solver::{LmOptions, Loss, normal_equations, solve};

/// The outcome of [`robust_fit`].
pub(super) struct Fit {
    pub(super) problem: RigProblem,
    pub(super) state: RigState,
    pub(super) covariance: DMatrix<f64>,
    pub(super) rejected: Vec<(usize, f64)>,
    pub(super) iterations: u64,
    pub(super) final_cost: f64,
    pub(super) cost_history: Vec<f64>,
}

/// Robust pass, outlier rejection, then a plain least-squares pass whose
/// normal equations give the covariance.
pub(super) fn robust_fit(
    problem: RigProblem,
    state: RigState,
    opts: &CalibOptions,
    who: &str,
) -> Result<Fit, CalibError> {
    let err = |source| CalibError::Solver {
        camera: who.to_string(),
        source,
    };
    let lm = LmOptions {
        max_iterations: opts.max_iterations,
        loss: opts.loss,
        ..LmOptions::default()
    };
    let (first, mut problem) = solve(problem, state, &lm).map_err(err)?;
    let mut iterations = first.iterations;
    // Robust per-axis sigma from the median residual norm (Rayleigh:
    // median = sigma sqrt(2 ln 2)).
    let norms: Vec<f64> = problem
        .observations
        .iter()
        .map(|o| {
            problem
                .predict(&first.state, o)
                .map_or(f64::INFINITY, |p| (p - o.pixel).norm())
        })
        .collect();
    let mut sorted = norms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let sigma = median / (2.0 * std::f64::consts::LN_2).sqrt();
    // Never reject below 0.5 px: a near-perfect fit must not lose corners
    // to numerical noise.
    let threshold = (opts.outlier_sigma * sigma).max(0.5);
    let mut rejected = Vec::new();
    for (i, n) in norms.iter().enumerate() {
        if *n > threshold {
            problem.active[i] = false;
            rejected.push((i, *n));
        }
    }
    // A view left with too few inliers to fix its pose is dropped whole
    // (its remaining corners are rejected too, and reported).
    let mut inliers: BTreeMap<usize, usize> = BTreeMap::new();
    for (o, a) in problem.observations.iter().zip(&problem.active) {
        *inliers.entry(o.frame).or_default() += usize::from(*a);
    }
    for (i, (o, active)) in problem
        .observations
        .iter()
        .zip(problem.active.iter_mut())
        .enumerate()
    {
        if *active && inliers.get(&o.frame).copied().unwrap_or(0) < opts.min_corners {
            *active = false;
            rejected.push((i, norms[i]));
        }
    }
    let plain = LmOptions {
        max_iterations: opts.max_iterations,
        loss: Loss::Squared,
        ..LmOptions::default()
    };
    let (second, problem) = solve(problem, first.state, &plain).map_err(err)?;
    iterations += second.iterations;
    let ne = normal_equations(&problem, &second.state, Loss::Squared).map_err(err)?;
    let covariance = ne.global_covariance().map_err(err)?;
    Ok(Fit {
        problem,
        state: second.state,
        covariance,
        rejected,
        iterations,
        final_cost: second.final_cost,
        cost_history: second.cost_history,
    })
}
