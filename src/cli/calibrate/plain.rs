//! `tagan calibrate` without the kinematics: each camera of a plain
//! capture set alone, then its stereo pairs, and `tagan calibrate camera`
//! on images from the command line.

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use tagan::board::BoardSpec;
use tagan::bundle::Verdict;
use tagan::calibrate::lens_select::{
    DEFAULT_FOLDS, LensChoice, WarpChoice, choose_board_warp, choose_lens,
};
use tagan::calibrate::{
    CalibOptions, CameraCalibration, CameraViews, StereoCalibration, ViewCorners, calibrate_camera,
    standalone_bundle, stereo_from_mono,
};
use tagan::camera::LensModel;
use tagan::capture::CaptureSet;

use super::summary::{camera_json, pair_json, print_camera, print_checks, run_checks};
use super::{BoardWarpArg, CalibrateArgs, CameraArgs, LensArg, parse_board};
use crate::cli::corners::{Found, report_failures};
use crate::cli::verdict_json;

/// A camera calibrated alone: its index in the set, its views, its fit.
type Solo = (usize, CameraViews, CameraCalibration);

/// The lens choice's table: each model's median and overall held-out RMS.
fn print_choice(c: &LensChoice) {
    println!(
        "lens model by held-out prediction ({} contiguous folds):",
        c.folds
    );
    println!(
        "  {:<16} {:>6} {:>14} {:>14}",
        "model", "params", "median px", "all held px"
    );
    for m in &c.candidates {
        let mark = if m.model == c.chosen_name {
            "  <- used"
        } else {
            ""
        };
        println!(
            "  {:<16} {:>6} {:>14.4} {:>14.4}{mark}",
            m.model, m.params, m.kfold.median_rms_px, m.kfold.rms_px
        );
    }
    println!("  {}", c.why);
}

/// What `--model auto` and `--board-warp auto` chose for one camera, with
/// their tables.
#[derive(Debug, Default)]
struct Choices {
    lens: Option<LensChoice>,
    warp: Option<WarpChoice>,
}

impl Choices {
    fn print(&self) {
        if let Some(c) = &self.lens {
            print_choice(c);
        }
        if let Some(w) = &self.warp {
            println!(
                "board bow by held-out prediction: flat median {:.4} px (all {:.4}), bow solved {:.4} px (all {:.4})\n  {}",
                w.flat.median_rms_px, w.flat.rms_px, w.warped.median_rms_px, w.warped.rms_px, w.why
            );
        }
    }

    fn add_json(&self, v: &mut Value) -> Result<()> {
        if let Some(c) = &self.lens {
            v["lens_choice"] = serde_json::to_value(c)?;
        }
        if let Some(w) = &self.warp {
            v["board_warp_choice"] = serde_json::to_value(w)?;
        }
        Ok(())
    }
}

/// The options one camera is fitted with: its lens model (`model`) and
/// whether the board's bow is solved (`warp`), each chosen by k-fold
/// held-out prediction where `auto`.
fn choose_for(
    board: &BoardSpec,
    cam: &CameraViews,
    base: &CalibOptions,
    model: LensArg,
    warp: BoardWarpArg,
    folds: usize,
) -> Result<(CalibOptions, Choices)> {
    let mut opts = base.clone();
    let mut choices = Choices::default();
    match model {
        LensArg::Named(m) => opts.lens = m,
        LensArg::Auto => {
            let c = choose_lens(board, cam, &opts, LensModel::ALL, folds)?;
            opts.lens = c.chosen;
            choices.lens = Some(c);
        }
    }
    match warp {
        BoardWarpArg::Auto => {
            let w = choose_board_warp(board, cam, &opts, folds);
            opts.board_warp = w.chosen;
            choices.warp = Some(w);
        }
        arg => opts.board_warp = arg == BoardWarpArg::On,
    }
    Ok((opts, choices))
}

