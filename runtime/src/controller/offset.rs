//! The correction offset that survives vision dropouts (paper eq. 15-16).
//!
//! On a step with vision the servo yields the corrected configuration
//! `q_img + dq` for the image time; eq. (15) turns it into an offset from
//! the uncorrected plan, `q_offset = (q_img + dq) - q_plan(t_img)`, and
//! eq. (16) aims at `q_correct = q_plan(t) + q_offset` (at the end of the
//! plan `q_plan = q_catch`). Between images (and through dropouts) the
//! measured offset is held, so the command never jumps; the applied offset
//! approaches the measured one at a bounded rate (the smooth blend).
//!
//! Optional latency compensation ([`OffsetLimits::extrapolate_s`]): the
//! offset's trend between images (the estimate's error growing, e.g. a
//! frozen filter) is extrapolated for at most that long after the newest
//! image, then held. 0 gives the plain hold of eq. (15)-(16).

use super::settings::settings;
use super::{JointVec, MAX_DOF};

settings! {
    /// Limits of the offset.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct OffsetLimits / OffsetLimitsPatch {
        /// Largest change of the measured offset per image (rad, per joint).
        #[range(Positive)]
        pub max_step_rad: f64,
        /// Largest total offset (rad, per joint).
        #[range(Positive)]
        pub max_total_rad: f64,
        /// Largest rate at which the applied offset follows (rad/s per joint).
        #[range(Positive)]
        pub max_rate_rad_s: f64,
        /// Extrapolate the offset's trend for at most this long after the
        /// newest image (s); 0: hold it (plain eq. 15-16).
        #[range(NonNegative)]
        pub extrapolate_s: f64,
    }
}

impl Default for OffsetLimits {
    fn default() -> Self {
        OffsetLimits {
            max_step_rad: 0.2,
            max_total_rad: 0.7,
            max_rate_rad_s: 3.0,
            extrapolate_s: 0.0,
        }
    }
}

/// The offset state of eq. (15)-(16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    dof: usize,
    limits: OffsetLimits,
    target: JointVec,
    applied: JointVec,
    trend: JointVec,
    t_meas: f64,
    /// The measured offset at `t_ref`, the start of the trend's span.
    ref_target: JointVec,
    t_ref: f64,
    updates: u32,
}

/// The trend is taken over at least this span (s): frames of several
/// cameras interleave at ~1 ms, and a rate over one such gap would turn
/// centroid noise into rate noise.
pub const TREND_SPAN_S: f64 = 0.02;
/// A longer span than this between offsets (s) restarts the trend.
pub const TREND_MAX_SPAN_S: f64 = 0.15;

impl OffsetLimits {
    /// The limits with every field that is not finite and >= 0 replaced by
    /// 0 (no offset, no extrapolation): the clamps of the offset can never
    /// see a NaN or inverted bound, whoever built the limits.
    pub fn sanitised(&self) -> OffsetLimits {
        let ok = |v: f64| if v.is_finite() && v >= 0.0 { v } else { 0.0 };
        OffsetLimits {
            max_step_rad: ok(self.max_step_rad),
            max_total_rad: ok(self.max_total_rad),
            max_rate_rad_s: ok(self.max_rate_rad_s),
            extrapolate_s: ok(self.extrapolate_s),
        }
    }
}

impl Offset {
    /// Zero offset for `dof` joints, with the limits
    /// [`OffsetLimits::sanitised`] (the controller refuses bad limits
    /// earlier, in its configuration check).
    pub fn new(dof: usize, limits: OffsetLimits) -> Offset {
        Offset {
            dof: dof.min(MAX_DOF),
            limits: limits.sanitised(),
            target: JointVec::zeros(),
            applied: JointVec::zeros(),
            trend: JointVec::zeros(),
            t_meas: f64::NEG_INFINITY,
            ref_target: JointVec::zeros(),
            t_ref: f64::NEG_INFINITY,
            updates: 0,
        }
    }

