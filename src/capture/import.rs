//! Capture sets from recordings: a ROS 2 bag (MCAP) of image and joint-state
//! topics ([`import_mcap`]), or a folder of stamped images with a joint-state
//! file ([`import_folder`]).
//!
//! Either way the output folder gets `captures.yaml`, `joints.csv` (the
//! rig's arm joints, by name, with their stamps) and `images/<camera>/`.
//! Images of different cameras whose stamps lie within the sync tolerance
//! form one frame ([`frames`]); an image is dropped (one line of the report
//! each, with its reason) when its stamp is outside the joint recording, in
//! a gap of it, or while the arm moves faster than `max_speed_rad_s`, or
//! when it does not decode, strictly and whole ([`crate::capture::decode`]:
//! a truncated JPEG is not padded into a picture). The folder is built as a
//! hidden sibling and renamed into place at the end, so an error (or an
//! interrupt) leaves nothing at `out`.

pub mod cdr;
pub mod folder;
pub mod frames;
pub mod joints;
pub mod mcap;
pub mod ros_msgs;
pub mod staging;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use self::frames::{Frame, StagedImage};
use self::staging::Staging;
use crate::capture::bayer::BayerPattern;
use crate::capture::trajectory::JointTrajectory;
use crate::capture::{CameraEntry, CaptureSet, FrameFile, ManifestFile, NamedBoard};
use crate::rig::{Rig, RigOrigin};

pub use self::folder::{FolderSource, import_folder};
pub use self::mcap::import_mcap;

/// Errors of an import; each names the topic, file, field or message at
/// fault. Nothing is written to the output folder when one is returned.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The bag is not a readable MCAP file.
    #[error("bag {path}: {message}")]
    Bag {
        /// The bag.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
    /// A topic of the map is not in the bag.
    #[error("topic `{topic}` is not in the bag (its topics: {available})")]
    MissingTopic {
        /// The topic.
        topic: String,
        /// The bag's topics with their types.
        available: String,
    },
    /// A topic has the wrong message type or encoding.
    #[error("topic `{topic}`: {found}, expected {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// What it has.
        found: String,
        /// What the map asks of it.
        expected: String,
    },
    /// The map names a camera the rig does not have.
    #[error("{origin}: camera `{camera}` is not in the rig (its cameras: {available})")]
    UnknownCamera {
        /// The topic or file naming it.
        origin: String,
        /// The name.
        camera: String,
        /// The rig's cameras.
        available: String,
    },
    /// A message could not be decoded.
    #[error("{origin} message {index}: {field}: {message}")]
    Message {
        /// Topic or file.
        origin: String,
        /// Message index on that topic (or entry in the file).
        index: usize,
        /// The field at fault.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An image encoding tagan does not read.
    #[error("topic `{topic}` message {index}: {message}")]
    Encoding {
        /// The topic.
        topic: String,
        /// Message index on it.
        index: usize,
        /// The encoding and what is read.
        message: String,
    },
    /// An image is not of the rig camera's size.
    #[error(
        "camera `{camera}`: an image of {}x{} px, the rig's camera has {}x{} (is the topic map right?)",
        got.0, got.1, expected.0, expected.1
    )]
    ImageSize {
        /// The camera.
        camera: String,
        /// Image width and height.
        got: (u32, u32),
        /// The rig camera's.
        expected: (u32, u32),
    },
    /// A camera's images disagree about being raw Bayer mosaics.
    #[error("camera `{camera}`: its images mix Bayer patterns or raw and grey images")]
    MixedBayer {
        /// The camera.
        camera: String,
    },
    /// No joint-state messages.
    #[error("no joint states in {origin}")]
    NoJointStates {
        /// Where they were looked for.
        origin: String,
    },
    /// A rig joint no joint-state message names.
    #[error("joint `{joint}` of the rig is in no joint state of {origin} (their joints: {})", available.join(", "))]
    MissingJoint {
        /// The rig's joint.
        joint: String,
        /// The joint-state source.
        origin: String,
        /// The joint names found.
        available: Vec<String>,
    },
    /// A joint's stamps do not go forward.
    #[error(
        "{origin} message {index}: joint `{joint}` stamped {time_s} s, not after the previous one at {previous_s} s (time stamps going backwards)"
    )]
    JointsBackwards {
        /// Topic or file.
        origin: String,
        /// Message index.
        index: usize,
        /// The joint.
        joint: String,
        /// Its stamp.
        time_s: f64,
        /// The previous stamp.
        previous_s: f64,
    },
    /// The joint states do not make a trajectory.
    #[error("joint states of {origin}: {message}")]
    Joints {
        /// Topic or file.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// A topic-map or stamps file is invalid.
    #[error("{path}: {message}")]
    Invalid {
        /// The file (or `--topic` for the command line).
        path: PathBuf,
        /// What is wrong, with line or field.
        message: String,
    },
    /// No image at all to import.
    #[error("no images: {why}")]
    NoImages {
        /// Why.
        why: String,
    },
    /// Every frame was dropped.
    #[error("every one of the {dropped} frames was dropped (first: {first})")]
    NothingUsable {
        /// Frames dropped.
        dropped: usize,
        /// The first one's reason.
        first: String,
    },
    /// The output folder exists and is not empty.
    #[error("{path} exists and is not empty: give a new folder")]
    OutExists {
        /// The folder.
        path: PathBuf,
    },
    /// A rig camera no target lists.
    #[error("camera `{camera}` is listed by no target of the rig: it has no board")]
    NoBoard {
        /// The camera.
        camera: String,
    },
    /// The capture set written does not load back.
    #[error("the capture set written does not load: {0}")]
    Manifest(#[from] crate::capture::CaptureError),
}

/// Which topics hold what: image topics by camera, and the joint states.
///
/// ```yaml
/// joints: /joint_states          # or a list: [/arm/joint_states, /gripper/joint_states]
/// cameras:
///   /hand/thumb/image_raw: thumb_tip
///   /stereo/left/image_raw: stereo_left
/// ```
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicMap {
    /// Joint-state topics.
    #[serde(deserialize_with = "one_or_many")]
    pub joints: Vec<String>,
    /// Image topic -> rig camera name.
    pub cameras: BTreeMap<String, String>,
}

fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<String>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(String),
        Many(Vec<String>),
    }
    Ok(match OneOrMany::deserialize(d)? {
        OneOrMany::One(s) => vec![s],
        OneOrMany::Many(v) => v,
    })
}

