//! What `tagan calibrate` reports per camera and pair: the JSON records,
//! the text lines, and the held-out and cross-validation checks.

use anyhow::{Context, Result};
use serde_json::{Value, json};

use tagan::board::BoardSpec;
use tagan::calibrate::{
    CalibOptions, CameraCalibration, CameraViews, StereoCalibration, rodrigues,
};

pub(super) fn pose_json(p: &tagan::geometry::Iso3) -> Value {
    let t = p.translation.vector;
    json!({"rotation_rodrigues": rodrigues(p), "translation_m": [t.x, t.y, t.z]})
}

pub(super) fn camera_json(c: &CameraCalibration) -> Value {
    json!({
        "name": c.name,
        "lens": c.model.lens.name(),
        "rms_px": c.stats.rms_px,
        "fx": c.model.fx(), "fy": c.model.fy(), "cx": c.model.cx(), "cy": c.model.cy(),
        "distortion": c.model.distortion(),
        "views_used": c.stats.views,
        "per_view_rms_px": c.per_view.iter().map(|v| json!({"view": v.view, "rms_px": v.rms_px})).collect::<Vec<_>>(),
        "std": c.std,
        "rejected_corners": c.rejected.len(),
        "rejected": c.rejected,
        "skipped_views": c.skipped,
        "warnings": c.warnings,
        "board_warp": c.board_warp,
    })
}

pub(super) fn pair_json(s: &StereoCalibration) -> Value {
    json!({
        "left": s.left.name, "right": s.right.name,
        "rms_px": s.rms_px,
        "T_left_right": pose_json(&s.left_from_right),
        "baseline_m": s.baseline_m(),
        "right_uncertainty": s.right_uncertainty,
        "common_frames": s.common_frames,
    })
}

pub(super) fn print_camera(c: &CameraCalibration) {
    println!(
        "camera {} ({}): RMS {:.4} px over {} views, {} corners rejected",
        c.name,
        c.model.lens.name(),
        c.stats.rms_px,
        c.stats.views,
        c.rejected.len()
    );
    let s = |k: &str| c.std.get(k).copied().unwrap_or(f64::NAN);
    println!(
        "  fx {:.3} +- {:.3}  fy {:.3} +- {:.3}  cx {:.3} +- {:.3}  cy {:.3} +- {:.3}",
        c.model.fx(),
        s("fx"),
        c.model.fy(),
        s("fy"),
        c.model.cx(),
        s("cx"),
        c.model.cy(),
        s("cy")
    );
    println!("  distortion {:?}", c.model.distortion());
    if let Some(w) = &c.board_warp {
        println!(
            "  board bow: sag {:.4} +- {:.4} mm along x, {:.4} +- {:.4} mm along y (board units x 1e3)",
            w.sag_m[0] * 1e3,
            w.std_m[0] * 1e3,
            w.sag_m[1] * 1e3,
            w.std_m[1] * 1e3
        );
    }
    for w in &c.warnings {
        println!("  warning: {w}");
    }
    for sk in &c.skipped {
        println!("  skipped: {sk}");
    }
}

/// Held-out and cross-validation checks to run after a calibration.
#[derive(Debug, Clone, Copy, Default)]
pub struct Checks {
    /// Hold out every k-th view (0: off).
    pub holdout: usize,
    /// Calibrate two halves apart and compare.
    pub cross_validate: bool,
}

pub(super) fn run_checks(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
    check: &Checks,
) -> Result<Value> {
    let mut out = json!({});
    if check.holdout > 0 {
        let h = tagan::calibrate::lens_select::kfold_held_out(board, cam, opts, check.holdout);
        out["held_out"] = serde_json::to_value(&h)?;
    }
    if check.cross_validate {
        let c = tagan::calibrate::cross_validate(board, cam, opts)
            .with_context(|| format!("cross-validation of {}", cam.name))?;
        out["cross_validation"] = serde_json::to_value(&c)?;
    }
    Ok(out)
}

pub(super) fn print_checks(v: &Value) {
    let f = |x: &Value| x.as_f64().unwrap_or(f64::NAN);
    if let Some(h) = v.get("held_out") {
        let folds = h["folds"].as_array().map_or(0, Vec::len);
        let failed = h["folds"]
            .as_array()
            .map_or(0, |f| f.iter().filter(|x| !x["error"].is_null()).count());
        println!(
            "  held out ({folds} contiguous folds, each fitted on the others, the held-out views' poses solved with the lens held): median {:.4} px, all held-out corners {:.4} px{}",
            f(&h["median_rms_px"]),
            f(&h["rms_px"]),
            if failed > 0 {
                format!("; {failed} folds did not fit")
            } else {
                String::new()
            }
        );
    }
    if let Some(c) = v.get("cross_validation") {
        let d = &c["difference"];
        println!(
            "  cross-validation (two halves): projection difference median {:.3} px, p95 {:.3} px; their uncertainty predicts median {:.3} px, p95 {:.3} px",
            f(&d["median_px"]),
            f(&d["p95_px"]),
            f(&d["predicted_median_px"]),
            f(&d["predicted_p95_px"])
        );
    }
}
