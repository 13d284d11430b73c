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
//! seeded and deterministic. Occlusion of a board by the arm or the fingers
//! is not modelled.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector2, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use crate::board::{BoardSpec, Mount};
use crate::bundle::{Bundle, BundleError};
use crate::camera::CameraModel;
use crate::capture::{CameraEntry, FrameFile, ManifestFile, NamedBoard};
use crate::geometry::{Iso3, PoseRecord, Vec3, perturb_left};
use crate::kinematics::IkOptions;
use crate::render::{Checkerboard, ImageFormation, RayMap, render_board};
use crate::rig::{CameraKind, Rig};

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
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            frames: 40,
            stereo_fraction: 0.3,
            encoder_noise_rad: 0.0,
            supersampling: 4,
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

/// Perturbs the rig's nominal calibration into a plausible true instance:
/// about 2 mm and 2 deg of mounting error per camera, focal length within
/// +-5 %, principal point and distortion errors; the target poses too.
pub fn perturbed_truth(rig: &Rig, seed: u64) -> Bundle {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7a67_616e_7472_7574);
    let mut truth = Bundle::nominal(rig);
    truth.provenance.method = "synthetic-truth".into();
    truth.provenance.notes = Some(format!("tagan synth instance, seed {seed}"));
    for cam in &rig.cameras {
        let pose = perturb_pose(&cam.parent_from_cam, 2e-3, 2f64.to_radians(), &mut rng);
        let model = perturb_lens(&cam.model, &mut rng);
        truth.set_camera(&cam.name, &model, &pose);
        if let Some(c) = truth.cameras.iter_mut().find(|c| c.name == cam.name) {
            c.notes = vec!["synthetic ground truth".into()];
        }
    }
    for (t, rt) in truth.targets.iter_mut().zip(&rig.targets) {
        let pose = perturb_pose(&rt.parent_from_board, 3e-3, 1f64.to_radians(), &mut rng);
        t.parent_from_board = PoseRecord::from_iso(&pose);
    }
    truth.refresh_stereo(rig);
    truth
}

/// A random rigid perturbation with RMS translation `trans_m` and RMS
/// rotation angle `rot_rad`.
fn perturb_pose(pose: &Iso3, trans_m: f64, rot_rad: f64, rng: &mut impl Rng) -> Iso3 {
    let (st, sr) = (trans_m / 3f64.sqrt(), rot_rad / 3f64.sqrt());
    let delta = Vector6::from_fn(|i, _| {
        if i < 3 {
            st * gauss(rng)
        } else {
            sr * gauss(rng)
        }
    });
    // Perturb in the camera's own frame: a mounting error of the part.
    let local = perturb_left(&Iso3::identity(), &delta);
    pose * local
}

