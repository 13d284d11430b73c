//! Planning the arm poses of a synthetic capture set: hand-session frames
//! aimed at each hand camera and image region, stereo-session frames showing
//! the tool board to the external pair, and which cameras see the whole board.

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector2};
use rand::Rng;

use super::{Instance, SynthError};
use crate::board::Mount;
use crate::geometry::{Iso3, Vec3, basis_around, look_rotation};
use crate::kinematics::IkOptions;
use crate::rig::{CameraKind, Rig};

/// One planned frame.
pub(super) struct PlannedFrame {
    pub(super) q: Vec<f64>,
    pub(super) target: usize,
    /// (camera index, cam_from_board) of every camera that sees the whole board.
    pub(super) views: Vec<(usize, Iso3)>,
}

pub use crate::rig::sees_whole_board;

fn ik_options(rig: &Rig) -> IkOptions {
    IkOptions {
        posture: Some(rig.home_joints.clone()),
        ..IkOptions::default()
    }
}

/// A unit vector within `max_tilt` of `axis` (area-uniform on the cap).
fn tilted(axis: &Vec3, max_tilt: f64, rng: &mut impl Rng) -> Vec3 {
    let cos_max = max_tilt.cos();
    let c = rng.random_range(cos_max..1.0);
    let s = (1.0 - c * c).max(0.0).sqrt();
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    let a = axis.normalize();
    let (u, v) = basis_around(&a);
    a * c + (u * phi.cos() + v * phi.sin()) * s
}

/// A hand-session frame aimed at camera `aim`: the camera looks at the world
/// board from 7-16 px squares, tilted up to 45 deg, any roll, with the
/// board's centre in image region `region` (0..9, row-major 3x3), as a
/// careful operator covers the whole image over a session (the distortion
/// is only known where corners were seen). Regions near the border that
/// cannot hold the whole board drift towards the centre.
pub(super) fn plan_hand_frame(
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
    let externals = rig.camera_indices(CameraKind::External);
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

/// Cameras of the target's group that see the whole board at joints `q`.
pub(super) fn visible_views(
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

/// Plans every frame of a capture set: `frames - n_stereo` hand-session
/// frames on the world target (aimed at the hand cameras in turn, the image
/// regions in an order that spreads a few views over the image), then the
/// stereo-session frames on the tool target.
pub(super) fn plan_frames(
    rig: &Rig,
    inst: &Instance,
    world_t: Option<usize>,
    tool_t: Option<usize>,
    frames: usize,
    stereo_fraction: f64,
    rng: &mut impl Rng,
) -> Result<Vec<PlannedFrame>, SynthError> {
    let n_stereo = match (world_t, tool_t) {
        (Some(_), Some(_)) => ((frames as f64) * stereo_fraction).round() as usize,
        (None, Some(_)) => frames,
        _ => 0,
    };
    let n_hand = frames.saturating_sub(n_stereo);
    let mut planned = Vec::with_capacity(frames);
    let hand_cams = rig.camera_indices(CameraKind::Hand);
    if let Some(t) = world_t {
        for k in 0..n_hand {
            if hand_cams.is_empty() {
                break;
            }
            let aim = hand_cams[k % hand_cams.len()];
            // Regions in an order that spreads a few views over the image.
            const REGION_ORDER: [usize; 9] = [0, 8, 2, 6, 4, 1, 7, 3, 5];
            let region = REGION_ORDER[(k / hand_cams.len()) % 9];
            planned.push(plan_hand_frame(rig, inst, t, aim, region, rng)?);
        }
    }
    if let Some(t) = tool_t {
        for _ in 0..n_stereo {
            planned.push(plan_stereo_frame(rig, inst, t, rng)?);
        }
    }
    Ok(planned)
}
