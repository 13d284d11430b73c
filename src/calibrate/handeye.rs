//! Closed-form hand-eye calibration, `A X = X B` (the initialisation of the
//! kinematic bundle adjustment, issue 5).
//!
//! # Eye-in-hand (camera on the tool, board fixed in the world)
//!
//! Per view `i` the robot gives `base_from_tool_i` (forward kinematics) and
//! the camera gives `cam_from_board_i` (PnP, [`crate::calibrate::pnp`]). The unknowns are
//! `X = tool_from_cam` and the constant `base_from_board`:
//!
//! ```text
//! base_from_board = base_from_tool_i * X * cam_from_board_i      (every i)
//! A_ij X = X B_ij,   A_ij = base_from_tool_i^-1 base_from_tool_j  (tool_i_from_tool_j)
//!                    B_ij = cam_from_board_i cam_from_board_j^-1  (cam_i_from_cam_j)
//! ```
//!
//! Rotation: `R_A R_X = R_X R_B`, so the rotation axes satisfy
//! `axis(A) = R_X axis(B)` and the angles agree; translation:
//! `(R_A - I) t_X = R_X t_B - t_A` (linear once `R_X` is known).
//!
//! # Eye-to-hand (camera fixed in the world, board on the tool)
//!
//! Then `base_from_tool_i * tool_from_board = base_from_cam * cam_from_board_i`,
//! i.e. `tool_from_board = tool_from_base_i * base_from_cam * cam_from_board_i`:
//! the eye-in-hand problem with the ROBOT poses inverted (`tool_from_base_i =
//! base_from_tool_i^-1`; the camera poses are used as they are). The solved
//! `X` is `base_from_cam` and the constant is `tool_from_board`
//! ([`solve_eye_to_hand`]). This is the substitution OpenCV documents for
//! `calibrateHandEye`.
//!
//! # Methods ([`HandEyeMethod`])
//!
//! * Tsai-Lenz (1989): modified Rodrigues vectors `p = 2 sin(theta/2) axis`;
//!   `[p_A + p_B]x p' = p_B - p_A` in least squares gives the Rodrigues-Gibbs
//!   vector `p' = tan(theta_X/2) axis_X` (singular only for a 180 deg `R_X`).
//! * Park-Martin (1994): `alpha = log R_A = R_X log R_B = R_X beta`; `R_X =
//!   (M^T M)^-1/2 M^T` with `M = sum beta alpha^T`, computed as the orthogonal
//!   Procrustes solution `V U^T` of `M = U S V^T` (same matrix, det fixed).
//! * Daniilidis (1999): unit dual quaternions; `a x = x b` is linear in the
//!   8 components of `x` (eq. 31, 6 rows per pair), the stacked system has a
//!   2-D null space and the unit / orthogonality constraints (eqs. 34-35)
//!   pick the solution. Rotation and translation together.
//!
//! Tsai-Lenz and Park-Martin share the translation step (linear least squares
//! over all kept pairs, both orientations of each pair by default: see
//! [`PairOrientation`]; [`PairOrientation::JFromI`] reproduces OpenCV).
//!
//! # Motion pairs
//!
//! All pairs `i < j` are used by default ([`PairSelection::AllPairs`]): the
//! result does not depend on the order the views were captured in, pairs of
//! far-apart views carry the large rotations the solution needs, and with
//! `n` views there are `n (n-1)/2` equations instead of `n - 1` (their noise
//! is correlated, which a closed-form start tolerates). Pairs are discarded
//! when the robot's relative rotation is below
//! [`HandEyeOptions::min_rotation_deg`] (the axis is noise), when either
//! relative rotation is above [`HandEyeOptions::max_rotation_deg`] (near 180
//! deg the axis sign and the quaternion sign flip: the failure OpenCV users
//! hit), or when the robot's and the camera's rotation angles disagree by more
//! than [`HandEyeOptions::max_angle_mismatch_deg`] (one of the two poses is
//! wrong). [`PairReport`] says how many were kept and why the rest went.
//!
//! # Observability
//!
//! The rotation is fixed by two pairs with non-parallel axes. With the kept
//! pairs' unit rotation axes `u_k` (robot side), [`Observability::axis_spread`]
//! are the singular values of the stacked axes over `sqrt(n)` (square roots
//! of the eigenvalues of `mean u u^T`). The second one near 0 means all
//! rotations are about one axis: the rotation about it and the translation
//! along it are unobservable ([`HandEyeError::AllRotationsAboutOneAxis`]).
//! The third one small means the axes lie in a plane: no motion rotates about
//! its normal (a warning names that axis in the tool frame).

use nalgebra::{DMatrix, Matrix3, Quaternion, UnitQuaternion};

use nalgebra::{DVector, Matrix3x6, Point3, Vector2, Vector6};

use crate::calibrate::solver::{BlockProblem, Residual, SolverError};
use crate::geometry::{Iso3, Mat3, Vec3, closest_rotation, perturbation_jacobian, skew};

/// A closed-form `A X = X B` solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HandEyeMethod {
    /// Tsai and Lenz, IEEE T-RA 1989.
    TsaiLenz,
    /// Park and Martin, IEEE T-RA 1994.
    ParkMartin,
    /// Daniilidis, IJRR 1999 (dual quaternions).
    Daniilidis,
}

