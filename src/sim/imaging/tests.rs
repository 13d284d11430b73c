//! Ball images against ground truth: the centroid of a sphere's true image
//! (brute-force sub-pixel unprojection), border clipping, occlusion, noise
//! with range, the Bayer path, and the fingers of the bundled rig.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::occlusion::{RayFit, capsule_entry, origin_to_segment};
use super::silhouette::project_dir;
use super::*;
use crate::rig::{CameraKind, Rig};
use crate::testdata::rig_dir;

fn rig() -> Rig {
    Rig::load(&rig_dir("chiba-mvhand")).expect("bundled rig loads")
}

/// A rig camera with its own frame as the parent (ball positions are
/// camera-frame points), with or without its mosaic.
fn camera(rig: &Rig, name: &str, bayer: bool) -> BallCamera {
    let c = rig.camera(name).expect("camera");
    BallCamera::new(
        c.model,
        &Iso3::identity(),
        if bayer { c.bayer } else { None },
    )
}

/// The ideal imaging of the tests' geometry: no noise, no blur, the
/// threshold at the background (weights = coverage, up to 8-bit rounding).
fn ideal() -> BallAppearance {
    BallAppearance {
        read_noise_dn: 0.0,
        shot_noise: 0.0,
        blur_px: 0.0,
        threshold: 20,
        ..BallAppearance::default()
    }
}

/// The point at `dist` metres along the ray of pixel `uv`.
fn at_pixel(cam: &BallCamera, uv: [f64; 2], dist: f64) -> Vec3 {
    cam.model
        .unproject(&Vector2::new(uv[0], uv[1]))
        .expect("ray")
        * dist
}

fn measure(
    cam: &BallCamera,
    look: &BallAppearance,
    p: &Vec3,
    occ: &[Capsule],
    seed: u64,
) -> Option<Measured> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    BallImager::new().measure(cam, look, p, p, occ, &mut rng)
}

