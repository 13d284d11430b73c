//! The rig's fingerprint: the values of a rig that a calibration depends on
//! (kinematics, camera identities and image sizes, targets), hashed in a
//! canonical form so that comments, key order and number spelling in
//! `rig.yaml` or the URDF do not matter, and compared field by field so that
//! a bundle refused for its rig says what changed.
//!
//! Left out on purpose: nominal lens values, nominal camera and target
//! poses (`tool_pose`, `world_pose`, target `pose`: starting points the
//! calibration replaces), home joints, rates, Bayer patterns, the catch
//! region and the joints' velocity and effort limits.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::RigFile;
use crate::board::{BoardSpec, Mount};
use crate::geometry::Iso3;
use crate::kinematics::urdf::xyz_rpy_of;
use crate::kinematics::{JointInfo, KinematicsError, Robot};

/// A rigid transform as numbers: translation (m) and URDF fixed-axis
/// roll-pitch-yaw (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PosePrint {
    /// Translation, metres.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw, radians.
    pub rpy: [f64; 3],
}

impl PosePrint {
    /// The numbers of `pose`, as a URDF origin reads them
    /// ([`xyz_rpy_of`]: negative zeros made positive, so that `-0` and `0`
    /// in a file are the same rig).
    pub fn of(pose: &Iso3) -> PosePrint {
        let (xyz, rpy) = xyz_rpy_of(pose);
        PosePrint { xyz, rpy }
    }
}

/// One URDF joint on the way from the base to the tool or a hand camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPrint {
    /// Joint name.
    pub name: String,
    /// URDF type (`revolute`, `fixed`, ...).
    #[serde(rename = "type")]
    pub kind: String,
    /// Parent link.
    pub parent: String,
    /// Child link.
    pub child: String,
    /// `parent_from_joint`.
    pub origin: PosePrint,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
    /// Position limits `[lower, upper]`; `None` when unlimited (continuous).
    pub limits: Option<[f64; 2]>,
}

/// A camera's identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraPrint {
    /// Camera name.
    pub name: String,
    /// `hand` or `external`.
    pub kind: super::CameraKind,
    /// URDF link of a hand camera mounted on one.
    pub link: Option<String>,
    /// Image size `[width, height]`, pixels.
    pub resolution: [u32; 2],
    /// Lens model name (`brown-conrady`, ...).
    pub lens_model: String,
}

/// A target's identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetPrint {
    /// Target name.
    pub name: String,
    /// Where it is fixed.
    pub mount: Mount,
    /// The board.
    pub board: BoardSpec,
}

/// The values of a rig a calibration depends on; see the module doc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFingerprint {
    /// World frame link.
    pub base_link: String,
    /// Tool link.
    pub tool_link: String,
    /// `tool_link_from_tool` (identity when the rig gives none).
    pub tool_offset: PosePrint,
    /// Every URDF joint from the base to the tool and to each hand
    /// camera's link, in the order first met.
    pub joints: Vec<JointPrint>,
    /// Finger joint values, rad.
    pub hand_preshape: BTreeMap<String, f64>,
    /// The cameras, in file order.
    pub cameras: Vec<CameraPrint>,
    /// The targets, in file order.
    pub targets: Vec<TargetPrint>,
}

/// `x` with a negative zero made positive.
fn canon(x: f64) -> f64 {
    x + 0.0
}

fn joint_print(j: &JointInfo) -> JointPrint {
    let limited = j.lower.is_finite() && j.upper.is_finite();
    JointPrint {
        name: j.name.clone(),
        kind: j.kind.as_str().to_string(),
        parent: j.parent.clone(),
        child: j.child.clone(),
        origin: PosePrint::of(&j.origin),
        axis: [j.axis.x, j.axis.y, j.axis.z].map(canon),
        limits: limited.then(|| [canon(j.lower), canon(j.upper)]),
    }
}