impl HandEyeMethod {
    /// All methods.
    pub const ALL: [HandEyeMethod; 3] = [
        HandEyeMethod::TsaiLenz,
        HandEyeMethod::ParkMartin,
        HandEyeMethod::Daniilidis,
    ];

    /// A short name (`tsai`, `park`, `daniilidis`).
    pub fn name(self) -> &'static str {
        match self {
            HandEyeMethod::TsaiLenz => "tsai",
            HandEyeMethod::ParkMartin => "park",
            HandEyeMethod::Daniilidis => "daniilidis",
        }
    }
}

impl std::fmt::Display for HandEyeMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which view pairs form the motions `A_ij, B_ij`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PairSelection {
    /// Every pair `i < j` (the default; see the module docs).
    #[default]
    AllPairs,
    /// Consecutive views `(i, i+1)` only.
    Consecutive,
}

/// Which way round each pair's motion is written in the translation step of
/// Tsai-Lenz and Park-Martin. With exact data all give the same `X`; with
/// noise the least-squares translation weighs the equation of `A_ij` and
/// that of `A_ji = A_ij^-1` differently, because the residual of the reversed
/// equation carries the rotation inconsistency times the other view's lever
/// arm. The rotation steps and Daniilidis' system (eq. 31: the reversed
/// pair's rows are the same rows negated) do not depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PairOrientation {
    /// Both `A_ij` and `A_ji` (the default): the result does not depend on
    /// the order of the views.
    #[default]
    Both,
    /// `A_ij = tool_i_from_tool_j`, `B_ij = cam_i_from_cam_j`.
    IFromJ,
    /// `A_ij = tool_j_from_tool_i`, `B_ij = cam_j_from_cam_i`: OpenCV's
    /// `calibrateHandEye` (`Hg[j]^-1 Hg[i]`, `Hc[j] Hc[i]^-1`).
    JFromI,
}

/// Settings of the hand-eye solvers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandEyeOptions {
    /// Which pairs to form.
    pub pairs: PairSelection,
    /// Which way round the pairs enter the equations.
    pub orientation: PairOrientation,
    /// Pairs whose robot rotation is below this (deg) are discarded.
    pub min_rotation_deg: f64,
    /// Pairs whose robot or camera rotation is above this (deg) are discarded.
    pub max_rotation_deg: f64,
    /// Pairs whose robot and camera rotation angles differ by more (deg) are
    /// discarded (`A` and `B` are similar matrices: equal angles).
    pub max_angle_mismatch_deg: f64,
    /// Below this second axis spread the solve fails
    /// ([`HandEyeError::AllRotationsAboutOneAxis`]).
    pub min_axis_spread: f64,
    /// Below this axis spread a warning is issued.
    pub warn_axis_spread: f64,
}

impl Default for HandEyeOptions {
    fn default() -> Self {
        Self {
            pairs: PairSelection::AllPairs,
            orientation: PairOrientation::Both,
            min_rotation_deg: 5.0,
            max_rotation_deg: 170.0,
            max_angle_mismatch_deg: 3.0,
            min_axis_spread: 0.02,
            warn_axis_spread: 0.1,
        }
    }
}

/// One relative motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionPair {
    /// First view.
    pub i: usize,
    /// Second view.
    pub j: usize,
    /// `A_ij` (robot side; `tool_i_from_tool_j` for eye-in-hand).
    pub a: Iso3,
    /// `B_ij = cam_i_from_cam_j`.
    pub b: Iso3,
}

/// Why a pair was discarded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairRejection {
    /// The robot's relative rotation is below `min_rotation_deg`.
    SmallRotation,
    /// A relative rotation is above `max_rotation_deg` (near a half turn).
    NearHalfTurn,
    /// The robot's and the camera's rotation angles disagree.
    AngleMismatch,
}

/// A discarded pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RejectedPair {
    /// First view.
    pub i: usize,
    /// Second view.
    pub j: usize,
    /// Why.
    pub reason: PairRejection,
    /// The robot's relative rotation angle (deg).
    pub robot_angle_deg: f64,
    /// The camera's relative rotation angle (deg).
    pub camera_angle_deg: f64,
}

/// How the motion pairs were chosen.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PairReport {
    /// Pairs formed.
    pub considered: usize,
    /// Pairs kept.
    pub kept: usize,
    /// The discarded pairs with their reasons.
    pub rejected: Vec<RejectedPair>,
}

impl PairReport {
    /// How many pairs were discarded for `reason`.
    pub fn count(&self, reason: PairRejection) -> usize {
        self.rejected.iter().filter(|r| r.reason == reason).count()
    }

    /// One line: kept and discarded counts with the reasons.
    pub fn summary(&self) -> String {
        format!(
            "{} of {} motion pairs kept; discarded: {} with rotation below the minimum, {} near a half turn, {} whose robot and camera rotation angles disagree",
            self.kept,
            self.considered,
            self.count(PairRejection::SmallRotation),
            self.count(PairRejection::NearHalfTurn),
            self.count(PairRejection::AngleMismatch)
        )
    }
}

