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

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{DVector, Matrix6, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector6};

use crate::geometry::{Iso3, Vec3, so3_log};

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

    fn from_urdf(t: &urdf_rs::JointType) -> JointKind {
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

/// A robot: the parsed and validated URDF link/joint tree.
#[derive(Debug, Clone)]
pub struct Robot {
    name: String,
    source: String,
    root: String,
    links: Vec<String>,
    link_set: HashSet<String>,
    joints: Vec<JointInfo>,
    joint_index: HashMap<String, usize>,
    /// child link -> index of the joint whose child it is
    parent_joint: HashMap<String, usize>,
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `R = Rz(yaw) Ry(pitch) Rx(roll)` (URDF fixed-axis rpy) with translation.
fn pose_from_xyz_rpy(xyz: &[f64; 3], rpy: &[f64; 3]) -> Iso3 {
    let rx = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), rpy[0]);
    let ry = UnitQuaternion::from_axis_angle(&Vec3::y_axis(), rpy[1]);
    let rz = UnitQuaternion::from_axis_angle(&Vec3::z_axis(), rpy[2]);
    Iso3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rz * ry * rx)
}

impl Robot {
    /// Loads and validates a URDF file. Errors name `path`.
    pub fn from_urdf_file(path: &Path) -> Result<Robot, KinematicsError> {
        let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::Read {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        Robot::from_urdf_str(&text, &path.display().to_string())
    }

    /// Parses and validates URDF text; `source` (e.g. the file name) is used
    /// in error messages.
    pub fn from_urdf_str(text: &str, source: &str) -> Result<Robot, KinematicsError> {
        let file = source.to_string();
        let urdf = urdf_rs::read_from_string(text).map_err(|e| KinematicsError::Parse {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let invalid = |message: String| KinematicsError::Invalid {
            file: file.clone(),
            message,
        };
        if urdf.links.is_empty() {
            return Err(invalid("the robot has no links".into()));
        }
        let mut links = Vec::with_capacity(urdf.links.len());
        let mut link_set = HashSet::new();
        for l in &urdf.links {
            if !link_set.insert(l.name.clone()) {
                return Err(invalid(format!("link `{}` is defined twice", l.name)));
            }
            links.push(l.name.clone());
        }
        let mut joints = Vec::with_capacity(urdf.joints.len());
        let mut joint_index = HashMap::new();
        let mut parent_joint = HashMap::new();
        for j in &urdf.joints {
            if joint_index.contains_key(&j.name) {
                return Err(invalid(format!("joint `{}` is defined twice", j.name)));
            }
            for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !link_set.contains(link) {
                    return Err(KinematicsError::MissingLink {
                        file: file.clone(),
                        joint: j.name.clone(),
                        role,
                        link: link.clone(),
                    });
                }
            }
            if j.parent.link == j.child.link {
                return Err(invalid(format!(
                    "joint `{}` has link `{}` as both parent and child",
                    j.name, j.child.link
                )));
            }
            if let Some(&other) = parent_joint.get(&j.child.link) {
                let other: &JointInfo = &joints[other];
                return Err(invalid(format!(
                    "link `{}` is the child of two joints, `{}` and `{}`",
                    j.child.link, other.name, j.name
                )));
            }
            let kind = JointKind::from_urdf(&j.joint_type);
            let (xyz, rpy) = (&j.origin.xyz.0, &j.origin.rpy.0);
            if !finite3(xyz) || !finite3(rpy) {
                return Err(invalid(format!(
                    "joint `{}` has a non-finite origin",
                    j.name
                )));
            }
            let axis_raw = Vec3::new(j.axis.xyz.0[0], j.axis.xyz.0[1], j.axis.xyz.0[2]);
            let norm = axis_raw.norm();
            let axis = if kind.is_movable() {
                if !norm.is_finite() || norm < 1e-9 {
                    return Err(invalid(format!(
                        "joint `{}` has a zero or non-finite axis {:?}",
                        j.name, j.axis.xyz.0
                    )));
                }
                axis_raw / norm
            } else if norm.is_finite() && norm > 1e-9 {
                axis_raw / norm
            } else {
                Vec3::x()
            };
            let (lower, upper) = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let (lo, up) = (j.limit.lower, j.limit.upper);
                    if lo.is_nan() || up.is_nan() || lo > up {
                        return Err(invalid(format!(
                            "joint `{}` has limits lower = {lo} > upper = {up}",
                            j.name
                        )));
                    }
                    (lo, up)
                }
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            let velocity = if j.limit.velocity.is_finite() && j.limit.velocity > 0.0 {
                j.limit.velocity
            } else {
                f64::INFINITY
            };
            parent_joint.insert(j.child.link.clone(), joints.len());
            joint_index.insert(j.name.clone(), joints.len());
            joints.push(JointInfo {
                name: j.name.clone(),
                kind,
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin: pose_from_xyz_rpy(xyz, rpy),
                axis,
                lower,
                upper,
                velocity,
                effort: j.limit.effort,
                mimic: j.mimic.as_ref().map(|m| m.joint.clone()),
            });
        }
        let roots: Vec<&String> = links
            .iter()
            .filter(|l| !parent_joint.contains_key(*l))
            .collect();
        let root = match roots.as_slice() {
            [r] => (*r).clone(),
            [] => {
                return Err(invalid(
                    "every link has a parent joint: the joints form a cycle".into(),
                ));
            }
            many => {
                let names: Vec<String> = many.iter().map(|s| format!("`{s}`")).collect();
                return Err(invalid(format!(
                    "the links do not form one tree: {} links have no parent joint ({})",
                    many.len(),
                    names.join(", ")
                )));
            }
        };
        // With exactly one root and at most one parent per link, a link that
        // cannot reach the root within |links| steps sits on a cycle.
        for l in &links {
            let mut cur = l;
            let mut steps = 0;
            while let Some(&ji) = parent_joint.get(cur) {
                cur = &joints[ji].parent;
                steps += 1;
                if steps > links.len() {
                    return Err(invalid(format!(
                        "link `{l}` is on a cycle of joints (it never reaches the root `{root}`)"
                    )));
                }
            }
        }
        Ok(Robot {
            name: urdf.name,
            source: file,
            root,
            links,
            link_set,
            joints,
            joint_index,
            parent_joint,
        })
    }

    /// The robot's name (the URDF `<robot name=...>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The file (or source name) the robot was loaded from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The root link of the tree.
    pub fn root_link(&self) -> &str {
        &self.root
    }

    /// Whether the robot has a link of that name.
    pub fn has_link(&self, link: &str) -> bool {
        self.link_set.contains(link)
    }

    /// All link names, in file order.
    pub fn link_names(&self) -> Vec<&str> {
        self.links.iter().map(String::as_str).collect()
    }

    /// All joints, in file order.
    pub fn joints(&self) -> &[JointInfo] {
        &self.joints
    }

    /// The joint of that name.
    pub fn joint(&self, name: &str) -> Option<&JointInfo> {
        self.joint_index.get(name).map(|&i| &self.joints[i])
    }

    /// Joint indices from the root down to `link` (root first).
    fn path_from_root(&self, link: &str) -> Vec<usize> {
        let mut path = Vec::new();
        let mut cur = link;
        while let Some(&ji) = self.parent_joint.get(cur) {
            path.push(ji);
            cur = &self.joints[ji].parent;
        }
        path.reverse();
        path
    }

    fn check_link(&self, base: &str, tip: &str, link: &str) -> Result<(), KinematicsError> {
        if self.has_link(link) {
            Ok(())
        } else {
            Err(KinematicsError::UnknownLink {
                file: self.source.clone(),
                base: base.into(),
                tip: tip.into(),
                link: link.into(),
            })
        }
    }

    /// The serial chain from `base_link` down to `tip_link`, which must be a
    /// descendant of `base_link` (or equal to it: a 0-DOF chain). Fixed
    /// joints are folded into constant transforms; the chain's coordinates
    /// are its movable joints, base to tip.
    pub fn chain(&self, base_link: &str, tip_link: &str) -> Result<Chain, KinematicsError> {
        self.check_link(base_link, tip_link, base_link)?;
        self.check_link(base_link, tip_link, tip_link)?;
        let mut path = Vec::new();
        let mut cur = tip_link;
        while cur != base_link {
            match self.parent_joint.get(cur) {
                Some(&ji) => {
                    path.push(ji);
                    cur = &self.joints[ji].parent;
                }
                None => {
                    return Err(KinematicsError::NotDescendant {
                        file: self.source.clone(),
                        base: base_link.into(),
                        tip: tip_link.into(),
                        root: self.root.clone(),
                    });
                }
            }
        }
        path.reverse();
        let mut chain = Chain {
            base: base_link.into(),
            tip: tip_link.into(),
            joints: Vec::new(),
            names: Vec::new(),
            lower: Vec::new(),
            upper: Vec::new(),
            velocity: Vec::new(),
            kinds: Vec::new(),
            tip_offset: Iso3::identity(),
        };
        let mut acc = Iso3::identity();
        for ji in path {
            let j = &self.joints[ji];
            match j.kind {
                JointKind::Fixed => acc *= j.origin,
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                    chain.joints.push(ChainJoint {
                        pre: acc * j.origin,
                        axis: Unit::new_normalize(j.axis),
                        prismatic: j.kind == JointKind::Prismatic,
                    });
                    chain.names.push(j.name.clone());
                    chain.lower.push(j.lower);
                    chain.upper.push(j.upper);
                    chain.velocity.push(j.velocity);
                    chain.kinds.push(j.kind);
                    acc = Iso3::identity();
                }
                other => {
                    return Err(KinematicsError::UnsupportedJoint {
                        file: self.source.clone(),
                        base: base_link.into(),
                        tip: tip_link.into(),
                        joint: j.name.clone(),
                        kind: other.as_str(),
                    });
                }
            }
        }
        chain.tip_offset = acc;
        Ok(chain)
    }

