//! Ball centroids from camera images (paper sec. 4.1-4.2): threshold plus
//! image moments inside a region of interest. Grey images (the hand
//! cameras, after any colour conversion) and raw Bayer mosaics (the external
//! cameras) are both handled without demosaicing: on a mosaic the moments
//! are taken over 2x2 cells (the sum of one R, two G and one B sample, the
//! same for every layout), so the colour filter's checkerboard does not
//! make the centroid jump from pixel to pixel. A cell's sum is counted at
//! the cell's centre, though, so when the sites respond unequally to the
//! ball (red and blue gains differ) the centroid is offset by a constant
//! `-(g_right - g_left) / (2 g_cell)` px along x, where `g_right` and
//! `g_left` are the summed gains of the cell's right and left column and
//! `g_cell` of all four (likewise rows along y): -0.029 px on both axes
//! for an RGGB mosaic with gains 0.6 / 1.0 / 0.8 (measured in
//! `sim::imaging`'s tests). Subtract it, or white-balance, if that matters.
//!
//! Weights are `value - threshold` above the threshold (sub-pixel accurate
//! for a blurred ball). No allocation; fast enough for 512x512 at 1 kHz
//! with a ROI around the predicted position.

use nalgebra::Vector2;

/// A rectangle of pixels `[x0, x0 + w) x [y0, y0 + h)`; clipped to the
/// image when used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// Left column.
    pub x0: u32,
    /// Top row.
    pub y0: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl Roi {
    /// The whole image.
    pub fn full(width: u32, height: u32) -> Roi {
        Roi {
            x0: 0,
            y0: 0,
            w: width,
            h: height,
        }
    }

    /// A square of half-size `half` around `(u, v)` (clipped later).
    pub fn around(u: f64, v: f64, half: u32) -> Roi {
        let (u, v) = (
            if u.is_finite() { u.max(0.0) } else { 0.0 },
            if v.is_finite() { v.max(0.0) } else { 0.0 },
        );
        let x0 = (u as u32).saturating_sub(half);
        let y0 = (v as u32).saturating_sub(half);
        Roi {
            x0,
            y0,
            w: half.saturating_mul(2).saturating_add(1),
            h: half.saturating_mul(2).saturating_add(1),
        }
    }
}

/// A measured centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Centroid {
    /// Pixel position (OpenCV convention: centre of the top-left pixel is 0).
    pub uv: Vector2<f64>,
    /// Number of pixels (grey) or 2x2 cells (Bayer) above the threshold.
    pub count: u32,
    /// Sum of weights.
    pub mass: f64,
}

/// Why no centroid was measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CentroidError {
    /// The buffer is shorter than `width * height`.
    #[error("the image buffer has {len} bytes, width x height needs {needed}")]
    BufferTooSmall {
        /// Bytes given.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// The ROI is empty after clipping to the image.
    #[error("the region of interest is empty inside the image")]
    EmptyRoi,
    /// Fewer than `min_count` pixels above the threshold.
    #[error("no ball: {count} pixels above the threshold, fewer than asked for")]
    NotFound {
        /// Pixels (or cells) found.
        count: u32,
    },
}

fn clip(roi: &Roi, width: u32, height: u32) -> Option<(usize, usize, usize, usize)> {
    let x0 = roi.x0.min(width);
    let y0 = roi.y0.min(height);
    let x1 = roi.x0.saturating_add(roi.w).min(width);
    let y1 = roi.y0.saturating_add(roi.h).min(height);
    if x1 <= x0 || y1 <= y0 {
        None
    } else {
        Some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
    }
}

fn check_len(img: &[u8], width: u32, height: u32) -> Result<(), CentroidError> {
    let needed = (width as usize).saturating_mul(height as usize);
    if img.len() < needed {
        Err(CentroidError::BufferTooSmall {
            len: img.len(),
            needed,
        })
    } else {
        Ok(())
    }
}

/// Centroid of the pixels brighter than `threshold` in `roi` of a grey
/// image (row-major, `width` bytes per row).
pub fn centroid_gray(
    img: &[u8],
    width: u32,
    height: u32,
    roi: &Roi,
    threshold: u8,
    min_count: u32,
) -> Result<Centroid, CentroidError> {
    check_len(img, width, height)?;
    let (x0, y0, x1, y1) = clip(roi, width, height).ok_or(CentroidError::EmptyRoi)?;
    let w = width as usize;
    let th = threshold as u32;
    let (mut m0, mut mx, mut my, mut count) = (0u64, 0u64, 0u64, 0u32);
    for (y, row) in img.chunks_exact(w).enumerate().take(y1).skip(y0) {
        let Some(seg) = row.get(x0..x1) else { continue };
        let (r0, rx, n) = pixel_row(seg, th);
        m0 += r0;
        mx += rx + r0 * (x0 as u64);
        my += r0 * (y as u64);
        count += n;
    }
    finish(m0, mx, my, count, min_count, 0.0)
}

