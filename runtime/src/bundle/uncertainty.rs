//! A camera's uncertainty in the frame of the values the bundle writes.
//!
//! The solver perturbs `cam_from_parent` on the left (`geometry::perturb_left`:
//! `R' = Exp(phi) R`, `t' = Exp(phi) t + rho`, in the camera's frame). A user
//! reads `parent_from_cam`, so the bundle writes the covariance of
//! `parent_from_cam`'s own numbers instead:
//!
//! - translation: `t' - t` of `parent_from_cam.translation_m`, in the parent
//!   frame, mm (`tx_mm`, `ty_mm`, `tz_mm`);
//! - rotation: the small rotation `phi_p` with `R_p' = Exp(phi_p) R_p`, about
//!   the parent frame's axes, deg (`rx_deg`, `ry_deg`, `rz_deg`);
//! - lens parameters in their own units (px for `fx`, `fy`, `cx`, `cy`;
//!   unitless distortion), named as the lens model names them.
//!
//! With `R = R_cam_from_parent`, to first order `delta t_p = -R^T rho` and
//! `phi_p = -R^T phi` (exactly, for the rotation), so the covariance maps
//! through `J = diag(-1e3 R^T, -(180/pi) R^T, I)` (eq. U1:
//! `Sigma_out = J Sigma_solver J^T`).

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, Matrix3};
use serde::{Deserialize, Serialize};

use crate::geometry::{Iso3, so3_log};

/// The names of the pose parameters in [`Covariance::params`], in order:
/// translation (mm) then rotation (deg), in the parent frame.
pub const POSE_PARAMS: [&str; 6] = ["tx_mm", "ty_mm", "tz_mm", "rx_deg", "ry_deg", "rz_deg"];

/// The frame a camera's pose uncertainty is written in.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum UncertaintyFrame {
    /// The camera's parent frame (`tool` or `world`), the frame of
    /// `parent_from_cam.translation_m`.
    #[default]
    Parent,
}

/// A covariance matrix with its parameters named.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Covariance {
    /// The parameter of each row and column: [`POSE_PARAMS`] (when the pose
    /// has an uncertainty), then lens parameter names.
    #[serde(serialize_with = "flow")]
    pub params: Vec<String>,
    /// Row-major, symmetric positive semi-definite, in the units of the
    /// parameters (mm, deg, px, unitless).
    #[serde(serialize_with = "flow_rows")]
    pub matrix: Vec<Vec<f64>>,
}

/// A sequence written on one line in YAML (`[a, b, c]`; plain in JSON).
fn flow<S: serde::Serializer, T: Serialize>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    serde_saphyr::FlowSeq(v).serialize(s)
}

/// A matrix written one row per line in YAML.
fn flow_rows<S: serde::Serializer>(m: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(m.len()))?;
    for row in m {
        seq.serialize_element(&serde_saphyr::FlowSeq(row))?;
    }
    seq.end()
}

/// An optional triple written on one line in YAML.
fn flow_opt<S: serde::Serializer>(v: &Option<[f64; 3]>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => s.serialize_some(&serde_saphyr::FlowSeq(v)),
        None => s.serialize_none(),
    }
}

impl Covariance {
    /// From a square matrix.
    pub fn from_matrix(params: Vec<String>, m: &DMatrix<f64>) -> Covariance {
        let matrix = (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect();
        Covariance { params, matrix }
    }

    /// The matrix (call after [`Uncertainty::check`]).
    pub fn to_matrix(&self) -> DMatrix<f64> {
        let n = self.params.len();
        DMatrix::from_fn(n, n, |i, j| {
            self.matrix
                .get(i)
                .and_then(|r| r.get(j))
                .copied()
                .unwrap_or(0.0)
        })
    }

    /// The index of parameter `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.params.iter().position(|p| p == name)
    }

