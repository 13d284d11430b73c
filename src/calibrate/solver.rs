//! Nonlinear least squares for calibration: Levenberg-Marquardt written on
//! argmin's [`Solver`] trait, over block-structured normal equations.
//!
//! Calibration problems share one shape: a few *global* parameters
//! (intrinsics, camera-to-camera or tool-to-camera poses) and many
//! independent 6-DOF *blocks* (one board pose per view). Every residual is a
//! 2-vector (a corner's pixel error) that depends on some global parameters
//! and on at most one block, so the normal equations
//!
//! ```text
//! [ H_gg   H_gb ] [dg]   [b_g]
//! [ H_gb'  H_bb ] [db] = [b_b]      H_bb block diagonal (6x6 per view)
//! ```
//!
//! are reduced by the Schur complement `S = H_gg - sum_b H_gb,b H_bb,b^-1
//! H_gb,b'` to a dense system in the globals alone, then the blocks are
//! back-substituted. The cost is linear in the number of views.
//!
//! A problem implements [`BlockProblem`]: it reports residuals with their
//! Jacobians through a callback and applies a step to its own state type
//! (poses retract on the manifold, see [`crate::geometry::perturb_left`]).
//! Robust losses ([`Loss`]) enter as iteratively reweighted least squares.
//! After convergence, [`normal_equations`] at the solution gives the
//! covariance of the globals (`sigma^2 S^-1`).

use argmin::core::{
    Executor, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus,
};
use nalgebra::{DMatrix, DVector, Matrix2x6, Matrix6, Vector2, Vector6};

/// Size of a block (a rigid pose: `rho` then `phi`, as in
/// [`crate::geometry::perturb_left`]).
pub const BLOCK: usize = 6;

/// One 2-D residual and its Jacobian, handed to the solver by a problem.
pub struct Residual<'a> {
    /// Residual `predicted - observed`, pixels.
    pub r: Vector2<f64>,
    /// Information weight (1 for a plain corner; a detector's quality may
    /// scale it).
    pub weight: f64,
    /// Indices of the global parameters this residual depends on.
    pub global_index: &'a [usize],
    /// `d r / d global[global_index[k]]`, one column per index (empty when
    /// Jacobians were not requested).
    pub global_jacobian: &'a [Vector2<f64>],
    /// The block this residual depends on, with `d r / d block`.
    pub block: Option<(usize, Matrix2x6<f64>)>,
}

/// The sparse global Jacobian of one residual, built column by column
/// without allocation (capacity `N`; columns beyond it are dropped, so size
/// `N` for the largest residual).
#[derive(Debug, Clone)]
pub struct GlobalColumns<const N: usize> {
    index: [usize; N],
    cols: [Vector2<f64>; N],
    n: usize,
}

impl<const N: usize> Default for GlobalColumns<N> {
    fn default() -> Self {
        Self {
            index: [0; N],
            cols: [Vector2::zeros(); N],
            n: 0,
        }
    }
}

impl<const N: usize> GlobalColumns<N> {
    /// Empties it for the next residual.
    pub fn clear(&mut self) {
        self.n = 0;
    }

    /// Adds the column of global parameter `i`.
    pub fn push(&mut self, i: usize, col: Vector2<f64>) {
        if self.n < N {
            self.index[self.n] = i;
            self.cols[self.n] = col;
            self.n += 1;
        }
    }

    /// Adds the six columns of a pose starting at global index `i0`.
    pub fn push_pose(&mut self, i0: usize, j: &Matrix2x6<f64>) {
        for k in 0..6 {
            self.push(i0 + k, j.column(k).into_owned());
        }
    }

    /// Indices so far.
    pub fn index(&self) -> &[usize] {
        &self.index[..self.n]
    }

    /// Columns so far.
    pub fn columns(&self) -> &[Vector2<f64>] {
        &self.cols[..self.n]
    }
}

