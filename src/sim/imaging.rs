//! The simulated world's ball images: a real sphere imaged through a
//! camera's TRUE lens into a region of interest and measured by the
//! controller's own centroid functions
//! ([`crate::controller::centroid::centroid_gray`] for grey hand cameras,
//! [`crate::controller::centroid::centroid_bayer`] for the raw Bayer
//! stereo pair), so that the measurement errors are those of a real
//! tracker: noise that depends on the ball's size, brightness and blur,
//! the (biased) partial centroid of a ball cut by the image border, and
//! balls hidden by fingers.
//!
//! # What is modelled, in order
//!
//! 1. **Outline.** The ball is a sphere of [`BallAppearance::radius_m`].
//!    Its outline is the cone of rays tangent to it from the camera centre
//!    (half-angle `asin(R / d)`); 16 to 64 rays of the cone are projected
//!    through the true lens into a polygon. Off the axis this is not a
//!    disc about the projection of the centre: the centroid of the image of
//!    a sphere lies outward of the projected centre (see the tests for how
//!    far), and the measurement shows that as a real one does. Rays beyond
//!    the camera's field limit (a little past the image corners) are pulled
//!    back onto it, outside the image.
//! 2. **Motion blur.** The ball moves in a straight line from its centre
//!    at the start to its centre at the end of the exposure; the outline at
//!    the start, middle and end is projected and the outlines in between
//!    interpolated (quadratically, vertex by vertex), 1.5 blur sigmas apart
//!    (0.5 to 1 px), averaged over the exposure.
//! 3. **Area coverage.** Each polygon's exact area coverage of every pixel
//!    (signed-area accumulation), so the centroid is sub-pixel accurate.
//! 4. **Occlusion.** [`Capsule`]s (finger segments) between the camera and
//!    the ball hide it: pixel corners are tested against them (the ray of
//!    a pixel from a cubic fit of the lens's inverse near the ball),
//!    pixels on a finger's edge are sub-sampled 4 x 4. Hidden parts of
//!    the ball take the background level (a finger adds no light). A
//!    capsule around the camera never hides anything (the camera looks out
//!    of it).
//! 5. **Optics.** A Gaussian blur of [`BallAppearance::blur_px`] (the
//!    renderer's kernel, [`crate::synth::render`]), with the light of a
//!    ball just off the image blurred in.
//! 6. **Sensor.** Grey level `background + (ball - background) coverage`,
//!    on a raw mosaic times the channel gain of the pixel's site; Gaussian
//!    read noise plus shot noise of variance `shot_noise * level`; 8-bit
//!    rounding and clamping.
//! 7. **Tracker.** The ROI is placed where a tracker with a perfect
//!    prediction would put it: the bounding box of the outlines during the
//!    exposure grown by [`BallAppearance::roi_margin_px`], three blur
//!    sigmas and a pixel, clipped to the image (even-aligned on a mosaic).
//!    The centroid is thresholded at [`BallAppearance::threshold`] (on a
//!    mosaic, the threshold times the four gains of a 2x2 cell). A blob
//!    that reaches the image border is reported by
//!    [`Measured::touches_border`]. On a mosaic whose red and blue gains
//!    differ, the controller's 2x2-cell centroid is offset by a constant
//!    (-0.029 px on both axes for the default gains; see
//!    [`crate::controller::centroid`]): the measurement keeps it, as the
//!    real controller would.
//!
//! # Accuracy and cost
//!
//! Against the area centroid of the sphere's true image (brute-force
//! sub-pixel unprojection) the noise-free measurement is within 0.01 px
//! for both lens models, on and off the axis; the image centroid itself
//! lies 0.01 to 0.1 px (up to 1 px at the border) from the projection of
//! the ball's centre. With the default appearance the centroid's noise is
//! about 0.01 px (grey) to 0.02 px (mosaic): a flat bright disc on a dark
//! background is measured far better than a real ball (no shading,
//! texture or clutter). A typical render and measurement (a 7 to 23 px
//! ball) takes 5 to 20 us; a 45 px ball about 33 us; a ball partly behind
//! a finger about 100 us (`cargo bench --bench tagan -- imaging`).
//!
//! # What is not
//!
//! No rolling shutter (the whole frame is exposed at once), no lens
//! vignetting or uneven lighting, no shading or texture on the ball (a
//! flat, uniformly bright disc in the image; no fall-off of LED light with
//! range), no other objects than the ball and the occluders (an empty
//! background, no clutter or second blob), no defocus with range (one blur
//! for all depths), no colour (the ball and background are grey; on a
//! mosaic only the channel gains differ), no sensor non-linearity or
//! saturation other than the 8-bit clamp. Noise is drawn only for pixels
//! (or 2x2 cells) that could reach the threshold with 6 sigmas of noise;
//! the others are written without noise, which does not change the
//! measurement (with probability above `1 - 1e-9` per pixel) but leaves
//! the ROI's far background noise-free in [`BallImager::last_image`].

