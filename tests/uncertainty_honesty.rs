//! Are the bundle's error bars honest? Over fresh synthetic instances of
//! the bundled rig (each seed draws its own true lenses, camera mounts,
//! boards and arm poses), rendered, detected and calibrated as
//! `tagan synth` + `tagan calibrate` would, the error of every camera's
//! pose (in the parent frame, as the bundle writes it) and lens against the
//! truth, divided by the bundle's 1-sigma, must have an RMS near 1.
//!
//! Why pooled bands: the RMS of n standard normal z has a standard
//! deviation of about 1 / sqrt(2 n). Per camera and parameter (n = 20
//! seeds) that is 0.16, too wide for the 0.8-1.25 band to mean anything,
//! so the band is asserted on pools: per camera over the three axes of a
//! pose part (n = 60, sd 0.09) and per parameter kind over every camera;
//! the full per-camera table is printed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tagan::bundle::uncertainty::pose_change;
use tagan::bundle::{Bundle, CameraStatus};
use tagan::calibrate::rig_solve::{RigCalibration, RigData, RigOptions, calibrate_rig};
use tagan::capture::CaptureSet;
use tagan::detect::DetectOptions;
use tagan::projection_uncertainty::{default_range_m, parent_point, pixel_covariance};
use tagan::rig::Rig;
use tagan::synth::{SynthOptions, synthesize};

/// Fresh instances.
const SEEDS: std::ops::Range<u64> = 101..121;
/// Frames per instance (as in the issue's measurement).
const FRAMES: usize = 30;
/// The band every pooled RMS of z must fall in: per part over every
/// camera (n = 200-600), and the stereo pair's translation (n = 120).
const BAND: std::ops::Range<f64> = 0.8..1.25;
/// The band of one camera's pose part (n = 60, three correlated axes per
/// seed: an effective n nearer 30, sd of the RMS about 0.13): 0.8-1.25
/// would fail an honest covariance about one time in four over the 16
/// pools, this band about one in a hundred.
const CAMERA_BAND: std::ops::Range<f64> = 0.65..1.4;
/// Held-out pixels per camera and seed for the projection check.
const HELD_OUT: usize = 40;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// One instance: rendered, detected, calibrated; its truth.
fn instance(rig: &Rig, seed: u64) -> (Bundle, RigCalibration) {
    let out = scratch(&format!("honesty_{seed}"));
    let opts = SynthOptions {
        seed,
        frames: FRAMES,
        ..SynthOptions::default()
    };
    let s = synthesize(rig, None, &out, &opts).unwrap();
    let truth = Bundle::load(&s.truth_path, rig).unwrap();
    let set = CaptureSet::load(&s.manifest_path).unwrap();
    let corners = tagan::pipeline::detect_capture_set(&set, &DetectOptions::default());
    let data = RigData::from_capture(rig, &set, &corners.detections).unwrap();
    let cal = calibrate_rig(rig, &data, &RigOptions::default()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    (truth, cal)
}

/// z = error / sigma per camera, by part: `t` (3 axes), `r` (3 axes),
/// `fx`, `cx`.
type Zs = BTreeMap<String, BTreeMap<&'static str, Vec<f64>>>;

/// Per camera: the actual projection errors' squared norms and the
/// predicted covariances' traces at held-out points (px^2), and the
/// points' Mahalanobis squares.
#[derive(Default)]
struct Proj {
    err2: Vec<f64>,
    trace: Vec<f64>,
    maha2: Vec<f64>,
}

/// The projection-uncertainty prediction at held-out points: random pixels
/// of the true camera at its default range, the true point fixed in the
/// parent frame, projected through the solved camera; its error against
/// the solved camera's predicted pixel covariance there.
fn project_held_out(
    rig: &Rig,
    truth: &Bundle,
    cal: &RigCalibration,
    seed: u64,
    out: &mut BTreeMap<String, Proj>,
) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x7e1d);
    for r in cal.cameras.iter().filter(|r| r.status == CameraStatus::Ok) {
        let t = truth.calibrated_camera(rig, &r.name).unwrap();
        let u = r.uncertainty.as_ref().unwrap();
        let range = default_range_m(t.kind, &t.parent_from_cam, rig.catch_region.as_ref());
        let p = out.entry(r.name.clone()).or_default();
        let (w, h) = (f64::from(t.model.width), f64::from(t.model.height));
        while p.err2.len() < HELD_OUT * (seed - SEEDS.start + 1) as usize {
            let uv = nalgebra::Vector2::new(rng.random_range(0.0..w), rng.random_range(0.0..h));
            let Some(x) = parent_point(&t.model, &t.parent_from_cam, &uv, range) else {
                continue;
            };
            let cam = r.parent_from_cam.inverse() * nalgebra::Point3::from(x);
            let (Some(got), Some(cov)) = (
                r.model.project(&cam.coords),
                pixel_covariance(&r.model, &r.parent_from_cam, u, &uv, range),
            ) else {
                continue;
            };
            let e = got - uv;
            p.err2.push(e.norm_squared());
            p.trace.push(cov.trace());
            p.maha2
                .push((e.transpose() * cov.try_inverse().unwrap() * e)[(0, 0)]);
        }
    }
}

