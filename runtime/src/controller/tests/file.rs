//! The settings file: round trips, presets laid under partial files, and
//! bad input as one-line errors naming the field and its line.

use super::*;
use crate::bundle::CameraStatus;
use crate::controller::config::{MAX_IK_ITERATIONS, Num, field_rules, numbers_mut};
use crate::controller::file::ControllerFileError;
use crate::controller::settings::{Rule, yaml_f64};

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

#[test]
fn hand_cameras_listed_twice_or_empty_are_refused_naming_the_field() {
    let twice = error_of("hand_cameras: [thumb_tip, thumb_tip]\n");
    assert_eq!(
        twice,
        "controller.yaml:1: hand_cameras: `thumb_tip` is listed twice"
    );
    // A block list names the line of the repeat.
    let block =
        error_of("servo: true\nhand_cameras:\n  - palm_left\n  - thumb_tip\n  - palm_left\n");
    assert_eq!(
        block,
        "controller.yaml:5: hand_cameras: `palm_left` is listed twice"
    );
    let empty = error_of("preset: paper\nhand_cameras: []\n");
    assert!(
        empty.starts_with("controller.yaml:2: hand_cameras: is empty"),
        "{empty}"
    );
    assert!(
        empty.contains("servo: false") && empty.contains("null"),
        "{empty}"
    );
    // The controller refuses them the same way, without a file.
    let rig = crate::testdata::rig("chiba-mvhand");
    let bundle = Bundle::nominal(&rig);
    for (list, want) in [
        (
            vec!["thumb_tip", "thumb_tip"],
            "`thumb_tip` is listed twice",
        ),
        (vec![], "hand_cameras: is empty"),
    ] {
        let cfg = ControllerConfig {
            hand_cameras: Some(list.into_iter().map(String::from).collect()),
            ..ControllerConfig::default()
        };
        let Err(e) = CatchController::new(&rig, &bundle, cfg) else {
            panic!("accepted: {want}");
        };
        assert!(e.to_string().contains(want), "{e}");
    }
}

#[test]
fn hand_cameras_null_lays_every_camera_over_a_list() {
    use crate::controller::config::ControllerConfigPatch;
    use crate::controller::settings::Setting;
    let patch = |text: &str| -> ControllerConfigPatch { serde_saphyr::from_str(text).unwrap() };
    let listed = || ControllerConfig {
        hand_cameras: Some(vec!["palm_left".into()]),
        ..ControllerConfig::default()
    };
    // `null` is a value: every hand camera of the bundle.
    let mut c = listed();
    c.apply(patch("hand_cameras: null\n"));
    assert_eq!(c.hand_cameras, None);
    let mut c = listed();
    c.apply(patch("hand_cameras:\n"));
    assert_eq!(c.hand_cameras, None, "an empty value is null too");
    // Not written: the base's list stays.
    let mut c = listed();
    c.apply(patch("servo: false\n"));
    assert_eq!(c.hand_cameras, listed().hand_cameras);
    let mut c = listed();
    c.apply(patch("hand_cameras: [thumb_tip]\n"));
    assert_eq!(c.hand_cameras, Some(vec!["thumb_tip".into()]));
    // The documented file says so beside the field.
    let text = ControllerConfig::default().to_documented_yaml(ControllerPreset::Default);
    let at = text.find("hand_cameras: null").unwrap();
    let comment = &text[..at];
    let comment = &comment[comment.rfind("\n# Hand cameras").unwrap()..];
    assert!(comment.contains("also over a preset's list"), "{comment}");
    // A field that cannot be null is refused, not read as "not given".
    let servo = error_of("preset: paper\nservo: null\n");
    assert!(servo.starts_with("controller.yaml:2: servo: "), "{servo}");
    let preset = error_of("preset:\n");
    assert!(
        preset.starts_with("controller.yaml:1: preset: "),
        "{preset}"
    );
    let damping = error_of("damping_px_per_rad:\n");
    assert!(
        damping.starts_with("controller.yaml:1: damping_px_per_rad: "),
        "{damping}"
    );
}

/// Values that break `rule` besides NaN and the infinities.
fn out_of_range(rule: Rule) -> Vec<f64> {
    match rule {
        Rule::Finite => vec![],
        Rule::Positive => vec![0.0, -0.5],
        Rule::NonNegative => vec![-0.5],
        Rule::Unit => vec![-0.1, 1.5],
        Rule::Iterations => vec![0.0, (MAX_IK_ITERATIONS + 1) as f64],
        Rule::Count => vec![0.0],
    }
}

