//! Chessboard and ChArUco corner detection (pure Rust, no OpenCV).
//!
//! # Pipeline
//! 1. **Candidates.** The image is smoothed (Gaussian, [`DetectOptions::smooth_sigma`])
//!    and the saddle response `max(0, Ixy^2 - Ixx Iyy)` (minus the Hessian
//!    determinant) is taken; its local maxima pass a ring test (a circle of
//!    samples must show two dark and two bright sectors, point-symmetric),
//!    which also gives each candidate its two edge directions. Chessboards in
//!    images larger than [`DetectOptions::pyramid_above`] px are first
//!    looked for with candidates at half resolution, then at full resolution;
//!    all refinement is at full resolution.
//! 2. **Lattice.** From a seed, a 3x3 lattice along the seed's edges grows
//!    a line at a time (quadratic extrapolation follows perspective and
//!    strong lens curvature). On chessboards every new line must be complete
//!    and keep the square-colour alternation, so false corners on the
//!    background cannot join; a corner the candidate stage missed is probed
//!    directly with the saddle fit.
//! 3. **Size and order.** The lattice must cover the expected `cols x rows`
//!    inner corners (either way round; a surplus border line is trimmed only
//!    when it is much weaker than the board's corners, i.e. clutter: a board
//!    given smaller than the printed one is not found). Corners are ordered row by row along the
//!    board's columns, id `r * cols + c`, with the handedness of a board seen
//!    from its front. The origin is fixed by the square colour: the square
//!    between corners 0 and `cols + 1` is black (as [`crate::synth::render`] and
//!    OpenCV's printed boards have it). That decides between the two
//!    180-degree-related orders only when `cols + rows` is odd; when it is
//!    even (e.g. 7x5) both orders have a black first square and the origin
//!    is chosen by image direction instead (row 0 runs as much to the right
//!    in the image as possible), which is consistent across views only while
//!    the board is not turned more than 90 degrees; [`Detection::origin`]
//!    says which rule was used.
//! 4. **Refinement.** Each corner is refined by a saddle-point fit: a
//!    quadric `a x^2 + b xy + c y^2 + d x + e y + f` fitted (weights
//!    `(1 - r^2/R^2)^2`) to the smoothed intensity, resampled bicubically on
//!    a unit grid centred on the current estimate, and the estimate moved to
//!    the quadric's stationary point until it stops. An X-corner is even
//!    under point reflection about its centre, also under perspective and
//!    blur, so with the point-symmetric sample grid the linear terms vanish
//!    at the corner; what remains is the quadric's misfit, under 0.025 px on
//!    a sharp synthetic corner. The window radius adapts to the local square
//!    size ([`DetectOptions::window_frac`] of the distance to the nearest
//!    neighbour, within [`DetectOptions::min_window`] ..
//!    [`DetectOptions::max_window`]; small windows were the most accurate
//!    on the synthetic and the real sets). Only a patch round each corner is
//!    smoothed at full resolution. A corner whose refinement fails is kept
//!    at its previous position with `refined: unrefined` and a low weight;
//!    corners are never dropped silently. Uneven light (opt-in,
//!    [`DetectOptions::light_ramp`]): light multiplies
//!    the pattern, `I = L0 (1 + g . x) S(x - delta)`, and a ramp `g` would
//!    move the quadric's stationary point by about `H^-1 g f`. Before the
//!    fit the ramp is measured round the corner (a window of 0.65 x the
//!    neighbour distance, at most 12 px) from the pattern's point symmetry: the odd part
//!    `I(c + x) - I(c - x)` is fitted as `(g . x) E(x) - delta . grad E(x)`
//!    with the even part `E(x) = I(c + x) + I(c - x)` (a ramp over the whole
//!    window against the edges: the two separate, where the quadric's own
//!    linear terms cannot), shrunk by its significance and a dead band, and
//!    divided out of the samples (off by default: on evenly lit hand-camera
//!    renders it made a rig calibration's hand-eye rotation worse). Lattice lines are checked square by
//!    square against the squares they continue, so a dim or bright side
//!    keeps the colour alternation, and probed corners need half the
//!    candidates' contrast (always on). Under low contrast (40-90 grey
//!    levels) with strong uneven light on 320x200 hand cameras, 24/24 boards
//!    are found, at 0.10-0.11 px RMS by default and 0.068-0.073 px with
//!    `light_ramp`: the saddle fit's small window is at its Cramer-Rao bound.
//! 5. **Edge model** (on by default, [`DetectOptions::edge_model`],
//!    chessboards only): each corner refit by two erf edges over 0.6 x the
//!    spacing under the board's light field (`edge_model`, `light_field`),
//!    the edges bent by the curvature of the board's lines through the
//!    neighbouring saddle corners (`board_lines`); 0.044 / 0.042 px on
//!    those views (`synthetic_hand_cameras_low_contrast_uneven_light`). A
//!    fit that stops on its iteration or damping limit, or that the model
//!    refuses, leaves the corner at its saddle fit with the saddle's
//!    sigma, and [`Corner::refined`] says so ([`Refinement`]).
//!
//! ChArUco boards ([`detect_charuco`]) use the same lattice with holes
//! allowed (candidates always at full resolution: at half resolution the
//! ring round a corner reaches the markers), decode the ArUco marker in each
//! white square through the square's own four corners, and label the
//! corners from the markers' ids and orientations (a vote), so partial
//! views work.
//!
//! Why not the `calib-targets` crate (0.16.1, measured here): it finds fewer
//! boards (12/13 left, 17/20 fisheye; 34-36/40 on 320x200 renders where this
//! module finds 40/40), has no expected-size check, and its dependency tree
//! duplicates nalgebra (0.35 beside our 0.34), simba, wide, safe_arch,
//! thiserror and syn and pulls tracing, kiddo and most `image`
//! codecs: a cold release build of tagan's dependencies went from 83 s to
//! 348 s on this machine.

