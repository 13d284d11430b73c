//! The calibration bundle: the versioned YAML product that the catch
//! controller loads to build its per-camera V matrices.
//!
//! Loading validates everything the controller relies on against the rig:
//! the schema version, the rig hash, the camera set, finite numbers and unit
//! quaternions. Writing is atomic.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::board::Mount;
use crate::camera::{CameraModel, LensModel, LensRecord};
use crate::geometry::{Iso3, PoseRecord};
use crate::rig::{CameraKind, Rig};

pub mod uncertainty;

pub use uncertainty::{Covariance, POSE_PARAMS, PoseStd, Uncertainty, UncertaintyFrame};

/// The schema version this build writes. Version 1 (pose sigmas in the
/// solver's frame under `std`) still loads: see [`Bundle::from_yaml`].
pub const SCHEMA_VERSION: u32 = 2;

/// Errors loading, validating or writing a bundle; each names the file and
/// the field at fault.
#[derive(Debug, thiserror::Error)]
pub enum BundleError {
    /// The file could not be read or written.
    #[error("bundle {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not valid YAML for a bundle.
    #[error("bundle {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A field holds an unusable value.
    #[error("bundle {path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field at fault, e.g. `cameras[2] (thumb_tip).lens.fx`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// The rig a bundle was made for.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BundleRig {
    /// Rig name.
    pub name: String,
    /// SHA-256 of the rig's fingerprint ([`crate::rig::RigFingerprint::hash`]).
    pub hash_sha256: String,
    /// The rig's fingerprint, so that a bundle refused for its rig says what
    /// changed (absent in bundles written before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<crate::rig::RigFingerprint>,
}

/// When and how the bundle was made.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// UTC timestamp.
    pub created_utc: String,
    /// Program and version, e.g. `tagan 0.1.0`.
    pub tool: String,
    /// How: `synthetic-truth`, `calibrate`, ...
    pub method: String,
    /// Capture set it was solved from, if any.
    #[serde(default)]
    pub capture_set: Option<String>,
    /// Solver used, if any.
    #[serde(default)]
    pub solver: Option<String>,
    /// Solver iterations.
    #[serde(default)]
    pub iterations: Option<u32>,
    /// Final cost (sum of squared, robustified residuals, px^2).
    #[serde(default)]
    pub final_cost: Option<f64>,
    /// Free-form notes (e.g. the seed of a synthetic instance).
    #[serde(default)]
    pub notes: Option<String>,
}

/// Reprojection residual statistics of one camera, pixels (built from the
/// residual norms by [`ResidualStats::from_norms`], defined in
/// [`crate::calibrate::diagnostics`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ResidualStats {
    /// Root mean square of the residual norms.
    pub rms_px: f64,
    /// 95th percentile of the residual norms.
    pub p95_px: f64,
    /// Largest residual norm.
    pub max_px: f64,
    /// Corners used.
    pub points: usize,
    /// Views used.
    pub views: usize,
}

/// Percentile `q` (0..1) of a sorted slice (nearest rank).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

impl ResidualStats {
    /// The statistics of residual norms (px, any order) seen in `views`
    /// views: RMS, 95th [`percentile`] and maximum; all 0 without norms.
    pub fn from_norms(norms: &[f64], views: usize) -> ResidualStats {
        let mut sorted = norms.to_vec();
        sorted.sort_by(f64::total_cmp);
        ResidualStats {
            rms_px: (sorted.iter().map(|n| n * n).sum::<f64>() / sorted.len().max(1) as f64).sqrt(),
            p95_px: percentile(&sorted, 0.95),
            max_px: sorted.last().copied().unwrap_or(0.0),
            points: sorted.len(),
            views,
        }
    }
}

/// Whether a camera's parameters were solved.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(rename_all = "lowercase")]
pub enum CameraStatus {
    /// Solved (or ground truth).
    #[default]
    Ok,
    /// Could not be solved; the values are the rig's nominal ones.
    Unsolved,
}

impl std::fmt::Display for CameraStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CameraStatus::Ok => "ok",
            CameraStatus::Unsolved => "unsolved",
        })
    }
}

