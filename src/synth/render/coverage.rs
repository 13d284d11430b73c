//! Board rasterisation by area coverage: each pixel is the mean of its
//! sub-pixel samples, every sample's ray is intersected with the board plane,
//! and its footprint is integrated analytically against the nearest square
//! edge in x and in y (see the [`super`] docs).

use rayon::prelude::*;

use super::{Checkerboard, ImageFormation, LinearImage, RayMap, RenderOptions};
use crate::geometry::Iso3;

/// Pixel rows rendered together (they share the board intersections of the
/// sample rows at their borders).
const BLOCK_ROWS: usize = 8;

/// One axis of the board: the positions of its edges and the class of a
/// coordinate along it.
#[derive(Debug, Clone, Copy)]
struct Axis {
    square: f64,
    inv_square: f64,
    /// Number of inner corners along the axis (squares - 1).
    corners: i64,
    /// Board's outer edges.
    lo: f64,
    hi: f64,
    /// Pattern's outer edges (`-square` and `corners * square`).
    pattern_lo: f64,
    pattern_hi: f64,
    centre: f64,
    inv_extent: f64,
}

/// Class of a coordinate: outside the board.
const OUT: i64 = -2;
/// Class of a coordinate: in the white margin.
const MARGIN: i64 = -1;

impl Axis {
    fn new(corners: usize, square: f64, margin_squares: f64) -> Axis {
        let m = margin_squares.max(0.0) * square;
        let corners = i64::try_from(corners).unwrap_or(i64::MAX / 4);
        let pattern_hi = corners as f64 * square;
        let lo = -square - m;
        let hi = pattern_hi + m;
        Axis {
            square,
            inv_square: 1.0 / square,
            corners,
            lo,
            hi,
            pattern_lo: -square,
            pattern_hi,
            centre: 0.5 * (lo + hi),
            inv_extent: 1.0 / (hi - lo),
        }
    }

    /// `OUT`, `MARGIN`, or the square index `0..=corners` (square `i` spans
    /// `[(i - 1) s, i s]`).
    #[inline]
    fn class(&self, x: f64) -> i64 {
        if !(self.lo..=self.hi).contains(&x) {
            OUT
        } else if x < self.pattern_lo || x > self.pattern_hi {
            MARGIN
        } else {
            (floor_i64(x * self.inv_square) + 1).clamp(0, self.corners)
        }
    }

    /// The edge line nearest to `x`.
    #[inline]
    fn nearest_line(&self, x: f64) -> f64 {
        let k = (x * self.inv_square)
            .round()
            .clamp(-1.0, self.corners as f64);
        let mut best = k * self.square;
        for edge in [self.lo, self.hi] {
            if (x - edge).abs() < (x - best).abs() {
                best = edge;
            }
        }
        best
    }

    /// Classes on the two sides of the nearest edge and the fraction of the
    /// footprint on each, for a footprint whose coordinate along this axis
    /// is `x + s p + t q` with `s, t` uniform in `[-1/2, 1/2]`.
    #[inline]
    fn split(&self, x: f64, p: f64, q: f64) -> ([i64; 2], [f64; 2]) {
        let half = 0.5 * (p + q);
        if half > 0.0 {
            let line = self.nearest_line(x);
            let d = line - x;
            if d.abs() < half {
                let f = sum_of_uniforms_cdf(d, p, q);
                let delta = 1e-7 * self.square;
                return (
                    [self.class(line - delta), self.class(line + delta)],
                    [f, 1.0 - f],
                );
            }
        }
        let c = self.class(x);
        ([c, c], [1.0, 0.0])
    }
}

/// `floor` as an integer, inlined (`f64::floor` is a library call on the
/// baseline x86-64 target). Saturates for huge values; NaN gives 0.
#[inline]
fn floor_i64(t: f64) -> i64 {
    let i = t as i64;
    if (i as f64) > t { i - 1 } else { i }
}

