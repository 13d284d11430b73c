//! The kinematic bundle adjustment: one least-squares problem for the whole
//! rig, every camera tied to the world through the arm's forward
//! kinematics (no camera-to-camera overlap needed).
//!
//! A corner `P` of board `b` seen by camera `c` in frame `f` (arm at
//! `q_f`, plus the encoder zero offsets `dq` when they are solved) predicts
//!
//! ```text
//! p_mount  = mount_from_board_b * P                  (mount: world or tool)
//! p_parent = parent_from_mount(q_f + dq) * p_mount    (identity, T(q) or T(q)^-1)
//! uv       = project_c( cam_from_parent_c * p_parent )
//! ```
//!
//! with `T(q) = world_from_tool(q)`, `parent` = `tool` for hand cameras
//! (then `cam_from_parent` is the inverse of the notes' `T_tool_cam`) and
//! `world` for the external cameras. Unknowns: every camera's pose (and
//! optionally its lens), every board's pose in its mount frame, and
//! optionally the joint offsets. All are global parameters: the problem
//! has no per-view blocks, since the kinematics fixes every view.
//!
//! A board may bow ([`KinematicProblem::with_board_warps`]): its corner `P`
//! then lies at `P + e_z (w_x 4 s (1 - s) + w_y 4 t (1 - t))`, mrcal's
//! two-parameter warp as in [`super::problem`], `[w_x, w_y]` solved per
//! board.
//!
//! A moving arm ([`KinematicProblem::with_timing`]): the joints of camera
//! `c`'s view in frame `f` are the recorded trajectory at its image stamp,
//! `q = traj(t_stamp + dt_c) + dq`, with `dt_c` the camera's time offset
//! ([`super::timing`]), optionally solved; its Jacobian column is
//! `d r / d q * q_dot`. The kinematics is evaluated once per distinct
//! (frame, camera) stamp.

use nalgebra::{DVector, Matrix3, Matrix6xX, Point3, Vector2, Vector6};

use std::collections::BTreeMap;

use super::problem::{LensPrior, evaluate_priors, regularisation, warp_shape};
use super::robust::RobustProblem;
use super::timing::ViewTiming;
use crate::board::Mount;
use crate::calibrate::solver::{BlockProblem, GlobalColumns, Residual, SolverError};
use crate::camera::{CameraModel, MAX_PARAMS};
use crate::geometry::{Iso3, Vec3, perturb_left, perturbation_jacobian, skew};
use crate::kinematics::Chain;
use crate::rig::CameraKind;

/// Joints whose zero offsets can be solved, at most (arms have 6-10).
pub const MAX_OFFSET_JOINTS: usize = 32;

/// A parameter is separable when at least this fraction of its normal
/// matrix diagonal is left after the other unknowns explain what they can
/// (a column 1 % of whose length is new).
pub const SEPARABLE_FRACTION: f64 = 1e-4;

/// `(H_kk - H_kS H_SS^-1 H_Sk) / H_kk`: how much of parameter `k`'s
/// information is its own beside the set `S` (0 when `H_kk` is 0; a
/// singular `H_SS` gets a tiny ridge).
fn schur_fraction(h: &nalgebra::DMatrix<f64>, s: &[usize], k: usize) -> f64 {
    let hkk = h[(k, k)];
    if hkk <= 0.0 {
        return 0.0;
    }
    let m = s.len();
    let mut hss = nalgebra::DMatrix::<f64>::from_fn(m, m, |i, j| h[(s[i], s[j])]);
    let ridge = 1e-12 * (0..m).map(|i| hss[(i, i)]).fold(0.0, f64::max);
    for i in 0..m {
        hss[(i, i)] += ridge;
    }
    let hsk = nalgebra::DVector::<f64>::from_fn(m, |i, _| h[(s[i], k)]);
    let Some(chol) = hss.cholesky() else {
        return 0.0;
    };
    (hkk - hsk.dot(&chol.solve(&hsk))) / hkk
}

/// One observed corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinObservation {
    /// Camera index.
    pub camera: usize,
    /// Frame index.
    pub frame: usize,
    /// Board index.
    pub board: usize,
    /// Corner id.
    pub corner: usize,
    /// Observed pixel.
    pub pixel: Vector2<f64>,
    /// Information weight.
    pub weight: f64,
}

/// Parameter state.
#[derive(Debug, Clone)]
pub struct KinState {
    /// Lens models.
    pub cameras: Vec<CameraModel>,
    /// `cam_from_parent` (parent: tool for hand cameras, world for
    /// external ones).
    pub cam_from_parent: Vec<Iso3>,
    /// `mount_from_board` per board.
    pub mount_from_board: Vec<Iso3>,
    /// Joint encoder zero offsets (rad), added to the recorded angles.
    pub joint_offsets: Vec<f64>,
    /// Per camera: its time offset (s; see [`super::timing`]); used only
    /// with [`KinematicProblem::with_timing`].
    pub time_offsets: Vec<f64>,
    /// Per joint: its link-length error (m, see
    /// [`Chain::forward_with_links`]).
    pub link_errors: Vec<f64>,
    /// Per board: its bow `[w_x, w_y]` (m; a board past the end is flat).
    pub board_warps: Vec<[f64; 2]>,
}