/// Why a calibration result is not fit for use.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "problem", rename_all = "snake_case")]
pub enum Shortfall {
    /// The camera could not be solved; the bundle holds its nominal values.
    Unsolved {
        /// Camera.
        camera: String,
        /// Why (the solver's note).
        reason: String,
    },
    /// The camera's reprojection RMS is above the user's limit.
    OverRms {
        /// Camera.
        camera: String,
        /// Its RMS, px.
        rms_px: f64,
        /// The limit (`--max-rms`), px.
        max_rms_px: f64,
    },
}

impl std::fmt::Display for Shortfall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Shortfall::Unsolved { camera, reason } => {
                write!(f, "{camera}: unsolved (nominal values kept): {reason}")
            }
            Shortfall::OverRms {
                camera,
                rms_px,
                max_rms_px,
            } => write!(
                f,
                "{camera}: RMS {rms_px:.3} px above --max-rms {max_rms_px} px"
            ),
        }
    }
}

/// Whether a result is usable: the list of its shortfalls (empty: usable).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Verdict {
    /// Every shortfall, in camera order.
    pub shortfalls: Vec<Shortfall>,
}

impl Verdict {
    /// Judges cameras given as `(name, status, notes, rms_px)` against an
    /// optional RMS limit.
    pub fn judge<'a>(
        cameras: impl IntoIterator<Item = (&'a str, &'a CameraStatus, &'a [String], Option<f64>)>,
        max_rms_px: Option<f64>,
    ) -> Verdict {
        let mut shortfalls = Vec::new();
        for (camera, status, notes, rms) in cameras {
            if *status == CameraStatus::Unsolved {
                shortfalls.push(Shortfall::Unsolved {
                    camera: camera.to_string(),
                    reason: notes
                        .first()
                        .cloned()
                        .unwrap_or_else(|| "no reason given".into()),
                });
            } else if let (Some(limit), Some(rms)) = (max_rms_px, rms)
                // Not at or below the limit: a NaN counts as over.
                && (rms.is_nan() || rms > limit)
            {
                shortfalls.push(Shortfall::OverRms {
                    camera: camera.to_string(),
                    rms_px: rms,
                    max_rms_px: limit,
                });
            }
        }
        Verdict { shortfalls }
    }

    /// No shortfall.
    pub fn is_usable(&self) -> bool {
        self.shortfalls.is_empty()
    }
}

/// One camera's calibration.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BundleCamera {
    /// Camera name (as in the rig).
    pub name: String,
    /// Parent frame: `tool` for hand cameras, `world` for external ones.
    pub parent: String,
    /// Image size `[width, height]`.
    pub resolution: [u32; 2],
    /// Lens model, intrinsics and distortion.
    pub lens: LensRecord,
    /// `T_parent_cam`: `tool_from_cam` or `world_from_cam`.
    pub parent_from_cam: PoseRecord,
    /// Solved or not.
    #[serde(default)]
    pub status: CameraStatus,
    /// Why it was not solved, or warnings about it.
    #[serde(default)]
    pub notes: Vec<String>,
    /// Residual statistics on the data it was solved from.
    #[serde(default)]
    pub residuals: Option<ResidualStats>,
    /// The uncertainty of `parent_from_cam` (in the parent frame) and of
    /// the lens, with their covariance ([`uncertainty`]), when solved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<Uncertainty>,
    /// Schema 1's flat sigmas (pose in the solver's camera frame), read
    /// only: [`Bundle::from_yaml`] turns them into `uncertainty`.
    #[serde(default, rename = "std", skip_serializing)]
    pub legacy_std: BTreeMap<String, f64>,
    /// Its time offset, s: the camera's exposure happened at joint-clock
    /// time `image stamp + time_offset_s` (solved from a moving-arm
    /// capture; its 1-sigma in `uncertainty`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_offset_s: Option<f64>,
    /// The bow of the board its lens was fitted with, when solved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board_warp: Option<BoardWarp>,
    /// How its lens model was chosen, when it was chosen by held-out
    /// prediction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens_choice: Option<LensChoiceRecord>,
}

