//! X-corner primitives: the Hessian saddle response, the ring test that tells
//! an X-corner from an edge, blob or L-corner, and the saddle-point sub-pixel
//! refinement.

use nalgebra::{Matrix2, Matrix6, Vector2, Vector6};

use super::imgops::FImage;

/// A local maximum of the saddle response.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Peak {
    pub x: usize,
    pub y: usize,
    pub response: f32,
}

/// Saddle response `max(0, Ixy^2 - Ixx Iyy)` (minus the Hessian determinant,
/// positive only at saddles) of a smoothed image, and its local maxima in a
/// `(2 nms + 1)^2` window above `threshold`.
pub(crate) fn saddle_peaks(img: &FImage, threshold: f32, nms: usize) -> Vec<Peak> {
    let (w, h) = (img.w, img.h);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    let mut r = vec![0.0f32; w * h];
    let d = &img.data;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            let c = d[i];
            let ixx = d[i + 1] + d[i - 1] - 2.0 * c;
            let iyy = d[i + w] + d[i - w] - 2.0 * c;
            let ixy = 0.25 * (d[i + w + 1] - d[i + w - 1] - d[i - w + 1] + d[i - w - 1]);
            r[i] = (ixy * ixy - ixx * iyy).max(0.0);
        }
    }
    let mut out = Vec::new();
    let n = nms as isize;
    for y in 1..h - 1 {
        'px: for x in 1..w - 1 {
            let v = r[y * w + x];
            if v <= threshold {
                continue;
            }
            for dy in -n..=n {
                let yy = y as isize + dy;
                if yy < 0 || yy >= h as isize {
                    continue;
                }
                for dx in -n..=n {
                    let xx = x as isize + dx;
                    if xx < 0 || xx >= w as isize || (dx == 0 && dy == 0) {
                        continue;
                    }
                    let u = r[yy as usize * w + xx as usize];
                    // Ties broken by scan order so a plateau keeps one peak.
                    if u > v || (u == v && (dy < 0 || (dy == 0 && dx < 0))) {
                        continue 'px;
                    }
                }
            }
            out.push(Peak { x, y, response: v });
        }
    }
    out
}

/// What the ring test measured around a corner.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ring {
    /// The two edge directions through the corner (radians, mod pi).
    pub dirs: [f64; 2],
}

const RING_N: usize = 32;

/// `(cos, sin)` of the ring's sample angles.
static RING: std::sync::LazyLock<[(f64, f64); RING_N]> = std::sync::LazyLock::new(|| {
    std::array::from_fn(|k| {
        let a = k as f64 * std::f64::consts::TAU / RING_N as f64;
        (a.cos(), a.sin())
    })
});

/// Samples a circle of radius `r` around `p`: an X-corner shows exactly two
/// dark and two bright sectors, and opposite samples agree (point symmetry).
/// Returns the edge directions, or `None` if this is not an X-corner.
pub(crate) fn ring_test(img: &FImage, p: Vector2<f64>, r: f64, min_contrast: f32) -> Option<Ring> {
    let mut v = [0.0f32; RING_N];
    for (s, (c, sn)) in v.iter_mut().zip(RING.iter()) {
        *s = img.bilinear(p.x + r * c, p.y + r * sn);
    }
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for &s in &v {
        lo = lo.min(s);
        hi = hi.max(s);
    }
    let contrast = hi - lo;
    if contrast.is_nan() || contrast < min_contrast {
        return None;
    }
    let mean = v.iter().sum::<f32>() / RING_N as f32;
    // Point symmetry: opposite samples of an X-corner have the same colour.
    let asym: f32 = (0..RING_N / 2)
        .map(|k| (v[k] - v[k + RING_N / 2]).abs())
        .sum::<f32>()
        / (RING_N / 2) as f32;
    if asym > 0.3 * contrast {
        return None;
    }
    // Signs with hysteresis: samples near the mean keep the previous sign.
    let band = 0.1 * contrast;
    let start = (0..RING_N).find(|&k| (v[k] - mean).abs() > band)?;
    let mut sign = v[start] > mean;
    let mut changes = 0;
    for t in 1..=RING_N {
        let s = v[(start + t) % RING_N] - mean;
        if s.abs() > band && (s > 0.0) != sign {
            sign = s > 0.0;
            changes += 1;
        }
    }
    if changes != 4 {
        return None;
    }
    // Zero crossings of the raw signs, interpolated.
    let mut cross = Vec::with_capacity(4);
    for k in 0..RING_N {
        let a = v[k] - mean;
        let b = v[(k + 1) % RING_N] - mean;
        if (a > 0.0) != (b > 0.0) && a != b {
            let t = (a / (a - b)) as f64;
            cross.push((k as f64 + t) * std::f64::consts::TAU / RING_N as f64);
        }
    }
    if cross.len() != 4 {
        return None;
    }
    let pi = std::f64::consts::PI;
    let avg_mod_pi = |a: f64, b: f64| {
        // Mean of two angles taken mod pi (doubled-angle average).
        let (s, c) = (
            (2.0 * a).sin() + (2.0 * b).sin(),
            (2.0 * a).cos() + (2.0 * b).cos(),
        );
        (s.atan2(c) / 2.0).rem_euclid(pi)
    };
    Some(Ring {
        dirs: [
            avg_mod_pi(cross[0], cross[2]),
            avg_mod_pi(cross[1], cross[3]),
        ],
    })
}

