//! `tagan uncertainty`: per camera, how far (px, worst direction, 1-sigma)
//! a point held fixed in the parent frame at a range moves in the image
//! under the bundle's covariance (mrcal's projection uncertainty).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde_json::json;

use tagan::bundle::Verdict;
use tagan::projection_uncertainty::{CameraMap, CameraUncertainty, camera_map};

/// Arguments of `tagan uncertainty`.
#[derive(clap::Args)]
pub struct UncertaintyArgs {
    /// The bundle.
    #[arg(long)]
    pub bundle: PathBuf,
    /// The rig (folder or bundled name); default: the bundle's rig, bundled.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Only these cameras (repeat; default: all).
    #[arg(long = "camera")]
    pub cameras: Vec<String>,
    /// The range of the points, m (default per camera: hand 0.3 m, external
    /// the distance to the catch region's centre, else 1.5 m).
    #[arg(long, value_parser = super::values::positive_m)]
    pub range_m: Option<f64>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write `<camera>_uncertainty.png` per camera into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `tagan uncertainty --bundle B`; not usable when a selected camera is unsolved.
pub fn run(args: &UncertaintyArgs) -> Result<Verdict> {
    let (bundle, rig) = super::load_bundle_with_rig(&args.bundle, args.rig.as_deref())?;
    for n in &args.cameras {
        if bundle.camera(n).is_none() {
            let known: Vec<&str> = bundle.cameras.iter().map(|c| c.name.as_str()).collect();
            bail!(
                "no camera `{n}` in bundle {} (it has: {})",
                args.bundle.display(),
                known.join(", ")
            );
        }
    }
    let selected: Vec<&str> = bundle
        .cameras
        .iter()
        .map(|c| c.name.as_str())
        .filter(|n| args.cameras.is_empty() || args.cameras.iter().any(|c| c == n))
        .collect();
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // One camera's failure does not stop the others: each is reported.
    let rows: Vec<(String, Result<CameraMap, String>)> = selected
        .iter()
        .map(|name| (name.to_string(), one_camera(&bundle, &rig, name, args)))
        .collect();
    if args.json {
        let doc: Vec<_> = rows.iter().map(|(n, m)| json_row(n, m)).collect();
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print_rows(&rows);
    }
    let failed: Vec<String> = rows
        .iter()
        .filter_map(|(_, m)| m.as_ref().err().cloned())
        .collect();
    if !failed.is_empty() {
        bail!(
            "{} of {} cameras failed:\n  {}",
            failed.len(),
            rows.len(),
            failed.join("\n  ")
        );
    }
    Ok(Verdict::judge(
        bundle
            .cameras
            .iter()
            .filter(|c| selected.contains(&c.name.as_str()))
            .map(|c| (c.name.as_str(), &c.status, c.notes.as_slice(), None)),
        None,
    ))
}

/// Camera `name`'s map, and its picture in `--out` (an error names the
/// camera or the file).
fn one_camera(
    bundle: &tagan::bundle::Bundle,
    rig: &tagan::rig::Rig,
    name: &str,
    args: &UncertaintyArgs,
) -> Result<CameraMap, String> {
    let m = camera_map(bundle, rig, name, args.range_m).map_err(|e| e.to_string())?;
    if let (Some(dir), CameraMap::Map(u)) = (&args.out, &m) {
        let title = format!("{name}: projection uncertainty");
        let fig = tagan::plot::UncertaintyMapFigure {
            title: &title,
            map: &u.map,
            residual_rms_px: u.residual_rms_px,
        };
        let path = dir.join(format!("{name}_uncertainty.png"));
        tagan::plot::write_figure(&path, &fig).map_err(|e| format!("camera {name}: {e}"))?;
    }
    Ok(m)
}

fn json_row(name: &str, m: &Result<CameraMap, String>) -> serde_json::Value {
    let m = match m {
        Ok(m) => m,
        Err(e) => return json!({"camera": name, "error": e}),
    };
    match m {
        CameraMap::Map(u) => json!({
            "camera": name,
            "range_m": u.map.range_m,
            "median_px": u.map.median_px,
            "worst_px": u.map.worst_px,
            "worst_at_px": u.map.worst_at,
            "residual_rms_px": u.residual_rms_px,
            "fraction_over_rms": u.fraction_over_rms(),
        }),
        CameraMap::Unsolved => json!({"camera": name, "status": "unsolved"}),
        CameraMap::NoUncertainty => json!({"camera": name, "status": "no uncertainty"}),
    }
}

fn print_rows(rows: &[(String, Result<CameraMap, String>)]) {
    println!("projection uncertainty (worst-direction 1-sigma, point fixed in the parent frame):");
    for (name, m) in rows {
        match m {
            Ok(CameraMap::Map(u)) => print_map(name, u),
            Ok(CameraMap::Unsolved) => {
                println!("  {name:<13} unsolved: the bundle holds nominal values, no uncertainty")
            }
            Ok(CameraMap::NoUncertainty) => println!("  {name:<13} no uncertainty in the bundle"),
            Err(e) => println!("  {name:<13} failed: {e}"),
        }
    }
}

fn print_map(name: &str, u: &CameraUncertainty) {
    let m = &u.map;
    println!(
        "  {name:<13} range {:.2} m: median {:.3} px, worst {:.3} px at ({:.0}, {:.0})",
        m.range_m, m.median_px, m.worst_px, m.worst_at[0], m.worst_at[1]
    );
    if let (Some(noise), Some(f)) = (u.residual_rms_px, u.fraction_over_rms())
        && f > 0.0
    {
        println!(
            "  warning: {name}: projection sigma above the residual RMS ({noise:.3} px) over {:.1} % of the image",
            100.0 * f
        );
    }
}