mod board_lines;
mod charuco;
mod dict6x6;
mod edge_model;
mod grid;
mod imgops;
mod light_field;
mod saddle;

use std::path::{Path, PathBuf};

use image::{GrayImage, Rgb, RgbImage};
use nalgebra::Vector2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::board::BoardSpec;
use crate::capture::bayer::BayerPattern;

use edge_model::{EdgeFail, Surround, refine_edge_model};
use grid::{Cand, Field, GrowRules, Index, Lattice};
use imgops::FImage;
use saddle::{quick_saddle, refine_saddle, ring_test, saddle_peaks};

/// Detector settings; the defaults suit everything from 320x200 hand-camera
/// images with 6 px squares to 1280x960 fisheye views.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectOptions {
    /// Gaussian smoothing before the response and the saddle fit, px.
    pub smooth_sigma: f64,
    /// Minimum saddle response `Ixy^2 - Ixx Iyy` of a candidate,
    /// (grey levels / px^2)^2.
    pub min_response: f32,
    /// Minimum contrast between dark and bright squares, grey levels.
    pub min_contrast: f32,
    /// Chessboards: when the larger image side exceeds this (px), look for
    /// candidates at half resolution first and at full resolution only if
    /// that finds no board.
    pub pyramid_above: u32,
    /// Largest number of candidates kept (strongest first).
    pub max_candidates: usize,
    /// Largest number of seeds tried.
    pub max_seeds: usize,
    /// Refinement window radius as a fraction of the distance to the nearest
    /// neighbouring corner.
    pub window_frac: f64,
    /// Bounds of the refinement window radius, px.
    pub min_window: f64,
    /// Upper bound of the refinement window radius, px.
    pub max_window: f64,
    /// Measure each corner's illumination ramp and divide it out before the
    /// saddle fit. Off by default: it halves the error under strong uneven
    /// light on low-contrast boards, but on evenly lit hand-camera renders
    /// it doubled the worst hand-eye rotation error of a rig calibration
    /// (0.026 -> 0.056 deg on one seed).
    pub light_ramp: bool,
    /// Refine chessboard corners further by a model of their two edges over
    /// most of the square, under the board's light field and with the
    /// curvature of its lines (not ChArUco: its markers sit inside that
    /// window). On by default. RMS against the truth on the hard-light
    /// suite's renders (hand camera / 640x480), saddle fit alone -> edge
    /// model: normal light 0.025 / 0.020 -> 0.015 / 0.011 px, low contrast
    /// and uneven light 0.111 / 0.074 -> 0.044 / 0.038 px. With straight
    /// edges (before the lines' curvature) it was opt-in: lens-bent lines
    /// pulled its corners inwards (up to 0.022 px in the outer quarter of a
    /// hand camera's image), and the rig sessions' hand-camera translation
    /// error / sigma over 20 seeds (`tests/uncertainty_honesty.rs`) rose to
    /// 1.78 (all cameras); with the curvature it is 1.03 (saddle fit alone
    /// 1.09). Cost: see docs/reference/detection.md.
    pub edge_model: bool,
    /// The edge model refines the corners whose saddle-fit sigma is at
    /// least this, px (0: every corner): where the saddle fit is
    /// noise-limited (small, low-contrast squares), not where it is
    /// already at its floor.
    pub edge_min_sigma_px: f64,
}

impl Default for DetectOptions {
    fn default() -> Self {
        Self {
            smooth_sigma: 1.0,
            min_response: 0.5,
            min_contrast: 12.0,
            pyramid_above: 600,
            max_candidates: 4000,
            max_seeds: 40,
            window_frac: 0.3,
            min_window: 2.0,
            max_window: 3.0,
            light_ramp: false,
            edge_model: true,
            edge_min_sigma_px: 0.0,
        }
    }
}

impl DetectOptions {
    /// Checks that every setting is usable (finite, in range).
    pub fn validate(&self) -> Result<(), DetectError> {
        let bad = |field: &str, v: f64| DetectError::Options(format!("{field} = {v}"));
        let checks = [
            ("smooth_sigma", self.smooth_sigma, 0.0, 10.0),
            ("min_response", self.min_response as f64, 0.0, f64::MAX),
            ("min_contrast", self.min_contrast as f64, 0.0, 255.0),
            ("window_frac", self.window_frac, 0.01, 2.0),
            ("min_window", self.min_window, 1.5, 100.0),
            ("max_window", self.max_window, self.min_window, 100.0),
            ("edge_min_sigma_px", self.edge_min_sigma_px, 0.0, 100.0),
        ];
        for (field, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(field, v));
            }
        }
        Ok(())
    }
}

/// One detected corner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Corner {
    /// Board corner index `r * cols + c` ([`crate::board::BoardSpec::corner`];
    /// ChArUco: OpenCV's ChArUco corner id, the same row-major index).
    pub id: usize,
    /// Pixel position; origin at the centre of the top-left pixel.
    pub px: Vector2<f64>,
    /// Standard deviation of the position per image axis, px, predicted
    /// from the saddle fit (its residual mapped through the curvature; see
    /// [`corner_sigma`]); an unrefined corner gets
    /// [`UNREFINED_SIGMA_PX`]. Solvers weigh the corner by `1 / sigma_px^2`.
    pub sigma_px: f64,
    /// Which refinement `px` and `sigma_px` come from (serialised as
    /// `"saddle"`, `"edge_model"`, ...).
    pub refined: Refinement,
}

