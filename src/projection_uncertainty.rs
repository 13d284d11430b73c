//! Projection uncertainty, as mrcal computes it: how far (px, 1-sigma) a
//! fixed point would move in a camera's image when the camera's parameters
//! move within their covariance.
//!
//! # The question asked
//!
//! For a pixel `q` and a range `r` (m): unproject `q` to the unit ray `b`,
//! put the point `p_cam = r b` and carry it into the camera's parent frame,
//! `p_parent = parent_from_cam * p_cam`. That point is held **fixed in the
//! parent frame** (`tool` for hand cameras, `world` for external ones); the
//! parameters `theta` (pose and lens, [`crate::bundle::uncertainty`]) move
//! and the pixel follows:
//!
//! `u(theta) = project(lens(theta), cam_from_parent(theta) * p_parent)`   (P1)
//!
//! with `parent_from_cam(theta) = (Exp(phi_p) R_pc, t_pc + dt)`. To first
//! order its covariance is `Sigma_u = J Sigma J^T` (P2), `J = du/dtheta` in
//! the covariance's parameter order. With `a = p_parent - t_pc`,
//! `p_cam(theta) = R_pc^T Exp(-phi_p) (a - dt)`, so
//!
//! - `d p_cam / d dt    = -R_pc^T * 1e-3`          (mm -> m)        (P3)
//! - `d p_cam / d phi_p =  R_pc^T [a]x * pi/180`   (deg -> rad)     (P4)
//!
//! chained with `d u / d p_cam`; the lens columns are `d u / d params`
//! ([`CameraModel::project_with_jacobians`]). Both are checked against
//! central differences and against Monte Carlo in the tests.
//!
//! The figure reported per pixel is the worst-direction standard deviation
//! `sqrt(lambda_max(Sigma_u))` (mrcal's default), px.
//!
//! # Range
//!
//! The answer depends on `r` whenever the pose is uncertain (a translation
//! error matters less far away). [`default_range_m`] is the one place that
//! chooses it: hand cameras [`HAND_BOARD_DIST_M`] (their board distance),
//! external cameras the distance to the rig's catch region centre, else
//! [`EXTERNAL_RANGE_M`].

use nalgebra::{DMatrix, Matrix2, Matrix2x3, Matrix3, Vector2};

use crate::bundle::uncertainty::{POSE_PARAMS, Uncertainty};
use crate::bundle::{Bundle, CameraStatus};
use crate::camera::CameraModel;
use crate::geometry::{Iso3, Vec3, skew};
use crate::rig::{CameraKind, CatchRegion, HAND_BOARD_DIST_M, Rig};

/// The range of an external camera when the rig has no catch region, m.
pub const EXTERNAL_RANGE_M: f64 = 1.5;

/// The grid step of the maps the CLI and the report draw, px.
pub const DEFAULT_STEP_PX: f64 = 10.0;

/// Why a projection uncertainty could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProjUncError {
    /// The camera is not in the bundle or the rig, or its values are invalid.
    #[error("camera {camera}: {message}")]
    Camera {
        /// Camera.
        camera: String,
        /// What is wrong.
        message: String,
    },
    /// The range is not a finite positive number.
    #[error("camera {camera}: range must be a finite number > 0 m (got {range_m})")]
    BadRange {
        /// Camera.
        camera: String,
        /// The range given, m.
        range_m: f64,
    },
    /// The grid step is not a finite number >= 1 px.
    #[error("camera {camera}: grid step must be a finite number >= 1 px (got {step_px})")]
    BadStep {
        /// Camera.
        camera: String,
        /// The step given, px.
        step_px: f64,
    },
    /// The uncertainty does not fit the camera's lens model.
    #[error("camera {camera}: uncertainty.{field}: {message}")]
    BadUncertainty {
        /// Camera.
        camera: String,
        /// The field at fault, relative to `uncertainty`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// No grid point could be unprojected and projected again.
    #[error("camera {camera}: no pixel of the image unprojects to a ray the lens projects back")]
    NoValidPixel {
        /// Camera.
        camera: String,
    },
}

