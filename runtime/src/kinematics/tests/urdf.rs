//! Parsing URDF: joint types, defaults, rpy; the chiba_mvhand tree and
//! its camera poses at the pre-shape.

use super::*;
use crate::kinematics::joint::joint_motion;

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
fn a_urdf_nested_too_deep_is_refused_naming_the_file_and_the_limit() {
    // `depth` levels, `<robot>` the first.
    let nested = |depth: usize| {
        let (open, close) = ("<x>".repeat(depth - 1), "</x>".repeat(depth - 1));
        format!("<robot name=\"deep\">\n<link name=\"a\"/>{open}{close}</robot>")
    };
    // 30,000 deep overflowed urdf-rs's stack: the process aborted.
    for depth in [30_000, MAX_URDF_DEPTH + 1] {
        let e = Robot::from_urdf_str(&nested(depth), "deep.urdf").unwrap_err();
        assert_eq!(
            e,
            KinematicsError::TooDeep {
                file: "deep.urdf".into(),
                line: 2,
                limit: MAX_URDF_DEPTH
            }
        );
        let m = e.to_string();
        assert!(m.contains("deep.urdf") && m.contains("256 deep"), "{m}");
    }
    // At the limit it parses, in a test thread's small stack too.
    let r = Robot::from_urdf_str(&nested(MAX_URDF_DEPTH), "deep.urdf").unwrap();
    assert_eq!(r.link_names(), ["a"]);
}

#[test]
fn a_cycle_of_joints_is_refused_naming_a_link_on_it() {
    // `a` is the one root; `c` and `d` are each other's parent; `e`, listed
    // first, hangs below the cycle without being on it.
    let text = r#"<robot name="loop">
        <link name="e"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="cd" type="fixed"><parent link="c"/><child link="d"/></joint>
        <joint name="dc" type="fixed"><parent link="d"/><child link="c"/></joint>
        <joint name="de" type="fixed"><parent link="d"/><child link="e"/></joint>
      </robot>"#;
    let e = Robot::from_urdf_str(text, "loop.urdf")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("loop.urdf") && e.contains("link `d` is on a cycle") && e.contains("root `a`"),
        "{e}"
    );
}

#[test]
fn a_long_chain_loads_and_builds_in_linear_time() {
    // The cycle check walked every link up to the root: 50k links took a
    // minute. Linear, it is milliseconds; the bound is generous.
    let n = 50_000;
    let urdf = long_chain(n);
    let start = Instant::now();
    let r = Robot::from_parsed(urdf, "long.urdf").unwrap();
    let tip = format!("l{n}");
    let chain = r.chain("l0", &tip).unwrap();
    let path = r.joint_path("l0", &tip).unwrap();
    let took = start.elapsed();
    assert_eq!((chain.dof(), path.len()), (n, n));
    assert_eq!(r.root_link(), "l0");
    assert!(took.as_secs_f64() < 2.0, "{n} links took {took:?}");
}

#[test]
fn an_origins_xyz_rpy_reads_back_as_its_pose_and_never_as_minus_zero() {
    use crate::kinematics::urdf::{pose_from_xyz_rpy, xyz_rpy_of};
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let pi = std::f64::consts::PI;
    for k in 0..200 {
        // Pitch up to the gimbal lock at +-pi/2, the last few on it.
        let half = if k >= 195 {
            pi / 2.0
        } else {
            rng.random_range(0.0..pi / 2.0)
        };
        let xyz = [0; 3].map(|_| rng.random_range(-1.0..1.0));
        let rpy = [
            rng.random_range(-pi..pi),
            half * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
            rng.random_range(-pi..pi),
        ];
        let pose = pose_from_xyz_rpy(&xyz, &rpy);
        let (x, r) = xyz_rpy_of(&pose);
        let back = pose_from_xyz_rpy(&x, &r);
        let dt = (back.translation.vector - pose.translation.vector).norm();
        let dr = back.rotation.angle_to(&pose.rotation);
        assert!(
            dt < 1e-15 && dr < 1e-12,
            "{xyz:?} {rpy:?}: {dt} m, {dr} rad"
        );
        assert!(r[1].abs() <= pi / 2.0 + 1e-15, "pitch {}", r[1]);
    }
    let turned = pose_from_xyz_rpy(&[-0.0, 0.0, -0.0], &[0.0, -0.0, 0.0]);
    let (x, r) = xyz_rpy_of(&turned);
    assert!(
        x.iter()
            .chain(&r)
            .all(|v| *v == 0.0 && v.is_sign_positive()),
        "{x:?} {r:?}"
    );
}