    /// The sub-matrix of `names` (in that order), `None` if one is absent.
    pub fn sub(&self, names: &[&str]) -> Option<DMatrix<f64>> {
        let idx: Vec<usize> = names.iter().map(|n| self.index(n)).collect::<Option<_>>()?;
        let m = self.to_matrix();
        Some(DMatrix::from_fn(idx.len(), idx.len(), |i, j| {
            m[(idx[i], idx[j])]
        }))
    }
}

/// A camera's uncertainty: 1-sigma of its pose in the parent frame and of
/// its lens parameters, and their covariance (module docs: frames, units).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Uncertainty {
    /// The frame of the pose sigmas: always `parent`.
    pub frame: UncertaintyFrame,
    /// 1-sigma of `parent_from_cam.translation_m` per parent axis, mm
    /// (absent when the pose is exact by definition, e.g. the camera that
    /// defines the frame).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "flow_opt"
    )]
    pub translation_mm: Option<[f64; 3]>,
    /// 1-sigma of the rotation about each parent axis, deg.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "flow_opt"
    )]
    pub rotation_deg: Option<[f64; 3]>,
    /// 1-sigma of each lens parameter with an uncertainty, by the lens
    /// model's parameter names (`fx`, `k1`, ...).
    #[serde(default)]
    pub lens: BTreeMap<String, f64>,
    /// 1-sigma of the camera's time offset, s, when solved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_offset_s: Option<f64>,
    /// The covariance of the pose and lens parameters above; the sigmas are
    /// the square roots of its diagonal.
    pub covariance: Covariance,
}

/// A pose's 1-sigma per axis in the parent frame: translation (mm) and
/// rotation (deg), read from an [`Uncertainty`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseStd {
    /// Translation, mm, per parent axis.
    pub translation_mm: [f64; 3],
    /// Rotation, deg, about each parent axis.
    pub rotation_deg: [f64; 3],
}

impl PoseStd {
    /// Root sum of squares of the translation sigmas, mm.
    pub fn translation_norm_mm(&self) -> f64 {
        norm3(&self.translation_mm)
    }

    /// Root sum of squares of the rotation sigmas, deg.
    pub fn rotation_norm_deg(&self) -> f64 {
        norm3(&self.rotation_deg)
    }

    /// The largest translation sigma, mm.
    pub fn max_translation_mm(&self) -> f64 {
        self.translation_mm.iter().copied().fold(0.0, f64::max)
    }

    /// The largest rotation sigma, deg.
    pub fn max_rotation_deg(&self) -> f64 {
        self.rotation_deg.iter().copied().fold(0.0, f64::max)
    }
}

