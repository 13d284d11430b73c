//! Image formation after coverage: blur, vignetting, sensor noise,
//! determinism for a seed, and the Bayer mosaic (per-site channels, and its
//! demosaic against the grey render).

use super::*;
use crate::capture::bayer::{BayerPattern, demosaic_to_gray, demosaic_to_gray_balanced};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn blur_keeps_the_mean() {
    let b = board();
    let rays = RayMap::new(W, H, 2, pin_unproject);
    let sharp_f = ImageFormation::default();
    let blur_f = ImageFormation {
        blur_sigma_px: 1.5,
        ..sharp_f
    };
    let sharp = render_board_linear(&b, &tilted(), &rays, &sharp_f, &RenderOptions::default());
    let blurred = render_board_linear(&b, &tilted(), &rays, &blur_f, &RenderOptions::default());
    let (m0, m1) = (sharp.mean(), blurred.mean());
    println!("mean sharp {m0:.5}, blurred {m1:.5}");
    assert!((m0 - m1).abs() < 1e-4 * m0);
    let changed = sharp
        .data
        .iter()
        .zip(&blurred.data)
        .filter(|(a, b)| (*a - *b).abs() > 5.0)
        .count();
    assert!(
        changed > 1000,
        "blur did nothing ({changed} pixels changed)"
    );
}

fn std_dev(img: &GrayImage) -> (f64, f64) {
    let v: Vec<f64> = img.pixels().map(|p| p[0] as f64).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    (mean, var.sqrt())
}

#[test]
fn noise_has_the_configured_sigma() {
    let b = board();
    let rays = RayMap::new(W, H, 1, pin_unproject);
    let f = ImageFormation {
        noise_sigma: 4.0,
        background_level: 128.0,
        ..ImageFormation::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mean, sd) = std_dev(&render_board(&b, &from_behind(), &rays, &f, &mut rng));
    let expect = (16.0f64 + 1.0 / 12.0).sqrt();
    println!("read noise: mean {mean:.3}, sd {sd:.4} (expected {expect:.4})");
    assert!((sd - expect).abs() < 0.1 * expect && (mean - 128.0).abs() < 0.1);
    let f = ImageFormation {
        shot_noise: 0.64,
        background_level: 100.0,
        ..ImageFormation::default()
    };
    let (mean, sd) = std_dev(&render_board(&b, &from_behind(), &rays, &f, &mut rng));
    println!("shot noise: mean {mean:.3}, sd {sd:.4} (expected 8)");
    assert!((sd - 8.0).abs() < 0.8 && (mean - 100.0).abs() < 0.2);
}

#[test]
fn deterministic_for_a_seed() {
    let b = board();
    let rays = RayMap::new(W, H, 2, dist_unproject);
    let f = ImageFormation {
        blur_sigma_px: 0.7,
        vignetting: 0.3,
        noise_sigma: 2.0,
        shot_noise: 0.05,
        illumination_gradient: 0.2,
        ..ImageFormation::default()
    };
    let render = |seed| {
        render_board(
            &b,
            &tilted(),
            &rays,
            &f,
            &mut ChaCha8Rng::seed_from_u64(seed),
        )
    };
    let (a, a2, c) = (render(7), render(7), render(8));
    assert_eq!(a, a2);
    let differ = a.pixels().zip(c.pixels()).filter(|(x, y)| x != y).count();
    assert!(
        differ > (W * H / 2) as usize,
        "different seeds, {differ} pixels differ"
    );
}

#[test]
fn every_cfa_site_holds_its_channel() {
    let b = board();
    let rays = RayMap::new(W, H, 1, pin_unproject);
    let gains = [0.5, 1.0, 0.8];
    let expect = [100u8, 200, 160];
    let mut seen = Vec::new();
    for pattern in BayerPattern::ALL {
        let f = ImageFormation {
            background_level: 200.0,
            bayer: Some(pattern),
            channel_gains: gains,
            ..ImageFormation::default()
        };
        let raw = render_board(
            &b,
            &from_behind(),
            &rays,
            &f,
            &mut ChaCha8Rng::seed_from_u64(0),
        );
        for (x, y, p) in raw.enumerate_pixels() {
            assert_eq!(
                p[0],
                expect[pattern.channel_at(x, y)],
                "{pattern:?} at ({x}, {y})"
            );
        }
        let block = [
            raw.get_pixel(0, 0)[0],
            raw.get_pixel(1, 0)[0],
            raw.get_pixel(0, 1)[0],
            raw.get_pixel(1, 1)[0],
        ];
        seen.push(block);
    }
    assert_eq!(
        seen,
        vec![
            [100, 200, 200, 160],
            [160, 200, 200, 100],
            [200, 100, 160, 200],
            [200, 160, 100, 200]
        ]
    );
}