    /// Eq. (15) with the bounds: `q_corrected = q_img + dq` and the plan at
    /// the image time `t_img` give the new measured offset. Non-finite
    /// input is ignored (returns false).
    pub fn measure(&mut self, t_img: f64, q_corrected: &JointVec, q_plan_img: &JointVec) -> bool {
        let finite = q_corrected
            .iter()
            .chain(q_plan_img.iter())
            .all(|v| v.is_finite());
        if !(t_img.is_finite() && finite) {
            return false;
        }
        let (step, total) = (self.limits.max_step_rad, self.limits.max_total_rad);
        for i in 0..self.dof {
            let want = q_corrected[i] - q_plan_img[i];
            let moved = (want - self.target[i]).clamp(-step, step);
            self.target[i] = (self.target[i] + moved).clamp(-total, total);
        }
        self.update_trend(t_img);
        self.t_meas = t_img;
        self.updates = self.updates.saturating_add(1);
        true
    }

    /// The smoothed rate of change of the measured offset, over spans of
    /// [`TREND_SPAN_S`] to [`TREND_MAX_SPAN_S`].
    fn update_trend(&mut self, t_img: f64) {
        let span = t_img - self.t_ref;
        if !(span.is_finite() && span <= TREND_MAX_SPAN_S) {
            self.trend = JointVec::zeros();
        } else if span >= TREND_SPAN_S {
            let rate = (self.target - self.ref_target) / span;
            self.trend = (self.trend + rate) * 0.5;
        } else {
            return;
        }
        self.ref_target = self.target;
        self.t_ref = t_img;
    }

    /// Advances the applied offset toward the measured one (extrapolated
    /// to `t`, see [`OffsetLimits::extrapolate_s`]) over `dt`.
    pub fn advance(&mut self, t: f64, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let ahead = if t.is_finite() && self.t_meas.is_finite() {
            (t - self.t_meas).clamp(0.0, self.limits.extrapolate_s)
        } else {
            0.0
        };
        let r = (self.limits.max_rate_rad_s * dt).min(f64::MAX);
        let total = self.limits.max_total_rad;
        for i in 0..self.dof {
            let goal = (self.target[i] + self.trend[i] * ahead).clamp(-total, total);
            let d = (goal - self.applied[i]).clamp(-r, r);
            self.applied[i] += d;
        }
    }

    /// Eq. (16): `q_correct = q_plan + q_offset` (the applied offset).
    pub fn correct(&self, q_plan: &JointVec) -> JointVec {
        q_plan + self.applied
    }

    /// The offset being applied.
    pub fn applied(&self) -> &JointVec {
        &self.applied
    }

    /// The latest measured offset.
    pub fn target(&self) -> &JointVec {
        &self.target
    }

    /// The limits in use (sanitised).
    pub fn limits(&self) -> &OffsetLimits {
        &self.limits
    }