/// Which refinement a corner carries ([`Corner::refined`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Refinement {
    /// None: the saddle fit failed and `px` is the candidate's position,
    /// good to about half a pixel ([`UNREFINED_SIGMA_PX`]).
    Unrefined,
    /// The saddle-point fit (the edge model was not asked for: off,
    /// ChArUco, or the saddle sigma under [`DetectOptions::edge_min_sigma_px`]).
    Saddle,
    /// The edge model ([`DetectOptions::edge_model`]).
    EdgeModel,
    /// The saddle-point fit, because the edge model did not converge (it
    /// stopped at its iteration or damping limit).
    SaddleEdgeModelNotConverged,
    /// The saddle-point fit, because the edge model refused the corner
    /// (window off the image, no X-corner at the end, moved too far).
    SaddleEdgeModelRefused,
}

impl Refinement {
    /// Whether the corner was refined at all (its `sigma_px` is the fit's).
    pub fn is_refined(self) -> bool {
        self != Refinement::Unrefined
    }
}

impl Corner {
    /// The corner as a solver observation `(id, pixel, 1 / sigma_px^2)`
    /// (what the calibration's `ViewCorners::corners` holds).
    pub fn observation(&self) -> (usize, Vector2<f64>, f64) {
        (self.id, self.px, 1.0 / (self.sigma_px * self.sigma_px))
    }
}

/// How the board origin was chosen (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OriginRule {
    /// By the colour of the first square (unique when `cols + rows` is odd).
    SquareColour,
    /// By image direction (square colour ambiguous or contradictory).
    ImageDirection,
    /// By the ArUco markers of a ChArUco board (always unique).
    Markers,
}

/// A detected board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Inner corners per row (board x).
    pub cols: usize,
    /// Inner corner rows (board y).
    pub rows: usize,
    /// Corners by increasing id (all `cols * rows` of them for a chessboard;
    /// those seen for ChArUco).
    pub corners: Vec<Corner>,
    /// How the origin was chosen.
    pub origin: OriginRule,
    /// ChArUco: the marker ids decoded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub markers: Vec<usize>,
}

impl Detection {
    /// The corner with id `id`, if detected.
    pub fn corner(&self, id: usize) -> Option<&Corner> {
        self.corners.iter().find(|c| c.id == id)
    }
}

/// Why an image gave no board.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// The image could not be read or decoded.
    #[error("image {path}: {message}")]
    Image {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The board description is unusable.
    #[error("board: {0}")]
    Board(String),
    /// The image is too small to hold a board.
    #[error("image {width}x{height} is too small for corner detection")]
    TooSmall {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// No board of the expected size.
    #[error(
        "no {cols}x{rows} board found ({candidates} corner candidates; largest grid {best_rows}x{best_cols})"
    )]
    NotFound {
        /// Expected inner corners per row.
        cols: usize,
        /// Expected inner corner rows.
        rows: usize,
        /// X-corner candidates in the image.
        candidates: usize,
        /// Largest lattice found, lines.
        best_rows: usize,
        /// Largest lattice found, columns.
        best_cols: usize,
    },
    /// A ChArUco board whose markers could not be read.
    #[error(
        "no ChArUco markers decoded ({squares} squares examined, {corners} chessboard corners)"
    )]
    NoMarkers {
        /// White squares examined.
        squares: usize,
        /// Chessboard corners in the lattice.
        corners: usize,
    },
    /// A detector setting out of range.
    #[error("detector option out of range: {0}")]
    Options(String),
    /// An ArUco dictionary this detector does not know.
    #[error("unsupported ArUco dictionary `{0}` (supported: DICT_6X6_250)")]
    Dictionary(String),
}

/// Candidates and the smoothed image of one grey image, at the detection
/// level (full resolution, or half resolution with `scale == 2`): lattices
/// grow in detection-level pixels, [`refine_corner`] maps to full resolution.
pub(crate) struct Prepared {
    /// Smoothed detection-level image.
    pub img: FImage,
    /// Full-resolution pixels per detection-level pixel (1 or 2).
    pub scale: f64,
    /// The full-resolution image, unsmoothed: the edge-model refinement
    /// fits it, and at `scale != 1` the saddle refinement smooths a patch of
    /// it round each corner.
    full: FImage,
    smooth_sigma: f64,
    /// Pixel noise of the full-resolution image, grey levels
    /// ([`FImage::noise_sd`]).
    noise_sd: f64,
    pub cands: Vec<Cand>,
    pub index: Index,
}

impl Prepared {
    /// Full-resolution position of a detection-level position (level pixel
    /// `x` covers full-resolution pixels `2x, 2x + 1`).
    pub fn to_full(&self, p: Vector2<f64>) -> Vector2<f64> {
        p * self.scale + Vector2::repeat(0.5 * (self.scale - 1.0))
    }
}