/// Centroid over 2x2 cells of a raw Bayer mosaic whose cell sum exceeds
/// `threshold` (0..=1020). The ROI is aligned to even rows and columns.
pub fn centroid_bayer(
    raw: &[u8],
    width: u32,
    height: u32,
    roi: &Roi,
    threshold: u16,
    min_count: u32,
) -> Result<Centroid, CentroidError> {
    check_len(raw, width, height)?;
    let aligned = Roi {
        x0: roi.x0 & !1,
        y0: roi.y0 & !1,
        w: roi.w + (roi.x0 & 1),
        h: roi.h + (roi.y0 & 1),
    };
    let (x0, y0, x1, y1) =
        clip(&aligned, width & !1, height & !1).ok_or(CentroidError::EmptyRoi)?;
    let w = width as usize;
    let th = threshold as u32;
    let (mut m0, mut mx, mut my, mut count) = (0u64, 0u64, 0u64, 0u32);
    let cells_x = (x1 - x0) / 2;
    let mut y = y0;
    while y + 1 < y1 {
        let (Some(a), Some(b)) = (
            raw.get(y * w + x0..y * w + x0 + 2 * cells_x),
            raw.get((y + 1) * w + x0..(y + 1) * w + x0 + 2 * cells_x),
        ) else {
            break;
        };
        let (r0, rx, n) = cell_row(a, b, th);
        // Cell i covers columns x0 + 2i, x0 + 2i + 1: its centre is x0 + 2i + 0.5.
        m0 += r0;
        mx += 2 * rx + r0 * (x0 as u64);
        my += r0 * (y as u64);
        count += n;
        y += 2;
    }
    finish(m0, mx, my, count, min_count, 0.5)
}

/// One row of grey pixels: the sum of the weights, the sum of weight
/// times index, and the number of pixels above `th`; a row whose brightest
/// pixel is not above `th` is skipped after a cheap maximum.
#[inline]
fn pixel_row(seg: &[u8], th: u32) -> (u64, u64, u32) {
    if seg.iter().fold(0u8, |m, &v| m.max(v)) as u32 <= th {
        return (0, 0, 0);
    }
    let (mut r0, mut rx, mut n) = (0u64, 0u64, 0u32);
    for (k, block) in seg.chunks(CELL_BLOCK).enumerate() {
        let (mut s0, mut sx, mut sn) = (0u32, 0u32, 0u32);
        for (i, &px) in block.iter().enumerate() {
            let wgt = (px as u32).saturating_sub(th);
            s0 += wgt;
            sx += wgt * i as u32;
            sn += (wgt > 0) as u32;
        }
        r0 += s0 as u64;
        rx += sx as u64 + s0 as u64 * (k * CELL_BLOCK) as u64;
        n += sn;
    }
    (r0, rx, n)
}

/// One row of 2x2 cells (`a`, `b`: the two pixel rows, equal even
/// lengths): the sum of the weights, the sum of weight times cell index, and
/// the number of cells above `th`. A row pair whose brightest pixels cannot
/// make a cell exceed `th` (a cell sum is at most `2 max(a) + 2 max(b)`) is
/// skipped after a cheap maximum; a ball's ROI is mostly such rows.
#[inline]
fn cell_row(a: &[u8], b: &[u8], th: u32) -> (u64, u64, u32) {
    let peak = |r: &[u8]| r.iter().fold(0u8, |m, &v| m.max(v)) as u32;
    if 2 * (peak(a) + peak(b)) <= th {
        return (0, 0, 0);
    }
    // Blocks of CELL_BLOCK cells keep the inner sums in u32 (vectorised).
    let (mut r0, mut rx, mut n) = (0u64, 0u64, 0u32);
    let block = 2 * CELL_BLOCK;
    for (k, (ba, bb)) in a.chunks(block).zip(b.chunks(block)).enumerate() {
        let (s0, sx, sn) = cell_block(ba, bb, th);
        r0 += s0 as u64;
        rx += sx as u64 + s0 as u64 * (k * CELL_BLOCK) as u64;
        n += sn;
    }
    (r0, rx, n)
}

/// Cells (or grey pixels) per block of [`cell_block`] and [`pixel_row`]:
/// their sums stay below `1020 * 64^2`.
const CELL_BLOCK: usize = 64;

/// [`cell_row`] over at most [`CELL_BLOCK`] cells, indices from 0.
#[inline]
fn cell_block(a: &[u8], b: &[u8], th: u32) -> (u32, u32, u32) {
    let (mut r0, mut rx, mut n) = (0u32, 0u32, 0u32);
    for (i, (pa, pb)) in a.chunks_exact(2).zip(b.chunks_exact(2)).enumerate() {
        let s = pa[0] as u32 + pa[1] as u32 + pb[0] as u32 + pb[1] as u32;
        let wgt = s.saturating_sub(th);
        r0 += wgt;
        rx += wgt * i as u32;
        n += (wgt > 0) as u32;
    }
    (r0, rx, n)
}

