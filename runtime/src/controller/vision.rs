//! Steps 1 and 3 of the controller: the stereo pair into the filter, the
//! joint history, and the visual servo of eq. (10)-(16) (see the module
//! docs of [`super`] for the reading of eq. 10).

use nalgebra::{Point3, Vector2};

use super::kalman;
use super::servo::{self, camera_rows, orientation_jacobian};
use super::{
    CatchController, HISTORY, HandMeasurement, HistoryEntry, JointVec, PlanBasis, Rejections,
    StereoMeasurement,
};
use crate::geometry::{Iso3, Vec3};

/// Largest distance (s) between an exposure and the history step it uses.
const HISTORY_MATCH_S: f64 = 1.5e-3;

/// The ball positions one servo update needs (world, m).
#[derive(Debug, Clone, Copy)]
struct BallPoints {
    /// The best current estimate at the exposure: the linearisation point.
    x_hat: Vec3,
    /// The running plan's flight at the exposure: projected for `m_d`.
    x_plan: Vec3,
    /// The latency displacement `dx` of eq. (10) (zero when off).
    dx: Vec3,
}

/// The estimate and the plan's flight now (for the latency term `dx`).
type Now = Option<(Vec3, Vec3)>;

/// What a frame's rows need of its exposure step: shared by the frames
/// of one step (synchronised cameras), so computed once per step.
#[derive(Debug, Clone, Copy)]
struct Linearisation {
    /// The history step's time.
    t: f64,
    /// `world_from_tool` at the measured and at the planned joints.
    frames: (Iso3, Iso3),
    /// The ball positions.
    points: BallPoints,
    /// `o_ref - o_i`.
    shift: JointVec,
}

impl CatchController {
    /// Step 1: a fresh, finite stereo frame triangulated into the filter
    /// (not while the filter is frozen).
    pub(super) fn stereo_update(&mut self, t: f64, s: &StereoMeasurement, rej: &mut Rejections) {
        let all = [
            s.t_img,
            s.uv_left[0],
            s.uv_left[1],
            s.uv_right[0],
            s.uv_right[1],
        ];
        if !all.iter().all(|v| v.is_finite()) {
            rej.non_finite += 1;
            return;
        }
        let age = t - s.t_img;
        if !(age >= 0.0 && age <= self.cfg.stereo_max_age_s) || s.t_img <= self.last_stereo_t {
            rej.stale += 1;
            return;
        }
        self.last_stereo_t = s.t_img;
        if self.frozen {
            return;
        }
        let uv_l = Vector2::new(s.uv_left[0], s.uv_left[1]);
        let uv_r = Vector2::new(s.uv_right[0], s.uv_right[1]);
        match self.stereo.triangulate(&uv_l, &uv_r) {
            Ok(tri) => match self.filter.update(s.t_img, &tri.p, &tri.cov_m2) {
                Ok(()) => self.last_ball_t = s.t_img,
                Err(kalman::Rejection::Stale) => rej.stale += 1,
                Err(kalman::Rejection::NonFinite) => rej.non_finite += 1,
                Err(kalman::Rejection::Outlier) => {
                    self.last_outlier_t = s.t_img;
                    rej.geometry += 1;
                }
            },
            Err(_) => rej.geometry += 1,
        }
    }

    /// Records step `t`: measured joints, the plan, and the running plan's
    /// flight (already advanced to `t`).
    pub(super) fn push_history(&mut self, t: f64, q: &JointVec, q_plan: &JointVec) {
        self.head = (self.head + 1) % HISTORY;
        let basis = self.basis;
        // The filter's state is at most a stereo period old (or, frozen,
        // predicted to now): a step or two of the flight model.
        let estimate = if self.filter.is_initialised() {
            self.filter.predict_at(t)
        } else {
            (Vec3::zeros(), Vec3::zeros())
        };
        if let Some(e) = self.history.get_mut(self.head) {
            *e = HistoryEntry {
                t,
                q: *q,
                q_plan: *q_plan,
                basis,
                estimate,
            };
        }
        self.filled = (self.filled + 1).min(HISTORY);
    }

