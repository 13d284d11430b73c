//! `tagan plan`: arm poses for a hand session, chosen for coverage, with
//! the predicted 1-sigma of every hand camera (and of random poses).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use tagan::rig::Rig;
use tagan::synth::capture_plan::{PlanOptions, plan_poses, random_poses};
use tagan::synth::pose_file::{PoseFile, SigmaEntry};
use tagan::synth::predict::{NOMINAL_CORNER_NOISE_PX, Prediction, predict};

use super::values::count;

/// Arguments of `tagan plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name.
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// Poses (frames) wanted.
    #[arg(long, default_value_t = 20, value_parser = count)]
    pub frames: usize,
    /// The poses file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Random seed (candidate poses, the predicted session).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Least height of the arm, tool and hand cameras above the board, m.
    #[arg(long, default_value_t = 0.05)]
    pub clearance: f64,
    /// Corner noise of the predicted session, px.
    #[arg(long, default_value_t = NOMINAL_CORNER_NOISE_PX)]
    pub corner_noise: f64,
    /// Also predict for as many random aimed poses (`tagan synth`'s).
    #[arg(long)]
    pub compare_random: bool,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Plans, predicts, writes `--out` and prints the sigmas.
pub fn run(args: &PlanArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let dir = match args.out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!(
            "--out {}: folder {} does not exist",
            args.out.display(),
            dir.display()
        );
    }
    let opts = PlanOptions {
        frames: args.frames,
        seed: args.seed,
        clearance_m: args.clearance,
        corner_noise_px: args.corner_noise,
        ..PlanOptions::default()
    };
    let ctx = || format!("planning {} poses on rig `{}`", args.frames, rig.name);
    let plan = plan_poses(&rig, &opts).with_context(ctx)?;
    let (planned, pred) = (&plan.poses, &plan.prediction);
    let random = if args.compare_random {
        let r = random_poses(&rig, &opts).with_context(ctx)?;
        let rq: Vec<Vec<f64>> = r.iter().map(|p| p.q.clone()).collect();
        Some(predict(&rig, &rq, args.corner_noise, args.seed).with_context(ctx)?)
    } else {
        None
    };
    let file = PoseFile::new(
        &rig,
        "planned",
        args.seed,
        args.clearance,
        planned,
        Some(pred),
    )?;
    file.write(&args.out)?;
    if args.json {
        let side =
            |p: &Prediction| -> Vec<SigmaEntry> { p.cameras.iter().map(SigmaEntry::of).collect() };
        let v = serde_json::json!({
            "rig": rig.name,
            "frames": args.frames,
            "out": args.out,
            "corner_noise_px": args.corner_noise,
            "planned": {"worst": worst(pred), "cameras": side(pred)},
            "random": random.as_ref().map(|r| serde_json::json!({"worst": worst(r), "cameras": side(r)})),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_table(&rig.name, args, pred, random.as_ref());
    }
    Ok(())
}

fn worst(p: &Prediction) -> serde_json::Value {
    p.worst().map_or(serde_json::Value::Null, |c| {
        serde_json::json!({"camera": c.name, "translation_mm": c.translation_mm(), "rotation_deg": c.rotation_deg()})
    })
}

fn cells(c: Option<&tagan::synth::predict::CameraSigma>) -> String {
    match c {
        Some(c) if c.pose.is_some() => format!(
            "{:>4} {:>8.3} {:>8.4} {:>7.3} {:>7.3}",
            c.views,
            c.translation_mm(),
            c.rotation_deg(),
            c.lens.get("fx").copied().unwrap_or(f64::NAN),
            c.lens.get("cx").copied().unwrap_or(f64::NAN),
        ),
        Some(c) => format!("{:>4} {:>33}", c.views, "unsolved"),
        None => String::new(),
    }
}

fn print_table(rig: &str, args: &PlanArgs, p: &Prediction, r: Option<&Prediction>) {
    println!(
        "plan: rig {rig}, {} poses, seed {}, corner noise {} px; wrote {}",
        args.frames,
        args.seed,
        args.corner_noise,
        args.out.display()
    );
    println!("predicted 1-sigma (tool_from_cam translation mm, rotation deg; lens fx, cx px)");
    let head = format!(
        "{:>4} {:>8} {:>8} {:>7} {:>7}",
        "view", "t mm", "r deg", "fx", "cx"
    );
    match r {
        Some(_) => println!("{:<14} planned: {head}   random: {head}", "camera"),
        None => println!("{:<14} planned: {head}", "camera"),
    }
    for (k, c) in p.cameras.iter().enumerate() {
        let rc = r.and_then(|r| r.cameras.get(k));
        let right = rc
            .map(|_| format!("   random: {}", cells(rc)))
            .unwrap_or_default();
        println!("{:<14} planned: {}{right}", c.name, cells(Some(c)));
    }
    let w = |p: &Prediction| {
        p.worst()
            .map(|c| format!("{:.3} mm ({})", c.translation_mm(), c.name))
    };
    println!("worst camera: planned {}", w(p).unwrap_or_default());
    if let Some(r) = r {
        println!("worst camera: random  {}", w(r).unwrap_or_default());
    }
}
