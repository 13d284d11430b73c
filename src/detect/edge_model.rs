//! Final sub-pixel refinement of an X-corner by a model of its two edges,
//! fitted to the unsmoothed pixels over most of the square round it.
//!
//! The saddle fit ([`super::saddle`]) sees a window of 2-3 px: on small,
//! low-contrast squares its error is at the Cramer-Rao bound of that window
//! (measured on the low-contrast hand-camera renders: bound 0.083 px, fit
//! 0.073 px), while the edges carry position information up to the
//! neighbouring corners (bound 0.048 px at half the spacing). A quadric does
//! not describe the corner that far out; this model does.
//!
//! The model, in `d = x - c` round the corner `c`:
//!
//! `I(c + d) = (1 + l . (x - x0)) (m + a E(u1) E(u2))`,
//! `u_k = (n_k . d + kappa_k / 2 (t_k . d)^2 + kappa_k s^2 / 4) / s`
//!
//! with `n_k = (cos theta_k, sin theta_k)` the normals of the two edges,
//! `t_k = (-sin theta_k, cos theta_k)` their directions, `kappa_k` their
//! curvatures in the image, held fixed at the board's lines through the
//! neighbouring corners ([`super::board_lines`]),
//! `E` the profile of a Gaussian-blurred step of width `s` (blur and
//! pixel area: erf, as a polynomial, [`profile`]), `m` the mean level, `a` half the contrast, and `l` the
//! relative light gradient (light multiplies reflectance), held fixed at
//! the board's light field ([`super::light_field`]): fitted per corner it
//! takes information from the position (measured on the low-contrast
//! renders: 0.071 / 0.063 px free, 0.045 / 0.042 px from the field). Seven
//! parameters, fitted by damped Gauss-Newton (Levenberg-Marquardt) with
//! weights `1 - |d|^4 / R^4` (flat over most of the window) falling to
//! zero at the rim ([`weight`]).
//!
//! Unbiased by symmetry: a blurred X-corner is even under point reflection
//! about `c`, and so is the edge term of the model; whatever profile error
//! is left (the profile against the true blur, the product form for
//! non-orthogonal edges) is even too, and its correlation with the odd derivative of the
//! model in `c` vanishes over the point-symmetric window (up to the
//! sampling of the window on the pixel grid: 0.02 px RMS on noise-free
//! renders, as the saddle fit). The product of two edge profiles is exact
//! for perpendicular edges and close for the sheared corners of tilted
//! boards.
//!
//! Lens distortion bends the board's lines, and a straight-edge model of
//! a curved edge is not point-symmetric: its error `a E'(u1) du1 E(u2)`,
//! `du1 ~ (t1 . d)^2`, is odd, correlates with the derivative in `c` and
//! pulls the corner towards the centre of curvature (measured on the
//! lens-distorted hand-camera renders: inwards, growing with the image
//! radius to 0.022 px in the outer quarter against the saddle fit's 0.009
//! px, a bias the corner sigma does not carry, which made the rig
//! sessions' errors 1.8x their sigmas). The curvature term takes that odd
//! part up, with the blur's own shift of a curved edge towards its centre
//! of curvature (`kappa sigma^2 / 2` for a Gaussian of `sigma`, i.e.
//! `kappa s^2 / 4` in `u_k`'s numerator; measured on those renders, the
//! outer quarter's inward error without it -0.0044 px, with it -0.0030). Fitted per corner, the curvatures take information from the
//! position (their derivative is odd too: RMS 0.018 -> 0.026 px on the
//! normal-light renders); from the board's lines they cost nothing.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

use super::board_lines::BoardLine;
use super::imgops::FImage;

/// Parameters: `cx, cy, theta1, theta2, s, m, a`.
const NP: usize = 7;
type Params = SVector<f64, NP>;
type Normal = SMatrix<f64, NP, NP>;

/// Largest number of damped Gauss-Newton steps.
pub(crate) const MAX_ITERS: usize = 12;

/// Converged when the corner moves less than this, px (0.01 px saved 25 %
/// of the edge model's instructions on the 320x200 renders but moved their
/// RMS from 0.0183 to 0.0185 px: kept).
const TOL_PX: f64 = 1e-3;

/// A step under this (px) is expected to be followed by a converging one.
const NEAR_PX: f64 = 1e-2;

/// The damping at which the fit gives up (the step has shrunk to nothing
/// without lowering the cost).
const MAX_LAMBDA: f64 = 1e4;

/// Edge widths outside this range (px) are not an edge: the fit failed.
const WIDTH_RANGE: (f64, f64) = (0.15, 6.0);

/// A refined corner.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EdgeFit {
    /// The corner, pixels.
    pub p: Vector2<f64>,
    /// Covariance of `p` under white pixel noise of the given level, px^2
    /// (the sandwich `A^-1 B A^-1` of the weighted fit).
    pub cov: Matrix2<f64>,
    /// The fitted edge width `s`, px.
    pub width: f64,
}

/// What the board round a corner says, held fixed in the corner's fit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Surround {
    /// Relative light gradient `grad L / L` at the corner, 1/px
    /// ([`super::light_field`]).
    pub light: Vector2<f64>,
    /// The board's row and column lines through the corner, if known
    /// (their curvatures bend the model's edges, their directions start
    /// the edges' angles); straight edges from the saddle's quadric if not.
    pub lines: Option<[BoardLine; 2]>,
    /// The edge width a neighbouring corner's fit ended at, px: this fit's
    /// start (1 px if not known).
    pub width: Option<f64>,
}

