//! `tagan rig new`: a rig file scaffolded from a URDF, the base and tool
//! links, the hand cameras' links and the external cameras' poses, with
//! nominal pinhole lenses from an image size and field of view, and
//! default targets placed where the cameras can see them.

use std::collections::BTreeMap;

use nalgebra::Point3;

use super::{
    CatchRegion, RigCameraFile, RigError, RigFile, RigTargetFile, chain_values, check_rig_name,
};
use crate::board::{BoardSpec, Mount};
use crate::camera::{LensModel, LensRecord};
use crate::geometry::{Iso3, PoseRecord, Vec3, look_rotation};
use crate::kinematics::{Chain, Robot};

/// A camera's nominal image size, horizontal field of view and rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalCamera {
    /// `[width, height]`, px.
    pub resolution: [u32; 2],
    /// Horizontal field of view, degrees (pinhole).
    pub fov_deg: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
}

impl Default for NominalCamera {
    fn default() -> Self {
        NominalCamera {
            resolution: [640, 480],
            fov_deg: 90.0,
            rate_hz: 60.0,
        }
    }
}

/// A hand camera: `--camera NAME=LINK[:WxH[:FOV[:RATE]]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct HandCameraOption {
    /// Camera name.
    pub name: String,
    /// Its URDF link (optical convention), below the tool link.
    pub link: String,
    /// Image size, field of view, rate.
    pub nominal: NominalCamera,
}

/// An external camera: `--stereo NAME=x,y,z,qx,qy,qz,qw`.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCameraOption {
    /// Camera name.
    pub name: String,
    /// `world_from_cam`.
    pub world_pose: PoseRecord,
    /// Image size, field of view, rate.
    pub nominal: NominalCamera,
}

/// What `tagan rig new` was asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaffoldOptions {
    /// Rig name.
    pub name: String,
    /// The URDF's file name as `rig.yaml` will name it.
    pub urdf_file: String,
    /// World frame link.
    pub base_link: String,
    /// Tool link.
    pub tool_link: String,
    /// Hand cameras.
    pub hand: Vec<HandCameraOption>,
    /// External cameras.
    pub stereo: Vec<StereoCameraOption>,
}

fn refuse(option: &str, message: String) -> RigError {
    RigError::Scaffold {
        option: option.to_string(),
        message,
    }
}

/// `WxH`.
fn parse_resolution(s: &str, option: &str) -> Result<[u32; 2], RigError> {
    let bad = || {
        refuse(
            option,
            format!("`{s}` is not a resolution WxH (e.g. 640x480)"),
        )
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok([w, h])
}

fn parse_number(s: &str, what: &str, option: &str) -> Result<f64, RigError> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| refuse(option, format!("{what} `{s}` is not a finite number")))
}

impl NominalCamera {
    /// Parses `WxH` (`--resolution`).
    pub fn parse_resolution(s: &str) -> Result<[u32; 2], RigError> {
        parse_resolution(s, "--resolution")
    }

    /// The field of view and rate are usable (`option` names the flag).
    pub fn validate(&self, option: &str) -> Result<(), RigError> {
        if !(self.fov_deg > 1.0 && self.fov_deg < 170.0) {
            return Err(refuse(
                option,
                format!(
                    "field of view {} deg: give 1..170 deg (a pinhole lens)",
                    self.fov_deg
                ),
            ));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(refuse(
                option,
                format!("rate {} Hz must be positive", self.rate_hz),
            ));
        }
        Ok(())
    }

    /// The nominal pinhole lens: `fx = fy = w / 2 / tan(fov / 2)`, the
    /// principal point at the image centre, no distortion.
    pub fn lens(&self) -> LensRecord {
        let [w, h] = self.resolution.map(f64::from);
        let f = w / 2.0 / (self.fov_deg.to_radians() / 2.0).tan();
        LensRecord {
            model: LensModel::BrownConrady,
            fx: f,
            fy: f,
            cx: (w - 1.0) / 2.0,
            cy: (h - 1.0) / 2.0,
            distortion: vec![0.0; 5],
        }
    }
}

