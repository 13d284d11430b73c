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

mod checkerboard;
mod coverage;
mod optics;
mod rays;
mod sensor;
#[cfg(test)]
mod tests;

use image::GrayImage;
use nalgebra::Point3;
use rand::Rng;
use serde::{Deserialize, Serialize};

pub use self::checkerboard::Checkerboard;
pub(crate) use self::optics::gaussian_kernel;
pub use self::rays::{MAX_RAY_SAMPLES, MAX_SAMPLES_PER_AXIS, RayMap, RenderError};
pub use self::sensor::LinearImage;
use crate::capture::bayer::BayerPattern;
use crate::geometry::Iso3;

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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Integrate each sample's footprint analytically against the board's
    /// edges (exact area coverage for straight edges; default). `false`
    /// colours each sample by its ray's hit point only.
    pub analytic_coverage: bool,
    /// The board's bow `[w_x, w_y]` (m): the printed surface at `z = w_x 4
    /// s (1 - s) + w_y 4 t (1 - t)` in the board frame, `s`, `t` running 0
    /// to 1 over the inner corners (mrcal's two-parameter warp; the
    /// solver's own model in `calibrate::problem`, drawn here apart). Each
    /// ray is intersected with that surface. `[0, 0]`: flat (default).
    pub board_bow_m: [f64; 2],
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            analytic_coverage: true,
            board_bow_m: [0.0; 2],
        }
    }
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
    let mut img = coverage::render_coverage(board, cam_from_board, rays, formation, options);
    optics::blur(&mut img, formation.blur_sigma_px);
    optics::apply_vignetting_and_gains(&mut img, formation);
    img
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
    sensor::add_noise_and_quantise(&linear, formation, seed)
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
