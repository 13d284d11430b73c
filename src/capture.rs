//! Capture sets: a YAML manifest naming the boards, the cameras and, per
//! frame, the arm's joint angles and each camera's image.
//!
//! ```yaml
//! board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.025}   # inner corners
//! rig: rig                # optional, needed for hand-eye: a rig folder relative
//!                          # to this file, or a bundled rig's name (chiba-mvhand)
//! cameras: [left, right]
//! frames:
//!   - joints: [0.1, -0.2, 0.3, 1.2, 0.0, 0.4, 0.0]   # optional, arm joint angles, rad
//!     images: {left: left01.jpg, right: right01.jpg}
//! ```
//! Recordings (a moving arm): `joint_trajectory: joints.csv` names the
//! joint states with their stamps ([`trajectory`]); each frame then has
//! `time_s` (the images' stamp, s, on the joint-state clock up to each
//! camera's time offset), optionally `image_times_s: {left: 12.3401}` per
//! camera; its `joints_measured` are the trajectory interpolated at
//! `time_s` (refused across a gap longer than `joint_max_gap_ms`, default
//! 50), and `joints` may be left out.
//! Several boards: `boards: [{name: hand_board, mount: world, type: ...}, ...]`
//! and cameras as `{name: left, board: tool_board, bayer: rggb}`. Image paths
//! are relative to the manifest.

pub mod bayer;
pub mod decode;
pub mod import;
pub mod trajectory;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use self::bayer::BayerPattern;
use self::trajectory::JointTrajectory;
use crate::board::{BoardSpec, Mount};

/// Errors reading a capture set; each names the file and the field or image.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The manifest could not be read or written.
    #[error("capture set {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid YAML for a manifest.
    #[error("capture set {path}: {message}")]
    Parse {
        /// The manifest.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A field holds an unusable value.
    #[error("capture set {path}: {field}: {message}")]
    Invalid {
        /// The manifest.
        path: PathBuf,
        /// The field at fault, e.g. `frames[3].images.left`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An image could not be read or decoded.
    #[error("image {path}: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// A board in a manifest with several boards.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct NamedBoard {
    /// Unique name.
    pub name: String,
    /// Where it is fixed.
    #[serde(default)]
    pub mount: Mount,
    /// The board itself.
    #[serde(flatten)]
    pub spec: BoardSpec,
}

impl NamedBoard {
    /// The boards of `rig`'s targets, named as the rig names them.
    pub fn of_rig(rig: &crate::rig::Rig) -> Vec<NamedBoard> {
        rig.targets
            .iter()
            .map(|t| NamedBoard {
                name: t.name.clone(),
                mount: t.mount,
                spec: t.board.clone(),
            })
            .collect()
    }
}

/// A camera entry: a bare name, or a name with options.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum CameraEntry {
    /// Just the name (the manifest has one board).
    Name(String),
    /// Name and options.
    Detailed {
        /// Camera name.
        name: String,
        /// The board it sees (a name from `boards`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        board: Option<String>,
        /// Raw Bayer images: demosaic on load.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        bayer: Option<BayerPattern>,
    },
}

impl CameraEntry {
    /// The camera's name.
    pub fn name(&self) -> &str {
        match self {
            CameraEntry::Name(n) | CameraEntry::Detailed { name: n, .. } => n,
        }
    }
}

/// One frame: the arm's configuration and what each camera saw.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct FrameFile {
    /// Arm joint angles (rad), if the arm moved (the true ones, for a
    /// synthetic set).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<f64>>,
    /// Joint angles as read by the encoders, with their noise (synthetic
    /// sets write both; a solver prefers these when present).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints_measured: Option<Vec<f64>>,
    /// Image per camera, relative to the manifest. A camera may be absent.
    pub images: BTreeMap<String, String>,
    /// The images' time stamp (s, joint-state clock up to each camera's
    /// offset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
    /// Per camera, its own image's stamp where it differs from `time_s`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub image_times_s: BTreeMap<String, f64>,
}

/// The manifest as written.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ManifestFile {
    /// One board for all cameras.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board: Option<BoardSpec>,
    /// Several named boards.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boards: Option<Vec<NamedBoard>>,
    /// The rig directory, relative to the manifest, or a bundled rig's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
    /// Cameras.
    pub cameras: Vec<CameraEntry>,
    /// Frames.
    pub frames: Vec<FrameFile>,
    /// The recorded joint states (CSV, relative to the manifest).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_trajectory: Option<String>,
    /// Longest gap between joint samples a frame's joints are
    /// interpolated across, ms (default [`DEFAULT_MAX_GAP_MS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_max_gap_ms: Option<f64>,
}