/// Smoothing, saddle response, ring test and a first saddle fit.
pub(crate) fn prepare(
    gray: &GrayImage,
    opts: &DetectOptions,
    pyramid: bool,
) -> Result<Prepared, DetectError> {
    let (w, h) = gray.dimensions();
    if w < 16 || h < 16 {
        return Err(DetectError::TooSmall {
            width: w,
            height: h,
        });
    }
    let full = FImage::from_gray(gray);
    let noise_sd = full.noise_sd();
    let (img, scale) = if pyramid {
        (full.half().blurred(opts.smooth_sigma), 2.0)
    } else {
        (full.blurred(opts.smooth_sigma), 1.0)
    };
    let mut peaks = saddle_peaks(&img, opts.min_response, 2);
    peaks.sort_by(|a, b| b.response.total_cmp(&a.response));
    let mut cands = Vec::new();
    for pk in peaks {
        if cands.len() >= opts.max_candidates {
            break;
        }
        let pd = Vector2::new(pk.x as f64, pk.y as f64);
        let Some(ring) = ring_test(&img, pd, 2.5, opts.min_contrast) else {
            continue;
        };
        let p = quick_saddle(&img, pd, 2.5, 1.5).unwrap_or(pd);
        cands.push(Cand {
            p,
            dirs: ring.dirs,
            response: pk.response,
        });
    }
    let index = Index::new(&cands, img.w, img.h, 8.0);
    Ok(Prepared {
        img,
        scale,
        full,
        smooth_sigma: opts.smooth_sigma,
        noise_sd,
        cands,
        index,
    })
}

/// Grows lattices from the strongest seeds; returns them (largest first)
/// until `accept` takes one.
pub(crate) fn best_lattice<T>(
    prep: &Prepared,
    rules: GrowRules,
    opts: &DetectOptions,
    mut accept: impl FnMut(&Lattice) -> Option<T>,
) -> (Option<T>, (usize, usize)) {
    let field = Field {
        img: &prep.img,
        cands: &prep.cands,
        index: &prep.index,
        rules,
    };
    let mut seen = vec![false; prep.cands.len()];
    let mut best = (0, 0);
    let mut tried = 0;
    for seed in 0..prep.cands.len() {
        if tried >= opts.max_seeds {
            break;
        }
        if seen[seed] {
            continue;
        }
        tried += 1;
        let Some(lat) = field.grow(seed) else {
            continue;
        };
        for c in lat.cells.values() {
            if let Some(k) = c.cand
                && let Some(s) = seen.get_mut(k)
            {
                *s = true;
            }
        }
        let ext = lat.extent();
        if ext.0 * ext.1 > best.0 * best.1 {
            best = ext;
        }
        if let Some(t) = accept(&lat) {
            return (Some(t), best);
        }
    }
    (None, best)
}

/// Standard deviation (px) given to a corner whose refinement failed: its
/// candidate position is good to about half a pixel.
pub const UNREFINED_SIGMA_PX: f64 = 0.5;

/// Factor from the formal standard error of the saddle fit under white
/// noise in the smoothed pixels to the actual error (the smoothing
/// correlates neighbouring pixels, which the fit treats as independent);
/// measured on synthetic renders with truth (`detect::tests::sigma`).
const SIGMA_SCALE: f64 = 1.55;

/// Floor of a refined corner's standard deviation, px: the quadric's misfit
/// of a sharp corner (and the truth of the renders it was measured on).
const SIGMA_FLOOR_PX: f64 = 0.008;

/// A refined corner's standard deviation per axis (px). The saddle fit's
/// position error per grey level of noise (`fit.sigma_px /
/// fit.residual_sd`: the fit's covariance mapped through the inverse
/// Hessian of the quadric, so sharper and higher-contrast corners get
/// smaller values) times the noise of the smoothed image (the image's own
/// pixel noise `noise_sd` reduced by the Gaussian smoothing `smooth_sigma`),
/// scaled by [`SIGMA_SCALE`] and added in quadrature to [`SIGMA_FLOOR_PX`].
/// The fit's own residual is not used as the noise: on a sharp corner it
/// is mostly the quadric's (symmetric, hence harmless) misfit.
pub(crate) fn corner_sigma(fit: &saddle::Saddle, noise_sd: f64, smooth_sigma: f64) -> f64 {
    let per_level = fit.sigma_px / fit.residual_sd;
    let smoothed = noise_sd / (2.0 * std::f64::consts::PI.sqrt() * smooth_sigma.max(0.5));
    let s = (SIGMA_SCALE * per_level * smoothed).hypot(SIGMA_FLOOR_PX);
    if s.is_finite() && s > 0.0 {
        s
    } else {
        UNREFINED_SIGMA_PX
    }
}

/// Radius of the window that measures the illumination ramp round a
/// corner, as a fraction of the distance to the nearest neighbour.
const LIGHT_FRAC: f64 = 0.65;

/// Upper bound of that radius, px (time: the window is resampled
/// bicubically for every corner; light changes slowly).
const LIGHT_MAX_R: f64 = 12.0;

/// Radius of the edge-model window as a fraction of the distance to the
/// nearest neighbouring corner (its edges are the only ones inside).
const EDGE_FRAC: f64 = 0.6;

/// Upper bound of that radius, px (time: the fit costs per pixel).
const EDGE_MAX_R: f64 = 7.0;

/// Final saddle refinement at full resolution of a corner at detection-level
/// position `p`, with a window adapted to `spacing` (detection-level distance
/// to the nearest neighbouring corner); never drops the corner.
pub(crate) fn refine_corner(
    prep: &Prepared,
    id: usize,
    p: Vector2<f64>,
    spacing: f64,
    opts: &DetectOptions,
) -> Corner {
    refine_corner_saddle(prep, id, p, spacing, opts).0
}

