//! `tagan rig`: a rig described (`show`, the default), scaffolded from a
//! URDF (`new`) or checked (`check`).

use std::path::PathBuf;

use anyhow::Result;
use serde_json::{Value, json};

use tagan::rig::{CameraKind, Rig};

mod check;
mod new;

/// Arguments of `tagan rig`: a subcommand, or the `show` arguments.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct RigArgs {
    /// What to do (default: show).
    #[command(subcommand)]
    pub command: Option<RigCommand>,
    /// `show`'s arguments, when no subcommand is given.
    #[command(flatten)]
    pub show: ShowArgs,
}

/// `tagan rig` subcommands.
#[derive(clap::Subcommand)]
pub enum RigCommand {
    /// Describe a rig: robot, cameras, nominal mountings and targets (the default).
    Show(ShowArgs),
    /// Write a new rig folder (rig.yaml + the URDF) from a URDF, links and cameras.
    New(new::NewArgs),
    /// Check a rig: rates, resolutions, limits, targets reachable. Exit 1 on an error.
    Check(check::CheckArgs),
}

/// Arguments of `tagan rig show`.
#[derive(clap::Args)]
pub struct ShowArgs {
    /// Rig: a folder holding rig.yaml (or the file), or a bundled rig's name (chiba-mvhand, franka-panda).
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand (`show` when none).
pub fn run(args: &RigArgs) -> Result<()> {
    match &args.command {
        None => show(&args.show),
        Some(RigCommand::Show(a)) => show(a),
        Some(RigCommand::New(a)) => new::run(a),
        Some(RigCommand::Check(a)) => check::run(a),
    }
}

/// Loads the rig and prints it.
fn show(args: &ShowArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rig_json(&rig))?);
    } else {
        print_rig(&rig);
    }
    Ok(())
}

fn rig_json(rig: &Rig) -> Value {
    let cams: Vec<_> = rig
        .cameras
        .iter()
        .map(|c| {
            let t = c.parent_from_cam.translation.vector;
            let (h, v) = c.model.field_of_view_deg();
            json!({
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
    json!({
        "name": rig.name,
        "hash_sha256": rig.hash,
        "dof": rig.arm.dof(),
        "joints": rig.arm.joint_names(),
        "cameras": cams,
        "targets": rig.targets.iter().map(|t| json!({"name": t.name, "board": t.board.describe(), "mount": t.mount, "cameras": t.cameras})).collect::<Vec<_>>(),
    })
}

fn print_rig(rig: &Rig) {
    println!("rig {} ({})", rig.name, rig.origin);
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
}
