//! `tagan calibrate`: intrinsics and stereo of a plain capture set, or the
//! whole rig (kinematic bundle adjustment) when the set names a rig and
//! its frames carry joint angles.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use tagan::board::BoardSpec;
use tagan::bundle::Bundle;
use tagan::calibrate::rig_solve::{RigData, RigOptions, calibrate_rig};
use tagan::calibrate::{
    CalibOptions, CameraCalibration, CameraViews, StereoCalibration, ViewCorners, calibrate_camera,
    rodrigues, standalone_bundle, stereo_from_mono,
};
use tagan::camera::LensModel;
use tagan::capture::CaptureSet;
use tagan::rig::Rig;

use super::corners::{Found, detect_set, report_failures, true_set};
use super::values::{HandEyeArg, LensArg};

/// Parses `COLSxROWS`.
pub fn parse_board(s: &str, square: f64) -> Result<BoardSpec> {
    let (c, r) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--board {s}: expected COLSxROWS inner corners, e.g. 9x6"))?;
    let cols: usize = c
        .trim()
        .parse()
        .with_context(|| format!("--board {s}: columns"))?;
    let rows: usize = r
        .trim()
        .parse()
        .with_context(|| format!("--board {s}: rows"))?;
    let b = BoardSpec::Checkerboard {
        cols,
        rows,
        square_m: square,
    };
    b.validate()
        .with_context(|| format!("--board {s} --square {square}"))?;
    Ok(b)
}

/// Arguments of `tagan calibrate`.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub images: Option<CalibrateImages>,
    /// The capture set.
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// Write the bundle here (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Lens model: brown5 or kannala-brandt (default: the rig's per camera, else brown5).
    #[arg(long)]
    pub model: Option<LensArg>,
    /// Only these cameras (comma separated).
    #[arg(long, value_delimiter = ',')]
    pub cameras: Option<Vec<String>>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Solve joint encoder zero offsets (rig calibration).
    #[arg(long)]
    pub joint_offsets: bool,
    /// Hand-eye start: park, tsai, daniilidis, or nominal (the rig's CAD mounting).
    #[arg(long, default_value = "park")]
    pub hand_eye: HandEyeArg,
    /// Diagnostic: the true corners of this synthetic truth instead of detection.
    #[arg(long)]
    pub true_corners: Option<PathBuf>,
    /// Noise added to --true-corners, px.
    #[arg(long, default_value_t = 0.1)]
    pub corner_noise: f64,
    /// Also calibrate without every K-th view and report the residuals on those (plain sets).
    #[arg(long, default_value_t = 0)]
    pub holdout: usize,
    /// Also calibrate two halves apart and compare their projections (plain sets).
    #[arg(long)]
    pub cross_validate: bool,
}

/// The subcommands of `tagan calibrate`.
#[derive(clap::Subcommand)]
pub enum CalibrateImages {
    /// One camera from a folder of plain images.
    Camera(CameraArgs),
}

/// Arguments of `tagan calibrate camera`.
#[derive(clap::Args)]
pub struct CameraArgs {
    /// Checkerboard inner corners, COLSxROWS.
    #[arg(long)]
    pub board: String,
    /// Square side, metres.
    #[arg(long)]
    pub square: f64,
    /// Lens model: brown5 or kannala-brandt.
    #[arg(long, default_value = "brown5")]
    pub model: LensArg,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Write a bundle here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also calibrate without every K-th view and report the residuals on those.
    #[arg(long, default_value_t = 0)]
    pub holdout: usize,
    /// Also calibrate two halves apart and compare their projections.
    #[arg(long)]
    pub cross_validate: bool,
    /// Images.
    pub images: Vec<PathBuf>,
}

