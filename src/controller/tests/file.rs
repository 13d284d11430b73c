//! The settings file: round trips, presets laid under partial files, and
//! bad input as one-line errors naming the field and its line.

use super::*;
use crate::bundle::CameraStatus;
use crate::controller::file::ControllerFileError;

fn load(text: &str) -> Result<ControllerFile, ControllerFileError> {
    ControllerFile::from_yaml_str(text, "controller.yaml")
}

/// The error of `text`, checked to be one line.
fn error_of(text: &str) -> String {
    let e = load(text).expect_err("must be refused").to_string();
    assert_eq!(e.lines().count(), 1, "one line: {e}");
    e
}

#[test]
fn documented_and_plain_files_load_back_to_each_preset() {
    for p in ControllerPreset::ALL {
        let c = p.config();
        let text = c.to_documented_yaml(p);
        let f = load(&text).unwrap_or_else(|e| panic!("{p}: {e}\n{text}"));
        assert_eq!((f.preset, &f.config), (p, &c), "{p}");
        let plain = load(&c.to_yaml(p)).unwrap();
        assert_eq!(plain.config, c);
        // Every field is written, each after a comment.
        for (path, _) in c.values() {
            let leaf = path.rsplit('.').next().unwrap();
            let at = text.find(&format!("{leaf}: ")).expect(&path);
            let before = text[..at].trim_end_matches(' ').trim_end_matches('\n');
            let last = before.lines().last().unwrap_or_default().trim();
            assert!(last.starts_with('#'), "{path} has no comment above it");
        }
    }
    // The presets differ where they should.
    let (d, pa, e) = (
        ControllerPreset::Default.config(),
        ControllerPreset::Paper.config(),
        ControllerPreset::Easy.config(),
    );
    let paths = |a: &ControllerConfig, b| -> Vec<String> {
        a.diff(b).into_iter().map(|c| c.path).collect()
    };
    assert_eq!(
        paths(&d, &pa),
        ["freeze_filter_after_convergence", "face_ball"]
    );
    assert_eq!(paths(&d, &e), ["filter.model.drag_per_m"]);
}

#[test]
fn a_partial_file_is_laid_over_its_preset() {
    let text = "preset: paper\nservo: false\noffset:\n  max_total_rad: 0.5\nfilter:\n  model:\n    gravity:\n      - 0\n      - 0.0\n      - -9.8\n";
    let f = load(text).unwrap();
    let mut want = ControllerPreset::Paper.config();
    want.servo = false;
    want.offset.max_total_rad = 0.5;
    want.filter.model.gravity.z = -9.8;
    assert_eq!(f.config, want);
    assert_eq!(f.line_of("offset.max_total_rad"), Some(4));
    assert_eq!(f.line_of("filter.model.gravity[2]"), Some(10));
    // An empty file (or comments only) is the default preset.
    let empty = load("# nothing\n\n").unwrap();
    assert_eq!(empty.config, ControllerConfig::default());
    let diff = want.diff(&ControllerPreset::Paper.config());
    let paths: Vec<&str> = diff.iter().map(|c| c.path.as_str()).collect();
    assert_eq!(
        paths,
        ["filter.model.gravity", "servo", "offset.max_total_rad"]
    );
    assert_eq!(diff[2].from, "0.5");
    assert_eq!(diff[2].to, "0.7");
}

#[test]
fn bad_values_name_the_field_and_the_line() {
    let nan = error_of("preset: easy\nfilter:\n  accel_noise: .nan\n");
    assert!(
        nan.starts_with("controller.yaml:3: filter.accel_noise = NaN"),
        "{nan}"
    );
    let neg =
        error_of("servo: true\n\n# limits\noffset:\n  max_step_rad: 0.1\n  max_total_rad: -0.2\n");
    assert_eq!(
        neg,
        "controller.yaml:6: offset.max_total_rad = -0.2 is out of range (must be finite and > 0)"
    );
    let grav = error_of("filter:\n  model:\n    gravity: [0, .inf, -9.81]\n");
    assert!(
        grav.starts_with("controller.yaml:3: filter.model.gravity[1] = inf"),
        "{grav}"
    );
    let unknown = error_of("servo: true\noffset:\n  max_total: 0.2\n");
    assert!(
        unknown.starts_with("controller.yaml:3: offset.max_total: unknown field"),
        "{unknown}"
    );
    let top = error_of("sevro: false\n");
    assert!(
        top.starts_with("controller.yaml:1: sevro: unknown field"),
        "{top}"
    );
    let ty = error_of("preset: paper\ndamping_px_per_rad: fast\n");
    assert!(
        ty.starts_with("controller.yaml:2: damping_px_per_rad: "),
        "{ty}"
    );
    let count = error_of("ik_iterations: -3\n");
    assert!(
        count.starts_with("controller.yaml:1: ik_iterations: "),
        "{count}"
    );
    let zero = error_of("ik_iterations: 0\n");
    assert!(
        zero.starts_with("controller.yaml:1: ik_iterations = 0"),
        "{zero}"
    );
    let preset = error_of("preset: hard\n");
    assert!(
        preset.starts_with("controller.yaml:1: preset: unknown variant"),
        "{preset}"
    );
    let syntax = error_of("servo: [true\n");
    assert!(syntax.starts_with("controller.yaml:"), "{syntax}");
}

