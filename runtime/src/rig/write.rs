//! Writing a rig file: a fresh, documented `rig.yaml` (a header comment per
//! section). The YAML library keeps no comments, so a rig that tagan
//! writes (`tagan rig new`, the window's Save) is this file, not the
//! user's earlier one with its comments.

use serde::Serialize;
use serde_json::Value;

use super::{RigCameraFile, RigFile, RigTargetFile};

/// A YAML scalar for a string: plain when it cannot be read as anything
/// else, double-quoted (JSON escapes, valid YAML) otherwise.
fn scalar(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
        && !matches!(
            s.to_ascii_lowercase().as_str(),
            "true" | "false" | "null" | "yes" | "no" | "on" | "off" | "y" | "n" | "nan" | "inf"
        );
    if plain {
        s.to_string()
    } else {
        Value::String(s.to_string()).to_string()
    }
}

/// A value in YAML flow style (`{key: value, ...}`, `[a, b]`); numbers in
/// their shortest round-trip form. Non-finite numbers cannot be written
/// (a validated rig has none): they come out as `null` and fail to load.
fn flow(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => scalar(s),
        Value::Array(a) => format!("[{}]", a.iter().map(flow).collect::<Vec<_>>().join(", ")),
        Value::Object(o) => {
            // The tag of a tagged enum first (`type: checkerboard, ...`).
            let mut keys: Vec<&String> = o.keys().collect();
            keys.sort_by_key(|k| k.as_str() != "type");
            let parts: Vec<String> = keys
                .iter()
                .map(|k| format!("{}: {}", scalar(k), flow(&o[k.as_str()])))
                .collect();
            format!("{{{}}}", parts.join(", "))
        }
    }
}

/// Any serialisable value in flow style.
fn flow_of<T: Serialize>(x: &T) -> String {
    serde_json::to_value(x)
        .map(|v| flow(&v))
        .unwrap_or_else(|_| "null".into())
}

/// Appends a comment block (each line prefixed `# `) and a blank line before it.
fn header(out: &mut String, text: &str) {
    out.push('\n');
    for line in text.lines() {
        out.push_str("# ");
        out.push_str(line);
        out.push('\n');
    }
}

fn camera(out: &mut String, c: &RigCameraFile) {
    out.push_str(&format!("  - name: {}\n", scalar(&c.name)));
    if let Some(l) = &c.link {
        out.push_str(&format!("    link: {}\n", scalar(l)));
    }
    if let Some(p) = &c.tool_pose {
        out.push_str(&format!("    tool_pose: {}\n", flow_of(p)));
    }
    if let Some(p) = &c.world_pose {
        out.push_str(&format!("    world_pose: {}\n", flow_of(p)));
    }
    let l = &c.lens;
    out.push_str(&format!(
        "    lens: {{model: {}, fx: {}, fy: {}, cx: {}, cy: {}, distortion: {}}}\n",
        flow_of(&l.model),
        flow_of(&l.fx),
        flow_of(&l.fy),
        flow_of(&l.cx),
        flow_of(&l.cy),
        flow_of(&l.distortion)
    ));
    out.push_str(&format!("    resolution: {}\n", flow_of(&c.resolution)));
    out.push_str(&format!("    rate_hz: {}\n", flow_of(&c.rate_hz)));
    if let Some(b) = &c.bayer {
        out.push_str(&format!("    bayer: {}\n", flow_of(b)));
    }
}

fn target(out: &mut String, t: &RigTargetFile) {
    out.push_str(&format!("  - name: {}\n", scalar(&t.name)));
    out.push_str(&format!("    board: {}\n", flow_of(&t.board)));
    out.push_str(&format!("    mount: {}\n", flow_of(&t.mount)));
    out.push_str(&format!("    pose: {}\n", flow_of(&t.pose)));
    if !t.cameras.is_empty() {
        out.push_str(&format!("    cameras: {}\n", flow_of(&t.cameras)));
    }
}

const CAMERAS_DOC: &str = "Cameras. A hand camera gives its URDF `link` (optical convention: z out
of the lens, x right, y down) or a nominal `tool_pose` (tool_from_cam); an
external camera its `world_pose` (world_from_cam). `lens` is the nominal
lens (model brown-conrady or kannala-brandt; fx, fy, cx, cy in px;
distortion in OpenCV order): a calibration replaces it. `resolution` is
[width, height] px, `rate_hz` the frame rate, `bayer` the raw colour
pattern (rggb, bggr, grbg, gbrg) of a mosaic sensor.";

