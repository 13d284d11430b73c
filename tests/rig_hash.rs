//! The rig hash is of the parsed rig (its fingerprint), not of the files'
//! bytes: comments and number spelling keep a bundle valid, a changed
//! joint origin or camera resolution makes it invalid with a message naming
//! what changed.

mod common;

use std::path::{Path, PathBuf};

use tagan::bundle::Bundle;
use tagan::rig::Rig;

use common::{root, scratch};

/// A copy of the bundled hand rig in `dir/rig`, the rig's yaml and URDF
/// edited by `edit_yaml` and `edit_urdf`, and a nominal bundle of the
/// unedited rig in `dir/bundle.yaml`.
fn edited(
    name: &str,
    edit_yaml: impl Fn(&str) -> String,
    edit_urdf: impl Fn(&str) -> String,
) -> (PathBuf, Rig) {
    let dir = scratch(name);
    let from = root().join("rigs/chiba-mvhand");
    let original = Rig::load(&from).unwrap();
    let rig_dir = dir.join("rig");
    std::fs::create_dir_all(&rig_dir).unwrap();
    let yaml = std::fs::read_to_string(from.join("rig.yaml")).unwrap();
    let urdf = std::fs::read_to_string(from.join("chiba_mvhand.urdf")).unwrap();
    std::fs::write(rig_dir.join("rig.yaml"), edit_yaml(&yaml)).unwrap();
    std::fs::write(rig_dir.join("chiba_mvhand.urdf"), edit_urdf(&urdf)).unwrap();
    let bundle = dir.join("bundle.yaml");
    std::fs::write(&bundle, Bundle::nominal(&original).to_yaml().unwrap()).unwrap();
    (bundle, Rig::load(&rig_dir).unwrap())
}

fn load_error(bundle: &Path, rig: &Rig) -> String {
    Bundle::load(bundle, rig).unwrap_err().to_string()
}

#[test]
fn comments_layout_and_number_spelling_keep_the_bundle_valid() {
    let (bundle, rig) = edited(
        "comment",
        |y| {
            let y = y
                .replace("thumb_prox: 0.30", "thumb_prox: 0.3   # a comment")
                .replace(
                    "home_joints: [0.0, 0.4, 0.0, 1.3, 0.0, 0.9, 0.0]",
                    "home_joints:\n  - 0\n  - 0.40\n  - 0\n  - 1.30\n  - 0\n  - 0.9\n  - 0",
                )
                .replace(
                    "name: chiba-mvhand\nurdf: chiba_mvhand.urdf\n",
                    "urdf: chiba_mvhand.urdf\nname: chiba-mvhand\n",
                );
            assert!(
                y.contains("# a comment") && y.contains("  - 0.40"),
                "the edits applied"
            );
            format!("# A new first line.\n{y}\n# and a last one\n")
        },
        |u| u.replace("<robot ", "<!-- an added comment -->\n<robot "),
    );
    let original = Rig::load(&root().join("rigs/chiba-mvhand")).unwrap();
    assert_ne!(rig.files.rig_yaml, original.files.rig_yaml);
    assert_eq!(rig.hash, original.hash);
    Bundle::load(&bundle, &rig).expect("a comment keeps the bundle valid");
}

/// `j3`'s origin in the URDF is `0 0 0`: give it another.
fn move_j3(u: &str, xyz: &str) -> String {
    let at = u.find("<joint name=\"j3\"").unwrap();
    let (head, tail) = u.split_at(at);
    let tail = tail.replacen(
        "<origin xyz=\"0 0 0\"",
        &format!("<origin xyz=\"{xyz}\""),
        1,
    );
    format!("{head}{tail}")
}

#[test]
fn a_changed_joint_origin_names_the_joint_and_both_values() {
    let (bundle, rig) = edited("joint", str::to_string, |u| move_j3(u, "0 0 0.01"));
    let msg = load_error(&bundle, &rig);
    assert!(msg.contains("rig `chiba-mvhand` changed"), "{msg}");
    assert!(
        msg.contains("joint `j3` origin xyz (0, 0, 0) -> (0, 0, 0.01)"),
        "{msg}"
    );
    assert!(!msg.contains("camera `"), "only the joint changed: {msg}");
}