/// Why a state could not be evaluated or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// An observation names a corner, board, frame or camera the problem
    /// does not have.
    #[error(
        "cannot evaluate residuals: observation of corner {corner}{} in frame {frame} by camera {camera} is out of range",
        of_board(.board)
    )]
    OutOfRange {
        /// Corner id.
        corner: usize,
        /// Board index (problems with several boards).
        board: Option<usize>,
        /// Frame index.
        frame: usize,
        /// Camera index.
        camera: usize,
    },
    /// A corner does not project (behind the camera, outside the lens's
    /// domain).
    #[error(
        "cannot evaluate residuals: corner {corner}{} of frame {frame} does not project into camera {camera} (behind it or outside the lens model)",
        of_board(.board)
    )]
    NotProjectable {
        /// Corner id.
        corner: usize,
        /// Board index (problems with several boards).
        board: Option<usize>,
        /// Frame index.
        frame: usize,
        /// Camera index.
        camera: usize,
    },
    /// A value came out NaN or infinite.
    #[error("cannot evaluate residuals: non-finite {what}")]
    NonFinite {
        /// What (the cost).
        what: &'static str,
    },
    /// A residual's Jacobian does not match its parameter indices (a bug in
    /// the problem).
    #[error(
        "solver failed: a residual has {indices} global indices but {columns} Jacobian columns"
    )]
    JacobianShape {
        /// Global indices given.
        indices: usize,
        /// Jacobian columns given.
        columns: usize,
    },
    /// A residual names a global parameter or block the problem does not
    /// have (a bug in the problem).
    #[error("solver failed: {what} index {index} >= {count}")]
    IndexOutOfRange {
        /// `global` or `block`.
        what: &'static str,
        /// The index.
        index: usize,
        /// How many there are.
        count: usize,
    },
    /// A view's pose block is singular even with damping: the view does not
    /// fix its pose.
    #[error(
        "the normal equations are singular (pose block {block}): a parameter is not constrained by the data"
    )]
    SingularBlock {
        /// Block index.
        block: usize,
    },
    /// The reduced system in the globals is singular: some global parameter
    /// is not constrained by the data.
    #[error(
        "the normal equations are singular (global parameters): a parameter is not constrained by the data"
    )]
    SingularGlobals,
    /// Fewer residual coordinates than parameters: no variance estimate.
    #[error(
        "the normal equations are singular ({coordinates} residual coordinates for {parameters} parameters): a parameter is not constrained by the data"
    )]
    TooFewResiduals {
        /// Residual coordinates (2 per corner).
        coordinates: usize,
        /// Parameters (globals and live blocks).
        parameters: usize,
    },
    /// The solver lost its own state (a bug).
    #[error("solver failed: {what}")]
    Internal {
        /// What went missing.
        what: &'static str,
    },
    /// argmin failed.
    #[error("solver failed: {message}")]
    Argmin {
        /// argmin's message.
        message: String,
    },
}

/// ` of board {b}` when there is a board index.
fn of_board(board: &Option<usize>) -> String {
    board.map(|b| format!(" of board {b}")).unwrap_or_default()
}

/// A least-squares problem with global parameters and independent pose
/// blocks.
pub trait BlockProblem {
    /// The parameter state (intrinsics, poses, ...).
    type State: Clone;
    /// Number of global parameters.
    fn num_global(&self) -> usize;
    /// Number of 6-DOF blocks.
    fn num_blocks(&self) -> usize;
    /// Calls `sink` once per residual. When `jacobians` is false the
    /// Jacobian fields may be left empty. Fails if any residual cannot be
    /// computed at `state`.
    fn evaluate(
        &self,
        state: &Self::State,
        jacobians: bool,
        sink: &mut dyn FnMut(&Residual<'_>),
    ) -> Result<(), SolverError>;
    /// The state moved by a step (`global` additive or manifold, per
    /// problem; each block by a left perturbation).
    fn retract(
        &self,
        state: &Self::State,
        global: &DVector<f64>,
        blocks: &[Vector6<f64>],
    ) -> Self::State;
}

/// Robust loss on a residual's norm `s = |r|` (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// Plain least squares.
    Squared,
    /// Huber: quadratic up to `delta` px, linear beyond.
    Huber {
        /// Threshold, px.
        delta: f64,
    },
    /// Cauchy: `c^2/2 log(1 + s^2/c^2)`.
    Cauchy {
        /// Scale, px.
        c: f64,
    },
}