/// The area centroid of the sphere's true image, by unprojecting an
/// `n x n` grid of samples in every pixel of the window `[u0, u1) x [v0,
/// v1)` and keeping those whose ray lies inside the tangent cone.
fn true_image_centroid(cam: &BallCamera, c: &Vec3, r: f64, win: [i64; 4], n: usize) -> [f64; 2] {
    let (dir, cos_a) = (c.normalize(), (1.0 - (r / c.norm()).powi(2)).sqrt());
    let (mut m0, mut mu, mut mv) = (0.0, 0.0, 0.0);
    for py in win[1]..win[3] {
        for px in win[0]..win[2] {
            for j in 0..n {
                for i in 0..n {
                    let u = px as f64 - 0.5 + (i as f64 + 0.5) / n as f64;
                    let v = py as f64 - 0.5 + (j as f64 + 0.5) / n as f64;
                    let Ok(b) = cam.model.unproject(&Vector2::new(u, v)) else {
                        continue;
                    };
                    if b.dot(&dir) >= cos_a {
                        m0 += 1.0;
                        mu += u;
                        mv += v;
                    }
                }
            }
        }
    }
    [mu / m0, mv / m0]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn project(cam: &BallCamera, p: &Vec3) -> [f64; 2] {
    let uv = cam.model.project(p).expect("projects");
    [uv.x, uv.y]
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
    (m, var.sqrt())
}

#[test]
fn project_dir_is_the_lens_projection() {
    let rig = rig();
    for name in ["thumb_tip", "thumb_pad", "stereo_left"] {
        let cam = camera(&rig, name, false);
        for d in [Vec3::new(0.1, -0.2, 1.0), Vec3::new(-0.6, 0.3, 0.7)] {
            let a = project_dir(&cam, &d).expect("projects");
            assert!(dist(a, project(&cam, &d)) < 1e-9, "{name}");
        }
    }
}

#[test]
fn a_centred_ball_is_measured_at_the_projection_of_its_centre() {
    let rig = rig();
    // Hand fingertip (Kannala-Brandt) at 0.3 m, stereo (Brown-Conrady, raw
    // Bayer) at 1.8 m: the ball on the optical axis.
    // (Grey for both: the mosaic's own bias is the Bayer test's subject.)
    for (name, range) in [("thumb_tip", 0.3), ("stereo_left", 1.8)] {
        let cam = camera(&rig, name, false);
        let p = Vec3::new(0.0, 0.0, range);
        let truth = project(&cam, &p);
        let ideal = measure(&cam, &ideal(), &p, &[], 1).expect("seen");
        let noisy: Vec<[f64; 2]> = (0..40)
            .map(|s| {
                measure(&cam, &BallAppearance::default(), &p, &[], s)
                    .expect("seen")
                    .uv
            })
            .collect();
        let (mu, su) = mean_std(&noisy.iter().map(|q| q[0] - truth[0]).collect::<Vec<_>>());
        let (mv, sv) = mean_std(&noisy.iter().map(|q| q[1] - truth[1]).collect::<Vec<_>>());
        println!(
            "{name} at {range} m: ideal error {:.4} px ({} px/cells); noisy mean ({mu:+.4}, {mv:+.4}) std ({su:.4}, {sv:.4}) px",
            dist(ideal.uv, truth),
            ideal.count
        );
        // Exact coverage: only 8-bit rounding of the edge pixels remains.
        assert!(
            dist(ideal.uv, truth) < 0.005,
            "{name}: {:?} vs {truth:?}",
            ideal.uv
        );
        // Noise: the mean of 40 within 4 standard errors of the truth.
        let se = su.max(sv) / (40f64).sqrt();
        assert!(
            mu.abs() < 4.0 * se + 0.005 && mv.abs() < 4.0 * se + 0.005,
            "{name}"
        );
        assert!(!ideal.touches_border);
    }
}

#[test]
fn off_axis_the_centroid_is_the_image_centroid_not_the_projected_centre() {
    let rig = rig();
    let r = BallAppearance::default().radius_m;
    // Pad (Brown-Conrady, strong barrel), fingertip (Kannala-Brandt) and
    // stereo (mild barrel) cameras; the ball a quarter, half and three
    // quarters of the way from the principal point to the image corner.
    for (name, range) in [
        ("thumb_pad", 0.15),
        ("thumb_tip", 0.15),
        ("stereo_left", 1.0),
    ] {
        let cam = camera(&rig, name, false);
        let (cx, cy) = (cam.model.cx(), cam.model.cy());
        let mut shifts = Vec::new();
        for f in [0.25, 0.5, 0.75] {
            let p = at_pixel(&cam, [cx * (1.0 + f), cy * (1.0 + f)], range);
            let m = measure(&cam, &ideal(), &p, &[], 1).expect("seen");
            let b = m.roi;
            let win = [
                b.x0 as i64,
                b.y0 as i64,
                (b.x0 + b.w) as i64,
                (b.y0 + b.h) as i64,
            ];
            let truth = true_image_centroid(&cam, &p, r, win, 8);
            let centre = project(&cam, &p);
            // 8x8 sampling of the truth is good to ~0.005 px on these balls.
            assert!(
                dist(m.uv, truth) < 0.02,
                "{name} {f}: {:?} vs {truth:?}",
                m.uv
            );
            shifts.push(format!(
                "{f}: {:.4} / {:.3}",
                dist(m.uv, truth),
                dist(truth, centre)
            ));
            if f == 0.5 {
                // The image of a sphere is not centred on the image of its
                // centre, by more than the measurement's own error.
                assert!(
                    dist(truth, centre) > 2.0 * dist(m.uv, truth) + 0.01,
                    "{name}"
                );
            }
        }
        println!(
            "{name} at {range} m, measured - image centroid / image centroid - projected centre (px): {}",
            shifts.join(", ")
        );
    }
}

#[test]
fn centroid_noise_grows_with_range() {
    let rig = rig();
    let cam = camera(&rig, "thumb_tip", false);
    let look = BallAppearance::default();
    let stds: Vec<(f64, f64)> = [0.3, 2.0]
        .iter()
        .map(|&range| {
            let p = at_pixel(&cam, [171.3, 93.6], range);
            let us: Vec<f64> = (0..300)
                .filter_map(|s| measure(&cam, &look, &p, &[], s))
                .map(|m| m.uv[0])
                .collect();
            assert_eq!(us.len(), 300, "seen at {range} m every time");
            let px = mean_std(&us).1;
            (px, px * range / cam.model.fx())
        })
        .collect();
    println!(
        "centroid std: 0.3 m {:.4} px ({:.2} um), 2 m {:.4} px ({:.2} um)",
        stds[0].0,
        stds[0].1 * 1e6,
        stds[1].0,
        stds[1].1 * 1e6
    );
    // In pixels (300 samples: each std is good to ~4 %).
    assert!(stds[1].0 > 1.25 * stds[0].0, "{stds:?}");
    assert!(stds[1].1 > 5.0 * stds[0].1, "{stds:?}");
}

#[test]
fn the_image_border_biases_the_centroid_inward() {
    let rig = rig();
    let cam = camera(&rig, "thumb_tip", false);
    let look = BallAppearance::default();
    let w = cam.model.width as f64;
    // The ball's radius in the image at 0.3 m is about 11 px.
    for (u, inside) in [(w - 4.0, false), (w - 20.0, true), (3.0, false)] {
        let p = at_pixel(&cam, [u, 100.0], 0.3);
        let centre = project(&cam, &p);
        let m = measure(&cam, &look, &p, &[], 3).expect("partly seen");
        let inward = if u > w / 2.0 {
            centre[0] - m.uv[0]
        } else {
            m.uv[0] - centre[0]
        };
        println!(
            "ball at u = {u}: inward shift {inward:.2} px, border {}",
            m.touches_border
        );
        assert_eq!(m.touches_border, !inside, "u = {u}");
        if inside {
            assert!(inward.abs() < 0.2, "{inward}");
        } else {
            assert!(inward > 2.0, "{inward}");
        }
    }
    // Wholly off the image (just past the border and far out of the field).
    for uv in [[w + 20.0, 100.0], [-25.0, 80.0], [160.0, 230.0]] {
        let p = at_pixel(&cam, uv, 0.3);
        assert!(measure(&cam, &look, &p, &[], 3).is_none(), "{uv:?}");
    }
    let behind = Vec3::new(0.0, 0.0, -0.3);
    assert!(measure(&cam, &look, &behind, &[], 3).is_none());
    let inside_ball = Vec3::new(0.0, 0.0, 0.01);
    assert!(measure(&cam, &look, &inside_ball, &[], 3).is_none());
}

#[test]
fn a_capsule_in_front_hides_or_shifts_the_ball() {
    let rig = rig();
    let look = BallAppearance::default();
    for name in ["thumb_tip", "palm_left"] {
        let cam = camera(&rig, name, false);
        let p = Vec3::new(0.0, 0.0, 0.3);
        let clear = measure(&cam, &look, &p, &[], 5).expect("seen");
        // A bar across the whole view at 0.1 m, wider than the ball's cone.
        let bar = Capsule {
            a: Vec3::new(-0.2, 0.0, 0.1),
            b: Vec3::new(0.2, 0.0, 0.1),
            radius_m: 0.012,
        };
        assert!(measure(&cam, &look, &p, &[bar], 5).is_none(), "{name}");
        // A vertical bar over the ball's left half (x < 0 in the camera).
        let left = Capsule {
            a: Vec3::new(-0.01, -0.1, 0.1),
            b: Vec3::new(-0.01, 0.1, 0.1),
            radius_m: 0.01,
        };
        let half = measure(&cam, &look, &p, &[left], 5).expect("half seen");
        println!(
            "{name}: half hidden shifts u by {:+.2} px, {} of {} px left",
            half.uv[0] - clear.uv[0],
            half.count,
            clear.count
        );
        assert!(half.uv[0] - clear.uv[0] > 2.0 && half.count < clear.count * 3 / 4);
        // The same bar behind the ball, or around the camera, hides nothing.
        let behind = Capsule {
            a: Vec3::new(-0.01, -0.1, 0.4),
            b: Vec3::new(-0.01, 0.1, 0.4),
            radius_m: 0.01,
        };
        let around = Capsule {
            a: Vec3::new(0.0, 0.0, -0.02),
            b: Vec3::new(0.0, 0.0, 0.001),
            radius_m: 0.008,
        };
        assert_eq!(measure(&cam, &look, &p, &[behind, around], 5), Some(clear));
    }
}

/// The constant offset of the 2x2-cell centroid of a mosaic whose sites
/// respond unequally: a cell's light comes from `(g_right - g_left) / (2
/// sum)` px right of its centre on average (likewise down), but is counted
/// at the centre, so the centroid is that much too far left (up).
fn cell_bias(pattern: BayerPattern, gains: [f64; 3]) -> [f64; 2] {
    let g = |x, y| gains[pattern.channel_at(x, y)];
    let sum = g(0, 0) + g(1, 0) + g(0, 1) + g(1, 1);
    [
        -(g(1, 0) + g(1, 1) - g(0, 0) - g(0, 1)) / (2.0 * sum),
        -(g(0, 1) + g(1, 1) - g(0, 0) - g(1, 0)) / (2.0 * sum),
    ]
}

#[test]
fn the_bayer_centroid_is_unbiased_up_to_the_sites_gains() {
    let rig = rig();
    let raw = camera(&rig, "stereo_left", true);
    let pattern = raw.bayer.expect("a mosaic");
    // Equal red and blue gains: no bias. The default 0.6 / 1.0 / 0.8: the
    // constant offset of `cell_bias` (0.029 px per axis for RGGB), the
    // controller's centroid_bayer as it is.
    for gains in [[0.8, 1.0, 0.8], BallAppearance::default().channel_gains] {
        let bias = cell_bias(pattern, gains);
        let look = BallAppearance {
            channel_gains: gains,
            ..BallAppearance::default()
        };
        // Noise-free, with the optics' blur: a perfectly sharp ball shows
        // the 2x2 cells' sampling error (up to 0.011 px here).
        let ideal = BallAppearance {
            channel_gains: gains,
            blur_px: look.blur_px,
            ..ideal()
        };
        let (mut worst, mut diffs) = (0.0f64, Vec::new());
        // Sub-pixel positions over a 2x2 cell near the centre, at 1.8 m.
        for k in 0..16 {
            let uv = [250.13 + 0.5 * (k % 4) as f64, 262.07 + 0.5 * (k / 4) as f64];
            let p = at_pixel(&raw, uv, 1.8);
            let t = project(&raw, &p);
            let expected = [t[0] + bias[0], t[1] + bias[1]];
            let m = measure(&raw, &ideal, &p, &[], 1).expect("seen");
            worst = worst.max(dist(m.uv, expected));
            for s in 0..10 {
                let n = measure(&raw, &look, &p, &[], s).expect("seen");
                diffs.push([n.uv[0] - expected[0], n.uv[1] - expected[1]]);
            }
        }
        let (mu, su) = mean_std(&diffs.iter().map(|d| d[0]).collect::<Vec<_>>());
        let (mv, sv) = mean_std(&diffs.iter().map(|d| d[1]).collect::<Vec<_>>());
        println!(
            "Bayer gains {gains:?}: predicted bias ({:+.4}, {:+.4}); after it, worst ideal error {worst:.4} px, noisy mean ({mu:+.4}, {mv:+.4}) std ({su:.4}, {sv:.4}) px",
            bias[0], bias[1]
        );
        // Near the centre at this range the sphere's image centroid is
        // within 0.005 px of the projected centre (see the off-axis test).
        assert!(worst < 0.01, "{gains:?}: {worst}");
        let se = su.max(sv) / (diffs.len() as f64).sqrt();
        assert!(
            mu.abs() < 4.0 * se + 0.005 && mv.abs() < 4.0 * se + 0.005,
            "{gains:?}"
        );
    }
}

#[test]
fn motion_blur_is_centred_on_the_middle_of_the_exposure() {
    let rig = rig();
    let cam = camera(&rig, "thumb_tip", false);
    let look = ideal();
    let (a, b) = (Vec3::new(-0.006, 0.002, 0.3), Vec3::new(0.006, -0.002, 0.3));
    let mid = 0.5 * (a + b);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let streak = BallImager::new()
        .measure(&cam, &look, &a, &b, &[], &mut rng)
        .expect("seen");
    let still = measure(&cam, &look, &mid, &[], 1).expect("seen");
    println!(
        "streak of {:.1} px: centroid - still ball {:.4} px, {} vs {} px",
        dist(project(&cam, &a), project(&cam, &b)),
        dist(streak.uv, still.uv),
        streak.count,
        still.count
    );
    assert!(dist(streak.uv, still.uv) < 0.02 && streak.count > still.count);
}

#[test]
fn the_ray_fit_inverts_the_lens_near_the_ball() {
    let rig = rig();
    for name in ["thumb_tip", "thumb_pad", "stereo_left"] {
        let cam = camera(&rig, name, false);
        let axis = Vec3::new(0.25, -0.15, 1.0).normalize();
        let half = 0.08;
        let fit = RayFit::new(&cam, &axis, half).expect("fits");
        let centre = project(&cam, &axis);
        let reach = cam.model.fx() * half;
        let mut worst = 0.0f64;
        for k in 0..100 {
            let (a, s) = (k as f64 * 0.7, (k % 10) as f64 / 10.0);
            let uv = [
                centre[0] + reach * s * a.cos(),
                centre[1] + reach * s * a.sin(),
            ];
            worst = worst.max(dist(project(&cam, &fit.ray(uv[0], uv[1])), uv));
        }
        println!("{name}: ray fit round trip within {worst:.4} px over {reach:.0} px");
        assert!(worst < 0.05, "{name}: {worst}");
    }
}

#[test]
fn finger_capsules_leave_every_hand_camera_a_view() {
    let rig = rig();
    let caps = finger_capsules(&rig).expect("capsules");
    // Three fingers of three links, each one box in the URDF; capsules in
    // pre-shape joint order.
    assert_eq!(caps.len(), rig.hand_preshape.len());
    let links: Vec<&str> = rig
        .hand_preshape
        .keys()
        .filter_map(|j| rig.robot.joint(j))
        .map(|j| j.child.as_str())
        .collect();
    assert!(
        caps.iter()
            .all(|c| c.radius_m > 0.005 && c.radius_m < 0.008)
    );
    let look = BallAppearance::default();
    for c in rig.cameras_of(CameraKind::Hand) {
        let cam = BallCamera::new(c.model, &c.parent_from_cam, None);
        let hidden = hidden_fraction(&cam, &caps, 0.3);
        // The ball 0.3 m along the optical axis, with and without fingers.
        let axis = c.parent_from_cam.rotation * Vec3::z();
        let ball = c.parent_from_cam.translation.vector + axis * 0.3;
        let free = measure(&cam, &look, &ball, &[], 2).expect("seen");
        let with = measure(&cam, &look, &ball, &caps, 2);
        let names: Vec<&str> = fingers_in_view(&cam, &caps)
            .iter()
            .map(|&i| links[i])
            .collect();
        let on_axis = match with {
            None => "hidden".to_string(),
            Some(m) if m == free => "seen".to_string(),
            Some(m) => format!("partly hidden (moved {:.1} px)", dist(m.uv, free.uv)),
        };
        println!(
            "{}: fingers hide {:.0} % of the image at 0.3 m; ball on the axis {on_axis}; in view: {names:?}",
            c.name,
            100.0 * hidden,
        );
        // Not blinded: most of the image sees past the fingers.
        assert!(hidden < 0.5, "{}: {hidden}", c.name);
        // The fingertip cameras (the paper's) see straight ahead.
        if c.name.ends_with("_tip") {
            assert_eq!(with, Some(free), "{}", c.name);
        }
    }
}

/// The fraction of a 5 px grid of pixels whose ray meets a capsule (not one
/// around the camera) nearer than `range`.
fn hidden_fraction(cam: &BallCamera, caps: &[Capsule], range: f64) -> f64 {
    let caps: Vec<Capsule> = caps
        .iter()
        .map(|c| c.transformed(&cam.cam_from_parent))
        .filter(|c| origin_to_segment(&c.a, &c.b) > c.radius_m + 1e-4)
        .collect();
    let (mut hidden, mut all) = (0, 0);
    for v in (0..cam.model.height).step_by(5) {
        for u in (0..cam.model.width).step_by(5) {
            let d = cam
                .model
                .unproject(&Vector2::new(u as f64, v as f64))
                .expect("ray");
            all += 1;
            hidden += caps
                .iter()
                .any(|c| capsule_entry(&d, c).is_some_and(|t| t > 1e-4 && t < range))
                as usize;
        }
    }
    hidden as f64 / all as f64
}

/// The capsules (not around the camera) with a point of their axis in
/// the image.
fn fingers_in_view(cam: &BallCamera, caps: &[Capsule]) -> Vec<usize> {
    (0..caps.len())
        .filter(|&i| {
            let c = caps[i].transformed(&cam.cam_from_parent);
            origin_to_segment(&c.a, &c.b) > c.radius_m
                && (0..=10).any(|k| {
                    let p = c.a + (c.b - c.a) * (k as f64 / 10.0);
                    let uv = cam.model.project(&p);
                    p.z > 0.0 && uv.is_some_and(|uv| cam.model.in_image(&uv, 0.0))
                })
        })
        .collect()
}