/// The problem.
#[derive(Debug, Clone)]
pub struct KinematicProblem {
    /// The arm, base to tool.
    pub chain: Chain,
    /// Recorded joint angles per frame.
    pub joints: Vec<Vec<f64>>,
    /// Camera kinds (decide the parent frame).
    pub kinds: Vec<CameraKind>,
    /// Boards: corner positions and mount.
    pub boards: Vec<(Vec<Vec3>, Mount)>,
    /// Observations.
    pub observations: Vec<KinObservation>,
    /// Per observation: in the cost.
    pub active: Vec<bool>,
    lens_index: Vec<[Option<usize>; MAX_PARAMS]>,
    pose_index: Vec<Option<usize>>,
    board_index: Vec<Option<usize>>,
    offset_index: Vec<Option<usize>>,
    link_index: Vec<Option<usize>>,
    /// Image stamps and the joint trajectory, for a moving arm.
    timing: Option<ViewTiming>,
    /// The arm states the kinematics is evaluated at: one per frame, then
    /// one per stamped (frame, camera) view.
    samples: Vec<ArmSample>,
    /// `(frame, camera)` of a stamped view -> its index in `samples`.
    sample_of: BTreeMap<(usize, usize), usize>,
    time_index: Vec<Option<usize>>,
    /// Per board, per corner: the bow's shape.
    warp_shape: Vec<Vec<[f64; 2]>>,
    /// Per board: the first of its bow's 2 indices, if solved.
    warp_index: Vec<Option<usize>>,
    /// Per camera: the weak prior of a lens model that has one (OpenCV's
    /// rational model, [`crate::camera::LensModel::regularisation`]), as in
    /// the intrinsic problem.
    priors: Vec<LensPrior>,
    num_global: usize,
    unknowns: KinUnknowns,
    /// The lenses the parameter layout was made for.
    lens_models: Vec<CameraModel>,
}

/// Where the arm is for a group of observations.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ArmSample {
    /// The frame's recorded joints.
    Frame(usize),
    /// The trajectory at a camera's image stamp in a frame.
    View {
        /// Frame index.
        frame: usize,
        /// Camera index.
        camera: usize,
    },
}

/// What is solved.
#[derive(Debug, Clone)]
pub struct KinUnknowns {
    /// Per camera, per lens parameter.
    pub lens: Vec<[bool; MAX_PARAMS]>,
    /// Per camera: its pose.
    pub pose: Vec<bool>,
    /// Per board: its pose.
    pub board: Vec<bool>,
    /// Per joint: its zero offset. The first joint's offset is a rotation
    /// of everything fixed in the world about its axis: leave it out when
    /// world-fixed boards or cameras are solved (it is not observable).
    pub joint_offsets: Vec<bool>,
    /// Per joint: its link-length error (only joints with a link, see
    /// [`Chain::link_direction`]; the first joint's is a translation of
    /// everything fixed in the world, not observable beside it either).
    pub links: Vec<bool>,
}

/// One arm sample's kinematics at the current offsets.
struct FrameKin {
    world_from_tool: Iso3,
    jacobian: Option<Matrix6xX<f64>>,
    /// The tip's twist per metre of each link-length error.
    link_jacobian: Option<Matrix6xX<f64>>,
    /// Joint rates of a stamped view (rad/s).
    q_dot: Option<Vec<f64>>,
}

