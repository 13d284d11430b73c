//! What the board looks like: square parity, margin and background, exact
//! area coverage of a straddling pixel, the board's back side, missing rays,
//! corner truth, and bad input.

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn parity_margin_and_background_are_right() {
    let b = board();
    let f = ImageFormation::default();
    let rays = RayMap::new(W, H, 4, pin_unproject);
    for pose in [fronto(), tilted()] {
        let img = render_board_linear(&b, &pose, &rays, &f, &RenderOptions::default());
        let at = |x: f64, y: f64| {
            let p = project_board(&pose, &pin_project, x, y).expect("in front");
            img.get(p[0].round() as u32, p[1].round() as u32)
                .expect("in image") as f64
        };
        let s = b.square_m;
        for i in 0..=b.cols {
            for j in 0..=b.rows {
                let v = at((i as f64 - 0.5) * s, (j as f64 - 0.5) * s);
                let expect = if (i + j) % 2 == 0 {
                    f.black_level
                } else {
                    f.white_level
                };
                assert_eq!(v, expect, "square ({i}, {j})");
            }
        }
        // The top-left square (x < 0, y < 0 next to corner (0, 0)) is black.
        assert_eq!(at(-0.5 * s, -0.5 * s), f.black_level);
        let m = b.margin_squares * s;
        assert_eq!(at(-s - 0.5 * m, 0.5 * s), f.white_level, "left margin");
        assert_eq!(
            at(3.5 * s, b.rows as f64 * s + 0.5 * m),
            f.white_level,
            "bottom margin"
        );
        assert_eq!(
            at(-s - m - 0.01, 0.5 * s),
            f.background_level,
            "beyond the board"
        );
        assert_eq!(
            at(2.5 * s, -s - m - 0.01),
            f.background_level,
            "beyond the top"
        );
    }
}

#[test]
fn area_coverage_is_exact() {
    let b = board();
    let f = ImageFormation::default();
    let n = 4;
    let rays = RayMap::new(W, H, n, pin_unproject);
    let d = 0.3;
    let s = b.square_m;
    // Edge x = 0 at u = 99.8 (30% into pixel 100); row v = 100 through the
    // middle of square row j = 1 (y in [0, s]).
    let tx = (99.8 - CX) * d / F;
    let ty = (100.0 - CY) * d / F - 0.5 * s;
    let pose = Iso3::translation(tx, ty, d);
    // Left of the edge: square (0, 1), white; right: (1, 1), black.
    let expect = 0.3 * f.white_level + 0.7 * f.black_level;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let analytic = render_board_linear(&b, &pose, &rays, &f, &RenderOptions::default());
    let img8 = render_board(&b, &pose, &rays, &f, &mut rng);
    assert_eq!(img8.get_pixel(106, 100)[0], 30, "inside a black square");
    assert_eq!(analytic.get(106, 100), Some(30.0));
    let got = analytic.get(100, 100).expect("pixel") as f64;
    println!("straddling pixel: analytic {got:.4}, expected {expect:.4}");
    assert!((got - expect).abs() < 1e-3 * (f.white_level - f.black_level));
    assert!((img8.get_pixel(100, 100)[0] as f64 - expect).abs() <= 0.5 + 1e-3);
    let point = render_board_linear(
        &b,
        &pose,
        &rays,
        &f,
        &RenderOptions {
            analytic_coverage: false,
            ..RenderOptions::default()
        },
    );
    let got = point.get(100, 100).expect("pixel") as f64;
    let tol = (f.white_level - f.black_level) / (n * n) as f64;
    println!("straddling pixel: point samples {got:.4}, tolerance {tol:.2}");
    assert!((got - expect).abs() <= tol);
}

