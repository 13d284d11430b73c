//! The `tagan` command line: parses the command and hands it to its module
//! in `cli/`, which holds its arguments and its body.

use anyhow::Result;
use clap::{Parser, Subcommand};
use tagan::bundle::Verdict;

mod cli;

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
    Demo(cli::demo::DemoArgs),
    /// Describe a rig: robot, cameras, nominal mountings and targets.
    Rig(cli::rig::RigArgs),
    /// Check and summarise a capture set: boards, cameras, frames, images.
    Captures(cli::captures::CapturesArgs),
    /// Find checkerboard / ChArUco corners in images or a capture set.
    Detect(cli::detect::DetectArgs),
    /// Calibrate: intrinsics and stereo, or the whole rig through the
    /// kinematics when the capture set names a rig and has joint angles.
    Calibrate(cli::calibrate::CalibrateArgs),
    /// Residuals of a bundle on a capture set it was not solved from.
    Validate(cli::validate::ValidateArgs),
    /// How far two bundles of one rig differ, per camera.
    Diff(cli::diff::DiffArgs),
    /// Projection uncertainty per camera: how far a fixed point moves in the
    /// image under the bundle's covariance (px, worst direction).
    Uncertainty(cli::uncertainty::UncertaintyArgs),
    /// Write a bundle as OpenCV, ROS camera_info, Kalibr, URDF or JSON files.
    Export(cli::export::ExportArgs),
    /// Read a lens from an OpenCV or ROS camera_info file (optionally into a rig).
    ImportLens(cli::import_lens::ImportLensArgs),
    /// Simulated throws: the catch controller on a bundle, the world on the truth.
    Catch(cli::catch::CatchArgs),
    /// The controller's settings file (controller.yaml): example, check,
    /// show, diff.
    Config(cli::config::ConfigArgs),
    /// Open the workbench window: the rig in 3-D, captures, residuals,
    /// solve, export and the simulated catch. Load errors show in the window.
    #[cfg(feature = "gui")]
    Gui(cli::gui::GuiArgs),
    /// Render a synthetic capture set with known truth.
    Synth(cli::synth::SynthArgs),
    /// Plan a hand session's arm poses for coverage; predict every hand camera's sigma.
    Plan(cli::plan::PlanArgs),
    /// The catch controller on the real clock: vision and robot datagrams
    /// in (UDP, docs/reference/wire.md), one step and one command out per tick.
    #[cfg(unix)]
    Run(cli::run::RunArgs),
    /// The simulated world's processes on the real clock (robot, stereo
    /// and hand vision senders) for a `tagan run` over UDP.
    #[cfg(unix)]
    Sim(cli::sim::SimArgs),
    /// Calibration views from live camera streams (GStreamer), kept when
    /// the board is still and adds coverage (feature `live`).
    #[cfg(feature = "live")]
    Capture(cli::capture::CaptureArgs),
    /// The ball's centroid in a camera's live frames, sent to the
    /// controller (feature `live`).
    #[cfg(feature = "live")]
    Vision(cli::capture::VisionArgs),
}

/// Runs the command; the verdict says whether what it made is usable
/// (commands that judge nothing are always usable).
fn run(command: &Command) -> Result<Verdict> {
    let usable = |r: Result<()>| r.map(|()| Verdict::default());
    match command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Rig(a) => usable(cli::rig::run(a)),
        Command::Captures(a) => usable(cli::captures::run(a)),
        Command::Detect(a) => usable(cli::detect::run(a)),
        Command::Calibrate(a) => cli::calibrate::run(a),
        Command::Validate(a) => cli::validate::run(a),
        Command::Diff(a) => usable(cli::diff::run(a)),
        Command::Uncertainty(a) => cli::uncertainty::run(a),
        Command::Export(a) => cli::export::run(a),
        Command::ImportLens(a) => usable(cli::import_lens::run(a)),
        Command::Catch(a) => usable(cli::catch::run(a)),
        Command::Config(a) => usable(cli::config::run(a)),
        #[cfg(feature = "gui")]
        Command::Gui(a) => usable(cli::gui::run(a)),
        Command::Synth(a) => usable(cli::synth::run(a)),
        Command::Plan(a) => usable(cli::plan::run(a)),
        #[cfg(unix)]
        Command::Run(a) => usable(cli::run::run(a)),
        #[cfg(unix)]
        Command::Sim(a) => usable(cli::sim::run(a)),
        #[cfg(feature = "live")]
        Command::Capture(a) => usable(cli::capture::run(a)),
        #[cfg(feature = "live")]
        Command::Vision(a) => usable(cli::capture::run_vision(a)),
    }
}

/// Whether the command handles SIGINT / SIGTERM itself.
#[cfg(unix)]
fn stops_itself(c: &Command) -> bool {
    match c {
        Command::Run(_) => true,
        #[cfg(feature = "live")]
        Command::Capture(_) | Command::Vision(_) => true,
        _ => false,
    }
}

/// Exit code 3: the outputs are written, but the result is not usable
/// (docs/reference/commands.md lists the codes).
const NOT_USABLE: u8 = 3;

fn main() -> std::process::ExitCode {
    // A closed pipe (`tagan ... | head`) ends the program quietly, as for
    // other Unix tools, instead of a panic in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any
    // thread is started has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    // SIGINT / SIGTERM remove the unfinished folders of atomic writes and
    // end the process; `tagan run` instead stops its loop on them (the
    // last command holds the arm) and writes its statistics, and `tagan
    // capture` / `tagan vision` stop their streams (what is written stays).
    #[cfg(unix)]
    if !stops_itself(&cli.command)
        && let Err(e) = tagan::fsutil::remove_unfinished_on_signal()
    {
        eprintln!("warning: an interrupt will not clean up: {e}");
    }
    match run(&cli.command) {
        Ok(v) if v.is_usable() => std::process::ExitCode::SUCCESS,
        Ok(v) => {
            eprintln!("not usable:");
            for s in &v.shortfalls {
                eprintln!("  {s}");
            }
            std::process::ExitCode::from(NOT_USABLE)
        }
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
