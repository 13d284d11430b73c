//! The foundation end to end: rigs, bundles, capture sets, synthetic captures,
//! and the errors a user gets on bad input.

mod common;

use std::path::Path;

use tagan::bundle::{Bundle, SCHEMA_VERSION};
use tagan::capture::CaptureSet;
use tagan::geometry::pose_distance;
use tagan::rig::{CameraKind, Rig};
use tagan::synth::{SynthOptions, synthesize};

use common::{root, scratch};

fn chiba() -> Rig {
    Rig::load(&root().join("rigs/chiba-mvhand")).expect("default rig loads")
}

/// Copies a rig directory so a test can break it.
fn copy_rig(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn default_rig_has_the_papers_cameras() {
    let rig = chiba();
    assert_eq!(rig.arm.dof(), 7);
    let hand: Vec<_> = rig.cameras_of(CameraKind::Hand).collect();
    let ext: Vec<_> = rig.cameras_of(CameraKind::External).collect();
    assert_eq!(hand.len(), 8, "3 fingertips, 3 pads, 2 palm cameras");
    assert_eq!(ext.len(), 2, "the stereo pair");
    for c in &hand {
        assert_eq!((c.model.width, c.model.height), (320, 200), "{}", c.name);
        // Looks out of the palm, within 0.12 m of the tool origin.
        let axis = c.parent_from_cam.rotation * nalgebra::Vector3::z();
        assert!(axis.z > 40f64.to_radians().cos(), "{} axis {axis}", c.name);
        assert!(
            c.parent_from_cam.translation.vector.norm() < 0.12,
            "{}",
            c.name
        );
    }
    for c in &ext {
        assert_eq!((c.model.width, c.model.height), (512, 512));
        assert!(c.bayer.is_some(), "{} is a raw Bayer camera", c.name);
        assert!(c.rate_hz >= 500.0);
    }
    assert_eq!(rig.hash.len(), 64);
    assert!(Rig::load(&root().join("rigs/franka-panda")).is_ok());
}

#[test]
fn nominal_bundle_round_trips_and_validates() {
    let rig = chiba();
    let dir = scratch("bundle");
    let b = Bundle::nominal(&rig);
    let p = dir.join("nominal.yaml");
    b.write(&p).unwrap();
    let back = Bundle::load(&p, &rig).unwrap();
    assert_eq!(back.schema_version, SCHEMA_VERSION);
    assert_eq!(back.cameras.len(), rig.cameras.len());
    for (a, c) in b.cameras.iter().zip(&back.cameras) {
        let (deg, m) = pose_distance(
            &a.parent_from_cam.to_iso().unwrap(),
            &c.parent_from_cam.to_iso().unwrap(),
        );
        assert!(deg < 1e-9 && m < 1e-12, "{}", a.name);
        assert_eq!(a.lens, c.lens);
    }
    assert_eq!(back.stereo.len(), 1);
    assert!((back.stereo[0].baseline_m - b.stereo[0].baseline_m).abs() < 1e-12);
}

/// Writes `text` as a bundle and returns the load error's message.
fn bundle_error(rig: &Rig, dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    match Bundle::load(&p, rig) {
        Ok(_) => panic!("{name} should not load"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn broken_bundles_fail_with_the_field_named() {
    let rig = chiba();
    let dir = scratch("badbundle");
    let good = Bundle::nominal(&rig).to_yaml().unwrap();
    let cam0 = &rig.cameras[0].name;

    let mut b = Bundle::nominal(&rig);
    b.cameras[0].lens.fx = f64::NAN;
    let msg = bundle_error(&rig, &dir, "nan.yaml", &b.to_yaml().unwrap());
    assert!(
        msg.contains("nan.yaml") && msg.contains(cam0) && msg.contains("lens.fx"),
        "{msg}"
    );

    let mut b = Bundle::nominal(&rig);
    b.cameras[1].parent_from_cam.quaternion_xyzw = [0.0, 0.0, 0.5, 0.5];
    let msg = bundle_error(&rig, &dir, "quat.yaml", &b.to_yaml().unwrap());
    assert!(
        msg.contains("parent_from_cam") && msg.contains("unit"),
        "{msg}"
    );

    let mut b = Bundle::nominal(&rig);
    b.schema_version = 99;
    let msg = bundle_error(&rig, &dir, "ver.yaml", &b.to_yaml().unwrap());
    assert!(
        msg.contains("schema_version") && msg.contains("99"),
        "{msg}"
    );

    let mut b = Bundle::nominal(&rig);
    b.rig.hash_sha256 = "0".repeat(64);
    let msg = bundle_error(&rig, &dir, "hash.yaml", &b.to_yaml().unwrap());
    assert!(msg.contains("hash"), "{msg}");

    let mut b = Bundle::nominal(&rig);
    b.cameras[2].name = "pinky_tip".into();
    let msg = bundle_error(&rig, &dir, "unknown.yaml", &b.to_yaml().unwrap());
    assert!(msg.contains("pinky_tip"), "{msg}");

    let mut b = Bundle::nominal(&rig);
    let removed = b.cameras.remove(3).name;
    let msg = bundle_error(&rig, &dir, "missing.yaml", &b.to_yaml().unwrap());
    assert!(msg.contains(&removed) && msg.contains("missing"), "{msg}");

    // Broken YAML: the parser's position is reported.
    let cut = &good[..good.len() / 2];
    let msg = bundle_error(&rig, &dir, "cut.yaml", &format!("{cut}\n  - ]]"));
    assert!(msg.contains("cut.yaml") && msg.contains("line"), "{msg}");
}

#[test]
fn broken_rigs_fail_with_the_culprit_named() {
    let src = root().join("rigs/chiba-mvhand");
    let dir = scratch("badrig");

    // A URDF whose joint is gone: the chain to the tool breaks.
    let r1 = dir.join("missing-joint");
    copy_rig(&src, &r1);
    let urdf = std::fs::read_to_string(r1.join("chiba_mvhand.urdf")).unwrap();
    let start = urdf
        .find("<joint name=\"j4\"")
        .expect("the URDF has joint j4");
    let end = start + urdf[start..].find("</joint>").unwrap() + "</joint>".len();
    let broken = format!("{}{}", &urdf[..start], &urdf[end..]);
    std::fs::write(r1.join("chiba_mvhand.urdf"), broken).unwrap();
    let msg = Rig::load(&r1).unwrap_err().to_string();
    assert!(msg.contains("rig.yaml"), "{msg}");
    println!("missing joint: {msg}");

    // A rig naming an unknown link.
    let r2 = dir.join("unknown-link");
    copy_rig(&src, &r2);
    let yaml = std::fs::read_to_string(r2.join("rig.yaml")).unwrap();
    let yaml = yaml.replacen("link: thumb_tip_cam", "link: thumb_tip_camera", 1);
    std::fs::write(r2.join("rig.yaml"), yaml).unwrap();
    let msg = Rig::load(&r2).unwrap_err().to_string();
    assert!(
        msg.contains("thumb_tip_camera") && msg.contains("rig.yaml"),
        "{msg}"
    );
    println!("unknown link: {msg}");

    // A hand preshape outside the URDF's limits (issue 13: 9.3 rad was
    // accepted against [-0.3, 1.8]).
    let r3 = dir.join("preshape");
    copy_rig(&src, &r3);
    let yaml = std::fs::read_to_string(r3.join("rig.yaml")).unwrap();
    let bad = yaml.replacen("thumb_prox: 0.30", "thumb_prox: 9.3", 1);
    assert_ne!(bad, yaml);
    std::fs::write(r3.join("rig.yaml"), bad).unwrap();
    let msg = Rig::load(&r3).unwrap_err().to_string();
    assert!(
        msg.contains("hand_preshape.thumb_prox") && msg.contains("9.3") && msg.contains("limits"),
        "{msg}"
    );
    println!("preshape out of limits: {msg}");

    // A camera name that would leave its folder as a file name.
    let r4 = dir.join("camera-name");
    copy_rig(&src, &r4);
    let yaml = std::fs::read_to_string(r4.join("rig.yaml")).unwrap();
    let bad = yaml.replacen("name: thumb_tip", "name: ../thumb_tip", 1);
    assert_ne!(bad, yaml);
    std::fs::write(r4.join("rig.yaml"), bad).unwrap();
    let msg = Rig::load(&r4).unwrap_err().to_string();
    assert!(
        msg.contains("../thumb_tip") && msg.contains(".name") && msg.contains("rig.yaml"),
        "{msg}"
    );
    println!("bad camera name: {msg}");
}

#[test]
fn manifests_with_bad_entries_fail_with_the_culprit_named() {
    let dir = scratch("manifest");
    std::fs::write(dir.join("left01.png"), b"not really a png").unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let p = write(
        "missing.yaml",
        "board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.025}\ncameras: [left, right]\nframes:\n  - images: {left: left01.png, right: right01.png}\n",
    );
    let msg = CaptureSet::load(&p).unwrap_err().to_string();
    assert!(
        msg.contains("right01.png") && msg.contains("frames[0].images.right"),
        "{msg}"
    );

    let p = write(
        "unlisted.yaml",
        "board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.025}\ncameras: [left]\nframes:\n  - images: {middle: left01.png}\n",
    );
    let msg = CaptureSet::load(&p).unwrap_err().to_string();
    assert!(msg.contains("middle"), "{msg}");

    let p = write(
        "badboard.yaml",
        "board: {type: checkerboard, cols: 9, rows: 6, square_m: 0}\ncameras: [left]\nframes:\n  - images: {left: left01.png}\n",
    );
    let msg = CaptureSet::load(&p).unwrap_err().to_string();
    assert!(msg.contains("square_m"), "{msg}");

    let p = write(
        "ok.yaml",
        "board: {type: checkerboard, cols: 9, rows: 6, square_m: 0.025}\nrig: ../rigs/x\ncameras: [left]\nframes:\n  - joints: [0.1, 0.2]\n    images: {left: left01.png}\n",
    );
    let set = CaptureSet::load(&p).unwrap();
    assert_eq!(set.frames[0].joints.as_deref(), Some(&[0.1, 0.2][..]));
    // A corrupt image is an error naming the file, not a panic.
    let msg = set
        .load_image(0, &set.frames[0].images[&0])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("left01.png"), "{msg}");
}

#[test]
fn synthetic_captures_are_complete_deterministic_and_reusable() {
    let rig = chiba();
    let opts = SynthOptions {
        seed: 7,
        frames: 8,
        supersampling: 2,
        encoder_noise_rad: 1e-4,
        ..SynthOptions::default()
    };
    let a = scratch("synth-a");
    let b = scratch("synth-b");
    let sa = synthesize(&rig, None, &a, &opts).unwrap();
    let sb = synthesize(&rig, None, &b, &opts).unwrap();
    assert_eq!(sa.images_per_camera, sb.images_per_camera);
    let set = CaptureSet::load(&sa.manifest_path).unwrap();
    assert_eq!(set.frames.len(), 8);
    let total: usize = sa.images_per_camera.iter().map(|(_, n)| n).sum();
    assert!(
        total >= 8,
        "every frame images at least one camera: {total}"
    );
    // Both sessions are present: hand cameras and the stereo pair.
    for kind in [CameraKind::Hand, CameraKind::External] {
        let n: usize = sa
            .images_per_camera
            .iter()
            .filter(|(c, _)| rig.camera(c).unwrap().kind == kind)
            .map(|(_, n)| n)
            .sum();
        assert!(n > 0, "{kind:?} cameras got no images");
    }
    for f in &set.frames {
        let q = f.joints.as_ref().unwrap();
        rig.arm.check_joints(q).unwrap();
        let qm = f.joints_measured.as_ref().unwrap();
        let dev = q
            .iter()
            .zip(qm)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(dev > 0.0 && dev < 1e-3, "encoder noise {dev}");
        for (ci, path) in &f.images {
            let img = set.load_image(*ci, path).unwrap();
            let cam = rig.camera(&set.cameras[*ci].name).unwrap();
            assert_eq!(
                (img.width(), img.height()),
                (cam.model.width, cam.model.height)
            );
            let rel = path.strip_prefix(&a).unwrap();
            assert_eq!(
                std::fs::read(path).unwrap(),
                std::fs::read(b.join(rel)).unwrap(),
                "{rel:?} differs between runs"
            );
        }
    }
    // The truth is a valid bundle of the rig, off the nominal by a plausible amount.
    let truth = Bundle::load(&sa.truth_path, &rig).unwrap();
    let nominal = Bundle::nominal(&rig);
    for (t, n) in truth.cameras.iter().zip(&nominal.cameras) {
        let (deg, m) = pose_distance(
            &t.parent_from_cam.to_iso().unwrap(),
            &n.parent_from_cam.to_iso().unwrap(),
        );
        assert!(
            deg > 0.0 && deg < 8.0 && m < 0.01,
            "{}: {deg} deg {m} m",
            t.name
        );
        let scale = t.lens.fx / n.lens.fx;
        assert!(
            (scale - 1.0).abs() <= 0.0501,
            "{} focal scale {scale}",
            t.name
        );
    }
    // Held-out: the same instance, new poses.
    let c = scratch("synth-c");
    let held = SynthOptions {
        seed: 8,
        ..opts.clone()
    };
    let sc = synthesize(&rig, Some((&truth, &sa.truth_path)), &c, &held).unwrap();
    assert_eq!(sc.truth_path, sa.truth_path);
    assert!(!c.join("truth.yaml").exists());
    let set_c = CaptureSet::load(&sc.manifest_path).unwrap();
    assert_ne!(set_c.frames[0].joints, set.frames[0].joints);
}

#[test]
fn bundled_rigs_are_the_rigs_folder_byte_for_byte() {
    for b in tagan::rig::BUNDLED_RIGS {
        let built_in = Rig::load(Path::new(b.name)).expect("a bundled rig by its bare name");
        let on_disk = Rig::load(&root().join("rigs").join(b.name)).unwrap();
        assert_eq!(built_in.hash, on_disk.hash, "{}", b.name);
        assert_eq!(built_in.origin, tagan::rig::RigOrigin::Bundled(b.name));
        assert_eq!(built_in.cameras.len(), on_disk.cameras.len());
    }
    // A path that does not exist and is no bundled name says both.
    let e = Rig::load(Path::new("no-such-rig")).unwrap_err().to_string();
    assert!(
        e.contains("no-such-rig") && e.contains("chiba-mvhand"),
        "{e}"
    );
}

#[test]
fn a_moved_capture_set_still_finds_its_rig() {
    let rig = chiba();
    let opts = SynthOptions {
        seed: 3,
        frames: 3,
        supersampling: 1,
        ..SynthOptions::default()
    };
    let a = scratch("move-a");
    synthesize(&rig, None, &a.join("set"), &opts).unwrap();
    let moved = scratch("move-b").join("elsewhere");
    std::fs::rename(a.join("set"), &moved).unwrap();
    let set = CaptureSet::load(&moved.join("captures.yaml")).unwrap();
    let rig_path = set.rig.expect("the manifest names its rig");
    assert!(rig_path.starts_with(&moved), "{}", rig_path.display());
    let copy = Rig::load(&rig_path).unwrap();
    assert_eq!(
        copy.hash, rig.hash,
        "the carried rig is the rig it was made with"
    );
    // The truth bundle validates against the carried rig.
    Bundle::load(&moved.join("truth.yaml"), &copy).unwrap();
}

/// `.ci/run` builds with overflow checks (`TAGAN_REQUIRE_OVERFLOW_CHECKS=1`
/// beside `CARGO_PROFILE_RELEASE_OVERFLOW_CHECKS=true`): an integer that
/// wraps there panics instead of going on with a wrong number.
#[test]
fn overflow_checks_are_on_where_required() {
    if std::env::var("TAGAN_REQUIRE_OVERFLOW_CHECKS").as_deref() != Ok("1") {
        eprintln!("skipped: TAGAN_REQUIRE_OVERFLOW_CHECKS is not 1 (only .ci/run requires them)");
        return;
    }
    let wrapped =
        std::panic::catch_unwind(|| std::hint::black_box(u8::MAX) + std::hint::black_box(1u8));
    assert!(
        wrapped.is_err(),
        "255u8 + 1 did not panic: overflow checks are off"
    );
}
