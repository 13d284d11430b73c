//! The C++ wrapper (`include/tagan.hpp`) and the CMake snippet, built with
//! the system compilers: a ros2_control-shaped node replays the recorded
//! throw through the wrapper bit for bit, a missing bundle throws
//! `tagan::Error` naming it, and `examples/CMakeLists.txt` builds the C
//! replay against the shared library, which then reproduces the throw too.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;

fn capi() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Compiles `examples/<name>.cpp` (C++17, all warnings as errors) against
/// the static library into `dir`.
fn build_cpp(dir: &Path, name: &str) -> PathBuf {
    let exe = dir.join(name);
    run(Command::new("c++")
        .args([
            "-std=c++17",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
            "-I",
        ])
        .arg(capi().join("include"))
        .arg(capi().join(format!("examples/{name}.cpp")))
        .arg("-o")
        .arg(&exe)
        .arg(lib_dir().join("libtagan_capi.a"))
        .args(["-lpthread", "-ldl", "-lm"]));
    exe
}

#[test]
fn the_cpp_wrapper_replays_the_throw_bit_for_bit() {
    if !tool("c++") {
        return;
    }
    let dir = scratch("cpp_replay");
    let (rig_dir, bundle, rec, ticks) = write_recording(&dir);
    let exe = build_cpp(&dir, "ros2_like");
    let out = run(Command::new(&exe).arg(&rig_dir).arg(&bundle).arg(&rec));
    println!("{}", out.trim());
    assert!(
        out.contains(&format!(
            "replayed {} ticks through the C++ wrapper: 0 mismatches",
            ticks.len()
        )),
        "{out}"
    );
}

#[test]
fn the_cpp_wrapper_throws_on_a_missing_bundle() {
    if !tool("c++") {
        return;
    }
    let dir = scratch("cpp_errors");
    let (rig_dir, ..) = rig_and_bundles();
    let missing = dir.join("no-such-bundle.yaml");
    let exe = build_cpp(&dir, "wrapper_errors");
    let out = run(Command::new(&exe).arg(&rig_dir).arg(&missing));
    println!("{}", out.trim());
    assert!(out.starts_with("status -3: "), "{out}");
    assert!(out.contains(&missing.display().to_string()), "{out}");
}

#[test]
fn cmake_builds_and_links_the_c_example_against_the_shared_library() {
    if !tool("cmake") || !tool("cc") {
        return;
    }
    let dir = scratch("cmake_replay");
    let (rig_dir, bundle, rec, ticks) = write_recording(&dir);
    let lib = lib_dir();
    let build = dir.join("build");
    run(Command::new("cmake")
        .arg("-S")
        .arg(capi().join("examples"))
        .arg("-B")
        .arg(&build)
        .arg(format!("-DTAGAN_LIB_DIR={}", lib.display()))
        .arg(format!(
            "-DTAGAN_INCLUDE_DIR={}",
            capi().join("include").display()
        )));
    run(Command::new("cmake").arg("--build").arg(&build));
    let exe = build.join("replay");
    let out = run(Command::new(&exe)
        .env("LD_LIBRARY_PATH", &lib)
        .arg(&rig_dir)
        .arg(&bundle)
        .arg(&rec));
    println!("{}", out.trim());
    assert!(
        out.contains(&format!(
            "replayed {} ticks through the C ABI: 0 mismatches",
            ticks.len()
        )),
        "{out}"
    );
    // Linked against the shared library, not the static one.
    let ldd = Command::new("ldd")
        .arg(&exe)
        .env("LD_LIBRARY_PATH", &lib)
        .output();
    match ldd {
        Ok(o) if o.status.success() => {
            let deps = String::from_utf8_lossy(&o.stdout);
            let line = deps.lines().find(|l| l.contains("libtagan_capi.so"));
            println!("ldd: {}", line.unwrap_or("").trim());
            assert!(
                line.is_some_and(|l| !l.contains("not found")),
                "{} does not load libtagan_capi.so:\n{deps}",
                exe.display()
            );
        }
        _ => eprintln!("skipped: ldd is not available, the shared link is not checked"),
    }
}