/// A refined saddle point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Saddle {
    /// The saddle point, pixels.
    pub p: Vector2<f64>,
    /// Standard error of the position from the fit (px): the least-squares
    /// covariance of the gradient terms mapped through the inverse Hessian.
    pub sigma_px: f64,
    /// Weighted RMS residual of the fit (grey levels): `sigma_px /
    /// residual_sd` is the position's standard error per grey level of
    /// noise in the fitted image.
    pub residual_sd: f64,
    /// Hessian of the fitted quadric: its zero lines run along the edges.
    pub hess: Matrix2<f64>,
    /// The relative illumination gradient divided out (per px), if any.
    pub light: Option<Vector2<f64>>,
}

/// Saddle-point refinement: a weighted least-squares fit of the quadric
/// `I = a x^2 + b xy + c y^2 + d x + e y + f` to the smoothed image,
/// sampled (bicubic) on a unit grid centred on the current estimate in a
/// disc of radius `w + 1/2` (weights `(1 - r^2/(w + 1/2)^2)^2`), moving to the quadric's stationary point
/// `-H^-1 (d, e)` until it moves less than 0.003 px. An X-corner's
/// intensity is even under point reflection about the corner, so with a
/// point-symmetric window the fit's gradient terms vanish exactly at the
/// corner, also under perspective and blur: the fixed point is unbiased.
///
/// The window shrinks near the image border (to stay symmetric). `None` if
/// the window would be under 1.5 px, the quadric is not a saddle, or the
/// point moves more than `max_move` from `p0`.
pub(crate) fn refine_saddle(
    img: &FImage,
    p0: Vector2<f64>,
    w: f64,
    light_r: f64,
    max_move: f64,
) -> Option<Saddle> {
    refine_saddle_with(img, p0, w, light_r, max_move, 8, true)
}

/// A quick saddle fit for candidates: at most `iters` steps, bilinear
/// (`fine: false`) or bicubic resampling; the last step's estimate is
/// returned even if it has not converged.
pub(crate) fn quick_saddle(
    img: &FImage,
    p0: Vector2<f64>,
    w: f64,
    max_move: f64,
) -> Option<Vector2<f64>> {
    refine_saddle_with(img, p0, w, 0.0, max_move, 3, false).map(|s| s.p)
}

fn refine_saddle_with(
    img: &FImage,
    p0: Vector2<f64>,
    w: f64,
    light_r: f64,
    max_move: f64,
    iters: usize,
    fine: bool,
) -> Option<Saddle> {
    let mut c = p0;
    let light = (light_r > w)
        .then(|| estimate_light(img, p0, light_r))
        .flatten()
        .map(|g| (p0, g));
    for it in 0..iters {
        let border =
            c.x.min(c.y)
                .min(img.w as f64 - 1.0 - c.x)
                .min(img.h as f64 - 1.0 - c.y);
        let w_eff = w.min(border);
        if !w_eff.is_finite() || w_eff < 1.5 {
            return None;
        }
        let fit = fit_quadric(img, c, w_eff, fine, false, light)?;
        c += fit.step;
        if (c - p0).norm() > max_move {
            return None;
        }
        if !fine && it + 1 == iters {
            return Some(Saddle {
                p: c,
                sigma_px: fit.sigma_px,
                residual_sd: fit.residual_sd,
                hess: fit.hess,
                light: light.map(|l| l.1),
            });
        }
        if fit.step.norm() < 0.003 {
            let fit = fit_quadric(img, c, w_eff, fine, true, light)?;
            return Some(Saddle {
                p: c + fit.step,
                sigma_px: fit.sigma_px,
                residual_sd: fit.residual_sd,
                hess: fit.hess,
                light: light.map(|l| l.1),
            });
        }
    }
    None
}