/// Final refinement of a chessboard's corners: the saddle fit of each
/// ([`refine_corner`]), then, with [`DetectOptions::edge_model`], the edge
/// model ([`edge_model`]) of every corner whose saddle sigma is at least
/// [`DetectOptions::edge_min_sigma_px`], under the board's light field
/// ([`light_field`]) and with the curvature of its lines through the saddle
/// corners ([`board_lines`]), `pos` being a full board of `cols` columns.
/// A corner the edge model refuses keeps its saddle fit.
pub(crate) fn refine_board(
    prep: &Prepared,
    pos: &[Vector2<f64>],
    cols: usize,
    spacings: &[f64],
    opts: &DetectOptions,
) -> Vec<Corner> {
    let fits: Vec<(Corner, Option<saddle::Saddle>)> = pos
        .iter()
        .zip(spacings)
        .enumerate()
        .map(|(id, (p, sp))| refine_corner_saddle(prep, id, *p, *sp, opts))
        .collect();
    let wanted = |c: &Corner| {
        opts.edge_model && c.refined.is_refined() && c.sigma_px >= opts.edge_min_sigma_px
    };
    if !fits.iter().any(|(c, _)| wanted(c)) {
        return fits.into_iter().map(|f| f.0).collect();
    }
    let levels: Vec<_> = fits
        .iter()
        .filter(|(c, _)| c.refined.is_refined())
        .map(|(c, _)| (c.px, mean_level(prep, c.px)))
        .collect();
    let field = light_field::LightField::fit(&levels, prep.full.w, prep.full.h);
    let saddles: Vec<_> = fits.iter().map(|(c, _)| c.px).collect();
    let lines = board_lines::board_lines(&saddles, cols);
    // Each fit starts from the edge width its predecessor ended at.
    let mut width = None;
    fits.into_iter()
        .zip(spacings.iter().zip(lines))
        .map(|((corner, saddle), (spacing, lines))| match saddle {
            Some(s) if wanted(&corner) => {
                let light = field.as_ref().map(|f| f.relative_gradient(&s.p));
                let light = light.or(s.light).unwrap_or_else(Vector2::zeros);
                let surround = Surround {
                    light,
                    lines,
                    width,
                };
                let fit = edge_fit(prep, &s, spacing * prep.scale, &surround, opts);
                width = fit.as_ref().ok().map(|f| f.width).or(width);
                edge_outcome(corner, fit)
            }
            _ => corner,
        })
        .collect()
}

/// The smoothed image at full-resolution pixel `p`: an X-corner's mean level.
fn mean_level(prep: &Prepared, p: Vector2<f64>) -> f64 {
    let q = (p - Vector2::repeat(0.5 * (prep.scale - 1.0))) / prep.scale;
    prep.img.bicubic(q.x, q.y) as f64
}

/// Factor from the edge model's formal standard error (white pixel noise of
/// the measured level) to the actual error, for what the fixed light field
/// and the profile's misfit add. A compromise between two measurements
/// (`detect::tests`): on the low-contrast, unevenly lit hand-camera renders
/// the actual error is 1.45x the formal one (the quadratic light field
/// misses some of the light there), with extra noise of 0-10 grey levels
/// (`detect::tests::sigma`) 0.67-0.77x of 1.45x, i.e. about the formal one.
const EDGE_SIGMA_SCALE: f64 = 1.2;

/// The edge-model fit of one corner from its saddle fit.
fn edge_fit(
    prep: &Prepared,
    saddle: &saddle::Saddle,
    spacing: f64,
    surround: &Surround,
    opts: &DetectOptions,
) -> Result<edge_model::EdgeFit, EdgeFail> {
    let w =
        (opts.window_frac * spacing).clamp(opts.min_window, opts.max_window.max(opts.min_window));
    let radius = (EDGE_FRAC * spacing).clamp(w, EDGE_MAX_R.max(w));
    refine_edge_model(
        &prep.full,
        saddle.p,
        &saddle.hess,
        radius,
        prep.noise_sd,
        0.5,
        surround,
    )
}

/// The corner an edge-model fit gives: its own position and sigma if it
/// converged, else the saddle corner `corner`, saying why.
fn edge_outcome(corner: Corner, fit: Result<edge_model::EdgeFit, EdgeFail>) -> Corner {
    match fit {
        Ok(e) => Corner {
            px: e.p,
            sigma_px: (EDGE_SIGMA_SCALE * (0.5 * e.cov.trace()).max(0.0).sqrt())
                .hypot(SIGMA_FLOOR_PX),
            refined: Refinement::EdgeModel,
            ..corner
        },
        Err(EdgeFail::NotConverged) => Corner {
            refined: Refinement::SaddleEdgeModelNotConverged,
            ..corner
        },
        Err(EdgeFail::Refused) => Corner {
            refined: Refinement::SaddleEdgeModelRefused,
            ..corner
        },
    }
}

