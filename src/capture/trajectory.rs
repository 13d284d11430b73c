//! A recorded joint trajectory: the arm's joint states with their time
//! stamps, on the joint-state clock, as a robot controller or a ROS 2
//! `sensor_msgs/msg/JointState` topic gives them. Images carry their own
//! stamps; the joint angles at an image are this trajectory interpolated
//! at the image's stamp (plus the camera's time offset, which the rig
//! solve can estimate).
//!
//! On disk: a CSV file, one header row `time_s,<joint name>,...` and one row
//! per sample (seconds, radians or metres), named by the manifest's
//! `joint_trajectory:`.

use std::path::Path;

/// Errors of a trajectory; each names the sample or the time at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// Fewer than two samples: nothing to interpolate.
    #[error("a joint trajectory needs at least 2 samples, got {got}")]
    TooShort {
        /// Samples given.
        got: usize,
    },
    /// A sample's row has the wrong number of values.
    #[error("sample {sample}: {got} joint values, the trajectory names {expected} joints")]
    RowLength {
        /// Sample index.
        sample: usize,
        /// Values in the row.
        got: usize,
        /// Joint names.
        expected: usize,
    },
    /// A time or a value is NaN or infinite.
    #[error("sample {sample}: {what} is not finite")]
    NotFinite {
        /// Sample index.
        sample: usize,
        /// `time_s` or the joint's name.
        what: String,
    },
    /// Time stamps must increase strictly.
    #[error(
        "sample {sample}: time {time_s} s is not after the previous sample's {previous_s} s (time stamps going backwards)"
    )]
    NotIncreasing {
        /// Sample index.
        sample: usize,
        /// Its time.
        time_s: f64,
        /// The previous sample's time.
        previous_s: f64,
    },
    /// A joint named twice.
    #[error("joint `{name}` is named twice")]
    DuplicateJoint {
        /// The name.
        name: String,
    },
    /// A time outside the recording.
    #[error("time {time_s} s is outside the joint recording [{first_s}, {last_s}] s")]
    OutsideRecording {
        /// Asked time.
        time_s: f64,
        /// First sample.
        first_s: f64,
        /// Last sample.
        last_s: f64,
    },
    /// The samples around a time are too far apart to interpolate.
    #[error(
        "time {time_s} s falls in a {gap_ms:.1} ms gap between joint samples (at most {max_gap_ms:.1} ms)"
    )]
    Gap {
        /// Asked time.
        time_s: f64,
        /// The gap.
        gap_ms: f64,
        /// The limit.
        max_gap_ms: f64,
    },
}

/// Joint states over time, strictly increasing in time.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTrajectory {
    names: Vec<String>,
    times_s: Vec<f64>,
    positions: Vec<Vec<f64>>,
}

/// The trajectory at one instant: positions and velocities (rad, rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct JointSample {
    /// Interpolated positions.
    pub q: Vec<f64>,
    /// Velocities of the segment the instant lies in.
    pub q_dot: Vec<f64>,
}

