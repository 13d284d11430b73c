//! Synthetic captures with known truth.
//!
//! A synthetic *instance* is a ground-truth calibration: the rig's nominal
//! values perturbed by realistic mounting and lens errors. From it, a capture
//! set is rendered as the real procedure would record it:
//!
//! * **hand session**: the arm moves the hand through poses above the fixed
//!   world board; every hand camera that sees the whole board gets an image;
//! * **stereo session**: a larger board is clipped in front of the palm and
//!   the arm presents it to the external pair at varied positions and tilts;
//!   every external camera that sees the whole board gets an image.
//!
//! Images go through the TRUE distorted lens (supersampled area coverage),
//! optical blur, vignetting, uneven lighting, sensor noise and 8-bit
//! quantisation; external cameras record a raw Bayer mosaic. Everything is
//! seeded and deterministic.
//!
//! With an arm speed (`arm_speed_rad_s > 0`) the session is recorded on a
//! moving arm ([`motion`]): the same poses and images, passed at speed,
//! each camera stamping its images with its own true time offset, the
//! joint states in `joints.csv` on their own clock. Occlusion of a board by the arm or the fingers
//! is not modelled.

pub mod capture_plan;
pub mod pose_file;
pub mod predict;
pub mod render;

mod motion;
mod plan;
mod truth;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

pub use self::plan::sees_whole_board;
use self::plan::{PlannedFrame, plan_frames};
use self::render::{Checkerboard, ImageFormation, RayMap, RenderOptions, render_board_with};
use self::truth::gauss;
pub use self::truth::{Instance, perturbed_truth, true_corners};
use crate::board::{BoardSpec, Mount};
use crate::bundle::{Bundle, BundleError};
use crate::capture::bayer::BayerPattern;
use crate::capture::{CameraEntry, FrameFile, ManifestFile, NamedBoard};
use crate::geometry::Iso3;
use crate::rig::{CameraKind, Rig, RigTarget};

/// Errors making a synthetic capture set.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The rig lacks something synthesis needs.
    #[error("rig {rig}: {message}")]
    Rig {
        /// Rig name.
        rig: String,
        /// What is missing.
        message: String,
    },
    /// A truth bundle could not be used.
    #[error(transparent)]
    Bundle(#[from] BundleError),
    /// Writing output failed.
    #[error("writing {path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// No reachable pose was found for a frame.
    #[error("could not find reachable arm poses: {0}")]
    Unreachable(String),
    /// Options that cannot be used together or at all.
    #[error("synth options: {0}")]
    Options(String),
    /// A target the renderer cannot draw; nothing is written.
    #[error(
        "synth cannot render {kind} target `{target}` yet (the renderer draws checkerboards only)"
    )]
    UnsupportedTarget {
        /// The target's name in the rig.
        target: String,
        /// Its board type, e.g. `ChArUco`.
        kind: String,
    },
}

/// Options of [`synthesize`].
#[derive(Debug, Clone)]
pub struct SynthOptions {
    /// Random seed (instance and poses).
    pub seed: u64,
    /// Number of frames (arm poses) in all.
    pub frames: usize,
    /// Fraction of frames in the stereo session.
    pub stereo_fraction: f64,
    /// Standard deviation of the encoder noise added to `joints_measured`,
    /// rad (0: no measured joints written).
    pub encoder_noise_rad: f64,
    /// Sub-pixel samples per axis for area coverage.
    pub supersampling: u32,
    /// Arm speed as each image is exposed, rad/s (norm over the joints);
    /// 0: the arm stands still at every pose (no joint trajectory).
    pub arm_speed_rad_s: f64,
    /// True time offsets, s, by camera name, `all` for every camera not
    /// named (moving sessions only; see [`motion`]).
    pub time_offsets_s: BTreeMap<String, f64>,
    /// Exactly these arm poses (joint vectors, arm order) of a hand session
    /// on the world target, e.g. from `tagan plan`'s poses file, instead of
    /// `frames` generated ones (no stereo session).
    pub poses: Option<Vec<Vec<f64>>>,
    /// The targets' true bow `[w_x, w_y]` (m, mrcal's two-parameter warp;
    /// written into the truth bundle, drawn by the renderer and the true
    /// corners). `[0, 0]`: flat boards.
    pub board_bow_m: [f64; 2],
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            frames: 40,
            stereo_fraction: 0.3,
            encoder_noise_rad: 0.0,
            supersampling: 4,
            arm_speed_rad_s: 0.0,
            time_offsets_s: BTreeMap::new(),
            poses: None,
            board_bow_m: [0.0; 2],
        }
    }
}