impl KinematicProblem {
    /// Sets up the problem.
    pub fn new(
        chain: Chain,
        joints: Vec<Vec<f64>>,
        kinds: Vec<CameraKind>,
        boards: Vec<(Vec<Vec3>, Mount)>,
        observations: Vec<KinObservation>,
        cameras: &[CameraModel],
        unknowns: &KinUnknowns,
    ) -> Self {
        let mut n = 0;
        let mut lens_index = Vec::new();
        let mut pose_index = Vec::new();
        for (c, cam) in cameras.iter().enumerate() {
            let mut idx = [None; MAX_PARAMS];
            for (k, slot) in idx.iter_mut().enumerate().take(cam.lens.num_params()) {
                if unknowns.lens.get(c).is_some_and(|m| m[k]) {
                    *slot = Some(n);
                    n += 1;
                }
            }
            lens_index.push(idx);
            if unknowns.pose.get(c).copied().unwrap_or(false) {
                pose_index.push(Some(n));
                n += 6;
            } else {
                pose_index.push(None);
            }
        }
        let mut board_index = Vec::new();
        for b in 0..boards.len() {
            if unknowns.board.get(b).copied().unwrap_or(false) {
                board_index.push(Some(n));
                n += 6;
            } else {
                board_index.push(None);
            }
        }
        let mut per_joint = |mask: &[bool], has: &dyn Fn(usize) -> bool| -> Vec<Option<usize>> {
            (0..chain.dof())
                .map(|k| {
                    (mask.get(k).copied().unwrap_or(false) && has(k)).then(|| {
                        n += 1;
                        n - 1
                    })
                })
                .collect()
        };
        let offset_index = per_joint(&unknowns.joint_offsets, &|_| true);
        let link_index = per_joint(&unknowns.links, &|k| chain.link_direction(k).is_some());
        let active = vec![true; observations.len()];
        let samples = (0..joints.len()).map(ArmSample::Frame).collect();
        let time_index = vec![None; kinds.len()];
        let warp_shape = boards.iter().map(|(p, _)| warp_shape(p)).collect();
        let warp_index = vec![None; boards.len()];
        Self {
            warp_shape,
            warp_index,
            priors: cameras.iter().map(regularisation).collect(),
            chain,
            joints,
            kinds,
            boards,
            observations,
            active,
            lens_index,
            pose_index,
            board_index,
            offset_index,
            link_index,
            timing: None,
            samples,
            sample_of: BTreeMap::new(),
            time_index,
            num_global: n,
            unknowns: unknowns.clone(),
            lens_models: cameras.to_vec(),
        }
    }

    /// What is solved.
    pub fn unknowns(&self) -> &KinUnknowns {
        &self.unknowns
    }

    /// The same problem over only the observations `keep` accepts (all
    /// active again), with the unknowns no kept observation sees held:
    /// a camera left without views keeps its pose and lens, a board
    /// nobody sees its pose.
    pub fn restricted(&self, keep: impl Fn(&KinObservation) -> bool) -> KinematicProblem {
        let obs: Vec<KinObservation> = self.observations.iter().copied().filter(keep).collect();
        let mut u = self.unknowns.clone();
        for (c, pose) in u.pose.iter_mut().enumerate() {
            if !obs.iter().any(|o| o.camera == c) {
                *pose = false;
                if let Some(l) = u.lens.get_mut(c) {
                    *l = [false; MAX_PARAMS];
                }
            }
        }
        for (b, board) in u.board.iter_mut().enumerate() {
            *board &= obs.iter().any(|o| o.board == b);
        }
        self.rebuilt(obs, &u)
    }

    /// The same problem with other unknowns (all observations active
    /// again).
    pub fn with_unknowns(&self, u: &KinUnknowns) -> KinematicProblem {
        self.rebuilt(self.observations.clone(), u)
    }

    /// The problem over `obs` with unknowns `u`, timing and the boards' bow
    /// kept (time offsets solved for the cameras, bows for the boards, that
    /// still have observations).
    fn rebuilt(&self, obs: Vec<KinObservation>, u: &KinUnknowns) -> KinematicProblem {
        let solve_time: Vec<bool> = self
            .time_index
            .iter()
            .enumerate()
            .map(|(c, i)| i.is_some() && obs.iter().any(|o| o.camera == c))
            .collect();
        let solve_warp: Vec<bool> = self
            .warp_index
            .iter()
            .enumerate()
            .map(|(b, i)| i.is_some() && obs.iter().any(|o| o.board == b))
            .collect();
        let problem = KinematicProblem::new(
            self.chain.clone(),
            self.joints.clone(),
            self.kinds.clone(),
            self.boards.clone(),
            obs,
            &self.lens_models,
            u,
        );
        let problem = match &self.timing {
            Some(t) => problem.with_timing(t.clone(), &solve_time),
            None => problem,
        };
        problem.with_board_warps(&solve_warp)
    }

    /// Which of the global parameters `candidates` the data tells apart
    /// from every other unknown, at `state`: in candidate order, each is
    /// kept when the part of its Jacobian column the other kept columns do
    /// not explain (its Schur complement in the normal matrix `J'J`) is at
    /// least [`SEPARABLE_FRACTION`] of its squared norm.
    pub fn separable(&self, state: &KinState, candidates: &[usize]) -> Vec<bool> {
        let n = self.num_global;
        let mut h = nalgebra::DMatrix::<f64>::zeros(n, n);
        let _ = self.evaluate(state, true, &mut |r| {
            for (a, ca) in r.global_index.iter().zip(r.global_jacobian) {
                for (b, cb) in r.global_index.iter().zip(r.global_jacobian) {
                    h[(*a, *b)] += r.weight * ca.dot(cb);
                }
            }
        });
        let mut kept: Vec<usize> = (0..n).filter(|i| !candidates.contains(i)).collect();
        candidates
            .iter()
            .map(|&k| {
                let ok = schur_fraction(&h, &kept, k) >= SEPARABLE_FRACTION;
                if ok {
                    kept.push(k);
                }
                ok
            })
            .collect()
    }

