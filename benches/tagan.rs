//! `cargo bench`: medians of the hot paths, with no benchmark framework (the
//! tree stays lean). Each figure is the median of many timed batches; the
//! machine is noisy, so compare ratios, not absolute numbers.
//!
//! `cargo bench -- NAME` runs only the benchmarks whose name contains NAME.

use std::hint::black_box;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagan::board::BoardSpec;
use tagan::calibrate::{CalibOptions, CameraViews, ViewCorners, calibrate_camera};
use tagan::camera::{CameraModel, LensModel};
use tagan::geometry::{Iso3, iso_from_rotvec};
use tagan::kinematics::{IkOptions, Robot};
use tagan::render::{BayerPattern, Checkerboard, ImageFormation, RayMap, render_board};
use tagan::rig::Rig;
use tagan::solver::Loss;

/// Times `f` in batches sized to ~20 ms and prints the median per call.
fn bench(filter: &Option<String>, name: &str, mut f: impl FnMut()) {
    if let Some(pat) = filter
        && !name.contains(pat.as_str())
    {
        return;
    }
    let t0 = Instant::now();
    f();
    let once = t0.elapsed().as_secs_f64().max(1e-9);
    let per_batch = ((0.02 / once).ceil() as usize).clamp(1, 1_000_000);
    let batches = if once > 0.2 { 5 } else { 15 };
    let mut samples: Vec<f64> = (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_batch {
                f();
            }
            t.elapsed().as_secs_f64() / per_batch as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    let med = samples[samples.len() / 2];
    let (lo, hi) = (samples[0], samples[samples.len() - 1]);
    let unit = |s: f64| {
        if s < 1e-6 {
            format!("{:.1} ns", s * 1e9)
        } else if s < 1e-3 {
            format!("{:.2} us", s * 1e6)
        } else {
            format!("{:.2} ms", s * 1e3)
        }
    };
    println!(
        "{name:<44} median {:>10}  (min {}, max {}, {} x {})",
        unit(med),
        unit(lo),
        unit(hi),
        batches,
        per_batch
    );
}

fn main() {
    // `cargo bench` passes `--bench`; the first other argument filters.
    let filter = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let rig = Rig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/chiba-mvhand"
    )))
    .expect("default rig loads");
    let arm = &rig.arm;
    let q: Vec<f64> = rig.home_joints.clone();

    bench(&filter, "kinematics/forward 7-dof", || {
        black_box(arm.forward(black_box(&q)));
    });
    let mut jac = nalgebra::Matrix6xX::zeros(arm.dof());
    bench(&filter, "kinematics/jacobian_into 7-dof", || {
        black_box(arm.jacobian_into(black_box(&q), &mut jac));
    });
    let target =
        arm.forward(&q) * iso_from_rotvec(&[0.05, -0.03, 0.02].into(), &[0.03, 0.02, -0.04].into());
    let opts = IkOptions::default();
    bench(&filter, "kinematics/inverse (near seed)", || {
        black_box(arm.inverse(&target, &q, &opts).ok());
    });

    let panda = Robot::from_urdf_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/franka-panda/panda.urdf"
    )))
    .expect("panda URDF loads");
    let pchain = panda
        .chain("panda_link0", "panda_hand")
        .expect("panda chain");
    let pq = [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8];
    bench(&filter, "kinematics/forward panda", || {
        black_box(pchain.forward(black_box(&pq)));
    });

    let tip = rig
        .cameras
        .iter()
        .find(|c| c.model.lens == LensModel::KannalaBrandt)
        .expect("a fisheye camera");
    let brown = rig
        .cameras
        .iter()
        .find(|c| c.model.lens == LensModel::BrownConrady)
        .expect("a Brown camera");
    let p = nalgebra::Vector3::new(0.01, -0.02, 0.15);
    for (label, cam) in [
        ("kannala-brandt", &tip.model),
        ("brown-conrady", &brown.model),
    ] {
        bench(&filter, &format!("camera/project {label}"), || {
            black_box(cam.project(black_box(&p)));
        });
        bench(
            &filter,
            &format!("camera/project_with_jacobians {label}"),
            || {
                black_box(cam.project_with_jacobians(black_box(&p)));
            },
        );
        let px = cam.project(&p).expect("in front");
        bench(&filter, &format!("camera/unproject {label}"), || {
            black_box(cam.unproject(black_box(&px)).ok());
        });
    }

    let board = Checkerboard {
        cols: 7,
        rows: 5,
        square_m: 0.02,
        margin_squares: 1.0,
    };
    let view = Iso3::from_parts(
        nalgebra::Translation3::new(-0.06, -0.04, 0.16),
        nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1),
    );
    let hand_rays = RayMap::new(320, 200, 4, |u, v| {
        tip.model
            .unproject(&nalgebra::Vector2::new(u, v))
            .ok()
            .map(|b| [b.x, b.y, b.z])
    });
    let formation = ImageFormation {
        blur_sigma_px: 0.8,
        vignetting: 0.3,
        noise_sigma: 2.0,
        ..ImageFormation::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    bench(&filter, "render/board 320x200 4x4 supersampled", || {
        black_box(render_board(
            &board, &view, &hand_rays, &formation, &mut rng,
        ));
    });
    let stereo = rig
        .cameras
        .iter()
        .find(|c| c.model.width == 512)
        .expect("a stereo camera");
    let big = Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.04,
        margin_squares: 1.0,
    };
    let far = Iso3::from_parts(
        nalgebra::Translation3::new(-0.16, -0.1, 1.4),
        nalgebra::UnitQuaternion::from_euler_angles(0.2, 0.3, 0.0),
    );
    let stereo_rays = RayMap::new(512, 512, 4, |u, v| {
        stereo
            .model
            .unproject(&nalgebra::Vector2::new(u, v))
            .ok()
            .map(|b| [b.x, b.y, b.z])
    });
    let bayer = ImageFormation {
        bayer: Some(BayerPattern::Rggb),
        ..formation
    };
    bench(
        &filter,
        "render/board 512x512 Bayer 4x4 supersampled",
        || {
            black_box(render_board(&big, &far, &stereo_rays, &bayer, &mut rng));
        },
    );

    calibration_benches(&filter);
}

