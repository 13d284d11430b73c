//! `tagan rig new` and `tagan rig check` end to end: rigs scaffolded from the
//! Franka URDF and the bundled hand URDF are accepted by the check and
//! calibrate from a small synthetic set with every camera solved; bad
//! input is refused and nothing is written.

mod common;

use std::path::Path;

use tagan::geometry::{PoseRecord, Vec3, look_rotation};
use tagan::rig::Rig;

use common::{ok, root, scratch, tagan};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The arguments of `rig new` from the Franka URDF (base `panda_link0`,
/// tool `panda_hand`) with `options` (cameras, resolution) into `out`.
fn panda_new(options: &[&str], out: &Path) -> Vec<String> {
    let urdf = root().join("rigs/franka-panda/panda.urdf");
    let head = ["rig", "new", "--urdf", s(&urdf), "--base", "panda_link0"];
    head.iter()
        .chain(&["--tool", "panda_hand"])
        .chain(options)
        .chain(&["--out", s(out)])
        .map(|a| a.to_string())
        .collect()
}

/// `rig check --json` passes with no error; synth + calibrate solve every
/// camera; returns each camera's RMS (px).
fn check_synth_calibrate(rig: &Path, frames: usize) -> Vec<(String, f64)> {
    let check: serde_json::Value =
        serde_json::from_str(&ok(&["rig", "check", "--rig", s(rig), "--json"])).unwrap();
    assert_eq!(check["errors"], 0, "{check:#}");
    let reach = check["lines"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["check"] == "reach")
        .count();
    assert!(reach > 0, "the targets were checked: {check:#}");
    let set = rig.with_extension("set");
    let frames = frames.to_string();
    ok(&[
        "synth",
        "--rig",
        s(rig),
        "--out",
        s(&set),
        "--frames",
        &frames,
        "--seed",
        "5",
    ]);
    let out = tagan(&[
        "calibrate",
        "--captures",
        s(&set.join("captures.yaml")),
        "--out",
        s(&set.join("cal.yaml")),
        "--json",
        "--kinematics",
        "rigid",
    ]);
    let code = out.status.code();
    assert!(
        matches!(code, Some(0 | 3)),
        "{code:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let loaded = Rig::load(rig).unwrap();
    let cams = v["cameras"].as_array().unwrap();
    assert_eq!(cams.len(), loaded.cameras.len(), "{v:#}");
    cams.iter()
        .map(|c| {
            assert_ne!(c["status"], "unsolved", "{c:#}");
            let rms = c["rms_px"].as_f64().unwrap();
            assert!(rms < 0.5, "{}: {rms} px", c["name"]);
            (c["name"].as_str().unwrap().to_string(), rms)
        })
        .collect()
}

#[test]
fn a_rig_scaffolded_from_the_franka_urdf_checks_and_calibrates() {
    let dir = scratch("franka");
    let rig = dir.join("panda");
    ok(&panda_new(
        &[
            "--camera",
            "wrist=panda_hand:640x480:80:30",
            "--camera",
            "finger=panda_leftfinger",
            "--resolution",
            "320x240",
        ],
        &rig,
    ));
    let text = std::fs::read_to_string(rig.join("rig.yaml")).unwrap();
    assert!(
        text.contains("# Cameras.") && text.contains("panda_finger_joint1: 0.0"),
        "{text}"
    );
    assert!(rig.join("panda.urdf").is_file());
    let loaded = Rig::load(&rig).unwrap();
    // Home is the middle of the limits: the elbow (joint 4, [-3.07, -0.07]) bent.
    assert!(
        (loaded.home_joints[3]
            - 0.5 * (loaded.arm.lower_limits()[3] + loaded.arm.upper_limits()[3]))
            .abs()
            < 1e-12
            && loaded.home_joints[3] < -1.0,
        "{:?}",
        loaded.home_joints
    );
    assert_eq!(loaded.camera("wrist").unwrap().model.width, 640);
    assert_eq!(loaded.camera("finger").unwrap().model.width, 320);
    let rms = check_synth_calibrate(&rig, 12);
    eprintln!("franka scaffold rms {rms:?}");
}

/// Two external cameras 1.5 m out along the hand cameras' mean axis at
/// home, 0.5 m apart, both looking at the tool.
fn stereo_poses(rig: &Rig) -> Vec<String> {
    let world_from_tool = rig.arm.forward(&rig.home_joints);
    let axis: Vec3 = rig
        .cameras
        .iter()
        .map(|c| world_from_tool.rotation * (c.parent_from_cam.rotation * Vec3::z()))
        .sum::<Vec3>()
        .normalize();
    let tool = world_from_tool.translation.vector;
    let side = axis.cross(&Vec3::z()).normalize();
    [-0.25, 0.25]
        .iter()
        .map(|k| {
            let eye = tool + axis * 1.5 + side * *k;
            let pose =
                tagan::geometry::Iso3::from_parts(eye.into(), look_rotation(&(tool - eye), 0.0));
            let p = PoseRecord::from_iso(&pose);
            let [x, y, z] = p.translation_m;
            let [qx, qy, qz, qw] = p.quaternion_xyzw;
            format!("{x},{y},{z},{qx},{qy},{qz},{qw}")
        })
        .collect()
}

#[test]
fn a_rig_scaffolded_from_the_hand_urdf_with_stereo_checks_and_calibrates() {
    let dir = scratch("hand");
    let urdf = root().join("rigs/chiba-mvhand/chiba_mvhand.urdf");
    let hand_args = [
        "--camera",
        "thumb_tip=thumb_tip_cam:320x200:100:120",
        "--camera",
        "left_tip=left_tip_cam:320x200:100:120",
        "--camera",
        "right_pad=right_pad_cam",
        "--camera",
        "palm_left=palm_left_cam",
    ];
    let mut args = vec![
        "rig",
        "new",
        "--urdf",
        s(&urdf),
        "--base",
        "base_link",
        "--tool",
        "tool",
        "--resolution",
        "320x240",
    ];
    args.extend(hand_args);
    // First without the external pair, to aim it.
    let first = dir.join("hand-only");
    let mut a = args.clone();
    a.extend(["--out", s(&first)]);
    ok(&a);
    let poses = stereo_poses(&Rig::load(&first).unwrap());
    let (left, right) = (
        format!("stereo_left={}", poses[0]),
        format!("stereo_right={}", poses[1]),
    );
    let rig = dir.join("hand");
    args.extend([
        "--stereo",
        &left,
        "--stereo",
        &right,
        "--name",
        "my-hand",
        "--out",
        s(&rig),
    ]);
    ok(&args);
    let loaded = Rig::load(&rig).unwrap();
    assert_eq!(loaded.name, "my-hand");
    assert_eq!(loaded.targets.len(), 2, "a world board and a tool board");
    assert!(loaded.catch_region.is_some());
    for j in [
        "thumb_base",
        "thumb_prox",
        "thumb_dist",
        "left_dist",
        "right_prox",
    ] {
        assert!(
            loaded.hand_preshape.contains_key(j),
            "{j}: {:?}",
            loaded.hand_preshape
        );
    }
    assert!(
        !loaded.hand_preshape.contains_key("right_dist"),
        "the right pad is before its distal joint"
    );
    let rms = check_synth_calibrate(&rig, 16);
    assert_eq!(rms.len(), 6);
    eprintln!("hand scaffold rms {rms:?}");
}

#[test]
fn a_non_empty_out_is_refused_without_force_and_nothing_is_written() {
    let dir = scratch("force");
    let out = dir.join("rig");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let args = panda_new(&["--camera", "w=panda_hand"], &out);
    let r = tagan(&args);
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("--out") && err.contains("--force"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "mine"
    );
    assert!(!out.join("rig.yaml").exists());
    // A bad option: refused naming it, nothing written.
    let bad = dir.join("bad");
    let r = tagan(&panda_new(&["--camera", "w=no_such_link"], &bad));
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("--camera w=no_such_link") && err.contains("no link"),
        "{err}"
    );
    assert!(!bad.exists());
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        leftovers.len(),
        1,
        "no temporary folder left: {leftovers:?}"
    );
    // With --force the folder is replaced by a rig.
    let mut forced = args.clone();
    forced.push("--force".to_string());
    ok(&forced);
    assert!(out.join("rig.yaml").is_file() && !out.join("keep.txt").exists());
}

