//! `tagan catch`: the simulated throw.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use tagan::bundle::Bundle;
use tagan::rig::Rig;
use tagan::sim::study::{StudyReport, run_study, write_study_plot};
use tagan::sim::{CatchReport, Scenario, SimOptions, find_truth, plot_trial, run_trials};

use super::values::count;

#[cfg(unix)]
mod remote;

/// Arguments of `tagan catch`.
#[derive(clap::Args)]
pub struct CatchArgs {
    /// Rig: a folder holding rig.yaml, or a bundled rig's name (chiba-mvhand, franka-panda).
    #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
    pub rig: PathBuf,
    /// The bundle the controller uses.
    #[arg(long, conflicts_with = "nominal")]
    pub bundle: Option<PathBuf>,
    /// Use the rig's uncalibrated CAD values.
    #[arg(long)]
    pub nominal: bool,
    /// The true calibration the world is imaged with (default: the
    /// synthetic instance the bundle was made from).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Throws.
    #[arg(long, default_value_t = 200, value_parser = count)]
    pub trials: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Freeze the Kalman filter once converged (the paper's experiment).
    #[arg(long)]
    pub freeze_kf_after_convergence: bool,
    /// No visual servoing (stereo and Kalman filter only).
    #[arg(long)]
    pub no_servo: bool,
    /// The study: what each calibration buys. The same throws caught with
    /// the stereo pair and the hand cameras each from the truth, the
    /// --bundle or the CAD values, servo on and off, fewer hand cameras and
    /// more frame loss (22 rows).
    #[arg(long, requires = "bundle", conflicts_with_all = ["no_servo", "nominal"])]
    pub study: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the paper's Fig. 7 and 8 for the first throw here (with
    /// --study: the study's bar chart).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Fraction of hand-camera frames lost (default 0.05).
    #[arg(long)]
    pub hand_frame_loss: Option<f64>,
    /// The throw: `paper` (0.9 s from 3 m, palm up, from the home posture,
    /// gravity-only filter frozen once converged) or `easy` (0.5 s from
    /// 1.1 m into a waiting palm, live filter).
    #[arg(long, value_enum, default_value = "paper")]
    pub scenario: Scenario,
    /// The controller's settings file (controller.yaml): its values replace
    /// the scenario's controller settings (--no-servo and
    /// --freeze-kf-after-convergence still apply on top). Default: the rig
    /// folder's controller.yaml, if it has one.
    #[arg(long)]
    pub controller: Option<PathBuf>,
    #[cfg(unix)]
    #[command(flatten)]
    pub remote_args: remote::RemoteArgs,
}

/// Runs the Monte Carlo throws.
pub fn run(args: &CatchArgs) -> Result<()> {
    let rig = Rig::load(&args.rig)?;
    let bundle = match (&args.bundle, args.nominal) {
        (Some(p), false) => Bundle::load(p, &rig)?,
        (None, true) => Bundle::nominal(&rig),
        _ => bail!("give either --bundle FILE or --nominal"),
    };
    let (truth, truth_path) = truth_of(args, &rig, &bundle)?;
    let mut opts = sim_options(args)?;
    use_settings_file(args, &rig, &bundle, &mut opts)?;
    if args.study {
        return study(args, &rig, &truth, &bundle, &opts);
    }
    #[cfg(unix)]
    if args.remote_args.spawn || args.remote_args.remote.is_some() {
        return remote_throws(args, &opts, truth_path.as_deref());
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
    print_summary(args, &report, &opts, truth_path.as_deref())
}

/// `--spawn` / `--remote`: the throws on the real clock, the same table,
/// then what the world checked of the commands and the loop's figures.
#[cfg(unix)]
fn remote_throws(args: &CatchArgs, opts: &SimOptions, truth: Option<&Path>) -> Result<()> {
    let r = &args.remote_args;
    let run = if let Some(addr) = r.remote {
        remote::through(addr, opts)?
    } else {
        let (Some(bundle), Some(truth)) = (&args.bundle, truth) else {
            bail!("--spawn needs --bundle FILE (and its truth)");
        };
        remote::spawned(args, bundle, truth, opts)?
    };
    let sum =
        |f: fn(&tagan::sim::remote::ThrowOutcome) -> u64| run.outcomes.iter().map(f).sum::<u64>();
    let checked = serde_json::json!({
        "commands": sum(|o| o.commands),
        "non_finite_commands": sum(|o| o.non_finite_commands),
        "out_of_limit_commands": sum(|o| o.out_of_limit_commands),
        "stale_command_ticks": sum(|o| o.stale_command_ticks),
    });
    if args.json {
        let mut v = serde_json::to_value(&run.report)?;
        v["commands_checked"] = checked.clone();
        v["loop"] = run.loop_stats.clone().unwrap_or(serde_json::Value::Null);
        println!("{}", serde_json::to_string(&v)?);
        for l in &run.loop_output {
            eprintln!("{l}");
        }
    } else {
        print_summary(args, &run.report, opts, truth)?;
        println!("  commands seen by the robot during the flights: {checked}");
        for l in &run.loop_output {
            println!("  {l}");
        }
    }
    if checked["non_finite_commands"] != 0 || checked["out_of_limit_commands"] != 0 {
        bail!("the controller sent non-finite or out-of-limit commands: {checked}");
    }
    Ok(())
}

/// The true calibration the world is imaged with (`--truth`, else the
/// one [`find_truth`] finds beside the bundle or its capture set) and
/// where it was read from.
fn truth_of(args: &CatchArgs, rig: &Rig, bundle: &Bundle) -> Result<(Bundle, Option<PathBuf>)> {
    let capture_set = (!args.nominal)
        .then_some(bundle.provenance.capture_set.as_deref())
        .flatten()
        .map(Path::new);
    let truth_path =
        find_truth(args.truth.as_deref(), args.bundle.as_deref(), capture_set).map(|t| t.path);
    let truth = match &truth_path {
        Some(p) => Bundle::load(p, rig)?,
        None => bail!(
            "no truth to simulate the world with: give --truth FILE (the synthetic instance, e.g. calibrations/chiba-mvhand.truth.yaml)"
        ),
    };
    Ok((truth, truth_path))
}

/// `--controller FILE` (or the rig folder's controller.yaml): its settings
/// replace the scenario's, the flags apply on top; says which file it used.
fn use_settings_file(
    args: &CatchArgs,
    rig: &Rig,
    bundle: &Bundle,
    opts: &mut SimOptions,
) -> Result<()> {
    if let Some((file, note)) =
        super::config::settings_for(args.controller.as_deref(), rig, Some(bundle))?
    {
        if args.json {
            eprintln!("{note}");
        } else {
            println!("{note}");
        }
        opts.controller = file.config;
        apply_flags(args, opts);
    }
    Ok(())
}

/// The human-readable summary of a run of throws.
fn print_summary(
    args: &CatchArgs,
    report: &CatchReport,
    opts: &SimOptions,
    truth_path: Option<&Path>,
) -> Result<()> {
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
        if opts.controller.servo {
            ""
        } else {
            ", no servo"
        },
        if opts.controller.freeze_filter_after_convergence {
            ", filter frozen after convergence"
        } else {
            ""
        },
        truth_path
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    println!("  success rate {:.1} %", report.success_rate * 100.0);
    println!("  {}", serde_json::to_string(report)?);
    Ok(())
}

/// `--study`: runs the study's rows and prints the table (or the JSON).
fn study(
    args: &CatchArgs,
    rig: &Rig,
    truth: &Bundle,
    bundle: &Bundle,
    opts: &SimOptions,
) -> Result<()> {
    let report = run_study(rig, truth, bundle, opts)?;
    let plot = match &args.plot {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("creating the plot folder {}", dir.display()))?;
            Some(write_study_plot(&report, &dir.join("study.png"))?)
        }
        None => None,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    print_study(&report, args);
    if let Some(p) = plot {
        println!("plot: {}", p.display());
    }
    Ok(())
}

/// The study table, one line per row.
fn print_study(report: &StudyReport, args: &CatchArgs) {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    println!(
        "catch study: {} throws per row, seed {}, scenario {:?}; calibrated = {}",
        report.trials,
        report.seed,
        args.scenario,
        args.bundle
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    );
    println!(
        "  {:<11} {:<11} {:<5} {:<10} {:>5} {:>8}  {:>15} {:>6}  {:>15}  {:>17}",
        "stereo",
        "hand",
        "servo",
        "cameras",
        "loss",
        "success",
        "catch mm median",
        "p95",
        "estimate median",
        "correction median"
    );
    for r in &report.rows {
        let w = &r.row;
        println!(
            "  {:<11} {:<11} {:<5} {:<10} {:>3.0} % {:>6.1} %  {:>15} {:>6}  {:>15}  {:>17}",
            w.stereo.name(),
            w.hand.name(),
            if w.servo { "on" } else { "off" },
            w.cameras.name(),
            w.frame_loss * 100.0,
            r.success_rate * 100.0,
            f(r.catch_error_mm.median),
            f(r.catch_error_mm.p95),
            f(r.estimate_error_mm.median),
            f(r.correction_mm.median),
        );
    }
}

/// `--no-servo` and `--freeze-kf-after-convergence` over the settings.
fn apply_flags(args: &CatchArgs, opts: &mut SimOptions) {
    if args.no_servo {
        opts.controller.servo = false;
    }
    if args.freeze_kf_after_convergence {
        opts.controller.freeze_filter_after_convergence = true;
    }
}

/// The simulation options the flags ask for.
fn sim_options(args: &CatchArgs) -> Result<SimOptions> {
    let mut opts = SimOptions {
        trials: args.trials,
        seed: args.seed,
        ..SimOptions::scenario(args.scenario)
    };
    apply_flags(args, &mut opts);
    if let Some(loss) = args.hand_frame_loss {
        if !(0.0..=1.0).contains(&loss) {
            bail!("--hand-frame-loss {loss}: a fraction in [0, 1]");
        }
        opts.world.hand.drop = loss;
    }
    Ok(opts)
}