impl JointTrajectory {
    /// A checked trajectory: at least two samples, strictly increasing
    /// finite times, one finite value per named joint in every row.
    pub fn new(
        names: Vec<String>,
        times_s: Vec<f64>,
        positions: Vec<Vec<f64>>,
    ) -> Result<Self, TrajectoryError> {
        if times_s.len() < 2 || positions.len() != times_s.len() {
            return Err(TrajectoryError::TooShort {
                got: times_s.len().min(positions.len()),
            });
        }
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(TrajectoryError::DuplicateJoint { name: n.clone() });
            }
        }
        for (i, (t, row)) in times_s.iter().zip(&positions).enumerate() {
            if !t.is_finite() {
                return Err(TrajectoryError::NotFinite {
                    sample: i,
                    what: "time_s".into(),
                });
            }
            if row.len() != names.len() {
                return Err(TrajectoryError::RowLength {
                    sample: i,
                    got: row.len(),
                    expected: names.len(),
                });
            }
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return Err(TrajectoryError::NotFinite {
                    sample: i,
                    what: names[j].clone(),
                });
            }
            if i > 0 && *t <= times_s[i - 1] {
                return Err(TrajectoryError::NotIncreasing {
                    sample: i,
                    time_s: *t,
                    previous_s: times_s[i - 1],
                });
            }
        }
        Ok(Self {
            names,
            times_s,
            positions,
        })
    }

    /// Joint names, in column order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Sample times (s).
    pub fn times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// Sample rows, one value per joint.
    pub fn positions(&self) -> &[Vec<f64>] {
        &self.positions
    }

    /// First and last sample time (s).
    pub fn span_s(&self) -> (f64, f64) {
        (self.times_s[0], self.times_s[self.times_s.len() - 1])
    }

    /// The trajectory at `time_s` ([`JointTrajectory::interpolate`]),
    /// refused outside the recording or
    /// inside a gap between samples longer than `max_gap_s`.
    pub fn sample(&self, time_s: f64, max_gap_s: f64) -> Result<JointSample, TrajectoryError> {
        let (first_s, last_s) = self.span_s();
        if !(time_s >= first_s && time_s <= last_s) {
            return Err(TrajectoryError::OutsideRecording {
                time_s,
                first_s,
                last_s,
            });
        }
        let i = self.segment(time_s);
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        if t1 - t0 > max_gap_s {
            return Err(TrajectoryError::Gap {
                time_s,
                gap_ms: (t1 - t0) * 1e3,
                max_gap_ms: max_gap_s * 1e3,
            });
        }
        Ok(self.interpolate(i, time_s))
    }

    /// Index `i` of the segment `(t_i, t_i+1]` holding `time_s` (the first
    /// for the first sample).
    fn segment(&self, time_s: f64) -> usize {
        self.times_s
            .partition_point(|t| *t < time_s)
            .saturating_sub(1)
            .min(self.times_s.len() - 2)
    }

    /// Segment `i` interpolated at `time_s`: a cubic Hermite curve through
    /// its end samples with the limited three-point tangents of
    /// [`JointTrajectory::tangent`] (exact for a trajectory quadratic in
    /// time away from where a joint turns, even at irregular sampling; C1
    /// across samples, so velocities are continuous; no overshoot, so a
    /// joint that stops holds still).
    fn interpolate(&self, i: usize, time_s: f64) -> JointSample {
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        let h = t1 - t0;
        let s = (time_s - t0) / h;
        let (s2, s3) = (s * s, s * s * s);
        // Hermite basis and its derivative in s.
        let b = [
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        ];
        let d = [
            6.0 * s2 - 6.0 * s,
            3.0 * s2 - 4.0 * s + 1.0,
            -6.0 * s2 + 6.0 * s,
            3.0 * s2 - 2.0 * s,
        ];
        let n = self.names.len();
        let (mut q, mut q_dot) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let (p0, p1) = (self.positions[i][k], self.positions[i + 1][k]);
            let (m0, m1) = (h * self.tangent(i, k), h * self.tangent(i + 1, k));
            q.push(b[0] * p0 + b[1] * m0 + b[2] * p1 + b[3] * m1);
            q_dot.push((d[0] * p0 + d[1] * m0 + d[2] * p1 + d[3] * m1) / h);
        }
        JointSample { q, q_dot }
    }

    /// Joint `k`'s rate at sample `j`: the three-point derivative over its
    /// neighbours, weighted by the spacing (exact for a quadratic), limited
    /// as Fritsch and Carlson do so the curve never overshoots the samples:
    /// zero where the joint turns or stops (the slopes on either side
    /// differ in sign or one is zero), at most three times the smaller
    /// slope. The one-sided slope at the first and last sample.
    fn tangent(&self, j: usize, k: usize) -> f64 {
        let slope = |a: usize| {
            (self.positions[a + 1][k] - self.positions[a][k])
                / (self.times_s[a + 1] - self.times_s[a])
        };
        let last = self.times_s.len() - 1;
        if j == 0 {
            return slope(0);
        }
        if j == last {
            return slope(last - 1);
        }
        let (before, after) = (slope(j - 1), slope(j));
        if before * after <= 0.0 {
            return 0.0;
        }
        let (hb, ha) = (
            self.times_s[j] - self.times_s[j - 1],
            self.times_s[j + 1] - self.times_s[j],
        );
        let m = (ha * before + hb * after) / (ha + hb);
        let bound = 3.0 * before.abs().min(after.abs());
        m.clamp(-bound, bound)
    }

    /// The trajectory at `time_s`, never failing: a time outside
    /// the recording is clamped to its first or last sample (velocity 0
    /// there), a gap is interpolated across. For solvers that move a time
    /// offset and must keep evaluating; check the stamps with
    /// [`JointTrajectory::sample`] first.
    pub fn sample_clamped(&self, time_s: f64) -> JointSample {
        let (first_s, last_s) = self.span_s();
        let n = self.times_s.len();
        if !(time_s > first_s && time_s < last_s) {
            let row = &self.positions[if time_s >= last_s { n - 1 } else { 0 }];
            return JointSample {
                q: row.clone(),
                q_dot: vec![0.0; row.len()],
            };
        }
        self.interpolate(self.segment(time_s), time_s)
    }

    /// The columns reordered to `order` (joint names): the trajectory of
    /// exactly those joints, or the first name it lacks.
    pub fn select(&self, order: &[String]) -> Result<JointTrajectory, String> {
        let idx: Vec<usize> = order
            .iter()
            .map(|n| {
                self.names
                    .iter()
                    .position(|m| m == n)
                    .ok_or_else(|| n.clone())
            })
            .collect::<Result<_, _>>()?;
        Ok(JointTrajectory {
            names: order.to_vec(),
            times_s: self.times_s.clone(),
            positions: self
                .positions
                .iter()
                .map(|row| idx.iter().map(|&k| row[k]).collect())
                .collect(),
        })
    }

    /// Parses the CSV form (`time_s,<joint>,...` header, one row per
    /// sample). Errors name the line.
    pub fn from_csv(text: &str) -> Result<Self, String> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let header = reader.headers().map_err(|e| e.to_string())?.clone();
        if header.get(0) != Some("time_s") {
            return Err(format!(
                "line 1: the first column must be `time_s`, found `{}`",
                header.get(0).unwrap_or("")
            ));
        }
        let names: Vec<String> = header.iter().skip(1).map(str::to_string).collect();
        let (mut times, mut rows) = (Vec::new(), Vec::new());
        for record in reader.records() {
            let record = record.map_err(|e| e.to_string())?;
            let line = record.position().map_or(0, |p| p.line());
            let values: Vec<f64> = record
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    s.parse::<f64>().map_err(|_| {
                        format!(
                            "line {line}: column `{}`: `{s}` is not a number",
                            header.get(k).unwrap_or("?")
                        )
                    })
                })
                .collect::<Result<_, _>>()?;
            times.push(values[0]);
            rows.push(values[1..].to_vec());
        }
        Self::new(names, times, rows).map_err(|e| e.to_string())
    }

    /// The CSV form, full precision.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("time_s");
        for n in &self.names {
            s.push(',');
            s.push_str(n);
        }
        s.push('\n');
        for (t, row) in self.times_s.iter().zip(&self.positions) {
            s.push_str(&format!("{t:?}"));
            for v in row {
                s.push_str(&format!(",{v:?}"));
            }
            s.push('\n');
        }
        s
    }

    /// Reads the CSV form from `path`.
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        Self::from_csv(&text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj() -> JointTrajectory {
        JointTrajectory::new(
            vec!["a".into(), "b".into()],
            vec![0.0, 0.01, 0.02, 0.1],
            vec![
                vec![0.0, 1.0],
                vec![0.1, 1.0],
                vec![0.3, 0.9],
                vec![0.3, 0.9],
            ],
        )
        .unwrap()
    }

    #[test]
    fn interpolates_positions_and_velocities() {
        // A trajectory quadratic in time, sampled irregularly: positions
        // and rates are exact between samples (the tangents are exact
        // there), and the samples themselves are passed through.
        let f = |t: f64| (0.3 + 2.0 * t - 5.0 * t * t, 2.0 - 10.0 * t);
        let times = [0.0, 0.004, 0.011, 0.013, 0.02, 0.031, 0.035];
        let t = JointTrajectory::new(
            vec!["a".into()],
            times.to_vec(),
            times.iter().map(|&x| vec![f(x).0]).collect(),
        )
        .unwrap();
        for x in [0.005, 0.0125, 0.017, 0.03] {
            let s = t.sample(x, 0.05).unwrap();
            assert!(
                (s.q[0] - f(x).0).abs() < 1e-12,
                "{x}: {} vs {}",
                s.q[0],
                f(x).0
            );
            assert!(
                (s.q_dot[0] - f(x).1).abs() < 1e-9,
                "{x}: rate {}",
                s.q_dot[0]
            );
        }
        for &x in &times {
            assert!((t.sample(x, 0.05).unwrap().q[0] - f(x).0).abs() < 1e-15);
        }
        // Between equal samples whose neighbours are equal too: still.
        let s = traj().sample(0.06, 0.1).unwrap();
        assert!((s.q[0] - 0.3).abs() < 1e-15 && (s.q[1] - 0.9).abs() < 1e-15);
        assert_eq!(s.q_dot, vec![0.0, 0.0]);
    }

    /// The rate is the derivative of the position (central differences).
    #[test]
    fn rates_are_the_derivative_of_positions() {
        let t = traj();
        for x in [0.002, 0.009, 0.013, 0.018, 0.05] {
            let h = 1e-7;
            let (a, b) = (t.sample(x + h, 0.1).unwrap(), t.sample(x - h, 0.1).unwrap());
            let s = t.sample(x, 0.1).unwrap();
            for k in 0..2 {
                let fd = (a.q[k] - b.q[k]) / (2.0 * h);
                assert!(
                    (fd - s.q_dot[k]).abs() < 1e-5 * fd.abs().max(1.0),
                    "{x} {k}: {fd} vs {}",
                    s.q_dot[k]
                );
            }
        }
    }

    #[test]
    fn refuses_gaps_outside_and_backwards() {
        let t = traj();
        assert!(matches!(
            t.sample(0.05, 0.05),
            Err(TrajectoryError::Gap { .. })
        ));
        assert!(matches!(
            t.sample(0.2, 0.05),
            Err(TrajectoryError::OutsideRecording { .. })
        ));
        let back =
            JointTrajectory::new(vec!["a".into()], vec![0.0, 0.02, 0.01], vec![vec![0.0]; 3]);
        let e = back.unwrap_err().to_string();
        assert!(e.contains("sample 2") && e.contains("backwards"), "{e}");
    }

    #[test]
    fn clamped_sampling_never_fails() {
        let t = traj();
        // Inside: as the checked sampling (a gap is interpolated across).
        assert_eq!(t.sample_clamped(0.015), t.sample(0.015, 0.05).unwrap());
        let across = t.sample_clamped(0.06);
        assert!((across.q[0] - 0.3).abs() < 1e-12 && across.q_dot[0] == 0.0);
        // Outside and NaN: the end samples, standing still.
        for (time, q) in [
            (-1.0, [0.0, 1.0]),
            (5.0, [0.3, 0.9]),
            (f64::NAN, [0.0, 1.0]),
        ] {
            let s = t.sample_clamped(time);
            assert_eq!(s.q, q.to_vec(), "{time}");
            assert_eq!(s.q_dot, vec![0.0, 0.0]);
        }
    }

    #[test]
    fn csv_round_trip_and_errors_name_the_line() {
        let t = traj();
        assert_eq!(JointTrajectory::from_csv(&t.to_csv()).unwrap(), t);
        let e = JointTrajectory::from_csv("time_s,a\n0.0,1\n0.1,x\n").unwrap_err();
        assert!(e.contains("line 3") && e.contains("`a`"), "{e}");
        let e = JointTrajectory::from_csv("t,a\n0,1\n1,2\n").unwrap_err();
        assert!(e.contains("time_s"), "{e}");
        let sel = t.select(&["b".into(), "a".into()]).unwrap();
        assert_eq!(sel.positions()[2], vec![0.9, 0.3]);
        assert_eq!(t.select(&["c".into()]).unwrap_err(), "c");
    }
}