#[test]
fn rig_check_exits_1_naming_an_unreachable_target_and_show_stays_the_default() {
    let dir = scratch("check");
    let rig = dir.join("far");
    ok(&panda_new(&["--camera", "wrist=panda_hand"], &rig));
    // Move the board 5 m away (through the documented writer): no arm
    // pose reaches it.
    let text = std::fs::read_to_string(rig.join("rig.yaml")).unwrap();
    let mut spec: tagan::rig::RigFile = serde_saphyr::from_str(&text).unwrap();
    spec.targets[0].pose.translation_m[0] += 5.0;
    std::fs::write(rig.join("rig.yaml"), spec.to_documented_yaml()).unwrap();
    let r = tagan(&["rig", "check", "--rig", s(&rig)]);
    assert_eq!(r.status.code(), Some(1));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("error") && text.contains("hand_board / wrist"),
        "{text}"
    );
    // `tagan rig --rig X` still prints the rig; so does `rig show`.
    for args in [
        vec!["rig", "--rig", s(&rig)],
        vec!["rig", "show", "--rig", s(&rig)],
    ] {
        let out = ok(&args);
        assert!(out.contains("rig far") && out.contains("wrist"), "{out}");
    }
}

/// What a run that must fail with exit 1 printed on stderr.
fn refused<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> String {
    let r = tagan(args);
    let err = String::from_utf8_lossy(&r.stderr).to_string();
    assert_eq!(r.status.code(), Some(1), "{err}");
    err
}

