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
//! `u_k = (n_k . d + kappa_k / 2 (t_k . d)^2) / s`
//!
//! with `n_k = (cos theta_k, sin theta_k)` the normals of the two edges,
//! `t_k = (-sin theta_k, cos theta_k)` their directions, `kappa_k` their
//! curvatures in the image, held fixed at the board's lines through the
//! neighbouring corners ([`super::board_lines`]),
//! `E = erf` the profile of a Gaussian-blurred step of width `s` (blur and
//! pixel area), `m` the mean level, `a` half the contrast, and `l` the
//! relative light gradient (light multiplies reflectance), held fixed at
//! the board's light field ([`super::light_field`]): fitted per corner it
//! takes information from the position (measured on the low-contrast
//! renders: 0.071 / 0.063 px free, 0.045 / 0.042 px from the field). Seven
//! parameters, fitted by damped Gauss-Newton (Levenberg-Marquardt) with
//! weights `1 - |d|^2 / R^2` falling to zero at the rim.
//!
//! Unbiased by symmetry: a blurred X-corner is even under point reflection
//! about `c`, and so is the edge term of the model; whatever profile error
//! is left (tanh for the true blur, the product form for non-orthogonal
//! edges) is even too, and its correlation with the odd derivative of the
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
//! part up. Fitted per corner, the curvatures take information from the
//! position (their derivative is odd too: RMS 0.018 -> 0.026 px on the
//! normal-light renders); from the board's lines they cost nothing.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

use super::board_lines::BoardLine;
use super::imgops::FImage;

/// Parameters: `cx, cy, theta1, theta2, s, m, a`.
const NP: usize = 7;
type Params = SVector<f64, NP>;
type Normal = SMatrix<f64, NP, NP>;

/// Entries of the upper triangle of a `NP x NP` matrix.
const NT: usize = NP * (NP + 1) / 2;

/// Largest number of damped Gauss-Newton steps.
pub(crate) const MAX_ITERS: usize = 12;

/// Converged when the corner moves less than this, px (0.01 px saved 25 %
/// of the edge model's instructions on the 320x200 renders but moved their
/// RMS from 0.0183 to 0.0185 px: kept).
const TOL_PX: f64 = 1e-3;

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
}

/// What the board round a corner says, held fixed in the corner's fit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Surround {
    /// Relative light gradient `grad L / L` at the corner, 1/px
    /// ([`super::light_field`]).
    pub light: Vector2<f64>,
    /// The board's row and column lines through the corner, if known
    /// (their curvatures bend the model's edges); straight edges if not.
    pub lines: Option<[BoardLine; 2]>,
}

impl Surround {
    /// Straight edges under the light gradient `light`.
    #[cfg(test)]
    fn straight(light: Vector2<f64>) -> Self {
        Surround { light, lines: None }
    }

    /// The curvatures of the edges with normal angles `theta1, theta2`
    /// (signed for each edge's own direction `t_k`): each edge takes the
    /// board line it runs along.
    fn curvatures(&self, theta1: f64, theta2: f64) -> [f64; 2] {
        let Some([l0, l1]) = self.lines else {
            return [0.0; 2];
        };
        let (t1, t2) = (along(theta1), along(theta2));
        let signed = |t: Vector2<f64>, l: &BoardLine| t.dot(&l.tangent).signum() * l.curvature;
        let straight = t1.dot(&l0.tangent).abs() + t2.dot(&l1.tangent).abs();
        let crossed = t1.dot(&l1.tangent).abs() + t2.dot(&l0.tangent).abs();
        match straight >= crossed {
            true => [signed(t1, &l0), signed(t2, &l1)],
            false => [signed(t1, &l1), signed(t2, &l0)],
        }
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
        let kappa = surround.curvatures(theta1, theta2);
        let window =
            Window::new(img, self.p0, reach, surround.light, kappa).ok_or(EdgeFail::Refused)?;
        let mut x = Params::from([self.p0.x, self.p0.y, theta1, theta2, 1.0, 0.0, 0.0]);
        linear_start(&window, &mut x, self.radius).ok_or(EdgeFail::Refused)?;
        let (x, n) = damped_gauss_newton(&window, x, self.radius, max_iters)?;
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
            true => Ok(EdgeFit { p, cov }),
            false => Err(EdgeFail::Refused),
        }
    }
}