impl RigFingerprint {
    /// The fingerprint of a validated rig file: `robot` is its URDF and
    /// `tool_offset` its parsed `tool_offset`.
    pub(super) fn of(
        spec: &RigFile,
        robot: &Robot,
        tool_offset: &Iso3,
    ) -> Result<RigFingerprint, KinematicsError> {
        let mut joints: Vec<JointPrint> = Vec::new();
        // The names met so far, so that a long arm stays linear.
        let mut met = std::collections::HashSet::new();
        let ends = std::iter::once(&spec.tool_link)
            .chain(spec.cameras.iter().filter_map(|c| c.link.as_ref()));
        for end in ends {
            for j in robot.joint_path(&spec.base_link, end)? {
                if met.insert(j.name.as_str()) {
                    joints.push(joint_print(j));
                }
            }
        }
        let cameras = spec
            .cameras
            .iter()
            .map(|c| CameraPrint {
                name: c.name.clone(),
                kind: if c.world_pose.is_some() {
                    super::CameraKind::External
                } else {
                    super::CameraKind::Hand
                },
                link: c.link.clone(),
                resolution: c.resolution,
                lens_model: c.lens.model.name().to_string(),
            })
            .collect();
        let targets = spec
            .targets
            .iter()
            .map(|t| TargetPrint {
                name: t.name.clone(),
                mount: t.mount,
                board: t.board.clone(),
            })
            .collect();
        Ok(RigFingerprint {
            base_link: spec.base_link.clone(),
            tool_link: spec.tool_link.clone(),
            tool_offset: PosePrint::of(tool_offset),
            joints,
            hand_preshape: spec
                .hand_preshape
                .iter()
                .map(|(k, v)| (k.clone(), canon(*v)))
                .collect(),
            cameras,
            targets,
        })
    }