impl Surround {
    /// Straight edges under the light gradient `light`.
    #[cfg(test)]
    fn straight(light: Vector2<f64>) -> Self {
        Surround {
            light,
            lines: None,
            width: None,
        }
    }

    /// The edges near the normal angles `theta` (the saddle quadric's):
    /// each takes the board line it runs along, its direction (the normal
    /// angle turned to within 90 degrees of the quadric's, so the edge
    /// keeps its side) and its curvature (signed for the edge's own
    /// direction `t_k`). The quadric's angles and straight edges without
    /// lines. The lines' directions come from the corners four squares
    /// apart and are the better start (with the neighbour's edge width):
    /// 3.2 -> 2.8 passes over the window per corner on the normal-light
    /// renders, 3.9 -> 3.2 on the low-contrast ones.
    fn edges(&self, theta: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        let Some([l0, l1]) = self.lines else {
            return (theta, [0.0; 2]);
        };
        let t = theta.map(along);
        let straight = t[0].dot(&l0.tangent).abs() + t[1].dot(&l1.tangent).abs();
        let crossed = t[0].dot(&l1.tangent).abs() + t[1].dot(&l0.tangent).abs();
        let lines = if straight >= crossed {
            [l0, l1]
        } else {
            [l1, l0]
        };
        let edge = |k: usize| {
            let l: &BoardLine = &lines[k];
            let sign = t[k].dot(&l.tangent).signum();
            let tangent = l.tangent * sign;
            // t = (-sin theta, cos theta).
            ((-tangent.x).atan2(tangent.y), sign * l.curvature)
        };
        let (e0, e1) = (edge(0), edge(1));
        ([e0.0, e1.0], [e0.1, e1.1])
    }
}

/// Why the edge model gave no corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum EdgeFail {
    /// Not an X-corner, or out of reach: the window leaves the image, the
    /// quadric is no saddle, the normal equations are singular, or the fit
    /// ended far from the start, with no edge width or no contrast.
    Refused,
    /// The fit stopped at the iteration limit ([`MAX_ITERS`]) or on the
    /// damping limit before the corner stopped moving.
    NotConverged,
}

/// Cost (callgrind, one core, instructions of the edge model on top of the
/// saddle fit): 363 -> 162 M on 24 normal-light 320x200 renders (840
/// corners, 4.1 passes over the window per corner), 1091 -> 461 M on the 26
/// OpenCV samples, 1966 -> 770 M on the 20 fisheye views.
///
/// Refines the corner at `p0` (from the saddle fit, whose quadric `hess`
/// gives the edge directions: they are its zero lines) on the unsmoothed
/// image `img`, with a window of radius `radius` px, under the light and
/// the edge curvatures of `surround`. `noise_sd` is the
/// pixel noise (grey levels) the covariance is scaled by. Refused if the
/// window leaves the image, the fit moves more than `max_move` from `p0`,
/// or ends in something that is not an X-corner; not converged if it
/// stops on a limit.
pub(crate) fn refine_edge_model(
    img: &FImage,
    p0: Vector2<f64>,
    hess: &Matrix2<f64>,
    radius: f64,
    noise_sd: f64,
    max_move: f64,
    surround: &Surround,
) -> Result<EdgeFit, EdgeFail> {
    let fit = EdgeProblem {
        p0,
        radius,
        noise_sd,
        max_move,
    };
    fit.run(img, hess, surround, MAX_ITERS)
}

/// One corner's fit: its start, window radius, pixel noise and largest move.
struct EdgeProblem {
    p0: Vector2<f64>,
    radius: f64,
    noise_sd: f64,
    max_move: f64,
}

impl EdgeProblem {
    /// The fit with at most `max_iters` steps.
    fn run(
        &self,
        img: &FImage,
        hess: &Matrix2<f64>,
        surround: &Surround,
        max_iters: usize,
    ) -> Result<EdgeFit, EdgeFail> {
        let (theta1, theta2) = edge_normals(hess).ok_or(EdgeFail::Refused)?;
        let reach = self.radius + self.max_move;
        let ([theta1, theta2], kappa) = surround.edges([theta1, theta2]);
        let mut window =
            Window::new(img, self.p0, reach, surround.light, kappa).ok_or(EdgeFail::Refused)?;
        let s = surround.width.unwrap_or(1.0);
        let x = Params::from([self.p0.x, self.p0.y, theta1, theta2, s, 0.0, 1.0]);
        let (x, n) = window.start(x, self.radius).ok_or(EdgeFail::Refused)?;
        let (x, n) = damped_gauss_newton(&mut window, x, n, self.radius, max_iters)?;
        self.finish(&x, &n)
    }

    /// Checks the fitted parameters and computes the corner's covariance
    /// from the normal equations at the solution.
    fn finish(&self, x: &Params, n: &NormalEquations) -> Result<EdgeFit, EdgeFail> {
        let p = Vector2::new(x[0], x[1]);
        let crossing = (x[2] - x[3]).sin().abs();
        let width_ok = x[4].abs() > WIDTH_RANGE.0 && x[4].abs() < WIDTH_RANGE.1;
        // Half the contrast against the noise: an edge pattern fitted to noise.
        let contrast_ok = x[6].abs() > 3.0 * self.noise_sd.max(0.5);
        if (p - self.p0).norm() > self.max_move || crossing < 0.2 || !width_ok || !contrast_ok {
            return Err(EdgeFail::Refused);
        }
        let ainv = n.a.try_inverse().ok_or(EdgeFail::Refused)?;
        let cov = ainv * n.b2 * ainv * (self.noise_sd * self.noise_sd);
        let cov = cov.fixed_view::<2, 2>(0, 0).into_owned();
        match cov.iter().all(|v| v.is_finite()) {
            true => Ok(EdgeFit {
                p,
                cov,
                width: x[4].abs(),
            }),
            false => Err(EdgeFail::Refused),
        }
    }
}