/// A file giving only the number at `path` (a vector's other components
/// their default), written `value`: the text and the line of the value.
fn file_giving(path: &str, value: &str) -> (String, usize) {
    let (keys, index) = match path.split_once('[') {
        Some((k, i)) => (k, i.trim_end_matches(']').parse::<usize>().ok()),
        None => (path, None),
    };
    let keys: Vec<&str> = keys.split('.').collect();
    let mut text = String::new();
    for (depth, key) in keys.iter().enumerate() {
        text.push_str(&format!("{:w$}{key}:", "", w = 2 * depth));
        text.push_str(if depth + 1 < keys.len() || index.is_some() {
            "\n"
        } else {
            " "
        });
    }
    let Some(i) = index else {
        text.push_str(&format!("{value}\n"));
        return (text, keys.len());
    };
    let mut c = ControllerConfig::default();
    let numbers = numbers_mut(&mut c);
    for j in 0..3 {
        let sibling = format!("{}[{j}]", path.split('[').next().unwrap());
        let v = match numbers.iter().find(|n| n.path == sibling) {
            Some(_) if j == i => value.to_string(),
            Some(n) => yaml_f64(n.value.get()),
            None => panic!("{sibling} is not a number"),
        };
        text.push_str(&format!("{:w$}- {v}\n", "", w = 2 * keys.len()));
    }
    (text, keys.len() + 1 + i)
}

#[test]
fn every_numeric_field_out_of_range_in_a_file_is_refused_by_its_key_path() {
    let mut c = ControllerConfig::default();
    let numbers: Vec<(&str, Rule, bool)> = numbers_mut(&mut c)
        .iter()
        .map(|n| (n.path, n.rule, matches!(n.value, Num::Real(_))))
        .collect();
    for (path, rule, real) in numbers {
        let mut bad: Vec<String> = out_of_range(rule)
            .into_iter()
            .map(|v| if real { yaml_f64(v) } else { format!("{v}") })
            .collect();
        bad.extend([".nan", ".inf", "-.inf"].map(String::from));
        for value in bad {
            let (text, line) = file_giving(path, &value);
            let e = load(&text).expect_err(&text);
            let msg = e.to_string();
            assert_eq!(msg.lines().count(), 1, "{msg}");
            let (field, at) = match &e {
                ControllerFileError::Range { field, line, .. } => (Some(field.as_str()), *line),
                // A count written `.nan` is not an integer: the parser
                // refuses it, naming the field.
                ControllerFileError::Parse { field, line, .. } if !real => {
                    (field.as_deref(), *line)
                }
                _ => panic!("{path} = {value}: wrong error: {msg}\n{text}"),
            };
            assert_eq!(field, Some(path), "{msg}\n{text}");
            assert_eq!(at, Some(line), "{msg}\n{text}");
            assert!(
                msg.starts_with(&format!("controller.yaml:{line}: {path}")),
                "{msg}"
            );
        }
    }
}

#[test]
fn the_range_table_lists_every_number_of_the_structs() {
    // The numbers serde writes (arrays by component), found independently
    // of the `settings!` declarations.
    fn numbers(v: &serde_json::Value, path: &str, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Number(_) => out.push(path.to_string()),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    numbers(x, &format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    numbers(x, &crate::controller::settings::key_path(path, k), out);
                }
            }
            _ => {}
        }
    }
    let mut c = ControllerConfig::default();
    let mut serialized = Vec::new();
    numbers(&serde_json::to_value(&c).unwrap(), "", &mut serialized);
    let mut table: Vec<String> = numbers_mut(&mut c)
        .iter()
        .map(|n| n.path.to_string())
        .collect();
    assert_eq!(table.len(), serialized.len());
    serialized.sort();
    table.sort();
    assert_eq!(table, serialized);
    for p in ["stack_window_s", "stereo_centroid_std_px", "yaw_weight_px"] {
        assert!(table.iter().any(|t| t == p), "{p}");
    }
    // The documented file gives each its rule.
    let rules = field_rules();
    assert_eq!(rules.len(), table.len());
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