mod fingers;
mod occlusion;
mod raster;
mod sensor;
mod silhouette;
#[cfg(test)]
mod tests;

use nalgebra::{Point3, Vector2};
use rand_chacha::ChaCha8Rng;

pub use self::fingers::{DEFAULT_FINGER_RADIUS_M, finger_capsules};
use self::occlusion::{Occluders, RayFit};
use self::raster::Coverage;
use self::sensor::Exposure;
use crate::camera::CameraModel;
use crate::capture::bayer::BayerPattern;
use crate::controller::centroid::{Roi, centroid_bayer, centroid_gray};
use crate::geometry::{Iso3, Vec3};
use crate::synth::render::gaussian_kernel;

/// Spacing of the outlines that sample the motion blur: 1.5 blur sigmas
/// (the ripple of the sampling, 2 exp(-2 pi^2 / 1.5^2), is then below
/// 1e-3 of the contrast), within
/// these limits (px).
const MOTION_STEP_PX: [f64; 2] = [0.5, 1.0];
/// Most outlines per exposure.
const MAX_MOTION_STEPS: usize = 48;
/// How far past the image corners (rad) the field limit of a camera lies.
const FIELD_MARGIN_RAD: f64 = 0.03;

/// Why the finger capsules could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ImagingError {
    /// The rig's URDF could not be read again for its geometry.
    #[error("the rig's URDF: {0}")]
    Urdf(String),
    /// A finger link's pose at the pre-shape could not be computed.
    #[error("finger link `{link}`: {message}")]
    Finger {
        /// The URDF link.
        link: String,
        /// What went wrong.
        message: String,
    },
}

/// How the ball looks to a camera and how the tracker measures it. Levels
/// are 8-bit grey levels (DN) before channel gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallAppearance {
    /// Ball radius (m).
    pub radius_m: f64,
    /// Level of the ball.
    pub ball_level: f64,
    /// Level of everything else.
    pub background_level: f64,
    /// Read noise, DN (standard deviation).
    pub read_noise_dn: f64,
    /// Shot noise: its variance is `shot_noise * level` DN^2.
    pub shot_noise: f64,
    /// Optical blur, standard deviation (px; 0: none).
    pub blur_px: f64,
    /// Red, green, blue response of a raw mosaic to the grey levels.
    pub channel_gains: [f64; 3],
    /// Centroid threshold per pixel (DN).
    pub threshold: u8,
    /// Fewest pixels (grey) or 2x2 cells (mosaic) above the threshold.
    pub min_count: u32,
    /// Margin of the ROI around the ball's outline (px), besides the blur.
    pub roi_margin_px: f64,
}

impl Default for BallAppearance {
    /// A 40 mm bright ball on a dark background: levels 200 / 20, read
    /// noise 2 DN, shot noise 0.05 DN^2/DN, 2 ms exposure, blur 0.7 px,
    /// gains 0.6 / 1.0 / 0.8, threshold 60, at least 2 pixels or cells,
    /// ROI margin 3 px.
    fn default() -> Self {
        BallAppearance {
            radius_m: 0.02,
            ball_level: 200.0,
            background_level: 20.0,
            read_noise_dn: 2.0,
            shot_noise: 0.05,
            blur_px: 0.7,
            channel_gains: [0.6, 1.0, 0.8],
            threshold: 60,
            min_count: 2,
            roi_margin_px: 3.0,
        }
    }
}

impl BallAppearance {
    /// The threshold of one measuring cell: a pixel, or the sum of a 2x2
    /// Bayer cell (one red, two green, one blue site).
    fn cell_threshold(&self, bayer: Option<BayerPattern>) -> u16 {
        let t = self.threshold as f64;
        match bayer {
            None => self.threshold as u16,
            Some(_) => {
                let [r, g, b] = self.channel_gains;
                (t * (r + 2.0 * g + b)).round().clamp(0.0, 1020.0) as u16
            }
        }
    }
}