/// Default longest gap between joint samples interpolated across, ms.
pub const DEFAULT_MAX_GAP_MS: f64 = 50.0;

/// A camera of a loaded capture set.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureCamera {
    /// Name.
    pub name: String,
    /// Index into [`CaptureSet::boards`].
    pub board: usize,
    /// Bayer pattern of raw images.
    pub bayer: Option<BayerPattern>,
}

/// A frame of a loaded capture set, paths resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureFrame {
    /// True / commanded joint angles.
    pub joints: Option<Vec<f64>>,
    /// Measured joint angles.
    pub joints_measured: Option<Vec<f64>>,
    /// Image path per camera index.
    pub images: BTreeMap<usize, PathBuf>,
    /// The images' stamp (s), if recorded.
    pub time_s: Option<f64>,
    /// Per camera index, its own image's stamp where it differs.
    pub image_times_s: BTreeMap<usize, f64>,
}

impl CaptureFrame {
    /// Camera `camera`'s image stamp: its own, else the frame's.
    pub fn image_time_s(&self, camera: usize) -> Option<f64> {
        self.image_times_s.get(&camera).copied().or(self.time_s)
    }

    /// The joint angles a solver should use: the measured ones if present.
    pub fn joints_for_solving(&self) -> Option<&[f64]> {
        self.joints_measured.as_deref().or(self.joints.as_deref())
    }
}

/// A loaded, validated capture set.
#[derive(Debug, Clone, PartialEq)]
pub struct CaptureSet {
    /// The manifest file.
    pub path: PathBuf,
    /// The boards.
    pub boards: Vec<NamedBoard>,
    /// The rig directory, resolved against the manifest's folder; a bare
    /// bundled rig name (`rig: chiba-mvhand`) stays as it is when no such
    /// folder is there (see [`crate::rig::Rig::load`]).
    pub rig: Option<PathBuf>,
    /// Cameras.
    pub cameras: Vec<CaptureCamera>,
    /// Frames.
    pub frames: Vec<CaptureFrame>,
    /// The recorded joint states, if the manifest names them.
    pub trajectory: Option<JointTrajectory>,
    /// The trajectory's CSV file, resolved against the manifest's folder.
    pub trajectory_path: Option<PathBuf>,
    /// Longest gap between joint samples interpolated across, s.
    pub max_gap_s: f64,
}