/// What [`synthesize`] made.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    /// The truth bundle written (`DIR/truth.yaml`) or reused.
    pub truth_path: PathBuf,
    /// The manifest written (`DIR/captures.yaml`).
    pub manifest_path: PathBuf,
    /// Frames written.
    pub frames: usize,
    /// Images per camera, in rig order.
    pub images_per_camera: Vec<(String, usize)>,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// The folder of a synthetic capture set that holds the copy of its rig.
pub const RIG_COPY: &str = "rig";

/// Renders a synthetic capture set of `rig` into `out_dir`.
///
/// With `truth = None` a new instance is drawn from `opts.seed` and written
/// as `out_dir/truth.yaml`; with `Some(bundle)` that instance is reused (new
/// arm poses from the seed), for held-out validation. A target the renderer
/// cannot draw (ChArUco) is refused before anything is written.
pub fn synthesize(
    rig: &Rig,
    truth: Option<(&Bundle, &Path)>,
    out_dir: &Path,
    opts: &SynthOptions,
) -> Result<SynthSummary, SynthError> {
    let start = Instant::now();
    let (world_t, tool_t) = session_targets(rig)?;
    let offsets = time_offsets(rig, truth.map(|(b, _)| b), opts)?;
    std::fs::create_dir_all(out_dir.join("images")).map_err(|e| write_err(out_dir, &e))?;
    let (truth_bundle, truth_path) = match truth {
        Some((b, p)) => (b.clone(), p.to_path_buf()),
        None => new_truth(rig, &offsets, out_dir, opts)?,
    };
    let inst = Instance::from_bundle(rig, &truth_bundle)?;

    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5eed);
    let planned = match &opts.poses {
        Some(poses) => given_frames(rig, &inst, world_t, poses)?,
        None => plan_frames(
            rig,
            &inst,
            world_t,
            tool_t,
            opts.frames,
            opts.stereo_fraction,
            &mut rng,
        )?,
    };
    // Every (frame, camera, cam_from_board) image, rendered in parallel.
    let jobs: Vec<(usize, usize, Iso3)> = planned
        .iter()
        .enumerate()
        .flat_map(|(k, f)| f.views.iter().map(move |(c, pose)| (k, *c, *pose)))
        .collect();
    let ray_maps = ray_maps(rig, &inst, &planned, opts.supersampling);
    let image_names = render_images(rig, &inst, &planned, &jobs, &ray_maps, out_dir, opts.seed)?;
    let mut frames = manifest_frames(
        rig,
        &planned,
        &jobs,
        &image_names,
        opts.encoder_noise_rad,
        &mut rng,
    );
    let trajectory = if opts.arm_speed_rad_s > 0.0 {
        Some(write_motion(
            rig,
            &planned,
            &offsets,
            &mut frames,
            out_dir,
            opts,
        )?)
    } else {
        None
    };
    let manifest_path = write_manifest(rig, frames, trajectory, out_dir)?;
    Ok(SynthSummary {
        truth_path,
        manifest_path,
        frames: planned.len(),
        images_per_camera: images_per_camera(rig, &jobs),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The rig's world (hand session) and tool (stereo session) targets; at
/// least one, each one the renderer can draw.
fn session_targets(rig: &Rig) -> Result<(Option<usize>, Option<usize>), SynthError> {
    let world_t = rig.targets.iter().position(|t| t.mount == Mount::World);
    let tool_t = rig.targets.iter().position(|t| t.mount == Mount::Tool);
    if world_t.is_none() && tool_t.is_none() {
        return Err(SynthError::Rig {
            rig: rig.name.clone(),
            message: "no calibration targets in rig.yaml (`targets:`)".into(),
        });
    }
    for t in [world_t, tool_t].into_iter().flatten() {
        checkerboard_of(&rig.targets[t])?;
    }
    Ok((world_t, tool_t))
}

/// A new true instance drawn from the seed (its boards bowed and its
/// cameras' clocks offset as `opts` asks), written as `out_dir/truth.yaml`.
fn new_truth(
    rig: &Rig,
    offsets: &[f64],
    out_dir: &Path,
    opts: &SynthOptions,
) -> Result<(Bundle, PathBuf), SynthError> {
    let mut b = perturbed_truth(rig, opts.seed);
    if opts.board_bow_m != [0.0; 2] {
        for t in &mut b.targets {
            t.board_warp = Some(crate::bundle::BoardWarp {
                sag_m: opts.board_bow_m,
                std_m: [0.0; 2],
            });
        }
    }
    if opts.arm_speed_rad_s > 0.0 {
        for (bc, dt) in b.cameras.iter_mut().zip(offsets) {
            bc.time_offset_s = Some(*dt);
        }
    }
    let p = out_dir.join("truth.yaml");
    b.write(&p)?;
    Ok((b, p))
}

/// How many images each rig camera got.
fn images_per_camera(rig: &Rig, jobs: &[(usize, usize, Iso3)]) -> Vec<(String, usize)> {
    rig.cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let n = jobs.iter().filter(|(_, ci, _)| *ci == i).count();
            (c.name.clone(), n)
        })
        .collect()
}

