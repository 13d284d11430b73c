//! `tagan calibrate`: intrinsics and stereo of a plain capture set, or the
//! whole rig (kinematic bundle adjustment) when the set names a rig and
//! its frames carry joint angles.
//!
//! This file holds the arguments and picks the route; [`whole_rig`] and
//! [`plain`] are the two routes, [`summary`] what they report.

mod plain;
mod summary;
mod whole_rig;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use tagan::board::BoardSpec;
use tagan::bundle::{Bundle, Verdict};
use tagan::capture::CaptureSet;
use tagan::rig::Rig;

use super::corners::{detect_set, report_failures, true_set};
use super::values::{HandEyeArg, positive_px};
use summary::Checks;
use tagan::calibrate::rig_solve::KinematicModel;
use tagan::camera::LensModel;

/// Parses `COLSxROWS`.
pub fn parse_board(s: &str, square: f64) -> Result<BoardSpec> {
    let (c, r) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--board {s}: expected COLSxROWS inner corners, e.g. 9x6"))?;
    let cols: usize = c
        .trim()
        .parse()
        .with_context(|| format!("--board {s}: columns"))?;
    let rows: usize = r
        .trim()
        .parse()
        .with_context(|| format!("--board {s}: rows"))?;
    let b = BoardSpec::Checkerboard {
        cols,
        rows,
        square_m: square,
    };
    b.validate()
        .with_context(|| format!("--board {s} --square {square}"))?;
    Ok(b)
}

/// `--corner-weights`: how the solvers weigh corners.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CornerWeightsArg {
    /// Every corner alike.
    Equal,
    /// By the detector's per-corner standard deviation.
    Detector,
}

impl From<CornerWeightsArg> for tagan::calibrate::CornerWeights {
    fn from(a: CornerWeightsArg) -> Self {
        match a {
            CornerWeightsArg::Equal => Self::Equal,
            CornerWeightsArg::Detector => Self::FromDetector,
        }
    }
}

/// Arguments of `tagan calibrate`.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub images: Option<CalibrateImages>,
    /// The capture set.
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// Write the bundle here (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Exit with code 3 (result not usable) when a camera's reprojection
    /// RMS is above this many pixels; an unsolved camera always does.
    #[arg(long, value_parser = positive_px)]
    pub max_rms: Option<f64>,
    /// Lens model: `auto` (each camera's chosen by k-fold held-out
    /// prediction on its own views: the default for a plain set; a rig set
    /// keeps the rig's models unless given `auto`), or one of brown5,
    /// kannala-brandt, opencv8, double-sphere, eucm.
    #[arg(long, value_parser = lens_arg)]
    pub model: Option<LensArg>,
    /// The boards' bow (mrcal's two-parameter warp, solved with each
    /// camera's lens and, in a rig solve, jointly per target): auto (the
    /// default: where held-out prediction says it helps), on, off.
    #[arg(long, value_enum)]
    pub board_warp: Option<BoardWarpArg>,
    /// How corners are weighed: detector (1 / sigma_px^2 from each corner's
    /// saddle fit) or equal (OpenCV's objective).
    #[arg(long, value_enum, default_value_t = CornerWeightsArg::Detector)]
    pub corner_weights: CornerWeightsArg,
    /// Only these cameras (comma separated).
    #[arg(long, value_delimiter = ',')]
    pub cameras: Option<Vec<String>>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Kinematic error model of the arm (rig calibration): rigid or
    /// joint-offsets. Default: both are fitted and the one that predicts
    /// held-out frames best is used.
    #[arg(long)]
    pub kinematics: Option<KinematicModel>,
    /// The same as `--kinematics joint-offsets`.
    #[arg(long, conflicts_with = "kinematics")]
    pub joint_offsets: bool,
    /// Folds of the cross-validation over frames that picks the kinematic
    /// model (default 12; with a named model 0, i.e. no cross-validation).
    #[arg(long)]
    pub cv_folds: Option<usize>,
    /// Hold these cameras' lenses at the rig's values (factory
    /// intrinsics): camera names, or `all` (rig calibration).
    #[arg(long, value_delimiter = ',')]
    pub fix_lens: Vec<String>,
    /// Hold single lens parameters at the rig's values: PARAM (every camera
    /// that has it) or CAMERA:PARAM, e.g. `--fix k3` (rig calibration).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Solve each camera's time offset between its image stamps and the
    /// joint trajectory (rig calibration of a moving-arm capture set: needs
    /// `joint_trajectory` and image stamps in the manifest).
    #[arg(long)]
    pub time_offsets: bool,
    /// Hand-eye start: park, tsai, daniilidis, or nominal (the rig's CAD mounting).
    #[arg(long, default_value = "park")]
    pub hand_eye: HandEyeArg,
    /// Diagnostic: the true corners of this synthetic truth instead of detection.
    #[arg(long)]
    pub true_corners: Option<PathBuf>,
    /// Noise added to --true-corners, px.
    #[arg(long, default_value_t = 0.1)]
    pub corner_noise: f64,
    /// Also K-fold held-out prediction: K contiguous folds of the views,
    /// each fitted on the others (plain sets).
    #[arg(long, default_value_t = 0)]
    pub holdout: usize,
    /// Also calibrate two halves apart and compare their projections (plain sets).
    #[arg(long)]
    pub cross_validate: bool,
}

/// The subcommands of `tagan calibrate`.
#[derive(clap::Subcommand)]
pub enum CalibrateImages {
    /// One camera from a folder of plain images.
    Camera(CameraArgs),
}

