//! `cargo bench`: medians of the hot paths, with no benchmark framework (the
//! tree stays lean). Each figure is the median of many timed batches; the
//! machine is noisy, so compare ratios, not absolute numbers.
//!
//! `cargo bench -- NAME` runs only the benchmarks whose name contains NAME.
//! The Monte Carlo wall time (1000 simulated throws, some seconds) runs
//! only when asked for by name: `cargo bench --bench tagan -- montecarlo`.

use std::hint::black_box;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tagan::board::BoardSpec;
use tagan::calibrate::solver::Loss;
use tagan::calibrate::{CalibOptions, CameraViews, ViewCorners, calibrate_camera};
use tagan::camera::{CameraModel, LensModel};
use tagan::capture::bayer::BayerPattern;
use tagan::geometry::{Iso3, iso_from_rotvec};
use tagan::kinematics::{IkOptions, Robot};
use tagan::rig::Rig;
use tagan::synth::render::{Checkerboard, ImageFormation, RayMap, render_board};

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
    bench_detect(&filter);
    bench_handeye(&filter);
    bench_controller(&filter);
    bench_imaging(&filter, &rig);
    rig_solve_bench(&filter);
    montecarlo_bench(&filter);
}

/// Wall time of the Monte Carlo: 1000 throws of the default (paper)
/// scenario with the shipped bundle and its truth, 3 runs (opt-in by name).
fn montecarlo_bench(filter: &Option<String>) {
    use tagan::bundle::Bundle;
    use tagan::sim::{SimOptions, run_trials};
    let name = "sim/montecarlo 1000 paper throws (shipped bundle)";
    if !filter.as_ref().is_some_and(|f| name.contains(f.as_str())) {
        return;
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let rig = Rig::load(&root.join("rigs/chiba-mvhand")).expect("rigs/chiba-mvhand");
    let load = |p: &str| Bundle::load(&root.join(p), &rig).expect(p);
    let bundle = load("calibrations/chiba-mvhand.yaml");
    let truth = load("calibrations/chiba-mvhand.truth.yaml");
    let opts = SimOptions {
        trials: 1000,
        ..SimOptions::default()
    };
    let mut walls = Vec::new();
    for _ in 0..3 {
        let t = Instant::now();
        let r = run_trials(&rig, &truth, &bundle, &opts).expect("the simulation runs");
        walls.push(t.elapsed().as_secs_f64());
        black_box(r);
    }
    walls.sort_by(f64::total_cmp);
    let med = walls[1];
    println!(
        "{name:<44} median {med:.2} s wall, {:.0} throws/s  (min {:.2} s, max {:.2} s, 3 runs, {} threads)",
        opts.trials as f64 / med,
        walls[0],
        walls[2],
        rayon::current_num_threads()
    );
}

/// One simulated ball image (render + the controller's centroid) per
/// typical case: hand fingertip camera (Kannala-Brandt, grey) at several
/// ranges, with motion blur, with the fingers as occluders (the palm
/// camera, where they hide part of the ball, and a fingertip, where none
/// is relevant), and the external stereo camera (raw Bayer).
fn bench_imaging(filter: &Option<String>, rig: &Rig) {
    use nalgebra::Point3;
    use tagan::geometry::Vec3;
    use tagan::sim::imaging::{BallAppearance, BallCamera, BallImager, finger_capsules};

    let look = BallAppearance::default();
    let fingers = finger_capsules(rig).expect("finger capsules");
    let mut imager = BallImager::new();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cam = |name: &str| {
        let c = rig.camera(name).expect("camera");
        BallCamera::new(c.model, &c.parent_from_cam, c.bayer)
    };
    // A point `range` m in front of the camera, a little off its axis.
    let ahead = |cam: &BallCamera, range: f64| {
        let p_cam = Point3::new(0.05 * range, -0.03 * range, range);
        (cam.cam_from_parent.inverse() * p_cam).coords
    };
    let tip = cam("thumb_tip");
    let palm = cam("palm_right");
    let stereo = cam("stereo_left");
    let mut run = |name: &str, c: &BallCamera, range: f64, motion_px: f64, occ: &[_]| {
        let a = ahead(c, range);
        // Sideways motion of `motion_px` pixels at this range.
        let side = c.cam_from_parent.inverse().rotation * Vec3::x();
        let b = a + side * (motion_px * range / c.model.fx());
        let m = imager.measure(c, &look, &a, &b, occ, &mut rng);
        assert!(m.is_some(), "{name}: the ball is measured");
        let side_px = 2.0 * c.model.fx() * look.radius_m / range;
        bench(
            filter,
            &format!("imaging/{name} ({side_px:.0} px ball)"),
            || {
                black_box(imager.measure(c, &look, &a, &b, occ, &mut rng));
            },
        );
    };
    run("hand tip 0.15 m still", &tip, 0.15, 0.0, &[]);
    run("hand tip 0.3 m still", &tip, 0.3, 0.0, &[]);
    run("hand tip 0.3 m, 5 px motion", &tip, 0.3, 5.0, &[]);
    run("hand tip 1 m, 2 px motion", &tip, 1.0, 2.0, &[]);
    run(
        "hand tip 0.3 m, fingers (none in view)",
        &tip,
        0.3,
        0.0,
        &fingers,
    );
    run(
        "hand palm 0.3 m, fingers hiding part",
        &palm,
        0.3,
        0.0,
        &fingers,
    );
    run("stereo Bayer 1.8 m, 1 px motion", &stereo, 1.8, 1.0, &[]);
    run("stereo Bayer 2.5 m, 1 px motion", &stereo, 2.5, 1.0, &[]);
}

/// OpenCV's 13-view left set on OpenCV's corners, and a synthetic 40 x 35.
fn calibration_benches(filter: &Option<String>) {
    let r = tagan_runtime::testdata::opencv_reference("opencv_samples_stereo")
        .expect("the OpenCV samples' reference figures are vendored");
    let set = &r["left"];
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
/// The 1 kHz controller step with 1, 3 and 8 hand cameras seeing the ball:
/// the first-plan step on its own (the IK of up to 60 iterations; many
/// copies of the controller one step before it) and the steady steps of
/// the catch (servoing every step, replanning every 20 ms), median and p99
/// each; then the ball centroids ([`bench_centroids`]).
fn bench_controller(filter: &Option<String>) {
    use tagan::bundle::Bundle;
    use tagan::controller::{CatchController, ControllerConfig};
    use tagan::rig::Rig;
    use tagan_runtime::testdata::{Throw, rig_dir};

    let rig = Rig::load(&rig_dir("chiba-mvhand")).expect("rigs/chiba-mvhand");
    let bundle = Bundle::nominal(&rig);
    let throw = Throw::new(&rig, &bundle);
    let ready = Throw::ready(&rig);
    let fresh = CatchController::new(&rig, &bundle, ControllerConfig::default()).unwrap();
    let first_plans = first_plan_starts(&rig, &bundle, &throw, &fresh);
    // Run to t = 0.2 s (planned, servoing), then snapshot.
    let (base, q, _) = run_until(&throw, fresh, &ready, |_, k| k == 200);
    for n_cams in [1usize, 3, 8] {
        let name = format!("controller step, {n_cams} hand cameras");
        if let Some(pat) = filter
            && !name.contains(pat.as_str())
        {
            continue;
        }
        for (label, before_plan, q_plan, k_plan) in &first_plans {
            let mut first = time_first_plan(&rig, &throw, before_plan, q_plan, *k_plan, n_cams);
            let (fm, f99) = median_p99_us(&mut first);
            println!(
                "{name:<40} first plan {label:<13} median {fm:>7.2} us   p99 {f99:>7.2} us   ({} steps)",
                first.len()
            );
        }
        for (label, spread_s) in [("steady", 0.0), ("steady, own clocks", 1e-3)] {
            let (mut times, used) = time_steady(&rig, &throw, &base, &q, n_cams, spread_s);
            let (m, p99) = median_p99_us(&mut times);
            println!(
                "{name:<40} {label:<24} median {m:>7.2} us   p99 {p99:>7.2} us   (mean {:.2} cameras used per step)",
                used as f64 / times.len() as f64
            );
        }
    }
    bench_centroids(filter);
}

/// The controllers one step before their first planning attempt: from the
/// ready pose and from 0.15 rad off it in every joint (the IK converges in
/// a few iterations), and an attempt whose IK fails (a catch region out of
/// reach: every iteration runs, and the attempt repeats every 10 ms while
/// tracking). Each with its label, joints and step index.
fn first_plan_starts(
    rig: &Rig,
    bundle: &tagan::bundle::Bundle,
    throw: &tagan_runtime::testdata::Throw,
    fresh: &tagan::controller::CatchController,
) -> Vec<(
    &'static str,
    tagan::controller::CatchController,
    Vec<f64>,
    usize,
)> {
    use tagan::controller::{CatchController, ControllerConfig, JointVec, Phase};
    let ready = tagan_runtime::testdata::Throw::ready(rig);
    let off = ready + JointVec::from_fn(|i, _| if i < 7 { 0.15 } else { 0.0 });
    let mut far = rig.clone();
    far.catch_region = Some(tagan::rig::CatchRegion {
        min_m: [0.95, -0.2, 0.8],
        max_m: [1.25, 0.2, 1.1],
    });
    let far_cfg = ControllerConfig {
        min_time_to_catch_s: 0.0,
        ..ControllerConfig::default()
    };
    let unreachable = CatchController::new(&far, bundle, far_cfg).unwrap();
    let starts = [
        ("from ready", fresh, ready),
        ("0.15 rad off", fresh, off),
        ("IK fails", &unreachable, ready),
    ];
    starts
        .iter()
        .map(|(label, ctl, q0)| {
            let (c, q, k) = run_until(throw, (*ctl).clone(), q0, |c, _| {
                c.phase() == Phase::Catching || c.last_plan_failure().is_some()
            });
            (*label, c, q, k)
        })
        .collect()
}

/// Times step `k` (the first planning attempt) of 2000 copies of
/// `before_plan`, with `n_cams` hand images taken 20 ms before (s each).
fn time_first_plan(
    rig: &Rig,
    throw: &tagan_runtime::testdata::Throw,
    before_plan: &tagan::controller::CatchController,
    q: &[f64],
    k: usize,
    n_cams: usize,
) -> Vec<f64> {
    use tagan::controller::{Phase, StepInput};
    let mut frames = Vec::with_capacity(16);
    let mut first = Vec::with_capacity(2000);
    let t = k as f64 * 1e-3;
    for _ in 0..2000 {
        let mut ctl = before_plan.clone();
        servo_frames(rig, throw, q, t - 0.02, n_cams, &mut frames);
        let stereo = if k.is_multiple_of(2) {
            throw.stereo(t)
        } else {
            None
        };
        let input = StepInput {
            t,
            q,
            stereo,
            hand: &frames,
        };
        let t0 = Instant::now();
        let out = ctl.step(&input);
        first.push(t0.elapsed().as_secs_f64());
        let attempted = out.phase == Phase::Catching || ctl.last_plan_failure().is_some();
        assert!(attempted, "the timed step plans");
    }
    first
}

/// Times the steps from 0.2 to 0.4 s of 200 copies of `base`, every step
/// bringing an image of `n_cams` cameras (taken 20 ms ago: the worst case
/// of the servo path; camera `i`'s stamped `i * spread_s` earlier still, as
/// from free-running clocks, so that every frame has its own history step).
/// Returns the times (s) and the camera rows used.
fn time_steady(
    rig: &Rig,
    throw: &tagan_runtime::testdata::Throw,
    base: &tagan::controller::CatchController,
    q0: &[f64],
    n_cams: usize,
    spread_s: f64,
) -> (Vec<f64>, u64) {
    use tagan::controller::StepInput;
    let mut frames = Vec::with_capacity(16);
    let mut times = Vec::with_capacity(40_000);
    let mut used = 0u64;
    for _ in 0..200 {
        let mut ctl = base.clone();
        let mut q = q0.to_vec();
        for k in 200..400 {
            let t = k as f64 * 1e-3;
            servo_frames(rig, throw, &q, t - 0.02, n_cams, &mut frames);
            for (i, f) in frames.iter_mut().enumerate() {
                f.t_img -= i as f64 * spread_s;
            }
            let s = if k % 2 == 0 { throw.stereo(t) } else { None };
            let t0 = Instant::now();
            let out = ctl.step(&StepInput {
                t,
                q: &q,
                stereo: s,
                hand: &frames,
            });
            times.push(t0.elapsed().as_secs_f64());
            used += out.cameras_used as u64;
            q.copy_from_slice(&out.q_cmd.as_slice()[..7]);
        }
    }
    (times, used)
}

/// The ball centroid per 512x512 Bayer and 320x200 grey frame.
fn bench_centroids(filter: &Option<String>) {
    use tagan::controller::centroid::{Roi, centroid_bayer, centroid_gray};
    // Centroids: a bright blurred ball in a 512x512 Bayer frame and a
    // 320x200 grey frame; full frame and a 41x41 ROI.
    let mut bayer = vec![18u8; 512 * 512];
    for y in 0..512usize {
        for x in 0..512usize {
            let d2 = (x as f64 - 301.3).powi(2) + (y as f64 - 244.8).powi(2);
            if d2 < 100.0 {
                bayer[y * 512 + x] = 200;
            }
        }
    }
    let mut grey = vec![18u8; 320 * 200];
    for y in 0..200usize {
        for x in 0..320usize {
            let d2 = (x as f64 - 101.3).powi(2) + (y as f64 - 57.8).powi(2);
            if d2 < 36.0 {
                grey[y * 320 + x] = 220;
            }
        }
    }
    bench(filter, "centroid Bayer 512x512 full frame", || {
        black_box(centroid_bayer(black_box(&bayer), 512, 512, &Roi::full(512, 512), 300, 4).ok());
    });
    bench(filter, "centroid Bayer 512x512 ROI 41x41", || {
        black_box(
            centroid_bayer(
                black_box(&bayer),
                512,
                512,
                &Roi::around(300.0, 245.0, 20),
                300,
                4,
            )
            .ok(),
        );
    });
    // Worst case for the row skip: a bright vertical stripe in every row.
    let mut striped = bayer.clone();
    for row in striped.chunks_exact_mut(512) {
        row[100..104].fill(250);
    }
    bench(
        filter,
        "centroid Bayer 512x512 full frame, every row lit",
        || {
            black_box(
                centroid_bayer(black_box(&striped), 512, 512, &Roi::full(512, 512), 300, 4).ok(),
            );
        },
    );
    for half in [16u32, 32] {
        let side = 2 * half;
        bench(filter, &format!("centroid Bayer ROI {side}x{side}"), || {
            black_box(
                centroid_bayer(
                    black_box(&bayer),
                    512,
                    512,
                    &Roi::around(301.0, 245.0, half),
                    300,
                    4,
                )
                .ok(),
            );
        });
        bench(filter, &format!("centroid grey ROI {side}x{side}"), || {
            black_box(
                centroid_gray(
                    black_box(&grey),
                    320,
                    200,
                    &Roi::around(101.0, 58.0, half),
                    80,
                    4,
                )
                .ok(),
            );
        });
    }
    bench(filter, "centroid grey 320x200 full frame", || {
        black_box(centroid_gray(black_box(&grey), 320, 200, &Roi::full(320, 200), 80, 4).ok());
    });
}

/// Median and 99th percentile of `times` (s), in microseconds.
fn median_p99_us(times: &mut [f64]) -> (f64, f64) {
    times.sort_by(f64::total_cmp);
    let pick = |p: f64| times[((times.len() - 1) as f64 * p) as usize] * 1e6;
    (pick(0.5), pick(0.99))
}

/// Steps `ctl` through the test throw from `ready` (stereo at 500 Hz, no
/// hand frames, the arm following the command) until `stop(ctl, k)` holds
/// after step `k`; returns the controller as it was before that step, the
/// joints then, and `k`.
fn run_until(
    throw: &tagan_runtime::testdata::Throw,
    mut ctl: tagan::controller::CatchController,
    ready: &tagan::controller::JointVec,
    stop: impl Fn(&tagan::controller::CatchController, usize) -> bool,
) -> (tagan::controller::CatchController, Vec<f64>, usize) {
    let mut q: Vec<f64> = ready.as_slice()[..7].to_vec();
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let before = (ctl.clone(), q.clone());
        let out = ctl.step(&tagan::controller::StepInput {
            t,
            q: &q,
            stereo: if k % 2 == 0 { throw.stereo(t) } else { None },
            hand: &[],
        });
        if stop(&ctl, k) {
            return (before.0, before.1, k);
        }
        q.copy_from_slice(&out.q_cmd.as_slice()[..7]);
    }
    panic!("the throw never reached the benchmark's start");
}

/// The exact images of the test throw's ball at `t_img` in the first
/// `n_cams` hand cameras that see it, with the arm at `q`.
fn servo_frames(
    rig: &Rig,
    throw: &tagan_runtime::testdata::Throw,
    q: &[f64],
    t_img: f64,
    n_cams: usize,
    frames: &mut Vec<tagan::controller::HandMeasurement>,
) {
    use nalgebra::Point3;
    frames.clear();
    let wt = rig.arm.forward(q);
    let b = (wt.inverse() * Point3::from(throw.ball(t_img))).coords;
    let cams = throw
        .hand
        .iter()
        .enumerate()
        .filter_map(|(i, c)| Some((i, c.as_ref()?)));
    for (i, (m, tc)) in cams {
        if frames.len() == n_cams {
            break;
        }
        let xc = (tc.inverse() * Point3::from(b)).coords;
        if let Some(uv) = m.project(&xc).filter(|_| xc.z > 0.02) {
            frames.push(tagan::controller::HandMeasurement {
                camera: i,
                t_img,
                uv: [uv.x, uv.y],
            });
        }
    }
}

fn bench_handeye(filter: &Option<String>) {
    use rand::Rng;
    use rand_distr::{Distribution, Normal};
    use tagan::calibrate::handeye::{HandEyeMethod, HandEyeOptions, solve_eye_in_hand};
    use tagan::calibrate::pnp::{PnpOptions, homography_pose, planar_pnp, refine_pose};
    use tagan::geometry::Vec3;
    {
        // PnP: OpenCV's left sample camera, 9x6 board (54 corners), 0.3 px noise.
        let cam = tagan_runtime::testdata::opencv_left_camera();
        let pts: Vec<Vec3> = (0..54)
            .map(|i| Vec3::new((i % 9) as f64 * 0.025, (i / 9) as f64 * 0.025, 0.0))
            .collect();
        let truth = iso_from_rotvec(&[0.3, -0.4, 0.1].into(), &[-0.1, -0.06, 0.45].into());
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let noise = Normal::new(0.0, 0.3).expect("normal");
        let px: Vec<nalgebra::Vector2<f64>> = pts
            .iter()
            .map(|p| {
                cam.project(&(truth * nalgebra::Point3::from(*p)).coords)
                    .expect("in view")
                    + nalgebra::Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
            })
            .collect();
        let opts = PnpOptions::default();
        let init = homography_pose(&cam, &pts, &px, &opts).expect("init");
        bench(filter, "pnp/homography init 54 pts", || {
            black_box(homography_pose(&cam, black_box(&pts), &px, &opts).ok());
        });
        bench(filter, "pnp/refine 54 pts (from homography)", || {
            black_box(refine_pose(&cam, black_box(&pts), &px, &init, &opts).ok());
        });
        bench(filter, "pnp/planar_pnp 54 pts (init + refine)", || {
            black_box(planar_pnp(&cam, black_box(&pts), &px, &opts).ok());
        });

        // Hand-eye: 12 poses, rotations up to ~35 deg about random axes, noisy.
        let x = iso_from_rotvec(&[0.1, -0.2, 1.6].into(), &[0.047, 0.009, -0.036].into());
        let board = iso_from_rotvec(&[3.1, 0.05, 0.0].into(), &[0.55, -0.1, 0.02].into());
        let centre = iso_from_rotvec(&[3.0, 0.0, 0.0].into(), &[0.5, 0.0, 0.45].into());
        let robot: Vec<Iso3> = (0..12)
            .map(|_| {
                let w = Vec3::new(
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                );
                let t = Vec3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    0.0,
                );
                iso_from_rotvec(&Vec3::zeros(), &t) * centre * iso_from_rotvec(&w, &Vec3::zeros())
            })
            .collect();
        let cams: Vec<Iso3> = robot
            .iter()
            .map(|r| {
                let jitter = iso_from_rotvec(
                    &Vec3::new(1e-3 * noise.sample(&mut rng), 0.0, 0.0),
                    &Vec3::new(1e-3 * noise.sample(&mut rng), 0.0, 0.0),
                );
                jitter * x.inverse() * r.inverse() * board
            })
            .collect();
        let he = HandEyeOptions::default();
        for method in HandEyeMethod::ALL {
            bench(
                filter,
                &format!("handeye/{method} 12 poses (66 pairs)"),
                || {
                    black_box(solve_eye_in_hand(black_box(&robot), &cams, method, &he).ok());
                },
            );
        }
    }
}