impl Loss {
    /// `rho(s^2)` (the cost is `1/2 sum rho`).
    pub fn rho(self, s2: f64) -> f64 {
        match self {
            Loss::Squared => s2,
            Loss::Huber { delta } => {
                let s = s2.sqrt();
                if s <= delta {
                    s2
                } else {
                    2.0 * delta * s - delta * delta
                }
            }
            Loss::Cauchy { c } => c * c * (s2 / (c * c)).ln_1p(),
        }
    }

    /// IRLS weight `rho'(s^2)`.
    pub fn weight(self, s2: f64) -> f64 {
        match self {
            Loss::Squared => 1.0,
            Loss::Huber { delta } => {
                let s = s2.sqrt();
                if s <= delta { 1.0 } else { delta / s }
            }
            Loss::Cauchy { c } => 1.0 / (1.0 + s2 / (c * c)),
        }
    }
}

/// Normal equations `H dx = b` (with `b = -J' W r`) in block form.
#[derive(Debug, Clone)]
pub struct NormalEquations {
    /// Global-global part.
    pub hgg: DMatrix<f64>,
    /// Global-block coupling, `num_global x 6 num_blocks`.
    pub hgb: DMatrix<f64>,
    /// Block diagonal.
    pub hbb: Vec<Matrix6<f64>>,
    /// Right-hand side, globals.
    pub bg: DVector<f64>,
    /// Right-hand side, blocks.
    pub bb: Vec<Vector6<f64>>,
    /// `1/2 sum rho(|r|^2 w)`.
    pub cost: f64,
    /// Weighted sum of squares `sum w_irls w |r|^2` (for the variance).
    pub weighted_sq: f64,
    /// Number of 2-D residuals.
    pub residuals: usize,
}

/// Evaluates the cost (no Jacobians).
pub fn cost<P: BlockProblem>(
    problem: &P,
    state: &P::State,
    loss: Loss,
) -> Result<(f64, usize), SolverError> {
    let mut c = 0.0;
    let mut n = 0;
    problem.evaluate(state, false, &mut |res| {
        c += 0.5 * loss.rho(res.weight * res.r.norm_squared());
        n += 1;
    })?;
    if !c.is_finite() {
        return Err(SolverError::NonFinite { what: "cost" });
    }
    Ok((c, n))
}

/// Builds the normal equations at `state`.
pub fn normal_equations<P: BlockProblem>(
    problem: &P,
    state: &P::State,
    loss: Loss,
) -> Result<NormalEquations, SolverError> {
    let ng = problem.num_global();
    let nb = problem.num_blocks();
    let mut ne = NormalEquations {
        hgg: DMatrix::zeros(ng, ng),
        hgb: DMatrix::zeros(ng, BLOCK * nb),
        hbb: vec![Matrix6::zeros(); nb],
        bg: DVector::zeros(ng),
        bb: vec![Vector6::zeros(); nb],
        cost: 0.0,
        weighted_sq: 0.0,
        residuals: 0,
    };
    let mut bad: Option<SolverError> = None;
    problem.evaluate(state, true, &mut |res| {
        let s2 = res.weight * res.r.norm_squared();
        let w = res.weight * loss.weight(s2);
        ne.cost += 0.5 * loss.rho(s2);
        ne.weighted_sq += w * res.r.norm_squared();
        ne.residuals += 1;
        if res.global_index.len() != res.global_jacobian.len() {
            bad = Some(SolverError::JacobianShape {
                indices: res.global_index.len(),
                columns: res.global_jacobian.len(),
            });
            return;
        }
        for (a, (&i, ci)) in res.global_index.iter().zip(res.global_jacobian).enumerate() {
            if i >= ng {
                bad = Some(SolverError::IndexOutOfRange {
                    what: "global",
                    index: i,
                    count: ng,
                });
                return;
            }
            ne.bg[i] -= w * ci.dot(&res.r);
            for (&j, cj) in res.global_index[a..].iter().zip(&res.global_jacobian[a..]) {
                let v = w * ci.dot(cj);
                ne.hgg[(i, j)] += v;
                if i != j {
                    ne.hgg[(j, i)] += v;
                }
            }
        }
        if let Some((b, jb)) = &res.block {
            let b = *b;
            if b >= nb {
                bad = Some(SolverError::IndexOutOfRange {
                    what: "block",
                    index: b,
                    count: nb,
                });
                return;
            }
            ne.hbb[b] += w * jb.transpose() * jb;
            ne.bb[b] -= w * jb.transpose() * res.r;
            for (&i, ci) in res.global_index.iter().zip(res.global_jacobian) {
                let row = w * ci.transpose() * jb;
                for k in 0..BLOCK {
                    ne.hgb[(i, BLOCK * b + k)] += row[k];
                }
            }
        }
    })?;
    if let Some(e) = bad {
        return Err(e);
    }
    if !ne.cost.is_finite() {
        return Err(SolverError::NonFinite { what: "cost" });
    }
    Ok(ne)
}

