//! `tagan calibrate --captures` on a capture set that names its rig and
//! carries joint angles: every camera through the kinematics (kinematic
//! bundle adjustment), with its JSON and text summaries.

use std::path::Path;

use anyhow::{Result, bail};
use serde_json::{Value, json};

use tagan::bundle::{Bundle, PoseStd, Verdict};
use tagan::calibrate::rig_solve::{RigCalibration, RigData, RigOptions, calibrate_rig};
use tagan::capture::CaptureSet;
use tagan::rig::Rig;

use super::CalibrateArgs;
use super::summary::{camera_json, pose_json};
use crate::cli::corners::Found;
use crate::cli::verdict_json;

/// Calibrates every camera through the kinematics; writes the bundle if
/// asked and prints the summary.
pub(super) fn calibrate_whole_rig(
    args: &CalibrateArgs,
    captures: &Path,
    rig: &Rig,
    set: &CaptureSet,
    found: &Found,
) -> Result<Verdict> {
    let mut data = RigData::from_capture(rig, set, &found.detections)?;
    if args.time_offsets && data.timing.is_none() {
        bail!(
            "--time-offsets: capture set {} has no image stamps (`time_s` per frame) for the rig's cameras",
            captures.display()
        );
    }
    if let Some(only) = &args.cameras {
        for (v, rc) in data.views.iter_mut().zip(&rig.cameras) {
            if !only.contains(&rc.name) {
                v.views.clear();
            }
        }
    }
    let mut opts = RigOptions {
        joint_offsets: args.joint_offsets,
        time_offsets: args.time_offsets,
        hand_eye: args.hand_eye.into(),
        ..RigOptions::default()
    };
    if let Some(m) = args.model {
        opts.camera.lens = m;
    }
    let t0 = std::time::Instant::now();
    let cal = calibrate_rig(rig, &data, &opts)?;
    let secs = t0.elapsed().as_secs_f64();
    let bundle = cal.to_bundle(
        rig,
        &captures.display().to_string(),
        "tagan calibrate (kinematic bundle adjustment)",
    );
    if let Some(out) = &args.out {
        bundle.write(out)?;
    }
    let verdict = bundle.verdict(args.max_rms);
    if args.json {
        let mut doc = whole_rig_json(rig, &cal, &bundle, secs, found);
        doc["verdict"] = verdict_json(&verdict);
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(verdict);
    }
    print_whole_rig(rig, &cal, &bundle, secs);
    if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    Ok(verdict)
}

/// The `--json` summary of a whole-rig calibration.
fn whole_rig_json(
    rig: &Rig,
    cal: &RigCalibration,
    bundle: &Bundle,
    secs: f64,
    found: &Found,
) -> Value {
    let cams: Vec<Value> = cal
        .cameras
        .iter()
        .map(|c| {
            let mut v = c
                .intrinsic
                .as_ref()
                .map(camera_json)
                .unwrap_or_else(|| json!({"name": c.name}));
            v["status"] = json!(c.status);
            v["rms_px"] = json!(c.stats.rms_px);
            v["fx"] = json!(c.model.fx());
            v["fy"] = json!(c.model.fy());
            v["cx"] = json!(c.model.cx());
            v["cy"] = json!(c.model.cy());
            v["distortion"] = json!(c.model.distortion());
            v["views_used"] = json!(c.stats.views);
            v["std"] = json!(c.std);
            v["T_parent_cam"] = pose_json(&c.parent_from_cam);
            v["notes"] = json!(c.notes);
            if let Some(dt) = c.time_offset_s {
                v["time_offset_ms"] = json!(dt * 1e3);
                v["time_offset_std_ms"] = json!(c.time_offset_std_s.map(|s| s * 1e3));
            }
            v
        })
        .collect();
    let pairs: Vec<Value> = bundle
        .stereo
        .iter()
        .map(|s| json!({"left": s.left, "right": s.right, "T_left_right": s.left_from_right, "baseline_m": s.baseline_m}))
        .collect();
    json!({
        "rig": rig.name,
        "rms_px": cal.rms_px,
        "iterations": cal.iterations,
        "rejected_corners": cal.rejected,
        "seconds": secs,
        "cameras": cams,
        "pairs": pairs,
        "joint_offsets": cal.joint_offsets,
        "images_without_board": found.failures.len(),
    })
}

/// The text summary of a whole-rig calibration.
fn print_whole_rig(rig: &Rig, cal: &RigCalibration, bundle: &Bundle, secs: f64) {
    println!(
        "calibrated rig {} in {secs:.2} s: {} iterations, RMS {:.3} px, {} corners rejected",
        rig.name, cal.iterations, cal.rms_px, cal.rejected
    );
    for c in &cal.cameras {
        let t = c.parent_from_cam.translation.vector * 1e3;
        let sd = PoseStd::from_map(&c.std).unwrap_or_default();
        println!(
            "  {:<13} {:<8} RMS {:.3} px ({} views)  f {:.1} c ({:.1}, {:.1})  T_parent_cam t ({:.1}, {:.1}, {:.1}) mm  std t {:.2} mm r {:.3} deg",
            c.name,
            c.status.to_string(),
            c.stats.rms_px,
            c.stats.views,
            c.model.fx(),
            c.model.cx(),
            c.model.cy(),
            t.x,
            t.y,
            t.z,
            sd.max_translation_mm(),
            sd.max_rotation_deg(),
        );
        if let Some(dt) = c.time_offset_s {
            match c.time_offset_std_s {
                Some(sd) => println!(
                    "      time offset {:+.3} ms (std {:.3} ms)",
                    dt * 1e3,
                    sd * 1e3
                ),
                None => println!("      time offset {:+.3} ms (held)", dt * 1e3),
            }
        }
        for n in &c.notes {
            println!("      note: {n}");
        }
    }
    for s in &bundle.stereo {
        println!(
            "  stereo {}+{}: baseline {:.2} mm",
            s.left,
            s.right,
            s.baseline_m * 1e3
        );
    }
}