/// How well the kept motions constrain `X`.
#[derive(Debug, Clone, PartialEq)]
pub struct Observability {
    /// Singular values (descending) of the stacked unit rotation axes of the
    /// kept pairs (robot side) over `sqrt(n)`; each in `[0, 1]`.
    pub axis_spread: [f64; 3],
    /// The unit axis (robot-side frame, see [`Observability::frame`]) that
    /// the motions rotate about least (the smallest singular vector).
    pub weakest_axis: Vec3,
    /// Smallest eigenvalue of `mean (R_A - I)^T (R_A - I)` over the kept
    /// pairs: how well the translation step is conditioned (0 = a direction
    /// of `t_X` is unobservable; the largest possible value is 4).
    pub translation_conditioning: f64,
    /// The frame the axes are expressed in (`tool` for eye-in-hand, `base`
    /// for eye-to-hand).
    pub frame: &'static str,
    /// Human-readable warnings naming the missing motion.
    pub warnings: Vec<String>,
}

/// Spread of the board's pose in the constant frame across the views.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseScatter {
    /// `sqrt(mean |t_i - mean t|^2)` (m).
    pub position_rms_m: f64,
    /// Largest `|t_i - mean t|` (m).
    pub position_max_m: f64,
    /// RMS rotation of each view's pose from the mean rotation (deg).
    pub rotation_rms_deg: f64,
    /// Largest rotation from the mean rotation (deg).
    pub rotation_max_deg: f64,
}

/// How well `A X = X B` holds over the kept pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairResidual {
    /// Mean rotation of `(A X)^-1 X B` (deg).
    pub rotation_mean_deg: f64,
    /// Largest such rotation (deg).
    pub rotation_max_deg: f64,
    /// Mean translation difference of `A X` and `X B` (m).
    pub translation_mean_m: f64,
    /// Largest such difference (m).
    pub translation_max_m: f64,
}

/// An eye-in-hand solution.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeSolution {
    /// The method used.
    pub method: HandEyeMethod,
    /// `X`: the camera's pose in the tool frame (the notes' `T_tool_cam`).
    pub tool_from_cam: Iso3,
    /// The board in the robot base: mean of `base_from_tool_i X cam_from_board_i`.
    pub base_from_board: Iso3,
    /// Spread of `base_from_tool_i X cam_from_board_i` across the views.
    pub board_scatter: PoseScatter,
    /// `A X = X B` residuals over the kept pairs.
    pub residual: PairResidual,
    /// Pair selection.
    pub pairs: PairReport,
    /// Observability of the motions.
    pub observability: Observability,
}

/// An eye-to-hand solution (camera fixed in the world, board on the tool).
#[derive(Debug, Clone, PartialEq)]
pub struct EyeToHandSolution {
    /// The method used.
    pub method: HandEyeMethod,
    /// The camera's pose in the robot base (`X` of the inverted problem).
    pub base_from_cam: Iso3,
    /// The board's pose in the tool: mean of
    /// `tool_from_base_i base_from_cam cam_from_board_i`.
    pub tool_from_board: Iso3,
    /// Spread of `tool_from_base_i base_from_cam cam_from_board_i`.
    pub board_scatter: PoseScatter,
    /// `A X = X B` residuals over the kept pairs.
    pub residual: PairResidual,
    /// Pair selection.
    pub pairs: PairReport,
    /// Observability of the motions (axes in the base frame).
    pub observability: Observability,
}

/// Why a hand-eye solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HandEyeError {
    /// Robot and camera pose lists differ in length.
    #[error("{robot} robot poses but {camera} camera poses: one of each per view is needed")]
    LengthMismatch {
        /// Robot poses.
        robot: usize,
        /// Camera poses.
        camera: usize,
    },
    /// Fewer than 3 views (2 motions need 3 poses).
    #[error("hand-eye calibration needs at least 3 views, got {got}")]
    TooFewViews {
        /// Views given.
        got: usize,
    },
    /// A pose has a NaN or infinite number.
    #[error("{which} pose of view {index} is not finite")]
    NonFinite {
        /// `robot` or `camera`.
        which: &'static str,
        /// The view.
        index: usize,
    },
    /// Fewer than 2 usable motion pairs.
    #[error("fewer than 2 usable motion pairs: {summary}")]
    TooFewPairs {
        /// Usable pairs.
        kept: usize,
        /// [`PairReport::summary`].
        summary: String,
    },
    /// Degenerate motion: every relative rotation is about (nearly) one axis.
    #[error(
        "degenerate motion: all rotations about one axis ([{:.3}, {:.3}, {:.3}] in the {frame} frame, axis spread {spread:.4}); the rotation of X about it and its translation along it are unobservable: add views rotated about a different axis",
        axis[0], axis[1], axis[2]
    )]
    AllRotationsAboutOneAxis {
        /// The common axis (unit, robot-side frame).
        axis: [f64; 3],
        /// The frame the axis is expressed in.
        frame: &'static str,
        /// The second singular value of the stacked axes over sqrt(n).
        spread: f64,
    },
    /// The nonlinear refinement failed.
    #[error("hand-eye refinement failed: {0}")]
    Refinement(#[source] crate::calibrate::solver::SolverError),
    /// A numerical step failed (e.g. a singular system from bad data).
    #[error("{method} hand-eye solve failed: {what}")]
    Numerical {
        /// The method.
        method: HandEyeMethod,
        /// What failed.
        what: String,
    },
}