/// A step of the damped system: `(H + lambda D) dx = b`, `D = diag(H)`
/// floored (Marquardt's scaling).
#[derive(Debug, Clone)]
pub struct Step {
    /// Global step.
    pub global: DVector<f64>,
    /// Block steps.
    pub blocks: Vec<Vector6<f64>>,
    /// Predicted cost reduction of the linear model.
    pub predicted_reduction: f64,
}

const DIAG_FLOOR: f64 = 1e-9;

impl NormalEquations {
    /// Solves the damped system through the Schur complement of the
    /// blocks.
    pub fn solve(&self, lambda: f64) -> Result<Step, SolverError> {
        let ng = self.bg.len();
        let nb = self.bb.len();
        let mut s = self.hgg.clone();
        let mut rhs = self.bg.clone();
        for i in 0..ng {
            s[(i, i)] += lambda * self.hgg[(i, i)].max(DIAG_FLOOR);
        }
        let mut inv_blocks = Vec::with_capacity(nb);
        for b in 0..nb {
            let mut h = self.hbb[b];
            for k in 0..BLOCK {
                h[(k, k)] += lambda * self.hbb[b][(k, k)].max(DIAG_FLOOR);
            }
            let chol = h
                .cholesky()
                .ok_or(SolverError::SingularBlock { block: b })?;
            let inv = chol.inverse();
            if ng > 0 {
                let hgb = self.hgb.columns(BLOCK * b, BLOCK);
                let hgb_inv = hgb * inv;
                s -= &hgb_inv * hgb.transpose();
                rhs -= &hgb_inv * self.bb[b];
            }
            inv_blocks.push(inv);
        }
        let global = if ng > 0 {
            // Symmetrise against round-off before Cholesky.
            let st = s.transpose();
            let s = (s + st) * 0.5;
            let chol = s.cholesky().ok_or(SolverError::SingularGlobals)?;
            chol.solve(&rhs)
        } else {
            DVector::zeros(0)
        };
        let mut blocks = Vec::with_capacity(nb);
        for (b, inv) in inv_blocks.iter().enumerate() {
            let mut r = self.bb[b];
            if ng > 0 {
                r -= self.hgb.columns(BLOCK * b, BLOCK).transpose() * &global;
            }
            blocks.push(inv * r);
        }
        // L(0) - L(h) = 1/2 h' (b + lambda D h)  (with b = -J'Wr).
        let mut pred = 0.0;
        for i in 0..ng {
            pred +=
                global[i] * (self.bg[i] + lambda * self.hgg[(i, i)].max(DIAG_FLOOR) * global[i]);
        }
        for (b, step) in blocks.iter().enumerate() {
            for k in 0..BLOCK {
                let d = self.hbb[b][(k, k)].max(DIAG_FLOOR);
                pred += step[k] * (self.bb[b][k] + lambda * d * step[k]);
            }
        }
        Ok(Step {
            global,
            blocks,
            predicted_reduction: 0.5 * pred,
        })
    }

