//! Step 2 of the controller: the phases of a throw and the catch plan
//! (paper sec. 4.1): waiting -> tracking -> catching -> waiting.

use super::catch_planner::{PlanFailure, check_limits, find_catch};
use super::kalman::{BallFilter, MAX_GAP_S};
use super::offset::Offset;
use super::trajectory::{JointState, Quintic};
use super::{CatchController, JointVec, Phase, PlanBasis};

/// Retry period of a refused first plan (s).
const FIRST_PLAN_RETRY_S: f64 = 0.01;

impl CatchController {
    /// Waiting -> tracking once the filter has a ball; tracking -> catching
    /// at the first plan after convergence (freezing the filter if so
    /// configured), or back to waiting when the ball is lost; periodic
    /// replanning while catching, and back to waiting once the planned
    /// catch time plus the settle time has passed.
    pub(super) fn advance_phase(&mut self, t: f64, q_meas: &JointVec) {
        match self.phase {
            Phase::Waiting => {
                if self.filter.is_initialised() {
                    self.phase = Phase::Tracking;
                    self.first_correction_t = None;
                }
            }
            Phase::Tracking => {
                if self.ball_lost(t) {
                    self.reset(t);
                } else if self.filter.converged()
                    && t - self.t_plan >= FIRST_PLAN_RETRY_S
                    && self.plan(t, q_meas)
                {
                    self.phase = Phase::Catching;
                    self.t_converged = Some(t);
                    if self.cfg.freeze_filter_after_convergence {
                        self.frozen = true;
                    }
                }
            }
            Phase::Catching => {
                let Some(cp) = self.catch else {
                    self.reset(t);
                    return;
                };
                if t > cp.t + self.cfg.settle_s {
                    self.reset(t);
                } else if !self.frozen
                    && t < cp.t - self.cfg.replan_stop_s
                    && t - self.t_plan >= self.cfg.replan_period_s
                {
                    self.plan(t, q_meas);
                }
            }
        }
    }

    /// Whether the tracked ball is lost at `t`: no stereo frame accepted for
    /// [`super::ControllerConfig::ball_lost_s`] while frames contradicting the
    /// filter (outliers) came, or none for [`MAX_GAP_S`] (the filter would
    /// restart).
    fn ball_lost(&self, t: f64) -> bool {
        let silent = t - self.last_ball_t;
        let contradicted = self.last_outlier_t > self.last_ball_t;
        (contradicted && silent > self.cfg.ball_lost_s) || silent > MAX_GAP_S
    }

    /// Back to waiting for the next throw: a new filter, no offset, no plan,
    /// the command held where it is (no jump: the new hold is the last
    /// command, the offset it contained folded in). Hand images exposed
    /// before now are refused from here on.
    fn reset(&mut self, t: f64) {
        self.phase = Phase::Waiting;
        self.filter = BallFilter::new(self.cfg.filter);
        self.frozen = false;
        self.offset = Offset::new(self.dof, self.cfg.offset);
        self.traj = Quintic::hold(t, &self.q_cmd);
        self.catch = None;
        self.basis = None;
        self.t_plan = f64::NEG_INFINITY;
        self.last_hand_t = self.last_hand_t.max(t);
        self.latest.iter_mut().for_each(|m| *m = None);
    }

    /// Starts again as if new (another program moved the arm, e.g. homing
    /// between throws): back to waiting, and the next step starts from
    /// the measured joints, as the first one did. Allocates nothing.
    pub fn restart(&mut self) {
        self.reset(self.t_last);
        self.started = false;
        self.first_correction_t = None;
        self.t_converged = None;
        self.last_failure = None;
    }

    /// Advances the running plan's flight to `t` (one flight-model step at
    /// 1 kHz), so each history entry holds `x_plan` at its own time.
    pub(super) fn advance_basis(&mut self, t: f64) {
        let model = self.cfg.filter.model;
        if let Some(b) = &mut self.basis
            && b.t != t
        {
            (b.p, b.v) = b.at(&model, t);
            b.t = t;
        }
    }

    /// Plans (or refreshes) the catch; on refusal the running plan stays
    /// and the reason is kept ([`CatchController::last_plan_failure`]).
    /// Returns success.
    fn plan(&mut self, t: f64, q_meas: &JointVec) -> bool {
        self.t_plan = t;
        match self.try_plan(t, q_meas) {
            Ok(()) => {
                self.last_failure = None;
                true
            }
            Err(f) => {
                self.last_failure = Some(f);
                false
            }
        }
    }

    /// The catch point, IK and quintic from the filter's prediction at `t`,
    /// checked against the time left and the joint limits; installed (with
    /// its flight, the plan basis) only if all pass.
    fn try_plan(&mut self, t: f64, q_meas: &JointVec) -> Result<(), PlanFailure> {
        let (p, v) = self.filter.predict_at(t);
        let cp = find_catch(
            &self.cfg.filter.model,
            t,
            &p,
            &v,
            &self.region,
            self.cfg.horizon_s,
            1e-3,
            self.cfg.face_ball,
        )
        .ok_or(PlanFailure::NoCatchPoint)?;
        let ahead = cp.t - t;
        if ahead.is_nan() || ahead < self.cfg.min_time_to_catch_s {
            return Err(PlanFailure::TooLate {
                time_to_catch_s: ahead,
                min_s: self.cfg.min_time_to_catch_s,
            });
        }
        let (seed, iterations) = if self.catch.is_some() {
            (self.q_catch, self.cfg.replan_ik_iterations)
        } else {
            (*q_meas, self.cfg.ik_iterations)
        };
        let sol = self.ik.solve(&self.arm, &cp.p, &cp.z, &seed, iterations);
        if !(sol.position_error_m <= self.cfg.ik_tolerance_m
            && sol.normal_error_rad <= 10.0 * self.cfg.ik_tolerance_m)
        {
            return Err(PlanFailure::IkFailed {
                position_error_m: sol.position_error_m,
                normal_error_rad: sol.normal_error_rad,
            });
        }
        let start = if self.catch.is_some() {
            self.traj.eval(t)
        } else {
            JointState {
                q: self.q_cmd,
                qd: JointVec::zeros(),
                qdd: JointVec::zeros(),
            }
        };
        let traj = Quintic::new(t, ahead, &start, &sol.q);
        check_limits(&traj, self.dof, &self.vmax, self.cfg.max_joint_accel_rad_s2)?;
        self.traj = traj;
        self.q_catch = sol.q;
        self.catch = Some(cp);
        let plan = self.basis.map_or(0, |b| b.plan.wrapping_add(1));
        self.basis = Some(PlanBasis { t, p, v, plan });
        Ok(())
    }
}
