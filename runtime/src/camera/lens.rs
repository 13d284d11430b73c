//! What a lens (distortion) model is: the [`Lens`] trait every model file
//! implements (its names in one [`LensSpec`] table, its projection with
//! Jacobians, its inversion), the [`lens_models!`] macro that turns the list
//! of models in `camera/mod.rs` into [`LensModel`] and its dispatch, and the
//! public name tables and parsing of [`LensModel`].
//!
//! Adding a model: one new file implementing [`Lens`] plus one line in the
//! `lens_models!` list in `camera/mod.rs`; `MAX_PARAMS`, the names, the CLI
//! values and the dispatch follow.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Matrix2x3, SMatrix, Vector2};

use super::{CameraModel, LensModel, MAX_PARAMS};
use crate::geometry::Vec3;

/// A projected pixel with its Jacobians: `(pixel, d pixel / d p_cam,
/// d pixel / d params)`; parameter columns past `num_params` are zero.
pub(super) type Projection = (Vector2<f64>, Matrix2x3<f64>, SMatrix<f64, 2, MAX_PARAMS>);

/// The names and constants of one lens model: the single table every name
/// lookup (`name`, `param_names`, CLI values, error messages) reads.
#[derive(Debug)]
pub(super) struct LensSpec {
    /// The file (serde) name, e.g. `"brown-conrady"`.
    pub name: &'static str,
    /// The name users type on the command line, e.g. `"brown5"`.
    pub cli_name: &'static str,
    /// Other names accepted on the command line (the file name among them).
    pub cli_aliases: &'static [&'static str],
    /// All parameters: `fx, fy, cx, cy`, then the distortion (OpenCV order).
    pub param_names: &'static [&'static str],
    /// Distortion coefficients to hold at 0, in this order, when a fit with
    /// all of them free folds inside the image (highest order first).
    pub hold_order: &'static [&'static str],
    /// The radial variable named in fold errors (`"r"` or `"theta"`).
    pub radial_variable: &'static str,
    /// Largest value of the radial variable the model accepts (infinite if
    /// unbounded).
    pub radial_cap: f64,
}

/// One lens model's maths. Implemented by a unit struct per model file; the
/// functions read the parameters of `cam` (whose `lens` is this model).
pub(super) trait Lens {
    /// The model's names and constants.
    const SPEC: LensSpec;

    /// The radial coefficients in ascending order, fixed-size, and how many
    /// of them the model has (the rest are 0).
    fn radial_coeffs(cam: &CameraModel) -> ([f64; 4], usize);

    /// The distortion on the normalised plane: `(x/z, y/z) -> (x_d, y_d)`.
    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64>;

    /// Projects a finite point in the camera frame with analytic Jacobians,
    /// `None` where the model is not valid.
    fn project_with_jacobians(cam: &CameraModel, p_cam: &Vec3) -> Option<Projection>;

    /// The unit bearing whose distorted normalised point is `target`
    /// (`((u - cx) / fx, (v - cy) / fy)`), accepted only within `tol` there
    /// and in the invertible region; `None` otherwise.
    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3>;

    /// The angle from the optical axis (rad) of the ray at the fold of the
    /// radial mapping (`None`: it does not fold), for the field of view.
    fn fold_angle(fold: Option<f64>) -> f64;
}

