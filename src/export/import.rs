//! Lenses in: an OpenCV FileStorage YAML or a ROS `camera_info` YAML read
//! into tagan's lens ([`import_lens`]), and a rig with that lens as a
//! camera's nominal one ([`rig_with_lens`]).
//!
//! Both are read with a YAML parser (serde-saphyr). A ROS file is plain
//! YAML. An OpenCV file is YAML but for two things, pre-processed away
//! ([`opencv_to_yaml`]): the header `%YAML:1.0` (OpenCV's spelling of a
//! YAML 1.0 directive, which YAML 1.2 parsers refuse; every `%YAML` line
//! is dropped) and the tag `!!opencv-matrix` on each matrix (removed: the
//! node is then a plain mapping `rows, cols, dt, data`). OpenCV's `.Nan`
//! and `.Inf` are read as YAML's `.nan`, `.inf` (and then refused as the
//! non-finite numbers they are).
//!
//! Keys read (others are ignored): OpenCV `camera_matrix` (also `K`,
//! `cameraMatrix`), `distortion_coefficients` (also `D`, `distCoeffs`,
//! `dist_coeffs`), `image_width`, `image_height`, `camera_name`,
//! `distortion_model`; ROS `camera_matrix`, `distortion_model`,
//! `distortion_coefficients`, `image_width`, `image_height`,
//! `camera_name` (R and P describe rectification, not the lens).
//!
//! The lens model is what the file says: `plumb_bob` (`radtan`) is
//! Brown-Conrady `k1 k2 p1 p2 k3` (4 coefficients: `k3 = 0`);
//! `equidistant` (`fisheye`) is Kannala-Brandt `k1..k4`;
//! `rational_polynomial` (8) and OpenCV's 8, 12 and 14 coefficients are
//! Brown-Conrady when every coefficient past `k3` is 0, else OpenCV's
//! rational model `k1 k2 p1 p2 k3 k4 k5 k6` (coefficients past `k6`, thin
//! prism and tilt, are refused); the double sphere and EUCM models are in
//! no OpenCV or ROS file. tagan's own OpenCV and ROS exports always name the model.
//! An OpenCV file without `distortion_model` (as `cv::FileStorage` writes
//! a calibration) says it only by its count: 0, 5, 8, 12 or 14
//! coefficients are `cv::projectPoints`' model, but 4 are either its
//! `k1 k2 p1 p2` or `cv::fisheye`'s `k1..k4`, so they are refused unless
//! the caller names the model (`--model`). A model named by the caller
//! that contradicts the file is refused too.
//!
//! Every imported lens is validated whatever else is known (finite
//! numbers, `fx, fy > 0`), by [`CameraModel`]'s own check.
//! A camera matrix with skew is refused (tagan's models have none).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ExportError;
use crate::camera::{CameraError, CameraModel, LensModel, LensRecord};
use crate::rig::{Rig, RigOrigin};

/// The file formats a lens is read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LensFormat {
    /// OpenCV FileStorage YAML.
    Opencv,
    /// ROS `camera_info` YAML.
    Ros,
}

/// A lens read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedLens {
    /// `camera_name`, if the file has one.
    pub camera_name: Option<String>,
    /// `[width, height]`, if the file has both.
    pub resolution: Option<[u32; 2]>,
    /// The lens.
    pub lens: LensRecord,
}

