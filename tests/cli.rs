//! The command line as a user runs it: real images, the shipped bundle,
//! JSON shapes, and bad input that must fail cleanly without writing.

mod common;

use std::path::Path;

use serde_json::Value;

use common::{json_of, scratch, tagan, tagan_in};

/// The JPEGs of a real image set whose names start with `prefix`
/// (vendored sets always exist; see `tagan_runtime::testdata`).
fn images(set: &str, prefix: &str) -> Vec<String> {
    let dir = tagan_runtime::testdata::image_set(set).expect("a vendored image set");
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            let n = p.file_name()?.to_string_lossy().to_string();
            (n.starts_with(prefix) && n.ends_with(".jpg")).then(|| p.display().to_string())
        })
        .collect();
    v.sort();
    v
}

#[test]
fn calibrate_camera_on_real_images_with_tagans_own_corners() {
    let imgs = images("opencv_samples_stereo", "left");
    assert_eq!(imgs.len(), 13);
    let out_dir = scratch("cli_left");
    let bundle = out_dir.join("left.yaml");
    let mut args = vec![
        "calibrate",
        "camera",
        "--board",
        "9x6",
        "--square",
        "0.025",
        "--json",
        "--out",
        bundle.to_str().unwrap(),
    ];
    args.extend(imgs.iter().map(String::as_str));
    let v = json_of(&tagan(&args));
    let cam = &v["cameras"][0];
    let rms = cam["rms_px"].as_f64().unwrap();
    println!(
        "left, tagan corners: rms {rms:.4} px, fx {:.3} fy {:.3} cx {:.3} cy {:.3}, {} views",
        cam["fx"], cam["fy"], cam["cx"], cam["cy"], cam["views_used"]
    );
    for key in [
        "rms_px",
        "fx",
        "fy",
        "cx",
        "cy",
        "distortion",
        "views_used",
        "per_view_rms_px",
        "std",
    ] {
        assert!(!cam[key].is_null(), "missing {key}");
    }
    assert_eq!(cam["views_used"], 13);
    // Our corners fit better than OpenCV's own fit on its corners.
    assert!(rms < 0.4087, "rms {rms}");
    // And the intrinsics land near OpenCV's (536.07, 536.02, 342.37,
    // 235.54): within 1 % on the focal lengths, 3 px on the centre.
    assert!((cam["fx"].as_f64().unwrap() / 536.07 - 1.0).abs() < 0.01);
    assert!((cam["cx"].as_f64().unwrap() - 342.37).abs() < 3.0);
    assert!(bundle.exists());
}