    /// Number of measurements taken.
    pub fn updates(&self) -> u32 {
        self.updates
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offset_holds_through_dropouts_and_never_jumps() {
        let limits = OffsetLimits::default();
        let mut off = Offset::new(7, limits);
        let plan =
            |t: f64| JointVec::from_fn(|i, _| if i < 7 { t * (i as f64 + 1.0) } else { 0.0 });
        let true_offset =
            JointVec::from_fn(|i, _| if i < 7 { 0.02 * (i as f64 - 3.0) } else { 0.0 });
        let dt = 1e-3;
        let mut prev_cmd = off.correct(&plan(0.0));
        let mut max_jump: f64 = 0.0;
        for k in 1..=600 {
            let t = k as f64 * dt;
            // Vision at 60 Hz for 0.1 s, then a 0.3 s dropout, then back.
            let vision = k % 17 == 0 && !(100..400).contains(&k);
            if vision {
                // The servo says: be at plan + true offset at the image time.
                let t_img = t - 0.02;
                assert!(off.measure(t_img, &(plan(t_img) + true_offset), &plan(t_img)));
            }
            off.advance(t, dt);
            let cmd = off.correct(&plan(t));
            let jump = (cmd - prev_cmd - (plan(t) - plan(t - dt))).amax();
            max_jump = max_jump.max(jump);
            prev_cmd = cmd;
            if (100..400).contains(&k) && k > 150 {
                // Dropout: the offset is held exactly.
                assert!((off.applied() - true_offset).amax() < 1e-12, "k {k}");
            }
        }
        assert!((off.applied() - true_offset).amax() < 1e-12);
        // Beyond the plan's own motion the command moves at most
        // max_rate * dt per step.
        assert!(max_jump <= limits.max_rate_rad_s * dt + 1e-12, "{max_jump}");
        // NaN and huge corrections are bounded.
        let mut nan = JointVec::zeros();
        nan[2] = f64::NAN;
        assert!(!off.measure(0.7, &nan, &plan(0.0)));
        assert!(!off.measure(f64::NAN, &plan(0.0), &plan(0.0)));
        for _ in 0..100 {
            off.measure(0.8, &JointVec::from_element(10.0), &JointVec::zeros());
        }
        assert!(off.target().amax() <= limits.max_total_rad + 1e-12);
        assert!(off.target()[7] == 0.0);
    }

    #[test]
    fn bad_limits_are_sanitised_and_never_panic() {
        let bad = OffsetLimits {
            max_step_rad: f64::NAN,
            max_total_rad: -0.3,
            max_rate_rad_s: f64::INFINITY,
            extrapolate_s: f64::NAN,
        };
        let mut off = Offset::new(7, bad);
        let l = *off.limits();
        assert_eq!(
            (
                l.max_step_rad,
                l.max_total_rad,
                l.max_rate_rad_s,
                l.extrapolate_s
            ),
            (0.0, 0.0, 0.0, 0.0)
        );
        // Measuring and advancing with them is safe and moves nothing.
        assert!(off.measure(0.1, &JointVec::from_element(1.0), &JointVec::zeros()));
        off.advance(0.2, 1e-3);
        off.advance(0.3, 1e300);
        assert_eq!(*off.applied(), JointVec::zeros());
        // Good limits pass through unchanged.
        let good = OffsetLimits::default();
        assert_eq!(good.sanitised(), good);
    }

    #[test]
    fn extrapolation_follows_a_growing_offset_and_then_holds() {
        let limits = OffsetLimits {
            extrapolate_s: 0.04,
            ..OffsetLimits::default()
        };
        let mut off = Offset::new(1, limits);
        let mut plain = Offset::new(1, OffsetLimits::default());
        // The needed offset grows at 0.2 rad/s; images every 1/60 s, 20 ms late.
        let need = |t: f64| JointVec::from_fn(|i, _| if i == 0 { 0.2 * t } else { 0.0 });
        let (mut lag_x, mut lag_p) = (0.0f64, 0.0f64);
        for k in 0..=400 {
            let t = k as f64 * 1e-3;
            if k % 17 == 0 && t >= 0.02 {
                let t_img = t - 0.02;
                off.measure(t_img, &need(t_img), &JointVec::zeros());
                plain.measure(t_img, &need(t_img), &JointVec::zeros());
            }
            off.advance(t, 1e-3);
            plain.advance(t, 1e-3);
            if t > 0.2 {
                lag_x = lag_x.max((need(t)[0] - off.applied()[0]).abs());
                lag_p = lag_p.max((need(t)[0] - plain.applied()[0]).abs());
            }
        }
        println!("offset lag: {lag_x:.4} rad extrapolated, {lag_p:.4} rad held");
        assert!(lag_x < 0.6 * lag_p, "{lag_x} vs {lag_p}");
        // After the last image the extrapolation stops after 40 ms: held.
        let t_last = 0.4;
        for k in 1..=200 {
            off.advance(t_last + k as f64 * 1e-3, 1e-3);
        }
        let a = off.applied()[0];
        off.advance(t_last + 0.3, 1e-3);
        assert_eq!(off.applied()[0], a);
    }
}