    /// `a_from_b` for any two links of the tree (they need not be on one
    /// chain: the pose goes through their common ancestors), with the movable
    /// joints on the way given by name in `joint_values`. Every movable
    /// joint between the two links must be given a finite value within its
    /// limits; values for other joints are allowed (and ignored) as long as
    /// the joint exists.
    ///
    /// Use it for e.g. `tool_from_cam` at a finger pre-shape.
    pub fn relative_pose(
        &self,
        frame_a: &str,
        frame_b: &str,
        joint_values: &[(&str, f64)],
    ) -> Result<Iso3, KinematicsError> {
        self.check_link(frame_a, frame_b, frame_a)?;
        self.check_link(frame_a, frame_b, frame_b)?;
        let mut values: HashMap<&str, f64> = HashMap::new();
        for &(name, v) in joint_values {
            let Some(j) = self.joint(name) else {
                return Err(KinematicsError::JointValue {
                    message: format!(
                        "a value is given for joint `{name}`, which does not exist in {}",
                        self.source
                    ),
                });
            };
            if j.kind.is_movable() {
                if !v.is_finite() {
                    return Err(KinematicsError::NonFinite {
                        joint: name.into(),
                        index: self.joint_index.get(name).copied().unwrap_or(0),
                        value: v,
                    });
                }
                if v < j.lower || v > j.upper {
                    return Err(KinematicsError::OutOfLimits {
                        joint: name.into(),
                        value: v,
                        lower: j.lower,
                        upper: j.upper,
                    });
                }
            }
            values.insert(name, v);
        }
        // Only the joints below the common ancestor matter (joints above it
        // cancel), so only those need values.
        let pa = self.path_from_root(frame_a);
        let pb = self.path_from_root(frame_b);
        let common = pa.iter().zip(&pb).take_while(|(x, y)| x == y).count();
        let sub = |path: &[usize]| -> Result<Iso3, KinematicsError> {
            let mut t = Iso3::identity();
            for &ji in path {
                t *= parent_from_child(self, &self.joints[ji], &values, frame_a, frame_b)?;
            }
            Ok(t)
        };
        let anc_from_a = sub(&pa[common..])?;
        let anc_from_b = sub(&pb[common..])?;
        Ok(anc_from_a.inverse() * anc_from_b)
    }
}

/// `parent_from_child` of one joint at the value in `values`.
fn parent_from_child(
    robot: &Robot,
    j: &JointInfo,
    values: &HashMap<&str, f64>,
    frame_a: &str,
    frame_b: &str,
) -> Result<Iso3, KinematicsError> {
    match j.kind {
        JointKind::Fixed => Ok(j.origin),
        JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
            let Some(&v) = values.get(j.name.as_str()) else {
                return Err(KinematicsError::JointValue {
                    message: format!(
                        "pose of `{frame_b}` in `{frame_a}`: movable joint `{}` on the way was \
                         given no value",
                        j.name
                    ),
                });
            };
            Ok(j.origin
                * joint_motion(
                    &Unit::new_normalize(j.axis),
                    j.kind == JointKind::Prismatic,
                    v,
                ))
        }
        other => Err(KinematicsError::UnsupportedJoint {
            file: robot.source.clone(),
            base: frame_a.into(),
            tip: frame_b.into(),
            joint: j.name.clone(),
            kind: other.as_str(),
        }),
    }
}