impl HandCameraOption {
    /// Parses `NAME=LINK[:WxH[:FOV[:RATE]]]`; what is not given is `default`.
    pub fn parse(s: &str, default: NominalCamera) -> Result<Self, RigError> {
        let option = format!("--camera {s}");
        let (name, rest) = s
            .split_once('=')
            .filter(|(n, l)| !n.trim().is_empty() && !l.trim().is_empty())
            .ok_or_else(|| refuse(&option, "give NAME=LINK[:WxH[:FOV[:RATE]]]".into()))?;
        let mut parts = rest.split(':');
        let link = parts.next().unwrap_or_default().trim().to_string();
        let mut nominal = default;
        if let Some(r) = parts.next() {
            nominal.resolution = parse_resolution(r, &option)?;
        }
        if let Some(f) = parts.next() {
            nominal.fov_deg = parse_number(f, "field of view", &option)?;
        }
        if let Some(r) = parts.next() {
            nominal.rate_hz = parse_number(r, "rate", &option)?;
        }
        if parts.next().is_some() {
            return Err(refuse(
                &option,
                "too many `:` fields (NAME=LINK[:WxH[:FOV[:RATE]]])".into(),
            ));
        }
        nominal.validate(&option)?;
        Ok(HandCameraOption {
            name: name.trim().to_string(),
            link,
            nominal,
        })
    }
}

impl StereoCameraOption {
    /// Parses `NAME=x,y,z,qx,qy,qz,qw` (`world_from_cam`, metres, unit
    /// quaternion).
    pub fn parse(s: &str, nominal: NominalCamera) -> Result<Self, RigError> {
        let option = format!("--stereo {s}");
        let (name, pose) = s
            .split_once('=')
            .filter(|(n, _)| !n.trim().is_empty())
            .ok_or_else(|| refuse(&option, "give NAME=x,y,z,qx,qy,qz,qw".into()))?;
        let v: Vec<f64> = pose
            .split(',')
            .map(|x| parse_number(x, "pose value", &option))
            .collect::<Result<_, _>>()?;
        let [x, y, z, qx, qy, qz, qw] = v[..] else {
            return Err(refuse(
                &option,
                format!("{} numbers, not the 7 of x,y,z,qx,qy,qz,qw", v.len()),
            ));
        };
        let world_pose = PoseRecord {
            quaternion_xyzw: [qx, qy, qz, qw],
            translation_m: [x, y, z],
        };
        world_pose
            .to_iso()
            .map_err(|e| refuse(&option, e.to_string()))?;
        nominal.validate(&option)?;
        Ok(StereoCameraOption {
            name: name.trim().to_string(),
            world_pose,
            nominal,
        })
    }
}

/// How far in front of the hand cameras the world board is put (m), and
/// the square size in px the cameras see it with from there.
pub const HAND_BOARD_DIST_M: f64 = 0.3;
const HAND_BOARD_SQUARE_PX: f64 = 11.0;
/// The square size in px the external cameras see the tool board with.
const STEREO_BOARD_SQUARE_PX: f64 = 18.0;
/// The tool board's distance in front of the palm (m).
const TOOL_BOARD_OFFSET_M: f64 = 0.12;
/// Half the catch region's side (m), around the home tool position.
const CATCH_HALF_M: f64 = 0.1;

/// Scaffolds a rig file from the URDF's text (see the module doc). Home
/// joints are the middle of each arm joint's limits (0 for continuous
/// joints): the farthest from every limit, and off the stretched-out
/// singularity of arms whose elbow range is one-sided. The hand pre-shape
/// puts every other joint between the tool and a camera at 0, clamped into
/// its limits. The name must be one plain file name and the arm must have
/// a movable joint. Errors name the option at fault.
pub fn scaffold(urdf_text: &str, opts: &ScaffoldOptions) -> Result<RigFile, RigError> {
    check_rig_name(&opts.name).map_err(|m| refuse("--name", m))?;
    let robot = Robot::from_urdf_str(urdf_text, &opts.urdf_file)
        .map_err(|e| refuse("--urdf", e.to_string()))?;
    from_robot(&robot, opts)
}