/// An occluder: the points within `radius_m` of the segment `a`-`b`
/// (in the parent frame of the camera it is given with).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the axis (m).
    pub a: Vec3,
    /// The other end (m).
    pub b: Vec3,
    /// Radius (m).
    pub radius_m: f64,
}

impl Capsule {
    fn transformed(&self, a_from_b: &Iso3) -> Capsule {
        Capsule {
            a: (a_from_b * Point3::from(self.a)).coords,
            b: (a_from_b * Point3::from(self.b)).coords,
            radius_m: self.radius_m,
        }
    }
}

/// A camera prepared for imaging the ball: its TRUE lens and pose.
#[derive(Debug, Clone)]
pub struct BallCamera {
    /// The true lens and image size.
    pub model: CameraModel,
    /// `cam_from_parent` (parent: the tool for a hand camera, the world
    /// for an external one).
    pub cam_from_parent: Iso3,
    /// The raw mosaic's layout, if the sensor has one.
    pub bayer: Option<BayerPattern>,
    /// Field limit: rays further from the axis (rad) land off the image.
    max_angle: f64,
    /// Its cosine and sine.
    limit_cos_sin: [f64; 2],
}

impl BallCamera {
    /// Prepares a camera (true lens, `parent_from_cam`, mosaic): finds the
    /// field limit, a little past the angle of the farthest image corner,
    /// checked to project off the image.
    pub fn new(model: CameraModel, parent_from_cam: &Iso3, bayer: Option<BayerPattern>) -> Self {
        let max_angle = field_limit(&model);
        BallCamera {
            model,
            cam_from_parent: parent_from_cam.inverse(),
            bayer,
            max_angle,
            limit_cos_sin: [max_angle.cos(), max_angle.sin()],
        }
    }

    /// The field limit (rad from the optical axis).
    pub fn max_angle_rad(&self) -> f64 {
        self.max_angle
    }

    /// `d` (unit), or the ray at the field limit with its azimuth.
    fn limit_ray(&self, d: &Vec3) -> Vec3 {
        let [c, s] = self.limit_cos_sin;
        if d.z >= c {
            return *d;
        }
        let rho = d.x.hypot(d.y);
        if rho > 1e-12 {
            Vec3::new(s * d.x / rho, s * d.y / rho, c)
        } else {
            Vec3::new(s, 0.0, c)
        }
    }
}

/// The angle of the farthest image corner plus [`FIELD_MARGIN_RAD`],
/// reduced until rays at it toward the corners and edge midpoints project
/// off the image.
fn field_limit(model: &CameraModel) -> f64 {
    let (w, h) = (model.width as f64 - 0.5, model.height as f64 - 0.5);
    let (cx, cy) = (model.cx(), model.cy());
    let edge = [
        (-0.5, -0.5),
        (w, -0.5),
        (-0.5, h),
        (w, h),
        (cx, -0.5),
        (cx, h),
        (-0.5, cy),
        (w, cy),
    ];
    let rays: Vec<Vec3> = edge
        .iter()
        .filter_map(|&(u, v)| model.unproject(&Vector2::new(u, v)).ok())
        .collect();
    let corner = rays
        .iter()
        .map(|b| b.z.clamp(-1.0, 1.0).acos())
        .fold(0.0, f64::max);
    let corner = if corner > 0.0 {
        corner
    } else {
        0.45 * std::f64::consts::PI
    };
    let mut margin = FIELD_MARGIN_RAD;
    for _ in 0..8 {
        let limit = corner + margin;
        let off_image = rays.iter().all(|b| {
            let rho = b.x.hypot(b.y).max(1e-12);
            let (s, c) = limit.sin_cos();
            let d = Vec3::new(s * b.x / rho, s * b.y / rho, c);
            model
                .project(&d)
                .is_some_and(|uv| !model.in_image(&uv, 0.0))
        });
        if off_image {
            return limit;
        }
        margin *= 0.5;
    }
    corner
}

/// What the tracker measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// The centroid (distorted pixels, the controller's convention).
    pub uv: [f64; 2],
    /// Pixels (grey) or 2x2 cells (mosaic) above the threshold.
    pub count: u32,
    /// Sum of the centroid weights.
    pub mass: f64,
    /// Whether the thresholded blob reaches the image border (the
    /// centroid is then of a partial ball, biased inward).
    pub touches_border: bool,
    /// Whether an occluder (a finger) hid part of the ball: the centroid
    /// is of a partial ball. A tracker knows where the fingers are in its
    /// image (they are fixed to the camera during a catch) and can drop
    /// such a blob like one at the border.
    pub occluded: bool,
    /// Where the tracker looked.
    pub roi: Roi,
}