fn norm3(v: &[f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Where a camera's parameters sit in a solver's covariance.
#[derive(Debug, Clone, Default)]
pub struct SolverIndices<'a> {
    /// First index of the `cam_from_parent` left perturbation `(rho [m],
    /// phi [rad])`, if the pose was solved.
    pub pose: Option<usize>,
    /// Lens parameters `(name, index)`, in the model's order.
    pub lens: Vec<(&'a str, usize)>,
}

impl Uncertainty {
    /// From a solver's covariance (eq. U1): the pose block mapped into the
    /// parent frame of `parent_from_cam = cam_from_parent^-1`, the lens
    /// block as it is, their correlations kept.
    pub fn from_solver(
        cov: &DMatrix<f64>,
        at: &SolverIndices<'_>,
        cam_from_parent: &Iso3,
    ) -> Uncertainty {
        let mut rows: Vec<usize> = Vec::new();
        let mut params: Vec<String> = Vec::new();
        if let Some(i0) = at.pose {
            rows.extend(i0..i0 + 6);
            params.extend(POSE_PARAMS.iter().map(|s| s.to_string()));
        }
        for (name, i) in &at.lens {
            rows.push(*i);
            params.push(name.to_string());
        }
        let n = rows.len();
        let sel = DMatrix::from_fn(n, n, |i, j| cov[(rows[i], rows[j])]);
        let mut jac = DMatrix::<f64>::identity(n, n);
        if at.pose.is_some() {
            let rt: Matrix3<f64> = cam_from_parent
                .rotation
                .to_rotation_matrix()
                .matrix()
                .transpose();
            let deg = 180.0 / std::f64::consts::PI;
            jac.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-1e3 * rt));
            jac.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-deg * rt));
        }
        let out = &jac * sel * jac.transpose();
        let out = (&out + out.transpose()) * 0.5;
        Self::from_covariance(Covariance::from_matrix(params, &out))
    }

    /// From a covariance already in the bundle's frame and units: the
    /// sigmas are the square roots of its diagonal.
    pub fn from_covariance(covariance: Covariance) -> Uncertainty {
        let m = covariance.to_matrix();
        let sd = |i: usize| m[(i, i)].max(0.0).sqrt();
        let pose = covariance.index(POSE_PARAMS[0]);
        let lens = covariance
            .params
            .iter()
            .enumerate()
            .filter(|(_, p)| !POSE_PARAMS.contains(&p.as_str()))
            .map(|(i, p)| (p.clone(), sd(i)))
            .collect();
        Uncertainty {
            frame: UncertaintyFrame::Parent,
            translation_mm: pose.map(|i| [sd(i), sd(i + 1), sd(i + 2)]),
            rotation_deg: pose.map(|i| [sd(i + 3), sd(i + 4), sd(i + 5)]),
            lens,
            time_offset_s: None,
            covariance,
        }
    }

    /// The pose's 1-sigma in the parent frame, if it has one.
    pub fn pose_std(&self) -> Option<PoseStd> {
        Some(PoseStd {
            translation_mm: self.translation_mm?,
            rotation_deg: self.rotation_deg?,
        })
    }

    /// The 1-sigma of lens parameter `name`.
    pub fn lens_std(&self, name: &str) -> Option<f64> {
        self.lens.get(name).copied()
    }

    /// Checks the uncertainty of a camera whose lens has parameters
    /// `lens_names`: the frame, known and unique parameter names (all six
    /// pose parameters or none, first), a square, finite, symmetric, positive
    /// semi-definite matrix of the right size, and sigmas equal to the
    /// square roots of its diagonal. The error names the field at fault
    /// (relative to `uncertainty`).
    pub fn check(&self, lens_names: &[&str]) -> Result<(), (String, String)> {
        let c = &self.covariance;
        let err = |f: &str, m: String| Err((f.to_string(), m));
        let n = c.params.len();
        let pose_count = c
            .params
            .iter()
            .filter(|p| POSE_PARAMS.contains(&p.as_str()))
            .count();
        let has_pose = pose_count > 0;
        if has_pose && c.params[..6.min(n)] != POSE_PARAMS {
            return err(
                "covariance.params",
                format!("a pose block must be the first six parameters {POSE_PARAMS:?}"),
            );
        }
        for (i, p) in c.params.iter().enumerate() {
            let known = POSE_PARAMS.contains(&p.as_str()) || lens_names.contains(&p.as_str());
            if !known {
                return err(
                    &format!("covariance.params[{i}]"),
                    format!(
                        "`{p}` is neither a pose parameter nor one of the lens's {lens_names:?}"
                    ),
                );
            }
            if c.params[..i].contains(p) {
                return err(&format!("covariance.params[{i}]"), format!("`{p}` twice"));
            }
        }
        if c.matrix.len() != n || c.matrix.iter().any(|r| r.len() != n) {
            return err(
                "covariance.matrix",
                format!("must be {n}x{n}, one row and column per parameter"),
            );
        }
        let m = c.to_matrix();
        if m.iter().any(|v| !v.is_finite()) {
            return err("covariance.matrix", "holds a non-finite number".into());
        }
        check_psd(&m).or_else(|e| err("covariance.matrix", e))?;
        self.check_sigmas(&m, has_pose)
    }

    /// The written sigmas are the square roots of the diagonal.
    fn check_sigmas(&self, m: &DMatrix<f64>, has_pose: bool) -> Result<(), (String, String)> {
        let same = |s: f64, i: usize| (s - m[(i, i)].max(0.0).sqrt()).abs() <= 1e-6 * s.max(1e-12);
        let mut want: Vec<(String, Option<f64>, usize)> = Vec::new();
        for k in 0..3 {
            if has_pose {
                want.push((
                    format!("translation_mm[{k}]"),
                    self.translation_mm.map(|v| v[k]),
                    k,
                ));
                want.push((
                    format!("rotation_deg[{k}]"),
                    self.rotation_deg.map(|v| v[k]),
                    k + 3,
                ));
            }
        }
        for (name, s) in &self.lens {
            let Some(i) = self.covariance.index(name) else {
                return Err((format!("lens.{name}"), "not in covariance.params".into()));
            };
            want.push((format!("lens.{name}"), Some(*s), i));
        }
        if !has_pose && (self.translation_mm.is_some() || self.rotation_deg.is_some()) {
            return Err((
                "translation_mm".into(),
                "pose sigmas without a pose block in the covariance".into(),
            ));
        }
        for (field, s, i) in want {
            match s {
                Some(s) if s.is_finite() && same(s, i) => {}
                Some(s) => {
                    return Err((
                        field,
                        format!(
                            "{s} is not the square root of the covariance's diagonal ({})",
                            m[(i, i)].max(0.0).sqrt()
                        ),
                    ));
                }
                None => return Err((field, "missing: the covariance has a pose block".into())),
            }
        }
        Ok(())
    }
}

