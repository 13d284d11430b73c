//! The intrinsic (and multi-camera) calibration problem: cameras'
//! intrinsics and distortion, each camera's pose relative to a reference
//! camera, and one board pose per frame in the reference camera.
//!
//! A corner `P` (board frame) seen by camera `c` in frame `f` predicts
//!
//! ```text
//! uv = project_c( c_from_ref * ref_from_board_f * P )
//! ```
//!
//! with `c_from_ref = identity` for the reference camera (camera 0). The
//! globals are, per camera, its free lens parameters and (for `c > 0`) the
//! 6-DOF left perturbation of `c_from_ref`, and (when solved) the board's
//! warp; each frame's `ref_from_board_f` is a block.
//!
//! The board warp is mrcal's two-parameter bow: a corner at `(x, y)` on a
//! board spanning `[x0, x1] x [y0, y1]` lies at
//!
//! ```text
//! z = w_x 4 s (1 - s) + w_y 4 t (1 - t),   s = (x - x0) / (x1 - x0),   t = (y - y0) / (y1 - y0)
//! ```
//!
//! along the board's normal: a sag of `w_x` (m) at the middle of each row,
//! `w_y` at the middle of each column, 0 at the edges (printed paper on a
//! panel, a board that bends).

use nalgebra::{DVector, Matrix2x6, Point3, Vector2, Vector6};

use super::robust::RobustProblem;
use crate::calibrate::solver::{BlockProblem, GlobalColumns, Residual, SolverError};
use crate::camera::{CameraModel, MAX_PARAMS};
use crate::geometry::{Iso3, Vec3, perturb_left, perturbation_jacobian};

/// One observed corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Camera index.
    pub camera: usize,
    /// Frame (block) index.
    pub frame: usize,
    /// Corner id on the board (row-major, as [`crate::board::BoardSpec::corner`]).
    pub corner: usize,
    /// Observed pixel.
    pub pixel: Vector2<f64>,
    /// Information weight.
    pub weight: f64,
}

/// Parameter state of [`RigProblem`].
#[derive(Debug, Clone)]
pub struct RigState {
    /// Cameras (lens parameters inside).
    pub cameras: Vec<CameraModel>,
    /// `c_from_ref` per camera (identity for camera 0).
    pub cam_from_ref: Vec<Iso3>,
    /// `ref_from_board` per frame.
    pub ref_from_board: Vec<Iso3>,
    /// The board's bow `[w_x, w_y]` (m; see the module docs).
    pub board_warp: [f64; 2],
}

/// The problem: observations, the board, and which parameters are free.
#[derive(Debug, Clone)]
pub struct RigProblem {
    /// Board points by corner id.
    pub board: Vec<Vec3>,
    /// Observations (only `active` ones enter the cost).
    pub observations: Vec<Observation>,
    /// Per observation: in the cost (false once rejected as an outlier).
    pub active: Vec<bool>,
    /// Per camera, per lens parameter: free (true) or held.
    pub free: Vec<[bool; MAX_PARAMS]>,
    /// Per camera: an optional Gaussian prior on lens parameters, `(mean
    /// lens, sigma per parameter)`; a sigma of 0 means no prior.
    pub priors: Vec<LensPrior>,
    /// Per camera: its global parameter indices per lens parameter.
    lens_index: Vec<[Option<usize>; MAX_PARAMS]>,
    /// Per camera `c > 0`: the first of its 6 pose indices.
    pose_index: Vec<Option<usize>>,
    /// Per corner: the bow's shape `[4 s (1 - s), 4 t (1 - t)]`.
    warp_shape: Vec<[f64; 2]>,
    /// The first of the board warp's 2 indices, if solved.
    warp_index: Option<usize>,
    num_global: usize,
    frames: usize,
}

