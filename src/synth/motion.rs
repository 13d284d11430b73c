//! A moving-arm session: the arm passes through each planned pose without
//! stopping, every camera exposes as it passes, and the joint states are
//! recorded on their own clock at their own irregular rate.
//!
//! The true motion: frame `k`'s pose `q_k` is passed at true time `t_k`
//! (frames 0.5-1 s apart) with velocity `v_k` (a random direction per
//! frame, norm = the arm speed), joined by cubic Hermite segments between
//! consecutive `(t_k, q_k, v_k)` and straight lines before the first and
//! after the last. Every camera exposes at exactly `t_k` (the images are
//! the static session's); camera `c` stamps its image `t_k - dt_c`, so its
//! exposure is at `stamp + dt_c` on the joint clock (the convention of
//! [`crate::calibrate::timing`]). The joint clock is the reference: each
//! joint sample is the true curve at its stamp, the stamps 4 ms apart with
//! 0.5 ms jitter (250 Hz, unrelated to the frame times).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::truth::gauss;
use crate::capture::trajectory::JointTrajectory;

/// Joint sampling period, s.
const JOINT_PERIOD_S: f64 = 0.004;
/// Joint sampling jitter (uniform, +-), s.
const JOINT_JITTER_S: f64 = 0.0005;
/// Recording before the first and after the last frame, s (plus the
/// largest time offset).
const MARGIN_S: f64 = 0.2;
/// True time of the first frame, s.
const START_S: f64 = 10.0;

/// The true motion through the planned poses.
pub(super) struct Motion {
    /// True exposure time per frame, s.
    pub(super) times_s: Vec<f64>,
    /// Velocity per frame, rad/s.
    velocities: Vec<Vec<f64>>,
    /// Pose per frame.
    poses: Vec<Vec<f64>>,
}

impl Motion {
    /// The motion through `poses` at `speed_rad_s`, frame gaps and
    /// velocity directions drawn from `seed` (not the planner's stream: the
    /// poses stay the static session's).
    pub(super) fn new(poses: &[Vec<f64>], speed_rad_s: f64, seed: u64) -> Motion {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_7669_6e67);
        let mut t = START_S;
        let mut times_s = Vec::with_capacity(poses.len());
        let mut velocities = Vec::with_capacity(poses.len());
        for q in poses {
            times_s.push(t);
            t += rng.random_range(0.5..1.0);
            let dir: Vec<f64> = q.iter().map(|_| gauss(&mut rng)).collect();
            let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
            velocities.push(dir.iter().map(|v| v * speed_rad_s / norm).collect());
        }
        Motion {
            times_s,
            velocities,
            poses: poses.to_vec(),
        }
    }

    /// The true joint angles at time `t`.
    pub(super) fn at(&self, t: f64) -> Vec<f64> {
        let n = self.times_s.len();
        let line = |k: usize| -> Vec<f64> {
            let dt = t - self.times_s[k];
            self.poses[k]
                .iter()
                .zip(&self.velocities[k])
                .map(|(q, v)| q + v * dt)
                .collect()
        };
        if n == 1 || t <= self.times_s[0] {
            return line(0);
        }
        if t >= self.times_s[n - 1] {
            return line(n - 1);
        }
        let k = self.times_s.partition_point(|s| *s <= t) - 1;
        let (t0, t1) = (self.times_s[k], self.times_s[k + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) = (
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        );
        (0..self.poses[k].len())
            .map(|j| {
                h00 * self.poses[k][j]
                    + h10 * h * self.velocities[k][j]
                    + h01 * self.poses[k + 1][j]
                    + h11 * h * self.velocities[k + 1][j]
            })
            .collect()
    }

    /// The recorded joint states: the true curve at irregular stamps
    /// covering every frame's exposure and stamp (`max_offset_s`: the
    /// largest |time offset|), plus encoder noise (rad, std).
    pub(super) fn record(
        &self,
        names: &[String],
        max_offset_s: f64,
        encoder_noise_rad: f64,
        seed: u64,
    ) -> Result<JointTrajectory, crate::capture::trajectory::TrajectoryError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6a6f_696e_7473);
        let margin = MARGIN_S + max_offset_s;
        let first = self.times_s[0] - margin;
        let last = self.times_s[self.times_s.len() - 1] + margin;
        let (mut times, mut rows) = (Vec::new(), Vec::new());
        let mut i = 0usize;
        loop {
            let t = first
                + i as f64 * JOINT_PERIOD_S
                + rng.random_range(-JOINT_JITTER_S..JOINT_JITTER_S);
            if t > last + JOINT_PERIOD_S {
                break;
            }
            let q: Vec<f64> = self
                .at(t)
                .into_iter()
                .map(|v| v + encoder_noise_rad * gauss(&mut rng))
                .collect();
            times.push(t);
            rows.push(q);
            i += 1;
        }
        JointTrajectory::new(names.to_vec(), times, rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The curve passes through every pose at its time with its velocity
    /// (the velocity's norm the arm speed), and the record samples it.
    #[test]
    fn passes_each_pose_with_its_velocity() {
        let poses = vec![
            vec![0.0, 1.0, -0.5],
            vec![0.4, 0.8, -0.2],
            vec![0.1, 1.2, 0.0],
        ];
        let m = Motion::new(&poses, 0.4, 3);
        // Central differences: the curve is C1, not C2, at the poses.
        let h = 1e-7;
        for (k, q) in poses.iter().enumerate() {
            let t = m.times_s[k];
            let at = m.at(t);
            let (p, n) = (m.at(t + h), m.at(t - h));
            let v: Vec<f64> = p.iter().zip(&n).map(|(a, b)| (a - b) / (2.0 * h)).collect();
            let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((speed - 0.4).abs() < 1e-5, "frame {k}: speed {speed}");
            for j in 0..3 {
                assert!((at[j] - q[j]).abs() < 1e-12, "frame {k} joint {j}");
                assert!((v[j] - m.velocities[k][j]).abs() < 1e-5);
            }
        }
        let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let rec = m.record(&names, 0.02, 0.0, 3).unwrap();
        let (first, last) = rec.span_s();
        assert!(first < m.times_s[0] - 0.2 && last > m.times_s[2] + 0.2);
        let dts: Vec<f64> = rec.times_s().windows(2).map(|w| w[1] - w[0]).collect();
        assert!(dts.iter().all(|d| (0.003..=0.005).contains(d)));
        assert!(dts.iter().any(|d| (d - 0.004).abs() > 1e-4), "no jitter");
        for (t, row) in rec.times_s().iter().zip(rec.positions()) {
            assert_eq!(row, &m.at(*t));
        }
    }
}