/// One camera's projection uncertainty over a grid of its image.
#[derive(Debug, Clone, PartialEq)]
pub struct UncertaintyMap {
    /// The range of the points, m.
    pub range_m: f64,
    /// The requested grid step, px (the actual one, [`UncertaintyMap::pixel`],
    /// is at most this).
    pub step_px: f64,
    /// Grid columns and rows; the grid spans pixel centres `0..=width-1`,
    /// `0..=height-1`, corners included.
    pub cols: usize,
    /// Grid rows.
    pub rows: usize,
    /// The image size the grid covers, px.
    pub resolution: [u32; 2],
    /// Worst-direction sigma per grid point, px, row-major; NaN where the
    /// pixel does not unproject (or its point does not project back).
    pub sigma_px: Vec<f64>,
    /// The 2x2 pixel covariance per grid point (px^2), `None` where
    /// `sigma_px` is NaN.
    pub covariance: Vec<Option<Matrix2<f64>>>,
    /// Median of the finite `sigma_px`, px.
    pub median_px: f64,
    /// Largest `sigma_px`, px.
    pub worst_px: f64,
    /// The pixel of `worst_px`.
    pub worst_at: [f64; 2],
}

impl UncertaintyMap {
    /// The pixel of grid point `(col, row)`.
    pub fn pixel(&self, col: usize, row: usize) -> [f64; 2] {
        [
            grid_coord(col, self.cols, self.resolution[0]),
            grid_coord(row, self.rows, self.resolution[1]),
        ]
    }

    /// The finite sigmas, px.
    pub fn finite_sigmas(&self) -> Vec<f64> {
        self.sigma_px
            .iter()
            .copied()
            .filter(|s| s.is_finite())
            .collect()
    }

    /// The fraction of the finite grid points whose sigma exceeds `px`.
    pub fn fraction_over(&self, px: f64) -> f64 {
        let finite = self.finite_sigmas();
        if finite.is_empty() {
            return 0.0;
        }
        finite.iter().filter(|s| **s > px).count() as f64 / finite.len() as f64
    }
}

/// The `k`-th of `n` evenly spaced coordinates over `0..=size-1`.
fn grid_coord(k: usize, n: usize, size: u32) -> f64 {
    if n < 2 {
        return 0.0;
    }
    k as f64 * (f64::from(size) - 1.0) / (n - 1) as f64
}

/// The default range of a camera, m (module docs): hand cameras
/// [`HAND_BOARD_DIST_M`]; external cameras the distance from the camera to
/// the centre of the catch region, if the rig has one, else
/// [`EXTERNAL_RANGE_M`]. `parent_from_cam` is `world_from_cam` for an
/// external camera.
pub fn default_range_m(
    kind: CameraKind,
    parent_from_cam: &Iso3,
    catch_region: Option<&CatchRegion>,
) -> f64 {
    match (kind, catch_region) {
        (CameraKind::Hand, _) => HAND_BOARD_DIST_M,
        (CameraKind::External, Some(r)) => {
            let c = Vec3::from_fn(|i, _| 0.5 * (r.min_m[i] + r.max_m[i]));
            let d = (c - parent_from_cam.translation.vector).norm();
            if d.is_finite() && d > 0.0 {
                d
            } else {
                EXTERNAL_RANGE_M
            }
        }
        (CameraKind::External, None) => EXTERNAL_RANGE_M,
    }
}

/// Where each covariance parameter's column of `J` comes from.
#[derive(Debug, Clone, Copy)]
enum Column {
    /// Pose parameter `k` of [`POSE_PARAMS`].
    Pose(usize),
    /// Lens parameter `k` of the model's parameter order.
    Lens(usize),
}

/// The covariance's parameters as columns of `J`, after checking the
/// uncertainty against the lens model.
fn columns(
    camera: &str,
    model: &CameraModel,
    unc: &Uncertainty,
) -> Result<(Vec<Column>, DMatrix<f64>), ProjUncError> {
    let names = model.lens.param_names();
    unc.check(names)
        .map_err(|(field, message)| ProjUncError::BadUncertainty {
            camera: camera.to_string(),
            field,
            message,
        })?;
    let cols = unc
        .covariance
        .params
        .iter()
        .map(|p| {
            POSE_PARAMS
                .iter()
                .position(|q| q == p)
                .map(Column::Pose)
                .or_else(|| names.iter().position(|q| q == p).map(Column::Lens))
        })
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| ProjUncError::BadUncertainty {
            camera: camera.to_string(),
            field: "covariance.params".into(),
            message: "a parameter is not in the model".into(),
        })?;
    Ok((cols, unc.covariance.to_matrix()))
}

/// The point of pixel `uv` at range `r`, in the parent frame; `None` where
/// the pixel does not unproject.
pub fn parent_point(
    model: &CameraModel,
    parent_from_cam: &Iso3,
    uv: &Vector2<f64>,
    range_m: f64,
) -> Option<Vec3> {
    let ray = model.unproject(uv).ok()?;
    Some(parent_from_cam * nalgebra::Point3::from(ray * range_m)).map(|p| p.coords)
}