/// Levenberg-Marquardt from `x` (with its normal equations `n`): the solution and normal equations with
/// `J^T W^2 J` at it or within [`TOL_PX`] of it, or why not. One pass over
/// the window per step: the trial's normal equations (weights re-centred
/// on the trial corner, as the saddle fit's window is: the fixed point is
/// where the centred window's gradient vanishes) carry its cost under the
/// weights of the step's start, which decides whether the step is taken.
/// A pass whose step was already under [`NEAR_PX`] adds `J^T W^2 J`, so
/// that a converging step (under [`TOL_PX`]) after it is taken without a
/// pass of its own (one pass of the 4-5 per corner: 13 % of the edge
/// model's instructions on the low-contrast renders); the covariance is
/// then that of a point 1e-3 px from the solution.
fn damped_gauss_newton(
    window: &mut Window,
    mut x: Params,
    mut n: NormalEquations,
    radius: f64,
    max_iters: usize,
) -> Result<(Params, NormalEquations), EdgeFail> {
    let mut lambda = 1e-3;
    for _ in 0..max_iters {
        let mut a = n.a;
        for k in 0..NP {
            a[(k, k)] *= 1.0 + lambda;
        }
        let step = a.cholesky().ok_or(EdgeFail::Refused)?.solve(&n.b);
        let trial = x + step;
        let moved = step.fixed_rows::<2>(0).norm();
        let last = moved < TOL_PX;
        if last && n.with_b2 {
            return Ok((trial, n));
        }
        let with_b2 = moved < NEAR_PX;
        let t = window.normal(&trial, centre_of(&trial), centre_of(&x), radius, with_b2);
        if t.cost_prev.is_finite() && t.cost_prev <= n.cost {
            (x, n) = (trial, t);
            lambda = (lambda * 0.3).max(1e-7);
            if last {
                return Ok((x, n));
            }
        } else {
            lambda *= 10.0;
            if lambda > MAX_LAMBDA {
                break;
            }
        }
    }
    Err(EdgeFail::NotConverged)
}

fn centre_of(x: &Params) -> Vector2<f64> {
    Vector2::new(x[0], x[1])
}

/// The normals' angles of the two zero lines of the quadric form `hess`
/// (indefinite at a saddle): with eigenvalues `l1 > 0 > l2` and
/// eigenvectors `e1, e2`, the lines run along `cos f e1 +- sin f e2`,
/// `tan^2 f = -l1 / l2`.
fn edge_normals(hess: &Matrix2<f64>) -> Option<(f64, f64)> {
    let eig = hess.symmetric_eigen();
    let (i1, i2) = if eig.eigenvalues[0] > eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let (l1, l2) = (eig.eigenvalues[i1], eig.eigenvalues[i2]);
    if !(l1 > 0.0 && l2 < 0.0) {
        return None;
    }
    let f = (l1 / -l2).sqrt().atan();
    let (e1, e2) = (eig.eigenvectors.column(i1), eig.eigenvectors.column(i2));
    let normal = |t: Vector2<f64>| t.y.atan2(t.x) + std::f64::consts::FRAC_PI_2;
    let t1 = e1 * f.cos() + e2 * f.sin();
    let t2 = e1 * f.cos() - e2 * f.sin();
    Some((normal(t1), normal(t2)))
}

/// The profile's support: `|u| < ERF_REACH` (erf(2.4) = 1 - 6.9e-4).
const ERF_REACH: f64 = 2.4;

/// Odd coefficients `a_k` of the profile `t (a_0 + a_1 t^2 + ... a_5
/// t^10)`, `t = u / ERF_REACH`: the least-squares fit to erf on the support
/// with the value 1 and the slope 0 at its end (computed once by a
/// constrained least-squares fit; within 7.2e-4 of erf everywhere).
const ERF_POLY: [f64; 6] = [
    2.704_629_930_659_655_7,
    -5.091_279_559_752_721,
    8.000_212_139_331_456,
    -8.293_785_520_819_785,
    4.928_903_209_357_791,
    -1.248_680_198_776_401_4,
];

