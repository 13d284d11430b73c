//! The C example, compiled with the system `cc` against the generated
//! header and the static library, replays a recorded throw through the ABI
//! and must reproduce the Rust API's commands bit for bit; the same
//! program under valgrind's memcheck must report no error.

mod common;

use std::process::Command;

use common::*;

/// Compiles `examples/replay.c` (C99, all warnings as errors) against the
/// static library into `dir`.
fn build_replay(dir: &std::path::Path) -> std::path::PathBuf {
    let capi = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = dir.join("replay");
    run(Command::new("cc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
            "-I",
        ])
        .arg(capi.join("include"))
        .arg(capi.join("examples/replay.c"))
        .arg("-o")
        .arg(&exe)
        .arg(lib_dir().join("libtagan_capi.a"))
        .args(["-lpthread", "-ldl", "-lm", "-Wl,--gc-sections"]));
    exe
}

#[test]
fn the_c_replay_reproduces_the_rust_commands_bit_for_bit() {
    if !tool("cc") {
        return;
    }
    let dir = scratch("c_replay");
    let (rig_dir, bundle, rec, ticks) = write_recording(&dir);
    let catching = ticks.iter().filter(|t| t.out.cameras_used > 0).count();
    let rejected = ticks
        .iter()
        .filter(|t| t.out.rejected.non_finite + t.out.rejected.unknown_camera > 0)
        .count();
    // The recording exercises the servo and the refusals, not just holds.
    assert!(
        catching > 5 && rejected >= 2,
        "{catching} servo ticks, {rejected} refusals"
    );
    let exe = build_replay(&dir);
    let out = run(Command::new(&exe).arg(&rig_dir).arg(&bundle).arg(&rec));
    println!("{}", out.trim());
    assert!(
        out.contains(&format!(
            "replayed {} ticks through the C ABI: 0 mismatches",
            ticks.len()
        )),
        "{out}"
    );
}

#[test]
fn the_c_replay_is_clean_under_valgrind_memcheck() {
    if !tool("cc") || !tool("valgrind") {
        return;
    }
    let dir = scratch("c_valgrind");
    let (rig_dir, bundle, rec, _) = write_recording(&dir);
    let exe = build_replay(&dir);
    let out = Command::new("valgrind")
        .args([
            "--tool=memcheck",
            "--error-exitcode=99",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite",
        ])
        .arg(&exe)
        .arg(&rig_dir)
        .arg(&bundle)
        .arg(&rec)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let summary: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("ERROR SUMMARY") || l.contains("definitely lost"))
        .collect();
    println!("valgrind: {summary:?}");
    assert!(
        out.status.success(),
        "valgrind found errors ({}):\n{err}",
        out.status
    );
    assert!(err.contains("ERROR SUMMARY: 0 errors"), "{err}");
}