fn finite(iso: &Iso3) -> bool {
    iso.translation.vector.iter().all(|v| v.is_finite())
        && iso.rotation.coords.iter().all(|v| v.is_finite())
}

/// Forms the motion pairs from per-view robot poses (`robot_i`, e.g.
/// `base_from_tool_i`) and camera poses (`cam_from_board_i`), keeping those
/// that pass the rotation checks (see the module docs).
pub fn motion_pairs(
    robot: &[Iso3],
    cam_from_board: &[Iso3],
    opts: &HandEyeOptions,
) -> Result<(Vec<MotionPair>, PairReport), HandEyeError> {
    if robot.len() != cam_from_board.len() {
        return Err(HandEyeError::LengthMismatch {
            robot: robot.len(),
            camera: cam_from_board.len(),
        });
    }
    if robot.len() < 3 {
        return Err(HandEyeError::TooFewViews { got: robot.len() });
    }
    for (index, (r, c)) in robot.iter().zip(cam_from_board).enumerate() {
        if !finite(r) {
            return Err(HandEyeError::NonFinite {
                which: "robot",
                index,
            });
        }
        if !finite(c) {
            return Err(HandEyeError::NonFinite {
                which: "camera",
                index,
            });
        }
    }
    let n = robot.len();
    let index_pairs: Vec<(usize, usize)> = match opts.pairs {
        PairSelection::AllPairs => (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect(),
        PairSelection::Consecutive => (0..n - 1).map(|i| (i, i + 1)).collect(),
    };
    let mut report = PairReport {
        considered: index_pairs.len(),
        ..PairReport::default()
    };
    let mut kept = Vec::new();
    for (i, j) in index_pairs {
        let a = robot[i].inverse() * robot[j];
        let b = cam_from_board[i] * cam_from_board[j].inverse();
        let (ra, rb) = (
            a.rotation.angle().to_degrees(),
            b.rotation.angle().to_degrees(),
        );
        let reason = if ra.max(rb) > opts.max_rotation_deg {
            Some(PairRejection::NearHalfTurn)
        } else if ra < opts.min_rotation_deg {
            Some(PairRejection::SmallRotation)
        } else if (ra - rb).abs() > opts.max_angle_mismatch_deg {
            Some(PairRejection::AngleMismatch)
        } else {
            None
        };
        match reason {
            Some(reason) => report.rejected.push(RejectedPair {
                i,
                j,
                reason,
                robot_angle_deg: ra,
                camera_angle_deg: rb,
            }),
            None => kept.push(MotionPair { i, j, a, b }),
        }
    }
    report.kept = kept.len();
    if kept.len() < 2 {
        return Err(HandEyeError::TooFewPairs {
            kept: kept.len(),
            summary: report.summary(),
        });
    }
    Ok((kept, report))
}

/// Axis spread and translation conditioning of the kept pairs (see the
/// module docs); errors when all rotations are about one axis.
pub fn observability(
    pairs: &[MotionPair],
    frame: &'static str,
    opts: &HandEyeOptions,
) -> Result<Observability, HandEyeError> {
    let n = pairs.len().max(1) as f64;
    let mut scatter = Mat3::zeros();
    let mut tinfo = Mat3::zeros();
    for p in pairs {
        if let Some((axis, _)) = p.a.rotation.axis_angle() {
            scatter += axis.into_inner() * axis.into_inner().transpose();
        }
        let m = p.a.rotation.to_rotation_matrix().into_inner() - Mat3::identity();
        tinfo += m.transpose() * m;
    }
    let eig = (scatter / n).symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
    let spread = order.map(|k| eig.eigenvalues[k].max(0.0).sqrt());
    let dominant = eig.eigenvectors.column(order[0]).into_owned();
    let weakest = eig.eigenvectors.column(order[2]).into_owned();
    if spread[1] < opts.min_axis_spread {
        return Err(HandEyeError::AllRotationsAboutOneAxis {
            axis: [dominant.x, dominant.y, dominant.z],
            frame,
            spread: spread[1],
        });
    }
    let translation_conditioning = (tinfo / n)
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut warnings = Vec::new();
    if spread[1] < opts.warn_axis_spread {
        warnings.push(format!(
            "the rotations are nearly all about one axis ([{:.3}, {:.3}, {:.3}] in the {frame} frame, axis spread {:.3}): the rotation of X about it and its translation along it are poorly determined; add views rotated about other axes",
            dominant.x, dominant.y, dominant.z, spread[1]
        ));
    } else if spread[2] < opts.warn_axis_spread {
        warnings.push(format!(
            "no rotation about the {frame} axis [{:.3}, {:.3}, {:.3}] (axis spread {:.3}): every motion rotates about axes nearly perpendicular to it; add views rotated about it",
            weakest.x, weakest.y, weakest.z, spread[2]
        ));
    }
    Ok(Observability {
        axis_spread: spread,
        weakest_axis: weakest,
        translation_conditioning,
        frame,
        warnings,
    })
}

fn rot3(q: &UnitQuaternion<f64>) -> Mat3 {
    q.to_rotation_matrix().into_inner()
}

/// Translation of `X` given its rotation: least squares of
/// `(R_A - I) t = R_X t_B - t_A` over the pairs.
fn solve_translation(
    pairs: &[MotionPair],
    rx: &UnitQuaternion<f64>,
    method: HandEyeMethod,
) -> Result<Vec3, HandEyeError> {
    let mut lhs = Mat3::zeros();
    let mut rhs = Vec3::zeros();
    for p in pairs {
        let m = rot3(&p.a.rotation) - Mat3::identity();
        let r = rx * p.b.translation.vector - p.a.translation.vector;
        lhs += m.transpose() * m;
        rhs += m.transpose() * r;
    }
    lhs.cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| HandEyeError::Numerical {
            method,
            what: "the translation system is singular (all rotations about one axis?)".into(),
        })
}