/// The full default-rig solve: 10 cameras, 40 frames, tagan's own corners.
fn rig_solve_bench(filter: &Option<String>) {
    use tagan::calibrate::rig_solve::{RigData, RigOptions, calibrate_rig};
    if filter
        .as_ref()
        .is_some_and(|f| !"rig/calibrate_rig 10 cameras 40 frames".contains(f.as_str()))
    {
        return;
    }
    let rig = Rig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/chiba-mvhand"
    )))
    .expect("default rig");
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-rig");
    let s = tagan::synth::synthesize(
        &rig,
        None,
        &out,
        &tagan::synth::SynthOptions {
            seed: 1,
            frames: 40,
            ..Default::default()
        },
    )
    .expect("synthetic capture set");
    let set = tagan::capture::CaptureSet::load(&s.manifest_path).expect("manifest");
    let found = tagan::pipeline::detect_capture_set(&set, &tagan::detect::DetectOptions::default());
    bench(filter, "detect/capture set 40 frames (120 images)", || {
        black_box(tagan::pipeline::detect_capture_set(
            &set,
            &tagan::detect::DetectOptions::default(),
        ));
    });
    let data = RigData::from_capture(&rig, &set, &found.detections).expect("rig data");
    bench(filter, "rig/calibrate_rig 10 cameras 40 frames", || {
        black_box(calibrate_rig(&rig, &data, &RigOptions::default()).ok());
    });
}

