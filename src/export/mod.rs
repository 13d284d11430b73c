//! Results out in the formats labs use, and lenses in from them.
//!
//! [`export`] turns a calibration bundle into the files of one [`Format`]:
//! OpenCV FileStorage YAML ([`opencv`]), ROS `camera_info` YAML with the
//! stereo rectification ([`ros`], [`rectify`]), a Kalibr `camchain`
//! ([`kalibr`]), a URDF snippet with a ROS 2 static-transform launch list
//! ([`urdf`]) and JSON ([`json`]); [`write_export`] writes them into a
//! folder atomically. [`import`] reads a lens back from an OpenCV or ROS
//! file.
//!
//! # Lens model mapping
//!
//! | tagan | OpenCV | ROS `distortion_model` | Kalibr |
//! |---|---|---|---|
//! | `brown-conrady` (`k1 k2 p1 p2 k3`) | `cv::projectPoints`, 5 coefficients | `plumb_bob` | `radtan` (`k1 k2 p1 p2`: only when `k3 = 0`) |
//! | `kannala-brandt` (`k1 k2 k3 k4`) | `cv::fisheye` | `equidistant` | `equidistant` |
//!
//! tagan stores both exactly as OpenCV defines them (see [`crate::camera`]),
//! so every number is copied, never converted. A camera whose model has no
//! equivalent in a format is refused with [`ExportError::NoEquivalent`].
//!
//! # Conventions written
//!
//! OpenCV's stereo `R, T` map left-camera to right-camera coordinates:
//! `x_right = R x_left + T` (`right_from_left`, the inverse of the bundle's
//! `left_from_right`). Kalibr's `T_cn_cnm1` is `camN_from_cam(N-1)`. URDF
//! origins are `parent_from_child` with fixed-axis `rpy`
//! (`R = Rz(yaw) Ry(pitch) Rx(roll)`).
//!
//! A stereo pair is written left then right as the bundle names them, and
//! refused where the right camera does not lie along `+x` of the left
//! ([`rectify::rectify_pairs`], one check for OpenCV and ROS); never
//! swapped. A hand camera on a finger link is written rigid on the tool
//! (URDF, Kalibr), right only at the rig's hand pre-shape: each such
//! camera gets a `NOTE` comment and a line in [`Exported::notes`].

use std::path::{Path, PathBuf};

use crate::bundle::{Bundle, CameraStatus};
use crate::camera::{CameraModel, LensModel};
use crate::geometry::Iso3;
use crate::rig::Rig;

pub mod import;
pub mod json;
pub mod kalibr;
pub mod opencv;
pub mod rectify;
pub mod ros;
pub mod urdf;

pub use import::{ImportedLens, LensFormat, import_lens, read_lens_file, rig_with_lens, write_rig};

