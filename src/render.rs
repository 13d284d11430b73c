//! Honest synthetic images of calibration boards, with exactly known truth.
//!
//! The renderer exists so that the corner detector and the calibration can be
//! tested on captures whose geometry is known exactly. It is built to be
//! geometrically exact *in the mean*: an edge of the board lands in the image
//! exactly where the (true, distorted) lens puts it, to far better than the
//! ~0.02 px the detector has to reach.
//!
//! # Image formation, in order
//!
//! 1. **Area coverage** ([`render_board_linear`]). Every pixel is the mean of
//!    `n x n` sub-pixel samples whose rays come from a [`RayMap`] (the true
//!    lens's unprojection, precomputed once per camera). Each sample's ray is
//!    intersected with the board plane `z = 0` (board frame, see
//!    [`crate::geometry`]), and the sample is coloured by square parity,
//!    white margin or background. By default each sample is not a point but
//!    its own little box: the sample cell's footprint on the board (a
//!    parallelogram from the board coordinates of the neighbouring samples)
//!    is integrated analytically against the nearest board edge in x and in
//!    y. That is exact for a straight edge crossing a sample cell and removes
//!    the `1/(2n)` px staircase bias that plain point samples have on
//!    axis-aligned edges. (Where a cell straddles an x edge *and* a y edge,
//!    the two are treated as independent; that is symmetric about the corner
//!    and so does not move it.) [`RenderOptions::analytic_coverage`] turns
//!    this off for plain point sampling.
//!    Rays that miss the plane, hit it behind the camera, or see the board's
//!    back side (the camera on the board's `+z` side) see the background, as
//!    do samples whose ray is `None` in the ray map.
//!    Uneven lighting ([`ImageFormation::illumination_gradient`]) scales the
//!    board's black and white levels linearly across the board.
//! 2. **Optical blur**: a separable, normalised, sampled Gaussian on the
//!    linear image (half-sample symmetric borders, so the image mean is kept
//!    exactly).
//! 3. **Vignetting**: `1 - vignetting * (r / r_corner)^2` about the image
//!    centre, so `vignetting` is the fractional falloff at the corner.
//! 4. **Bayer** (optional): each pixel keeps only its colour-filter site's
//!    gain-scaled value (`channel_gains`, the sensor's response to a grey
//!    target) — a raw mosaic.
//! 5. **Sensor noise**: additive Gaussian with variance
//!    `noise_sigma^2 + shot_noise * signal` (grey levels).
//! 6. **8-bit quantisation** with rounding and clamping to `0..=255`.
//!
//! Noise is drawn from ChaCha8 streams (one per image row) seeded by one
//! `u64` taken from the caller's `rng`, so a render is deterministic for a
//! given seed, whatever the number of threads.
//!
//! # Conventions
//!
//! [`Checkerboard`] follows [`crate::geometry`]: inner corner `(r, c)` at
//! `(c * square, r * square, 0)`; the square touching corner `(0, 0)` at
//! board `x < 0, y < 0` is black (as on OpenCV's printed boards); a white
//! margin surrounds the pattern; outside the board's outer edge is
//! background. Pixels are `(u, v)` with the origin at the centre of the
//! top-left pixel. [`BayerPattern`]s are named by the top-left 2x2 block
//! read row by row (`Rggb` = `R G / G B`).

use crate::capture::bayer::{BayerPattern, gray_from_raw, quantise};
use crate::geometry::*;
use image::GrayImage;
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The largest number of sub-pixel samples per axis a [`RayMap`] holds
/// (larger requests are clamped to it).
pub const MAX_SAMPLES_PER_AXIS: u32 = 16;

/// The largest number of sub-pixel samples (width * height * n * n) a
/// [`RayMap`] may hold (about 3 GiB of rays).
pub const MAX_RAY_SAMPLES: usize = 1 << 28;

/// Pixel rows rendered together (they share the board intersections of the
/// sample rows at their borders).
const BLOCK_ROWS: usize = 8;

/// A chessboard calibration target.
///
/// `cols x rows` INNER corners, so `(cols + 1) x (rows + 1)` squares of side
/// `square_m`, surrounded by a white margin `margin_squares` squares wide.
/// Board frame as in [`crate::geometry`]: inner corner `(r, c)` at
/// `(c * square_m, r * square_m, 0)`, z into the board. The square at
/// `x in [-square, 0], y in [-square, 0]` is black; square parity alternates
/// from there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Checkerboard {
    /// Inner corners along the board's x axis (per row).
    pub cols: usize,
    /// Inner corners along the board's y axis (per column).
    pub rows: usize,
    /// Side of one square, metres.
    pub square_m: f64,
    /// Width of the white margin around the squares, in squares.
    pub margin_squares: f64,
}

impl Checkerboard {
    /// Board-frame position (metres) of inner corner `(r, c)`.
    pub fn corner_point(&self, r: usize, c: usize) -> Vec3 {
        Vec3::new(c as f64 * self.square_m, r as f64 * self.square_m, 0.0)
    }

    /// Number of inner corners, `rows * cols`.
    pub fn corner_count(&self) -> usize {
        self.rows.saturating_mul(self.cols)
    }

    /// The board's outer edge in board coordinates:
    /// `([x_min, y_min], [x_max, y_max])`, metres (margin included).
    pub fn outer_bounds(&self) -> ([f64; 2], [f64; 2]) {
        let s = self.square_m;
        let m = self.margin_squares.max(0.0) * s;
        (
            [-s - m, -s - m],
            [self.cols as f64 * s + m, self.rows as f64 * s + m],
        )
    }

    /// Whether the board's parameters describe a drawable board (a finite,
    /// positive square and a finite margin).
    pub fn is_valid(&self) -> bool {
        self.square_m.is_finite() && self.square_m > 0.0 && self.margin_squares.is_finite()
    }
}

/// Why a [`RayMap`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// The requested map has more samples than [`MAX_RAY_SAMPLES`].
    #[error(
        "ray map of {width}x{height} pixels with {samples_per_axis}^2 samples each is too large"
    )]
    TooLarge {
        /// Requested width, pixels.
        width: u32,
        /// Requested height, pixels.
        height: u32,
        /// Requested samples per axis (after clamping).
        samples_per_axis: u32,
    },
}

