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

/// The two crates' source folders: the workbench's `src/` and the
/// runtime's `runtime/src/` (whose modules the workbench re-exports under
/// the same names).
fn source_roots() -> [PathBuf; 2] {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    [root.join("src"), root.join("runtime").join("src")]
}

/// A module's files: `NAME.rs` and everything under `NAME/`, in whichever
/// crate holds it.
fn module_files(name: &str) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for src in source_roots() {
        files.extend(sources(&src.join(name)));
        let single = src.join(format!("{name}.rs"));
        if single.exists() {
            files.push(single);
        }
    }
    assert!(!files.is_empty(), "no module {name}");
    files
}

/// The packages `package` depends on, directly or not, by `Cargo.lock`
/// (the build's own record: a dependency added anywhere shows here).
fn locked_dependencies(package: &str) -> BTreeSet<String> {
    let lock = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.lock"))
        .expect("Cargo.lock is committed");
    let mut deps: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for block in lock.split("[[package]]").skip(1) {
        let field = |key: &str| {
            block
                .lines()
                .find_map(|l| l.strip_prefix(&format!("{key} = \"")))
                .map(|v| v.trim_end_matches('"').to_string())
        };
        let Some(name) = field("name") else { continue };
        let list: Vec<String> = block
            .split("dependencies = [")
            .nth(1)
            .map(|rest| rest.split(']').next().unwrap_or(""))
            .unwrap_or("")
            .split(',')
            .map(|d| d.trim().trim_matches('"'))
            .filter(|d| !d.is_empty())
            // "name version" when two versions are locked.
            .map(|d| d.split(' ').next().unwrap_or(d).to_string())
            .collect();
        deps.entry(name).or_default().extend(list);
    }
    let mut seen = BTreeSet::new();
    let mut todo = vec![package.to_string()];
    while let Some(p) = todo.pop() {
        for d in deps.get(&p).into_iter().flatten() {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

/// The runtime crate links none of the workbench's heavy or non-real-time
/// dependencies, by the lock file (so also through any dependency of a
/// dependency); its tests' dependencies (`rand`) are not in the lock's
/// graph of the library.
#[test]
fn the_runtime_crate_depends_on_no_image_plot_solver_thread_pool_or_window() {
    let deps = locked_dependencies("tagan-runtime");
    assert!(
        deps.contains("nalgebra") && deps.contains("urdf-rs"),
        "{deps:?}"
    );
    for forbidden in [
        "image",
        "plotters",
        "rayon",
        "eframe",
        "egui",
        "mcap",
        "argmin",
        "indicatif",
        "memmap2",
        "csv",
        "zstd",
        "tagan",
    ] {
        assert!(
            !deps.contains(forbidden),
            "tagan-runtime depends on {forbidden} (through Cargo.lock)"
        );
    }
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

/// The top-level modules a module names (other than itself): `crate::X`,
/// `crate::{X, Y::z}` groups, and `super::` chains that climb to the crate
/// root (`super::super::X` from `src/a/b.rs`).
fn uses(module: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for f in module_files(module) {
        let rel = source_roots()
            .into_iter()
            .find_map(|src| f.strip_prefix(&src).ok().map(Path::to_path_buf))
            .expect("a file of one of the two crates");
        let path = module_path(&rel);
        out.extend(names_used(&code(&f), &path));
    }
    out.remove(module);
    out
}

/// The module path of a file below `src/`: `a/b.rs` and `a/b/mod.rs` are
/// `[a, b]`.
fn module_path(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .with_extension("")
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The top-level modules that the code `text` of the module at `path`
/// names through `crate::` or `super::`.
fn names_used(text: &str, path: &[String]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    for (k, _) in text.match_indices("crate::") {
        if text[..k].chars().next_back().is_some_and(is_ident) {
            continue;
        }
        out.extend(heads(&text[k + "crate::".len()..]));
    }
    for (k, _) in text.match_indices("super::") {
        // A chain is read from its first `super::`.
        let before = &text[..k];
        if before.ends_with("super::") || before.chars().next_back().is_some_and(is_ident) {
            continue;
        }
        let mut rest = &text[k..];
        let mut up = 0;
        while let Some(r) = rest.strip_prefix("super::") {
            rest = r;
            up += 1;
        }
        if up >= path.len() {
            out.extend(heads(rest)); // at the crate root
        } else {
            out.insert(path[0].clone()); // still inside its own top module
        }
    }
    out
}

/// The first names of a path tail: `x::y` gives `x`, `{x, y::z, w}` gives
/// `x`, `y` and `w` (nested groups are inside those names).
fn heads(rest: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let Some(group) = rest.trim_start().strip_prefix('{') else {
        return vec![ident(rest)]
            .into_iter()
            .filter(|n| !n.is_empty())
            .collect();
    };
    let (mut depth, mut items, mut item) = (0usize, Vec::new(), String::new());
    for c in group.chars() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(std::mem::take(&mut item));
                continue;
            }
            _ => {}
        }
        item.push(c);
    }
    items.push(item);
    items
        .iter()
        .map(|i| ident(i))
        .filter(|n| !n.is_empty() && n != "self")
        .collect()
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
    // `yaml` (layer 0, beside geometry): controller.yaml's numbers are
    // spelt by the one YAML number writer.
    assert_only(
        "controller",
        &["bundle", "rig", "camera", "kinematics", "geometry", "yaml"],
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
            "yaml",
        ],
    );
}

#[test]
fn only_the_window_uses_egui() {
    for src in source_roots() {
        only_the_window_uses_egui_in(&src);
    }
}

fn only_the_window_uses_egui_in(src: &Path) {
    for f in sources(src) {
        let rel = f.strip_prefix(src).unwrap().to_string_lossy().to_string();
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

#[test]
fn the_scan_sees_grouped_and_relative_imports() {
    let at = |p: &str| module_path(Path::new(p));
    let names =
        |text: &str, p: &str| -> Vec<String> { names_used(text, &at(p)).into_iter().collect() };
    assert_eq!(at("controller/servo.rs"), ["controller", "servo"]);
    assert_eq!(at("controller/mod.rs"), ["controller"]);
    assert_eq!(
        names(
            "use crate::{sim, geometry::{Iso3, Vec3}, self};",
            "controller.rs"
        ),
        ["geometry", "sim"]
    );
    assert_eq!(names("use crate::sim::throw;", "controller.rs"), ["sim"]);
    // From src/controller/servo.rs, `super::` is the controller itself and
    // `super::super::` the crate root.
    assert_eq!(
        names("use super::kalman::Kalman;", "controller/servo.rs"),
        ["controller"]
    );
    assert_eq!(
        names("use super::super::sim::World;", "controller/servo.rs"),
        ["sim"]
    );
    assert_eq!(
        names(
            "use super::super::{synth, detect::x};",
            "controller/servo.rs"
        ),
        ["detect", "synth"]
    );
    assert_eq!(
        names("use super::calibrate::x;", "controller.rs"),
        ["calibrate"]
    );
    assert_eq!(
        names("let a = foo_crate::x; // not ours", "controller.rs"),
        Vec::<String>::new()
    );
}

/// The sections of a manifest (`[dependencies]`, `[features]`, ...), each
/// with its header and its lines, comments dropped.
fn manifest_sections(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = vec![(String::new(), Vec::new())];
    for line in text.lines().map(str::trim) {
        if line.starts_with('[') {
            out.push((line.to_string(), Vec::new()));
        } else if !line.is_empty() && !line.starts_with('#') {
            out.last_mut().expect("a section").1.push(line.to_string());
        }
    }
    out
}

/// Where the lines of `manifest` turn the runtime's `testdata` feature on
/// outside its dev-dependencies (its own declaration `testdata = []`
/// excepted).
fn testdata_outside_dev_dependencies(manifest: &str) -> Vec<String> {
    manifest_sections(manifest)
        .into_iter()
        .filter(|(header, _)| header != "[dev-dependencies]")
        .flat_map(|(header, lines)| {
            lines
                .into_iter()
                .filter(|l| l.contains("testdata") && l != "testdata = []")
                .map(move |l| format!("{header} {l}"))
        })
        .collect()
}

/// The tests' `testdata` (panicking fixtures) is in no release build: the
/// runtime declares it only under `cfg(test)` or its feature, and no
/// manifest turns the feature on but through dev-dependencies.
#[test]
fn testdata_is_compiled_only_for_tests_and_benches() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = std::fs::read_to_string(root.join("runtime/src/lib.rs")).unwrap();
    assert!(
        lib.contains("#[cfg(any(test, feature = \"testdata\"))]\npub mod testdata;"),
        "runtime/src/lib.rs declares testdata without its cfg gate"
    );
    for manifest in [
        "Cargo.toml",
        "runtime/Cargo.toml",
        "runtime/capi/Cargo.toml",
    ] {
        let text = std::fs::read_to_string(root.join(manifest)).unwrap();
        let bad = testdata_outside_dev_dependencies(&text);
        assert!(bad.is_empty(), "{manifest} turns testdata on: {bad:?}");
    }
    let leaky = "[dependencies]\ntagan-runtime = { path = \"runtime\", features = [\"testdata\"] }\n\
                 [dev-dependencies]\ntagan-runtime = { path = \"runtime\", features = [\"testdata\"] }\n";
    assert_eq!(testdata_outside_dev_dependencies(leaky).len(), 1);
}

/// The report's judgement (its plan of sections and their verdicts)
/// reads the validation, never the pictures: the coverage grid it judges
/// from is `validation::coverage`, which `plot` only draws.
#[test]
fn the_reports_verdicts_judge_without_the_plot_module() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for file in ["report/verdict.rs", "report/plan.rs", "validation.rs"] {
        let used = names_used(&code(&src.join(file)), &module_path(Path::new(file)));
        assert!(!used.contains("plot"), "{file} uses plot: {used:?}");
    }
    for f in sources(&src.join("validation")) {
        let text = code(&f);
        assert!(!text.contains("crate::plot"), "{} uses plot", f.display());
    }
}