/// Calibrates each chosen camera alone, then every pair that shares views.
pub(super) fn calibrate_plain(
    args: &CalibrateArgs,
    set: &CaptureSet,
    found: &Found,
) -> Result<Verdict> {
    let opts = CalibOptions {
        corner_weights: args.corner_weights.into(),
        ..CalibOptions::default()
    };
    let (cals, checks_of, choices) = calibrate_each(args, set, found, &opts)?;
    let pairs = stereo_pairs(set, &cals, &opts)?;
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
    let verdict = bundle.verdict(args.max_rms);
    if args.json {
        let doc = json!({
            "verdict": verdict_json(&verdict),
            "cameras": cams.iter().zip(&checks_of).zip(&choices).map(|((c, k), ch)| {
                let mut v = camera_json(c);
                v["checks"] = k.clone();
                ch.add_json(&mut v)?;
                Ok(v)
            }).collect::<Result<Vec<_>>>()?,
            "pairs": pairs.iter().map(pair_json).collect::<Vec<_>>(),
            "images_without_board": found.failures.len(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(verdict);
    }
    for ((c, k), ch) in cams.iter().zip(&checks_of).zip(&choices) {
        ch.print();
        print_camera(c);
        print_checks(k);
    }
    print_pairs(&pairs);
    if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    Ok(verdict)
}

/// Each chosen camera calibrated alone, with its views and its checks.
fn calibrate_each(
    args: &CalibrateArgs,
    set: &CaptureSet,
    found: &Found,
    base: &CalibOptions,
) -> Result<(Vec<Solo>, Vec<Value>, Vec<Choices>)> {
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
    let mut choices = Vec::new();
    let model = args.model.unwrap_or(LensArg::Auto);
    for &k in &chosen {
        let views = views_of(set, found, k);
        let board = &set.board_of(k).spec;
        let warp = args.board_warp.unwrap_or(BoardWarpArg::Auto);
        let (opts, choice) = choose_for(board, &views, base, model, warp, DEFAULT_FOLDS)
            .with_context(|| format!("choosing the lens model of camera {}", views.name))?;
        let opts = &opts;
        let mut cal = calibrate_camera(&set.board_of(k).spec, &views, opts).with_context(|| {
            format!(
                "calibrating camera {} of {}",
                views.name,
                set.path.display()
            )
        })?;
        checks_of.push(run_checks(
            &set.board_of(k).spec,
            &views,
            opts,
            &args.checks(),
        )?);
        cal.lens_choice = choice.lens.as_ref().map(LensChoice::record);
        cals.push((k, views, cal));
        choices.push(choice);
    }
    Ok((cals, checks_of, choices))
}

/// Stereo pairs: cameras that see the same board in the same frames.
fn stereo_pairs(
    set: &CaptureSet,
    cals: &[Solo],
    opts: &CalibOptions,
) -> Result<Vec<StereoCalibration>> {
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
            // The one board both saw: its bow solved when both cameras'
            // own fits chose to.
            let opts = CalibOptions {
                board_warp: ci.board_warp.is_some() && cj.board_warp.is_some(),
                ..opts.clone()
            };
            let s = stereo_from_mono(&set.board_of(*ki).spec, vi, vj, ci, cj, &opts, false)
                .with_context(|| format!("stereo calibration of {} and {}", vi.name, vj.name))?;
            pairs.push(s);
        }
    }
    Ok(pairs)
}

/// Prints each stereo pair's fit and baseline.
fn print_pairs(pairs: &[StereoCalibration]) {
    for s in pairs {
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

/// `tagan calibrate camera --board 9x6 --square 0.025 IMAGE...`.
pub(super) fn run_images(args: &CameraArgs) -> Result<Verdict> {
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
                    corners: det
                        .corners
                        .iter()
                        .map(tagan::detect::Corner::observation)
                        .collect(),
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
    let base = CalibOptions {
        corner_weights: args.corner_weights.into(),
        ..CalibOptions::default()
    };
    let (opts, choices) = choose_for(board, &cam, &base, args.model, args.board_warp, args.folds)?;
    let mut cal = calibrate_camera(board, &cam, &opts)?;
    cal.lens_choice = choices.lens.as_ref().map(LensChoice::record);
    let checks = run_checks(board, &cam, &opts, &args.checks())?;
    let bundle = standalone_bundle(
        "images",
        std::slice::from_ref(&cal),
        &[],
        "command-line images",
    );
    if let Some(out) = &args.out {
        bundle.write(out)?;
    }
    let verdict = bundle.verdict(args.max_rms);
    if args.json {
        let mut c = camera_json(&cal);
        c["checks"] = checks;
        choices.add_json(&mut c)?;
        let doc = json!({
            "verdict": verdict_json(&verdict),
            "cameras": [c],
            "pairs": [],
            "images_without_board": failures.len(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        choices.print();
        print_camera(&cal);
        print_checks(&checks);
    }
    Ok(verdict)
}
