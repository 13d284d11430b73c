//! Shared by the C ABI's tests: the recorded throw the C and C++ examples
//! replay, the built libraries, and the system compilers.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use tagan_runtime::bundle::Bundle;
use tagan_runtime::controller::{
    CatchController, ControllerConfig, HandMeasurement, JointVec, Phase, StepInput, StepOutput,
};
use tagan_runtime::rig::Rig;
use tagan_runtime::testdata::Throw;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The bundled rig and the shipped calibration of it; the world is its
/// truth (`calibrations/chiba-mvhand.truth.yaml`), not the bundle.
pub fn rig_and_bundles() -> (PathBuf, PathBuf, Rig, Bundle, Bundle) {
    let rig_dir = root().join("rigs/chiba-mvhand");
    let bundle_path = root().join("calibrations/chiba-mvhand.yaml");
    let rig = Rig::load(&rig_dir).unwrap();
    let bundle = Bundle::load(&bundle_path, &rig).unwrap();
    let truth = Bundle::load(&root().join("calibrations/chiba-mvhand.truth.yaml"), &rig).unwrap();
    (rig_dir, bundle_path, rig, bundle, truth)
}

/// One tick of the recording.
pub struct Tick {
    pub t: f64,
    pub q: Vec<f64>,
    pub stereo: Option<tagan_runtime::controller::StereoMeasurement>,
    pub hand: Vec<HandMeasurement>,
    pub out: StepOutput,
}

/// A throw (600 ms at 1 kHz) through the Rust API, the arm following the
/// command: stereo every 2 ms, hand cameras every 17 ms, seen in the true
/// calibration while the controller runs on the shipped one; a NaN joint
/// reading at 100 ms and an unknown camera at 300 ms, so that refusals
/// are replayed too.
pub fn record(rig: &Rig, bundle: &Bundle, truth: &Bundle) -> Vec<Tick> {
    let feeder = Throw::new(rig, truth);
    let mut ctl = CatchController::new(rig, bundle, ControllerConfig::default()).unwrap();
    let dof = rig.arm.dof();
    let mut q: JointVec = Throw::ready(rig);
    let mut ticks = Vec::new();
    for k in 0..=600usize {
        let t = k as f64 * 1e-3;
        let stereo = if k % 2 == 0 { feeder.stereo(t) } else { None };
        let mut hand = Vec::new();
        if k % 17 == 0 {
            let wt = rig.arm.forward(&q.as_slice()[..dof]);
            feeder.hand(t, &wt, &mut hand);
        }
        if k == 300 {
            hand.push(HandMeasurement {
                camera: 99,
                t_img: t,
                uv: [10.0, 10.0],
            });
        }
        let mut q_meas = q.as_slice()[..dof].to_vec();
        if k == 100 {
            q_meas[2] = f64::NAN;
        }
        let out = ctl.step(&StepInput {
            t,
            q: &q_meas,
            stereo,
            hand: &hand,
        });
        q = out.q_cmd;
        ticks.push(Tick {
            t,
            q: q_meas,
            stereo,
            hand,
            out,
        });
    }
    ticks
}

/// A tick's measurements as the C ABI's structs (what a C host builds),
/// and the step input pointing at them.
pub struct CInputs {
    pub stereo: Option<tagan_capi::TaganStereo>,
    pub hand: Vec<tagan_capi::TaganHand>,
}

impl CInputs {
    pub fn of(tick: &Tick) -> CInputs {
        CInputs {
            stereo: tick.stereo.map(|s| tagan_capi::TaganStereo {
                t_img: s.t_img,
                uv_left: s.uv_left,
                uv_right: s.uv_right,
            }),
            hand: tick
                .hand
                .iter()
                .map(|m| tagan_capi::TaganHand {
                    camera: m.camera as u32,
                    t_img: m.t_img,
                    uv: m.uv,
                })
                .collect(),
        }
    }

    /// The input at time `t` with joints `q` (pointers into `self` and `q`).
    pub fn input(&self, t: f64, q: &[f64]) -> tagan_capi::TaganStepInput {
        tagan_capi::TaganStepInput {
            t,
            q: q.as_ptr(),
            n_q: q.len(),
            stereo: self
                .stereo
                .as_ref()
                .map_or(std::ptr::null(), |s| s as *const tagan_capi::TaganStereo),
            hand: if self.hand.is_empty() {
                std::ptr::null()
            } else {
                self.hand.as_ptr()
            },
            n_hand: self.hand.len(),
        }
    }
}