/// A matrix node: `rows`, `cols`, `data` (row-major); OpenCV's `dt` ignored.
#[derive(Debug, Deserialize)]
struct MatrixNode {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

/// The keys read from either file.
#[derive(Debug, Deserialize)]
struct LensFile {
    #[serde(default)]
    camera_name: Option<String>,
    #[serde(default)]
    image_width: Option<u32>,
    #[serde(default)]
    image_height: Option<u32>,
    #[serde(default, alias = "K", alias = "cameraMatrix")]
    camera_matrix: Option<MatrixNode>,
    #[serde(default, alias = "D", alias = "distCoeffs", alias = "dist_coeffs")]
    distortion_coefficients: Option<MatrixNode>,
    #[serde(default)]
    distortion_model: Option<String>,
}

/// An OpenCV FileStorage text as plain YAML: every `%YAML` directive line
/// dropped, every `!!opencv-matrix` tag removed, OpenCV's `.Nan` and
/// `.Inf` spelt as YAML's (outside quoted strings).
pub fn opencv_to_yaml(text: &str) -> String {
    text.lines()
        .filter(|l| !l.trim_start().starts_with("%YAML"))
        .map(|l| {
            let l = l.replace("!!opencv-matrix", "");
            if l.contains('"') {
                l
            } else {
                l.replace(".Nan", ".nan").replace(".Inf", ".inf")
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Reads the lens file at `path` (see [`import_lens`]).
pub fn read_lens_file(
    path: &Path,
    format: LensFormat,
    model: Option<LensModel>,
) -> Result<ImportedLens, ExportError> {
    let text = std::fs::read_to_string(path).map_err(|source| ExportError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    import_lens(&text, format, model, path)
}

/// The lens of an OpenCV or ROS file's text (`path` names it in errors).
/// `model` is the lens model the caller names (`--model`): needed when the
/// file cannot say (an OpenCV file with 4 coefficients and no
/// `distortion_model`), refused when the file says otherwise.
pub fn import_lens(
    text: &str,
    format: LensFormat,
    model: Option<LensModel>,
    path: &Path,
) -> Result<ImportedLens, ExportError> {
    let err = |field: &str, message: String| ExportError::Import {
        path: path.to_path_buf(),
        field: field.to_string(),
        message,
    };
    let yaml = match format {
        LensFormat::Opencv => opencv_to_yaml(text),
        LensFormat::Ros => text.to_string(),
    };
    let file: LensFile = crate::yaml::from_str(&yaml)
        .map_err(|message| err("(file)", format!("not readable: {message}")))?;
    let k = file
        .camera_matrix
        .as_ref()
        .ok_or_else(|| err("camera_matrix", "missing".into()))?;
    let [fx, fy, cx, cy] = intrinsics(k).map_err(|m| err("camera_matrix", m))?;
    let d = match &file.distortion_coefficients {
        Some(m) => coefficients(m).map_err(|m| err("distortion_coefficients", m))?,
        None => return Err(err("distortion_coefficients", "missing".into())),
    };
    let (model, distortion) = lens_model(file.distortion_model.as_deref(), model, &d, format)
        .map_err(|m| err("distortion_model", m))?;
    let resolution = match (file.image_width, file.image_height) {
        (Some(w), Some(h)) => Some([w, h]),
        _ => None,
    };
    let lens = LensRecord {
        model,
        fx,
        fy,
        cx,
        cy,
        distortion,
    };
    check_lens(&lens, resolution).map_err(|(field, m)| err(field, m))?;
    Ok(ImportedLens {
        camera_name: file.camera_name,
        resolution,
        lens,
    })
}

/// The lens through [`CameraModel`]'s validation (finite, `fx, fy > 0`:
/// one implementation of each check), with the key at fault. Without an
/// image size a 1x1 stand-in is checked: no lens check depends on the size,
/// and a lens is refused whether or not the file gives one.
fn check_lens(
    lens: &LensRecord,
    resolution: Option<[u32; 2]>,
) -> Result<(), (&'static str, String)> {
    let [w, h] = resolution.unwrap_or([1, 1]);
    CameraModel::from_record(lens, w, h).map(drop).map_err(|e| {
        let field = match &e {
            CameraError::NonFinite { name, .. } if !["fx", "fy", "cx", "cy"].contains(name) => {
                "distortion_coefficients"
            }
            CameraError::EmptyImage { .. } => "image_width/image_height",
            _ => "camera_matrix",
        };
        (field, e.to_string())
    })
}

/// `fx, fy, cx, cy` of a 3x3 camera matrix without skew.
fn intrinsics(k: &MatrixNode) -> Result<[f64; 4], String> {
    if k.rows != 3 || k.cols != 3 || k.data.len() != 9 {
        return Err(format!(
            "must be 3x3 with 9 values (got {}x{} with {})",
            k.rows,
            k.cols,
            k.data.len()
        ));
    }
    let m = &k.data;
    if m[1] != 0.0 {
        return Err(format!(
            "skew K[0][1] = {} is not 0: tagan's lens models have no skew",
            m[1]
        ));
    }
    if m[3] != 0.0 || m[6] != 0.0 || m[7] != 0.0 || m[8] != 1.0 {
        return Err(format!(
            "not a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] (got {m:?})"
        ));
    }
    Ok([m[0], m[4], m[2], m[5]])
}

/// The coefficients of a 1 x N or N x 1 matrix.
fn coefficients(d: &MatrixNode) -> Result<Vec<f64>, String> {
    if d.rows.min(d.cols) > 1 || d.rows * d.cols != d.data.len() {
        return Err(format!(
            "must be 1 x N or N x 1 with N values (got {}x{} with {})",
            d.rows,
            d.cols,
            d.data.len()
        ));
    }
    Ok(d.data.clone())
}

/// The tagan lens model and distortion of a file's model name, the
/// caller's model and the coefficients (see the module docs).
fn lens_model(
    name: Option<&str>,
    given: Option<LensModel>,
    d: &[f64],
    format: LensFormat,
) -> Result<(LensModel, Vec<f64>), String> {
    let (model, counts, what) = match (name, given) {
        (Some(name), given) => {
            let (model, counts) = named_model(name)?;
            if let Some(g) = given
                && g != model
                && !(opencv_family(g) && opencv_family(model))
            {
                return Err(format!(
                    "the file says `{name}` ({model}) but --model {} was given",
                    g.cli_name()
                ));
            }
            (model, counts, format!("`{name}`"))
        }
        (None, _) if format == LensFormat::Ros => return Err("missing".into()),
        (None, Some(g)) => (g, opencv_counts(g), format!("--model {}", g.cli_name())),
        (None, None) => (
            unnamed_model(d.len())?,
            OPENCV_COUNTS,
            "no model key".into(),
        ),
    };
    if !counts.contains(&d.len()) {
        return Err(format!(
            "{what} with {} coefficients (it takes {counts:?})",
            d.len()
        ));
    }
    match model {
        LensModel::BrownConrady | LensModel::OpencvRational => opencv_coefficients(d, &what, given),
        LensModel::KannalaBrandt => Ok((model, d.to_vec())),
        LensModel::DoubleSphere | LensModel::Eucm => Err(format!(
            "{what}: OpenCV and ROS files hold no {model} lens (Kalibr's camchain does)"
        )),
    }
}

/// Whether `m` is one of `cv::projectPoints`' models (5 or 8 coefficients).
fn opencv_family(m: LensModel) -> bool {
    matches!(m, LensModel::BrownConrady | LensModel::OpencvRational)
}

/// The coefficient counts of OpenCV's `cv::projectPoints` model.
const OPENCV_COUNTS: &[usize] = &[0, 4, 5, 8, 12, 14];

/// The tagan model of a file's `distortion_model`, and the coefficient
/// counts it takes.
fn named_model(name: &str) -> Result<(LensModel, &'static [usize]), String> {
    match name {
        "plumb_bob" | "radtan" | "brown-conrady" => Ok((LensModel::BrownConrady, &[4, 5])),
        "rational_polynomial" => Ok((LensModel::OpencvRational, &[8])),
        "equidistant" | "fisheye" | "kannala-brandt" => Ok((LensModel::KannalaBrandt, &[4])),
        other => Err(format!(
            "`{other}` has no tagan equivalent (tagan reads plumb_bob, rational_polynomial, equidistant)"
        )),
    }
}

/// The coefficient counts OpenCV writes for a model named by the caller.
fn opencv_counts(model: LensModel) -> &'static [usize] {
    match model {
        LensModel::BrownConrady | LensModel::OpencvRational => OPENCV_COUNTS,
        LensModel::KannalaBrandt => &[4],
        LensModel::DoubleSphere | LensModel::Eucm => &[],
    }
}

/// The model of an OpenCV file without `distortion_model`, by its count:
/// 4 coefficients are `cv::projectPoints`' `k1 k2 p1 p2` or `cv::fisheye`'s
/// `k1..k4`, and the file cannot say which.
fn unnamed_model(n: usize) -> Result<LensModel, String> {
    match n {
        4 => Err(format!(
            "missing, and 4 coefficients are either OpenCV's k1 k2 p1 p2 (cv::projectPoints) or cv::fisheye's k1 k2 k3 k4: give the model with --model ({})",
            model_names()
        )),
        n if OPENCV_COUNTS.contains(&n) => Ok(LensModel::OpencvRational),
        n => Err(format!(
            "missing, and {n} coefficients is no OpenCV model (4, 5, 8, 12 or 14)"
        )),
    }
}

/// The `--model` values, comma separated.
fn model_names() -> String {
    let names: Vec<&str> = LensModel::ALL.iter().map(|m| m.cli_name()).collect();
    names.join(", ")
}

/// OpenCV's coefficients `k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]` as
/// the simplest tagan model that holds them: Brown-Conrady `k1 k2 p1 p2
/// k3` when `k4..k6` are 0 (or the caller named it), else the rational
/// model (or the caller named that); any non-zero coefficient past `k6`
/// (thin prism, tilt) is refused, as is a non-zero `k4..k6` for a caller's
/// `brown5`.
fn opencv_coefficients(
    d: &[f64],
    what: &str,
    given: Option<LensModel>,
) -> Result<(LensModel, Vec<f64>), String> {
    let mut v = d.to_vec();
    if v.len() < 8 {
        v.resize(8, 0.0);
    }
    if v[8..].iter().any(|x| *x != 0.0) {
        return Err(format!(
            "{what} with non-zero coefficients past k6 ({:?}): tagan's OpenCV models have k1 k2 p1 p2 k3 k4 k5 k6 only (no thin prism or tilt)",
            &v[8..]
        ));
    }
    v.truncate(8);
    let rational = v[5..].iter().any(|x| *x != 0.0);
    match given {
        Some(LensModel::BrownConrady) if rational => Err(format!(
            "{what} with non-zero coefficients past k3 ({:?}): tagan's brown-conrady has k1 k2 p1 p2 k3 only (use --model opencv8)",
            &v[5..]
        )),
        Some(LensModel::OpencvRational) => Ok((LensModel::OpencvRational, v)),
        _ if rational => Ok((LensModel::OpencvRational, v)),
        _ => {
            v.truncate(5);
            Ok((LensModel::BrownConrady, v))
        }
    }
}

/// `rig` with `lens` as the nominal lens of its camera `camera` (every rig
/// check run again). The rig must have been loaded from a folder; the
/// image size must match the file's, if it has one. A lens of another
/// model than the camera's is refused unless `model` (the caller's
/// `--model`) names it. Write the result with [`write_rig`].
pub fn rig_with_lens(
    rig: &Rig,
    camera: &str,
    imported: &ImportedLens,
    model: Option<LensModel>,
) -> Result<Rig, ExportError> {
    // Checking a lens against a bundled rig needs no file; only a write
    // (`write_rig`) refuses one.
    let path = rig_file(rig).unwrap_or_else(|_| rig_label(rig));
    let err = |message: String| ExportError::Rig {
        path: path.clone(),
        message,
    };
    let mut spec = rig.spec().map_err(|e| err(e.to_string()))?;
    let known: Vec<String> = spec.cameras.iter().map(|c| c.name.clone()).collect();
    let Some(c) = spec.cameras.iter_mut().find(|c| c.name == camera) else {
        return Err(err(format!(
            "no camera `{camera}` (it has: {})",
            known.join(", ")
        )));
    };
    if let Some(res) = imported.resolution
        && res != c.resolution
    {
        return Err(err(format!(
            "camera `{camera}` is {}x{} but the lens file is for {}x{} images",
            c.resolution[0], c.resolution[1], res[0], res[1]
        )));
    }
    // A model change is refused unless asked for by name: a file's model
    // can be guessed wrong (or a file for another camera given), and the
    // rig's model decides how every later calibration fits this lens.
    let (was, now) = (c.lens.model, imported.lens.model);
    if was != now && model != Some(now) {
        return Err(err(format!(
            "camera `{camera}` is {was} but the lens file holds a {now} lens: refusing to change the camera's model unless asked (pass --model {} to change it)",
            now.cli_name()
        )));
    }
    c.lens = imported.lens.clone();
    rig.with_spec(spec).map_err(|e| err(e.to_string()))
}

/// How errors name a rig that has no `rig.yaml` of its own.
fn rig_label(rig: &Rig) -> PathBuf {
    match &rig.origin {
        RigOrigin::Dir(d) => d.join("rig.yaml"),
        RigOrigin::Bundled(n) => PathBuf::from(format!("<bundled {n}>")),
        RigOrigin::Memory(label) => PathBuf::from(format!("<{label}>")),
    }
}

/// The `rig.yaml` of a rig loaded from a folder (a bundled rig is refused).
fn rig_file(rig: &Rig) -> Result<PathBuf, ExportError> {
    match &rig.origin {
        RigOrigin::Dir(d) => Ok(d.join("rig.yaml")),
        RigOrigin::Bundled(n) => Err(ExportError::Rig {
            path: PathBuf::from(format!("<bundled {n}>")),
            message: "a bundled rig cannot be written: give a rig folder".into(),
        }),
        RigOrigin::Memory(label) => Err(ExportError::Rig {
            path: PathBuf::from(format!("<{label}>")),
            message: "a rig given as text cannot be written: give a rig folder".into(),
        }),
    }
}

/// Writes the rig's `rig.yaml` atomically (temporary file, then rename).
pub fn write_rig(rig: &Rig) -> Result<PathBuf, ExportError> {
    let path = rig_file(rig)?;
    crate::fsutil::write_atomic(&path, rig.files.rig_yaml.as_bytes()).map_err(|e| {
        ExportError::Rig {
            path: path.clone(),
            message: format!("cannot write: {e}"),
        }
    })?;
    Ok(path)
}