/// How a camera's lens model was chosen: every candidate's k-fold held-out
/// figures (each fold fitted on the others, its views' poses solved with
/// the lens held) and the rule's verdict.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LensChoiceRecord {
    /// Contiguous folds of the views.
    pub folds: usize,
    /// The candidates, in the order weighed.
    pub candidates: Vec<LensCandidateRecord>,
    /// The model chosen.
    pub chosen: LensModel,
    /// Why, in words.
    pub why: String,
}

/// One candidate of a [`LensChoiceRecord`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LensCandidateRecord {
    /// The model.
    pub model: LensModel,
    /// Its parameters.
    pub params: usize,
    /// Median held-out RMS over the folds (px; `None`: a fold failed to
    /// fit).
    pub median_rms_px: Option<f64>,
    /// RMS over every held-out corner of the folds that fitted (px).
    pub rms_px: Option<f64>,
}

/// A board's bow as fitted with a lens: mrcal's two-parameter warp, the
/// sag at the middle of each row (`w_x`) and of each column (`w_y`) along
/// the board's normal, 0 at its edges, in the board's units (m), with its
/// 1-sigma.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoardWarp {
    /// `[w_x, w_y]`.
    pub sag_m: [f64; 2],
    /// Their standard deviations.
    pub std_m: [f64; 2],
}

impl BundleCamera {
    /// The 1-sigma of `parent_from_cam` in the parent frame, if the bundle
    /// has it.
    pub fn pose_std(&self) -> Option<PoseStd> {
        self.uncertainty.as_ref()?.pose_std()
    }

    /// The 1-sigma of lens parameter `name`, if the bundle has it.
    pub fn lens_std(&self, name: &str) -> Option<f64> {
        self.uncertainty.as_ref()?.lens_std(name)
    }

    /// Schema 1 to 2: the lens sigmas become a diagonal covariance; the
    /// pose sigmas, written in the solver's camera frame without their
    /// correlations, cannot be mapped into the parent frame and are
    /// dropped. Returns whether pose sigmas were dropped.
    fn upgrade_v1(&mut self) -> bool {
        let std = std::mem::take(&mut self.legacy_std);
        let had_pose = std
            .keys()
            .any(|k| k.starts_with("trans_") || k.starts_with("rot_"));
        let lens_names = self.lens.model.param_names();
        let (names, sds): (Vec<String>, Vec<f64>) = lens_names
            .iter()
            .filter_map(|n| std.get(*n).map(|s| (n.to_string(), *s)))
            .unzip();
        if !names.is_empty() || std.contains_key("time_offset_s") {
            let m = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                sds.len(),
                sds.iter().map(|s| s * s),
            ));
            let mut u = Uncertainty::from_covariance(Covariance::from_matrix(names, &m));
            u.time_offset_s = std.get("time_offset_s").copied();
            self.uncertainty = Some(u);
        }
        had_pose
    }
}

/// A stereo pair's relative pose.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StereoPair {
    /// Left camera name.
    pub left: String,
    /// Right camera name.
    pub right: String,
    /// `T_left_right`.
    pub left_from_right: PoseRecord,
    /// Distance between the optical centres, metres.
    pub baseline_m: f64,
}

/// A calibration target's pose.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BundleTarget {
    /// Target name.
    pub name: String,
    /// `world` or `tool`.
    pub mount: Mount,
    /// `world_from_board` or `tool_from_board`.
    pub parent_from_board: PoseRecord,
    /// Its bow, when the rig solve solved it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board_warp: Option<BoardWarp>,
}

/// A calibration bundle.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Bundle {
    /// Must equal [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The rig.
    pub rig: BundleRig,
    /// Provenance.
    pub provenance: Provenance,
    /// Every camera of the rig.
    pub cameras: Vec<BundleCamera>,
    /// Stereo pairs.
    #[serde(default)]
    pub stereo: Vec<StereoPair>,
    /// Target poses, when solved or known.
    #[serde(default)]
    pub targets: Vec<BundleTarget>,
    /// Joint encoder zero offsets (rad), when solved.
    #[serde(default)]
    pub joint_offsets: Option<Vec<f64>>,
    /// Link-length errors per arm joint (m; the translation from the
    /// previous joint lengthened along itself, see
    /// [`crate::kinematics::Chain::forward_with_links`]), when solved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_length_errors_m: Option<Vec<f64>>,
}

