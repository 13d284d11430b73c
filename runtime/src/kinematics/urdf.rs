//! The robot: the link/joint tree parsed from URDF (via urdf-rs) and
//! validated, its queries, and the pose between any two links.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Translation3, Unit, UnitQuaternion};

use super::KinematicsError;
use super::joint::{JointInfo, JointKind, joint_motion};
use super::xml_depth::{MAX_URDF_DEPTH, too_deep};
use crate::geometry::{Iso3, Vec3};

/// A robot: the parsed and validated URDF link/joint tree.
#[derive(Debug, Clone)]
pub struct Robot {
    pub(super) name: String,
    pub(super) source: String,
    pub(super) root: String,
    pub(super) links: Vec<String>,
    pub(super) link_set: HashSet<String>,
    pub(super) joints: Vec<JointInfo>,
    pub(super) joint_index: HashMap<String, usize>,
    /// child link -> index of the joint whose child it is
    pub(super) parent_joint: HashMap<String, usize>,
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `R = Rz(yaw) Ry(pitch) Rx(roll)` (URDF fixed-axis rpy) with translation.
pub fn pose_from_xyz_rpy(xyz: &[f64; 3], rpy: &[f64; 3]) -> Iso3 {
    let rx = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), rpy[0]);
    let ry = UnitQuaternion::from_axis_angle(&Vec3::y_axis(), rpy[1]);
    let rz = UnitQuaternion::from_axis_angle(&Vec3::z_axis(), rpy[2]);
    Iso3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rz * ry * rx)
}

/// The URDF origin of `pose`: `xyz` (m) and fixed-axis `rpy` (rad,
/// `R = Rz(yaw) Ry(pitch) Rx(roll)`), the inverse of
/// [`pose_from_xyz_rpy`] (pitch in `[-pi/2, pi/2]`). Negative zeros are
/// made positive, so that a written origin never reads `-0`.
pub fn xyz_rpy_of(pose: &Iso3) -> ([f64; 3], [f64; 3]) {
    let t = pose.translation.vector;
    let (roll, pitch, yaw) = pose.rotation.euler_angles();
    let positive_zero = |x: f64| x + 0.0;
    (
        [t.x, t.y, t.z].map(positive_zero),
        [roll, pitch, yaw].map(positive_zero),
    )
}

