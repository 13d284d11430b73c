//! Quintic (5th-order polynomial) joint trajectories (paper sec. 4.1): the
//! arm is driven from its current state to `q_catch` so that it arrives at
//! rest (zero velocity and acceleration) at the catch time.

use super::{JointVec, MAX_DOF};

/// A per-joint quintic `q(s) = sum_k c_k s^k`, `s = t - t0`, on
/// `[t0, t0 + duration]`; held at the end state outside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    t0: f64,
    duration: f64,
    coeffs: [[f64; 6]; MAX_DOF],
}

/// Position, velocity and acceleration of a trajectory at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Position (rad).
    pub q: JointVec,
    /// Velocity (rad/s).
    pub qd: JointVec,
    /// Acceleration (rad/s^2).
    pub qdd: JointVec,
}

impl Quintic {
    /// Holds `q` forever.
    pub fn hold(t0: f64, q: &JointVec) -> Quintic {
        let mut coeffs = [[0.0; 6]; MAX_DOF];
        for (c, qi) in coeffs.iter_mut().zip(q.iter()) {
            c[0] = *qi;
        }
        Quintic {
            t0,
            duration: 0.0,
            coeffs,
        }
    }

    /// From `start` (position, velocity, acceleration) at `t0` to `q1` at
    /// rest at `t0 + duration`. A non-positive or non-finite duration gives a
    /// hold at `q1`.
    pub fn new(t0: f64, duration: f64, start: &JointState, q1: &JointVec) -> Quintic {
        if !(duration.is_finite() && duration > 1e-6) {
            return Quintic::hold(t0, q1);
        }
        let t = duration;
        let (t2, t3) = (t * t, t * t * t);
        let (t4, t5) = (t3 * t, t3 * t2);
        let mut coeffs = [[0.0; 6]; MAX_DOF];
        for (i, c) in coeffs.iter_mut().enumerate() {
            let (q0, v0, a0) = (start.q[i], start.qd[i], start.qdd[i]);
            let h = q1[i] - q0;
            c[0] = q0;
            c[1] = v0;
            c[2] = 0.5 * a0;
            c[3] = (20.0 * h - 12.0 * v0 * t - 3.0 * a0 * t2) / (2.0 * t3);
            c[4] = (-30.0 * h + 16.0 * v0 * t + 3.0 * a0 * t2) / (2.0 * t4);
            c[5] = (12.0 * h - 6.0 * v0 * t - a0 * t2) / (2.0 * t5);
        }
        Quintic {
            t0,
            duration: t,
            coeffs,
        }
    }

    /// Start time.
    pub fn t0(&self) -> f64 {
        self.t0
    }

    /// End time (`t0 + duration`).
    pub fn t_end(&self) -> f64 {
        self.t0 + self.duration
    }

    /// The state at `t` (clamped into the trajectory's interval; before
    /// `t0` it reports the start position at rest).
    pub fn eval(&self, t: f64) -> JointState {
        let s = if t.is_finite() {
            (t - self.t0).clamp(0.0, self.duration)
        } else {
            0.0
        };
        let at_end = s >= self.duration;
        let mut out = JointState {
            q: JointVec::zeros(),
            qd: JointVec::zeros(),
            qdd: JointVec::zeros(),
        };
        for (i, c) in self.coeffs.iter().enumerate() {
            out.q[i] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
            if !at_end {
                out.qd[i] =
                    c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
                out.qdd[i] = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
            }
        }
        out
    }

    /// Largest absolute joint velocity and acceleration along the
    /// trajectory per joint, sampled at 65 evenly spaced instants (the ends
    /// included; a rest-to-rest quintic's velocity peak, at the middle, is
    /// hit exactly, its acceleration peaks to within 0.2 %): for checking a
    /// plan against the joint limits. A non-finite coefficient gives a NaN
    /// peak (which no limit accepts).
    pub fn peaks(&self) -> (JointVec, JointVec) {
        let mut vel = JointVec::zeros();
        let mut acc = JointVec::zeros();
        for k in 0..=64 {
            let s = self.duration * k as f64 / 64.0;
            for (i, c) in self.coeffs.iter().enumerate() {
                let qd =
                    c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
                let qdd = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
                vel[i] = larger(vel[i], qd.abs());
                acc[i] = larger(acc[i], qdd.abs());
            }
        }
        (vel, acc)
    }
}

/// The larger of two magnitudes; NaN if either is (unlike `f64::max`).
fn larger(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_meets_boundary_conditions_and_derivatives() {
        let mut start = JointState {
            q: JointVec::zeros(),
            qd: JointVec::zeros(),
            qdd: JointVec::zeros(),
        };
        for i in 0..MAX_DOF {
            start.q[i] = 0.1 * i as f64;
            start.qd[i] = 0.3 - 0.1 * i as f64;
            start.qdd[i] = -1.0 + 0.2 * i as f64;
        }
        let q1 = JointVec::from_fn(|i, _| 1.0 - 0.2 * i as f64);
        let tr = Quintic::new(0.2, 0.7, &start, &q1);
        let a = tr.eval(0.2);
        assert!((a.q - start.q).norm() < 1e-12);
        assert!((a.qd - start.qd).norm() < 1e-12);
        assert!((a.qdd - start.qdd).norm() < 1e-12);
        let b = tr.eval(0.9 - 1e-12);
        assert!((b.q - q1).norm() < 1e-9, "{}", (b.q - q1).norm());
        assert!(b.qd.norm() < 1e-8 && b.qdd.norm() < 1e-6);
        // Derivatives agree with central differences.
        let (t, h) = (0.5, 1e-6);
        let (p, m, c) = (tr.eval(t + h), tr.eval(t - h), tr.eval(t));
        assert!(((p.q - m.q) / (2.0 * h) - c.qd).norm() < 1e-7);
        assert!(((p.qd - m.qd) / (2.0 * h) - c.qdd).norm() < 1e-6);
        // Held outside the interval; non-finite time is safe.
        assert!((tr.eval(5.0).q - q1).norm() < 1e-9);
        assert!(tr.eval(f64::NAN).q.iter().all(|v| v.is_finite()));
        assert!(Quintic::new(0.0, f64::NAN, &start, &q1).eval(0.0).q == q1);
    }

    #[test]
    fn peaks_match_the_rest_to_rest_formulas() {
        // From rest to rest over T: peak velocity 15/8 h/T, peak
        // acceleration 10/sqrt(3) h/T^2.
        let rest = JointState {
            q: JointVec::zeros(),
            qd: JointVec::zeros(),
            qdd: JointVec::zeros(),
        };
        let q1 = JointVec::from_fn(|i, _| 0.1 * (i as f64 - 3.0));
        let t = 0.4;
        let (vel, acc) = Quintic::new(1.0, t, &rest, &q1).peaks();
        for i in 0..MAX_DOF {
            let h = q1[i].abs();
            assert!(
                (vel[i] - 15.0 / 8.0 * h / t).abs() <= 1e-12 + 1e-9 * h,
                "{i}"
            );
            let want = 10.0 / 3f64.sqrt() * h / (t * t);
            assert!(acc[i] <= want + 1e-9 && acc[i] >= 0.998 * want, "{i}");
        }
        // A start with velocity: the peak is at least the start velocity.
        let moving = JointState {
            qd: JointVec::from_element(2.0),
            ..rest
        };
        let (vel, _) = Quintic::new(0.0, t, &moving, &JointVec::zeros()).peaks();
        assert!(vel.iter().all(|v| *v >= 2.0));
        assert_eq!(Quintic::hold(0.0, &q1).peaks().0, JointVec::zeros());
    }
}
