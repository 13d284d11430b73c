//! Joints: the URDF joint types, one parsed joint of the tree, and the
//! motion of a movable joint at a value.

use nalgebra::{Translation3, Unit, UnitQuaternion};

use crate::geometry::{Iso3, Vec3};

/// A URDF joint type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis, with position limits.
    Prismatic,
    /// No motion.
    Fixed,
    /// 6-DOF joint: parsed but unsupported in chains.
    Floating,
    /// 3-DOF planar joint: parsed but unsupported in chains.
    Planar,
    /// 3-DOF ball joint: parsed but unsupported in chains.
    Spherical,
}

impl JointKind {
    /// The URDF spelling of the type.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
            JointKind::Floating => "floating",
            JointKind::Planar => "planar",
            JointKind::Spherical => "spherical",
        }
    }

    /// Whether the joint has one coordinate (revolute, continuous, prismatic).
    pub fn is_movable(self) -> bool {
        matches!(
            self,
            JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic
        )
    }

    pub(super) fn from_urdf(t: &urdf_rs::JointType) -> JointKind {
        match t {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            urdf_rs::JointType::Floating => JointKind::Floating,
            urdf_rs::JointType::Planar => JointKind::Planar,
            urdf_rs::JointType::Spherical => JointKind::Spherical,
        }
    }
}

/// One joint of the URDF tree.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// Joint name.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// `parent_from_joint`: the joint frame in the parent link frame (the
    /// URDF `origin`); the child link frame equals the joint frame at q = 0.
    pub origin: Iso3,
    /// Unit joint axis in the joint frame (URDF default `(1, 0, 0)`).
    pub axis: Vec3,
    /// Lower position limit (rad or m); `-inf` for continuous joints.
    pub lower: f64,
    /// Upper position limit (rad or m); `+inf` for continuous joints.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s); `+inf` when the file gives none (or 0).
    pub velocity: f64,
    /// Effort limit (N m or N) as written (0 when absent).
    pub effort: f64,
    /// The joint this one mimics, if the file says so (ignored by the
    /// kinematics: every movable joint is independent).
    pub mimic: Option<String>,
}

/// The motion of a joint at value `q`: rotation about / translation along
/// the unit `axis`.
#[inline]
pub(super) fn joint_motion(axis: &Unit<Vec3>, prismatic: bool, q: f64) -> Iso3 {
    if prismatic {
        Iso3::from_parts(
            Translation3::from(axis.into_inner() * q),
            UnitQuaternion::identity(),
        )
    } else {
        Iso3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(axis, q),
        )
    }
}