/// Declares [`LensModel`] from the list of models (`Variant => Type`, each
/// `Type: Lens`) and generates its dispatch: one `match` per [`Lens`] item.
macro_rules! lens_models {
    (
        $(#[$enum_attr:meta])*
        pub enum LensModel {
            $( $(#[$attr:meta])* $variant:ident => $lens:ty, )+
        }
    ) => {
        $(#[$enum_attr])*
        pub enum LensModel {
            $( $(#[$attr])* $variant, )+
        }

        impl LensModel {
            /// Every lens model, in declaration order.
            pub const ALL: &'static [LensModel] = &[$(LensModel::$variant),+];

            /// The model's names and constants.
            const fn spec(self) -> &'static lens::LensSpec {
                match self {
                    $(LensModel::$variant => &<$lens as lens::Lens>::SPEC,)+
                }
            }

            fn radial_coeffs(self, cam: &CameraModel) -> ([f64; 4], usize) {
                match self {
                    $(LensModel::$variant => <$lens as lens::Lens>::radial_coeffs(cam),)+
                }
            }

            fn normalized_to_distorted(
                self,
                cam: &CameraModel,
                xn: &nalgebra::Vector2<f64>,
            ) -> nalgebra::Vector2<f64> {
                match self {
                    $(LensModel::$variant => {
                        <$lens as lens::Lens>::normalized_to_distorted(cam, xn)
                    })+
                }
            }

            fn project_with_jacobians(
                self,
                cam: &CameraModel,
                p_cam: &Vec3,
            ) -> Option<lens::Projection> {
                match self {
                    $(LensModel::$variant => {
                        <$lens as lens::Lens>::project_with_jacobians(cam, p_cam)
                    })+
                }
            }

            fn unproject(
                self,
                cam: &CameraModel,
                target: &nalgebra::Vector2<f64>,
                tol: f64,
            ) -> Option<Vec3> {
                match self {
                    $(LensModel::$variant => <$lens as lens::Lens>::unproject(cam, target, tol),)+
                }
            }

            fn fold_angle(self, fold: Option<f64>) -> f64 {
                match self {
                    $(LensModel::$variant => <$lens as lens::Lens>::fold_angle(fold),)+
                }
            }
        }
    };
}
pub(super) use lens_models;

/// The largest `num_params` over `models` (for `MAX_PARAMS`).
pub(super) const fn max_num_params(models: &[LensModel]) -> usize {
    let mut max = 0;
    let mut i = 0;
    while i < models.len() {
        let n = models[i].num_params();
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
}

impl LensModel {
    /// Number of distortion coefficients (5 for Brown-Conrady, 4 for
    /// Kannala-Brandt).
    pub const fn num_distortion(self) -> usize {
        self.num_params() - 4
    }

    /// Number of parameters: `fx, fy, cx, cy` plus the distortion.
    pub const fn num_params(self) -> usize {
        self.spec().param_names.len()
    }

    /// Names of the distortion coefficients in storage (OpenCV) order.
    pub fn distortion_names(self) -> &'static [&'static str] {
        &self.param_names()[4..]
    }

    /// Names of all parameters: `fx, fy, cx, cy`, then the distortion.
    pub fn param_names(self) -> &'static [&'static str] {
        self.spec().param_names
    }

    /// The file name of the model (`"brown-conrady"`, `"kannala-brandt"`).
    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// The name users type on the command line (`"brown5"`,
    /// `"kannala-brandt"`).
    pub fn cli_name(self) -> &'static str {
        self.spec().cli_name
    }

    /// Other names accepted on the command line.
    pub fn cli_aliases(self) -> &'static [&'static str] {
        self.spec().cli_aliases
    }

    /// Distortion coefficients to hold at 0, one more at a time in this
    /// order, when a fit with all of them free folds inside the image
    /// (Brown-Conrady `k3, k2`; Kannala-Brandt `k4, k3`).
    pub fn hold_order(self) -> &'static [&'static str] {
        self.spec().hold_order
    }

    /// The model called `s`: its file name, CLI name or an alias (exact).
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|m| {
            let spec = m.spec();
            spec.name == s || spec.cli_name == s || spec.cli_aliases.contains(&s)
        })
    }
}

impl fmt::Display for LensModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A string that names no lens model.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown lens model `{given}` (use {})", cli_names())]
pub struct UnknownLensModel {
    /// What was given.
    pub given: String,
}

/// The CLI names of every model, `"a or b"`.
fn cli_names() -> String {
    let names: Vec<&str> = LensModel::ALL.iter().map(|m| m.cli_name()).collect();
    names.join(" or ")
}

impl FromStr for LensModel {
    type Err = UnknownLensModel;

    /// Parses a file name, CLI name or alias (see [`LensModel::from_name`]).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s).ok_or_else(|| UnknownLensModel {
            given: s.to_string(),
        })
    }
}

#[cfg(feature = "clap")]
impl clap::ValueEnum for LensModel {
    fn value_variants<'a>() -> &'a [Self] {
        Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(
            clap::builder::PossibleValue::new(self.cli_name())
                .aliases(self.cli_aliases().iter().copied()),
        )
    }
}