#[test]
fn a_changed_resolution_names_the_camera() {
    let (bundle, rig) = edited(
        "resolution",
        |y| {
            let at = y.find("- name: thumb_tip").unwrap();
            let (head, tail) = y.split_at(at);
            format!(
                "{head}{}",
                tail.replacen("resolution: [320, 200]", "resolution: [640, 400]", 1)
            )
        },
        str::to_string,
    );
    let msg = load_error(&bundle, &rig);
    assert!(
        msg.contains("camera `thumb_tip` resolution 320x200 -> 640x400"),
        "{msg}"
    );
    assert!(!msg.contains("left_tip"), "{msg}");
}

#[test]
fn two_changes_are_both_listed_and_the_diff_of_two_bundles_shows_them() {
    let (bundle, rig) = edited(
        "two",
        |y| y.replace("thumb_prox: 0.30", "thumb_prox: 0.4"),
        |u| move_j3(u, "0 0.02 0"),
    );
    let msg = load_error(&bundle, &rig);
    assert!(
        msg.contains("hand_preshape `thumb_prox` 0.3 -> 0.4"),
        "{msg}"
    );
    assert!(
        msg.contains("joint `j3` origin xyz (0, 0, 0) -> (0, 0.02, 0)"),
        "{msg}"
    );
    let old = Bundle::from_yaml(&std::fs::read_to_string(&bundle).unwrap(), &bundle).unwrap();
    let new = Bundle::nominal(&rig);
    let d = tagan::diff::diff(&old, &new).unwrap();
    assert_eq!(d.rig_changes.len(), 2, "{:?}", d.rig_changes);
    let same = tagan::diff::diff(&old, &old).unwrap();
    assert!(same.rig_changes.is_empty());
}

#[test]
fn an_old_bundle_without_a_fingerprint_is_refused_by_its_hash_and_told_to_regenerate() {
    let rig = Rig::load(&root().join("rigs/chiba-mvhand")).unwrap();
    let dir = scratch("old");
    let mut b = Bundle::nominal(&rig);
    b.rig.fingerprint = None;
    let ok = dir.join("ok.yaml");
    std::fs::write(&ok, b.to_yaml().unwrap()).unwrap();
    Bundle::load(&ok, &rig).expect("no fingerprint but the right hash: valid");
    b.rig.hash_sha256 = "41bcb58874a3746c39dff54e54ee605b2c1aca0a9c12fe579692c139bf737d46".into();
    let old = dir.join("old.yaml");
    std::fs::write(&old, b.to_yaml().unwrap()).unwrap();
    let msg = load_error(&old, &rig);
    assert!(
        msg.contains("hash 41bcb588") && msg.contains("regenerate"),
        "{msg}"
    );
}

#[test]
fn the_shipped_bundles_carry_the_rigs_fingerprint() {
    let rig = Rig::load(&root().join("rigs/chiba-mvhand")).unwrap();
    for f in ["chiba-mvhand.yaml", "chiba-mvhand.truth.yaml"] {
        let b = Bundle::load(&root().join("calibrations").join(f), &rig).unwrap();
        assert_eq!(b.rig.fingerprint.as_ref(), Some(&rig.fingerprint), "{f}");
        assert_eq!(b.rig.hash_sha256, rig.hash, "{f}");
    }
    // The fingerprint covers what it says: every arm and finger joint on the
    // way to a camera, every camera and target.
    let fp = &rig.fingerprint;
    for j in rig.arm.joint_names().iter().chain(rig.hand_preshape.keys()) {
        assert!(fp.joints.iter().any(|p| &p.name == j), "{j}");
    }
    assert_eq!(fp.cameras.len(), rig.cameras.len());
    assert_eq!(fp.targets.len(), rig.targets.len());
}
