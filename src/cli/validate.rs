//! `tagan validate`: residuals of a bundle on a capture set it was not
//! solved from, with an optional HTML report.

use std::path::PathBuf;

use anyhow::{Result, bail};

use tagan::bundle::{Bundle, CameraStatus, Verdict};
use tagan::capture::CaptureSet;
use tagan::rig::Rig;
use tagan::validation::validate;

use super::corners::{detect_set, report_failures, true_set};
use super::values::positive_px;

/// Arguments of `tagan validate`.
#[derive(clap::Args)]
pub struct ValidateArgs {
    /// The bundle.
    #[arg(long)]
    pub bundle: PathBuf,
    /// The capture set.
    #[arg(long)]
    pub captures: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write pictures and an HTML page here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Diagnostic: the true corners of this synthetic truth instead of detection.
    #[arg(long)]
    pub true_corners: Option<PathBuf>,
    /// Noise added to --true-corners, px.
    #[arg(long, default_value_t = 0.1)]
    pub corner_noise: f64,
    /// Exit with code 3 (not usable) when a camera's RMS on this set is
    /// above this many pixels; an unsolved camera always does.
    #[arg(long, value_parser = positive_px)]
    pub max_rms: Option<f64>,
}

/// Validates a bundle on a capture set; returns whether it is usable there.
pub fn run(args: &ValidateArgs) -> Result<Verdict> {
    let (bundle, captures, json) = (&args.bundle, &args.captures, args.json);
    let set = CaptureSet::load(captures)?;
    let Some(rig_dir) = &set.rig else {
        bail!(
            "capture set {}: validation needs the rig (`rig:` in the manifest) to carry corners through the kinematics",
            captures.display()
        );
    };
    let rig = Rig::load(rig_dir)?;
    let b = Bundle::load(bundle, &rig)?;
    let found = match &args.true_corners {
        Some(t) => true_set(&rig, &set, &Bundle::load(t, &rig)?, args.corner_noise)?,
        None => detect_set(&set)?,
    };
    report_failures(&found);
    let rep = validate(&rig, &b, &set, &found.detections)?;
    let verdict = rep.verdict(&b, args.max_rms);
    if let Some(dir) = &args.report {
        let maps = tagan::projection_uncertainty::bundle_maps(&b, &rig)?;
        let title = format!("{} on {}", bundle.display(), captures.display());
        let page = tagan::report::write_report(
            dir,
            &tagan::report::ReportInput {
                title: &title,
                rig: &rig,
                bundle: &b,
                validation: &rep,
                maps: &maps,
            },
        )?;
        if !json {
            println!("report: {}", page.display());
        }
    }
    if json {
        let mut doc = serde_json::to_value(&rep)?;
        doc["verdict"] = super::verdict_json(&verdict);
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(verdict);
    }
    println!(
        "validation of {} on {}:",
        bundle.display(),
        captures.display()
    );
    for c in &rep.cameras {
        let cl = c
            .closed_loop
            .map(|d| {
                format!(
                    "; closed loop median {:.2} mm, max {:.2} mm",
                    d.median_mm, d.max_mm
                )
            })
            .unwrap_or_default();
        let unsolved = if c.status == CameraStatus::Unsolved {
            " UNSOLVED (nominal values)"
        } else {
            ""
        };
        println!(
            "  {:<13}{unsolved} RMS {:.3} px, p95 {:.3}, max {:.3} over {} corners in {} views{cl}",
            c.name, c.stats.rms_px, c.stats.p95_px, c.stats.max_px, c.stats.points, c.stats.views
        );
    }
    for (pair, d) in &rep.stereo_closed_loop {
        println!(
            "  stereo {pair}: triangulated corners vs kinematics median {:.2} mm, p95 {:.2} mm, max {:.2} mm ({} corners)",
            d.median_mm, d.p95_mm, d.max_mm, d.points
        );
    }
    Ok(verdict)
}