/// A camera of a validated bundle, in the controller's terms.
#[derive(Debug, Clone)]
pub struct CalibratedCamera {
    /// Name.
    pub name: String,
    /// Hand or external.
    pub kind: CameraKind,
    /// Lens.
    pub model: CameraModel,
    /// `tool_from_cam` (hand) or `world_from_cam` (external).
    pub parent_from_cam: Iso3,
    /// Whether it was solved.
    pub status: CameraStatus,
}

impl Bundle {
    /// Whether the bundle is usable: no camera unsolved, none above
    /// `max_rms_px` on the data it was solved from.
    pub fn verdict(&self, max_rms_px: Option<f64>) -> Verdict {
        Verdict::judge(
            self.cameras.iter().map(|c| {
                (
                    c.name.as_str(),
                    &c.status,
                    c.notes.as_slice(),
                    c.residuals.map(|r| r.rms_px),
                )
            }),
            max_rms_px,
        )
    }

    /// The rig's nominal (CAD) values as a bundle, as used by `--nominal`.
    pub fn nominal(rig: &Rig) -> Bundle {
        let cameras = rig
            .cameras
            .iter()
            .map(|c| BundleCamera {
                name: c.name.clone(),
                parent: c.kind.parent_frame().to_string(),
                resolution: [c.model.width, c.model.height],
                lens: c.model.to_record(),
                parent_from_cam: PoseRecord::from_iso(&c.parent_from_cam),
                status: CameraStatus::Ok,
                notes: vec!["nominal (CAD) values".into()],
                residuals: None,
                uncertainty: None,
                legacy_std: BTreeMap::new(),
                time_offset_s: None,
                board_warp: None,
                lens_choice: None,
            })
            .collect::<Vec<_>>();
        let mut bundle = Bundle {
            schema_version: SCHEMA_VERSION,
            rig: BundleRig {
                name: rig.name.clone(),
                hash_sha256: rig.hash.clone(),
                fingerprint: Some(rig.fingerprint.clone()),
            },
            provenance: Provenance {
                created_utc: crate::fsutil::utc_timestamp(),
                tool: format!("tagan {}", env!("CARGO_PKG_VERSION")),
                method: "nominal".into(),
                capture_set: None,
                solver: None,
                iterations: None,
                final_cost: None,
                notes: None,
            },
            cameras,
            stereo: Vec::new(),
            targets: rig
                .targets
                .iter()
                .map(|t| BundleTarget {
                    name: t.name.clone(),
                    mount: t.mount,
                    parent_from_board: PoseRecord::from_iso(&t.parent_from_board),
                    board_warp: None,
                })
                .collect(),
            joint_offsets: None,
            link_length_errors_m: None,
        };
        bundle.stereo = stereo_pairs_of(rig, &bundle);
        bundle
    }

