//! `tagan validate` and `tagan diff`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use tagan::bundle::Bundle;
use tagan::capture::CaptureSet;
use tagan::rig::Rig;
use tagan::validation::{ValidationReport, validate};

use super::corners::{detect_set, report_failures, true_set};

/// Validates a bundle on a capture set; returns the report.
pub fn run(
    bundle: &Path,
    captures: &Path,
    json: bool,
    report: Option<&Path>,
    true_corners: Option<&Path>,
    corner_noise: f64,
) -> Result<ValidationReport> {
    let set = CaptureSet::load(captures)?;
    let Some(rig_dir) = &set.rig else {
        bail!(
            "capture set {}: validation needs the rig (`rig:` in the manifest) to carry corners through the kinematics",
            captures.display()
        );
    };
    let rig = Rig::load(rig_dir)?;
    let b = Bundle::load(bundle, &rig)?;
    let found = match true_corners {
        Some(t) => true_set(&rig, &set, &Bundle::load(t, &rig)?, corner_noise)?,
        None => detect_set(&set)?,
    };
    report_failures(&found);
    let rep = validate(&rig, &b, &set, &found.detections)?;
    if let Some(dir) = report {
        let page = tagan::report::write_report(
            dir,
            &format!("{} on {}", bundle.display(), captures.display()),
            &rep,
        )?;
        if !json {
            println!("report: {}", page.display());
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rep)?);
        return Ok(rep);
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
        println!(
            "  {:<13} RMS {:.3} px, p95 {:.3}, max {:.3} over {} corners in {} views{cl}",
            c.name, c.stats.rms_px, c.stats.p95_px, c.stats.max_px, c.stats.points, c.stats.views
        );
    }
    for (pair, d) in &rep.stereo_closed_loop {
        println!(
            "  stereo {pair}: triangulated corners vs kinematics median {:.2} mm, p95 {:.2} mm, max {:.2} mm ({} corners)",
            d.median_mm, d.p95_mm, d.max_mm, d.points
        );
    }
    Ok(rep)
}

/// `tagan diff A B`.
pub fn diff(a: &PathBuf, b: &PathBuf, json: bool) -> Result<()> {
    let read = |p: &PathBuf| -> Result<Bundle> {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        Ok(Bundle::from_yaml(&text, p)?)
    };
    let (ba, bb) = (read(a)?, read(b)?);
    let d = tagan::diff::diff(&ba, &bb)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&d)?);
        return Ok(());
    }
    println!("{} -> {} (rig {}):", a.display(), b.display(), d.rig);
    for (name, c) in &d.cameras {
        let sig = |v: Option<f64>| v.map(|s| format!(" (1 sigma {s:.3})")).unwrap_or_default();
        println!(
            "  {name:<13} {}rotation {:.3} deg{}, translation {:.3} mm{}, projection p95 {:.3} px, max {:.3} px{}",
            if c.significant { "MOVED " } else { "" },
            c.rotation_deg,
            sig(c.rotation_sigma_deg),
            c.translation_mm,
            sig(c.translation_sigma_mm),
            c.projection_diff_px_p95,
            c.projection_diff_px_max,
            sig(c.projection_sigma_px_p95),
        );
    }
    for n in &d.unmatched {
        println!("  {n}: only in one of the bundles");
    }
    Ok(())
}
