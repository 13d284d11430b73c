//! `tagan export`: a bundle in the formats labs use (OpenCV, ROS
//! `camera_info`, Kalibr, URDF, JSON), written into a folder atomically.

use std::path::{Path, PathBuf};

use anyhow::Result;

use tagan::bundle::Verdict;
use tagan::export::{ExportOptions, Format, export_with_notes, write_export};

/// Arguments of `tagan export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The bundle.
    #[arg(long)]
    pub bundle: PathBuf,
    /// The format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// The output folder (must not exist or be empty, unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// The rig (folder or bundled name); default: the bundle's rig, bundled.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Only these cameras (repeat; default: all).
    #[arg(long = "camera")]
    pub cameras: Vec<String>,
    /// Export unsolved cameras too, marked UNSOLVED (refused otherwise).
    #[arg(long)]
    pub include_unsolved: bool,
    /// Replace a non-empty output folder.
    #[arg(long)]
    pub force: bool,
}

/// `tagan export --bundle B --format F --out DIR`; the verdict is not
/// usable when an unsolved camera was exported (`--include-unsolved`).
/// The export's notes (a finger camera exported rigid on the tool) go to
/// stderr, one line each.
pub fn run(args: &ExportArgs) -> Result<Verdict> {
    let (bundle, rig) = super::load_bundle_with_rig(&args.bundle, args.rig.as_deref())?;
    let opts = ExportOptions {
        include_unsolved: args.include_unsolved,
        cameras: args.cameras.clone(),
    };
    let done = export_with_notes(&bundle, &rig, args.format, &opts)?;
    write_export(&done.files, &args.out, args.force)?;
    print_summary(&args.out, args.format, &done.files);
    for note in &done.notes {
        eprintln!("note: {note}");
    }
    let exported = |n: &str| args.cameras.is_empty() || args.cameras.iter().any(|c| c == n);
    Ok(Verdict::judge(
        bundle
            .cameras
            .iter()
            .filter(|c| exported(&c.name))
            .map(|c| (c.name.as_str(), &c.status, c.notes.as_slice(), None)),
        None,
    ))
}

fn print_summary(out: &Path, format: Format, files: &[tagan::export::ExportFile]) {
    println!("{format} export in {}:", out.display());
    for f in files {
        let unsolved = if f.text.contains(tagan::export::UNSOLVED_MARK) {
            "  (holds an UNSOLVED camera)"
        } else {
            ""
        };
        println!("  {}{unsolved}", f.name);
    }
}