    /// The arm moves: every observation of a view with an image stamp in
    /// `timing` takes its joints from the trajectory at that stamp (plus
    /// its camera's time offset), the others keep their frame's; camera
    /// `c`'s time offset is solved where `solve[c]` (appended after the
    /// other unknowns).
    pub fn with_timing(mut self, timing: ViewTiming, solve: &[bool]) -> Self {
        for o in &self.observations {
            let key = (o.frame, o.camera);
            if timing.stamp(o.camera, o.frame).is_some() && !self.sample_of.contains_key(&key) {
                self.sample_of.insert(key, self.samples.len());
                self.samples.push(ArmSample::View {
                    frame: o.frame,
                    camera: o.camera,
                });
            }
        }
        for (c, slot) in self.time_index.iter_mut().enumerate() {
            if solve.get(c).copied().unwrap_or(false) {
                *slot = Some(self.num_global);
                self.num_global += 1;
            }
        }
        self.timing = Some(timing);
        self
    }

    /// Solves the bow of each board `b` where `solve[b]` (2 unknowns each,
    /// appended after the others).
    pub fn with_board_warps(mut self, solve: &[bool]) -> Self {
        for (b, slot) in self.warp_index.iter_mut().enumerate() {
            if solve.get(b).copied().unwrap_or(false) && slot.is_none() {
                *slot = Some(self.num_global);
                self.num_global += 2;
            }
        }
        self
    }

    /// First global index of board `b`'s bow, if solved.
    pub fn warp_param_index(&self, b: usize) -> Option<usize> {
        self.warp_index.get(b).copied().flatten()
    }

    /// Corner `id` of board `b` at `s`'s bow (`None`: no such corner).
    fn board_point(&self, s: &KinState, b: usize, id: usize) -> Option<Vec3> {
        let p = self.boards.get(b)?.0.get(id)?;
        let shape = self.warp_shape.get(b)?.get(id)?;
        let w = s.board_warps.get(b).copied().unwrap_or([0.0; 2]);
        Some(p + Vec3::z() * (w[0] * shape[0] + w[1] * shape[1]))
    }

    /// Global index of lens parameter `k` of camera `c`, if solved.
    pub fn lens_param_index(&self, c: usize, k: usize) -> Option<usize> {
        self.lens_index
            .get(c)
            .and_then(|i| i.get(k).copied().flatten())
    }

    /// First global index of camera `c`'s pose, if solved.
    pub fn pose_param_index(&self, c: usize) -> Option<usize> {
        self.pose_index.get(c).copied().flatten()
    }

    /// First global index of board `b`'s pose, if solved.
    pub fn board_param_index(&self, b: usize) -> Option<usize> {
        self.board_index.get(b).copied().flatten()
    }

    /// Global index of joint `k`'s link-length error, if solved.
    pub fn link_param_index(&self, k: usize) -> Option<usize> {
        self.link_index.get(k).copied().flatten()
    }

    /// Global index of joint `k`'s offset, if solved.
    pub fn offset_param_index(&self, k: usize) -> Option<usize> {
        self.offset_index.get(k).copied().flatten()
    }

    /// Global index of camera `c`'s time offset, if solved.
    pub fn time_offset_param_index(&self, c: usize) -> Option<usize> {
        self.time_index.get(c).copied().flatten()
    }

    /// The arm sample observation `o` is seen at.
    fn sample_index(&self, o: &KinObservation) -> usize {
        self.sample_of
            .get(&(o.frame, o.camera))
            .copied()
            .unwrap_or(o.frame)
    }

    /// Joint angles (offsets added) of an arm sample, and a stamped view's
    /// joint rates; `None` for a frame out of range.
    fn sample_joints(&self, s: &KinState, a: ArmSample) -> Option<(Vec<f64>, Option<Vec<f64>>)> {
        let (mut q, q_dot) = match (a, &self.timing) {
            (ArmSample::View { frame, camera }, Some(t)) => {
                let dt = s.time_offsets.get(camera).copied().unwrap_or(0.0);
                let js = t.joints_at(camera, frame, dt)?;
                (js.q, Some(js.q_dot))
            }
            (ArmSample::Frame(f) | ArmSample::View { frame: f, .. }, _) => {
                (self.joints.get(f)?.clone(), None)
            }
        };
        q.resize(self.chain.dof(), 0.0);
        for (v, o) in q.iter_mut().zip(&s.joint_offsets) {
            *v += o;
        }
        Some((q, q_dot))
    }