/// Renders and measures ball images; holds the scratch buffers so that a
/// render allocates nothing once they have grown. One per thread.
#[derive(Debug, Clone, Default)]
pub struct BallImager {
    circle: Vec<[f64; 2]>,
    key: [Vec<[f64; 2]>; 3],
    poly: Vec<[f64; 2]>,
    cov: Coverage,
    tmp: Vec<f32>,
    lin: Vec<f32>,
    image: Vec<u8>,
    roi: Option<Roi>,
    kernel: Vec<f32>,
    kernel_sigma: f64,
    caps_cam: Vec<Capsule>,
    relevant: Vec<occlusion::Front>,
    /// Whether the last render's occluders hid part of the ball.
    occluded: bool,
    corners: Vec<occlusion::Corner>,
}

/// Where the ball is during one exposure (camera frame) and how it is
/// rasterised.
struct Placement {
    /// Centres at the start, middle and end of the exposure.
    centres: [Vec3; 3],
    roi: Roi,
    /// Pixel of the coverage grid's corner `(0, 0)`.
    origin: [f64; 2],
    /// Blur kernel radius (px).
    kr: usize,
    /// The part of the coverage grid the ball can cover, `[x0, y0, x1, y1)`.
    active: [usize; 4],
    steps: usize,
}

impl BallImager {
    /// An imager with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// The ROI and 8-bit image (row-major, ROI-sized; a raw mosaic for a
    /// Bayer camera) of the last render, if it got that far.
    pub fn last_image(&self) -> Option<(Roi, &[u8])> {
        self.roi.map(|r| (r, self.image.as_slice()))
    }

    /// Images the ball moving from `start` to `end` (its centre at the start
    /// and end of the exposure, in the camera's parent frame) past the
    /// `occluders` (parent frame) and measures it as the controller would.
    /// `None` if the ball is behind the camera or off the image, the camera
    /// is inside it, or too little of it is above the threshold (hidden,
    /// too small or too faint). Deterministic for the `rng` state.
    pub fn measure(
        &mut self,
        cam: &BallCamera,
        look: &BallAppearance,
        start: &Vec3,
        end: &Vec3,
        occluders: &[Capsule],
        rng: &mut ChaCha8Rng,
    ) -> Option<Measured> {
        self.roi = None;
        let place = self.place(cam, look, start, end)?;
        self.rasterise(&place);
        self.occlude(cam, look, &place, occluders);
        self.blur(&place);
        self.roi = Some(place.roi);
        let exposure = Exposure {
            look,
            bayer: cam.bayer,
            roi: place.roi,
            cell_threshold: look.cell_threshold(cam.bayer) as f64,
        };
        exposure.expose(&self.lin, rng, &mut self.image);
        let occluded = self.occluded;
        self.centroid(cam, look, &place.roi)
            .map(|m| Measured { occluded, ..m })
    }

    /// The outlines, the motion steps, the ROI and the coverage grid.
    fn place(
        &mut self,
        cam: &BallCamera,
        look: &BallAppearance,
        start: &Vec3,
        end: &Vec3,
    ) -> Option<Placement> {
        let r = look.radius_m;
        let to_cam = |p: &Vec3| (cam.cam_from_parent * Point3::from(*p)).coords;
        let (c0, c1) = (to_cam(start), to_cam(end));
        let centres = [c0, 0.5 * (c0 + c1), c1];
        let finite = centres.iter().all(|c| c.iter().all(|v| v.is_finite()));
        if !(finite && r > 0.0) || centres.iter().any(|c| c.norm() <= r * (1.0 + 1e-9)) {
            return None;
        }
        let off_field = |c: &Vec3| {
            let angle = (c.z / c.norm()).clamp(-1.0, 1.0).acos();
            angle - (r / c.norm()).asin() > cam.max_angle
        };
        if centres.iter().all(off_field) {
            return None;
        }
        let alpha = (r / centres[1].norm()).asin();
        let n = silhouette::vertex_count(cam, alpha);
        if self.circle.len() != n {
            silhouette::unit_circle(n, &mut self.circle);
        }
        let (e1, _) = silhouette::tangent_frame(&centres[1].normalize());
        for (k, c) in centres.iter().enumerate() {
            silhouette::outline(cam, c, r, &e1, &self.circle, &mut self.key[k])?;
        }
        let step = (1.5 * look.blur_px).clamp(MOTION_STEP_PX[0], MOTION_STEP_PX[1]);
        let steps = (silhouette::motion_px(&self.key) / step).ceil() as usize;
        let kr = self.kernel_for(look.blur_px);
        let margin = look.roi_margin_px.max(0.0) + 3.0 * look.blur_px.max(0.0) + 1.0;
        let roi = tracker_roi(cam, silhouette::bounds(&self.key), margin)?;
        let origin = [
            roi.x0 as f64 - kr as f64 - 0.5,
            roi.y0 as f64 - kr as f64 - 0.5,
        ];
        let active = active_cells(silhouette::bounds(&self.key), origin, &roi, kr);
        Some(Placement {
            centres,
            roi,
            origin,
            active,
            kr,
            steps: steps.clamp(1, MAX_MOTION_STEPS),
        })
    }

