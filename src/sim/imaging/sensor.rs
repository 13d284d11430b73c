//! The sensor end: the blurred coverage of the ROI to grey levels, the raw
//! mosaic's channel gains, read and shot noise, 8-bit quantisation.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::BallAppearance;
use crate::capture::bayer::{BayerPattern, quantise};
use crate::controller::centroid::Roi;

/// Standard deviations above its mean a pixel may be pushed by noise
/// (noise beyond this has a probability below 1e-9).
const NOISE_REACH: f64 = 6.0;

/// What the sensor does to one ROI.
pub(super) struct Exposure<'a> {
    pub look: &'a BallAppearance,
    pub bayer: Option<BayerPattern>,
    pub roi: Roi,
    /// The threshold of one measuring cell (a pixel, or a 2x2 Bayer cell).
    pub cell_threshold: f64,
}

impl Exposure<'_> {
    /// The linear level and noise standard deviation of ROI pixel `(x, y)`
    /// covered to `b` by the ball.
    #[inline]
    fn level(&self, x: usize, y: usize, b: f32) -> (f64, f64) {
        let l = self.look;
        let mut v = l.background_level + (l.ball_level - l.background_level) * b as f64;
        if let Some(p) = self.bayer {
            let ch = p.channel_at(self.roi.x0 + x as u32, self.roi.y0 + y as u32);
            v *= l.channel_gains[ch];
        }
        let var = l.read_noise_dn * l.read_noise_dn + l.shot_noise * v.max(0.0);
        (v, var.sqrt())
    }

    /// Writes the 8-bit ROI image of the blurred coverage `lin` (ROI
    /// size). Measuring cells that cannot reach the threshold even with
    /// [`NOISE_REACH`] sigmas of noise are quantised without noise: they
    /// add nothing to the centroid either way, and most of a ROI is such
    /// background.
    pub fn expose(&self, lin: &[f32], rng: &mut ChaCha8Rng, out: &mut Vec<u8>) {
        let (w, h) = (self.roi.w as usize, self.roi.h as usize);
        out.clear();
        out.resize(w * h, 0);
        let cell = if self.bayer.is_some() { 2 } else { 1 };
        for cy in (0..h).step_by(cell) {
            for cx in (0..w).step_by(cell) {
                let (x1, y1) = ((cx + cell).min(w), (cy + cell).min(h));
                let reach: f64 = (cy..y1)
                    .flat_map(|y| (cx..x1).map(move |x| (x, y)))
                    .map(|(x, y)| {
                        let (v, s) = self.level(x, y, lin[y * w + x]);
                        v + NOISE_REACH * s + 0.5
                    })
                    .sum();
                let noisy = reach > self.cell_threshold;
                for y in cy..y1 {
                    for x in cx..x1 {
                        let (v, s) = self.level(x, y, lin[y * w + x]);
                        let z: f64 = if noisy {
                            rng.sample(StandardNormal)
                        } else {
                            0.0
                        };
                        out[y * w + x] = quantise((v + s * z) as f32);
                    }
                }
            }
        }
    }
}
