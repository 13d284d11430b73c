//! `tagan calibrate --captures` on a capture set that names its rig and
//! carries joint angles: every camera through the kinematics (kinematic
//! bundle adjustment), with its JSON and text summaries.

use std::path::Path;

use anyhow::{Result, bail};
use serde_json::{Value, json};

use tagan::bundle::{Bundle, Uncertainty, Verdict};
use tagan::calibrate::model_select::{ModelSelection, SelectOptions, calibrate_rig_selecting};
use tagan::calibrate::rig_solve::{
    LensHold, RigBow, RigCalibration, RigCameraResult, RigData, RigLens, RigOptions,
};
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
        time_offsets: args.time_offsets,
        hand_eye: args.hand_eye.into(),
        hold: LensHold::none()
            .fix_lenses(&args.fix_lens)
            .fix_params(&args.fix),
        ..RigOptions::default()
    };
    opts.lens = match args.model {
        Some(super::LensArg::Named(m)) => RigLens::Named(m),
        Some(super::LensArg::Auto) => RigLens::Chosen(tagan::calibrate::lens_select::DEFAULT_FOLDS),
        None => RigLens::Rig,
    };
    opts.bow = match args.board_warp {
        Some(super::BoardWarpArg::On) => RigBow::Solved,
        Some(super::BoardWarpArg::Auto) | None => {
            RigBow::Chosen(tagan::calibrate::lens_select::DEFAULT_FOLDS)
        }
        Some(super::BoardWarpArg::Off) => RigBow::Flat,
    };
    opts.camera.corner_weights = args.corner_weights.into();
    let select = selection_options(args)?;
    let t0 = std::time::Instant::now();
    let (cal, selection) =
        calibrate_rig_selecting(rig, &data, &opts, &select, std::sync::Arc::new(|_| {}))?;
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
        doc["kinematic_model"] = serde_json::to_value(&selection)?;
        doc["verdict"] = verdict_json(&verdict);
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(verdict);
    }
    print_selection(&selection);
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
    let cams: Vec<Value> = cal.cameras.iter().map(rig_camera_json).collect();
    let pairs: Vec<Value> = bundle
        .stereo
        .iter()
        .map(|s| json!({"left": s.left, "right": s.right, "T_left_right": s.left_from_right, "baseline_m": s.baseline_m}))
        .collect();
    json!({
        "rig": rig.name,
        "rms_px": cal.rms_px,
        "iterations": cal.iterations,
        "seconds": secs,
        "cameras": cams,
        "pairs": pairs,
        "joint_offsets": cal.joint_offsets,
        "link_length_errors_m": cal.link_errors,
        "kinematics_notes": cal.notes,
        "images_without_board": found.failures.len(),
    })
}

/// One camera of the `--json` summary: the joint solve's figures at the
/// top level, the camera's own fit (free board pose per view, the first
/// stage) under `own_fit`.
fn rig_camera_json(c: &RigCameraResult) -> Value {
    json!({
        "name": c.name,
        "status": c.status,
        "lens": c.model.lens.name(),
        "rms_px": c.stats.rms_px,
        "fx": c.model.fx(), "fy": c.model.fy(), "cx": c.model.cx(), "cy": c.model.cy(),
        "distortion": c.model.distortion(),
        "views_used": c.stats.views,
        "per_view_rms_px": c.per_view.iter().map(|v| json!({"view": v.view, "rms_px": v.rms_px, "max_px": v.max_px, "corners": v.points})).collect::<Vec<_>>(),
        "rejected_corners": c.rejected,
        "uncertainty": c.uncertainty,
        "T_parent_cam": pose_json(&c.parent_from_cam),
        "notes": c.notes,
        "own_fit": c.intrinsic.as_ref().map(camera_json),
        "time_offset_ms": c.time_offset_s.map(|dt| dt * 1e3),
        "time_offset_std_ms": c.time_offset_std_s.map(|s| s * 1e3),
    })
}