    /// The blur kernel for `sigma` (cached); its radius (0: no blur).
    fn kernel_for(&mut self, sigma: f64) -> usize {
        if !(sigma.is_finite() && sigma > 0.0) {
            self.kernel.clear();
            return 0;
        }
        if self.kernel.is_empty() || self.kernel_sigma != sigma {
            self.kernel = gaussian_kernel(sigma);
            self.kernel_sigma = sigma;
        }
        self.kernel.len() / 2
    }

    /// The exposure-averaged area coverage of the ball on the grid.
    fn rasterise(&mut self, p: &Placement) {
        let (w, h) = (p.roi.w as usize + 2 * p.kr, p.roi.h as usize + 2 * p.kr);
        self.cov.reset(w, h);
        let shift = [-p.origin[0], -p.origin[1]];
        let weight = 1.0 / p.steps as f64;
        for s in 0..p.steps {
            let tau = (s as f64 + 0.5) / p.steps as f64;
            silhouette::interpolate(&self.key, tau, shift, &mut self.poly);
            self.cov.add_polygon(&self.poly, weight);
        }
        self.cov.accumulate(p.active);
    }

    /// Hides what the capsules hide.
    fn occlude(
        &mut self,
        cam: &BallCamera,
        look: &BallAppearance,
        p: &Placement,
        occluders: &[Capsule],
    ) {
        self.occluded = false;
        if occluders.is_empty() {
            return;
        }
        self.caps_cam.clear();
        self.caps_cam.extend(
            occluders
                .iter()
                .map(|c| c.transformed(&cam.cam_from_parent)),
        );
        let axis = p.centres[1].normalize();
        let r = look.radius_m;
        let f = cam.model.fx().min(cam.model.fy());
        let pad = (p.kr as f64 + look.roi_margin_px.max(0.0) + 2.0) / f;
        let half_angle = p
            .centres
            .iter()
            .map(|c| (c.normalize().dot(&axis)).clamp(-1.0, 1.0).acos() + (r / c.norm()).asin())
            .fold(0.0, f64::max)
            + pad;
        let far = p.centres.iter().map(|c| c.norm()).fold(0.0, f64::max) + r;
        occlusion::relevant(&self.caps_cam, &axis, half_angle, far, &mut self.relevant);
        if self.relevant.is_empty() {
            return;
        }
        let occ = Occluders {
            fronts: &self.relevant,
            centre: p.centres[1],
            radius: r,
        };
        let fit = RayFit::new(cam, &axis, half_angle);
        let model = &cam.model;
        let ray = |u: f64, v: f64| match &fit {
            Some(f) => Some(f.ray(u, v)),
            None => model.unproject(&Vector2::new(u, v)).ok(),
        };
        self.occluded = occlusion::apply(&mut self.cov, p.origin, &ray, &occ, &mut self.corners);
    }

    /// The blurred coverage of the ROI.
    fn blur(&mut self, p: &Placement) {
        if p.kr == 0 {
            raster::copy_plain(&self.cov, &mut self.lin);
        } else {
            let k = &self.kernel;
            raster::blur_valid(&self.cov, k, p.active, &mut self.tmp, &mut self.lin);
        }
    }