    /// Parses a bundle from YAML text (no rig check; see [`Bundle::validate`]).
    ///
    /// A schema 1 bundle is upgraded in memory: its lens sigmas are kept,
    /// its pose sigmas (in the solver's frame, without correlations) are
    /// dropped and a provenance note says so; `tagan calibrate` writes them
    /// anew.
    pub fn from_yaml(text: &str, path: &Path) -> Result<Bundle, BundleError> {
        let mut b: Bundle = crate::yaml::from_str(text).map_err(|message| BundleError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        if b.schema_version == 1 {
            b.upgrade_v1();
        }
        Ok(b)
    }

    /// Schema 1 to [`SCHEMA_VERSION`] ([`Bundle::from_yaml`]).
    fn upgrade_v1(&mut self) {
        let dropped: Vec<String> = self
            .cameras
            .iter_mut()
            .filter_map(|c| c.upgrade_v1().then(|| c.name.clone()))
            .collect();
        if !dropped.is_empty() {
            let note = format!(
                "read from schema 1: the pose sigmas of {} were in the solver's camera frame and were dropped; re-run `tagan calibrate` for pose uncertainties in the parent frame",
                dropped.join(", ")
            );
            let notes = self.provenance.notes.take();
            self.provenance.notes = Some(match notes {
                Some(n) => format!("{n}; {note}"),
                None => note,
            });
        }
        self.schema_version = SCHEMA_VERSION;
    }

    /// Reads and validates a bundle against its rig.
    pub fn load(path: &Path, rig: &Rig) -> Result<Bundle, BundleError> {
        let text = std::fs::read_to_string(path).map_err(|source| BundleError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let bundle = Self::from_yaml(&text, path)?;
        bundle.validate(rig, path)?;
        Ok(bundle)
    }

    /// Checks the bundle against the rig: schema version, rig name and hash,
    /// exactly the rig's cameras with the right parent frames and image
    /// sizes, finite numbers, valid lenses and poses, consistent stereo pairs.
    pub fn validate(&self, rig: &Rig, path: &Path) -> Result<(), BundleError> {
        self.check_header(rig, path)?;
        self.check_cameras(rig, path)?;
        self.check_stereo(path)?;
        self.check_targets(path)?;
        self.check_joint_offsets(rig, path)
    }

    /// The schema version, and the rig's name and hash.
    fn check_header(&self, rig: &Rig, path: &Path) -> Result<(), BundleError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(invalid_field(
                path,
                "schema_version".into(),
                format!(
                    "version {} is not the supported version {SCHEMA_VERSION}",
                    self.schema_version
                ),
            ));
        }
        if self.rig.name != rig.name {
            return Err(invalid_field(
                path,
                "rig.name".into(),
                format!("made for rig `{}`, not `{}`", self.rig.name, rig.name),
            ));
        }
        if self.rig.hash_sha256 != rig.hash {
            return Err(invalid_field(
                path,
                "rig.hash_sha256".into(),
                self.rig_mismatch(rig),
            ));
        }
        Ok(())
    }

    /// `None` when the bundle was made for this version of `rig`, else
    /// what changed since (the window says so while a rig is edited).
    pub fn rig_mismatch_with(&self, rig: &Rig) -> Option<String> {
        (self.rig.hash_sha256 != rig.hash).then(|| self.rig_mismatch(rig))
    }

    /// Why the bundle's rig hash is not the rig's: what changed, from the
    /// bundle's fingerprint; the two hashes when it has none.
    fn rig_mismatch(&self, rig: &Rig) -> String {
        let changes = self
            .rig
            .fingerprint
            .as_ref()
            .map(|old| old.diff(&rig.fingerprint))
            .unwrap_or_default();
        if !changes.is_empty() {
            return format!(
                "rig `{}` changed since this bundle was made: {}: recalibrate or use the matching rig",
                rig.name,
                changes.join("; ")
            );
        }
        let why = if self.rig.fingerprint.is_some() {
            " (the hash differs though no fingerprinted value does: the bundle was edited)"
        } else {
            " (the bundle carries no rig fingerprint: it was written before tagan hashed the rig's content instead of its files' bytes; regenerate it)"
        };
        format!(
            "made for a different version of rig `{}` (hash {}..., the rig in {} hashes to {}...): recalibrate or use the matching rig{why}",
            rig.name,
            short(&self.rig.hash_sha256),
            rig.origin,
            short(&rig.hash)
        )
    }

    /// Every camera against the rig's, then every rig camera present.
    fn check_cameras(&self, rig: &Rig, path: &Path) -> Result<(), BundleError> {
        for (i, c) in self.cameras.iter().enumerate() {
            let field = |f: &str| format!("cameras[{i}] ({}).{f}", c.name);
            self.check_camera_identity(i, c, rig, path, &field)?;
            check_camera_numbers(c, path, &field)?;
        }
        for rc in &rig.cameras {
            if !self.cameras.iter().any(|c| c.name == rc.name) {
                return Err(invalid_field(
                    path,
                    "cameras".into(),
                    format!("rig camera `{}` is missing from the bundle", rc.name),
                ));
            }
        }
        Ok(())
    }

