//! The `tagan` command line: a thin layer over the library.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

mod cli;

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
        #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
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
        /// Simulated throws per condition.
        #[arg(long, default_value_t = 200)]
        trials: usize,
    },
    /// Describe a rig: robot, cameras, nominal mountings and targets.
    Rig {
        /// Rig directory (or its rig.yaml).
        #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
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
    /// Find checkerboard / ChArUco corners in images or a capture set.
    Detect {
        /// Checkerboard inner corners, COLSxROWS (e.g. 9x6).
        #[arg(long)]
        board: Option<String>,
        /// A ChArUco board instead: SQUARES_XxSQUARES_Y (e.g. 5x7), with
        /// --square, --marker and --dictionary.
        #[arg(long)]
        charuco: Option<String>,
        /// Square side, metres (ChArUco; checkerboards do not need it).
        #[arg(long, default_value_t = 0.025)]
        square: f64,
        /// ChArUco marker side, metres.
        #[arg(long, default_value_t = 0.0)]
        marker: f64,
        /// ChArUco dictionary.
        #[arg(long, default_value = "DICT_6X6_250")]
        dictionary: String,
        /// A capture set: detect every image with its camera's board.
        #[arg(long)]
        captures: Option<PathBuf>,
        /// Print one JSON array.
        #[arg(long)]
        json: bool,
        /// Write overlay PNGs (corners and ordering) here.
        #[arg(long)]
        overlay: Option<PathBuf>,
        /// Diagnostic: print the TRUE corners of a synthetic --captures set
        /// made from this truth bundle instead of detecting.
        #[arg(long, requires = "captures")]
        true_corners: Option<PathBuf>,
        /// Images.
        images: Vec<PathBuf>,
    },
    /// Calibrate: intrinsics and stereo, or the whole rig through the
    /// kinematics when the capture set names a rig and has joint angles.
    Calibrate(CalibrateArgs),
    /// Residuals of a bundle on a capture set it was not solved from.
    Validate {
        /// The bundle.
        #[arg(long)]
        bundle: PathBuf,
        /// The capture set.
        #[arg(long)]
        captures: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Write pictures and an HTML page here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Diagnostic: the true corners of this synthetic truth instead of detection.
        #[arg(long)]
        true_corners: Option<PathBuf>,
        /// Noise added to --true-corners, px.
        #[arg(long, default_value_t = 0.1)]
        corner_noise: f64,
    },
    /// How far two bundles of one rig differ, per camera.
    Diff {
        /// First bundle.
        a: PathBuf,
        /// Second bundle.
        b: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Simulated throws: the catch controller on a bundle, the world on the truth.
    Catch {
        /// Rig directory.
        #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
        rig: PathBuf,
        /// The bundle the controller uses.
        #[arg(long, conflicts_with = "nominal")]
        bundle: Option<PathBuf>,
        /// Use the rig's uncalibrated CAD values.
        #[arg(long)]
        nominal: bool,
        /// The true calibration the world is imaged with (default: the
        /// synthetic instance the bundle was made from).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Throws.
        #[arg(long, default_value_t = 200)]
        trials: usize,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Freeze the Kalman filter once converged (the paper's experiment).
        #[arg(long)]
        freeze_kf_after_convergence: bool,
        /// No visual servoing (stereo and Kalman filter only).
        #[arg(long)]
        no_servo: bool,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Write the paper's Fig. 7 and 8 for the first throw here.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Fraction of hand-camera frames lost (default 0.05).
        #[arg(long)]
        hand_frame_loss: Option<f64>,
        /// The paper's experiment: filter frozen after convergence, gravity-only
        /// model, a draggier ball, fingertip cameras only.
        #[arg(long)]
        paper: bool,
    },
    /// Open the workbench window: the rig in 3-D, captures, residuals,
    /// solve, export and the simulated catch. Load errors show in the window.
    Gui {
        /// Rig directory.
        #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
        rig: PathBuf,
        /// Capture-set manifest (captures.yaml).
        #[arg(long)]
        captures: Option<PathBuf>,
        /// Calibration bundle to start from (else the rig's nominal values).
        #[arg(long)]
        bundle: Option<PathBuf>,
    },
    /// Render a synthetic capture set with known truth.
    Synth {
        /// Rig directory.
        #[arg(long, default_value = tagan::rig::DEFAULT_RIG)]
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
    // A closed pipe (`tagan ... | head`) ends the program quietly, as for
    // other Unix tools, instead of a panic in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any
    // thread is started has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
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

/// `tagan calibrate`.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct CalibrateArgs {
    #[command(subcommand)]
    images: Option<CalibrateImages>,
    /// The capture set.
    #[arg(long)]
    captures: Option<PathBuf>,
    /// Write the bundle here (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Lens model: brown5 or kannala-brandt (default: the rig's per camera, else brown5).
    #[arg(long)]
    model: Option<String>,
    /// Only these cameras (comma separated).
    #[arg(long, value_delimiter = ',')]
    cameras: Option<Vec<String>>,
    /// Print a JSON summary.
    #[arg(long)]
    json: bool,
    /// Solve joint encoder zero offsets (rig calibration).
    #[arg(long)]
    joint_offsets: bool,
    /// Hand-eye start: park, tsai, daniilidis, or nominal (the rig's CAD mounting).
    #[arg(long, default_value = "park")]
    hand_eye: String,
    /// Diagnostic: the true corners of this synthetic truth instead of detection.
    #[arg(long)]
    true_corners: Option<PathBuf>,
    /// Noise added to --true-corners, px.
    #[arg(long, default_value_t = 0.1)]
    corner_noise: f64,
    /// Also calibrate without every K-th view and report the residuals on those (plain sets).
    #[arg(long, default_value_t = 0)]
    holdout: usize,
    /// Also calibrate two halves apart and compare their projections (plain sets).
    #[arg(long)]
    cross_validate: bool,
}

#[derive(Subcommand)]
enum CalibrateImages {
    /// One camera from a folder of plain images.
    Camera {
        /// Checkerboard inner corners, COLSxROWS.
        #[arg(long)]
        board: String,
        /// Square side, metres.
        #[arg(long)]
        square: f64,
        /// Lens model: brown5 or kannala-brandt.
        #[arg(long, default_value = "brown5")]
        model: String,
        /// Print a JSON summary.
        #[arg(long)]
        json: bool,
        /// Write a bundle here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also calibrate without every K-th view and report the residuals on those.
        #[arg(long, default_value_t = 0)]
        holdout: usize,
        /// Also calibrate two halves apart and compare their projections.
        #[arg(long)]
        cross_validate: bool,
        /// Images.
        images: Vec<PathBuf>,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo {
            rig,
            out,
            seed,
            frames,
            trials,
        } => cli::demo::run(&rig, &out, seed, frames, trials),
        Command::Rig { rig, json } => describe_rig(&rig, json),
        Command::Captures { manifest, decode } => describe_captures(&manifest, decode),
        Command::Detect {
            board,
            charuco,
            square,
            marker,
            dictionary,
            captures,
            json,
            overlay,
            true_corners,
            images,
        } => {
            if let (Some(t), Some(c)) = (&true_corners, &captures) {
                return cli::detect::print_true_corners(c, t);
            }
            let spec = match (board, charuco) {
                (Some(b), None) => Some(cli::calibrate::parse_board(&b, square)?),
                (None, Some(c)) => {
                    let (x, y) = c
                        .split_once(['x', 'X'])
                        .with_context(|| format!("--charuco {c}: expected SQUARES_XxSQUARES_Y"))?;
                    let spec = tagan::board::BoardSpec::Charuco {
                        squares_x: x.parse().with_context(|| format!("--charuco {c}"))?,
                        squares_y: y.parse().with_context(|| format!("--charuco {c}"))?,
                        square_m: square,
                        marker_m: marker,
                        dictionary,
                    };
                    spec.validate().with_context(|| format!("--charuco {c}"))?;
                    Some(spec)
                }
                (None, None) => None,
                (Some(_), Some(_)) => anyhow::bail!("give --board or --charuco, not both"),
            };
            let all_read = cli::detect::run(
                spec.as_ref(),
                captures.as_deref(),
                &images,
                json,
                overlay.as_deref(),
            )?;
            anyhow::ensure!(
                all_read,
                "some images could not be read (see the list above)"
            );
            Ok(())
        }
        Command::Calibrate(a) => match a.images {
            Some(CalibrateImages::Camera {
                board,
                square,
                model,
                json,
                out,
                holdout,
                cross_validate,
                images,
            }) => cli::calibrate::run_images(
                &cli::calibrate::parse_board(&board, square)?,
                cli::calibrate::parse_model(&model)?,
                &images,
                json,
                out.as_deref(),
                &cli::calibrate::Checks {
                    holdout,
                    cross_validate,
                },
            ),
            None => {
                let Some(captures) = a.captures else {
                    anyhow::bail!("give --captures MANIFEST, or `calibrate camera ... IMAGE...`");
                };
                cli::calibrate::run(&cli::calibrate::Args {
                    captures,
                    out: a.out,
                    model: a
                        .model
                        .as_deref()
                        .map(cli::calibrate::parse_model)
                        .transpose()?,
                    cameras: a.cameras,
                    json: a.json,
                    joint_offsets: a.joint_offsets,
                    hand_eye: cli::calibrate::parse_hand_eye(&a.hand_eye)?,
                    true_corners: a.true_corners,
                    corner_noise: a.corner_noise,
                    checks: cli::calibrate::Checks {
                        holdout: a.holdout,
                        cross_validate: a.cross_validate,
                    },
                })
            }
        },
        Command::Validate {
            bundle,
            captures,
            json,
            report,
            true_corners,
            corner_noise,
        } => cli::validate::run(
            &bundle,
            &captures,
            json,
            report.as_deref(),
            true_corners.as_deref(),
            corner_noise,
        )
        .map(|_| ()),
        Command::Diff { a, b, json } => cli::validate::diff(&a, &b, json),
        Command::Gui {
            rig,
            captures,
            bundle,
        } => Ok(tagan::workbench::run_gui(Some(rig), captures, bundle)?),
        Command::Catch {
            rig,
            bundle,
            nominal,
            truth,
            trials,
            seed,
            freeze_kf_after_convergence,
            no_servo,
            json,
            plot,
            hand_frame_loss,
            paper,
        } => cli::catch::run(&cli::catch::Args {
            hand_frame_loss,
            paper,
            rig,
            bundle,
            nominal,
            truth,
            trials,
            seed,
            freeze: freeze_kf_after_convergence,
            no_servo,
            json,
            plot,
        }),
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
    Ok(())
}