#[test]
fn demosaiced_mosaic_matches_the_grey_render() {
    let b = board();
    let rays = RayMap::new(W, H, 4, dist_unproject);
    let gains = [0.62, 1.0, 0.81];
    let grey_f = ImageFormation {
        blur_sigma_px: 0.6,
        vignetting: 0.2,
        illumination_gradient: 0.15,
        ..ImageFormation::default()
    };
    let pose = tilted();
    let grey = render_board(&b, &pose, &rays, &grey_f, &mut ChaCha8Rng::seed_from_u64(0));
    for pattern in BayerPattern::ALL {
        let f = ImageFormation {
            bayer: Some(pattern),
            channel_gains: gains,
            ..grey_f
        };
        let raw = render_board(&b, &pose, &rays, &f, &mut ChaCha8Rng::seed_from_u64(0));
        let demosaiced = demosaic_to_gray_balanced(&raw, pattern, gains);
        let (mut flat_sum, mut flat_n, mut all_sum) = (0.0, 0usize, 0.0);
        for (x, y, p) in grey.enumerate_pixels() {
            let diff = (p[0] as f64 - demosaiced.get_pixel(x, y)[0] as f64).abs();
            all_sum += diff;
            // "Away from edges": the grey render is flat within 2 levels
            // over the 5x5 neighbourhood.
            let (x0, y0) = (x.saturating_sub(2), y.saturating_sub(2));
            let (x1, y1) = ((x + 2).min(W - 1), (y + 2).min(H - 1));
            let mut lo = 255u8;
            let mut hi = 0u8;
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    let g = grey.get_pixel(xx, yy)[0];
                    lo = lo.min(g);
                    hi = hi.max(g);
                }
            }
            if hi - lo <= 2 {
                flat_sum += diff;
                flat_n += 1;
            }
        }
        let flat = flat_sum / flat_n as f64;
        let all = all_sum / (W * H) as f64;
        println!(
            "{pattern:?}: mean |demosaic - grey| {flat:.3} away from edges ({flat_n} px), {all:.3} overall"
        );
        assert!(flat_n > 20_000 && flat < 1.0 && all < 3.0);
    }
    // With unit gains the plain demosaic is the balanced one.
    let f = ImageFormation {
        bayer: Some(BayerPattern::Grbg),
        ..grey_f
    };
    let raw = render_board(&b, &pose, &rays, &f, &mut ChaCha8Rng::seed_from_u64(0));
    assert_eq!(
        demosaic_to_gray(&raw, BayerPattern::Grbg),
        demosaic_to_gray_balanced(&raw, BayerPattern::Grbg, [1.0; 3])
    );
    assert!(demosaic_to_gray(&GrayImage::new(0, 0), BayerPattern::Rggb).is_empty());
    assert_eq!(
        demosaic_to_gray(&GrayImage::new(1, 1), BayerPattern::Rggb).dimensions(),
        (1, 1)
    );
}

#[test]
fn vignetting_falls_off_to_the_corner() {
    let rays = RayMap::new(W, H, 1, pin_unproject);
    let f = ImageFormation {
        vignetting: 0.3,
        background_level: 200.0,
        ..ImageFormation::default()
    };
    let img = render_board_linear(
        &board(),
        &from_behind(),
        &rays,
        &f,
        &RenderOptions::default(),
    );
    let corner = img.get(0, 0).unwrap_or(0.0) as f64;
    let centre = img.get(160, 100).unwrap_or(0.0) as f64;
    assert!((corner - 140.0).abs() < 1e-3, "corner {corner}");
    assert!(centre > 199.99 && centre <= 200.0, "centre {centre}");
}