fn refine_corner_saddle(
    prep: &Prepared,
    id: usize,
    p: Vector2<f64>,
    spacing: f64,
    opts: &DetectOptions,
) -> (Corner, Option<saddle::Saddle>) {
    let (p, spacing) = (prep.to_full(p), spacing * prep.scale);
    let w =
        (opts.window_frac * spacing).clamp(opts.min_window, opts.max_window.max(opts.min_window));
    let max_move = (0.25 * spacing).max(1.0);
    // The light is measured over most of the square.
    let light_r = if opts.light_ramp {
        (LIGHT_FRAC * spacing).min(LIGHT_MAX_R)
    } else {
        0.0
    };
    let refined = match prep.scale == 1.0 {
        true => refine_saddle(&prep.img, p, w, light_r, max_move),
        false => {
            let raw = &prep.full;
            // Smooth only a patch round the corner (the window, the largest
            // move, the interpolation and smoothing footprints); keep the
            // window inside the real image as the whole-image fit would.
            let border =
                p.x.min(p.y)
                    .min(raw.w as f64 - 1.0 - p.x)
                    .min(raw.h as f64 - 1.0 - p.y);
            let w = w.min(border);
            let r = (w + max_move).max(light_r + 1.0).ceil() as isize
                + 3
                + (3.0 * prep.smooth_sigma).ceil() as isize;
            let (x0, y0) = (p.x.floor() as isize - r, p.y.floor() as isize - r);
            let side = (2 * r + 2) as usize;
            let patch = raw.patch(x0, y0, side, side).blurred(prep.smooth_sigma);
            let o = Vector2::new(x0 as f64, y0 as f64);
            refine_saddle(&patch, p - o, w, light_r, max_move).map(|mut s| {
                s.p += o;
                s
            })
        }
    };
    let corner = match refined {
        Some(s) => Corner {
            id,
            px: s.p,
            sigma_px: corner_sigma(&s, prep.noise_sd, prep.smooth_sigma),
            refined: Refinement::Saddle,
        },
        None => Corner {
            id,
            px: p,
            sigma_px: UNREFINED_SIGMA_PX,
            refined: Refinement::Unrefined,
        },
    };
    (corner, refined)
}

/// Distance from lattice cell `(i, j)` to its nearest 4-neighbour.
pub(crate) fn local_spacing(lat: &Lattice, i: i32, j: i32) -> f64 {
    let Some(p) = lat.get(i, j) else {
        return 0.0;
    };
    [(0, 1), (0, -1), (1, 0), (-1, 0)]
        .iter()
        .filter_map(|(di, dj)| lat.get(i + di, j + dj))
        .map(|q| (q - p).norm())
        .fold(f64::INFINITY, f64::min)
}

/// A surplus line whose mean saddle response reaches this fraction of the
/// lattice's median corner response is a real board line, not clutter.
const STRONG_SURPLUS_LINE: f32 = 0.5;

/// Trims surplus border lines (weakest response first) so the lattice has
/// extent `(ti, tj)`; `None` if it is smaller or has holes, or if a line to
/// trim is as strong as the board's own lines: then the printed board is
/// larger than the one asked for, and taking a sub-grid would make the
/// origin depend on which line happened to be weaker.
fn trim_to(lat: &Lattice, ti: usize, tj: usize) -> Option<Lattice> {
    let mut l = lat.clone();
    let typical = {
        let mut r: Vec<f32> = l.cells.values().map(|c| c.response).collect();
        r.sort_by(f32::total_cmp);
        r.get(r.len() / 2).copied().unwrap_or(0.0)
    };
    loop {
        let (ni, nj) = l.extent();
        if ni < ti || nj < tj {
            return None;
        }
        if ni == ti && nj == tj {
            break;
        }
        let axis = if ni > ti { 0 } else { 1 };
        let (lo, hi) = if axis == 0 {
            (l.imin, l.imax)
        } else {
            (l.jmin, l.jmax)
        };
        let drop = if l.line_response(axis, lo) < l.line_response(axis, hi) {
            lo
        } else {
            hi
        };
        if l.line_response(axis, drop) >= STRONG_SURPLUS_LINE * typical {
            return None;
        }
        l.remove_line(axis, drop);
    }
    (l.cells.len() == ti * tj).then_some(l)
}

/// The `(r, c)` of lattice cell `(i, j)` under one of the four proper
/// rotations (`k` quarter turns), for a lattice of extent `(ni, nj)` with
/// origin `(imin, jmin)`.
fn rotate_index(k: usize, i: i32, j: i32, lat: &Lattice) -> (i32, i32) {
    let (di, dj) = (i - lat.imin, j - lat.jmin);
    let (ni, nj) = (lat.imax - lat.imin, lat.jmax - lat.jmin);
    match k % 4 {
        0 => (di, dj),
        1 => (dj, ni - di),
        2 => (ni - di, nj - dj),
        _ => (nj - dj, di),
    }
}

