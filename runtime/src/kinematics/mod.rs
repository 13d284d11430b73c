//! Robot kinematics from URDF: the link/joint tree, serial chains with
//! forward kinematics, geometric Jacobians and damped-least-squares inverse
//! kinematics.
//!
//! Conventions follow [`crate::geometry`]: `forward` returns `base_from_tip`
//! (the pose of the tip frame in the base frame), Jacobians are expressed in
//! the base frame with rows `(v; w)` (linear velocity of the tip origin, then
//! angular velocity).
//!
//! URDF support: joint types `revolute`, `continuous`, `prismatic` and
//! `fixed` (fixed joints are folded into constant transforms). `floating`,
//! `planar` and `spherical` joints may appear in a file but a [`Chain`]
//! through one is refused. `mimic` tags are ignored: every movable joint is
//! an independent coordinate. A joint's `axis` defaults to `(1, 0, 0)` (URDF
//! spec) and an origin's `rpy` is fixed-axis roll-pitch-yaw,
//! `R = Rz(yaw) Ry(pitch) Rx(roll)`.
//!
//! One file per concept: [`joint`] (joint types and parsed joints),
//! [`urdf`] (the [`Robot`] tree loaded with urdf-rs, relative poses),
//! [`xml_depth`] (the bound on a URDF's nesting, checked before urdf-rs
//! parses it),
//! [`chain`] (serial chains: FK, geometric Jacobian, joint checks and
//! limits), [`ik`] (damped-least-squares inverse kinematics).

pub mod chain;
pub mod ik;
pub mod joint;
mod restart_rng;
#[cfg(test)]
pub(crate) mod tests;
pub mod urdf;
pub mod xml_depth;

pub use chain::Chain;
pub use ik::{IkOptions, IkSolution};
pub use joint::{JointInfo, JointKind};
pub use urdf::{Robot, read_urdf};
pub use xml_depth::MAX_URDF_DEPTH;

/// Everything that can go wrong loading a robot or using its kinematics.
/// Messages name the file, link and joint at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// The URDF file could not be read.
    #[error("cannot read URDF {file}: {message}")]
    Read {
        /// The file.
        file: String,
        /// The I/O error.
        message: String,
    },
    /// The URDF text is not valid URDF XML.
    #[error("cannot parse URDF {file}: {message}")]
    Parse {
        /// The file (or the `source` name given to [`Robot::from_urdf_str`]).
        file: String,
        /// The parser's message.
        message: String,
    },
    /// The XML nests elements deeper than urdf-rs can parse without
    /// overflowing its stack.
    #[error(
        "cannot parse URDF {file}: elements nested more than {limit} deep (line {line}); \
         a URDF nests a few levels"
    )]
    TooDeep {
        /// The file.
        file: String,
        /// The line of the first element past the limit.
        line: usize,
        /// The deepest nesting allowed ([`MAX_URDF_DEPTH`]).
        limit: usize,
    },
    /// A joint names a parent or child link that the file does not define.
    #[error("joint `{joint}` has {role} link `{link}` that does not exist in {file}")]
    MissingLink {
        /// The file.
        file: String,
        /// The joint naming the link.
        joint: String,
        /// `"parent"` or `"child"`.
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// The file parses but is not a valid kinematic tree (duplicate names,
    /// a link with two parents, a cycle, bad numbers ...).
    #[error("invalid URDF {file}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// What is wrong, naming the link or joint.
        message: String,
    },
    /// A chain or pose was asked for with a link the robot does not have.
    #[error("chain from `{base}` to `{tip}`: link `{link}` does not exist in {file}")]
    UnknownLink {
        /// The file.
        file: String,
        /// The requested base link.
        base: String,
        /// The requested tip link.
        tip: String,
        /// The unknown one of the two.
        link: String,
    },
    /// The tip link is not below the base link in the tree.
    #[error(
        "chain from `{base}` to `{tip}`: `{tip}` is not a descendant of `{base}` in {file} \
         (the path from `{tip}` up to the root `{root}` does not pass `{base}`)"
    )]
    NotDescendant {
        /// The file.
        file: String,
        /// The requested base link.
        base: String,
        /// The requested tip link.
        tip: String,
        /// The tree's root link.
        root: String,
    },
    /// A chain passes a joint type that chains do not support.
    #[error(
        "chain from `{base}` to `{tip}`: joint `{joint}` is of type {kind}, which chains do not \
         support (only revolute, continuous, prismatic and fixed), in {file}"
    )]
    UnsupportedJoint {
        /// The file.
        file: String,
        /// The requested base link.
        base: String,
        /// The requested tip link.
        tip: String,
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: &'static str,
    },
    /// A joint vector of the wrong length.
    #[error("chain from `{base}` to `{tip}` has {expected} joints ({names}), got {got} values")]
    WrongJointCount {
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
        /// The chain's DOF.
        expected: usize,
        /// The number of values given.
        got: usize,
        /// The chain's joint names, comma-separated.
        names: String,
    },
    /// A joint value is NaN or infinite.
    #[error("joint `{joint}` (index {index}) has a non-finite value {value}")]
    NonFinite {
        /// The joint.
        joint: String,
        /// Its index in the chain.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A joint value lies outside the joint's position limits.
    #[error("joint `{joint}` = {value} is outside its limits [{lower}, {upper}]")]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A named joint value refers to a joint the robot does not have, or a
    /// movable joint needed for a pose was given no value.
    #[error("{message}")]
    JointValue {
        /// What is wrong, naming the joint.
        message: String,
    },
    /// Bad IK input (non-finite target, bad options ...).
    #[error("inverse kinematics to `{tip}`: {message}")]
    IkInput {
        /// The chain's tip link.
        tip: String,
        /// What is wrong.
        message: String,
    },
    /// IK did not reach the tolerances; carries the best residual found.
    #[error(
        "inverse kinematics to `{tip}` did not converge in {iterations} iterations \
         ({attempts} attempts): residual \
         {position_error_m:.3e} m, {rotation_error_rad:.3e} rad (tolerances {position_tolerance_m:.1e} \
         m, {rotation_tolerance_rad:.1e} rad)"
    )]
    IkDidNotConverge {
        /// The chain's tip link.
        tip: String,
        /// Iterations run, over all attempts.
        iterations: usize,
        /// Attempts made (1 + restarts used).
        attempts: usize,
        /// Best position residual (m).
        position_error_m: f64,
        /// Best rotation residual (rad).
        rotation_error_rad: f64,
        /// The position tolerance asked for (m).
        position_tolerance_m: f64,
        /// The rotation tolerance asked for (rad).
        rotation_tolerance_rad: f64,
        /// The best joint vector found (within limits).
        best_q: Vec<f64>,
    },
}