const TARGETS_DOC: &str = "Calibration targets. `board`: a checkerboard (cols x rows INNER corners,
square_m) or a charuco board (squares_x x squares_y SQUARES). `mount`:
world (seen by the hand cameras) or tool (seen by the external cameras).
`pose`: nominal world_from_board or tool_from_board (the board's z axis
points away from its printed side). `cameras`: the cameras meant to
calibrate on it (all of the matching kind when absent).";

impl RigFile {
    /// The rig file as a fresh, documented `rig.yaml`: a header comment per
    /// section, flow-style values, numbers in their shortest round-trip
    /// form, so that parsing the text gives back `self` exactly. Comments of
    /// a file this rig was read from are not kept.
    pub fn to_documented_yaml(&self) -> String {
        let mut out = format!(
            "# Rig `{}`, written by tagan {} (a fresh file: comments of an earlier\n# rig.yaml are not kept). Frames: a_from_b poses with quaternion_xyzw\n# [x, y, z, w] and translation_m; angles in rad, lengths in m.\n",
            self.name,
            env!("CARGO_PKG_VERSION")
        );
        header(&mut out, "The rig's name (bundles made for it carry it).");
        out.push_str(&format!("name: {}\n", scalar(&self.name)));
        header(
            &mut out,
            "The robot: its URDF (relative to this folder), the URDF link that is the\nworld frame and the tool link.",
        );
        out.push_str(&format!("urdf: {}\n", scalar(&self.urdf)));
        out.push_str(&format!("base_link: {}\n", scalar(&self.base_link)));
        out.push_str(&format!("tool_link: {}\n", scalar(&self.tool_link)));
        if let Some(p) = &self.tool_offset {
            header(
                &mut out,
                "A constant offset after the tool link (tool_link_from_tool), e.g. flange to TCP.",
            );
            out.push_str(&format!("tool_offset: {}\n", flow_of(p)));
        }
        header(
            &mut out,
            "The arm's joints from base to tool, in URDF chain order, and a comfortable\nconfiguration (rad) within their limits: the IK seed and posture.",
        );
        out.push_str(&format!("arm_joints: {}\n", flow_of(&self.arm_joints)));
        out.push_str(&format!("home_joints: {}\n", flow_of(&self.home_joints)));
        header(
            &mut out,
            "Every other joint between the tool and a hand camera (the fingers), held\nat these values (rad, within the URDF limits) during a catch.",
        );
        if self.hand_preshape.is_empty() {
            out.push_str("hand_preshape: {}\n");
        } else {
            out.push_str("hand_preshape:\n");
            for (j, v) in &self.hand_preshape {
                out.push_str(&format!("  {}: {}\n", scalar(j), flow_of(v)));
            }
        }
        header(&mut out, CAMERAS_DOC);
        self.list(&mut out, "cameras", &self.cameras, camera);
        header(&mut out, TARGETS_DOC);
        self.list(&mut out, "targets", &self.targets, target);
        if let Some(r) = &self.catch_region {
            header(
                &mut out,
                "Where the hand catches: a box in the world frame (m), for the simulator.",
            );
            out.push_str(&format!("catch_region: {}\n", flow_of(r)));
        }
        out
    }

    /// `key:` and its items, or `key: []`.
    fn list<T>(&self, out: &mut String, key: &str, items: &[T], item: fn(&mut String, &T)) {
        if items.is_empty() {
            out.push_str(&format!("{key}: []\n"));
            return;
        }
        out.push_str(&format!("{key}:\n"));
        for x in items {
            item(out, x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_bundled_rigs_round_trip_through_the_documented_file() {
        for b in super::super::BUNDLED_RIGS {
            let spec: RigFile = serde_saphyr::from_str(b.rig_yaml).unwrap();
            let text = spec.to_documented_yaml();
            let back: RigFile =
                serde_saphyr::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}\n{text}", b.name));
            assert_eq!(back, spec, "{}", b.name);
            assert!(text.contains("# Cameras."), "{text}");
        }
    }

    #[test]
    fn strings_that_yaml_would_read_otherwise_are_quoted() {
        for s in ["true", "no", "1.5", "a b", "", "x: y", "#c", "null", "-1"] {
            let v: String = serde_saphyr::from_str(&format!("{}\n", scalar(s)))
                .unwrap_or_else(|e| panic!("{s:?}: {e}"));
            assert_eq!(v, s);
        }
        assert_eq!(scalar("thumb_tip_cam"), "thumb_tip_cam");
    }
}