fn finish(
    m0: u64,
    mx: u64,
    my: u64,
    count: u32,
    min_count: u32,
    shift: f64,
) -> Result<Centroid, CentroidError> {
    if count < min_count.max(1) || m0 == 0 {
        return Err(CentroidError::NotFound { count });
    }
    let mass = m0 as f64;
    Ok(Centroid {
        uv: Vector2::new(mx as f64 / mass + shift, my as f64 / mass + shift),
        count,
        mass,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blurred disc of radius `r` at `(cu, cv)` (area-sampled), 8-bit.
    fn disc(width: u32, height: u32, cu: f64, cv: f64, r: f64, level: f64) -> Vec<u8> {
        let mut img = vec![20u8; (width * height) as usize];
        for y in 0..height {
            for x in 0..width {
                let mut cov = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let du = x as f64 - 0.375 + 0.25 * sx as f64 - cu;
                        let dv = y as f64 - 0.375 + 0.25 * sy as f64 - cv;
                        if du * du + dv * dv <= r * r {
                            cov += 1.0 / 16.0;
                        }
                    }
                }
                img[(y * width + x) as usize] = (20.0 + cov * level).round() as u8;
            }
        }
        img
    }

    #[test]
    fn gray_and_bayer_centroids_are_subpixel_accurate() {
        let (cu, cv) = (101.37, 57.81);
        let img = disc(320, 200, cu, cv, 6.0, 200.0);
        let c = centroid_gray(&img, 320, 200, &Roi::around(100.0, 60.0, 20), 60, 5).unwrap();
        let err = ((c.uv.x - cu).powi(2) + (c.uv.y - cv).powi(2)).sqrt();
        // A Bayer mosaic of a white ball: per-channel gains 0.6 / 1.0 / 0.8.
        let (bu, bv) = (301.6, 244.2);
        let grey = disc(512, 512, bu, bv, 8.0, 220.0);
        let gains = [[0.6, 1.0], [1.0, 0.8]];
        let raw: Vec<u8> = grey
            .iter()
            .enumerate()
            .map(|(i, &g)| {
                let (x, y) = (i % 512, i / 512);
                (g as f64 * gains[y & 1][x & 1]).round() as u8
            })
            .collect();
        let b = centroid_bayer(&raw, 512, 512, &Roi::around(300.0, 245.0, 24), 200, 5).unwrap();
        let berr = ((b.uv.x - bu).powi(2) + (b.uv.y - bv).powi(2)).sqrt();
        let full = centroid_bayer(&raw, 512, 512, &Roi::full(512, 512), 200, 5).unwrap();
        println!(
            "centroid error: grey {err:.3} px ({} px), Bayer {berr:.3} px ({} cells)",
            c.count, b.count
        );
        assert!(err < 0.05, "{err}");
        assert!(berr < 0.1, "{berr}");
        assert!((full.uv - b.uv).norm() < 1e-9);
        // Hostile input.
        assert_eq!(
            centroid_gray(&img[..100], 320, 200, &Roi::full(320, 200), 60, 1),
            Err(CentroidError::BufferTooSmall {
                len: 100,
                needed: 64000
            })
        );
        let far = Roi {
            x0: 400,
            y0: 10,
            w: 10,
            h: 10,
        };
        assert_eq!(
            centroid_gray(&img, 320, 200, &far, 60, 1),
            Err(CentroidError::EmptyRoi)
        );
        assert!(matches!(
            centroid_gray(&img, 320, 200, &Roi::around(250.0, 150.0, 10), 60, 1),
            Err(CentroidError::NotFound { count: 0 })
        ));
        let r = Roi::around(f64::NAN, f64::INFINITY, u32::MAX);
        assert!(centroid_gray(&img, 320, 200, &r, 60, 1).is_ok());
    }

    /// The centroid over 2x2 cells written out plainly (no row skipping):
    /// the reference the fast [`centroid_bayer`] must reproduce.
    fn reference_bayer(raw: &[u8], width: u32, roi: &Roi, th: u32) -> Option<(f64, f64, u32)> {
        let (x0, y0) = ((roi.x0 & !1) as usize, (roi.y0 & !1) as usize);
        let x1 = ((roi.x0 + roi.w) as usize).min(width as usize & !1);
        let y1 = ((roi.y0 + roi.h) as usize).min((raw.len() / width as usize) & !1);
        let (mut m0, mut mx, mut my, mut n) = (0.0, 0.0, 0.0, 0u32);
        for cy in (y0..y1.saturating_sub(1)).step_by(2) {
            for cx in (x0..x1.saturating_sub(1)).step_by(2) {
                let at = |x: usize, y: usize| raw[y * width as usize + x] as f64;
                let s = at(cx, cy) + at(cx + 1, cy) + at(cx, cy + 1) + at(cx + 1, cy + 1);
                let wgt = (s - th as f64).max(0.0);
                m0 += wgt;
                mx += wgt * (cx as f64 + 0.5);
                my += wgt * (cy as f64 + 0.5);
                n += (wgt > 0.0) as u32;
            }
        }
        (m0 > 0.0).then(|| (mx / m0, my / m0, n))
    }

    /// The grey centroid written out plainly: the reference of
    /// [`centroid_gray`].
    fn reference_gray(img: &[u8], width: u32, roi: &Roi, th: u32) -> Option<(f64, f64, u32)> {
        let (x1, y1) = (
            ((roi.x0 + roi.w) as usize).min(width as usize),
            ((roi.y0 + roi.h) as usize).min(img.len() / width as usize),
        );
        let (mut m0, mut mx, mut my, mut n) = (0.0, 0.0, 0.0, 0u32);
        for y in roi.y0 as usize..y1 {
            for x in roi.x0 as usize..x1 {
                let wgt = (img[y * width as usize + x] as f64 - th as f64).max(0.0);
                m0 += wgt;
                mx += wgt * x as f64;
                my += wgt * y as f64;
                n += (wgt > 0.0) as u32;
            }
        }
        (m0 > 0.0).then(|| (mx / m0, my / m0, n))
    }

    /// A random `w x h` image (sizes drawn from `ws` and `hs`): a dark
    /// background with a few bright pixels (so that row pairs are skipped),
    /// every 7th trial uniform noise; and a random ROI, possibly beyond the
    /// image.
    fn random_case(
        rng: &mut rand_chacha::ChaCha8Rng,
        trial: usize,
        ws: std::ops::Range<u32>,
        hs: std::ops::Range<u32>,
        blobs: usize,
    ) -> (Vec<u8>, u32, u32, Roi) {
        use rand::Rng;
        let (w, h) = (rng.random_range(ws), rng.random_range(hs));
        let bright: u8 = rng.random_range(0..=255);
        let mut img: Vec<u8> = (0..w * h).map(|_| rng.random_range(0..40u8)).collect();
        for _ in 0..rng.random_range(0..blobs) {
            let i = rng.random_range(0..img.len());
            img[i] = bright;
        }
        if trial.is_multiple_of(7) {
            img.iter_mut().for_each(|v| *v = rng.random());
        }
        let roi = Roi {
            x0: rng.random_range(0..w),
            y0: rng.random_range(0..h),
            w: rng.random_range(1..w + 3),
            h: rng.random_range(1..h + 3),
        };
        (img, w, h, roi)
    }

    /// Asserts that the fast centroid equals the reference one (1e-9 px,
    /// same count) or both find nothing; true if both found one.
    fn same_centroid(
        trial: usize,
        fast: Option<Centroid>,
        reference: Option<(f64, f64, u32)>,
    ) -> bool {
        match (fast, reference) {
            (Some(c), Some((u, v, n))) => {
                assert!(
                    (c.uv.x - u).abs() < 1e-9 && (c.uv.y - v).abs() < 1e-9,
                    "{trial}"
                );
                assert_eq!(c.count, n, "{trial}");
                true
            }
            (None, None) => false,
            (f, r) => panic!("trial {trial}: fast {f:?} vs reference {r:?}"),
        }
    }

    #[test]
    fn fast_gray_centroid_matches_the_reference_on_random_images() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let mut compared = 0;
        for trial in 0..400 {
            let (img, w, h, roi) = random_case(&mut rng, trial, 1..200, 1..60, 6);
            let th: u8 = rng.random_range(0..=255);
            let fast = centroid_gray(&img, w, h, &roi, th, 1).ok();
            compared += same_centroid(trial, fast, reference_gray(&img, w, &roi, th as u32)) as u32;
        }
        assert!(compared > 100, "{compared}");
    }

    #[test]
    fn fast_bayer_centroid_matches_the_reference_on_random_images() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut compared, mut skipped_rows_seen) = (0, false);
        for trial in 0..400 {
            let (raw, w, h, roi) = random_case(&mut rng, trial, 2..90, 2..70, 4);
            let th: u16 = rng.random_range(0..=1020);
            skipped_rows_seen |= th > 160;
            let fast = centroid_bayer(&raw, w, h, &roi, th, 1).ok();
            compared +=
                same_centroid(trial, fast, reference_bayer(&raw, w, &roi, th as u32)) as u32;
        }
        assert!(compared > 100 && skipped_rows_seen, "{compared}");
    }
}