    /// The controller's centroid of the ROI image, in image pixels.
    fn centroid(&self, cam: &BallCamera, look: &BallAppearance, roi: &Roi) -> Option<Measured> {
        let (w, h) = (roi.w, roi.h);
        let local = Roi::full(w, h);
        let th = look.cell_threshold(cam.bayer);
        let c = match cam.bayer {
            None => centroid_gray(&self.image, w, h, &local, look.threshold, look.min_count),
            Some(_) => centroid_bayer(&self.image, w, h, &local, th, look.min_count),
        }
        .ok()?;
        let cell = if cam.bayer.is_some() { 2 } else { 1 };
        Some(Measured {
            uv: [c.uv.x + roi.x0 as f64, c.uv.y + roi.y0 as f64],
            count: c.count,
            mass: c.mass,
            touches_border: touches_border(&self.image, roi, &cam.model, cell, th as u32),
            occluded: false,
            roi: *roi,
        })
    }
}

/// The ROI of a tracker around the outlines' bounds `[u0, v0, u1, v1]`
/// grown by `margin` px, clipped to the image; even-aligned (whole 2x2
/// cells) on a mosaic. `None` if nothing is left.
fn tracker_roi(cam: &BallCamera, b: [f64; 4], margin: f64) -> Option<Roi> {
    let (w, h) = (cam.model.width as f64, cam.model.height as f64);
    // Pixel i covers [i - 0.5, i + 0.5).
    let lo = |v: f64, n: f64| (v - margin + 0.5).floor().clamp(0.0, n);
    let hi = |v: f64, n: f64| ((v + margin + 0.5).floor() + 1.0).clamp(0.0, n);
    let (mut x0, mut y0) = (lo(b[0], w) as u32, lo(b[1], h) as u32);
    let (mut x1, mut y1) = (hi(b[2], w) as u32, hi(b[3], h) as u32);
    if cam.bayer.is_some() {
        (x0, y0) = (x0 & !1, y0 & !1);
        x1 = (x1 + (x1 - x0.min(x1)) % 2).min(cam.model.width & !1);
        y1 = (y1 + (y1 - y0.min(y1)) % 2).min(cam.model.height & !1);
    }
    (x1 > x0 && y1 > y0).then(|| Roi {
        x0,
        y0,
        w: x1 - x0,
        h: y1 - y0,
    })
}

/// The cells of the coverage grid (origin at pixel `origin`, the ROI grown
/// by `kr`) that the outlines' bounds `[u0, v0, u1, v1]` (grown by a pixel
/// for the interpolation between outlines) can reach.
fn active_cells(b: [f64; 4], origin: [f64; 2], roi: &Roi, kr: usize) -> [usize; 4] {
    let (w, h) = (
        (roi.w as usize + 2 * kr) as f64,
        (roi.h as usize + 2 * kr) as f64,
    );
    let lo = |v: f64, o: f64, n: f64| (v - o - 1.0).floor().clamp(0.0, n) as usize;
    let hi = |v: f64, o: f64, n: f64| (v - o + 2.0).ceil().clamp(0.0, n) as usize;
    [
        lo(b[0], origin[0], w),
        lo(b[1], origin[1], h),
        hi(b[2], origin[0], w),
        hi(b[3], origin[1], h),
    ]
}

/// Whether a measuring cell (`cell` x `cell` pixels) on the image border
/// inside the ROI sums above `th`.
fn touches_border(img: &[u8], roi: &Roi, model: &CameraModel, cell: usize, th: u32) -> bool {
    let (w, h) = (roi.w as usize, roi.h as usize);
    if w < cell || h < cell {
        return false;
    }
    let above = |x: usize, y: usize| {
        let s: u32 = (y..y + cell)
            .flat_map(|yy| (x..x + cell).map(move |xx| img[yy * w + xx] as u32))
            .sum();
        s > th
    };
    let last = |n: usize| (n / cell - 1) * cell;
    let full_w = model.width as usize / cell * cell;
    let full_h = model.height as usize / cell * cell;
    let (x_end, y_end) = (roi.x0 as usize + w, roi.y0 as usize + h);
    let cols = |x: usize| (0..=last(h)).step_by(cell).any(|y| above(x, y));
    let rows = |y: usize| (0..=last(w)).step_by(cell).any(|x| above(x, y));
    (roi.x0 == 0 && cols(0))
        || (x_end >= full_w && cols(last(w)))
        || (roi.y0 == 0 && rows(0))
        || (y_end >= full_h && rows(last(h)))
}