impl CaptureSet {
    /// Reads and validates a manifest: boards, cameras, frames, and that
    /// every image it names exists.
    pub fn load(path: &Path) -> Result<CaptureSet, CaptureError> {
        let text = std::fs::read_to_string(path).map_err(|source| CaptureError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file: ManifestFile =
            crate::yaml::from_str(&text).map_err(|message| CaptureError::Parse {
                path: path.to_path_buf(),
                message,
            })?;
        Self::from_manifest(file, path)
    }

    /// Validates a parsed manifest located at `path`.
    pub fn from_manifest(file: ManifestFile, path: &Path) -> Result<CaptureSet, CaptureError> {
        let invalid = |field: String, message: String| CaptureError::Invalid {
            path: path.to_path_buf(),
            field,
            message,
        };
        let base = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let boards = Self::validate_boards(file.board, file.boards, &invalid)?;
        let cameras = Self::validate_cameras(&file.cameras, &boards, &invalid)?;
        let mut frames = Self::validate_frames(&file.frames, &cameras, &base, &invalid)?;
        let trajectory = match &file.joint_trajectory {
            Some(rel) => Some(JointTrajectory::read(&base.join(rel)).map_err(|m| {
                invalid(
                    "joint_trajectory".into(),
                    format!("{}: {m}", base.join(rel).display()),
                )
            })?),
            None => None,
        };
        let rig = file.rig.as_ref().map(|r| resolve_rig(&base, r));
        let trajectory = trajectory.map(|t| in_rig_order(t, rig.as_deref()));
        let max_gap_ms = file.joint_max_gap_ms.unwrap_or(DEFAULT_MAX_GAP_MS);
        if !(max_gap_ms.is_finite() && max_gap_ms > 0.0) {
            return Err(invalid(
                "joint_max_gap_ms".into(),
                format!("{max_gap_ms} is not a positive duration"),
            ));
        }
        let max_gap_s = max_gap_ms * 1e-3;
        if let Some(traj) = &trajectory {
            Self::interpolate_joints(&mut frames, traj, max_gap_s, &invalid)?;
        }
        Ok(CaptureSet {
            path: path.to_path_buf(),
            boards,
            rig,
            cameras,
            frames,
            trajectory,
            trajectory_path: file.joint_trajectory.as_ref().map(|rel| base.join(rel)),
            max_gap_s,
        })
    }

    /// Frames with a stamp and no measured joints get the trajectory's at
    /// their stamp as `joints_measured` (what the encoders read then).
    fn interpolate_joints(
        frames: &mut [CaptureFrame],
        traj: &JointTrajectory,
        max_gap_s: f64,
        invalid: &impl Fn(String, String) -> CaptureError,
    ) -> Result<(), CaptureError> {
        for (k, f) in frames.iter_mut().enumerate() {
            if f.joints_measured.is_some() {
                continue;
            }
            let Some(t) = f.time_s else { continue };
            let s = traj
                .sample(t, max_gap_s)
                .map_err(|e| invalid(format!("frames[{k}].time_s"), e.to_string()))?;
            f.joints_measured = Some(s.q);
        }
        Ok(())
    }

    /// The boards: `board` (one, named `board`) or `boards` (a list), each
    /// valid and named once.
    fn validate_boards(
        board: Option<BoardSpec>,
        boards: Option<Vec<NamedBoard>>,
        invalid: &impl Fn(String, String) -> CaptureError,
    ) -> Result<Vec<NamedBoard>, CaptureError> {
        let boards = match (board, boards) {
            (Some(spec), None) => vec![NamedBoard {
                name: "board".into(),
                mount: Mount::World,
                spec,
            }],
            (None, Some(list)) if !list.is_empty() => list,
            (None, _) => {
                return Err(invalid(
                    "board".into(),
                    "missing: give `board` (one board) or `boards` (a list)".into(),
                ));
            }
            (Some(_), Some(_)) => {
                return Err(invalid(
                    "boards".into(),
                    "give either `board` or `boards`, not both".into(),
                ));
            }
        };
        for (i, b) in boards.iter().enumerate() {
            b.spec
                .validate()
                .map_err(|e| invalid(format!("boards[{i}] ({})", b.name), e.to_string()))?;
            if boards[..i].iter().any(|o| o.name == b.name) {
                return Err(invalid(
                    format!("boards[{i}].name"),
                    format!("duplicate board `{}`", b.name),
                ));
            }
        }
        Ok(boards)
    }

    /// The cameras: named once each, each with the index of the board it sees.
    fn validate_cameras(
        entries: &[CameraEntry],
        boards: &[NamedBoard],
        invalid: &impl Fn(String, String) -> CaptureError,
    ) -> Result<Vec<CaptureCamera>, CaptureError> {
        if entries.is_empty() {
            return Err(invalid("cameras".into(), "no cameras listed".into()));
        }
        let mut cameras = Vec::with_capacity(entries.len());
        for (i, c) in entries.iter().enumerate() {
            let name = c.name().to_string();
            if name.is_empty() || cameras.iter().any(|k: &CaptureCamera| k.name == name) {
                return Err(invalid(
                    format!("cameras[{i}]"),
                    format!("empty or duplicate name `{name}`"),
                ));
            }
            let (board_name, bayer) = match c {
                CameraEntry::Name(_) => (None, None),
                CameraEntry::Detailed { board, bayer, .. } => (board.clone(), *bayer),
            };
            let board = match board_name {
                Some(b) => boards.iter().position(|k| k.name == b).ok_or_else(|| {
                    invalid(
                        format!("cameras[{i}] ({name}).board"),
                        format!("no board named `{b}`"),
                    )
                })?,
                None if boards.len() == 1 => 0,
                None => {
                    return Err(invalid(
                        format!("cameras[{i}] ({name})"),
                        "the manifest has several boards: say which one this camera sees (`board:`)".into(),
                    ));
                }
            };
            cameras.push(CaptureCamera { name, board, bayer });
        }
        Ok(cameras)
    }

    /// The frames: finite joint angles, images of listed cameras that exist
    /// (paths resolved against `base`).
    fn validate_frames(
        entries: &[FrameFile],
        cameras: &[CaptureCamera],
        base: &Path,
        invalid: &impl Fn(String, String) -> CaptureError,
    ) -> Result<Vec<CaptureFrame>, CaptureError> {
        if entries.is_empty() {
            return Err(invalid("frames".into(), "no frames".into()));
        }
        let mut frames = Vec::with_capacity(entries.len());
        for (k, f) in entries.iter().enumerate() {
            for (key, q) in [
                ("joints", &f.joints),
                ("joints_measured", &f.joints_measured),
            ] {
                if let Some(q) = q
                    && let Some(j) = q.iter().position(|v| !v.is_finite())
                {
                    return Err(invalid(
                        format!("frames[{k}].{key}[{j}]"),
                        "not a finite angle".into(),
                    ));
                }
            }
            let stamps = f.time_s.iter().chain(f.image_times_s.values());
            if stamps.clone().any(|t| !t.is_finite()) {
                return Err(invalid(
                    format!("frames[{k}].time_s"),
                    "not a finite time".into(),
                ));
            }
            let mut image_times_s = BTreeMap::new();
            for (cam, t) in &f.image_times_s {
                let Some(ci) = cameras.iter().position(|c| &c.name == cam) else {
                    return Err(invalid(
                        format!("frames[{k}].image_times_s.{cam}"),
                        format!("camera `{cam}` is not listed under `cameras`"),
                    ));
                };
                image_times_s.insert(ci, *t);
            }
            let mut images = BTreeMap::new();
            for (cam, rel) in &f.images {
                let Some(ci) = cameras.iter().position(|c| &c.name == cam) else {
                    return Err(invalid(
                        format!("frames[{k}].images.{cam}"),
                        format!("camera `{cam}` is not listed under `cameras`"),
                    ));
                };
                let p = base.join(rel);
                if !p.is_file() {
                    return Err(invalid(
                        format!("frames[{k}].images.{cam}"),
                        format!("image {} does not exist", p.display()),
                    ));
                }
                images.insert(ci, p);
            }
            frames.push(CaptureFrame {
                joints: f.joints.clone(),
                joints_measured: f.joints_measured.clone(),
                images,
                time_s: f.time_s,
                image_times_s,
            });
        }
        Ok(frames)
    }

    /// Index of the camera called `name`.
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }

    /// The board camera `camera` sees.
    pub fn board_of(&self, camera: usize) -> &NamedBoard {
        &self.boards[self.cameras[camera].board]
    }

    /// Images per camera.
    pub fn images_per_camera(&self) -> Vec<usize> {
        let mut n = vec![0; self.cameras.len()];
        for f in &self.frames {
            for ci in f.images.keys() {
                n[*ci] += 1;
            }
        }
        n
    }

    /// Loads one image as 8-bit grey, demosaicing raw Bayer images.
    pub fn load_image(&self, camera: usize, path: &Path) -> Result<image::GrayImage, CaptureError> {
        load_gray(path, self.cameras.get(camera).and_then(|c| c.bayer))
    }
}

/// Loads an image file as 8-bit grey, decoded strictly
/// ([`decode::decode_strict`]: a truncated or damaged file is refused,
/// naming it); raw Bayer mosaics are demosaiced.
pub fn load_gray(
    path: &Path,
    bayer: Option<BayerPattern>,
) -> Result<image::GrayImage, CaptureError> {
    let image_err = |message: String| CaptureError::Image {
        path: path.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| image_err(e.to_string()))?;
    let img = decode::decode_strict(&bytes).map_err(image_err)?;
    match bayer {
        Some(pattern) => {
            if img.color().has_color() {
                return Err(CaptureError::Image {
                    path: path.to_path_buf(),
                    message: "expected a single-channel raw Bayer image, found a colour image"
                        .into(),
                });
            }
            Ok(bayer::demosaic_to_gray(&img.to_luma8(), pattern))
        }
        None => Ok(img.to_luma8()),
    }
}

impl ManifestFile {
    /// Writes the manifest atomically.
    pub fn write(&self, path: &Path) -> Result<(), CaptureError> {
        let body = serde_saphyr::to_string(self).map_err(|e| CaptureError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let text = format!(
            "# tagan capture set: image paths are relative to this file; joints in rad.\n{body}"
        );
        crate::fsutil::write_atomic(path, text.as_bytes()).map_err(|source| CaptureError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The trajectory's columns in the arm's joint order of the rig at
/// `rig`, when it loads and the trajectory names every arm joint (so the
/// joints interpolated into `joints_measured` are in the order every
/// solver reads them); else as they are (the rig solve names what is
/// missing when it matches them by name).
fn in_rig_order(t: JointTrajectory, rig: Option<&Path>) -> JointTrajectory {
    let Some(rig) = rig.and_then(|p| crate::rig::Rig::load(p).ok()) else {
        return t;
    };
    t.select(rig.arm.joint_names()).unwrap_or(t)
}

/// The manifest's `rig:` relative to its folder, or a bundled rig's name.
fn resolve_rig(base: &Path, rig: &str) -> PathBuf {
    let local = base.join(rig);
    if !local.exists() && crate::rig::bundled_rig(rig).is_some() {
        PathBuf::from(rig)
    } else {
        local
    }
}