/// The ray (a unit bearing in the camera frame) of every sub-pixel sample of
/// one camera, computed once from the camera's true lens model.
///
/// Sample `(kx, ky)` of pixel `(px, py)` sits at
/// `u = px - 0.5 + (kx + 0.5) / n`, `v = py - 0.5 + (ky + 0.5) / n`
/// (a regular `n x n` grid of sample centres inside each pixel, pixel
/// centres at integer `(u, v)`). Rays are stored as `f32` in one row-major
/// grid of `(width * n) x (height * n)` samples; a sample whose
/// unprojection was `None` (outside the lens's valid region) or not a
/// finite non-zero vector holds no ray.
#[derive(Debug, Clone)]
pub struct RayMap {
    width: u32,
    height: u32,
    samples_per_axis: u32,
    /// Unit bearings; `x` is NaN where there is no ray.
    rays: Vec<[f32; 3]>,
}

impl RayMap {
    /// Precomputes, once per camera, the ray of every sub-pixel sample (sample
    /// centres on a regular `n x n` grid inside each pixel) by calling
    /// `unproject(u, v)` (the TRUE distorted lens's unprojection, returning
    /// `None` outside the lens's valid region). Parallel with rayon.
    ///
    /// `samples_per_axis` is clamped to `1..=`[`MAX_SAMPLES_PER_AXIS`]. A
    /// request larger than [`MAX_RAY_SAMPLES`] yields an empty (0 x 0) map;
    /// use [`RayMap::try_new`] to get the error instead.
    pub fn new(
        width: u32,
        height: u32,
        samples_per_axis: u32,
        unproject: impl Fn(f64, f64) -> Option<[f64; 3]> + Sync,
    ) -> RayMap {
        Self::try_new(width, height, samples_per_axis, unproject).unwrap_or(RayMap {
            width: 0,
            height: 0,
            samples_per_axis: samples_per_axis.clamp(1, MAX_SAMPLES_PER_AXIS),
            rays: Vec::new(),
        })
    }

    /// As [`RayMap::new`], but says so when the map would be too large.
    pub fn try_new(
        width: u32,
        height: u32,
        samples_per_axis: u32,
        unproject: impl Fn(f64, f64) -> Option<[f64; 3]> + Sync,
    ) -> Result<RayMap, RenderError> {
        let n = samples_per_axis.clamp(1, MAX_SAMPLES_PER_AXIS);
        let too_large = RenderError::TooLarge {
            width,
            height,
            samples_per_axis: n,
        };
        let wn = (width as usize)
            .checked_mul(n as usize)
            .ok_or(too_large.clone())?;
        let hn = (height as usize)
            .checked_mul(n as usize)
            .ok_or(too_large.clone())?;
        let total = wn.checked_mul(hn).ok_or(too_large.clone())?;
        if total > MAX_RAY_SAMPLES {
            return Err(too_large);
        }
        let mut rays = vec![[f32::NAN; 3]; total];
        let inv_n = 1.0 / n as f64;
        if wn > 0 {
            rays.par_chunks_mut(wn).enumerate().for_each(|(sy, row)| {
                let v = (sy as f64 + 0.5) * inv_n - 0.5;
                for (sx, ray) in row.iter_mut().enumerate() {
                    let u = (sx as f64 + 0.5) * inv_n - 0.5;
                    if let Some(d) = unproject(u, v).and_then(unit_bearing) {
                        *ray = d;
                    }
                }
            });
        }
        Ok(RayMap {
            width,
            height,
            samples_per_axis: n,
            rays,
        })
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Sub-pixel samples per axis (`n`; `n * n` samples per pixel).
    pub fn samples_per_axis(&self) -> u32 {
        self.samples_per_axis
    }

    /// The `(u, v)` pixel coordinate of sample `(sx, sy)` of the full sample
    /// grid (`sx` in `0..width * n`).
    pub fn sample_position(&self, sx: usize, sy: usize) -> [f64; 2] {
        let inv_n = 1.0 / self.samples_per_axis as f64;
        [
            (sx as f64 + 0.5) * inv_n - 0.5,
            (sy as f64 + 0.5) * inv_n - 0.5,
        ]
    }

    /// The unit bearing of sample `(sx, sy)` of the full sample grid, or
    /// `None` where the lens has no ray (or the index is out of range).
    pub fn ray(&self, sx: usize, sy: usize) -> Option<[f64; 3]> {
        let wn = self.width as usize * self.samples_per_axis as usize;
        if sx >= wn {
            return None;
        }
        let r = self.rays.get(sy.checked_mul(wn)?.checked_add(sx)?)?;
        if r[0].is_nan() {
            None
        } else {
            Some([r[0] as f64, r[1] as f64, r[2] as f64])
        }
    }

    /// Fraction of samples that have a ray.
    pub fn valid_fraction(&self) -> f64 {
        if self.rays.is_empty() {
            return 0.0;
        }
        let valid = self.rays.par_iter().filter(|r| !r[0].is_nan()).count();
        valid as f64 / self.rays.len() as f64
    }
}

/// A finite, non-zero vector normalised to `f32`, else `None`.
fn unit_bearing(d: [f64; 3]) -> Option<[f32; 3]> {
    let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if !norm.is_finite() || norm <= 0.0 {
        return None;
    }
    Some([
        (d[0] / norm) as f32,
        (d[1] / norm) as f32,
        (d[2] / norm) as f32,
    ])
}

/// How the light from the board becomes an 8-bit image (all levels in grey
/// levels of the 8-bit output, before vignetting and gains).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImageFormation {
    /// Standard deviation of the Gaussian optical blur, pixels (0: none).
    pub blur_sigma_px: f64,
    /// Fractional falloff at the image corner (e.g. 0.3); quadratic in the
    /// distance from the image centre.
    pub vignetting: f64,
    /// Additive Gaussian read noise, grey levels (standard deviation).
    pub noise_sigma: f64,
    /// Signal-dependent (shot) noise: its variance is `shot_noise * signal`
    /// grey levels squared (0: none).
    pub shot_noise: f64,
    /// Level of a black square.
    pub black_level: f64,
    /// Level of a white square (and of the margin).
    pub white_level: f64,
    /// Level of everything that is not the board.
    pub background_level: f64,
    /// Uneven lighting across the board: the board's levels are scaled by
    /// `1 + g * (x_n + y_n) / 2` with `x_n, y_n` in `[-1/2, 1/2]` across the
    /// board, i.e. a total swing of `g` along the diagonal.
    pub illumination_gradient: f64,
    /// Produce a raw Bayer mosaic with this layout.
    pub bayer: Option<BayerPattern>,
    /// Red, green, blue sensor response to a grey target, used with `bayer`.
    pub channel_gains: [f64; 3],
}

impl Default for ImageFormation {
    /// An ideal camera: no blur, vignetting, noise or gradient; black 30,
    /// white 220, background 128; grey output.
    fn default() -> Self {
        Self {
            blur_sigma_px: 0.0,
            vignetting: 0.0,
            noise_sigma: 0.0,
            shot_noise: 0.0,
            black_level: 30.0,
            white_level: 220.0,
            background_level: 128.0,
            illumination_gradient: 0.0,
            bayer: None,
            channel_gains: [1.0, 1.0, 1.0],
        }
    }
}