#[test]
fn hand_cameras_must_be_the_rigs_and_solved_in_the_bundle() {
    let rig = crate::testdata::rig("chiba-mvhand");
    let hand: Vec<String> = rig
        .cameras_of(CameraKind::Hand)
        .map(|c| c.name.clone())
        .collect();
    let text = format!(
        "servo: true\nhand_cameras:\n  - {}\n  - palm_middle\n",
        hand[0]
    );
    let f = load(&text).unwrap();
    let e = f.check(&rig, None).unwrap_err().to_string();
    assert_eq!(
        e,
        "controller.yaml:4: hand_cameras: `palm_middle` is not a hand camera of rig chiba-mvhand"
    );
    let text = format!("hand_cameras: [{}, {}]\n", hand[0], hand[1]);
    let f = load(&text).unwrap();
    let mut bundle = Bundle::nominal(&rig);
    f.check(&rig, Some(&bundle)).unwrap();
    let cam = bundle
        .cameras
        .iter_mut()
        .find(|c| c.name == hand[1])
        .unwrap();
    cam.status = CameraStatus::Unsolved;
    let e = f.check(&rig, Some(&bundle)).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "controller.yaml:1: hand_cameras: `{}` is unsolved in the bundle",
            hand[1]
        )
    );
}

/// The leaves of a JSON value by dotted path.
fn json_leaves(v: &serde_json::Value, prefix: &str, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                json_leaves(x, &format!("{prefix}{k}."), out);
            }
        }
        _ => out.push(prefix.trim_end_matches('.').to_string()),
    }
}

#[test]
fn the_field_table_covers_every_serialized_field_with_a_doc() {
    let c = ControllerConfig::default();
    let mut serialized = Vec::new();
    json_leaves(&serde_json::to_value(&c).unwrap(), "", &mut serialized);
    let mut table: Vec<String> = c.values().into_iter().map(|(p, _)| p).collect();
    serialized.sort();
    table.sort();
    assert_eq!(serialized, table);
    let text = c.to_documented_yaml(ControllerPreset::Default);
    assert!(text.contains("# ==== filter.model ===="));
    assert!(!text.contains("[`"), "rustdoc links are made plain");
    // The full struct reads its own JSON back (the `show --json` form).
    let back: ControllerConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
    assert_eq!(back, c);
}

#[test]
fn key_lines_follow_nesting_comments_quotes_and_items() {
    use crate::controller::keylines::{KeyLines, value_on};
    let text = "# head: not a key\npreset: paper # trailing\n\"servo\": false\nfilter:\n  # model: comment\n  model:\n    gravity:\n    - 0\n    - 1 # c\n    drag_per_m: 0.1\n  gate_chi2: 3\noffset: {max_step_rad: 1}\n";
    let k = KeyLines::of(text);
    let lines: Vec<Option<usize>> = [
        "preset",
        "servo",
        "filter.model",
        "filter.model.gravity[1]",
        "filter.model.drag_per_m",
        "filter.gate_chi2",
        "offset.max_step_rad",
        "head",
        "filter.accel_noise",
    ]
    .iter()
    .map(|p| k.line_of(p))
    .collect();
    assert_eq!(
        lines,
        [
            Some(2),
            Some(3),
            Some(6),
            Some(9),
            Some(10),
            Some(11),
            Some(12),
            None,
            None
        ]
    );
    assert_eq!(k.path_at(9), Some("filter.model.gravity[1]"));
    assert_eq!(k.path_at(5), None);
    assert_eq!(value_on(text, 9), Some("1"));
    assert_eq!(value_on(text, 2), Some("paper"));
    assert!(KeyLines::is_blank("# a\n\n  # b\n") && !KeyLines::is_blank("a: 1\n"));
}