    /// The undamped Schur complement in the globals: `sigma^2` times its
    /// inverse is the globals' covariance.
    pub fn global_information(&self) -> Result<DMatrix<f64>, SolverError> {
        let mut s = self.hgg.clone();
        for b in 0..self.bb.len() {
            // A block no residual touches (a dropped view) couples to
            // nothing and is left out.
            if self.hbb[b].iter().all(|v| *v == 0.0) {
                continue;
            }
            let inv = self.hbb[b]
                .try_inverse()
                .ok_or(SolverError::SingularBlock { block: b })?;
            let hgb = self.hgb.columns(BLOCK * b, BLOCK);
            s -= hgb * inv * hgb.transpose();
        }
        let st = s.transpose();
        Ok((s + st) * 0.5)
    }

    /// Covariance of the globals, `sigma^2 S^-1`, with `sigma^2` the
    /// weighted residual variance per coordinate (`sum w r^2 / (m - n)`,
    /// as OpenCV's `calibrateCamera`).
    pub fn global_covariance(&self) -> Result<DMatrix<f64>, SolverError> {
        let s = self.global_information()?;
        let live_blocks = self
            .hbb
            .iter()
            .filter(|h| h.iter().any(|v| *v != 0.0))
            .count();
        let n = self.bg.len() + BLOCK * live_blocks;
        let m = 2 * self.residuals;
        if m <= n {
            return Err(SolverError::TooFewResiduals {
                coordinates: m,
                parameters: n,
            });
        }
        let sigma2 = self.weighted_sq / (m - n) as f64;
        // Jacobi-scaled (`D S D`, `D = diag(S)^-1/2`) before Cholesky: the
        // same inverse, but focal lengths (px) beside high-order distortion
        // terms no longer sink the factorisation in round-off.
        let d: Vec<f64> = (0..s.nrows())
            .map(|i| {
                let v = s[(i, i)];
                if v > 0.0 { 1.0 / v.sqrt() } else { 1.0 }
            })
            .collect();
        let scaled = DMatrix::from_fn(s.nrows(), s.ncols(), |i, j| s[(i, j)] * d[i] * d[j]);
        let inv = match scaled.clone().cholesky() {
            Some(c) => c.inverse(),
            None => return Err(SolverError::SingularGlobals),
        };
        Ok(DMatrix::from_fn(inv.nrows(), inv.ncols(), |i, j| {
            inv[(i, j)] * d[i] * d[j] * sigma2
        }))
    }
}

/// Options of the Levenberg-Marquardt solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Trial steps (accepted or rejected), at most.
    pub max_iterations: u64,
    /// Initial damping.
    pub initial_lambda: f64,
    /// Stop when an accepted step lowers the cost by less than this
    /// fraction.
    pub relative_tolerance: f64,
    /// Robust loss.
    pub loss: Loss,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            initial_lambda: 1e-3,
            relative_tolerance: 1e-12,
            loss: Loss::Squared,
        }
    }
}

/// Levenberg-Marquardt with Nielsen's damping update, as an argmin
/// [`Solver`] over any [`BlockProblem`].
#[derive(Debug, Clone)]
pub struct LevenbergMarquardt {
    options: LmOptions,
    lambda: f64,
    nu: f64,
    normal: Option<NormalEquations>,
    converged: Option<String>,
    /// Cost after each accepted step (the first entry is the initial cost).
    pub cost_history: Vec<f64>,
}

impl LevenbergMarquardt {
    /// A solver with these options.
    pub fn new(options: LmOptions) -> Self {
        Self {
            options,
            lambda: options.initial_lambda,
            nu: 2.0,
            normal: None,
            converged: None,
            cost_history: Vec::new(),
        }
    }
}

type LmState<S> = IterState<S, (), (), (), (), f64>;