/// Every entry below `dir` (hidden ones too), relative to it, sorted.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            out.push(p.strip_prefix(dir).unwrap().display().to_string());
            if p.is_dir() {
                todo.push(p);
            }
        }
    }
    out.sort();
    out
}

/// A URDF nested `depth` elements deep (`<robot>` the first).
fn nested_urdf(depth: usize) -> String {
    let (open, close) = ("<x>".repeat(depth - 1), "</x>".repeat(depth - 1));
    format!("<robot name=\"deep\"><link name=\"a\"/>{open}{close}</robot>")
}

/// Rewrites `rig`'s rig.yaml through the documented writer after `edit`.
fn edit_rig(rig: &Path, edit: impl FnOnce(&mut tagan::rig::RigFile)) {
    let text = std::fs::read_to_string(rig.join("rig.yaml")).unwrap();
    let mut spec: tagan::rig::RigFile = serde_saphyr::from_str(&text).unwrap();
    edit(&mut spec);
    std::fs::write(rig.join("rig.yaml"), spec.to_documented_yaml()).unwrap();
}

#[test]
fn a_urdf_nested_too_deep_is_refused_naming_the_file_not_a_stack_overflow() {
    // 30,000 deep overflowed urdf-rs's stack: exit 134, an abort.
    let dir = scratch("deep");
    let urdf = dir.join("deep.urdf");
    std::fs::write(&urdf, nested_urdf(30_000)).unwrap();
    let out = dir.join("rig");
    let args = [
        "rig",
        "new",
        "--urdf",
        s(&urdf),
        "--base",
        "a",
        "--tool",
        "a",
    ];
    let err = refused(&[&args[..], &["--camera", "w=a", "--out", s(&out)]].concat());
    assert!(
        err.contains("--urdf") && err.contains("deep.urdf") && err.contains("256 deep"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_eq!(tree(&dir), ["deep.urdf"], "nothing written");
    // A rig folder whose URDF is that deep: loading it says the same.
    ok(&panda_new(&["--camera", "w=panda_hand"], &out));
    std::fs::write(out.join("panda.urdf"), nested_urdf(30_000)).unwrap();
    for cmd in ["check", "show"] {
        let err = refused(&["rig", cmd, "--rig", s(&out)]);
        assert!(
            err.contains("panda.urdf") && err.contains("256 deep"),
            "{cmd}: {err}"
        );
    }
}

#[test]
fn a_rig_name_that_is_not_one_file_name_is_refused_and_nothing_is_left_behind() {
    let dir = scratch("names");
    // Deep enough that `../../..` from the rig's parent stays inside `dir`.
    let out = dir.join("a/b/rig");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    for name in ["../../../q/y", "a/b", "..", ".", "", "x\ny"] {
        let err = refused(&panda_new(
            &["--camera", "w=panda_hand", "--name", name],
            &out,
        ));
        assert!(
            err.starts_with("error: --name") && err.contains("one plain file name"),
            "{name:?}: {err}"
        );
        assert_eq!(tree(&dir), ["a", "a/b"], "{name:?}: nothing left behind");
    }
    // Without --name the --out folder's name is the rig's: the same rule.
    let tab = dir.join("a/b/x\ty");
    let err = refused(&panda_new(&["--camera", "w=panda_hand"], &tab));
    assert!(
        err.starts_with("error: --out") && err.contains("give --name"),
        "{err}"
    );
    assert_eq!(tree(&dir), ["a", "a/b"], "nothing left behind");
    // The name read back from rig.yaml follows the same rule.
    ok(&panda_new(&["--camera", "w=panda_hand"], &out));
    edit_rig(&out, |spec| spec.name = "../../x".into());
    let err = refused(&["rig", "check", "--rig", s(&out)]);
    assert!(
        err.contains("rig.yaml: name:") && err.contains("one plain file name"),
        "{err}"
    );
}

#[test]
fn a_rig_with_no_arm_joint_is_refused_by_rig_new_and_rig_check() {
    let dir = scratch("no-arm");
    let out = dir.join("rig");
    let urdf = root().join("rigs/franka-panda/panda.urdf");
    let head = ["rig", "new", "--urdf", s(&urdf), "--base", "panda_hand"];
    let tail = [
        "--tool",
        "panda_hand",
        "--camera",
        "w=panda_hand",
        "--out",
        s(&out),
    ];
    let err = refused(&[&head[..], &tail[..]].concat());
    assert!(
        err.contains("--base panda_hand / --tool panda_hand") && err.contains("same link"),
        "{err}"
    );
    assert!(!out.exists());
    // A rig.yaml edited to base = tool (0 arm joints): not usable.
    ok(&panda_new(&["--camera", "w=panda_hand"], &out));
    edit_rig(&out, |spec| {
        spec.base_link = "panda_hand".into();
        spec.arm_joints.clear();
        spec.home_joints.clear();
    });
    for cmd in ["check", "show"] {
        let err = refused(&["rig", cmd, "--rig", s(&out)]);
        assert!(
            err.contains("tool_link") && err.contains("no arm joint is not usable"),
            "{cmd}: {err}"
        );
    }
}
