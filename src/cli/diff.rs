//! `tagan diff`: how far two bundles of one rig differ, per camera.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use tagan::bundle::Bundle;

/// Arguments of `tagan diff`.
#[derive(clap::Args)]
pub struct DiffArgs {
    /// First bundle.
    pub a: PathBuf,
    /// Second bundle.
    pub b: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `tagan diff A B`.
pub fn run(args: &DiffArgs) -> Result<()> {
    let (a, b) = (&args.a, &args.b);
    let read = |p: &Path| -> Result<Bundle> {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        Ok(Bundle::from_yaml(&text, p)?)
    };
    let (ba, bb) = (read(a)?, read(b)?);
    let d = tagan::diff::diff(&ba, &bb)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&d)?);
        return Ok(());
    }
    println!("{} -> {} (rig {}):", a.display(), b.display(), d.rig);
    if ba.rig.hash_sha256 != bb.rig.hash_sha256 {
        println!("  the rig changed between them:");
        for line in &d.rig_changes {
            println!("    {line}");
        }
        if d.rig_changes.is_empty() {
            println!("    (hashes differ; a bundle without a rig fingerprint cannot say what)");
        }
    }
    for (name, c) in &d.cameras {
        let sig = |v: Option<f64>| v.map(|s| format!(" (1 sigma {s:.3})")).unwrap_or_default();
        let judged = match (c.mahalanobis, c.mahalanobis_limit) {
            (Some(d), Some(l)) => format!(
                ", Mahalanobis {d:.2} over {} parameters (significant beyond {l:.2})",
                c.mahalanobis_dof
            ),
            _ => ", no uncertainty in one of the bundles".into(),
        };
        println!(
            "  {name:<13} {}rotation {:.3} deg{}, translation {:.3} mm{}, projection p95 {:.3} px, max {:.3} px{}{judged}",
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