    /// Kinematics of every arm sample (`None` for a frame out of range),
    /// with the chain's Jacobian where an offset or a time offset needs it.
    fn frame_kinematics(&self, s: &KinState, jacobians: bool) -> Vec<Option<FrameKin>> {
        let any_offset = self.offset_index.iter().any(Option::is_some);
        let any_link = self.link_index.iter().any(Option::is_some);
        let dl = &s.link_errors;
        self.samples
            .iter()
            .map(|&a| {
                let (q, q_dot) = self.sample_joints(s, a)?;
                let timed = matches!(a, ArmSample::View { camera, .. }
                    if self.time_offset_param_index(camera).is_some());
                Some(if jacobians && (any_offset || timed || any_link) {
                    let mut j = Matrix6xX::zeros(q.len());
                    let mut l = any_link.then(|| Matrix6xX::zeros(q.len()));
                    let t = self
                        .chain
                        .jacobian_with_links_into(&q, dl, &mut j, l.as_mut());
                    FrameKin {
                        world_from_tool: t,
                        jacobian: Some(j),
                        link_jacobian: l,
                        q_dot,
                    }
                } else {
                    FrameKin {
                        world_from_tool: self.chain.forward_with_links(&q, dl),
                        jacobian: None,
                        link_jacobian: None,
                        q_dot,
                    }
                })
            })
            .collect()
    }

    /// Point in the camera's parent frame, and `parent_from_mount`.
    fn parent_point(
        &self,
        kind: CameraKind,
        mount: Mount,
        t: &Iso3,
        p_mount: &Point3<f64>,
    ) -> (Point3<f64>, Iso3) {
        let parent_from_mount = match (kind, mount) {
            (CameraKind::Hand, Mount::Tool) | (CameraKind::External, Mount::World) => {
                Iso3::identity()
            }
            (CameraKind::External, Mount::Tool) => *t,
            (CameraKind::Hand, Mount::World) => t.inverse(),
        };
        (parent_from_mount * p_mount, parent_from_mount)
    }

    /// Predicted pixel of one observation (`None` if it cannot be
    /// projected).
    pub fn predict(&self, s: &KinState, o: &KinObservation) -> Option<Vector2<f64>> {
        let (_, mount) = self.boards.get(o.board)?;
        let p = self.board_point(s, o.board, o.corner)?;
        let (q, _) = self.sample_joints(s, *self.samples.get(self.sample_index(o))?)?;
        let t = self.chain.forward_with_links(&q, &s.link_errors);
        let p_mount = s.mount_from_board.get(o.board)? * Point3::from(p);
        let (p_parent, _) = self.parent_point(*self.kinds.get(o.camera)?, *mount, &t, &p_mount);
        let p_cam = s.cam_from_parent.get(o.camera)? * p_parent;
        s.cameras.get(o.camera)?.project(&p_cam.coords)
    }
}

/// `d p_parent / d x` at a frame for tip twists `jac` per unit of `x`
/// (joint angles, or link-length errors); `None` when the kinematics does
/// not move the point relative to the camera's parent: the world-frame
/// point the kinematics moves, and the sign of its effect.
fn offset_sensitivity(
    jac: &Matrix6xX<f64>,
    t: &Iso3,
    kind: CameraKind,
    mount: Mount,
    p_parent: &Point3<f64>,
    p_mount: &Point3<f64>,
) -> Option<nalgebra::Matrix3xX<f64>> {
    let o_w = t.translation.vector;
    match (kind, mount) {
        (CameraKind::External, Mount::Tool) => {
            let a = p_parent.coords - o_w;
            Some(jac.fixed_rows::<3>(0) - skew(&a) * jac.fixed_rows::<3>(3))
        }
        (CameraKind::Hand, Mount::World) => {
            let a = p_mount.coords - o_w;
            let rt: Matrix3<f64> = t.rotation.to_rotation_matrix().matrix().transpose();
            Some(-rt * (jac.fixed_rows::<3>(0) - skew(&a) * jac.fixed_rows::<3>(3)))
        }
        _ => None,
    }
}

/// Where a corner is for the arm's columns: its camera's kind, its board's
/// mount, and the point in the camera's parent and the board's mount frame.
struct ArmPoint<'a> {
    kind: CameraKind,
    mount: Mount,
    p_parent: &'a Point3<f64>,
    p_mount: &'a Point3<f64>,
}

