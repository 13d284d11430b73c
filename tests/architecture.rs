//! The layering rules of `ARCHITECTURE.md`, checked on the source: which
//! module may name which (`crate::X` in non-test code), and that only the
//! window uses egui.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir` except test files (`tests.rs`, `tests/`).
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack: Vec<PathBuf> = dir
        .is_dir()
        .then(|| dir.to_path_buf())
        .into_iter()
        .collect();
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                if name != "tests" {
                    stack.push(p);
                }
            } else if name.ends_with(".rs") && name != "tests.rs" {
                out.push(p);
            }
        }
    }
    out
}

/// A module's files: `src/NAME.rs` and everything under `src/NAME/`.
fn module_files(name: &str) -> Vec<PathBuf> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = sources(&src.join(name));
    let single = src.join(format!("{name}.rs"));
    if single.exists() {
        files.push(single);
    }
    assert!(!files.is_empty(), "no module {name}");
    files
}

/// The code of a file without its `#[cfg(test)]` tail and `//` comments.
fn code(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let text = match text.find("#[cfg(test)]\nmod tests {") {
        Some(k) => &text[..k],
        None => &text,
    };
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules a module names as `crate::X` (other than itself).
fn uses(module: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for f in module_files(module) {
        let text = code(&f);
        for (k, _) in text.match_indices("crate::") {
            let rest = &text[k + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() && name != module {
                out.insert(name);
            }
        }
    }
    out
}

fn assert_only(module: &str, allowed: &[&str]) {
    let extra: Vec<_> = uses(module)
        .into_iter()
        .filter(|u| !allowed.contains(&u.as_str()))
        .collect();
    assert!(
        extra.is_empty(),
        "{module} may use only {allowed:?}, but uses {extra:?}"
    );
}

fn assert_never(module: &str, forbidden: &[&str]) {
    let bad: Vec<_> = uses(module)
        .into_iter()
        .filter(|u| forbidden.contains(&u.as_str()))
        .collect();
    assert!(bad.is_empty(), "{module} must not use {bad:?}");
}

#[test]
fn the_controller_uses_only_the_bundle_rig_lens_and_kinematics() {
    assert_only(
        "controller",
        &["bundle", "rig", "camera", "kinematics", "geometry"],
    );
}

#[test]
fn estimation_and_models_know_no_synthetic_world_judgement_or_front_end() {
    let above = [
        "synth",
        "sim",
        "validation",
        "diff",
        "report",
        "plot",
        "pipeline",
        "workbench",
        "controller",
        "testdata",
    ];
    for m in [
        "calibrate",
        "detect",
        "camera",
        "kinematics",
        "geometry",
        "board",
        "bundle",
    ] {
        assert_never(m, &above);
    }
    assert_only("geometry", &[]);
    assert_only("camera", &["geometry"]);
    assert_only("kinematics", &["geometry"]);
}

#[test]
fn judgement_knows_no_synthetic_world_pipeline_or_front_end() {
    // The simulator draws its figures through `plot`, so judgement sits
    // below the synthetic world and must never reach up into it.
    for m in [
        "validation",
        "diff",
        "projection_uncertainty",
        "rig_scene",
        "plot",
        "report",
    ] {
        assert_never(
            m,
            &["synth", "sim", "pipeline", "workbench", "cli", "controller"],
        );
    }
}

#[test]
fn export_reads_only_the_bundle_rig_lens_and_kinematics() {
    assert_only(
        "export",
        &[
            "bundle",
            "rig",
            "camera",
            "kinematics",
            "geometry",
            "fsutil",
        ],
    );
}

#[test]
fn only_the_window_uses_egui() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for f in sources(&src) {
        let rel = f.strip_prefix(&src).unwrap().to_string_lossy().to_string();
        if rel.starts_with("workbench") {
            continue;
        }
        let text = code(&f);
        assert!(
            !text.contains("egui") && !text.contains("eframe"),
            "{rel} uses the window toolkit"
        );
    }
}