/// The relative illumination gradient `grad(L) / L` (per px) round `p`,
/// from a point-symmetric window of radius `light_r` (see
/// [`Patch::light_ramp`]); `None` near the border or when it is not
/// measurable.
fn estimate_light(img: &FImage, p: Vector2<f64>, light_r: f64) -> Option<Vector2<f64>> {
    let border =
        p.x.min(p.y)
            .min(img.w as f64 - 2.0 - p.x)
            .min(img.h as f64 - 2.0 - p.y);
    let light_r = light_r.min(border - 1.0);
    if light_r < 2.0 {
        return None;
    }
    // Bilinear samples (all share one sub-pixel phase, so the interpolation
    // kernel is centred on the sample: no first-order shift), every second
    // pixel in larger windows: the light varies slowly.
    let rim = light_r + 0.5;
    let step = if light_r > 5.0 { 2.0 } else { 1.0 };
    let r = (rim / step).floor() as isize;
    // The gradients at the rim need one sample beyond it.
    let reach = rim + step * std::f64::consts::SQRT_2;
    Patch::sample(img, p, r + 1, step, false, reach).light_ramp(r, rim)
}

struct QuadricFit {
    step: Vector2<f64>,
    sigma_px: f64,
    residual_sd: f64,
    hess: Matrix2<f64>,
}

