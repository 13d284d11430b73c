//! Honesty of the corners' own standard deviations ([`Corner::sigma_px`]):
//! synthetic renders with exact truth, extra sensor noise drawn per view,
//! corners binned by predicted sigma and compared with their actual error.

use super::*;

/// `(predicted sigma, actual error vector)` of every corner found in `views`
/// after adding Gaussian noise of a per-view sigma in `extra_noise` DN.
fn corner_errors(
    views: &[View],
    cols: usize,
    rows: usize,
    extra_noise: (f64, f64),
    seed: u64,
    opts: &DetectOptions,
) -> Vec<(f64, Vector2<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for v in views {
        let s: f64 = rng.random_range(extra_noise.0..extra_noise.1);
        let mut img = v.img.clone();
        for p in img.pixels_mut() {
            let n: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
            p.0[0] = (p.0[0] as f64 + s * n).round().clamp(0.0, 255.0) as u8;
        }
        let Ok(det) = detect_checkerboard(&img, cols, rows, opts) else {
            continue;
        };
        let (_, rev) = match_orientation(&det, &v.truth);
        let n = v.truth.len();
        for (k, c) in det.corners.iter().enumerate() {
            if c.refined.is_refined() {
                let t = v.truth[if rev { n - 1 - k } else { k }];
                out.push((c.sigma_px, c.px - t));
            }
        }
    }
    out
}

/// Rows `(predicted RMS sigma, actual per-axis RMS error, corners)` of
/// `bins` equal-count bins by predicted sigma.
fn calibration_table(mut e: Vec<(f64, Vector2<f64>)>, bins: usize) -> Vec<(f64, f64, usize)> {
    e.sort_by(|a, b| a.0.total_cmp(&b.0));
    let per = e.len().div_ceil(bins).max(1);
    e.chunks(per)
        .map(|c| {
            let n = c.len() as f64;
            let pred = (c.iter().map(|(s, _)| s * s).sum::<f64>() / n).sqrt();
            let act = (c.iter().map(|(_, d)| d.norm_squared()).sum::<f64>() / (2.0 * n)).sqrt();
            (pred, act, c.len())
        })
        .collect()
}

/// Predicted and actual errors agree per bin (ratio 0.75-1.33) over a
/// range of conditions (hand camera and 640x480, plain and hard light,
/// 0-10 grey levels of extra noise), and the bins spread more than 3x:
/// with the edge model, the default (and the saddle fit's sigma on the
/// corners it falls back on).
#[test]
fn corner_sigma_predicts_the_actual_error() {
    sigma_is_honest(&DetectOptions {
        edge_model: true,
        ..DetectOptions::default()
    });
}

/// The same for the saddle fit alone (`edge_model: false`).
#[test]
fn saddle_sigma_predicts_the_actual_error() {
    sigma_is_honest(&DetectOptions {
        edge_model: false,
        ..DetectOptions::default()
    });
}

fn sigma_is_honest(opts: &DetectOptions) {
    let mut all = Vec::new();
    let cam = hand_camera("thumb_tip");
    for (k, light) in [&NORMAL_LIGHT, &LOW_CONTRAST_UNEVEN]
        .into_iter()
        .enumerate()
    {
        let views = synth_views(&cam, 7, 5, (7.0, 15.0), 16, 70 + k as u64, light);
        all.extend(corner_errors(&views, 7, 5, (0.0, 8.0), 80 + k as u64, opts));
    }
    let big = camera_640x480();
    for (k, light) in [&NORMAL_LIGHT, &LOW_CONTRAST_UNEVEN]
        .into_iter()
        .enumerate()
    {
        let views = synth_views(&big, 9, 6, (15.0, 40.0), 10, 90 + k as u64, light);
        all.extend(corner_errors(
            &views,
            9,
            6,
            (0.0, 10.0),
            100 + k as u64,
            opts,
        ));
    }
    let table = calibration_table(all, 8);
    eprintln!("predicted sigma | actual RMS (per axis) | ratio | corners");
    for (p, a, n) in &table {
        eprintln!("{p:.4} | {a:.4} | {:.2} | {n}", a / p);
    }
    // Honest in scale in every bin, and it tells good corners from bad.
    for (p, a, _) in &table {
        assert!(a / p > 0.75 && a / p < 1.33, "predicted {p}, actual {a}");
    }
    let (first, last) = (table[0], table[table.len() - 1]);
    assert!(last.1 > 3.0 * first.1, "no spread: {first:?} .. {last:?}");
}
