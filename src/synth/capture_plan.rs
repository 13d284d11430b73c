//! Capture planning: the arm poses of a hand session chosen, from a pool
//! of reachable aimed frames ([`super::plan`]), greedily for coverage of
//! every hand camera's image and viewing angles, each pose within the
//! joint limits and clear of the board; and the random aimed frames of
//! [`super::synthesize`] of the same count to compare with.
//!
//! Coverage of one view of camera `c`: the cells of a
//! [`GRID_COLS`] x [`GRID_ROWS`] grid of its image that hold a board
//! corner, the board's tilt bin (frontal, or tilted 12-30 deg or more
//! than 30 deg towards one of four image quadrants: 9 bins) and its roll
//! bin (the board's x axis in one of four image quadrants). A pose's gain
//! sums, over the cameras that see the whole board, `w_view / (1 + n_c)`
//! (`n_c` views of the camera so far: the worst-served camera first) and
//! `w / (1 + n_f)` per feature (`n_f` times it was covered so far). The
//! predicted uncertainty of the result is then checked by the rig solver
//! ([`super::predict`]).

use nalgebra::{Point3, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::plan::{plan_frames, plan_hand_frame};
use super::{Instance, SynthError};
use crate::board::Mount;
use crate::bundle::Bundle;
use crate::geometry::{Iso3, Vec3};
use crate::rig::{CameraKind, Rig};

/// Image grid columns for coverage.
pub const GRID_COLS: usize = 4;
/// Image grid rows for coverage.
pub const GRID_ROWS: usize = 3;
const TILT_BINS: usize = 9;
const ROLL_BINS: usize = 4;

/// Errors of planning.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The rig lacks what planning needs.
    #[error("rig {rig}: {message}")]
    Rig {
        /// Rig name.
        rig: String,
        /// What is missing.
        message: String,
    },
    /// Options that cannot be used.
    #[error("plan options: {0}")]
    Options(String),
    /// Pose generation or the synthetic instance failed.
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// The rig solver failed on the planned session.
    #[error("solving the predicted session: {0}")]
    Calib(#[from] crate::calibrate::CalibError),
    /// The poses file could not be read, parsed or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Options of [`plan_poses`] and [`random_poses`].
#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// Poses wanted.
    pub frames: usize,
    /// Random seed (candidate poses; the predicted session's instance and noise).
    pub seed: u64,
    /// Least height (m) of every arm joint origin, the tool and every hand
    /// camera above the board plane, on the camera side, where they are
    /// over the board (see [`clearance_violation`]).
    pub clearance_m: f64,
    /// Candidate poses drawn per pose wanted.
    pub candidates_per_frame: usize,
    /// Corner noise of the predicted session, px.
    pub corner_noise_px: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            frames: 20,
            seed: 1,
            clearance_m: 0.05,
            candidates_per_frame: 8,
            corner_noise_px: super::predict::NOMINAL_CORNER_NOISE_PX,
        }
    }
}

/// A planned arm pose of the hand session.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPose {
    /// Joint angles, arm order.
    pub q: Vec<f64>,
    /// The hand cameras that see the whole board at `q` (nominal rig).
    pub cameras: Vec<String>,
}

/// Points nearer the board's rectangle than this (m, in the plane) count
/// as over the board for the clearance check; farther ones (the arm's base
/// beside the table) are not checked.
pub const OVER_BOARD_MARGIN_M: f64 = 0.15;

/// The rig cut down to its hand cameras and its world-mounted target (the
/// hand session), or an error naming what is missing.
pub fn hand_session_rig(rig: &Rig) -> Result<Rig, PlanError> {
    let Some(t) = rig.targets.iter().find(|t| t.mount == Mount::World) else {
        return Err(PlanError::Rig {
            rig: rig.name.clone(),
            message: "no world-mounted target (`mount: world`) for a hand session".into(),
        });
    };
    let mut out = rig.clone();
    out.targets = vec![t.clone()];
    out.cameras.retain(|c| c.kind == CameraKind::Hand);
    let names: Vec<String> = out.cameras.iter().map(|c| c.name.clone()).collect();
    out.targets[0].cameras.retain(|c| names.contains(c));
    if out.targets[0].cameras.is_empty() {
        return Err(PlanError::Rig {
            rig: rig.name.clone(),
            message: format!("target `{}` lists no hand cameras", t.name),
        });
    }
    out.cameras
        .retain(|c| out.targets[0].cameras.contains(&c.name));
    Ok(out)
}

