//! `tagan uncertainty` on the shipped bundle: finite positive figures per
//! camera, one picture per camera, an unknown camera refused by name, one
//! camera failing reported while the others are done.

use std::path::Path;
use std::process::Command;

fn tagan(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tagan"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("runs tagan")
}

/// A fresh folder under the system temp dir for this test.
fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("tagan-unc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const BUNDLE: &str = "calibrations/chiba-mvhand.yaml";
const RIG: &str = "rigs/chiba-mvhand";

/// Every camera's map of the shipped bundle, as JSON, pictures into `dir`.
fn maps_into(dir: &Path) -> std::process::Output {
    tagan(&[
        "uncertainty",
        "--bundle",
        BUNDLE,
        "--rig",
        RIG,
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ])
}

#[test]
fn json_figures_are_finite_and_positive_and_pictures_are_written() {
    let dir = scratch("maps");
    let o = maps_into(&dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = doc.as_array().unwrap();
    assert_eq!(rows.len(), 10, "{doc}");
    for r in rows {
        let name = r["camera"].as_str().unwrap();
        for key in ["range_m", "median_px", "worst_px", "residual_rms_px"] {
            let v = r[key].as_f64().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v > 0.0, "{name}.{key} = {v}");
        }
        assert!(r["worst_px"].as_f64() >= r["median_px"].as_f64(), "{r}");
        let f = r["fraction_over_rms"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f), "{name}: {f}");
        let png = dir.join(format!("{name}_uncertainty.png"));
        let img = image::open(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert!(img.width() > 200 && img.height() > 200);
    }
    let range = |n: &str| {
        rows.iter().find(|r| r["camera"] == n).unwrap()["range_m"]
            .as_f64()
            .unwrap()
    };
    assert_eq!(range("thumb_tip"), 0.3);
    assert!(range("stereo_left") > 1.0, "{}", range("stereo_left"));
}

#[test]
fn range_override_and_camera_selection() {
    let o = tagan(&[
        "uncertainty",
        "--bundle",
        BUNDLE,
        "--rig",
        RIG,
        "--camera",
        "stereo_left",
        "--range-m",
        "3",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc.as_array().unwrap().len(), 1);
    assert_eq!(doc[0]["range_m"].as_f64(), Some(3.0));
}

#[test]
fn an_unknown_camera_or_bad_range_is_refused() {
    let o = tagan(&[
        "uncertainty",
        "--bundle",
        BUNDLE,
        "--rig",
        RIG,
        "--camera",
        "no_such_cam",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no_such_cam"), "{err}");
    for r in ["0", "-1", "nan", "inf"] {
        let o = tagan(&[
            "uncertainty",
            "--bundle",
            BUNDLE,
            "--rig",
            RIG,
            "--range-m",
            r,
        ]);
        assert_eq!(o.status.code(), Some(2), "--range-m {r}");
    }
    assert!(!Path::new("no_such_cam_uncertainty.png").exists());
}

#[test]
fn an_unsolved_camera_is_said_and_exits_3() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(BUNDLE)).unwrap();
    let k = text.find("status: ok").expect("a camera status");
    let edited = format!(
        "{}status: unsolved{}",
        &text[..k],
        &text[k + "status: ok".len()..]
    );
    let dir = scratch("unsolved");
    std::fs::create_dir_all(&dir).unwrap();
    let b = dir.join("b.yaml");
    std::fs::write(&b, edited).unwrap();
    let o = tagan(&["uncertainty", "--bundle", b.to_str().unwrap(), "--rig", RIG]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("unsolved"), "{out}");
    assert!(out.contains("median"), "{out}");
}

#[test]
fn one_camera_failing_does_not_stop_the_others() {
    // right_pad's picture cannot be written (a folder holds its name).
    let dir = scratch("one-fails");
    std::fs::create_dir_all(dir.join("right_pad_uncertainty.png")).unwrap();
    let o = maps_into(&dir);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("1 of 10 cameras failed"), "{err}");
    assert!(err.contains("right_pad"), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = doc.as_array().unwrap();
    assert_eq!(rows.len(), 10, "{doc}");
    for r in rows {
        let name = r["camera"].as_str().unwrap();
        if name == "right_pad" {
            assert!(
                r["error"].as_str().is_some_and(|e| e.contains("right_pad")),
                "{r}"
            );
        } else {
            assert!(r["median_px"].as_f64().is_some(), "{r}");
            assert!(
                dir.join(format!("{name}_uncertainty.png")).is_file(),
                "{name}"
            );
            assert!(
                dir.join(format!("{name}_uncertainty.svg")).is_file(),
                "{name}"
            );
        }
    }
}
