//! `tagan config` and `--controller` as a user runs them: the documented
//! example, check, show and diff round trips, bad settings files refused in
//! one line naming the field and its line, and settings that change a catch.

mod common;

use std::path::{Path, PathBuf};

use tagan::controller::{ControllerConfig, ControllerFile, ControllerPreset};

use common::{scratch, stdout_of, tagan};

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn example_check_show_and_diff_round_trip() {
    let dir = scratch("config_round_trip");
    for p in ControllerPreset::ALL {
        let example = stdout_of(&tagan(&["config", "example", "--preset", p.name()]));
        let file = write(&dir, &format!("{p}.yaml"), &example);
        let loaded = ControllerFile::from_yaml_str(&example, &file).unwrap();
        assert_eq!((loaded.preset, &loaded.config), (p, &p.config()));
        let ok = stdout_of(&tagan(&["config", "check", &file, "--rig", "chiba-mvhand"]));
        assert!(ok.contains(": ok (preset"), "{ok}");
        let shown = stdout_of(&tagan(&["config", "show", &file]));
        let back = ControllerFile::from_yaml_str(&shown, "shown").unwrap();
        assert_eq!(back.config, p.config());
        let json = stdout_of(&tagan(&["config", "show", &file, "--json"]));
        let from_json: ControllerConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(from_json, p.config());
    }
    // A preset without a file shows the same values.
    let shown = stdout_of(&tagan(&["config", "show", "--preset", "easy"]));
    let easy = ControllerFile::from_yaml_str(&shown, "shown").unwrap();
    assert_eq!(easy.config, ControllerPreset::Easy.config());
    // diff lists exactly the changed fields.
    let a = write(&dir, "a.yaml", "preset: paper\n");
    let b = write(
        &dir,
        "b.yaml",
        "preset: paper\ndamping_px_per_rad: 9\noffset:\n  max_total_rad: 0.4\n",
    );
    let d = stdout_of(&tagan(&["config", "diff", &a, &b]));
    let changes: Vec<&str> = d.lines().skip(1).map(str::trim).collect();
    assert_eq!(
        changes,
        [
            "damping_px_per_rad: 5.0 -> 9.0",
            "offset.max_total_rad: 0.7 -> 0.4"
        ],
        "{d}"
    );
    let paper = dir.join("paper.yaml").display().to_string();
    let same = stdout_of(&tagan(&["config", "diff", &a, &paper]));
    assert!(same.contains("identical"), "{same}");
}

#[test]
fn bad_settings_files_fail_with_one_line_naming_field_and_line() {
    let dir = scratch("config_bad");
    let cases = [
        (
            "nan.yaml",
            "preset: easy\nfilter:\n  accel_noise: .nan\n",
            ":3: filter.accel_noise = NaN",
        ),
        (
            "negative.yaml",
            "servo: true\noffset:\n  max_step_rad: 0.1\n  max_total_rad: -0.2\n",
            ":4: offset.max_total_rad = -0.2 is out of range (must be finite and > 0)",
        ),
        (
            "camera.yaml",
            "hand_cameras:\n  - palm_left\n  - palm_middle\n",
            ":3: hand_cameras: `palm_middle` is not a hand camera of rig chiba-mvhand",
        ),
        (
            "twice.yaml",
            "hand_cameras: [thumb_tip, thumb_tip]\n",
            ":1: hand_cameras: `thumb_tip` is listed twice",
        ),
        (
            "empty_list.yaml",
            "servo: true\nhand_cameras: []\n",
            ":2: hand_cameras: is empty",
        ),
        (
            "null.yaml",
            "preset: paper\nservo: null\n",
            ":2: servo: invalid boolean (written: null)",
        ),
        (
            "empty_section.yaml",
            "offset:\nservo: true\n",
            ":1: offset: expected a section (its fields indented below it)",
        ),
        (
            "unknown.yaml",
            "preset: paper\nsevro: false\n",
            ":2: sevro: unknown field `sevro`",
        ),
        (
            "type.yaml",
            "filter:\n  gate_chi2: forty\n",
            ":2: filter.gate_chi2: invalid floating point",
        ),
    ];
    for (name, text, want) in cases {
        let file = write(&dir, name, text);
        let before = files_in(&dir);
        let out = tagan(&["config", "check", &file, "--rig", "chiba-mvhand"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(out.stdout.is_empty(), "{name}: nothing on stdout");
        assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
        assert!(err.contains(&format!("{file}{want}")), "{name}: {err}");
        assert_eq!(files_in(&dir), before, "{name}: nothing written");
        // The catch refuses it the same way before running a throw.
        let out = tagan(&[
            "catch",
            "--nominal",
            "--truth",
            "calibrations/chiba-mvhand.truth.yaml",
            "--trials",
            "2",
            "--controller",
            &file,
        ]);
        assert_eq!(out.status.code(), Some(1), "{name}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(want),
            "{name}"
        );
    }
}

/// The catch error median of `tagan catch ... --json` with the settings.
fn catch_median(args: &[&str]) -> f64 {
    let mut all = vec![
        "catch",
        "--bundle",
        "calibrations/chiba-mvhand.yaml",
        "--trials",
        "3",
        "--json",
    ];
    all.extend_from_slice(args);
    let out = stdout_of(&tagan(&all));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["catch_error_mm"]["median"].as_f64().unwrap()
}

#[test]
fn controller_settings_change_the_catch() {
    let dir = scratch("config_catch");
    let same = write(&dir, "paper.yaml", "preset: paper\n");
    let no_servo = write(&dir, "no_servo.yaml", "preset: paper\nservo: false\n");
    let damped = write(
        &dir,
        "damped.yaml",
        "preset: paper\ndamping_px_per_rad: 200\n",
    );
    let base = catch_median(&[]);
    let with_file = catch_median(&["--controller", &same]);
    assert_eq!(
        base, with_file,
        "the paper preset is the paper scenario's settings"
    );
    let off = catch_median(&["--controller", &no_servo]);
    let damp = catch_median(&["--controller", &damped]);
    println!(
        "catch error median: paper {base:.2} mm, no servo {off:.2} mm, damping 200 {damp:.2} mm"
    );
    assert!(off > 2.0 * base, "servo off: {off} vs {base}");
    assert_ne!(damp, base, "a damping change changes the catch");
    // --no-servo still applies over a file.
    assert_eq!(catch_median(&["--controller", &same, "--no-servo"]), off);
    // A rig folder's controller.yaml is used, and said so.
    let rig = dir.join("rig");
    std::fs::create_dir_all(&rig).unwrap();
    for f in std::fs::read_dir("rigs/chiba-mvhand").unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, rig.join(f.file_name().unwrap())).unwrap();
    }
    std::fs::copy(&no_servo, rig.join("controller.yaml")).unwrap();
    let rig_arg = rig.display().to_string();
    let out = tagan(&[
        "catch",
        "--rig",
        &rig_arg,
        "--bundle",
        "calibrations/chiba-mvhand.yaml",
        "--trials",
        "3",
    ]);
    let text = stdout_of(&out);
    assert!(
        text.contains("controller.yaml (found beside the rig"),
        "{text}"
    );
    assert!(text.contains(", no servo"), "{text}");
}
