//! `tagan catch`: the simulated throw.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};

use tagan::bundle::Bundle;
use tagan::rig::Rig;
use tagan::sim::{SimOptions, plot_trial, run_trials};

/// Options of `tagan catch`.
pub struct Args {
    /// Rig directory.
    pub rig: PathBuf,
    /// Bundle the controller uses.
    pub bundle: Option<PathBuf>,
    /// Use the rig's CAD values instead.
    pub nominal: bool,
    /// The world's true calibration.
    pub truth: Option<PathBuf>,
    /// Throws.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// Freeze the filter once converged (the paper's experiment).
    pub freeze: bool,
    /// No visual servoing.
    pub no_servo: bool,
    /// Print JSON.
    pub json: bool,
    /// Write plots here.
    pub plot: Option<PathBuf>,
    /// Fraction of hand-camera frames lost.
    pub hand_frame_loss: Option<f64>,
    /// The paper's experiment: filter frozen after convergence and
    /// gravity-only, a draggier ball, fingertip cameras only.
    pub paper: bool,
}

/// The truth a bundle was made from: `truth.yaml` beside its capture set,
/// or `NAME.truth.yaml` beside the bundle.
fn default_truth(bundle: Option<&Path>, b: Option<&Bundle>) -> Option<PathBuf> {
    let beside = bundle.map(|p| p.with_extension("truth.yaml"));
    if let Some(p) = beside.filter(|p| p.exists()) {
        return Some(p);
    }
    let cs = b?.provenance.capture_set.as_ref()?;
    let p = Path::new(cs).parent()?.join("truth.yaml");
    p.exists().then_some(p)
}

/// Runs the Monte Carlo throws.
pub fn run(args: &Args) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let bundle = match (&args.bundle, args.nominal) {
        (Some(p), false) => Bundle::load(p, &rig)?,
        (None, true) => Bundle::nominal(&rig),
        _ => bail!("give either --bundle FILE or --nominal"),
    };
    let truth_path = args
        .truth
        .clone()
        .or_else(|| default_truth(args.bundle.as_deref(), (!args.nominal).then_some(&bundle)));
    let truth = match &truth_path {
        Some(p) => Bundle::load(p, &rig)?,
        None => bail!(
            "no truth to simulate the world with: give --truth FILE (the synthetic instance, e.g. calibrations/chiba-mvhand.truth.yaml)"
        ),
    };
    let mut opts = SimOptions {
        trials: args.trials,
        seed: args.seed,
        ..SimOptions::default()
    };
    opts.controller.servo = !args.no_servo;
    opts.controller.freeze_filter_after_convergence = args.freeze;
    if let Some(loss) = args.hand_frame_loss {
        if !(0.0..=1.0).contains(&loss) {
            bail!("--hand-frame-loss {loss}: a fraction in [0, 1]");
        }
        opts.hand_drop = loss;
    }
    if args.paper {
        // The paper's setting: the filter is frozen once converged and
        // knows only gravity, while the real ball feels drag; only the
        // fingertip cameras servo.
        opts.controller.freeze_filter_after_convergence = true;
        opts.controller.filter.model.drag_per_m = 0.0;
        opts.drag_per_m = 0.1;
        opts.controller.hand_cameras = Some(vec![
            "thumb_tip".into(),
            "left_tip".into(),
            "right_tip".into(),
        ]);
    }
    let report = run_trials(&rig, &truth, &bundle, &opts)?;
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir)?;
        let files = plot_trial(&rig, &truth, &bundle, &opts, 0, dir)?;
        if !args.json {
            for f in files {
                println!("plot: {}", f.display());
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    let which = if args.nominal {
        "nominal (CAD) values".to_string()
    } else {
        args.bundle
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    };
    println!(
        "catch: {} throws with {which}{}{}; world = {}",
        report.trials,
        if args.no_servo { ", no servo" } else { "" },
        if args.freeze {
            ", filter frozen after convergence"
        } else {
            ""
        },
        truth_path
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    println!("  success rate {:.1} %", report.success_rate * 100.0);
    println!("  {}", serde_json::to_string(&report)?);
    Ok(())
}
