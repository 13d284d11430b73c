//! Closed-form hand-eye calibration, `A X = X B` (the initialisation of the
//! kinematic bundle adjustment, issue 5).
//!
//! # Eye-in-hand (camera on the tool, board fixed in the world)
//!
//! Per view `i` the robot gives `base_from_tool_i` (forward kinematics) and
//! the camera gives `cam_from_board_i` (PnP, [`crate::pnp`]). The unknowns are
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

use crate::geometry::{Iso3, Mat3, Vec3, closest_rotation, skew};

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
    Refinement(String),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{iso_from_rotvec, iso_from_row_major_4x4, pose_distance};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn truth_x() -> Iso3 {
        iso_from_rotvec(&Vec3::new(0.1, -0.2, 1.6), &Vec3::new(0.047, 0.009, -0.036))
    }

    fn truth_board() -> Iso3 {
        iso_from_rotvec(&Vec3::new(3.1, 0.05, 0.0), &Vec3::new(0.55, -0.1, 0.02))
    }

    /// Robot poses around a working point with rotations up to ~35 deg about
    /// random axes.
    fn robot_poses(n: usize, rng: &mut ChaCha8Rng) -> Vec<Iso3> {
        let centre = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
        (0..n)
            .map(|_| {
                let w = Vec3::new(
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                );
                let t = Vec3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.05..0.05),
                );
                iso_from_rotvec(&Vec3::zeros(), &t) * centre * iso_from_rotvec(&w, &Vec3::zeros())
            })
            .collect()
    }

    fn cams_for(robot: &[Iso3], x: &Iso3, board: &Iso3) -> Vec<Iso3> {
        robot
            .iter()
            .map(|r| x.inverse() * r.inverse() * board)
            .collect()
    }

    /// Noise-free data: every method recovers X and base_from_board to 1e-9
    /// (m and rad), for all-pairs and consecutive pairs.
    #[test]
    fn noise_free_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let robot = robot_poses(12, &mut rng);
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        for pairs in [PairSelection::AllPairs, PairSelection::Consecutive] {
            let opts = HandEyeOptions {
                pairs,
                ..HandEyeOptions::default()
            };
            for method in HandEyeMethod::ALL {
                let sol = solve_eye_in_hand(&robot, &cams, method, &opts).unwrap();
                let (deg, m) = pose_distance(&sol.tool_from_cam, &truth_x());
                let (bdeg, bm) = pose_distance(&sol.base_from_board, &truth_board());
                println!(
                    "{method} {pairs:?}: X {deg:.1e} deg {m:.1e} m; board {bdeg:.1e} deg {bm:.1e} m; {}",
                    sol.pairs.summary()
                );
                assert!(
                    m < 1e-9 && deg.to_radians() < 1e-9,
                    "{method}: {m} m {deg} deg"
                );
                assert!(
                    bm < 1e-9 && bdeg.to_radians() < 1e-9,
                    "{method}: {bm} m {bdeg} deg"
                );
                assert!(sol.board_scatter.position_rms_m < 1e-9);
                assert!(sol.observability.warnings.is_empty());
            }
        }
    }

    /// The point refinement converges to the truth on noise-free data
    /// from a start 3 deg and 1 cm off.
    #[test]
    fn point_refinement_recovers_the_truth_from_a_perturbed_start() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let robot = robot_poses(12, &mut rng);
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        let mut start = solve_eye_in_hand(
            &robot,
            &cams,
            HandEyeMethod::ParkMartin,
            &HandEyeOptions::default(),
        )
        .unwrap();
        // Knock the start off by 3 deg / 1 cm.
        start.tool_from_cam *=
            iso_from_rotvec(&Vec3::new(0.05, 0.0, 0.0), &Vec3::new(0.01, 0.0, 0.0));
        let pts: Vec<Vec3> = (0..12)
            .map(|i| Vec3::new((i % 4) as f64 * 0.03, (i / 4) as f64 * 0.03, 0.0))
            .collect();
        let r = refine_eye_in_hand(&robot, &cams, &pts, &start).unwrap();
        let (deg, m) = pose_distance(&r.tool_from_cam, &truth_x());
        let (bdeg, bm) = pose_distance(&r.base_from_board, &truth_board());
        assert!(deg < 1e-7 && m < 1e-9, "{deg} deg {m} m");
        assert!(bdeg < 1e-7 && bm < 1e-9, "{bdeg} deg {bm} m");
        assert!(r.rms_m < 1e-9);
    }

    /// Eye-to-hand: camera in the world, board on the tool; exact on
    /// noise-free data.
    #[test]
    fn eye_to_hand_noise_free_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let robot = robot_poses(10, &mut rng);
        let base_from_cam = iso_from_rotvec(&Vec3::new(2.0, 0.3, -0.4), &Vec3::new(1.2, 0.3, 0.8));
        let tool_from_board =
            iso_from_rotvec(&Vec3::new(0.0, 0.1, 0.7), &Vec3::new(0.01, -0.02, 0.12));
        let cams: Vec<Iso3> = robot
            .iter()
            .map(|r| base_from_cam.inverse() * r * tool_from_board)
            .collect();
        for method in HandEyeMethod::ALL {
            let sol = solve_eye_to_hand(&robot, &cams, method, &HandEyeOptions::default()).unwrap();
            let (deg, m) = pose_distance(&sol.base_from_cam, &base_from_cam);
            let (bdeg, bm) = pose_distance(&sol.tool_from_board, &tool_from_board);
            assert!(
                m < 1e-9 && deg.to_radians() < 1e-9,
                "{method}: {m} m {deg} deg"
            );
            assert!(
                bm < 1e-9 && bdeg.to_radians() < 1e-9,
                "{method}: {bm} m {bdeg} deg"
            );
            assert_eq!(sol.observability.frame, "base");
        }
    }

    /// Noisy data (15 views; PnP-like camera noise 0.1 deg / 0.5 mm per axis,
    /// robot noise 0.01 deg / 0.05 mm), 40 seeded trials: the RMS error of X
    /// stays below 3 sigma_view / sqrt(views) for every method, sigma_view
    /// being one view's total camera noise (sqrt 3 x 0.1 deg, sqrt 3 x 0.5
    /// mm): 0.134 deg and 0.67 mm. (A closed form is not an efficient
    /// estimator; the bundle adjustment refines it.)
    #[test]
    fn noisy_within_bound() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n_rot = Normal::new(0.0, 0.1f64.to_radians()).unwrap();
        let n_t = Normal::new(0.0, 0.5e-3).unwrap();
        let r_rot = Normal::new(0.0, 0.01f64.to_radians()).unwrap();
        let r_t = Normal::new(0.0, 0.05e-3).unwrap();
        let mut sums = [(0.0, 0.0, 0.0); 3];
        let trials = 40;
        for _ in 0..trials {
            let robot = robot_poses(15, &mut rng);
            let cams = cams_for(&robot, &truth_x(), &truth_board());
            let jitter = |p: &Iso3, nr: &Normal<f64>, nt: &Normal<f64>, rng: &mut ChaCha8Rng| {
                let w = Vec3::new(nr.sample(rng), nr.sample(rng), nr.sample(rng));
                let t = Vec3::new(nt.sample(rng), nt.sample(rng), nt.sample(rng));
                iso_from_rotvec(&w, &t) * p
            };
            let noisy_cams: Vec<Iso3> = cams
                .iter()
                .map(|c| jitter(c, &n_rot, &n_t, &mut rng))
                .collect();
            let noisy_robot: Vec<Iso3> = robot
                .iter()
                .map(|r| jitter(r, &r_rot, &r_t, &mut rng))
                .collect();
            for (k, method) in HandEyeMethod::ALL.iter().enumerate() {
                let sol = solve_eye_in_hand(
                    &noisy_robot,
                    &noisy_cams,
                    *method,
                    &HandEyeOptions::default(),
                )
                .unwrap();
                let (deg, m) = pose_distance(&sol.tool_from_cam, &truth_x());
                sums[k].0 += deg * deg;
                sums[k].1 += m * m;
                sums[k].2 += sol.board_scatter.position_rms_m;
            }
        }
        for (k, method) in HandEyeMethod::ALL.iter().enumerate() {
            let deg = (sums[k].0 / trials as f64).sqrt();
            let mm = (sums[k].1 / trials as f64).sqrt() * 1e3;
            println!(
                "{method}: RMS X error {deg:.4} deg, {mm:.3} mm; mean board scatter {:.3} mm",
                sums[k].2 / trials as f64 * 1e3
            );
        }
        for (k, method) in HandEyeMethod::ALL.iter().enumerate() {
            let deg = (sums[k].0 / trials as f64).sqrt();
            let mm = (sums[k].1 / trials as f64).sqrt() * 1e3;
            let views = 15f64.sqrt();
            let (deg_bound, mm_bound) = (
                3.0 * 3f64.sqrt() * 0.1 / views,
                3.0 * 3f64.sqrt() * 0.5 / views,
            );
            assert!(
                deg < deg_bound && mm < mm_bound,
                "{method}: {deg} deg {mm} mm"
            );
        }
    }

    /// Rotations all about the tool's z axis (a turntable-like motion): the
    /// named degeneracy, with the axis.
    #[test]
    fn rotations_about_one_axis_are_named() {
        let base = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
        let robot: Vec<Iso3> = (0..8)
            .map(|k| {
                let t = Vec3::new(0.02 * k as f64, -0.01 * k as f64, 0.0);
                iso_from_rotvec(&Vec3::zeros(), &t)
                    * base
                    * iso_from_rotvec(&Vec3::new(0.0, 0.0, 0.25 * k as f64), &Vec3::zeros())
            })
            .collect();
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        let err = solve_eye_in_hand(
            &robot,
            &cams,
            HandEyeMethod::ParkMartin,
            &HandEyeOptions::default(),
        )
        .unwrap_err();
        let msg = err.to_string();
        println!("{msg}");
        match err {
            HandEyeError::AllRotationsAboutOneAxis { axis, frame, .. } => {
                assert!(axis[2].abs() > 0.999, "{axis:?}");
                assert_eq!(frame, "tool");
            }
            other => panic!("wrong error {other:?}"),
        }
        assert!(msg.contains("all rotations about one axis"));
    }

    /// Axes confined to the tool's x-y plane: solvable, with a warning that
    /// names the missing rotation about z.
    #[test]
    fn planar_axes_warn_about_the_missing_rotation() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let base = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
        let robot: Vec<Iso3> = (0..8)
            .map(|_| {
                let w = Vec3::new(
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.6..0.6),
                    0.0,
                );
                base * iso_from_rotvec(&w, &Vec3::new(0.0, 0.0, rng.random_range(-0.05..0.05)))
            })
            .collect();
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        let sol = solve_eye_in_hand(
            &robot,
            &cams,
            HandEyeMethod::TsaiLenz,
            &HandEyeOptions::default(),
        )
        .unwrap();
        println!(
            "spread {:?}; {:?}",
            sol.observability.axis_spread, sol.observability.warnings
        );
        // Relative rotations of x-y rotations are not exactly in the plane,
        // but nearly: the weakest axis is the tool z.
        assert!(sol.observability.weakest_axis.z.abs() > 0.95);
        assert!(
            sol.observability
                .warnings
                .iter()
                .any(|w| w.contains("no rotation about the tool axis")),
            "{:?}",
            sol.observability.warnings
        );
        // Still solvable (the axes are not parallel).
        let (deg, m) = pose_distance(&sol.tool_from_cam, &truth_x());
        assert!(m < 1e-9 && deg < 1e-7);
    }

    /// Small motions and near-half-turn motions are discarded and counted;
    /// with nothing left the error says why.
    #[test]
    fn pair_selection_counts_and_errors() {
        let base = iso_from_rotvec(&Vec3::new(3.0, 0.0, 0.0), &Vec3::new(0.5, 0.0, 0.45));
        // Four views 1 deg apart: every pair is below 5 deg.
        let tiny: Vec<Iso3> = (0..4)
            .map(|k| {
                base * iso_from_rotvec(
                    &Vec3::new(0.0175 * k as f64 / 3.0, 0.01, 0.0),
                    &Vec3::zeros(),
                )
            })
            .collect();
        let cams = cams_for(&tiny, &truth_x(), &truth_board());
        match solve_eye_in_hand(
            &tiny,
            &cams,
            HandEyeMethod::TsaiLenz,
            &HandEyeOptions::default(),
        ) {
            Err(HandEyeError::TooFewPairs { kept, summary }) => {
                println!("{summary}");
                assert_eq!(kept, 0);
                assert!(summary.contains("6 with rotation below the minimum"));
            }
            other => panic!("expected TooFewPairs, got {other:?}"),
        }
        // Add views at ~175 deg from the first about other axes.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut robot = robot_poses(6, &mut rng);
        robot.push(robot[0] * iso_from_rotvec(&Vec3::new(0.0, 3.054, 0.0), &Vec3::zeros()));
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        let (pairs, report) = motion_pairs(&robot, &cams, &HandEyeOptions::default()).unwrap();
        println!("{}", report.summary());
        assert_eq!(report.considered, 21);
        assert!(report.count(PairRejection::NearHalfTurn) >= 1);
        assert!(
            report
                .rejected
                .iter()
                .any(|r| r.i == 0 && r.j == 6 && r.reason == PairRejection::NearHalfTurn)
        );
        assert_eq!(pairs.len() + report.rejected.len(), 21);
        // A corrupted camera pose (10 deg off) is caught by the angle check.
        let mut bad = cams_for(&robot, &truth_x(), &truth_board());
        bad[2] = iso_from_rotvec(&Vec3::new(0.0, 0.0, 0.1745), &Vec3::zeros()) * bad[2];
        let (_, report) = motion_pairs(&robot, &bad, &HandEyeOptions::default()).unwrap();
        assert!(
            report.count(PairRejection::AngleMismatch) >= 3,
            "{}",
            report.summary()
        );
    }

    #[test]
    fn bad_input_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let robot = robot_poses(5, &mut rng);
        let cams = cams_for(&robot, &truth_x(), &truth_board());
        let o = HandEyeOptions::default();
        let m = HandEyeMethod::ParkMartin;
        assert_eq!(
            solve_eye_in_hand(&robot[..4], &cams, m, &o).unwrap_err(),
            HandEyeError::LengthMismatch {
                robot: 4,
                camera: 5
            }
        );
        assert_eq!(
            solve_eye_in_hand(&robot[..2], &cams[..2], m, &o).unwrap_err(),
            HandEyeError::TooFewViews { got: 2 }
        );
        let mut nan = cams.clone();
        nan[1].translation.vector.x = f64::NAN;
        assert_eq!(
            solve_eye_in_hand(&robot, &nan, m, &o).unwrap_err(),
            HandEyeError::NonFinite {
                which: "camera",
                index: 1
            }
        );
    }

    // ---------------- real data: Franka Panda + RealSense, ChArUco ----------

    #[derive(serde::Deserialize)]
    struct FrankaPose {
        #[serde(rename = "O_T_EE")]
        o_t_ee: Vec<f64>,
        #[serde(rename = "T_cam_target_rvec")]
        rvec: Vec<[f64; 1]>,
        #[serde(rename = "T_cam_target_tvec")]
        tvec: Vec<[f64; 1]>,
    }

    const FRANKA: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/franka_handeye_charuco"
    );

    /// `(base_from_tool, cam_from_board)` of the 12 poses of one snapshot.
    fn franka_poses(snapshot: &str) -> (Vec<Iso3>, Vec<Iso3>) {
        let (mut robot, mut cams) = (Vec::new(), Vec::new());
        for k in 0..12 {
            let path = format!("{FRANKA}/{snapshot}/data/captured-data/pose_{k:02}/data.json");
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("missing real hand-eye data {path}: {e}"));
            let p: FrankaPose = serde_json::from_str(&text)
                .unwrap_or_else(|e| panic!("{path}: bad data.json: {e}"));
            let m: [f64; 16] = p
                .o_t_ee
                .as_slice()
                .try_into()
                .unwrap_or_else(|_| panic!("{path}: O_T_EE must have 16 numbers"));
            robot.push(iso_from_row_major_4x4(&m));
            assert!(
                p.rvec.len() == 3 && p.tvec.len() == 3,
                "{path}: rvec/tvec must be 3x1"
            );
            cams.push(iso_from_rotvec(
                &Vec3::new(p.rvec[0][0], p.rvec[1][0], p.rvec[2][0]),
                &Vec3::new(p.tvec[0][0], p.tvec[1][0], p.tvec[2][0]),
            ));
        }
        (robot, cams)
    }

    fn opencv_x(entry: &serde_json::Value) -> Iso3 {
        let num = |v: &serde_json::Value| v.as_f64().expect("number in opencv-reference.json");
        let r = &entry["R_cam2gripper"];
        let t = &entry["t_cam2gripper"];
        let m = Mat3::from_fn(|i, j| num(&r[i][j]));
        Iso3::from_parts(
            nalgebra::Translation3::new(num(&t[0]), num(&t[1]), num(&t[2])),
            UnitQuaternion::from_rotation_matrix(&closest_rotation(&m)),
        )
    }

    /// The real Franka set, both snapshots: Tsai-Lenz, Park-Martin and
    /// Daniilidis against OpenCV's calibrateHandEye (same stored poses), and
    /// the target-in-base scatter against OpenCV's.
    #[test]
    fn franka_real_data_matches_opencv() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/data/opencv-reference.json"
        );
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("missing OpenCV reference figures {path}: {e}"));
        let reference: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
        let fr = &reference["franka_handeye_charuco"];
        for (snapshot, key) in [
            ("poses_only_head", &fr["A_head_stored_target_poses"]),
            (
                "images_commit_0b9fe29",
                &fr["B_commit0b9fe29_images"]["handeye_from_stored_poses"],
            ),
        ] {
            let (robot, cams) = franka_poses(snapshot);
            // OpenCV's own X through our scatter: the same figure as theirs.
            let cv_park = opencv_x(&key["PARK"]);
            let (_, s) = board_in_robot_frame(&robot, &cams, &cv_park);
            let cv_scatter = key["PARK"]["target_in_base_pos_rms_dev_m"]
                .as_f64()
                .unwrap();
            println!(
                "{snapshot}: OpenCV PARK X through our scatter {:.4} mm (OpenCV reports {:.4} mm)",
                s.position_rms_m * 1e3,
                cv_scatter * 1e3
            );
            assert!((s.position_rms_m - cv_scatter).abs() < 1e-6);
            let configs = [
                (
                    "opencv-order",
                    PairSelection::AllPairs,
                    PairOrientation::JFromI,
                ),
                ("default", PairSelection::AllPairs, PairOrientation::Both),
                (
                    "consecutive",
                    PairSelection::Consecutive,
                    PairOrientation::Both,
                ),
            ];
            for (label, pairs, orientation) in configs {
                let opts = HandEyeOptions {
                    pairs,
                    orientation,
                    ..HandEyeOptions::default()
                };
                for (method, cv_name) in [
                    (HandEyeMethod::TsaiLenz, "TSAI"),
                    (HandEyeMethod::ParkMartin, "PARK"),
                    (HandEyeMethod::Daniilidis, "DANIILIDIS"),
                ] {
                    let sol = solve_eye_in_hand(&robot, &cams, method, &opts).unwrap();
                    let cv = opencv_x(&key[cv_name]);
                    let (deg, m) = pose_distance(&sol.tool_from_cam, &cv);
                    let t = sol.tool_from_cam.translation.vector;
                    let angle = sol.tool_from_cam.rotation.angle().to_degrees();
                    let axis = sol
                        .tool_from_cam
                        .rotation
                        .axis()
                        .map(|a| a.into_inner())
                        .unwrap_or_default();
                    let cv_sc = key[cv_name]["target_in_base_pos_rms_dev_m"]
                        .as_f64()
                        .unwrap();
                    println!(
                        "{snapshot} {label} {method}: t = ({:.5}, {:.5}, {:.5}) m, {angle:.2} deg about ({:.3}, {:.3}, {:.3}); vs OpenCV {cv_name}: {:.3} mm {:.3} deg; board scatter {:.3} mm RMS (OpenCV {:.3}), rot max {:.2} deg; AX=XB mean {:.3} deg {:.2} mm; {}; spread {:.3?}; warnings {:?}",
                        t.x,
                        t.y,
                        t.z,
                        axis.x,
                        axis.y,
                        axis.z,
                        m * 1e3,
                        deg,
                        sol.board_scatter.position_rms_m * 1e3,
                        cv_sc * 1e3,
                        sol.board_scatter.rotation_max_deg,
                        sol.residual.rotation_mean_deg,
                        sol.residual.translation_mean_m * 1e3,
                        sol.pairs.summary(),
                        sol.observability.axis_spread,
                        sol.observability.warnings,
                    );
                    match label {
                        // OpenCV's own pair order: Park-Martin is the same
                        // algorithm, so the same numbers.
                        "opencv-order" if method != HandEyeMethod::TsaiLenz => {
                            assert!(
                                m < 5e-5 && deg < 1e-3,
                                "{snapshot} {method}: {m} m {deg} deg"
                            );
                        }
                        "default" => {
                            // The issue's bound: within OpenCV's method
                            // spread (about 1.5 mm, 0.2 deg) of the same method.
                            assert!(
                                m < 1.5e-3 && deg < 0.25,
                                "{snapshot} {method}: {m} m {deg} deg"
                            );
                            assert!((angle - 92.0).abs() < 1.0, "{angle}");
                            assert!(sol.pairs.kept == 66 && sol.observability.warnings.is_empty());
                        }
                        _ => {}
                    }
                }
            }
        }
    }

    /// The whole initialisation on real data: OpenCV's ChArUco corners of the
    /// 12 Franka images -> our planar PnP with the RealSense factory
    /// intrinsics (compared with OpenCV's solvePnP poses of the same corners)
    /// -> our hand-eye (compared with OpenCV's calibrateHandEye on its poses).
    #[test]
    fn franka_charuco_corners_pnp_then_handeye() {
        use crate::camera::{CameraModel, LensModel};
        use crate::pnp::{PnpOptions, planar_pnp};
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/data/opencv-reference.json"
        );
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("missing OpenCV reference figures {path}: {e}"));
        let reference: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
        let b = &reference["franka_handeye_charuco"]["B_commit0b9fe29_images"];
        let num = |v: &serde_json::Value| v.as_f64().expect("number in opencv-reference.json");
        let k = &b["intrinsics_from_charuco"]["realsense_factory_K"];
        let dist: Vec<f64> = b["intrinsics_from_charuco"]["realsense_factory_dist"]
            .as_array()
            .expect("dist")
            .iter()
            .map(num)
            .collect();
        let cam = CameraModel::new(
            LensModel::BrownConrady,
            1280,
            720,
            num(&k[0][0]),
            num(&k[1][1]),
            num(&k[0][2]),
            num(&k[1][2]),
            &dist,
        )
        .expect("factory camera");
        // OpenCV's ChArUco corner id -> board point: ((x+1) s, (y+1) s, 0),
        // id = y (squares_x - 1) + x, squares_x = 5.
        let sq = num(&b["board"]["square_length"]);
        let sx = num(&b["board"]["board_size"][0]) as usize;
        let (robot, _) = franka_poses("images_commit_0b9fe29");
        let mut cams = Vec::new();
        let (mut worst_mm, mut worst_deg, mut worst_rms) = (0.0f64, 0.0f64, 0.0f64);
        for det in b["detections"].as_array().expect("detections") {
            let ids = det["charuco_ids"].as_array().expect("ids");
            let corners = det["charuco_corners"].as_array().expect("corners");
            let pts: Vec<Vec3> = ids
                .iter()
                .map(|id| {
                    let id = id.as_u64().expect("id") as usize;
                    Vec3::new(
                        ((id % (sx - 1)) + 1) as f64 * sq,
                        ((id / (sx - 1)) + 1) as f64 * sq,
                        0.0,
                    )
                })
                .collect();
            let px: Vec<nalgebra::Vector2<f64>> = corners
                .iter()
                .map(|c| nalgebra::Vector2::new(num(&c[0]), num(&c[1])))
                .collect();
            let sol = planar_pnp(&cam, &pts, &px, &PnpOptions::default()).expect("pnp");
            let (rv, tv) = (&det["rvec"], &det["tvec"]);
            let cv = iso_from_rotvec(
                &Vec3::new(num(&rv[0]), num(&rv[1]), num(&rv[2])),
                &Vec3::new(num(&tv[0]), num(&tv[1]), num(&tv[2])),
            );
            let (deg, m) = pose_distance(&sol.cam_from_board, &cv);
            worst_mm = worst_mm.max(m * 1e3);
            worst_deg = worst_deg.max(deg);
            // Signed: ours minus OpenCV's (ours must not be worse).
            worst_rms = worst_rms.max(sol.rms_px - num(&det["pnp_reproj_rms_px"]));
            println!(
                "{}: {:.2e} mm {:.2e} deg, rms {:.6} (OpenCV {:.6})",
                det["pose"],
                m * 1e3,
                deg,
                sol.rms_px,
                num(&det["pnp_reproj_rms_px"])
            );
            cams.push(sol.cam_from_board);
        }
        println!(
            "ChArUco PnP vs OpenCV solvePnP, 12 views: worst {worst_mm:.2e} mm, {worst_deg:.2e} deg, max (our rms - OpenCV rms) {worst_rms:.2e} px"
        );
        // OpenCV's corners and object points are float32 (1e-5 px rounding
        // at 1000 px) and its solver stops at its own tolerance: agreement to
        // 1 um, 1e-3 deg and 1e-5 px is the same minimum.
        assert!(worst_mm < 1e-3 && worst_deg < 1e-3 && worst_rms < 1e-5);
        let cv_he = &b["handeye_from_our_detection"];
        for (method, name) in [
            (HandEyeMethod::TsaiLenz, "TSAI"),
            (HandEyeMethod::ParkMartin, "PARK"),
            (HandEyeMethod::Daniilidis, "DANIILIDIS"),
        ] {
            let cv = opencv_x(&cv_he[name]);
            for orientation in [PairOrientation::JFromI, PairOrientation::Both] {
                let opts = HandEyeOptions {
                    orientation,
                    ..HandEyeOptions::default()
                };
                let sol = solve_eye_in_hand(&robot, &cams, method, &opts).expect("hand-eye");
                let (deg, m) = pose_distance(&sol.tool_from_cam, &cv);
                println!(
                    "corners -> PnP -> {method} ({orientation:?}): vs OpenCV {name} {:.3} mm {:.3} deg; board scatter {:.3} mm (OpenCV {:.3})",
                    m * 1e3,
                    deg,
                    sol.board_scatter.position_rms_m * 1e3,
                    num(&cv_he[name]["target_in_base_pos_rms_dev_m"]) * 1e3
                );
                if orientation == PairOrientation::JFromI && method != HandEyeMethod::TsaiLenz {
                    assert!(m < 5e-5 && deg < 1e-3, "{m} m {deg} deg");
                }
                assert!(m < 1.5e-3 && deg < 0.25, "{method}: {m} m {deg} deg");
            }
        }
    }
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

