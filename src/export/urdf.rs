//! A URDF snippet of the calibrated camera frames, and the same transforms
//! as a ROS 2 launch list of `static_transform_publisher`s.
//!
//! `cameras.urdf`: a `<robot>` whose children are to be pasted into the
//! rig's URDF (before its `</robot>`): per camera a link
//! `<camera>_optical_frame` (z forward, x right, y down: the optical
//! convention of [`crate::camera`]) and a fixed joint
//! `<camera>_optical_joint` to it from
//! * the rig's tool link (hand cameras), origin `tool_link_from_tool *
//!   tool_from_cam` (the rig's `tool_offset` then the bundle's
//!   `tool_from_cam`; the fingers at the rig's `hand_preshape`, as
//!   calibrated: a camera on a finger link gets a `NOTE` comment naming
//!   the link and the pre-shape it holds at), or
//! * the rig's base link (external cameras: tagan's world frame), origin
//!   `world_from_cam`.
//!
//! Origins are `xyz` (m) and URDF fixed-axis `rpy` (rad, `R = Rz(yaw)
//! Ry(pitch) Rx(roll)`) by [`xyz_rpy_of`], the inverse of the URDF
//! reader's `pose_from_xyz_rpy`, every number in its shortest round-trip
//! form.
//! `static_transforms.launch.py`: one `tf2_ros static_transform_publisher`
//! node per camera with the same parent, child and transform (translation
//! and quaternion, the ROS 2 Humble+ named arguments).

use super::{ExportCamera, ExportError, ExportFile, ExportInput, FingerCamera, UNSOLVED_MARK, num};
use crate::geometry::Iso3;
use crate::kinematics::urdf::xyz_rpy_of;

/// The link the snippet adds for `camera`.
pub fn optical_frame(camera: &str) -> String {
    format!("{camera}_optical_frame")
}

/// The files of a URDF export.
pub fn files(input: &ExportInput) -> Result<Vec<ExportFile>, ExportError> {
    let frames = frames_of(input)?;
    let fingers = input.finger_cameras()?;
    Ok(vec![
        ExportFile {
            name: "cameras.urdf".into(),
            text: urdf_text(input, &frames, &fingers),
        },
        ExportFile {
            name: "static_transforms.launch.py".into(),
            text: launch_text(input, &frames, &fingers),
        },
    ])
}

/// The note of camera `c` if it is on a finger link.
fn finger_note(fingers: &[FingerCamera], c: &ExportCamera) -> Option<String> {
    fingers
        .iter()
        .find(|f| f.camera == c.name)
        .map(|f| f.note())
}

/// Per camera: its parent URDF link and `parent_link_from_cam`.
fn frames_of<'a>(
    input: &'a ExportInput,
) -> Result<Vec<(&'a ExportCamera, String, Iso3)>, ExportError> {
    let rig = input.rig;
    let rig_err = |message: String| ExportError::Rig {
        path: rig.origin.to_string().into(),
        message,
    };
    let spec = rig.spec().map_err(|e| rig_err(e.to_string()))?;
    let tool_link_from_tool = match &spec.tool_offset {
        Some(p) => p
            .to_iso()
            .map_err(|e| rig_err(format!("tool_offset: {e}")))?,
        None => Iso3::identity(),
    };
    let mut out = Vec::new();
    for c in &input.cameras {
        let link = optical_frame(&c.name);
        if rig.robot.has_link(&link) {
            return Err(rig_err(format!(
                "camera `{}`: the rig's URDF already has a link `{link}`",
                c.name
            )));
        }
        let (parent, pose) = if c.parent == "tool" {
            (
                spec.tool_link.clone(),
                tool_link_from_tool * c.parent_from_cam,
            )
        } else {
            (spec.base_link.clone(), c.parent_from_cam)
        };
        out.push((c, parent, pose));
    }
    Ok(out)
}

