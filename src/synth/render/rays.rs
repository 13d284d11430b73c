//! The ray map of one camera: the unit bearing of every sub-pixel sample,
//! computed once from the TRUE lens's unprojection and shared by all its
//! renders.

use rayon::prelude::*;

/// The largest number of sub-pixel samples per axis a [`RayMap`] holds
/// (larger requests are clamped to it).
pub const MAX_SAMPLES_PER_AXIS: u32 = 16;

/// The largest number of sub-pixel samples (width * height * n * n) a
/// [`RayMap`] may hold (about 3 GiB of rays).
pub const MAX_RAY_SAMPLES: usize = 1 << 28;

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
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) samples_per_axis: u32,
    /// Unit bearings; `x` is NaN where there is no ray.
    pub(super) rays: Vec<[f32; 3]>,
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
