//! Corner weights in the whole-rig solve: synthetic sessions of a few hand
//! cameras of the bundled `chiba-mvhand` rig, with heteroscedastic corner
//! noise (each corner's sigma 0.05, 0.16 or 0.5 px: a coin per view, "sharp"
//! or "blurred", times a coin per corner), each corner weighed by its own
//! true `1 / sigma^2` as the detector would report it. The same data is
//! solved with equal weights and with the detector's: the weighted solve
//! must be closer to the truth (hand cameras' `tool_from_cam`, fx) and its
//! reported standard deviations honest.

mod common;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use tagan::bundle::uncertainty::pose_change;
use tagan::bundle::{Bundle, CameraStatus};
use tagan::calibrate::rig_solve::{RigData, RigOptions, calibrate_rig};
use tagan::calibrate::{CalibOptions, CornerWeights, Detections};
use tagan::capture::CaptureSet;
use tagan::rig::Rig;
use tagan::synth::{SynthOptions, synthesize, true_corners};

/// Hand cameras kept: a fisheye fingertip, a pad and a palm camera.
const CAMERAS: [&str; 3] = ["thumb_tip", "left_pad", "palm_left"];
/// Seeds (sessions).
const SEEDS: u64 = 20;
/// Frames per session.
const FRAMES: usize = 18;

/// The bundled rig cut down to [`CAMERAS`] and the world (hand) board.
fn rig() -> Rig {
    let mut rig = tagan_runtime::testdata::rig("chiba-mvhand");
    rig.cameras.retain(|c| CAMERAS.contains(&c.name.as_str()));
    rig.targets.retain(|t| t.name == "hand_board");
    for t in &mut rig.targets {
        t.cameras.retain(|c| CAMERAS.contains(&c.as_str()));
    }
    rig
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Noise-free true corners with noise of a per-corner sigma added, and the
/// weight `1 / sigma^2` (what the detector reports as `sigma_px`).
fn heteroscedastic(det: &mut Detections, rng: &mut ChaCha8Rng) {
    let n = |r: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(r) };
    for view in det.values_mut() {
        let blurred = rng.random_bool(0.5);
        for (_, px, w) in &mut view.corners {
            let noisy = rng.random_bool(0.5);
            let s = 0.05
                * [1.0, 10f64.sqrt()][usize::from(blurred)]
                * [1.0, 10f64.sqrt()][usize::from(noisy)];
            *px += Vector2::new(n(rng), n(rng)) * s;
            *w = 1.0 / (s * s);
        }
    }
}

/// One seed's session: the truth and the solver's input.
fn session(rig: &Rig, seed: u64) -> (Bundle, RigData) {
    let out = scratch(&format!("rig_weights_{seed}"));
    let opts = SynthOptions {
        seed,
        frames: FRAMES,
        supersampling: 1,
        ..SynthOptions::default()
    };
    let s = synthesize(rig, None, &out, &opts).unwrap();
    let truth = Bundle::load(&s.truth_path, rig).unwrap();
    let set = CaptureSet::load(&s.manifest_path).unwrap();
    let mut det = true_corners(rig, &truth, &set, 0.0, seed).unwrap();
    heteroscedastic(&mut det, &mut ChaCha8Rng::seed_from_u64(seed ^ 0x5167));
    let data = RigData::from_capture(rig, &set, &det).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    (truth, data)
}

/// Per camera: the error of the solve against the truth.
struct CamError {
    /// `tool_from_cam` translation error, mm.
    trans_mm: f64,
    /// `tool_from_cam` rotation error, deg.
    rot_deg: f64,
    /// fx error, px.
    fx: f64,
    /// `tool_from_cam`'s error in the tool frame (translation mm, rotation
    /// deg, as the bundle writes them) over its reported sigma, per
    /// component, and fx's error over its sigma.
    z: [f64; 7],
    /// Corners the robust pass rejected.
    rejected: usize,
    /// Corners kept.
    points: usize,
}

