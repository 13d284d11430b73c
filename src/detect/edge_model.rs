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
//! `I(c + d) = (1 + l . (x - x0)) (m + a E(n1 . d / s) E(n2 . d / s))`
//!
//! with `n_k = (cos theta_k, sin theta_k)` the normals of the two edges,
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

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

use super::imgops::FImage;

/// Parameters: `cx, cy, theta1, theta2, s, m, a`.
const NP: usize = 7;
type Params = SVector<f64, NP>;
type Normal = SMatrix<f64, NP, NP>;

/// Largest number of damped Gauss-Newton steps.
const MAX_ITERS: usize = 12;

/// Converged when the corner moves less than this, px.
const TOL_PX: f64 = 1e-3;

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

/// Refines the corner at `p0` (from the saddle fit, whose quadric `hess`
/// gives the edge directions: they are its zero lines) on the unsmoothed
/// image `img`, with a window of radius `radius` px. `noise_sd` is the
/// pixel noise (grey levels) the covariance is scaled by. `None` if the
/// window leaves the image, the fit does not converge, moves more than
/// `max_move` from `p0`, or ends in something that is not an X-corner.
pub(crate) fn refine_edge_model(
    img: &FImage,
    p0: Vector2<f64>,
    hess: &Matrix2<f64>,
    radius: f64,
    noise_sd: f64,
    max_move: f64,
    light: Vector2<f64>,
) -> Option<EdgeFit> {
    let window = Window::new(img, p0, radius + max_move, light)?;
    let (theta1, theta2) = edge_normals(hess)?;
    let mut x = Params::zeros();
    x[0] = p0.x;
    x[1] = p0.y;
    x[2] = theta1;
    x[3] = theta2;
    x[4] = 1.0;
    linear_start(&window, &mut x, radius)?;
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERS {
        // The weights stay centred on the current corner within a step
        // (re-centred after it, as the saddle fit's window is): the fixed
        // point is where the centred window's gradient vanishes.
        let centre = Vector2::new(x[0], x[1]);
        let n = window.normal(&x, centre, radius);
        let mut a = n.a;
        for k in 0..NP {
            a[(k, k)] *= 1.0 + lambda;
        }

        let step = a.cholesky()?.solve(&n.b);
        let trial = x + step;
        let trial_cost = window.cost(&trial, centre, radius);
        if trial_cost.is_finite() && trial_cost <= n.cost {
            x = trial;
            lambda = (lambda * 0.3).max(1e-7);
            if step.fixed_rows::<2>(0).norm() < TOL_PX {
                return finish(&window, &x, p0, radius, noise_sd, max_move);
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e4 {
                break;
            }
        }
    }
    finish(&window, &x, p0, radius, noise_sd, max_move)
}

/// Checks the fitted parameters and computes the corner's covariance.
fn finish(
    window: &Window,
    x: &Params,
    p0: Vector2<f64>,
    radius: f64,
    noise_sd: f64,
    max_move: f64,
) -> Option<EdgeFit> {
    let p = Vector2::new(x[0], x[1]);
    let crossing = (x[2] - x[3]).sin().abs();
    let width_ok = x[4].abs() > WIDTH_RANGE.0 && x[4].abs() < WIDTH_RANGE.1;
    // Half the contrast against the noise: an edge pattern fitted to noise.
    let contrast_ok = x[6].abs() > 3.0 * noise_sd.max(0.5);
    if (p - p0).norm() > max_move || crossing < 0.2 || !width_ok || !contrast_ok {
        return None;
    }
    let (a, b2) = window.information(x, p, radius);
    let ainv = a.try_inverse()?;
    let cov = ainv * b2 * ainv * (noise_sd * noise_sd);
    let cov = cov.fixed_view::<2, 2>(0, 0).into_owned();
    cov.iter()
        .all(|v| v.is_finite())
        .then_some(EdgeFit { p, cov })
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
    let c = Vector2::new(x[0], x[1]);
    let (n1, n2) = (unit(x[2]), unit(x[3]));
    for px in &window.pixels {
        let d = px.0 - c;
        let wt = weight(&d, radius);
        if wt <= 0.0 {
            continue;
        }
        let e = profile(n1.dot(&d) / x[4]).0 * profile(n2.dot(&d) / x[4]).0;
        let row = Vector2::new(px.2, px.2 * e);
        ata += row * row.transpose() * wt;
        atb += row * (px.1 * wt);
    }
    let sol = ata.cholesky()?.solve(&atb);
    x[5] = sol[0];
    x[6] = sol[1];
    Some(())
}

/// The edge profile `erf(u)` and its derivative: a Gaussian-blurred step
/// (the pixel's area adds about 1/12 px^2 to the blur variance).
fn profile(u: f64) -> (f64, f64) {
    // Beyond 4 the profile is +-1 to 2e-8 (most of the window: skip erf).
    if u.abs() > 4.0 {
        return (u.signum(), 0.0);
    }
    (
        libm::erf(u),
        std::f64::consts::FRAC_2_SQRT_PI * (-u * u).exp(),
    )
}

fn unit(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

/// `1 - |d|^4 / R^4` inside the disc of radius `R`, 0 outside: flat over
/// most of the window (the edges far out carry as much as those near the
/// corner), smooth enough at the rim that the fit does not jump as pixels
/// enter and leave it.
fn weight(d: &Vector2<f64>, radius: f64) -> f64 {
    let q = d.norm_squared() / (radius * radius);
    (1.0 - q * q).max(0.0)
}

/// The pixels the fit may use (a disc round the start), each with its
/// centre, value and the fixed light factor `1 + l . (x - x0)`.
struct Window {
    pixels: Vec<(Vector2<f64>, f64, f64)>,
}

/// Normal equations of the weighted fit at one parameter vector.
struct NormalEquations {
    /// `J^T W J`.
    a: Normal,
    /// `J^T W r`, the Gauss-Newton right-hand side.
    b: Params,
    /// `sum w r^2`.
    cost: f64,
}

/// The model at one parameter vector, ready to evaluate pixel by pixel.
struct Model {
    c: Vector2<f64>,
    n: [Vector2<f64>; 2],
    along: [Vector2<f64>; 2],
    s: f64,
    m: f64,
    a: f64,
}

impl Model {
    fn new(x: &Params) -> Model {
        let n = [unit(x[2]), unit(x[3])];
        Model {
            c: Vector2::new(x[0], x[1]),
            along: [Vector2::new(-n[0].y, n[0].x), Vector2::new(-n[1].y, n[1].x)],
            n,
            s: x[4],
            m: x[5],
            a: x[6],
        }
    }

    /// The model's value at pixel `q` under light factor `light`.
    fn value(&self, q: &Vector2<f64>, light: f64) -> f64 {
        let d = q - self.c;
        let e = profile(self.n[0].dot(&d) / self.s).0 * profile(self.n[1].dot(&d) / self.s).0;
        light * (self.m + self.a * e)
    }

    /// The value and its derivatives in the parameters.
    fn jacobian(&self, q: &Vector2<f64>, light: f64) -> (f64, Params) {
        let (d, s) = (q - self.c, self.s);
        let (u1, u2) = (self.n[0].dot(&d) / s, self.n[1].dot(&d) / s);
        let ((t1, dt1), (t2, dt2)) = (profile(u1), profile(u2));
        let e = t1 * t2;
        let la = light * self.a / s;
        // d e / d c = -(dt1 t2 n1 + t1 dt2 n2) / s.
        let dc = -(self.n[0] * (dt1 * t2) + self.n[1] * (t1 * dt2)) * la;
        let jac = Params::from([
            dc.x,
            dc.y,
            la * dt1 * t2 * self.along[0].dot(&d),
            la * t1 * dt2 * self.along[1].dot(&d),
            -la * (dt1 * t2 * u1 + t1 * dt2 * u2),
            light,
            light * e,
        ]);
        (light * (self.m + self.a * e), jac)
    }
}

impl Window {
    fn new(img: &FImage, c: Vector2<f64>, reach: f64, light: Vector2<f64>) -> Option<Window> {
        let r = reach.ceil() as isize;
        let (cx, cy) = (c.x.round() as isize, c.y.round() as isize);
        if cx - r < 0 || cy - r < 0 || cx + r >= img.w as isize || cy + r >= img.h as isize {
            return None;
        }
        let mut pixels = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                let q = Vector2::new(x as f64, y as f64);
                if (q - c).norm() <= reach {
                    pixels.push((q, img.at(x, y) as f64, 1.0 + light.dot(&(q - c))));
                }
            }
        }
        Some(Window { pixels })
    }

    /// The pixels with a positive weight in the window centred on `centre`.
    fn weighted(
        &self,
        centre: Vector2<f64>,
        radius: f64,
    ) -> impl Iterator<Item = (&Vector2<f64>, f64, f64, f64)> {
        self.pixels.iter().filter_map(move |(q, v, light)| {
            let wt = weight(&(q - centre), radius);
            (wt > 0.0).then_some((q, *v, *light, wt))
        })
    }

    /// `sum w r^2` with `r = I - model`.
    fn cost(&self, x: &Params, centre: Vector2<f64>, radius: f64) -> f64 {
        let model = Model::new(x);
        self.weighted(centre, radius)
            .map(|(q, v, light, wt)| wt * (v - model.value(q, light)).powi(2))
            .sum()
    }

    /// The Gauss-Newton normal equations with the weights centred on
    /// `centre`.
    fn normal(&self, x: &Params, centre: Vector2<f64>, radius: f64) -> NormalEquations {
        let model = Model::new(x);
        let mut out = NormalEquations {
            a: Normal::zeros(),
            b: Params::zeros(),
            cost: 0.0,
        };
        for (q, v, light, wt) in self.weighted(centre, radius) {
            let (value, jac) = model.jacobian(q, light);
            let r = v - value;
            out.a.ger(wt, &jac, &jac, 1.0);
            out.b += jac * (r * wt);
            out.cost += wt * r * r;
        }
        out
    }

    /// `J^T W J` and `J^T W^2 J`: the covariance of the fit under white
    /// pixel noise of unit variance is `A^-1 B A^-1`.
    fn information(&self, x: &Params, centre: Vector2<f64>, radius: f64) -> (Normal, Normal) {
        let model = Model::new(x);
        let (mut a, mut b2) = (Normal::zeros(), Normal::zeros());
        for (q, _, light, wt) in self.weighted(centre, radius) {
            let jac = model.jacobian(q, light).1;
            a.ger(wt, &jac, &jac, 1.0);
            b2.ger(wt * wt, &jac, &jac, 1.0);
        }
        (a, b2)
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
        let (w, h) = (41, 41);
        let (n1, n2) = (unit(theta), unit(theta + std::f64::consts::FRAC_PI_2));
        let k = 1.0 / (std::f64::consts::SQRT_2 * blur);
        let mut data = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let q = Vector2::new(
                            x as f64 + (sx as f64 - 1.5) / 4.0,
                            y as f64 + (sy as f64 - 1.5) / 4.0,
                        );
                        let d = q - c;
                        let e = libm::erf(k * n1.dot(&d)) * libm::erf(k * n2.dot(&d));
                        acc += (1.0 + l.dot(&d)) * (100.0 + 40.0 * e);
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
                let fit = refine_edge_model(&img, p0, &hess, radius, 2.0, 1.0, l).expect("fit");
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
        assert!(refine_edge_model(&flat, p0, &hess, 6.0, 2.0, 1.0, Vector2::zeros()).is_none());
        let not_saddle = Matrix2::new(1.0, 0.0, 0.0, 1.0);
        let img = corner(p0, 0.3, 1.0, Vector2::zeros());
        assert!(
            refine_edge_model(&img, p0, &not_saddle, 6.0, 2.0, 1.0, Vector2::zeros()).is_none()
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
        )
        .unwrap();
        let x = Params::from([15.1, 14.8, 0.3, 1.95, 1.1, 99.0, 38.0]);
        let centre = Vector2::new(15.0, 15.0);
        let n = window.normal(&x, centre, 7.0);
        assert!((n.cost - window.cost(&x, centre, 7.0)).abs() < 1e-9 * n.cost);
        for k in 0..NP {
            let h = 1e-6;
            let (mut xp, mut xm) = (x, x);
            xp[k] += h;
            xm[k] -= h;
            let fd = (window.cost(&xp, centre, 7.0) - window.cost(&xm, centre, 7.0)) / (2.0 * h);
            let an = -2.0 * n.b[k];
            assert!(
                (fd - an).abs() <= 1e-5 * an.abs().max(1.0),
                "param {k}: {an} vs {fd}"
            );
        }
    }
}