/// Labels a complete lattice as the board's corners.
fn order_chessboard(
    lat: &Lattice,
    prep: &Prepared,
    cols: usize,
    rows: usize,
    opts: &DetectOptions,
) -> Option<Detection> {
    let (ni, nj) = lat.extent();
    let mut options = Vec::new();
    for k in 0..4 {
        let (r_ext, c_ext) = if k % 2 == 0 { (ni, nj) } else { (nj, ni) };
        if r_ext != rows || c_ext != cols {
            continue;
        }
        // (r, c) -> position under this rotation.
        let mut pos = vec![Vector2::zeros(); rows * cols];
        for (&(i, j), cell) in &lat.cells {
            let (r, c) = rotate_index(k, i, j, lat);
            let idx = r as usize * cols + c as usize;
            *pos.get_mut(idx)? = cell.p;
        }
        // Colour score: mean of (r+c)-odd squares minus (r+c)-even squares
        // (positive when the first square is dark).
        let mut score = 0.0f64;
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let q = [
                    pos[r * cols + c],
                    pos[r * cols + c + 1],
                    pos[(r + 1) * cols + c + 1],
                    pos[(r + 1) * cols + c],
                ];
                let centre = (q[0] + q[1] + q[2] + q[3]) / 4.0;
                let v = prep.img.bilinear(centre.x, centre.y) as f64;
                score += if (r + c) % 2 == 0 { -v } else { v };
            }
        }
        let x_dir = pos[cols - 1] - pos[0];
        options.push((k, score > 0.0, x_dir.x / x_dir.norm().max(1e-9), pos));
    }
    let colour_ok: Vec<_> = options.iter().filter(|o| o.1).collect();
    let by_direction = |v: &[&(usize, bool, f64, Vec<Vector2<f64>>)]| {
        v.iter()
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|o| o.3.clone())
    };
    let all: Vec<_> = options.iter().collect();
    let (pos, origin) = if colour_ok.len() == 1 {
        (colour_ok[0].3.clone(), OriginRule::SquareColour)
    } else if colour_ok.len() > 1 {
        (by_direction(&colour_ok)?, OriginRule::ImageDirection)
    } else {
        (by_direction(&all)?, OriginRule::ImageDirection)
    };
    let spacings: Vec<f64> = (0..rows * cols)
        .map(|id| {
            let (r, c) = ((id / cols) as i32, (id % cols) as i32);
            let p = pos[id];
            let mut spacing = f64::INFINITY;
            for (dr, dc) in [(0, 1), (0, -1), (1, 0), (-1, 0)] {
                let (rr, cc) = (r + dr, c + dc);
                if rr >= 0 && cc >= 0 && (rr as usize) < rows && (cc as usize) < cols {
                    spacing = spacing.min((pos[rr as usize * cols + cc as usize] - p).norm());
                }
            }
            spacing
        })
        .collect();
    let corners = refine_board(prep, &pos, cols, &spacings, opts);
    Some(Detection {
        cols,
        rows,
        corners,
        origin,
        markers: Vec::new(),
    })
}

/// Detects a plain chessboard of `cols x rows` INNER corners. All corners
/// are returned, ordered by id `r * cols + c` (row by row along the board's
/// columns; origin as in the module docs), or an error saying why not.
pub fn detect_checkerboard(
    img: &GrayImage,
    cols: usize,
    rows: usize,
    opts: &DetectOptions,
) -> Result<Detection, DetectError> {
    if cols < 2 || rows < 2 {
        return Err(DetectError::Board(format!(
            "a chessboard needs at least 2x2 inner corners, got {cols}x{rows}"
        )));
    }
    opts.validate()?;
    let rules = GrowRules {
        max_extent: cols.max(rows) + 1,
        chessboard: true,
        tol_frac: 0.3,
        min_contrast: opts.min_contrast,
    };
    // Large images: candidates at half resolution first (4x less work),
    // then at full resolution if that finds no board (small squares).
    let levels: &[bool] = if img.width().max(img.height()) > opts.pyramid_above {
        &[true, false]
    } else {
        &[false]
    };
    let mut err = None;
    for &pyramid in levels {
        let prep = prepare(img, opts, pyramid)?;
        let (det, best) = best_lattice(&prep, rules, opts, |lat| {
            [(rows, cols), (cols, rows)]
                .into_iter()
                .find_map(|(ti, tj)| trim_to(lat, ti, tj))
                .and_then(|l| order_chessboard(&l, &prep, cols, rows, opts))
        });
        if let Some(det) = det {
            return Ok(det);
        }
        err = Some(DetectError::NotFound {
            cols,
            rows,
            candidates: prep.cands.len(),
            best_rows: best.0,
            best_cols: best.1,
        });
    }
    Err(err.unwrap_or(DetectError::NotFound {
        cols,
        rows,
        candidates: 0,
        best_rows: 0,
        best_cols: 0,
    }))
}

pub use charuco::detect_charuco;

/// Detects the board `board` describes: [`detect_checkerboard`] or
/// [`detect_charuco`].
pub fn detect_board(
    img: &GrayImage,
    board: &BoardSpec,
    opts: &DetectOptions,
) -> Result<Detection, DetectError> {
    board
        .validate()
        .map_err(|e| DetectError::Board(e.to_string()))?;
    match board {
        BoardSpec::Checkerboard { cols, rows, .. } => detect_checkerboard(img, *cols, *rows, opts),
        BoardSpec::Charuco {
            squares_x,
            squares_y,
            square_m,
            marker_m,
            dictionary,
        } => detect_charuco(
            img,
            *squares_x,
            *squares_y,
            marker_m / square_m,
            dictionary,
            opts,
        ),
    }
}

/// One image of a batch.
#[derive(Debug, Clone)]
pub struct ImageResult {
    /// The image file.
    pub path: PathBuf,
    /// Its detection, or why there is none.
    pub result: Result<Detection, DetectError>,
}

impl ImageResult {
    /// Whether the image itself could not be read (as opposed to "read, but
    /// no board"): the CLI's exit status.
    pub fn is_read_error(&self) -> bool {
        matches!(self.result, Err(DetectError::Image { .. }))
    }

    /// The JSON record of this image.
    pub fn record(&self) -> DetectionRecord {
        DetectionRecord::new(&self.path, &self.result)
    }
}

