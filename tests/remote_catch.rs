//! `tagan catch --spawn`: the throws in real time with the controller a
//! `tagan run` process and the world three `tagan sim` processes, all
//! over 127.0.0.1 (ports chosen by the system). A few throws, a few
//! seconds each; the long figures (50 throws, the fault matrix) come from
//! the commands in docs/guide/controller.md, not from here.

#![cfg(unix)]

mod common;

use common::*;

/// `tagan catch --spawn --json` with `extra` flags: the report and stderr.
fn spawn_throws(trials: usize, extra: &[&str]) -> (serde_json::Value, String) {
    let bundle = root().join("calibrations/chiba-mvhand.yaml");
    let trials = trials.to_string();
    let mut args = vec![
        "catch",
        "--bundle",
        bundle.to_str().unwrap(),
        "--trials",
        &trials,
        "--spawn",
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = tagan(&args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{:?}\n{err}", out.status);
    let v: serde_json::Value = serde_json::from_str(stdout_of(&out).trim())
        .unwrap_or_else(|e| panic!("{e}: {}", stdout_of(&out)));
    (v, err)
}

/// Every command the robot got during the flights was finite and within
/// the joint limits.
fn commands_were_safe(v: &serde_json::Value) {
    let c = &v["commands_checked"];
    assert!(c["commands"].as_u64().unwrap() > 500, "{c}");
    assert_eq!(c["non_finite_commands"], 0, "{c}");
    assert_eq!(c["out_of_limit_commands"], 0, "{c}");
}

fn sender(v: &serde_json::Value, id: u64) -> &serde_json::Value {
    v["loop"]["senders"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["sender"] == id)
        .unwrap_or_else(|| panic!("no sender {id} in {}", v["loop"]["senders"]))
}

/// Three paper throws: every process talks (robot 10, stereo 2, hand 3
/// heard), the arm is homed between throws, the commands are safe, and
/// the throws are caught (alone: 3 of 3, 50 of 50 over 50 throws; on a
/// loaded 2-core test machine a late loop can miss one, so at least one
/// is asserted).
#[test]
fn paper_throws_in_real_time_through_tagan_run() {
    let (v, _) = spawn_throws(3, &[]);
    println!(
        "3 throws: success {}, catch error median {} mm, loop: {} ticks, {} misses, period p99 {} us, stereo exposure to command p50 {} ms",
        v["success_rate"],
        v["catch_error_mm"]["median"],
        v["loop"]["ticks"],
        v["loop"]["deadline_misses"],
        v["loop"]["period"]["p99_s"].as_f64().unwrap() * 1e6,
        v["loop"]["stereo_latency"]["p50_s"].as_f64().unwrap() * 1e3
    );
    assert_eq!(v["trials"], 3);
    commands_were_safe(&v);
    assert!(v["success_rate"].as_f64().unwrap() >= 0.3, "{v}");
    for id in [10, 2, 3] {
        assert!(sender(&v, id)["accepted"].as_u64().unwrap() > 100, "{id}");
    }
    let l = &v["loop"];
    assert!(l["homing_ticks"].as_u64().unwrap() >= 3 * 150, "{l}");
    assert!(l["phase_ticks"][2].as_u64().unwrap() > 500, "{l}");
    let lat = l["stereo_latency"]["p50_s"].as_f64().unwrap();
    assert!(
        lat > 1e-3 && lat < 20e-3,
        "stereo exposure to command {lat} s"
    );
}

/// Faults on the wire together: 30 % of vision datagrams lost, 5 %
/// duplicated and 5 % held back up to 5 ms, 10,000 garbage datagrams a
/// second on the controller's port, and the stereo sender killed and
/// restarted 0.1 s into every flight. Nothing crashes, every command is
/// safe, the garbage is dropped by reason, the restart is heard.
#[test]
fn faults_on_the_wire_crash_nothing() {
    let (v, _) = spawn_throws(
        2,
        &[
            "--vision-drop",
            "0.3",
            "--vision-duplicate",
            "0.05",
            "--vision-reorder",
            "0.05",
            "--garbage-per-s",
            "10000",
            "--restart-stereo-after",
            "0.1",
        ],
    );
    println!(
        "faults, 2 throws: success {}, dropped {}",
        v["success_rate"], v["loop"]["dropped"]
    );
    commands_were_safe(&v);
    let d = &v["loop"]["dropped"];
    assert!(d["malformed"].as_u64().unwrap() > 5_000, "{d}");
    assert!(d["bad_version"].as_u64().unwrap() > 2_000, "{d}");
    assert!(d["repeated"].as_u64().unwrap() > 10, "{d}");
    assert!(
        sender(&v, 2)["restarts"].as_u64().unwrap() >= 1,
        "{}",
        sender(&v, 2)
    );
}

/// The robot stops sending its state 0.3 s into the flight: the loop
/// holds the last command (said on stderr, counted), and every command
/// stays safe.
#[test]
fn a_silent_robot_is_held() {
    let (v, err) = spawn_throws(1, &["--robot-silent-after", "0.3"]);
    commands_were_safe(&v);
    assert!(
        v["loop"]["held_ticks"].as_u64().unwrap() > 200,
        "{}",
        v["loop"]
    );
    assert!(err.contains("holding the last command"), "{err}");
}

/// Every process on `CLOCK_REALTIME` (`--clock realtime`, the time base
/// across hosts): the stamps agree, the throw is tracked and planned (on
/// mixed clocks every centroid would be refused as stale or from the
/// future).
#[test]
fn the_realtime_clock_serves_as_the_shared_clock() {
    let (v, _) = spawn_throws(1, &["--clock", "realtime"]);
    commands_were_safe(&v);
    let l = &v["loop"];
    assert!(l["phase_ticks"][2].as_u64().unwrap() > 200, "{l}");
    assert_eq!(l["dropped"]["future"], 0, "{l}");
    let age = sender(&v, 2)["age"]["p50_s"].as_f64().unwrap();
    assert!(
        age > 0.0 && age < 0.02,
        "stereo data {age} s old on the realtime clock"
    );
}