    /// SHA-256 (hex) of the canonical serialisation: JSON with the struct's
    /// fixed field order, sorted maps and every number in Rust's shortest
    /// round-trip form (so two rigs hash alike exactly when every number
    /// is bit for bit equal).
    pub fn hash(&self) -> String {
        let canonical = serde_json::to_string(self).unwrap_or_else(|e| {
            // Only non-string map keys or a failing Serialize impl could
            // fail; the fingerprint has neither. Hash the debug form.
            format!("{self:?} {e}")
        });
        let digest = Sha256::digest(canonical.as_bytes());
        digest.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// What changed from `self` (the old rig) to `new`, one line per change,
    /// e.g. ``joint `j3` origin xyz (0, 0, 0.3) -> (0, 0, 0.31)``. Empty
    /// when the two are equal.
    pub fn diff(&self, new: &RigFingerprint) -> Vec<String> {
        let mut out = Vec::new();
        let mut field = |what: String, a: String, b: String| {
            if a != b {
                out.push(format!("{what} {a} -> {b}"));
            }
        };
        field(
            "base link".into(),
            self.base_link.clone(),
            new.base_link.clone(),
        );
        field(
            "tool link".into(),
            self.tool_link.clone(),
            new.tool_link.clone(),
        );
        pose_diff(
            &mut field,
            "tool offset",
            &self.tool_offset,
            &new.tool_offset,
        );
        diff_joints(&self.joints, &new.joints, &mut out);
        diff_preshape(&self.hand_preshape, &new.hand_preshape, &mut out);
        diff_cameras(&self.cameras, &new.cameras, &mut out);
        diff_targets(&self.targets, &new.targets, &mut out);
        out
    }
}

/// A number for a change line: rounded to 1e-9 (so that `0.31` is not
/// `0.31000000000000005`), in full when rounding would hide the change.
fn num(x: f64) -> String {
    format!("{}", canon((x * 1e9).round() / 1e9))
}

fn nums(v: &[f64], other: &[f64]) -> (String, String) {
    let show = |v: &[f64], full: bool| {
        let parts: Vec<String> = v
            .iter()
            .map(|x| if full { format!("{x}") } else { num(*x) })
            .collect();
        match parts.as_slice() {
            [one] => one.clone(),
            _ => format!("({})", parts.join(", ")),
        }
    };
    let (a, b) = (show(v, false), show(other, false));
    if a == b && v != other {
        (show(v, true), show(other, true))
    } else {
        (a, b)
    }
}

type Field<'a> = dyn FnMut(String, String, String) + 'a;

fn vec_field(field: &mut Field<'_>, what: String, a: &[f64], b: &[f64]) {
    if a != b {
        let (x, y) = nums(a, b);
        field(what, x, y);
    }
}

fn pose_diff(field: &mut Field<'_>, what: &str, a: &PosePrint, b: &PosePrint) {
    vec_field(field, format!("{what} xyz"), &a.xyz, &b.xyz);
    vec_field(field, format!("{what} rpy"), &a.rpy, &b.rpy);
}

/// Lines for items only in one list, by name.
fn added_removed<T>(kind: &str, old: &[T], new: &[T], name: fn(&T) -> &str, out: &mut Vec<String>) {
    for o in old {
        if !new.iter().any(|n| name(n) == name(o)) {
            out.push(format!("{kind} `{}` removed", name(o)));
        }
    }
    for n in new {
        if !old.iter().any(|o| name(o) == name(n)) {
            out.push(format!("{kind} `{}` added", name(n)));
        }
    }
}

fn diff_joints(old: &[JointPrint], new: &[JointPrint], out: &mut Vec<String>) {
    added_removed("joint", old, new, |j| &j.name, out);
    for a in old {
        let Some(b) = new.iter().find(|b| b.name == a.name) else {
            continue;
        };
        let mut field = |what: String, x: String, y: String| {
            if x != y {
                out.push(format!("joint `{}` {what} {x} -> {y}", a.name));
            }
        };
        field("type".into(), a.kind.clone(), b.kind.clone());
        field(
            "links".into(),
            format!("{} -> {}", a.parent, a.child),
            format!("{} -> {}", b.parent, b.child),
        );
        pose_diff(&mut field, "origin", &a.origin, &b.origin);
        vec_field(&mut field, "axis".into(), &a.axis, &b.axis);
        let lim = |l: &Option<[f64; 2]>| l.map(|l| l.to_vec()).unwrap_or_default();
        if a.limits != b.limits {
            let (x, y) = nums(&lim(&a.limits), &lim(&b.limits));
            field(
                "limits".into(),
                x.replace("()", "none"),
                y.replace("()", "none"),
            );
        }
    }
}

fn diff_preshape(old: &BTreeMap<String, f64>, new: &BTreeMap<String, f64>, out: &mut Vec<String>) {
    for (j, a) in old {
        match new.get(j) {
            None => out.push(format!("hand_preshape `{j}` removed")),
            Some(b) if a != b => {
                let (x, y) = nums(&[*a], &[*b]);
                out.push(format!("hand_preshape `{j}` {x} -> {y}"));
            }
            Some(_) => {}
        }
    }
    for j in new.keys().filter(|j| !old.contains_key(*j)) {
        out.push(format!("hand_preshape `{j}` added"));
    }
}

fn diff_cameras(old: &[CameraPrint], new: &[CameraPrint], out: &mut Vec<String>) {
    added_removed("camera", old, new, |c| &c.name, out);
    for a in old {
        let Some(b) = new.iter().find(|b| b.name == a.name) else {
            continue;
        };
        let mut field = |what: &str, x: String, y: String| {
            if x != y {
                out.push(format!("camera `{}` {what} {x} -> {y}", a.name));
            }
        };
        let res = |r: [u32; 2]| format!("{}x{}", r[0], r[1]);
        let link = |l: &Option<String>| l.clone().unwrap_or_else(|| "none".into());
        field("kind", format!("{:?}", a.kind), format!("{:?}", b.kind));
        field("link", link(&a.link), link(&b.link));
        field("resolution", res(a.resolution), res(b.resolution));
        field("lens model", a.lens_model.clone(), b.lens_model.clone());
    }
}

fn diff_targets(old: &[TargetPrint], new: &[TargetPrint], out: &mut Vec<String>) {
    added_removed("target", old, new, |t| &t.name, out);
    for a in old {
        let Some(b) = new.iter().find(|b| b.name == a.name) else {
            continue;
        };
        if a.mount != b.mount {
            out.push(format!(
                "target `{}` mount {:?} -> {:?}",
                a.name, a.mount, b.mount
            ));
        }
        if a.board != b.board {
            out.push(format!(
                "target `{}` board {} -> {}",
                a.name,
                a.board.describe(),
                b.board.describe()
            ));
        }
    }
}
