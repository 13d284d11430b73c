//! `poses.yaml`: the arm poses of a planned hand session (named joints),
//! which hand cameras see the board at each, and the predicted 1-sigma of
//! every hand camera ([`super::predict`]); read back by `tagan synth
//! --poses` to render exactly those poses.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::capture_plan::{PlanError, PlannedPose};
use super::predict::{CameraSigma, Prediction};
use crate::rig::Rig;

/// The file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseFile {
    /// The rig's name.
    pub rig: String,
    /// The world-mounted target the poses show to the hand cameras.
    pub target: String,
    /// How the poses were chosen (`planned` or `random`).
    pub method: String,
    /// The planning seed.
    pub seed: u64,
    /// The clearance from the board plane every pose keeps, m.
    pub clearance_m: f64,
    /// The poses.
    pub poses: Vec<PoseEntry>,
    /// Corner noise of the predicted session, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_noise_px: Option<f64>,
    /// The predicted 1-sigma per hand camera.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub predicted: Vec<SigmaEntry>,
}

/// One pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseEntry {
    /// Joint angles by joint name, rad.
    pub joints: BTreeMap<String, f64>,
    /// The hand cameras that see the whole board (nominal rig).
    #[serde(default)]
    pub cameras: Vec<String>,
}

/// One camera's predicted 1-sigma.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SigmaEntry {
    /// Camera name.
    pub camera: String,
    /// Views in the session.
    pub views: usize,
    /// `tool_from_cam` translation, 3-D 1-sigma, mm (absent: unsolved).
    pub translation_mm: Option<f64>,
    /// `tool_from_cam` rotation, 3-D 1-sigma, deg.
    pub rotation_deg: Option<f64>,
    /// Lens parameters' 1-sigma (fx, fy, cx, cy, px; distortion unitless).
    pub lens: BTreeMap<String, f64>,
}

impl SigmaEntry {
    /// From a camera's prediction.
    pub fn of(c: &CameraSigma) -> SigmaEntry {
        SigmaEntry {
            camera: c.name.clone(),
            views: c.views,
            translation_mm: c.pose.as_ref().map(|_| c.translation_mm()),
            rotation_deg: c.pose.as_ref().map(|_| c.rotation_deg()),
            lens: c.lens.clone(),
        }
    }
}

fn file_err(path: &Path, message: impl std::fmt::Display) -> PlanError {
    PlanError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

impl PoseFile {
    /// The file of `poses` on `rig` (its hand session target), with their
    /// prediction if any.
    pub fn new(
        rig: &Rig,
        method: &str,
        seed: u64,
        clearance_m: f64,
        poses: &[PlannedPose],
        predicted: Option<&Prediction>,
    ) -> Result<PoseFile, PlanError> {
        let hand = super::capture_plan::hand_session_rig(rig)?;
        let names = rig.arm.joint_names();
        Ok(PoseFile {
            rig: rig.name.clone(),
            target: hand.targets[0].name.clone(),
            method: method.into(),
            seed,
            clearance_m,
            poses: poses
                .iter()
                .map(|p| PoseEntry {
                    joints: names.iter().cloned().zip(p.q.iter().copied()).collect(),
                    cameras: p.cameras.clone(),
                })
                .collect(),
            corner_noise_px: predicted.map(|p| p.corner_noise_px),
            predicted: predicted
                .map(|p| p.cameras.iter().map(SigmaEntry::of).collect())
                .unwrap_or_default(),
        })
    }

    /// Writes the file atomically (nothing is left behind on error).
    pub fn write(&self, path: &Path) -> Result<(), PlanError> {
        let body = serde_saphyr::to_string(self).map_err(|e| file_err(path, e))?;
        let text = format!(
            "# Arm poses of a hand session planned by `tagan plan` (joint angles in rad).\n\
             # Render them with `tagan synth --poses {}`.\n{body}",
            path.display()
        );
        crate::fsutil::write_atomic(path, text.as_bytes()).map_err(|e| file_err(path, e))
    }

    /// Reads a file.
    pub fn load(path: &Path) -> Result<PoseFile, PlanError> {
        let text = std::fs::read_to_string(path).map_err(|e| file_err(path, e))?;
        crate::yaml::from_str(&text).map_err(|e| file_err(path, e))
    }

    /// The joint vectors in `rig`'s arm order, each within the joint
    /// limits; errors name the pose and the joint.
    pub fn joint_vectors(&self, rig: &Rig, path: &Path) -> Result<Vec<Vec<f64>>, PlanError> {
        if self.rig != rig.name {
            return Err(file_err(
                path,
                format!("planned for rig `{}`, not `{}`", self.rig, rig.name),
            ));
        }
        if self.poses.is_empty() {
            return Err(file_err(path, "`poses` is empty"));
        }
        let names = rig.arm.joint_names();
        self.poses
            .iter()
            .enumerate()
            .map(|(k, p)| {
                if let Some(extra) = p.joints.keys().find(|n| !names.contains(n)) {
                    return Err(file_err(
                        path,
                        format!("pose {k}: rig {} has no arm joint `{extra}`", rig.name),
                    ));
                }
                let q = names
                    .iter()
                    .map(|n| {
                        p.joints.get(n).copied().ok_or_else(|| {
                            file_err(path, format!("pose {k}: joint `{n}` is missing"))
                        })
                    })
                    .collect::<Result<Vec<f64>, _>>()?;
                rig.arm
                    .check_joints(&q)
                    .map_err(|e| file_err(path, format!("pose {k}: {e}")))?;
                Ok(q)
            })
            .collect()
    }
}
