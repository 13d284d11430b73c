//! Helpers the integration tests share: running the built `tagan` binary
//! as a user would, reading what it printed, and fresh scratch folders.
//! Each test crate uses only some of them.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

pub mod bag;
pub mod cdr;

/// The project folder (the rigs, calibrations and test data live here).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// An empty folder `name` below cargo's scratch folder for integration
/// tests (emptied first if an earlier run left it).
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the built `tagan` with `args` from the project folder.
pub fn tagan<S: AsRef<OsStr>>(args: &[S]) -> Output {
    tagan_in(&root(), args)
}

/// Runs the built `tagan` with `args` in `dir`.
pub fn tagan_in<S: AsRef<OsStr>>(dir: &Path, args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tagan"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("tagan runs")
}

/// What a run that must have succeeded printed (its stderr if it failed).
pub fn stdout_of(out: &Output) -> String {
    assert!(
        out.status.success(),
        "tagan failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// What a run that must have succeeded printed, read as JSON.
pub fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "tagan failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

/// Runs `tagan args`, which must succeed (else fails naming the args and
/// the stderr), and returns what it printed.
pub fn ok<S: AsRef<OsStr> + Debug>(args: &[S]) -> String {
    let out = tagan(args);
    assert!(
        out.status.success(),
        "tagan {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}
