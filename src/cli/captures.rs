//! `tagan captures`: a capture set checked and summarised: boards,
//! cameras, frames and (optionally) every image decoded; `tagan captures
//! import` makes one from a recording ([`import`]).

pub mod import;

use std::path::PathBuf;

use anyhow::Result;

use tagan::capture::CaptureSet;

/// Arguments of `tagan captures`.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct CapturesArgs {
    /// Make a capture set from a recording instead.
    #[command(subcommand)]
    pub command: Option<CapturesCommand>,
    /// The manifest (captures.yaml) to check.
    #[arg(required = true)]
    pub manifest: Option<PathBuf>,
    /// Also decode every image (slower; finds corrupt files).
    #[arg(long)]
    pub decode: bool,
}

/// The subcommands of `tagan captures`.
#[derive(clap::Subcommand)]
pub enum CapturesCommand {
    /// A capture set from a ROS 2 bag (MCAP) or a folder of stamped images
    /// with their joint states.
    Import(import::ImportArgs),
}

/// Loads the set, prints its summary, and decodes every image if asked;
/// or runs the subcommand.
pub fn run(args: &CapturesArgs) -> Result<()> {
    if let Some(CapturesCommand::Import(a)) = &args.command {
        return import::run(a);
    }
    let Some(manifest) = &args.manifest else {
        anyhow::bail!("give a manifest (captures.yaml) or a subcommand");
    };
    let set = CaptureSet::load(manifest)?;
    print_summary(&set);
    if args.decode {
        decode_all(&set)?;
        println!("  every image decodes");
    }
    Ok(())
}

fn print_summary(set: &CaptureSet) {
    println!(
        "capture set {}: {} frames, {} cameras, {} boards{}",
        set.path.display(),
        set.frames.len(),
        set.cameras.len(),
        set.boards.len(),
        match &set.rig {
            Some(r) => format!(", rig {}", r.display()),
            None => String::new(),
        }
    );
    for b in &set.boards {
        println!(
            "  board {}: {}, on the {:?}",
            b.name,
            b.spec.describe(),
            b.mount
        );
    }
    let counts = set.images_per_camera();
    for (k, c) in set.cameras.iter().enumerate() {
        println!(
            "  {:<16} {:>3} images, board {}{}",
            c.name,
            counts[k],
            set.boards[c.board].name,
            if c.bayer.is_some() { ", Bayer" } else { "" }
        );
    }
}

/// Decodes every image, naming each one that fails on stderr.
fn decode_all(set: &CaptureSet) -> Result<()> {
    let mut failed = 0;
    for (f, frame) in set.frames.iter().enumerate() {
        for (&cam, img) in &frame.images {
            if let Err(e) = set.load_image(cam, img) {
                eprintln!("  frame {f} camera {}: {e}", set.cameras[cam].name);
                failed += 1;
            }
        }
    }
    anyhow::ensure!(failed == 0, "{failed} images could not be read");
    Ok(())
}