fn to_argmin(e: SolverError) -> argmin::core::Error {
    argmin::core::Error::new(e)
}

impl<O: BlockProblem> Solver<O, LmState<O::State>> for LevenbergMarquardt {
    fn name(&self) -> &str {
        "Levenberg-Marquardt (Schur-complement normal equations)"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState<O::State>,
    ) -> Result<(LmState<O::State>, Option<KV>), argmin::core::Error> {
        let param = state.take_param().ok_or_else(|| {
            to_argmin(SolverError::Internal {
                what: "no initial parameters",
            })
        })?;
        let loss = self.options.loss;
        let ne = problem.problem("normal_equations", |p| {
            normal_equations(p, &param, loss).map_err(to_argmin)
        })?;
        let c = ne.cost;
        self.cost_history.push(c);
        self.normal = Some(ne);
        Ok((state.param(param).cost(c), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState<O::State>,
    ) -> Result<(LmState<O::State>, Option<KV>), argmin::core::Error> {
        let param = state.take_param().ok_or_else(|| {
            to_argmin(SolverError::Internal {
                what: "lost the parameters",
            })
        })?;
        let current = state.get_cost();
        let Some(ne) = self.normal.as_ref() else {
            return Err(to_argmin(SolverError::Internal {
                what: "not initialised",
            }));
        };
        let step = match ne.solve(self.lambda) {
            Ok(s) => s,
            Err(_) => {
                // Singular at this damping: damp harder.
                self.lambda *= self.nu;
                self.nu *= 2.0;
                if self.lambda > 1e20 {
                    self.converged = Some("damping exhausted (singular system)".into());
                }
                return Ok((state.param(param).cost(current), None));
            }
        };
        let loss = self.options.loss;
        let candidate = problem.problem("retract", |p| {
            Ok(p.retract(&param, &step.global, &step.blocks))
        })?;
        let trial = problem.problem("normal_equations", |p| {
            Ok(normal_equations(p, &candidate, loss).ok())
        })?;
        let gain = match &trial {
            Some(t) if step.predicted_reduction > 0.0 => {
                (current - t.cost) / step.predicted_reduction
            }
            _ => -1.0,
        };
        if let (true, Some(t)) = (gain > 0.0, trial) {
            let new_cost = t.cost;
            self.lambda *= (1.0_f64 / 3.0).max(1.0 - (2.0 * gain - 1.0).powi(3));
            self.nu = 2.0;
            self.normal = Some(t);
            self.cost_history.push(new_cost);
            if current - new_cost <= self.options.relative_tolerance * current.max(1e-300) {
                self.converged = Some("relative cost change below tolerance".into());
            }
            Ok((state.param(candidate).cost(new_cost), None))
        } else {
            self.lambda *= self.nu;
            self.nu *= 2.0;
            if self.lambda > 1e16 {
                self.converged = Some("no further decrease possible".into());
            }
            Ok((state.param(param).cost(current), None))
        }
    }

    fn terminate(&mut self, state: &LmState<O::State>) -> TerminationStatus {
        if state.get_cost() == 0.0 {
            return TerminationStatus::Terminated(TerminationReason::SolverConverged);
        }
        match &self.converged {
            Some(_) => TerminationStatus::Terminated(TerminationReason::SolverConverged),
            None => TerminationStatus::NotTerminated,
        }
    }
}

/// What a solve did.
#[derive(Debug, Clone)]
pub struct SolveReport<S> {
    /// The solution.
    pub state: S,
    /// Trial steps taken.
    pub iterations: u64,
    /// Cost at the start.
    pub initial_cost: f64,
    /// Cost at the solution.
    pub final_cost: f64,
    /// Cost after each accepted step.
    pub cost_history: Vec<f64>,
    /// Why it stopped.
    pub termination: String,
    /// Whether it converged (rather than running out of iterations).
    pub converged: bool,
}

/// Called after every trial step with `(iteration, cost)`.
pub type IterationObserver = Box<dyn FnMut(u64, f64) + Send>;

/// An argmin observer that forwards the cost of each iteration.
struct CostObserver(IterationObserver);

impl<S: Clone> argmin::core::observers::Observe<LmState<S>> for CostObserver {
    fn observe_iter(&mut self, state: &LmState<S>, _kv: &KV) -> Result<(), argmin::core::Error> {
        (self.0)(state.get_iter(), state.get_cost());
        Ok(())
    }
}

/// Minimises `problem` from `initial` with [`LevenbergMarquardt`] through
/// argmin's [`Executor`].
pub fn solve<P: BlockProblem>(
    problem: P,
    initial: P::State,
    options: &LmOptions,
) -> Result<(SolveReport<P::State>, P), SolverError> {
    solve_observed(problem, initial, options, None)
}

/// [`solve`], reporting the cost of every iteration to `observer` (a
/// progress display; it runs on the solving thread).
pub fn solve_observed<P: BlockProblem>(
    problem: P,
    initial: P::State,
    options: &LmOptions,
    observer: Option<IterationObserver>,
) -> Result<(SolveReport<P::State>, P), SolverError> {
    let solver = LevenbergMarquardt::new(*options);
    let mut executor = Executor::new(problem, solver)
        .configure(|s| s.param(initial).max_iters(options.max_iterations))
        .timer(false);
    if let Some(obs) = observer {
        executor = executor.add_observer(
            CostObserver(obs),
            argmin::core::observers::ObserverMode::Always,
        );
    }
    let result = executor
        .run()
        .map_err(|e| match e.downcast_ref::<SolverError>() {
            Some(se) => se.clone(),
            None => SolverError::Argmin {
                message: e.to_string(),
            },
        })?;
    let mut state = result.state;
    let status = state.get_termination_status().clone();
    let iterations = state.get_iter();
    let final_cost = state.get_cost();
    let param = state.take_param().ok_or(SolverError::Internal {
        what: "no solution returned",
    })?;
    let history = result.solver.cost_history.clone();
    let converged = matches!(
        status,
        TerminationStatus::Terminated(TerminationReason::SolverConverged)
    );
    let termination = match (&status, &result.solver.converged) {
        (_, Some(why)) => why.clone(),
        (TerminationStatus::Terminated(r), None) => r.text().to_string(),
        (TerminationStatus::NotTerminated, None) => "not terminated".into(),
    };
    let problem = result.problem.problem.ok_or(SolverError::Internal {
        what: "argmin kept the problem",
    })?;
    Ok((
        SolveReport {
            state: param,
            iterations,
            initial_cost: history.first().copied().unwrap_or(final_cost),
            final_cost,
            cost_history: history,
            termination,
            converged,
        },
        problem,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fits `y = a exp(b x) + off[blk][slot]`: globals (a, b), one block of
    /// six offsets per group (each slot constrained by its own samples).
    struct Toy {
        data: Vec<(usize, usize, f64, f64)>,
        blocks: usize,
    }

    #[derive(Clone)]
    struct ToyState {
        a: f64,
        b: f64,
        off: Vec<Vector6<f64>>,
    }

    impl BlockProblem for Toy {
        type State = ToyState;
        fn num_global(&self) -> usize {
            2
        }
        fn num_blocks(&self) -> usize {
            self.blocks
        }
        fn evaluate(
            &self,
            s: &ToyState,
            jac: bool,
            sink: &mut dyn FnMut(&Residual<'_>),
        ) -> Result<(), SolverError> {
            for &(blk, slot, x, y) in &self.data {
                let e = (s.b * x).exp();
                let r = Vector2::new(
                    s.a * e + s.off[blk][slot] - y,
                    0.5 * (s.a - 2.0 * s.b) - 0.3,
                );
                let cols = [Vector2::new(e, 0.5), Vector2::new(s.a * x * e, -1.0)];
                let mut jb = Matrix2x6::zeros();
                jb[(0, slot)] = 1.0;
                sink(&Residual {
                    r,
                    weight: 1.0,
                    global_index: if jac { &[0, 1] } else { &[] },
                    global_jacobian: if jac { &cols } else { &[] },
                    block: Some((blk, jb)),
                });
            }
            Ok(())
        }
        fn retract(&self, s: &ToyState, g: &DVector<f64>, b: &[Vector6<f64>]) -> ToyState {
            ToyState {
                a: s.a + g[0],
                b: s.b + g[1],
                off: s.off.iter().zip(b).map(|(o, d)| o + d).collect(),
            }
        }
    }

    fn toy() -> (Toy, Vec<Vector6<f64>>) {
        let mut data = Vec::new();
        let offs: Vec<Vector6<f64>> = (0..3)
            .map(|b| Vector6::from_fn(|k, _| 0.1 * (b as f64 + 1.0) - 0.05 * k as f64))
            .collect();
        for (blk, o) in offs.iter().enumerate() {
            for k in 0..36 {
                let x = k as f64 * 0.05;
                data.push((blk, k % 6, x, 2.0 * (0.7 * x).exp() + o[k % 6]));
            }
        }
        (Toy { data, blocks: 3 }, offs)
    }

    #[test]
    fn schur_step_equals_the_dense_solution() {
        let (toy, _) = toy();
        let s = ToyState {
            a: 1.0,
            b: 0.2,
            off: vec![Vector6::zeros(); 3],
        };
        let ne = normal_equations(&toy, &s, Loss::Squared).unwrap();
        let n = 2 + 18;
        let mut h = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        h.view_mut((0, 0), (2, 2)).copy_from(&ne.hgg);
        h.view_mut((0, 2), (2, 18)).copy_from(&ne.hgb);
        h.view_mut((2, 0), (18, 2)).copy_from(&ne.hgb.transpose());
        b.rows_mut(0, 2).copy_from(&ne.bg);
        for k in 0..3 {
            h.view_mut((2 + 6 * k, 2 + 6 * k), (6, 6))
                .copy_from(&ne.hbb[k]);
            b.rows_mut(2 + 6 * k, 6).copy_from(&ne.bb[k]);
        }
        let lambda = 0.01;
        for i in 0..n {
            h[(i, i)] += lambda * h[(i, i)].max(DIAG_FLOOR);
        }
        let dense = h.lu().solve(&b).unwrap();
        let step = ne.solve(lambda).unwrap();
        assert!((step.global[0] - dense[0]).abs() < 1e-10);
        assert!((step.global[1] - dense[1]).abs() < 1e-10);
        for k in 0..3 {
            for j in 0..6 {
                assert!((step.blocks[k][j] - dense[2 + 6 * k + j]).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn converges_to_the_exact_solution_through_argmin() {
        let (toy, offs) = toy();
        let init = ToyState {
            a: 1.0,
            b: 0.2,
            off: vec![Vector6::zeros(); 3],
        };
        let (r, _) = solve(toy, init, &LmOptions::default()).unwrap();
        assert!(r.converged, "{}", r.termination);
        assert!((r.state.a - 2.0).abs() < 1e-8, "a = {}", r.state.a);
        assert!((r.state.b - 0.7).abs() < 1e-8, "b = {}", r.state.b);
        for (o, t) in r.state.off.iter().zip(&offs) {
            assert!((o - t).norm() < 1e-8);
        }
        assert!(r.final_cost < 1e-20 && r.initial_cost > 1.0);
        assert!(r.cost_history.windows(2).all(|w| w[1] <= w[0]));
    }

    #[test]
    fn losses_have_consistent_weights() {
        for loss in [Loss::Huber { delta: 1.0 }, Loss::Cauchy { c: 2.0 }] {
            for s in [0.1, 0.9, 1.5, 4.0] {
                let s2: f64 = s * s;
                let h = 1e-6;
                let d = (loss.rho(s2 + h) - loss.rho(s2 - h)) / (2.0 * h);
                assert!((d - loss.weight(s2)).abs() < 1e-6, "{loss:?} at {s}");
            }
        }
        assert_eq!(Loss::Squared.weight(100.0), 1.0);
    }
}
