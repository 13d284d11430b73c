//! `tagan run` from the command line: the loop on the real clock for a set
//! duration writes its statistics; SIGTERM stops it cleanly (statistics
//! written, exit 0). Over 127.0.0.1 only.

mod common;

use std::process::{Command, Stdio};

use common::*;

#[test]
fn tagan_run_ticks_for_its_duration_and_writes_its_statistics() {
    let dir = scratch("run_loop_duration");
    let stats = dir.join("stats.json");
    let bundle = root().join("calibrations/chiba-mvhand.yaml");
    let out = tagan(&[
        "run",
        "--bundle",
        bundle.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
        "--duration",
        "0.5",
        "--stats-json",
        stats.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    println!("{}", stdout_of(&out).trim());
    let ticks = s["ticks"].as_u64().unwrap();
    assert!(
        (450..=501).contains(&ticks),
        "{ticks} ticks in 0.5 s at 1 kHz"
    );
    // No robot ever sent its state: every tick held.
    assert_eq!(s["held_ticks"].as_u64().unwrap(), ticks);
    assert!(
        s["period"]["p50_s"].as_f64().unwrap() > 0.9e-3
            && s["period"]["p50_s"].as_f64().unwrap() < 1.1e-3,
        "{s}"
    );
}

#[cfg(unix)]
#[test]
fn sigterm_stops_tagan_run_cleanly() {
    let dir = scratch("run_loop_sigterm");
    let stats = dir.join("stats.json");
    let bundle = root().join("calibrations/chiba-mvhand.yaml");
    let child = Command::new(env!("CARGO_BIN_EXE_tagan"))
        .args([
            "run",
            "--bundle",
            bundle.to_str().unwrap(),
            "--listen",
            "127.0.0.1:0",
            "--stats-json",
        ])
        .arg(&stats)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(400));
    // SAFETY: a plain kill of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert!(s["ticks"].as_u64().unwrap() > 100, "{s}");
}