/// Errors of an export or a lens import; each names the camera, file or
/// field at fault.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The format name is none of [`Format::ALL`].
    #[error("unknown export format `{given}` (use one of: {valid})")]
    UnknownFormat {
        /// What was given.
        given: String,
        /// The valid names, comma separated.
        valid: String,
    },
    /// A camera is unsolved and `--include-unsolved` was not given.
    #[error(
        "camera `{camera}` is unsolved (the bundle holds its nominal values): refusing to export it; pass --include-unsolved to export it marked UNSOLVED, or --camera to choose the others"
    )]
    Unsolved {
        /// The camera.
        camera: String,
    },
    /// A camera's lens model has no equivalent in the format.
    #[error("camera `{camera}`: {format} has no equivalent of its lens: {why}")]
    NoEquivalent {
        /// The camera.
        camera: String,
        /// The format.
        format: Format,
        /// Which model, and what the format offers.
        why: String,
    },
    /// `--camera` names a camera the bundle does not have.
    #[error("the bundle has no camera `{camera}` (it has: {known})")]
    UnknownCamera {
        /// The name given.
        camera: String,
        /// The bundle's cameras.
        known: String,
    },
    /// A bundle value cannot be used (bad lens, pose, stereo pair).
    #[error("bundle: {field}: {message}")]
    Bundle {
        /// The field, e.g. `cameras (thumb_tip).lens`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A stereo pair's "right" camera does not lie to the right of its
    /// "left" one (below it, for a vertical pair): its files would give
    /// negative disparities. Never swapped silently, as the camera names in
    /// the files would then lie.
    #[error(
        "stereo pair {left}/{right}: the right camera `{right}` lies {distance_m:.3} m {side} `{left}` (ROS P2 {p2_name} = {p2_value:.3} > 0, negative disparities); not swapped, as the names in the files would lie: list `{right}` before `{left}` in the rig's cameras (two consecutive external cameras are a pair, the first the left one) and calibrate again"
    )]
    StereoOrder {
        /// The pair's left camera.
        left: String,
        /// The pair's right camera.
        right: String,
        /// `to the left of` or `above`.
        side: &'static str,
        /// The right camera's distance from the left along the baseline (m).
        distance_m: f64,
        /// `Tx` (horizontal pair) or `Ty` (vertical).
        p2_name: &'static str,
        /// Its value: `f' t'`, which must be negative.
        p2_value: f64,
    },
    /// The stereo rectification cannot be computed.
    #[error("stereo pair {left}/{right}: {message}")]
    Rectify {
        /// Left camera.
        left: String,
        /// Right camera.
        right: String,
        /// Why.
        message: String,
    },
    /// The output folder could not be written (nothing was).
    #[error("cannot write the export into {path}: {source} (nothing was written)")]
    Write {
        /// The output folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A lens file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A lens file is malformed or holds a lens tagan cannot take.
    #[error("{path}: {field}: {message}")]
    Import {
        /// The file.
        path: PathBuf,
        /// The key at fault (`camera_matrix`, `distortion_coefficients`, ...).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The rig refused the imported lens (or cannot be written).
    #[error("rig {path}: {message}")]
    Rig {
        /// The rig file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

macro_rules! formats {
    ($($variant:ident => $name:literal: $doc:literal,)+) => {
        /// An export format.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Format {
            $(#[doc = $doc] $variant,)+
        }

        impl Format {
            /// Every format, in the order the help lists them.
            pub const ALL: &'static [Format] = &[$(Format::$variant),+];

            /// The name users type (`--format NAME`).
            pub fn name(self) -> &'static str {
                match self {
                    $(Format::$variant => $name,)+
                }
            }
        }
    };
}

formats! {
    Opencv => "opencv": "OpenCV FileStorage YAML (`%YAML:1.0`, `!!opencv-matrix`).",
    Ros => "ros": "ROS `camera_info` YAML per camera (camera_calibration_parsers).",
    Kalibr => "kalibr": "Kalibr `camchain` YAML, one per rigid camera group.",
    Urdf => "urdf": "URDF snippet of the calibrated camera frames, and a ROS 2 launch list.",
    Json => "json": "The bundle as JSON.",
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Format {
    type Err = ExportError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .iter()
            .copied()
            .find(|f| f.name() == s)
            .ok_or_else(|| ExportError::UnknownFormat {
                given: s.to_string(),
                valid: Format::ALL
                    .iter()
                    .map(|f| f.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

impl clap::ValueEnum for Format {
    fn value_variants<'a>() -> &'a [Self] {
        Format::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

/// What to export.
#[derive(Debug, Clone, Default)]
pub struct ExportOptions {
    /// Export unsolved cameras too, marked `UNSOLVED` (refused otherwise).
    pub include_unsolved: bool,
    /// Only these cameras (all when empty).
    pub cameras: Vec<String>,
}

/// One file of an export: its name in the output folder and its text.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportFile {
    /// File name (no folders).
    pub name: String,
    /// Contents.
    pub text: String,
}

/// A bundle camera ready to export: its lens as a model and its pose.
#[derive(Debug, Clone)]
pub struct ExportCamera {
    /// Name.
    pub name: String,
    /// `tool` or `world`.
    pub parent: String,
    /// Lens and image size.
    pub model: CameraModel,
    /// `tool_from_cam` or `world_from_cam`.
    pub parent_from_cam: Iso3,
    /// Unsolved (exported only with [`ExportOptions::include_unsolved`]).
    pub unsolved: bool,
}

/// A stereo pair of exported cameras.
#[derive(Debug, Clone)]
pub struct ExportPair {
    /// Index of the left camera in the exported list.
    pub left: usize,
    /// Index of the right camera.
    pub right: usize,
    /// `right_from_left`: `x_right = R x_left + T` (OpenCV's `R, T`).
    pub right_from_left: Iso3,
}

/// What an export is made of: the chosen cameras, the stereo pairs among
/// them, the bundle and its rig.
pub struct ExportInput<'a> {
    /// The bundle.
    pub bundle: &'a Bundle,
    /// Its rig.
    pub rig: &'a Rig,
    /// The cameras, in bundle order.
    pub cameras: Vec<ExportCamera>,
    /// Stereo pairs whose two cameras are both exported.
    pub pairs: Vec<ExportPair>,
}

impl<'a> ExportInput<'a> {
    /// Chooses the cameras (every one, or `opts.cameras`), refusing an
    /// unsolved one unless `opts.include_unsolved`.
    pub fn new(
        bundle: &'a Bundle,
        rig: &'a Rig,
        opts: &ExportOptions,
    ) -> Result<Self, ExportError> {
        for name in &opts.cameras {
            if bundle.camera(name).is_none() {
                return Err(ExportError::UnknownCamera {
                    camera: name.clone(),
                    known: names_of(bundle),
                });
            }
        }
        let mut cameras = Vec::new();
        for c in &bundle.cameras {
            if !opts.cameras.is_empty() && !opts.cameras.contains(&c.name) {
                continue;
            }
            let unsolved = c.status == CameraStatus::Unsolved;
            if unsolved && !opts.include_unsolved {
                return Err(ExportError::Unsolved {
                    camera: c.name.clone(),
                });
            }
            let field = |f: &str| format!("cameras ({}).{f}", c.name);
            let model = CameraModel::from_record(&c.lens, c.resolution[0], c.resolution[1])
                .map_err(|e| bundle_err(field("lens"), e.to_string()))?;
            let parent_from_cam = c
                .parent_from_cam
                .to_iso()
                .map_err(|e| bundle_err(field("parent_from_cam"), e.to_string()))?;
            cameras.push(ExportCamera {
                name: c.name.clone(),
                parent: c.parent.clone(),
                model,
                parent_from_cam,
                unsolved,
            });
        }
        let pairs = pairs_of(bundle, &cameras)?;
        Ok(Self {
            bundle,
            rig,
            cameras,
            pairs,
        })
    }

    /// The pair camera `i` belongs to (the first), and whether it is the left.
    pub fn pair_of(&self, i: usize) -> Option<(&ExportPair, bool)> {
        self.pair_index_of(i)
            .map(|(k, left)| (&self.pairs[k], left))
    }

    /// The index in [`ExportInput::pairs`] of the pair camera `i` belongs
    /// to (the first), and whether it is the left.
    pub fn pair_index_of(&self, i: usize) -> Option<(usize, bool)> {
        self.pairs
            .iter()
            .position(|p| p.left == i || p.right == i)
            .map(|k| (k, self.pairs[k].left == i))
    }

    /// The exported hand cameras fixed to a finger link (behind a finger
    /// joint), in export order.
    pub fn finger_cameras(&self) -> Result<Vec<FingerCamera>, ExportError> {
        let rig = self.rig;
        let mut out = Vec::new();
        for c in self.cameras.iter().filter(|c| c.parent == "tool") {
            let Some(link) = rig.camera(&c.name).and_then(|k| k.link.as_deref()) else {
                continue;
            };
            let path = rig
                .robot
                .joint_path(rig.arm.base_link(), link)
                .map_err(|e| ExportError::Rig {
                    path: rig.origin.to_string().into(),
                    message: format!("camera `{}`: {e}", c.name),
                })?;
            // The movable joints past the arm's are the finger's.
            let arm = rig.arm.joint_names();
            let fingers: Vec<_> = path
                .iter()
                .filter(|j| j.kind.is_movable() && !arm.contains(&j.name))
                .collect();
            let Some(last) = fingers.last() else {
                continue;
            };
            out.push(FingerCamera {
                camera: c.name.clone(),
                finger_link: last.child.clone(),
                tool_link: rig.arm.tip_link().to_string(),
                preshape: fingers
                    .iter()
                    .map(|j| (j.name.clone(), rig.hand_preshape.get(&j.name).copied()))
                    .collect(),
            });
        }
        Ok(out)
    }
}

/// A hand camera on a finger link: the formats that fix it to the tool
/// (URDF, Kalibr) are right only at the hand pre-shape it was calibrated at.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerCamera {
    /// The camera.
    pub camera: String,
    /// The finger link it is fixed to (the child of the last finger joint).
    pub finger_link: String,
    /// The tool link it is exported rigid on.
    pub tool_link: String,
    /// The finger joints from the tool to it and their pre-shape (rad).
    pub preshape: Vec<(String, Option<f64>)>,
}

impl FingerCamera {
    /// The one-line note naming the camera, its finger link and the
    /// pre-shape the export holds at.
    pub fn note(&self) -> String {
        let joints: Vec<String> = self
            .preshape
            .iter()
            .map(|(j, v)| match v {
                Some(v) => format!("{j} = {v}"),
                None => format!("{j} = ?"),
            })
            .collect();
        format!(
            "camera `{}` is on finger link `{}` but exported rigid on `{}`: right only at the calibrated hand pre-shape ({} rad); it moves when the finger does",
            self.camera,
            self.finger_link,
            self.tool_link,
            joints.join(", ")
        )
    }
}

/// The bundle's cameras, comma separated.
fn names_of(bundle: &Bundle) -> String {
    bundle
        .cameras
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

fn bundle_err(field: String, message: String) -> ExportError {
    ExportError::Bundle { field, message }
}

/// The bundle's stereo pairs whose cameras are both exported.
fn pairs_of(bundle: &Bundle, cameras: &[ExportCamera]) -> Result<Vec<ExportPair>, ExportError> {
    let mut pairs = Vec::new();
    for (k, s) in bundle.stereo.iter().enumerate() {
        let idx = |n: &str| cameras.iter().position(|c| c.name == n);
        let (Some(left), Some(right)) = (idx(&s.left), idx(&s.right)) else {
            continue;
        };
        let left_from_right = s
            .left_from_right
            .to_iso()
            .map_err(|e| bundle_err(format!("stereo[{k}].left_from_right"), e.to_string()))?;
        pairs.push(ExportPair {
            left,
            right,
            right_from_left: left_from_right.inverse(),
        });
    }
    Ok(pairs)
}

/// The file comment line marking an unsolved camera.
pub const UNSOLVED_MARK: &str =
    "UNSOLVED: this camera could not be calibrated; these are the rig's nominal values";

/// The files of `format` for `bundle` (made for `rig`).
pub fn export(
    bundle: &Bundle,
    rig: &Rig,
    format: Format,
    opts: &ExportOptions,
) -> Result<Vec<ExportFile>, ExportError> {
    Ok(export_with_notes(bundle, rig, format, opts)?.files)
}

/// An export's files, and the notes its user must read (one line each;
/// each is also a comment in the files it concerns).
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// The files.
    pub files: Vec<ExportFile>,
    /// The notes: a finger camera exported rigid on the tool (URDF, Kalibr).
    pub notes: Vec<String>,
}

/// [`export`], with its notes.
pub fn export_with_notes(
    bundle: &Bundle,
    rig: &Rig,
    format: Format,
    opts: &ExportOptions,
) -> Result<Exported, ExportError> {
    let input = ExportInput::new(bundle, rig, opts)?;
    let files = match format {
        Format::Opencv => opencv::files(&input),
        Format::Ros => ros::files(&input),
        Format::Kalibr => kalibr::files(&input),
        Format::Urdf => urdf::files(&input),
        Format::Json => json::files(&input),
    }?;
    let notes = match format {
        Format::Kalibr | Format::Urdf => input
            .finger_cameras()?
            .iter()
            .map(FingerCamera::note)
            .collect(),
        Format::Opencv | Format::Ros | Format::Json => Vec::new(),
    };
    Ok(Exported { files, notes })
}

/// Writes the files into the folder `out` atomically (a temporary folder
/// beside it, then a rename; see [`crate::fsutil::write_dir_atomic`]):
/// either every file is there or `out` is as it was. `out` must not exist
/// or be empty, unless `replace`.
pub fn write_export(files: &[ExportFile], out: &Path, replace: bool) -> Result<(), ExportError> {
    crate::fsutil::write_dir_atomic(out, replace, |dir| {
        for f in files {
            std::fs::write(dir.join(&f.name), f.text.as_bytes())?;
        }
        Ok(())
    })
    .map_err(|source| ExportError::Write {
        path: out.to_path_buf(),
        source,
    })
}

/// The names of the lens model in the OpenCV/ROS world: `(opencv, ros)`;
/// `None` for the models neither has (double sphere, EUCM).
pub fn model_names(lens: LensModel) -> Option<(&'static str, &'static str)> {
    match lens {
        LensModel::BrownConrady => Some(("plumb_bob", "plumb_bob")),
        LensModel::OpencvRational => Some(("rational_polynomial", "rational_polynomial")),
        LensModel::KannalaBrandt => Some(("fisheye", "equidistant")),
        LensModel::DoubleSphere | LensModel::Eucm => None,
    }
}

/// Refuses, naming the camera, a lens `format` (OpenCV or ROS) cannot
/// express.
pub(crate) fn require_opencv_model(
    c: &ExportCamera,
    format: Format,
) -> Result<(&'static str, &'static str), ExportError> {
    model_names(c.model.lens).ok_or_else(|| ExportError::NoEquivalent {
        camera: c.name.clone(),
        format,
        why: format!(
            "{} has no OpenCV or ROS camera_info equivalent (export to kalibr, whose `{}` is this model, or json)",
            c.model.lens,
            if c.model.lens == LensModel::DoubleSphere { "ds" } else { "eucm" }
        ),
    })
}

/// A number in its shortest round-trip form, spelt so that YAML 1.1
/// readers (PyYAML, OpenCV) take it as a float too: always a decimal
/// point, and a signed exponent (`1.0e-5`, `1.5e+21`).
pub(crate) fn num(v: f64) -> String {
    crate::yaml::number(v)
}

/// Numbers joined by `", "`.
pub(crate) fn nums(v: &[f64]) -> String {
    v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")
}

/// A 3x3 (or 3x4) matrix row-major.
pub(crate) fn row_major<const C: usize>(m: &nalgebra::SMatrix<f64, 3, C>) -> Vec<f64> {
    (0..3)
        .flat_map(|r| (0..C).map(move |c| m[(r, c)]))
        .collect()
}

/// `K` of a camera.
pub(crate) fn k_matrix(m: &CameraModel) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(m.fx(), 0.0, m.cx(), 0.0, m.fy(), m.cy(), 0.0, 0.0, 1.0)
}

/// A header comment naming the bundle a file comes from.
pub(crate) fn provenance_comment(bundle: &Bundle) -> String {
    format!(
        "# Exported by tagan {} from a calibration of rig {} ({}, {}).",
        env!("CARGO_PKG_VERSION"),
        bundle.rig.name,
        bundle.provenance.method,
        bundle.provenance.created_utc
    )
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn numbers_are_yaml_floats_that_round_trip() {
        for (v, text) in [
            (0.0, "0.0"),
            (1.0e-5, "1.0e-5"),
            (1.5e21, "1.5e+21"),
            (-2.5e-7, "-2.5e-7"),
            (164.7798667454341, "164.7798667454341"),
        ] {
            assert_eq!(num(v), text);
            assert_eq!(num(v).parse::<f64>().unwrap(), v);
        }
    }
}