/// The edge profile `E(u)`, erf to 7.2e-4 (0.03 grey levels at a contrast
/// of 80), and its derivative: a Gaussian-blurred step (the pixel's area
/// adds about 1/12 px^2 to the blur variance), as an odd polynomial of
/// degree 11 on `|u| < 2.4`, +-1 beyond (so the model stays
/// point-symmetric, and the pixels beyond both edges concern the levels
/// alone); the derivative is the polynomial's own, so the Jacobian stays
/// that of the cost. It replaced erf from its exponential (Abramowitz and
/// Stegun 7.1.26: nine dependent multiply-adds and a division a profile),
/// under which the edge model was a third slower on the 320x200 renders
/// (and a cubic Hermite table of erf was slower still). A cheaper
/// profile, the integral of the biweight kernel (within 0.043 of erf), was
/// faster again, but its misfit to the renders' Gaussian blur is an error
/// the corner sigma does not carry: the rig sessions' left_tip translation
/// error / sigma rose from 1.38 to 1.43 (`tests/uncertainty_honesty.rs`).
#[inline(always)]
fn profile(u: f64) -> (f64, f64) {
    let t = u * (1.0 / ERF_REACH);
    if t.abs() >= 1.0 {
        return (t.signum(), 0.0);
    }
    let t2 = t * t;
    let a = &ERF_POLY;
    let p = a[0] + t2 * (a[1] + t2 * (a[2] + t2 * (a[3] + t2 * (a[4] + t2 * a[5]))));
    let dp = a[0]
        + t2 * (3.0 * a[1]
            + t2 * (5.0 * a[2] + t2 * (7.0 * a[3] + t2 * (9.0 * a[4] + t2 * 11.0 * a[5]))));
    (t * p, dp * (1.0 / ERF_REACH))
}

fn unit(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

/// The direction `t = (-sin theta, cos theta)` of the edge whose normal
/// angle is `theta`.
fn along(theta: f64) -> Vector2<f64> {
    Vector2::new(-theta.sin(), theta.cos())
}

/// `1 - q^2` for `q = |d|^2 / R^2` inside the disc of radius `R`, 0
/// outside: flat over most of the window (the edges far out carry as much
/// as those near the corner), smooth enough at the rim that the fit does
/// not jump as pixels enter and leave it.
#[inline(always)]
fn weight(q: f64) -> f64 {
    (1.0 - q * q).max(0.0)
}

/// The pixels the fit may use (a disc round the start), structure of
/// arrays: offsets from `origin`, value, and the fixed light factor
/// `1 + l . (x - x0)`; with the edges' fixed curvatures.
struct Window {
    origin: Vector2<f64>,
    /// Half the edges' curvatures, `kappa_k / 2`, 1/px.
    half_kappa: [f64; 2],
    dx: Vec<f64>,
    dy: Vec<f64>,
    v: Vec<f64>,
    light: Vec<f64>,
    /// Scratch of one pass, column-major `NP x len`: the Jacobian `J` and
    /// `W J`, and the residuals.
    jac: Vec<f64>,
    wjac: Vec<f64>,
    res: Vec<f64>,
}

/// Normal equations of the weighted fit at one parameter vector.
struct NormalEquations {
    /// `J^T W J`.
    a: Normal,
    /// `J^T W r`, the Gauss-Newton right-hand side.
    b: Params,
    /// `J^T W^2 J` (zero unless asked for): the covariance of the fit under
    /// white pixel noise of unit variance is `A^-1 B A^-1`.
    b2: Normal,
    /// Whether `b2` was computed.
    with_b2: bool,
    /// `sum w r^2`.
    cost: f64,
    /// `sum w' r^2` with the weights `w'` centred on the previous corner.
    cost_prev: f64,
}

/// The model at one parameter vector, ready to evaluate pixel by pixel;
/// `c` is the corner relative to the window's origin.
struct Model {
    c: [f64; 2],
    n: [[f64; 2]; 2],
    /// Half the curvatures, `kappa_k / 2`.
    half_kappa: [f64; 2],
    /// The blur's shift of each curved edge, `kappa_k s^2 / 4`.
    shift: [f64; 2],
    s: f64,
    inv_s: f64,
    m: f64,
    a: f64,
}

/// The two edge profiles at one pixel.
struct Edges {
    /// Along the edges, `t_k . d`.
    along: [f64; 2],
    u: [f64; 2],
    t: [f64; 2],
    dt: [f64; 2],
    e: f64,
}

impl Model {
    fn new(x: &Params, window: &Window) -> Model {
        let (n1, n2) = (unit(x[2]), unit(x[3]));
        let origin = window.origin;
        Model {
            c: [x[0] - origin.x, x[1] - origin.y],
            n: [[n1.x, n1.y], [n2.x, n2.y]],
            half_kappa: window.half_kappa,
            shift: window.half_kappa.map(|h| 0.5 * h * x[4] * x[4]),
            s: x[4],
            inv_s: 1.0 / x[4],
            m: x[5],
            a: x[6],
        }
    }

    /// The profiles at offset `(dx, dy)` from the corner.
    #[inline(always)]
    fn edges(&self, dx: f64, dy: f64) -> Edges {
        let (n, hk) = (&self.n, &self.half_kappa);
        // Along the edges: t_k . d with t_k = (-n.y, n.x).
        let along1 = n[0][0] * dy - n[0][1] * dx;
        let along2 = n[1][0] * dy - n[1][1] * dx;
        let sh = &self.shift;
        let u1 = (n[0][0] * dx + n[0][1] * dy + hk[0] * along1 * along1 + sh[0]) * self.inv_s;
        let u2 = (n[1][0] * dx + n[1][1] * dy + hk[1] * along2 * along2 + sh[1]) * self.inv_s;
        let ((t1, dt1), (t2, dt2)) = (profile(u1), profile(u2));
        Edges {
            along: [along1, along2],
            u: [u1, u2],
            t: [t1, t2],
            dt: [dt1, dt2],
            e: t1 * t2,
        }
    }

    /// The model's derivatives in the parameters at offset `(dx, dy)` from
    /// the corner, with its profiles `ed` there, under light factor `light`.
    /// With `s u_k = n_k . d + kappa_k / 2 (t_k . d)^2` and `d = x - c`:
    /// `d(s u_k)/dc = -(n_k + kappa_k (t_k . d) t_k)` and `d(s u_k)/dtheta_k
    /// = (t_k . d) (1 - kappa_k (n_k . d))` (`dn/dtheta = t`, `dt/dtheta =
    /// -n`), `du_k/ds = -u_k / s`.
    #[inline(always)]
    fn jacobian(&self, ed: &Edges, dx: f64, dy: f64, light: f64) -> [f64; NP] {
        let la = light * self.a * self.inv_s;
        let (g1, g2) = (ed.dt[0] * ed.t[1] * la, ed.t[0] * ed.dt[1] * la);
        let (n, hk) = (&self.n, &self.half_kappa);
        let [along1, along2] = ed.along;
        // kappa_k (t_k . d), and the normal offsets n_k . d.
        let (b1, b2) = (2.0 * hk[0] * along1, 2.0 * hk[1] * along2);
        let across1 = n[0][0] * dx + n[0][1] * dy;
        let across2 = n[1][0] * dx + n[1][1] * dy;
        // n_k + kappa_k (t_k . d) t_k with t_k = (-n.y, n.x).
        let (c1x, c1y) = (n[0][0] - b1 * n[0][1], n[0][1] + b1 * n[0][0]);
        let (c2x, c2y) = (n[1][0] - b2 * n[1][1], n[1][1] + b2 * n[1][0]);
        [
            -(c1x * g1 + c2x * g2),
            -(c1y * g1 + c2y * g2),
            g1 * (along1 - b1 * across1),
            g2 * (along2 - b2 * across2),
            -(g1 * (ed.u[0] - hk[0] * self.s) + g2 * (ed.u[1] - hk[1] * self.s)),
            light,
            light * ed.e,
        ]
    }
}

/// `a . b`, with eight partial sums so that the loop vectorises (the
/// normal equations as 28 column dot products instead of a 28-entry
/// outer product accumulated pixel by pixel in memory).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    acc.iter().sum::<f64>() + tail
}

