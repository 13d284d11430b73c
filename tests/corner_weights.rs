//! Corner weights: with heteroscedastic corner noise (half the corners
//! 0.05 px, half 0.5 px, each weighed by its own `1 / sigma^2`), the
//! weighted solve is closer to the truth than the unweighted one, and its
//! reported standard deviations stay honest. Observations are projected
//! directly (no images).

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use tagan::board::BoardSpec;
use tagan::calibrate::{CalibOptions, CameraViews, CornerWeights, ViewCorners, calibrate_stereo};
use tagan::camera::{CameraModel, LensModel};
use tagan::geometry::{Iso3, Vec3, iso_from_rotvec};

struct Pair {
    left: CameraModel,
    right: CameraModel,
    /// Truth `right_from_left`.
    right_from_left: Iso3,
    /// Truth `left_from_board` per frame.
    poses: Vec<Iso3>,
    views: [CameraViews; 2],
}

/// Corners of `pose` through `cam`, each with noise of 0.05 or 0.5 px
/// (a coin per corner) and weight `1 / sigma^2`.
fn observe(
    cam: &CameraModel,
    board: &BoardSpec,
    pose: &Iso3,
    rng: &mut ChaCha8Rng,
) -> Vec<(usize, Vector2<f64>, f64)> {
    let mut out = Vec::new();
    for id in 0..board.num_corners() {
        let p = pose * nalgebra::Point3::from(board.corner(id));
        let Some(px) = cam.project(&p.coords) else {
            continue;
        };
        if !cam.in_image(&px, 2.0) {
            continue;
        }
        let s = if rng.random_bool(0.5) { 0.05 } else { 0.5 };
        let n = |r: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(r) };
        out.push((id, px + Vector2::new(n(rng), n(rng)) * s, 1.0 / (s * s)));
    }
    out
}

fn pair(seed: u64, board: &BoardSpec) -> Pair {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dist = [-0.12, 0.03, 0.0005, -0.0004, 0.0];
    let left = CameraModel::new(
        LensModel::BrownConrady,
        640,
        480,
        520.0,
        521.0,
        322.0,
        241.0,
        &dist,
    )
    .unwrap();
    let right = CameraModel::new(
        LensModel::BrownConrady,
        640,
        480,
        515.0,
        514.0,
        318.0,
        236.0,
        &dist,
    )
    .unwrap();
    let right_from_left = iso_from_rotvec(
        &Vec3::new(0.01, -0.03, 0.005),
        &Vec3::new(-0.08, 0.002, 0.001),
    );
    let mut poses = Vec::new();
    let mut views = [Vec::new(), Vec::new()];
    while poses.len() < 12 {
        let rot = Vec3::new(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            rng.random_range(-3.0..3.0),
        );
        let r = iso_from_rotvec(&rot, &Vec3::zeros()).rotation;
        let t = Vec3::new(
            rng.random_range(-0.1..0.05),
            rng.random_range(-0.06..0.06),
            rng.random_range(0.35..0.7),
        ) - r * board.centre();
        let pose = Iso3::from_parts(nalgebra::Translation3::from(t), r);
        let l = observe(&left, board, &pose, &mut rng);
        let rr = observe(&right, board, &(right_from_left * pose), &mut rng);
        if l.len() < 20 || rr.len() < 20 {
            continue;
        }
        let f = poses.len();
        for (c, corners) in [l, rr].into_iter().enumerate() {
            views[c].push(ViewCorners {
                frame: f,
                label: format!("cam{c} view{f:02}"),
                image_size: (640, 480),
                corners,
            });
        }
        poses.push(pose);
    }
    let [lv, rv] = views;
    Pair {
        left,
        right,
        right_from_left,
        poses,
        views: [
            CameraViews {
                name: "left".into(),
                views: lv,
            },
            CameraViews {
                name: "right".into(),
                views: rv,
            },
        ],
    }
}

/// `(error, reported sigma)` of fx, cx (left), the first board pose's
/// x translation (mm) and the baseline's x translation (mm).
fn solve(p: &Pair, board: &BoardSpec, w: CornerWeights) -> [(f64, f64); 4] {
    let opts = CalibOptions {
        corner_weights: w,
        fixed: vec!["k3".into()],
        ..CalibOptions::default()
    };
    let s = calibrate_stereo(board, &p.views[0], &p.views[1], &opts, false).expect("solves");
    let l = &s.left;
    let pose0 = l.board_poses[0].1;
    let lfr_truth = p.right_from_left.inverse();
    let _ = &p.right;
    [
        (l.model.fx() - p.left.fx(), l.std["fx"]),
        (
            l.model.param_slice()[2] - p.left.param_slice()[2],
            l.std["cx"],
        ),
        (
            1e3 * (pose0.translation.vector.x - p.poses[0].translation.vector.x),
            f64::NAN,
        ),
        (
            1e3 * (s.left_from_right.translation.vector.x - lfr_truth.translation.vector.x),
            s.right_uncertainty.translation_mm.expect("a solved pose")[0],
        ),
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn weighted_solve_beats_equal_weights_and_stays_honest() {
    let board = BoardSpec::Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.03,
    };
    let names = ["fx", "cx", "pose0 x (mm)", "baseline x (mm)"];
    let (mut eq, mut wt) = (vec![Vec::new(); 4], vec![Vec::new(); 4]);
    let (mut z, mut within) = (Vec::new(), 0usize);
    for seed in 0..20 {
        let p = pair(1000 + seed, &board);
        let e = solve(&p, &board, CornerWeights::Equal);
        let w = solve(&p, &board, CornerWeights::FromDetector);
        for k in 0..4 {
            eq[k].push(e[k].0.abs());
            wt[k].push(w[k].0.abs());
            if w[k].1.is_finite() {
                let zk = w[k].0 / w[k].1;
                z.push(zk);
                within += usize::from(zk.abs() <= 2.0);
            }
        }
    }
    for k in 0..4 {
        let (me, mw) = (median(eq[k].clone()), median(wt[k].clone()));
        eprintln!(
            "{}: median |error| equal {me:.4}, weighted {mw:.4}, ratio {:.2}",
            names[k],
            mw / me
        );
        assert!(mw < 0.8 * me, "{}: weighted {mw} vs equal {me}", names[k]);
    }
    let rms_z = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let frac = within as f64 / z.len() as f64;
    eprintln!(
        "weighted z: RMS {rms_z:.2}, within 2 sigma {within}/{} ({:.0} %)",
        z.len(),
        100.0 * frac
    );
    assert!(frac >= 0.85, "only {within}/{} within 2 sigma", z.len());
    assert!(rms_z > 0.7 && rms_z < 1.35, "RMS z {rms_z}");
}