/// Runs `tagan calibrate camera ...` or `tagan calibrate --captures ...`.
pub fn run(args: &CalibrateArgs) -> Result<()> {
    match &args.images {
        Some(CalibrateImages::Camera(c)) => run_images(c),
        None => {
            let Some(captures) = &args.captures else {
                bail!("give --captures MANIFEST, or `calibrate camera ... IMAGE...`");
            };
            run_captures(args, captures)
        }
    }
}

fn pose_json(p: &tagan::geometry::Iso3) -> Value {
    let t = p.translation.vector;
    json!({"rotation_rodrigues": rodrigues(p), "translation_m": [t.x, t.y, t.z]})
}

fn camera_json(c: &CameraCalibration) -> Value {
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
    })
}

fn pair_json(s: &StereoCalibration) -> Value {
    json!({
        "left": s.left.name, "right": s.right.name,
        "rms_px": s.rms_px,
        "T_left_right": pose_json(&s.left_from_right),
        "baseline_m": s.baseline_m(),
        "pose_std": s.pose_std,
        "common_frames": s.common_frames,
    })
}

/// Runs `tagan calibrate --captures ...`.
fn run_captures(args: &CalibrateArgs, captures: &Path) -> Result<()> {
    let set = CaptureSet::load(captures)?;
    let rig = match &set.rig {
        Some(dir) => Some(Rig::load(dir).with_context(|| {
            format!(
                "loading the rig the capture set {} names",
                captures.display()
            )
        })?),
        None => None,
    };
    let found = match (&args.true_corners, &rig) {
        (Some(t), Some(r)) => true_set(r, &set, &Bundle::load(t, r)?, args.corner_noise)?,
        (Some(_), None) => bail!("--true-corners needs a capture set that names its rig"),
        (None, _) => detect_set(&set)?,
    };
    report_failures(&found);
    let has_joints = set.frames.iter().any(|f| f.joints_for_solving().is_some());
    match rig {
        Some(rig) if has_joints => calibrate_whole_rig(args, captures, &rig, &set, &found),
        _ => calibrate_plain(args, &set, &found),
    }
}

