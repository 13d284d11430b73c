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
struct BallPoints {
    /// The best current estimate at the exposure: the linearisation point.
    x_hat: Vec3,
    /// The running plan's flight at the exposure: projected for `m_d`.
    x_plan: Vec3,
    /// The latency displacement `dx` of eq. (10) (zero when off).
    dx: Vec3,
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
        if let Some(e) = self.history.get_mut(self.head) {
            *e = HistoryEntry {
                t,
                q: *q,
                q_plan: *q_plan,
                basis,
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

    /// Step 3: one stacked update of eq. (10)/(14) from the newest usable
    /// exposure among `hand`, turned into the offset of eq. (15). Returns
    /// the cameras used and whether the offset was measured.
    pub(super) fn servo_update(
        &mut self,
        t: f64,
        hand: &[HandMeasurement],
        rej: &mut Rejections,
    ) -> (u32, bool) {
        let t_img = self.newest_image_time(t, hand);
        let found = if t_img.is_finite() {
            self.history_at(t_img).and_then(|e| e.basis.map(|b| (e, b)))
        } else {
            None
        };
        let Some((entry, basis)) = found else {
            for h in hand {
                self.classify_reject(h, rej);
            }
            return (0, false);
        };
        let points = self.ball_points(t, t_img, &basis);
        let n = self.dof;
        let qs = entry.q.as_slice().get(..n).unwrap_or(&[]);
        let world_from_tool = self.arm.jacobian_into(qs, &mut self.jac);
        let world_from_tool_plan = self
            .arm
            .forward(entry.q_plan.as_slice().get(..n).unwrap_or(&[]));
        self.dls.clear();
        let mut used = 0;
        for h in hand {
            let frames = (&world_from_tool, &world_from_tool_plan);
            if self.add_camera_rows(h, t_img, frames, &points, rej) {
                used += 1;
            }
        }
        if used == 0 {
            return (0, false);
        }
        self.last_hand_t = t_img;
        // Orientation rows (eq. 11-14): keep the plan's palm normal.
        let z_d = world_from_tool_plan.rotation * Vec3::z();
        let z = world_from_tool.rotation * Vec3::z();
        let e = servo::orientation_error(&z_d, &z);
        let je = orientation_jacobian(&z_d, &z, &self.jac);
        let w = self.cfg.orientation_weight_px;
        self.dls.add_rows(&je, &(-e), w * w);
        let Some(mut dq) = self.dls.solve(self.cfg.damping_px_per_rad) else {
            return (0, false);
        };
        let big = dq.amax();
        if big > self.cfg.max_servo_step_rad {
            dq *= self.cfg.max_servo_step_rad / big;
        }
        let ok = self.offset.measure(t_img, &(entry.q + dq), &entry.q_plan);
        if ok && self.first_correction_t.is_none() {
            self.first_correction_t = Some(t);
        }
        (used, ok)
    }

    /// The estimate and the plan's flight at the exposure `t_img` (the
    /// flight from `basis`, the history's at that step), and the latency
    /// displacement `dx = (x_hat(t) - x_hat(t_img)) - (x_plan(t) -
    /// x_plan(t_img))` if [`super::ControllerConfig::latency_dx`].
    fn ball_points(&self, t: f64, t_img: f64, basis: &PlanBasis) -> BallPoints {
        let model = self.cfg.filter.model;
        let (x_hat, _) = self.filter.predict_at(t_img);
        let (x_plan, _) = basis.at(&model, t_img);
        let dx = if self.cfg.latency_dx {
            let (x_hat_now, _) = self.filter.predict_at(t);
            let (x_plan_now, _) = basis.at(&model, t);
            (x_hat_now - x_hat) - (x_plan_now - x_plan)
        } else {
            Vec3::zeros()
        };
        BallPoints { x_hat, x_plan, dx }
    }

    /// The newest exposure time among `hand` of a usable camera, fresh (not
    /// older than the age limit, newer than the last update) and finite
    /// (`-inf` if none).
    fn newest_image_time(&self, t: f64, hand: &[HandMeasurement]) -> f64 {
        let mut t_img = f64::NEG_INFINITY;
        for h in hand {
            let ok_cam = self.hand.get(h.camera).is_some_and(|c| c.is_some());
            let fresh = h.t_img.is_finite()
                && t - h.t_img >= 0.0
                && t - h.t_img <= self.cfg.hand_max_age_s
                && h.t_img > self.last_hand_t;
            if ok_cam && fresh && h.uv.iter().all(|v| v.is_finite()) {
                t_img = t_img.max(h.t_img);
            }
        }
        t_img
    }

    /// Adds the two image rows of measurement `h` (eq. 10) to the damped
    /// least squares: the Jacobian at the measured joints (`frames.0`,
    /// `world_from_tool` at `t_img`, with `self.jac`) and the estimate
    /// `x_hat`; the residual `m_d - m_all - J_b dx`, `m_d` the plan's
    /// flight `x_plan` projected with the arm at the plan (`frames.1`),
    /// `m_all` the undistorted centroid. `false` (counted in `rej`) if the
    /// measurement is rejected.
    fn add_camera_rows(
        &mut self,
        h: &HandMeasurement,
        t_img: f64,
        (world_from_tool, world_from_tool_plan): (&Iso3, &Iso3),
        points: &BallPoints,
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
        if (h.t_img - t_img).abs() > HISTORY_MATCH_S {
            rej.stale += 1;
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
        let r = m_d - m_all - rows.j_b * points.dx;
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