/// `J = du/dtheta` (eq. P1-P4) at the fixed parent point `p_parent`, one
/// column per entry of `cols`; `None` where the point does not project.
fn jacobian(
    model: &CameraModel,
    parent_from_cam: &Iso3,
    p_parent: &Vec3,
    cols: &[Column],
) -> Option<nalgebra::Matrix2xX<f64>> {
    let r_pc: Matrix3<f64> = *parent_from_cam.rotation.to_rotation_matrix().matrix();
    let a = p_parent - parent_from_cam.translation.vector;
    let p_cam = r_pc.transpose() * a;
    let (_, d_point, d_params) = model.project_with_jacobians(&p_cam)?;
    let d_dt: Matrix2x3<f64> = d_point * (-r_pc.transpose() * 1e-3);
    let d_phi: Matrix2x3<f64> = d_point * (r_pc.transpose() * skew(&a) * 1f64.to_radians());
    let mut j = nalgebra::Matrix2xX::<f64>::zeros(cols.len());
    for (c, col) in cols.iter().enumerate() {
        let v = match *col {
            Column::Pose(k) if k < 3 => d_dt.column(k).into_owned(),
            Column::Pose(k) => d_phi.column(k - 3).into_owned(),
            Column::Lens(k) => d_params.column(k).into_owned(),
        };
        j.set_column(c, &v);
    }
    Some(j)
}

/// `Sigma_u = J Sigma J^T` (eq. P2), symmetrised.
fn propagate(j: &nalgebra::Matrix2xX<f64>, sigma: &DMatrix<f64>) -> Matrix2<f64> {
    let m = j * sigma * j.transpose();
    let m = Matrix2::new(m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]);
    (m + m.transpose()) * 0.5
}

/// The largest eigenvalue's square root of a symmetric 2x2 covariance, px.
pub fn worst_sigma(c: &Matrix2<f64>) -> f64 {
    let (a, b, d) = (c[(0, 0)], c[(0, 1)], c[(1, 1)]);
    let half = 0.5 * (a + d);
    let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    (half + disc).max(0.0).sqrt()
}

/// The analytic `J = du/dtheta` at pixel `uv`, range `range_m` (eq.
/// P1-P4), columns in the covariance's parameter order. `None` where the
/// pixel does not unproject or its point does not project back.
pub fn pixel_jacobian(
    model: &CameraModel,
    parent_from_cam: &Iso3,
    unc: &Uncertainty,
    uv: &Vector2<f64>,
    range_m: f64,
) -> Option<nalgebra::Matrix2xX<f64>> {
    let (cols, _) = columns("", model, unc).ok()?;
    let p = parent_point(model, parent_from_cam, uv, range_m)?;
    jacobian(model, parent_from_cam, &p, &cols)
}

/// The 2x2 covariance (px^2) of the pixel `uv` of the point at range
/// `range_m` held fixed in the parent frame (eq. P2). `None` where the
/// pixel does not unproject, its point does not project back, or the
/// uncertainty does not fit the model.
pub fn pixel_covariance(
    model: &CameraModel,
    parent_from_cam: &Iso3,
    unc: &Uncertainty,
    uv: &Vector2<f64>,
    range_m: f64,
) -> Option<Matrix2<f64>> {
    let (cols, sigma) = columns("", model, unc).ok()?;
    let p = parent_point(model, parent_from_cam, uv, range_m)?;
    Some(propagate(
        &jacobian(model, parent_from_cam, &p, &cols)?,
        &sigma,
    ))
}

/// The projection uncertainty of camera `camera` over its image at range
/// `range_m`, on a grid of at most `step_px` spacing covering the image
/// corner to corner (module docs).
pub fn projection_uncertainty(
    camera: &str,
    model: &CameraModel,
    parent_from_cam: &Iso3,
    unc: &Uncertainty,
    range_m: f64,
    step_px: f64,
) -> Result<UncertaintyMap, ProjUncError> {
    if !(range_m.is_finite() && range_m > 0.0) {
        return Err(ProjUncError::BadRange {
            camera: camera.to_string(),
            range_m,
        });
    }
    if !(step_px.is_finite() && step_px >= 1.0) {
        return Err(ProjUncError::BadStep {
            camera: camera.to_string(),
            step_px,
        });
    }
    let (cols_of, sigma) = columns(camera, model, unc)?;
    let n_of = |size: u32| ((f64::from(size) - 1.0) / step_px).ceil().max(1.0) as usize + 1;
    let (cols, rows) = (n_of(model.width), n_of(model.height));
    let mut map = UncertaintyMap {
        range_m,
        step_px,
        cols,
        rows,
        resolution: [model.width, model.height],
        sigma_px: Vec::with_capacity(cols * rows),
        covariance: Vec::with_capacity(cols * rows),
        median_px: f64::NAN,
        worst_px: f64::NAN,
        worst_at: [f64::NAN; 2],
    };
    for row in 0..rows {
        for col in 0..cols {
            let [u, v] = map.pixel(col, row);
            let c = parent_point(model, parent_from_cam, &Vector2::new(u, v), range_m)
                .and_then(|p| jacobian(model, parent_from_cam, &p, &cols_of))
                .map(|j| propagate(&j, &sigma));
            map.sigma_px.push(c.as_ref().map_or(f64::NAN, worst_sigma));
            map.covariance.push(c);
        }
    }
    summarise(camera, map)
}

