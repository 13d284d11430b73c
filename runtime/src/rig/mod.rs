//! A rig: the robot (URDF), its cameras with their nominal (CAD) lenses and
//! mountings, and the calibration targets used with it.
//!
//! A rig is a directory holding `rig.yaml` and the URDF it names. Hand
//! cameras are URDF links (optical convention) below the tool; external
//! cameras are given by their pose in the world in `rig.yaml`.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::board::{BoardSpec, Mount};
use crate::camera::bayer::BayerPattern;
use crate::camera::{CameraModel, LensRecord};
use crate::geometry::{Iso3, PoseRecord};
use crate::kinematics::{Chain, Robot};

mod check;
mod fingerprint;
mod scaffold;
mod write;

pub use check::{
    CheckLine, MAX_RATE_HZ, MIN_TOOL_HEIGHT_M, SANE_SIDE_PX, Severity, sees_whole_board,
};

pub use fingerprint::{CameraPrint, JointPrint, PosePrint, RigFingerprint, TargetPrint};
pub use scaffold::{
    HAND_BOARD_DIST_M, HandCameraOption, NominalCamera, ScaffoldOptions, StereoCameraOption,
    scaffold,
};

/// Errors loading a rig. Each names the file and the field at fault.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The rig file could not be read.
    #[error("cannot read rig file {path}: {source}{hint}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What to give instead (for a missing rig.yaml: the bundled rigs).
        hint: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The rig file is not valid YAML for a rig.
    #[error("rig file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// The URDF could not be loaded.
    #[error("rig {rig}: {source}")]
    Kinematics {
        /// The rig file.
        rig: PathBuf,
        /// The cause.
        source: Box<crate::kinematics::KinematicsError>,
    },
    /// `tagan rig new` was given an unusable option.
    #[error("{option}: {message}")]
    Scaffold {
        /// The option, e.g. `--camera thumb=thumb_cam`.
        option: String,
        /// What is wrong.
        message: String,
    },
    /// A field holds an unusable value.
    #[error("rig file {path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field, e.g. `cameras[3].link`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// What a camera is fixed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraKind {
    /// On the hand: rigidly fixed to the tool frame during a catch.
    Hand,
    /// Fixed in the world (the external stereo pair).
    External,
}

impl CameraKind {
    /// The frame the camera's pose is given in: `tool` or `world`.
    pub fn parent_frame(self) -> &'static str {
        match self {
            CameraKind::Hand => "tool",
            CameraKind::External => "world",
        }
    }
}

/// `rig.yaml`, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    /// Rig name.
    pub name: String,
    /// The URDF, relative to the rig directory.
    pub urdf: String,
    /// The URDF link that is the world frame (robot base).
    pub base_link: String,
    /// The URDF link of the tool frame.
    pub tool_link: String,
    /// Optional constant offset after the tool link (`tool_link_from_tool`),
    /// e.g. a flange-to-TCP offset.
    #[serde(default)]
    pub tool_offset: Option<PoseRecord>,
    /// The arm's joints from base to tool, in order (must match the URDF chain).
    pub arm_joints: Vec<String>,
    /// A comfortable arm configuration (rad), used as IK seed and posture.
    pub home_joints: Vec<f64>,
    /// Joint values (rad) of every other joint between the tool and a hand
    /// camera (the fingers, held still during a catch).
    #[serde(default)]
    pub hand_preshape: BTreeMap<String, f64>,
    /// The cameras.
    pub cameras: Vec<RigCameraFile>,
    /// Calibration targets used with this rig (for synthetic captures and as
    /// the nominal starting point of calibration).
    #[serde(default)]
    pub targets: Vec<RigTargetFile>,
    /// The region where the hand catches (world frame), for the simulator.
    #[serde(default)]
    pub catch_region: Option<CatchRegion>,
}