impl Window {
    fn new(
        img: &FImage,
        c: Vector2<f64>,
        reach: f64,
        light: Vector2<f64>,
        kappa: [f64; 2],
    ) -> Option<Window> {
        let r = reach.ceil() as isize;
        let (cx, cy) = (c.x.round() as isize, c.y.round() as isize);
        if cx - r < 0 || cy - r < 0 || cx + r >= img.w as isize || cy + r >= img.h as isize {
            return None;
        }
        let cap = ((2 * r + 1) * (2 * r + 1)) as usize;
        let mut w = Window {
            origin: c,
            half_kappa: [0.5 * kappa[0], 0.5 * kappa[1]],
            dx: Vec::with_capacity(cap),
            dy: Vec::with_capacity(cap),
            v: Vec::with_capacity(cap),
            light: Vec::with_capacity(cap),
            jac: Vec::new(),
            wjac: Vec::new(),
            res: Vec::new(),
        };
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                let d = Vector2::new(x as f64, y as f64) - c;
                if d.norm_squared() <= reach * reach {
                    w.dx.push(d.x);
                    w.dy.push(d.y);
                    w.v.push(img.at(x, y) as f64);
                    w.light.push(1.0 + light.dot(&d));
                }
            }
        }
        let n = w.v.len();
        w.jac = vec![0.0; NP * n];
        w.wjac = vec![0.0; NP * n];
        w.res = vec![0.0; n];
        Some(w)
    }

    /// The Gauss-Newton normal equations at `x` with the weights centred
    /// on `centre` (and `J^T W^2 J` if `with_b2`), and the cost under the
    /// weights centred on `prev` too.
    fn normal(
        &mut self,
        x: &Params,
        centre: Vector2<f64>,
        prev: Vector2<f64>,
        radius: f64,
        with_b2: bool,
    ) -> NormalEquations {
        let (cost, cost_prev) = self.pass(x, centre, prev, radius);
        let d = self.dots(with_b2);
        NormalEquations {
            a: d.a,
            b: d.b,
            b2: d.b2,
            with_b2,
            cost,
            cost_prev,
        }
    }

    /// The start: `x` with the levels `m, a` (its last two entries) solved
    /// by weighted linear least squares for its edges and width, and the
    /// normal equations there, from one pass over the window. The model is
    /// linear in the levels and its other derivatives are `a` times those
    /// at `a = 1`: the pass is made at `m = 0, a = 1` and scaled (this saves
    /// the pass a separate linear start would take, a fifth of the edge
    /// model's pixel evaluations). `None` if the levels are not determined.
    fn start(&mut self, mut x: Params, radius: f64) -> Option<(Params, NormalEquations)> {
        const M: usize = NP - 2;
        const A: usize = NP - 1;
        (x[M], x[A]) = (0.0, 1.0);
        let c = centre_of(&x);
        let (cost1, _) = self.pass(&x, c, c, radius);
        let d = self.dots(false);
        // r = r1 - m l - a1 (l e), with r1 the residual at (0, 1), a = 1 + a1.
        let levels = Matrix2::new(d.a[(M, M)], d.a[(M, A)], d.a[(M, A)], d.a[(A, A)]);
        let sol = levels.cholesky()?.solve(&Vector2::new(d.b[M], d.b[A]));
        let (m, a1) = (sol[0], sol[1]);
        let a = 1.0 + a1;
        let scale = Params::from([a, a, a, a, a, 1.0, 1.0]);
        let b = Params::from_fn(|k, _| scale[k] * (d.b[k] - m * d.a[(k, M)] - a1 * d.a[(k, A)]));
        let cost = cost1 - 2.0 * (m * d.b[M] + a1 * d.b[A])
            + m * m * d.a[(M, M)]
            + 2.0 * m * a1 * d.a[(M, A)]
            + a1 * a1 * d.a[(A, A)];
        (x[M], x[A]) = (m, a);
        let n = NormalEquations {
            a: Normal::from_fn(|r, c| scale[r] * d.a[(r, c)] * scale[c]),
            b,
            b2: Normal::zeros(),
            with_b2: false,
            cost,
            cost_prev: cost,
        };
        Some((x, n))
    }

    /// One pass over the window at `x`: the columns of `J`, `W J` and the
    /// residuals into the scratch (weights centred on `centre`), and the
    /// costs under the weights centred on `centre` and on `prev`.
    #[inline(never)]
    fn pass(
        &mut self,
        x: &Params,
        centre: Vector2<f64>,
        prev: Vector2<f64>,
        radius: f64,
    ) -> (f64, f64) {
        let model = Model::new(x, self);
        let inv_r2 = 1.0 / (radius * radius);
        let (oc, op) = (centre - self.origin, prev - self.origin);
        let (mut cost, mut cost_prev) = (0.0, 0.0);
        let n = self.v.len();
        for k in 0..n {
            let (px, py, light) = (self.dx[k], self.dy[k], self.light[k]);
            let wt = weight(((px - oc.x).powi(2) + (py - oc.y).powi(2)) * inv_r2);
            let wp = weight(((px - op.x).powi(2) + (py - op.y).powi(2)) * inv_r2);
            let mut jac = [0.0; NP];
            let mut r = 0.0;
            if wt > 0.0 || wp > 0.0 {
                let (dx, dy) = (px - model.c[0], py - model.c[1]);
                let ed = model.edges(dx, dy);
                r = self.v[k] - light * (model.m + model.a * ed.e);
                cost += wt * r * r;
                cost_prev += wp * r * r;
                if wt > 0.0 && (ed.dt[0] != 0.0 || ed.dt[1] != 0.0) {
                    jac = model.jacobian(&ed, dx, dy, light);
                } else if wt > 0.0 {
                    // Beyond both edges' profiles only the levels move it.
                    (jac[NP - 2], jac[NP - 1]) = (light, light * ed.e);
                }
            }
            for (c, j) in jac.iter().enumerate() {
                self.jac[c * n + k] = *j;
                self.wjac[c * n + k] = j * wt;
            }
            self.res[k] = r;
        }
        (cost, cost_prev)
    }

    /// `J^T W J`, `J^T W r` and (if `with_b2`) `J^T W^2 J` from the last
    /// pass's columns.
    fn dots(&self, with_b2: bool) -> Dots {
        let n = self.v.len();
        let col = |c: usize| c * n..(c + 1) * n;
        let mut d = Dots {
            a: Normal::zeros(),
            b: Params::zeros(),
            b2: Normal::zeros(),
        };
        for i in 0..NP {
            let wi = &self.wjac[col(i)];
            d.b[i] = dot(wi, &self.res);
            for j in i..NP {
                d.a[(i, j)] = dot(wi, &self.jac[col(j)]);
                d.a[(j, i)] = d.a[(i, j)];
                if with_b2 {
                    d.b2[(i, j)] = dot(wi, &self.wjac[col(j)]);
                    d.b2[(j, i)] = d.b2[(i, j)];
                }
            }
        }
        d
    }
}

