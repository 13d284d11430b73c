//! Optics on the linear image: Gaussian blur (mean-preserving borders),
//! vignetting, and the Bayer mosaic's per-site channel gains.

use rayon::prelude::*;

use super::{ImageFormation, LinearImage};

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
pub(crate) fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let radius = (4.0 * sigma).ceil().clamp(1.0, 1000.0) as isize;
    let weights: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = weights.iter().sum();
    weights.iter().map(|w| (w / sum) as f32).collect()
}

/// Separable Gaussian blur in place (mean-preserving borders).
pub(super) fn blur(img: &mut LinearImage, sigma: f64) {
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
pub(super) fn apply_vignetting_and_gains(img: &mut LinearImage, formation: &ImageFormation) {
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