/// `q` with a non-negative scalar part (the same rotation).
fn canonical(q: &UnitQuaternion<f64>) -> Quaternion<f64> {
    let q = *q.quaternion();
    if q.w < 0.0 { -q } else { q }
}

/// Tsai-Lenz rotation (module docs).
fn tsai_rotation(pairs: &[MotionPair]) -> Result<UnitQuaternion<f64>, HandEyeError> {
    let mut lhs = Mat3::zeros();
    let mut rhs = Vec3::zeros();
    for p in pairs {
        // 2 * vector part of a w >= 0 unit quaternion = 2 sin(theta/2) axis.
        let pa = canonical(&p.a.rotation).imag() * 2.0;
        let pb = canonical(&p.b.rotation).imag() * 2.0;
        let s = skew(&(pa + pb));
        lhs += s.transpose() * s;
        rhs += s.transpose() * (pb - pa);
    }
    let gibbs = lhs
        .cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| HandEyeError::Numerical {
            method: HandEyeMethod::TsaiLenz,
            what: "the rotation system is singular".into(),
        })?;
    let norm = gibbs.norm();
    if norm < 1e-300 {
        return Ok(UnitQuaternion::identity());
    }
    // p' = tan(theta/2) axis.
    let angle = 2.0 * norm.atan();
    Ok(UnitQuaternion::from_scaled_axis(gibbs / norm * angle))
}

/// Park-Martin rotation (module docs).
fn park_rotation(pairs: &[MotionPair]) -> Result<UnitQuaternion<f64>, HandEyeError> {
    let mut m = Mat3::zeros();
    for p in pairs {
        let alpha = p.a.rotation.scaled_axis();
        let beta = p.b.rotation.scaled_axis();
        m += beta * alpha.transpose();
    }
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(HandEyeError::Numerical {
            method: HandEyeMethod::ParkMartin,
            what: "the SVD of M failed".into(),
        });
    };
    let v = v_t.transpose();
    let mut d = Mat3::identity();
    if (v * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = v * d * u.transpose();
    Ok(UnitQuaternion::from_rotation_matrix(&closest_rotation(&r)))
}

