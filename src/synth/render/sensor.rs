//! The sensor end of image formation: the linear (float) image, sensor noise
//! (read and shot, seeded per row) and 8-bit quantisation.

use image::GrayImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use super::ImageFormation;
use crate::capture::bayer::{gray_from_raw, quantise};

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

/// Adds sensor noise (deterministic for the seed) and quantises to 8 bits.
pub(super) fn add_noise_and_quantise(
    img: &LinearImage,
    formation: &ImageFormation,
    seed: u64,
) -> GrayImage {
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
