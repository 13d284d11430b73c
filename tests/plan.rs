//! Capture planning on the bundled `chiba-mvhand` rig: planned poses
//! against `tagan synth`'s random aimed poses of the same count (predicted
//! worst-camera `tool_from_cam` sigma), every planned pose within the
//! joint limits and clear of the board, the predicted sigmas against the
//! errors of solves of the planned session with fresh corner noise, and
//! bad input at the command line.

mod common;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use tagan::bundle::{Bundle, PoseStd};
use tagan::rig::Rig;
use tagan::synth::Instance;
use tagan::synth::capture_plan::{
    PlanOptions, clearance_violation, hand_session_rig, plan_poses, random_poses,
};
use tagan::synth::predict::{NOMINAL_CORNER_NOISE_PX, Prediction, predict, solve_session};

fn rig() -> Rig {
    tagan_runtime::testdata::rig("chiba-mvhand")
}

fn worst_mm(p: &Prediction) -> f64 {
    p.worst().map_or(f64::INFINITY, |c| c.translation_mm())
}

/// The worst translation sigma over the cameras both predictions solve.
fn worst_common_mm(a: &Prediction, b: &Prediction) -> (f64, f64) {
    let mut w = (0.0f64, 0.0f64);
    for (ca, cb) in a.cameras.iter().zip(&b.cameras) {
        if ca.pose.is_some() && cb.pose.is_some() {
            w = (w.0.max(ca.translation_mm()), w.1.max(cb.translation_mm()));
        }
    }
    w
}

#[test]
fn planned_poses_beat_random_ones_and_are_clear_of_the_board() {
    let start = Instant::now();
    let rig = rig();
    let hand = hand_session_rig(&rig).unwrap();
    let nominal = Instance::from_bundle(&hand, &Bundle::nominal(&hand)).unwrap();
    for frames in [20, 40] {
        let opts = PlanOptions {
            frames,
            seed: 1,
            ..PlanOptions::default()
        };
        let plan = plan_poses(&rig, &opts).unwrap();
        assert_eq!(plan.poses.len(), frames);
        for (k, p) in plan.poses.iter().enumerate() {
            rig.arm
                .check_joints(&p.q)
                .unwrap_or_else(|e| panic!("pose {k}: {e}"));
            assert_eq!(
                clearance_violation(&hand, &nominal, &p.q, opts.clearance_m),
                None,
                "pose {k}"
            );
        }
        let random = random_poses(&rig, &opts).unwrap();
        let rq: Vec<Vec<f64>> = random.iter().map(|p| p.q.clone()).collect();
        let rp = predict(&rig, &rq, NOMINAL_CORNER_NOISE_PX, opts.seed).unwrap();
        for (a, b) in plan.prediction.cameras.iter().zip(&rp.cameras) {
            eprintln!(
                "N={frames} {:<11} planned {:>2} views {:.3} mm {:.4} deg fx {:.3} | random {:>2} views {:.3} mm {:.4} deg",
                a.name,
                a.views,
                a.translation_mm(),
                a.rotation_deg(),
                a.lens["fx"],
                b.views,
                b.translation_mm(),
                b.rotation_deg()
            );
        }
        let (pw, rw) = (worst_mm(&plan.prediction), worst_mm(&rp));
        let (pc, rc) = worst_common_mm(&plan.prediction, &rp);
        eprintln!(
            "N={frames}: worst-camera translation sigma planned {pw:.3} mm, random {rw:.3} mm \
             (over cameras both solve: {pc:.3} vs {rc:.3}); weights {:?}",
            plan.weights
        );
        assert!(pw.is_finite(), "a planned camera is unsolved");
        assert!(pw <= rw, "planned {pw} mm vs random {rw} mm");
        assert!(
            pc <= rc,
            "over common cameras: planned {pc} mm vs random {rc} mm"
        );
    }
    eprintln!(
        "planned vs random in {:.1} s",
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn measured_errors_of_the_planned_session_agree_with_the_predicted_sigma() {
    let start = Instant::now();
    let rig = rig();
    let opts = PlanOptions::default();
    let plan = plan_poses(&rig, &opts).unwrap();
    let q: Vec<Vec<f64>> = plan.poses.iter().map(|p| p.q.clone()).collect();
    let (mut z_pose, mut z_fx) = (Vec::new(), Vec::new());
    for noise_seed in 100..106 {
        let s = solve_session(&rig, &q, NOMINAL_CORNER_NOISE_PX, opts.seed, noise_seed).unwrap();
        for (r, pred) in s.calibration.cameras.iter().zip(&plan.prediction.cameras) {
            assert_eq!(r.name, pred.name);
            let t = s.truth.calibrated_camera(&s.rig, &r.name).unwrap();
            let d = tagan::bundle::uncertainty::pose_change(&t.parent_from_cam, &r.parent_from_cam);
            let sd: &PoseStd = pred.pose.as_ref().expect("solved");
            let sig = [sd.translation_mm, sd.rotation_deg].concat();
            z_pose.extend((0..6).map(|k| d[k] / sig[k]));
            z_fx.push((r.model.fx() - t.model.fx()) / pred.lens["fx"]);
        }
    }
    let rms = |z: &[f64]| (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    let all: Vec<f64> = z_pose.iter().chain(&z_fx).copied().collect();
    eprintln!(
        "measured error / predicted sigma over 6 noise seeds x {} cameras: RMS {:.2} (pose {:.2}, fx {:.2}); {:.1} s",
        plan.prediction.cameras.len(),
        rms(&all),
        rms(&z_pose),
        rms(&z_fx),
        start.elapsed().as_secs_f64()
    );
    assert!((0.6..1.6).contains(&rms(&all)), "RMS z {}", rms(&all));
    assert!(
        (0.6..1.6).contains(&rms(&z_pose)),
        "pose RMS z {}",
        rms(&z_pose)
    );
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn tagan(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tagan"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_input_fails_clearly_and_writes_nothing() {
    let dir = scratch("plan_bad_input");
    let out = dir.join("poses.yaml");
    let o = out.to_str().unwrap();
    let (code, err) = tagan(&["plan", "--frames", "0", "--out", o]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--frames") && err.contains("at least 1"),
        "{err}"
    );
    let (code, err) = tagan(&["plan", "--rig", "no-such-rig", "--out", o]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("no-such-rig"), "{err}");
    assert!(!out.exists());
    // The parent of --out is a file.
    let file = dir.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let bad = file.join("poses.yaml");
    let (code, err) = tagan(&["plan", "--frames", "2", "--out", bad.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("poses.yaml"), "{err}");
    // A pose file with a joint out of its limits is refused by synth.
    let (code, err) = tagan(&["plan", "--frames", "8", "--out", o]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("j1:") && text.contains("predicted:"),
        "{text}"
    );
    let broken = dir.join("broken.yaml");
    std::fs::write(&broken, text.replacen("j4:", "j4: 9.0\n    j4_was:", 1)).unwrap();
    let synth_out = dir.join("set");
    let (code, err) = tagan(&[
        "synth",
        "--poses",
        broken.to_str().unwrap(),
        "--out",
        synth_out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("broken.yaml"), "{err}");
    assert!(!synth_out.exists());
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 3, "stray files: {names:?}");
}