/// [`scaffold`] from the parsed URDF: the links, the arm, the cameras and
/// the targets.
fn from_robot(robot: &Robot, opts: &ScaffoldOptions) -> Result<RigFile, RigError> {
    for (option, link) in [("--base", &opts.base_link), ("--tool", &opts.tool_link)] {
        if !robot.has_link(link) {
            return Err(refuse(
                option,
                format!("no link `{link}` in {}", opts.urdf_file),
            ));
        }
    }
    let arm = robot
        .chain(&opts.base_link, &opts.tool_link)
        .map_err(|e| refuse("--tool", format!("no chain from the base: {e}")))?;
    if arm.dof() == 0 {
        return Err(no_arm_joint(opts));
    }
    let home_joints = home(&arm);
    check_names(opts)?;
    let hand_preshape = preshape(robot, &arm, opts)?;
    let mut spec = RigFile {
        name: opts.name.clone(),
        urdf: opts.urdf_file.clone(),
        base_link: opts.base_link.clone(),
        tool_link: opts.tool_link.clone(),
        tool_offset: None,
        arm_joints: arm.joint_names().to_vec(),
        home_joints,
        hand_preshape,
        cameras: cameras(opts),
        targets: Vec::new(),
        catch_region: None,
    };
    let world_from_tool = arm.forward(&spec.home_joints);
    if !opts.hand.is_empty() {
        let views = hand_views(robot, &spec, opts)?;
        spec.targets.push(hand_board(&views));
    }
    if !opts.stereo.is_empty() {
        let palm = palm_axis(&world_from_tool, robot, &spec, opts)?;
        spec.targets
            .push(stereo_board(&world_from_tool, &palm, opts));
        let c = world_from_tool.translation.vector;
        spec.catch_region = Some(CatchRegion {
            min_m: [c.x, c.y, c.z].map(|v| v - CATCH_HALF_M),
            max_m: [c.x, c.y, c.z].map(|v| v + CATCH_HALF_M),
        });
    }
    Ok(spec)
}

/// The refusal of a base and tool with no movable joint between them (a
/// rig that could not move its hand).
fn no_arm_joint(opts: &ScaffoldOptions) -> RigError {
    let (base, tool) = (&opts.base_link, &opts.tool_link);
    let why = if base == tool {
        "the base and the tool are the same link".to_string()
    } else {
        format!("only fixed joints lie between `{base}` and `{tool}`")
    };
    refuse(
        &format!("--base {base} / --tool {tool}"),
        format!("{why}: a rig needs at least one arm joint between them"),
    )
}

/// The middle of each joint's limits (0 when unlimited).
fn home(arm: &Chain) -> Vec<f64> {
    arm.lower_limits()
        .iter()
        .zip(arm.upper_limits())
        .map(|(lo, hi)| {
            if lo.is_finite() && hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                0.0
            }
        })
        .collect()
}

/// Camera names are unique and non-empty, and there is at least one.
fn check_names(opts: &ScaffoldOptions) -> Result<(), RigError> {
    if opts.hand.is_empty() && opts.stereo.is_empty() {
        return Err(refuse(
            "--camera",
            "give at least one --camera or --stereo".into(),
        ));
    }
    let names = opts
        .hand
        .iter()
        .map(|c| ("--camera", &c.name))
        .chain(opts.stereo.iter().map(|c| ("--stereo", &c.name)));
    let mut seen: Vec<&String> = Vec::new();
    for (option, name) in names {
        if seen.contains(&name) {
            return Err(refuse(
                &format!("{option} {name}"),
                format!("duplicate camera name `{name}`"),
            ));
        }
        seen.push(name);
    }
    Ok(())
}

