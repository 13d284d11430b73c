//! The correction offset that survives vision dropouts (paper eq. 15-16).
//!
//! On a step with vision the servo yields the corrected configuration
//! `q_img + dq` for the image time; eq. (15) turns it into an offset from
//! the uncorrected plan, `q_offset = (q_img + dq) - q_plan(t_img)`, and
//! eq. (16) aims at `q_correct = q_plan(t) + q_offset` (at the end of the
//! plan `q_plan = q_catch`). Between images (and through dropouts) the
//! measured offset is held, so the command never jumps; the applied offset
//! approaches the measured one at a bounded rate (the smooth blend).

use super::{JointVec, MAX_DOF};

/// Limits of the offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetLimits {
    /// Largest change of the measured offset per image (rad, per joint).
    pub max_step_rad: f64,
    /// Largest total offset (rad, per joint).
    pub max_total_rad: f64,
    /// Largest rate at which the applied offset follows (rad/s per joint).
    pub max_rate_rad_s: f64,
}

impl Default for OffsetLimits {
    fn default() -> Self {
        OffsetLimits {
            max_step_rad: 0.05,
            max_total_rad: 0.35,
            max_rate_rad_s: 1.5,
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
    updates: u32,
}

impl Offset {
    /// Zero offset for `dof` joints.
    pub fn new(dof: usize, limits: OffsetLimits) -> Offset {
        Offset {
            dof: dof.min(MAX_DOF),
            limits,
            target: JointVec::zeros(),
            applied: JointVec::zeros(),
            updates: 0,
        }
    }

    /// Eq. (15) with the bounds: `q_corrected = q_img + dq` and the plan at
    /// the image time give the new measured offset. Non-finite input is
    /// ignored (returns false).
    pub fn measure(&mut self, q_corrected: &JointVec, q_plan_img: &JointVec) -> bool {
        if !(q_corrected
            .iter()
            .chain(q_plan_img.iter())
            .all(|v| v.is_finite()))
        {
            return false;
        }
        let (step, total) = (self.limits.max_step_rad, self.limits.max_total_rad);
        for i in 0..self.dof {
            let want = q_corrected[i] - q_plan_img[i];
            let moved = (want - self.target[i]).clamp(-step, step);
            self.target[i] = (self.target[i] + moved).clamp(-total, total);
        }
        self.updates = self.updates.saturating_add(1);
        true
    }

    /// Advances the applied offset toward the measured one over `dt`.
    pub fn advance(&mut self, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let r = self.limits.max_rate_rad_s * dt;
        for i in 0..self.dof {
            let d = (self.target[i] - self.applied[i]).clamp(-r, r);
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
                assert!(off.measure(&(plan(t_img) + true_offset), &plan(t_img)));
            }
            off.advance(dt);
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
        assert!(!off.measure(&nan, &plan(0.0)));
        for _ in 0..100 {
            off.measure(&JointVec::from_element(10.0), &JointVec::zeros());
        }
        assert!(off.target().amax() <= limits.max_total_rad + 1e-12);
        assert!(off.target()[7] == 0.0);
    }
}