/// OpenCV's 13-view left set on OpenCV's corners, and a synthetic 40 x 35.
fn calibration_benches(filter: &Option<String>) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/opencv-reference.json"
    );
    let Ok(text) = std::fs::read_to_string(path) else {
        println!("calibrate/*: skipped, {path} is missing");
        return;
    };
    let r: serde_json::Value = serde_json::from_str(&text).expect("reference parses");
    let set = &r["opencv_samples_stereo"]["left"];
    let mut views = Vec::new();
    for (k, f) in set["views_used"]
        .as_array()
        .expect("views")
        .iter()
        .enumerate()
    {
        let c = set["per_image"][f.as_str().expect("name")]["corners_subpix"]
            .as_array()
            .expect("corners");
        views.push(ViewCorners {
            frame: k,
            label: f.to_string(),
            image_size: (640, 480),
            corners: c
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    (
                        i,
                        nalgebra::Vector2::new(
                            p[0].as_f64().unwrap_or(0.0),
                            p[1].as_f64().unwrap_or(0.0),
                        ),
                        1.0,
                    )
                })
                .collect(),
        });
    }
    let board = BoardSpec::Checkerboard {
        cols: 9,
        rows: 6,
        square_m: 0.025,
    };
    let cam = CameraViews {
        name: "left".into(),
        views,
    };
    let plain = CalibOptions {
        loss: Loss::Squared,
        outlier_sigma: f64::INFINITY,
        ..CalibOptions::default()
    };
    bench(filter, "calibrate/opencv left 13 views (plain LS)", || {
        black_box(calibrate_camera(&board, &cam, &plain).ok());
    });
    bench(
        filter,
        "calibrate/opencv left 13 views (robust+reject)",
        || {
            black_box(calibrate_camera(&board, &cam, &CalibOptions::default()).ok());
        },
    );
    // Synthetic: 40 views of a 7x5 board by a 320x200 Brown camera.
    let truth = CameraModel::new(
        LensModel::BrownConrady,
        320,
        200,
        212.0,
        211.0,
        161.5,
        98.0,
        &[-0.28, 0.09, 0.0005, -0.0004, -0.012],
    )
    .expect("camera");
    let board7 = BoardSpec::Checkerboard {
        cols: 7,
        rows: 5,
        square_m: 0.02,
    };
    let mut views = Vec::new();
    let mut k = 0u32;
    while views.len() < 40 {
        k += 1;
        let a = k as f64 * 0.7;
        let pose = iso_from_rotvec(
            &[0.5 * a.sin(), 0.5 * (1.3 * a).cos(), 0.3 * a.sin()].into(),
            &[
                -0.06 + 0.02 * (2.1 * a).sin(),
                -0.04 + 0.015 * (1.7 * a).cos(),
                0.2 + 0.04 * a.cos(),
            ]
            .into(),
        );
        let corners: Option<Vec<_>> = (0..35)
            .map(|i| {
                let px =
                    truth.project(&(pose * nalgebra::Point3::from(board7.corner(i))).coords)?;
                truth.in_image(&px, 1.0).then_some((i, px, 1.0))
            })
            .collect();
        if let Some(corners) = corners {
            views.push(ViewCorners {
                frame: views.len(),
                label: format!("v{k}"),
                image_size: (320, 200),
                corners,
            });
        }
    }
    // For timing OpenCV on the very same corners (outside this repo).
    if let Ok(path) = std::env::var("TAGAN_DUMP_CORNERS") {
        let doc: Vec<Vec<[f64; 2]>> = views
            .iter()
            .map(|v| v.corners.iter().map(|(_, p, _)| [p.x, p.y]).collect())
            .collect();
        let _ = std::fs::write(&path, serde_json::to_string(&doc).unwrap_or_default());
    }
    let syn = CameraViews {
        name: "synthetic".into(),
        views,
    };
    bench(filter, "calibrate/synthetic 40 views x 35 corners", || {
        black_box(calibrate_camera(&board7, &syn, &CalibOptions::default()).ok());
    });
}
