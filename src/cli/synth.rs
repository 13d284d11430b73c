//! `tagan synth`: a synthetic capture set rendered with known truth.

use std::path::PathBuf;

use anyhow::{Context, Result};

use tagan::bundle::Bundle;
use tagan::rig::Rig;
use tagan::synth::pose_file::PoseFile;
use tagan::synth::{SynthOptions, synthesize};

use super::values::count;

/// Arguments of `tagan synth`.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name (chiba-mvhand, franka-panda).
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// Output directory (gets truth.yaml, captures.yaml, images/).
    #[arg(long)]
    pub out: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames (arm poses).
    #[arg(long, default_value_t = 40, value_parser = count, conflicts_with = "poses")]
    pub frames: usize,
    /// Render exactly the arm poses of this file (`tagan plan --out`): a
    /// hand session on the world board.
    #[arg(long)]
    pub poses: Option<PathBuf>,
    /// Reuse this truth bundle (same instance, new arm poses).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Encoder noise (rad, standard deviation) for `joints_measured`.
    #[arg(long, default_value_t = 0.0)]
    pub encoder_noise: f64,
    /// A moving arm: its speed (rad/s, norm over the joints) as each image
    /// is exposed; the joint states go to joints.csv (0: a static session).
    #[arg(long, default_value_t = 0.0)]
    pub arm_speed: f64,
    /// True camera time offsets, ms: CAMERA=MS[,CAMERA=MS...], `all=MS`
    /// for every camera not named (needs --arm-speed > 0).
    #[arg(long, value_delimiter = ',', value_parser = camera_offset)]
    pub time_offset_ms: Vec<(String, f64)>,
}

/// Parses `CAMERA=MS`.
fn camera_offset(s: &str) -> Result<(String, f64), String> {
    let (name, ms) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected CAMERA=MS (or all=MS)"))?;
    let ms: f64 = ms
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: `{ms}` is not a number of milliseconds"))?;
    if !ms.is_finite() || name.trim().is_empty() {
        return Err(format!("`{s}`: expected CAMERA=MS with a finite MS"));
    }
    Ok((name.trim().to_string(), ms))
}

/// Renders the set into `--out` and prints what it wrote.
pub fn run(args: &SynthArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let poses = match &args.poses {
        Some(p) => Some(PoseFile::load(p)?.joint_vectors(&rig, p)?),
        None => None,
    };
    let opts = SynthOptions {
        poses,
        seed: args.seed,
        frames: args.frames,
        encoder_noise_rad: args.encoder_noise,
        arm_speed_rad_s: args.arm_speed,
        time_offsets_s: args
            .time_offset_ms
            .iter()
            .map(|(c, ms)| (c.clone(), ms * 1e-3))
            .collect(),
        ..SynthOptions::default()
    };
    let truth_bundle = match &args.truth {
        Some(p) => Some((Bundle::load(p, &rig)?, p.clone())),
        None => None,
    };
    let summary = synthesize(
        &rig,
        truth_bundle.as_ref().map(|(b, p)| (b, p.as_path())),
        &args.out,
        &opts,
    )
    .with_context(|| format!("synthesising a capture set of rig `{}`", rig.name))?;
    println!(
        "synth: rig {}, seed {}, {} frames in {:.1} s",
        rig.name, opts.seed, summary.frames, summary.seconds
    );
    println!("  truth:    {}", summary.truth_path.display());
    println!("  captures: {}", summary.manifest_path.display());
    if opts.arm_speed_rad_s > 0.0 {
        println!(
            "  moving arm at {} rad/s; joint states in joints.csv",
            opts.arm_speed_rad_s
        );
    }
    for (name, n) in &summary.images_per_camera {
        println!("  {name:<16} {n:>3} images");
    }
    Ok(())
}