/// The first point of the arm at `q` that is not at least `clearance_m`
/// above the board plane on the camera side while over the board (within
/// [`OVER_BOARD_MARGIN_M`] of its rectangle): `Some((what, height m))`, or
/// `None` when the pose is clear. Points: every joint origin and the tool
/// (URDF), every hand camera (nominal mounting). `rig` is a hand-session
/// rig ([`hand_session_rig`]); `inst` gives the board pose.
pub fn clearance_violation(
    rig: &Rig,
    inst: &Instance,
    q: &[f64],
    clearance_m: f64,
) -> Option<(String, f64)> {
    let board = &rig.targets[0].board;
    let world_from_board = inst.targets[0];
    let world_from_tool = rig.arm.forward(q);
    let mut points: Vec<(String, Vec3)> = rig
        .arm
        .joint_origins(q)
        .into_iter()
        .zip(
            rig.arm
                .joint_names()
                .iter()
                .chain(std::iter::once(&"tool".to_string())),
        )
        .map(|(p, n)| (n.clone(), p))
        .collect();
    for (c, (_, tool_from_cam)) in rig.cameras.iter().zip(&inst.cameras) {
        points.push((
            c.name.clone(),
            (world_from_tool * tool_from_cam).translation.vector,
        ));
    }
    let (cols, rows) = board.inner_corners();
    let s = board.square_m();
    let (w, h) = ((cols as f64 + 1.0) * s, (rows as f64 + 1.0) * s);
    let lo = board.centre() - Vec3::new(w / 2.0, h / 2.0, 0.0);
    points.into_iter().find_map(|(name, p)| {
        let b = world_from_board.inverse() * Point3::from(p);
        let dx = (lo.x - b.x).max(b.x - lo.x - w).max(0.0);
        let dy = (lo.y - b.y).max(b.y - lo.y - h).max(0.0);
        // The camera side is board -z.
        let height = -b.z;
        (dx.hypot(dy) <= OVER_BOARD_MARGIN_M && height < clearance_m).then_some((name, height))
    })
}

/// `frames` random aimed poses of the hand session ([`super::synthesize`]'s
/// generator: camera after camera, image region after region).
pub fn random_poses(rig: &Rig, opts: &PlanOptions) -> Result<Vec<PlannedPose>, PlanError> {
    let hand = hand_session_rig(rig)?;
    check_frames(opts)?;
    let inst = Instance::from_bundle(&hand, &Bundle::nominal(&hand))?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x7261_6e64);
    let frames = plan_frames(&hand, &inst, Some(0), None, opts.frames, 0.0, &mut rng)?;
    Ok(frames
        .into_iter()
        .map(|f| PlannedPose {
            q: f.q,
            cameras: f
                .views
                .iter()
                .map(|(c, _)| hand.cameras[*c].name.clone())
                .collect(),
        })
        .collect())
}

fn check_frames(opts: &PlanOptions) -> Result<(), PlanError> {
    if opts.frames == 0 {
        return Err(PlanError::Options("--frames must be at least 1".into()));
    }
    if !(opts.clearance_m.is_finite() && opts.clearance_m >= 0.0) {
        return Err(PlanError::Options(format!(
            "clearance {} m is not a finite, non-negative distance",
            opts.clearance_m
        )));
    }
    Ok(())
}

/// One candidate: its pose and the coverage features of each view.
struct Candidate {
    pose: PlannedPose,
    /// Per view: (camera, feature ids).
    views: Vec<(usize, Vec<usize>)>,
}