/// Symmetric (to 1e-9 of the largest diagonal) and positive semi-definite
/// (no eigenvalue below -1e-9 of the largest).
fn check_psd(m: &DMatrix<f64>) -> Result<(), String> {
    let scale = m
        .diagonal()
        .iter()
        .fold(0.0_f64, |a, v| a.max(v.abs()))
        .max(1e-300);
    let asym = (m - m.transpose()).amax();
    if asym > 1e-9 * scale {
        return Err(format!("not symmetric (largest |a_ij - a_ji| = {asym:e})"));
    }
    let eig = nalgebra::SymmetricEigen::new(m.clone());
    let (lo, hi) = eig
        .eigenvalues
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    if lo < -1e-9 * hi.max(scale) {
        return Err(format!(
            "not positive semi-definite (an eigenvalue is {lo:e})"
        ));
    }
    Ok(())
}

/// The change from pose `a` to pose `b` of the same `parent_from_cam`, in
/// the bundle's pose parameters ([`POSE_PARAMS`]): `t_b - t_a` (mm) and
/// `Log(R_b R_a^T)` (deg).
pub fn pose_change(a: &Iso3, b: &Iso3) -> [f64; 6] {
    let dt = (b.translation.vector - a.translation.vector) * 1e3;
    let phi = so3_log(&(b.rotation * a.rotation.inverse())).map(f64::to_degrees);
    [dt.x, dt.y, dt.z, phi.x, phi.y, phi.z]
}

/// The squared Mahalanobis distance `d^T S^+ d` of a change `d` under a
/// covariance `S`, with the pseudo-inverse over the eigenvalues above
/// 1e-12 of the largest, and that rank (the chi-square degrees of freedom).
pub fn mahalanobis_squared(d: &DVector<f64>, s: &DMatrix<f64>) -> (f64, usize) {
    let eig = nalgebra::SymmetricEigen::new((s + s.transpose()) * 0.5);
    let top = eig.eigenvalues.iter().fold(0.0_f64, |a, v| a.max(*v));
    let mut d2 = 0.0;
    let mut rank = 0;
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > 1e-12 * top && top > 0.0 {
            let proj = eig.eigenvectors.column(k).dot(d);
            d2 += proj * proj / l;
            rank += 1;
        }
    }
    (d2, rank)
}