impl TopicMap {
    /// Reads the YAML form.
    pub fn read(path: &Path) -> Result<Self, ImportError> {
        let text = std::fs::read_to_string(path).map_err(|source| ImportError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        crate::yaml::from_str(&text).map_err(|message| ImportError::Invalid {
            path: path.to_path_buf(),
            message,
        })
    }
}

/// Options of an import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// Longest gap between joint samples an image's joints are
    /// interpolated across, ms.
    pub max_gap_ms: f64,
    /// Images taken while the arm's joint speed norm exceeds this are
    /// dropped, rad/s (infinite: keep moving frames).
    pub max_speed_rad_s: f64,
    /// Keep every n-th usable frame.
    pub every: usize,
    /// Keep no frame closer than this to the previous one kept, s.
    pub min_interval_s: f64,
    /// Images within this of each other form a frame, ms (default: half
    /// the shortest image period recorded).
    pub sync_ms: Option<f64>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            max_gap_ms: crate::capture::DEFAULT_MAX_GAP_MS,
            max_speed_rad_s: 0.05,
            every: 1,
            min_interval_s: 0.0,
            sync_ms: None,
        }
    }
}

/// A frame (or some of its images) left out, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Dropped {
    /// Its stamp, s.
    pub time_s: f64,
    /// The cameras whose images were dropped.
    pub cameras: Vec<String>,
    /// Why.
    pub reason: String,
}

/// What an import did.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportReport {
    /// The manifest written.
    pub manifest: PathBuf,
    /// Image messages or files read.
    pub images_read: usize,
    /// Joint samples in `joints.csv`.
    pub joint_samples: usize,
    /// Frames imported.
    pub frames: usize,
    /// Images imported.
    pub images: usize,
    /// Images per camera imported, rig order (cameras with none left out).
    pub images_per_camera: Vec<(String, usize)>,
    /// Frames or images dropped, one entry each.
    pub dropped: Vec<Dropped>,
    /// Usable frames left out by `every` / `min_interval_s`.
    pub thinned: usize,
    /// What else to know (stamps from the bag's log time, ignored joints).
    pub notes: Vec<String>,
    /// The frames' sync tolerance used, s.
    pub sync_s: f64,
}

/// Everything read from a recording, images already staged.
pub(crate) struct Recording {
    pub staging: Staging,
    pub images: Vec<StagedImage>,
    pub bayer: Vec<Option<Option<BayerPattern>>>,
    pub images_read: usize,
    pub dropped: Vec<Dropped>,
    pub notes: Vec<String>,
    pub trajectory: JointTrajectory,
}

/// Records the Bayer pattern of one more image of camera `c`, refusing a
/// camera whose images disagree.
pub(crate) fn note_bayer(
    seen: &mut [Option<Option<BayerPattern>>],
    rig: &Rig,
    c: usize,
    bayer: Option<BayerPattern>,
) -> Result<(), ImportError> {
    match seen[c] {
        None => seen[c] = Some(bayer),
        Some(b) if b == bayer => {}
        Some(_) => {
            return Err(ImportError::MixedBayer {
                camera: rig.cameras[c].name.clone(),
            });
        }
    }
    Ok(())
}