fn collect(rig: &Rig, truth: &Bundle, cal: &RigCalibration, zs: &mut Zs) {
    for r in &cal.cameras {
        if r.status != CameraStatus::Ok {
            continue;
        }
        let t = truth.calibrated_camera(rig, &r.name).unwrap();
        let d = pose_change(&t.parent_from_cam, &r.parent_from_cam);
        let u = r.uncertainty.as_ref().expect("a solved camera has one");
        let sd = u.pose_std().expect("and a pose sigma");
        let z = zs.entry(r.name.clone()).or_default();
        for k in 0..3 {
            z.entry("t").or_default().push(d[k] / sd.translation_mm[k]);
            z.entry("r")
                .or_default()
                .push(d[k + 3] / sd.rotation_deg[k]);
        }
        let fx = (r.model.fx() - t.model.fx()) / u.lens_std("fx").unwrap();
        let cx = (r.model.cx() - t.model.cx()) / u.lens_std("cx").unwrap();
        z.entry("fx").or_default().push(fx);
        z.entry("cx").or_default().push(cx);
    }
}

fn rms(z: &[f64]) -> f64 {
    (z.iter().map(|v| v * v).sum::<f64>() / z.len().max(1) as f64).sqrt()
}

#[test]
fn error_over_sigma_has_unit_rms_over_fresh_seeds() {
    let start = Instant::now();
    let rig = tagan_runtime::testdata::rig("chiba-mvhand");
    let mut zs = Zs::new();
    let mut proj = BTreeMap::new();
    let mut unsolved = 0;
    for seed in SEEDS {
        let (truth, cal) = instance(&rig, seed);
        project_held_out(&rig, &truth, &cal, seed, &mut proj);
        unsolved += cal
            .cameras
            .iter()
            .filter(|c| c.status != CameraStatus::Ok)
            .count();
        collect(&rig, &truth, &cal, &mut zs);
    }
    println!(
        "RMS of error / sigma over {} seeds, {FRAMES} frames ({unsolved} camera-solves unsolved, left out); {:.0} s",
        SEEDS.end - SEEDS.start,
        start.elapsed().as_secs_f64()
    );
    println!(
        "{:<13} {:>4} {:>12} {:>12} {:>6} {:>6}",
        "camera", "n", "translation", "rotation", "fx", "cx"
    );
    let mut by_part: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut failures = Vec::new();
    for (name, z) in &zs {
        println!(
            "{name:<13} {:>4} {:>12.2} {:>12.2} {:>6.2} {:>6.2}",
            z["fx"].len(),
            rms(&z["t"]),
            rms(&z["r"]),
            rms(&z["fx"]),
            rms(&z["cx"])
        );
        for part in ["t", "r"] {
            if !CAMERA_BAND.contains(&rms(&z[part])) {
                failures.push(format!("{name} {part}: {:.2}", rms(&z[part])));
            }
        }
        for (part, v) in z {
            by_part.entry(part).or_default().extend(v);
        }
    }
    for (part, v) in &by_part {
        println!("all cameras {part}: RMS z {:.2} over {}", rms(v), v.len());
        if !BAND.contains(&rms(v)) {
            failures.push(format!("all cameras {part}: {:.2}", rms(v)));
        }
    }
    let stereo: Vec<f64> = ["stereo_left", "stereo_right"]
        .iter()
        .flat_map(|n| zs[*n]["t"].clone())
        .collect();
    println!(
        "stereo pair translation: RMS z {:.2} over {}",
        rms(&stereo),
        stereo.len()
    );
    if !BAND.contains(&rms(&stereo)) {
        failures.push(format!("stereo translation: {:.2}", rms(&stereo)));
    }
    failures.extend(projection_table(&proj));
    assert!(unsolved <= 2, "{unsolved} camera-solves unsolved");
    assert!(failures.is_empty(), "outside {BAND:?}: {failures:?}");
}

/// The median of the Mahalanobis distance `d = sqrt(e^T S^-1 e)` of an
/// honest 2-D Gaussian prediction: `sqrt` of chi-square(2)'s median
/// `2 ln 2`.
const HONEST_MEDIAN_D: f64 = 1.177_410_022_515_474_8;

/// Prints the projection check per camera and returns its failures. Per
/// point the actual error `e` is judged against the predicted pixel
/// covariance `S` by `d = sqrt(e^T S^-1 e)`; the "ratio" is median(d)
/// over its honest value [`HONEST_MEDIAN_D`] (1 when the prediction is
/// right in size and shape). The median ratio over cameras must be in
/// [`BAND`], each camera's in [`CAMERA_BAND`] (its 20 seeds are 20 draws
/// of the parameters: the points of one seed move together). RMS figures
/// and the share of points beyond chi-square(2)'s 99 % (9.21, 1 % when
/// honest) are printed for the tails.
fn projection_table(proj: &BTreeMap<String, Proj>) -> Vec<String> {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!("projection at held-out points ({HELD_OUT} per camera and seed, default range):");
    println!(
        "{:<13} {:>14} {:>14} {:>13} {:>10}",
        "camera", "actual RMS px", "predicted px", "median ratio", "d^2 > 9.21"
    );
    let mut ratios = Vec::new();
    let mut failures = Vec::new();
    for (name, p) in proj {
        let mut d: Vec<f64> = p.maha2.iter().map(|v| v.sqrt()).collect();
        d.sort_by(f64::total_cmp);
        let ratio = d[d.len() / 2] / HONEST_MEDIAN_D;
        let tail = p.maha2.iter().filter(|v| **v > 9.21).count() as f64 / p.maha2.len() as f64;
        println!(
            "{name:<13} {:>14.4} {:>14.4} {ratio:>13.2} {:>9.1} %",
            mean(&p.err2).sqrt(),
            mean(&p.trace).sqrt(),
            100.0 * tail
        );
        if !CAMERA_BAND.contains(&ratio) {
            failures.push(format!("{name} projection median ratio {ratio:.2}"));
        }
        ratios.push(ratio);
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    println!("median over cameras of the median ratio: {median:.2}");
    if !BAND.contains(&median) {
        failures.push(format!("median projection ratio {median:.2}"));
    }
    failures
}