impl RigProblem {
    /// Sets up the problem; `free[c][k]` says whether lens parameter `k` of
    /// camera `c` is solved for, `solve_relative` whether the cameras'
    /// relative poses are (they are held when false).
    pub fn new(
        board: Vec<Vec3>,
        observations: Vec<Observation>,
        cameras: &[CameraModel],
        free: Vec<[bool; MAX_PARAMS]>,
        frames: usize,
        solve_relative: bool,
    ) -> Self {
        let mut n = 0;
        let mut lens_index = Vec::new();
        let mut pose_index = Vec::new();
        for (c, cam) in cameras.iter().enumerate() {
            let mut idx = [None; MAX_PARAMS];
            for (k, slot) in idx.iter_mut().enumerate().take(cam.lens.num_params()) {
                if free.get(c).is_some_and(|f| f[k]) {
                    *slot = Some(n);
                    n += 1;
                }
            }
            lens_index.push(idx);
        }
        for c in 0..cameras.len() {
            if c > 0 && solve_relative {
                pose_index.push(Some(n));
                n += 6;
            } else {
                pose_index.push(None);
            }
        }
        let active = vec![true; observations.len()];
        let warp_shape = warp_shape(&board);
        Self {
            warp_shape,
            warp_index: None,
            board,
            observations,
            active,
            free,
            priors: cameras.iter().map(regularisation).collect(),
            lens_index,
            pose_index,
            num_global: n,
            frames,
        }
    }

    /// Global index of lens parameter `k` of camera `c`, if free.
    pub fn lens_param_index(&self, c: usize, k: usize) -> Option<usize> {
        self.lens_index
            .get(c)
            .and_then(|i| i.get(k).copied().flatten())
    }

    /// Solves the board's warp too (2 more globals, at the end).
    pub fn solve_board_warp(&mut self) {
        if self.warp_index.is_none() {
            self.warp_index = Some(self.num_global);
            self.num_global += 2;
        }
    }

    /// First global index of the board warp, if solved.
    pub fn warp_param_index(&self) -> Option<usize> {
        self.warp_index
    }

    /// Corner `id` on the board bowed by `warp` (`None`: no such corner).
    pub fn board_point(&self, id: usize, warp: &[f64; 2]) -> Option<Vec3> {
        let (p, s) = (self.board.get(id)?, self.warp_shape.get(id)?);
        Some(p + Vec3::z() * (warp[0] * s[0] + warp[1] * s[1]))
    }

    /// First global index of camera `c`'s relative pose, if solved.
    pub fn pose_param_index(&self, c: usize) -> Option<usize> {
        self.pose_index.get(c).copied().flatten()
    }

    /// Predicted pixel of observation `o` at `state` (`None` if it cannot
    /// be projected).
    pub fn predict(&self, state: &RigState, o: &Observation) -> Option<Vector2<f64>> {
        let p = self.board_point(o.corner, &state.board_warp)?;
        let b = state.ref_from_board.get(o.frame)?;
        let a = state.cam_from_ref.get(o.camera)?;
        let cam = state.cameras.get(o.camera)?;
        cam.project(&(a * b * Point3::from(p)).coords)
    }
}

impl BlockProblem for RigProblem {
    type State = RigState;

    fn num_global(&self) -> usize {
        self.num_global
    }

    fn num_blocks(&self) -> usize {
        self.frames
    }