#[test]
fn bad_input_fails_with_one_clear_line_and_writes_nothing() {
    let imgs = images("opencv_samples_stereo", "left");
    let out_dir = scratch("cli_bad");
    let bundle = out_dir.join("never.yaml");
    // Two views only.
    let out = tagan(&[
        "calibrate",
        "camera",
        "--board",
        "9x6",
        "--square",
        "0.025",
        "--out",
        bundle.to_str().unwrap(),
        &imgs[0],
        &imgs[1],
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("2 usable views, need at least 3"), "{err}");
    assert!(!bundle.exists());
    // The wrong board size (larger than the printed one): no board found,
    // named per image.
    let mut args = vec![
        "calibrate",
        "camera",
        "--board",
        "10x7",
        "--square",
        "0.025",
        "--out",
    ];
    args.push(bundle.to_str().unwrap());
    args.extend(imgs.iter().map(String::as_str));
    let out = tagan(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("left01.jpg") && err.contains("0 usable views"),
        "{err}"
    );
    assert!(!bundle.exists());
    // Smaller than the printed board: refused too, not taken as a sub-grid
    // (whose origin would depend on which line looked weaker).
    let out = tagan(&["detect", "--board", "8x6", &imgs[0]]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("no 8x6 board found") && text.contains("largest grid 9x6"),
        "{text}"
    );
    // A corrupt image in a batch: that image is named, the rest go on.
    let broken = out_dir.join("broken.jpg");
    std::fs::write(&broken, b"\xff\xd8\xff not really a jpeg").unwrap();
    let mut args = vec!["detect", "--board", "9x6", "--json"];
    args.push(broken.to_str().unwrap());
    args.push(&imgs[0]);
    let out = tagan(&args);
    assert!(
        !out.status.success(),
        "a batch with an unreadable image exits non-zero"
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 2);
    assert_eq!(v[0]["found"], false);
    assert!(v[0]["error"].as_str().unwrap().contains("broken.jpg"));
    assert_eq!(v[1]["found"], true);
    assert_eq!(v[1]["corners"].as_array().unwrap().len(), 54);
    // Per corner, as docs/reference/detection.md says: sigma_px and refined.
    let sig = v[1]["sigma_px"].as_array().unwrap();
    assert_eq!(sig.len(), 54);
    assert!(
        sig.iter()
            .all(|s| s.as_f64().is_some_and(|s| s > 0.0 && s < 1.0)),
        "{sig:?}"
    );
    assert_eq!(v[1]["refined"].as_array().unwrap().len(), 54);
    // A bundle with a NaN.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("calibrations/chiba-mvhand.yaml"),
    )
    .unwrap();
    let nan = out_dir.join("nan.yaml");
    let bad = text.replacen("fx: 1", "fx: .nan\n    # was: 1", 1);
    std::fs::write(&nan, bad).unwrap();
    let out = tagan(&["catch", "--bundle", nan.to_str().unwrap(), "--trials", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("lens.fx") && err.contains("not finite"),
        "{err}"
    );
}

#[test]
fn catch_study_runs_every_row_with_the_documented_keys() {
    let dir = scratch("cli_study");
    let v = json_of(&tagan(&[
        "catch",
        "--study",
        "--bundle",
        "calibrations/chiba-mvhand.yaml",
        "--trials",
        "2",
        "--scenario",
        "easy",
        "--json",
        "--plot",
        dir.to_str().unwrap(),
    ]));
    assert_eq!(v["trials"], 2);
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 22);
    let mut keys: Vec<&str> = rows[0]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "arrival_error_ms",
            "cameras",
            "catch_error_mm",
            "correction_mm",
            "estimate_error_mm",
            "frame_loss",
            "hand",
            "servo",
            "stereo",
            "success_rate"
        ]
    );
    for r in rows {
        assert_eq!(r.as_object().unwrap().len(), 10);
        for k in ["stereo", "hand"] {
            let s = r[k].as_str().unwrap();
            assert!(["truth", "calibrated", "cad"].contains(&s), "{k}: {s}");
        }
        let c = r["cameras"].as_str().unwrap();
        assert!(["all", "fingertips", "pads", "palm"].contains(&c), "{c}");
        let rate = r["success_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&rate));
        for k in ["median", "p95", "max"] {
            assert!(r["catch_error_mm"].get(k).is_some(), "catch_error_mm.{k}");
        }
    }
    assert_eq!(rows[21]["frame_loss"], 0.3);
    assert!(image::open(dir.join("study.png")).is_ok());
    // The study compares the calibrated bundle: it needs one.
    let out = tagan(&["catch", "--study", "--nominal", "--trials", "2"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn the_shipped_bundle_loads_and_catches() {
    // The bundle carries the rig's fingerprint and its hash: any change to
    // the rig's kinematics, cameras or targets must come with a new
    // calibration (comments and layout need none).
    // 200 throws: with the controller's latency compensation the CAD values
    // catch all of 40 (at a median error 8x the calibrated one's).
    let v = json_of(&tagan(&[
        "catch",
        "--bundle",
        "calibrations/chiba-mvhand.yaml",
        "--trials",
        "200",
        "--json",
    ]));
    for key in [
        "trials",
        "success_rate",
        "catch_error_mm",
        "correction_mm",
        "first_correction_s",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["trials"], 200);
    assert!(v["catch_error_mm"]["median"].is_number());
    let ours = v["success_rate"].as_f64().unwrap();
    let nominal = json_of(&tagan(&[
        "catch",
        "--nominal",
        "--truth",
        "calibrations/chiba-mvhand.truth.yaml",
        "--trials",
        "200",
        "--json",
    ]));
    let cad = nominal["success_rate"].as_f64().unwrap();
    println!("shipped bundle: success {ours}, CAD values: {cad}");
    assert!(ours >= 0.95 && ours > cad, "calibrated {ours} vs CAD {cad}");
    // diff against the truth it was made from: JSON per camera, and every
    // camera within a fraction of a degree and a millimetre.
    let d = json_of(&tagan(&[
        "diff",
        "calibrations/chiba-mvhand.truth.yaml",
        "calibrations/chiba-mvhand.yaml",
        "--json",
    ]));
    let cams = d["cameras"].as_object().unwrap();
    assert_eq!(cams.len(), 10);
    for (name, c) in cams {
        for key in ["rotation_deg", "translation_mm", "projection_diff_px_p95"] {
            assert!(c[key].is_number(), "{name}: {key}");
        }
        assert!(c["rotation_deg"].as_f64().unwrap() < 0.1, "{name}: {c}");
        assert!(c["translation_mm"].as_f64().unwrap() < 1.0, "{name}: {c}");
    }
}

#[test]
fn validate_writes_a_report_a_person_can_open() {
    let dir = scratch("cli_validate");
    let set = dir.join("set");
    let out = tagan(&[
        "synth",
        "--truth",
        "calibrations/chiba-mvhand.truth.yaml",
        "--out",
        set.to_str().unwrap(),
        "--frames",
        "10",
        "--seed",
        "5",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = dir.join("report");
    let v = json_of(&tagan(&[
        "validate",
        "--bundle",
        "calibrations/chiba-mvhand.yaml",
        "--captures",
        set.join("captures.yaml").to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]));
    let cams = v["cameras"].as_array().unwrap();
    assert!(!cams.is_empty());
    for c in cams {
        let rms = c["stats"]["rms_px"].as_f64().unwrap();
        assert!(rms < 0.2, "{}: held-out rms {rms}", c["name"]);
    }
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    for c in cams {
        let name = c["name"].as_str().unwrap();
        assert!(html.contains(&format!("{name}_residuals.png")));
        let png = report.join(format!("{name}_residuals.png"));
        let img = image::open(&png).unwrap();
        assert!(img.width() > 300);
        // The shipped bundle has an uncertainty for every camera: its map.
        assert!(html.contains(&format!("{name}_uncertainty.png")), "{name}");
        let png = report.join(format!("{name}_uncertainty.png"));
        assert!(image::open(&png).unwrap().width() > 200, "{name}");
    }
    assert!(html.contains("projection uncertainty map"));
    // Every picture the page names is there, as PNG and as SVG.
    let named: Vec<&str> = html
        .split(['"'])
        .filter(|s| s.ends_with(".png") || s.ends_with(".svg"))
        .collect();
    assert!(
        named.len() >= 4 * cams.len(),
        "{} pictures named",
        named.len()
    );
    for f in &named {
        assert!(report.join(f).is_file(), "the page names {f}, not written");
    }
}

/// Renders a synthetic capture set of the default rig (seed 1) into `out`.
fn synth(out: &Path, frames: usize) {
    let frames = frames.to_string();
    let out_s = out.to_str().unwrap();
    let run = tagan(&["synth", "--out", out_s, "--frames", &frames]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

#[test]
fn runs_from_an_empty_folder_with_the_bundled_rig() {
    let dir = scratch("empty-folder");
    let out = tagan_in(&dir, &["rig", "--json"]);
    let v = json_of(&out);
    assert_eq!(v["name"], "chiba-mvhand");
    assert_eq!(v["cameras"].as_array().unwrap().len(), 10);
    let out = tagan_in(&dir, &["synth", "--out", "set", "--frames", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The set carries its rig: a copy, not a path back to the project.
    assert!(dir.join("set/rig/rig.yaml").is_file());
    let out = tagan_in(&dir, &["captures", "set/captures.yaml"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn nonsense_counts_are_usage_errors() {
    for args in [
        &["demo", "--trials", "0"][..],
        &["demo", "--frames", "0"],
        &["catch", "--nominal", "--trials", "0"],
        &["synth", "--out", "x", "--frames", "-3"],
        &[
            "validate",
            "--bundle",
            "b",
            "--captures",
            "c",
            "--max-rms",
            "0",
        ],
    ] {
        let out = tagan(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

/// Exit codes a script can act on: 0 usable, 3 written but not usable
/// (an unsolved camera, or above `--max-rms`), and every output says which.
#[test]
fn unsolved_cameras_and_max_rms_exit_3_and_say_so() {
    let dir = scratch("verdict");
    // 12 frames of seed 1 leave the two finger-pad cameras with too few
    // views (the demo shows the same).
    let small = dir.join("small");
    synth(small.as_path(), 12);
    let manifest = small.join("captures.yaml");
    let bundle = dir.join("small.yaml");
    let args = [
        "calibrate",
        "--captures",
        manifest.to_str().unwrap(),
        "--out",
        bundle.to_str().unwrap(),
    ];
    let out = tagan(&args);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stdout.contains("unsolved") && stderr.contains("unsolved"),
        "{stdout}\n{stderr}"
    );
    assert!(bundle.is_file(), "the bundle is still written, marked");
    let text = std::fs::read_to_string(&bundle).unwrap();
    assert!(text.contains("status: unsolved"), "{text}");
    let out = tagan(&[&args[..], &["--json"]].concat());
    assert_eq!(out.status.code(), Some(3));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["verdict"]["usable"], false);
    let unsolved: Vec<&str> = v["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["status"] == "unsolved")
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    let named: Vec<&str> = v["verdict"]["shortfalls"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["camera"].as_str().unwrap())
        .collect();
    assert!(!unsolved.is_empty());
    assert_eq!(unsolved, named);
    // validate on the same set: exit 3, JSON and report say unsolved.
    let report = dir.join("report");
    let out = tagan(&[
        "validate",
        "--bundle",
        bundle.to_str().unwrap(),
        "--captures",
        manifest.to_str().unwrap(),
        "--json",
        "--report",
        report.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(3));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["verdict"]["usable"], false);
    let page = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert!(page.contains("unsolved"));
}

#[test]
fn a_solved_rig_exits_0_unless_above_max_rms() {
    let dir = scratch("max-rms");
    let set = dir.join("set");
    synth(set.as_path(), 40);
    let manifest = set.join("captures.yaml");
    let m = manifest.to_str().unwrap();
    let out = tagan(&["calibrate", "--captures", m, "--json"]);
    let v = json_of(&out);
    assert_eq!(v["verdict"]["usable"], true, "{v}");
    // The kinematic model was chosen by prediction, with the table.
    let sel = &v["kinematic_model"];
    assert_eq!(sel["choice"], "by-prediction");
    let scores = sel["scores"].as_array().unwrap();
    assert_eq!(
        scores.len(),
        tagan::calibrate::model_select::KinematicModel::ALL.len()
    );
    for sc in scores {
        assert!(sc["held_out_median_px"].as_f64().unwrap() > 0.0, "{sc}");
        assert_eq!(sc["per_camera"].as_array().unwrap().len(), 10);
    }
    // Per camera: the joint solve's figures at the top, the camera's own
    // fit (free board poses) apart under own_fit.
    for c in v["cameras"].as_array().unwrap() {
        let views = c["per_view_rms_px"].as_array().unwrap();
        assert_eq!(views.len() as u64, c["views_used"].as_u64().unwrap(), "{c}");
        assert!(c["rejected_corners"].is_u64());
        assert!(c["own_fit"]["per_view_rms_px"].is_array(), "{c}");
    }
    assert!(
        v.get("rejected_corners").is_none(),
        "counted per camera only"
    );
    // Every camera above 1e-4 px: not usable, each named with its RMS.
    let out = tagan(&["calibrate", "--captures", m, "--max-rms", "0.0001"]);
    assert_eq!(out.status.code(), Some(3));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("above --max-rms"), "{stderr}");
    let out = tagan(&["calibrate", "--captures", m, "--max-rms", "5"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Seed 1 with 30 frames used to drive palm_left's focal length negative
/// in the rigid joint solve: its closed-form hand-eye start (7 views) lay
/// 320 mm from the nominal mounting. The start now falls back to the
/// nominal mounting when that explains the views better, and every camera
/// solves.
#[test]
fn a_wandering_hand_eye_start_falls_back_to_the_nominal_mounting() {
    let dir = scratch("broken-lens");
    let set = dir.join("set");
    synth(set.as_path(), 30);
    let bundle = dir.join("b.yaml");
    let out = tagan(&[
        "calibrate",
        "--captures",
        set.join("captures.yaml").to_str().unwrap(),
        "--kinematics",
        "rigid",
        "--json",
        "--out",
        bundle.to_str().unwrap(),
    ]);
    let v = json_of(&out);
    assert_eq!(v["verdict"]["usable"], true, "{v}");
    let palm = v["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "palm_left")
        .unwrap();
    assert!(palm["rms_px"].as_f64().unwrap() < 0.1, "{palm}");
    let notes = palm["notes"].to_string();
    assert!(
        notes.contains("starting from the nominal mounting"),
        "{notes}"
    );
    let rig = tagan::rig::Rig::load(&set.join("rig")).unwrap();
    tagan::bundle::Bundle::load(&bundle, &rig).expect("the written bundle is valid");
}

/// A bundle calibrated from the hand cameras alone has no pose for the
/// stereo pair's board: validating it on views of that board is refused
/// with the target named, never done against the rig's nominal pose.
#[test]
fn validate_refuses_a_bundle_without_a_target_it_needs() {
    let dir = scratch("missing-target");
    let set = dir.join("set");
    synth(set.as_path(), 16);
    let manifest = set.join("captures.yaml");
    let bundle = dir.join("hand-only.yaml");
    let out = tagan(&[
        "calibrate",
        "--captures",
        manifest.to_str().unwrap(),
        "--cameras",
        "thumb_tip,left_tip,right_tip,palm_right",
        "--kinematics",
        "rigid",
        "--out",
        bundle.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(3), "the other cameras are unsolved");
    // The rig's fingerprint names both targets; the solved ones are only
    // the hand board.
    let text = std::fs::read_to_string(&bundle).unwrap();
    let solved = tagan::bundle::Bundle::from_yaml(&text, &bundle).unwrap();
    let names: Vec<&str> = solved.targets.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["hand_board"], "{text}");
    let out = tagan(&[
        "validate",
        "--bundle",
        bundle.to_str().unwrap(),
        "--captures",
        manifest.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no pose for target `stereo_board`") && stderr.contains("stereo_"),
        "{stderr}"
    );
}

/// A moving-arm synthetic set through the command line: `synth
/// --arm-speed --time-offset-ms`, then `calibrate --time-offsets --json`
/// gives each camera's offset in ms next to the truth's; a static set
/// refuses `--time-offsets`, and offsets without a moving arm are refused.
#[test]
fn time_offsets_from_a_moving_arm_set() {
    let dir = scratch("time-offsets");
    let set = dir.join("set");
    let s = set.to_str().unwrap();
    let run = tagan(&[
        "synth",
        "--out",
        s,
        "--frames",
        "24",
        "--seed",
        "4",
        "--arm-speed",
        "0.4",
        "--time-offset-ms",
        "all=5,palm_left=15",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(set.join("joints.csv").is_file());
    let m = set.join("captures.yaml");
    let truth = set.join("truth.yaml");
    let out = tagan(&[
        "calibrate",
        "--captures",
        m.to_str().unwrap(),
        "--true-corners",
        truth.to_str().unwrap(),
        "--time-offsets",
        "--json",
    ]);
    let v = json_of(&out);
    let mut solved = 0;
    for c in v["cameras"].as_array().unwrap() {
        let (Some(ms), Some(sd)) = (
            c["time_offset_ms"].as_f64(),
            c["time_offset_std_ms"].as_f64(),
        ) else {
            continue;
        };
        let want = if c["name"] == "palm_left" { 15.0 } else { 5.0 };
        assert!(
            (ms - want).abs() < 1.0 && sd > 0.0,
            "{}: {ms} ms (std {sd})",
            c["name"]
        );
        solved += 1;
    }
    assert!(solved >= 6, "{v}");
    // A static set has nothing to time the images against.
    let still = dir.join("still");
    synth(still.as_path(), 4);
    let sm = still.join("captures.yaml");
    let out = tagan(&[
        "calibrate",
        "--captures",
        sm.to_str().unwrap(),
        "--time-offsets",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--time-offsets") && stderr.contains("joint trajectory"),
        "{stderr}"
    );
    let x = dir.join("x");
    let out = tagan(&[
        "synth",
        "--out",
        x.to_str().unwrap(),
        "--frames",
        "2",
        "--time-offset-ms",
        "all=5",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("moving arm"));
    assert!(!x.exists(), "a refused synth writes nothing");
}

/// Every name of a lens model is a command-line value (clap's `ValueEnum`,
/// which the runtime crate implements behind its `clap` feature).
#[test]
fn lens_models_parse_as_command_line_values() {
    use clap::{Parser, ValueEnum};
    use tagan::camera::LensModel;
    for &m in LensModel::ALL {
        for name in [m.name(), m.cli_name()].iter().chain(m.cli_aliases()) {
            assert_eq!(<LensModel as ValueEnum>::from_str(name, false).unwrap(), m);
        }
    }
    #[derive(Parser)]
    struct Cli {
        #[arg(long, value_enum)]
        model: LensModel,
    }
    let cli = Cli::try_parse_from(["t", "--model", "fisheye"]).unwrap();
    assert_eq!(cli.model, LensModel::KannalaBrandt);
    let cli = Cli::try_parse_from(["t", "--model", "brown5"]).unwrap();
    assert_eq!(cli.model, LensModel::BrownConrady);
    assert!(Cli::try_parse_from(["t", "--model", "pinhole"]).is_err());
}
