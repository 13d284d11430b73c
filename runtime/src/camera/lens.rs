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

use super::{CameraError, CameraModel, LensModel, MAX_PARAMS};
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
    /// Distortion coefficients a fit may start from (each tried with a
    /// sweep of focal lengths); the first is the identity where the model
    /// has one.
    pub starts: &'static [&'static [f64]],
    /// Whether the first start is the pinhole (so Zhang's closed form on
    /// homographies gives a start too).
    pub pinhole_start: bool,
    /// Standard deviation of a weak Gaussian prior around 0 on every
    /// distortion coefficient, for models whose coefficients trade off
    /// against each other (0: none). OpenCV's rational model has one: its
    /// numerator and denominator nearly cancel, leaving directions no
    /// corner set pins (mrcal regularises its distortions alike).
    pub regularisation: f64,
}

/// One lens model's maths. Implemented by a unit struct per model file; the
/// functions read the parameters of `cam` (whose `lens` is this model).
pub(super) trait Lens {
    /// The model's names and constants.
    const SPEC: LensSpec;

    /// The distortion on the normalised plane: `(x/z, y/z) -> (x_d, y_d)`.
    fn normalized_to_distorted(cam: &CameraModel, xn: &Vector2<f64>) -> Vector2<f64>;

    /// Projects a finite point in the camera frame with analytic Jacobians,
    /// `None` where the model is not valid.
    fn project_with_jacobians(cam: &CameraModel, p_cam: &Vec3) -> Option<Projection>;

    /// The unit bearing whose distorted normalised point is `target`
    /// (`((u - cx) / fx, (v - cy) / fy)`), accepted only within `tol` there
    /// and in the invertible region; `None` otherwise.
    fn unproject(cam: &CameraModel, target: &Vector2<f64>, tol: f64) -> Option<Vec3>;

    /// Checks that the model images one to one (each distorted radius the
    /// image of exactly one ray, along every radial line) out to the
    /// distorted normalised radius `needed`; the error names where it folds.
    fn one_to_one_to(cam: &CameraModel, needed: f64) -> Result<(), CameraError>;

    /// The largest angle from the optical axis (rad) the model images (at
    /// its fold or its cap), for the field of view.
    fn max_angle(cam: &CameraModel) -> f64;

    /// A coefficient outside the model's range, as `(name, value, range)`
    /// (the closed-form models' `alpha`, `xi`, `beta`); `None`: in range.
    fn out_of_range(_cam: &CameraModel) -> Option<(&'static str, f64, &'static str)> {
        None
    }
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

            fn one_to_one_to(self, cam: &CameraModel, needed: f64) -> Result<(), CameraError> {
                match self {
                    $(LensModel::$variant => <$lens as lens::Lens>::one_to_one_to(cam, needed),)+
                }
            }

            fn max_angle(self, cam: &CameraModel) -> f64 {
                match self {
                    $(LensModel::$variant => <$lens as lens::Lens>::max_angle(cam),)+
                }
            }

            fn out_of_range(
                self,
                cam: &CameraModel,
            ) -> Option<(&'static str, f64, &'static str)> {
                match self {
                    $(LensModel::$variant => <$lens as lens::Lens>::out_of_range(cam),)+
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

    /// Distortion coefficients a fit may start from (see [`LensSpec`]).
    pub fn starts(self) -> &'static [&'static [f64]] {
        self.spec().starts
    }

    /// The sigma of the weak prior around 0 on the distortion coefficients
    /// (see [`LensSpec`]; 0: none).
    pub fn regularisation(self) -> f64 {
        self.spec().regularisation
    }

    /// Whether [`LensModel::starts`]`[0]` is the pinhole.
    pub fn pinhole_start(self) -> bool {
        self.spec().pinhole_start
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

/// The CLI names of every model, `"a, b or c"`.
fn cli_names() -> String {
    let names: Vec<&str> = LensModel::ALL.iter().map(|m| m.cli_name()).collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.join(""),
    }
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