/// Rendering choices that are not part of the camera model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderOptions {
    /// Integrate each sample's footprint analytically against the board's
    /// edges (exact area coverage for straight edges; default). `false`
    /// colours each sample by its ray's hit point only.
    pub analytic_coverage: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            analytic_coverage: true,
        }
    }
}

/// A linear-intensity (float) image in grey levels, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height` values, row by row.
    pub data: Vec<f32>,
}

impl LinearImage {
    /// The value at pixel `(x, y)` (`None` outside the image).
    pub fn get(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.data
            .get(y as usize * self.width as usize + x as usize)
            .copied()
    }

    /// The mean value (0 for an empty image).
    pub fn mean(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().map(|&v| v as f64).sum::<f64>() / self.data.len() as f64
    }

    /// Rounds and clamps to 8 bits (no noise).
    pub fn to_gray(&self) -> GrayImage {
        let bytes = self.data.iter().map(|&v| quantise(v)).collect();
        gray_from_raw(self.width, self.height, bytes)
    }
}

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
}

impl Scene {
    fn new(board: &Checkerboard, cam_from_board: &Iso3, f: &ImageFormation) -> Scene {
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
        }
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
fn render_coverage(
    board: &Checkerboard,
    cam_from_board: &Iso3,
    rays: &RayMap,
    formation: &ImageFormation,
    options: &RenderOptions,
) -> LinearImage {
    let (w, h) = (rays.width as usize, rays.height as usize);
    let n = rays.samples_per_axis as usize;
    let scene = Scene::new(board, cam_from_board, formation);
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
                    .map(|d| scene.hit_or_nan(d)),
            );
            let pts = &pts[..];
            let at = |sx: usize, sy: usize| pts[(sy - s0) * wn + sx];
            for (r, out_row) in out.chunks_mut(w).enumerate() {
                let py = py0 + r;
                for (px, value) in out_row.iter_mut().enumerate() {
                    if n >= 2 {
                        let first = (py * n - s0) * wn + px * n;
                        let cells = (0..n).map(|ky| &pts[first + ky * wn..first + ky * wn + n]);
                        if let Some(v) = scene.uniform_pixel(cells, n) {
                            *value = v as f32;
                            continue;
                        }
                    }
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
                            let (a, b) = if options.analytic_coverage {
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
                    *value = (sum * inv_nn) as f32;
                }
            }
        });
    LinearImage {
        width: rays.width,
        height: rays.height,
        data,
    }
}

/// Half-sample symmetric border index (`-1 -> 0`, `n -> n - 1`).
#[inline]
fn reflect(i: isize, n: usize) -> usize {
    let n2 = 2 * n as isize;
    let m = i.rem_euclid(n2);
    if m < n as isize {
        m as usize
    } else {
        (n2 - 1 - m) as usize
    }
}

/// A normalised, sampled Gaussian of standard deviation `sigma` px.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let radius = (4.0 * sigma).ceil().clamp(1.0, 1000.0) as isize;
    let weights: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = weights.iter().sum();
    weights.iter().map(|w| (w / sum) as f32).collect()
}

/// Separable Gaussian blur in place (mean-preserving borders).
fn blur(img: &mut LinearImage, sigma: f64) {
    if !(sigma.is_finite() && sigma > 0.0) || img.data.is_empty() {
        return;
    }
    let (w, h) = (img.width as usize, img.height as usize);
    let kernel = gaussian_kernel(sigma);
    let radius = (kernel.len() / 2) as isize;
    let mut tmp = vec![0.0f32; w * h];
    // Horizontal pass.
    tmp.par_chunks_mut(w)
        .zip(img.data.par_chunks(w))
        .for_each(|(out, row)| {
            for (x, o) in out.iter_mut().enumerate() {
                let mut acc = 0.0f32;
                for (k, &wk) in kernel.iter().enumerate() {
                    let i = x as isize + k as isize - radius;
                    let j = if i >= 0 && (i as usize) < w {
                        i as usize
                    } else {
                        reflect(i, w)
                    };
                    acc += wk * row[j];
                }
                *o = acc;
            }
        });
    // Vertical pass.
    let src = &tmp;
    img.data.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        out.fill(0.0);
        for (k, &wk) in kernel.iter().enumerate() {
            let j = reflect(y as isize + k as isize - radius, h);
            let row = &src[j * w..(j + 1) * w];
            for (o, &s) in out.iter_mut().zip(row) {
                *o += wk * s;
            }
        }
    });
}

/// Vignetting and (with a Bayer layout) the per-site channel gains.
fn apply_vignetting_and_gains(img: &mut LinearImage, formation: &ImageFormation) {
    let (w, h) = (img.width as usize, img.height as usize);
    if w == 0 {
        return;
    }
    let vig = if formation.vignetting.is_finite() {
        formation.vignetting
    } else {
        0.0
    };
    let gains = formation
        .channel_gains
        .map(|g| if g.is_finite() { g.max(0.0) } else { 1.0 });
    let bayer = formation.bayer;
    if vig == 0.0 && bayer.is_none() {
        return;
    }
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let rc2 = cx * cx + cy * cy;
    let inv_rc2 = if rc2 > 0.0 { 1.0 / rc2 } else { 0.0 };
    img.data.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let dy = y as f64 - cy;
        for (x, v) in row.iter_mut().enumerate() {
            let dx = x as f64 - cx;
            let mut f = (1.0 - vig * (dx * dx + dy * dy) * inv_rc2).max(0.0);
            if let Some(p) = bayer {
                f *= gains[p.channel_at(x as u32, y as u32)];
            }
            *v = (*v as f64 * f) as f32;
        }
    });
}

/// Renders the board without sensor noise or quantisation: area coverage,
/// blur, vignetting and (with `bayer`) the mosaic's gains, as linear grey
/// levels. The exact, noise-free truth of [`render_board_with`].
pub fn render_board_linear(
    board: &Checkerboard,
    cam_from_board: &Iso3,
    rays: &RayMap,
    formation: &ImageFormation,
    options: &RenderOptions,
) -> LinearImage {
    let mut img = render_coverage(board, cam_from_board, rays, formation, options);
    blur(&mut img, formation.blur_sigma_px);
    apply_vignetting_and_gains(&mut img, formation);
    img
}