/// Every joint between the tool and a hand camera's link (the movable
/// joints on the way from the base to the link that are not arm joints),
/// at 0 clamped into its limits. Each link must exist and move with the
/// whole arm (every arm joint on its way from the base): it may hang off
/// the tool link or any link after the last arm joint.
fn preshape(
    robot: &Robot,
    arm: &Chain,
    opts: &ScaffoldOptions,
) -> Result<BTreeMap<String, f64>, RigError> {
    let mut out = BTreeMap::new();
    for c in &opts.hand {
        let option = format!("--camera {}={}", c.name, c.link);
        if !robot.has_link(&c.link) {
            return Err(refuse(
                &option,
                format!("no link `{}` in {}", c.link, opts.urdf_file),
            ));
        }
        let not_on_hand = || {
            refuse(
                &option,
                format!(
                    "link `{}` does not move with the tool `{}` (not every arm joint is on its way from `{}`)",
                    c.link, opts.tool_link, opts.base_link
                ),
            )
        };
        let chain = robot
            .chain(&opts.base_link, &c.link)
            .map_err(|_| not_on_hand())?;
        let names = chain.joint_names();
        if !names.starts_with(arm.joint_names()) {
            return Err(not_on_hand());
        }
        let limits = chain.lower_limits().iter().zip(chain.upper_limits());
        for (name, (lo, hi)) in names.iter().zip(limits).skip(arm.dof()) {
            out.insert(name.clone(), 0f64.clamp(*lo, *hi));
        }
    }
    Ok(out)
}

fn cameras(opts: &ScaffoldOptions) -> Vec<RigCameraFile> {
    let hand = opts.hand.iter().map(|c| RigCameraFile {
        name: c.name.clone(),
        link: Some(c.link.clone()),
        tool_pose: None,
        world_pose: None,
        lens: c.nominal.lens(),
        resolution: c.nominal.resolution,
        rate_hz: c.nominal.rate_hz,
        bayer: None,
    });
    let stereo = opts.stereo.iter().map(|c| RigCameraFile {
        name: c.name.clone(),
        link: None,
        tool_pose: None,
        world_pose: Some(c.world_pose),
        lens: c.nominal.lens(),
        resolution: c.nominal.resolution,
        rate_hz: c.nominal.rate_hz,
        bayer: None,
    });
    hand.chain(stereo).collect()
}

/// Each hand camera at home: `world_from_cam` and its focal length, px.
fn hand_views(
    robot: &Robot,
    spec: &RigFile,
    opts: &ScaffoldOptions,
) -> Result<Vec<(Iso3, f64)>, RigError> {
    opts.hand
        .iter()
        .map(|c| {
            let option = format!("--camera {}={}", c.name, c.link);
            let chain = robot
                .chain(&spec.base_link, &c.link)
                .map_err(|e| refuse(&option, e.to_string()))?;
            let q = chain_values(
                &chain,
                &spec.arm_joints,
                &spec.home_joints,
                &spec.hand_preshape,
            )
            .map_err(|m| refuse(&option, m))?;
            Ok((chain.forward(&q), c.nominal.lens().fx))
        })
        .collect()
}

/// A square size (m, to the mm, at least 5 mm) seen as `px` px from `dist`
/// by focal length `f`.
fn square_for(f: f64, dist: f64, px: f64) -> f64 {
    ((dist * px / f) * 1e3).round().max(5.0) / 1e3
}

