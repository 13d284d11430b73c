//! `tagan demo`: synth -> detect -> calibrate -> validate -> export ->
//! catch, end to end on a rig, with every camera's error against the
//! synthetic truth.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use tagan::bundle::{Bundle, CameraStatus, Uncertainty, Verdict};
use tagan::calibrate::model_select::{SelectOptions, calibrate_rig_selecting};
use tagan::calibrate::rig_solve::{RigBow, RigCalibration, RigData, RigOptions};
use tagan::capture::CaptureSet;
use tagan::controller::ControllerFile;
use tagan::geometry::pose_distance;
use tagan::rig::Rig;
use tagan::sim::SimOptions;
use tagan::sim::study::{STORY_NAMES, run_rows, story_rows};
use tagan::synth::{SynthOptions, SynthSummary, synthesize};

use super::corners::{Found, detect_set, report_failures};
use super::values::{count, positive_px};

/// Arguments of `tagan demo`.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name (chiba-mvhand, franka-panda).
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "target/tagan-demo")]
    pub out: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames (arm poses).
    #[arg(long, default_value_t = 40, value_parser = count)]
    pub frames: usize,
    /// Simulated throws per condition.
    #[arg(long, default_value_t = 200, value_parser = count)]
    pub trials: usize,
    /// Exit with code 3 (not usable) when a camera's held-out RMS is above
    /// this many pixels; an unsolved camera always does.
    #[arg(long, value_parser = positive_px)]
    pub max_rms: Option<f64>,
    /// The controller's settings file (controller.yaml) for the catch step
    /// (default: the rig folder's controller.yaml, if it has one; else the
    /// paper preset).
    #[arg(long)]
    pub controller: Option<PathBuf>,
}

/// Runs the demo into `--out`; the verdict is the held-out validation's.
pub fn run(args: &DemoArgs) -> Result<Verdict> {
    let out = &args.out;
    let t_all = std::time::Instant::now();
    let rig = Rig::load(&args.rig)?;
    println!(
        "tagan demo on rig `{}`: {} cameras, {}-DOF arm, output in {}",
        rig.name,
        rig.cameras.len(),
        rig.arm.dof(),
        out.display()
    );
    // The controller's settings are checked before the long steps.
    let settings = super::config::settings_for(args.controller.as_deref(), &rig, None)?;
    if let Some((_, note)) = &settings {
        println!("{note}");
    }
    let s = synth_step(&rig, args)?;
    let truth = Bundle::load(&s.truth_path, &rig)?;
    // 2. Detect.
    let set = CaptureSet::load(&s.manifest_path)?;
    let t0 = std::time::Instant::now();
    let found = detect_set(&set)?;
    println!(
        "2 detect:    boards in {}/{} images in {:.2} s",
        found.detections.len(),
        found.detections.len() + found.failures.len(),
        t0.elapsed().as_secs_f64()
    );
    report_failures(&found);
    let cal = calibrate_step(&rig, &set, &found, &truth)?;
    let bundle = export_step(&rig, &cal, &s, out)?;
    let verdict = validate_step(&rig, &truth, &s, &bundle, args)?;
    catch_step(&rig, &truth, &bundle, settings.as_ref().map(|s| &s.0), args)?;
    println!("done in {:.1} s", t_all.elapsed().as_secs_f64());
    Ok(verdict)
}

/// 1. Synthesises the training set into `out/train`.
fn synth_step(rig: &Rig, args: &DemoArgs) -> Result<SynthSummary> {
    let train_dir = args.out.join("train");
    let s = synthesize(
        rig,
        None,
        &train_dir,
        &SynthOptions {
            seed: args.seed,
            frames: args.frames,
            ..SynthOptions::default()
        },
    )
    .with_context(|| format!("synthesising a capture set of rig `{}`", rig.name))?;
    let images: usize = s.images_per_camera.iter().map(|(_, n)| n).sum();
    println!(
        "1 synth:     {} frames, {images} images rendered in {:.1} s (truth: {})",
        s.frames,
        s.seconds,
        s.truth_path.display()
    );
    Ok(s)
}

/// 3. Calibrates the whole rig and prints every camera's error against the truth.
fn calibrate_step(
    rig: &Rig,
    set: &CaptureSet,
    found: &Found,
    truth: &Bundle,
) -> Result<RigCalibration> {
    let t0 = std::time::Instant::now();
    let data = RigData::from_capture(rig, set, &found.detections)?;
    let (cal, sel) = calibrate_rig_selecting(
        rig,
        &data,
        // The targets' bow where held-out prediction says it helps, as
        // `tagan calibrate` does by default.
        &RigOptions {
            bow: RigBow::Chosen(tagan::calibrate::lens_select::DEFAULT_FOLDS),
            ..RigOptions::default()
        },
        &SelectOptions::default(),
        std::sync::Arc::new(|_| {}),
    )?;
    println!(
        "3 calibrate: kinematic bundle adjustment of every camera in {:.2} s, {} iterations, RMS {:.3} px",
        t0.elapsed().as_secs_f64(),
        cal.iterations,
        cal.rms_px
    );
    let held: Vec<String> = sel
        .scores
        .iter()
        .map(|s| {
            let m = s
                .held_out_median_px
                .map_or("-".into(), |x| format!("{x:.3}"));
            format!(
                "{} {m} px ({} failed folds, {}/{} camera/target skips)",
                s.model,
                s.failed_folds.len(),
                s.skipped_cameras,
                s.skipped_targets
            )
        })
        .collect();
    println!(
        "  kinematic model `{}`, chosen by held-out prediction over {} folds of frames (median: {})",
        sel.chosen,
        sel.folds,
        held.join(", ")
    );
    println!(
        "  camera        status    views  RMS px   pose error vs truth      (1 sigma)         focal error   (CAD was)"
    );
    for (r, rc) in cal.cameras.iter().zip(&rig.cameras) {
        let t = truth.calibrated_camera(rig, &rc.name)?;
        let (deg, m) = pose_distance(&t.parent_from_cam, &r.parent_from_cam);
        let (cad_deg, cad_m) = pose_distance(&t.parent_from_cam, &rc.parent_from_cam);
        let sd = r
            .uncertainty
            .as_ref()
            .and_then(Uncertainty::pose_std)
            .unwrap_or_default();
        println!(
            "  {:<13} {:<8} {:>5}  {:>6.3}   {:>6.3} deg {:>6.3} mm   ({:.3} deg {:.3} mm)   {:>+6.2} px    ({:.2} deg {:.2} mm)",
            rc.name,
            r.status.to_string(),
            r.stats.views,
            r.stats.rms_px,
            deg,
            m * 1e3,
            sd.rotation_norm_deg(),
            sd.translation_norm_mm(),
            r.model.fx() - t.model.fx(),
            cad_deg,
            cad_m * 1e3
        );
    }
    Ok(cal)
}