/// `P(s p + t q < z)` for independent `s, t` uniform in `[-1/2, 1/2]`,
/// `p, q >= 0` (the CDF of a trapezoidal density).
#[inline]
fn sum_of_uniforms_cdf(z: f64, p: f64, q: f64) -> f64 {
    let (p, q) = if p >= q { (p, q) } else { (q, p) };
    let outer = 0.5 * (p + q);
    let inner = 0.5 * (p - q);
    if z <= -outer {
        0.0
    } else if z >= outer {
        1.0
    } else if q <= 1e-12 * p {
        ((z + 0.5 * p) / p).clamp(0.0, 1.0)
    } else if z < -inner {
        let e = z + outer;
        e * e / (2.0 * p * q)
    } else if z <= inner {
        (z + 0.5 * p) / p
    } else {
        let e = outer - z;
        1.0 - e * e / (2.0 * p * q)
    }
}

/// Everything about one render that is fixed across pixels.
struct Scene {
    /// Rows of `board_from_cam`'s rotation.
    rot: [[f64; 3]; 3],
    /// Camera centre in board coordinates.
    origin: [f64; 3],
    /// The camera sees the printed side (it is on the board's `-z` side).
    front: bool,
    x: Axis,
    y: Axis,
    black: f64,
    white: f64,
    background: f64,
    gradient: f64,
    /// The bow `[w_x, w_y]` (m) of `board`.
    bow: [f64; 2],
    board: Checkerboard,
}

impl Scene {
    fn new(
        board: &Checkerboard,
        cam_from_board: &Iso3,
        f: &ImageFormation,
        bow: [f64; 2],
    ) -> Scene {
        let board_from_cam = cam_from_board.inverse();
        let m = board_from_cam.rotation.to_rotation_matrix().into_inner();
        let o = board_from_cam.translation.vector;
        let rot = [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ];
        let finite = rot.iter().flatten().all(|v| v.is_finite()) && o.iter().all(|v| v.is_finite());
        let or_zero = |v: f64| if v.is_finite() { v } else { 0.0 };
        Scene {
            rot,
            origin: [o.x, o.y, o.z],
            front: finite && board.is_valid() && o.z < 0.0,
            x: Axis::new(board.cols, board.square_m, board.margin_squares),
            y: Axis::new(board.rows, board.square_m, board.margin_squares),
            black: or_zero(f.black_level),
            white: or_zero(f.white_level),
            background: or_zero(f.background_level),
            gradient: or_zero(f.illumination_gradient),
            bow: bow.map(or_zero),
            board: *board,
        }
    }

    /// [`Scene::hit_or_nan`] on the bowed surface: the plane's hit, then
    /// the ray's point at the surface's height there, repeated (the bow is
    /// sub-millimetre: each step shrinks the error by its slope).
    fn hit_bowed(&self, d: &[f32; 3]) -> [f64; 2] {
        let mut p = self.hit_or_nan(d);
        if self.bow == [0.0; 2] || p[0].is_nan() {
            return p;
        }
        let (dx, dy, dz) = (d[0] as f64, d[1] as f64, d[2] as f64);
        let r = &self.rot;
        let bz = r[2][0] * dx + r[2][1] * dy + r[2][2] * dz;
        let bx = r[0][0] * dx + r[0][1] * dy + r[0][2] * dz;
        let by = r[1][0] * dx + r[1][1] * dy + r[1][2] * dz;
        for _ in 0..8 {
            let t = (self.board.bow_height(self.bow, p[0], p[1]) - self.origin[2]) / bz;
            p = [self.origin[0] + t * bx, self.origin[1] + t * by];
        }
        p
    }

    /// The board-plane point `(x, y)` a camera-frame ray hits from the front,
    /// or [`NO_HIT`]. Branch-free so that it vectorises: a missing ray (NaN)
    /// propagates into `bz` and fails the comparison.
    #[inline]
    fn hit_or_nan(&self, d: &[f32; 3]) -> [f64; 2] {
        let (dx, dy, dz) = (d[0] as f64, d[1] as f64, d[2] as f64);
        let r = &self.rot;
        let bz = r[2][0] * dx + r[2][1] * dy + r[2][2] * dz;
        let t = -self.origin[2] / bz;
        let bx = r[0][0] * dx + r[0][1] * dy + r[0][2] * dz;
        let by = r[1][0] * dx + r[1][1] * dy + r[1][2] * dz;
        // The camera is on the -z side, so a ray reaching the plane ahead of
        // the camera goes towards +z.
        if bz > 1e-12 {
            [self.origin[0] + t * bx, self.origin[1] + t * by]
        } else {
            NO_HIT
        }
    }