/// Adds sensor noise (deterministic for the seed) and quantises to 8 bits.
fn add_noise_and_quantise(img: &LinearImage, formation: &ImageFormation, seed: u64) -> GrayImage {
    let w = img.width as usize;
    let read_var = if formation.noise_sigma.is_finite() {
        formation.noise_sigma * formation.noise_sigma
    } else {
        0.0
    };
    let shot = if formation.shot_noise.is_finite() {
        formation.shot_noise.max(0.0)
    } else {
        0.0
    };
    let mut bytes = vec![0u8; img.data.len()];
    if w == 0 {
        return gray_from_raw(img.width, img.height, bytes);
    }
    bytes
        .par_chunks_mut(w)
        .zip(img.data.par_chunks(w))
        .enumerate()
        .for_each(|(y, (out, row))| {
            if read_var == 0.0 && shot == 0.0 {
                for (o, &v) in out.iter_mut().zip(row) {
                    *o = quantise(v);
                }
                return;
            }
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(y as u64);
            for (o, &v) in out.iter_mut().zip(row) {
                let var = read_var + shot * (v as f64).max(0.0);
                let z: f64 = rng.sample(StandardNormal);
                *o = quantise((v as f64 + var.sqrt() * z) as f32);
            }
        });
    gray_from_raw(img.width, img.height, bytes)
}

/// As [`render_board`], with explicit [`RenderOptions`].
pub fn render_board_with(
    board: &Checkerboard,
    cam_from_board: &Iso3,
    rays: &RayMap,
    formation: &ImageFormation,
    options: &RenderOptions,
    rng: &mut impl Rng,
) -> GrayImage {
    let linear = render_board_linear(board, cam_from_board, rays, formation, options);
    let seed: u64 = rng.random();
    add_noise_and_quantise(&linear, formation, seed)
}

/// Renders the board seen by a camera at pose `cam_from_board` (a board
/// point `x_b` maps to `x_cam = cam_from_board * x_b`), through the camera's
/// [`RayMap`]; the image has the ray map's size.
///
/// Area coverage by (analytically box-filtered) supersampling, optical blur
/// on the linear image, vignetting, optional Bayer mosaic, sensor noise and
/// 8-bit quantisation with clamping; see the module docs. Rays that miss the
/// board or see its back side see background. Deterministic for a given
/// `rng` state (one `u64` is drawn from it).
pub fn render_board(
    board: &Checkerboard,
    cam_from_board: &Iso3,
    rays: &RayMap,
    formation: &ImageFormation,
    rng: &mut impl Rng,
) -> GrayImage {
    render_board_with(
        board,
        cam_from_board,
        rays,
        formation,
        &RenderOptions::default(),
        rng,
    )
}