/// Levenberg-Marquardt from `x`: the solution and its normal equations
/// (with `J^T W^2 J`), or why not. One pass over the window per step: the
/// trial's normal equations (weights re-centred on the trial corner, as
/// the saddle fit's window is: the fixed point is where the centred
/// window's gradient vanishes) carry its cost under the weights of the
/// step's start, which decides whether the step is taken.
fn damped_gauss_newton(
    window: &Window,
    mut x: Params,
    radius: f64,
    max_iters: usize,
) -> Result<(Params, NormalEquations), EdgeFail> {
    let mut n = window.normal(&x, centre_of(&x), centre_of(&x), radius, false);
    let mut lambda = 1e-3;
    for _ in 0..max_iters {
        let mut a = n.a;
        for k in 0..NP {
            a[(k, k)] *= 1.0 + lambda;
        }
        let step = a.cholesky().ok_or(EdgeFail::Refused)?.solve(&n.b);
        let trial = x + step;
        let last = step.fixed_rows::<2>(0).norm() < TOL_PX;
        let t = window.normal(&trial, centre_of(&trial), centre_of(&x), radius, last);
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

/// The levels `m, a` for the current corner, edges and width, without a
/// light ramp, by weighted linear least squares (the model is linear in
/// them).
fn linear_start(window: &Window, x: &mut Params, radius: f64) -> Option<()> {
    let mut ata = Matrix2::<f64>::zeros();
    let mut atb = Vector2::<f64>::zeros();
    let model = Model::new(x, window);
    let inv_r2 = 1.0 / (radius * radius);
    for k in 0..window.v.len() {
        let d = Vector2::new(window.dx[k] - model.c[0], window.dy[k] - model.c[1]);
        let wt = weight(d.norm_squared() * inv_r2);
        if wt <= 0.0 {
            continue;
        }
        let e = model.edges(d.x, d.y).e;
        let row = Vector2::new(window.light[k], window.light[k] * e);
        ata += row * row.transpose() * wt;
        atb += row * (window.v[k] * wt);
    }
    let sol = ata.cholesky()?.solve(&atb);
    x[5] = sol[0];
    x[6] = sol[1];
    Some(())
}

/// The edge profile `erf(u)` and its derivative `2 / sqrt(pi) exp(-u^2)`:
/// a Gaussian-blurred step (the pixel's area adds about 1/12 px^2 to the
/// blur variance). erf by Abramowitz and Stegun 7.1.26 from the same
/// exponential (absolute error under 1.5e-7, i.e. 1.5e-5 grey levels at a
/// contrast of 200; odd in `u`, so the model stays point-symmetric):
/// libm's erf was 161 M of the edge model's 363 M instructions over 24
/// normal-light 320x200 renders (callgrind); with this, one pass over the
/// window per step and the structure-of-arrays window, 189 M.
#[inline(always)]
fn profile(u: f64) -> (f64, f64) {
    const P: f64 = 0.327_591_1;
    const A: [f64; 5] = [
        0.254_829_592,
        -0.284_496_736,
        1.421_413_741,
        -1.453_152_027,
        1.061_405_429,
    ];
    let au = u.abs();
    // Beyond 4 the profile is +-1 to 2e-8 (most of the window: skip exp).
    if au > 4.0 {
        return (u.signum(), 0.0);
    }
    let g = exp_neg(-u * u);
    let t = 1.0 / (1.0 + P * au);
    let poly = t * (A[0] + t * (A[1] + t * (A[2] + t * (A[3] + t * A[4]))));
    (
        (1.0 - poly * g).copysign(u),
        std::f64::consts::FRAC_2_SQRT_PI * g,
    )
}

/// `exp(x)` for `-16 <= x <= 0`, inlined: `2^k exp(r)` with `|r| <= ln 2 / 2`
/// and `exp(r)` by its Taylor series to `r^8` (relative error under 3e-10).
/// Inlined instead of std's `exp` (a libm call): 189 -> 162 M instructions
/// for the edge model on those renders.
#[inline(always)]
fn exp_neg(x: f64) -> f64 {
    // k = round(x / ln 2) without `round` (a libm call on x86-64): x <= 0.
    let k = (x * std::f64::consts::LOG2_E - 0.5) as i64;
    let r = x - k as f64 * std::f64::consts::LN_2;
    let mut p = 1.0 / 40320.0;
    for c in [5040.0, 720.0, 120.0, 24.0, 6.0, 2.0, 1.0, 1.0] {
        p = p * r + 1.0 / c;
    }
    p * f64::from_bits(((k + 1023) as u64) << 52)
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
        let u1 = (n[0][0] * dx + n[0][1] * dy + hk[0] * along1 * along1) * self.inv_s;
        let u2 = (n[1][0] * dx + n[1][1] * dy + hk[1] * along2 * along2) * self.inv_s;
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
            -(g1 * ed.u[0] + g2 * ed.u[1]),
            light,
            light * ed.e,
        ]
    }
}