    /// The level of a pixel whose samples (rows of board points) all hit the
    /// board with no edge within reach of any sample's footprint, else
    /// `None` (the pixel needs per-sample shading). `n >= 2` samples per axis.
    #[inline]
    fn uniform_pixel<'a>(
        &self,
        sample_rows: impl Iterator<Item = &'a [[f64; 2]]>,
        n: usize,
    ) -> Option<f64> {
        let (mut lo, mut hi, mut sum) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], [0.0; 2]);
        for row in sample_rows {
            for p in row {
                if p[0].is_nan() {
                    return None;
                }
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                    sum[k] += p[k];
                }
            }
        }
        // For a locally linear lens the samples' bounding box spans n - 1
        // sample steps per axis and a sample's footprint reaches half a step
        // beyond it; allow a whole step.
        let reach = 1.0 / (n - 1) as f64;
        let mut class = [0i64; 2];
        for (k, axis) in [&self.x, &self.y].into_iter().enumerate() {
            let margin = (hi[k] - lo[k]) * reach;
            let (a, b) = (lo[k] - margin, hi[k] + margin);
            // Along an axis classes are monotonic except that MARGIN and OUT
            // occur on both sides, more than a square apart.
            let span = b - a;
            if span.is_nan() || span >= axis.square {
                return None;
            }
            class[k] = axis.class(a);
            if axis.class(b) != class[k] {
                return None;
            }
        }
        let nn = (n * n) as f64;
        let mean = [sum[0] / nn, sum[1] / nn];
        Some(self.colour(class[0], class[1], self.illumination(mean)))
    }

    /// The lighting factor at board point `p` (linear across the board, so
    /// its mean over a pixel's samples is its value at their mean).
    #[inline]
    fn illumination(&self, p: [f64; 2]) -> f64 {
        if self.gradient == 0.0 {
            return 1.0;
        }
        let xn = (p[0] - self.x.centre) * self.x.inv_extent;
        let yn = (p[1] - self.y.centre) * self.y.inv_extent;
        (1.0 + 0.5 * self.gradient * (xn.clamp(-0.5, 0.5) + yn.clamp(-0.5, 0.5))).max(0.0)
    }

    #[inline]
    fn colour(&self, cx: i64, cy: i64, illum: f64) -> f64 {
        if cx == OUT || cy == OUT {
            self.background
        } else if cx == MARGIN || cy == MARGIN || (cx + cy) & 1 == 1 {
            self.white * illum
        } else {
            self.black * illum
        }
    }

    /// The mean level over a sample cell centred at board point `p` whose
    /// footprint has the edge vectors `a` (one sample step in u) and `b`
    /// (one step in v).
    #[inline]
    fn shade(&self, p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let illum = self.illumination(p);
        let (cx, wx) = self.x.split(p[0], a[0].abs(), b[0].abs());
        let (cy, wy) = self.y.split(p[1], a[1].abs(), b[1].abs());
        if wx[1] == 0.0 && wy[1] == 0.0 {
            return self.colour(cx[0], cy[0], illum);
        }
        let mut sum = 0.0;
        for i in 0..2 {
            if wx[i] == 0.0 {
                continue;
            }
            for j in 0..2 {
                if wy[j] != 0.0 {
                    sum += wx[i] * wy[j] * self.colour(cx[i], cy[j], illum);
                }
            }
        }
        sum
    }
}

/// Central difference of board points where both neighbours exist, else
/// one-sided, else zero.
#[inline]
fn footprint(centre: [f64; 2], minus: [f64; 2], plus: [f64; 2]) -> [f64; 2] {
    match (!minus[0].is_nan(), !plus[0].is_nan()) {
        (true, true) => [0.5 * (plus[0] - minus[0]), 0.5 * (plus[1] - minus[1])],
        (false, true) => [plus[0] - centre[0], plus[1] - centre[1]],
        (true, false) => [centre[0] - minus[0], centre[1] - minus[1]],
        (false, false) => [0.0, 0.0],
    }
}

const NO_HIT: [f64; 2] = [f64::NAN, f64::NAN];