/// The true pixel of every inner corner, row by row (index `r * cols + c`),
/// through `project` (the true lens: a camera-frame point to a pixel, `None`
/// where it has no image). `None` also for every corner when the camera sees
/// the board's back side (as [`render_board`] renders it: background).
pub fn corner_truth(
    board: &Checkerboard,
    cam_from_board: &Iso3,
    project: impl Fn([f64; 3]) -> Option<[f64; 2]>,
) -> Vec<Option<[f64; 2]>> {
    let camera_z = cam_from_board.inverse().translation.vector.z;
    let front = camera_z < 0.0;
    let mut out = Vec::with_capacity(board.corner_count());
    for r in 0..board.rows {
        for c in 0..board.cols {
            let p = cam_from_board * Point3::from(board.corner_point(r, c));
            out.push(if front {
                project([p.x, p.y, p.z])
            } else {
                None
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::bayer::{demosaic_to_gray, demosaic_to_gray_balanced};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const W: u32 = 320;
    const H: u32 = 200;
    const F: f64 = 200.0;
    const CX: f64 = 159.5;
    const CY: f64 = 99.5;
    const K1: f64 = -0.2;

    fn pin_project(p: [f64; 3]) -> Option<[f64; 2]> {
        (p[2] > 1e-9).then(|| [F * p[0] / p[2] + CX, F * p[1] / p[2] + CY])
    }

    fn pin_unproject(u: f64, v: f64) -> Option<[f64; 3]> {
        Some([(u - CX) / F, (v - CY) / F, 1.0])
    }

    fn dist_project(p: [f64; 3]) -> Option<[f64; 2]> {
        if p[2] <= 1e-9 {
            return None;
        }
        let (x, y) = (p[0] / p[2], p[1] / p[2]);
        let r2 = x * x + y * y;
        if 1.0 + 3.0 * K1 * r2 <= 0.0 {
            return None; // beyond the fold of the distortion
        }
        let s = 1.0 + K1 * r2;
        Some([F * x * s + CX, F * y * s + CY])
    }

    /// Inverts `rd = r (1 + k1 r^2)` by Newton; `None` beyond the fold.
    fn dist_unproject(u: f64, v: f64) -> Option<[f64; 3]> {
        let (xd, yd) = ((u - CX) / F, (v - CY) / F);
        let rd = (xd * xd + yd * yd).sqrt();
        if rd == 0.0 {
            return Some([0.0, 0.0, 1.0]);
        }
        let mut r = rd;
        for _ in 0..50 {
            let deriv = 1.0 + 3.0 * K1 * r * r;
            if deriv <= 1e-9 {
                return None;
            }
            let step = (r * (1.0 + K1 * r * r) - rd) / deriv;
            r -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        let residual = r * (1.0 + K1 * r * r) - rd;
        if residual.abs() > 1e-12 || 1.0 + 3.0 * K1 * r * r <= 0.0 {
            return None;
        }
        Some([xd * r / rd, yd * r / rd, 1.0])
    }

    fn board() -> Checkerboard {
        Checkerboard {
            cols: 9,
            rows: 6,
            square_m: 0.02,
            margin_squares: 0.6,
        }
    }

    /// The camera looks at board point `centre` (board frame) from `dist`
    /// along its optical axis, with the board rotated by `rotvec`.
    fn pose_looking_at(rotvec: Vec3, centre: Vec3, dist: f64) -> Iso3 {
        let q = so3_exp(&rotvec);
        let t = Vec3::new(0.0, 0.0, dist) - q * centre;
        Iso3::from_parts(nalgebra::Translation3::from(t), q)
    }

    fn board_centre(b: &Checkerboard) -> Vec3 {
        Vec3::new(
            (b.cols as f64 - 1.0) / 2.0 * b.square_m,
            (b.rows as f64 - 1.0) / 2.0 * b.square_m,
            0.0,
        )
    }

    fn fronto() -> Iso3 {
        let c = board_centre(&board()) + Vec3::new(0.00071, -0.00033, 0.0);
        pose_looking_at(Vec3::zeros(), c, 0.3)
    }

    fn tilted() -> Iso3 {
        pose_looking_at(Vec3::new(0.45, -0.35, 0.2), board_centre(&board()), 0.3)
    }

    fn project_board(
        pose: &Iso3,
        project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
        x: f64,
        y: f64,
    ) -> Option<[f64; 2]> {
        let p = pose * Point3::new(x, y, 0.0);
        project([p.x, p.y, p.z])
    }

    #[derive(Debug, Default)]
    struct EdgeStats {
        mass: Vec<f64>,
        mid_sharp: Vec<f64>,
        mid: Vec<f64>,
        mid8: Vec<f64>,
    }

    impl EdgeStats {
        fn summary(v: &[f64]) -> (f64, f64, f64) {
            let n = v.len().max(1) as f64;
            let mean = v.iter().sum::<f64>() / n;
            let mean_abs = v.iter().map(|e| e.abs()).sum::<f64>() / n;
            let max = v.iter().fold(0.0f64, |m, e| m.max(e.abs()));
            (mean, mean_abs, max)
        }
    }

    /// Measures every board edge line (interior lines x = k s scanned along
    /// image rows, y = j s along image columns) against its true position:
    /// `mass` locates the edge by the integral of the profile (exact for box
    /// filtering), `mid` by the linear-interpolated midpoint crossing.
    fn measure_edges(
        b: &Checkerboard,
        pose: &Iso3,
        project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
        sharp: &LinearImage,
        blurred: &LinearImage,
        blurred8: &GrayImage,
        f: &ImageFormation,
    ) -> EdgeStats {
        let s = b.square_m;
        let mut stats = EdgeStats::default();
        let contrast = f.white_level - f.black_level;
        for axis in 0..2 {
            // axis 0: line x = k s (k in 0..cols), parametrised by y, scanned
            // along image rows; axis 1: line y = j s, scanned along columns.
            let (n_lines, n_other, n_scan) = if axis == 0 {
                (b.cols, b.rows, H)
            } else {
                (b.rows, b.cols, W)
            };
            for k in 0..n_lines {
                let line = k as f64 * s;
                let point = |t: f64| {
                    let (x, y) = if axis == 0 { (line, t) } else { (t, line) };
                    project_board(pose, project, x, y)
                };
                // Scan coordinate (v for axis 0, u for axis 1) along the line.
                let scan = |t: f64| point(t).map(|p| p[1 - axis]);
                let (t_lo, t_hi) = (-s, n_other as f64 * s);
                let (Some(a0), Some(a1)) = (scan(t_lo), scan(t_hi)) else {
                    continue;
                };
                for row in 0..n_scan {
                    let target = row as f64;
                    if (target - a0) * (target - a1) > 0.0 {
                        continue;
                    }
                    // Bisection for the line parameter whose image is on this row.
                    let (mut lo, mut hi) = (t_lo, t_hi);
                    let increasing = a1 > a0;
                    for _ in 0..80 {
                        let mid = 0.5 * (lo + hi);
                        let Some(sv) = scan(mid) else { break };
                        if (sv < target) == increasing {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    let t = 0.5 * (lo + hi);
                    // Away from corners and from the pattern's outer edge.
                    let frac = t / s - (t / s).round();
                    if frac.abs() < 0.3 || t < -0.7 * s || t > (n_other as f64 - 0.3) * s {
                        continue;
                    }
                    let Some(p) = point(t) else { continue };
                    let e_true = p[axis];
                    // Square classes on the low and high side of the line.
                    let j = (t / s).floor() as i64 + 1;
                    let low_black = (k as i64 + j) % 2 == 0;
                    let first = e_true.floor() as i64 - 4;
                    let last = first + 9;
                    if first < 0 || last >= if axis == 0 { W as i64 } else { H as i64 } {
                        continue;
                    }
                    let value = |i: i64| -> [f64; 3] {
                        let (x, y) = if axis == 0 {
                            (i as u32, row)
                        } else {
                            (row, i as u32)
                        };
                        let v = [
                            sharp.get(x, y).map_or(f64::NAN, |v| v as f64),
                            blurred.get(x, y).map_or(f64::NAN, |v| v as f64),
                            blurred8.get_pixel(x, y)[0] as f64,
                        ];
                        // Normalised so that the low side is 0.
                        v.map(|v| {
                            let g = (v - f.black_level) / contrast;
                            if low_black { g } else { 1.0 - g }
                        })
                    };
                    let g: Vec<[f64; 3]> = (first..=last).map(value).collect();
                    // Area: the 6 sharp pixels around the edge.
                    let mass_window = &g[2..8];
                    assert!(
                        mass_window[0][0].abs() < 1e-4 && (mass_window[5][0] - 1.0).abs() < 1e-4,
                        "axis {axis} line {k} row {row}: window ends not saturated: {g:?}"
                    );
                    let mass =
                        (first + 7) as f64 + 0.5 - mass_window.iter().map(|x| x[0]).sum::<f64>();
                    stats.mass.push(mass - e_true);
                    let crossing = |channel: usize| {
                        (0..9).find_map(|i| {
                            let (g0, g1) = (g[i][channel], g[i + 1][channel]);
                            (g0 < 0.5 && g1 >= 0.5)
                                .then(|| (first + i as i64) as f64 + (0.5 - g0) / (g1 - g0))
                        })
                    };
                    for (channel, out) in [&mut stats.mid_sharp, &mut stats.mid, &mut stats.mid8]
                        .into_iter()
                        .enumerate()
                    {
                        if let Some(c) = crossing(channel) {
                            out.push(c - e_true);
                        }
                    }
                }
            }
        }
        stats
    }

    fn check_exactness(
        name: &str,
        pose: &Iso3,
        project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
        rays: &RayMap,
    ) {
        let b = board();
        let f = ImageFormation::default();
        let sharp = render_board_linear(&b, pose, rays, &f, &RenderOptions::default());
        let blur_f = ImageFormation {
            blur_sigma_px: 0.8,
            ..f
        };
        let blurred = render_board_linear(&b, pose, rays, &blur_f, &RenderOptions::default());
        let stats = measure_edges(&b, pose, project, &sharp, &blurred, &blurred.to_gray(), &f);
        let (m_mean, m_abs, m_max) = EdgeStats::summary(&stats.mass);
        let (s_mean, s_abs, s_max) = EdgeStats::summary(&stats.mid_sharp);
        let (c_mean, c_abs, c_max) = EdgeStats::summary(&stats.mid);
        let (q_mean, q_abs, q_max) = EdgeStats::summary(&stats.mid8);
        println!(
            "{name}: {} edge crossings; sharp area-centroid err mean {m_mean:+.5} |.| {m_abs:.5} max {m_max:.5} px; \
             sharp midpoint err mean {s_mean:+.5} |.| {s_abs:.5} max {s_max:.5} px; \
             blurred midpoint err mean {c_mean:+.5} |.| {c_abs:.5} max {c_max:.5} px; \
             blurred 8-bit midpoint mean {q_mean:+.5} |.| {q_abs:.5} max {q_max:.5} px",
            stats.mass.len()
        );
        let count = stats.mass.len();
        assert!(count > 500, "{name}: too few edge crossings measured");
        assert!(
            [&stats.mid_sharp, &stats.mid, &stats.mid8]
                .iter()
                .all(|v| v.len() == count)
        );
        assert!(m_max < 0.01, "{name}: area-coverage edge error {m_max} px");
        assert!(
            m_mean.abs() < 0.002,
            "{name}: mean area edge bias {m_mean} px"
        );
        // Linear interpolation of a sharp (1 px ramp) profile is off by up to
        // ~0.09 px row by row, but not on average.
        assert!(
            s_mean.abs() < 0.02,
            "{name}: sharp midpoint crossing biased"
        );
        assert!(
            c_abs < 0.05 && c_mean.abs() < 0.01,
            "{name}: midpoint crossing off"
        );
        assert!(
            q_abs < 0.05 && q_mean.abs() < 0.01,
            "{name}: 8-bit midpoint crossing off"
        );
    }

    #[test]
    fn edges_are_where_the_pinhole_puts_them() {
        let rays = RayMap::new(W, H, 4, pin_unproject);
        check_exactness("pinhole fronto", &fronto(), &pin_project, &rays);
        check_exactness("pinhole tilted", &tilted(), &pin_project, &rays);
    }

    #[test]
    fn edges_are_where_the_distorted_lens_puts_them() {
        let rays = RayMap::new(W, H, 4, dist_unproject);
        // The image corners are beyond the distortion's fold: no rays there.
        assert!(rays.ray(0, 0).is_none());
        assert!(rays.valid_fraction() > 0.9 && rays.valid_fraction() < 1.0);
        let b = board();
        let wide = pose_looking_at(Vec3::new(-0.3, 0.25, -0.15), board_centre(&b), 0.24);
        check_exactness("k1=-0.2 fronto", &fronto(), &dist_project, &rays);
        check_exactness("k1=-0.2 tilted close", &wide, &dist_project, &rays);
        // Corners without rays render background.
        let f = ImageFormation::default();
        let img = render_board_linear(&b, &wide, &rays, &f, &RenderOptions::default());
        assert_eq!(img.get(0, 0), Some(f.background_level as f32));
    }

    #[test]
    fn point_sampling_has_the_staircase_bias_that_analytic_coverage_removes() {
        // The reason for analytic coverage: on an axis-aligned edge, point
        // samples quantise the edge to 1/n px. (This test fails if the
        // analytic coverage is switched off or broken.)
        let b = board();
        let f = ImageFormation::default();
        let rays = RayMap::new(W, H, 4, pin_unproject);
        let pose = fronto();
        let point = render_board_linear(
            &b,
            &pose,
            &rays,
            &f,
            &RenderOptions {
                analytic_coverage: false,
            },
        );
        let stats = measure_edges(
            &b,
            &pose,
            &pin_project,
            &point,
            &point,
            &point.to_gray(),
            &f,
        );
        let (_, _, max) = EdgeStats::summary(&stats.mass);
        println!("point sampling fronto: max mass edge error {max:.4} px");
        assert!(max > 0.02 && max <= 0.125 + 1e-6);
    }

    #[test]
    fn parity_margin_and_background_are_right() {
        let b = board();
        let f = ImageFormation::default();
        let rays = RayMap::new(W, H, 4, pin_unproject);
        for pose in [fronto(), tilted()] {
            let img = render_board_linear(&b, &pose, &rays, &f, &RenderOptions::default());
            let at = |x: f64, y: f64| {
                let p = project_board(&pose, &pin_project, x, y).expect("in front");
                img.get(p[0].round() as u32, p[1].round() as u32)
                    .expect("in image") as f64
            };
            let s = b.square_m;
            for i in 0..=b.cols {
                for j in 0..=b.rows {
                    let v = at((i as f64 - 0.5) * s, (j as f64 - 0.5) * s);
                    let expect = if (i + j) % 2 == 0 {
                        f.black_level
                    } else {
                        f.white_level
                    };
                    assert_eq!(v, expect, "square ({i}, {j})");
                }
            }
            // The top-left square (x < 0, y < 0 next to corner (0, 0)) is black.
            assert_eq!(at(-0.5 * s, -0.5 * s), f.black_level);
            let m = b.margin_squares * s;
            assert_eq!(at(-s - 0.5 * m, 0.5 * s), f.white_level, "left margin");
            assert_eq!(
                at(3.5 * s, b.rows as f64 * s + 0.5 * m),
                f.white_level,
                "bottom margin"
            );
            assert_eq!(
                at(-s - m - 0.01, 0.5 * s),
                f.background_level,
                "beyond the board"
            );
            assert_eq!(
                at(2.5 * s, -s - m - 0.01),
                f.background_level,
                "beyond the top"
            );
        }
    }

    #[test]
    fn area_coverage_is_exact() {
        let b = board();
        let f = ImageFormation::default();
        let n = 4;
        let rays = RayMap::new(W, H, n, pin_unproject);
        let d = 0.3;
        let s = b.square_m;
        // Edge x = 0 at u = 99.8 (30% into pixel 100); row v = 100 through the
        // middle of square row j = 1 (y in [0, s]).
        let tx = (99.8 - CX) * d / F;
        let ty = (100.0 - CY) * d / F - 0.5 * s;
        let pose = Iso3::translation(tx, ty, d);
        // Left of the edge: square (0, 1), white; right: (1, 1), black.
        let expect = 0.3 * f.white_level + 0.7 * f.black_level;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let analytic = render_board_linear(&b, &pose, &rays, &f, &RenderOptions::default());
        let img8 = render_board(&b, &pose, &rays, &f, &mut rng);
        assert_eq!(img8.get_pixel(106, 100)[0], 30, "inside a black square");
        assert_eq!(analytic.get(106, 100), Some(30.0));
        let got = analytic.get(100, 100).expect("pixel") as f64;
        println!("straddling pixel: analytic {got:.4}, expected {expect:.4}");
        assert!((got - expect).abs() < 1e-3 * (f.white_level - f.black_level));
        assert!((img8.get_pixel(100, 100)[0] as f64 - expect).abs() <= 0.5 + 1e-3);
        let point = render_board_linear(
            &b,
            &pose,
            &rays,
            &f,
            &RenderOptions {
                analytic_coverage: false,
            },
        );
        let got = point.get(100, 100).expect("pixel") as f64;
        let tol = (f.white_level - f.black_level) / (n * n) as f64;
        println!("straddling pixel: point samples {got:.4}, tolerance {tol:.2}");
        assert!((got - expect).abs() <= tol);
    }

    #[test]
    fn blur_keeps_the_mean() {
        let b = board();
        let rays = RayMap::new(W, H, 2, pin_unproject);
        let sharp_f = ImageFormation::default();
        let blur_f = ImageFormation {
            blur_sigma_px: 1.5,
            ..sharp_f
        };
        let sharp = render_board_linear(&b, &tilted(), &rays, &sharp_f, &RenderOptions::default());
        let blurred = render_board_linear(&b, &tilted(), &rays, &blur_f, &RenderOptions::default());
        let (m0, m1) = (sharp.mean(), blurred.mean());
        println!("mean sharp {m0:.5}, blurred {m1:.5}");
        assert!((m0 - m1).abs() < 1e-4 * m0);
        let changed = sharp
            .data
            .iter()
            .zip(&blurred.data)
            .filter(|(a, b)| (*a - *b).abs() > 5.0)
            .count();
        assert!(
            changed > 1000,
            "blur did nothing ({changed} pixels changed)"
        );
    }

    fn std_dev(img: &GrayImage) -> (f64, f64) {
        let v: Vec<f64> = img.pixels().map(|p| p[0] as f64).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        (mean, var.sqrt())
    }

    /// A pose from which the camera sees the back of the board (it is on the
    /// board's +z side, the board in front of it).
    fn from_behind() -> Iso3 {
        let b = board();
        pose_looking_at(
            Vec3::new(0.0, std::f64::consts::PI, 0.0),
            board_centre(&b),
            0.3,
        )
    }

    #[test]
    fn noise_has_the_configured_sigma() {
        let b = board();
        let rays = RayMap::new(W, H, 1, pin_unproject);
        let f = ImageFormation {
            noise_sigma: 4.0,
            background_level: 128.0,
            ..ImageFormation::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mean, sd) = std_dev(&render_board(&b, &from_behind(), &rays, &f, &mut rng));
        let expect = (16.0f64 + 1.0 / 12.0).sqrt();
        println!("read noise: mean {mean:.3}, sd {sd:.4} (expected {expect:.4})");
        assert!((sd - expect).abs() < 0.1 * expect && (mean - 128.0).abs() < 0.1);
        let f = ImageFormation {
            shot_noise: 0.64,
            background_level: 100.0,
            ..ImageFormation::default()
        };
        let (mean, sd) = std_dev(&render_board(&b, &from_behind(), &rays, &f, &mut rng));
        println!("shot noise: mean {mean:.3}, sd {sd:.4} (expected 8)");
        assert!((sd - 8.0).abs() < 0.8 && (mean - 100.0).abs() < 0.2);
    }

    #[test]
    fn deterministic_for_a_seed() {
        let b = board();
        let rays = RayMap::new(W, H, 2, dist_unproject);
        let f = ImageFormation {
            blur_sigma_px: 0.7,
            vignetting: 0.3,
            noise_sigma: 2.0,
            shot_noise: 0.05,
            illumination_gradient: 0.2,
            ..ImageFormation::default()
        };
        let render = |seed| {
            render_board(
                &b,
                &tilted(),
                &rays,
                &f,
                &mut ChaCha8Rng::seed_from_u64(seed),
            )
        };
        let (a, a2, c) = (render(7), render(7), render(8));
        assert_eq!(a, a2);
        let differ = a.pixels().zip(c.pixels()).filter(|(x, y)| x != y).count();
        assert!(
            differ > (W * H / 2) as usize,
            "different seeds, {differ} pixels differ"
        );
    }

    #[test]
    fn every_cfa_site_holds_its_channel() {
        let b = board();
        let rays = RayMap::new(W, H, 1, pin_unproject);
        let gains = [0.5, 1.0, 0.8];
        let expect = [100u8, 200, 160];
        let mut seen = Vec::new();
        for pattern in BayerPattern::ALL {
            let f = ImageFormation {
                background_level: 200.0,
                bayer: Some(pattern),
                channel_gains: gains,
                ..ImageFormation::default()
            };
            let raw = render_board(
                &b,
                &from_behind(),
                &rays,
                &f,
                &mut ChaCha8Rng::seed_from_u64(0),
            );
            for (x, y, p) in raw.enumerate_pixels() {
                assert_eq!(
                    p[0],
                    expect[pattern.channel_at(x, y)],
                    "{pattern:?} at ({x}, {y})"
                );
            }
            let block = [
                raw.get_pixel(0, 0)[0],
                raw.get_pixel(1, 0)[0],
                raw.get_pixel(0, 1)[0],
                raw.get_pixel(1, 1)[0],
            ];
            seen.push(block);
        }
        assert_eq!(
            seen,
            vec![
                [100, 200, 200, 160],
                [160, 200, 200, 100],
                [200, 100, 160, 200],
                [200, 160, 100, 200]
            ]
        );
    }

    #[test]
    fn demosaiced_mosaic_matches_the_grey_render() {
        let b = board();
        let rays = RayMap::new(W, H, 4, dist_unproject);
        let gains = [0.62, 1.0, 0.81];
        let grey_f = ImageFormation {
            blur_sigma_px: 0.6,
            vignetting: 0.2,
            illumination_gradient: 0.15,
            ..ImageFormation::default()
        };
        let pose = tilted();
        let grey = render_board(&b, &pose, &rays, &grey_f, &mut ChaCha8Rng::seed_from_u64(0));
        for pattern in BayerPattern::ALL {
            let f = ImageFormation {
                bayer: Some(pattern),
                channel_gains: gains,
                ..grey_f
            };
            let raw = render_board(&b, &pose, &rays, &f, &mut ChaCha8Rng::seed_from_u64(0));
            let demosaiced = demosaic_to_gray_balanced(&raw, pattern, gains);
            let (mut flat_sum, mut flat_n, mut all_sum) = (0.0, 0usize, 0.0);
            for (x, y, p) in grey.enumerate_pixels() {
                let diff = (p[0] as f64 - demosaiced.get_pixel(x, y)[0] as f64).abs();
                all_sum += diff;
                // "Away from edges": the grey render is flat within 2 levels
                // over the 5x5 neighbourhood.
                let (x0, y0) = (x.saturating_sub(2), y.saturating_sub(2));
                let (x1, y1) = ((x + 2).min(W - 1), (y + 2).min(H - 1));
                let mut lo = 255u8;
                let mut hi = 0u8;
                for yy in y0..=y1 {
                    for xx in x0..=x1 {
                        let g = grey.get_pixel(xx, yy)[0];
                        lo = lo.min(g);
                        hi = hi.max(g);
                    }
                }
                if hi - lo <= 2 {
                    flat_sum += diff;
                    flat_n += 1;
                }
            }
            let flat = flat_sum / flat_n as f64;
            let all = all_sum / (W * H) as f64;
            println!(
                "{pattern:?}: mean |demosaic - grey| {flat:.3} away from edges ({flat_n} px), {all:.3} overall"
            );
            assert!(flat_n > 20_000 && flat < 1.0 && all < 3.0);
        }
        // With unit gains the plain demosaic is the balanced one.
        let f = ImageFormation {
            bayer: Some(BayerPattern::Grbg),
            ..grey_f
        };
        let raw = render_board(&b, &pose, &rays, &f, &mut ChaCha8Rng::seed_from_u64(0));
        assert_eq!(
            demosaic_to_gray(&raw, BayerPattern::Grbg),
            demosaic_to_gray_balanced(&raw, BayerPattern::Grbg, [1.0; 3])
        );
        assert!(demosaic_to_gray(&GrayImage::new(0, 0), BayerPattern::Rggb).is_empty());
        assert_eq!(
            demosaic_to_gray(&GrayImage::new(1, 1), BayerPattern::Rggb).dimensions(),
            (1, 1)
        );
    }

    #[test]
    fn the_back_of_the_board_and_missing_rays_are_background() {
        let b = board();
        let f = ImageFormation::default();
        let rays = RayMap::new(W, H, 2, pin_unproject);
        let back = render_board_linear(&b, &from_behind(), &rays, &f, &RenderOptions::default());
        assert!(back.data.iter().all(|&v| v == 128.0));
        // ... although the board is in front of the camera.
        let centre = from_behind() * Point3::from(board_centre(&b));
        assert!(centre.z > 0.0);
        assert!(
            corner_truth(&b, &from_behind(), pin_project)
                .iter()
                .all(Option::is_none)
        );
        // No rays left of u = 100: background there, the board elsewhere.
        let partial = RayMap::new(W, H, 2, |u, v| {
            (u >= 99.5).then(|| [(u - CX) / F, (v - CY) / F, 1.0])
        });
        let near = Iso3::translation(-0.09, -0.05, 0.1); // the board fills the view
        let img = render_board_linear(&b, &near, &partial, &f, &RenderOptions::default());
        for y in 0..H {
            for x in 0..100 {
                assert_eq!(img.get(x, y), Some(128.0));
            }
        }
        let full = render_board_linear(&b, &near, &rays, &f, &RenderOptions::default());
        // Identical where all neighbours have rays; at the boundary column
        // the footprints are one-sided.
        assert!((0..H).all(|y| (101..W).all(|x| img.get(x, y) == full.get(x, y))));
        assert!((0..H).all(|y| {
            let (a, b) = (
                img.get(100, y).unwrap_or(0.0),
                full.get(100, y).unwrap_or(0.0),
            );
            (a - b).abs() < 0.5
        }));
        assert!((0..H).any(|y| (0..100).any(|x| full.get(x, y) != Some(128.0))));
    }

    #[test]
    fn corner_truth_matches_the_projection_and_the_image() {
        let b = board();
        let f = ImageFormation::default();
        let rays = RayMap::new(W, H, 4, pin_unproject);
        let pose = fronto();
        let truth = corner_truth(&b, &pose, pin_project);
        assert_eq!(truth.len(), b.rows * b.cols);
        let img = render_board_linear(&b, &pose, &rays, &f, &RenderOptions::default());
        for r in 0..b.rows {
            for c in 0..b.cols {
                let p = truth[r * b.cols + c].expect("visible");
                let q = project_board(
                    &pose,
                    &pin_project,
                    c as f64 * b.square_m,
                    r as f64 * b.square_m,
                )
                .expect("visible");
                assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12);
                // The square up and left of corner (r, c) is square (c, r):
                // black iff r + c is even (identity rotation: image axes are
                // board axes).
                let (u, v) = (p[0].round() as u32, p[1].round() as u32);
                let ul = img.get(u - 4, v - 4).expect("in image") as f64;
                let ur = img.get(u + 4, v - 4).expect("in image") as f64;
                let ll = img.get(u - 4, v + 4).expect("in image") as f64;
                let expect_ul = if (r + c) % 2 == 0 {
                    f.black_level
                } else {
                    f.white_level
                };
                let other = f.black_level + f.white_level - expect_ul;
                assert_eq!((ul, ur, ll), (expect_ul, other, other), "corner ({r}, {c})");
            }
        }
        let dist = corner_truth(&b, &tilted(), dist_project);
        assert!(dist.iter().all(Option::is_some));
    }

    #[test]
    fn vignetting_falls_off_to_the_corner() {
        let rays = RayMap::new(W, H, 1, pin_unproject);
        let f = ImageFormation {
            vignetting: 0.3,
            background_level: 200.0,
            ..ImageFormation::default()
        };
        let img = render_board_linear(
            &board(),
            &from_behind(),
            &rays,
            &f,
            &RenderOptions::default(),
        );
        let corner = img.get(0, 0).unwrap_or(0.0) as f64;
        let centre = img.get(160, 100).unwrap_or(0.0) as f64;
        assert!((corner - 140.0).abs() < 1e-3, "corner {corner}");
        assert!(centre > 199.99 && centre <= 200.0, "centre {centre}");
    }

    #[test]
    fn bad_input_does_not_panic() {
        let rays = RayMap::new(8, 8, 0, |_, _| Some([f64::NAN, 0.0, 1.0]));
        assert_eq!(rays.samples_per_axis(), 1);
        assert_eq!(rays.valid_fraction(), 0.0);
        let huge = RayMap::try_new(u32::MAX, u32::MAX, 16, pin_unproject);
        assert!(matches!(huge, Err(RenderError::TooLarge { .. })));
        assert_eq!(RayMap::new(u32::MAX, 2, 16, pin_unproject).width(), 0);
        let bad_board = Checkerboard {
            cols: 3,
            rows: 3,
            square_m: f64::NAN,
            margin_squares: -1.0,
        };
        let f = ImageFormation {
            blur_sigma_px: f64::INFINITY,
            noise_sigma: f64::NAN,
            vignetting: 5.0,
            ..ImageFormation::default()
        };
        let rays = RayMap::new(16, 16, 2, pin_unproject);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let img = render_board(&bad_board, &fronto(), &rays, &f, &mut rng);
        assert_eq!(img.dimensions(), (16, 16));
        let empty = RayMap::new(0, 0, 2, pin_unproject);
        assert!(render_board(&board(), &fronto(), &empty, &f, &mut rng).is_empty());
    }
}