impl KinematicProblem {
    /// The columns of the arm's unknowns (link lengths, joint offsets, the
    /// camera's time offset) of one corner; `d_parent` is `d uv / d
    /// p_parent`.
    fn push_arm_columns<const N: usize>(
        &self,
        cols: &mut GlobalColumns<N>,
        fk: &FrameKin,
        camera: usize,
        at: &ArmPoint<'_>,
        d_parent: &nalgebra::Matrix2x3<f64>,
    ) {
        let t = &fk.world_from_tool;
        let sens = |jac: &Matrix6xX<f64>| {
            offset_sensitivity(jac, t, at.kind, at.mount, at.p_parent, at.p_mount)
                .map(|s| d_parent * s)
        };
        let dof = self.chain.dof();
        if let Some(j) = fk.link_jacobian.as_ref().and_then(sens) {
            for k in 0..dof {
                if let Some(i) = self.link_param_index(k) {
                    cols.push(i, j.column(k).into_owned());
                }
            }
        }
        let Some(j) = fk.jacobian.as_ref().and_then(sens) else {
            return;
        };
        for k in 0..dof {
            if let Some(i) = self.offset_param_index(k) {
                cols.push(i, j.column(k).into_owned());
            }
        }
        if let (Some(i), Some(q_dot)) = (self.time_offset_param_index(camera), &fk.q_dot) {
            cols.push(i, &j * nalgebra::DVector::from_column_slice(q_dot));
        }
    }
}

impl BlockProblem for KinematicProblem {
    type State = KinState;

    fn num_global(&self) -> usize {
        self.num_global
    }

    fn num_blocks(&self) -> usize {
        0
    }