#[test]
fn the_back_of_the_board_and_missing_rays_are_background() {
    let b = board();
    let f = ImageFormation::default();
    let rays = RayMap::new(W, H, 2, pin_unproject);
    let back = render_board_linear(&b, &from_behind(), &rays, &f, &RenderOptions::default());
    assert!(back.data.iter().all(|&v| v == 128.0));
    // ... although the board is in front of the camera.
    let centre = from_behind() * Point3::from(board_centre(&b));
    assert!(centre.z > 0.0);
    assert!(
        corner_truth(&b, &from_behind(), pin_project)
            .iter()
            .all(Option::is_none)
    );
    // No rays left of u = 100: background there, the board elsewhere.
    let partial = RayMap::new(W, H, 2, |u, v| {
        (u >= 99.5).then(|| [(u - CX) / F, (v - CY) / F, 1.0])
    });
    let near = Iso3::translation(-0.09, -0.05, 0.1); // the board fills the view
    let img = render_board_linear(&b, &near, &partial, &f, &RenderOptions::default());
    for y in 0..H {
        for x in 0..100 {
            assert_eq!(img.get(x, y), Some(128.0));
        }
    }
    let full = render_board_linear(&b, &near, &rays, &f, &RenderOptions::default());
    // Identical where all neighbours have rays; at the boundary column
    // the footprints are one-sided.
    assert!((0..H).all(|y| (101..W).all(|x| img.get(x, y) == full.get(x, y))));
    assert!((0..H).all(|y| {
        let (a, b) = (
            img.get(100, y).unwrap_or(0.0),
            full.get(100, y).unwrap_or(0.0),
        );
        (a - b).abs() < 0.5
    }));
    assert!((0..H).any(|y| (0..100).any(|x| full.get(x, y) != Some(128.0))));
}

#[test]
fn corner_truth_matches_the_projection_and_the_image() {
    let b = board();
    let f = ImageFormation::default();
    let rays = RayMap::new(W, H, 4, pin_unproject);
    let pose = fronto();
    let truth = corner_truth(&b, &pose, pin_project);
    assert_eq!(truth.len(), b.rows * b.cols);
    let img = render_board_linear(&b, &pose, &rays, &f, &RenderOptions::default());
    for r in 0..b.rows {
        for c in 0..b.cols {
            let p = truth[r * b.cols + c].expect("visible");
            let q = project_board(
                &pose,
                &pin_project,
                c as f64 * b.square_m,
                r as f64 * b.square_m,
            )
            .expect("visible");
            assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12);
            // The square up and left of corner (r, c) is square (c, r):
            // black iff r + c is even (identity rotation: image axes are
            // board axes).
            let (u, v) = (p[0].round() as u32, p[1].round() as u32);
            let ul = img.get(u - 4, v - 4).expect("in image") as f64;
            let ur = img.get(u + 4, v - 4).expect("in image") as f64;
            let ll = img.get(u - 4, v + 4).expect("in image") as f64;
            let expect_ul = if (r + c) % 2 == 0 {
                f.black_level
            } else {
                f.white_level
            };
            let other = f.black_level + f.white_level - expect_ul;
            assert_eq!((ul, ur, ll), (expect_ul, other, other), "corner ({r}, {c})");
        }
    }
    let dist = corner_truth(&b, &tilted(), dist_project);
    assert!(dist.iter().all(Option::is_some));
}

#[test]
fn bad_input_does_not_panic() {
    let rays = RayMap::new(8, 8, 0, |_, _| Some([f64::NAN, 0.0, 1.0]));
    assert_eq!(rays.samples_per_axis(), 1);
    assert_eq!(rays.valid_fraction(), 0.0);
    let huge = RayMap::try_new(u32::MAX, u32::MAX, 16, pin_unproject);
    assert!(matches!(huge, Err(RenderError::TooLarge { .. })));
    assert_eq!(RayMap::new(u32::MAX, 2, 16, pin_unproject).width(), 0);
    let bad_board = Checkerboard {
        cols: 3,
        rows: 3,
        square_m: f64::NAN,
        margin_squares: -1.0,
    };
    let f = ImageFormation {
        blur_sigma_px: f64::INFINITY,
        noise_sigma: f64::NAN,
        vignetting: 5.0,
        ..ImageFormation::default()
    };
    let rays = RayMap::new(16, 16, 2, pin_unproject);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let img = render_board(&bad_board, &fronto(), &rays, &f, &mut rng);
    assert_eq!(img.dimensions(), (16, 16));
    let empty = RayMap::new(0, 0, 2, pin_unproject);
    assert!(render_board(&board(), &fronto(), &empty, &f, &mut rng).is_empty());
}