/// One camera in `rig.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigCameraFile {
    /// Unique camera name.
    pub name: String,
    /// URDF link of a hand camera (optical convention).
    #[serde(default)]
    pub link: Option<String>,
    /// Nominal `tool_from_cam` of a hand camera that has no URDF link.
    #[serde(default)]
    pub tool_pose: Option<PoseRecord>,
    /// World pose (`world_from_cam`) of an external camera.
    #[serde(default)]
    pub world_pose: Option<PoseRecord>,
    /// Nominal lens.
    pub lens: LensRecord,
    /// Image size `[width, height]`, pixels.
    pub resolution: [u32; 2],
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Colour filter array of a raw Bayer sensor, if any.
    #[serde(default)]
    pub bayer: Option<BayerPattern>,
}

/// A calibration target in `rig.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigTargetFile {
    /// Unique target name.
    pub name: String,
    /// The board.
    pub board: BoardSpec,
    /// Where it is fixed.
    pub mount: Mount,
    /// Nominal pose in its mount frame (`world_from_board` or `tool_from_board`).
    pub pose: PoseRecord,
    /// The cameras meant to calibrate on it (all of the matching kind if empty).
    #[serde(default)]
    pub cameras: Vec<String>,
}

/// Where the hand can catch: an axis-aligned box in the world frame.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CatchRegion {
    /// Box minimum corner, metres.
    pub min_m: [f64; 3],
    /// Box maximum corner, metres.
    pub max_m: [f64; 3],
}

/// A camera of a loaded rig, with its nominal parameters.
#[derive(Debug, Clone)]
pub struct RigCamera {
    /// Unique name.
    pub name: String,
    /// Hand or external.
    pub kind: CameraKind,
    /// Nominal lens and image size.
    pub model: CameraModel,
    /// Nominal pose in the parent frame: `tool_from_cam` for hand cameras,
    /// `world_from_cam` for external ones.
    pub parent_from_cam: Iso3,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Raw Bayer pattern, if the sensor is a colour mosaic.
    pub bayer: Option<BayerPattern>,
    /// URDF link of a hand camera.
    pub link: Option<String>,
}

/// A target of a loaded rig.
#[derive(Debug, Clone)]
pub struct RigTarget {
    /// Unique name.
    pub name: String,
    /// The board.
    pub board: BoardSpec,
    /// Where it is fixed.
    pub mount: Mount,
    /// Nominal `world_from_board` or `tool_from_board`.
    pub parent_from_board: Iso3,
    /// The cameras that calibrate on it.
    pub cameras: Vec<String>,
}

/// A loaded, validated rig.
#[derive(Debug, Clone)]
pub struct Rig {
    /// Rig name.
    pub name: String,
    /// Where it was loaded from.
    pub origin: RigOrigin,
    /// Its files as read.
    pub files: RigFiles,
    /// The robot.
    pub robot: Robot,
    /// Kinematic chain base -> tool (the arm joints, tool offset included).
    pub arm: Chain,
    /// Home configuration.
    pub home_joints: Vec<f64>,
    /// Finger joint values.
    pub hand_preshape: BTreeMap<String, f64>,
    /// Cameras, in file order.
    pub cameras: Vec<RigCamera>,
    /// Calibration targets.
    pub targets: Vec<RigTarget>,
    /// Catch region, if given.
    pub catch_region: Option<CatchRegion>,
    /// What a calibration depends on: kinematics, cameras, targets.
    pub fingerprint: RigFingerprint,
    /// SHA-256 (hex) of the fingerprint ([`RigFingerprint::hash`]): equal
    /// for two rigs whose files differ only in comments, layout, key order
    /// or number spelling.
    pub hash: String,
}

/// A rig shipped inside the binary (the `rigs/` folder of the source), so
/// that an installed `tagan` runs its main job from any directory.
#[derive(Debug, Clone, Copy)]
pub struct BundledRig {
    /// The name users give (`--rig chiba-mvhand`), = the folder under `rigs/`.
    pub name: &'static str,
    /// `rig.yaml`.
    pub rig_yaml: &'static str,
    /// The URDF's file name, as `rig.yaml` names it.
    pub urdf_file: &'static str,
    /// The URDF.
    pub urdf: &'static str,
}