/// The motion of a joint at value `q`: rotation about / translation along
/// the unit `axis`.
#[inline]
fn joint_motion(axis: &Unit<Vec3>, prismatic: bool, q: f64) -> Iso3 {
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

#[derive(Clone, Debug)]
struct ChainJoint {
    /// Constant transform from the previous joint's moving frame (or the
    /// base) to this joint's frame.
    pre: Iso3,
    axis: Unit<Vec3>,
    prismatic: bool,
}

impl ChainJoint {
    #[inline]
    fn motion(&self, q: f64) -> Iso3 {
        joint_motion(&self.axis, self.prismatic, q)
    }
}

/// A serial chain: the movable joints from a base link to a tip link, with
/// the constant transforms between them.
#[derive(Clone, Debug)]
pub struct Chain {
    base: String,
    tip: String,
    joints: Vec<ChainJoint>,
    names: Vec<String>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity: Vec<f64>,
    kinds: Vec<JointKind>,
    /// `last_joint_frame_from_tip`.
    tip_offset: Iso3,
}

/// Options of [`Chain::inverse`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Iteration budget of one attempt (each iteration is one FK +
    /// Jacobian and a 6x6 solve).
    pub max_iterations: usize,
    /// Further attempts after the first one stalls or runs out of
    /// iterations, each from a pseudo-random joint vector within the limits
    /// (deterministic: the same call gives the same answer). 0: the seed
    /// only.
    pub restarts: usize,
    /// Converged when the tip position is within this distance (m).
    pub position_tolerance_m: f64,
    /// ... and the tip rotation within this angle (rad).
    pub rotation_tolerance_rad: f64,
    /// Initial damping `lambda` of the damped least squares step
    /// `dq = J^T (J J^T + lambda^2 I)^-1 e` (in the units of the pose error,
    /// m and rad). It is adapted Levenberg-Marquardt style: halved after an
    /// accepted step (down to `damping * 1e-4`), raised 8x after a rejected
    /// one.
    pub damping: f64,
    /// Preferred joint vector for the redundant DOF; the step pulls toward
    /// it inside the null space of the Jacobian. `None`: no posture term.
    pub posture: Option<Vec<f64>>,
    /// Gain of the posture pull per iteration (0..1).
    pub posture_gain: f64,
    /// Largest joint change per iteration (rad or m); larger steps are scaled
    /// down.
    pub max_step: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iterations: 100,
            restarts: 4,
            position_tolerance_m: 1e-6,
            rotation_tolerance_rad: 1e-5,
            damping: 0.05,
            posture: None,
            posture_gain: 0.1,
            max_step: 0.5,
        }
    }
}

/// A converged IK solution.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// Joint vector (within limits).
    pub q: Vec<f64>,
    /// Iterations used, over all attempts.
    pub iterations: usize,
    /// Final position error (m).
    pub position_error_m: f64,
    /// Final rotation error (rad).
    pub rotation_error_rad: f64,
}