/// URDF text parsed by urdf-rs, after [`xml_depth`](super::xml_depth)'s
/// bound on its nesting (a deeper file would overflow urdf-rs's stack):
/// every reader of a URDF goes through here. `source` names the file in
/// errors.
pub fn read_urdf(text: &str, source: &str) -> Result<urdf_rs::Robot, KinematicsError> {
    if let Some(line) = too_deep(text, MAX_URDF_DEPTH) {
        return Err(KinematicsError::TooDeep {
            file: source.to_string(),
            line,
            limit: MAX_URDF_DEPTH,
        });
    }
    urdf_rs::read_from_string(text).map_err(|e| KinematicsError::Parse {
        file: source.to_string(),
        message: e.to_string(),
    })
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

    /// Parses (through [`read_urdf`]) and validates URDF text; `source`
    /// (e.g. the file name) is used in error messages.
    pub fn from_urdf_str(text: &str, source: &str) -> Result<Robot, KinematicsError> {
        Robot::from_parsed(read_urdf(text, source)?, source)
    }

    /// Validates a URDF already parsed (or built in code); `source` names
    /// it in errors. Linear in the number of links and joints.
    pub fn from_parsed(urdf: urdf_rs::Robot, source: &str) -> Result<Robot, KinematicsError> {
        let file = source.to_string();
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
            check_joint_links(j, &file, &link_set, &joints, &parent_joint, &invalid)?;
            let info = joint_info(j, &invalid)?;
            parent_joint.insert(j.child.link.clone(), joints.len());
            joint_index.insert(j.name.clone(), joints.len());
            joints.push(info);
        }
        let root = tree_root(&links, &joints, &parent_joint, &invalid)?;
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

    /// Every joint (fixed ones included) on the way from `ancestor` down to
    /// `link`, in order: the URDF joints a chain between them is made of.
    /// `link` must be `ancestor` or one of its descendants.
    pub fn joint_path(
        &self,
        ancestor: &str,
        link: &str,
    ) -> Result<Vec<&JointInfo>, KinematicsError> {
        self.check_link(ancestor, link, ancestor)?;
        self.check_link(ancestor, link, link)?;
        let mut path = Vec::new();
        let mut cur = link;
        while cur != ancestor {
            let Some(&ji) = self.parent_joint.get(cur) else {
                return Err(KinematicsError::NotDescendant {
                    file: self.source.clone(),
                    base: ancestor.into(),
                    tip: link.into(),
                    root: self.root.clone(),
                });
            };
            path.push(&self.joints[ji]);
            cur = &self.joints[ji].parent;
        }
        path.reverse();
        Ok(path)
    }

    /// Joint indices from the root down to `link` (root first).
    pub(super) fn path_from_root(&self, link: &str) -> Vec<usize> {
        let mut path = Vec::new();
        let mut cur = link;
        while let Some(&ji) = self.parent_joint.get(cur) {
            path.push(ji);
            cur = &self.joints[ji].parent;
        }
        path.reverse();
        path
    }

    /// `Ok` if the URDF has `link`; else the error naming the link, the
    /// chain `base -> tip` being built and the URDF file.
    pub(super) fn check_link(
        &self,
        base: &str,
        tip: &str,
        link: &str,
    ) -> Result<(), KinematicsError> {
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

/// The structural checks of one joint against the links and the joints
/// before it: both links exist, they differ, the child has no other parent.
fn check_joint_links(
    j: &urdf_rs::Joint,
    file: &str,
    link_set: &HashSet<String>,
    joints: &[JointInfo],
    parent_joint: &HashMap<String, usize>,
    invalid: &impl Fn(String) -> KinematicsError,
) -> Result<(), KinematicsError> {
    for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
        if !link_set.contains(link) {
            return Err(KinematicsError::MissingLink {
                file: file.to_string(),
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
    Ok(())
}

/// One joint's kind, origin, unit axis, limits and mimic, validated.
fn joint_info(
    j: &urdf_rs::Joint,
    invalid: &impl Fn(String) -> KinematicsError,
) -> Result<JointInfo, KinematicsError> {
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
    Ok(JointInfo {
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
    })
}

/// The one root link of the tree; errors if the links do not form one tree
/// or the joints form a cycle. Linear in the number of links.
fn tree_root(
    links: &[String],
    joints: &[JointInfo],
    parent_joint: &HashMap<String, usize>,
    invalid: &impl Fn(String) -> KinematicsError,
) -> Result<String, KinematicsError> {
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
    // With exactly one root and at most one parent per link, a link the
    // walk down from the root does not reach hangs off a cycle.
    let reached = reached_from(&root, links, joints);
    if let Some(lost) = links.iter().find(|l| !reached.contains(l.as_str())) {
        let on_cycle = cycle_member(lost, joints, parent_joint);
        return Err(invalid(format!(
            "link `{on_cycle}` is on a cycle of joints (it never reaches the root `{root}`)"
        )));
    }
    Ok(root)
}

/// Every link below `root` (itself included), walked down once with an
/// explicit stack (a long chain must not recurse).
fn reached_from<'a>(
    root: &'a str,
    links: &'a [String],
    joints: &'a [JointInfo],
) -> HashSet<&'a str> {
    let mut children: HashMap<&str, Vec<&str>> = HashMap::with_capacity(links.len());
    for j in joints {
        children.entry(&j.parent).or_default().push(&j.child);
    }
    let mut reached = HashSet::with_capacity(links.len());
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        if reached.insert(l) {
            stack.extend(children.get(l).into_iter().flatten());
        }
    }
    reached
}

/// A link on the cycle that `start` hangs off: the first one met twice
/// walking up its parents (each link has at most one).
fn cycle_member<'a>(
    start: &'a str,
    joints: &'a [JointInfo],
    parent_joint: &HashMap<String, usize>,
) -> &'a str {
    let mut seen = HashSet::new();
    let mut cur = start;
    while seen.insert(cur) {
        match parent_joint.get(cur) {
            Some(&ji) => cur = &joints[ji].parent,
            None => break,
        }
    }
    cur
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