fn fit_quadric(
    img: &FImage,
    c: Vector2<f64>,
    w: f64,
    fine: bool,
    with_sigma: bool,
    light: Option<(Vector2<f64>, Vector2<f64>)>,
) -> Option<QuadricFit> {
    // Samples on a grid centred on the estimate, so the sample set is
    // point-symmetric about it: a fit on the raw pixel grid of an off-centre
    // point is biased because the corner is far from quadratic (and the fine
    // fit resamples bicubically: bilinear resampling pulls the point towards
    // pixel centres).
    let rim = w + 0.5;
    let r = rim.floor() as isize;
    // The light `1 + g . (c - origin + x)` divided out of each sample.
    let (base, g) = match light {
        Some((origin, g)) => (1.0 + g.dot(&(c - origin)), g),
        None => (1.0, Vector2::zeros()),
    };
    let mut ata = Matrix6::<f64>::zeros();
    let mut atb = Vector6::<f64>::zeros();
    let mut samples: Vec<(Vector6<f64>, f64, f64)> =
        Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
    let mut sw = 0.0;
    for iy in -r..=r {
        for ix in -r..=r {
            let (dx, dy) = (ix as f64, iy as f64);
            let d2 = dx * dx + dy * dy;
            if d2 >= rim * rim {
                continue;
            }
            // Weights falling smoothly to zero at the rim.
            let t = 1.0 - d2 / (rim * rim);
            let wt = t * t;
            let v = if fine {
                img.bicubic(c.x + dx, c.y + dy)
            } else {
                img.bilinear(c.x + dx, c.y + dy)
            } as f64
                / (base + g.x * dx + g.y * dy).max(0.1);
            let a = Vector6::new(dx * dx, dx * dy, dy * dy, dx, dy, 1.0);
            ata += a * a.transpose() * wt;
            atb += a * (v * wt);
            sw += wt;
            samples.push((a, v, wt));
        }
    }
    if samples.len() < 10 {
        return None;
    }
    let chol = ata.cholesky()?;
    let q = chol.solve(&atb);
    let hess = Matrix2::new(2.0 * q[0], q[1], q[1], 2.0 * q[2]);
    let det = hess.determinant();
    if det.is_nan() || det >= 0.0 {
        return None;
    }
    let hinv = hess.try_inverse()?;
    let step = -hinv * Vector2::new(q[3], q[4]);
    // The position's standard error, only where it is reported.
    let (sigma_px, residual_sd) = if with_sigma {
        let n = samples.len() as f64;
        let rss: f64 = samples
            .iter()
            .map(|(a, v, wt)| wt * (a.dot(&q) - v).powi(2))
            .sum();
        let var = rss / sw * n / (n - 6.0).max(1.0);
        let cov = chol.inverse() * var;
        let cov_de = Matrix2::new(cov[(3, 3)], cov[(3, 4)], cov[(4, 3)], cov[(4, 4)]);
        let cov_p = hinv * cov_de * hinv.transpose();
        ((0.5 * cov_p.trace()).max(0.0).sqrt(), var.sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    if !(step.x.is_finite() && step.y.is_finite()) {
        return None;
    }
    Some(QuadricFit {
        step,
        sigma_px,
        residual_sd,
        hess,
    })
}

/// Ramps changing the light across the light window by less than this times
/// contrast / mean level are shrunk by it (soft threshold): on evenly lit
/// boards a small ramp estimate is mostly the pattern's own asymmetry (lens
/// curvature, small squares), and a ramp's shift scales with mean / contrast.
const LIGHT_DEADBAND: f64 = 0.05;

/// Intensities resampled on the unit grid `c + (ix, iy)`, `|ix|, |iy| <= r`.
struct Patch {
    r: isize,
    /// Grid spacing, px.
    step: f64,
    v: Vec<f64>,
}

impl Patch {
    /// Samples on the grid `c + step (ix, iy)` within `reach` px of `c`
    /// (0 beyond).
    fn sample(img: &FImage, c: Vector2<f64>, r: isize, step: f64, fine: bool, reach: f64) -> Patch {
        let n = (2 * r + 1) as usize;
        let mut v = Vec::with_capacity(n * n);
        for iy in -r..=r {
            for ix in -r..=r {
                let (dx, dy) = (step * ix as f64, step * iy as f64);
                if dx * dx + dy * dy > reach * reach {
                    v.push(0.0);
                    continue;
                }
                let (x, y) = (c.x + dx, c.y + dy);
                v.push(if fine {
                    img.bicubic(x, y)
                } else {
                    img.bilinear(x, y)
                } as f64);
            }
        }
        Patch { r, step, v }
    }

    fn at(&self, ix: isize, iy: isize) -> f64 {
        let n = 2 * self.r + 1;
        self.v[((iy + self.r) * n + ix + self.r) as usize]
    }

    /// Divides out a local illumination ramp `1 + g . x`. Light multiplies
    /// the board's reflectance, `I(c + x) = L0 (1 + g . x) S(x - delta)`
    /// with `S` even about the corner; to first order the odd part
    /// `O(x) = I(c + x) - I(c - x)` is `(g . x) E(x) - delta . grad E(x)` with
    /// the even part `E(x) = I(c + x) + I(c - x)`. The two are different
    /// functions (a ramp over the whole window against the edges), so a
    /// weighted least-squares fit of `O` on both separates the light from
    /// the displacement, which a quadric's linear terms cannot. `grad E` by
    /// central differences needs the grid one sample beyond `r`.
    fn light_ramp(&self, r: isize, rim: f64) -> Option<Vector2<f64>> {
        debug_assert!(self.r > r);
        let even = |p: &Patch, ix: isize, iy: isize| p.at(ix, iy) + p.at(-ix, -iy);
        let mut ata = nalgebra::Matrix4::<f64>::zeros();
        let mut atb = nalgebra::Vector4::<f64>::zeros();
        let mut rows = Vec::with_capacity(((r + 1) * (2 * r + 1)) as usize);
        let (mut se, mut see) = (0.0, 0.0);
        // Half the point-symmetric window: (ix, iy) with iy > 0, or iy = 0, ix > 0.
        for iy in 0..=r {
            for ix in -r..=r {
                if iy == 0 && ix <= 0 {
                    continue;
                }
                let (dx, dy) = (self.step * ix as f64, self.step * iy as f64);
                let d2 = dx * dx + dy * dy;
                if d2 >= rim * rim {
                    continue;
                }
                let t = 1.0 - d2 / (rim * rim);
                let wt = t * t;
                let e = even(self, ix, iy);
                let h = 0.5 / self.step;
                let gx = h * (even(self, ix + 1, iy) - even(self, ix - 1, iy));
                let gy = h * (even(self, ix, iy + 1) - even(self, ix, iy - 1));
                let o = self.at(ix, iy) - self.at(-ix, -iy);
                let a = nalgebra::Vector4::new(dx * e, dy * e, -gx, -gy);
                ata += a * a.transpose() * wt;
                atb += a * (o * wt);
                rows.push((a, o, wt));
                se += wt * 0.5 * e;
                see += wt * 0.25 * e * e;
            }
        }
        let chol = ata.cholesky()?;
        let sol = chol.solve(&atb);
        // Shrink the ramp by its significance (soft threshold at two
        // standard errors): on evenly lit boards a noisy ramp estimate
        // would only add noise.
        let (mut rss, mut sw, mut n) = (0.0, 0.0, 0.0f64);
        for (a, o, wt) in &rows {
            rss += wt * (a.dot(&sol) - o).powi(2);
            sw += wt;
            n += 1.0;
        }
        let var = rss / sw.max(1e-12) * n / (n - 4.0).max(1.0);
        let cov = chol.inverse() * var;
        let var_g = 0.5 * (cov[(0, 0)] + cov[(1, 1)]);
        let g = Vector2::new(sol[0], sol[1]);
        let g = g * (1.0 - 4.0 * var_g / g.norm_squared().max(1e-300)).max(0.0);
        // And by a dead band on the light change across the window, scaled
        // by contrast / mean level: the shift a ramp causes grows with the
        // mean level over the contrast.
        let mean = se / sw.max(1e-12);
        let contrast = (see / sw.max(1e-12) - mean * mean).max(0.0).sqrt();
        let band = LIGHT_DEADBAND * contrast / mean.abs().max(1e-12);
        let g = g * (1.0 - band / (g.norm() * rim).max(1e-300)).max(0.0);
        // A ramp that would change the light by more than half across the
        // window is not light.
        (g.norm() * rim < 0.5).then_some(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sheared X-corner at a sub-pixel position (64x64 point samples per
    /// pixel), optical blur 0.8 px, then the detector's 1 px smoothing.
    fn x_corner(w: usize, h: usize, p: Vector2<f64>, shear: f64) -> FImage {
        let mut data = vec![0.0f32; w * h];
        let n = 64;
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..n {
                    for sx in 0..n {
                        let u = x as f64 - 0.5 + (sx as f64 + 0.5) / n as f64 - p.x;
                        let v = y as f64 - 0.5 + (sy as f64 + 0.5) / n as f64 - p.y;
                        let a = u + shear * v;
                        acc += if (a > 0.0) == (v > 0.0) { 200.0 } else { 40.0 };
                    }
                }
                data[y * w + x] = acc / (n * n) as f32;
            }
        }
        FImage { w, h, data }.blurred(0.8).blurred(1.0)
    }

    #[test]
    fn saddle_refinement_is_unbiased_on_sheared_corners() {
        for (k, shear) in [0.0, 0.3, -0.5].into_iter().enumerate() {
            let truth = Vector2::new(15.3 + 0.17 * k as f64, 14.71 - 0.11 * k as f64);
            let img = x_corner(31, 31, truth, shear);
            for w in [2.0, 3.0, 5.0] {
                let s = refine_saddle(&img, Vector2::new(15.0, 15.0), w, 0.0, 3.0).unwrap();
                let err = (s.p - truth).norm();
                eprintln!("shear {shear}, window {w}: error {err:.4} px");
                // Residual bias of the quadric model on a sharp corner
                // (largest for the smallest window).
                assert!(err < 0.025, "shear {shear}, window {w}: error {err} px");
            }
            let s = refine_saddle(&img, Vector2::new(15.0, 15.0), 3.0, 0.0, 3.0).unwrap();
            assert!(s.sigma_px.is_finite() && s.sigma_px >= 0.0);
            let ring = ring_test(&img, s.p, 3.0, 10.0).expect("ring test accepts an X-corner");
            let d = (ring.dirs[0] - ring.dirs[1]).abs();
            assert!(d > 0.5 && d < 2.7, "edge directions {:?}", ring.dirs);
        }
    }

    #[test]
    fn ring_test_rejects_edges_and_blobs() {
        let (w, h) = (21, 21);
        let edge = FImage {
            w,
            h,
            data: (0..w * h)
                .map(|i| if i % w < 10 { 30.0 } else { 220.0 })
                .collect(),
        };
        assert!(ring_test(&edge, Vector2::new(10.0, 10.0), 3.0, 10.0).is_none());
        let blob = FImage {
            w,
            h,
            data: (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64 - 10.0, (i / w) as f64 - 10.0);
                    if x * x + y * y < 9.0 { 30.0 } else { 220.0 }
                })
                .collect(),
        };
        assert!(ring_test(&blob, Vector2::new(10.0, 10.0), 3.0, 10.0).is_none());
        // An L-corner (one dark quadrant) fails the symmetry test.
        let l = FImage {
            w,
            h,
            data: (0..w * h)
                .map(|i| {
                    if i % w < 10 && i / w < 10 {
                        30.0
                    } else {
                        220.0
                    }
                })
                .collect(),
        };
        assert!(ring_test(&l, Vector2::new(9.5, 9.5), 3.0, 10.0).is_none());
    }
}