    fn evaluate(
        &self,
        s: &KinState,
        jacobians: bool,
        sink: &mut dyn FnMut(&Residual<'_>),
    ) -> Result<(), SolverError> {
        let kin = self.frame_kinematics(s, jacobians);
        let mut cols = GlobalColumns::<{ MAX_PARAMS + 15 + 2 * MAX_OFFSET_JOINTS }>::default();
        for (o, _) in self
            .observations
            .iter()
            .zip(&self.active)
            .filter(|(_, a)| **a)
        {
            let missing = || SolverError::OutOfRange {
                corner: o.corner,
                board: Some(o.board),
                frame: o.frame,
                camera: o.camera,
            };
            let (_, mount) = self.boards.get(o.board).ok_or_else(missing)?;
            let p = self.board_point(s, o.board, o.corner).ok_or_else(missing)?;
            let fk = kin
                .get(self.sample_index(o))
                .and_then(Option::as_ref)
                .ok_or_else(missing)?;
            let kind = *self.kinds.get(o.camera).ok_or_else(missing)?;
            let b_pose = s.mount_from_board.get(o.board).ok_or_else(missing)?;
            let c_pose = s.cam_from_parent.get(o.camera).ok_or_else(missing)?;
            let cam = s.cameras.get(o.camera).ok_or_else(missing)?;
            let p_mount = b_pose * Point3::from(p);
            let (p_parent, parent_from_mount) =
                self.parent_point(kind, *mount, &fk.world_from_tool, &p_mount);
            let p_cam = c_pose * p_parent;
            let Some((uv, d_point, d_params)) = cam.project_with_jacobians(&p_cam.coords) else {
                return Err(SolverError::NotProjectable {
                    corner: o.corner,
                    board: Some(o.board),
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
            let r_c: Matrix3<f64> = *c_pose.rotation.to_rotation_matrix().matrix();
            cols.clear();
            for k in 0..cam.lens.num_params() {
                if let Some(i) = self.lens_param_index(o.camera, k) {
                    cols.push(i, d_params.column(k).into_owned());
                }
            }
            if let Some(i0) = self.pose_param_index(o.camera) {
                cols.push_pose(i0, &(d_point * perturbation_jacobian(&p_cam.coords)));
            }
            let m: Matrix3<f64> = *parent_from_mount.rotation.to_rotation_matrix().matrix();
            if let Some(i0) = self.board_param_index(o.board) {
                cols.push_pose(
                    i0,
                    &(d_point * r_c * m * perturbation_jacobian(&p_mount.coords)),
                );
            }
            if let Some(i0) = self.warp_param_index(o.board) {
                // d p_cam / d w_k = R_c R_parent_mount R_mount_board e_z shape_k.
                let normal = r_c * m * (b_pose.rotation * Vec3::z());
                let shape = self.warp_shape[o.board][o.corner];
                for (k, sk) in shape.iter().enumerate() {
                    cols.push(i0 + k, d_point * normal * *sk);
                }
            }
            let arm = ArmPoint {
                kind,
                mount: *mount,
                p_parent: &p_parent,
                p_mount: &p_mount,
            };
            self.push_arm_columns(&mut cols, fk, o.camera, &arm, &(d_point * r_c));
            sink(&Residual {
                r,
                weight: o.weight,
                global_index: cols.index(),
                global_jacobian: cols.columns(),
                block: None,
            });
        }
        evaluate_priors(
            &self.priors,
            &s.cameras,
            |c, k| self.lens_param_index(c, k),
            sink,
        );
        Ok(())
    }

    fn retract(&self, s: &KinState, g: &DVector<f64>, _blocks: &[Vector6<f64>]) -> KinState {
        let mut out = s.clone();
        for (c, cam) in out.cameras.iter_mut().enumerate() {
            *cam = cam.stepped(|k| self.lens_param_index(c, k).map(|i| g[i]));
        }
        for (c, pose) in out.cam_from_parent.iter_mut().enumerate() {
            if let Some(i0) = self.pose_param_index(c) {
                *pose = perturb_left(pose, &Vector6::from_fn(|k, _| g[i0 + k]));
            }
        }
        for (b, pose) in out.mount_from_board.iter_mut().enumerate() {
            if let Some(i0) = self.board_param_index(b) {
                *pose = perturb_left(pose, &Vector6::from_fn(|k, _| g[i0 + k]));
            }
        }
        for (k, v) in out.joint_offsets.iter_mut().enumerate() {
            if let Some(i) = self.offset_param_index(k) {
                *v += g[i];
            }
        }
        out.link_errors.resize(self.chain.dof(), 0.0);
        for (k, v) in out.link_errors.iter_mut().enumerate() {
            if let Some(i) = self.link_param_index(k) {
                *v += g[i];
            }
        }
        out.board_warps.resize(self.boards.len(), [0.0; 2]);
        for (b, w) in out.board_warps.iter_mut().enumerate() {
            if let Some(i0) = self.warp_param_index(b) {
                w[0] += g[i0];
                w[1] += g[i0 + 1];
            }
        }
        out.time_offsets.resize(self.kinds.len(), 0.0);
        for (c, v) in out.time_offsets.iter_mut().enumerate() {
            if let Some(i) = self.time_offset_param_index(c) {
                *v += g[i];
            }
        }
        out
    }
}

impl RobustProblem for KinematicProblem {
    fn num_observations(&self) -> usize {
        self.observations.len()
    }

    fn residual_norm(&self, s: &KinState, i: usize) -> f64 {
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

    /// Each camera has its own threshold (cameras differ in resolution and
    /// lens).
    fn threshold_group(&self, i: usize) -> usize {
        self.observations[i].camera
    }

    /// One camera's image of one frame.
    fn view_of(&self, i: usize) -> (usize, usize) {
        let o = &self.observations[i];
        (o.camera, o.frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::trajectory::JointTrajectory;
    use crate::rig::Rig;

    /// A smooth joint trajectory through `q0` (t = 0) and `q1` (t = 1),
    /// sampled every 10 ms, and stamps of three of the four views (the
    /// external camera's frame 0 keeps its frame's joints), each mid-way
    /// between samples so the central differences stay on one segment.
    fn timing(names: &[String], q0: &[f64], q1: &[f64]) -> ViewTiming {
        let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.01).collect();
        let rows = times
            .iter()
            .map(|t| {
                (0..q0.len())
                    .map(|k| q0[k] + (q1[k] - q0[k]) * t + 0.05 * (3.0 * t + k as f64).sin())
                    .collect()
            })
            .collect();
        let trajectory = JointTrajectory::new(names.to_vec(), times, rows).unwrap();
        let stamps = vec![
            BTreeMap::from([(0, 0.3355), (1, 0.6125)]),
            BTreeMap::from([(1, 0.4445)]),
        ];
        ViewTiming { trajectory, stamps }
    }

    /// Every analytic column against central differences through
    /// `retract`, on the default rig: a hand camera on the world board, an
    /// external camera on the tool board, joint offsets and link lengths
    /// solved; then again
    /// with a moving arm (stamped views, both cameras' time offsets).
    #[test]
    fn jacobians_match_finite_differences() {
        let rig = Rig::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/rigs/chiba-mvhand"
        )))
        .unwrap();
        let hand = rig
            .cameras
            .iter()
            .position(|c| c.kind == CameraKind::Hand)
            .unwrap();
        let ext = rig
            .cameras
            .iter()
            .position(|c| c.kind == CameraKind::External)
            .unwrap();
        let cams = [rig.cameras[hand].clone(), rig.cameras[ext].clone()];
        let models = [cams[0].model, cams[1].model];
        let boards: Vec<(Vec<Vec3>, Mount)> = rig
            .targets
            .iter()
            .map(|t| (t.board.corners(), t.mount))
            .collect();
        let world_board = rig
            .targets
            .iter()
            .position(|t| t.mount == Mount::World)
            .unwrap();
        let tool_board = rig
            .targets
            .iter()
            .position(|t| t.mount == Mount::Tool)
            .unwrap();
        let q0 = rig.home_joints.clone();
        let q1: Vec<f64> = q0
            .iter()
            .enumerate()
            .map(|(k, v)| v + 0.05 * k as f64)
            .collect();
        let mut obs = Vec::new();
        for f in 0..2 {
            for k in [0, 5, 12] {
                obs.push(KinObservation {
                    camera: 0,
                    frame: f,
                    board: world_board,
                    corner: k,
                    pixel: Vector2::new(100.0, 80.0),
                    weight: 1.0,
                });
                obs.push(KinObservation {
                    camera: 1,
                    frame: f,
                    board: tool_board,
                    corner: k,
                    pixel: Vector2::new(250.0, 260.0),
                    weight: 1.0,
                });
            }
        }
        let unknowns = KinUnknowns {
            lens: vec![[true; MAX_PARAMS]; 2],
            pose: vec![true; 2],
            board: vec![true; boards.len()],
            joint_offsets: vec![true; rig.arm.dof()],
            links: vec![true; rig.arm.dof()],
        };
        let prob = KinematicProblem::new(
            rig.arm.clone(),
            vec![q0.clone(), q1.clone()],
            vec![cams[0].kind, cams[1].kind],
            boards,
            obs,
            &models,
            &unknowns,
        );
        let state = KinState {
            cameras: models.to_vec(),
            cam_from_parent: cams.iter().map(|c| c.parent_from_cam.inverse()).collect(),
            mount_from_board: rig.targets.iter().map(|t| t.parent_from_board).collect(),
            joint_offsets: vec![0.01; rig.arm.dof()],
            time_offsets: vec![0.002, -0.003],
            link_errors: (0..rig.arm.dof())
                .map(|k| 0.001 * k as f64 - 0.002)
                .collect(),
            board_warps: vec![[0.0; 2]; 2],
        };
        let links = (0..rig.arm.dof())
            .filter(|&k| prob.link_param_index(k).is_some())
            .count();
        assert!(links >= 3, "{links} link-length columns");
        let worst = worst_jacobian_error(&prob, &state);
        assert!(worst < 1e-5, "worst relative Jacobian error {worst:e}");
        let moving = prob
            .clone()
            .with_timing(timing(rig.arm.joint_names(), &q0, &q1), &[true, true]);
        assert_eq!(moving.num_global(), prob.num_global() + 2);
        assert_eq!(moving.samples.len(), 2 + 3);
        let worst = worst_jacobian_error(&moving, &state);
        assert!(
            worst < 1e-5,
            "moving arm: worst relative Jacobian error {worst:e}"
        );
        // The time columns are not zero: the offsets are observable.
        let i = moving.time_offset_param_index(1).unwrap();
        let mut seen = 0.0f64;
        moving
            .evaluate(&state, true, &mut |r| {
                for (&k, c) in r.global_index.iter().zip(r.global_jacobian) {
                    if k == i {
                        seen = seen.max(c.norm());
                    }
                }
            })
            .unwrap();
        assert!(seen > 1.0, "time-offset column {seen} px/s");
        // Every board bowed, its bow solved: those columns too.
        let bowed = prob.clone().with_board_warps(&[true, true]);
        assert_eq!(bowed.num_global(), prob.num_global() + 4);
        let state = KinState {
            board_warps: vec![[0.002, -0.001], [-0.0005, 0.0015]],
            ..state
        };
        // Rebuilt with other unknowns (links held, as the rig solve does)
        // the bows stay solved.
        let again = bowed.with_unknowns(&bowed.unknowns.clone());
        assert!(again.warp_param_index(1).is_some());
        assert_eq!(again.num_global(), bowed.num_global());
        let worst = worst_jacobian_error(&bowed, &state);
        assert!(
            worst < 1e-5,
            "bowed boards: worst relative Jacobian error {worst:e}"
        );
    }

    /// The largest relative difference between the analytic Jacobian and
    /// central differences through `retract`.
    fn worst_jacobian_error(prob: &KinematicProblem, state: &KinState) -> f64 {
        let ng = prob.num_global();
        let mut jac: Vec<Vec<Vector2<f64>>> = Vec::new();
        prob.evaluate(state, true, &mut |r| {
            let mut row = vec![Vector2::zeros(); ng];
            for (&i, c) in r.global_index.iter().zip(r.global_jacobian) {
                row[i] += c;
            }
            jac.push(row);
        })
        .unwrap();
        let resid = |s: &KinState| {
            let mut v = Vec::new();
            prob.evaluate(s, false, &mut |r| v.push(r.r)).unwrap();
            v
        };
        let mut worst: f64 = 0.0;
        for x in 0..ng {
            let h = 1e-6;
            let step = |sgn: f64| {
                let mut g = DVector::zeros(ng);
                g[x] = sgn * h;
                resid(&prob.retract(state, &g, &[]))
            };
            let (p, m) = (step(1.0), step(-1.0));
            for (r, (a, b)) in p.iter().zip(&m).enumerate() {
                let fd = (a - b) / (2.0 * h);
                let an = jac[r][x];
                worst = worst.max((fd - an).norm() / fd.norm().max(an.norm()).max(1.0));
            }
        }
        worst
    }
}