/// The world board: 8x5 inner corners (cols + rows odd, so the origin is
/// unambiguous), facing the hand cameras at home from `HAND_BOARD_DIST_M`
/// in front of their mean position along their mean optical axis, with
/// squares they see at ~11 px (the planner's range is 7-16). `views` (one
/// per hand camera: `world_from_cam` at home and its focal length) is not
/// empty.
fn hand_board(views: &[(Iso3, f64)]) -> RigTargetFile {
    let n = views.len() as f64;
    let at = views
        .iter()
        .map(|(p, _)| p.translation.vector)
        .sum::<Vec3>()
        / n;
    let axis = views
        .iter()
        .map(|(p, _)| p.rotation * Vec3::z())
        .sum::<Vec3>();
    let axis = if axis.norm() > 1e-6 {
        axis.normalize()
    } else {
        Vec3::z()
    };
    let mut fs: Vec<f64> = views.iter().map(|(_, f)| *f).collect();
    fs.sort_by(f64::total_cmp);
    let board = BoardSpec::Checkerboard {
        cols: 8,
        rows: 5,
        square_m: square_for(fs[fs.len() / 2], HAND_BOARD_DIST_M, HAND_BOARD_SQUARE_PX),
    };
    // Board z along the cameras' axis: its printed side (-z) faces them.
    let rot = look_rotation(&axis, 0.0);
    let centre = at + axis * HAND_BOARD_DIST_M;
    let pose = Iso3::from_parts((centre - rot * board.centre()).into(), rot);
    RigTargetFile {
        name: "hand_board".into(),
        board,
        mount: Mount::World,
        pose: PoseRecord::from_iso(&pose),
        cameras: Vec::new(),
    }
}

/// The palm's outward axis in the tool frame: the hand cameras' mean
/// optical axis, or the tool's z axis without hand cameras.
fn palm_axis(
    world_from_tool: &Iso3,
    robot: &Robot,
    spec: &RigFile,
    opts: &ScaffoldOptions,
) -> Result<Vec3, RigError> {
    if opts.hand.is_empty() {
        return Ok(Vec3::z());
    }
    let views = hand_views(robot, spec, opts)?;
    let axis: Vec3 = views
        .iter()
        .map(|(p, _)| world_from_tool.rotation.inverse() * (p.rotation * Vec3::z()))
        .sum();
    Ok(if axis.norm() > 1e-6 {
        axis.normalize()
    } else {
        Vec3::z()
    })
}