/// The recording's bytes (the format `examples/replay.c` documents).
pub fn encode(ticks: &[Tick], dof: usize) -> Vec<u8> {
    let mut b = Vec::new();
    let f = |b: &mut Vec<u8>, v: f64| b.extend_from_slice(&v.to_le_bytes());
    let u = |b: &mut Vec<u8>, v: u32| b.extend_from_slice(&v.to_le_bytes());
    b.extend_from_slice(b"TGNR");
    u(&mut b, 1);
    u(&mut b, dof as u32);
    u(&mut b, ticks.len() as u32);
    for k in ticks {
        f(&mut b, k.t);
        k.q.iter().for_each(|v| f(&mut b, *v));
        u(&mut b, k.stereo.is_some() as u32);
        if let Some(s) = k.stereo {
            for v in [
                s.t_img,
                s.uv_left[0],
                s.uv_left[1],
                s.uv_right[0],
                s.uv_right[1],
            ] {
                f(&mut b, v);
            }
        }
        u(&mut b, k.hand.len() as u32);
        for h in &k.hand {
            u(&mut b, h.camera as u32);
            for v in [h.t_img, h.uv[0], h.uv[1]] {
                f(&mut b, v);
            }
        }
        let r = k.out.rejected;
        let rejected = r.non_finite + r.stale + r.unknown_camera + r.geometry + r.inconsistent;
        b.extend_from_slice(&(if rejected > 0 { 1i32 } else { 0i32 }).to_le_bytes());
        k.out.q_cmd.iter().for_each(|v| f(&mut b, *v));
        k.out.qd_cmd.iter().for_each(|v| f(&mut b, *v));
        let phase = match k.out.phase {
            Phase::Waiting => 0,
            Phase::Tracking => 1,
            Phase::Catching => 2,
        };
        for v in [phase, k.out.cameras_used, k.out.corrected as u32] {
            u(&mut b, v);
        }
        for v in [
            r.non_finite,
            r.stale,
            r.unknown_camera,
            r.geometry,
            r.inconsistent,
        ] {
            u(&mut b, v);
        }
    }
    b
}

/// The folder holding `libtagan_capi.a` and `.so` (the profile folder,
/// e.g. `target/release`), built now: `cargo test` builds the library as
/// an rlib for the tests and leaves the C libraries as they were, so
/// without this a C program would link a stale one.
pub fn lib_dir() -> PathBuf {
    static BUILT: std::sync::Once = std::sync::Once::new();
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap().to_path_buf();
    BUILT.call_once(|| {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-p", "tagan-capi", "--lib"]);
        if release {
            cmd.arg("--release");
        }
        let st = cmd.status().expect("cargo runs");
        assert!(st.success(), "building tagan-capi failed");
    });
    dir
}

/// Whether a tool the tests need may be missing: a skip, said plainly,
/// unless `TAGAN_REQUIRE_TOOLS=1` (which `.ci/run` sets after installing
/// them) makes it a failure.
pub fn tool(name: &str) -> bool {
    let found = Command::new(name)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        let required = std::env::var("TAGAN_REQUIRE_TOOLS").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "{name} is not installed and TAGAN_REQUIRE_TOOLS=1"
        );
        use std::io::Write;
        let _ = writeln!(std::io::stderr(), "skipped: {name} is not installed");
    }
    found
}

/// Runs a command, panicking with its output if it fails; its stdout.
pub fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A fresh scratch folder.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The recording of [`record`] written to `dir/throw.rec`, with the rig
/// folder and bundle it was made on.
pub fn write_recording(dir: &Path) -> (PathBuf, PathBuf, PathBuf, Vec<Tick>) {
    let (rig_dir, bundle_path, rig, bundle, truth) = rig_and_bundles();
    let ticks = record(&rig, &bundle, &truth);
    let path = dir.join("throw.rec");
    std::fs::write(&path, encode(&ticks, rig.arm.dof())).unwrap();
    (rig_dir, bundle_path, path, ticks)
}
