//! The synthetic instance: the rig's nominal calibration perturbed into a
//! plausible ground truth, read back as poses and lenses, and the true
//! corners a perfect detector would report.

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector2, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::SynthError;
use crate::board::Mount;
use crate::bundle::Bundle;
use crate::camera::CameraModel;
use crate::geometry::{Iso3, PoseRecord, perturb_left};
use crate::rig::{CameraKind, Rig};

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

pub(super) fn gauss(rng: &mut impl Rng) -> f64 {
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
    /// Per rig target: its true bow `[w_x, w_y]` (m; flat: 0).
    pub bows: Vec<[f64; 2]>,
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
        let bows = rig
            .targets
            .iter()
            .map(|t| truth.target_warp(&t.name).map_or([0.0; 2], |w| w.sag_m))
            .collect();
        Ok(Instance {
            cameras,
            targets,
            bows,
        })
    }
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
            let corners = projected_corners(
                &model,
                &cam_from_board,
                &board.spec,
                inst.bows[ti],
                noise_px,
                &mut rng,
            );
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

/// The corners of `board` a perfect detector finds in camera `model` at
/// `cam_from_board`, the board bowed by `bow` (m, the renderer's surface):
/// every corner projected inside the image, with Gaussian noise of
/// `noise_px` per axis, weight 1.
pub(super) fn projected_corners(
    model: &CameraModel,
    cam_from_board: &Iso3,
    board: &crate::board::BoardSpec,
    bow: [f64; 2],
    noise_px: f64,
    rng: &mut impl Rng,
) -> Vec<(usize, Vector2<f64>, f64)> {
    let (cols, rows) = board.inner_corners();
    let surface = super::render::Checkerboard {
        cols,
        rows,
        square_m: board.square_m(),
        margin_squares: 0.0,
    };
    board
        .corners()
        .iter()
        .enumerate()
        .filter_map(|(id, p)| {
            let p = p + nalgebra::Vector3::z() * surface.bow_height(bow, p.x, p.y);
            let uv = model.project(&(cam_from_board * Point3::from(p)).coords)?;
            model.in_image(&uv, 0.0).then(|| {
                let n = Vector2::new(gauss(rng), gauss(rng)) * noise_px;
                (id, uv + n, 1.0)
            })
        })
        .collect()
}