/// The tool board: 9x6 inner corners, `TOOL_BOARD_OFFSET_M` in front of
/// the palm and centred on its axis, printed side out, with squares the
/// external cameras see at ~18 px from their mean distance to the tool at
/// home.
fn stereo_board(world_from_tool: &Iso3, palm: &Vec3, opts: &ScaffoldOptions) -> RigTargetFile {
    let tool_at = Point3::from(world_from_tool.translation.vector);
    let n = opts.stereo.len() as f64;
    let (dist, f) = opts.stereo.iter().fold((0.0, 0.0), |(d, f), c| {
        let t = c.world_pose.translation_m;
        (
            d + (Point3::new(t[0], t[1], t[2]) - tool_at).norm() / n,
            f + c.nominal.lens().fx / n,
        )
    });
    let board = BoardSpec::Checkerboard {
        cols: 9,
        rows: 6,
        square_m: square_for(f, dist, STEREO_BOARD_SQUARE_PX),
    };
    // Board z into the palm: the printed side (-z) faces out of it.
    let rot = look_rotation(&-palm, 0.0);
    let pose = Iso3::from_parts(
        (palm * TOOL_BOARD_OFFSET_M - rot * board.centre()).into(),
        rot,
    );
    RigTargetFile {
        name: "stereo_board".into(),
        board,
        mount: Mount::Tool,
        pose: PoseRecord::from_iso(&pose),
        cameras: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PANDA: &str = include_str!("../../../rigs/franka-panda/panda.urdf");
    const HAND: &str = include_str!("../../../rigs/chiba-mvhand/chiba_mvhand.urdf");

    fn opts(cameras: &[&str], stereo: &[&str]) -> Result<ScaffoldOptions, RigError> {
        let n = NominalCamera::default();
        Ok(ScaffoldOptions {
            name: "t".into(),
            urdf_file: "panda.urdf".into(),
            base_link: "panda_link0".into(),
            tool_link: "panda_hand".into(),
            hand: cameras
                .iter()
                .map(|c| HandCameraOption::parse(c, n))
                .collect::<Result<_, _>>()?,
            stereo: stereo
                .iter()
                .map(|c| StereoCameraOption::parse(c, n))
                .collect::<Result<_, _>>()?,
        })
    }

    fn refused(r: Result<RigFile, RigError>) -> String {
        r.expect_err("refused").to_string()
    }

    #[test]
    fn unknown_links_and_a_missing_chain_are_refused_naming_the_flag() {
        let mut o = opts(&["w=panda_hand"], &[]).unwrap();
        o.base_link = "nope".into();
        let e = refused(scaffold(PANDA, &o));
        assert!(e.starts_with("--base") && e.contains("nope"), "{e}");
        let mut o = opts(&["w=panda_hand"], &[]).unwrap();
        o.tool_link = "panda_link0".into();
        o.base_link = "panda_hand".into();
        let e = refused(scaffold(PANDA, &o));
        assert!(e.starts_with("--tool") && e.contains("no chain"), "{e}");
        let e = refused(scaffold(PANDA, &opts(&["w=nowhere"], &[]).unwrap()));
        assert!(
            e.starts_with("--camera w=nowhere") && e.contains("no link"),
            "{e}"
        );
        // A link that does not move with the tool (on the arm, before it).
        let e = refused(scaffold(PANDA, &opts(&["w=panda_link3"], &[]).unwrap()));
        assert!(e.contains("does not move with the tool"), "{e}");
    }

    #[test]
    fn duplicate_names_bad_poses_and_bad_lenses_are_refused() {
        let pose = "0,0,1,0,0,0,1";
        let o = opts(&["a=panda_hand"], &[&format!("a={pose}")]).unwrap();
        let e = refused(scaffold(PANDA, &o));
        assert!(
            e.starts_with("--stereo a") && e.contains("duplicate"),
            "{e}"
        );
        let e = StereoCameraOption::parse("s=0,0,1,0,0,0.5,1", NominalCamera::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--stereo s=") && e.contains("unit"), "{e}");
        let e = StereoCameraOption::parse("s=0,0,1", NominalCamera::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 numbers"), "{e}");
        for bad in [
            "w=panda_hand:64x",
            "w=panda_hand:64x48:200",
            "w=panda_hand:64x48:60:-1",
            "w=",
        ] {
            let e = HandCameraOption::parse(bad, NominalCamera::default())
                .unwrap_err()
                .to_string();
            assert!(e.starts_with(&format!("--camera {bad}")), "{e}");
        }
        let e = refused(scaffold(PANDA, &opts(&[], &[]).unwrap()));
        assert!(e.contains("at least one"), "{e}");
    }

    #[test]
    fn a_name_that_is_not_one_plain_file_name_is_refused_naming_the_flag() {
        let long = "x".repeat(super::super::MAX_RIG_NAME_BYTES + 1);
        for bad in ["", ".", "..", "../../../q/y", "a/b", "a\\b", "a\nb", &long] {
            let mut o = opts(&["w=panda_hand"], &[]).unwrap();
            o.name = bad.into();
            let e = refused(scaffold(PANDA, &o));
            assert!(
                e.starts_with("--name")
                    && e.contains("one plain file name")
                    && e.lines().count() == 1,
                "{bad:?}: {e}"
            );
        }
        let most = "y".repeat(super::super::MAX_RIG_NAME_BYTES);
        for good in ["my-hand", "chiba mvhand", "v1.2", &most] {
            let mut o = opts(&["w=panda_hand"], &[]).unwrap();
            o.name = good.into();
            assert_eq!(scaffold(PANDA, &o).unwrap().name, good);
        }
    }

    #[test]
    fn an_arm_with_no_movable_joint_is_refused_naming_both_flags() {
        let mut o = opts(&["w=panda_hand"], &[]).unwrap();
        o.base_link = "panda_hand".into();
        let e = refused(scaffold(PANDA, &o));
        assert!(
            e.starts_with("--base panda_hand / --tool panda_hand") && e.contains("same link"),
            "{e}"
        );
        // Only fixed joints (flange -> hand) between them.
        o.base_link = "panda_link8".into();
        let e = refused(scaffold(PANDA, &o));
        assert!(
            e.starts_with("--base panda_link8 / --tool panda_hand") && e.contains("only fixed"),
            "{e}"
        );
    }

    #[test]
    fn a_long_arm_scaffolds_and_loads_in_linear_time() {
        // 50k arm joints with a camera at the tip: the camera's joint values
        // looked each joint up in the arm's list and the fingerprint in the
        // joints so far (quadratic). Linear, this is well under a second;
        // the bound is generous.
        let n = 50_000;
        let robot =
            Robot::from_parsed(crate::kinematics::tests::long_chain(n), "long.urdf").unwrap();
        let tip = format!("l{n}");
        let o = ScaffoldOptions {
            name: "long".into(),
            urdf_file: "long.urdf".into(),
            base_link: "l0".into(),
            tool_link: tip.clone(),
            hand: vec![
                HandCameraOption::parse(&format!("w={tip}"), NominalCamera::default()).unwrap(),
            ],
            stereo: Vec::new(),
        };
        let start = std::time::Instant::now();
        let spec = from_robot(&robot, &o).unwrap();
        let text = spec.to_documented_yaml();
        let back: RigFile = serde_saphyr::from_str(&text).unwrap();
        let files = super::super::RigFiles {
            rig_yaml: text,
            urdf_file: o.urdf_file.clone(),
            urdf: Vec::new(),
        };
        let dir = std::path::PathBuf::from("long");
        let rig = super::super::Rig::build(
            back,
            robot,
            dir.join("rig.yaml"),
            super::super::RigOrigin::Dir(dir),
            files,
        )
        .unwrap();
        let took = start.elapsed();
        assert_eq!((rig.arm.dof(), rig.fingerprint.joints.len()), (n, n));
        assert!(took.as_secs_f64() < 2.0, "{n} joints took {took:?}");
    }

    #[test]
    fn per_camera_overrides_and_the_nominal_lens() {
        let c =
            HandCameraOption::parse("t=thumb_tip_cam:320x200:100:120", NominalCamera::default())
                .unwrap();
        assert_eq!(c.nominal.resolution, [320, 200]);
        assert_eq!(c.nominal.rate_hz, 120.0);
        let l = c.nominal.lens();
        // Half the width at half the field of view.
        let half = (l.cx + 0.5) / l.fx;
        assert!((half.atan().to_degrees() * 2.0 - 100.0).abs() < 1e-9);
        assert_eq!((l.cx, l.cy), (159.5, 99.5));
    }

    #[test]
    fn home_is_mid_limits_and_the_preshape_is_zero_clamped_into_limits() {
        let mut o = opts(&["tip=thumb_tip_cam", "pad=right_pad_cam"], &[]).unwrap();
        o.urdf_file = "hand.urdf".into();
        o.base_link = "base_link".into();
        o.tool_link = "tool".into();
        let spec = scaffold(HAND, &o).unwrap();
        let robot = Robot::from_urdf_str(HAND, "hand").unwrap();
        for (name, q) in spec.arm_joints.iter().zip(&spec.home_joints) {
            let j = robot.joint(name).unwrap();
            assert!((q - 0.5 * (j.lower + j.upper)).abs() < 1e-12, "{name}");
        }
        for (name, q) in &spec.hand_preshape {
            let j = robot.joint(name).unwrap();
            assert_eq!(*q, 0f64.clamp(j.lower, j.upper), "{name}");
        }
        assert!(spec.hand_preshape.contains_key("thumb_dist"));
        assert!(!spec.hand_preshape.contains_key("left_base"));
        assert_eq!(spec.targets.len(), 1);
        assert_eq!(spec.targets[0].mount, Mount::World);
        assert!(spec.catch_region.is_none());
    }
}
