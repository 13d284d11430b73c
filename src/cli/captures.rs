//! `tagan captures`: a capture set checked and summarised: boards,
//! cameras, frames and (optionally) every image decoded.

use std::path::PathBuf;

use anyhow::Result;

use tagan::capture::CaptureSet;

/// Arguments of `tagan captures`.
#[derive(clap::Args)]
pub struct CapturesArgs {
    /// The manifest (captures.yaml).
    pub manifest: PathBuf,
    /// Also decode every image (slower; finds corrupt files).
    #[arg(long)]
    pub decode: bool,
}

/// Loads the set, prints its summary, and decodes every image if asked.
pub fn run(args: &CapturesArgs) -> Result<()> {
    let set = CaptureSet::load(&args.manifest)?;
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