/// Daniilidis dual-quaternion solution (module docs): `X` directly.
fn daniilidis(pairs: &[MotionPair]) -> Result<Iso3, HandEyeError> {
    let fail = |what: &str| HandEyeError::Numerical {
        method: HandEyeMethod::Daniilidis,
        what: what.into(),
    };
    // Daniilidis' eq. 31, 6 rows per pair, unknowns [q0, q, q'0, q'] and
    // a, b, a', b' the vector parts of the motions' dual quaternions:
    //   [a - b    [a + b]x    0      0      ]
    //   [a' - b'  [a' + b']x  a - b  [a + b]x]
    // (the vector part of a x - x b = 0 without the terms in (a0 - b0) and
    // (a'0 - b'0), which vanish for exact data: the paper's system).
    let mut t = DMatrix::<f64>::zeros(6 * pairs.len(), 8);
    for (k, p) in pairs.iter().enumerate() {
        // Same sign convention on both sides (w >= 0): needed for a x = x b.
        let qa = canonical(&p.a.rotation);
        let qb = canonical(&p.b.rotation);
        let qa_d = Quaternion::from_imag(p.a.translation.vector) * qa * 0.5;
        let qb_d = Quaternion::from_imag(p.b.translation.vector) * qb * 0.5;
        let (a, b) = (qa.imag(), qb.imag());
        let (ad, bd) = (qa_d.imag(), qb_d.imag());
        let r0 = 6 * k;
        t.view_mut((r0, 0), (3, 1)).copy_from(&(a - b));
        t.view_mut((r0, 1), (3, 3)).copy_from(&skew(&(a + b)));
        t.view_mut((r0 + 3, 0), (3, 1)).copy_from(&(ad - bd));
        t.view_mut((r0 + 3, 1), (3, 3)).copy_from(&skew(&(ad + bd)));
        t.view_mut((r0 + 3, 4), (3, 1)).copy_from(&(a - b));
        t.view_mut((r0 + 3, 5), (3, 3)).copy_from(&skew(&(a + b)));
    }
    if t.nrows() < 8 {
        return Err(fail("too few equations"));
    }
    let svd = t.svd(false, true);
    let v_t = svd.v_t.ok_or_else(|| fail("the SVD failed"))?;
    let sv = &svd.singular_values;
    let mut idx: Vec<usize> = (0..sv.len()).collect();
    idx.sort_by(|&a, &b| sv[a].total_cmp(&sv[b]));
    if idx.len() < 8 {
        return Err(fail("too few equations"));
    }
    let v1 = v_t.row(idx[0]).transpose();
    let v2 = v_t.row(idx[1]).transpose();
    let (u1, w1) = (v1.fixed_rows::<4>(0), v1.fixed_rows::<4>(4));
    let (u2, w2) = (v2.fixed_rows::<4>(0), v2.fixed_rows::<4>(4));
    // x = l1 v1 + l2 v2 with |real|^2 = 1 and real . dual = 0:
    // the second is the quadratic form l^T Q l = 0, the first l^T P l = 1.
    let qf = nalgebra::Matrix2::new(
        u1.dot(&w1),
        0.5 * (u1.dot(&w2) + u2.dot(&w1)),
        0.5 * (u1.dot(&w2) + u2.dot(&w1)),
        u2.dot(&w2),
    );
    let pf = nalgebra::Matrix2::new(u1.dot(&u1), u1.dot(&u2), u1.dot(&u2), u2.dot(&u2));
    let eig = qf.symmetric_eigen();
    let (hi, lo) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let (e_hi, e_lo) = (eig.eigenvalues[hi], eig.eigenvalues[lo]);
    let (w_hi, w_lo) = (
        eig.eigenvectors.column(hi).into_owned(),
        eig.eigenvectors.column(lo).into_owned(),
    );
    let candidates: Vec<nalgebra::Vector2<f64>> = if e_hi >= 0.0 && e_lo <= 0.0 {
        let (a, b) = ((-e_lo).sqrt(), e_hi.sqrt());
        vec![w_hi * a + w_lo * b, w_hi * a - w_lo * b]
    } else if e_hi.abs() < e_lo.abs() {
        // Noise made Q definite: the nearest null direction.
        vec![w_hi]
    } else {
        vec![w_lo]
    };
    // Of the two roots, the true one has a non-vanishing real part (the
    // other is the spurious null vector (0, q)).
    let best = candidates
        .iter()
        .filter(|l| l.norm() > 0.0)
        .map(|l| {
            let l = l.normalize();
            (l, (l.transpose() * pf * l)[0])
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| fail("no root of the constraint"))?;
    let (l, val) = best;
    if val.is_nan() || val <= 1e-12 {
        return Err(fail("the null space has no unit rotation part"));
    }
    let s = 1.0 / val.sqrt();
    let real = (u1 * l[0] + u2 * l[1]) * s;
    let dual = (w1 * l[0] + w2 * l[1]) * s;
    let qr = Quaternion::new(real[0], real[1], real[2], real[3]);
    let qd = Quaternion::new(dual[0], dual[1], dual[2], dual[3]);
    let rot = UnitQuaternion::from_quaternion(qr);
    // t = 2 q_d q_r^*.
    let tq = qd * qr.conjugate() * 2.0;
    let trans = tq.imag() / qr.norm_squared();
    Ok(Iso3::from_parts(nalgebra::Translation3::from(trans), rot))
}

/// The pairs written the way `orientation` asks (`pairs` as formed by
/// [`motion_pairs`], i.e. `IFromJ`).
fn oriented(pairs: &[MotionPair], orientation: PairOrientation) -> Vec<MotionPair> {
    let flip = |p: &MotionPair| MotionPair {
        i: p.j,
        j: p.i,
        a: p.a.inverse(),
        b: p.b.inverse(),
    };
    match orientation {
        PairOrientation::IFromJ => pairs.to_vec(),
        PairOrientation::JFromI => pairs.iter().map(flip).collect(),
        PairOrientation::Both => pairs.iter().flat_map(|p| [*p, flip(p)]).collect(),
    }
}

/// `X` from the kept pairs (as formed by [`motion_pairs`]) with one method,
/// the pairs written as `orientation` says (no selection, no checks: see
/// [`solve_eye_in_hand`]).
pub fn solve_pairs(
    pairs: &[MotionPair],
    method: HandEyeMethod,
    orientation: PairOrientation,
) -> Result<Iso3, HandEyeError> {
    let pairs = &oriented(pairs, orientation);
    let rot = match method {
        HandEyeMethod::TsaiLenz => tsai_rotation(pairs)?,
        HandEyeMethod::ParkMartin => park_rotation(pairs)?,
        HandEyeMethod::Daniilidis => return daniilidis(pairs),
    };
    let t = solve_translation(pairs, &rot, method)?;
    Ok(Iso3::from_parts(nalgebra::Translation3::from(t), rot))
}

/// The mean of poses (translation mean, chordal rotation mean) and their
/// scatter about it.
pub fn mean_pose(poses: &[Iso3]) -> (Iso3, PoseScatter) {
    let n = poses.len().max(1) as f64;
    let tmean = poses
        .iter()
        .fold(Vec3::zeros(), |a, p| a + p.translation.vector)
        / n;
    let rsum = poses
        .iter()
        .fold(Matrix3::zeros(), |a, p| a + rot3(&p.rotation));
    let rmean = UnitQuaternion::from_rotation_matrix(&closest_rotation(&rsum));
    let mean = Iso3::from_parts(nalgebra::Translation3::from(tmean), rmean);
    let (mut p2, mut pmax, mut r2, mut rmax) = (0.0, 0.0f64, 0.0, 0.0f64);
    for p in poses {
        let d = (p.translation.vector - tmean).norm();
        let a = (rmean.inverse() * p.rotation).angle().to_degrees();
        p2 += d * d;
        pmax = pmax.max(d);
        r2 += a * a;
        rmax = rmax.max(a);
    }
    (
        mean,
        PoseScatter {
            position_rms_m: (p2 / n).sqrt(),
            position_max_m: pmax,
            rotation_rms_deg: (r2 / n).sqrt(),
            rotation_max_deg: rmax,
        },
    )
}

/// The constant pose `robot_i X cam_from_board_i` (e.g. `base_from_board`
/// for eye-in-hand), averaged over the views, with its scatter: the figure
/// to compare with OpenCV's target-in-base scatter.
pub fn board_in_robot_frame(
    robot: &[Iso3],
    cam_from_board: &[Iso3],
    x: &Iso3,
) -> (Iso3, PoseScatter) {
    let per_view: Vec<Iso3> = robot
        .iter()
        .zip(cam_from_board)
        .map(|(r, c)| r * x * c)
        .collect();
    mean_pose(&per_view)
}

/// `A X = X B` residuals of `x` over `pairs`.
pub fn pair_residual(pairs: &[MotionPair], x: &Iso3) -> PairResidual {
    let n = pairs.len().max(1) as f64;
    let mut out = PairResidual {
        rotation_mean_deg: 0.0,
        rotation_max_deg: 0.0,
        translation_mean_m: 0.0,
        translation_max_m: 0.0,
    };
    for p in pairs {
        let ax = p.a * x;
        let xb = x * p.b;
        let r = (ax.rotation.inverse() * xb.rotation).angle().to_degrees();
        let t = (ax.translation.vector - xb.translation.vector).norm();
        out.rotation_mean_deg += r / n;
        out.translation_mean_m += t / n;
        out.rotation_max_deg = out.rotation_max_deg.max(r);
        out.translation_max_m = out.translation_max_m.max(t);
    }
    out
}

/// The shared core: `const = robot_i X cam_from_board_i`.
#[allow(clippy::type_complexity)]
fn solve_core(
    robot: &[Iso3],
    cam_from_board: &[Iso3],
    method: HandEyeMethod,
    opts: &HandEyeOptions,
    frame: &'static str,
) -> Result<
    (
        Iso3,
        Iso3,
        PoseScatter,
        PairResidual,
        PairReport,
        Observability,
    ),
    HandEyeError,
> {
    let (pairs, report) = motion_pairs(robot, cam_from_board, opts)?;
    let obs = observability(&pairs, frame, opts)?;
    let x = solve_pairs(&pairs, method, opts.orientation)?;
    if !finite(&x) {
        return Err(HandEyeError::Numerical {
            method,
            what: "the solution is not finite".into(),
        });
    }
    let (constant, scatter) = board_in_robot_frame(robot, cam_from_board, &x);
    let residual = pair_residual(&pairs, &x);
    Ok((x, constant, scatter, residual, report, obs))
}

/// Eye-in-hand hand-eye calibration: `tool_from_cam` and `base_from_board`
/// from per-view `base_from_tool` (robot forward kinematics) and
/// `cam_from_board` (PnP). See the module docs for the pairs and checks.
pub fn solve_eye_in_hand(
    base_from_tool: &[Iso3],
    cam_from_board: &[Iso3],
    method: HandEyeMethod,
    opts: &HandEyeOptions,
) -> Result<HandEyeSolution, HandEyeError> {
    let (x, c, board_scatter, residual, pairs, observability) =
        solve_core(base_from_tool, cam_from_board, method, opts, "tool")?;
    Ok(HandEyeSolution {
        method,
        tool_from_cam: x,
        base_from_board: c,
        board_scatter,
        residual,
        pairs,
        observability,
    })
}

/// Eye-to-hand hand-eye calibration (camera fixed in the world, board on
/// the tool): `base_from_cam` and `tool_from_board` from per-view
/// `base_from_tool` and `cam_from_board`, by solving the eye-in-hand problem
/// with the robot poses inverted (`tool_from_base_i`; module docs).
pub fn solve_eye_to_hand(
    base_from_tool: &[Iso3],
    cam_from_board: &[Iso3],
    method: HandEyeMethod,
    opts: &HandEyeOptions,
) -> Result<EyeToHandSolution, HandEyeError> {
    let tool_from_base: Vec<Iso3> = base_from_tool.iter().map(|p| p.inverse()).collect();
    let (x, c, board_scatter, residual, pairs, observability) =
        solve_core(&tool_from_base, cam_from_board, method, opts, "base")?;
    Ok(EyeToHandSolution {
        method,
        base_from_cam: x,
        tool_from_board: c,
        board_scatter,
        residual,
        pairs,
        observability,
    })
}

/// A refined eye-in-hand solution.
#[derive(Debug, Clone, PartialEq)]
pub struct RefinedHandEye {
    /// `X = tool_from_cam`.
    pub tool_from_cam: Iso3,
    /// `Z = base_from_board`.
    pub base_from_board: Iso3,
    /// RMS distance between `base_from_tool_i X cam_from_board_i P` and
    /// `Z P` over every board point and view (m).
    pub rms_m: f64,
    /// Solver iterations.
    pub iterations: u64,
}

/// The point problem of [`refine_eye_in_hand`]: per view the robot pose
/// `a`, the board pose `b`, and the board points `p`.
struct Points<'a> {
    a: &'a [Iso3],
    b: &'a [Iso3],
    p: &'a [Vec3],
}