/// Every bundled rig; the first is the default of the CLI and the window.
pub const BUNDLED_RIGS: &[BundledRig] = &[
    BundledRig {
        name: "chiba-mvhand",
        rig_yaml: include_str!("../../../rigs/chiba-mvhand/rig.yaml"),
        urdf_file: "chiba_mvhand.urdf",
        urdf: include_str!("../../../rigs/chiba-mvhand/chiba_mvhand.urdf"),
    },
    BundledRig {
        name: "franka-panda",
        rig_yaml: include_str!("../../../rigs/franka-panda/rig.yaml"),
        urdf_file: "panda.urdf",
        urdf: include_str!("../../../rigs/franka-panda/panda.urdf"),
    },
];

/// The name of the default rig (`chiba-mvhand`).
pub const DEFAULT_RIG: &str = BUNDLED_RIGS[0].name;

/// The bundled rig called `name`.
pub fn bundled_rig(name: &str) -> Option<&'static BundledRig> {
    BUNDLED_RIGS.iter().find(|r| r.name == name)
}

fn bundled_names() -> String {
    BUNDLED_RIGS
        .iter()
        .map(|r| r.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Where a rig was loaded from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RigOrigin {
    /// A directory on disk holding `rig.yaml` and its URDF.
    Dir(PathBuf),
    /// Built into the binary.
    Bundled(&'static str),
    /// Given as text by a host program (the C ABI's in-memory create), with
    /// the label it gave.
    Memory(String),
}

impl std::fmt::Display for RigOrigin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RigOrigin::Dir(d) => write!(f, "{}", d.display()),
            RigOrigin::Bundled(name) => write!(f, "bundled rig {name}"),
            RigOrigin::Memory(label) => write!(f, "rig given as text ({label})"),
        }
    }
}

/// The two files a rig is made of, as read (copied verbatim).
#[derive(Debug, Clone)]
pub struct RigFiles {
    /// `rig.yaml`.
    pub rig_yaml: String,
    /// The URDF's file name (relative to the rig directory).
    pub urdf_file: String,
    /// The URDF's bytes.
    pub urdf: Vec<u8>,
}