    fn evaluate(
        &self,
        s: &RigState,
        jacobians: bool,
        sink: &mut dyn FnMut(&Residual<'_>),
    ) -> Result<(), SolverError> {
        let mut cols = GlobalColumns::<{ MAX_PARAMS + 8 }>::default();
        for (o, _) in self
            .observations
            .iter()
            .zip(&self.active)
            .filter(|(_, a)| **a)
        {
            let (Some(p), Some(b), Some(a), Some(cam)) = (
                self.board_point(o.corner, &s.board_warp),
                s.ref_from_board.get(o.frame),
                s.cam_from_ref.get(o.camera),
                s.cameras.get(o.camera),
            ) else {
                return Err(SolverError::OutOfRange {
                    corner: o.corner,
                    board: None,
                    frame: o.frame,
                    camera: o.camera,
                });
            };
            let p_ref = b * Point3::from(p);
            let p_cam = a * p_ref;
            let Some((uv, d_point, d_params)) = cam.project_with_jacobians(&p_cam.coords) else {
                return Err(SolverError::NotProjectable {
                    corner: o.corner,
                    board: None,
                    frame: o.frame,
                    camera: o.camera,
                });
            };
            let r = uv - o.pixel;
            if !jacobians {
                sink(&Residual {
                    r,
                    weight: o.weight,
                    global_index: &[],
                    global_jacobian: &[],
                    block: None,
                });
                continue;
            }
            cols.clear();
            for k in 0..cam.lens.num_params() {
                if let Some(i) = self.lens_param_index(o.camera, k) {
                    cols.push(i, d_params.column(k).into_owned());
                }
            }
            if let Some(i0) = self.pose_param_index(o.camera) {
                cols.push_pose(i0, &(d_point * perturbation_jacobian(&p_cam.coords)));
            }
            if let Some(i0) = self.warp_index {
                // d p_cam / d w_k = R_a R_b e_z shape_k.
                let normal = a.rotation * b.rotation * Vec3::z();
                let shape = self.warp_shape[o.corner];
                for (k, sk) in shape.iter().enumerate() {
                    cols.push(i0 + k, d_point * normal * *sk);
                }
            }
            // d p_cam / d (left perturbation of ref_from_board) = R_a [I | -[p_ref]x].
            let jb: Matrix2x6<f64> = d_point
                * a.rotation.to_rotation_matrix().matrix()
                * perturbation_jacobian(&p_ref.coords);
            sink(&Residual {
                r,
                weight: o.weight,
                global_index: cols.index(),
                global_jacobian: cols.columns(),
                block: Some((o.frame, jb)),
            });
        }
        self.evaluate_priors(s, sink);
        Ok(())
    }

    fn retract(&self, s: &RigState, g: &DVector<f64>, blocks: &[Vector6<f64>]) -> RigState {
        self.retract_state(s, g, blocks)
    }
}

/// Per corner of `board`: the bow's shape `[4 s (1 - s), 4 t (1 - t)]` over
/// the board's extent (see the module docs; the rig problem's boards bow
/// alike).
pub(super) fn warp_shape(board: &[Vec3]) -> Vec<[f64; 2]> {
    let span = |f: fn(&Vec3) -> f64| {
        let lo = board.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = board.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        (lo, (hi - lo).max(f64::MIN_POSITIVE))
    };
    let ((x0, wx), (y0, wy)) = (span(|p| p.x), span(|p| p.y));
    board
        .iter()
        .map(|p| {
            let (s, t) = ((p.x - x0) / wx, (p.y - y0) / wy);
            [4.0 * s * (1.0 - s), 4.0 * t * (1.0 - t)]
        })
        .collect()
}

/// The weak prior around 0 of a lens model that has one
/// ([`crate::camera::LensModel::regularisation`]).
pub(super) fn regularisation(cam: &CameraModel) -> LensPrior {
    let sigma = cam.lens.regularisation();
    if sigma <= 0.0 {
        return None;
    }
    let mut mean = *cam;
    let mut sig = [0.0; MAX_PARAMS];
    let n = cam.lens.num_params();
    mean.params[4..n].fill(0.0);
    sig[4..n].fill(sigma);
    Some((mean, sig))
}

/// A camera's Gaussian prior on its lens parameters: `(mean lens, sigma
/// per parameter)`, a sigma of 0 meaning none.
pub(super) type LensPrior = Option<(CameraModel, [f64; MAX_PARAMS])>;

/// Prior pseudo-residuals `((p - p0) / sigma, 0)` of the free lens
/// parameters (global index `index(camera, parameter)`) that have one: the
/// intrinsic and stereo problems' and the rig's alike.
pub(super) fn evaluate_priors(
    priors: &[LensPrior],
    cameras: &[CameraModel],
    index: impl Fn(usize, usize) -> Option<usize>,
    sink: &mut dyn FnMut(&Residual<'_>),
) {
    for (c, prior) in priors.iter().enumerate() {
        let (Some((mean, sigma)), Some(cam)) = (prior, cameras.get(c)) else {
            continue;
        };
        for (k, &sg) in sigma.iter().enumerate().take(cam.lens.num_params()) {
            let Some(i) = index(c, k) else {
                continue;
            };
            if sg <= 0.0 {
                continue;
            }
            let r = (cam.param_slice()[k] - mean.param_slice()[k]) / sg;
            let col = [Vector2::new(1.0 / sg, 0.0)];
            sink(&Residual {
                r: Vector2::new(r, 0.0),
                weight: 1.0,
                global_index: &[i],
                global_jacobian: &col,
                block: None,
            });
        }
    }
}

impl RigProblem {
    /// The priors' pseudo-residuals ([`evaluate_priors`]).
    fn evaluate_priors(&self, s: &RigState, sink: &mut dyn FnMut(&Residual<'_>)) {
        evaluate_priors(
            &self.priors,
            &s.cameras,
            |c, k| self.lens_param_index(c, k),
            sink,
        );
    }

    fn retract_state(&self, s: &RigState, g: &DVector<f64>, blocks: &[Vector6<f64>]) -> RigState {
        let mut out = s.clone();
        for (c, cam) in out.cameras.iter_mut().enumerate() {
            *cam = cam.stepped(|k| self.lens_param_index(c, k).map(|i| g[i]));
        }
        for (c, pose) in out.cam_from_ref.iter_mut().enumerate() {
            if let Some(i0) = self.pose_param_index(c) {
                let d = Vector6::from_fn(|k, _| g[i0 + k]);
                *pose = perturb_left(pose, &d);
            }
        }
        for (pose, d) in out.ref_from_board.iter_mut().zip(blocks) {
            *pose = perturb_left(pose, d);
        }
        if let Some(i0) = self.warp_index {
            out.board_warp[0] += g[i0];
            out.board_warp[1] += g[i0 + 1];
        }
        out
    }
}

impl RobustProblem for RigProblem {
    fn num_observations(&self) -> usize {
        self.observations.len()
    }

    fn residual_norm(&self, s: &RigState, i: usize) -> f64 {
        let o = &self.observations[i];
        self.predict(s, o)
            .map_or(f64::INFINITY, |p| (p - o.pixel).norm())
    }

    fn is_active(&self, i: usize) -> bool {
        self.active[i]
    }

    fn deactivate(&mut self, i: usize) {
        self.active[i] = false;
    }

    /// One threshold for every camera of the problem (a stereo pair shares
    /// it).
    fn threshold_group(&self, _i: usize) -> usize {
        0
    }

    /// The frame: its board pose (a block) is what its corners fix, in
    /// every camera that saw it.
    fn view_of(&self, i: usize) -> (usize, usize) {
        (0, self.observations[i].frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::solver::{Loss, normal_equations};
    use crate::camera::LensModel;
    use crate::geometry::iso_from_rotvec;

    /// The analytic Jacobians of the rig problem against central
    /// differences of its residuals, through `retract` (so the manifold
    /// steps are what is checked).
    #[test]
    fn jacobians_match_finite_differences() {
        for &lens in LensModel::ALL {
            let dist: Vec<f64> = match lens {
                LensModel::BrownConrady => vec![-0.2, 0.05, 0.001, -0.002, 0.01],
                LensModel::KannalaBrandt => vec![0.02, -0.006, 0.001, -0.0002],
                LensModel::OpencvRational => {
                    vec![-0.2, 0.05, 0.001, -0.002, 0.01, 0.03, -0.01, 0.002]
                }
                LensModel::DoubleSphere => vec![-0.1, 0.55],
                LensModel::Eucm => vec![0.55, 1.05],
            };
            let cam = CameraModel::new(lens, 640, 480, 500.0, 505.0, 320.0, 240.0, &dist).unwrap();
            let cam2 = cam.with_params(&[480.0, 482.0, 300.0, 250.0]);
            let board: Vec<Vec3> = (0..12)
                .map(|i| Vec3::new((i % 4) as f64 * 0.03, (i / 4) as f64 * 0.03, 0.0))
                .collect();
            let mut obs = Vec::new();
            for f in 0..2 {
                for c in 0..2 {
                    for k in 0..12 {
                        obs.push(Observation {
                            camera: c,
                            frame: f,
                            corner: k,
                            pixel: Vector2::new(300.0, 200.0),
                            weight: 1.0,
                        });
                    }
                }
            }
            let free = vec![[true; MAX_PARAMS]; 2];
            // The board's bow solved too (its two globals are checked
            // with the rest).
            let mut prob = RigProblem::new(board, obs, &[cam, cam2], free, 2, true);
            prob.solve_board_warp();
            let state = RigState {
                cameras: vec![cam, cam2],
                cam_from_ref: vec![
                    Iso3::identity(),
                    iso_from_rotvec(&Vec3::new(0.01, 0.05, -0.02), &Vec3::new(-0.1, 0.002, 0.01)),
                ],
                ref_from_board: vec![
                    iso_from_rotvec(&Vec3::new(0.2, -0.3, 0.1), &Vec3::new(-0.05, -0.03, 0.4)),
                    iso_from_rotvec(&Vec3::new(-0.3, 0.2, 0.05), &Vec3::new(-0.02, -0.04, 0.5)),
                ],
                board_warp: [0.002, -0.0015],
            };
            // Dense J from the sink.
            let ng = prob.num_global();
            let nx = ng + 12;
            let mut jac = Vec::new();
            let mut res0 = Vec::new();
            prob.evaluate(&state, true, &mut |r| {
                let mut row = vec![[0.0; 2]; nx];
                for (&i, c) in r.global_index.iter().zip(r.global_jacobian) {
                    row[i] = [c.x, c.y];
                }
                if let Some((b, jb)) = &r.block {
                    for k in 0..6 {
                        row[ng + 6 * b + k] = [jb[(0, k)], jb[(1, k)]];
                    }
                }
                jac.push(row);
                res0.push(r.r);
            })
            .unwrap();
            let resid = |s: &RigState| {
                let mut v = Vec::new();
                prob.evaluate(s, false, &mut |r| v.push(r.r)).unwrap();
                v
            };
            let mut worst: f64 = 0.0;
            for x in 0..nx {
                let h = if x < ng { 1e-6 } else { 1e-7 };
                let step = |sgn: f64| {
                    let mut g = DVector::zeros(ng);
                    let mut b = vec![Vector6::zeros(); 2];
                    if x < ng {
                        g[x] = sgn * h;
                    } else {
                        b[(x - ng) / 6][(x - ng) % 6] = sgn * h;
                    }
                    resid(&prob.retract(&state, &g, &b))
                };
                let (p, m) = (step(1.0), step(-1.0));
                for (r, (a, b)) in p.iter().zip(&m).enumerate() {
                    let fd = (a - b) / (2.0 * h);
                    let an = Vector2::new(jac[r][x][0], jac[r][x][1]);
                    let scale = fd.norm().max(an.norm()).max(1.0);
                    worst = worst.max((fd - an).norm() / scale);
                }
            }
            assert!(
                worst < 1e-5,
                "{lens:?}: worst relative Jacobian error {worst:e}"
            );
            // And the normal equations are built from the same pieces.
            let ne = normal_equations(&prob, &state, Loss::Squared).unwrap();
            // 48 corners, and a rational model's weak prior on each of the
            // two cameras' coefficients.
            let priors = if lens.regularisation() > 0.0 {
                2 * lens.num_distortion()
            } else {
                0
            };
            assert_eq!(ne.residuals, 48 + priors);
        }
    }
}