/// `(X, Z) = (tool_from_cam, base_from_board)`.
type PointsState = (Iso3, Iso3);

impl BlockProblem for Points<'_> {
    type State = PointsState;
    fn num_global(&self) -> usize {
        12
    }
    fn num_blocks(&self) -> usize {
        0
    }
    fn evaluate(
        &self,
        (x, z): &PointsState,
        jacobians: bool,
        sink: &mut dyn FnMut(&Residual<'_>),
    ) -> Result<(), SolverError> {
        const IDX: [usize; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];
        for (a, b) in self.a.iter().zip(self.b) {
            let ra = a.rotation.to_rotation_matrix();
            for p in self.p {
                let q_tool = x * (b * Point3::from(*p));
                let lhs = a * q_tool;
                let rhs = z * Point3::from(*p);
                let e = lhs - rhs;
                let mut jx = Matrix3x6::zeros();
                let mut jz = Matrix3x6::zeros();
                if jacobians {
                    jx = ra.matrix() * perturbation_jacobian(&q_tool.coords);
                    jz = -perturbation_jacobian(&rhs.coords);
                }
                // The 3-D residual as two 2-D ones: (x, y) and (z, 0).
                let mut c1 = [Vector2::zeros(); 12];
                let mut c2 = [Vector2::zeros(); 12];
                for k in 0..6 {
                    c1[k] = Vector2::new(jx[(0, k)], jx[(1, k)]);
                    c1[6 + k] = Vector2::new(jz[(0, k)], jz[(1, k)]);
                    c2[k] = Vector2::new(jx[(2, k)], 0.0);
                    c2[6 + k] = Vector2::new(jz[(2, k)], 0.0);
                }
                let (gi, g1, g2): (&[usize], &[Vector2<f64>], &[Vector2<f64>]) = if jacobians {
                    (&IDX, &c1, &c2)
                } else {
                    (&[], &[], &[])
                };
                sink(&Residual {
                    r: Vector2::new(e.x, e.y),
                    weight: 1.0,
                    global_index: gi,
                    global_jacobian: g1,
                    block: None,
                });
                sink(&Residual {
                    r: Vector2::new(e.z, 0.0),
                    weight: 1.0,
                    global_index: gi,
                    global_jacobian: g2,
                    block: None,
                });
            }
        }
        Ok(())
    }
    fn retract(&self, (x, z): &PointsState, g: &DVector<f64>, _: &[Vector6<f64>]) -> PointsState {
        (
            crate::geometry::perturb_left(x, &Vector6::from_fn(|k, _| g[k])),
            crate::geometry::perturb_left(z, &Vector6::from_fn(|k, _| g[6 + k])),
        )
    }
}

