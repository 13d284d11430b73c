//! Bayer colour-filter arrays: the layout of a raw mosaic and its
//! demosaicing to 8-bit grey.
//!
//! Real image loading ([`crate::capture::load_gray`]) demosaics raw captures
//! with this module; the synthetic renderer ([`crate::synth::render`]) uses
//! the same [`BayerPattern`] to mosaic its output. [`BayerPattern`]s are named
//! by the top-left 2x2 block read row by row (`Rggb` = `R G / G B`).

use image::GrayImage;
use rayon::prelude::*;

pub use tagan_runtime::camera::bayer::BayerPattern;

/// Rounds (half away from zero) and clamps a grey level to 8 bits, NaN to
/// 0 (shared with the renderers). Exactly `v.round().clamp(0.0, 255.0) as
/// u8`, without `round`'s library call (it is one on baseline x86-64).
#[inline]
pub(crate) fn quantise(v: f32) -> u8 {
    let c = v.clamp(0.0, 255.0);
    if c.is_nan() {
        return 0;
    }
    // The integer part, and the fraction (exact: both below 256).
    let t = c as u8;
    t + (c - t as f32 >= 0.5) as u8
}

/// A grey image of `bytes` (row-major), or a black one if the size is wrong.
pub(crate) fn gray_from_raw(width: u32, height: u32, bytes: Vec<u8>) -> GrayImage {
    GrayImage::from_raw(width, height, bytes).unwrap_or_else(|| GrayImage::new(width, height))
}

/// Reflect-101 border index (`-1 -> 1`), which keeps the Bayer parity.
#[inline]
fn reflect101(i: i64, n: i64) -> i64 {
    if n <= 1 {
        return 0;
    }
    let period = 2 * (n - 1);
    let m = i.rem_euclid(period);
    if m < n { m } else { period - m }
}

/// Demosaics a raw Bayer image into a grey image of the same size: bilinear
/// interpolation of each channel (the mean of the same-channel sites in the
/// 3x3 neighbourhood, reflect-101 borders), then Rec. 601 luma
/// `0.299 R + 0.587 G + 0.114 B`, rounded to 8 bits. No white balance (for a
/// grey target seen through unequal channel gains use
/// [`demosaic_to_gray_balanced`]).
pub fn demosaic_to_gray(raw: &GrayImage, pattern: BayerPattern) -> GrayImage {
    demosaic_to_gray_balanced(raw, pattern, [1.0, 1.0, 1.0])
}

/// As [`demosaic_to_gray`], but each raw value is first divided by its
/// channel's gain (`[r, g, b]`, as in
/// [`crate::synth::render::ImageFormation::channel_gains`]), so
/// a grey target comes out at its grey level. Gains that are not finite and
/// positive are taken as 1.
pub fn demosaic_to_gray_balanced(
    raw: &GrayImage,
    pattern: BayerPattern,
    channel_gains: [f64; 3],
) -> GrayImage {
    let (w, h) = raw.dimensions();
    let inv_gain = channel_gains.map(|g| {
        if g.is_finite() && g > 0.0 {
            1.0 / g as f32
        } else {
            1.0
        }
    });
    let src = raw.as_raw();
    let (wi, hi) = (w as i64, h as i64);
    let mut out = vec![0u8; src.len()];
    if w == 0 {
        return gray_from_raw(w, h, out);
    }
    const LUMA: [f32; 3] = [0.299, 0.587, 0.114];
    out.par_chunks_mut(w as usize)
        .enumerate()
        .for_each(|(y, row)| {
            let y = y as i64;
            for (x, o) in row.iter_mut().enumerate() {
                let x = x as i64;
                let own = pattern.channel_at(x as u32, y as u32);
                let own_value = src[(y * wi + x) as usize] as f32 * inv_gain[own];
                let mut sum = [0.0f32; 3];
                let mut count = [0u32; 3];
                for dy in -1..=1 {
                    let yy = reflect101(y + dy, hi);
                    for dx in -1..=1 {
                        let xx = reflect101(x + dx, wi);
                        let c = pattern.channel_at(xx as u32, yy as u32);
                        if c == own {
                            continue;
                        }
                        sum[c] += src[(yy * wi + xx) as usize] as f32 * inv_gain[c];
                        count[c] += 1;
                    }
                }
                let mut grey = 0.0;
                for c in 0..3 {
                    let value = if c == own {
                        own_value
                    } else if count[c] > 0 {
                        sum[c] / count[c] as f32
                    } else {
                        own_value
                    };
                    grey += LUMA[c] * value;
                }
                *o = quantise(grey);
            }
        });
    gray_from_raw(w, h, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantise_rounds_as_round_does() {
        let reference = |v: f32| v.round().clamp(0.0, 255.0) as u8;
        let mut values: Vec<f32> = (0..2_700_000).map(|k| -3.0 + k as f32 * 1e-4).collect();
        // Every half-integer and its neighbours, and the odd ones out.
        for k in -4..520 {
            let h = k as f32 * 0.5;
            let b = h.to_bits();
            values.extend([
                h,
                f32::from_bits(b.wrapping_add(1)),
                f32::from_bits(b.wrapping_sub(1)),
            ]);
        }
        values.extend([
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            1e30,
            -1e30,
        ]);
        for v in values {
            assert_eq!(quantise(v), reference(v), "{v:e}");
        }
    }

    #[test]
    fn layouts_read_row_by_row() {
        let block = |p: BayerPattern| {
            [
                p.channel_at(0, 0),
                p.channel_at(1, 0),
                p.channel_at(0, 1),
                p.channel_at(1, 1),
            ]
        };
        assert_eq!(block(BayerPattern::Rggb), [0, 1, 1, 2]);
        assert_eq!(block(BayerPattern::Bggr), [2, 1, 1, 0]);
        assert_eq!(block(BayerPattern::Grbg), [1, 0, 2, 1]);
        assert_eq!(block(BayerPattern::Gbrg), [1, 2, 0, 1]);
        // The layout repeats every two pixels.
        for p in BayerPattern::ALL {
            assert_eq!(p.channel_at(4, 6), p.channel_at(0, 0));
            assert_eq!(p.channel_at(7, 3), p.channel_at(1, 1));
        }
    }

    #[test]
    fn a_grey_target_through_channel_gains_demosaics_to_its_level() {
        let gains = [0.5, 1.0, 0.8];
        for pattern in BayerPattern::ALL {
            let raw = GrayImage::from_fn(9, 7, |x, y| {
                image::Luma([(200.0 * gains[pattern.channel_at(x, y)]) as u8])
            });
            let grey = demosaic_to_gray_balanced(&raw, pattern, gains);
            assert!(grey.pixels().all(|p| p[0] == 200), "{pattern:?}");
            // Without white balance the level is the luma of the gains.
            let plain = demosaic_to_gray(&raw, pattern);
            let luma = 200.0 * (0.299 * 0.5 + 0.587 + 0.114 * 0.8);
            assert!(
                plain.pixels().all(|p| (p[0] as f64 - luma).abs() <= 1.0),
                "{pattern:?}"
            );
        }
        assert!(demosaic_to_gray(&GrayImage::new(0, 0), BayerPattern::Rggb).is_empty());
        assert_eq!(
            demosaic_to_gray(&GrayImage::new(1, 1), BayerPattern::Rggb).dimensions(),
            (1, 1)
        );
    }
}