    /// Camera `i` is a rig camera, named once, with the rig's parent frame
    /// and image size.
    fn check_camera_identity(
        &self,
        i: usize,
        c: &BundleCamera,
        rig: &Rig,
        path: &Path,
        field: &dyn Fn(&str) -> String,
    ) -> Result<(), BundleError> {
        let Some(rc) = rig.camera(&c.name) else {
            return Err(invalid_field(
                path,
                field("name"),
                format!("rig `{}` has no camera `{}`", rig.name, c.name),
            ));
        };
        if self.cameras[..i].iter().any(|o| o.name == c.name) {
            return Err(invalid_field(
                path,
                field("name"),
                "duplicate camera".into(),
            ));
        }
        if c.parent != rc.kind.parent_frame() {
            return Err(invalid_field(
                path,
                field("parent"),
                format!(
                    "`{}`, but the rig mounts this camera in `{}`",
                    c.parent,
                    rc.kind.parent_frame()
                ),
            ));
        }
        if c.resolution != [rc.model.width, rc.model.height] {
            return Err(invalid_field(
                path,
                field("resolution"),
                format!(
                    "{:?}, but the rig's camera is {}x{}",
                    c.resolution, rc.model.width, rc.model.height
                ),
            ));
        }
        Ok(())
    }

    /// Every stereo pair names bundle cameras, has a valid pose and a
    /// baseline matching it.
    fn check_stereo(&self, path: &Path) -> Result<(), BundleError> {
        for (i, s) in self.stereo.iter().enumerate() {
            let field = |f: &str| format!("stereo[{i}].{f}");
            for name in [&s.left, &s.right] {
                if !self.cameras.iter().any(|c| &c.name == name) {
                    return Err(invalid_field(
                        path,
                        field("left"),
                        format!("unknown camera `{name}`"),
                    ));
                }
            }
            let pose = s
                .left_from_right
                .to_iso()
                .map_err(|e| invalid_field(path, field("left_from_right"), e.to_string()))?;
            if !s.baseline_m.is_finite()
                || (pose.translation.vector.norm() - s.baseline_m).abs() > 1e-6
            {
                return Err(invalid_field(
                    path,
                    field("baseline_m"),
                    format!(
                        "{} does not match |t| of left_from_right ({})",
                        s.baseline_m,
                        pose.translation.vector.norm()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Every target pose is valid.
    fn check_targets(&self, path: &Path) -> Result<(), BundleError> {
        for (i, t) in self.targets.iter().enumerate() {
            t.parent_from_board.to_iso().map_err(|e| {
                invalid_field(
                    path,
                    format!("targets[{i}] ({}).parent_from_board", t.name),
                    e.to_string(),
                )
            })?;
            if let Some(w) = &t.board_warp {
                check_warp(w, path, format!("targets[{i}] ({}).board_warp", t.name))?;
            }
        }
        Ok(())
    }

    /// Joint offsets and link-length errors, if any: one finite value per
    /// arm joint.
    fn check_joint_offsets(&self, rig: &Rig, path: &Path) -> Result<(), BundleError> {
        for (field, v) in [
            ("joint_offsets", &self.joint_offsets),
            ("link_length_errors_m", &self.link_length_errors_m),
        ] {
            if let Some(v) = v
                && (v.len() != rig.arm.dof() || v.iter().any(|x| !x.is_finite()))
            {
                return Err(invalid_field(
                    path,
                    field.into(),
                    format!("need {} finite values", rig.arm.dof()),
                ));
            }
        }
        Ok(())
    }

    /// The arm as this bundle calibrated it: the rig's chain with the
    /// link-length errors built in (the joint offsets stay apart: they
    /// are added to the encoder readings).
    pub fn arm(&self, rig: &Rig) -> crate::kinematics::Chain {
        match &self.link_length_errors_m {
            Some(dl) => rig.arm.with_link_errors(dl),
            None => rig.arm.clone(),
        }
    }

    /// Writes the bundle atomically (temporary file, then rename).
    pub fn write(&self, path: &Path) -> Result<(), BundleError> {
        let text = self.to_yaml().map_err(|message| BundleError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        crate::fsutil::write_atomic(path, text.as_bytes()).map_err(|source| BundleError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The bundle as YAML text.
    pub fn to_yaml(&self) -> Result<String, String> {
        let body = serde_saphyr::to_string(self).map_err(|e| e.to_string())?;
        Ok(format!(
            "# tagan calibration bundle (schema {SCHEMA_VERSION}). Poses: parent_from_cam maps camera\n# coordinates to the parent frame (tool or world); quaternions are [x, y, z, w].\n{body}"
        ))
    }

    /// The bow of the target called `name`, when the bundle has one.
    pub fn target_warp(&self, name: &str) -> Option<BoardWarp> {
        self.targets.iter().find(|t| t.name == name)?.board_warp
    }

    /// The camera called `name`.
    pub fn camera(&self, name: &str) -> Option<&BundleCamera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The bundle's pose of target `name` (`world_from_board` or
    /// `tool_from_board`), if it has one.
    pub fn target_pose(&self, name: &str) -> Option<Iso3> {
        self.targets
            .iter()
            .find(|b| b.name == name)
            .and_then(|b| b.parent_from_board.to_iso().ok())
    }

    /// Every rig target's `parent_from_board`: the bundle's, else the rig's
    /// nominal pose (for display; validation requires the bundle's).
    pub fn target_poses(&self, rig: &Rig) -> Vec<Iso3> {
        rig.targets
            .iter()
            .map(|t| {
                self.targets
                    .iter()
                    .find(|b| b.name == t.name)
                    .and_then(|b| b.parent_from_board.to_iso().ok())
                    .unwrap_or(t.parent_from_board)
            })
            .collect()
    }

    /// A validated camera in the controller's terms (lens model and pose).
    /// Call after [`Bundle::validate`]; errors only on invalid data.
    pub fn calibrated_camera(
        &self,
        rig: &Rig,
        name: &str,
    ) -> Result<CalibratedCamera, BundleError> {
        let path = PathBuf::from("<bundle>");
        let invalid = |message: String| BundleError::Invalid {
            path: path.clone(),
            field: format!("cameras ({name})"),
            message,
        };
        let c = self
            .camera(name)
            .ok_or_else(|| invalid("no such camera in the bundle".into()))?;
        let rc = rig
            .camera(name)
            .ok_or_else(|| invalid("no such camera in the rig".into()))?;
        let model = CameraModel::from_record(&c.lens, c.resolution[0], c.resolution[1])
            .map_err(|e| invalid(e.to_string()))?;
        let parent_from_cam = c
            .parent_from_cam
            .to_iso()
            .map_err(|e| invalid(e.to_string()))?;
        Ok(CalibratedCamera {
            name: name.to_string(),
            kind: rc.kind,
            model,
            parent_from_cam,
            status: c.status.clone(),
        })
    }

    /// Replaces one camera's lens and pose.
    pub fn set_camera(&mut self, name: &str, model: &CameraModel, parent_from_cam: &Iso3) {
        if let Some(c) = self.cameras.iter_mut().find(|c| c.name == name) {
            c.lens = model.to_record();
            c.parent_from_cam = PoseRecord::from_iso(parent_from_cam);
        }
    }

    /// Recomputes the stereo pairs from the external cameras' world poses.
    pub fn refresh_stereo(&mut self, rig: &Rig) {
        self.stereo = stereo_pairs_of(rig, self);
    }
}

/// The stereo pair(s): consecutive external cameras in rig order.
fn stereo_pairs_of(rig: &Rig, bundle: &Bundle) -> Vec<StereoPair> {
    let ext: Vec<_> = rig
        .cameras
        .iter()
        .filter(|c| c.kind == CameraKind::External)
        .collect();
    ext.chunks(2)
        .filter(|p| p.len() == 2)
        .filter_map(|p| {
            let l = bundle.camera(&p[0].name)?.parent_from_cam.to_iso().ok()?;
            let r = bundle.camera(&p[1].name)?.parent_from_cam.to_iso().ok()?;
            let left_from_right = l.inverse() * r;
            Some(StereoPair {
                left: p[0].name.clone(),
                right: p[1].name.clone(),
                left_from_right: PoseRecord::from_iso(&left_from_right),
                baseline_m: left_from_right.translation.vector.norm(),
            })
        })
        .collect()
}

/// The error of [`Bundle::validate`] for `field` of the bundle at `path`.
fn invalid_field(path: &Path, field: String, message: String) -> BundleError {
    BundleError::Invalid {
        path: path.to_path_buf(),
        field,
        message,
    }
}

/// A board's bow: finite sags, finite non-negative sigmas.
fn check_warp(w: &BoardWarp, path: &Path, field: String) -> Result<(), BundleError> {
    if let Some(v) = w.sag_m.iter().chain(&w.std_m).find(|v| !v.is_finite()) {
        return Err(invalid_field(path, field, format!("{v} is not finite")));
    }
    if let Some(v) = w.std_m.iter().find(|v| **v < 0.0) {
        return Err(invalid_field(
            path,
            format!("{field}.std_m"),
            format!("{v} is negative"),
        ));
    }
    Ok(())
}

/// A camera's numbers: finite intrinsics and distortion, a valid lens and
/// pose, finite residual statistics and valid standard deviations.
fn check_camera_numbers(
    c: &BundleCamera,
    path: &Path,
    field: &dyn Fn(&str) -> String,
) -> Result<(), BundleError> {
    let lens = &c.lens;
    for (name, v) in [
        ("fx", lens.fx),
        ("fy", lens.fy),
        ("cx", lens.cx),
        ("cy", lens.cy),
    ] {
        if !v.is_finite() {
            return Err(invalid_field(
                path,
                field(&format!("lens.{name}")),
                format!("{v} is not finite"),
            ));
        }
    }
    for (k, v) in lens.distortion.iter().enumerate() {
        if !v.is_finite() {
            return Err(invalid_field(
                path,
                field(&format!("lens.distortion[{k}]")),
                format!("{v} is not finite"),
            ));
        }
    }
    CameraModel::from_record(lens, c.resolution[0], c.resolution[1])
        .map_err(|e| invalid_field(path, field("lens"), e.to_string()))?;
    if let Some(w) = &c.board_warp {
        check_warp(w, path, field("board_warp"))?;
    }
    if let Some(ch) = &c.lens_choice
        && let Some(v) = ch
            .candidates
            .iter()
            .flat_map(|m| [m.median_rms_px, m.rms_px])
            .flatten()
            .find(|v| !v.is_finite() || *v < 0.0)
    {
        return Err(invalid_field(
            path,
            field("lens_choice"),
            format!("held-out RMS {v} is not a finite non-negative number"),
        ));
    }

    c.parent_from_cam
        .to_iso()
        .map_err(|e| invalid_field(path, field("parent_from_cam"), e.to_string()))?;
    if let Some(r) = &c.residuals
        && [r.rms_px, r.p95_px, r.max_px]
            .iter()
            .any(|v| !v.is_finite())
    {
        return Err(invalid_field(
            path,
            field("residuals"),
            "non-finite statistic".into(),
        ));
    }
    if let Some(v) = c.time_offset_s
        && !v.is_finite()
    {
        return Err(invalid_field(
            path,
            field("time_offset_s"),
            format!("{v} is not a finite time offset"),
        ));
    }
    if !c.legacy_std.is_empty() {
        return Err(invalid_field(
            path,
            field("std"),
            format!(
                "schema {SCHEMA_VERSION} writes sigmas under `uncertainty` (a schema 1 bundle says `schema_version: 1`)"
            ),
        ));
    }
    check_uncertainty(c, path, field)
}

/// A camera's uncertainty: see [`Uncertainty::check`]; the time offset's
/// sigma finite and non-negative.
fn check_uncertainty(
    c: &BundleCamera,
    path: &Path,
    field: &dyn Fn(&str) -> String,
) -> Result<(), BundleError> {
    let Some(u) = &c.uncertainty else {
        return Ok(());
    };
    u.check(c.lens.model.param_names())
        .map_err(|(f, m)| invalid_field(path, field(&format!("uncertainty.{f}")), m))?;
    if let Some(s) = u.time_offset_s
        && !(s.is_finite() && s >= 0.0)
    {
        return Err(invalid_field(
            path,
            field("uncertainty.time_offset_s"),
            format!("{s} is not a finite, non-negative standard deviation"),
        ));
    }
    Ok(())
}

fn short(h: &str) -> &str {
    &h[..h.len().min(12)]
}