/// The kinematic models to fit and the folds that score them, from the
/// arguments: a named model alone (scored only with `--cv-folds`), else
/// every model, chosen by held-out prediction.
fn selection_options(args: &CalibrateArgs) -> Result<SelectOptions> {
    let default = SelectOptions::default();
    let select = match args.named_kinematics() {
        Some(m) => SelectOptions {
            candidates: vec![m],
            folds: args.cv_folds.unwrap_or(0),
        },
        None => SelectOptions {
            folds: args.cv_folds.unwrap_or(default.folds),
            ..default
        },
    };
    if select.candidates.len() > 1 && select.folds < 2 {
        bail!(
            "--cv-folds {}: choosing the kinematic model needs at least 2 folds; or name one with --kinematics",
            select.folds
        );
    }
    Ok(select)
}

/// The kinematic-model table: every model's training and held-out RMS.
fn print_selection(s: &ModelSelection) {
    if s.folds == 0 {
        return;
    }
    println!(
        "kinematic model by prediction: each of {} folds of frames predicted by the model fitted to the others (RMS px)",
        s.folds
    );
    println!(
        "  {:<14} {:>8} {:>15} {:>9} {:>12} {:>19}   per camera (held-out median)",
        "model", "train", "held-out median", "max", "failed folds", "skipped cam/target"
    );
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    for m in &s.scores {
        let per: Vec<String> = m
            .per_camera
            .iter()
            .filter_map(|c| c.median_px.map(|x| format!("{} {x:.2}", c.camera)))
            .collect();
        let mark = if m.model == s.chosen { "<- used" } else { "" };
        println!(
            "  {:<14} {:>8} {:>15} {:>9} {:>12} {:>19}   {} {mark}",
            m.model.name(),
            f(m.train_rms_px),
            f(m.held_out_median_px),
            f(m.held_out_max_px),
            m.failed_folds.len(),
            format!("{}/{}", m.skipped_cameras, m.skipped_targets),
            per.join(", ")
        );
        if let Some(e) = &m.error {
            println!("      failed: {e}");
        }
        for e in m.failed_folds.iter().take(3) {
            println!("      a fold failed: {e}");
        }
    }
}

/// The text summary of a whole-rig calibration.
fn print_whole_rig(rig: &Rig, cal: &RigCalibration, bundle: &Bundle, secs: f64) {
    println!(
        "calibrated rig {} in {secs:.2} s: {} iterations, RMS {:.3} px, {} corners rejected",
        rig.name, cal.iterations, cal.rms_px, cal.rejected
    );
    let names = rig.arm.joint_names();
    if let Some(o) = &cal.joint_offsets {
        let v: Vec<String> = names
            .iter()
            .zip(o)
            .map(|(n, x)| format!("{n} {:+.2}", x * 1e3))
            .collect();
        println!("  joint zero offsets (mrad): {}", v.join(", "));
    }
    if let Some(l) = &cal.link_errors {
        let v: Vec<String> = names
            .iter()
            .zip(l)
            .filter(|(_, x)| **x != 0.0)
            .map(|(n, x)| format!("{n} {:+.2}", x * 1e3))
            .collect();
        println!(
            "  link-length errors before each joint (mm): {}",
            v.join(", ")
        );
    }
    for n in &cal.notes {
        println!("  note: {n}");
    }
    for c in &cal.cameras {
        let t = c.parent_from_cam.translation.vector * 1e3;
        let sd = c
            .uncertainty
            .as_ref()
            .and_then(Uncertainty::pose_std)
            .unwrap_or_default();
        // No views, no residual: "-", not an RMS of nothing (it read -0.000).
        let rms = if c.stats.views == 0 {
            "-".to_string()
        } else {
            format!("{:.3} px", c.stats.rms_px)
        };
        println!(
            "  {:<13} {:<8} RMS {rms} ({} views)  f {:.1} c ({:.1}, {:.1})  T_parent_cam t ({:.1}, {:.1}, {:.1}) mm  std t {:.2} mm r {:.3} deg",
            c.name,
            c.status.to_string(),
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