/// Fills the median, the worst and where it is.
fn summarise(camera: &str, mut map: UncertaintyMap) -> Result<UncertaintyMap, ProjUncError> {
    let mut finite = map.finite_sigmas();
    if finite.is_empty() {
        return Err(ProjUncError::NoValidPixel {
            camera: camera.to_string(),
        });
    }
    finite.sort_by(f64::total_cmp);
    let n = finite.len();
    map.median_px = if n % 2 == 1 {
        finite[n / 2]
    } else {
        0.5 * (finite[n / 2 - 1] + finite[n / 2])
    };
    let (k, worst) = map
        .sigma_px
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_finite())
        .fold((0, f64::NEG_INFINITY), |(bk, bs), (k, &s)| {
            if s > bs { (k, s) } else { (bk, bs) }
        });
    map.worst_px = worst;
    map.worst_at = map.pixel(k % map.cols, k / map.cols);
    Ok(map)
}

/// A bundle camera's map and the figure it is judged against.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraUncertainty {
    /// Camera.
    pub camera: String,
    /// The map at the camera's range.
    pub map: UncertaintyMap,
    /// The bundle's residual RMS of the camera (2-D, px): what the map is
    /// judged against (the report's "corner noise" is this / sqrt 2 per axis).
    pub residual_rms_px: Option<f64>,
}

impl CameraUncertainty {
    /// The fraction of the image whose sigma exceeds the residual RMS.
    pub fn fraction_over_rms(&self) -> Option<f64> {
        self.residual_rms_px.map(|n| self.map.fraction_over(n))
    }
}

/// What a bundle says about one camera's projection uncertainty.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraMap {
    /// The map.
    Map(Box<CameraUncertainty>),
    /// The camera is unsolved (nominal values): no map.
    Unsolved,
    /// The bundle has no uncertainty for the camera.
    NoUncertainty,
}

/// The map of bundle camera `name` at `range_m` (default:
/// [`default_range_m`]), on a [`DEFAULT_STEP_PX`] grid. Call after
/// [`Bundle::load`] / [`Bundle::validate`] against `rig`.
pub fn camera_map(
    bundle: &Bundle,
    rig: &Rig,
    name: &str,
    range_m: Option<f64>,
) -> Result<CameraMap, ProjUncError> {
    let bc = bundle.camera(name).ok_or_else(|| ProjUncError::Camera {
        camera: name.to_string(),
        message: "not in the bundle".into(),
    })?;
    if bc.status == CameraStatus::Unsolved {
        return Ok(CameraMap::Unsolved);
    }
    let Some(unc) = &bc.uncertainty else {
        return Ok(CameraMap::NoUncertainty);
    };
    let cam = bundle
        .calibrated_camera(rig, name)
        .map_err(|e| ProjUncError::Camera {
            camera: name.to_string(),
            message: e.to_string(),
        })?;
    let range = range_m.unwrap_or_else(|| {
        default_range_m(cam.kind, &cam.parent_from_cam, rig.catch_region.as_ref())
    });
    let map = projection_uncertainty(
        name,
        &cam.model,
        &cam.parent_from_cam,
        unc,
        range,
        DEFAULT_STEP_PX,
    )?;
    Ok(CameraMap::Map(Box::new(CameraUncertainty {
        camera: name.to_string(),
        map,
        residual_rms_px: bc.residuals.as_ref().map(|r| r.rms_px),
    })))
}

/// The maps of every solved bundle camera with an uncertainty, in bundle
/// order, at each camera's default range.
pub fn bundle_maps(bundle: &Bundle, rig: &Rig) -> Result<Vec<CameraUncertainty>, ProjUncError> {
    let mut out = Vec::new();
    for c in &bundle.cameras {
        if let CameraMap::Map(m) = camera_map(bundle, rig, &c.name, None)? {
            out.push(*m);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
