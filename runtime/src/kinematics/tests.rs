//! Tests of the kinematics: fixtures (the Panda from `shared/`, the
//! chiba_mvhand rig, a toy URDF), error messages; per-concept tests in the
//! submodules.

use super::*;
use crate::geometry::{Iso3, Vec3, iso_from_row_major_4x4, rotation_angle, so3_log};
use nalgebra::{Matrix6xX, Translation3, Unit, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod chain;
mod ik;
mod urdf;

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

fn panda() -> Robot {
    // The Panda URDF (MIT) ships with its rig.
    let path = crate::testdata::rig_dir("franka-panda").join("panda.urdf");
    match Robot::from_urdf_file(&path) {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    }
}

fn chiba() -> Robot {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../rigs/chiba-mvhand/chiba_mvhand.urdf"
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

/// A serial chain of `n` revolute joints `j0..` over links `l0..=l{n}`,
/// built in code: a long arm without timing urdf-rs's XML parser.
pub(crate) fn long_chain(n: usize) -> urdf_rs::Robot {
    let one = urdf_rs::read_from_string(
        r#"<robot name="long"><link name="l0"/><link name="l1"/>
        <joint name="j0" type="revolute"><parent link="l0"/><child link="l1"/>
          <origin xyz="0 0 0.01"/><axis xyz="0 0 1"/>
          <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#,
    )
    .expect("the one-joint template parses");
    let mut robot = one.clone();
    robot.links = (0..=n)
        .map(|i| urdf_rs::Link {
            name: format!("l{i}"),
            ..one.links[0].clone()
        })
        .collect();
    robot.joints = (0..n)
        .map(|i| {
            let mut j = one.joints[0].clone();
            j.name = format!("j{i}");
            j.parent.link = format!("l{i}");
            j.child.link = format!("l{}", i + 1);
            j
        })
        .collect();
    robot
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
fn bad_input_gives_clear_errors() {
    let bad = TEST_URDF.replace(r#"<parent link="c"/>"#, r#"<parent link="upper"/>"#);
    let e = Robot::from_urdf_str(&bad, "rigs/x.urdf")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint `jc`") && e.contains("parent link `upper`") && e.contains("rigs/x.urdf"),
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