impl Rig {
    /// Every URDF joint value at arm angles `q`: the arm's joints by name,
    /// then the fingers' pre-shape (what forward kinematics over the whole
    /// robot, hand included, is evaluated at).
    pub fn joint_values<'a>(&'a self, q: &[f64]) -> Vec<(&'a str, f64)> {
        let arm = self
            .arm
            .joint_names()
            .iter()
            .map(String::as_str)
            .zip(q.iter().copied());
        let hand = self.hand_preshape.iter().map(|(k, v)| (k.as_str(), *v));
        arm.chain(hand).collect()
    }

    /// Loads a rig: `DIR/rig.yaml` (or a path to the yaml file itself) and
    /// its URDF; when no such path exists and `path` is the bare name of a
    /// bundled rig (`chiba-mvhand`), that rig.
    pub fn load(path: &Path) -> Result<Rig, RigError> {
        if !path.exists()
            && let Some(b) = path.to_str().and_then(bundled_rig)
        {
            return Self::bundled(b);
        }
        let file = if path.is_dir() {
            path.join("rig.yaml")
        } else {
            path.to_path_buf()
        };
        let dir = file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let text = std::fs::read_to_string(&file).map_err(|source| RigError::Read {
            path: file.clone(),
            hint: format!(
                " (a rig is a folder with rig.yaml, or a bundled rig: {})",
                bundled_names()
            ),
            source,
        })?;
        let spec: RigFile = crate::yaml::from_str(&text).map_err(|message| RigError::Parse {
            path: file.clone(),
            message,
        })?;
        let urdf_path = dir.join(&spec.urdf);
        let urdf_bytes = std::fs::read(&urdf_path).map_err(|source| RigError::Read {
            path: urdf_path.clone(),
            hint: String::new(),
            source,
        })?;
        let files = RigFiles {
            rig_yaml: text,
            urdf_file: spec.urdf.clone(),
            urdf: urdf_bytes,
        };
        Self::from_files(spec, files, RigOrigin::Dir(dir), file)
    }

    /// A rig built into the binary.
    pub fn bundled(b: &'static BundledRig) -> Result<Rig, RigError> {
        let file = PathBuf::from(format!("<bundled {}>/rig.yaml", b.name));
        let spec: RigFile =
            crate::yaml::from_str(b.rig_yaml).map_err(|message| RigError::Parse {
                path: file.clone(),
                message,
            })?;
        let files = RigFiles {
            rig_yaml: b.rig_yaml.to_string(),
            urdf_file: b.urdf_file.to_string(),
            urdf: b.urdf.as_bytes().to_vec(),
        };
        Self::from_files(spec, files, RigOrigin::Bundled(b.name), file)
    }

    /// A rig from the text of its `rig.yaml` and of the URDF it names (a
    /// host that ships its files inside its own package); `label` names it
    /// in errors (`<label>/rig.yaml`). The same texts make the same rig as
    /// the folder would (its hash, so a bundle of it, matches).
    pub fn from_strs(rig_yaml: &str, urdf: &str, label: &str) -> Result<Rig, RigError> {
        let file = PathBuf::from(format!("<{label}>/rig.yaml"));
        let spec: RigFile = crate::yaml::from_str(rig_yaml).map_err(|message| RigError::Parse {
            path: file.clone(),
            message,
        })?;
        let files = RigFiles {
            rig_yaml: rig_yaml.to_string(),
            urdf_file: spec.urdf.clone(),
            urdf: urdf.as_bytes().to_vec(),
        };
        Self::from_files(spec, files, RigOrigin::Memory(label.to_string()), file)
    }

    /// Parses the URDF and builds the rig.
    fn from_files(
        spec: RigFile,
        files: RigFiles,
        origin: RigOrigin,
        file: PathBuf,
    ) -> Result<Rig, RigError> {
        let urdf_name = match &origin {
            RigOrigin::Dir(d) => d.join(&files.urdf_file).display().to_string(),
            RigOrigin::Bundled(n) => format!("<bundled {n}>/{}", files.urdf_file),
            RigOrigin::Memory(n) => format!("<{n}>/{}", files.urdf_file),
        };
        let robot = Robot::from_urdf_str(&String::from_utf8_lossy(&files.urdf), &urdf_name)
            .map_err(|source| RigError::Kinematics {
                rig: file.clone(),
                source: Box::new(source),
            })?;
        Self::build(spec, robot, file, origin, files)
    }

    /// The rig file this rig was built from, as parsed (what the window's
    /// Configure tab edits).
    pub fn spec(&self) -> Result<RigFile, RigError> {
        crate::yaml::from_str(&self.files.rig_yaml).map_err(|message| RigError::Parse {
            path: self.file_path(),
            message,
        })
    }

    /// The rig an edited `spec` describes, with this rig's URDF and origin:
    /// every check of [`Rig::load`] runs, so an error names the field.
    pub fn with_spec(&self, spec: RigFile) -> Result<Rig, RigError> {
        let file = self.file_path();
        if spec.urdf != self.files.urdf_file {
            return Err(RigError::Invalid {
                path: file,
                field: "urdf".into(),
                message: format!(
                    "an edited rig keeps its URDF `{}` (`{}` given)",
                    self.files.urdf_file, spec.urdf
                ),
            });
        }
        let files = RigFiles {
            rig_yaml: spec.to_documented_yaml(),
            ..self.files.clone()
        };
        Self::from_files(spec, files, self.origin.clone(), file)
    }

    /// `rig.yaml`'s path as errors name it.
    fn file_path(&self) -> PathBuf {
        match &self.origin {
            RigOrigin::Dir(d) => d.join("rig.yaml"),
            RigOrigin::Bundled(n) => PathBuf::from(format!("<bundled {n}>/rig.yaml")),
            RigOrigin::Memory(n) => PathBuf::from(format!("<{n}>/rig.yaml")),
        }
    }

    /// Writes the rig's two files, byte for byte, into `dir` (created), so
    /// that a capture set or bundle can carry the rig it was made with.
    pub fn write_to(&self, dir: &Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        crate::fsutil::write_atomic(&dir.join("rig.yaml"), self.files.rig_yaml.as_bytes())?;
        crate::fsutil::write_atomic(&dir.join(&self.files.urdf_file), &self.files.urdf)
    }

    /// Validates a parsed rig file section by section and builds the rig;
    /// every error names `file` and the field at fault.
    fn build(
        spec: RigFile,
        robot: Robot,
        file: PathBuf,
        origin: RigOrigin,
        files: RigFiles,
    ) -> Result<Rig, RigError> {
        let at = FieldErrors(&file);
        check_rig_name(&spec.name).map_err(|m| at.invalid("name".into(), m))?;
        let tool_offset = match &spec.tool_offset {
            Some(p) => p
                .to_iso()
                .map_err(|e| at.invalid("tool_offset".into(), e.to_string()))?,
            None => Iso3::identity(),
        };
        let arm = build_arm(&spec, &robot, tool_offset, at)?;
        check_preshape(&spec, &robot, at)?;
        let cameras = build_cameras(&spec, &robot, &arm, at)?;
        let targets = build_targets(&spec, &cameras, at)?;
        check_catch_region(&spec, at)?;
        let fingerprint = RigFingerprint::of(&spec, &robot, &tool_offset).map_err(|e| at.kin(e))?;
        let hash = fingerprint.hash();
        Ok(Rig {
            name: spec.name,
            origin,
            files,
            robot,
            arm,
            home_joints: spec.home_joints,
            hand_preshape: spec.hand_preshape,
            cameras,
            targets,
            catch_region: spec.catch_region,
            fingerprint,
            hash,
        })
    }

    /// The camera called `name`.
    pub fn camera(&self, name: &str) -> Option<&RigCamera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The target called `name`.
    pub fn target(&self, name: &str) -> Option<&RigTarget> {
        self.targets.iter().find(|t| t.name == name)
    }

    /// Cameras of one kind.
    pub fn cameras_of(&self, kind: CameraKind) -> impl Iterator<Item = &RigCamera> {
        self.cameras.iter().filter(move |c| c.kind == kind)
    }

    /// Indices (in [`Rig::cameras`]) of the cameras of one kind.
    pub fn camera_indices(&self, kind: CameraKind) -> Vec<usize> {
        (0..self.cameras.len())
            .filter(|&i| self.cameras[i].kind == kind)
            .collect()
    }
}

