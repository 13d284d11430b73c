//! A folder of stamped images and a joint-state file.
//!
//! Image stamps come from the file names, `<camera>_<time_s>.<png|jpg>`
//! (the camera name may itself hold `_`: the stamp is after the last one,
//! e.g. `thumb_tip_12.345.png`), or from a CSV `image,camera,time_s` (image
//! paths relative to the folder). Images are copied as they are; a camera
//! the rig gives a Bayer pattern is taken to store raw mosaics.
//!
//! Joint states: `time_s,<joint>,...` CSV
//! ([`JointTrajectory::from_csv`]) or a JSON list of
//! `{"time_s": t, "name": [...], "position": [...]}` (a JointState dump;
//! entries may carry subsets of the joints).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::frames::StagedImage;
use super::joints::{self, JointMessage};
use super::ros_msgs::Pixels;
use super::staging::Staging;
use super::{Dropped, ImportError, ImportOptions, ImportReport, Recording};
use crate::capture::trajectory::JointTrajectory;
use crate::rig::Rig;

/// Where a folder import reads from.
#[derive(Debug, Clone, PartialEq)]
pub struct FolderSource {
    /// The images.
    pub images: PathBuf,
    /// `image,camera,time_s` CSV; `None`: stamps from the file names.
    pub stamps: Option<PathBuf>,
    /// `joints.csv` or `joints.json`.
    pub joints: PathBuf,
}

/// One entry of a JSON joint-state dump.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonJointState {
    time_s: f64,
    name: Vec<String>,
    position: Vec<f64>,
}

/// One image to import: file, rig camera, stamp.
type Listed = (PathBuf, usize, f64);

/// Imports a folder of images into a new capture set at `out`;
/// `progress(images read, images)`.
pub fn import_folder(
    src: &FolderSource,
    rig: &Rig,
    out: &Path,
    opts: &ImportOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<ImportReport, ImportError> {
    let (trajectory, mut notes) = read_joints(&src.joints, rig, opts)?;
    let (listed, ignored) = match &src.stamps {
        Some(csv) => (from_stamps(csv, &src.images, rig)?, 0),
        None => from_names(&src.images, rig)?,
    };
    if ignored > 0 {
        notes.push(format!(
            "{ignored} files in {} without a .png/.jpg extension ignored",
            src.images.display()
        ));
    }
    let mut staging = Staging::new(out)?;
    let (mut images, mut dropped) = (Vec::new(), Vec::new());
    let mut bayer = vec![None; rig.cameras.len()];
    for (k, (path, c, time_s)) in listed.iter().enumerate() {
        let bytes = std::fs::read(path).map_err(|source| ImportError::Io {
            path: path.clone(),
            source,
        })?;
        let is_png = bytes.starts_with(b"\x89PNG");
        let cam = &rig.cameras[*c];
        let pixels = Pixels::Encoded {
            bytes,
            ext: if is_png { "png" } else { "jpg" },
            bayer: cam.bayer,
        };
        match staging.put(cam, pixels) {
            Ok((file, b)) => {
                super::note_bayer(&mut bayer, rig, *c, b)?;
                images.push(StagedImage {
                    camera: *c,
                    time_s: *time_s,
                    file,
                });
            }
            Err(Ok(why)) => dropped.push(Dropped {
                time_s: *time_s,
                cameras: vec![cam.name.clone()],
                reason: format!("{}: {why}", path.display()),
            }),
            Err(Err(e)) => return Err(e),
        }
        progress(k as u64 + 1, listed.len() as u64);
    }
    let rec = Recording {
        staging,
        images,
        bayer,
        images_read: listed.len(),
        dropped,
        notes,
        trajectory,
    };
    super::finish(rig, rec, opts)
}

/// The rig's arm joints from a CSV or JSON file.
fn read_joints(
    path: &Path,
    rig: &Rig,
    opts: &ImportOptions,
) -> Result<(JointTrajectory, Vec<String>), ImportError> {
    let text = std::fs::read_to_string(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let source = format!("file {}", path.display());
    let wanted = rig.arm.joint_names();
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        let entries: Vec<JsonJointState> =
            serde_json::from_str(&text).map_err(|e| ImportError::Invalid {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        if entries.is_empty() {
            return Err(ImportError::NoJointStates { origin: source });
        }
        let messages: Vec<JointMessage> = entries
            .into_iter()
            .enumerate()
            .map(|(index, e)| JointMessage {
                source: source.clone(),
                index,
                time_s: e.time_s,
                names: e.name,
                positions: e.position,
            })
            .collect();
        return joints::merge(&messages, wanted, opts.max_gap_ms * 1e-3);
    }
    let all = JointTrajectory::from_csv(&text).map_err(|message| ImportError::Joints {
        origin: source.clone(),
        message,
    })?;
    let traj = all
        .select(wanted)
        .map_err(|joint| ImportError::MissingJoint {
            joint,
            origin: source.clone(),
            available: all.names().to_vec(),
        })?;
    let extra: Vec<&str> = all
        .names()
        .iter()
        .filter(|n| !wanted.contains(n))
        .map(String::as_str)
        .collect();
    let notes = if extra.is_empty() {
        Vec::new()
    } else {
        vec![format!(
            "joints not in the rig's arm, ignored: {}",
            extra.join(", ")
        )]
    };
    Ok((traj, notes))
}

/// Images named `<camera>_<time_s>.<png|jpg>`, and how many other files
/// were ignored.
fn from_names(dir: &Path, rig: &Rig) -> Result<(Vec<Listed>, usize), ImportError> {
    let io = |source| ImportError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()
        .map_err(io)?;
    paths.sort();
    let (mut listed, mut ignored) = (Vec::new(), 0);
    for p in paths {
        let ext = p
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_lowercase);
        if !matches!(ext.as_deref(), Some("png" | "jpg" | "jpeg")) || !p.is_file() {
            ignored += 1;
            continue;
        }
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let parsed = stem.rsplit_once('_').and_then(|(cam, t)| {
            t.parse::<f64>()
                .ok()
                .filter(|t| t.is_finite())
                .map(|t| (cam, t))
        });
        let Some((cam, t)) = parsed else {
            return Err(ImportError::Invalid {
                path: p.clone(),
                message: "the name is not <camera>_<time_s>.png (or give --stamps)".into(),
            });
        };
        let c = super::rig_camera(rig, &p.display().to_string(), cam)?;
        listed.push((p, c, t));
    }
    Ok((listed, ignored))
}

/// One row of a stamps CSV.
#[derive(Debug, Deserialize)]
struct StampRow {
    image: String,
    camera: String,
    time_s: f64,
}

/// Images listed in an `image,camera,time_s` CSV.
fn from_stamps(csv_path: &Path, dir: &Path, rig: &Rig) -> Result<Vec<Listed>, ImportError> {
    let invalid = |line: u64, message: String| ImportError::Invalid {
        path: csv_path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(csv_path)
        .map_err(|e| invalid(0, e.to_string()))?;
    let mut listed = Vec::new();
    for row in reader.deserialize::<StampRow>() {
        let row = row.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            invalid(line, e.to_string())
        })?;
        let line = listed.len() as u64 + 2;
        if !row.time_s.is_finite() {
            return Err(invalid(
                line,
                format!("time_s {} is not finite", row.time_s),
            ));
        }
        let c = super::rig_camera(
            rig,
            &format!("{} line {line}", csv_path.display()),
            &row.camera,
        )?;
        listed.push((dir.join(&row.image), c, row.time_s));
    }
    Ok(listed)
}