fn gauss(rng: &mut impl Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// Lens errors: common focal scale within +-5 %, aspect +-0.3 %, principal
/// point ~3 px, distortion coefficients ~15 % plus a small absolute term;
/// resampled until the radial mapping stays monotonic over the image.
fn perturb_lens(nominal: &CameraModel, rng: &mut impl Rng) -> CameraModel {
    for _ in 0..100 {
        let scale = 1.0 + rng.random_range(-0.05..0.05);
        let aspect = 1.0 + rng.random_range(-0.003..0.003);
        let mut p = *nominal;
        p.params[0] = nominal.fx() * scale;
        p.params[1] = nominal.fy() * scale * aspect;
        p.params[2] = nominal.cx() + 3.0 * gauss(rng);
        p.params[3] = nominal.cy() + 3.0 * gauss(rng);
        let nd = nominal.lens.num_distortion();
        let names = nominal.lens.distortion_names();
        for k in 0..nd {
            let v = nominal.params[4 + k];
            let tangential = names.get(k).is_some_and(|s| s.starts_with('p'));
            p.params[4 + k] = if tangential {
                v + 5e-4 * gauss(rng)
            } else {
                v * (1.0 + 0.15 * gauss(rng)) + 0.005 * gauss(rng)
            };
        }
        if p.radial_distortion_is_monotonic().is_ok() {
            return p;
        }
    }
    *nominal
}

/// The true calibration as poses and lenses, for rendering and checks.
pub struct Instance {
    /// Per rig camera: true lens and `parent_from_cam`.
    pub cameras: Vec<(CameraModel, Iso3)>,
    /// Per rig target: true `parent_from_board`.
    pub targets: Vec<Iso3>,
}

impl Instance {
    /// Reads the instance out of a truth bundle (validated against the rig).
    pub fn from_bundle(rig: &Rig, truth: &Bundle) -> Result<Instance, SynthError> {
        let mut cameras = Vec::with_capacity(rig.cameras.len());
        for c in &rig.cameras {
            let cc = truth.calibrated_camera(rig, &c.name)?;
            cameras.push((cc.model, cc.parent_from_cam));
        }
        let mut targets = Vec::with_capacity(rig.targets.len());
        for t in &rig.targets {
            let bt = truth
                .targets
                .iter()
                .find(|b| b.name == t.name)
                .ok_or_else(|| SynthError::Rig {
                    rig: rig.name.clone(),
                    message: format!("truth bundle has no pose for target `{}`", t.name),
                })?;
            targets.push(bt.parent_from_board.to_iso().map_err(|e| SynthError::Rig {
                rig: rig.name.clone(),
                message: format!("target `{}`: {e}", t.name),
            })?);
        }
        Ok(Instance { cameras, targets })
    }
}

/// One planned frame.
struct PlannedFrame {
    q: Vec<f64>,
    target: usize,
    /// (camera index, cam_from_board) of every camera that sees the whole board.
    views: Vec<(usize, Iso3)>,
}

/// Renders a synthetic capture set of `rig` into `out_dir`.
///
/// With `truth = None` a new instance is drawn from `opts.seed` and written
/// as `out_dir/truth.yaml`; with `Some(bundle)` that instance is reused (new
/// arm poses from the seed), for held-out validation.
pub fn synthesize(
    rig: &Rig,
    truth: Option<(&Bundle, &Path)>,
    out_dir: &Path,
    opts: &SynthOptions,
) -> Result<SynthSummary, SynthError> {
    let start = Instant::now();
    let world_t = rig.targets.iter().position(|t| t.mount == Mount::World);
    let tool_t = rig.targets.iter().position(|t| t.mount == Mount::Tool);
    if world_t.is_none() && tool_t.is_none() {
        return Err(SynthError::Rig {
            rig: rig.name.clone(),
            message: "no calibration targets in rig.yaml (`targets:`)".into(),
        });
    }
    let write_err = |path: &Path, e: &dyn std::fmt::Display| SynthError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(out_dir.join("images")).map_err(|e| write_err(out_dir, &e))?;

    let (truth_bundle, truth_path) = match truth {
        Some((b, p)) => (b.clone(), p.to_path_buf()),
        None => {
            let b = perturbed_truth(rig, opts.seed);
            let p = out_dir.join("truth.yaml");
            b.write(&p)?;
            (b, p)
        }
    };
    let inst = Instance::from_bundle(rig, &truth_bundle)?;

    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5eed);
    let n_stereo = match (world_t, tool_t) {
        (Some(_), Some(_)) => ((opts.frames as f64) * opts.stereo_fraction).round() as usize,
        (None, Some(_)) => opts.frames,
        _ => 0,
    };
    let n_hand = opts.frames.saturating_sub(n_stereo);
    let mut planned = Vec::with_capacity(opts.frames);
    let hand_cams: Vec<usize> = rig
        .cameras
        .iter()
        .enumerate()
        .filter(|(_, c)| c.kind == CameraKind::Hand)
        .map(|(i, _)| i)
        .collect();
    if let Some(t) = world_t {
        for k in 0..n_hand {
            if hand_cams.is_empty() {
                break;
            }
            let aim = hand_cams[k % hand_cams.len()];
            // Regions in an order that spreads a few views over the image.
            const REGION_ORDER: [usize; 9] = [0, 8, 2, 6, 4, 1, 7, 3, 5];
            let region = REGION_ORDER[(k / hand_cams.len()) % 9];
            planned.push(plan_hand_frame(rig, &inst, t, aim, region, &mut rng)?);
        }
    }
    if let Some(t) = tool_t {
        for _ in 0..n_stereo {
            planned.push(plan_stereo_frame(rig, &inst, t, &mut rng)?);
        }
    }

    // Ray maps of the true lenses, once per camera that is imaged.
    let used: Vec<bool> = (0..rig.cameras.len())
        .map(|i| planned.iter().any(|f| f.views.iter().any(|(c, _)| *c == i)))
        .collect();
    let ray_maps: Vec<Option<RayMap>> = inst
        .cameras
        .iter()
        .enumerate()
        .map(|(i, (model, _))| {
            used[i].then(|| {
                let m = *model;
                RayMap::new(
                    model.width,
                    model.height,
                    opts.supersampling,
                    move |u, v| {
                        m.unproject(&Vector2::new(u, v))
                            .ok()
                            .map(|r| [r.x, r.y, r.z])
                    },
                )
            })
        })
        .collect();

    // Render every (frame, camera) image in parallel, each with its own seed.
    let jobs: Vec<(usize, usize, Iso3)> = planned
        .iter()
        .enumerate()
        .flat_map(|(k, f)| f.views.iter().map(move |(c, pose)| (k, *c, *pose)))
        .collect();
    let image_names: Vec<String> = jobs
        .par_iter()
        .map(|(k, c, cam_from_board)| {
            let target = &rig.targets[planned[*k].target];
            let cam = &rig.cameras[*c];
            let name = format!("images/f{k:03}_{}.png", cam.name);
            let path = out_dir.join(&name);
            let mut img_rng = ChaCha8Rng::seed_from_u64(
                opts.seed ^ ((*k as u64) << 32) ^ (*c as u64).wrapping_mul(0x1000_0001),
            );
            let formation = formation_for(cam.kind, cam.bayer, &mut img_rng);
            let board = checkerboard_of(&target.board);
            let Some(rays) = ray_maps[*c].as_ref() else {
                return Err(write_err(
                    &path,
                    &"internal: no ray map for an imaged camera",
                ));
            };
            let img = render_board(&board, cam_from_board, rays, &formation, &mut img_rng);
            let mut bytes = Vec::new();
            img.write_to(
                &mut std::io::Cursor::new(&mut bytes),
                image::ImageFormat::Png,
            )
            .map_err(|e| write_err(&path, &e))?;
            crate::fsutil::write_atomic(&path, &bytes).map_err(|e| write_err(&path, &e))?;
            Ok(name)
        })
        .collect::<Result<_, _>>()?;

    // The manifest.
    let mut frames: Vec<FrameFile> = planned
        .iter()
        .map(|f| {
            let measured = (opts.encoder_noise_rad > 0.0).then(|| {
                f.q.iter()
                    .map(|q| q + opts.encoder_noise_rad * gauss(&mut rng))
                    .collect::<Vec<_>>()
            });
            FrameFile {
                joints: Some(f.q.clone()),
                joints_measured: measured,
                images: BTreeMap::new(),
            }
        })
        .collect();
    for ((k, c, _), name) in jobs.iter().zip(&image_names) {
        frames[*k]
            .images
            .insert(rig.cameras[*c].name.clone(), name.clone());
    }
    let boards: Vec<NamedBoard> = rig
        .targets
        .iter()
        .map(|t| NamedBoard {
            name: t.name.clone(),
            mount: t.mount,
            spec: t.board.clone(),
        })
        .collect();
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
    let manifest = ManifestFile {
        board: None,
        boards: Some(boards),
        rig: Some(relative_path(out_dir, &rig.dir)),
        cameras,
        frames,
    };
    let manifest_path = out_dir.join("captures.yaml");
    manifest
        .write(&manifest_path)
        .map_err(|e| write_err(&manifest_path, &e))?;

    let images_per_camera = rig
        .cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            (
                c.name.clone(),
                jobs.iter().filter(|(_, ci, _)| *ci == i).count(),
            )
        })
        .collect();
    Ok(SynthSummary {
        truth_path,
        manifest_path,
        frames: planned.len(),
        images_per_camera,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn checkerboard_of(spec: &BoardSpec) -> Checkerboard {
    let (cols, rows) = spec.inner_corners();
    Checkerboard {
        cols,
        rows,
        square_m: spec.square_m(),
        margin_squares: 0.75,
    }
}

/// Image formation with per-image variation: blur 0.5-1.2 px, noise 1-3
/// grey levels, contrast and lighting.
fn formation_for(
    kind: CameraKind,
    bayer: Option<crate::render::BayerPattern>,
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

/// Pixels of all inner corners if the whole board is seen from its printed
/// side with every corner at least `margin` px inside the image.
pub fn sees_whole_board(
    model: &CameraModel,
    cam_from_board: &Iso3,
    board: &BoardSpec,
    margin: f64,
) -> Option<Vec<Vector2<f64>>> {
    // The printed side faces board -z: the camera centre must lie at z < 0.
    let cam_in_board = cam_from_board.inverse().translation.vector;
    if cam_in_board.z >= -1e-3 {
        return None;
    }
    // Check the outer squares' corners too, so the whole pattern is in view.
    let (cols, rows) = board.inner_corners();
    let s = board.square_m();
    let outer = [
        Vec3::new(-s, -s, 0.0),
        Vec3::new(cols as f64 * s, -s, 0.0),
        Vec3::new(-s, rows as f64 * s, 0.0),
        Vec3::new(cols as f64 * s, rows as f64 * s, 0.0),
    ];
    for p in outer {
        let pc = cam_from_board * Point3::from(p);
        let uv = model.project(&pc.coords)?;
        if !model.in_image(&uv, 0.0) {
            return None;
        }
    }
    board
        .corners()
        .iter()
        .map(|p| {
            let pc = cam_from_board * Point3::from(*p);
            let uv = model.project(&pc.coords)?;
            model.in_image(&uv, margin).then_some(uv)
        })
        .collect()
}

fn ik_options(rig: &Rig) -> IkOptions {
    IkOptions {
        posture: Some(rig.home_joints.clone()),
        ..IkOptions::default()
    }
}

/// Rotation whose z axis points along `forward` with a roll about it.
fn look_rotation(forward: &Vec3, roll: f64) -> UnitQuaternion<f64> {
    let z = forward.normalize();
    let hint = if z.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let x = hint.cross(&z).normalize();
    let y = z.cross(&x);
    let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
    let r = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
    r * UnitQuaternion::from_axis_angle(&Vec3::z_axis(), roll)
}

/// A unit vector within `max_tilt` of `axis` (area-uniform on the cap).
fn tilted(axis: &Vec3, max_tilt: f64, rng: &mut impl Rng) -> Vec3 {
    let cos_max = max_tilt.cos();
    let c = rng.random_range(cos_max..1.0);
    let s = (1.0 - c * c).max(0.0).sqrt();
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    let a = axis.normalize();
    let hint = if a.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = hint.cross(&a).normalize();
    let v = a.cross(&u);
    a * c + (u * phi.cos() + v * phi.sin()) * s
}

/// A hand-session frame aimed at camera `aim`: the camera looks at the world
/// board from 7-16 px squares, tilted up to 45 deg, any roll, with the
/// board's centre in image region `region` (0..9, row-major 3x3), as a
/// careful operator covers the whole image over a session (the distortion
/// is only known where corners were seen). Regions near the border that
/// cannot hold the whole board drift towards the centre.
fn plan_hand_frame(
    rig: &Rig,
    inst: &Instance,
    target: usize,
    aim: usize,
    region: usize,
    rng: &mut impl Rng,
) -> Result<PlannedFrame, SynthError> {
    let board = &rig.targets[target].board;
    let world_from_board = inst.targets[target];
    let (model, tool_from_cam) = inst.cameras[aim];
    let (cols, rows) = board.inner_corners();
    let s = board.square_m();
    let f = 0.5 * (model.fx() + model.fy());
    let centre = world_from_board * Point3::from(board.centre());
    let viewer_side = world_from_board.rotation * -Vec3::z();
    let mut seed = rig.home_joints.clone();
    for attempt in 0..400 {
        let square_px = rng.random_range(7.0..16.0);
        // Closer than this the board cannot fit (it may still not fit when rolled).
        let fit_x = f * (cols as f64 + 1.5) * s / (0.95 * model.width as f64);
        let fit_y = f * (rows as f64 + 1.5) * s / (0.95 * model.height as f64);
        let dist = (f * s / square_px).max(fit_x.min(fit_y));
        let dir = tilted(&viewer_side, 45f64.to_radians(), rng);
        let eye = centre.coords + dir * dist;
        // Where the board centre should land: the region's centre, jittered,
        // drifting to the image centre as attempts fail.
        let (w, h) = (model.width as f64, model.height as f64);
        let drift = (attempt as f64 / 300.0).min(1.0);
        let want = Vector2::new(
            w * ((region % 3) as f64 * 2.0 + 1.0) / 6.0 + rng.random_range(-w / 12.0..w / 12.0),
            h * ((region / 3 % 3) as f64 * 2.0 + 1.0) / 6.0 + rng.random_range(-h / 12.0..h / 12.0),
        );
        let want = want * (1.0 - drift) + Vector2::new(model.cx(), model.cy()) * drift;
        let Ok(ray) = model.unproject(&want) else {
            continue;
        };
        let look_at_centre = look_rotation(
            &(centre.coords - eye),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        // Turn the camera so that the ray through `want` points at the
        // board centre.
        let rot = look_at_centre
            * UnitQuaternion::rotation_between(&ray, &Vec3::z())
                .unwrap_or_else(UnitQuaternion::identity);
        let world_from_cam = Iso3::from_parts(Translation3::from(eye), rot);
        let world_from_tool = world_from_cam * tool_from_cam.inverse();
        // Keep the palm above the board plane.
        let tool_height = (world_from_tool.translation.vector - centre.coords).dot(&viewer_side);
        if tool_height < 0.08 {
            continue;
        }
        let Ok(sol) = rig.arm.inverse(&world_from_tool, &seed, &ik_options(rig)) else {
            if attempt % 20 == 19 {
                seed = rig.home_joints.clone();
            }
            continue;
        };
        let views = visible_views(rig, inst, target, &sol.q, Mount::World);
        if views.iter().any(|(c, _)| *c == aim) {
            return Ok(PlannedFrame {
                q: sol.q,
                target,
                views,
            });
        }
    }
    Err(SynthError::Unreachable(format!(
        "no reachable pose lets camera `{}` see the whole board `{}`",
        rig.cameras[aim].name, rig.targets[target].name
    )))
}

/// A stereo-session frame: the tool-carried board in the catch region,
/// facing the external pair within 40 deg.
fn plan_stereo_frame(
    rig: &Rig,
    inst: &Instance,
    target: usize,
    rng: &mut impl Rng,
) -> Result<PlannedFrame, SynthError> {
    let board = &rig.targets[target].board;
    let tool_from_board = inst.targets[target];
    let externals: Vec<usize> = rig
        .cameras
        .iter()
        .enumerate()
        .filter(|(_, c)| c.kind == CameraKind::External)
        .map(|(i, _)| i)
        .collect();
    if externals.is_empty() {
        return Err(SynthError::Rig {
            rig: rig.name.clone(),
            message: "a tool-carried target but no external cameras".into(),
        });
    }
    let mid = externals
        .iter()
        .map(|i| inst.cameras[*i].1.translation.vector)
        .sum::<Vec3>()
        / externals.len() as f64;
    let region = rig.catch_region.ok_or_else(|| SynthError::Rig {
        rig: rig.name.clone(),
        message: "a tool-carried target needs `catch_region` in rig.yaml".into(),
    })?;
    for _ in 0..400 {
        let p = Vec3::from_fn(|k, _| rng.random_range(region.min_m[k]..region.max_m[k]));
        let to_cams = (mid - p).normalize();
        // The printed side faces board -z, so board z points away from the cameras.
        let facing = tilted(&to_cams, 40f64.to_radians(), rng);
        let rot = look_rotation(&(-facing), rng.random_range(-0.6..0.6));
        let board_centre_offset = rot * board.centre();
        let world_from_board = Iso3::from_parts(Translation3::from(p - board_centre_offset), rot);
        let world_from_tool = world_from_board * tool_from_board.inverse();
        let Ok(sol) = rig
            .arm
            .inverse(&world_from_tool, &rig.home_joints, &ik_options(rig))
        else {
            continue;
        };
        let views = visible_views(rig, inst, target, &sol.q, Mount::Tool);
        if views.len() == externals.len() {
            return Ok(PlannedFrame {
                q: sol.q,
                target,
                views,
            });
        }
    }
    Err(SynthError::Unreachable(format!(
        "no reachable pose shows board `{}` to every external camera",
        rig.targets[target].name
    )))
}

/// The TRUE corners of every image of a capture set of `rig` made from
/// the instance `truth`, with Gaussian noise of `noise_px` per axis: the
/// detector's output for a perfect detector (tests, and calibration before
/// detection). Keyed by `(frame, capture camera)`; projected with the
/// frames' true joint angles.
pub fn true_corners(
    rig: &Rig,
    truth: &Bundle,
    set: &crate::capture::CaptureSet,
    noise_px: f64,
    seed: u64,
) -> Result<crate::calibrate::Detections, SynthError> {
    let inst = Instance::from_bundle(rig, truth)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xc0ffee);
    let mut out = BTreeMap::new();
    for (f, frame) in set.frames.iter().enumerate() {
        let Some(q) = frame.joints.as_deref() else {
            continue;
        };
        let world_from_tool = rig.arm.forward(q);
        for (&k, path) in &frame.images {
            let name = &set.cameras[k].name;
            let Some(ci) = rig.cameras.iter().position(|c| &c.name == name) else {
                continue;
            };
            let board = set.board_of(k);
            let Some(ti) = rig.targets.iter().position(|t| t.name == board.name) else {
                continue;
            };
            let world_from_board = match rig.targets[ti].mount {
                Mount::World => inst.targets[ti],
                Mount::Tool => world_from_tool * inst.targets[ti],
            };
            let (model, parent_from_cam) = inst.cameras[ci];
            let world_from_cam = match rig.cameras[ci].kind {
                CameraKind::Hand => world_from_tool * parent_from_cam,
                CameraKind::External => parent_from_cam,
            };
            let cam_from_board = world_from_cam.inverse() * world_from_board;
            let corners = board
                .spec
                .corners()
                .iter()
                .enumerate()
                .filter_map(|(id, p)| {
                    let uv = model.project(&(cam_from_board * Point3::from(*p)).coords)?;
                    model.in_image(&uv, 0.0).then(|| {
                        let n = Vector2::new(gauss(&mut rng), gauss(&mut rng)) * noise_px;
                        (id, uv + n, 1.0)
                    })
                })
                .collect();
            out.insert(
                (f, k),
                crate::calibrate::ViewCorners {
                    frame: f,
                    label: path.display().to_string(),
                    image_size: (model.width, model.height),
                    corners,
                },
            );
        }
    }
    Ok(out)
}

/// Cameras of the target's group that see the whole board at joints `q`.
fn visible_views(
    rig: &Rig,
    inst: &Instance,
    target: usize,
    q: &[f64],
    mount: Mount,
) -> Vec<(usize, Iso3)> {
    let t = &rig.targets[target];
    let world_from_tool = rig.arm.forward(q);
    let world_from_board = match mount {
        Mount::World => inst.targets[target],
        Mount::Tool => world_from_tool * inst.targets[target],
    };
    rig.cameras
        .iter()
        .enumerate()
        .filter(|(_, c)| t.cameras.contains(&c.name))
        .filter_map(|(i, c)| {
            let (model, parent_from_cam) = inst.cameras[i];
            let world_from_cam = match c.kind {
                CameraKind::Hand => world_from_tool * parent_from_cam,
                CameraKind::External => parent_from_cam,
            };
            let cam_from_board = world_from_cam.inverse() * world_from_board;
            sees_whole_board(&model, &cam_from_board, &t.board, 3.0).map(|_| (i, cam_from_board))
        })
        .collect()
}

/// `target` relative to `from_dir` (both made absolute), for manifests.
pub fn relative_path(from_dir: &Path, target: &Path) -> String {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (a, b) = (abs(from_dir), abs(target));
    let ac: Vec<_> = a.components().collect();
    let bc: Vec<_> = b.components().collect();
    let common = ac.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..ac.len() {
        out.push("..");
    }
    for c in &bc[common..] {
        out.push(c.as_os_str());
    }
    out.to_string_lossy().into_owned()
}
