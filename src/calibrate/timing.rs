//! Image stamps and camera time offsets: when the arm moves during a
//! capture, the joint angles of a view are the recorded joint trajectory
//! at the instant its image was exposed, not one set per frame.
//!
//! Convention: camera `c`'s exposure happened at joint-clock time
//! `t_image_stamp + dt_c`, with `dt_c` the camera's time offset (s). The
//! joint-state clock is the reference; `dt_c > 0` means the camera stamps
//! its images `dt_c` before the exposure as the joint clock reads it
//! (equivalently: the joints at a view are `trajectory(stamp + dt_c)`).

use std::collections::BTreeMap;

use super::CalibError;
use crate::capture::CaptureSet;
use crate::capture::trajectory::{JointSample, JointTrajectory};
use crate::rig::Rig;

/// Arm speeds below this (rad/s, norm over the joints) count as standing
/// still: a camera whose every view is that still cannot observe its
/// time offset.
pub const STILL_RAD_S: f64 = 1e-6;

/// The recorded joint trajectory and every view's image stamp.
#[derive(Debug, Clone)]
pub struct ViewTiming {
    /// The recorded joint states, columns in the arm's joint order.
    pub trajectory: JointTrajectory,
    /// Per rig camera: its image stamp (s, joint clock) per frame index.
    pub stamps: Vec<BTreeMap<usize, f64>>,
}

impl ViewTiming {
    /// The timing of a capture set for `rig`, if it has a joint trajectory
    /// and image stamps: the trajectory's columns in the arm's joint order
    /// (a joint it lacks is an error naming the joint and the CSV), each
    /// rig camera's stamp per frame it has an image in, each checked to lie
    /// in the recording and not in a gap.
    pub fn from_capture(rig: &Rig, set: &CaptureSet) -> Result<Option<ViewTiming>, CalibError> {
        let Some(traj) = &set.trajectory else {
            return Ok(None);
        };
        let csv = set.trajectory_path.as_ref().map_or_else(
            || set.path.display().to_string(),
            |p| p.display().to_string(),
        );
        let trajectory =
            traj.select(rig.arm.joint_names())
                .map_err(|joint| CalibError::TrajectoryJoint {
                    joint,
                    csv: csv.clone(),
                    columns: traj.names().join(", "),
                })?;
        let mut stamps = vec![BTreeMap::new(); rig.cameras.len()];
        for (c, rc) in rig.cameras.iter().enumerate() {
            let Some(k) = set.camera_index(&rc.name) else {
                continue;
            };
            for (f, frame) in set.frames.iter().enumerate() {
                let Some(t) = frame
                    .images
                    .contains_key(&k)
                    .then(|| frame.image_time_s(k))
                    .flatten()
                else {
                    continue;
                };
                trajectory
                    .sample(t, set.max_gap_s)
                    .map_err(|e| CalibError::Stamp {
                        frame: f,
                        camera: rc.name.clone(),
                        message: format!("{e} ({csv})"),
                    })?;
                stamps[c].insert(f, t);
            }
        }
        if stamps.iter().all(BTreeMap::is_empty) {
            return Ok(None);
        }
        Ok(Some(ViewTiming { trajectory, stamps }))
    }

    /// Camera `camera`'s image stamp in frame `frame`.
    pub fn stamp(&self, camera: usize, frame: usize) -> Option<f64> {
        self.stamps.get(camera)?.get(&frame).copied()
    }

    /// The joints (and their rates) at camera `camera`'s image in frame
    /// `frame` with time offset `offset_s`: the trajectory at
    /// `stamp + offset_s`, clamped to the recording (never fails on a
    /// stamped view).
    pub fn joints_at(&self, camera: usize, frame: usize, offset_s: f64) -> Option<JointSample> {
        let t = self.stamp(camera, frame)?;
        Some(self.trajectory.sample_clamped(t + offset_s))
    }

    /// The fastest the arm moves (rad/s, norm over the joints) at any of
    /// camera `camera`'s stamps in `frames`.
    pub fn max_speed(&self, camera: usize, frames: impl IntoIterator<Item = usize>) -> f64 {
        frames
            .into_iter()
            .filter_map(|f| self.joints_at(camera, f, 0.0))
            .map(|s| s.q_dot.iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
    }
}
