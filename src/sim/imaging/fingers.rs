//! The fingers as capsules in the tool frame, from the rig's URDF at its
//! catch pre-shape.

use nalgebra::Point3;

use super::{Capsule, ImagingError};
use crate::geometry::{Iso3, Vec3};
use crate::kinematics::urdf::pose_from_xyz_rpy;
use crate::rig::Rig;

/// Radius of a finger segment whose link has no usable geometry (m).
pub const DEFAULT_FINGER_RADIUS_M: f64 = 0.008;

/// The fingers at the rig's `hand_preshape`, in the TOOL frame: one
/// capsule per shape (collision geometry if the link has any, else its
/// visual geometry) of every link moved directly by a pre-shape joint.
///
/// A box becomes the capsule along its longest side with the mean
/// half-width of the other two as radius, spanning the box's length; a cylinder or
/// capsule keeps its radius and length (axis z); a sphere is a capsule of
/// zero length. A link with no such geometry (or only meshes) gets a
/// capsule of [`DEFAULT_FINGER_RADIUS_M`] from its origin to each child
/// joint's origin. Links moved by no pre-shape joint (the palm) are not
/// included: the hand cameras look away from the palm.
pub fn finger_capsules(rig: &Rig) -> Result<Vec<Capsule>, ImagingError> {
    let text = String::from_utf8_lossy(&rig.files.urdf);
    let urdf = crate::kinematics::read_urdf(&text, &rig.files.urdf_file)
        .map_err(|e| ImagingError::Urdf(e.to_string()))?;
    let tool_from_tool_link = tool_from_tool_link(rig)?;
    let values: Vec<(&str, f64)> = rig
        .hand_preshape
        .iter()
        .map(|(k, v)| (k.as_str(), *v))
        .collect();
    let mut out = Vec::new();
    for joint in rig.hand_preshape.keys() {
        let Some(info) = rig.robot.joint(joint) else {
            continue;
        };
        let link_pose = rig
            .robot
            .relative_pose(rig.arm.tip_link(), &info.child, &values)
            .map_err(|e| ImagingError::Finger {
                link: info.child.clone(),
                message: e.to_string(),
            })?;
        let tool_from_link = tool_from_tool_link * link_pose;
        let link = urdf.links.iter().find(|l| l.name == info.child);
        let shapes = link.map(link_shapes).unwrap_or_default();
        if shapes.is_empty() {
            out.extend(origin_capsules(rig, &info.child, &tool_from_link));
        }
        out.extend(shapes.iter().map(|c| transform(&tool_from_link, c)));
    }
    Ok(out)
}

/// `tool_from_tool_link`: the rig's tool offset, undone.
fn tool_from_tool_link(rig: &Rig) -> Result<Iso3, ImagingError> {
    let to_link = rig
        .robot
        .chain(rig.arm.base_link(), rig.arm.tip_link())
        .map_err(|e| ImagingError::Finger {
            link: rig.arm.tip_link().to_string(),
            message: e.to_string(),
        })?;
    let world_from_tool = rig.arm.forward(&rig.home_joints);
    let world_from_link = to_link.forward(&rig.home_joints);
    Ok(world_from_tool.inverse() * world_from_link)
}

/// The capsules of a link's geometry in the link frame.
fn link_shapes(link: &urdf_rs::Link) -> Vec<Capsule> {
    let shapes: Vec<(&urdf_rs::Pose, &urdf_rs::Geometry)> = if link.collision.is_empty() {
        link.visual
            .iter()
            .map(|v| (&v.origin, &v.geometry))
            .collect()
    } else {
        link.collision
            .iter()
            .map(|c| (&c.origin, &c.geometry))
            .collect()
    };
    shapes
        .into_iter()
        .filter_map(|(origin, g)| {
            let cap = shape_capsule(g)?;
            Some(transform(
                &pose_from_xyz_rpy(&origin.xyz.0, &origin.rpy.0),
                &cap,
            ))
        })
        .collect()
}

/// The capsule of one URDF shape in its own frame (`None` for a mesh).
fn shape_capsule(g: &urdf_rs::Geometry) -> Option<Capsule> {
    let along = |axis: usize, half: f64, radius_m: f64| {
        let mut a = Vec3::zeros();
        a[axis] = half.max(0.0);
        Capsule {
            a: -a,
            b: a,
            radius_m,
        }
    };
    match g {
        urdf_rs::Geometry::Box { size } => {
            let k = (0..3).max_by(|&i, &j| size[i].total_cmp(&size[j]))?;
            let r = 0.25 * (0..3).filter(|&i| i != k).map(|i| size[i]).sum::<f64>();
            Some(along(k, 0.5 * size[k] - r, r))
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            Some(along(2, 0.5 * length - radius, *radius))
        }
        urdf_rs::Geometry::Capsule { radius, length } => Some(along(2, 0.5 * length, *radius)),
        urdf_rs::Geometry::Sphere { radius } => Some(along(2, 0.0, *radius)),
        urdf_rs::Geometry::Mesh { .. } => None,
    }
}

/// Capsules from a link's origin to each of its child joints' origins
/// (longer than 1 mm), in the tool frame.
fn origin_capsules(rig: &Rig, link: &str, tool_from_link: &Iso3) -> Vec<Capsule> {
    rig.robot
        .joints()
        .iter()
        .filter(|j| j.parent == link && j.origin.translation.vector.norm() > 1e-3)
        .map(|j| {
            transform(
                tool_from_link,
                &Capsule {
                    a: Vec3::zeros(),
                    b: j.origin.translation.vector,
                    radius_m: DEFAULT_FINGER_RADIUS_M,
                },
            )
        })
        .collect()
}

fn transform(a_from_b: &Iso3, c: &Capsule) -> Capsule {
    Capsule {
        a: (a_from_b * Point3::from(c.a)).coords,
        b: (a_from_b * Point3::from(c.b)).coords,
        radius_m: c.radius_m,
    }
}