/// The rig file named by the errors of [`Rig::build`]'s stages.
#[derive(Clone, Copy)]
struct FieldErrors<'a>(&'a Path);

impl FieldErrors<'_> {
    /// `field` holds an unusable value.
    fn invalid(self, field: String, message: String) -> RigError {
        RigError::Invalid {
            path: self.0.to_path_buf(),
            field,
            message,
        }
    }

    /// The URDF has no such chain.
    fn kin(self, source: crate::kinematics::KinematicsError) -> RigError {
        RigError::Kinematics {
            rig: self.0.to_path_buf(),
            source: Box::new(source),
        }
    }
}

/// The arm: the chain base -> tool (with the tool offset), whose joints
/// must be the rig's `arm_joints`, and valid home joints.
fn build_arm(
    spec: &RigFile,
    robot: &Robot,
    tool_offset: Iso3,
    at: FieldErrors<'_>,
) -> Result<Chain, RigError> {
    let arm = robot
        .chain(&spec.base_link, &spec.tool_link)
        .map_err(|e| at.kin(e))?
        .with_tip_offset(tool_offset);
    if arm.dof() == 0 {
        return Err(at.invalid(
            "tool_link".into(),
            format!(
                "the chain {} -> {} has no movable joint: a rig with no arm joint is not usable",
                spec.base_link, spec.tool_link
            ),
        ));
    }
    if arm.joint_names() != spec.arm_joints.as_slice() {
        return Err(at.invalid(
            "arm_joints".into(),
            format!(
                "the URDF chain {} -> {} has joints {:?}, the rig lists {:?}",
                spec.base_link,
                spec.tool_link,
                arm.joint_names(),
                spec.arm_joints
            ),
        ));
    }
    arm.check_joints(&spec.home_joints)
        .map_err(|e| at.invalid("home_joints".into(), e.to_string()))?;
    Ok(arm)
}