fn calibrate_whole_rig(
    args: &CalibrateArgs,
    captures: &Path,
    rig: &Rig,
    set: &CaptureSet,
    found: &Found,
) -> Result<()> {
    let mut data = RigData::from_capture(rig, set, &found.detections)?;
    if let Some(only) = &args.cameras {
        for (v, rc) in data.views.iter_mut().zip(&rig.cameras) {
            if !only.contains(&rc.name) {
                v.views.clear();
            }
        }
    }
    let mut opts = RigOptions {
        joint_offsets: args.joint_offsets,
        hand_eye: args.hand_eye.into(),
        ..RigOptions::default()
    };
    if let Some(m) = args.model {
        opts.camera.lens = m.into();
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
    if args.json {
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
                v
            })
            .collect();
        let pairs: Vec<Value> = bundle
            .stereo
            .iter()
            .map(|s| json!({"left": s.left, "right": s.right, "T_left_right": s.left_from_right, "baseline_m": s.baseline_m}))
            .collect();
        let doc = json!({
            "rig": rig.name,
            "rms_px": cal.rms_px,
            "iterations": cal.iterations,
            "rejected_corners": cal.rejected,
            "seconds": secs,
            "cameras": cams,
            "pairs": pairs,
            "joint_offsets": cal.joint_offsets,
            "images_without_board": found.failures.len(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "calibrated rig {} in {secs:.2} s: {} iterations, RMS {:.3} px, {} corners rejected",
        rig.name, cal.iterations, cal.rms_px, cal.rejected
    );
    for c in &cal.cameras {
        let t = c.parent_from_cam.translation.vector * 1e3;
        println!(
            "  {:<13} {:?} RMS {:.3} px ({} views)  f {:.1} c ({:.1}, {:.1})  T_parent_cam t ({:.1}, {:.1}, {:.1}) mm  std t {:.2} mm r {:.3} deg",
            c.name,
            c.status,
            c.stats.rms_px,
            c.stats.views,
            c.model.fx(),
            c.model.cx(),
            c.model.cy(),
            t.x,
            t.y,
            t.z,
            ["trans_x_mm", "trans_y_mm", "trans_z_mm"]
                .iter()
                .filter_map(|k| c.std.get(*k))
                .fold(0.0_f64, |a, b| a.max(*b)),
            ["rot_x_deg", "rot_y_deg", "rot_z_deg"]
                .iter()
                .filter_map(|k| c.std.get(*k))
                .fold(0.0_f64, |a, b| a.max(*b)),
        );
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
    if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn views_of(set: &CaptureSet, found: &Found, k: usize) -> CameraViews {
    CameraViews {
        name: set.cameras[k].name.clone(),
        views: found
            .detections
            .iter()
            .filter(|((_, c), _)| *c == k)
            .map(|(_, v)| v.clone())
            .collect(),
    }
}

fn calibrate_plain(args: &CalibrateArgs, set: &CaptureSet, found: &Found) -> Result<()> {
    let lens = args.model.map_or(LensModel::BrownConrady, LensModel::from);
    let opts = CalibOptions {
        lens,
        ..CalibOptions::default()
    };
    let chosen: Vec<usize> = (0..set.cameras.len())
        .filter(|k| {
            args.cameras
                .as_ref()
                .is_none_or(|o| o.contains(&set.cameras[*k].name))
        })
        .collect();
    if chosen.is_empty() {
        bail!(
            "none of the cameras {:?} is in the capture set",
            args.cameras
        );
    }
    let mut cals = Vec::new();
    let mut checks_of: Vec<Value> = Vec::new();
    for &k in &chosen {
        let views = views_of(set, found, k);
        let cal = calibrate_camera(&set.board_of(k).spec, &views, &opts).with_context(|| {
            format!(
                "calibrating camera {} of {}",
                views.name,
                set.path.display()
            )
        })?;
        checks_of.push(run_checks(
            &set.board_of(k).spec,
            &views,
            &opts,
            &Checks {
                holdout: args.holdout,
                cross_validate: args.cross_validate,
            },
        )?);
        cals.push((k, views, cal));
    }
    // Pairs: cameras that see the same board in the same frames.
    let mut pairs = Vec::new();
    for i in 0..cals.len() {
        for j in i + 1..cals.len() {
            let (ki, vi, ci) = &cals[i];
            let (kj, vj, cj) = &cals[j];
            if set.board_of(*ki).spec != set.board_of(*kj).spec {
                continue;
            }
            let shared = vi
                .views
                .iter()
                .any(|a| vj.views.iter().any(|b| b.frame == a.frame));
            if !shared {
                continue;
            }
            let s = stereo_from_mono(&set.board_of(*ki).spec, vi, vj, ci, cj, &opts, false)
                .with_context(|| format!("stereo calibration of {} and {}", vi.name, vj.name))?;
            pairs.push(s);
        }
    }
    let cams: Vec<CameraCalibration> = cals.iter().map(|(_, _, c)| c.clone()).collect();
    let name = set
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let bundle = standalone_bundle(&name, &cams, &pairs, &set.path.display().to_string());
    if let Some(out) = &args.out {
        bundle.write(out)?;
    }
    if args.json {
        let doc = json!({
            "cameras": cams.iter().zip(&checks_of).map(|(c, k)| {
                let mut v = camera_json(c);
                v["checks"] = k.clone();
                v
            }).collect::<Vec<_>>(),
            "pairs": pairs.iter().map(pair_json).collect::<Vec<_>>(),
            "images_without_board": found.failures.len(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    for (c, k) in cams.iter().zip(&checks_of) {
        print_camera(c);
        print_checks(k);
    }
    for s in &pairs {
        let t = s.left_from_right.translation.vector * 1e3;
        println!(
            "pair {}+{}: RMS {:.4} px over {} common frames, T_left_right t ({:.2}, {:.2}, {:.2}) mm, baseline {:.3} mm",
            s.left.name,
            s.right.name,
            s.rms_px,
            s.common_frames,
            t.x,
            t.y,
            t.z,
            s.baseline_m() * 1e3
        );
    }
    if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn print_camera(c: &CameraCalibration) {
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
    for w in &c.warnings {
        println!("  warning: {w}");
    }
    for sk in &c.skipped {
        println!("  skipped: {sk}");
    }
}

/// `tagan calibrate camera --board 9x6 --square 0.025 IMAGE...`.
fn run_images(args: &CameraArgs) -> Result<()> {
    let board = &parse_board(&args.board, args.square)?;
    let images = &args.images;
    if images.is_empty() {
        bail!("no images given");
    }
    let results = tagan::detect::detect_files(
        images,
        board,
        None,
        &tagan::detect::DetectOptions::default(),
    );
    let mut views = Vec::new();
    let mut failures = Vec::new();
    for (k, r) in results.into_iter().enumerate() {
        match r.result {
            Ok(det) => {
                let (w, h) = image::image_dimensions(&r.path)
                    .with_context(|| format!("reading the size of {}", r.path.display()))?;
                views.push(ViewCorners {
                    frame: k,
                    label: r.path.display().to_string(),
                    image_size: (w, h),
                    corners: det.corners.iter().map(|c| (c.id, c.px, 1.0)).collect(),
                });
            }
            Err(e) => failures.push((r.path.clone(), e.to_string())),
        }
    }
    report_failures(&Found {
        detections: Default::default(),
        failures: failures.clone(),
    });
    let cam = CameraViews {
        name: "camera".into(),
        views,
    };
    let opts = CalibOptions {
        lens: args.model.into(),
        ..CalibOptions::default()
    };
    let cal = calibrate_camera(board, &cam, &opts)?;
    let check = Checks {
        holdout: args.holdout,
        cross_validate: args.cross_validate,
    };
    let checks = run_checks(board, &cam, &opts, &check)?;
    if let Some(out) = &args.out {
        standalone_bundle(
            "images",
            std::slice::from_ref(&cal),
            &[],
            "command-line images",
        )
        .write(out)?;
    }
    if args.json {
        let mut c = camera_json(&cal);
        c["checks"] = checks;
        let doc = json!({"cameras": [c], "pairs": [], "images_without_board": failures.len()});
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_camera(&cal);
        print_checks(&checks);
    }
    Ok(())
}

/// Held-out and cross-validation checks to run after a calibration.
#[derive(Debug, Clone, Copy, Default)]
pub struct Checks {
    /// Hold out every k-th view (0: off).
    pub holdout: usize,
    /// Calibrate two halves apart and compare.
    pub cross_validate: bool,
}

fn run_checks(
    board: &BoardSpec,
    cam: &CameraViews,
    opts: &CalibOptions,
    check: &Checks,
) -> Result<Value> {
    let mut out = json!({});
    if check.holdout > 0 {
        let h = tagan::calibrate::held_out(board, cam, opts, check.holdout)
            .with_context(|| format!("held-out check of {}", cam.name))?;
        out["held_out"] = serde_json::to_value(&h)?;
    }
    if check.cross_validate {
        let c = tagan::calibrate::cross_validate(board, cam, opts)
            .with_context(|| format!("cross-validation of {}", cam.name))?;
        out["cross_validation"] = serde_json::to_value(&c)?;
    }
    Ok(out)
}

fn print_checks(v: &Value) {
    let f = |x: &Value| x.as_f64().unwrap_or(f64::NAN);
    if let Some(h) = v.get("held_out") {
        println!(
            "  held out: trained on {} views ({:.4} px); {} views held out: {:.4} px",
            h["train_views"],
            f(&h["train_rms_px"]),
            h["test_views"],
            f(&h["test_rms_px"])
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