/// Arguments of `tagan calibrate camera`.
#[derive(clap::Args)]
pub struct CameraArgs {
    /// Checkerboard inner corners, COLSxROWS.
    #[arg(long)]
    pub board: String,
    /// Square side, metres.
    #[arg(long)]
    pub square: f64,
    /// Lens model: `auto` (each candidate fitted on --folds contiguous
    /// folds of the views, the smallest median held-out RMS wins, a model
    /// with fewer parameters within 1 % of it winning), or one of brown5,
    /// kannala-brandt, opencv8, double-sphere, eucm.
    #[arg(long, default_value = "auto", value_parser = lens_arg)]
    pub model: LensArg,
    /// Folds of the views for `--model auto` and `--board-warp auto`.
    #[arg(long, default_value_t = tagan::calibrate::lens_select::DEFAULT_FOLDS)]
    pub folds: usize,
    /// The board's bow (mrcal's two-parameter warp: a sag along each board
    /// axis, solved with the lens): `auto` solves it where the held-out
    /// views say it helps (more than 1 % lower median RMS), `on`, `off`.
    #[arg(long, value_enum, default_value_t = BoardWarpArg::Auto)]
    pub board_warp: BoardWarpArg,
    /// How corners are weighed: detector (1 / sigma_px^2 from each corner's
    /// saddle fit) or equal (OpenCV's objective).
    #[arg(long, value_enum, default_value_t = CornerWeightsArg::Detector)]
    pub corner_weights: CornerWeightsArg,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Write a bundle here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Exit with code 3 (result not usable) when a camera's reprojection
    /// RMS is above this many pixels; an unsolved camera always does.
    #[arg(long, value_parser = positive_px)]
    pub max_rms: Option<f64>,
    /// Also K-fold held-out prediction: K contiguous folds of the views,
    /// each fitted on the others.
    #[arg(long, default_value_t = 0)]
    pub holdout: usize,
    /// Also calibrate two halves apart and compare their projections.
    #[arg(long)]
    pub cross_validate: bool,
    /// Images.
    pub images: Vec<PathBuf>,
}

/// `--board-warp` of `calibrate camera`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BoardWarpArg {
    /// Solved where held-out prediction says it helps.
    Auto,
    /// Always solved.
    On,
    /// The board is flat.
    Off,
}

/// `--model` of `calibrate camera`: chosen by prediction, or named.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LensArg {
    /// Chosen by k-fold held-out prediction.
    Auto,
    /// This model.
    Named(LensModel),
}

fn lens_arg(s: &str) -> Result<LensArg, String> {
    if s == "auto" {
        return Ok(LensArg::Auto);
    }
    s.parse::<LensModel>()
        .map(LensArg::Named)
        .map_err(|e| format!("{e} (or auto)"))
}

impl CalibrateArgs {
    /// The kinematic model the user named, if any.
    fn named_kinematics(&self) -> Option<KinematicModel> {
        self.kinematics
            .or(self.joint_offsets.then_some(KinematicModel::JointOffsets))
    }

    /// Whether any option only a rig calibration can use was given.
    fn rig_only_options(&self) -> Option<&'static str> {
        if self.named_kinematics().is_some() {
            Some("--kinematics / --joint-offsets")
        } else if self.cv_folds.is_some() {
            Some("--cv-folds")
        } else if !self.fix_lens.is_empty() || !self.fix.is_empty() {
            Some("--fix-lens / --fix")
        } else if self.time_offsets {
            Some("--time-offsets")
        } else {
            None
        }
    }

    /// The checks `--holdout` and `--cross-validate` ask for.
    fn checks(&self) -> Checks {
        Checks {
            holdout: self.holdout,
            cross_validate: self.cross_validate,
        }
    }
}

impl CameraArgs {
    /// The checks `--holdout` and `--cross-validate` ask for.
    fn checks(&self) -> Checks {
        Checks {
            holdout: self.holdout,
            cross_validate: self.cross_validate,
        }
    }
}

/// Runs `tagan calibrate camera ...` or `tagan calibrate --captures ...`.
pub fn run(args: &CalibrateArgs) -> Result<Verdict> {
    match &args.images {
        Some(CalibrateImages::Camera(c)) => plain::run_images(c),
        None => {
            let Some(captures) = &args.captures else {
                bail!("give --captures MANIFEST, or `calibrate camera ... IMAGE...`");
            };
            run_captures(args, captures)
        }
    }
}

/// Runs `tagan calibrate --captures ...`.
fn run_captures(args: &CalibrateArgs, captures: &Path) -> Result<Verdict> {
    let set = CaptureSet::load(captures)?;
    if args.time_offsets && set.trajectory.is_none() {
        bail!(
            "--time-offsets: capture set {} has no joint trajectory (`joint_trajectory:` in the manifest) to time the images against",
            captures.display()
        );
    }
    let rig = match &set.rig {
        Some(dir) => Some(Rig::load(dir).with_context(|| {
            format!(
                "loading the rig the capture set {} names",
                captures.display()
            )
        })?),
        None => None,
    };
    let found = match (&args.true_corners, &rig) {
        (Some(t), Some(r)) => true_set(r, &set, &Bundle::load(t, r)?, args.corner_noise)?,
        (Some(_), None) => bail!("--true-corners needs a capture set that names its rig"),
        (None, _) => detect_set(&set)?,
    };
    report_failures(&found);
    let has_joints = set.frames.iter().any(|f| f.joints_for_solving().is_some());
    match rig {
        Some(rig) if has_joints => {
            whole_rig::calibrate_whole_rig(args, captures, &rig, &set, &found)
        }
        _ => {
            if let Some(flag) = args.rig_only_options() {
                bail!(
                    "{flag}: only for a rig calibration, and {} names no rig or has no joint angles",
                    captures.display()
                );
            }
            plain::calibrate_plain(args, &set, &found)
        }
    }
}