fn bench_detect(filter: &Option<String>) {
    use tagan::detect::{DetectOptions, detect_charuco, detect_checkerboard};
    {
        let opts = DetectOptions::default();
        // Vendored sets always, external ones when TAGAN_TEST_DATA has them.
        let load = |set: &str, rel: &str| {
            let dir = tagan_runtime::testdata::image_set(set).ok_or(())?;
            tagan::capture::load_gray(&dir.join(rel), None).map_err(|_| ())
        };
        if let Ok(img) = load("opencv_samples_stereo", "left01.jpg") {
            bench(filter, "detect/chessboard 9x6 640x480 (left01)", || {
                black_box(detect_checkerboard(black_box(&img), 9, 6, &opts).is_ok());
            });
        }
        if let Ok(img) = load("fisheye_11x8_1280x960", "001.jpg") {
            bench(
                filter,
                "detect/chessboard 11x8 1280x960 fisheye (001)",
                || {
                    black_box(detect_checkerboard(black_box(&img), 11, 8, &opts).is_ok());
                },
            );
        }
        if let Ok(img) = load(
            "franka_handeye_charuco",
            "images_commit_0b9fe29/data/captured-data/pose_00/image.png",
        ) {
            bench(
                filter,
                "detect/charuco 5x7 1280x720 (franka pose_00)",
                || {
                    black_box(
                        detect_charuco(black_box(&img), 5, 7, 28.0 / 34.0, "DICT_6X6_250", &opts)
                            .is_ok(),
                    );
                },
            );
        }
        // A 320x200 render through the thumb pad's lens, 7x5 board, ~10 px squares.
        let rig = Rig::load(&tagan_runtime::testdata::rig_dir("chiba-mvhand"));
        if let Ok(rig) = rig
            && let Some(cam) = rig.camera("thumb_pad")
        {
            let cam = cam.model;
            let rays = RayMap::new(cam.width, cam.height, 4, |u, v| {
                cam.unproject(&nalgebra::Vector2::new(u, v))
                    .ok()
                    .map(|d| [d.x, d.y, d.z])
            });
            let board = Checkerboard {
                cols: 7,
                rows: 5,
                square_m: 0.01,
                margin_squares: 0.5,
            };
            let pose = iso_from_rotvec(
                &nalgebra::Vector3::new(0.3, -0.2, 0.1),
                &nalgebra::Vector3::new(-0.03, -0.02, 0.21),
            );
            let formation = ImageFormation {
                blur_sigma_px: 1.0,
                noise_sigma: 2.0,
                ..ImageFormation::default()
            };
            let img = render_board(
                &board,
                &pose,
                &rays,
                &formation,
                &mut ChaCha8Rng::seed_from_u64(3),
            );
            assert!(
                detect_checkerboard(&img, 7, 5, &opts).is_ok(),
                "bench render must hold a board"
            );
            bench(filter, "detect/chessboard 7x5 320x200 render", || {
                black_box(detect_checkerboard(black_box(&img), 7, 5, &opts).is_ok());
            });
        }
    }
}