fn solve(rig: &Rig, truth: &Bundle, data: &RigData, w: CornerWeights) -> Vec<CamError> {
    let opts = RigOptions {
        camera: CalibOptions {
            corner_weights: w,
            ..CalibOptions::default()
        },
        ..RigOptions::default()
    };
    let cal = calibrate_rig(rig, data, &opts).expect("the rig solves");
    cal.cameras
        .iter()
        .map(|r| {
            assert_eq!(r.status, CameraStatus::Ok, "{}: {:?}", r.name, r.notes);
            let t = truth.calibrated_camera(rig, &r.name).unwrap();
            let d = pose_change(&t.parent_from_cam, &r.parent_from_cam);
            let sd = r.pose_std().expect("a solved camera has a pose sigma");
            let s = [sd.translation_mm, sd.rotation_deg].concat();
            let fx = r.model.fx() - t.model.fx();
            let dr = t.parent_from_cam.rotation.inverse() * r.parent_from_cam.rotation;
            let mut z = [0.0; 7];
            for k in 0..6 {
                z[k] = d[k] / s[k];
            }
            z[6] = fx / r.lens_std("fx").expect("a solved lens has a sigma");
            CamError {
                trans_mm: (r.parent_from_cam.translation.vector
                    - t.parent_from_cam.translation.vector)
                    .norm()
                    * 1e3,
                rot_deg: dr.angle().to_degrees(),
                fx: fx.abs(),
                z,
                rejected: r.rejected,
                points: r.stats.points,
            }
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Prints and returns the fraction of |z| <= 2 and the RMS of z over every
/// (seed, camera, component), with the RMS per block and the rejections.
fn z_figures(label: &str, set: &[CamError]) -> (f64, f64) {
    let rms = |z: &[f64]| (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let block = |r: std::ops::Range<usize>| -> Vec<f64> {
        set.iter().flat_map(|e| e.z[r.clone()].to_vec()).collect()
    };
    let z = block(0..7);
    let within = z.iter().filter(|v| v.abs() <= 2.0).count();
    let rejected: usize = set.iter().map(|e| e.rejected).sum();
    let kept: usize = set.iter().map(|e| e.points).sum();
    eprintln!(
        "{label}: z RMS {:.2} (translation {:.2}, rotation {:.2}, fx {:.2}), within 2 sigma {within}/{} ({:.1} %); {rejected} of {} corners rejected",
        rms(&z),
        rms(&block(0..3)),
        rms(&block(3..6)),
        rms(&block(6..7)),
        z.len(),
        100.0 * within as f64 / z.len() as f64,
        rejected + kept
    );
    (within as f64 / z.len() as f64, rms(&z))
}

#[test]
fn weighted_rig_solve_beats_equal_weights_and_stays_honest() {
    let start = Instant::now();
    let rig = rig();
    let (mut eq, mut wt) = (Vec::new(), Vec::new());
    for seed in 0..SEEDS {
        let (truth, data) = session(&rig, 500 + seed);
        eq.extend(solve(&rig, &truth, &data, CornerWeights::Equal));
        wt.extend(solve(&rig, &truth, &data, CornerWeights::FromDetector));
    }
    let names = [
        "tool_from_cam translation (mm)",
        "rotation (deg)",
        "fx (px)",
    ];
    let pick = |e: &CamError, k: usize| [e.trans_mm, e.rot_deg, e.fx][k];
    for (k, name) in names.iter().enumerate() {
        let me = median(eq.iter().map(|e| pick(e, k)).collect());
        let mw = median(wt.iter().map(|e| pick(e, k)).collect());
        // Per (seed, camera): how often the weighted solve wins.
        let wins = eq
            .iter()
            .zip(&wt)
            .filter(|(e, w)| pick(w, k) < pick(e, k))
            .count();
        eprintln!(
            "{name}: median error equal {me:.4}, weighted {mw:.4}, ratio {:.2}; weighted better in {wins}/{}",
            mw / me,
            eq.len()
        );
        assert!(mw < 0.8 * me, "{name}: weighted {mw} vs equal {me}");
    }
    z_figures("equal", &eq);
    let (frac, rms) = z_figures("weighted", &wt);
    assert!(frac >= 0.9, "only {:.0} % within 2 sigma", 100.0 * frac);
    assert!(rms > 0.7 && rms < 1.4, "RMS z {rms}");
    eprintln!("{} seeds in {:.1} s", SEEDS, start.elapsed().as_secs_f64());
}
