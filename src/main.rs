//! The `tagan` command line: a thin layer over the library.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use tagan::bundle::Bundle;
use tagan::rig::{CameraKind, Rig};
use tagan::synth::{SynthOptions, synthesize};

/// Calibration workbench for a many-camera robot hand.
#[derive(Parser)]
#[command(name = "tagan", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the main job end to end on the bundled default rig.
    Demo {
        /// Rig directory.
        #[arg(long, default_value = "rigs/chiba-mvhand")]
        rig: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "target/tagan-demo")]
        out: PathBuf,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Frames (arm poses).
        #[arg(long, default_value_t = 40)]
        frames: usize,
    },
    /// Describe a rig: robot, cameras, nominal mountings and targets.
    Rig {
        /// Rig directory (or its rig.yaml).
        #[arg(long, default_value = "rigs/chiba-mvhand")]
        rig: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Check and summarise a capture set: boards, cameras, frames, images.
    Captures {
        /// The manifest (captures.yaml).
        manifest: PathBuf,
        /// Also decode every image (slower; finds corrupt files).
        #[arg(long)]
        decode: bool,
    },
    /// Render a synthetic capture set with known truth.
    Synth {
        /// Rig directory.
        #[arg(long, default_value = "rigs/chiba-mvhand")]
        rig: PathBuf,
        /// Output directory (gets truth.yaml, captures.yaml, images/).
        #[arg(long)]
        out: PathBuf,
        /// Random seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Frames (arm poses).
        #[arg(long, default_value_t = 40)]
        frames: usize,
        /// Reuse this truth bundle (same instance, new arm poses).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Encoder noise (rad, standard deviation) for `joints_measured`.
        #[arg(long, default_value_t = 0.0)]
        encoder_noise: f64,
    },
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // One line per cause, outermost first; no backtrace for users.
            // Library errors already carry their cause in their message:
            // print a cause only when it adds something.
            let mut shown = e.to_string();
            eprintln!("error: {shown}");
            for cause in e.chain().skip(1) {
                let text = cause.to_string();
                if !shown.contains(&text) {
                    eprintln!("  caused by: {text}");
                    shown = text;
                }
            }
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo {
            rig,
            out,
            seed,
            frames,
        } => demo(&rig, &out, seed, frames),
        Command::Rig { rig, json } => describe_rig(&rig, json),
        Command::Captures { manifest, decode } => describe_captures(&manifest, decode),
        Command::Synth {
            rig,
            out,
            seed,
            frames,
            truth,
            encoder_noise,
        } => {
            let rig = Rig::load(&rig)?;
            let opts = SynthOptions {
                seed,
                frames,
                encoder_noise_rad: encoder_noise,
                ..SynthOptions::default()
            };
            run_synth(&rig, truth.as_deref(), &out, &opts)
        }
    }
}

fn run_synth(rig: &Rig, truth: Option<&Path>, out: &Path, opts: &SynthOptions) -> Result<()> {
    let truth_bundle = match truth {
        Some(p) => Some((Bundle::load(p, rig)?, p.to_path_buf())),
        None => None,
    };
    let summary = synthesize(
        rig,
        truth_bundle.as_ref().map(|(b, p)| (b, p.as_path())),
        out,
        opts,
    )
    .with_context(|| format!("synthesising a capture set of rig `{}`", rig.name))?;
    println!(
        "synth: rig {}, seed {}, {} frames in {:.1} s",
        rig.name, opts.seed, summary.frames, summary.seconds
    );
    println!("  truth:    {}", summary.truth_path.display());
    println!("  captures: {}", summary.manifest_path.display());
    for (name, n) in &summary.images_per_camera {
        println!("  {name:<16} {n:>3} images");
    }
    Ok(())
}

fn demo(rig_dir: &Path, out: &Path, seed: u64, frames: usize) -> Result<()> {
    let rig = Rig::load(rig_dir)?;
    println!(
        "tagan demo on rig `{}` ({} cameras, {}-DOF arm)",
        rig.name,
        rig.cameras.len(),
        rig.arm.dof()
    );
    println!("step 1/1: synthesise a capture set with known truth");
    let opts = SynthOptions {
        seed,
        frames,
        ..SynthOptions::default()
    };
    run_synth(&rig, None, out, &opts)?;
    println!("(detection, calibration, validation and the catch join the demo as they land)");
    Ok(())
}

fn describe_captures(path: &Path, decode: bool) -> Result<()> {
    let set = tagan::capture::CaptureSet::load(path)?;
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
    if decode {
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
        println!("  every image decodes");
    }
    Ok(())
}

fn describe_rig(path: &Path, json: bool) -> Result<()> {
    let rig = Rig::load(path)?;
    if json {
        let cams: Vec<_> = rig
            .cameras
            .iter()
            .map(|c| {
                let t = c.parent_from_cam.translation.vector;
                let (h, v) = c.model.field_of_view_deg();
                serde_json::json!({
                    "name": c.name,
                    "kind": c.kind,
                    "parent": c.kind.parent_frame(),
                    "lens": c.model.to_record(),
                    "resolution": [c.model.width, c.model.height],
                    "rate_hz": c.rate_hz,
                    "fov_deg": [h, v],
                    "translation_m": [t.x, t.y, t.z],
                })
            })
            .collect();
        let doc = serde_json::json!({
            "name": rig.name,
            "hash_sha256": rig.hash,
            "dof": rig.arm.dof(),
            "joints": rig.arm.joint_names(),
            "cameras": cams,
            "targets": rig.targets.iter().map(|t| serde_json::json!({"name": t.name, "board": t.board.describe(), "mount": t.mount, "cameras": t.cameras})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!("rig {} ({})", rig.name, rig.dir.display());
    println!("  hash {}", rig.hash);
    println!(
        "  arm: {} joints {:?}",
        rig.arm.dof(),
        rig.arm.joint_names()
    );
    for (k, name) in rig.arm.joint_names().iter().enumerate() {
        println!(
            "    {name:<8} [{:>7.1}, {:>7.1}] deg, {:>4.1} rad/s",
            rig.arm.lower_limits()[k].to_degrees(),
            rig.arm.upper_limits()[k].to_degrees(),
            rig.arm.velocity_limits()[k]
        );
    }
    println!("  cameras:");
    for c in &rig.cameras {
        let t = c.parent_from_cam.translation.vector * 1e3;
        let axis = c.parent_from_cam.rotation * nalgebra::Vector3::z();
        let (h, v) = c.model.field_of_view_deg();
        let kind = match c.kind {
            CameraKind::Hand => "hand",
            CameraKind::External => "external",
        };
        println!(
            "    {:<15} {kind:<8} {}x{} @{:>4} Hz {:?} f={:.0}px fov {:.0}x{:.0} deg, in {} at ({:.0}, {:.0}, {:.0}) mm, axis ({:.2}, {:.2}, {:.2})",
            c.name,
            c.model.width,
            c.model.height,
            c.rate_hz,
            c.model.lens,
            c.model.fx(),
            h,
            v,
            c.kind.parent_frame(),
            t.x,
            t.y,
            t.z,
            axis.x,
            axis.y,
            axis.z
        );
    }
    for t in &rig.targets {
        println!(
            "  target {}: {}, mounted on the {:?}, for {:?}",
            t.name,
            t.board.describe(),
            t.mount,
            t.cameras
        );
    }
    Ok(())
}
