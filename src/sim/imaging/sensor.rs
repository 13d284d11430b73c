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

/// The sensor's response at one site: level `offset + slope * coverage`,
/// noise variance `read2 + shot * level`.
#[derive(Clone, Copy)]
struct Site {
    offset: f32,
    slope: f32,
    read2: f32,
    shot: f32,
}

impl Site {
    #[inline]
    fn level(&self, b: f32) -> f32 {
        self.offset + self.slope * b
    }

    #[inline]
    fn noisy(&self, b: f32, rng: &mut ChaCha8Rng) -> u8 {
        let v = self.level(b);
        let z: f32 = rng.sample(StandardNormal);
        quantise(v + (self.read2 + self.shot * v.max(0.0)).sqrt() * z)
    }
}

impl Exposure<'_> {
    /// The sites of a 2x2 block at the ROI's origin (all alike for grey).
    fn sites(&self) -> [[Site; 2]; 2] {
        let l = self.look;
        let site = |g: f64| Site {
            offset: (g * l.background_level) as f32,
            slope: (g * (l.ball_level - l.background_level)) as f32,
            read2: (l.read_noise_dn * l.read_noise_dn) as f32,
            shot: (l.shot_noise.max(0.0) * g) as f32,
        };
        let gain = |x: u32, y: u32| match self.bayer {
            Some(p) => l.channel_gains[p.channel_at(self.roi.x0 + x, self.roi.y0 + y)],
            None => 1.0,
        };
        [
            [site(gain(0, 0)), site(gain(1, 0))],
            [site(gain(0, 1)), site(gain(1, 1))],
        ]
    }

    /// The largest coverage at which no measuring cell can reach the
    /// threshold even with [`NOISE_REACH`] sigmas of noise on every site
    /// (-1: every cell can; 1 or more: none can).
    fn quiet_coverage(&self, sites: &[[Site; 2]; 2]) -> f32 {
        let cell: &[Site] = match self.bayer {
            Some(_) => sites.as_flattened(),
            None => &sites[0][..1],
        };
        let reach = |b: f32| -> f64 {
            cell.iter()
                .map(|s| {
                    let v = s.level(b) as f64;
                    v + NOISE_REACH * (s.read2 as f64 + s.shot as f64 * v.max(0.0)).sqrt() + 0.5
                })
                .sum()
        };
        let th = self.cell_threshold;
        if reach(1.0) <= th && reach(0.0) <= th {
            return 2.0;
        }
        if reach(0.0) > th || reach(1.0) <= reach(0.0) {
            return -1.0;
        }
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        for _ in 0..16 {
            let mid = 0.5 * (lo + hi);
            if reach(mid) <= th { lo = mid } else { hi = mid }
        }
        lo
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
        let sites = self.sites();
        let quiet = self.quiet_coverage(&sites);
        if self.bayer.is_none() {
            let s = sites[0][0];
            for (o, &b) in out.iter_mut().zip(lin) {
                *o = if b <= quiet {
                    quantise(s.level(b))
                } else {
                    s.noisy(b, rng)
                };
            }
            return;
        }
        // Whole 2x2 cells (the ROI is even-aligned; an odd last row or
        // column belongs to no cell and is written without noise).
        for cy in (0..h).step_by(2) {
            for cx in (0..w).step_by(2) {
                let full = cx + 1 < w && cy + 1 < h;
                let at = |x: usize, y: usize| lin[y * w + x];
                let loud = full
                    && (at(cx, cy) > quiet
                        || at(cx + 1, cy) > quiet
                        || at(cx, cy + 1) > quiet
                        || at(cx + 1, cy + 1) > quiet);
                for y in cy..(cy + 2).min(h) {
                    for x in cx..(cx + 2).min(w) {
                        let (s, b) = (sites[y & 1][x & 1], at(x, y));
                        out[y * w + x] = if loud {
                            s.noisy(b, rng)
                        } else {
                            quantise(s.level(b))
                        };
                    }
                }
            }
        }
    }
}