/// 6-D pose error `(target.t - pose.t; log(target.R pose.R^T))`, in the base
/// frame, so that `J dq = e` moves `pose` toward `target`.
#[inline]
fn pose_error(target: &Iso3, pose: &Iso3) -> Vector6<f64> {
    let dp = target.translation.vector - pose.translation.vector;
    let dr = so3_log(&(target.rotation * pose.rotation.inverse()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

#[inline]
fn split_norms(e: &Vector6<f64>) -> (f64, f64) {
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

impl Chain {
    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The base link name.
    pub fn base_link(&self) -> &str {
        &self.base
    }

    /// The tip link name.
    pub fn tip_link(&self) -> &str {
        &self.tip
    }

    /// Movable joint names, base to tip.
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    /// Joint types, base to tip.
    pub fn joint_kinds(&self) -> &[JointKind] {
        &self.kinds
    }

    /// Lower position limits (`-inf` for continuous joints).
    pub fn lower_limits(&self) -> &[f64] {
        &self.lower
    }

    /// Upper position limits (`+inf` for continuous joints).
    pub fn upper_limits(&self) -> &[f64] {
        &self.upper
    }

    /// Velocity limits (`+inf` where the URDF gives none).
    pub fn velocity_limits(&self) -> &[f64] {
        &self.velocity
    }

    /// A copy of the chain with a constant transform appended after the
    /// tip: the new chain's `forward` is `old.forward(q) * tip_from_frame`
    /// (e.g. the Panda's flange -> EE offset of 0.1034 m along z).
    pub fn with_tip_offset(&self, tip_from_frame: Iso3) -> Chain {
        let mut c = self.clone();
        c.tip_offset *= tip_from_frame;
        c
    }

    /// Checks a joint vector: its length, finiteness and limits (continuous
    /// joints are unlimited). Errors name the joint, value and limits.
    pub fn check_joints(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::WrongJointCount {
                base: self.base.clone(),
                tip: self.tip.clone(),
                expected: self.dof(),
                got: q.len(),
                names: self.names.join(", "),
            });
        }
        for (i, &v) in q.iter().enumerate() {
            if !v.is_finite() {
                return Err(KinematicsError::NonFinite {
                    joint: self.names[i].clone(),
                    index: i,
                    value: v,
                });
            }
            if v < self.lower[i] || v > self.upper[i] {
                return Err(KinematicsError::OutOfLimits {
                    joint: self.names[i].clone(),
                    value: v,
                    lower: self.lower[i],
                    upper: self.upper[i],
                });
            }
        }
        Ok(())
    }

    /// Clamps a joint vector into the limits, in place (continuous joints
    /// are left alone; NaN entries become the nearest finite limit or 0).
    pub fn clamp_joints(&self, q: &mut [f64]) {
        for (i, v) in q.iter_mut().enumerate().take(self.dof()) {
            if v.is_nan() {
                *v = 0.0_f64.clamp(self.lower[i], self.upper[i]);
            }
            *v = v.clamp(self.lower[i], self.upper[i]);
        }
    }

    /// Forward kinematics: `base_from_tip` at `q`.
    ///
    /// `q` should hold [`Chain::dof`] values; missing values are taken as 0
    /// and extra ones are ignored, so this never panics (the 1 kHz loop
    /// relies on that). No limits or finiteness checks (see
    /// [`Chain::forward_checked`]). Does not allocate.
    pub fn forward(&self, q: &[f64]) -> Iso3 {
        let mut t = Iso3::identity();
        for (i, j) in self.joints.iter().enumerate() {
            let qi = q.get(i).copied().unwrap_or(0.0);
            t *= j.pre;
            t *= j.motion(qi);
        }
        t * self.tip_offset
    }

    /// [`Chain::forward`] after [`Chain::check_joints`].
    pub fn forward_checked(&self, q: &[f64]) -> Result<Iso3, KinematicsError> {
        self.check_joints(q)?;
        Ok(self.forward(q))
    }

    /// Geometric Jacobian of the tip in the base frame, written into `jac`
    /// (rows `(v; w)`: linear velocity of the tip origin, then angular
    /// velocity, both in base coordinates, so `(v; w) = J dq`); returns
    /// `base_from_tip`.
    ///
    /// Does not allocate when `jac` already has `dof` columns (it is resized
    /// otherwise). `q` as in [`Chain::forward`].
    pub fn jacobian_into(&self, q: &[f64], jac: &mut Matrix6xX<f64>) -> Iso3 {
        let n = self.dof();
        if jac.ncols() != n {
            *jac = Matrix6xX::zeros(n);
        }
        // First pass: joint origins (rows 0..3) and world axes (rows 3..6).
        let mut t = Iso3::identity();
        for (i, j) in self.joints.iter().enumerate() {
            let qi = q.get(i).copied().unwrap_or(0.0);
            t *= j.pre;
            let axis_w = t.rotation * j.axis.into_inner();
            let p = t.translation.vector;
            let mut col = jac.column_mut(i);
            col[0] = p.x;
            col[1] = p.y;
            col[2] = p.z;
            col[3] = axis_w.x;
            col[4] = axis_w.y;
            col[5] = axis_w.z;
            t *= j.motion(qi);
        }
        let tip = t * self.tip_offset;
        let p_tip = tip.translation.vector;
        for (i, j) in self.joints.iter().enumerate() {
            let mut col = jac.column_mut(i);
            let p = Vec3::new(col[0], col[1], col[2]);
            let a = Vec3::new(col[3], col[4], col[5]);
            let (v, w) = if j.prismatic {
                (a, Vec3::zeros())
            } else {
                (a.cross(&(p_tip - p)), a)
            };
            col[0] = v.x;
            col[1] = v.y;
            col[2] = v.z;
            col[3] = w.x;
            col[4] = w.y;
            col[5] = w.z;
        }
        tip
    }

    /// `(base_from_tip, J)`; allocating convenience over
    /// [`Chain::jacobian_into`].
    pub fn jacobian(&self, q: &[f64]) -> (Iso3, Matrix6xX<f64>) {
        let mut jac = Matrix6xX::zeros(self.dof());
        let t = self.jacobian_into(q, &mut jac);
        (t, jac)
    }

    /// Inverse kinematics: a joint vector within limits whose tip pose is
    /// `target` (`base_from_tip`), starting from `seed`.
    ///
    /// Damped least squares on the 6-D pose error (position in m, rotation
    /// vector in rad, both in the base frame) with Levenberg-Marquardt
    /// damping adaptation: a step is accepted only if it reduces the error.
    /// Every iterate is clamped into the joint limits (continuous joints are
    /// unlimited). With `opts.posture`, a pull `posture_gain * (posture - q)`
    /// projected into the Jacobian's (damped) null space,
    /// `(I - J^+ J)`, resolves the redundancy. The seed is clamped into the
    /// limits first; it must have `dof` finite values.
    pub fn inverse(
        &self,
        target: &Iso3,
        seed: &[f64],
        opts: &IkOptions,
    ) -> Result<IkSolution, KinematicsError> {
        let n = self.dof();
        let bad = |message: String| KinematicsError::IkInput {
            tip: self.tip.clone(),
            message,
        };
        if seed.len() != n {
            return Err(KinematicsError::WrongJointCount {
                base: self.base.clone(),
                tip: self.tip.clone(),
                expected: n,
                got: seed.len(),
                names: self.names.join(", "),
            });
        }
        if let Some((i, &v)) = seed.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(KinematicsError::NonFinite {
                joint: self.names[i].clone(),
                index: i,
                value: v,
            });
        }
        let tv = target.translation.vector;
        let tq = target.rotation.quaternion();
        if !(tv.iter().all(|x| x.is_finite()) && tq.coords.iter().all(|x| x.is_finite())) {
            return Err(bad("the target pose has a non-finite number".into()));
        }
        if !(opts.position_tolerance_m > 0.0 && opts.rotation_tolerance_rad > 0.0) {
            return Err(bad(format!(
                "tolerances must be positive (got {} m, {} rad)",
                opts.position_tolerance_m, opts.rotation_tolerance_rad
            )));
        }
        if !(opts.damping.is_finite() && opts.damping > 0.0) {
            return Err(bad(format!(
                "damping must be positive (got {})",
                opts.damping
            )));
        }
        if !(opts.max_step.is_finite() && opts.max_step > 0.0) {
            return Err(bad(format!(
                "max_step must be positive (got {})",
                opts.max_step
            )));
        }
        let posture = match &opts.posture {
            Some(p) if p.len() != n => {
                return Err(bad(format!(
                    "posture has {} values, the chain {} joints",
                    p.len(),
                    n
                )));
            }
            Some(p) if p.iter().any(|v| !v.is_finite()) => {
                return Err(bad("posture has a non-finite value".into()));
            }
            Some(p) => Some(DVector::from_column_slice(p)),
            None => None,
        };
        let gain = if opts.posture_gain.is_finite() {
            opts.posture_gain.clamp(0.0, 1.0)
        } else {
            0.0
        };

        let mut rng = SplitMix64(0x9e37_79b9_7f4a_7c15 ^ (n as u64));
        let mut q = DVector::from_column_slice(seed);
        let mut best: Option<(f64, DVector<f64>, f64, f64)> = None;
        let mut iterations = 0;
        let mut attempts = 0;
        let mut work = IkWork::new(n);
        for attempt in 0..=opts.restarts {
            attempts += 1;
            if attempt > 0 {
                for i in 0..n {
                    let lo = self.lower[i].max(-std::f64::consts::PI);
                    let hi = self.upper[i].min(std::f64::consts::PI);
                    q[i] = lo + (hi - lo) * rng.next_f64();
                }
            }
            self.clamp_joints(q.as_mut_slice());
            let (converged, cost, ep, er) = self.dls_attempt(
                target,
                &mut q,
                posture.as_ref(),
                gain,
                opts,
                &mut work,
                &mut iterations,
            );
            if converged {
                return Ok(IkSolution {
                    q: q.as_slice().to_vec(),
                    iterations,
                    position_error_m: ep,
                    rotation_error_rad: er,
                });
            }
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, q.clone(), ep, er));
            }
        }
        let (_, best_q, ep, er) = best.unwrap_or((f64::INFINITY, q, f64::INFINITY, f64::INFINITY));
        Err(KinematicsError::IkDidNotConverge {
            tip: self.tip.clone(),
            iterations,
            attempts,
            position_error_m: ep,
            rotation_error_rad: er,
            position_tolerance_m: opts.position_tolerance_m,
            rotation_tolerance_rad: opts.rotation_tolerance_rad,
            best_q: best_q.as_slice().to_vec(),
        })
    }

    /// One damped-least-squares descent from `q` (updated in place).
    /// Returns (converged, cost, position error, rotation error).
    #[allow(clippy::too_many_arguments)]
    fn dls_attempt(
        &self,
        target: &Iso3,
        q: &mut DVector<f64>,
        posture: Option<&DVector<f64>>,
        gain: f64,
        opts: &IkOptions,
        work: &mut IkWork,
        iterations: &mut usize,
    ) -> (bool, f64, f64, f64) {
        let IkWork { jac, q_new, dq } = work;
        let pose = self.jacobian_into(q.as_slice(), jac);
        let mut err = pose_error(target, &pose);
        let mut cost = err.norm_squared();
        let lambda_min = opts.damping * 1e-4;
        let mut lambda = opts.damping;
        let mut use_posture = posture.is_some();
        let converged = |e: &Vector6<f64>| {
            let (ep, er) = split_norms(e);
            ep <= opts.position_tolerance_m && er <= opts.rotation_tolerance_rad
        };
        for _ in 0..opts.max_iterations {
            if converged(&err) {
                break;
            }
            *iterations += 1;
            let a = &*jac * jac.transpose() + Matrix6::identity() * (lambda * lambda);
            let Some(chol) = a.cholesky() else {
                lambda *= 8.0;
                continue;
            };
            let y = chol.solve(&err);
            jac.tr_mul_to(&y, dq);
            if use_posture && let Some(p) = posture {
                let z = (p - &*q) * gain;
                let jz = &*jac * &z;
                let back = jac.transpose() * chol.solve(&jz);
                *dq += z - back;
            }
            let max_abs = dq.amax();
            if max_abs > opts.max_step {
                *dq *= opts.max_step / max_abs;
            }
            q_new.copy_from(q);
            *q_new += &*dq;
            self.clamp_joints(q_new.as_mut_slice());
            let pose_new = self.forward(q_new.as_slice());
            let err_new = pose_error(target, &pose_new);
            let cost_new = err_new.norm_squared();
            if cost_new < cost {
                std::mem::swap(q, q_new);
                self.jacobian_into(q.as_slice(), jac);
                err = err_new;
                cost = cost_new;
                lambda = (lambda * 0.5).max(lambda_min);
                use_posture = posture.is_some();
            } else if use_posture {
                // Retry the same damping without the posture pull, whose
                // second-order effect can exceed a small task error.
                use_posture = false;
            } else {
                lambda *= 8.0;
                if lambda > 1e3 {
                    break;
                }
                use_posture = posture.is_some();
            }
        }
        let (ep, er) = split_norms(&err);
        (converged(&err), cost, ep, er)
    }
}