/// Hand-session frames at the given joint vectors: each within the joint
/// limits, on the world target, imaged by every camera that sees the whole
/// board.
fn given_frames(
    rig: &Rig,
    inst: &Instance,
    world_t: Option<usize>,
    poses: &[Vec<f64>],
) -> Result<Vec<PlannedFrame>, SynthError> {
    let Some(t) = world_t else {
        return Err(SynthError::Rig {
            rig: rig.name.clone(),
            message: "given poses need a world-mounted target".into(),
        });
    };
    if poses.is_empty() {
        return Err(SynthError::Options("no poses given".into()));
    }
    poses
        .iter()
        .enumerate()
        .map(|(k, q)| {
            rig.arm
                .check_joints(q)
                .map_err(|e| SynthError::Options(format!("pose {k}: {e}")))?;
            Ok(PlannedFrame {
                q: q.clone(),
                target: t,
                views: self::plan::visible_views(rig, inst, t, q, Mount::World),
            })
        })
        .collect()
}

fn write_err(path: &Path, e: &dyn std::fmt::Display) -> SynthError {
    SynthError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Ray maps of the true lenses, once per camera that is imaged.
fn ray_maps(
    rig: &Rig,
    inst: &Instance,
    planned: &[PlannedFrame],
    supersampling: u32,
) -> Vec<Option<RayMap>> {
    let used: Vec<bool> = (0..rig.cameras.len())
        .map(|i| planned.iter().any(|f| f.views.iter().any(|(c, _)| *c == i)))
        .collect();
    inst.cameras
        .iter()
        .enumerate()
        .map(|(i, (model, _))| {
            used[i].then(|| {
                let m = *model;
                RayMap::new(model.width, model.height, supersampling, move |u, v| {
                    m.unproject(&Vector2::new(u, v))
                        .ok()
                        .map(|r| [r.x, r.y, r.z])
                })
            })
        })
        .collect()
}

/// Renders and writes every `(frame, camera, cam_from_board)` job as
/// `images/fKKK_CAMERA.png`, in parallel, each image with its own seed;
/// returns the image names (relative to `out_dir`) in job order.
fn render_images(
    rig: &Rig,
    inst: &Instance,
    planned: &[PlannedFrame],
    jobs: &[(usize, usize, Iso3)],
    ray_maps: &[Option<RayMap>],
    out_dir: &Path,
    seed: u64,
) -> Result<Vec<String>, SynthError> {
    jobs.par_iter()
        .map(|(k, c, cam_from_board)| {
            let target = &rig.targets[planned[*k].target];
            let cam = &rig.cameras[*c];
            let name = format!("images/f{k:03}_{}.png", cam.name);
            let path = out_dir.join(&name);
            let mut img_rng = ChaCha8Rng::seed_from_u64(
                seed ^ ((*k as u64) << 32) ^ (*c as u64).wrapping_mul(0x1000_0001),
            );
            let formation = formation_for(cam.kind, cam.bayer, &mut img_rng);
            let board = checkerboard_of(target)?;
            let Some(rays) = ray_maps[*c].as_ref() else {
                return Err(write_err(
                    &path,
                    &"internal: no ray map for an imaged camera",
                ));
            };
            let options = RenderOptions {
                board_bow_m: inst.bows[planned[*k].target],
                ..RenderOptions::default()
            };
            let img = render_board_with(
                &board,
                cam_from_board,
                rays,
                &formation,
                &options,
                &mut img_rng,
            );
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .map_err(|e| write_err(&path, &e))?;
            crate::fsutil::write_atomic(&path, &bytes).map_err(|e| write_err(&path, &e))?;
            Ok(name)
        })
        .collect()
}

/// The manifest's frames: per frame the true joints (and, with
/// `encoder_noise_rad > 0`, noisy measured ones drawn from `rng`) and each
/// camera's image.
fn manifest_frames(
    rig: &Rig,
    planned: &[PlannedFrame],
    jobs: &[(usize, usize, Iso3)],
    image_names: &[String],
    encoder_noise_rad: f64,
    rng: &mut impl Rng,
) -> Vec<FrameFile> {
    let mut frames: Vec<FrameFile> = planned
        .iter()
        .map(|f| {
            let measured = (encoder_noise_rad > 0.0).then(|| {
                f.q.iter()
                    .map(|q| q + encoder_noise_rad * gauss(rng))
                    .collect::<Vec<_>>()
            });
            FrameFile {
                joints: Some(f.q.clone()),
                joints_measured: measured,
                images: BTreeMap::new(),
                ..FrameFile::default()
            }
        })
        .collect();
    for ((k, c, _), name) in jobs.iter().zip(image_names) {
        frames[*k]
            .images
            .insert(rig.cameras[*c].name.clone(), name.clone());
    }
    frames
}

/// The camera offsets of a session: `time_offsets_s` resolved per rig
/// camera (`all`, then each named camera), or a reused truth's. Offsets
/// need a moving arm; names must be rig cameras; values finite.
fn time_offsets(
    rig: &Rig,
    truth: Option<&Bundle>,
    opts: &SynthOptions,
) -> Result<Vec<f64>, SynthError> {
    let speed = opts.arm_speed_rad_s;
    if !(speed.is_finite() && speed >= 0.0) {
        return Err(SynthError::Options(format!(
            "arm speed {speed} rad/s is not a finite, non-negative speed"
        )));
    }
    let given = &opts.time_offsets_s;
    if speed == 0.0 && given.values().any(|v| *v != 0.0) {
        return Err(SynthError::Options(
            "time offsets need a moving arm (an arm speed > 0)".into(),
        ));
    }
    for (name, v) in given {
        if name != "all" && rig.camera(name).is_none() {
            return Err(SynthError::Options(format!(
                "time offset for `{name}`: rig {} has no such camera",
                rig.name
            )));
        }
        if !v.is_finite() {
            return Err(SynthError::Options(format!(
                "time offset for `{name}`: {v} is not finite"
            )));
        }
    }
    let all = given.get("all").copied().unwrap_or(0.0);
    Ok(rig
        .cameras
        .iter()
        .map(|c| {
            let reused = truth
                .and_then(|b| b.cameras.iter().find(|bc| bc.name == c.name))
                .and_then(|bc| bc.time_offset_s);
            reused
                .or_else(|| given.get(&c.name).copied())
                .unwrap_or(all)
        })
        .collect())
}

/// The joint-state file of a moving session.
const JOINTS_CSV: &str = "joints.csv";

/// A moving session ([`motion`]): writes `out_dir/joints.csv` (the joint
/// states on their own clock), and stamps every frame with its exposure
/// time and each camera's image with `t_k - dt_c`; the frames keep their
/// true joints, their measured ones come from the recording.
fn write_motion(
    rig: &Rig,
    planned: &[PlannedFrame],
    offsets: &[f64],
    frames: &mut [FrameFile],
    out_dir: &Path,
    opts: &SynthOptions,
) -> Result<String, SynthError> {
    let poses: Vec<Vec<f64>> = planned.iter().map(|f| f.q.clone()).collect();
    let motion = motion::Motion::new(&poses, opts.arm_speed_rad_s, opts.seed);
    let max_offset = offsets.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let rec = motion
        .record(
            rig.arm.joint_names(),
            max_offset,
            opts.encoder_noise_rad,
            opts.seed,
        )
        .map_err(|e| SynthError::Options(format!("the joint recording: {e}")))?;
    let path = out_dir.join(JOINTS_CSV);
    crate::fsutil::write_atomic(&path, rec.to_csv().as_bytes())
        .map_err(|e| write_err(&path, &e))?;
    for (f, t) in frames.iter_mut().zip(&motion.times_s) {
        f.joints_measured = None;
        f.time_s = Some(*t);
        f.image_times_s = f
            .images
            .keys()
            .filter_map(|name| {
                let c = rig.cameras.iter().position(|c| &c.name == name)?;
                Some((name.clone(), t - offsets[c]))
            })
            .collect();
    }
    Ok(JOINTS_CSV.into())
}

/// Writes the manifest `out_dir/captures.yaml`: the frames, the rig's
/// boards, each camera with its board and Bayer layout, and the joint
/// trajectory's file of a moving session.
fn write_manifest(
    rig: &Rig,
    frames: Vec<FrameFile>,
    joint_trajectory: Option<String>,
    out_dir: &Path,
) -> Result<PathBuf, SynthError> {
    let boards = NamedBoard::of_rig(rig);
    let cameras: Vec<CameraEntry> = rig
        .cameras
        .iter()
        .filter_map(|c| {
            let board = rig.targets.iter().find(|t| t.cameras.contains(&c.name))?;
            Some(CameraEntry::Detailed {
                name: c.name.clone(),
                board: Some(board.name.clone()),
                bayer: c.bayer,
            })
        })
        .collect();
    // The set carries a copy of its rig, so it can be moved as one folder.
    let rig_dir = out_dir.join(RIG_COPY);
    rig.write_to(&rig_dir)
        .map_err(|e| write_err(&rig_dir, &e))?;
    let manifest = ManifestFile {
        board: None,
        boards: Some(boards),
        rig: Some(RIG_COPY.into()),
        cameras,
        frames,
        joint_trajectory,
        joint_max_gap_ms: None,
    };
    let manifest_path = out_dir.join("captures.yaml");
    manifest
        .write(&manifest_path)
        .map_err(|e| write_err(&manifest_path, &e))?;
    Ok(manifest_path)
}

/// The renderer's board for a rig target. A ChArUco target is refused
/// rather than drawn as the plain chessboard it is not: the renderer draws
/// no ArUco markers, and the detector would not find it.
fn checkerboard_of(target: &RigTarget) -> Result<Checkerboard, SynthError> {
    if let BoardSpec::Charuco { .. } = target.board {
        return Err(SynthError::UnsupportedTarget {
            target: target.name.clone(),
            kind: "ChArUco".into(),
        });
    }
    let (cols, rows) = target.board.inner_corners();
    Ok(Checkerboard {
        cols,
        rows,
        square_m: target.board.square_m(),
        margin_squares: 0.75,
    })
}

/// Image formation with per-image variation: blur 0.5-1.2 px, noise 1-3
/// grey levels, contrast and lighting.
fn formation_for(
    kind: CameraKind,
    bayer: Option<BayerPattern>,
    rng: &mut impl Rng,
) -> ImageFormation {
    let black = rng.random_range(20.0..45.0);
    let white = rng.random_range(180.0..230.0);
    ImageFormation {
        blur_sigma_px: rng.random_range(0.5..1.2),
        vignetting: match kind {
            CameraKind::Hand => rng.random_range(0.2..0.4),
            CameraKind::External => rng.random_range(0.1..0.25),
        },
        noise_sigma: rng.random_range(1.0..3.0),
        shot_noise: 0.02,
        black_level: black,
        white_level: white,
        background_level: rng.random_range(70.0..150.0),
        illumination_gradient: rng.random_range(0.0..0.25),
        bayer,
        channel_gains: [0.62, 1.0, 0.78],
    }
}

#[cfg(test)]
mod tests;