/// Loads (with [`crate::capture::load_gray`], demosaicing raw Bayer images
/// when `bayer` is set) and detects every image, in parallel (rayon). Each
/// image gets its own entry, in input order; an unreadable, truncated or
/// board-less image gives an error entry and the rest go on.
pub fn detect_files(
    paths: &[PathBuf],
    board: &BoardSpec,
    bayer: Option<BayerPattern>,
    opts: &DetectOptions,
) -> Vec<ImageResult> {
    paths
        .par_iter()
        .map(|path| {
            let result = crate::capture::load_gray(path, bayer)
                .map_err(|e| DetectError::Image {
                    path: path.clone(),
                    message: match e {
                        crate::capture::CaptureError::Image { message, .. } => message,
                        other => other.to_string(),
                    },
                })
                .and_then(|img| detect_board(&img, board, opts));
            ImageResult {
                path: path.clone(),
                result,
            }
        })
        .collect()
}

/// The per-image JSON record of `tagan detect --json`:
/// `{"image", "found", "corners": [[x, y], ...], "sigma_px": [...],
/// "refined": [...], "error"}` (plus `"ids"` for ChArUco boards, whose
/// corners need not all be seen); `sigma_px`, `refined` and `ids` are
/// parallel to `corners`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionRecord {
    /// The image path as given.
    pub image: String,
    /// Whether a board was found.
    pub found: bool,
    /// Corner pixels, origin at the centre of the top-left pixel, by id.
    pub corners: Vec<[f64; 2]>,
    /// Each corner's standard deviation per axis, px ([`Corner::sigma_px`]).
    #[serde(default)]
    pub sigma_px: Vec<f64>,
    /// Which refinement each corner carries ([`Corner::refined`]:
    /// `"saddle"`, `"edge_model"`, `"saddle_edge_model_not_converged"`, ...).
    #[serde(default)]
    pub refined: Vec<Refinement>,
    /// Why not, if not.
    pub error: Option<String>,
    /// ChArUco corner ids, parallel to `corners`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ids: Option<Vec<usize>>,
}

impl DetectionRecord {
    /// The record of one image's outcome.
    pub fn new(path: &Path, result: &Result<Detection, DetectError>) -> DetectionRecord {
        let image = path.display().to_string();
        match result {
            Ok(d) => DetectionRecord {
                image,
                found: true,
                corners: d.corners.iter().map(|c| [c.px.x, c.px.y]).collect(),
                sigma_px: d.corners.iter().map(|c| c.sigma_px).collect(),
                refined: d.corners.iter().map(|c| c.refined).collect(),
                error: None,
                ids: (!d.markers.is_empty() || d.corners.len() != d.cols * d.rows)
                    .then(|| d.corners.iter().map(|c| c.id).collect()),
            },
            Err(e) => DetectionRecord {
                image,
                found: false,
                corners: Vec::new(),
                sigma_px: Vec::new(),
                refined: Vec::new(),
                error: Some(e.to_string()),
                ids: None,
            },
        }
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn line(img: &mut RgbImage, a: Vector2<f64>, b: Vector2<f64>, c: Rgb<u8>) {
    let n = ((b - a).abs().max() * 1.5).ceil().clamp(1.0, 1e5) as usize;
    for t in 0..=n {
        let p = a + (b - a) * (t as f64 / n as f64);
        put(img, p.x.round() as i64, p.y.round() as i64, c);
    }
}

fn circle(img: &mut RgbImage, p: Vector2<f64>, r: f64, c: Rgb<u8>) {
    let n = (r * 8.0).ceil().max(8.0) as usize;
    for t in 0..n {
        let a = t as f64 * std::f64::consts::TAU / n as f64;
        put(
            img,
            (p.x + r * a.cos()).round() as i64,
            (p.y + r * a.sin()).round() as i64,
            c,
        );
    }
}

/// Draws a detection for a person to check at a glance: each row as a
/// polyline coloured from red (row 0) to blue (last row), a cross at every
/// corner (yellow where refinement failed), a large green circle at corner
/// 0 and a small one at corner 1 (the direction of board x).
pub fn draw_overlay(img: &GrayImage, det: &Detection) -> RgbImage {
    let mut out = RgbImage::from_fn(img.width(), img.height(), |x, y| {
        let v = img.get_pixel(x, y).0[0];
        Rgb([v, v, v])
    });
    let cols = det.cols.max(1);
    let rows = det.rows.max(1);
    let row_colour = |r: usize| {
        let t = if rows > 1 {
            r as f64 / (rows - 1) as f64
        } else {
            0.0
        };
        Rgb([(255.0 * (1.0 - t)) as u8, 64, (255.0 * t) as u8])
    };
    for pair in det.corners.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.id / cols == b.id / cols && b.id == a.id + 1 {
            line(&mut out, a.px, b.px, row_colour(a.id / cols));
        }
    }
    for c in &det.corners {
        let col = if c.refined.is_refined() {
            row_colour(c.id / cols)
        } else {
            Rgb([255, 255, 0])
        };
        let d = 2.0;
        line(
            &mut out,
            c.px - Vector2::new(d, d),
            c.px + Vector2::new(d, d),
            col,
        );
        line(
            &mut out,
            c.px - Vector2::new(d, -d),
            c.px + Vector2::new(d, -d),
            col,
        );
    }
    let green = Rgb([0, 255, 0]);
    if let Some(c0) = det.corners.first() {
        circle(&mut out, c0.px, 6.0, green);
        circle(&mut out, c0.px, 7.0, green);
    }
    if let Some(c1) = det.corners.get(1) {
        circle(&mut out, c1.px, 3.5, green);
    }
    out
}

#[cfg(test)]
mod tests;