/// The sums of one pass: `J^T W J`, `J^T W r`, `J^T W^2 J`.
struct Dots {
    a: Normal,
    b: Params,
    b2: Normal,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blurred X-corner at `c` with perpendicular edges (normal angles
    /// `theta` and `theta + 90 deg`: for them the blurred pattern is exactly
    /// the product of two erf edges), blur sigma `blur` px, levels `100 +-
    /// 40` under the light `1 + l . (x - c)`, each pixel the mean of 4x4
    /// samples over its area.
    fn corner(c: Vector2<f64>, theta: f64, blur: f64, l: Vector2<f64>) -> FImage {
        let (n1, n2) = (unit(theta), unit(theta + std::f64::consts::FRAC_PI_2));
        let k = 1.0 / (std::f64::consts::SQRT_2 * blur);
        render(41, 41, |q| {
            let d = q - c;
            let e = libm::erf(k * n1.dot(&d)) * libm::erf(k * n2.dot(&d));
            (1.0 + l.dot(&d)) * (100.0 + 40.0 * e)
        })
    }

    /// A `w x h` image of `f`, each pixel the mean of 4x4 samples over its
    /// area.
    fn render(w: usize, h: usize, f: impl Fn(Vector2<f64>) -> f64) -> FImage {
        render_samples(w, h, 4, f)
    }

    /// A `w x h` image of `f`, each pixel the mean of `n x n` samples over
    /// its area.
    fn render_samples(w: usize, h: usize, n: usize, f: impl Fn(Vector2<f64>) -> f64) -> FImage {
        let mut data = vec![0.0f32; w * h];
        let off = (n as f64 - 1.0) / 2.0;
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..n {
                    for sx in 0..n {
                        acc += f(Vector2::new(
                            x as f64 + (sx as f64 - off) / n as f64,
                            y as f64 + (sy as f64 - off) / n as f64,
                        ));
                    }
                }
                data[y * w + x] = (acc / (n * n) as f64) as f32;
            }
        }
        FImage { w, h, data }
    }

    /// `img` blurred by a Gaussian of `sigma` px (separable, clamped at
    /// the border).
    fn gaussian_blur(img: &FImage, sigma: f64) -> FImage {
        let r = (4.0 * sigma).ceil() as isize;
        let k: Vec<f64> = (-r..=r)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let norm: f64 = k.iter().sum();
        let pass = |src: &FImage, dx: isize, dy: isize| {
            let mut data = vec![0.0f32; src.w * src.h];
            for y in 0..src.h as isize {
                for x in 0..src.w as isize {
                    let acc: f64 = (-r..=r)
                        .map(|i| k[(i + r) as usize] * src.at(x + i * dx, y + i * dy) as f64)
                        .sum();
                    data[y as usize * src.w + x as usize] = (acc / norm) as f32;
                }
            }
            FImage {
                w: src.w,
                h: src.h,
                data,
            }
        };
        pass(&pass(img, 1, 0), 0, 1)
    }

    /// The quadric start of an X-corner with these edge normals.
    fn start_hessian(theta1: f64, theta2: f64) -> Matrix2<f64> {
        let (n1, n2) = (unit(theta1), unit(theta2));
        (n1 * n2.transpose() + n2 * n1.transpose()) * 0.5
    }

    /// Sub-pixel truth from a start 0.4 px off, under light ramps, for
    /// several blurs and rotations (no noise: what is left is bias).
    #[test]
    fn edge_model_recovers_the_corner_without_bias() {
        let l = Vector2::new(0.01, -0.015);
        for (k, (theta, blur)) in [(0.1, 0.6), (0.5, 1.0), (-0.7, 1.5)]
            .into_iter()
            .enumerate()
        {
            let truth = Vector2::new(20.2 + 0.13 * k as f64, 19.7 + 0.21 * k as f64);
            let img = corner(truth, theta, blur, l);
            let hess = start_hessian(theta + 0.05, theta + 1.5);
            let p0 = truth + Vector2::new(0.3, -0.25);
            for radius in [3.0, 6.0] {
                let fit =
                    refine_edge_model(&img, p0, &hess, radius, 2.0, 1.0, &Surround::straight(l))
                        .expect("fit");
                let err = (fit.p - truth).norm();
                assert!(
                    err < 0.005,
                    "theta {theta}, blur {blur}, R {radius}: error {err} px"
                );
                let sd = (0.5 * fit.cov.trace()).sqrt();
                assert!(sd > 0.0 && sd < 0.1, "sigma {sd}");
            }
        }
    }

    /// A corner whose two edges are circular arcs (radius 150 and 250 px,
    /// bending opposite ways, as a distorted board's lines do), rendered
    /// sharp (8x8 samples a pixel) and blurred (Gaussian, sigma 0.9 px), not
    /// by the model: the straight-edge model is pulled towards the centres
    /// of curvature; with the board lines' curvatures (signed by each
    /// line's own direction, given either way round) the corner is
    /// unbiased again (measured: 0.0889 -> 0.0035 px; without the blur's
    /// shift of a curved edge towards its centre, 0.0041 px).
    #[test]
    fn curved_edges_bias_a_straight_model_and_their_curvature_removes_it() {
        let truth = Vector2::new(20.3, 19.6);
        let theta = 0.4;
        let (n1, n2) = (unit(theta), unit(theta + std::f64::consts::FRAC_PI_2));
        // Circles tangent to the edges at the corner, centres on the normals.
        let (r1, r2) = (150.0, 250.0);
        let (o1, o2) = (truth - n1 * r1, truth + n2 * r2);
        let sharp = render_samples(41, 41, 8, |q| {
            // Signed distances, positive on the side the normals point to.
            let e1 = (q - o1).norm() - r1;
            let e2 = r2 - (q - o2).norm();
            100.0 + 40.0 * e1.signum() * e2.signum()
        });
        let img = gaussian_blur(&sharp, 0.9);
        let hess = start_hessian(theta + 0.04, theta + 1.52);
        let p0 = truth + Vector2::new(0.2, -0.15);
        let straight = Surround::straight(Vector2::zeros());
        let fit = |s: &Surround| refine_edge_model(&img, p0, &hess, 9.0, 2.0, 1.0, s).unwrap();
        let bias = (fit(&straight).p - truth).norm();
        assert!(bias > 0.01, "the straight model's bias {bias} px");
        // A line turns towards its centre of curvature: left of its tangent
        // is a positive curvature. The row is given against edge 2's own
        // direction and first, so both the sign and the pairing are tested.
        let (t1, t2) = (along(theta), along(theta + std::f64::consts::FRAC_PI_2));
        let turn_left =
            |t: Vector2<f64>, o: Vector2<f64>| (o - truth).dot(&Vector2::new(-t.y, t.x)).signum();
        let lines = [
            BoardLine {
                tangent: -t2,
                curvature: turn_left(-t2, o2) / r2,
            },
            BoardLine {
                tangent: t1,
                curvature: turn_left(t1, o1) / r1,
            },
        ];
        let curved = Surround {
            light: Vector2::zeros(),
            lines: Some(lines),
            width: None,
        };
        let err = (fit(&curved).p - truth).norm();
        eprintln!("curved edges: straight model {bias:.4} px, curved {err:.4} px");
        assert!(
            err < 0.05 * bias && err < 0.004,
            "straight {bias} px, curved {err} px"
        );
    }

    /// A flat patch and an edge are not X-corners: refused.
    #[test]
    fn edge_model_refuses_what_is_not_a_corner() {
        let flat = FImage {
            w: 41,
            h: 41,
            data: vec![100.0; 41 * 41],
        };
        let hess = start_hessian(0.0, 1.57);
        let p0 = Vector2::new(20.0, 20.0);
        let plain = Surround::straight(Vector2::zeros());
        assert_eq!(
            refine_edge_model(&flat, p0, &hess, 6.0, 2.0, 1.0, &plain).unwrap_err(),
            EdgeFail::Refused
        );
        let not_saddle = Matrix2::new(1.0, 0.0, 0.0, 1.0);
        let img = corner(p0, 0.3, 1.0, Vector2::zeros());
        assert_eq!(
            refine_edge_model(&img, p0, &not_saddle, 6.0, 2.0, 1.0, &plain).unwrap_err(),
            EdgeFail::Refused
        );
    }

    #[test]
    fn edge_normals_are_the_zero_lines_of_the_quadric() {
        let (a, b) = edge_normals(&start_hessian(0.2, 1.4)).unwrap();
        let mut got = [
            a.rem_euclid(std::f64::consts::PI),
            b.rem_euclid(std::f64::consts::PI),
        ];
        got.sort_by(f64::total_cmp);
        assert!(
            (got[0] - 0.2).abs() < 1e-9 && (got[1] - 1.4).abs() < 1e-9,
            "{got:?}"
        );
    }

    /// The Gauss-Newton right-hand side is the gradient of the cost with
    /// the weights held (`d cost / dx = -2 J^T W r`), by central differences.
    #[test]
    fn jacobian_matches_finite_differences() {
        let img = corner(
            Vector2::new(15.2, 14.9),
            0.35,
            0.9,
            Vector2::new(0.004, -0.002),
        );
        let mut window = Window::new(
            &img,
            Vector2::new(15.0, 15.0),
            8.0,
            Vector2::new(0.004, -0.002),
            // Curved edges, so the curvature's cross terms in c and theta count.
            [0.03, -0.05],
        )
        .unwrap();
        let x = Params::from([15.1, 14.8, 0.3, 1.95, 1.1, 99.0, 38.0]);
        let centre = Vector2::new(15.0, 15.0);
        let n = window.normal(&x, centre, centre, 7.0, true);
        let mut cost = |x: &Params| window.normal(x, centre, centre, 7.0, false).cost;
        assert!((n.cost - n.cost_prev).abs() < 1e-12 * n.cost);
        for k in 0..NP {
            let h = 1e-6;
            let (mut xp, mut xm) = (x, x);
            xp[k] += h;
            xm[k] -= h;
            let fd = (cost(&xp) - cost(&xm)) / (2.0 * h);
            let an = -2.0 * n.b[k];
            assert!(
                (fd - an).abs() <= 1e-5 * an.abs().max(1.0),
                "param {k}: {an} vs {fd}"
            );
        }
    }

    /// The profile is odd, erf to 7.2e-4, +-1 from 2.4 on with its value
    /// and slope continuous there, and its derivative is its own central
    /// difference (the Jacobian is the cost's) and erf's to 6.2e-3 (near the
    /// end, where it falls to 0 at 2.4 against erf's 3.5e-3).
    #[test]
    fn profile_is_erf() {
        for k in -6000..=6000 {
            let u = k as f64 / 1000.0 + 3e-4;
            let (t, dt) = profile(u);
            assert_eq!(profile(-u).0, -t);
            assert!((t - libm::erf(u)).abs() < 7.3e-4, "erf({u}): {t}");
            let exact = std::f64::consts::FRAC_2_SQRT_PI * (-u * u).exp();
            assert!((dt - exact).abs() < 6.2e-3, "erf'({u}): {dt} vs {exact}");
            let h = 1e-6;
            let fd = (profile(u + h).0 - profile(u - h).0) / (2.0 * h);
            assert!((dt - fd).abs() < 1e-6, "E'({u}): {dt} vs {fd}");
        }
        let (end, slope) = profile(ERF_REACH - 1e-12);
        assert!(
            (end - 1.0).abs() < 1e-9 && slope.abs() < 1e-9,
            "{end} {slope}"
        );
    }

    /// A fit that runs out of steps is reported as not converged, not
    /// returned as a corner (before, the last iterate was taken); with the
    /// usual limit the same start converges.
    #[test]
    fn a_fit_that_does_not_converge_says_so() {
        let truth = Vector2::new(20.2, 19.7);
        let img = corner(truth, 0.3, 1.0, Vector2::zeros());
        let hess = start_hessian(0.35, 1.8);
        let fit = EdgeProblem {
            p0: truth + Vector2::new(0.3, -0.25),
            radius: 6.0,
            noise_sd: 2.0,
            max_move: 1.0,
        };
        let z = Surround::straight(Vector2::zeros());
        assert_eq!(
            fit.run(&img, &hess, &z, 1).unwrap_err(),
            EdgeFail::NotConverged
        );
        let done = fit.run(&img, &hess, &z, MAX_ITERS).expect("converges");
        assert!((done.p - truth).norm() < 0.005);
    }
}