/// Feature ids of one view: cells `0..G`, tilt bins `G..G+9`, roll bins after.
fn view_features(inst: &Instance, rig: &Rig, cam: usize, cam_from_board: &Iso3) -> Vec<usize> {
    let (model, _) = inst.cameras[cam];
    let board = &rig.targets[0].board;
    let mut f = Vec::new();
    for p in board.corners() {
        if let Some(uv) = model.project(&(cam_from_board * Point3::from(p)).coords) {
            let cx = ((uv.x / model.width as f64) * GRID_COLS as f64).floor();
            let cy = ((uv.y / model.height as f64) * GRID_ROWS as f64).floor();
            let cell = (cy.clamp(0.0, (GRID_ROWS - 1) as f64) as usize) * GRID_COLS
                + cx.clamp(0.0, (GRID_COLS - 1) as f64) as usize;
            if !f.contains(&cell) {
                f.push(cell);
            }
        }
    }
    let g = GRID_COLS * GRID_ROWS;
    let centre = cam_from_board * Point3::from(board.centre());
    let to_cam = -centre.coords.normalize();
    // The printed side's normal (board -z), in the camera frame.
    let n = cam_from_board.rotation * -Vec3::z();
    let tilt = n.dot(&to_cam).clamp(-1.0, 1.0).acos().to_degrees();
    let perp = n - to_cam * n.dot(&to_cam);
    let quadrant = |v: Vector2<f64>| -> usize {
        let a = v.y.atan2(v.x).rem_euclid(std::f64::consts::TAU);
        ((a / std::f64::consts::FRAC_PI_2) as usize).min(3)
    };
    let tilt_bin = if tilt < 12.0 {
        0
    } else {
        1 + quadrant(Vector2::new(perp.x, perp.y)) + if tilt > 30.0 { 4 } else { 0 }
    };
    f.push(g + tilt_bin);
    let x = cam_from_board.rotation * Vec3::x();
    f.push(g + TILT_BINS + quadrant(Vector2::new(x.x, x.y)));
    f
}

/// The candidate pool: aimed frames (camera after camera, region after
/// region) that pass the clearance check.
fn candidates(rig: &Rig, inst: &Instance, opts: &PlanOptions) -> Result<Vec<Candidate>, PlanError> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x706c_616e);
    let n = opts.frames * opts.candidates_per_frame.max(1);
    let ncam = rig.cameras.len();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let (aim, region) = (k % ncam, (k / ncam) % 9);
        let f = match plan_hand_frame(rig, inst, 0, aim, region, &mut rng) {
            Ok(f) => f,
            Err(SynthError::Unreachable(_)) => continue,
            Err(e) => return Err(e.into()),
        };
        if rig.arm.check_joints(&f.q).is_err()
            || clearance_violation(rig, inst, &f.q, opts.clearance_m).is_some()
        {
            continue;
        }
        let views = f
            .views
            .iter()
            .map(|(c, p)| (*c, view_features(inst, rig, *c, p)))
            .collect();
        out.push(Candidate {
            pose: PlannedPose {
                q: f.q,
                cameras: f
                    .views
                    .iter()
                    .map(|(c, _)| rig.cameras[*c].name.clone())
                    .collect(),
            },
            views,
        });
    }
    Ok(out)
}

/// Weights of the coverage gain (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageWeights {
    /// A view of a camera with no views yet.
    pub view: f64,
    /// Every image cell never covered, over the grid.
    pub cells: f64,
    /// A tilt bin never covered.
    pub tilt: f64,
    /// A roll bin never covered.
    pub roll: f64,
}

/// The weightings [`plan_poses`] tries: more views per camera, more of
/// the image, more viewing angles.
pub const WEIGHTINGS: [CoverageWeights; 4] = [
    CoverageWeights {
        view: 4.0,
        cells: 3.0,
        tilt: 2.0,
        roll: 1.0,
    },
    CoverageWeights {
        view: 1.0,
        cells: 6.0,
        tilt: 2.0,
        roll: 1.0,
    },
    CoverageWeights {
        view: 1.0,
        cells: 3.0,
        tilt: 4.0,
        roll: 2.0,
    },
    CoverageWeights {
        view: 2.0,
        cells: 6.0,
        tilt: 4.0,
        roll: 2.0,
    },
];