/// Every pre-shape joint exists in the URDF and has a finite angle within
/// its URDF limits.
fn check_preshape(spec: &RigFile, robot: &Robot, at: FieldErrors<'_>) -> Result<(), RigError> {
    for (joint, value) in &spec.hand_preshape {
        let field = format!("hand_preshape.{joint}");
        let Some(info) = robot.joint(joint) else {
            return Err(at.invalid(field, format!("no joint `{joint}` in the URDF")));
        };
        if !value.is_finite() {
            return Err(at.invalid(field, "not a finite angle".into()));
        }
        if *value < info.lower || *value > info.upper {
            return Err(at.invalid(
                field,
                format!(
                    "{value} is outside the URDF's limits [{}, {}] of joint `{joint}`",
                    info.lower, info.upper
                ),
            ));
        }
    }
    Ok(())
}

/// The longest rig name, in bytes (it names a folder: file systems allow
/// 255 bytes, less the temporary folder's prefix and suffix).
pub const MAX_RIG_NAME_BYTES: usize = 128;

/// A rig name is one plain file-name component: `tagan rig new` names a
/// folder after it and bundles carry it. Not empty, not `.` or `..`, no
/// path separator, no control character, at most [`MAX_RIG_NAME_BYTES`].
pub fn check_rig_name(name: &str) -> Result<(), String> {
    let why = if name.is_empty() {
        "is empty"
    } else if name == "." || name == ".." {
        "is a folder reference, not a name"
    } else if name.contains(['/', '\\']) {
        "holds a path separator (`/` or `\\`)"
    } else if name.chars().any(char::is_control) {
        "holds a control character"
    } else if name.len() > MAX_RIG_NAME_BYTES {
        "is too long"
    } else {
        return Ok(());
    };
    Err(format!(
        "{name:?} {why}: a rig name is one plain file name of at most {MAX_RIG_NAME_BYTES} bytes"
    ))
}

/// A camera name names files, HTML anchors, topics and URDF links: letters,
/// digits, `_`, `-` and `.`, not starting with `.`.
fn check_camera_name(name: &str) -> Result<(), String> {
    let ok = |c: char| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.');
    if name.is_empty() || name.starts_with('.') || !name.chars().all(ok) {
        return Err(format!(
            "`{name}` is not a camera name: use letters, digits, `_`, `-` and `.` (not first)"
        ));
    }
    Ok(())
}

/// The cameras, in file order: unique names, valid lenses and rates, and
/// exactly one mounting each.
fn build_cameras(
    spec: &RigFile,
    robot: &Robot,
    arm: &Chain,
    at: FieldErrors<'_>,
) -> Result<Vec<RigCamera>, RigError> {
    let world_from_tool_home = arm.forward(&spec.home_joints);
    let mut cameras = Vec::with_capacity(spec.cameras.len());
    for (i, c) in spec.cameras.iter().enumerate() {
        let field = |f: &str| format!("cameras[{i}] ({}).{f}", c.name);
        if cameras.iter().any(|k: &RigCamera| k.name == c.name) {
            return Err(at.invalid(field("name"), "duplicate camera name".into()));
        }
        check_camera_name(&c.name).map_err(|m| at.invalid(field("name"), m))?;
        let [w, h] = c.resolution;
        let model = CameraModel::from_record(&c.lens, w, h)
            .map_err(|e| at.invalid(field("lens"), e.to_string()))?;
        if !(c.rate_hz.is_finite() && c.rate_hz > 0.0) {
            return Err(at.invalid(field("rate_hz"), "must be positive".into()));
        }
        let (kind, parent_from_cam) =
            camera_mount(spec, robot, c, &world_from_tool_home, &field, at)?;
        cameras.push(RigCamera {
            name: c.name.clone(),
            kind,
            model,
            parent_from_cam,
            rate_hz: c.rate_hz,
            bayer: c.bayer,
            link: c.link.clone(),
        });
    }
    Ok(cameras)
}