    /// The history step nearest to `t` (within [`HISTORY_MATCH_S`]).
    fn history_at(&self, t: f64) -> Option<HistoryEntry> {
        let mut best: Option<(f64, &HistoryEntry)> = None;
        for k in 0..self.filled {
            let idx = (self.head + HISTORY - k) % HISTORY;
            let e = self.history.get(idx)?;
            let d = (e.t - t).abs();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, e));
            }
            if e.t < t {
                break; // older entries are farther
            }
        }
        match best {
            Some((d, e)) if d <= HISTORY_MATCH_S => Some(*e),
            _ => None,
        }
    }

    /// Step 3: one stacked update of eq. (10)/(14) over every hand
    /// camera's newest frame ([`Self::accept_hand`]), turned into the offset
    /// of eq. (15). The cameras expose on their own clocks, so each frame
    /// is linearised at its own exposure (its joints, plan and plan flight
    /// from the history) and asks for the offset `o*` that satisfies it:
    /// `J_i (o* - o_i) = r_i` with `o_i = q(t_i) - q_plan(t_i)` the offset
    /// the arm had then; solved for `o* - o_ref` about the newest frame's.
    /// Returns the cameras used and whether the offset was measured.
    pub(super) fn servo_update(
        &mut self,
        t: f64,
        hand: &[HandMeasurement],
        rej: &mut Rejections,
    ) -> (u32, bool) {
        if self.accept_hand(t, hand, rej) == 0 {
            return (0, false);
        }
        let t_ref = self
            .latest
            .iter()
            .flatten()
            .map(|h| h.t_img)
            .fold(f64::NEG_INFINITY, f64::max);
        let Some(reference) = self.history_at(t_ref).filter(|e| e.basis.is_some()) else {
            return (0, false);
        };
        self.dls.clear();
        self.add_orientation_rows(&reference);
        let o_ref = reference.q - reference.q_plan;
        let plan = reference.basis.map(|b| b.plan);
        let mut used = 0;
        // The orientation rows left `self.jac` at no frame's step.
        let mut cache = None;
        let now = self.now_points(t, &reference);
        for i in 0..self.latest.len() {
            let Some(h) = self.latest.get(i).copied().flatten() else {
                continue;
            };
            if t_ref - h.t_img > self.cfg.stack_window_s {
                continue;
            }
            if self.add_frame(&h, (&o_ref, plan), &now, &mut cache, rej) {
                used += 1;
            }
        }
        if used == 0 {
            return (0, false);
        }
        self.last_hand_t = t_ref;
        let Some(mut dq) = self.dls.solve(self.cfg.damping_px_per_rad) else {
            return (0, false);
        };
        let big = dq.amax();
        if big > self.cfg.max_servo_step_rad {
            dq *= self.cfg.max_servo_step_rad / big;
        }
        let ok = self
            .offset
            .measure(t_ref, &(reference.q + dq), &reference.q_plan);
        if ok && self.first_correction_t.is_none() {
            self.first_correction_t = Some(t);
        }
        (used, ok)
    }

    /// Keeps each camera's newest usable frame among `hand` (known,
    /// available, finite, not older than the age limit nor from the
    /// future, newer than that camera's last); the others are counted in
    /// `rej`. Returns how many were new.
    fn accept_hand(&mut self, t: f64, hand: &[HandMeasurement], rej: &mut Rejections) -> u32 {
        let mut fresh = 0;
        for h in hand {
            let known = self.hand.get(h.camera).is_some_and(|c| c.is_some());
            let finite = h.t_img.is_finite() && h.uv.iter().all(|v| v.is_finite());
            let age = t - h.t_img;
            let newer = self
                .latest
                .get(h.camera)
                .copied()
                .flatten()
                .is_none_or(|old| h.t_img > old.t_img);
            if known && finite && (0.0..=self.cfg.hand_max_age_s).contains(&age) && newer {
                if let Some(slot) = self.latest.get_mut(h.camera) {
                    *slot = Some(*h);
                    fresh += 1;
                }
            } else {
                self.classify_reject(h, rej);
            }
        }
        fresh
    }

    /// Orientation rows (eq. 11-14) at the reference frame: keep the
    /// plan's palm normal.
    fn add_orientation_rows(&mut self, e: &HistoryEntry) {
        let n = self.dof;
        let world_from_tool = self
            .arm
            .jacobian_into(e.q.as_slice().get(..n).unwrap_or(&[]), &mut self.jac);
        let world_from_tool_plan = self
            .arm
            .forward(e.q_plan.as_slice().get(..n).unwrap_or(&[]));
        let z_d = world_from_tool_plan.rotation * Vec3::z();
        let z = world_from_tool.rotation * Vec3::z();
        let err = servo::orientation_error(&z_d, &z);
        let je = orientation_jacobian(&z_d, &z, &self.jac);
        let w = self.cfg.orientation_weight_px;
        self.dls.add_rows(&je, &(-err), w * w);
        self.add_yaw_row(&world_from_tool, &world_from_tool_plan);
    }

    /// The turn about the palm normal, which eq. (11)-(14) leave free,
    /// held to the plan's with [`super::ControllerConfig::yaw_weight_px`]
    /// (0: free): otherwise the damped solution spends the directions the
    /// images do not see (the ball's depth while it is far) on joint
    /// motions that drift the hand sideways.
    fn add_yaw_row(&mut self, world_from_tool: &Iso3, world_from_tool_plan: &Iso3) {
        let w = self.cfg.yaw_weight_px;
        if w <= 0.0 {
            return;
        }
        let z = world_from_tool.rotation * Vec3::z();
        let x = world_from_tool.rotation * Vec3::x();
        let x_d = world_from_tool_plan.rotation * Vec3::x();
        // Angle from x to the plan's x about z (small-angle, in the palm plane).
        let yaw = z.dot(&x.cross(&x_d));
        let mut row = servo::Rows1::zeros();
        for (k, col) in self.jac.column_iter().take(super::MAX_DOF).enumerate() {
            row[(0, k)] = z.dot(&Vec3::new(col[3], col[4], col[5]));
        }
        self.dls
            .add_rows(&row, &nalgebra::SVector::<f64, 1>::new(yaw), w * w);
    }

    /// Adds frame `h`'s two rows, linearised at its own exposure, asking
    /// for the offset about `o_ref` (see [`Self::servo_update`]); only a
    /// frame taken under the same plan (offsets from different plans do
    /// not compare).
    fn add_frame(
        &mut self,
        h: &HandMeasurement,
        (o_ref, plan): (&JointVec, Option<u32>),
        now: &Now,
        cache: &mut Option<Linearisation>,
        rej: &mut Rejections,
    ) -> bool {
        let Some((entry, basis)) = self
            .history_at(h.t_img)
            .and_then(|e| e.basis.map(|b| (e, b)))
            .filter(|(_, b)| Some(b.plan) == plan)
        else {
            rej.stale += 1;
            return false;
        };
        let lin = match *cache {
            Some(c) if c.t == entry.t => c,
            _ => self.linearise(h.t_img, &entry, &basis, (o_ref, now)),
        };
        *cache = Some(lin);
        let frames = (&lin.frames.0, &lin.frames.1);
        self.add_camera_rows(h, frames, &lin.points, &lin.shift, rej)
    }

    /// The Jacobian (into `self.jac`), poses and ball positions at history
    /// step `entry` for an exposure at `t_img`.
    fn linearise(
        &mut self,
        t_img: f64,
        entry: &HistoryEntry,
        basis: &PlanBasis,
        (o_ref, now): (&JointVec, &Now),
    ) -> Linearisation {
        let n = self.dof;
        let qs = entry.q.as_slice().get(..n).unwrap_or(&[]);
        let world_from_tool = self.arm.jacobian_into(qs, &mut self.jac);
        let world_from_tool_plan = self
            .arm
            .forward(entry.q_plan.as_slice().get(..n).unwrap_or(&[]));
        let points = if self.frozen {
            // A frozen estimate drifts from the ball; the servo has kept the
            // hand-to-ball relation of the plan, so the ball is best placed
            // where the plan's flight is, moved with the hand's correction
            // (and the latency term is zero: the estimate is the plan's).
            let (x_plan, _) = basis.at(&self.cfg.filter.model, t_img);
            let moved =
                world_from_tool.translation.vector - world_from_tool_plan.translation.vector;
            BallPoints {
                x_hat: x_plan + moved,
                x_plan,
                dx: Vec3::zeros(),
            }
        } else {
            self.ball_points(t_img, entry, basis, now)
        };
        Linearisation {
            t: entry.t,
            frames: (world_from_tool, world_from_tool_plan),
            points,
            shift: o_ref - (entry.q - entry.q_plan),
        }
    }

    /// The estimate and the plan's flight at the exposure `t_img` (both from
    /// the history step `entry`: the estimate then, the flight from
    /// `basis`), and the latency displacement `dx = (x_hat(t) - x_hat(t_img))
    /// - (x_plan(t) - x_plan(t_img))` from the values `now` (zero without).
    fn ball_points(
        &self,
        t_img: f64,
        entry: &HistoryEntry,
        basis: &PlanBasis,
        now: &Now,
    ) -> BallPoints {
        let model = self.cfg.filter.model;
        let (p, v) = entry.estimate;
        let (x_hat, _) = model.propagate(&p, &v, t_img - entry.t);
        let (x_plan, _) = basis.at(&model, t_img);
        let dx = match now {
            Some((x_hat_now, x_plan_now)) => (x_hat_now - x_hat) - (x_plan_now - x_plan),
            None => Vec3::zeros(),
        };
        BallPoints { x_hat, x_plan, dx }
    }

    /// The estimate and the reference plan's flight now, for the latency
    /// term (`None` when it is off or the filter is frozen).
    fn now_points(&self, t: f64, reference: &HistoryEntry) -> Now {
        let basis = reference
            .basis
            .filter(|_| self.cfg.latency_dx && !self.frozen)?;
        let (x_hat_now, _) = self.filter.predict_at(t);
        let (x_plan_now, _) = basis.at(&self.cfg.filter.model, t);
        Some((x_hat_now, x_plan_now))
    }

    /// Adds the two image rows of measurement `h` (eq. 10) to the damped
    /// least squares: the Jacobian at the measured joints (`frames.0`,
    /// `world_from_tool` at the exposure, with `self.jac`) and the estimate
    /// `x_hat`; the residual `m_d - m_all - J_b dx - J_m shift`, `m_d` the plan's
    /// flight `x_plan` projected with the arm at the plan (`frames.1`),
    /// `m_all` the undistorted centroid. `false` (counted in `rej`) if the
    /// measurement is rejected.
    fn add_camera_rows(
        &mut self,
        h: &HandMeasurement,
        (world_from_tool, world_from_tool_plan): (&Iso3, &Iso3),
        points: &BallPoints,
        shift: &JointVec,
        rej: &mut Rejections,
    ) -> bool {
        let cam = match self.hand.get(h.camera) {
            Some(Some(c)) => *c,
            _ => {
                rej.unknown_camera += 1;
                return false;
            }
        };
        if !(h.uv.iter().all(|v| v.is_finite()) && h.t_img.is_finite()) {
            rej.non_finite += 1;
            return false;
        }
        let Ok(m_all) = cam.model.undistort_pixel(&Vector2::new(h.uv[0], h.uv[1])) else {
            rej.geometry += 1;
            return false;
        };
        let Some(rows) = camera_rows(&cam.servo, world_from_tool, &self.jac, &points.x_hat) else {
            rej.geometry += 1;
            return false;
        };
        let plan_cam = world_from_tool_plan * cam.servo.tool_from_cam;
        let x_c_plan = (plan_cam.inverse() * Point3::from(points.x_plan)).coords;
        let Some(m_d) = cam.servo.pinhole.project(&x_c_plan) else {
            rej.geometry += 1;
            return false;
        };
        let r = m_d - m_all - rows.j_b * points.dx - rows.j_m * shift;
        if !(r.norm().is_finite() && r.norm() <= self.cfg.max_residual_px) {
            rej.inconsistent += 1;
            return false;
        }
        self.dls.add_rows(&rows.j_m, &r, 1.0)
    }

    fn classify_reject(&self, h: &HandMeasurement, rej: &mut Rejections) {
        if self.hand.get(h.camera).is_none_or(|c| c.is_none()) {
            rej.unknown_camera += 1;
        } else if !(h.uv.iter().all(|v| v.is_finite()) && h.t_img.is_finite()) {
            rej.non_finite += 1;
        } else {
            // Too old, from the future, already used, no joint history, or
            // no plan running at the exposure.
            rej.stale += 1;
        }
    }
}