impl CoverageWeights {
    fn feature(&self, id: usize) -> f64 {
        let g = GRID_COLS * GRID_ROWS;
        if id < g {
            self.cells / g as f64
        } else if id < g + TILT_BINS {
            self.tilt
        } else {
            self.roll
        }
    }
}

/// A plan: the poses, the weighting that chose them, their prediction.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The poses.
    pub poses: Vec<PlannedPose>,
    /// The coverage weighting that chose them.
    pub weights: CoverageWeights,
    /// Their predicted sigmas ([`super::predict::predict`], `opts.seed`).
    pub prediction: super::predict::Prediction,
}

/// `frames` candidates taken greedily (in order of gain) from `pool`.
fn greedy(pool: &[Candidate], ncam: usize, w: &CoverageWeights, frames: usize) -> Vec<PlannedPose> {
    let nfeat = GRID_COLS * GRID_ROWS + TILT_BINS + ROLL_BINS;
    let mut covered = vec![vec![0usize; nfeat]; ncam];
    let mut views = vec![0usize; ncam];
    let mut left: Vec<usize> = (0..pool.len()).collect();
    let mut chosen = Vec::with_capacity(frames);
    for _ in 0..frames.min(pool.len()) {
        let gain = |c: &Candidate| -> f64 {
            c.views
                .iter()
                .map(|(cam, fs)| {
                    w.view / (1.0 + views[*cam] as f64)
                        + fs.iter()
                            .map(|id| w.feature(*id) / (1.0 + covered[*cam][*id] as f64))
                            .sum::<f64>()
                })
                .sum()
        };
        let Some(best) =
            (0..left.len()).max_by(|a, b| gain(&pool[left[*a]]).total_cmp(&gain(&pool[left[*b]])))
        else {
            break;
        };
        let c = &pool[left.swap_remove(best)];
        for (cam, fs) in &c.views {
            views[*cam] += 1;
            for id in fs {
                covered[*cam][*id] += 1;
            }
        }
        chosen.push(c.pose.clone());
    }
    chosen
}

/// Plans `opts.frames` poses of the hand session of `rig`: a pool of
/// reachable, clear candidates, taken greedily by coverage gain (module
/// doc) under each of [`WEIGHTINGS`]; the set whose predicted worst-camera
/// `tool_from_cam` translation sigma is smallest wins. Errors when the
/// pool holds fewer poses than wanted.
pub fn plan_poses(rig: &Rig, opts: &PlanOptions) -> Result<Plan, PlanError> {
    let hand = hand_session_rig(rig)?;
    check_frames(opts)?;
    let inst = Instance::from_bundle(&hand, &Bundle::nominal(&hand))?;
    let pool = candidates(&hand, &inst, opts)?;
    if pool.len() < opts.frames {
        return Err(PlanError::Options(format!(
            "only {} reachable poses clear of the board by {} m were found for {} wanted",
            pool.len(),
            opts.clearance_m,
            opts.frames
        )));
    }
    let mut best: Option<Plan> = None;
    for w in WEIGHTINGS {
        let poses = greedy(&pool, hand.cameras.len(), &w, opts.frames);
        let q: Vec<Vec<f64>> = poses.iter().map(|p| p.q.clone()).collect();
        let prediction = super::predict::predict(rig, &q, opts.corner_noise_px, opts.seed)?;
        let score = |p: &Plan| {
            p.prediction
                .worst()
                .map_or(f64::INFINITY, |c| c.translation_mm())
        };
        let plan = Plan {
            poses,
            weights: w,
            prediction,
        };
        if best.as_ref().is_none_or(|b| score(&plan) < score(b)) {
            best = Some(plan);
        }
    }
    Ok(best.expect("WEIGHTINGS is not empty"))
}