/// Frames from the staged images, the manifest and `joints.csv` written,
/// checked to load, and the folder moved into place.
pub(crate) fn finish(
    rig: &Rig,
    rec: Recording,
    opts: &ImportOptions,
) -> Result<ImportReport, ImportError> {
    let Recording {
        staging,
        images,
        bayer,
        images_read,
        mut dropped,
        mut notes,
        trajectory,
    } = rec;
    if images.is_empty() {
        return Err(ImportError::NoImages {
            why: match dropped.first() {
                Some(d) => format!(
                    "none of the {} images decodes (first: {})",
                    dropped.len(),
                    d.reason
                ),
                None => "the recording has no image on the mapped topics".into(),
            },
        });
    }
    let rates: Vec<f64> = rig.cameras.iter().map(|c| c.rate_hz).collect();
    let sync_s = frames::sync_tolerance_s(&images, &rates, opts);
    let names: Vec<String> = rig.cameras.iter().map(|c| c.name.clone()).collect();
    let grouped = frames::group(images, sync_s);
    let n_grouped = grouped.len();
    let (mut kept, mut removed) = frames::check(grouped, &trajectory, &names, opts, &mut dropped);
    if kept.is_empty() {
        return Err(ImportError::NothingUsable {
            dropped: n_grouped,
            first: dropped
                .first()
                .map(|d| d.reason.clone())
                .unwrap_or_default(),
        });
    }
    let (thinned, more) = frames::thin(&mut kept, opts);
    removed.extend(more);
    for f in &removed {
        staging.remove(f)?;
    }
    let manifest = manifest(rig, &kept, &bayer, opts, &staging)?;
    let csv = staging.dir.join("joints.csv");
    crate::fsutil::write_atomic(&csv, trajectory.to_csv().as_bytes())
        .map_err(|source| ImportError::Io { path: csv, source })?;
    let path = staging.dir.join("captures.yaml");
    manifest.write(&path)?;
    CaptureSet::load(&path)?;
    for p in &staging.stale {
        notes.push(format!(
            "removed {}: the staging folder of an import that was killed (its process is gone)",
            p.display()
        ));
    }
    let out = staging.commit()?;
    if rig_copy(rig) {
        notes.push("the rig is copied into the set's `rig/` folder".into());
    }
    let images_per_camera = rig
        .cameras
        .iter()
        .enumerate()
        .map(|(c, cam)| {
            (
                cam.name.clone(),
                kept.iter().filter(|f| f.images.contains_key(&c)).count(),
            )
        })
        .filter(|(_, n)| *n > 0)
        .collect();
    Ok(ImportReport {
        manifest: out.join("captures.yaml"),
        images_read,
        joint_samples: trajectory.times_s().len(),
        frames: kept.len(),
        images: kept.iter().map(|f| f.images.len()).sum(),
        images_per_camera,
        dropped,
        thinned,
        notes,
        sync_s,
    })
}

/// Whether the set carries a copy of its rig (a rig from a folder) rather
/// than a bundled rig's name.
fn rig_copy(rig: &Rig) -> bool {
    matches!(rig.origin, RigOrigin::Dir(_))
}

/// The manifest of the kept frames: the rig's targets as boards, each
/// camera with the board of the target that lists it.
fn manifest(
    rig: &Rig,
    kept: &[Frame],
    bayer: &[Option<Option<BayerPattern>>],
    opts: &ImportOptions,
    staging: &Staging,
) -> Result<ManifestFile, ImportError> {
    let used: Vec<usize> = (0..rig.cameras.len())
        .filter(|c| kept.iter().any(|f| f.images.contains_key(c)))
        .collect();
    let mut cameras = Vec::new();
    for &c in &used {
        let name = &rig.cameras[c].name;
        let target = rig
            .targets
            .iter()
            .find(|t| t.cameras.contains(name))
            .ok_or_else(|| ImportError::NoBoard {
                camera: name.clone(),
            })?;
        cameras.push(CameraEntry::Detailed {
            name: name.clone(),
            board: Some(target.name.clone()),
            bayer: bayer[c].flatten(),
        });
    }
    let boards = NamedBoard::of_rig(rig);
    let rig_ref = match &rig.origin {
        RigOrigin::Bundled(name) => name.to_string(),
        RigOrigin::Dir(_) | RigOrigin::Memory(_) => {
            let dir = staging.dir.join("rig");
            rig.write_to(&dir)
                .map_err(|source| ImportError::Io { path: dir, source })?;
            "rig".into()
        }
    };
    Ok(ManifestFile {
        board: None,
        boards: Some(boards),
        rig: Some(rig_ref),
        cameras,
        frames: kept.iter().map(|f| frame_file(rig, f)).collect(),
        joint_trajectory: Some("joints.csv".into()),
        joint_max_gap_ms: Some(opts.max_gap_ms),
    })
}

fn frame_file(rig: &Rig, f: &Frame) -> FrameFile {
    let name = |c: &usize| rig.cameras[*c].name.clone();
    FrameFile {
        images: f
            .images
            .iter()
            .map(|(c, i)| (name(c), i.file.clone()))
            .collect(),
        time_s: Some(f.time_s),
        image_times_s: f
            .images
            .iter()
            .filter(|(_, i)| i.time_s != f.time_s)
            .map(|(c, i)| (name(c), i.time_s))
            .collect(),
        ..FrameFile::default()
    }
}

/// The rig camera called `name`, or the error naming `source`.
pub(crate) fn rig_camera(rig: &Rig, source: &str, name: &str) -> Result<usize, ImportError> {
    rig.cameras
        .iter()
        .position(|c| c.name == name)
        .ok_or_else(|| ImportError::UnknownCamera {
            origin: source.into(),
            camera: name.into(),
            available: rig
                .cameras
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })
}