fn urdf_text(
    input: &ExportInput,
    frames: &[(&ExportCamera, String, Iso3)],
    fingers: &[FingerCamera],
) -> String {
    let b = input.bundle;
    let mut s = format!(
        "<?xml version=\"1.0\"?>\n<!-- Exported by tagan {} from a calibration of rig {} ({}, {}).\n     Paste the links and joints below into the rig's URDF, before </robot>.\n     Optical frames: z forward, x right, y down. -->\n<robot name=\"{}_calibrated_cameras\">\n",
        env!("CARGO_PKG_VERSION"),
        b.rig.name,
        b.provenance.method,
        b.provenance.created_utc,
        b.rig.name
    );
    for (c, parent, pose) in frames {
        let (xyz, rpy) = xyz_rpy_of(pose);
        let link = optical_frame(&c.name);
        if c.unsolved {
            s.push_str(&format!("  <!-- {}: {UNSOLVED_MARK} -->\n", c.name));
        }
        if let Some(note) = finger_note(fingers, c) {
            // `--` may not appear inside an XML comment.
            s.push_str(&format!("  <!-- NOTE: {} -->\n", note.replace("--", "- -")));
        }
        s.push_str(&format!(
            "  <link name=\"{link}\"/>\n  <joint name=\"{}_optical_joint\" type=\"fixed\">\n    <parent link=\"{parent}\"/>\n    <child link=\"{link}\"/>\n    <origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\n  </joint>\n",
            c.name,
            num(xyz[0]),
            num(xyz[1]),
            num(xyz[2]),
            num(rpy[0]),
            num(rpy[1]),
            num(rpy[2]),
        ));
    }
    s.push_str("</robot>\n");
    s
}

fn launch_text(
    input: &ExportInput,
    frames: &[(&ExportCamera, String, Iso3)],
    fingers: &[FingerCamera],
) -> String {
    let mut s = format!(
        "#{}\n# The calibrated camera frames as static transforms (ROS 2).\nfrom launch import LaunchDescription\nfrom launch_ros.actions import Node\n\n\ndef generate_launch_description():\n    return LaunchDescription([\n",
        super::provenance_comment(input.bundle).trim_start_matches('#')
    );
    for (c, parent, pose) in frames {
        let t = pose.translation.vector;
        let q = pose.rotation.coords; // x, y, z, w
        if c.unsolved {
            s.push_str(&format!("        # {}: {UNSOLVED_MARK}\n", c.name));
        }
        if let Some(note) = finger_note(fingers, c) {
            s.push_str(&format!("        # NOTE: {note}\n"));
        }
        let args = [
            ("--x", num(t.x)),
            ("--y", num(t.y)),
            ("--z", num(t.z)),
            ("--qx", num(q.x)),
            ("--qy", num(q.y)),
            ("--qz", num(q.z)),
            ("--qw", num(q.w)),
            ("--frame-id", parent.clone()),
            ("--child-frame-id", optical_frame(&c.name)),
        ]
        .iter()
        .map(|(k, v)| format!("\"{k}\", \"{v}\""))
        .collect::<Vec<_>>()
        .join(", ");
        s.push_str(&format!(
            "        Node(\n            package=\"tf2_ros\",\n            executable=\"static_transform_publisher\",\n            name=\"{}_optical_frame_tf\",\n            arguments=[{args}],\n        ),\n",
            c.name
        ));
    }
    s.push_str("    ])\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::Bundle;
    use crate::export::ExportOptions;
    use crate::kinematics::urdf::pose_from_xyz_rpy;
    use crate::rig::Rig;

    /// The shipped bundle's export input on its bundled rig.
    fn shipped() -> (Rig, Bundle) {
        let rig = crate::testdata::rig("chiba-mvhand");
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let bundle = Bundle::load(&root.join("calibrations/chiba-mvhand.yaml"), &rig).unwrap();
        (rig, bundle)
    }

    #[test]
    fn each_written_origin_reads_back_through_urdf_rs_as_its_pose() {
        let (rig, bundle) = shipped();
        let opts = ExportOptions {
            include_unsolved: true,
            cameras: Vec::new(),
        };
        let input = ExportInput::new(&bundle, &rig, &opts).unwrap();
        let frames = frames_of(&input).unwrap();
        let text = urdf_text(&input, &frames, &input.finger_cameras().unwrap());
        let robot = urdf_rs::read_from_string(&text).unwrap();
        assert_eq!(robot.joints.len(), frames.len());
        for (c, parent, pose) in &frames {
            let name = format!("{}_optical_joint", c.name);
            let j = robot.joints.iter().find(|j| j.name == name).unwrap();
            assert_eq!(&j.parent.link, parent);
            let back = pose_from_xyz_rpy(&j.origin.xyz.0, &j.origin.rpy.0);
            let dt = (back.translation.vector - pose.translation.vector).norm();
            let dr = back.rotation.angle_to(&pose.rotation);
            assert!(dt < 1e-12 && dr < 1e-12, "{name}: {dt} m, {dr} rad");
        }
    }
}