/// `acc += w j j^T`, upper triangle row by row.
#[inline(always)]
fn add_outer(acc: &mut [f64; NT], j: &[f64; NP], w: f64) {
    let mut k = 0;
    for r in 0..NP {
        let wr = w * j[r];
        for jc in &j[r..] {
            acc[k] += wr * jc;
            k += 1;
        }
    }
}

/// `acc += w j j^T` for a pixel beyond both edges' profiles, where only
/// the levels `m, a` (the last two parameters) have a derivative.
#[inline(always)]
fn add_outer_levels(acc: &mut [f64; NT], j5: f64, j6: f64, w: f64) {
    acc[NT - 3] += w * j5 * j5;
    acc[NT - 2] += w * j5 * j6;
    acc[NT - 1] += w * j6 * j6;
}

/// The symmetric matrix of an upper triangle stored row by row.
fn symmetric(t: &[f64; NT]) -> Normal {
    let mut m = Normal::zeros();
    let mut k = 0;
    for r in 0..NP {
        for c in r..NP {
            m[(r, c)] = t[k];
            m[(c, r)] = t[k];
            k += 1;
        }
    }
    m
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
        Some(w)
    }

    /// The Gauss-Newton normal equations at `x` with the weights centred
    /// on `centre` (and `J^T W^2 J` if `with_b2`), and the cost under the
    /// weights centred on `prev` too.
    #[inline(never)]
    fn normal(
        &self,
        x: &Params,
        centre: Vector2<f64>,
        prev: Vector2<f64>,
        radius: f64,
        with_b2: bool,
    ) -> NormalEquations {
        let model = Model::new(x, self);
        let inv_r2 = 1.0 / (radius * radius);
        let (oc, op) = (centre - self.origin, prev - self.origin);
        let (mut a, mut b2) = ([0.0; NT], [0.0; NT]);
        let (mut b, mut cost, mut cost_prev) = ([0.0; NP], 0.0, 0.0);
        let pixels = self
            .dx
            .iter()
            .zip(&self.dy)
            .zip(self.v.iter().zip(&self.light));
        for ((&px, &py), (&v, &light)) in pixels {
            let wt = weight(((px - oc.x).powi(2) + (py - oc.y).powi(2)) * inv_r2);
            let wp = weight(((px - op.x).powi(2) + (py - op.y).powi(2)) * inv_r2);
            if wt <= 0.0 && wp <= 0.0 {
                continue;
            }
            let (dx, dy) = (px - model.c[0], py - model.c[1]);
            let ed = model.edges(dx, dy);
            let r = v - light * (model.m + model.a * ed.e);
            cost += wt * r * r;
            cost_prev += wp * r * r;
            if wt <= 0.0 {
                continue;
            }
            if ed.dt[0] == 0.0 && ed.dt[1] == 0.0 {
                // Flat: the same sums as the full outer product, whose
                // other entries are zero (0.7 % of the whole detection on
                // the low-contrast renders).
                let (j5, j6) = (light, light * ed.e);
                add_outer_levels(&mut a, j5, j6, wt);
                b[5] += j5 * (r * wt);
                b[6] += j6 * (r * wt);
                if with_b2 {
                    add_outer_levels(&mut b2, j5, j6, wt * wt);
                }
                continue;
            }
            let jac = model.jacobian(&ed, dx, dy, light);
            add_outer(&mut a, &jac, wt);
            for (bk, jk) in b.iter_mut().zip(&jac) {
                *bk += jk * (r * wt);
            }
            if with_b2 {
                add_outer(&mut b2, &jac, wt * wt);
            }
        }
        NormalEquations {
            a: symmetric(&a),
            b: Params::from(b),
            b2: symmetric(&b2),
            cost,
            cost_prev,
        }
    }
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
        let mut data = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        acc += f(Vector2::new(
                            x as f64 + (sx as f64 - 1.5) / 4.0,
                            y as f64 + (sy as f64 - 1.5) / 4.0,
                        ));
                    }
                }
                data[y * w + x] = (acc / 16.0) as f32;
            }
        }
        FImage { w, h, data }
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

    /// A corner whose two edges are circular arcs (radius 60 and 90 px,
    /// bending opposite ways, as a distorted board's lines do), rendered
    /// by the distance to the circles, not by the model's parabolas: the
    /// straight-edge model is pulled towards the centres of curvature; with
    /// the board lines' curvatures (signed by each line's own direction,
    /// given either way round) the corner is unbiased again.
    #[test]
    fn curved_edges_bias_a_straight_model_and_their_curvature_removes_it() {
        let truth = Vector2::new(20.3, 19.6);
        let (theta, blur) = (0.4, 0.9);
        let (n1, n2) = (unit(theta), unit(theta + std::f64::consts::FRAC_PI_2));
        // Circles tangent to the edges at the corner, centres on the normals.
        let (r1, r2) = (60.0, 90.0);
        let (o1, o2) = (truth - n1 * r1, truth + n2 * r2);
        let k = 1.0 / (std::f64::consts::SQRT_2 * blur);
        let img = render(41, 41, |q| {
            // Signed distances, positive on the side the normals point to.
            let e1 = (q - o1).norm() - r1;
            let e2 = r2 - (q - o2).norm();
            100.0 + 40.0 * libm::erf(k * e1) * libm::erf(k * e2)
        });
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
        };
        let err = (fit(&curved).p - truth).norm();
        assert!(
            err < 0.2 * bias && err < 0.004,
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
        let window = Window::new(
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
        let cost = |x: &Params| window.normal(x, centre, centre, 7.0, false).cost;
        let n = window.normal(&x, centre, centre, 7.0, true);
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

    #[test]
    fn exp_neg_is_exp() {
        for k in 0..=16000 {
            let x = -(k as f64) / 1000.0;
            let rel = (exp_neg(x) - x.exp()).abs() / x.exp();
            assert!(rel < 3e-10, "exp({x}): {rel}");
        }
    }

    /// The fitted profile is erf to 1.5e-7 and odd, and its derivative is
    /// erf's (central differences of libm's erf) up to 4, zero beyond.
    #[test]
    fn profile_is_erf() {
        for k in -600..=600 {
            let u = k as f64 / 100.0 + 0.003;
            let (t, dt) = profile(u);
            assert!((t - libm::erf(u)).abs() < 1.5e-7, "erf({u}): {t}");
            assert_eq!(profile(-u).0, -t);
            let h = 1e-5;
            let fd = (libm::erf(u + h) - libm::erf(u - h)) / (2.0 * h);
            // Beyond 4 the derivative is dropped (under 1.3e-7 there).
            let tol = if u.abs() > 4.0 { 1.3e-7 } else { 1e-8 };
            assert!((dt - fd).abs() < tol, "erf'({u}): {dt} vs {fd}");
        }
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