/// The robot-world hand-eye problem on points: `X` and `Z` minimising
/// `sum_i sum_j |base_from_tool_i X cam_from_board_i P_j - Z P_j|^2`, the
/// corner-position disagreement across views (what the target-in-base
/// scatter measures), from a closed-form start. Levenberg-Marquardt over
/// both poses' left perturbations ([`crate::calibrate::solver`]).
pub fn refine_eye_in_hand(
    base_from_tool: &[Iso3],
    cam_from_board: &[Iso3],
    board_points: &[Vec3],
    start: &HandEyeSolution,
) -> Result<RefinedHandEye, HandEyeError> {
    use crate::calibrate::solver::{LmOptions, solve};
    if base_from_tool.len() != cam_from_board.len() {
        return Err(HandEyeError::LengthMismatch {
            robot: base_from_tool.len(),
            camera: cam_from_board.len(),
        });
    }
    let problem = Points {
        a: base_from_tool,
        b: cam_from_board,
        p: board_points,
    };
    let n = (base_from_tool.len() * board_points.len()).max(1) as f64;
    let (rep, _) = solve(
        problem,
        (start.tool_from_cam, start.base_from_board),
        &LmOptions::default(),
    )
    .map_err(HandEyeError::Refinement)?;
    let (x, z) = rep.state;
    Ok(RefinedHandEye {
        tool_from_cam: x,
        base_from_board: z,
        rms_m: (2.0 * rep.final_cost / n).sqrt(),
        iterations: rep.iterations,
    })
}

#[cfg(test)]
mod tests;