/// Area coverage only: the ideal image of the board (with the illumination
/// gradient), before blur, vignetting, gains and noise.
pub(super) fn render_coverage(
    board: &Checkerboard,
    cam_from_board: &Iso3,
    rays: &RayMap,
    formation: &ImageFormation,
    options: &RenderOptions,
) -> LinearImage {
    let (w, h) = (rays.width as usize, rays.height as usize);
    let n = rays.samples_per_axis as usize;
    let scene = Scene::new(board, cam_from_board, formation, options.board_bow_m);
    let mut data = vec![scene.background as f32; w * h];
    if !scene.front || w == 0 || h == 0 || rays.rays.len() != w * h * n * n {
        return LinearImage {
            width: rays.width,
            height: rays.height,
            data,
        };
    }
    let (wn, hn) = (w * n, h * n);
    let inv_nn = 1.0 / (n * n) as f64;
    data.par_chunks_mut(w * BLOCK_ROWS)
        .enumerate()
        .for_each_init(Vec::new, |pts: &mut Vec<[f64; 2]>, (block, out)| {
            let py0 = block * BLOCK_ROWS;
            let rows = out.len() / w;
            // Sample rows of this block plus one on each side (for the
            // footprints), clamped to the image.
            let s0 = (py0 * n).saturating_sub(1);
            let s1 = ((py0 + rows) * n + 1).min(hn);
            pts.clear();
            pts.extend(
                rays.rays[s0 * wn..s1 * wn]
                    .iter()
                    .map(|d| scene.hit_bowed(d)),
            );
            let samples = SampleRows {
                pts: &pts[..],
                s0,
                wn,
                hn,
                n,
            };
            for (r, out_row) in out.chunks_mut(w).enumerate() {
                let py = py0 + r;
                for (px, value) in out_row.iter_mut().enumerate() {
                    *value = samples.pixel(&scene, px, py, options.analytic_coverage, inv_nn);
                }
            }
        });
    LinearImage {
        width: rays.width,
        height: rays.height,
        data,
    }
}

/// The board points hit by one block's sample rows (plus one sample row on
/// each side, for the footprints), addressed by full-grid sample indices.
struct SampleRows<'a> {
    pts: &'a [[f64; 2]],
    /// The first sample row held.
    s0: usize,
    /// Samples per grid row (`width * n`).
    wn: usize,
    /// Sample rows of the whole grid (`height * n`).
    hn: usize,
    /// Samples per pixel axis.
    n: usize,
}

impl SampleRows<'_> {
    #[inline]
    fn at(&self, sx: usize, sy: usize) -> [f64; 2] {
        self.pts[(sy - self.s0) * self.wn + sx]
    }

    /// The level of pixel `(px, py)`: the uniform fast path where no edge is
    /// near, else the mean (`inv_nn = 1 / n^2`) of its samples' shades.
    #[inline]
    fn pixel(&self, scene: &Scene, px: usize, py: usize, analytic: bool, inv_nn: f64) -> f32 {
        let (n, wn, hn) = (self.n, self.wn, self.hn);
        if n >= 2 {
            let first = (py * n - self.s0) * wn + px * n;
            let cells = (0..n).map(|ky| &self.pts[first + ky * wn..first + ky * wn + n]);
            if let Some(v) = scene.uniform_pixel(cells, n) {
                return v as f32;
            }
        }
        let at = |sx: usize, sy: usize| self.at(sx, sy);
        let mut sum = 0.0;
        for ky in 0..n {
            let sy = py * n + ky;
            for kx in 0..n {
                let sx = px * n + kx;
                let p = at(sx, sy);
                if p[0].is_nan() {
                    sum += scene.background;
                    continue;
                }
                let (a, b) = if analytic {
                    let left = if sx > 0 { at(sx - 1, sy) } else { NO_HIT };
                    let right = if sx + 1 < wn { at(sx + 1, sy) } else { NO_HIT };
                    let up = if sy > 0 { at(sx, sy - 1) } else { NO_HIT };
                    let down = if sy + 1 < hn { at(sx, sy + 1) } else { NO_HIT };
                    (footprint(p, left, right), footprint(p, up, down))
                } else {
                    ([0.0; 2], [0.0; 2])
                };
                sum += scene.shade(p, a, b);
            }
        }
        (sum * inv_nn) as f32
    }
}