/// The robot-world hand-eye problem on points: `X` and `Z` minimising
/// `sum_i sum_j |base_from_tool_i X cam_from_board_i P_j - Z P_j|^2`, the
/// corner-position disagreement across views (what the target-in-base
/// scatter measures), from a closed-form start. Levenberg-Marquardt over
/// both poses' left perturbations ([`crate::solver`]).
pub fn refine_eye_in_hand(
    base_from_tool: &[Iso3],
    cam_from_board: &[Iso3],
    board_points: &[Vec3],
    start: &HandEyeSolution,
) -> Result<RefinedHandEye, HandEyeError> {
    use crate::solver::{BlockProblem, LmOptions, Residual, SolverError, solve};
    use nalgebra::{DVector, Matrix3x6, Point3, Vector2, Vector6};
    if base_from_tool.len() != cam_from_board.len() {
        return Err(HandEyeError::LengthMismatch {
            robot: base_from_tool.len(),
            camera: cam_from_board.len(),
        });
    }
    struct Points<'a> {
        a: &'a [Iso3],
        b: &'a [Iso3],
        p: &'a [Vec3],
    }
    type State = (Iso3, Iso3);
    impl BlockProblem for Points<'_> {
        type State = State;
        fn num_global(&self) -> usize {
            12
        }
        fn num_blocks(&self) -> usize {
            0
        }
        fn evaluate(
            &self,
            (x, z): &State,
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
                        jx.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
                        jx.fixed_view_mut::<3, 3>(0, 3)
                            .copy_from(&(-skew(&q_tool.coords)));
                        jx = ra.matrix() * jx;
                        jz.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
                        jz.fixed_view_mut::<3, 3>(0, 3)
                            .copy_from(&(-skew(&rhs.coords)));
                        jz = -jz;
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
        fn retract(&self, (x, z): &State, g: &DVector<f64>, _: &[Vector6<f64>]) -> State {
            (
                crate::geometry::perturb_left(x, &Vector6::from_fn(|k, _| g[k])),
                crate::geometry::perturb_left(z, &Vector6::from_fn(|k, _| g[6 + k])),
            )
        }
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
    .map_err(|e| HandEyeError::Refinement(e.to_string()))?;
    let (x, z) = rep.state;
    Ok(RefinedHandEye {
        tool_from_cam: x,
        base_from_board: z,
        rms_m: (2.0 * rep.final_cost / n).sqrt(),
        iterations: rep.iterations,
    })
}