/// Scratch buffers of one IK solve.
struct IkWork {
    jac: Matrix6xX<f64>,
    q_new: DVector<f64>,
    dq: DVector<f64>,
}

impl IkWork {
    fn new(n: usize) -> Self {
        IkWork {
            jac: Matrix6xX::zeros(n),
            q_new: DVector::zeros(n),
            dq: DVector::zeros(n),
        }
    }
}

/// A tiny deterministic generator for IK restarts.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{iso_from_row_major_4x4, rotation_angle};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::path::PathBuf;
    use std::time::Instant;

    /// The catch pre-shape of the chiba_mvhand fingers (rad): a slight cup.
    /// The rig YAML holds the real one; this copy is only for the tests.
    pub const CHIBA_PRESHAPE: &[(&str, f64)] = &[
        ("thumb_base", 0.0),
        ("thumb_prox", 0.30),
        ("thumb_dist", 0.35),
        ("left_base", 0.10),
        ("left_prox", 0.22),
        ("left_dist", 0.30),
        ("right_base", -0.10),
        ("right_prox", 0.35),
        ("right_dist", 0.35),
    ];

    const HAND_CAMERAS: [&str; 8] = [
        "thumb_tip_cam",
        "left_tip_cam",
        "right_tip_cam",
        "thumb_pad_cam",
        "left_pad_cam",
        "right_pad_cam",
        "palm_left_cam",
        "palm_right_cam",
    ];

    /// A file under shared/: `CARGO_MANIFEST_DIR/../shared/<rel>`, else
    /// `/work/shared/<rel>`; fails the test if neither exists.
    fn shared_data(rel: &str) -> PathBuf {
        let candidates = [
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/")).join(rel),
            PathBuf::from("/work/shared/").join(rel),
        ];
        for c in &candidates {
            if c.exists() {
                return c.clone();
            }
        }
        panic!("test data is missing: none of {candidates:?} exists");
    }

    fn panda() -> Robot {
        let path = shared_data("data/urdf_franka_panda/panda.urdf");
        match Robot::from_urdf_file(&path) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        }
    }

    fn chiba() -> Robot {
        let path = PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/rigs/chiba-mvhand/chiba_mvhand.urdf"
        ));
        match Robot::from_urdf_file(&path) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        }
    }

    fn random_q(chain: &Chain, rng: &mut ChaCha8Rng, margin: f64) -> Vec<f64> {
        (0..chain.dof())
            .map(|i| {
                let lo = chain.lower_limits()[i].max(-std::f64::consts::PI) + margin;
                let hi = chain.upper_limits()[i].min(std::f64::consts::PI) - margin;
                rng.random_range(lo..=hi)
            })
            .collect()
    }

    fn assert_jacobian_matches_fd(chain: &Chain, rng: &mut ChaCha8Rng, trials: usize) {
        let h = 1e-6;
        let mut jac = Matrix6xX::zeros(chain.dof());
        let mut worst: f64 = 0.0;
        for _ in 0..trials {
            let q = random_q(chain, rng, 0.0);
            let t = chain.jacobian_into(&q, &mut jac);
            let f = chain.forward(&q);
            assert!((t.translation.vector - f.translation.vector).norm() < 1e-14);
            assert!(rotation_angle(&(t.rotation.inverse() * f.rotation)) < 1e-12);
            for k in 0..chain.dof() {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[k] += h;
                qm[k] -= h;
                let (tp, tm) = (chain.forward(&qp), chain.forward(&qm));
                let dv = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                let dw = so3_log(&(tp.rotation * tm.rotation.inverse())) / (2.0 * h);
                let col = jac.column(k);
                let ev = (Vec3::new(col[0], col[1], col[2]) - dv).norm();
                let ew = (Vec3::new(col[3], col[4], col[5]) - dw).norm();
                worst = worst.max(ev).max(ew);
                assert!(
                    ev < 1e-6 && ew < 1e-6,
                    "{} -> {}, joint {} at q = {q:?}: linear error {ev:e}, angular error {ew:e}",
                    chain.base_link(),
                    chain.tip_link(),
                    chain.joint_names()[k]
                );
            }
        }
        println!(
            "jacobian vs FD {} -> {} ({} dof): worst column error {worst:.2e}",
            chain.base_link(),
            chain.tip_link(),
            chain.dof()
        );
    }

    const TEST_URDF: &str = r#"<robot name="toy">
        <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
        <joint name="ja" type="continuous">
          <parent link="a"/><child link="b"/>
          <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.9"/><axis xyz="0 1 1"/>
        </joint>
        <joint name="jb" type="prismatic">
          <parent link="b"/><child link="c"/>
          <origin xyz="0 0 0.2" rpy="0 0.5 0"/><axis xyz="1 0 0"/>
          <limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
        </joint>
        <joint name="jc" type="fixed">
          <parent link="c"/><child link="d"/><origin xyz="0.05 0 0" rpy="1 0 0"/>
        </joint>
        <joint name="jd" type="revolute">
          <parent link="d"/><child link="e"/>
          <origin xyz="0 0.3 0" rpy="0 0 0.4"/>
          <limit lower="-2" upper="2" effort="10" velocity="3"/>
        </joint>
      </robot>"#;

    #[test]
    fn parses_joint_types_defaults_and_rpy() {
        let r = match Robot::from_urdf_str(TEST_URDF, "toy.urdf") {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(r.name(), "toy");
        assert_eq!(r.root_link(), "a");
        assert_eq!(r.link_names(), vec!["a", "b", "c", "d", "e"]);
        assert!(r.has_link("e") && !r.has_link("f"));
        let ja = r.joint("ja").unwrap();
        assert_eq!(ja.kind, JointKind::Continuous);
        assert!(ja.lower.is_infinite() && ja.upper.is_infinite());
        assert!((ja.axis - Vec3::new(0.0, 1.0, 1.0).normalize()).norm() < 1e-15);
        // rpy = fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
        let expect = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), 0.9)
            * nalgebra::Rotation3::from_axis_angle(&Vec3::y_axis(), -0.2)
            * nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), 0.3);
        let got = ja.origin.rotation.to_rotation_matrix();
        assert!((got.matrix() - expect.matrix()).norm() < 1e-14);
        let jd = r.joint("jd").unwrap();
        assert_eq!(jd.axis, Vec3::x(), "URDF default axis is (1, 0, 0)");
        assert_eq!((jd.lower, jd.upper, jd.velocity), (-2.0, 2.0, 3.0));
        let chain = r.chain("a", "e").unwrap();
        assert_eq!(chain.dof(), 3);
        assert_eq!(chain.joint_names(), ["ja", "jb", "jd"]);
        assert_eq!(
            chain.joint_kinds(),
            [
                JointKind::Continuous,
                JointKind::Prismatic,
                JointKind::Revolute
            ]
        );
        assert_eq!(chain.velocity_limits(), [f64::INFINITY, 1.0, 3.0]);
        // Continuous joints take any finite value.
        assert!(chain.check_joints(&[40.0, 0.1, 0.3]).is_ok());
        // FK by hand.
        let q = [0.7, -0.2, 1.1];
        let by_hand = r.joint("ja").unwrap().origin
            * joint_motion(&Unit::new_normalize(ja.axis), false, q[0])
            * r.joint("jb").unwrap().origin
            * Iso3::translation(q[1], 0.0, 0.0)
            * r.joint("jc").unwrap().origin
            * jd.origin
            * joint_motion(&Vec3::x_axis(), false, q[2]);
        let fk = chain.forward(&q);
        assert!((fk.translation.vector - by_hand.translation.vector).norm() < 1e-14);
        assert!(rotation_angle(&(fk.rotation.inverse() * by_hand.rotation)) < 1e-14);
        // Sub-chains and 0-DOF chains.
        assert_eq!(r.chain("c", "e").unwrap().dof(), 1);
        let zero = r.chain("c", "d").unwrap();
        assert_eq!(zero.dof(), 0);
        assert!((zero.forward(&[]).translation.vector - Vec3::new(0.05, 0.0, 0.0)).norm() < 1e-15);
        // 0-DOF IK: already there, or not reachable; never a panic.
        let at = zero.forward(&[]);
        assert!(zero.inverse(&at, &[], &IkOptions::default()).is_ok());
        let e = zero
            .inverse(
                &Iso3::translation(1.0, 0.0, 0.0),
                &[],
                &IkOptions::default(),
            )
            .unwrap_err();
        assert!(matches!(e, KinematicsError::IkDidNotConverge { .. }), "{e}");
        // Tip offset.
        let off = Iso3::translation(0.0, 0.0, 0.1);
        let c2 = chain.with_tip_offset(off);
        let d = c2.forward(&q).translation.vector - (fk * off).translation.vector;
        assert!(d.norm() < 1e-15);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let p = panda();
        let pc = p.chain("panda_link0", "panda_hand").unwrap();
        assert_eq!(pc.dof(), 7);
        assert_jacobian_matches_fd(
            &pc.with_tip_offset(Iso3::translation(0.0, 0.0, 0.1034)),
            &mut rng,
            20,
        );
        let c = chiba();
        let arm = c.chain("base_link", "tool").unwrap();
        assert_eq!(arm.dof(), 7);
        assert_jacobian_matches_fd(&arm, &mut rng, 20);
        let cam = c.chain("base_link", "thumb_tip_cam").unwrap();
        assert_eq!(cam.dof(), 10);
        assert_jacobian_matches_fd(&cam, &mut rng, 10);
        let toy = Robot::from_urdf_str(TEST_URDF, "toy.urdf").unwrap();
        assert_jacobian_matches_fd(&toy.chain("a", "e").unwrap(), &mut rng, 20);
        // jacobian() agrees with jacobian_into(), and a wrongly-sized
        // matrix is resized.
        let q = random_q(&arm, &mut rng, 0.0);
        let (_, j1) = arm.jacobian(&q);
        let mut j2 = Matrix6xX::zeros(3);
        arm.jacobian_into(&q, &mut j2);
        assert_eq!(j1, j2);
    }

    fn ik_batch(name: &str, chain: &Chain, seed: u64, count: usize, opts: &IkOptions) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut ok = 0;
        let mut iters = Vec::new();
        let mut failures = Vec::new();
        let mut times = Vec::new();
        let mut restarted = 0;
        for _ in 0..count {
            let q_true = random_q(chain, &mut rng, 0.0);
            let target = chain.forward(&q_true);
            let mut seed_q: Vec<f64> = q_true
                .iter()
                .map(|v| v + rng.random_range(-0.6..=0.6))
                .collect();
            chain.clamp_joints(&mut seed_q);
            let start = Instant::now();
            let result = chain.inverse(&target, &seed_q, opts);
            times.push(start.elapsed().as_secs_f64() * 1e6);
            match result {
                Ok(sol) => {
                    ok += 1;
                    if sol.iterations > opts.max_iterations {
                        restarted += 1;
                    }
                    iters.push(sol.iterations);
                    assert!(
                        chain.check_joints(&sol.q).is_ok(),
                        "{:?}",
                        chain.check_joints(&sol.q)
                    );
                    let fk = chain.forward(&sol.q);
                    let (deg, m) = crate::geometry::pose_distance(&fk, &target);
                    assert!(m <= opts.position_tolerance_m * 1.0001, "{m}");
                    assert!(
                        deg.to_radians() <= opts.rotation_tolerance_rad * 1.0001,
                        "{deg}"
                    );
                }
                Err(e) => failures.push(e.to_string()),
            }
        }
        times.sort_by(f64::total_cmp);
        iters.sort_unstable();
        let median = iters.get(iters.len() / 2).copied().unwrap_or(0);
        let max = iters.last().copied().unwrap_or(0);
        println!(
            "IK {name}: {ok}/{count} converged ({restarted} needed a restart), iterations median \
             {median} max {max}, time per solve median {:.0} us, p90 {:.0} us, max {:.0} us",
            times[times.len() / 2],
            times[times.len() * 9 / 10],
            times[times.len() - 1]
        );
        for f in &failures {
            println!("  failure: {f}");
        }
        assert_eq!(ok, count, "IK failures on {name}: {failures:?}");
    }

    #[test]
    fn ik_converges_on_random_reachable_poses() {
        let p = panda();
        let pc = p
            .chain("panda_link0", "panda_hand")
            .unwrap()
            .with_tip_offset(Iso3::translation(0.0, 0.0, 0.1034));
        let c = chiba();
        let arm = c.chain("base_link", "tool").unwrap();
        let opts = IkOptions::default();
        ik_batch("panda", &pc, 11, 60, &opts);
        ik_batch("chiba", &arm, 12, 60, &opts);
        // With a posture term (toward the middle of the limits).
        let mid: Vec<f64> = (0..arm.dof())
            .map(|i| 0.5 * (arm.lower_limits()[i] + arm.upper_limits()[i]))
            .collect();
        let with_posture = IkOptions {
            posture: Some(mid),
            ..IkOptions::default()
        };
        ik_batch("chiba+posture", &arm, 13, 60, &with_posture);
    }

    #[test]
    fn posture_term_moves_the_redundant_dof_only() {
        let c = chiba();
        let arm = c.chain("base_link", "tool").unwrap();
        let q0 = [0.3, 0.4, -0.2, 1.4, 0.3, 0.6, -0.2];
        let target = arm.forward(&q0);
        let posture = vec![0.0, 0.0, 1.0, 1.2, 0.0, 0.0, 0.0];
        let opts = IkOptions {
            posture: Some(posture.clone()),
            posture_gain: 0.2,
            max_iterations: 400,
            ..IkOptions::default()
        };
        let sol = arm.inverse(&target, &q0, &opts).unwrap();
        let dist = |q: &[f64]| -> f64 {
            q.iter()
                .zip(&posture)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        };
        let (deg, m) = crate::geometry::pose_distance(&arm.forward(&sol.q), &target);
        assert!(m < 1e-6 && deg < 1e-3);
        // Starting at an exact solution, the pull must still not increase the
        // distance to the posture.
        assert!(
            dist(&sol.q) <= dist(&q0) + 1e-9,
            "{} vs {}",
            dist(&sol.q),
            dist(&q0)
        );
    }

    #[test]
    fn panda_fk_reproduces_recorded_o_t_ee() {
        let p = panda();
        let chain = p
            .chain("panda_link0", "panda_hand")
            .unwrap()
            .with_tip_offset(Iso3::translation(0.0, 0.0, 0.1034));
        let (mut max_m, mut max_deg): (f64, f64) = (0.0, 0.0);
        for i in 0..12 {
            let path = shared_data(&format!(
                "data/franka_handeye_charuco/images_commit_0b9fe29/data/captured-data/pose_{i:02}/data.json"
            ));
            let text = std::fs::read_to_string(&path).unwrap();
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            let q: Vec<f64> = v["joint_pose"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let m: Vec<f64> = v["O_T_EE"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            let m: [f64; 16] = m.try_into().unwrap();
            let recorded = iso_from_row_major_4x4(&m);
            let fk = chain.forward_checked(&q).unwrap();
            let (deg, dist) = crate::geometry::pose_distance(&fk, &recorded);
            max_m = max_m.max(dist);
            max_deg = max_deg.max(deg);
            assert!(dist < 1e-5, "pose_{i:02}: position error {dist} m");
        }
        println!(
            "panda FK vs O_T_EE over 12 poses: max position error {max_m:.3e} m, \
             max rotation error {max_deg:.3e} deg"
        );
        assert!(max_deg < 1e-3, "rotation error {max_deg} deg");
    }

    #[test]
    fn bad_input_gives_clear_errors() {
        let bad = TEST_URDF.replace(r#"<parent link="c"/>"#, r#"<parent link="upper"/>"#);
        let e = Robot::from_urdf_str(&bad, "rigs/x.urdf")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("joint `jc`")
                && e.contains("parent link `upper`")
                && e.contains("rigs/x.urdf"),
            "{e}"
        );
        let e = Robot::from_urdf_file(Path::new("/nonexistent/robot.urdf"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/robot.urdf"), "{e}");
        let e = Robot::from_urdf_str("<robot name=", "broken.urdf")
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.urdf"), "{e}");
        let twice = TEST_URDF.replace(r#"<child link="e"/>"#, r#"<child link="c"/>"#);
        let e = Robot::from_urdf_str(&twice, "t.urdf")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`c`") && e.contains("two joints"), "{e}");

        let r = Robot::from_urdf_str(TEST_URDF, "toy.urdf").unwrap();
        let e = r.chain("a", "nowhere").unwrap_err().to_string();
        assert!(
            e.contains("`nowhere`") && e.contains("does not exist") && e.contains("toy.urdf"),
            "{e}"
        );
        let e = r.chain("e", "a").unwrap_err().to_string();
        assert!(e.contains("not a descendant"), "{e}");

        let chain = r.chain("a", "e").unwrap();
        let e = chain.check_joints(&[0.0, 0.0]).unwrap_err().to_string();
        assert!(e.contains("3 joints") && e.contains("got 2"), "{e}");
        let e = chain
            .forward_checked(&[0.0, f64::NAN, 0.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`jb`") && e.contains("NaN"), "{e}");
        let e = chain
            .forward_checked(&[0.0, 0.0, 2.5])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`jd`") && e.contains("2.5") && e.contains("[-2, 2]"),
            "{e}"
        );
        let e = chain
            .inverse(&Iso3::identity(), &[0.0; 2], &IkOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("got 2"), "{e}");

        // Unreachable target: a clear non-convergence error with the residual.
        let c = chiba();
        let arm = c.chain("base_link", "tool").unwrap();
        let far = Iso3::translation(3.0, 0.0, 0.5);
        match arm.inverse(
            &far,
            &[0.0, 0.3, 0.0, 1.0, 0.0, 0.3, 0.0],
            &IkOptions::default(),
        ) {
            Err(KinematicsError::IkDidNotConverge {
                position_error_m,
                best_q,
                ..
            }) => {
                assert!(position_error_m > 2.0);
                assert!(arm.check_joints(&best_q).is_ok());
            }
            other => panic!("expected IkDidNotConverge, got {other:?}"),
        }
        let e = arm
            .inverse(
                &far,
                &[0.0; 7],
                &IkOptions {
                    max_iterations: 5,
                    ..IkOptions::default()
                },
            )
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("did not converge") && e.contains("residual"),
            "{e}"
        );

        // relative_pose asks for every movable joint on the way.
        let e = c
            .relative_pose("tool", "thumb_tip_cam", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`thumb_base`") && e.contains("no value"), "{e}");
        let e = c
            .relative_pose("tool", "palm_left_cam", &[("nope", 0.0)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`nope`"), "{e}");
    }

    #[test]
    fn chiba_rig_structure() {
        let c = chiba();
        assert_eq!(c.root_link(), "base_link");
        for l in HAND_CAMERAS.iter().chain(&["palm", "tool", "flange"]) {
            assert!(c.has_link(l), "missing link {l}");
        }
        let arm = c.chain("base_link", "tool").unwrap();
        assert_eq!(
            arm.joint_names(),
            ["j1", "j2", "j3", "j4", "j5", "j6", "j7"]
        );
        for (i, name) in arm.joint_names().iter().enumerate() {
            let j = c.joint(name).unwrap();
            assert_eq!(j.kind, JointKind::Revolute);
            assert!(j.effort > 0.0);
            assert!((5.0..=8.0).contains(&arm.velocity_limits()[i]), "{name}");
        }
        // The first axis is inclined 45 deg from vertical.
        let a1 = c.joint("j1").unwrap().axis;
        assert!((a1.dot(&Vec3::z()).acos().to_degrees() - 45.0).abs() < 1e-6);
        for f in ["thumb", "left", "right"] {
            for part in ["base", "prox", "dist"] {
                assert!(c.joint(&format!("{f}_{part}")).is_some(), "{f}_{part}");
            }
            let cam = c.chain("tool", &format!("{f}_tip_cam"));
            assert!(cam.is_err(), "cameras hang off the palm, not the tool");
            assert_eq!(c.chain("palm", &format!("{f}_tip_cam")).unwrap().dof(), 3);
            assert_eq!(c.chain("palm", &format!("{f}_pad_cam")).unwrap().dof(), 2);
        }
        // Shoulder height 0.3..0.4 m above the base.
        let shoulder = c
            .relative_pose(
                "base_link",
                "shoulder_pitch_link",
                &[("j1", 0.0), ("j2", 0.0)],
            )
            .unwrap();
        let z = shoulder.translation.vector.z;
        assert!((0.3..=0.4).contains(&z), "shoulder at {z}");
    }

    #[test]
    fn chiba_preshape_points_every_camera_out_of_the_palm() {
        let c = chiba();
        let mut angles = Vec::new();
        for cam in HAND_CAMERAS {
            let tool_from_cam = c.relative_pose("tool", cam, CHIBA_PRESHAPE).unwrap();
            let axis = tool_from_cam.rotation * Vec3::z();
            let angle = axis.dot(&Vec3::z()).clamp(-1.0, 1.0).acos().to_degrees();
            let t = tool_from_cam.translation.vector;
            println!(
                "{cam:>15}: optical axis {angle:5.1} deg from tool +z, at ({:+.4}, {:+.4}, {:+.4}) m",
                t.x, t.y, t.z
            );
            assert!(angle < 40.0, "{cam}: optical axis {angle} deg from tool +z");
            assert!((10.0..=35.0).contains(&angle), "{cam}: tilt {angle} deg");
            assert!(
                t.norm() < 0.12,
                "{cam}: {} m from the tool origin",
                t.norm()
            );
            assert!((0.0..=0.12).contains(&t.z), "{cam}: tool z = {}", t.z);
            // Also consistent with the chain from the palm.
            angles.push((cam, angle));
        }
        for (i, (a, x)) in angles.iter().enumerate() {
            for (b, y) in &angles[i + 1..] {
                assert!(
                    (x - y).abs() > 1.0,
                    "{a} and {b} are tilted alike ({x}, {y} deg)"
                );
            }
        }
        // The pre-shape is within the finger limits.
        for (name, v) in CHIBA_PRESHAPE {
            let j = c.joint(name).unwrap();
            assert!(j.lower <= *v && *v <= j.upper, "{name}");
        }
        // relative_pose agrees with chains.
        let palm_from_tool = c.chain("palm", "tool").unwrap().forward(&[]);
        let tip = c.chain("palm", "thumb_tip_cam").unwrap();
        let q: Vec<f64> = tip
            .joint_names()
            .iter()
            .map(|n| CHIBA_PRESHAPE.iter().find(|(m, _)| m == n).unwrap().1)
            .collect();
        let a = palm_from_tool.inverse() * tip.forward(&q);
        let b = c
            .relative_pose("tool", "thumb_tip_cam", CHIBA_PRESHAPE)
            .unwrap();
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-15);
    }

    #[test]
    fn chiba_workspace_reaches_catch_poses() {
        let c = chiba();
        let arm = c.chain("base_link", "tool").unwrap();
        // Palm facing up (tool z = +z), and sideways (tool z = +y / -y).
        let up = UnitQuaternion::identity();
        let side_left =
            UnitQuaternion::from_axis_angle(&Vec3::x_axis(), -std::f64::consts::FRAC_PI_2);
        let side_right =
            UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2);
        let seeds: [[f64; 7]; 3] = [
            [0.0, 0.6, 0.0, 1.2, 0.0, 0.5, 0.0],
            [0.0, 0.8, 0.0, 0.6, 0.0, 0.3, 0.0],
            [0.5, 0.6, -0.5, 1.2, 0.5, 0.5, 0.5],
        ];
        let opts = IkOptions::default();
        let mut total = 0;
        let mut reached = 0;
        let mut misses = Vec::new();
        let start = Instant::now();
        // 0.5-0.7 m in front of the base (horizontal distance from the base
        // axis), within +-15 deg of straight ahead, 0.25-0.55 m high.
        for r in [0.5, 0.6, 0.7] {
            for az in [-15.0_f64, 0.0, 15.0] {
                let (x, y) = (r * az.to_radians().cos(), r * az.to_radians().sin());
                for z in [0.25, 0.4, 0.55] {
                    for (label, orient) in [("up", up), ("+y", side_left), ("-y", side_right)] {
                        total += 1;
                        let mut ok = false;
                        // Rotation about the palm normal is free for a catch.
                        'spin: for spin in 0..8 {
                            let about_normal = UnitQuaternion::from_axis_angle(
                                &Vec3::z_axis(),
                                spin as f64 * std::f64::consts::FRAC_PI_4,
                            );
                            let target =
                                Iso3::from_parts(Translation3::new(x, y, z), orient * about_normal);
                            for s in &seeds {
                                if let Ok(sol) = arm.inverse(&target, s, &opts) {
                                    assert!(arm.check_joints(&sol.q).is_ok());
                                    ok = true;
                                    break 'spin;
                                }
                            }
                        }
                        if ok {
                            reached += 1;
                        } else {
                            misses.push(format!("(r {r}, az {az}, z {z}) palm {label}"));
                        }
                    }
                }
            }
        }
        println!(
            "chiba workspace: {reached}/{total} catch poses reached ({:.1} ms total); misses: {misses:?}",
            start.elapsed().as_secs_f64() * 1e3
        );
        assert_eq!(reached, total, "unreachable: {misses:?}");
    }
}