/// A camera's kind and nominal `parent_from_cam`, from exactly one of its
/// `tool_pose`, URDF `link` (at the home joints and the pre-shape) or
/// `world_pose`.
fn camera_mount(
    spec: &RigFile,
    robot: &Robot,
    c: &RigCameraFile,
    world_from_tool_home: &Iso3,
    field: &dyn Fn(&str) -> String,
    at: FieldErrors<'_>,
) -> Result<(CameraKind, Iso3), RigError> {
    Ok(match (&c.link, &c.tool_pose, &c.world_pose) {
        (None, Some(pose), None) => (
            CameraKind::Hand,
            pose.to_iso()
                .map_err(|e| at.invalid(field("tool_pose"), e.to_string()))?,
        ),
        (Some(link), None, None) => {
            if !robot.has_link(link) {
                return Err(at.invalid(
                    field("link"),
                    format!("no link `{link}` in the URDF {}", spec.urdf),
                ));
            }
            let chain = robot.chain(&spec.base_link, link).map_err(|e| at.kin(e))?;
            let q = chain_values(
                &chain,
                &spec.arm_joints,
                &spec.home_joints,
                &spec.hand_preshape,
            )
            .map_err(|m| at.invalid(field("link"), m))?;
            let world_from_cam = chain.forward(&q);
            (
                CameraKind::Hand,
                world_from_tool_home.inverse() * world_from_cam,
            )
        }
        (None, None, Some(pose)) => (
            CameraKind::External,
            pose.to_iso()
                .map_err(|e| at.invalid(field("world_pose"), e.to_string()))?,
        ),
        _ => {
            return Err(at.invalid(
                field("link"),
                "give exactly one of `link` or `tool_pose` (hand camera) or `world_pose` (external camera)"
                    .into(),
            ));
        }
    })
}

/// The targets: valid boards and poses, known cameras (all cameras of the
/// kind that sees the mount when none are listed).
fn build_targets(
    spec: &RigFile,
    cameras: &[RigCamera],
    at: FieldErrors<'_>,
) -> Result<Vec<RigTarget>, RigError> {
    let mut targets = Vec::with_capacity(spec.targets.len());
    for (i, t) in spec.targets.iter().enumerate() {
        let field = |f: &str| format!("targets[{i}] ({}).{f}", t.name);
        t.board
            .validate()
            .map_err(|e| at.invalid(field("board"), e.to_string()))?;
        let pose = t
            .pose
            .to_iso()
            .map_err(|e| at.invalid(field("pose"), e.to_string()))?;
        for c in &t.cameras {
            if !cameras.iter().any(|k| &k.name == c) {
                return Err(at.invalid(field("cameras"), format!("unknown camera `{c}`")));
            }
        }
        let wanted = match t.mount {
            Mount::World => CameraKind::Hand,
            Mount::Tool => CameraKind::External,
        };
        let cams = if t.cameras.is_empty() {
            cameras
                .iter()
                .filter(|k| k.kind == wanted)
                .map(|k| k.name.clone())
                .collect()
        } else {
            t.cameras.clone()
        };
        targets.push(RigTarget {
            name: t.name.clone(),
            board: t.board.clone(),
            mount: t.mount,
            parent_from_board: pose,
            cameras: cams,
        });
    }
    Ok(targets)
}

/// The catch region, if given, is a finite non-empty box.
fn check_catch_region(spec: &RigFile, at: FieldErrors<'_>) -> Result<(), RigError> {
    if let Some(region) = &spec.catch_region
        && (0..3).any(|k| {
            !(region.min_m[k].is_finite()
                && region.max_m[k].is_finite()
                && region.min_m[k] < region.max_m[k])
        })
    {
        return Err(at.invalid(
            "catch_region".into(),
            "min_m must be below max_m on every axis".into(),
        ));
    }
    Ok(())
}

/// Joint values for a chain from the arm configuration and the pre-shape
/// (the arm's joints indexed by name once: a long arm stays linear).
fn chain_values(
    chain: &Chain,
    arm_joints: &[String],
    arm_q: &[f64],
    preshape: &BTreeMap<String, f64>,
) -> Result<Vec<f64>, String> {
    let arm: HashMap<&str, f64> = arm_joints
        .iter()
        .map(String::as_str)
        .zip(arm_q.iter().copied())
        .collect();
    chain
        .joint_names()
        .iter()
        .map(|j| {
            if let Some(v) = arm.get(j.as_str()).or_else(|| preshape.get(j)) {
                Ok(*v)
            } else {
                Err(format!(
                    "joint `{j}` on the way to this camera is neither an arm joint nor in hand_preshape"
                ))
            }
        })
        .collect()
}
