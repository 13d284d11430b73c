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

    /// Linear interpolation at `time_s`, refused outside the recording or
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
        // Segment (t_i, t_i+1] holding time_s (the first for the first
        // sample).
        let i = self
            .times_s
            .partition_point(|t| *t < time_s)
            .saturating_sub(1)
            .min(self.times_s.len() - 2);
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        if t1 - t0 > max_gap_s {
            return Err(TrajectoryError::Gap {
                time_s,
                gap_ms: (t1 - t0) * 1e3,
                max_gap_ms: max_gap_s * 1e3,
            });
        }
        let a = (time_s - t0) / (t1 - t0);
        let (q0, q1) = (&self.positions[i], &self.positions[i + 1]);
        Ok(JointSample {
            q: q0.iter().zip(q1).map(|(x, y)| x + a * (y - x)).collect(),
            q_dot: q0
                .iter()
                .zip(q1)
                .map(|(x, y)| (y - x) / (t1 - t0))
                .collect(),
        })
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
        let s = traj().sample(0.015, 0.05).unwrap();
        assert!((s.q[0] - 0.2).abs() < 1e-12 && (s.q[1] - 0.95).abs() < 1e-12);
        assert!((s.q_dot[0] - 20.0).abs() < 1e-9 && (s.q_dot[1] + 10.0).abs() < 1e-9);
        // The end points are inside.
        assert_eq!(traj().sample(0.0, 0.05).unwrap().q, vec![0.0, 1.0]);
        assert_eq!(traj().sample(0.02, 0.05).unwrap().q, vec![0.3, 0.9]);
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