/// 4. Exports the bundle to `out/RIG.yaml` and checks it reloads.
fn export_step(rig: &Rig, cal: &RigCalibration, s: &SynthSummary, out: &Path) -> Result<Bundle> {
    let bundle = cal.to_bundle(
        rig,
        &s.manifest_path.display().to_string(),
        "tagan demo (synthetic capture, kinematic bundle adjustment)",
    );
    let bundle_path = out.join(format!("{}.yaml", rig.name));
    bundle.write(&bundle_path)?;
    Bundle::load(&bundle_path, rig).context("re-reading the exported bundle")?;
    println!(
        "4 export:    {} (validated on reload)",
        bundle_path.display()
    );
    Ok(bundle)
}

/// 5. Validates on held-out frames of the same instance, against the CAD values too.
fn validate_step(
    rig: &Rig,
    truth: &Bundle,
    s: &SynthSummary,
    bundle: &Bundle,
    args: &DemoArgs,
) -> Result<Verdict> {
    let test_dir = args.out.join("heldout");
    let h = synthesize(
        rig,
        Some((truth, &s.truth_path)),
        &test_dir,
        &SynthOptions {
            seed: args.seed.wrapping_add(1000),
            frames: (args.frames / 2).max(8),
            ..SynthOptions::default()
        },
    )?;
    let test_set = CaptureSet::load(&h.manifest_path)?;
    let test_found = detect_set(&test_set)?;
    let rep = tagan::validation::validate(rig, bundle, &test_set, &test_found.detections)?;
    let nominal_rep = tagan::validation::validate(
        rig,
        &Bundle::nominal(rig),
        &test_set,
        &test_found.detections,
    )?;
    let maps = tagan::projection_uncertainty::bundle_maps(bundle, rig)?;
    let page = tagan::report::write_report(
        &args.out.join("report"),
        &tagan::report::ReportInput {
            title: "tagan demo: held-out validation",
            rig,
            bundle,
            validation: &rep,
            maps: &maps,
        },
    )?;
    println!(
        "5 validate:  held-out set of {} frames; report {}",
        h.frames,
        page.display()
    );
    for (c, n) in rep.cameras.iter().zip(&nominal_rep.cameras) {
        let cl = c
            .closed_loop
            .map(|d| format!(", closed loop {:.2} mm median", d.median_mm))
            .unwrap_or_default();
        let unsolved = if c.status == CameraStatus::Unsolved {
            " UNSOLVED (nominal values kept)"
        } else {
            ""
        };
        println!(
            "  {:<13}{unsolved} RMS {:.3} px, max {:.3} px over {} corners (CAD values: {:.2} px){cl}",
            c.name, c.stats.rms_px, c.stats.max_px, c.stats.points, n.stats.rms_px
        );
    }
    for (pair, d) in &rep.stereo_closed_loop {
        println!(
            "  stereo {pair}: triangulated corners vs kinematics {:.2} mm median, {:.2} mm p95",
            d.median_mm, d.p95_mm
        );
    }
    Ok(rep.verdict(bundle, args.max_rms))
}

/// Step 6: the study's four story rows ([`story_rows`]), the same throws
/// with everything calibrated, the hand cameras at CAD, no servo, and
/// everything CAD.
fn catch_step(
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    settings: Option<&ControllerFile>,
    args: &DemoArgs,
) -> Result<()> {
    let (seed, trials) = (args.seed, args.trials);
    let mut opts = SimOptions {
        trials,
        seed,
        ..SimOptions::default()
    };
    if let Some(file) = settings {
        file.check(rig, Some(bundle))?;
        opts.controller = file.config.clone();
    }
    let study = run_rows(rig, truth, bundle, &opts, &story_rows(), &mut |_, _| {})?;
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    println!(
        "6 catch:     {trials} simulated throws each, the same throws (world imaged with the truth)"
    );
    for (what, r) in STORY_NAMES.iter().zip(&study.rows) {
        println!(
            "  {what:<32} success {:>5.1} %, catch error median {} mm, p95 {} mm; estimate error median {} mm, correction median {} mm",
            r.success_rate * 100.0,
            f(r.catch_error_mm.median),
            f(r.catch_error_mm.p95),
            f(r.estimate_error_mm.median),
            f(r.correction_mm.median)
        );
    }
    Ok(())
}
